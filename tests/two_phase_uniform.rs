//! The laterally uniform immersed layer of §5 (Pailha & Pouliquen 2009) solved by the
//! three-velocity mesh solver, against the uniform model of `lahar::uniform` (5.1)–(5.9)
//! integrated by its adaptive Rosenbrock scheme (`run_model`, rtol 1e-8), for the
//! high-viscosity dense and loose data sets.
//!
//! Set-up: a strip [0, 0.04] × [0, 0.01] m (4 × 1 squares, 8 triangles) on the reference plane
//! θ = −25° (driving towards +x); walls north/south, `LaterallyUniform` east/west (the inside
//! state translated along the plane, free surface kept level: periodic for the mixture with the
//! linear h_f trend imposed). k_i = k_b = 0, closure (A), Coulomb + viscous friction, γ̇ = 3|v|/h_m
//! (5.9). Initially at rest, h_m + h_f + x tanθ = 0.03 m. The top fluid then stays at rest and
//! the mixture uniform, so every cell follows the ODE of §5 up to the splitting error of the
//! first-order scheme (O(dt)).
//!
//! Compared at the uniform model's output times up to 100 s, with the solver's step capped at
//! dt_max. Tolerances (stated): at dt_max = 1e-3 s, |Δv| ≤ 2e-4 max|v|, |Δφ| ≤ 1e-5,
//! |Δp_e_b| ≤ 1e-3 max|p_e_b| (p_e_b = −βh_m²Φ/(2(1−φ)²)) over all output times in (0, 100] s;
//! the v and φ errors at dt_max = 5e-4 s are smaller than at 1e-3 s (first-order convergence
//! to the ODE); the top fluid stays at rest to |u_f| ≤ 1e-2 max|v| (it only receives the
//! interface momentum ρ_f V_f (u + u_f)/2, which the uniform model drops).
//! Measured: dense 7.4e-5 / 1.8e-7 / 8.7e-6, loose 5.3e-5 / 1.2e-6 /
//! 2.0e-4 at dt_max = 1e-3 s, halved at 5e-4 s.
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::two_phase::*;
use lahar::uniform::{run_model, DataSet, Model, RunOptions};

struct Errors {
    v: f64,
    phi: f64,
    pe: f64,
    v_max: f64,
    pe_max: f64,
    top_speed: f64,
    spread: f64,
}

fn compare(set: DataSet, dt_max: f64) -> Errors {
    let up = set.params();
    let t_end = 100.0;
    let reference = run_model(
        &up,
        Model::Proposed,
        &RunOptions {
            t_end,
            t_first_output: 1e-2,
            outputs_per_decade: 10,
            ..Default::default()
        },
    )
    .unwrap();
    let m = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 0.04, 0.01, 4, 1, 0.0))
        .unwrap()
        .0;
    let n = m.n_cells();
    let theta = -up.slope_deg.to_radians();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let x = m.centroid_world(c)[0];
        let hf = 0.03 - up.h_m0 - x * theta.tan();
        st.set(c, up.phi0, up.h_m0, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let params = TwoPhaseParams {
        member: Member::ThreeVelocity,
        closures: up.closure,
        dilatancy: Dilatancy::A,
        coulomb: true,
        viscous_friction: true,
        k_i: FluidFriction::Constant(0.0),
        k_b: FluidFriction::Constant(up.k_b),
        slope_angle: theta,
        g: up.gravity,
        ..Default::default()
    };
    let mut statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], up.closure.tan_delta);
    for name in ["east", "west"] {
        statics.boundaries[m.tag_index(name).unwrap()] = TwoPhaseBoundary::LaterallyUniform;
    }
    let opts = TwoPhaseOptions {
        parallel: false,
        ..Default::default()
    };
    let mut s = TwoPhaseSolver::new(&m, statics, params, opts, st).unwrap();
    let mut e = Errors {
        v: 0.0,
        phi: 0.0,
        pe: 0.0,
        v_max: 0.0,
        pe_max: 0.0,
        top_speed: 0.0,
        spread: 0.0,
    };
    for row in reference.rows.iter().filter(|r| r.t > 0.0 && r.t <= t_end) {
        while s.time < row.t * (1.0 - 1e-12) {
            s.step(dt_max.min(row.t - s.time)).unwrap();
        }
        let (vel, phi, pe) = (s.velocities(), s.phi(), s.p_e_b());
        for c in 0..n {
            e.v = e.v.max((vel[c][0][0] - row.v).abs());
            e.phi = e.phi.max((phi[c] - row.phi).abs());
            e.pe = e.pe.max((pe[c] - row.p_e_b).abs());
            e.top_speed = e.top_speed.max(vel[c][2][0].hypot(vel[c][2][1]));
            e.spread = e
                .spread
                .max((vel[c][0][0] - vel[0][0][0]).abs())
                .max((phi[c] - phi[0]).abs());
        }
        e.v_max = e.v_max.max(row.v.abs());
        e.pe_max = e.pe_max.max(row.p_e_b.abs());
    }
    let last = reference.rows.iter().rfind(|r| r.t <= t_end).unwrap();
    println!(
        "{} dt_max {dt_max:e}: {} steps; at {:.0} s v = {:.4e} (ref {:.4e}) m/s, φ = {:.5} (ref {:.5}); max errors v {:.2e} m/s ({:.2e} of max {:.3e}), φ {:.2e}, p_e_b {:.2e} Pa ({:.2e} of max {:.3e}); top fluid |u_f| ≤ {:.1e} m/s, spread between cells {:.1e}",
        set.name(),
        s.steps,
        last.t,
        s.velocities()[0][0][0],
        last.v,
        s.phi()[0],
        last.phi,
        e.v,
        e.v / e.v_max,
        e.v_max,
        e.phi,
        e.pe,
        e.pe / e.pe_max,
        e.pe_max,
        e.top_speed,
        e.spread
    );
    e
}

fn check(set: DataSet) {
    let coarse = compare(set, 1e-3);
    let fine = compare(set, 5e-4);
    assert!(coarse.v <= 2e-4 * coarse.v_max, "v");
    assert!(coarse.phi <= 1e-5, "phi");
    assert!(coarse.pe <= 1e-3 * coarse.pe_max, "p_e_b");
    assert!(
        fine.v < coarse.v && fine.phi < coarse.phi,
        "no convergence in dt"
    );
    // the top fluid stays at rest (well-balanced level free surface on the plane)
    assert!(coarse.top_speed <= 1e-2 * coarse.v_max, "top fluid moves");
}

#[test]
fn uniform_high_viscosity_dense() {
    check(DataSet::HighViscosityDense);
}

#[test]
fn uniform_high_viscosity_loose() {
    check(DataSet::HighViscosityLoose);
}
