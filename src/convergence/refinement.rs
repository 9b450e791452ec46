//! Uniform refinement of a triangle mesh: every triangle is split into four at its edge
//! midpoints, so the family of meshes is nested and the refinement ratio is exactly 2.
//!
//! With the corners `a, b, c` of an anticlockwise triangle and the edge midpoints
//! `m_ab, m_bc, m_ca`, the children are `(a, m_ab, m_ca)`, `(m_ab, b, m_bc)`,
//! `(m_ca, m_bc, c)` and the middle one `(m_ab, m_bc, m_ca)`, all anticlockwise and each with a
//! quarter of the parent's area. Each boundary edge becomes two boundary segments carrying the
//! parent edge's boundary tag. The z coordinate of a midpoint node is the mean of its edge's
//! end nodes (linear interpolation along the edge), so a bed taken from the mesh nodes is
//! the piecewise-linear bed of the parent mesh.
//!
//! Refinement keeps the polygon of the parent mesh: a curved boundary is not moved onto the
//! curve (the domain is the parent's polygon on every level).
//!
//! ```
//! use lahar::mesh::{Mesh, MeshSource};
//! use lahar::convergence::refinement::refine_uniform;
//! let (m0, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 2.0, 1.0, 2, 1, 0.0)).unwrap();
//! let (m1, _) = Mesh::build(&refine_uniform(&m0)).unwrap();
//! assert_eq!(m1.n_cells(), 4 * m0.n_cells());
//! assert!((m1.total_area() - m0.total_area()).abs() < 1e-14);
//! ```

use crate::mesh::{Mesh, MeshSource};

/// The [`MeshSource`] of a built mesh: world node coordinates (with z), the triangles as
/// stored (anticlockwise; element tags kept) and one tagged segment per boundary edge.
pub fn mesh_source_of(mesh: &Mesh) -> MeshSource {
    let nodes = world_nodes(mesh);
    let triangles = mesh
        .triangles
        .iter()
        .zip(&mesh.element_tag)
        .map(|(t, &tag)| ([t[0] as usize, t[1] as usize, t[2] as usize], tag))
        .collect();
    let mut boundary: Vec<usize> = (mesh.n_interior..mesh.n_edges()).collect();
    // grouped by tag index, so that the rebuilt mesh lists its tags in the same order
    boundary.sort_by_key(|&e| mesh.boundary_tag_of(e));
    let segments = boundary
        .into_iter()
        .map(|e| {
            let [a, b] = mesh.edge_nodes[e];
            (
                [a as usize, b as usize],
                mesh.boundary_tags[mesh.boundary_tag_of(e)].clone(),
            )
        })
        .collect();
    MeshSource::new(&mesh.source_name, nodes, triangles, segments)
}

fn world_nodes(mesh: &Mesh) -> Vec<[f64; 3]> {
    mesh.nodes
        .iter()
        .zip(&mesh.node_z)
        .map(|(p, &z)| [p[0] + mesh.origin[0], p[1] + mesh.origin[1], z])
        .collect()
}

/// One level of uniform refinement of `mesh` (see the module documentation). The new
/// triangles are numbered 1, 2, … (children of cell `c` are `4c + 1 … 4c + 4`); the source is
/// named `<parent name> (refined ×2)`.
pub fn refine_uniform(mesh: &Mesh) -> MeshSource {
    let n_nodes = mesh.n_nodes();
    let mut nodes = world_nodes(mesh);
    nodes.reserve(mesh.n_edges());
    // one midpoint node per edge, node index n_nodes + e
    for e in 0..mesh.n_edges() {
        let [a, b] = mesh.edge_nodes[e];
        let (pa, pb) = (nodes[a as usize], nodes[b as usize]);
        nodes.push([
            0.5 * (pa[0] + pb[0]),
            0.5 * (pa[1] + pb[1]),
            0.5 * (pa[2] + pb[2]),
        ]);
    }
    let mid = |e: u32| n_nodes + e as usize;
    let mut triangles = Vec::with_capacity(4 * mesh.n_cells());
    for (c, t) in mesh.triangles.iter().enumerate() {
        let [a, b, cc] = [t[0] as usize, t[1] as usize, t[2] as usize];
        // cell_edges are (n0,n1), (n1,n2), (n2,n0)
        let [e_ab, e_bc, e_ca] = mesh.cell_edges[c];
        let (m_ab, m_bc, m_ca) = (mid(e_ab), mid(e_bc), mid(e_ca));
        let base = 4 * c as u64;
        triangles.push(([a, m_ab, m_ca], base + 1));
        triangles.push(([m_ab, b, m_bc], base + 2));
        triangles.push(([m_ca, m_bc, cc], base + 3));
        triangles.push(([m_ab, m_bc, m_ca], base + 4));
    }
    let mut segments = Vec::with_capacity(2 * (mesh.n_edges() - mesh.n_interior));
    let mut boundary: Vec<usize> = (mesh.n_interior..mesh.n_edges()).collect();
    // grouped by tag index, so that the refined mesh lists its tags in the same order
    boundary.sort_by_key(|&e| mesh.boundary_tag_of(e));
    for e in boundary {
        let [a, b] = mesh.edge_nodes[e];
        let tag = &mesh.boundary_tags[mesh.boundary_tag_of(e)];
        let m = mid(e as u32);
        segments.push(([a as usize, m], tag.clone()));
        segments.push(([m, b as usize], tag.clone()));
    }
    MeshSource::new(
        &format!("{} (refined ×2)", mesh.source_name),
        nodes,
        triangles,
        segments,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::CellLocator;

    fn jittered() -> Mesh {
        let mut src = MeshSource::rectangle(10.0, -5.0, 3.0, 2.0, 6, 4, 0.3);
        for p in &mut src.nodes {
            p[2] = 2.0 * p[0] - 3.0 * p[1] + 1.0;
        }
        Mesh::build(&src).unwrap().0
    }

    #[test]
    fn nested_quarters_with_tags_and_linear_z() {
        let m0 = jittered();
        let (m1, report) = Mesh::build(&refine_uniform(&m0)).unwrap();
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);
        assert_eq!(m1.n_cells(), 4 * m0.n_cells());
        assert_eq!(m1.n_nodes(), m0.n_nodes() + m0.n_edges());
        assert!((m1.total_area() / m0.total_area() - 1.0).abs() < 1e-14);
        // every child has a quarter of its parent's area and lies inside it
        let loc = CellLocator::new(&m0);
        for c in 0..m1.n_cells() {
            let parent = c / 4;
            assert!((m1.cell_area[c] / m0.cell_area[parent] - 0.25).abs() < 1e-12);
            let p = m1.centroid_world(c);
            assert_eq!(loc.locate(&m0, p[0], p[1]), Some(parent));
        }
        // boundary tags: each tag has twice as many edges, the same total length
        let counts0 = m0.boundary_edge_counts();
        let counts1 = m1.boundary_edge_counts();
        for ((t0, n0), (t1, n1)) in counts0.iter().zip(&counts1) {
            assert_eq!(t0, t1);
            assert_eq!(2 * n0, *n1, "tag {t0}");
        }
        // z is linear, so the interpolated midpoints are exact
        for (k, p) in m1.nodes.iter().enumerate() {
            let w = m1.to_world(*p);
            let z = 2.0 * w[0] - 3.0 * w[1] + 1.0;
            assert!((m1.node_z[k] - z).abs() < 1e-12);
        }
        // the representative size halves exactly
        let h = |m: &Mesh| (m.total_area() / m.n_cells() as f64).sqrt();
        assert!((h(&m0) / h(&m1) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn source_round_trip_keeps_the_geometry() {
        let m0 = jittered();
        let (m, _) = Mesh::build(&mesh_source_of(&m0)).unwrap();
        assert_eq!(m.n_cells(), m0.n_cells());
        assert_eq!(m.boundary_edge_counts(), m0.boundary_edge_counts());
        assert_eq!(m.cell_area, m0.cell_area);
    }
}
