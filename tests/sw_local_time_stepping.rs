//! Local time stepping of the first-order shallow-water scheme (`time_levels > 1`,
//! src/solver/shallow_water/lts.rs) against the global step it accelerates.
//!
//! Meshes: a channel [0, 100] × [0, 4] m whose columns are graded along x, spacing ratio 8
//! between the dam (x = 50 m, finest) and the ends: `dx/dξ ∝ 1 + 7 (2ξ − 1)²`. The waves of
//! the dam breaks cross several level interfaces.
//!
//! What is checked, with the tolerance of each:
//! - a cycle of one level is the global forward-Euler step bit for bit (the LTS code path
//!   with `dt_max` below the stable step);
//! - volume is conserved to 1e-13 relative over a Ritter dam break (wet/dry front) with
//!   four levels in use, and depths stay ≥ 0;
//! - the lake at rest over a bed with emerged bumps (shorelines) is kept to round-off:
//!   |η − η₀| ≤ 1e-12 m and |hu|, |hv| ≤ 1e-12 m²/s after 200 cycles;
//! - Stoker's dam break (h_r/h_l = 0.1) on three graded meshes: the L1 depth error of LTS
//!   with 2, 3, 4 levels is within 10 % of the global step's on every mesh, falls at every
//!   refinement with an observed order ≥ 0.5 on the finest pair (the global scheme's own
//!   test), and the cell-updates are at most 60 % of the global scheme's with 4 levels;
//! - Thacker's oscillation (moving shoreline) on the shipped meshes: L1 within 10 % of the
//!   global step's;
//! - serial and rayon results are bitwise identical, and a run restarted from its evolving
//!   fields alone (a checkpoint) is bitwise the uninterrupted one;
//! - a cycle that cannot be made valid ends in an error naming the cell, state restored.
mod common;
use common::*;
use lahar::exact::riemann::dam_break;
use lahar::mesh::Mesh;
use lahar::solver::{Order, SchemeOptions};

const G: f64 = 9.81;

fn opts(levels: u32, parallel: bool) -> SchemeOptions {
    SchemeOptions {
        order: Order::First,
        time_levels: levels,
        parallel,
        ..Default::default()
    }
}

#[test]
fn one_level_cycles_are_the_global_step_bitwise() {
    let m = graded_channel(100, 4);
    let mut g = dam_break_solver(&m, 0.1, opts(1, false));
    let mut l = dam_break_solver(&m, 0.1, opts(4, false));
    // a dt_max below the stable step forces one level per cycle
    for _ in 0..50 {
        let a = g.step(1e-3).unwrap();
        let b = l.step(1e-3).unwrap();
        assert_eq!(a.to_bits(), b.to_bits());
    }
    assert_eq!(
        g.state, l.state,
        "one-level LTS differs from the global step"
    );
    assert_eq!(l.lts_counters.cells_per_level[1], 0);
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
        "Ritter, {} cells: {} cycles, {} substeps, cells per level {:?}, cell-updates {:.3} of global, {} rejected, volume drift {dv:.2e}",
        m.n_cells(),
        c.cycles,
        c.substeps,
        &c.cells_per_level[..4],
        c.cell_updates as f64 / c.global_cell_updates as f64,
        c.rejected_cycles
    );
    assert!(dv < 1e-13, "volume drift {dv:e}");
    assert!(s.state.h.iter().all(|&h| h >= 0.0));
    for k in 0..4 {
        assert!(c.cells_per_level[k] > 0, "level {k} never used: {c:?}");
    }
    // the dry bed ahead of the front must have been reached
    let e = l1(&m, |c| {
        let x = m.centroid_world(c)[0];
        s.state.h[c] - dam_break(1.0, 0.0, G, 50.0, x, 6.0).h
    });
    println!("Ritter L1(h) = {e:.4e} m");
    assert!(e < 2e-2, "Ritter L1 {e:e}");
}

#[test]
fn lake_at_rest_with_shorelines_is_kept() {
    let (worst, worst_q, levels) = lake_at_rest_on_graded_channel(opts(4, true));
    assert!(levels[1] > 0 && levels[3] > 0, "{levels:?}");
    assert!(worst <= 1e-12 && worst_q <= 1e-12);
}

/// L1 depth error of Stoker at t = 6 s and the work ratio.
fn stoker(m: &Mesh, levels: u32) -> (f64, f64) {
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
        "Stoker, {} cells, {levels} level(s): L1(h) = {e:.4e} m, {} steps/cycles, cell-updates {work:.3} of global, {} rejected",
        m.n_cells(),
        s.steps,
        s.rejected_steps
    );
    (e, work)
}

#[test]
fn stoker_error_and_order_match_the_global_step() {
    let meshes: Vec<Mesh> = [(100, 4), (200, 8), (400, 16)]
        .iter()
        .map(|&(nx, ny)| graded_channel(nx, ny))
        .collect();
    let global: Vec<f64> = meshes.iter().map(|m| stoker(m, 1).0).collect();
    for levels in [2, 3, 4] {
        let mut errs = Vec::new();
        for (m, &eg) in meshes.iter().zip(&global) {
            let (e, work) = stoker(m, levels);
            assert!(
                e <= 1.1 * eg,
                "{levels} levels, {} cells: L1 {e:e} against global {eg:e}",
                m.n_cells()
            );
            if levels == 4 {
                assert!(work <= 0.6, "4 levels: cell-updates {work} of global");
            }
            errs.push(e);
        }
        let o = orders(&errs);
        println!("{levels} levels: observed orders {o:.3?}");
        for w in errs.windows(2) {
            assert!(w[1] < w[0], "L1 error did not decrease: {errs:?}");
        }
        assert!(o[o.len() - 1] > 0.5, "observed order {o:?}");
    }
}

#[test]
fn thacker_shoreline_matches_the_global_step() {
    thacker_lts_against_global(|levels| opts(levels, true));
}

#[test]
fn serial_and_parallel_are_bitwise_equal() {
    // 12 800 cells: the lists of the lower levels are long enough to run in parallel
    let m = graded_channel(400, 16);
    let mut a = dam_break_solver(&m, 0.0, opts(4, false));
    let mut b = dam_break_solver(&m, 0.0, opts(4, true));
    run_to(&mut a, 2.0);
    run_to(&mut b, 2.0);
    assert_eq!(a.steps, b.steps);
    assert_eq!(a.state, b.state);
    assert_eq!(a.lts_counters, b.lts_counters);
    assert_eq!(a.clipped_volume.to_bits(), b.clipped_volume.to_bits());
}

/// A run continued in a fresh solver from the evolving fields alone (what a checkpoint
/// stores) is bitwise the uninterrupted run: no LTS state survives a cycle.
#[test]
fn restart_from_the_state_alone_is_bitwise() {
    let m = graded_channel(200, 8);
    let t_end = 3.0;
    let mut a = dam_break_solver(&m, 0.0, opts(4, true));
    for _ in 0..60 {
        a.step(t_end - a.time).unwrap();
    }
    let mut b = dam_break_solver(&m, 0.0, opts(4, true));
    for _ in 0..25 {
        b.step(t_end - b.time).unwrap();
    }
    let mut c = dam_break_solver(&m, 0.0, opts(4, true));
    c.state = b.state.clone();
    c.time = b.time;
    c.steps = b.steps;
    c.boundary_inflow = b.boundary_inflow.clone();
    c.clipped_volume = b.clipped_volume;
    c.rejected_steps = b.rejected_steps;
    for _ in 25..60 {
        c.step(t_end - c.time).unwrap();
    }
    assert_eq!(a.time.to_bits(), c.time.to_bits());
    assert_eq!(a.state, c.state);
}

/// A cycle that cannot be made valid (a non-finite discharge) ends in a clear error naming a
/// cell and its values, after the retries, and leaves the state at the start of the cycle.
#[test]
fn a_hopeless_cycle_is_a_clear_error() {
    let m = graded_channel(100, 4);
    let mut s = dam_break_solver(&m, 0.1, opts(4, false));
    s.state.hu[7] = f64::NAN;
    let before = s.state.clone();
    let e = s.step(1.0).unwrap_err().to_string();
    println!("{e}");
    assert!(
        e.contains("non-finite") && e.contains("local-time-stepping"),
        "{e}"
    );
    assert!(e.starts_with("cell "), "{e}");
    for c in 0..m.n_cells() {
        assert_eq!(s.state.h[c].to_bits(), before.h[c].to_bits());
    }
    assert!(s.rejected_steps > 0);
}
