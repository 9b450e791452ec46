//! gmsh readers: the four encodings of one mesh agree, the generated meshes have the exact
//! domain areas and boundary lengths, finite-volume geometry is closed, and bad input gives
//! errors that name the file and the problem (never a panic).

use std::path::{Path, PathBuf};

use lahar::gmsh::{load_mesh, read_msh, GmshError, LoadMeshError};
use lahar::mesh::{Mesh, MeshError};

fn mesh_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("meshes")
        .join(name)
}

fn load(name: &str) -> (Mesh, lahar::mesh::BuildReport) {
    let path = mesh_path(name);
    load_mesh(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// A scratch directory for files written by a test (removed at the end by the test).
fn scratch(test: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("lahar_mesh_formats_{}_{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Sum of boundary edge lengths per tag.
fn boundary_lengths(m: &Mesh) -> Vec<(String, f64)> {
    let mut len = vec![0.0; m.boundary_tags.len()];
    for e in m.n_interior..m.n_edges() {
        len[m.boundary_tag_of(e)] += m.edge_length[e];
    }
    m.boundary_tags.iter().cloned().zip(len).collect()
}

/// Normals are unit and point out of the first cell; each cell is closed:
/// |Σ sign·len·n| ≤ 1e-12 · perimeter.
fn check_geometry(m: &Mesh, name: &str) {
    for e in 0..m.n_edges() {
        let n = m.edge_normal[e];
        let norm = n[0].hypot(n[1]);
        assert!(
            (norm - 1.0).abs() < 1e-14,
            "{name}: |n| = {norm} on edge {e}"
        );
        let c = m.edge_cells[e][0] as usize;
        let d = [
            m.edge_midpoint[e][0] - m.cell_centroid[c][0],
            m.edge_midpoint[e][1] - m.cell_centroid[c][1],
        ];
        assert!(
            d[0] * n[0] + d[1] * n[1] > 0.0,
            "{name}: normal of edge {e} points into its first cell"
        );
    }
    let mut worst = 0.0f64;
    for c in 0..m.n_cells() {
        let (mut s, mut perimeter) = ([0.0f64; 2], 0.0);
        for &e in &m.cell_edges[c] {
            let e = e as usize;
            let sg = m.normal_sign(c, e);
            s[0] += sg * m.edge_length[e] * m.edge_normal[e][0];
            s[1] += sg * m.edge_length[e] * m.edge_normal[e][1];
            perimeter += m.edge_length[e];
        }
        worst = worst.max(s[0].hypot(s[1]) / perimeter);
    }
    assert!(
        worst < 1e-12,
        "{name}: cell closure |Σ l n| / perimeter = {worst:e}"
    );
}

const SQUARES: [&str; 4] = [
    "square_v41_bin.msh",
    "square_v41_ascii.msh",
    "square_v22_ascii.msh",
    "square_v22_bin.msh",
];

#[test]
fn four_square_encodings_give_identical_geometry() {
    let (reference, ref_report) = load(SQUARES[0]);
    // ASCII files print 16 significant digits: coordinates may differ from the binary
    // doubles in the last bit; derived lengths and areas accordingly.
    let tol = 1e-15;
    let close = |a: f64, b: f64| (a - b).abs() <= tol * (1.0 + a.abs());
    for name in &SQUARES[1..] {
        let (m, report) = load(name);
        assert_eq!(m.n_nodes(), reference.n_nodes(), "{name}");
        assert_eq!(m.triangles, reference.triangles, "{name}");
        assert_eq!(m.element_tag, reference.element_tag, "{name}");
        assert_eq!(m.cell_edges, reference.cell_edges, "{name}");
        assert_eq!(m.edge_cells, reference.edge_cells, "{name}");
        assert_eq!(m.edge_nodes, reference.edge_nodes, "{name}");
        assert_eq!(m.n_interior, reference.n_interior, "{name}");
        assert_eq!(m.boundary_tags, reference.boundary_tags, "{name}");
        assert_eq!(
            m.boundary_edge_counts(),
            reference.boundary_edge_counts(),
            "{name}"
        );
        assert_eq!(m.origin, reference.origin, "{name}");
        assert_eq!(report.warnings, ref_report.warnings, "{name}");
        for (a, b) in m.nodes.iter().zip(&reference.nodes) {
            assert!(
                close(a[0], b[0]) && close(a[1], b[1]),
                "{name}: node {a:?} vs {b:?}"
            );
        }
        let pairs = [
            (&m.cell_area, &reference.cell_area),
            (&m.edge_length, &reference.edge_length),
        ];
        for (x, y) in pairs {
            for (a, b) in x.iter().zip(y.iter()) {
                assert!((a - b).abs() <= 1e-14 * b, "{name}: {a} vs {b}");
            }
        }
        let vecs = [
            (&m.cell_centroid, &reference.cell_centroid),
            (&m.edge_normal, &reference.edge_normal),
            (&m.edge_midpoint, &reference.edge_midpoint),
        ];
        for (x, y) in vecs {
            for (a, b) in x.iter().zip(y.iter()) {
                assert!(
                    (a[0] - b[0]).abs() < 1e-14 && (a[1] - b[1]).abs() < 1e-14,
                    "{name}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn square_geometry_area_and_tags() {
    for name in SQUARES {
        let (m, report) = load(name);
        assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
        check_geometry(&m, name);
        // L-shape [0,1]² minus [0.5,1]²: area 3/4
        let area = m.total_area();
        assert!((area / 0.75 - 1.0).abs() < 1e-12, "{name}: area {area}");
        // boundary lengths per side group: south 1, east 0.5+0.5, north 0.5+0.5, west 1
        let mut lengths = boundary_lengths(&m);
        lengths.sort_by(|a, b| a.0.cmp(&b.0));
        let expected = [("east", 1.0), ("north", 1.0), ("south", 1.0), ("west", 1.0)];
        assert_eq!(lengths.len(), 4, "{name}: {lengths:?}");
        for ((tag, len), (etag, elen)) in lengths.iter().zip(expected) {
            assert_eq!(tag, etag);
            assert!((len - elen).abs() < 1e-12, "{name}: {tag} length {len}");
        }
    }
}

/// Every generated mesh: exact area, boundary tags with exact total lengths, closed cells,
/// no warnings, and the cell count printed by tools/make_meshes.py.
#[test]
fn generated_meshes_have_exact_areas_and_boundary_lengths() {
    type Case = (&'static str, usize, f64, &'static [(&'static str, f64)]);
    let channel: &[(&str, f64)] = &[("east", 4.0), ("walls", 200.0), ("west", 4.0)];
    let thacker: &[(&str, f64)] = &[("walls", 16.0)];
    let bump: &[(&str, f64)] = &[("inflow", 1.0), ("outflow", 1.0), ("walls", 50.0)];
    let valley: &[(&str, f64)] = &[("outlet", 1000.0), ("walls", 5000.0)];
    let cases: [Case; 9] = [
        ("channel_1.msh", 1006, 400.0, channel),
        ("channel_0.5.msh", 4000, 400.0, channel),
        ("channel_0.25.msh", 14882, 400.0, channel),
        ("thacker_0.1.msh", 3720, 16.0, thacker),
        ("thacker_0.05.msh", 14776, 16.0, thacker),
        ("thacker_0.025.msh", 59324, 16.0, thacker),
        ("bump_0.2.msh", 1508, 25.0, bump),
        ("bump_0.1.msh", 6006, 25.0, bump),
        ("valley.msh", 7390, 2.0e6, valley),
    ];
    for (name, cells, area, tags) in cases {
        let (m, report) = load(name);
        assert_eq!(m.n_cells(), cells, "{name}");
        assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
        let a = m.total_area();
        assert!(
            (a / area - 1.0).abs() < 1e-12,
            "{name}: area {a}, expected {area}"
        );
        check_geometry(&m, name);
        let mut lengths = boundary_lengths(&m);
        lengths.sort_by(|a, b| a.0.cmp(&b.0));
        let got: Vec<&str> = lengths.iter().map(|(t, _)| t.as_str()).collect();
        let want: Vec<&str> = tags.iter().map(|(t, _)| *t).collect();
        assert_eq!(got, want, "{name}");
        for ((tag, len), (_, elen)) in lengths.iter().zip(tags) {
            assert!(
                (len / elen - 1.0).abs() < 1e-12,
                "{name}: {tag} length {len}, expected {elen}"
            );
        }
        let s = m.stats();
        assert!(
            s.cells_below_5deg == 0 && s.min_angle > 20.0,
            "{name}: min angle {}",
            s.min_angle
        );
    }
}

#[test]
fn mesh_info_of_the_channel() {
    let (m, report) = load("channel_1.msh");
    let text = lahar::gmsh::mesh_info(&m, &report);
    for expected in [
        "channel_1.msh",
        "cells            1006",
        "total area       400 m²",
        "x 0 .. 100 m, y 0 .. 4 m",
        "boundary tags    3",
        "west",
        "walls",
        "warnings         none",
    ] {
        assert!(text.contains(expected), "missing {expected:?} in\n{text}");
    }
}

// ---------------------------------------------------------------- bad input

#[test]
fn missing_file_is_named() {
    let p = mesh_path("no_such_mesh.msh");
    let e = read_msh(&p).unwrap_err();
    assert!(matches!(e, GmshError::Io { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("no_such_mesh.msh") && msg.contains("cannot read"),
        "{msg}"
    );
}

#[test]
fn text_file_that_is_not_a_mesh() {
    let dir = scratch("not_a_mesh");
    let p = write(&dir, "notes.msh", "x y z\n1 2 3\n");
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("notes.msh")
            && msg.contains("not a gmsh mesh file")
            && msg.contains("`x y z`"),
        "{msg}"
    );
    let p = write(&dir, "empty.msh", "");
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("empty.msh") && msg.contains("empty file"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unsupported_version_is_named_with_its_line() {
    let dir = scratch("version");
    let p = write(&dir, "old.msh", "$MeshFormat\n4.0 0 8\n$EndMeshFormat\n");
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("old.msh, line 2") && msg.contains("version 4.0 is not supported"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

const V22_HEAD: &str = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";

#[test]
fn mesh_without_triangles() {
    let dir = scratch("no_triangles");
    let text = format!(
        "{V22_HEAD}$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n\
         $Elements\n2\n1 1 2 1 1 1 2\n2 15 2 0 1 3\n$EndElements\n"
    );
    let p = write(&dir, "lines_only.msh", &text);
    let e = load_mesh(&p).unwrap_err();
    assert!(
        matches!(e, LoadMeshError::Build(MeshError::NoTriangles { .. })),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("lines_only.msh") && msg.contains("no triangles"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn degenerate_triangle_is_named() {
    let dir = scratch("degenerate");
    let text = format!(
        "{V22_HEAD}$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 2 0 0\n4 0 1 0\n$EndNodes\n\
         $Elements\n2\n7 2 2 0 1 1 2 4\n8 2 2 0 1 1 2 3\n$EndElements\n"
    );
    let p = write(&dir, "flat.msh", &text);
    let e = load_mesh(&p).unwrap_err();
    assert!(
        matches!(
            e,
            LoadMeshError::Build(MeshError::Degenerate { element: 8, .. })
        ),
        "{e:?}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains("flat.msh") && msg.contains("element 8") && msg.contains("degenerate"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn unknown_node_and_bad_lines_are_located() {
    let dir = scratch("unknown_node");
    let text = format!(
        "{V22_HEAD}$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n\
         $Elements\n1\n5 2 2 0 1 1 2 9\n$EndElements\n"
    );
    let p = write(&dir, "dangling.msh", &text);
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("dangling.msh, line 12") && msg.contains("element 5 references node 9"),
        "{msg}"
    );
    // a node line with a missing coordinate: line 7 of the file
    let text = format!("{V22_HEAD}$Nodes\n3\n1 0 0 0\n2 1 0\n3 0 1 0\n$EndNodes\n");
    let p = write(&dir, "short_node.msh", &text);
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("short_node.msh, line 7") && msg.contains("tag x y z"),
        "{msg}"
    );
    // the element count promises more lines than there are
    let text = format!(
        "{V22_HEAD}$Nodes\n3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n$EndNodes\n\
         $Elements\n2\n5 2 2 0 1 1 2 3\n$EndElements\n"
    );
    let p = write(&dir, "short_count.msh", &text);
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("short_count.msh, line 13") && msg.contains("2 element lines"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn quads_and_second_order_triangles_are_refused() {
    let dir = scratch("quads");
    let text = format!(
        "{V22_HEAD}$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0\n$EndNodes\n\
         $Elements\n1\n3 3 2 0 1 1 2 3 4\n$EndElements\n"
    );
    let p = write(&dir, "quad.msh", &text);
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("quad.msh, line 13")
            && msg.contains("element 3 is a 4-node quadrangle")
            && msg.contains("only 3-node triangles are supported"),
        "{msg}"
    );
    // MSH 4.1: a 6-node triangle block
    let text = v41_square("2 1 9 1\n5 10 20 30 10 20 30\n");
    let p = write(&dir, "p2.msh", &text);
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("p2.msh: element 5 is a 6-node second-order triangle")
            && msg.contains("only 3-node triangles are supported"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn truncated_binary_files() {
    let dir = scratch("truncated");
    for name in ["square_v41_bin.msh", "square_v22_bin.msh"] {
        let bytes = std::fs::read(mesh_path(name)).unwrap();
        let cut = bytes.len() / 2;
        let p = dir.join(format!("cut_{name}"));
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = read_msh(&p).unwrap_err();
        assert!(matches!(e, GmshError::Truncated { .. }), "{name}: {e:?}");
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("cut_{name}, byte offset")) && msg.contains("truncated"),
            "{msg}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Does `bytes` end with a complete `$End<Name>` line closing an opened `$<Name>`?
fn ends_with_closed_section(bytes: &[u8]) -> bool {
    let body = bytes.trim_ascii_end();
    let start = body.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    match body[start..].trim_ascii().strip_prefix(b"$End") {
        Some(name) if !name.is_empty() => body[..start]
            .split(|&b| b == b'\n')
            .any(|l| l.trim_ascii().strip_prefix(b"$") == Some(name)),
        _ => false,
    }
}

/// Cut every encoding at many points and overwrite spans with garbage: a cut file is a
/// "truncated" error (or "not a gmsh file" when cut inside the first line), unless the cut
/// falls right after a complete section; garbage gives errors naming the file or a mesh;
/// nothing panics.
#[test]
fn truncated_and_garbled_files_never_panic() {
    let dir = scratch("fuzz");
    let p = dir.join("fuzz.msh");
    for name in SQUARES {
        let bytes = std::fs::read(mesh_path(name)).unwrap();
        let step = (bytes.len() / 300).max(1);
        let mut truncations = 0;
        for cut in (0..bytes.len()).step_by(step) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let result = read_msh(&p);
            if ends_with_closed_section(&bytes[..cut]) {
                continue; // a shorter but complete file: either outcome is legitimate
            }
            match result {
                Err(GmshError::NotGmsh { .. }) if cut < "$MeshFormat\n".len() => {}
                Err(e @ GmshError::Truncated { .. }) => {
                    let msg = e.to_string();
                    assert!(
                        msg.contains("fuzz.msh") && msg.contains("truncated"),
                        "{msg}"
                    );
                    truncations += 1;
                }
                other => panic!("{name} cut at {cut} of {}: {other:?}", bytes.len()),
            }
        }
        assert!(
            truncations > 250,
            "{name}: {truncations} truncations detected"
        );
        // garbage: a deterministic byte pattern over a span in the middle
        for start in (0..bytes.len()).step_by(step * 7) {
            let mut g = bytes.clone();
            let end = (start + 40).min(g.len());
            for (k, b) in g[start..end].iter_mut().enumerate() {
                *b = (k as u8).wrapping_mul(37).wrapping_add(11);
            }
            std::fs::write(&p, &g).unwrap();
            if let Err(e) = read_msh(&p) {
                assert!(e.to_string().contains("fuzz.msh"), "{e}");
            }
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

// ------------------------------------------------------ physical groups and boundaries

/// The unit square as two triangles in MSH 2.2 ASCII, with the given line elements.
fn v22_square(physical_names: &str, lines: &[&str]) -> String {
    let mut s = String::from(V22_HEAD);
    s += physical_names;
    s += "$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 1 1 0\n4 0 1 0\n$EndNodes\n$Elements\n";
    s += &format!("{}\n", lines.len() + 2);
    for l in lines {
        s += l;
        s += "\n";
    }
    s += "101 2 2 9 1 1 2 3\n102 2 2 9 1 1 3 4\n$EndElements\n";
    s
}

#[test]
fn orphan_line_in_no_physical_group_is_ignored() {
    let dir = scratch("orphan");
    let names = "$PhysicalNames\n1\n1 1 \"wall\"\n$EndPhysicalNames\n";
    let sides = [
        "1 1 2 1 1 1 2",
        "2 1 2 1 1 2 3",
        "3 1 2 1 1 3 4",
        "4 1 2 1 1 4 1",
    ];
    // the diagonal 1-3 (interior) as a line in no group (physical 0), and a dangling line
    // to nowhere-near nodes also in no group
    let mut lines = sides.to_vec();
    lines.push("5 1 2 0 7 1 3");
    let p = write(&dir, "orphan.msh", &v22_square(names, &lines));
    let src = read_msh(&p).unwrap();
    assert_eq!(src.segments.len(), 4, "{:?}", src.segments);
    let (m, report) = load_mesh(&p).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    assert_eq!(report.stray_segments, 0);
    assert_eq!(m.boundary_edge_counts(), vec![("wall".to_string(), 4)]);
    // contrast: the same diagonal in a physical group is a stray segment, with a warning
    let mut lines = sides.to_vec();
    lines.push("5 1 2 1 7 1 3");
    let p = write(&dir, "stray.msh", &v22_square(names, &lines));
    let (_, report) = load_mesh(&p).unwrap();
    assert_eq!(report.stray_segments, 1);
    assert_eq!(report.warnings.len(), 1, "{:?}", report.warnings);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn boundary_without_group_is_unnamed_with_a_warning() {
    let dir = scratch("unnamed");
    // group 1 is named, group 2 has no name: its tag is "2"; side 4-1 is in no group
    let names = "$PhysicalNames\n1\n1 1 \"south\"\n$EndPhysicalNames\n";
    let lines = [
        "1 1 2 1 1 1 2",
        "2 1 2 2 2 2 3",
        "3 1 2 2 3 3 4",
        "4 1 2 0 4 4 1",
    ];
    let p = write(&dir, "partly.msh", &v22_square(names, &lines));
    let (m, report) = load_mesh(&p).unwrap();
    let mut counts = m.boundary_edge_counts();
    counts.sort();
    assert_eq!(
        counts,
        vec![
            ("2".to_string(), 2),
            ("south".to_string(), 1),
            ("unnamed".to_string(), 1)
        ]
    );
    assert_eq!(report.untagged_boundary_edges, 1);
    assert!(
        report.warnings.len() == 1
            && report.warnings[0].contains("partly.msh")
            && report.warnings[0].contains("unnamed"),
        "{:?}",
        report.warnings
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn v22_element_repeated_for_two_groups_is_read_once() {
    let dir = scratch("repeated");
    let names = "$PhysicalNames\n2\n1 1 \"a\"\n1 2 \"b\"\n$EndPhysicalNames\n";
    // side 1-2 in groups a and b (written twice, as gmsh does), the triangle 101 repeated
    // for a second surface group
    let lines = [
        "1 1 2 1 1 1 2",
        "1 1 2 2 1 1 2",
        "2 1 2 2 2 2 3",
        "3 1 2 2 3 3 4",
        "4 1 2 2 4 4 1",
        "101 2 2 8 1 1 2 3",
    ];
    let p = write(&dir, "twice.msh", &v22_square(names, &lines));
    let src = read_msh(&p).unwrap();
    assert_eq!(src.triangles.len(), 2);
    assert_eq!(src.segments.len(), 4);
    let (m, report) = load_mesh(&p).unwrap();
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    let mut counts = m.boundary_edge_counts();
    counts.sort();
    assert_eq!(counts, vec![("a".to_string(), 1), ("b".to_string(), 3)]);
    std::fs::remove_dir_all(&dir).ok();
}

/// The unit square in MSH 4.1 ASCII with sparse node tags 10, 20, 30, 40; curve 1 (sides
/// 10-20-30-40) is in group "wall", curve 2 (side 40-10) in none. `triangles` is the last
/// element block (entity dim 2, tag 1).
fn v41_square(triangle_block: &str) -> String {
    format!(
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
         $PhysicalNames\n2\n1 1 \"wall\"\n2 2 \"domain\"\n$EndPhysicalNames\n\
         $Entities\n0 2 1 0\n\
         1 0 0 0 1 1 0 1 1 0\n\
         2 0 0 0 0 1 0 0 0\n\
         1 0 0 0 1 1 0 1 2 0\n\
         $EndEntities\n\
         $Nodes\n1 4 10 40\n2 1 0 4\n10\n20\n30\n40\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n$EndNodes\n\
         $Elements\n3 {} 1 6\n\
         1 1 1 3\n1 10 20\n2 20 30\n3 30 40\n\
         1 2 1 1\n4 40 10\n\
         {triangle_block}$EndElements\n",
        4 + triangle_block.lines().count() - 1
    )
}

#[test]
fn v41_sparse_tags_physical_names_and_orphan_curve() {
    let dir = scratch("v41_sparse");
    let p = write(
        &dir,
        "sparse.msh",
        &v41_square("2 1 2 2\n5 10 20 30\n6 10 30 40\n"),
    );
    let src = read_msh(&p).unwrap();
    assert_eq!(
        src.nodes,
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0]
        ]
    );
    assert_eq!(src.triangles, vec![([0, 1, 2], 5), ([0, 2, 3], 6)]);
    assert_eq!(
        src.segments.len(),
        3,
        "the line on curve 2 (no group) is ignored"
    );
    let (m, report) = load_mesh(&p).unwrap();
    assert!((m.total_area() - 1.0).abs() < 1e-15);
    let mut counts = m.boundary_edge_counts();
    counts.sort();
    assert_eq!(
        counts,
        vec![("unnamed".to_string(), 1), ("wall".to_string(), 3)]
    );
    assert!(report
        .warnings
        .iter()
        .any(|w| w.contains("sparse.msh") && w.contains("unnamed")));
    // a triangle referencing an unknown node tag
    let p = write(
        &dir,
        "dangling41.msh",
        &v41_square("2 1 2 2\n5 10 20 30\n6 10 30 41\n"),
    );
    let msg = read_msh(&p).unwrap_err().to_string();
    assert!(
        msg.contains("dangling41.msh") && msg.contains("element 6 references node 41"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Dense node tags 1..4 stored out of order (two blocks: tags 3, 4 then 1, 2): `mshio`
/// drops dense tags, the reader must still map each tag to its own coordinates.
#[test]
fn v41_dense_tags_out_of_file_order() {
    let dir = scratch("v41_permuted");
    for binary in [false, true] {
        let text = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
             $Entities\n0 0 1 0\n1 0 0 0 1 1 0 0 0\n$EndEntities\n\
             $Nodes\n2 4 1 4\n2 1 0 2\n3\n4\n1 1 0\n0 1 0\n2 1 0 2\n1\n2\n0 0 0\n1 0 0\n$EndNodes\n\
             $Elements\n1 2 1 2\n2 1 2 2\n1 1 2 3\n2 1 3 4\n$EndElements\n";
        let bytes = if binary {
            v41_ascii_to_binary(text)
        } else {
            text.as_bytes().to_vec()
        };
        let p = dir.join(format!("permuted_{binary}.msh"));
        std::fs::write(&p, bytes).unwrap();
        let src = read_msh(&p).unwrap();
        let tri: Vec<[[f64; 3]; 3]> = src
            .triangles
            .iter()
            .map(|(t, _)| [src.nodes[t[0]], src.nodes[t[1]], src.nodes[t[2]]])
            .collect();
        assert_eq!(
            tri,
            vec![
                [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
                [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
            ],
            "binary = {binary}"
        );
        let (m, _) = load_mesh(&p).unwrap();
        assert!((m.total_area() - 1.0).abs() < 1e-15);
        assert_eq!(m.boundary_edge_counts(), vec![("unnamed".to_string(), 4)]);
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Binary MSH 4.1 (little endian) of the small ASCII file above: same sections, numbers
/// encoded as the format prescribes (ints 4 bytes, size_t 8 bytes, doubles 8 bytes).
fn v41_ascii_to_binary(text: &str) -> Vec<u8> {
    let mut out = b"$MeshFormat\n4.1 1 8\n".to_vec();
    out.extend(1i32.to_le_bytes());
    out.extend(b"\n$EndMeshFormat\n");
    let sz = |out: &mut Vec<u8>, v: &str| out.extend(v.parse::<u64>().unwrap().to_le_bytes());
    let int = |out: &mut Vec<u8>, v: &str| out.extend(v.parse::<i32>().unwrap().to_le_bytes());
    let dbl = |out: &mut Vec<u8>, v: &str| out.extend(v.parse::<f64>().unwrap().to_le_bytes());
    let section = |name: &str| {
        let start = text.find(&format!("${name}\n")).unwrap() + name.len() + 2;
        let end = text.find(&format!("$End{name}")).unwrap();
        text[start..end]
            .split_ascii_whitespace()
            .collect::<Vec<_>>()
    };
    // $Entities with only curves: numPoints numCurves numSurfaces numVolumes (size_t), then
    // per curve: tag (int), 6 doubles, numPhysicals (size_t), numBoundingPoints (size_t)
    let e = section("Entities");
    out.extend(b"$Entities\n");
    for v in &e[0..4] {
        sz(&mut out, v);
    }
    int(&mut out, e[4]);
    for v in &e[5..11] {
        dbl(&mut out, v);
    }
    sz(&mut out, e[11]);
    sz(&mut out, e[12]);
    out.extend(b"\n$EndEntities\n$Nodes\n");
    let n = section("Nodes");
    for v in &n[0..4] {
        sz(&mut out, v);
    }
    let mut i = 4;
    while i < n.len() {
        int(&mut out, n[i]);
        int(&mut out, n[i + 1]);
        int(&mut out, n[i + 2]);
        sz(&mut out, n[i + 3]);
        let k: usize = n[i + 3].parse().unwrap();
        i += 4;
        for v in &n[i..i + k] {
            sz(&mut out, v);
        }
        i += k;
        for v in &n[i..i + 3 * k] {
            dbl(&mut out, v);
        }
        i += 3 * k;
    }
    out.extend(b"\n$EndNodes\n$Elements\n");
    let el = section("Elements");
    for v in &el[0..4] {
        sz(&mut out, v);
    }
    // one block: entityDim entityTag elementType (int), count (size_t), then size_t's
    int(&mut out, el[4]);
    int(&mut out, el[5]);
    int(&mut out, el[6]);
    sz(&mut out, el[7]);
    for v in &el[8..] {
        sz(&mut out, v);
    }
    out.extend(b"\n$EndElements\n");
    out
}
