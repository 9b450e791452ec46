//! Acceptance of `lahar convergence` on Thacker's planar oscillation (smooth, moving wet/dry
//! shoreline): scenes/thacker/thacker.toml on the meshes of tests/sw_thacker.rs
//! (`thacker_{0.1,0.05,0.025}.msh`, first order, one period).
//!
//! The study's observed order for the final-depth map (L1 differences of successive meshes on
//! the coarsest mesh) is compared with the order that tests/sw_thacker.rs measures — the L1
//! depth error against the exact solution after one period, on each mesh's own cells —
//! computed here on the same runs (the scene's bed is the paraboloid sampled from a 0.025 m
//! raster instead of evaluated at the centroids; tests/sw_thacker.rs printed 0.861 and 0.929
//! for these meshes when this test was written). Tolerance: the two orders agree within 0.15
//! on the finest pair (first order with a moving shoreline, both ≈ 0.8–0.95: 0.15 separates
//! them from order 1 ± noise but not from each other's noise); every run conserves its volume to
//! 1e-12 relative.
use std::path::PathBuf;

use lahar::convergence::{study, ConvergenceArgs};
use lahar::exact::thacker::ThackerPlanar;

#[test]
fn thacker_observed_order_matches_the_shallow_water_test() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("lahar_conv_thacker_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = study(&ConvergenceArgs {
        scene: root.join("scenes/thacker/thacker.toml"),
        meshes: ["thacker_0.1.msh", "thacker_0.05.msh", "thacker_0.025.msh"]
            .iter()
            .map(|m| root.join("meshes").join(m))
            .collect(),
        out: Some(out.clone()),
        threads: Some(2),
        quiet: true,
        ..Default::default()
    })
    .unwrap();
    let th = ThackerPlanar::default();
    let t = st.scene.time.end;
    assert!((t - th.period()).abs() < 1e-12);
    let h: Vec<f64> = st.meshes.iter().map(|m| m.h).collect();
    let errs: Vec<f64> = st
        .meshes
        .iter()
        .zip(&st.records)
        .map(|(m, r)| {
            let mesh = &m.mesh;
            (0..mesh.n_cells())
                .map(|c| {
                    let p = mesh.centroid_world(c);
                    mesh.cell_area[c] * (r.final_depth[c] - th.depth(p[0], p[1], t)).abs()
                })
                .sum::<f64>()
                / mesh.total_area()
        })
        .collect();
    // finest first
    let p_exact_fine = (errs[1] / errs[0]).ln() / (h[1] / h[0]).ln();
    let p_exact_coarse = (errs[2] / errs[1]).ln() / (h[2] / h[1]).ln();
    let q = st.quantity("final_depth_map").unwrap();
    let p = q
        .analysis
        .order
        .unwrap_or_else(|| panic!("no order: {}", q.analysis.note));
    let pm = st.quantity("max_depth_map").unwrap().analysis.order;
    println!(
        "Thacker, first order: L1 depth errors against the exact solution (finest first) {errs:?}; orders {p_exact_coarse:.3} (coarse pair), {p_exact_fine:.3} (fine pair); study: final-depth map order {p:.3}, maximum-depth map order {pm:?}"
    );
    for q in &st.quantities {
        println!(
            "  {:<44} behaviour {:<26} order {:?}",
            q.name,
            q.analysis.behaviour.describe(),
            q.analysis.order
        );
    }
    assert!(
        (p - p_exact_fine).abs() < 0.15,
        "study order {p} vs exact-error order {p_exact_fine}"
    );
    // volume: each run conserves its own initial volume
    for r in &st.records {
        assert!(r.mass_error.abs() < 1e-12, "balance error {}", r.mass_error);
    }
    let md = std::fs::read_to_string(&st.report_md).unwrap();
    assert!(md.contains("final-depth map on the coarsest mesh") && !md.contains("NaN"));
    std::fs::remove_dir_all(&out).unwrap();
}
