//! Steady transcritical flow with a hydraulic jump over a bump (SWASHES): bed
//! b = 0.2 − 0.05 (x − 10)² on 8 < x < 12, q = 0.18 m²/s in at x = 0, stage 0.33 m at
//! x = 25. Run to steady state; compare the depth with the exact Bernoulli + jump solution.
//! Tolerances: L1(h) < 5e-3 m away from the jump (|x − x_s| > 1 m), the jump position within
//! 0.5 m, the discharge within 1 % of q (L1) away from the jump, steady over the last second
//! (L1(Δh) < 1e-4 m: the cells at the jump flicker in a small limit cycle, the
//! largest change is printed), and the volume balance including the boundary fluxes closes to 1e-12
//! relative after 10⁴ steps (round-off then grows like √steps; the end value is printed).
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
        let m = shipped_mesh("bump_0.2.msh");
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n)
            .map(|c| BumpSolution::bed(m.centroid_world(c)[0]))
            .collect();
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
        let balance = |s: &lahar::solver::ShallowWaterSolver| {
            let inflow: f64 = s.boundary_inflow.iter().sum();
            (s.volume() - v0 - inflow - s.clipped_volume).abs() / v0
        };
        // the balance is checked after 10⁴ steps (round-off grows like √steps afterwards)
        for _ in 0..10_000 {
            s.step(f64::INFINITY).unwrap();
        }
        let bal = balance(&s);
        let t_bal = s.time;
        run_to(&mut s, 150.0);
        let h_prev = s.state.h.clone();
        run_to(&mut s, 151.0);
        let drift = (0..n)
            .filter(|&c| (m.centroid_world(c)[0] - xs).abs() > 1.0)
            .map(|c| (s.state.h[c] - h_prev[c]).abs())
            .fold(0.0, f64::max);
        let cmax = (0..n)
            .max_by(|&a, &b| {
                (s.state.h[a] - h_prev[a])
                    .abs()
                    .partial_cmp(&(s.state.h[b] - h_prev[b]).abs())
                    .unwrap()
            })
            .unwrap();
        let drift_l1 = l1(&m, |c| s.state.h[c] - h_prev[c]);
        println!(
            "largest change over the last second at x = {:.3} (L1 {drift_l1:.2e})",
            m.centroid_world(cmax)[0]
        );
        let bal_end = balance(&s);
        let mut err = 0.0;
        let mut area = 0.0;
        let mut qerr: f64 = 0.0;
        let mut ql1 = 0.0;
        for c in 0..n {
            let x = m.centroid_world(c)[0];
            if (x - xs).abs() > 1.0 {
                err += m.cell_area[c] * (s.state.h[c] - ex.depth(x)).abs();
                area += m.cell_area[c];
                qerr = qerr.max((s.state.hu[c] - 0.18).abs() / 0.18);
                ql1 += m.cell_area[c] * (s.state.hu[c] - 0.18).abs() / 0.18;
            }
        }
        let e = err / area;
        let ql1 = ql1 / area;
        // computed jump position: where h crosses the mean of the two conjugate depths
        let hmid = 0.5 * (ex.depth(xs - 0.01) + ex.depth(xs + 0.01));
        let mut xj = f64::NAN;
        let mut cells: Vec<(f64, f64)> = (0..n)
            .map(|c| (m.centroid_world(c)[0], s.state.h[c]))
            .filter(|(x, _)| *x > 10.5 && *x < 15.0)
            .collect();
        cells.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
        let mut avg: Vec<(f64, f64)> = Vec::new();
        for ch in cells.chunks(20) {
            avg.push((
                ch.iter().map(|p| p.0).sum::<f64>() / ch.len() as f64,
                ch.iter().map(|p| p.1).sum::<f64>() / ch.len() as f64,
            ));
        }
        for w in avg.windows(2) {
            if w[0].1 < hmid && w[1].1 >= hmid {
                xj = w[0].0 + (hmid - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0);
                break;
            }
        }
        println!(
            "{order:?}: {n} cells, {} steps to t = {} s: L1(h) off the jump = {e:.3e} m, L1 |hu − q|/q = {ql1:.3e} (max {qerr:.3e}), jump at {xj:.3} m (exact {xs:.3}), max |Δh| off the jump over the last second {drift:.1e} m, volume balance {bal:.1e} after 10⁴ steps (t = {t_bal:.1} s), {bal_end:.1e} at the end",
            s.steps, s.time
        );
        assert!(bal < 1e-12, "volume balance {bal:e}");
        assert!(e < 5e-3, "L1 depth error {e:e}");
        assert!((xj - xs).abs() < 0.5, "jump at {xj}, exact {xs}");
        assert!(ql1 < 0.01, "discharge error {ql1}");
        assert!(
            drift_l1 < 1e-4,
            "not steady: L1(Δh) = {drift_l1} m over the last second"
        );
    }
}
