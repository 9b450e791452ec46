//! The mesh summary printed by `lahar mesh-info FILE`.

use std::fmt::Write;

use crate::mesh::{BuildReport, Mesh};

/// `x` with 6 significant digits, trailing zeros removed (`0.25`, `400`, `1.23457e-07`).
fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-4..9).contains(&mag) {
        return format!("{x:.5e}");
    }
    trim(format!("{:.*}", (5 - mag).max(0) as usize, x))
}

/// `x` with `decimals` decimals, trailing zeros removed (world coordinates).
fn fixed(x: f64, decimals: usize) -> String {
    trim(format!("{x:.decimals$}"))
}

fn trim(s: String) -> String {
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Text summary of a built mesh: counts (nodes, cells, edges, boundary edges), total area,
/// min/max cell area, min/max interior angle and the number of cells with an angle below 5°,
/// min/max edge length, world bounding box and local origin, boundary tags with their edge
/// counts, and the warnings of the build. Ends with a newline.
pub fn mesh_info(mesh: &Mesh, report: &BuildReport) -> String {
    let s = mesh.stats();
    let b = mesh.bbox_world();
    let mut out = String::new();
    // Writing to a String cannot fail.
    let _ = writeln!(out, "mesh {}", mesh.source_name);
    let _ = writeln!(out, "  nodes            {}", s.n_nodes);
    let _ = writeln!(out, "  cells            {}", s.n_cells);
    let _ = writeln!(
        out,
        "  edges            {} ({} interior, {} boundary)",
        s.n_edges,
        s.n_edges - s.n_boundary_edges,
        s.n_boundary_edges
    );
    let _ = writeln!(out, "  total area       {} m²", sig(s.total_area));
    let _ = writeln!(
        out,
        "  cell area        min {} m², max {} m²",
        sig(s.min_area),
        sig(s.max_area)
    );
    let _ = writeln!(
        out,
        "  angles           min {}°, max {}°; {} cell(s) with an angle below 5°",
        fixed(s.min_angle, 2),
        fixed(s.max_angle, 2),
        s.cells_below_5deg
    );
    let _ = writeln!(
        out,
        "  edge length      min {} m, max {} m",
        sig(s.min_edge),
        sig(s.max_edge)
    );
    let _ = writeln!(
        out,
        "  bounding box     x {} .. {} m, y {} .. {} m",
        fixed(b[0], 3),
        fixed(b[2], 3),
        fixed(b[1], 3),
        fixed(b[3], 3)
    );
    let _ = writeln!(
        out,
        "  local origin     ({}, {}) m",
        fixed(mesh.origin[0], 3),
        fixed(mesh.origin[1], 3)
    );
    let counts = mesh.boundary_edge_counts();
    let _ = writeln!(out, "  boundary tags    {}", counts.len());
    let width = counts
        .iter()
        .map(|(t, _)| t.chars().count())
        .max()
        .unwrap_or(0);
    for (tag, n) in &counts {
        let _ = writeln!(out, "    {tag:<width$}  {n} edge(s)");
    }
    if report.warnings.is_empty() {
        let _ = writeln!(out, "  warnings         none");
    } else {
        let _ = writeln!(out, "  warnings         {}", report.warnings.len());
        for w in &report.warnings {
            let _ = writeln!(out, "    {w}");
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::MeshSource;

    #[test]
    fn number_formats() {
        assert_eq!(sig(400.0), "400");
        assert_eq!(sig(0.25), "0.25");
        assert_eq!(sig(1.0 / 3.0), "0.333333");
        assert_eq!(sig(123456.7), "123457");
        assert_eq!(sig(1.5e-7), "1.50000e-7");
        assert_eq!(fixed(641523.25, 3), "641523.25");
        assert_eq!(fixed(2.0, 3), "2");
    }

    #[test]
    fn info_lists_counts_tags_and_warnings() {
        // 2 m x 1 m rectangle, two triangles; only south and east tagged
        let src = MeshSource::new(
            "rect",
            vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [2.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![([0, 1, 2], 1), ([0, 2, 3], 2)],
            vec![([0, 1], "south".into()), ([1, 2], "east".into())],
        );
        let (mesh, report) = Mesh::build(&src).unwrap();
        let text = mesh_info(&mesh, &report);
        for expected in [
            "mesh rect",
            "nodes            4",
            "cells            2",
            "edges            5 (1 interior, 4 boundary)",
            "total area       2 m²",
            "min 1 m², max 1 m²",
            // angles of the half rectangle: atan(1/2), atan(2), 90°
            "min 26.57°, max 90°; 0 cell(s)",
            "min 1 m, max 2.23607 m",
            "x 0 .. 2 m, y 0 .. 1 m",
            "local origin     (0, 0) m",
            "boundary tags    3",
            "south    1 edge(s)",
            "east     1 edge(s)",
            "unnamed  2 edge(s)",
            "warnings         1",
            "tagged `unnamed`",
        ] {
            assert!(text.contains(expected), "missing {expected:?} in\n{text}");
        }
    }
}
