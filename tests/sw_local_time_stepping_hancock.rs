//! Local time stepping of MUSCL–Hancock (`order = 2`, `stepping = "hancock"`,
//! `time_levels > 1`; the local space-time predictor of src/solver/shallow_water/lts.rs)
//! against the global Hancock step. Run in release mode:
//! `cargo test --release --test sw_local_time_stepping_hancock -- --nocapture`.
//!
//! Meshes: the graded channel of tests/sw_local_time_stepping.rs ([0, 100] × [0, 4] m,
//! spacing ratio 8 between the dam at x = 50 m and the ends), the shipped Thacker and bump
//! meshes.
//!
//! What is checked, with the tolerance of each:
//! - a cycle of one level (`dt_max` below the stable step) is the global Hancock step bit
//!   for bit: the dt, the state and the predictor fallbacks (Stoker and Ritter starts);
//! - the lake at rest over a bed with emerged bumps (shorelines), with ≥ 3 levels in use:
//!   |η − η₀| ≤ 1e-12 m and |hu|, |hv| ≤ 1e-12 m²/s after 200 cycles;
//! - volume conserved to 1e-13 relative over a Ritter dam break (walls, wet/dry front,
//!   four levels in use), depths ≥ 0;
//! - Stoker's dam break (h_r/h_l = 0.1) on three graded meshes: the L1 depth error with 2,
//!   3, 4 levels is within 10 % of the global Hancock step's on every mesh, falls at every
//!   refinement with an observed order ≥ 0.5 on the finest pair;
//! - Thacker's oscillation (moving shoreline) on the shipped meshes: L1 within 10 % of the
//!   global Hancock step's;
//! - the transcritical bump (tests/sw_hancock.rs): L1 depth error off the jump within 10 %
//!   of the global Hancock step's, volume balance 1e-12;
//! - serial and rayon results are bitwise identical.
mod common;
use common::*;
use lahar::boundary::{BoundaryCondition, TimeSeries};
use lahar::exact::bump::{BumpCase, BumpSolution};
use lahar::exact::riemann::dam_break;
use lahar::mesh::Mesh;
use lahar::solver::{
    Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};

const G: f64 = 9.81;

fn opts(levels: u32, parallel: bool) -> SchemeOptions {
    SchemeOptions {
        order: Order::Second,
        stepping: Stepping::Hancock,
        time_levels: levels,
        parallel,
        ..Default::default()
    }
}

#[test]
fn one_level_cycles_are_the_global_hancock_step_bitwise() {
    let m = graded_channel(100, 4);
    for h_r in [0.1, 0.0] {
        let mut g = dam_break_solver(&m, h_r, opts(1, false));
        let mut l = dam_break_solver(&m, h_r, opts(4, false));
        // a dt_max below the stable step forces one level per cycle
        for _ in 0..100 {
            let a = g.step(1e-3).unwrap();
            let b = l.step(1e-3).unwrap();
            assert_eq!(a.to_bits(), b.to_bits());
        }
        assert_eq!(
            g.state, l.state,
            "h_r = {h_r}: one-level LTS differs from the global Hancock step"
        );
        assert_eq!(g.predictor_fallbacks, l.predictor_fallbacks);
        assert_eq!(l.lts_counters.cells_per_level[1], 0);
        println!(
            "h_r = {h_r}: 100 one-level cycles = 100 global steps bitwise, {} fallbacks",
            l.predictor_fallbacks
        );
    }
}

#[test]
fn lake_at_rest_with_shorelines_is_kept() {
    let (worst, worst_q, levels) = lake_at_rest_on_graded_channel(opts(4, true));
    let in_use = levels.iter().filter(|&&k| k > 0).count();
    assert!(in_use >= 3, "{in_use} levels in use: {levels:?}");
    assert!(worst <= 1e-12 && worst_q <= 1e-12);
}

#[test]
fn ritter_conserves_volume_with_four_levels() {
    let m = graded_channel(200, 8);
    let mut s = dam_break_solver(&m, 0.0, opts(4, true));
    let v0 = s.volume();
    run_to(&mut s, 6.0);
    let dv = (s.volume() - v0).abs() / v0;
    let c = s.lts_counters;
    println!(
        "Ritter, {} cells: {} cycles, {} substeps, cells per level {:?}, cell-updates {:.3} of global, {} rejected, {} fallbacks, volume drift {dv:.2e}",
        m.n_cells(),
        c.cycles,
        c.substeps,
        &c.cells_per_level[..4],
        c.cell_updates as f64 / c.global_cell_updates as f64,
        c.rejected_cycles,
        s.predictor_fallbacks
    );
    assert!(dv < 1e-13, "volume drift {dv:e}");
    assert!(s.state.h.iter().all(|&h| h >= 0.0));
    for k in 0..4 {
        assert!(c.cells_per_level[k] > 0, "level {k} never used: {c:?}");
    }
    let e = l1(&m, |c| {
        let x = m.centroid_world(c)[0];
        s.state.h[c] - dam_break(1.0, 0.0, G, 50.0, x, 6.0).h
    });
    println!("Ritter L1(h) = {e:.4e} m");
    assert!(e < 2e-2, "Ritter L1 {e:e}");
}

/// L1 depth error of Stoker at t = 6 s.
fn stoker(m: &Mesh, levels: u32) -> f64 {
    let mut s = dam_break_solver(m, 0.1, opts(levels, true));
    let v0 = s.volume();
    run_to(&mut s, 6.0);
    let dv = (s.volume() - v0).abs() / v0;
    assert!(dv < 1e-13, "volume drift {dv:e}");
    let e = l1(m, |c| {
        let x = m.centroid_world(c)[0];
        s.state.h[c] - dam_break(1.0, 0.1, G, 50.0, x, 6.0).h
    });
    let c = s.lts_counters;
    let work = if levels > 1 {
        c.cell_updates as f64 / c.global_cell_updates as f64
    } else {
        1.0
    };
    println!(
        "Stoker, {} cells, {levels} level(s): L1(h) = {e:.4e} m, {} steps/cycles, cell-updates {work:.3} of global, {} rejected, {} fallbacks",
        m.n_cells(),
        s.steps,
        s.rejected_steps,
        s.predictor_fallbacks
    );
    e
}

#[test]
fn stoker_error_and_order_match_the_global_hancock_step() {
    let meshes: Vec<Mesh> = [(100, 4), (200, 8), (400, 16)]
        .iter()
        .map(|&(nx, ny)| graded_channel(nx, ny))
        .collect();
    let global: Vec<f64> = meshes.iter().map(|m| stoker(m, 1)).collect();
    for levels in [2, 3, 4] {
        let mut errs = Vec::new();
        for (m, &eg) in meshes.iter().zip(&global) {
            let e = stoker(m, levels);
            assert!(
                e <= 1.1 * eg,
                "{levels} levels, {} cells: L1 {e:e} against global {eg:e}",
                m.n_cells()
            );
            errs.push(e);
        }
        let o = orders(&errs);
        println!("{levels} levels: observed orders {o:.3?}");
        for w in errs.windows(2) {
            assert!(w[1] < w[0], "L1 error did not decrease: {errs:?}");
        }
        assert!(o[o.len() - 1] >= 0.5, "observed order {o:?}");
    }
}

#[test]
fn thacker_shoreline_matches_the_global_hancock_step() {
    thacker_lts_against_global(|levels| opts(levels, true));
}

/// The transcritical bump of tests/sw_hancock.rs at t = 150 s: L1 depth error off the jump
/// and the volume balance (volume change against the boundary inflow).
fn bump(name: &str, levels: u32) -> (f64, f64) {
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
    let bcs = m
        .boundary_tags
        .iter()
        .map(|t| match t.as_str() {
            "inflow" => BoundaryCondition::Inflow(TimeSeries::constant(0.18)),
            "outflow" => BoundaryCondition::Stage(TimeSeries::constant(0.33)),
            _ => BoundaryCondition::Wall,
        })
        .collect();
    let mut s = ShallowWaterSolver::new(
        &m,
        StaticFields {
            bed,
            friction: Friction::None,
        },
        bcs,
        SchemeOptions {
            cfl: 0.9,
            ..opts(levels, true)
        },
        st,
    );
    let v0 = s.volume();
    run_to(&mut s, 150.0);
    let inflow: f64 = s.boundary_inflow.iter().sum();
    let bal = (s.volume() - v0 - inflow - s.clipped_volume).abs() / v0;
    let (mut err, mut area) = (0.0, 0.0);
    for c in 0..n {
        let x = m.centroid_world(c)[0];
        if (x - xs).abs() > 1.0 {
            err += m.cell_area[c] * (s.state.h[c] - ex.depth(x)).abs();
            area += m.cell_area[c];
        }
    }
    let e = err / area;
    let c = s.lts_counters;
    println!(
        "bump {name}, {levels} level(s): {n} cells, {} steps/cycles ({} rejected, {} fallbacks), cells per level {:?}, L1(h) off the jump = {e:.4e} m, balance {bal:.1e}",
        s.steps,
        s.rejected_steps,
        s.predictor_fallbacks,
        &c.cells_per_level[..4]
    );
    (e, bal)
}

#[test]
fn bump_matches_the_global_hancock_step() {
    let (eg, bg) = bump("bump_0.2.msh", 1);
    let (el, bl) = bump("bump_0.2.msh", 4);
    assert!(bg < 1e-12 && bl < 1e-12, "balance {bg:e}, {bl:e}");
    assert!(el <= 1.1 * eg, "L1 {el:e} against global {eg:e}");
}

#[test]
fn serial_and_parallel_are_bitwise_equal() {
    let m = graded_channel(200, 8);
    let mut a = dam_break_solver(&m, 0.0, opts(4, false));
    let mut b = dam_break_solver(&m, 0.0, opts(4, true));
    run_to(&mut a, 2.0);
    run_to(&mut b, 2.0);
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.state, b.state);
    assert_eq!(a.lts_counters, b.lts_counters);
    assert_eq!(a.predictor_fallbacks, b.predictor_fallbacks);
    assert_eq!(a.clipped_volume.to_bits(), b.clipped_volume.to_bits());
}
