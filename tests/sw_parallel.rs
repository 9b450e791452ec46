//! The same dam break serially and with all threads gives bitwise identical results
//! (the edge loop writes one record per edge, the cell loop gathers in a fixed order).
mod common;
use common::*;
use lahar::solver::{Order, SwState};

#[test]
fn serial_and_parallel_agree_bitwise() {
    let m = shipped_mesh("channel_0.5.msh");
    let n = m.n_cells();
    for order in [Order::First, Order::Second] {
        let mut results = Vec::new();
        for parallel in [false, true] {
            let mut st = SwState::zeros(n);
            for c in 0..n {
                st.h[c] = if m.centroid_world(c)[0] < 50.0 {
                    1.0
                } else {
                    0.1
                };
            }
            let mut s = solver(&m, vec![0.0; n], st, order, walls(&m));
            s.opts.parallel = parallel;
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(if parallel { 4 } else { 1 })
                .build()
                .unwrap();
            pool.install(|| run_to(&mut s, 3.0));
            results.push((s.steps, s.state.clone()));
        }
        assert_eq!(results[0].0, results[1].0, "{order:?}: step counts differ");
        assert!(
            results[0].1 == results[1].1,
            "{order:?}: serial and parallel states differ"
        );
        println!(
            "{order:?}: {} steps, serial == parallel bitwise",
            results[0].0
        );
    }
}

use lahar::boundary::BoundaryCondition;
use lahar::mesh::Mesh;
use lahar::solver::{Friction, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping};

/// Everything a run leaves that must not depend on the thread count.
#[derive(Debug, PartialEq)]
struct Outcome {
    steps: u64,
    state: SwState,
    boundary_inflow: Vec<u64>,
    clipped_volume: u64,
    rejected_steps: u64,
    predictor_fallbacks: u64,
}

/// Run `cases` (order, stepping, CFL) to `t_end` serially and on 2, 3 and 4 threads and
/// require bitwise equal outcomes; returns the serial outcomes.
fn agree_bitwise(
    m: &Mesh,
    bed: &[f64],
    initial: &SwState,
    bcs: &[BoundaryCondition],
    friction: &Friction,
    t_end: f64,
    cases: &[(Order, Stepping, f64)],
) -> Vec<Outcome> {
    let mut serial = Vec::new();
    for &(order, stepping, cfl) in cases {
        let mut results = Vec::new();
        for threads in [1usize, 2, 3, 4] {
            let opts = SchemeOptions {
                order,
                stepping,
                cfl,
                parallel: threads > 1,
                ..Default::default()
            };
            let statics = StaticFields {
                bed: bed.to_vec(),
                friction: friction.clone(),
            };
            let mut s = ShallowWaterSolver::new(m, statics, bcs.to_vec(), opts, initial.clone());
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| run_to(&mut s, t_end));
            results.push(Outcome {
                steps: s.steps,
                state: s.state.clone(),
                boundary_inflow: s.boundary_inflow.iter().map(|x| x.to_bits()).collect(),
                clipped_volume: s.clipped_volume.to_bits(),
                rejected_steps: s.rejected_steps,
                predictor_fallbacks: s.predictor_fallbacks,
            });
        }
        let r0 = results.remove(0);
        for (k, r) in results.iter().enumerate() {
            let what = format!(
                "{order:?} {stepping:?} CFL {cfl}: serial vs {} threads",
                k + 2
            );
            assert_eq!(r0.steps, r.steps, "{what}: step counts");
            assert!(r0.state == r.state, "{what}: states differ");
            assert_eq!(
                r0.boundary_inflow, r.boundary_inflow,
                "{what}: boundary volumes"
            );
            assert_eq!(
                r0.clipped_volume, r.clipped_volume,
                "{what}: clipped volume"
            );
            assert_eq!(r0.rejected_steps, r.rejected_steps, "{what}: rejections");
            assert_eq!(
                r0.predictor_fallbacks, r.predictor_fallbacks,
                "{what}: fallbacks"
            );
        }
        println!(
            "{order:?} {stepping:?} CFL {cfl}: {} steps, boundary volumes {:?}, clipped {:e} m³, \
             {} rejections, {} fallbacks: serial == 2, 3, 4 threads bitwise",
            r0.steps,
            r0.boundary_inflow
                .iter()
                .map(|&b| f64::from_bits(b))
                .collect::<Vec<_>>(),
            f64::from_bits(r0.clipped_volume),
            r0.rejected_steps,
            r0.predictor_fallbacks
        );
        serial.push(r0);
    }
    serial
}

const ALL_STEPPINGS: [(Order, Stepping); 3] = [
    (Order::First, Stepping::RungeKutta),
    (Order::Second, Stepping::RungeKutta),
    (Order::Second, Stepping::Hancock),
];

/// A flood over a dry, bumpy bed with Manning friction, an open boundary and walls: every
/// stepping (forward Euler, SSP-RK2, MUSCL–Hancock), at CFL 0.9 and 1.9, gives bitwise the
/// same states, step counts, boundary volumes, clipped volume, rejections and predictor
/// fallbacks serially and on 2, 3 and 4 threads (the one-region step of
/// src/solver/par.rs: the split of cells and edges among the threads differs with the count).
#[test]
fn every_stepping_and_thread_count_agree_bitwise_wet_dry_friction() {
    let m = shipped_mesh("channel_0.5.msh");
    let n = m.n_cells();
    let mut bcs = walls(&m);
    bcs[0] = BoundaryCondition::Open;
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.centroid_world(c);
            0.002 * (100.0 - p[0]) + 0.05 * (0.7 * p[0]).sin() * (1.3 * p[1]).cos()
        })
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        if m.centroid_world(c)[0] < 30.0 {
            st.h[c] = 0.8;
            st.hu[c] = 0.1;
        }
    }
    let cases: Vec<_> = [0.9, 1.9]
        .iter()
        .flat_map(|&cfl| ALL_STEPPINGS.map(|(o, s)| (o, s, cfl)))
        .collect();
    let out = agree_bitwise(
        &m,
        &bed,
        &st,
        &bcs,
        &Friction::Manning(vec![0.03; n]),
        4.0,
        &cases,
    );
    for o in &out {
        assert!(o.steps > 50, "{} steps", o.steps);
        assert!(o.state.h.iter().any(|&h| h == 0.0), "a dry region is left");
    }
}

/// Thacker's oscillation (moving shoreline) at CFL 1.9 on the 0.05 m mesh: steps are
/// rejected and retried, and the outcome is still bitwise the same on every thread count.
#[test]
fn rejected_steps_agree_bitwise_on_thacker() {
    let m = shipped_mesh("thacker_0.05.msh");
    let th = lahar::exact::thacker::ThackerPlanar::default();
    let (bed, st) = thacker_initial(&m, &th);
    let cases = ALL_STEPPINGS.map(|(o, s)| (o, s, 1.9));
    let out = agree_bitwise(&m, &bed, &st, &walls(&m), &Friction::None, 1.0, &cases);
    let rejected: u64 = out.iter().map(|o| o.rejected_steps).sum();
    assert!(
        rejected > 0,
        "no step was rejected: the retry path is not exercised"
    );
}
