//! The φ ≡ 0 limits of the two-phase solver against the shallow-water member (paper §4.6).
//!
//! * No mixture layer (h_m ≡ 0): the three-velocity code path reproduces the first-order
//!   shallow-water solver's Stoker dam break on the same mesh to round-off: max |Δh| and
//!   max |Δ(hu)| ≤ 1e-10 (m, m²/s) after 6 s.
//! * A mixture layer of pure fluid (φ ≡ 0, dilatancy off, k_i = 0): the total depth h_m + h_f
//!   matches the Stoker solution within the shallow-water member's own error at that
//!   resolution: L1(h_m + h_f − exact) ≤ 1.5 × L1(h_sw − exact), on each mesh, with the
//!   interface no-slip (two-velocity member, u_f = u: for φ ≡ 0 the interface is not
//!   physical); with k_i = 0 (three velocities) only convergence is asserted.
//! * Mass of each phase conserved to 1e-12 relative; thicknesses ≥ 0.
mod common;
use common::*;
use lahar::exact::riemann::dam_break;
use lahar::mesh::Mesh;
use lahar::solver::two_phase::*;
use lahar::solver::{Order, SwState};

const G: f64 = 9.81;
const T: f64 = 6.0;
const MEMBER: Member = Member::TwoVelocity;

fn two_phase<'m>(m: &'m Mesh, st: TwoPhaseState, member: Member) -> TwoPhaseSolver<'m> {
    let n = m.n_cells();
    let params = TwoPhaseParams {
        member,
        ..Default::default()
    };
    TwoPhaseSolver::new(
        m,
        TwoPhaseStatics::uniform(m, vec![0.0; n], 0.0),
        params,
        TwoPhaseOptions::default(),
        st,
    )
    .unwrap()
}

fn run_tp(s: &mut TwoPhaseSolver, t_end: f64) {
    while s.time < t_end {
        s.step(t_end - s.time).unwrap_or_else(|e| panic!("{e}"));
        if t_end - s.time < 1e-12 * t_end {
            break;
        }
    }
}

fn initial_depth(m: &Mesh, c: usize) -> f64 {
    if m.centroid_world(c)[0] < 50.0 {
        1.0
    } else {
        0.1
    }
}

#[test]
fn no_mixture_reproduces_shallow_water_stoker() {
    for name in ["channel_1.msh", "channel_0.5.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let mut sw_state = SwState::zeros(n);
        let mut tp_state = TwoPhaseState::zeros(n);
        for c in 0..n {
            sw_state.h[c] = initial_depth(&m, c);
            tp_state.hf[c] = sw_state.h[c];
        }
        let mut sw = solver(&m, vec![0.0; n], sw_state, Order::First, walls(&m));
        sw.opts.parallel = false;
        run_to(&mut sw, T);
        let mut tp = two_phase(&m, tp_state, Member::ThreeVelocity);
        let v0 = tp.fluid_volume();
        run_tp(&mut tp, T);
        let (mut dh, mut dq) = (0.0f64, 0.0f64);
        for c in 0..n {
            dh = dh.max((tp.state.hf[c] - sw.state.h[c]).abs());
            dq = dq.max((tp.state.fu[0][c] - sw.state.hu[c]).abs());
            dq = dq.max((tp.state.fu[1][c] - sw.state.hv[c]).abs());
            assert_eq!(tp.state.sol[c] + tp.state.mw[c], 0.0);
        }
        let dv = (tp.fluid_volume() - v0).abs() / v0;
        println!(
            "{name}: {n} cells, steps sw {} / two-phase {}, max|Δh| = {dh:.2e} m, max|Δq| = {dq:.2e} m²/s, volume drift {dv:.1e}",
            sw.steps, tp.steps
        );
        assert_eq!(sw.steps, tp.steps, "same time steps");
        assert!(dh <= 1e-10 && dq <= 1e-10, "not round-off: {dh:e} {dq:e}");
        assert!(dv < 1e-12);
    }
}

#[test]
fn pure_fluid_mixture_total_depth_matches_stoker() {
    pure_fluid_mixture(MEMBER, Some(1.5));
}

/// Three velocities with k_i = 0: at equal densities any velocity difference between the two
/// fluid layers is Kelvin–Helmholtz unstable (the two-layer system is not hyperbolic at r = 1
/// with u ≠ u_f), so only convergence is asserted; the ratios are printed.
#[test]
fn pure_fluid_mixture_three_velocities_converges() {
    pure_fluid_mixture(Member::ThreeVelocity, None);
}

fn pure_fluid_mixture(member: Member, ratio: Option<f64>) {
    let mut errs = vec![];
    for name in ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let mut sw_state = SwState::zeros(n);
        let mut tp_state = TwoPhaseState::zeros(n);
        for c in 0..n {
            let h = initial_depth(&m, c);
            sw_state.h[c] = h;
            // lower 40 % of the column is a "mixture" without grains
            tp_state.set(c, 0.0, 0.4 * h, 0.6 * h, [0.0; 2], [0.0; 2], [0.0; 2]);
        }
        let mut sw = solver(&m, vec![0.0; n], sw_state, Order::First, walls(&m));
        run_to(&mut sw, T);
        let mut tp = two_phase(&m, tp_state, member);
        let (s0, f0) = (tp.solid_volume(), tp.fluid_volume());
        run_tp(&mut tp, T);
        let exact = |c: usize| dam_break(1.0, 0.1, G, 50.0, m.centroid_world(c)[0], T).h;
        let e_sw = l1(&m, |c| sw.state.h[c] - exact(c));
        let e_tp = l1(&m, |c| {
            tp.state.sol[c] + tp.state.mw[c] + tp.state.hf[c] - exact(c)
        });
        let df = (tp.fluid_volume() - f0).abs() / f0;
        assert_eq!(s0, 0.0);
        assert_eq!(tp.solid_volume(), 0.0);
        println!("{name}: {n} cells, L1 total depth two-phase {e_tp:.4e} m, shallow water {e_sw:.4e} m (ratio {:.3}), fluid volume drift {df:.1e}", e_tp / e_sw);
        assert!(df < 1e-12, "fluid volume drift {df:e}");
        if let Some(r) = ratio {
            assert!(e_tp <= r * e_sw, "{e_tp} vs {e_sw}");
        }
        errs.push(e_tp);
        for c in 0..n {
            assert!(tp.state.mw[c] >= 0.0 && tp.state.hf[c] >= 0.0);
        }
    }
    println!("{member:?}: observed orders {:.3?}", orders(&errs));
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "{errs:?}");
    }
}
