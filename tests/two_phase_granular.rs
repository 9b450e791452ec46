//! Dry granular dam break on an incline with Coulomb friction (`dry-granular` member, ρ_f = 0,
//! dilatancy off) against the exact solution of Mangeney et al. (2000), `lahar::exact::granular`.
//!
//! θ = 35° (driving towards +x), tan δ = tan 25°, reservoir h0 = 1 m for x < 50 m (reaching the
//! upstream wall, whose reflection does not come back into the compared window x ≥ 45 m by
//! t = 4 s), compared at t = 4 s.
//!
//! 1. Shipped channel meshes [0, 100] × [0, 4] m (1, 0.5, 0.25 m): the L1 thickness error on the
//!    window must decrease at each refinement; solid volume conserved to 1e-12.
//! 2. The front, on a 1D column refinement study (structured strips [0, 100] × [0, 1] m, one
//!    cell row, Δx = 1/2 … 1/16 m): front x_f(h*) = where the column-averaged thickness falls
//!    through h* (linear interpolation between columns), against the exact x_f − 3√(g cosθ h*) t.
//!    Asserted: the error at h* = 1e-2 m decreases at every refinement; the L1 thickness error
//!    too. h* = 1e-3 m and 5e-2 m are printed.
//!
//! Diagnosis of the former non-converging lag (≈ 4 m at h* = 1e-3 on the two finer shipped
//! meshes): the explicit slope gravity was applied to the start-of-step solid volume while the
//! implicit Coulomb friction acted on the post-flux volume; a front cell filling fast (its
//! relative gain per step is mesh-independent under the CFL condition) was braked by its new
//! mass and driven by its old one, and the velocity fell towards the front instead of rising to
//! 2c₀ + mt. With gravity on the post-flux volume the front converges like the shallow-water
//! member's Ritter front: the first-order dry-front tail h ∝ (x_f − x)² is resolved late, so a
//! front defined at h* = 1e-3 h₀ converges only below Δx ≈ 1/8 m (the flat frictionless
//! Ritter dam break of the shallow-water member, printed for comparison, behaves the same).
use lahar::exact::GranularDamBreak;
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::two_phase::*;

mod common;
use common::*;

const T_END: f64 = 4.0;

fn exact() -> GranularDamBreak {
    GranularDamBreak {
        h0: 1.0,
        theta: 35f64.to_radians(),
        delta: 25f64.to_radians(),
        x0: 50.0,
        g: 9.81,
    }
}

/// Run the dam break on `m` to T_END: `granular` (dry-granular, θ = 35°, tan δ = tan 25°) or
/// the flat frictionless Ritter dam break of the shallow-water member. Returns total thickness.
fn run(m: &Mesh, granular: bool) -> (Vec<f64>, u64) {
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let h = if m.centroid_world(c)[0] < 50.0 {
            1.0
        } else {
            0.0
        };
        if granular {
            st.set(c, 0.6, h, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
        } else {
            st.set(c, 0.0, 0.0, h, [0.0; 2], [0.0; 2], [0.0; 2]);
        }
    }
    let ex = exact();
    let params = if granular {
        TwoPhaseParams {
            member: Member::DryGranular,
            slope_angle: -ex.theta,
            ..Default::default()
        }
    } else {
        TwoPhaseParams {
            member: Member::ShallowWater,
            coulomb: false,
            ..Default::default()
        }
    };
    let statics = TwoPhaseStatics::uniform(m, vec![0.0; n], ex.delta.tan());
    let mut s = TwoPhaseSolver::new(m, statics, params, TwoPhaseOptions::default(), st).unwrap();
    let (v0, f0) = (s.solid_volume(), s.fluid_volume());
    while s.time < T_END {
        s.step(T_END - s.time).unwrap();
        if T_END - s.time < 1e-12 {
            break;
        }
    }
    let dv = if granular {
        (s.solid_volume() - v0).abs() / v0
    } else {
        (s.fluid_volume() - f0).abs() / f0
    };
    assert!(dv < 1e-12, "volume drift {dv:e}");
    let h = (0..n).map(|c| s.state.h_m(c) + s.state.hf[c]).collect();
    (h, s.steps)
}

#[test]
fn granular_dam_break_on_incline_converges() {
    let exact = exact();
    assert!(exact.friction_consistent());
    let mut eh = vec![];
    for name in ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let (hm, steps) = run(&m, true);
        let window = |c: usize| m.centroid_world(c)[0] >= 45.0;
        let area: f64 = (0..n).filter(|&c| window(c)).map(|c| m.cell_area[c]).sum();
        let e = (0..n)
            .filter(|&c| window(c))
            .map(|c| m.cell_area[c] * (hm[c] - exact.depth(m.centroid_world(c)[0], T_END)).abs())
            .sum::<f64>()
            / area;
        let front = (0..n)
            .filter(|&c| hm[c] > 1e-3)
            .map(|c| m.centroid_world(c)[0])
            .fold(0.0, f64::max);
        println!(
            "{name}: {n} cells, {steps} steps, L1(h) = {e:.4e} m, last centroid with h > 1e-3 m at {front:.2} m (exact h = 1e-3 m at {:.2} m, exact front {:.2} m)",
            front_exact(1e-3),
            exact.front(T_END)
        );
        eh.push(e);
    }
    println!("observed orders L1(h) {:.3?}", orders(&eh));
    for w in eh.windows(2) {
        assert!(w[1] < w[0], "{eh:?}");
    }
}

/// Exact position where the fan thickness is h* at T_END.
fn front_exact(h_star: f64) -> f64 {
    let ex = exact();
    ex.front(T_END) - 3.0 * (ex.g * ex.theta.cos() * h_star).sqrt() * T_END
}

/// Column averages of `h` on the strip mesh of `nx` columns of width dx, and the interpolated
/// position where they fall through h* (last crossing).
fn strip_front(m: &Mesh, h: &[f64], nx: usize, dx: f64, h_star: f64) -> f64 {
    let mut col = vec![(0.0, 0.0); nx];
    for c in 0..m.n_cells() {
        let i = ((m.centroid_world(c)[0] / dx) as usize).min(nx - 1);
        col[i].0 += m.cell_area[c] * h[c];
        col[i].1 += m.cell_area[c];
    }
    let hc: Vec<f64> = col.iter().map(|(a, b)| a / b).collect();
    for i in (0..nx - 1).rev() {
        if hc[i] > h_star && hc[i + 1] <= h_star {
            let x0 = (i as f64 + 0.5) * dx;
            return x0 + (hc[i] - h_star) / (hc[i] - hc[i + 1]) * dx;
        }
    }
    f64::NAN
}

#[test]
fn granular_front_converges_on_strips() {
    let exact = exact();
    let thresholds = [1e-3, 1e-2, 5e-2];
    let ritter =
        |h_star: f64| 50.0 + 2.0 * (9.81f64).sqrt() * T_END - 3.0 * (9.81 * h_star).sqrt() * T_END;
    let (mut front_err, mut l1s) = (vec![], vec![]);
    for nx in [200, 400, 800, 1600] {
        let m = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 100.0, 1.0, nx, 1, 0.0))
            .unwrap()
            .0;
        let dx = 100.0 / nx as f64;
        let (h, steps) = run(&m, true);
        let errs: Vec<f64> = thresholds
            .iter()
            .map(|&t| strip_front(&m, &h, nx, dx, t) - front_exact(t))
            .collect();
        let l1 = (0..m.n_cells())
            .filter(|&c| m.centroid_world(c)[0] >= 45.0)
            .map(|c| m.cell_area[c] * (h[c] - exact.depth(m.centroid_world(c)[0], T_END)).abs())
            .sum::<f64>()
            / 55.0;
        let (hs, _) = run(&m, false);
        let errs_sw: Vec<f64> = thresholds
            .iter()
            .map(|&t| strip_front(&m, &hs, nx, dx, t) - ritter(t))
            .collect();
        println!(
            "dx = {dx:.4} m: {steps} steps, L1(h) {l1:.3e} m; front error at h* = 1e-3/1e-2/5e-2 m: granular {:.3?} m, shallow-water Ritter (flat) {:.3?} m",
            errs, errs_sw
        );
        front_err.push(errs[1].abs());
        l1s.push(l1);
    }
    println!(
        "observed orders: front (h* = 1e-2 m) {:.3?}, L1(h) {:.3?}",
        orders(&front_err),
        orders(&l1s)
    );
    for w in front_err.windows(2) {
        assert!(w[1] < w[0], "front errors {front_err:?}");
    }
    for w in l1s.windows(2) {
        assert!(w[1] < w[0], "L1 {l1s:?}");
    }
}
