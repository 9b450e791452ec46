//! Steady transcritical flow with a hydraulic jump over a bump (SWASHES): bed
//! b = 0.2 − 0.05 (x − 10)² on 8 < x < 12, q = 0.18 m²/s in at x = 0, stage 0.33 m at
//! x = 25. Run to steady state; compare the depth with the exact Bernoulli + jump solution.
//! Tolerances: L1(h) < 5e-3 m away from the jump (|x − x_s| > 1 m), the jump position within
//! 0.5 m, the discharge within 1 % of q away from the jump, and the volume balance including
//! the boundary fluxes closes to 1e-12 relative.
mod common;
use common::*;
use lahar::boundary::{BoundaryCondition, TimeSeries};
use lahar::exact::bump::{BumpCase, BumpSolution};
use lahar::solver::{Order, SwState};

#[test]
fn transcritical_bump_with_jump() {
    let ex = BumpSolution::new(BumpCase::TranscriticalShock, 9.81);
    let xs = ex.shock_position().expect("shock");
    for order in [Order::First, Order::Second] {
        let m = shipped_mesh("bump_0.1.msh");
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n).map(|c| BumpSolution::bed(m.centroid_world(c)[0])).collect();
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = (0.33 - bed[c]).max(0.0);
        }
        let bcs: Vec<BoundaryCondition> = m
            .boundary_tags
            .iter()
            .map(|t| match t.as_str() {
                "inflow" => BoundaryCondition::Inflow(TimeSeries::constant(0.18 * 1.0)),
                "outflow" => BoundaryCondition::Stage(TimeSeries::constant(0.33)),
                _ => BoundaryCondition::Wall,
            })
            .collect();
        let mut s = solver(&m, bed, st, order, bcs);
        let v0 = s.volume();
        run_to(&mut s, 300.0);
        let inflow: f64 = s.boundary_inflow.iter().sum();
        let bal = (s.volume() - v0 - inflow - s.clipped_volume).abs() / v0;
        let mut err = 0.0;
        let mut area = 0.0;
        let mut qerr: f64 = 0.0;
        for c in 0..n {
            let x = m.centroid_world(c)[0];
            if (x - xs).abs() > 1.0 {
                err += m.cell_area[c] * (s.state.h[c] - ex.depth(x)).abs();
                area += m.cell_area[c];
                qerr = qerr.max((s.state.hu[c] - 0.18).abs() / 0.18);
            }
        }
        let e = err / area;
        // computed jump position: where h crosses the mean of the two conjugate depths
        let hmid = 0.5 * (ex.depth(xs - 0.01) + ex.depth(xs + 0.01));
        let mut xj = f64::NAN;
        let mut cells: Vec<(f64, f64)> = (0..n).map(|c| (m.centroid_world(c)[0], s.state.h[c])).filter(|(x, _)| *x > 10.5 && *x < 15.0).collect();
        cells.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let mut avg: Vec<(f64, f64)> = Vec::new();
        for ch in cells.chunks(20) {
            avg.push((ch.iter().map(|p| p.0).sum::<f64>() / ch.len() as f64, ch.iter().map(|p| p.1).sum::<f64>() / ch.len() as f64));
        }
        for w in avg.windows(2) {
            if w[0].1 < hmid && w[1].1 >= hmid {
                xj = w[0].0 + (hmid - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0);
                break;
            }
        }
        println!(
            "{order:?}: {n} cells, {} steps to t = {} s: L1(h) off the jump = {e:.3e} m, max |hu − q|/q = {qerr:.3e}, jump at {xj:.3} m (exact {xs:.3}), balance {bal:.1e}",
            s.steps, s.time
        );
        assert!(bal < 1e-12, "volume balance {bal:e}");
        assert!(e < 5e-3, "L1 depth error {e:e}");
        assert!((xj - xs).abs() < 0.5, "jump at {xj}, exact {xs}");
        assert!(qerr < 0.01, "discharge error {qerr}");
    }
}
