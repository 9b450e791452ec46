//! Cache-friendly cell order: triangles renumbered along a Hilbert space-filling curve.
//!
//! The solver's passes stream over cells and edges and gather the values of neighbours
//! (reconstruction: the three neighbour cells; edge loop: the two cells of an edge; gather:
//! the three edges of a cell). With the triangles in the order a mesh generator wrote them,
//! neighbours can be far apart in memory; along a Hilbert curve of the centroids,
//! neighbours are close in index, so the gathers hit cache lines already loaded.
//!
//! [`hilbert_order`] reorders the **triangles** of a [`MeshSource`] (each keeps its nodes,
//! their order and its element tag); nodes and segments are untouched, so messages naming
//! a node index or an element tag stay true to the file. [`Mesh::build`] numbers edges by
//! first appearance along the cells (interior edges first, then boundary edges, each group
//! in that order), so the edges follow the same curve.
//!
//! [`crate::gmsh::load_mesh`] applies this order to every mesh it loads ([`CellOrder`]);
//! [`crate::gmsh::read_msh`] still returns the triangles in file order. Outputs write cells
//! in mesh order together with their triangles (VTK, UGRID) or by location (gauges, maps),
//! so they do not depend on the numbering.
//!
//! Curve: the centroids are mapped to a 2¹⁶ × 2¹⁶ grid over the square bounding the mesh's
//! bounding box, and sorted by their Hilbert index (Hilbert 1891; the iterative `xy2d`
//! construction), ties by the original index (deterministic).
//!
//! ```
//! use lahar::mesh::{Mesh, MeshSource};
//! use lahar::mesh_order::{hilbert_order, mean_neighbour_distance};
//! let src = MeshSource::rectangle(0.0, 0.0, 100.0, 20.0, 100, 20, 0.2);
//! let ordered = hilbert_order(&src);
//! let (a, _) = Mesh::build(&src).unwrap();
//! let (b, _) = Mesh::build(&ordered).unwrap();
//! assert_eq!(a.n_cells(), b.n_cells());
//! assert!((a.total_area() - b.total_area()).abs() < 1e-9);
//! // neighbours are closer in index along the curve than along the rows of the rectangle
//! assert!(mean_neighbour_distance(&b) < mean_neighbour_distance(&a));
//! ```

use crate::mesh::{Mesh, MeshSource};

/// Bits per axis of the Hilbert grid.
pub const HILBERT_BITS: u32 = 16;

/// Hilbert index of the grid point (x, y) on a 2^bits × 2^bits grid.
pub fn hilbert_index(bits: u32, mut x: u64, mut y: u64) -> u64 {
    let n = 1u64 << bits;
    let mut d = 0u64;
    let mut s = n / 2;
    while s > 0 {
        let rx = u64::from(x & s > 0);
        let ry = u64::from(y & s > 0);
        d += s * s * ((3 * rx) ^ ry);
        // rotate the quadrant so the curve is continuous
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

/// The Hilbert order of the triangles of `src`: `perm[new] = old` triangle index.
/// Triangles referencing a missing node keep their place relative to each other at the end
/// (the mesh build reports them).
pub fn hilbert_permutation(src: &MeshSource) -> Vec<usize> {
    let nn = src.nodes.len();
    let centroid = |t: &[usize; 3]| -> Option<[f64; 2]> {
        if t.iter().any(|&i| i >= nn) {
            return None;
        }
        let p = t.map(|i| src.nodes[i]);
        Some([
            (p[0][0] + p[1][0] + p[2][0]) / 3.0,
            (p[0][1] + p[1][1] + p[2][1]) / 3.0,
        ])
    };
    let cents: Vec<Option<[f64; 2]>> = src.triangles.iter().map(|(t, _)| centroid(t)).collect();
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for c in cents.iter().flatten() {
        x0 = x0.min(c[0]);
        y0 = y0.min(c[1]);
        x1 = x1.max(c[0]);
        y1 = y1.max(c[1]);
    }
    let side = (x1 - x0).max(y1 - y0);
    let cells = ((1u64 << HILBERT_BITS) - 1) as f64;
    let scale = if side > 0.0 && side.is_finite() {
        cells / side
    } else {
        0.0
    };
    let mut keys: Vec<(u64, usize)> = cents
        .iter()
        .enumerate()
        .map(|(i, c)| match c {
            Some(c) if c[0].is_finite() && c[1].is_finite() => {
                let gx = ((c[0] - x0) * scale).clamp(0.0, cells) as u64;
                let gy = ((c[1] - y0) * scale).clamp(0.0, cells) as u64;
                (hilbert_index(HILBERT_BITS, gx, gy), i)
            }
            _ => (u64::MAX, i),
        })
        .collect();
    keys.sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// `src` with its triangles in Hilbert order of their centroids (nodes, segments and each
/// triangle's element tag unchanged).
pub fn hilbert_order(src: &MeshSource) -> MeshSource {
    let perm = hilbert_permutation(src);
    MeshSource {
        origin_name: src.origin_name.clone(),
        nodes: src.nodes.clone(),
        triangles: perm.iter().map(|&i| src.triangles[i]).collect(),
        segments: src.segments.clone(),
    }
}

/// [`hilbert_order`] taking the source by value (no copy of the nodes and segments).
pub fn into_hilbert_order(mut src: MeshSource) -> MeshSource {
    let perm = hilbert_permutation(&src);
    src.triangles = perm.iter().map(|&i| src.triangles[i]).collect();
    src
}

/// The order in which the cells of a loaded mesh are numbered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CellOrder {
    /// Along the Hilbert curve of the centroids ([`hilbert_order`]): what
    /// [`crate::gmsh::load_mesh`] uses, so every run gets the cache-friendly order.
    #[default]
    Hilbert,
    /// The order of the triangles in the file (for comparisons and debugging).
    File,
}

impl CellOrder {
    /// `src` renumbered in this order.
    pub fn apply(self, src: MeshSource) -> MeshSource {
        match self {
            CellOrder::Hilbert => into_hilbert_order(src),
            CellOrder::File => src,
        }
    }
}

/// Locality measure: the mean |c − j| over the cell pairs (c, j) of the interior edges.
pub fn mean_neighbour_distance(mesh: &Mesh) -> f64 {
    let ni = mesh.n_interior;
    if ni == 0 {
        return 0.0;
    }
    mesh.edge_cells[..ni]
        .iter()
        .map(|&[a, b]| (a as f64 - b as f64).abs())
        .sum::<f64>()
        / ni as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hilbert_index_is_a_bijection_on_a_small_grid_and_continuous() {
        let bits = 3;
        let n = 1u64 << bits;
        let mut seen = vec![None; (n * n) as usize];
        for x in 0..n {
            for y in 0..n {
                let d = hilbert_index(bits, x, y) as usize;
                assert!(seen[d].is_none(), "index {d} twice");
                seen[d] = Some((x, y));
            }
        }
        // consecutive indices are grid neighbours (the curve never jumps)
        for w in seen.windows(2) {
            let (a, b) = (w[0].unwrap(), w[1].unwrap());
            let dist = a.0.abs_diff(b.0) + a.1.abs_diff(b.1);
            assert_eq!(dist, 1, "{a:?} -> {b:?}");
        }
    }

    #[test]
    fn reordering_keeps_the_mesh_and_improves_locality() {
        // a mesh in a bad (pseudo-random) triangle order
        let mut src = MeshSource::rectangle(0.0, 0.0, 50.0, 10.0, 60, 12, 0.2);
        let n = src.triangles.len();
        let mut shuffled = Vec::with_capacity(n);
        let mut k = 0usize;
        for _ in 0..n {
            k = (k + 7919) % n; // 7919 is prime and does not divide n
            shuffled.push(src.triangles[k]);
        }
        src.triangles = shuffled;
        let perm = hilbert_permutation(&src);
        let mut sorted = perm.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "not a permutation");
        let (a, _) = Mesh::build(&src).unwrap();
        let (b, _) = Mesh::build(&hilbert_order(&src)).unwrap();
        assert_eq!(a.n_cells(), b.n_cells());
        assert_eq!(a.n_interior, b.n_interior);
        assert_eq!(a.n_edges(), b.n_edges());
        assert!((a.total_area() - b.total_area()).abs() < 1e-12 * a.total_area());
        let mut ta = a.element_tag.clone();
        let mut tb = b.element_tag.clone();
        ta.sort_unstable();
        tb.sort_unstable();
        assert_eq!(ta, tb, "element tags must be carried");
        let (da, db) = (mean_neighbour_distance(&a), mean_neighbour_distance(&b));
        println!("mean neighbour index distance: shuffled {da:.1}, Hilbert {db:.1}");
        // measured: shuffled 473, Hilbert 16.2
        assert!(db < 0.05 * da, "Hilbert {db} vs shuffled {da}");
        assert!(db < 30.0, "Hilbert order neighbour distance {db}");
    }

    #[test]
    fn solution_does_not_depend_on_the_order() {
        use crate::boundary::BoundaryCondition;
        use crate::solver::SwState;
        use crate::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields};
        let src = MeshSource::rectangle(0.0, 0.0, 20.0, 4.0, 40, 8, 0.2);
        let mut depth_by_tag = Vec::new();
        for s in [src.clone(), hilbert_order(&src)] {
            let (m, _) = Mesh::build(&s).unwrap();
            let n = m.n_cells();
            let mut st = SwState::zeros(n);
            for c in 0..n {
                st.h[c] = if m.cell_centroid[c][0] < 10.0 {
                    1.0
                } else {
                    0.1
                };
            }
            let mut solver = ShallowWaterSolver::new(
                &m,
                StaticFields {
                    bed: vec![0.0; n],
                    friction: Friction::None,
                },
                vec![BoundaryCondition::Wall; m.boundary_tags.len()],
                SchemeOptions {
                    order: Order::Second,
                    parallel: false,
                    ..Default::default()
                },
                st,
            );
            for _ in 0..40 {
                solver.step(f64::INFINITY).unwrap();
            }
            let mut v: Vec<(u64, f64)> = (0..n)
                .map(|c| (m.element_tag[c], solver.state.h[c]))
                .collect();
            v.sort_by_key(|p| p.0);
            depth_by_tag.push(v);
        }
        let err = depth_by_tag[0]
            .iter()
            .zip(&depth_by_tag[1])
            .map(|(a, b)| {
                assert_eq!(a.0, b.0);
                (a.1 - b.1).abs()
            })
            .fold(0.0, f64::max);
        // only the summation order and edge orientations differ: round-off
        assert!(err < 1e-12, "max depth difference {err:e}");
    }

    /// `meshes/channel_1.msh` (the 100 m × 20 m dam-break channel) in file order and in the
    /// order `load_mesh` gives it.
    fn channel_both_orders() -> (Mesh, Mesh, Vec<usize>) {
        use crate::gmsh::{load_mesh, load_mesh_in_order, read_msh};
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("meshes/channel_1.msh");
        let (file, _) = load_mesh_in_order(&p, CellOrder::File).unwrap();
        let (hilbert, _) = load_mesh(&p).unwrap();
        let perm = hilbert_permutation(&read_msh(&p).unwrap());
        (file, hilbert, perm)
    }

    #[test]
    fn loaded_meshes_are_the_file_meshes_renumbered() {
        let (a, b, perm) = channel_both_orders();
        assert_eq!(a.n_cells(), b.n_cells());
        assert_eq!(a.n_interior, b.n_interior);
        assert_eq!(a.n_edges(), b.n_edges());
        assert_eq!(a.nodes, b.nodes, "nodes are not renumbered");
        // the same area to round-off (summation order only)
        assert!((a.total_area() - b.total_area()).abs() < 1e-12 * a.total_area());
        // the same triangles: cell `new` of the loaded mesh is cell perm[new] of the file,
        // same nodes in the same (anticlockwise) order, same area, same element tag
        for (new, &old) in perm.iter().enumerate() {
            assert_eq!(b.triangles[new], a.triangles[old], "cell {new}");
            assert_eq!(b.element_tag[new], a.element_tag[old]);
            assert_eq!(b.cell_area[new], a.cell_area[old]);
            assert_eq!(b.cell_centroid[new], a.cell_centroid[old]);
        }
        // the same edges (as node pairs), with the same boundary tags
        let edges = |m: &Mesh| {
            let mut v: Vec<([u32; 2], Option<String>)> = (0..m.n_edges())
                .map(|e| {
                    let [p, q] = m.edge_nodes[e];
                    let tag =
                        (e >= m.n_interior).then(|| m.boundary_tags[m.boundary_tag_of(e)].clone());
                    ([p.min(q), p.max(q)], tag)
                })
                .collect();
            v.sort();
            v
        };
        assert_eq!(edges(&a), edges(&b));
        let (da, db) = (mean_neighbour_distance(&a), mean_neighbour_distance(&b));
        println!(
            "channel_1.msh mean neighbour index distance: file order {da:.1}, Hilbert {db:.1}"
        );
        assert!(db < da, "Hilbert {db} vs file {da}");
    }

    #[test]
    fn dam_break_on_the_loaded_mesh_matches_the_file_order_to_round_off() {
        use crate::boundary::BoundaryCondition;
        use crate::solver::SwState;
        use crate::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields};
        let (a, b, perm) = channel_both_orders();
        for order in [Order::First, Order::Second] {
            let run = |m: &Mesh| {
                let n = m.n_cells();
                let mut st = SwState::zeros(n);
                for c in 0..n {
                    st.h[c] = if m.centroid_world(c)[0] < 50.0 {
                        1.0
                    } else {
                        0.1
                    };
                }
                let mut s = ShallowWaterSolver::new(
                    m,
                    StaticFields {
                        bed: vec![0.0; n],
                        friction: Friction::None,
                    },
                    vec![BoundaryCondition::Wall; m.boundary_tags.len()],
                    SchemeOptions {
                        order,
                        parallel: false,
                        ..Default::default()
                    },
                    st,
                );
                for _ in 0..60 {
                    s.step(f64::INFINITY).unwrap();
                }
                (s.time, s.state)
            };
            let (ta, sa) = run(&a);
            let (tb, sb) = run(&b);
            // measured: max differences 2e-16 (order 1) and 1e-15 (order 2). Only the summation
            // order of the areas/CFL bound and the orientation of some
            // edges (which cell is first) differ: round-off, amplified mildly over 60 steps
            assert!((ta - tb).abs() < 1e-12 * ta, "time {ta} vs {tb}");
            let mut err = [0.0f64; 3];
            for (new, &old) in perm.iter().enumerate() {
                err[0] = err[0].max((sb.h[new] - sa.h[old]).abs());
                err[1] = err[1].max((sb.hu[new] - sa.hu[old]).abs());
                err[2] = err[2].max((sb.hv[new] - sa.hv[old]).abs());
            }
            println!(
                "{order:?} after 60 steps (t = {ta:.3} s): max |Δh|, |Δhu|, |Δhv| = {:.2e}, {:.2e}, {:.2e}", err[0], err[1], err[2]
            );
            assert!(err.iter().all(|&e| e < 1e-13), "{order:?}: {err:?}");
        }
    }
}
