//! Energy balance (4.41) in a closed basin: the change of the domain-integrated energy
//! (`TwoPhaseSolver::energy`, (4.41) without e_c^eq) against the time integral of its
//! right-hand side R (`TwoPhaseSolver::energy_rate`, evaluated after each step from the
//! end-of-step fields, Σ R_n dt_n). The difference D = ΔE − ∫R dt is the numerical dissipation
//! of the first-order scheme: it must shrink under mesh refinement (asserted: |D| decreases at
//! each of the two refinements; it is still larger than ∫R dt at 64²: the first-order scheme's
//! numerical dissipation, order ≈ 0.5 measured). The sign of each term
//! of R is printed (closure (C), case (I): the paper guarantees no sign, §4.5–4.6).
//!
//! Basin [0, 10]² m, walls, flat bed, θ = 0; a smooth Gaussian mound h_m = exp(−r²/(2·1.2²)) m
//! released at t = 0 (under a level fluid surface at 1.5 m for the two-phase case), run to
//! 1 s, before shocks form (a bore dissipates energy in the exact solution too, so D would then
//! tend to that loss, not to 0); meshes of 16², 32², 64² squares (2 triangles each).
use lahar::closures::{ClosureParams, ExponentialCriticalPressure, PermeabilityLaw};
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::two_phase::*;

fn run(n_side: usize, params: TwoPhaseParams, with_fluid: bool) -> (f64, f64, [f64; 7]) {
    let m = Mesh::build(&MeshSource::rectangle(
        0.0, 0.0, 10.0, 10.0, n_side, n_side, 0.0,
    ))
    .unwrap()
    .0;
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let [x, y] = m.centroid_world(c);
        let r2 = (x - 5.0).powi(2) + (y - 5.0).powi(2);
        let hm = (-r2 / (2.0 * 1.2 * 1.2)).exp();
        let hf = if with_fluid { 1.5 - hm } else { 0.0 };
        st.set(c, 0.6, hm, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.4);
    let mut s = TwoPhaseSolver::new(&m, statics, params, TwoPhaseOptions::default(), st).unwrap();
    let e0 = s.energy();
    let mut integral = 0.0;
    let mut terms = [0.0; 7];
    let t_end = 1.0;
    while s.time < t_end - 1e-12 {
        let dt = s.step(t_end - s.time).unwrap();
        let r = s.energy_rate_terms();
        for k in 0..7 {
            terms[k] += dt * r[k];
        }
        integral += dt * r.iter().sum::<f64>();
    }
    (s.energy() - e0, integral, terms)
}

fn check(label: &str, params: TwoPhaseParams, with_fluid: bool) {
    let mut ds = vec![];
    for n_side in [16, 32, 64] {
        let (de, ir, terms) = run(n_side, params, with_fluid);
        let d = de - ir;
        println!(
            "{label} {n_side}²: ΔE = {de:.6e} J, ∫R dt = {ir:.6e} J, D = ΔE − ∫R = {d:.4e} J ({:.2}% of ∫R); terms ∫[Φ, R_e, drag, Coulomb, k_i, k_b, viscous] = {terms:.3?}",
            100.0 * d / ir.abs()
        );
        ds.push((d.abs(), ir.abs()));
    }
    assert!(ds[1].0 < ds[0].0 && ds[2].0 < ds[1].0, "{label}: {ds:?}");
}

#[test]
fn energy_balance_dry_granular() {
    let params = TwoPhaseParams {
        member: Member::DryGranular,
        ..Default::default()
    };
    check("dry granular, Coulomb", params, false);
}

#[test]
fn energy_balance_three_velocity_closure_c() {
    let params = TwoPhaseParams {
        member: Member::ThreeVelocity,
        closures: ClosureParams {
            rho_s: 2500.0,
            rho_f: 1100.0,
            eta_f: 1e-2,
            permeability: PermeabilityLaw::KozenyCarman {
                grain_diameter: 1e-3,
            },
            ..Default::default()
        },
        dilatancy: Dilatancy::C {
            law: ExponentialCriticalPressure {
                p0: 1000.0,
                phi_min: 0.5,
                a: 0.05,
            },
            k_p: 1e-4,
        },
        viscous_friction: true,
        k_i: FluidFriction::Quadratic(0.005),
        k_b: FluidFriction::Constant(1.0),
        ..Default::default()
    };
    check("three-velocity, closure (C)", params, true);
}
