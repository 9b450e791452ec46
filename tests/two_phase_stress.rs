//! The two-phase scenes of the stress suite (`lahar::stress::two_phase`, issue 9 items 3–6),
//! every scene × option. Rules checked (tolerances stated per item):
//! * every run either ends with all volumes ≥ 0, 0 ≤ φ ≤ 1, finite values and both masses to
//!   1e-12, or stops with a message — never a panic or a NaN; with the default (first) option
//!   every scene also meets its reference;
//! * stiff drag (N = βτ/(ρ_sφ) = 1 … 1e7): the step count of each member varies by ≤ 5 % over
//!   the sweep (through the wave speeds, which see u − v; an explicit drag would need
//!   dt < t_rel = ρ_s/β ≈ τφ/N, 1.4e-7 s at N = 1e7) and no step is rejected; max|u − v| decreases with N at the rate N^(−1 ± 0.1);
//!   the three-velocity solution is within 2/N (relative L1 of h_m and of h_m v) of the
//!   submarine-avalanche member for N ≥ 1e4, at a rate N^(−1 ± 0.1); without friction the rate
//!   holds from N = 1e3; the advisor warns (case (I) not relevant) exactly when N < 1e3;
//! * φ bounds: the exchange limit acts in the dilation scene; fluid is expelled into the dry
//!   area in the contraction scene;
//! * Coulomb: below the threshold the solid velocity is exactly 0; above, the mean velocity is
//!   a t within 1e-9 relative; the stopping layer is exactly at rest after stopping; the pile
//!   keeps its solid exactly at rest while the lake rises;
//! * Kelvin–Helmholtz: the loss of hyperbolicity is flagged, the interface friction acts where
//!   selected, and the energy of the closed basin does not grow (bounded).
use lahar::solver::two_phase::Member;
use lahar::stress::two_phase::*;

fn check_survival(r: &TwoPhaseRecord) {
    match &r.stopped {
        None => {
            assert!(r.finite, "{} {}: non-finite values", r.scene, r.option);
            assert!(
                r.min_thickness >= 0.0,
                "{} {}: negative volume {}",
                r.scene,
                r.option,
                r.min_thickness
            );
            assert!(
                r.phi_range.0 >= 0.0 && r.phi_range.1 <= 1.0,
                "{} {}: φ range {:?}",
                r.scene,
                r.option,
                r.phi_range
            );
            assert!(
                r.solid_error.abs() < 1e-12 && r.fluid_error.abs() < 1e-12,
                "{} {}: mass errors {:e} {:e}",
                r.scene,
                r.option,
                r.solid_error,
                r.fluid_error
            );
        }
        Some(msg) => assert!(!msg.is_empty()),
    }
}

#[test]
fn two_phase_stress_every_option() {
    let scenes = two_phase_scenes();
    let mut records = Vec::new();
    for sc in &scenes {
        for (k, opt) in sc.options.iter().enumerate() {
            let r = run_two_phase_scene(sc, *opt, true);
            check_survival(&r);
            if k == 0 {
                assert!(r.survived(), "{} with its default option: {r:?}", sc.name);
            }
            records.push(r);
        }
    }
    println!("{}", two_phase_table(&records));
    println!("{}", drag_summary(&records));
    let find = |scene: &str, opt: TwoPhaseChoice| {
        records
            .iter()
            .find(|r| r.scene == scene && r.option == opt.label())
            .unwrap_or_else(|| panic!("{scene} {}", opt.label()))
    };
    // --- stiff drag
    for member in [Member::ThreeVelocity, Member::TwoVelocity] {
        let runs: Vec<&TwoPhaseRecord> = DRAG_NUMBERS
            .iter()
            .map(|n| find(&format!("stiff-drag-{n:.0e}"), TwoPhaseChoice::new(member)))
            .collect();
        let steps: Vec<u64> = runs.iter().map(|r| r.steps).collect();
        let (lo, hi) = (*steps.iter().min().unwrap(), *steps.iter().max().unwrap());
        println!("{member:?}: steps over the sweep {steps:?}");
        assert!(
            (hi - lo) as f64 <= 0.05 * lo as f64,
            "{member:?}: dt depends on the drag {steps:?}"
        );
        assert!(runs.iter().all(|r| r.rejected == 0));
        let big: Vec<(f64, f64)> = DRAG_NUMBERS
            .iter()
            .zip(&runs)
            .filter(|(n, _)| **n >= 1e2)
            .map(|(n, r)| (*n, r.max_slip))
            .collect();
        for w in big.windows(2) {
            assert!(
                w[1].1 < w[0].1,
                "{member:?}: |u − v| not decreasing {big:?}"
            );
        }
        let (ns, slips): (Vec<f64>, Vec<f64>) = big.into_iter().unzip();
        let rate = log_slope(&ns, &slips);
        println!("{member:?}: max|u − v| ∝ N^{rate:.3}");
        assert!((rate + 1.0).abs() < 0.1, "{rate}");
        for (n, r) in DRAG_NUMBERS.iter().zip(&runs) {
            assert_eq!(
                r.advisor.is_some(),
                *n < lahar::advise::STRONG_DRAG,
                "advisor at N = {n:e}: {:?}",
                r.advisor
            );
        }
    }
    let (ns, ds): (Vec<f64>, Vec<f64>) = DRAG_NUMBERS
        .iter()
        .filter(|n| **n >= DRAG_LIMIT_FROM)
        .map(|n| {
            let r = find(
                &format!("stiff-drag-{n:.0e}"),
                TwoPhaseChoice::new(Member::ThreeVelocity),
            );
            assert!(r.reference_error <= drag_limit_tolerance(*n), "{r:?}");
            (*n, r.reference_error)
        })
        .unzip();
    let rate = log_slope(&ns, &ds);
    println!("distance to submarine-avalanche ∝ N^{rate:.3} (N ≥ 1e4)");
    assert!((rate + 1.0).abs() < 0.1, "{rate}");
    // --- φ at its bounds
    let r = find(
        "dilation-no-top-fluid",
        TwoPhaseChoice::new(Member::ThreeVelocity),
    );
    assert!(r.exchange_limited > 0, "exchange limit never acted");
    let r = find(
        "contraction-into-dry",
        TwoPhaseChoice::new(Member::ThreeVelocity),
    );
    assert!(r.phi_range.1 > 0.42, "no contraction: {:?}", r.phi_range);
    assert!(
        r.free_fluid_beyond_mixture > 0.0,
        "no fluid expelled into the dry area"
    );
    // --- Coulomb at the threshold
    for name in ["coulomb-below-dry", "coulomb-stop"] {
        let r = find(name, TwoPhaseChoice::new(Member::DryGranular));
        assert_eq!(r.spurious_velocity, 0.0, "{name}");
    }
    for name in ["coulomb-above-dry", "coulomb-above-immersed"] {
        let r = records.iter().find(|r| r.scene == name).unwrap();
        assert!(r.reference_error <= 1e-9, "{name}: {}", r.reference_error);
    }
    for name in ["coulomb-below-immersed", "pile-rising-water"] {
        let sc = scenes.iter().find(|s| s.name == name).unwrap();
        for opt in &sc.options {
            let r = run_two_phase_scene(sc, *opt, true);
            let st = r.state.as_ref().unwrap();
            let vmax = st.sv[0]
                .iter()
                .chain(&st.sv[1])
                .map(|x| x.abs())
                .fold(0.0, f64::max);
            println!(
                "{name} {}: solid momentum max {vmax:e}, all velocities ≤ {:e}",
                r.option, r.spurious_velocity
            );
            assert_eq!(vmax, 0.0, "{name} {}: the solid moved", r.option);
        }
    }
    // --- Kelvin–Helmholtz
    for r in records.iter().filter(|r| r.scene.starts_with("kh-")) {
        assert!(r.hyperbolicity_lost > 0, "{}: not flagged", r.scene);
        assert!(r.energy_ratio <= 1.0 + 1e-12, "{} {}", r.scene, r.option);
        if r.option.contains("KH friction") {
            assert!(r.shear_limited > 0, "{} {}", r.scene, r.option);
        } else {
            assert_eq!(r.shear_limited, 0);
        }
    }
}

/// The frictionless drag sweep: the distance to the β → ∞ member is O(1/N) from N = 1e3 on
/// (with Coulomb friction the stopping of cells makes N = 1e3 pre-asymptotic).
#[test]
fn frictionless_drag_limit_is_first_order() {
    let mut scenes: Vec<TwoPhaseScene> = two_phase_scenes()
        .into_iter()
        .filter(|s| s.name.starts_with("stiff-drag-"))
        .collect();
    let (mut ns, mut ds) = (vec![], vec![]);
    for (sc, n) in scenes.iter_mut().zip(DRAG_NUMBERS) {
        sc.params.coulomb = false;
        let r = run_two_phase_scene(sc, TwoPhaseChoice::new(Member::ThreeVelocity), true);
        check_survival(&r);
        println!("N = {n:.0e}: distance {:.3e}", r.reference_error);
        if n >= 1e3 {
            ns.push(n);
            ds.push(r.reference_error);
        }
    }
    let rate = log_slope(&ns, &ds);
    println!("frictionless: distance ∝ N^{rate:.3} (N ≥ 1e3)");
    assert!((rate + 1.0).abs() < 0.1, "{rate}");
}
