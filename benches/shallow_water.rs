//! Criterion benchmarks of the shallow-water member: the interior edge-flux loop alone, one
//! whole time step, and a short whole run (dam break to 0.1 s), on the generated dam-break
//! meshes of `lahar bench` (about 10k, 50k and 200k triangles, Hilbert-ordered), first and
//! second order, 1 and 2 threads. Throughput is reported in cells per iteration, so
//! criterion's "elements/s" of `step` is the cell-update rate (cells × steps / s).
//!
//! Run: `cargo bench --bench shallow_water` (a subset: `cargo bench --bench shallow_water -- step/2`).
//! The two-phase members join with their own group once they exist (same meshes, same ids).

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use lahar::bench::dam_break_mesh;
use lahar::boundary::BoundaryCondition;
use lahar::mesh::Mesh;
use lahar::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

fn solver(mesh: &Mesh, order: Order, parallel: bool) -> ShallowWaterSolver<'_> {
    let n = mesh.n_cells();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = if mesh.cell_centroid[c][0] < 50.0 {
            1.0
        } else {
            0.1
        };
    }
    ShallowWaterSolver::new(
        mesh,
        StaticFields {
            bed: vec![0.0; n],
            friction: Friction::None,
        },
        vec![BoundaryCondition::Wall; mesh.boundary_tags.len()],
        SchemeOptions {
            order,
            parallel,
            ..Default::default()
        },
        st,
    )
}

fn benches(c: &mut Criterion) {
    let sizes = [10_000usize, 50_000, 200_000];
    let meshes: Vec<Mesh> = sizes.iter().map(|&n| dam_break_mesh(n)).collect();
    for (order, name) in [(Order::First, "1"), (Order::Second, "2")] {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut g = c.benchmark_group(format!("order{name}/threads{threads}"));
            g.sample_size(10);
            for mesh in &meshes {
                let n = mesh.n_cells();
                g.throughput(Throughput::Elements(n as u64));
                let mut s = pool.install(|| {
                    let mut s = solver(mesh, order, threads > 1);
                    for _ in 0..5 {
                        s.step(f64::INFINITY).unwrap();
                    }
                    s.prepare_edge_fluxes();
                    s
                });
                g.bench_function(BenchmarkId::new("flux", n), |b| {
                    b.iter(|| pool.install(|| s.edge_flux_pass()))
                });
                g.bench_function(BenchmarkId::new("step", n), |b| {
                    b.iter(|| pool.install(|| s.step(f64::INFINITY).unwrap()))
                });
                g.bench_function(BenchmarkId::new("run0.1s", n), |b| {
                    b.iter_batched(
                        || (),
                        |_| {
                            pool.install(|| {
                                let mut s = solver(mesh, order, threads > 1);
                                while s.time < 0.1 {
                                    s.step(0.1 - s.time).unwrap();
                                }
                                s.steps
                            })
                        },
                        BatchSize::PerIteration,
                    )
                });
            }
            g.finish();
        }
    }
}

criterion_group!(shallow_water, benches);
criterion_main!(shallow_water);
