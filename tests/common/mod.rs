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

/// A channel [0, 100] × [0, 4] m of `nx × ny` quads (two triangles each) whose columns are
/// graded along x, spacing ratio 8 between the middle (x = 50 m, finest) and the ends:
/// `dx/dξ ∝ 1 + 7 (2ξ − 1)²` (the local-time-stepping tests).
pub fn graded_channel(nx: usize, ny: usize) -> Mesh {
    let mut src = lahar::mesh::MeshSource::rectangle(0.0, 0.0, 1.0, 4.0, nx, ny, 0.0);
    for p in src.nodes.iter_mut() {
        let xi = p[0];
        let s = 2.0 * xi - 1.0;
        // ∫ (1 + 7 s²) dξ, scaled to [0, 100]
        p[0] = 30.0 * (xi + 7.0 * (s * s * s + 1.0) / 6.0);
    }
    Mesh::build(&src).unwrap_or_else(|e| panic!("{e}")).0
}

/// A dam break at x = 50 m (depth 1 m | `h_r`) on a flat bed with walls and no friction.
pub fn dam_break_solver<'m>(m: &'m Mesh, h_r: f64, o: SchemeOptions) -> ShallowWaterSolver<'m> {
    let n = m.n_cells();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = if m.centroid_world(c)[0] < 50.0 {
            1.0
        } else {
            h_r
        };
    }
    ShallowWaterSolver::new(
        m,
        StaticFields {
            bed: vec![0.0; n],
            friction: Friction::None,
        },
        walls(m),
        o,
        st,
    )
}

/// The lake at rest at η = 0.5 m over bumps that emerge (shorelines) and a trough on the
/// graded channel (100 × 8), Manning 0.03, walls, solved with `o` for 200 steps of up to
/// 10 s: (max |η − η₀| over wet cells, max |hu|, |hv|, cells per level of the run).
pub fn lake_at_rest_on_graded_channel(o: SchemeOptions) -> (f64, f64, Vec<u64>) {
    let m = graded_channel(100, 8);
    let n = m.n_cells();
    let eta0 = 0.5;
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.centroid_world(c);
            // bumps that emerge (shorelines) and a deep trough: very different speeds
            0.8 * (-((p[0] - 30.0) / 4.0).powi(2)).exp() + 0.3 * (p[1] * 1.3).sin()
                - 0.4 * (-((p[0] - 70.0) / 8.0).powi(2)).exp()
        })
        .collect();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = (eta0 - bed[c]).max(0.0);
    }
    assert!(st.h.iter().any(|&h| h == 0.0), "no dry cell");
    let mut s = ShallowWaterSolver::new(
        &m,
        StaticFields {
            bed: bed.clone(),
            friction: Friction::Manning(vec![0.03; n]),
        },
        walls(&m),
        o,
        st,
    );
    for _ in 0..200 {
        s.step(10.0).unwrap();
    }
    let mut worst: f64 = 0.0;
    let mut worst_q: f64 = 0.0;
    for i in 0..n {
        if s.state.h[i] > 0.0 {
            worst = worst.max((s.state.h[i] + bed[i] - eta0).abs());
        }
        worst_q = worst_q.max(s.state.hu[i].abs()).max(s.state.hv[i].abs());
    }
    let levels = s.lts_counters.cells_per_level.to_vec();
    println!(
        "lake at rest: cells per level {:?}, max |η − η0| = {worst:.2e} m, max |q| = {worst_q:.2e} m²/s",
        &levels[..4]
    );
    (worst, worst_q, levels)
}

/// Thacker's planar oscillation over one period on the shipped meshes 0.1 and 0.05, with
/// `opts(1)` (global step) and `opts(4)` (four levels): asserts the volume to 1e-12 and that
/// the four-level L1 depth error is at most 10 % above the global one.
pub fn thacker_lts_against_global(opts: impl Fn(u32) -> SchemeOptions) {
    use lahar::exact::thacker::ThackerPlanar;
    let th = ThackerPlanar::default();
    for name in ["thacker_0.1.msh", "thacker_0.05.msh"] {
        let m = shipped_mesh(name);
        let (bed, st) = thacker_initial(&m, &th);
        let t_end = th.period();
        let mut errs = Vec::new();
        for levels in [1, 4] {
            let mut s = ShallowWaterSolver::new(
                &m,
                StaticFields {
                    bed: bed.clone(),
                    friction: Friction::None,
                },
                walls(&m),
                opts(levels),
                st.clone(),
            );
            let v0 = s.volume();
            run_to(&mut s, t_end);
            let dv = (s.volume() - v0).abs() / v0;
            let e = l1(&m, |c| {
                let p = m.centroid_world(c);
                s.state.h[c] - th.depth(p[0], p[1], t_end)
            });
            let c = s.lts_counters;
            println!(
                "Thacker {name}, {levels} level(s): L1(h) = {e:.4e} m, {} steps/cycles, cells per level {:?}, {} rejected, {} fallbacks, volume drift {dv:.1e}",
                s.steps,
                &c.cells_per_level[..4],
                s.rejected_steps,
                s.predictor_fallbacks
            );
            assert!(dv < 1e-12, "{name}: volume drift {dv:e}");
            errs.push(e);
        }
        assert!(errs[1] <= 1.1 * errs[0], "{name}: {errs:?}");
    }
}
