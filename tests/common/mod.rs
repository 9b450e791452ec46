//! Helpers shared by the solver tests.
#![allow(dead_code)]

use std::path::PathBuf;

use lahar::boundary::BoundaryCondition;
use lahar::mesh::Mesh;
use lahar::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

/// A mesh shipped in `meshes/`.
pub fn shipped_mesh(name: &str) -> Mesh {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("meshes")
        .join(name);
    lahar::gmsh::load_mesh(&p)
        .unwrap_or_else(|e| panic!("{e}"))
        .0
}

/// Walls on every boundary tag.
pub fn walls(m: &Mesh) -> Vec<BoundaryCondition> {
    vec![BoundaryCondition::Wall; m.boundary_tags.len()]
}

/// A solver with no friction.
pub fn solver<'m>(
    m: &'m Mesh,
    bed: Vec<f64>,
    st: SwState,
    order: Order,
    bcs: Vec<BoundaryCondition>,
) -> ShallowWaterSolver<'m> {
    let opts = SchemeOptions {
        order,
        ..Default::default()
    };
    ShallowWaterSolver::new(
        m,
        StaticFields {
            bed,
            friction: Friction::None,
        },
        bcs,
        opts,
        st,
    )
}

/// Advance to exactly `t_end`.
pub fn run_to(s: &mut ShallowWaterSolver, t_end: f64) {
    while s.time < t_end {
        let dt = t_end - s.time;
        s.step(dt).unwrap_or_else(|e| panic!("{e}"));
        if t_end - s.time < 1e-12 * t_end {
            break;
        }
    }
}

/// Area-weighted L1 norm of `f(cell)` over the mesh divided by the total area.
pub fn l1(m: &Mesh, f: impl Fn(usize) -> f64) -> f64 {
    (0..m.n_cells())
        .map(|c| m.cell_area[c] * f(c).abs())
        .sum::<f64>()
        / m.total_area()
}

/// Observed orders between consecutive errors with refinement ratio 2.
pub fn orders(errs: &[f64]) -> Vec<f64> {
    errs.windows(2).map(|w| (w[0] / w[1]).log2()).collect()
}

/// Bed and initial state of Thacker's planar oscillation `th` at t = 0 on `m` (values at
/// the cell centroids; velocity only where wet).
#[allow(dead_code)]
pub fn thacker_initial(m: &Mesh, th: &lahar::exact::thacker::ThackerPlanar) -> (Vec<f64>, SwState) {
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.centroid_world(c);
            th.bed(p[0], p[1])
        })
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        let p = m.centroid_world(c);
        let h = th.depth(p[0], p[1], 0.0);
        let v = th.velocity(p[0], p[1], 0.0);
        st.h[c] = h;
        if h > 0.0 {
            st.hu[c] = h * v[0];
            st.hv[c] = h * v[1];
        }
    }
    (bed, st)
}
