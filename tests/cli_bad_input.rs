//! Bad input at the command line (issue 2): every case runs `lahar run` on a scene in a
//! fresh folder and must exit non-zero, print a message naming the problem, and leave no
//! output file behind (the output folder is never created).

mod robust_common;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use robust_common::*;

/// A gmsh MSH 2.2 ASCII file: nodes (x, y), triangles and boundary lines (1-based node
/// numbers), physical groups 1 "wall" (lines) and 2 "domain" (triangles).
fn msh22(nodes: &[(f64, f64)], tris: &[[usize; 3]], lines: &[[usize; 2]]) -> String {
    let mut s = String::from(
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n2\n1 1 \"wall\"\n2 2 \"domain\"\n$EndPhysicalNames\n",
    );
    let _ = writeln!(s, "$Nodes\n{}", nodes.len());
    for (k, (x, y)) in nodes.iter().enumerate() {
        let _ = writeln!(s, "{} {x} {y} 0", k + 1);
    }
    let _ = writeln!(s, "$EndNodes\n$Elements\n{}", tris.len() + lines.len());
    let mut id = 1;
    for l in lines {
        let _ = writeln!(s, "{id} 1 2 1 1 {} {}", l[0], l[1]);
        id += 1;
    }
    for t in tris {
        let _ = writeln!(s, "{id} 2 2 2 1 {} {} {}", t[0], t[1], t[2]);
        id += 1;
    }
    s.push_str("$EndElements\n");
    s
}

/// Two triangles covering the square [x0, x0 + w] × [y0, y0 + w].
fn square(x0: f64, y0: f64, w: f64) -> String {
    msh22(
        &[(x0, y0), (x0 + w, y0), (x0 + w, y0 + w), (x0, y0 + w)],
        &[[1, 2, 3], [1, 3, 4]],
        &[[1, 2], [2, 3], [3, 4], [4, 1]],
    )
}

/// Write a scene using `mesh` (path) and `topography` (TOML lines of `[topography]`), with
/// `initial` lines and `extra` appended.
fn scene(dir: &Path, mesh: &Path, topography: &str, initial: &str, extra: &str) -> PathBuf {
    let text = format!(
        "name = \"bad\"\n[mesh]\nfile = \"{}\"\n[topography]\n{topography}\n[initial]\n{initial}\n[time]\nend = 1.0\n[output]\ndir = \"out\"\n{extra}\n",
        mesh.display()
    );
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Run the scene; assert failure, every `want` in the message, and no output folder.
fn assert_refused(dir: &Path, scene: &Path, want: &[&str]) -> String {
    let out = lahar()
        .arg("run")
        .arg(scene)
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "accepted: {stderr}");
    assert!(stderr.starts_with("error: "), "{stderr}");
    for w in want {
        assert!(stderr.contains(w), "`{w}` missing from: {stderr}");
    }
    assert!(
        !dir.join("out").exists(),
        "output left behind: {:?}",
        files(&dir.join("out"))
    );
    let left: Vec<String> = files(dir)
        .into_iter()
        .filter(|f| f.ends_with(".tmp") || f.ends_with(".nc") || f.ends_with(".vtu"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
    stderr
}

#[test]
fn missing_mesh_file() {
    let dir = tmpdir("cli_missing");
    let s = scene(
        &dir,
        &dir.join("nope.msh"),
        "elevation = 0.0",
        "depth = 0.1",
        "",
    );
    assert_refused(&dir, &s, &["nope.msh"]);
}

#[test]
fn not_a_mesh() {
    let dir = tmpdir("cli_notmesh");
    let m = dir.join("notes.msh");
    std::fs::write(&m, "these are my field notes, not a mesh\n").unwrap();
    let s = scene(&dir, &m, "elevation = 0.0", "depth = 0.1", "");
    let e = assert_refused(&dir, &s, &["notes.msh"]);
    assert!(
        e.to_lowercase().contains("gmsh") || e.contains("$MeshFormat"),
        "{e}"
    );
}

#[test]
fn mesh_with_no_triangles() {
    let dir = tmpdir("cli_notri");
    let m = dir.join("lines.msh");
    std::fs::write(
        &m,
        msh22(
            &[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)],
            &[],
            &[[1, 2], [2, 3]],
        ),
    )
    .unwrap();
    let s = scene(&dir, &m, "elevation = 0.0", "depth = 0.1", "");
    assert_refused(&dir, &s, &["lines.msh", "no triangles"]);
}

#[test]
fn degenerate_triangle() {
    let dir = tmpdir("cli_degen");
    let m = dir.join("flat.msh");
    // element 5 has three collinear nodes
    std::fs::write(
        &m,
        msh22(
            &[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (2.0, 0.0)],
            &[[1, 2, 3], [1, 3, 4], [1, 2, 5]],
            &[],
        ),
    )
    .unwrap();
    let s = scene(&dir, &m, "elevation = 0.0", "depth = 0.1", "");
    assert_refused(&dir, &s, &["flat.msh", "degenerate"]);
}

#[test]
fn mesh_outside_the_raster() {
    let dir = tmpdir("cli_outside");
    let dem = dir.join("dem.asc");
    let mut text = String::from(
        "ncols 10\nnrows 10\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n",
    );
    for _ in 0..10 {
        text.push_str(&"1.0 ".repeat(10));
        text.push('\n');
    }
    std::fs::write(&dem, text).unwrap();
    let m = dir.join("far.msh");
    std::fs::write(&m, square(100.0, 100.0, 2.0)).unwrap();
    let s = scene(
        &dir,
        &m,
        &format!("file = \"{}\"", dem.display()),
        "depth = 0.1",
        "",
    );
    assert_refused(
        &dir,
        &s,
        &["dem.asc", "outside the raster extent", "mesh cell 0"],
    );
}

#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
#[test]
fn nodata_under_the_mesh() {
    // topography1.asc (Merewether) has NODATA in column 0, rows 0..=40 (the north-west edge)
    let dem = lahar::data::shared_data("merewether_urban_flood/topography1.asc");
    let r = lahar::raster::Raster::read(&dem).unwrap();
    assert!(
        r.value(0, 10).is_nan(),
        "expected NODATA at column 0, row 10"
    );
    let dir = tmpdir("cli_nodata");
    let m = dir.join("corner.msh");
    // a 1 m square inside column 0 around rows 10..11
    let x0 = r.x_west + 0.1 * r.dx;
    let y0 = r.y_north - 11.5 * r.dy;
    std::fs::write(&m, square(x0, y0, 0.8 * r.dx)).unwrap();
    let s = scene(
        &dir,
        &m,
        &format!("file = \"{}\"", dem.display()),
        "depth = 0.1",
        "",
    );
    assert_refused(
        &dir,
        &s,
        &["topography1.asc", "NODATA", "not covered by valid DEM data"],
    );
}

#[test]
fn unknown_scene_key() {
    let dir = tmpdir("cli_key");
    let m = dir.join("sq.msh");
    std::fs::write(&m, square(0.0, 0.0, 1.0)).unwrap();
    let s = scene(
        &dir,
        &m,
        "elevation = 0.0",
        "depth = 0.1",
        "intervall = 0.5",
    );
    assert_refused(&dir, &s, &["scene.toml", "intervall", "line"]);
}

#[test]
fn negative_initial_depth() {
    let dir = tmpdir("cli_negdepth");
    let m = dir.join("sq.msh");
    std::fs::write(&m, square(0.0, 0.0, 1.0)).unwrap();
    let s = scene(&dir, &m, "elevation = 0.0", "depth = -0.5", "");
    assert_refused(&dir, &s, &["scene.toml", "depth = -0.5", "≥ 0"]);
}

#[test]
fn negative_depth_from_polygons_names_the_cell() {
    let dir = tmpdir("cli_negpoly");
    let m = dir.join("sq.msh");
    std::fs::write(&m, square(0.0, 0.0, 1.0)).unwrap();
    let s = scene(
        &dir,
        &m,
        "elevation = 0.0",
        "depth = { polygons = [ { points = [[0, 0], [1, 0], [1, 1]], value = -1.0 } ], default = 0.1 }",
        "",
    );
    // the cell is named by its element tag and centroid (the cell index is the solver's
    // own numbering: meshes are renumbered along a Hilbert curve at load)
    assert_refused(
        &dir,
        &s,
        &["depth is -1", "(element 5)", "(0.667, 0.333)", "≥ 0"],
    );
}

#[test]
fn unwritable_output_folder() {
    // the output folder would have to be created inside a plain file
    let dir = tmpdir("cli_unwritable");
    let m = dir.join("sq.msh");
    std::fs::write(&m, square(0.0, 0.0, 1.0)).unwrap();
    std::fs::write(dir.join("blocker"), "a file, not a folder").unwrap();
    let s = scene(&dir, &m, "elevation = 0.0", "depth = 0.1", "");
    let out = lahar()
        .arg("run")
        .arg(&s)
        .arg("--quiet")
        .arg("--out")
        .arg(dir.join("blocker").join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("output folder")
            && stderr.contains("not writable")
            && stderr.contains("blocker"),
        "{stderr}"
    );
}
