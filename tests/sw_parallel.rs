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
