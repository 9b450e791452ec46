//! Fast checks of the Soares-Frazão isolated-building validation inputs (issue 7); the 30 s
//! runs are made by `tools/compare_soares_frazao.py` and reported in docs/validation.md.
//!
//! * `tools/make_soares_frazao_mesh.py` (gmsh, geometry read from the data's ptha polygons)
//!   makes a mesh of the flume whose area is the channel's 35.8 m × 3.6 m less the two dam
//!   blocks and the building (areas from the polygon corners), with the tags the scene uses.
//! * `scenes/soares-frazao/soares-frazao.toml` on it starts with the exact water volume
//!   (reservoir 6.75 m × 3.6 m at 0.40 m less the two side slopes 0.34 m × 0.155 m; 0.02 m on
//!   the rest), to round-off: the side slopes are linear between embedded break lines, so the
//!   mean of the three node elevations is the exact cell-mean bed.
//! * 1 s of the dam break keeps the volume balance to round-off and sends water through the
//!   gate.
//!
//! Needs python3 with gmsh and numpy and the shared data; without the gmsh module the test
//! says so on stderr and returns (the mesh cannot be made).

use std::path::PathBuf;
use std::process::Command;

use lahar::run::{prepare_with_mesh, run_prepared, RunOptions};
use lahar::scene::Scene;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Shoelace area of a ptha polygon file (x, y, z rows after one header line).
fn polygon_area(rel: &str) -> f64 {
    let p = lahar::data::shared_data(rel);
    let text = std::fs::read_to_string(&p).unwrap();
    let pts: Vec<[f64; 2]> = text
        .lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|s| s.trim().parse::<f64>().unwrap())
                .collect();
            [v[0], v[1]]
        })
        .collect();
    let mut a = 0.0;
    for k in 0..pts.len() {
        let (p, q) = (pts[k], pts[(k + 1) % pts.len()]);
        a += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * a.abs()
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn flume_mesh_and_scene_start_exactly_and_conserve_volume() {
    let ok = Command::new("python3")
        .args(["-c", "import gmsh, numpy"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    if !ok {
        eprintln!(
            "SKIPPED: python3 with the gmsh and numpy modules is needed to mesh the flume (pip install gmsh numpy)"
        );
        return;
    }
    let dir = std::env::temp_dir().join(format!("lahar-validation-sf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let msh = dir.join("flume-0.2.msh");
    let out = Command::new("python3")
        .arg(root().join("tools/make_soares_frazao_mesh.py"))
        .arg(&msh)
        .args(["--size", "0.2"])
        .env("LAHAR_DATA", lahar::data::shared_data_dir())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "make_soares_frazao_mesh.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (mesh, report) = lahar::gmsh::load_mesh(&msh).unwrap_or_else(|e| panic!("{e}"));
    let dams = polygon_area("soares_frazao_isolated_building/ptha_poly/dam_1.csv")
        + polygon_area("soares_frazao_isolated_building/ptha_poly/dam_2.csv");
    let building = polygon_area("soares_frazao_isolated_building/ptha_poly/building.csv");
    let expected = 35.8 * 3.6 - dams - building;
    assert!(
        (mesh.total_area() - expected).abs() < 1e-9 * expected,
        "mesh area {} m², expected {expected} m²",
        mesh.total_area()
    );
    let mut tags: Vec<String> = mesh.boundary_tags.clone();
    tags.sort();
    assert_eq!(tags, ["building", "outlet", "walls"]);
    assert_eq!(report.untagged_boundary_edges, 0);

    let mut scene = Scene::read(&root().join("scenes/soares-frazao/soares-frazao.toml")).unwrap();
    scene.mesh.file = msh.clone();
    scene.time.end = 1.0;
    scene.output.vtk = false;
    let prep = prepare_with_mesh(scene, mesh, &report).unwrap();
    let v0: f64 = prep
        .state
        .h
        .iter()
        .zip(&prep.base.mesh.cell_area)
        .map(|(h, a)| h * a)
        .sum();
    let reservoir = 6.75 * 3.6 * 0.40 - 2.0 * 6.75 * 0.5 * 0.34 * 0.155;
    let downstream = (35.8 * 3.6 - dams - building - 6.75 * 3.6) * 0.02;
    let v_exact = reservoir + downstream;
    eprintln!("initial volume {v0} m³, exact {v_exact} m³");
    assert!(
        (v0 - v_exact).abs() < 1e-10 * v_exact,
        "initial volume {v0} m³, expected {v_exact} m³"
    );
    let n = prep.base.mesh.n_cells();
    let centroids: Vec<[f64; 2]> = (0..n).map(|c| prep.base.mesh.centroid_world(c)).collect();
    let h0 = prep.state.h.clone();
    let s = run_prepared(
        prep,
        &RunOptions {
            out_dir: Some(dir.join("out")),
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    let through_gate: f64 = (0..n)
        .filter(|&c| centroids[c][0] > 0.0)
        .map(|c| (s.final_depth[c] - h0[c]) * s.cell_area[c])
        .sum();
    // the gate passes about (8/27) sqrt(g) h^1.5 per metre width: ~0.24 m³/s at 0.4 m
    eprintln!(
        "1 s run: {} steps, balance error {:.3e}, through the gate {through_gate:.4} m³",
        s.steps, s.mass_error
    );
    assert!(
        s.mass_error.abs() < 1e-12,
        "volume balance error {:.3e}",
        s.mass_error
    );
    assert!(
        through_gate > 0.05,
        "after 1 s only {through_gate:.4} m³ passed the gate (expected > 0.05 m³)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
