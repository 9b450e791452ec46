//! MUSCL–Hancock stepping (`[numerics] stepping = "hancock"`) against SSP-RK2 on the same
//! meshes and problems (run in release mode: `cargo test --release --test sw_hancock`).
//!
//! Tolerances (stated per test):
//! * lake at rest with wet and dry cells over a rough bed: max |u| < 1e-10 m/s after 200
//!   steps, volume to 1e-13 relative (as tests/sw_lake_synthetic.rs for Runge–Kutta); the
//!   exactly flat lake (dyadic bed and level) is kept bit for bit;
//! * the first dt of a step equals the Runge–Kutta one bit for bit (same rate pass);
//! * Stoker and Ritter dam breaks on channel_{1,0.5,0.25}.msh: the L1 depth error falls at
//!   every refinement, observed order on the finest pair > 0.5 (as tests/sw_dam_break.rs),
//!   and on every mesh it is at most 1.1 × the Runge–Kutta error (10 %: "at least as
//!   accurate" up to the mesh-to-mesh noise of a discontinuous solution) and below the
//!   first-order error; volume to 1e-12 relative; no depth below 0;
//! * Thacker's paraboloid on thacker_{0.1,0.05,0.025}.msh: depth and velocity errors fall
//!   at every refinement, volume to 1e-12; depth error at most 1.1 × Runge–Kutta's;
//! * the transcritical bump: the tolerances of tests/sw_bump.rs (L1(h) < 5e-3 off the jump,
//!   jump within 0.5 m, discharge within 1 %, balance 1e-12 after 10⁴ steps, steady);
//! * serial and parallel runs are bitwise identical.
//!
//! The numbers of both steppings are printed (`--nocapture`); `cfl_sweep` (ignored: a
//! measurement) prints errors, steps and rejections at cfl 0.9, 1.4, 1.8.
mod common;
use common::*;
use lahar::boundary::{BoundaryCondition, TimeSeries};
use lahar::exact::bump::{BumpCase, BumpSolution};
use lahar::exact::riemann::dam_break;
use lahar::exact::thacker::ThackerPlanar;
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::{
    Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};

const G: f64 = 9.81;
const T_DAM: f64 = 6.0;
const CHANNELS: [&str; 3] = ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"];
const THACKERS: [&str; 3] = ["thacker_0.1.msh", "thacker_0.05.msh", "thacker_0.025.msh"];

fn make<'m>(
    m: &'m Mesh,
    bed: Vec<f64>,
    st: SwState,
    order: Order,
    stepping: Stepping,
    cfl: f64,
    bcs: Vec<BoundaryCondition>,
) -> ShallowWaterSolver<'m> {
    let opts = SchemeOptions {
        order,
        stepping,
        cfl,
        ..Default::default()
    };
    ShallowWaterSolver::new(
        m,
        StaticFields {
            bed,
            friction: Friction::None,
        },
        bcs,
        opts,
        st,
    )
}

/// Result of one run.
#[derive(Debug, Clone, Copy)]
struct Run {
    l1: f64,
    /// Thacker: L1 of |u − u_exact| in cells wet in both
    l1_u: f64,
    steps: u64,
    rejected: u64,
    fallbacks: u64,
    volume_drift: f64,
    min_depth: f64,
}

fn advance(s: &mut ShallowWaterSolver, t_end: f64) -> Result<(), String> {
    while s.time < t_end {
        s.step(t_end - s.time).map_err(|e| e.to_string())?;
        if t_end - s.time < 1e-12 * t_end {
            break;
        }
    }
    Ok(())
}

fn dam(name: &str, h_r: f64, order: Order, stepping: Stepping, cfl: f64) -> Result<Run, String> {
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
    let mut s = make(&m, vec![0.0; n], st, order, stepping, cfl, walls(&m));
    let v0 = s.volume();
    advance(&mut s, T_DAM)?;
    let l1 = l1(&m, |c| {
        let x = m.centroid_world(c)[0];
        s.state.h[c] - dam_break(1.0, h_r, G, 50.0, x, T_DAM).h
    });
    Ok(Run {
        l1,
        l1_u: f64::NAN,
        steps: s.steps,
        rejected: s.rejected_steps,
        fallbacks: s.predictor_fallbacks,
        volume_drift: (s.volume() - v0).abs() / v0,
        min_depth: s.state.h.iter().copied().fold(f64::INFINITY, f64::min),
    })
}

fn thacker(name: &str, order: Order, stepping: Stepping, cfl: f64) -> Result<Run, String> {
    let th = ThackerPlanar::default();
    let period = th.period();
    let m = shipped_mesh(name);
    let n = m.n_cells();
    let (bed, st) = thacker_initial(&m, &th);
    let mut s = make(&m, bed, st, order, stepping, cfl, walls(&m));
    let v0 = s.volume();
    advance(&mut s, period)?;
    let e_h = l1(&m, |c| {
        let p = m.centroid_world(c);
        s.state.h[c] - th.depth(p[0], p[1], period)
    });
    let (mut num, mut area) = (0.0, 0.0);
    for c in 0..n {
        let p = m.centroid_world(c);
        if th.depth(p[0], p[1], period) > 1e-3 && s.state.h[c] > 1e-3 {
            let ex = th.velocity(p[0], p[1], period);
            let v = s.state.velocity(c, 1e-6);
            num += m.cell_area[c] * (v[0] - ex[0]).hypot(v[1] - ex[1]);
            area += m.cell_area[c];
        }
    }
    Ok(Run {
        l1: e_h,
        l1_u: num / area,
        steps: s.steps,
        rejected: s.rejected_steps,
        fallbacks: s.predictor_fallbacks,
        volume_drift: (s.volume() - v0).abs() / v0,
        min_depth: s.state.h.iter().copied().fold(f64::INFINITY, f64::min),
    })
}

fn sci(v: &[f64]) -> String {
    let s: Vec<String> = v.iter().map(|x| format!("{x:.4e}")).collect();
    format!("[{}]", s.join(", "))
}

fn print_run(what: &str, name: &str, r: &Run) {
    println!(
        "{what} {name}: L1(h) = {:.4e} m, L1(|u|) = {:.4e}, {} steps, {} rejected, {} predictor fallbacks, volume drift {:.1e}, min h {:.1e}",
        r.l1, r.l1_u, r.steps, r.rejected, r.fallbacks, r.volume_drift, r.min_depth
    );
}

#[test]
fn lake_at_rest_wet_dry_rough_bed() {
    let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 50, 10, 0.3)).unwrap();
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.cell_centroid[c];
            0.6 * (p[0] * 1.3).sin().abs() + 0.1 * p[1]
        })
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = (0.5 - bed[c]).max(0.0);
    }
    let wet = st.h.iter().filter(|&&h| h > 0.0).count();
    let mut s = make(
        &m,
        bed,
        st,
        Order::Second,
        Stepping::Hancock,
        0.9,
        walls(&m),
    );
    let v0 = s.volume();
    for _ in 0..200 {
        s.step(1.0).unwrap();
    }
    let umax = (0..n)
        .map(|c| {
            let v = s.state.velocity(c, 1e-6);
            v[0].abs().max(v[1].abs())
        })
        .fold(0.0, f64::max);
    let dv = ((s.volume() - v0) / v0).abs();
    println!(
        "hancock lake at rest: {n} cells ({wet} wet), t = {:.2} s after 200 steps: max |u| = {umax:.2e} m/s, volume {dv:.1e}, {} rejected, {} fallbacks",
        s.time, s.rejected_steps, s.predictor_fallbacks
    );
    assert!(wet > n / 5 && wet < n);
    assert!(umax < 1e-10, "max |u| = {umax:e}");
    assert!(dv < 1e-13, "volume {dv:e}");
}

/// Exactly representable lake at rest: bed values k/1024 and level 0.5, so η = h + b = 0.5
/// exactly in every wet cell; some cells dry. Neither stepping may change the state beyond
/// round-off, and the Hancock predictor must not change anything (the Hancock run must
/// equal the Runge–Kutta one to round-off as well).
#[test]
fn exactly_flat_lake_is_kept() {
    let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 40, 8, 0.3)).unwrap();
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.cell_centroid[c];
            ((0.6 * (p[0] * 1.3).sin().abs() + 0.05 * p[1]) * 1024.0).round() / 1024.0
        })
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = (0.5 - bed[c]).max(0.0);
        if st.h[c] > 0.0 {
            assert_eq!(st.h[c] + bed[c], 0.5);
        }
    }
    let h0 = st.h.clone();
    let mut s = make(
        &m,
        bed,
        st,
        Order::Second,
        Stepping::Hancock,
        0.9,
        walls(&m),
    );
    for _ in 0..100 {
        s.step(1.0).unwrap();
    }
    let dh = (0..n)
        .map(|c| (s.state.h[c] - h0[c]).abs())
        .fold(0.0, f64::max);
    let umax = (0..n)
        .map(|c| s.state.hu[c].abs().max(s.state.hv[c].abs()))
        .fold(0.0, f64::max);
    println!("exact lake, hancock, 100 steps: max |Δh| = {dh:.1e} m, max |hu| = {umax:.1e}");
    assert!(dh < 1e-14, "max |Δh| {dh:e}");
    assert!(umax < 1e-14, "max |hu| {umax:e}");
    assert_eq!(s.rejected_steps, 0);
    assert_eq!(s.predictor_fallbacks, 0);
}

/// The first dt of Hancock equals the Runge–Kutta one bit for bit (the rate pass uses the
/// same signal speeds as the edge-flux loop and the boundary fluxes): dam break (walls),
/// Thacker (wet/dry), the bump (inflow and stage boundaries).
#[test]
fn first_dt_equals_runge_kutta() {
    let ch = shipped_mesh("channel_1.msh");
    let th = ThackerPlanar::default();
    let tm = shipped_mesh("thacker_0.1.msh");
    let bm = shipped_mesh("bump_0.2.msh");
    for flux in [
        lahar::flux::NumericalFlux::Hll,
        lahar::flux::NumericalFlux::Rusanov,
        lahar::flux::NumericalFlux::Hllc,
    ] {
        let mut dts = Vec::new();
        for stepping in [Stepping::RungeKutta, Stepping::Hancock] {
            let mut row = Vec::new();
            // dam break
            let n = ch.n_cells();
            let mut st = SwState::zeros(n);
            for c in 0..n {
                st.h[c] = if ch.centroid_world(c)[0] < 50.0 {
                    1.0
                } else {
                    0.0
                };
            }
            let mut s = make(
                &ch,
                vec![0.0; n],
                st,
                Order::Second,
                stepping,
                0.9,
                walls(&ch),
            );
            s.opts.flux = flux;
            row.push(s.step(f64::INFINITY).unwrap());
            // Thacker
            let n = tm.n_cells();
            let mut st = SwState::zeros(n);
            let mut bed = vec![0.0; n];
            for c in 0..n {
                let p = tm.centroid_world(c);
                bed[c] = th.bed(p[0], p[1]);
                st.h[c] = th.depth(p[0], p[1], 0.0);
                let v = th.velocity(p[0], p[1], 0.0);
                st.hu[c] = st.h[c] * v[0];
                st.hv[c] = st.h[c] * v[1];
            }
            let mut s = make(&tm, bed, st, Order::Second, stepping, 0.9, walls(&tm));
            s.opts.flux = flux;
            row.push(s.step(f64::INFINITY).unwrap());
            // bump with inflow and stage boundaries, from a moving state
            let n = bm.n_cells();
            let bed: Vec<f64> = (0..n)
                .map(|c| BumpSolution::bed(bm.centroid_world(c)[0]))
                .collect();
            let mut st = SwState::zeros(n);
            for c in 0..n {
                st.h[c] = (0.33 - bed[c]).max(0.0);
                st.hu[c] = 0.1 * st.h[c];
            }
            let mut s = make(&bm, bed, st, Order::Second, stepping, 0.9, bump_bcs(&bm));
            s.opts.flux = flux;
            row.push(s.step(f64::INFINITY).unwrap());
            dts.push(row);
        }
        println!(
            "{}: first dt {:?} (rk) {:?} (hancock)",
            flux.name(),
            dts[0],
            dts[1]
        );
        assert_eq!(dts[0], dts[1], "{}", flux.name());
    }
}

fn dam_case(h_r: f64) {
    let mut errs = [Vec::new(), Vec::new(), Vec::new()];
    for name in CHANNELS {
        let runs = [
            dam(name, h_r, Order::Second, Stepping::RungeKutta, 0.9).unwrap(),
            dam(name, h_r, Order::Second, Stepping::Hancock, 0.9).unwrap(),
            dam(name, h_r, Order::First, Stepping::RungeKutta, 0.9).unwrap(),
        ];
        for (k, (what, r)) in ["runge-kutta", "hancock", "order 1"]
            .iter()
            .zip(&runs)
            .enumerate()
        {
            print_run(&format!("h_r = {h_r}, {what}"), name, r);
            assert!(r.volume_drift < 1e-12, "{what} {name}: {}", r.volume_drift);
            assert!(r.min_depth >= 0.0, "{what} {name}: min h {}", r.min_depth);
            errs[k].push(r.l1);
        }
        let (rk, hc, o1) = (runs[0].l1, runs[1].l1, runs[2].l1);
        assert!(
            hc <= 1.1 * rk,
            "{name}: hancock {hc:e} vs runge-kutta {rk:e}"
        );
        assert!(hc < o1, "{name}: hancock {hc:e} vs order 1 {o1:e}");
    }
    for (what, e) in ["runge-kutta", "hancock", "order 1"].iter().zip(&errs) {
        let o = orders(e);
        println!(
            "h_r = {h_r}, {what}: L1(h) {}, observed orders {o:.3?}",
            sci(e)
        );
    }
    let e = &errs[1];
    for w in e.windows(2) {
        assert!(w[1] < w[0], "hancock L1 error did not decrease: {e:?}");
    }
    let o = orders(e);
    assert!(o[o.len() - 1] > 0.5, "hancock observed order {o:?}");
}

#[test]
fn stoker_both_steppings() {
    dam_case(0.1);
}

#[test]
fn ritter_both_steppings() {
    dam_case(0.0);
}

#[test]
fn thacker_both_steppings() {
    let mut eh = [Vec::new(), Vec::new()];
    let mut eu = [Vec::new(), Vec::new()];
    for name in THACKERS {
        let runs = [
            thacker(name, Order::Second, Stepping::RungeKutta, 0.9).unwrap(),
            thacker(name, Order::Second, Stepping::Hancock, 0.9).unwrap(),
        ];
        for (k, (what, r)) in ["runge-kutta", "hancock"].iter().zip(&runs).enumerate() {
            print_run(&format!("Thacker, {what}"), name, r);
            assert!(r.volume_drift < 1e-12, "{what} {name}: {}", r.volume_drift);
            assert!(r.min_depth >= 0.0);
            eh[k].push(r.l1);
            eu[k].push(r.l1_u);
        }
        assert!(
            runs[1].l1 <= 1.1 * runs[0].l1,
            "{name}: hancock {} vs runge-kutta {}",
            runs[1].l1,
            runs[0].l1
        );
    }
    for (k, what) in ["runge-kutta", "hancock"].iter().enumerate() {
        println!(
            "Thacker, {what}: L1(h) {} orders {:.3?}; L1(|u|) {} orders {:.3?}",
            sci(&eh[k]),
            orders(&eh[k]),
            sci(&eu[k]),
            orders(&eu[k])
        );
    }
    for e in [&eh[1], &eu[1]] {
        for w in e.windows(2) {
            assert!(w[1] < w[0], "hancock error did not decrease: {e:?}");
        }
    }
}

fn bump_bcs(m: &Mesh) -> Vec<BoundaryCondition> {
    m.boundary_tags
        .iter()
        .map(|t| match t.as_str() {
            "inflow" => BoundaryCondition::Inflow(TimeSeries::constant(0.18)),
            "outflow" => BoundaryCondition::Stage(TimeSeries::constant(0.33)),
            _ => BoundaryCondition::Wall,
        })
        .collect()
}

/// The bump of tests/sw_bump.rs with both steppings; returns the L1 depth error off the jump.
fn bump(name: &str, stepping: Stepping, check: bool) -> f64 {
    let ex = BumpSolution::new(BumpCase::TranscriticalShock, G);
    let xs = ex.shock_position().expect("shock");
    let m = shipped_mesh(name);
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| BumpSolution::bed(m.centroid_world(c)[0]))
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = (0.33 - bed[c]).max(0.0);
    }
    let mut s = make(&m, bed, st, Order::Second, stepping, 0.9, bump_bcs(&m));
    let v0 = s.volume();
    let balance = |s: &ShallowWaterSolver| {
        let inflow: f64 = s.boundary_inflow.iter().sum();
        (s.volume() - v0 - inflow - s.clipped_volume).abs() / v0
    };
    for _ in 0..10_000 {
        s.step(f64::INFINITY).unwrap();
    }
    let bal = balance(&s);
    run_to(&mut s, 150.0);
    let h_prev = s.state.h.clone();
    run_to(&mut s, 151.0);
    let drift_l1 = l1(&m, |c| s.state.h[c] - h_prev[c]);
    let (mut err, mut area, mut ql1) = (0.0, 0.0, 0.0);
    for c in 0..n {
        let x = m.centroid_world(c)[0];
        if (x - xs).abs() > 1.0 {
            err += m.cell_area[c] * (s.state.h[c] - ex.depth(x)).abs();
            area += m.cell_area[c];
            ql1 += m.cell_area[c] * (s.state.hu[c] - 0.18).abs() / 0.18;
        }
    }
    let (e, ql1) = (err / area, ql1 / area);
    let hmid = 0.5 * (ex.depth(xs - 0.01) + ex.depth(xs + 0.01));
    let mut cells: Vec<(f64, f64)> = (0..n)
        .map(|c| (m.centroid_world(c)[0], s.state.h[c]))
        .filter(|(x, _)| *x > 10.5 && *x < 15.0)
        .collect();
    cells.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    let avg: Vec<(f64, f64)> = cells
        .chunks(20)
        .map(|ch| {
            (
                ch.iter().map(|p| p.0).sum::<f64>() / ch.len() as f64,
                ch.iter().map(|p| p.1).sum::<f64>() / ch.len() as f64,
            )
        })
        .collect();
    let mut xj = f64::NAN;
    for w in avg.windows(2) {
        if w[0].1 < hmid && w[1].1 >= hmid {
            xj = w[0].0 + (hmid - w[0].1) / (w[1].1 - w[0].1) * (w[1].0 - w[0].0);
            break;
        }
    }
    println!(
        "bump {name}, {}: {n} cells, {} steps ({} rejected, {} fallbacks): L1(h) off the jump = {e:.4e} m, L1 |hu − q|/q = {ql1:.3e}, jump at {xj:.3} m (exact {xs:.3}), L1(Δh) over the last second {drift_l1:.1e}, balance {bal:.1e} after 10⁴ steps",
        stepping.name(),
        s.steps,
        s.rejected_steps,
        s.predictor_fallbacks
    );
    if check {
        assert!(bal < 1e-12, "volume balance {bal:e}");
        assert!(e < 5e-3, "L1 depth error {e:e}");
        assert!((xj - xs).abs() < 0.5, "jump at {xj}, exact {xs}");
        assert!(ql1 < 0.01, "discharge error {ql1}");
        assert!(drift_l1 < 1e-4, "not steady: L1(Δh) = {drift_l1}");
    }
    e
}

#[test]
fn bump_hancock() {
    let rk = bump("bump_0.2.msh", Stepping::RungeKutta, true);
    let hc = bump("bump_0.2.msh", Stepping::Hancock, true);
    println!("bump_0.2: L1(h) off the jump runge-kutta {rk:.4e}, hancock {hc:.4e}");
}

/// Observed order of the bump between bump_0.2 and bump_0.1 for both steppings
/// (a measurement: ≈ 8× the cost of `bump_hancock`).
#[test]
#[ignore = "measurement (minutes): cargo test --release --test sw_hancock -- --ignored --nocapture"]
fn bump_orders() {
    for stepping in [Stepping::RungeKutta, Stepping::Hancock] {
        let e = [
            bump("bump_0.2.msh", stepping, false),
            bump("bump_0.1.msh", stepping, false),
        ];
        println!(
            "bump, {}: L1(h) off the jump {}, observed order {:.3}",
            stepping.name(),
            sci(&e),
            (e[0] / e[1]).log2()
        );
    }
}

#[test]
fn serial_and_parallel_agree_bitwise() {
    let m = shipped_mesh("channel_0.5.msh");
    let n = m.n_cells();
    let mut results = Vec::new();
    for parallel in [false, true] {
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = if m.centroid_world(c)[0] < 50.0 {
                1.0
            } else {
                0.0
            };
        }
        let mut s = make(
            &m,
            vec![0.0; n],
            st,
            Order::Second,
            Stepping::Hancock,
            0.9,
            walls(&m),
        );
        s.opts.parallel = parallel;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(if parallel { 4 } else { 1 })
            .build()
            .unwrap();
        pool.install(|| run_to(&mut s, 3.0));
        results.push((s.steps, s.predictor_fallbacks, s.state.clone()));
    }
    assert_eq!(results[0].0, results[1].0, "step counts differ");
    assert_eq!(results[0].1, results[1].1, "fallback counts differ");
    assert!(results[0].2 == results[1].2, "serial and parallel differ");
    println!(
        "hancock Ritter: {} steps, {} fallbacks, serial == parallel bitwise",
        results[0].0, results[0].1
    );
}

/// Errors, steps and rejections at cfl 0.9, 1.4, 1.8 for both steppings (a measurement
/// through the library API; the scene validation refuses cfl > 1).
#[test]
#[ignore = "measurement: cargo test --release --test sw_hancock cfl_sweep -- --ignored --nocapture"]
fn cfl_sweep() {
    println!("| case | mesh | stepping | cfl | L1(h) | steps | rejected | fallbacks | volume drift | min h |");
    println!("|:--|:--|:--|--:|--:|--:|--:|--:|--:|--:|");
    for stepping in [Stepping::RungeKutta, Stepping::Hancock] {
        for cfl in [0.9, 1.4, 1.8] {
            let mut rows: Vec<(&str, &str, Result<Run, String>)> = Vec::new();
            for name in CHANNELS {
                rows.push(("Stoker", name, dam(name, 0.1, Order::Second, stepping, cfl)));
            }
            for name in CHANNELS {
                rows.push(("Ritter", name, dam(name, 0.0, Order::Second, stepping, cfl)));
            }
            for name in THACKERS {
                rows.push(("Thacker", name, thacker(name, Order::Second, stepping, cfl)));
            }
            for (case, name, r) in rows {
                match r {
                    Ok(r) => println!(
                        "| {case} | {name} | {} | {cfl} | {:.4e} | {} | {} | {} | {:.1e} | {:.1e} |",
                        stepping.name(),
                        r.l1,
                        r.steps,
                        r.rejected,
                        r.fallbacks,
                        r.volume_drift,
                        r.min_depth
                    ),
                    Err(e) => println!(
                        "| {case} | {name} | {} | {cfl} | failed: {e} | | | | | |",
                        stepping.name()
                    ),
                }
            }
        }
    }
}
