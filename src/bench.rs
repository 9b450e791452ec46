//! `lahar bench`: cell-updates per second of the shallow-water solver.
//!
//! One cell-update is one cell advanced by one whole time step, all Runge–Kutta stages
//! included: `cells × steps / seconds`. The scene is the 2D dam break of the baseline in the
//! issues (100 m × 20 m channel, depth 1 m | 0.1 m, walls) on an irregular triangulated
//! rectangle. Each configuration runs a warm-up, then `repeats` timed runs of `steps` steps
//! from the same initial state; the median is reported.

use std::time::Instant;

use anyhow::Result;

use crate::boundary::BoundaryCondition;
use crate::flux::NumericalFlux;
use crate::mesh::{Mesh, MeshSource};
use crate::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

/// Arguments of `lahar bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// approximate cell counts of the meshes
    #[arg(long, value_delimiter = ',', default_values_t = vec![10_000usize, 50_000, 200_000])]
    pub cells: Vec<usize>,
    /// time steps per timed run
    #[arg(long, default_value_t = 50)]
    pub steps: u64,
    /// timed runs per configuration (the median is reported)
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// numerical flux
    #[arg(long, default_value = "hll")]
    pub flux: String,
}

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// cells
    pub cells: usize,
    /// order
    pub order: Order,
    /// threads
    pub threads: usize,
    /// median cell-updates per second
    pub median: f64,
    /// min and max over the repeats
    pub range: (f64, f64),
}

/// The benchmark dam-break mesh with about `cells` triangles.
pub fn dam_break_mesh(cells: usize) -> Mesh {
    let ny = ((cells as f64 / 10.0).sqrt().round() as usize).max(2);
    let nx = 5 * ny;
    Mesh::build(&MeshSource::rectangle(0.0, 0.0, 100.0, 20.0, nx, ny, 0.2))
        .expect("valid mesh")
        .0
}

/// Measure one configuration.
pub fn measure(
    mesh: &Mesh,
    order: Order,
    flux: NumericalFlux,
    threads: usize,
    steps: u64,
    repeats: usize,
) -> BenchRow {
    let n = mesh.n_cells();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        st.h[c] = if mesh.cell_centroid[c][0] < 50.0 {
            1.0
        } else {
            0.1
        };
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
    let opts = SchemeOptions {
        order,
        flux,
        parallel: threads > 1,
        ..Default::default()
    };
    let bcs = vec![BoundaryCondition::Wall; mesh.boundary_tags.len()];
    let mut rates = Vec::new();
    pool.install(|| {
        for rep in 0..=repeats {
            let mut s = ShallowWaterSolver::new(
                mesh,
                StaticFields {
                    bed: vec![0.0; n],
                    friction: Friction::None,
                },
                bcs.clone(),
                opts,
                st.clone(),
            );
            let t0 = Instant::now();
            for _ in 0..steps {
                s.step(f64::INFINITY).expect("benchmark step");
            }
            let sec = t0.elapsed().as_secs_f64();
            if rep > 0 {
                rates.push(n as f64 * steps as f64 / sec);
            }
        }
    });
    rates.sort_by(|a, b| a.partial_cmp(b).unwrap());
    BenchRow {
        cells: n,
        order,
        threads,
        median: rates[rates.len() / 2],
        range: (rates[0], rates[rates.len() - 1]),
    }
}

/// Run the benchmark table and print it (Markdown).
pub fn run(args: &BenchArgs) -> Result<()> {
    let flux = match args.flux.as_str() {
        "hll" => NumericalFlux::Hll,
        "rusanov" => NumericalFlux::Rusanov,
        "hllc" => NumericalFlux::Hllc,
        f => anyhow::bail!("--flux {f}: expected hll, rusanov or hllc"),
    };
    let all = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut threads = vec![1];
    if all > 1 {
        threads.push(all);
    }
    println!(
        "lahar bench: shallow-water dam break, flux {}, {} steps per run, median of {} runs",
        flux.name(),
        args.steps,
        args.repeats
    );
    println!("| cells | order | threads | cell-updates/s (median) | min – max |");
    println!("|------:|------:|--------:|------------------------:|----------:|");
    for &c in &args.cells {
        let mesh = dam_break_mesh(c);
        for order in [Order::First, Order::Second] {
            for &t in &threads {
                let r = measure(&mesh, order, flux, t, args.steps, args.repeats);
                println!(
                    "| {} | {} | {} | {:.3e} | {:.2e} – {:.2e} |",
                    r.cells,
                    if order == Order::First { 1 } else { 2 },
                    t,
                    r.median,
                    r.range.0,
                    r.range.1
                );
            }
        }
    }
    Ok(())
}
