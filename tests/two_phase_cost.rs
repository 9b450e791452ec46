//! The `lahar bench` two-phase dam breaks (the scenes of the cost measurements in
//! docs/performance.md §7) keep what the cheaper step must not lose: each phase's volume is
//! conserved to round-off (walls, no exchange with the outside), thicknesses stay ≥ 0, and
//! serial and parallel runs are bitwise identical, for every member and layer set — mixture
//! everywhere, pure water (single-layer paths), all dry (empty shortcuts) and half dry (all of
//! them side by side).

use lahar::bench::{dam_break_mesh, two_phase_dam_break, TwoPhaseLayers};
use lahar::solver::two_phase::{Member, TwoPhaseSolver};

const MEMBERS: [Member; 6] = [
    Member::ShallowWater,
    Member::TwoLayer,
    Member::SubmarineAvalanche,
    Member::DryGranular,
    Member::TwoVelocity,
    Member::ThreeVelocity,
];

const LAYERS: [TwoPhaseLayers; 4] = [
    TwoPhaseLayers::Mixture,
    TwoPhaseLayers::PureWater,
    TwoPhaseLayers::Dry,
    TwoPhaseLayers::HalfDry,
];

fn state_bits(s: &TwoPhaseSolver) -> Vec<u64> {
    let st = &s.state;
    [
        &st.sol, &st.mw, &st.hf, &st.sv[0], &st.sv[1], &st.wu[0], &st.wu[1], &st.fu[0], &st.fu[1],
    ]
    .iter()
    .flat_map(|x| x.iter().map(|y| y.to_bits()))
    .chain(s.diagnostics_for_checkpoint().iter().map(|x| x.to_bits()))
    .chain(s.shear_number().iter().map(|x| x.to_bits()))
    .chain([s.time.to_bits()])
    .collect()
}

#[test]
fn bench_scenes_conserve_each_phase_and_run_the_same_in_parallel() {
    let mesh = dam_break_mesh(2000);
    let mut runs = 0;
    for member in MEMBERS {
        for layers in LAYERS {
            let mut bits = Vec::new();
            for parallel in [false, true] {
                // the dry member has no top fluid: no pure-water scene
                let Ok(mut s) = two_phase_dam_break(&mesh, member, layers, parallel) else {
                    assert!(member == Member::DryGranular && layers == TwoPhaseLayers::PureWater);
                    continue;
                };
                let (solid0, fluid0) = (s.solid_volume(), s.fluid_volume());
                for _ in 0..40 {
                    s.step(1.0).unwrap();
                }
                let st = &s.state;
                assert!(
                    st.sol.iter().chain(&st.mw).chain(&st.hf).all(|&x| x >= 0.0),
                    "negative thickness"
                );
                // drift of each phase's volume over 40 steps: round-off, tolerance 1e-12
                // relative (plus any round-off negative thickness set to zero, booked)
                let clipped = s.clipped_volume;
                let (ds, df) = (
                    (s.solid_volume() - solid0).abs(),
                    (s.fluid_volume() - fluid0).abs(),
                );
                assert!(
                    ds <= 1e-12 * solid0 + clipped,
                    "{} {}: solid volume drift {ds:e} of {solid0:e}",
                    member.name(),
                    layers.name()
                );
                // (the dry member's "fluid" is its pore air, which dilatancy changes)
                assert!(
                    member == Member::DryGranular || df <= 1e-12 * fluid0 + clipped,
                    "{} {}: fluid volume drift {df:e} of {fluid0:e}",
                    member.name(),
                    layers.name()
                );
                if layers == TwoPhaseLayers::Dry {
                    assert!(s.state.sol.iter().chain(&s.state.hf).all(|&x| x == 0.0));
                } else {
                    assert!(
                        s.time > 0.0 && s.time < 40.0,
                        "the scene moved: t = {}",
                        s.time
                    );
                }
                bits.push(state_bits(&s));
                runs += 1;
            }
            if bits.len() == 2 {
                assert!(
                    bits[0] == bits[1],
                    "{} {}: serial and parallel differ",
                    member.name(),
                    layers.name()
                );
            }
        }
    }
    assert_eq!(runs, 46);
}
