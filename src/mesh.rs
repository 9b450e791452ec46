//! Finite-volume geometry of a 2D triangle mesh.
//!
//! A [`Mesh`] is built once from a [`MeshSource`] (nodes, triangles, tagged boundary
//! segments — whatever file format they came from) and is immutable afterwards. The solver
//! never looks at the file format; the physics never looks at the mesh.
//!
//! Layout (structure of arrays, partitionable by cell ranges):
//! * cells `0..n_cells`: [`Mesh::cell_area`], [`Mesh::cell_centroid`], [`Mesh::cell_edges`];
//! * edges `0..n_interior` are interior (two cells), edges `n_interior..n_edges` are on the
//!   boundary (one cell and a boundary tag, see [`Mesh::boundary_tag_of`]);
//! * [`Mesh::edge_normal`] is the unit normal pointing **out of the first cell**
//!   `edge_cells[e][0]` (into the second one for interior edges).
//!
//! Coordinates are stored relative to a local origin ([`Mesh::origin`]) so projected
//! coordinates (UTM northings of 10⁶–10⁷ m) lose no precision in areas and normals.
//!
//! ```
//! use lahar::mesh::{Mesh, MeshSource};
//! // the unit square split along a diagonal, all four sides tagged "wall"
//! let src = MeshSource::new(
//!     "square",
//!     vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
//!     vec![([0, 1, 2], 1), ([0, 2, 3], 2)],
//!     vec![([0, 1], "wall".into()), ([1, 2], "wall".into()),
//!          ([2, 3], "wall".into()), ([3, 0], "wall".into())],
//! );
//! let (mesh, report) = Mesh::build(&src).unwrap();
//! assert_eq!(mesh.n_cells(), 2);
//! assert_eq!(mesh.n_interior, 1);
//! assert!((mesh.total_area() - 1.0).abs() < 1e-15);
//! assert!(report.warnings.is_empty());
//! ```

use std::collections::HashMap;

use rstar::{RTree, RTreeObject, AABB};
use thiserror::Error;

/// Index of a cell (triangle) in the finite-volume mesh.
pub type CellId = u32;
/// Index of an edge.
pub type EdgeId = u32;

/// Raw mesh data as read from a file, before any geometry is computed.
#[derive(Debug, Clone)]
pub struct MeshSource {
    /// Where the mesh came from (file path or a name), used in error messages.
    pub origin_name: String,
    /// Node coordinates in the file's (world) frame: x, y, z (z is kept, e.g. a bed carried
    /// by the mesh nodes).
    pub nodes: Vec<[f64; 3]>,
    /// Triangles: node indices (0-based into `nodes`) and the element tag in the file.
    pub triangles: Vec<([usize; 3], u64)>,
    /// Boundary segments: node indices and the boundary tag (physical-group name).
    pub segments: Vec<([usize; 2], String)>,
}

impl MeshSource {
    /// Convenience constructor.
    pub fn new(
        origin_name: &str,
        nodes: Vec<[f64; 3]>,
        triangles: Vec<([usize; 3], u64)>,
        segments: Vec<([usize; 2], String)>,
    ) -> Self {
        Self {
            origin_name: origin_name.to_string(),
            nodes,
            triangles,
            segments,
        }
    }
}

impl MeshSource {
    /// A triangulated rectangle `[x0, x0+lx] × [y0, y0+ly]` with `nx × ny` quads, each split
    /// into two triangles along alternating diagonals; interior nodes are displaced by up to
    /// `jitter` times the spacing (deterministic pseudo-random), which makes the mesh
    /// irregular. Boundary tags: `south`, `east`, `north`, `west`. For tests and benchmarks;
    /// real scenes bring a gmsh mesh.
    pub fn rectangle(
        x0: f64,
        y0: f64,
        lx: f64,
        ly: f64,
        nx: usize,
        ny: usize,
        jitter: f64,
    ) -> Self {
        let (dx, dy) = (lx / nx as f64, ly / ny as f64);
        let id = |i: usize, j: usize| j * (nx + 1) + i;
        let mut nodes = Vec::with_capacity((nx + 1) * (ny + 1));
        for j in 0..=ny {
            for i in 0..=nx {
                let (mut x, mut y) = (x0 + i as f64 * dx, y0 + j as f64 * dy);
                if i > 0 && i < nx && j > 0 && j < ny && jitter > 0.0 {
                    // splitmix-style hash of the node index -> two numbers in [-1, 1]
                    let mut z = (id(i, j) as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
                    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
                    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
                    z ^= z >> 31;
                    let r1 = (z & 0xFFFF_FFFF) as f64 / u32::MAX as f64 * 2.0 - 1.0;
                    let r2 = (z >> 32) as f64 / u32::MAX as f64 * 2.0 - 1.0;
                    x += jitter * dx * r1;
                    y += jitter * dy * r2;
                }
                nodes.push([x, y, 0.0]);
            }
        }
        let mut triangles = Vec::with_capacity(2 * nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                if (i + j) % 2 == 0 {
                    triangles.push(([a, b, c], 0));
                    triangles.push(([a, c, d], 0));
                } else {
                    triangles.push(([a, b, d], 0));
                    triangles.push(([b, c, d], 0));
                }
            }
        }
        for (k, t) in triangles.iter_mut().enumerate() {
            t.1 = k as u64 + 1;
        }
        let mut segments = Vec::new();
        for i in 0..nx {
            segments.push(([id(i, 0), id(i + 1, 0)], "south".to_string()));
            segments.push(([id(i, ny), id(i + 1, ny)], "north".to_string()));
        }
        for j in 0..ny {
            segments.push(([id(0, j), id(0, j + 1)], "west".to_string()));
            segments.push(([id(nx, j), id(nx, j + 1)], "east".to_string()));
        }
        Self::new("rectangle", nodes, triangles, segments)
    }
}

/// Why a mesh could not be built. Every variant names the file and the offending element.
#[derive(Debug, Error)]
pub enum MeshError {
    /// The source has no triangles at all.
    #[error("{file}: the mesh has no triangles (2D cells); expected at least one 3-node triangle element")]
    NoTriangles {
        /// mesh file
        file: String,
    },
    /// A triangle references a node that does not exist.
    #[error("{file}: triangle element {element} references node index {node}, but the mesh has {n_nodes} nodes")]
    BadNode {
        /// mesh file
        file: String,
        /// element tag in the file
        element: u64,
        /// offending node index (0-based)
        node: usize,
        /// number of nodes
        n_nodes: usize,
    },
    /// A triangle has (nearly) zero area.
    #[error("{file}: triangle element {element} is degenerate (area {area:.3e} m² against longest edge {longest:.3e} m; nodes at {nodes:?}); expected a triangle with area > {rel:.0e}·longest²")]
    Degenerate {
        /// mesh file
        file: String,
        /// element tag in the file
        element: u64,
        /// signed area
        area: f64,
        /// longest edge length
        longest: f64,
        /// world coordinates of the nodes
        nodes: [[f64; 2]; 3],
        /// relative threshold used
        rel: f64,
    },
    /// More than two triangles share one edge.
    #[error("{file}: the edge between nodes {a} and {b} (at ({xa:.3}, {ya:.3})–({xb:.3}, {yb:.3})) is shared by more than two triangles (elements {elements:?}); a 2D mesh edge has one or two triangles")]
    NonManifold {
        /// mesh file
        file: String,
        /// node a (0-based)
        a: usize,
        /// node b (0-based)
        b: usize,
        /// coordinates
        xa: f64,
        /// coordinates
        ya: f64,
        /// coordinates
        xb: f64,
        /// coordinates
        yb: f64,
        /// element tags sharing it
        elements: Vec<u64>,
    },
    /// Too many cells or nodes for the 32-bit indices used by the solver.
    #[error("{file}: {what} count {count} exceeds the 32-bit index range")]
    TooLarge {
        /// mesh file
        file: String,
        /// "cell" or "edge"
        what: &'static str,
        /// the count
        count: usize,
    },
}

/// Things that were fixed or assumed while building the mesh (not errors).
#[derive(Debug, Clone, Default)]
pub struct BuildReport {
    /// Human-readable warnings, meant for the run log.
    pub warnings: Vec<String>,
    /// Number of clockwise triangles that were reoriented anticlockwise.
    pub reoriented: usize,
    /// Number of boundary edges that had no tagged segment and were tagged `unnamed`.
    pub untagged_boundary_edges: usize,
    /// Tagged segments that are not on the boundary of the triangulation (ignored).
    pub stray_segments: usize,
}

/// The finite-volume geometry of a triangle mesh. Immutable once built.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// Name of the source (file path), for messages.
    pub source_name: String,
    /// Local origin: world = local + origin.
    pub origin: [f64; 2],
    /// Node coordinates relative to `origin`.
    pub nodes: Vec<[f64; 2]>,
    /// Node z coordinate from the file (0 where the file has none).
    pub node_z: Vec<f64>,
    /// Triangles, anticlockwise, node indices.
    pub triangles: Vec<[u32; 3]>,
    /// Element tag of each cell in the source file.
    pub element_tag: Vec<u64>,
    /// Cell areas (m²).
    pub cell_area: Vec<f64>,
    /// Cell centroids relative to `origin`.
    pub cell_centroid: Vec<[f64; 2]>,
    /// The three edges of each cell, in the order (n0,n1), (n1,n2), (n2,n0).
    pub cell_edges: Vec<[EdgeId; 3]>,
    /// For each edge: first cell (the normal points out of it) and second cell
    /// (interior edges) or the boundary-tag index (boundary edges, `e >= n_interior`).
    pub edge_cells: Vec<[u32; 2]>,
    /// Edge end nodes.
    pub edge_nodes: Vec<[u32; 2]>,
    /// Unit normal out of `edge_cells[e][0]`.
    pub edge_normal: Vec<[f64; 2]>,
    /// Edge lengths (m).
    pub edge_length: Vec<f64>,
    /// Edge midpoints relative to `origin`.
    pub edge_midpoint: Vec<[f64; 2]>,
    /// Number of interior edges; they come first.
    pub n_interior: usize,
    /// Boundary tag names; boundary edges index into this.
    pub boundary_tags: Vec<String>,
}

/// Relative area threshold below which a triangle is degenerate: area < REL · longest².
pub const DEGENERATE_REL_AREA: f64 = 1e-10;

impl Mesh {
    /// Build the geometry, checking orientation, degeneracy and manifoldness.
    pub fn build(src: &MeshSource) -> Result<(Mesh, BuildReport), MeshError> {
        let file = src.origin_name.clone();
        if src.triangles.is_empty() {
            return Err(MeshError::NoTriangles { file });
        }
        if src.triangles.len() >= u32::MAX as usize / 2 {
            return Err(MeshError::TooLarge {
                file,
                what: "cell",
                count: src.triangles.len(),
            });
        }
        let n_nodes = src.nodes.len();
        let mut report = BuildReport::default();

        // Local origin: the lower-left corner of the node bounding box, rounded to a whole
        // kilometre so that it reads well in logs.
        let (mut xmin, mut ymin) = (f64::INFINITY, f64::INFINITY);
        for &[x, y, _] in &src.nodes {
            xmin = xmin.min(x);
            ymin = ymin.min(y);
        }
        let origin = if xmin.is_finite() {
            [
                (xmin / 1000.0).floor() * 1000.0,
                (ymin / 1000.0).floor() * 1000.0,
            ]
        } else {
            [0.0, 0.0]
        };
        let nodes: Vec<[f64; 2]> = src
            .nodes
            .iter()
            .map(|p| [p[0] - origin[0], p[1] - origin[1]])
            .collect();
        let node_z: Vec<f64> = src.nodes.iter().map(|p| p[2]).collect();

        let mut triangles = Vec::with_capacity(src.triangles.len());
        let mut element_tag = Vec::with_capacity(src.triangles.len());
        let mut cell_area = Vec::with_capacity(src.triangles.len());
        let mut cell_centroid = Vec::with_capacity(src.triangles.len());
        for &(t, tag) in &src.triangles {
            for &n in &t {
                if n >= n_nodes {
                    return Err(MeshError::BadNode {
                        file,
                        element: tag,
                        node: n,
                        n_nodes,
                    });
                }
            }
            let [a, b, c] = [nodes[t[0]], nodes[t[1]], nodes[t[2]]];
            let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            let l2 = |p: [f64; 2], q: [f64; 2]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
            let longest2 = l2(a, b).max(l2(b, c)).max(l2(c, a));
            if !(area2.abs() * 0.5 > DEGENERATE_REL_AREA * longest2) {
                let w = |p: [f64; 2]| [p[0] + origin[0], p[1] + origin[1]];
                return Err(MeshError::Degenerate {
                    file,
                    element: tag,
                    area: area2 * 0.5,
                    longest: longest2.sqrt(),
                    nodes: [w(a), w(b), w(c)],
                    rel: DEGENERATE_REL_AREA,
                });
            }
            let tri = if area2 < 0.0 {
                report.reoriented += 1;
                [t[0] as u32, t[2] as u32, t[1] as u32]
            } else {
                [t[0] as u32, t[1] as u32, t[2] as u32]
            };
            triangles.push(tri);
            element_tag.push(tag);
            cell_area.push(area2.abs() * 0.5);
            cell_centroid.push([(a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0]);
        }
        if report.reoriented > 0 {
            report.warnings.push(format!(
                "{file}: {} clockwise triangle(s) reoriented anticlockwise",
                report.reoriented
            ));
        }

        // Edges: key = sorted node pair.
        let key = |a: u32, b: u32| if a < b { (a, b) } else { (b, a) };
        let mut edge_map: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 2);
        // per raw edge: cells (first, second), with u32::MAX as "none"
        let mut raw_cells: Vec<[u32; 2]> = Vec::with_capacity(triangles.len() * 2);
        let mut raw_nodes: Vec<[u32; 2]> = Vec::with_capacity(triangles.len() * 2);
        let mut raw_cell_edges = vec![[0u32; 3]; triangles.len()];
        for (c, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let id = *edge_map.entry(key(a, b)).or_insert_with(|| {
                    raw_cells.push([u32::MAX, u32::MAX]);
                    raw_nodes.push([a, b]);
                    (raw_cells.len() - 1) as u32
                });
                let slot = &mut raw_cells[id as usize];
                if slot[0] == u32::MAX {
                    slot[0] = c as u32;
                } else if slot[1] == u32::MAX {
                    slot[1] = c as u32;
                } else {
                    let mut elements: Vec<u64> = triangles
                        .iter()
                        .enumerate()
                        .filter(|(_, t)| t.contains(&a) && t.contains(&b))
                        .map(|(i, _)| element_tag[i])
                        .collect();
                    elements.sort_unstable();
                    let (pa, pb) = (src.nodes[a as usize], src.nodes[b as usize]);
                    return Err(MeshError::NonManifold {
                        file,
                        a: a as usize,
                        b: b as usize,
                        xa: pa[0],
                        ya: pa[1],
                        xb: pb[0],
                        yb: pb[1],
                        elements,
                    });
                }
                raw_cell_edges[c][k] = id;
            }
        }

        // Boundary tags from segments.
        let mut boundary_tags: Vec<String> = Vec::new();
        let mut tag_index: HashMap<&str, u32> = HashMap::new();
        let mut seg_tag: HashMap<(u32, u32), u32> = HashMap::new();
        for (seg, name) in &src.segments {
            if seg[0] >= n_nodes || seg[1] >= n_nodes {
                report.stray_segments += 1;
                continue;
            }
            let t = *tag_index.entry(name.as_str()).or_insert_with(|| {
                boundary_tags.push(name.clone());
                (boundary_tags.len() - 1) as u32
            });
            seg_tag.insert(key(seg[0] as u32, seg[1] as u32), t);
        }

        // Renumber: interior edges first, then boundary edges.
        let n_raw = raw_cells.len();
        let mut new_id = vec![0u32; n_raw];
        let mut order: Vec<u32> = (0..n_raw as u32)
            .filter(|&e| raw_cells[e as usize][1] != u32::MAX)
            .collect();
        let n_interior = order.len();
        order.extend((0..n_raw as u32).filter(|&e| raw_cells[e as usize][1] == u32::MAX));
        for (new, &old) in order.iter().enumerate() {
            new_id[old as usize] = new as u32;
        }
        let mut unnamed: Option<u32> = None;
        let mut edge_cells = Vec::with_capacity(n_raw);
        let mut edge_nodes = Vec::with_capacity(n_raw);
        let mut edge_normal = Vec::with_capacity(n_raw);
        let mut edge_length = Vec::with_capacity(n_raw);
        let mut edge_midpoint = Vec::with_capacity(n_raw);
        let mut used_segments = 0usize;
        for (new, &old) in order.iter().enumerate() {
            let [c0, c1] = raw_cells[old as usize];
            let [a, b] = raw_nodes[old as usize];
            // Orient the edge so that (a -> b) runs anticlockwise around c0; then the outward
            // normal of c0 is (dy, -dx)/len.
            let tri = triangles[c0 as usize];
            let (a, b) = if (0..3).any(|k| tri[k] == a && tri[(k + 1) % 3] == b) {
                (a, b)
            } else {
                (b, a)
            };
            let (pa, pb) = (nodes[a as usize], nodes[b as usize]);
            let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
            let len = dx.hypot(dy);
            edge_nodes.push([a, b]);
            edge_normal.push([dy / len, -dx / len]);
            edge_length.push(len);
            edge_midpoint.push([0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1])]);
            if new < n_interior {
                edge_cells.push([c0, c1]);
            } else {
                let t = match seg_tag.get(&key(a, b)) {
                    Some(&t) => {
                        used_segments += 1;
                        t
                    }
                    None => {
                        report.untagged_boundary_edges += 1;
                        *unnamed.get_or_insert_with(|| {
                            boundary_tags.push("unnamed".to_string());
                            (boundary_tags.len() - 1) as u32
                        })
                    }
                };
                edge_cells.push([c0, t]);
            }
        }
        report.stray_segments += seg_tag.len().saturating_sub(used_segments);
        if report.untagged_boundary_edges > 0 {
            report.warnings.push(format!(
                "{file}: {} boundary edge(s) belong to no tagged boundary segment; tagged `unnamed` (treated as walls unless the scene says otherwise)",
                report.untagged_boundary_edges
            ));
        }
        if report.stray_segments > 0 {
            report.warnings.push(format!(
                "{file}: {} tagged line segment(s) do not lie on the boundary of the triangulation and were ignored",
                report.stray_segments
            ));
        }
        let cell_edges: Vec<[EdgeId; 3]> = raw_cell_edges
            .iter()
            .map(|e| {
                [
                    new_id[e[0] as usize],
                    new_id[e[1] as usize],
                    new_id[e[2] as usize],
                ]
            })
            .collect();

        Ok((
            Mesh {
                source_name: file,
                origin,
                nodes,
                node_z,
                triangles,
                element_tag,
                cell_area,
                cell_centroid,
                cell_edges,
                edge_cells,
                edge_nodes,
                edge_normal,
                edge_length,
                edge_midpoint,
                n_interior,
                boundary_tags,
            },
            report,
        ))
    }

    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.triangles.len()
    }
    /// Number of edges (interior + boundary).
    pub fn n_edges(&self) -> usize {
        self.edge_cells.len()
    }
    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.nodes.len()
    }
    /// Total area of all cells.
    pub fn total_area(&self) -> f64 {
        self.cell_area.iter().sum()
    }
    /// Boundary-tag index of a boundary edge (`e >= n_interior`).
    pub fn boundary_tag_of(&self, e: usize) -> usize {
        debug_assert!(e >= self.n_interior);
        self.edge_cells[e][1] as usize
    }
    /// Index of a boundary tag by name.
    pub fn tag_index(&self, name: &str) -> Option<usize> {
        self.boundary_tags.iter().position(|t| t == name)
    }
    /// Number of boundary edges per tag.
    pub fn boundary_edge_counts(&self) -> Vec<(String, usize)> {
        let mut counts = vec![0usize; self.boundary_tags.len()];
        for e in self.n_interior..self.n_edges() {
            counts[self.boundary_tag_of(e)] += 1;
        }
        self.boundary_tags.iter().cloned().zip(counts).collect()
    }
    /// World coordinates of a local point.
    pub fn to_world(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] + self.origin[0], p[1] + self.origin[1]]
    }
    /// Local coordinates of a world point.
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] - self.origin[0], p[1] - self.origin[1]]
    }
    /// World coordinates of a cell centroid.
    pub fn centroid_world(&self, c: usize) -> [f64; 2] {
        self.to_world(self.cell_centroid[c])
    }
    /// Node coordinates (local) of a cell.
    pub fn cell_nodes(&self, c: usize) -> [[f64; 2]; 3] {
        let t = self.triangles[c];
        [
            self.nodes[t[0] as usize],
            self.nodes[t[1] as usize],
            self.nodes[t[2] as usize],
        ]
    }
    /// Interior angles of a cell, in degrees.
    pub fn cell_angles_deg(&self, c: usize) -> [f64; 3] {
        let p = self.cell_nodes(c);
        let mut out = [0.0; 3];
        for k in 0..3 {
            let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
            let u = [b[0] - a[0], b[1] - a[1]];
            let v = [c[0] - a[0], c[1] - a[1]];
            let cross = u[0] * v[1] - u[1] * v[0];
            let dot = u[0] * v[0] + u[1] * v[1];
            out[k] = cross.abs().atan2(dot).to_degrees();
        }
        out
    }
    /// Neighbour across edge `e` of cell `c`, or `None` on the boundary.
    #[inline]
    pub fn neighbour(&self, c: usize, e: usize) -> Option<usize> {
        if e >= self.n_interior {
            return None;
        }
        let [a, b] = self.edge_cells[e];
        Some(if a as usize == c {
            b as usize
        } else {
            a as usize
        })
    }
    /// Sign of the edge normal seen from cell `c` (+1 if it points out of `c`).
    #[inline]
    pub fn normal_sign(&self, c: usize, e: usize) -> f64 {
        if self.edge_cells[e][0] as usize == c {
            1.0
        } else {
            -1.0
        }
    }
    /// Smallest inscribed-circle diameter-like length scale of each cell: 2·area/longest edge.
    pub fn cell_length_scale(&self, c: usize) -> f64 {
        let l = self.cell_edges[c]
            .iter()
            .map(|&e| self.edge_length[e as usize])
            .fold(0.0, f64::max);
        2.0 * self.cell_area[c] / l
    }
    /// Geometry statistics for `lahar mesh-info` and the run log.
    pub fn stats(&self) -> MeshStats {
        let mut s = MeshStats {
            n_cells: self.n_cells(),
            n_nodes: self.n_nodes(),
            n_edges: self.n_edges(),
            n_boundary_edges: self.n_edges() - self.n_interior,
            total_area: self.total_area(),
            min_area: f64::INFINITY,
            max_area: 0.0,
            min_angle: f64::INFINITY,
            max_angle: 0.0,
            cells_below_5deg: 0,
            min_edge: f64::INFINITY,
            max_edge: 0.0,
        };
        for c in 0..self.n_cells() {
            s.min_area = s.min_area.min(self.cell_area[c]);
            s.max_area = s.max_area.max(self.cell_area[c]);
            let a = self.cell_angles_deg(c);
            let mn = a[0].min(a[1]).min(a[2]);
            s.min_angle = s.min_angle.min(mn);
            s.max_angle = s.max_angle.max(a[0].max(a[1]).max(a[2]));
            if mn < 5.0 {
                s.cells_below_5deg += 1;
            }
        }
        for &l in &self.edge_length {
            s.min_edge = s.min_edge.min(l);
            s.max_edge = s.max_edge.max(l);
        }
        s
    }
    /// World bounding box of the nodes: (xmin, ymin, xmax, ymax).
    pub fn bbox_world(&self) -> [f64; 4] {
        let mut b = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &self.nodes {
            b[0] = b[0].min(p[0]);
            b[1] = b[1].min(p[1]);
            b[2] = b[2].max(p[0]);
            b[3] = b[3].max(p[1]);
        }
        [
            b[0] + self.origin[0],
            b[1] + self.origin[1],
            b[2] + self.origin[0],
            b[3] + self.origin[1],
        ]
    }
}

/// Summary statistics of a mesh.
#[derive(Debug, Clone)]
pub struct MeshStats {
    /// cells
    pub n_cells: usize,
    /// nodes
    pub n_nodes: usize,
    /// edges
    pub n_edges: usize,
    /// boundary edges
    pub n_boundary_edges: usize,
    /// total area (m²)
    pub total_area: f64,
    /// smallest cell area
    pub min_area: f64,
    /// largest cell area
    pub max_area: f64,
    /// smallest interior angle (degrees)
    pub min_angle: f64,
    /// largest interior angle (degrees)
    pub max_angle: f64,
    /// cells with an angle below 5°
    pub cells_below_5deg: usize,
    /// shortest edge
    pub min_edge: f64,
    /// longest edge
    pub max_edge: f64,
}

struct CellBox {
    cell: u32,
    env: AABB<[f64; 2]>,
}
impl RTreeObject for CellBox {
    type Envelope = AABB<[f64; 2]>;
    fn envelope(&self) -> Self::Envelope {
        self.env
    }
}

/// Point location: which cell contains a point (R-tree of triangle bounding boxes).
pub struct CellLocator {
    tree: RTree<CellBox>,
}

impl CellLocator {
    /// Build the index for a mesh.
    pub fn new(mesh: &Mesh) -> Self {
        let boxes = (0..mesh.n_cells())
            .map(|c| {
                let p = mesh.cell_nodes(c);
                let lo = [
                    p[0][0].min(p[1][0]).min(p[2][0]),
                    p[0][1].min(p[1][1]).min(p[2][1]),
                ];
                let hi = [
                    p[0][0].max(p[1][0]).max(p[2][0]),
                    p[0][1].max(p[1][1]).max(p[2][1]),
                ];
                CellBox {
                    cell: c as u32,
                    env: AABB::from_corners(lo, hi),
                }
            })
            .collect();
        Self {
            tree: RTree::bulk_load(boxes),
        }
    }
    /// The cell containing the world point `(x, y)`, if any (points on a shared edge go to
    /// the lowest-numbered cell).
    pub fn locate(&self, mesh: &Mesh, x: f64, y: f64) -> Option<usize> {
        let p = mesh.to_local([x, y]);
        let mut best: Option<usize> = None;
        for cb in self
            .tree
            .locate_in_envelope_intersecting(AABB::from_point(p))
        {
            let c = cb.cell as usize;
            if point_in_triangle(p, mesh.cell_nodes(c)) && best.is_none_or(|b| c < b) {
                best = Some(c);
            }
        }
        best
    }
}

/// Closed point-in-triangle test (anticlockwise triangle), with a tiny relative tolerance.
pub fn point_in_triangle(p: [f64; 2], t: [[f64; 2]; 3]) -> bool {
    let scale = {
        let l = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() + (a[1] - b[1]).abs();
        l(t[0], t[1]).max(l(t[1], t[2])).max(l(t[2], t[0]))
    };
    let tol = -1e-12 * scale * scale;
    (0..3).all(|k| {
        let (a, b) = (t[k], t[(k + 1) % 3]);
        (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= tol
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(cw: bool) -> MeshSource {
        let t2 = if cw { [0, 3, 2] } else { [0, 2, 3] };
        MeshSource::new(
            "sq",
            vec![
                [0.0, 0.0, 0.0],
                [2.0, 0.0, 0.0],
                [2.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
            ],
            vec![([0, 1, 2], 10), (t2, 11)],
            vec![([0, 1], "south".into()), ([1, 2], "east".into())],
        )
    }

    #[test]
    fn closed_cells_and_outward_normals() {
        let (m, r) = Mesh::build(&square(true)).unwrap();
        assert_eq!(r.reoriented, 1);
        assert_eq!(r.untagged_boundary_edges, 2);
        assert!(m.tag_index("unnamed").is_some());
        for c in 0..m.n_cells() {
            let mut s = [0.0; 2];
            for &e in &m.cell_edges[c] {
                let e = e as usize;
                let sg = m.normal_sign(c, e);
                s[0] += sg * m.edge_length[e] * m.edge_normal[e][0];
                s[1] += sg * m.edge_length[e] * m.edge_normal[e][1];
                // normal points away from the centroid of c
                let d = [
                    m.edge_midpoint[e][0] - m.cell_centroid[c][0],
                    m.edge_midpoint[e][1] - m.cell_centroid[c][1],
                ];
                assert!(sg * (d[0] * m.edge_normal[e][0] + d[1] * m.edge_normal[e][1]) > 0.0);
            }
            assert!(s[0].abs() < 1e-14 && s[1].abs() < 1e-14);
        }
        assert!((m.total_area() - 2.0).abs() < 1e-14);
    }

    #[test]
    fn degenerate_is_an_error_naming_the_element() {
        let src = MeshSource::new(
            "deg.msh",
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            vec![([0, 1, 2], 42)],
            vec![],
        );
        let e = Mesh::build(&src).unwrap_err().to_string();
        assert!(e.contains("element 42") && e.contains("deg.msh"), "{e}");
    }

    #[test]
    fn non_manifold_is_an_error() {
        let src = MeshSource::new(
            "nm.msh",
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, -1.0, 0.0],
                [1.0, 1.0, 0.0],
            ],
            vec![([0, 1, 2], 1), ([0, 3, 1], 2), ([0, 1, 4], 3)],
            vec![],
        );
        assert!(matches!(
            Mesh::build(&src),
            Err(MeshError::NonManifold { .. })
        ));
    }

    #[test]
    fn locate_points() {
        let (m, _) = Mesh::build(&square(false)).unwrap();
        let loc = CellLocator::new(&m);
        assert_eq!(loc.locate(&m, 1.9, 0.1), Some(0));
        assert_eq!(loc.locate(&m, 0.1, 0.9), Some(1));
        assert_eq!(loc.locate(&m, 3.0, 0.5), None);
    }

    #[test]
    fn utm_origin_keeps_precision() {
        let (x0, y0) = (641_523.25, 2_157_811.5);
        let src = MeshSource::new(
            "utm",
            vec![[x0, y0, 0.0], [x0 + 0.01, y0, 0.0], [x0, y0 + 0.01, 0.0]],
            vec![([0, 1, 2], 1)],
            vec![],
        );
        let (m, _) = Mesh::build(&src).unwrap();
        // the input itself carries ~1e-10 m rounding of x0 + 0.01: relative 1e-7 on the area
        assert!((m.cell_area[0] / 0.5e-4 - 1.0).abs() < 1e-7);
        assert!(m.origin == [641_000.0, 2_157_000.0]);
    }
}
