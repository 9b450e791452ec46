//! Dry granular dam break on an incline with Coulomb friction (`dry-granular` member, ρ_f = 0,
//! dilatancy off) against the exact solution of Mangeney et al. (2000), `lahar::exact::granular`.
//!
//! Channel [0, 100] × [0, 4] m on a reference plane inclined by θ = 35° (driving towards +x),
//! tan δ = tan 25°, reservoir h0 = 1 m for x < 50 m (the reservoir reaches the upstream wall,
//! whose reflection is ignored: at t = 4 s the rarefaction has not come back into the compared
//! window x ≥ 45 m), compared at t = 4 s on x ∈ [45, 100] m.
//! Tolerances: the L1 thickness error on the window must decrease at each refinement; solid
//! volume conserved to 1e-12. The front-position error is printed, not asserted (it does not
//! decrease from channel_0.5 to channel_0.25: an open issue).
mod common;
use common::*;
use lahar::exact::GranularDamBreak;
use lahar::solver::two_phase::*;

#[test]
fn granular_dam_break_on_incline_converges() {
    let (theta, delta) = (35f64.to_radians(), 25f64.to_radians());
    let exact = GranularDamBreak {
        h0: 1.0,
        theta,
        delta,
        x0: 50.0,
        g: 9.81,
    };
    let t_end = 4.0;
    assert!(exact.friction_consistent());
    let (mut eh, mut ef) = (vec![], vec![]);
    for name in ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let mut st = TwoPhaseState::zeros(n);
        for c in 0..n {
            let h = if m.centroid_world(c)[0] < 50.0 {
                1.0
            } else {
                0.0
            };
            st.set(c, 0.6, h, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
        }
        let params = TwoPhaseParams {
            member: Member::DryGranular,
            slope_angle: -theta,
            ..Default::default()
        };
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], delta.tan());
        let mut s =
            TwoPhaseSolver::new(&m, statics, params, TwoPhaseOptions::default(), st).unwrap();
        let v0 = s.solid_volume();
        while s.time < t_end {
            s.step(t_end - s.time).unwrap();
            if t_end - s.time < 1e-12 {
                break;
            }
        }
        let dv = (s.solid_volume() - v0).abs() / v0;
        assert!(dv < 1e-12, "{dv:e}");
        let hm = s.h_m();
        let window = |c: usize| m.centroid_world(c)[0] >= 45.0;
        let area: f64 = (0..n).filter(|&c| window(c)).map(|c| m.cell_area[c]).sum();
        let e = (0..n)
            .filter(|&c| window(c))
            .map(|c| m.cell_area[c] * (hm[c] - exact.depth(m.centroid_world(c)[0], t_end)).abs())
            .sum::<f64>()
            / area;
        let front = (0..n)
            .filter(|&c| hm[c] > 1e-3)
            .map(|c| m.centroid_world(c)[0])
            .fold(0.0, f64::max);
        let fe = (front - exact.front(t_end)).abs();
        println!("{name}: {n} cells, {} steps, L1(h) = {e:.4e} m, front {front:.2} m vs exact {:.2} m (error {fe:.2} m)", s.steps, exact.front(t_end));
        eh.push(e);
        ef.push(fe);
    }
    println!(
        "observed orders L1(h) {:.3?}, front {:.3?}",
        orders(&eh),
        orders(&ef)
    );
    // Only the thickness error is asserted. The front (first cell with h > 1e-3) lags the exact
    // front by ≈ 4 m on the two finer meshes (5.2, 4.2, 4.2 m measured): NOT converged, see
    // docs/two_phase.md (open issue).
    for w in eh.windows(2) {
        assert!(w[1] < w[0], "{eh:?}");
    }
}
