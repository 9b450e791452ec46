//! Fast checks of the Malpasset validation inputs (issue 7); the 4000 s runs themselves are
//! made by `tools/compare_malpasset.py` and reported in docs/validation.md.
//!
//! * The TELEMAC meshes converted by `tools/slf_to_msh.py` read as lahar meshes with the counts
//!   of ../shared/data/malpasset/SOURCE.md (26 000 / 104 000 triangles, 13 541 / 53 081 nodes,
//!   1 080 / 2 160 boundary nodes, every boundary edge a wall) and the bed range −20 … 100 m.
//! * `scenes/malpasset/small.toml` on the converted small mesh starts with the water volume of
//!   the .slf initial state (its WATER DEPTH integral, printed by the converter) within 0.5 %
//!   (the scene's state is per cell, the .slf's per node: they differ along the shores), and a
//!   5 s run conserves the volume to round-off (walls everywhere) while water leaves the
//!   reservoir through the dam line.
//!
//! Needs python3 with numpy (the converter) and the shared data.

use std::path::{Path, PathBuf};
use std::process::Command;

use lahar::run::{prepare_with_mesh, run_prepared, RunOptions};
use lahar::scene::Scene;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar-validation-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Convert one Malpasset mesh; return the gmsh file and the converter's summary text.
fn convert(mesh: &str, dir: &Path) -> (PathBuf, String) {
    let slf = lahar::data::shared_data(&format!("malpasset/geo_malpasset-{mesh}.slf"));
    let msh = dir.join(format!("malpasset-{mesh}.msh"));
    let out = Command::new("python3")
        .arg(root().join("tools").join("slf_to_msh.py"))
        .arg(&slf)
        .arg(&msh)
        .arg("--summary")
        .output()
        .expect("python3 must be installed to run tools/slf_to_msh.py");
    assert!(
        out.status.success(),
        "slf_to_msh.py failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    (msh, String::from_utf8_lossy(&out.stdout).into_owned())
}

fn check_mesh(mesh: &str, cells: usize, nodes: usize, boundary: usize) {
    let dir = scratch(mesh);
    let (msh, _) = convert(mesh, &dir);
    let (m, report) = lahar::gmsh::load_mesh(&msh).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.n_cells(), cells, "triangles");
    assert_eq!(m.n_nodes(), nodes, "nodes");
    assert_eq!(report.reoriented, 0, "the .slf triangles are anticlockwise");
    assert_eq!(report.untagged_boundary_edges, 0);
    assert_eq!(
        m.boundary_edge_counts(),
        vec![("wall".to_string(), boundary)],
        "one boundary edge per boundary node (one closed loop), all walls"
    );
    let (zmin, zmax) = m
        .node_z
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &z| {
            (a.min(z), b.max(z))
        });
    assert_eq!((zmin, zmax), (-20.0, 100.0), "bed range of SOURCE.md");
    // domain area: 17 km × 9 km-ish valley; both meshes cover the same polygon
    let area = m.total_area();
    assert!(
        (area - 5.18544e7).abs() < 1e3,
        "{mesh}: area {area} m², expected 5.18544e7 m² within 1e3 m²"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn small_mesh_converts_with_the_source_counts() {
    check_mesh("small", 26_000, 13_541, 1_080);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn large_mesh_converts_with_the_source_counts() {
    check_mesh("large", 104_000, 53_081, 2_160);
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn small_scene_starts_from_the_slf_state_and_conserves_volume() {
    let dir = scratch("small-run");
    let (msh, summary) = convert("small", &dir);
    // the .slf initial water volume
    let line = summary
        .lines()
        .find(|l| l.contains("'WATER DEPTH'"))
        .unwrap_or_else(|| panic!("no WATER DEPTH line in the converter summary:\n{summary}"));
    let v_slf: f64 = line
        .split("integral ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("cannot read the integral in {line:?}"));

    let mut scene = Scene::read(&root().join("scenes/malpasset/small.toml")).unwrap();
    scene.mesh.file = msh.clone();
    scene.time.end = 5.0;
    scene.output.gauges.clear();
    scene.output.netcdf = false;
    scene.output.vtk = false;
    let (mesh, report) = lahar::gmsh::load_mesh(&msh).unwrap();
    let prep = prepare_with_mesh(scene, mesh, &report).unwrap();
    let v0: f64 = prep
        .state
        .h
        .iter()
        .zip(&prep.base.mesh.cell_area)
        .map(|(h, a)| h * a)
        .sum();
    let rel = (v0 - v_slf).abs() / v_slf;
    eprintln!("initial volume {v0:.6e} m³, .slf {v_slf:.6e} m³, relative difference {rel:.2e}");
    assert!(
        rel < 5e-3,
        "initial volume {v0:.6e} m³ vs the .slf's {v_slf:.6e} m³: relative {rel:.2e} > 5e-3"
    );
    // reservoir cells are at 100 m, the valley below the dam is dry
    let dam = |p: [f64; 2]| (p[0] - 4701.0) * 249.0 + (p[1] - 4143.0) * 46.0; // > 0 downstream
    let wet_below_dam = (0..prep.base.mesh.n_cells())
        .filter(|&c| {
            let p = prep.base.mesh.centroid_world(c);
            dam(p) > 0.0 && p[0] < 14_000.0 && prep.state.h[c] > 0.0
        })
        .count();
    assert_eq!(wet_below_dam, 0, "the valley below the dam starts dry");

    let mesh_cells = prep.base.mesh.n_cells();
    let centroids: Vec<[f64; 2]> = (0..mesh_cells)
        .map(|c| prep.base.mesh.centroid_world(c))
        .collect();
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
    eprintln!(
        "5 s run: {} steps, balance error {:.3e}",
        s.steps, s.mass_error
    );
    assert!(
        s.mass_error.abs() < 1e-12,
        "volume balance error {:.3e} (walls everywhere: round-off expected)",
        s.mass_error
    );
    let released: f64 = (0..mesh_cells)
        .filter(|&c| dam(centroids[c]) > 0.0 && centroids[c][0] < 14_000.0)
        .map(|c| (s.final_depth[c] - h0[c]) * s.cell_area[c])
        .sum();
    eprintln!("released below the dam after 5 s: {released:.3e} m³");
    assert!(
        released > 1e5,
        "after 5 s the flood has released {released:.3e} m³ below the dam (expected > 1e5 m³)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
