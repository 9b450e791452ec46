//! Criterion benchmarks of the two-phase members: one whole time step of
//! [`lahar::solver::two_phase::TwoPhaseSolver`] for each member of the hierarchy on the
//! dam-break state of `lahar bench` ([`lahar::bench::two_phase_dam_break`], mixture layer
//! everywhere), and for the three-velocity member on the other layer sets (pure water, all
//! dry, half dry), next to one step of the shallow-water solver at order 1 on the same mesh.
//! Meshes: the generated dam-break meshes of about 10k, 50k and 200k triangles; 1 and 2
//! threads. Throughput is in cells per iteration, so criterion's "elements/s" is the
//! cell-update rate.
//!
//! Run: `cargo bench --bench two_phase` (a subset: `cargo bench --bench two_phase -- threads1`).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use lahar::bench::{dam_break_mesh, two_phase_dam_break, Member, TwoPhaseLayers, TWO_PHASE_DT_MAX};
use lahar::boundary::BoundaryCondition;
use lahar::mesh::Mesh;
use lahar::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

fn sw_solver(mesh: &Mesh, parallel: bool) -> ShallowWaterSolver<'_> {
    let n = mesh.n_cells();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = if mesh.centroid_world(c)[0] < 50.0 {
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
            order: Order::First,
            parallel,
            ..Default::default()
        },
        st,
    )
}

fn benches(c: &mut Criterion) {
    let sizes = [10_000usize, 50_000, 200_000];
    let meshes: Vec<Mesh> = sizes.iter().map(|&n| dam_break_mesh(n)).collect();
    let members = [
        Member::TpShallowWater,
        Member::TwoLayer,
        Member::SubmarineAvalanche,
        Member::DryGranular,
        Member::TwoVelocity,
        Member::ThreeVelocity,
    ];
    let variants = [
        TwoPhaseLayers::PureWater,
        TwoPhaseLayers::Dry,
        TwoPhaseLayers::HalfDry,
    ];
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut g = c.benchmark_group(format!("two_phase/threads{threads}"));
        g.sample_size(10);
        for mesh in &meshes {
            let n = mesh.n_cells();
            g.throughput(Throughput::Elements(n as u64));
            let mut sw = sw_solver(mesh, threads > 1);
            g.bench_function(BenchmarkId::new("sw-order1", n), |b| {
                b.iter(|| pool.install(|| sw.step(f64::INFINITY).unwrap()))
            });
            let runs = members
                .iter()
                .map(|&m| (m, TwoPhaseLayers::Mixture))
                .chain(variants.iter().map(|&l| (Member::ThreeVelocity, l)));
            for (member, layers) in runs {
                let tp = member.two_phase().unwrap();
                let mut s = two_phase_dam_break(mesh, tp, layers, threads > 1).unwrap();
                let id = format!("{}/{}", member.name(), layers.name());
                g.bench_function(BenchmarkId::new(id, n), |b| {
                    b.iter(|| pool.install(|| s.step(TWO_PHASE_DT_MAX).unwrap()))
                });
            }
        }
        g.finish();
    }
}

criterion_group!(two_phase, benches);
criterion_main!(two_phase);
