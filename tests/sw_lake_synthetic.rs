//! Lake at rest with wet and dry cells over a rough synthetic bed on an irregular (jittered)
//! triangulation: after 200 steps every velocity is below 1e-10 m/s and the volume is
//! unchanged to round-off, at first and second order. (The real-DEM version is
//! sw_lake_at_rest.rs.)
use lahar::boundary::BoundaryCondition;
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::*;

#[test]
fn lake_at_rest_on_synthetic_bed() {
    let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 50, 10, 0.3)).unwrap();
    let n = m.n_cells();
    let bed: Vec<f64> = (0..n)
        .map(|c| {
            let p = m.cell_centroid[c];
            0.6 * (p[0] * 1.3).sin().abs() + 0.1 * p[1]
        })
        .collect();
    for order in [Order::First, Order::Second] {
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = (0.5 - bed[c]).max(0.0);
        }
        let opts = SchemeOptions {
            order,
            ..Default::default()
        };
        let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
        let mut s = ShallowWaterSolver::new(
            &m,
            StaticFields {
                bed: bed.clone(),
                friction: Friction::None,
            },
            bcs,
            opts,
            st,
        );
        let v0 = s.volume();
        for _ in 0..200 {
            s.step(1.0).unwrap();
        }
        let umax = (0..n)
            .map(|c| {
                let v = s.state.velocity(c, 1e-6);
                v[0].abs().max(v[1].abs())
            })
            .fold(0.0, f64::max);
        println!(
            "{order:?} umax {umax:e} dv {:e} t {}",
            (s.volume() - v0) / v0,
            s.time
        );
        assert!(umax < 1e-10, "{order:?}: {umax:e}");
        assert!(((s.volume() - v0) / v0).abs() < 1e-13);
    }
}
