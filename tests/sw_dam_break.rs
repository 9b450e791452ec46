//! Dam breaks in a straight channel on unstructured gmsh meshes against the exact Riemann
//! solution: Ritter (dry downstream) and Stoker (h_r/h_l = 0.1).
//!
//! Channel [0, 100] × [0, 4] m, dam at x = 50 m, h_l = 1 m, walls, t = 6 s (no wave reaches
//! the ends). Meshes `channel_{1,0.5,0.25}.msh` (target sizes 1, 0.5, 0.25 m).
//! Tolerances: the L1 depth error must fall at every refinement, with an observed order of
//! at least 0.5 on the finest pair (the solutions are discontinuous, so ≈ 1 at best for a
//! shock, less at the dry front), and volume is conserved to 1e-12 relative.
mod common;
use common::*;
use lahar::exact::riemann::dam_break;
use lahar::solver::{Order, SwState};

const G: f64 = 9.81;
const T: f64 = 6.0;

fn case(h_r: f64, order: Order) -> Vec<f64> {
    let mut errs = Vec::new();
    for name in ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"] {
        let m = shipped_mesh(name);
        let n = m.n_cells();
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = if m.centroid_world(c)[0] < 50.0 {
                1.0
            } else {
                h_r
            };
        }
        let bcs = walls(&m);
        let mut s = solver(&m, vec![0.0; n], st, order, bcs);
        let v0 = s.volume();
        run_to(&mut s, T);
        let dv = (s.volume() - v0).abs() / v0;
        assert!(dv < 1e-12, "{name}: volume drift {dv:e}");
        let e = l1(&m, |c| {
            let x = m.centroid_world(c)[0];
            s.state.h[c] - dam_break(1.0, h_r, G, 50.0, x, T).h
        });
        println!("h_r = {h_r}, {order:?}, {name}: {n} cells, {} steps, L1(h) = {e:.4e} m, volume drift {dv:.1e}", s.steps);
        errs.push(e);
    }
    let o = orders(&errs);
    println!("h_r = {h_r}, {order:?}: observed orders {o:.3?}");
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "L1 error did not decrease: {errs:?}");
    }
    assert!(o[o.len() - 1] > 0.5, "observed order {o:?} below 0.5");
    errs
}

#[test]
fn ritter_first_order() {
    case(0.0, Order::First);
}
#[test]
fn ritter_second_order() {
    case(0.0, Order::Second);
}
#[test]
fn stoker_first_order() {
    case(0.1, Order::First);
}
#[test]
fn stoker_second_order() {
    let e2 = case(0.1, Order::Second);
    // second order must beat first order on the finest mesh
    let e1 = case(0.1, Order::First);
    assert!(
        e2[2] < e1[2],
        "second order {} not better than first {}",
        e2[2],
        e1[2]
    );
}

/// Every shipped flux, at both orders, on the Stoker problem (4 000 cells): errors printed;
/// each second-order run must beat the first-order HLL run and conserve volume to 1e-12.
#[test]
fn stoker_every_flux() {
    use lahar::flux::NumericalFlux;
    let m = shipped_mesh("channel_0.5.msh");
    let n = m.n_cells();
    let mut first_hll = f64::NAN;
    for order in [Order::First, Order::Second] {
        for flux in [
            NumericalFlux::Hll,
            NumericalFlux::Rusanov,
            NumericalFlux::Hllc,
        ] {
            let mut st = SwState::zeros(n);
            for c in 0..n {
                st.h[c] = if m.centroid_world(c)[0] < 50.0 {
                    1.0
                } else {
                    0.1
                };
            }
            let mut s = solver(&m, vec![0.0; n], st, order, walls(&m));
            s.opts.flux = flux;
            let v0 = s.volume();
            run_to(&mut s, T);
            let e = l1(&m, |c| {
                s.state.h[c] - dam_break(1.0, 0.1, G, 50.0, m.centroid_world(c)[0], T).h
            });
            let dv = (s.volume() - v0).abs() / v0;
            println!(
                "Stoker, {order:?}, {}: L1(h) = {e:.4e} m, {} steps, volume drift {dv:.1e}",
                flux.name(),
                s.steps
            );
            assert!(dv < 1e-12);
            if order == Order::First && flux == NumericalFlux::Hll {
                first_hll = e;
            }
            if order == Order::Second {
                assert!(
                    e < first_hll,
                    "{}: second order {e} not below first-order HLL {first_hll}",
                    flux.name()
                );
            }
        }
    }
}
