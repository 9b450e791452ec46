//! Three-velocity debris dam break with stiff drag, Coulomb friction and dilatancy (closure A):
//! the time step is the hydrodynamic CFL step (drag relaxation time t_rel = ρ_s/β ≈ 1e-4 s is
//! ≥ 100× smaller than dt, no step rejected), solid and fluid volumes are conserved to 1e-12
//! relative, 0 ≤ φ ≤ 1 and all thicknesses ≥ 0 at every step, and the run is bitwise identical
//! serial and parallel.
mod common;
use common::*;
use lahar::closures::{ClosureParams, PermeabilityLaw};
use lahar::solver::two_phase::*;

fn run(parallel: bool, member: Member) -> (TwoPhaseState, f64, u64) {
    let m = shipped_mesh("channel_1.msh");
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let left = m.centroid_world(c)[0] < 50.0;
        let (hm, hf) = if left { (0.5, 0.3) } else { (0.0, 0.05) };
        st.set(c, 0.6, hm, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let params = TwoPhaseParams {
        member,
        closures: ClosureParams {
            rho_s: 2500.0,
            rho_f: 1100.0,
            eta_f: 1e-2,
            permeability: PermeabilityLaw::KozenyCarman {
                grain_diameter: 1e-4,
            },
            ..Default::default()
        },
        dilatancy: Dilatancy::A,
        viscous_friction: true,
        k_i: FluidFriction::Quadratic(0.005),
        slope_angle: -(20f64.to_radians()),
        ..Default::default()
    };
    let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.3);
    let opts = TwoPhaseOptions {
        parallel,
        ..Default::default()
    };
    let mut s = TwoPhaseSolver::new(&m, statics, params, opts, st).unwrap();
    let beta = params.closures.drag(0.6);
    let t_rel = params.closures.rho_s / beta;
    let (s0, f0) = (s.solid_volume(), s.fluid_volume());
    let mut dt_min = f64::INFINITY;
    while s.time < 4.0 {
        let dt = s.step(4.0 - s.time).unwrap_or_else(|e| panic!("{e}"));
        if s.time < 4.0 - 1e-9 {
            dt_min = dt_min.min(dt);
        }
        for i in 0..n {
            let phi = s.state.phi(i);
            assert!((0.0..=1.0).contains(&phi));
            assert!(s.state.sol[i] >= 0.0 && s.state.mw[i] >= 0.0 && s.state.hf[i] >= 0.0);
        }
    }
    let ds = (s.solid_volume() - s0).abs() / s0;
    let df = (s.fluid_volume() - f0).abs() / f0;
    let limited: u32 = s.exchange_limit_count.iter().sum();
    let phis = s.phi();
    let hm = s.h_m();
    let (pmin, pmax) = (0..n)
        .filter(|&i| hm[i] > 1e-3)
        .map(|i| phis[i])
        .fold((1.0f64, 0.0f64), |(a, b), p| (a.min(p), b.max(p)));
    println!(
        "{} parallel={parallel}: {} steps, min dt {dt_min:.3e} s vs t_rel {t_rel:.2e} s, rejected {}, solid/fluid drift {ds:.1e}/{df:.1e}, φ in [{pmin:.4}, {pmax:.4}], exchange limited {limited} cell-steps",
        member.name(),
        s.steps,
        s.rejected_steps
    );
    assert!(ds < 1e-12 && df < 1e-12);
    assert_eq!(s.rejected_steps, 0);
    assert!(dt_min > 100.0 * t_rel, "dt {dt_min:e}");
    (s.state.clone(), dt_min, s.steps)
}

#[test]
fn stiff_drag_dilatancy_dam_break() {
    let (a, _, na) = run(true, Member::ThreeVelocity);
    let (b, _, nb) = run(false, Member::ThreeVelocity);
    assert_eq!(na, nb);
    assert!(a == b, "serial and parallel differ");
    run(true, Member::TwoVelocity);
    run(true, Member::SubmarineAvalanche);
}
