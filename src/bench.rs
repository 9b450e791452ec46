//! `lahar bench`: cell-updates per second of the solver kernels, and the fraction of the
//! machine's memory bandwidth they use.
//!
//! One **cell-update** is one cell advanced by one whole time step, all Runge–Kutta stages
//! included: `cells × steps / seconds`. Three kernels are timed ([`Kernel`]):
//! * `flux` — the interior edge-flux loop alone (hydrostatic reconstruction + numerical
//!   flux), reported as the cell-update rate a step would have if it cost only its
//!   `stages` flux passes: `cells / (stages · seconds per pass)`;
//! * `step` — whole time steps of a solver built beforehand (`--steps` per timed run);
//! * `run` — a whole short run: build the solver, advance to `--t-end`, and compute the L1
//!   depth error against the exact solution ([`Case`]).
//!
//! Scenes ([`Case`]): the 2D dam break of the baseline in the issues (100 m × 20 m channel,
//! depth 1 m | 0.1 m at x = 50 m, walls; exact: Stoker, [`crate::exact::riemann::dam_break`])
//! and Thacker's planar oscillation ([`crate::exact::thacker::ThackerPlanar`], walls). Meshes
//! are irregular triangulated rectangles of about `--cells` triangles
//! ([`MeshSource::rectangle`], jitter 0.2), or gmsh files given with `--mesh`, renumbered
//! along a Hilbert curve ([`crate::mesh_order`]) unless `--no-reorder`.
//!
//! Each configuration runs one discarded warm-up and `--repeats` timed runs; the median
//! and the range are printed. The memory bandwidth is measured once per thread count
//! with a STREAM-like triad `a = b + s c` over 3 × 256 MiB; the kernel's bandwidth is its
//! modelled traffic ([`ShallowWaterSolver::step_bytes`],
//! [`ShallowWaterSolver::edge_flux_pass_bytes`]: every array streamed once per pass) over
//! its time, so the fraction is a lower bound of the real traffic's.
//!
//! Members ([`Member`]): the shallow-water solver ([`measure`]) and the members of the
//! two-phase solver ([`crate::solver::two_phase::TwoPhaseSolver`], [`measure_two_phase`]):
//! kernels `step` and `run` (first order, the two-phase solver's only order) on a dam-break
//! state chosen with [`TwoPhaseLayers`]; each two-phase row also reports its cost per
//! cell-update relative to the shallow-water solver at order 1 on the same mesh and thread
//! count, in CPU time and in wall time: each timed run of the member follows a timed run of
//! the reference (one discarded warm-up of each first), and the printed cost is the median
//! of those pairs' ratios, so that a burst of load from other processes on a shared machine
//! weighs on both sides of a pair.
//!
//! The CPU time of a configuration is the median of the CPU times of its timed runs (the
//! wall-time columns are the median and range of the wall times); on a shared machine it is
//! the steadier of the two, as it does not grow while other processes hold the cores.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rayon::prelude::*;

use crate::boundary::BoundaryCondition;
use crate::exact::riemann::dam_break;
use crate::exact::thacker::ThackerPlanar;
use crate::flux::NumericalFlux;
use crate::mesh::{Mesh, MeshSource};
use crate::solver::two_phase::{
    Dilatancy, FluidFriction, Member as TwoPhaseMember, TwoPhaseOptions, TwoPhaseParams,
    TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics,
};
use crate::solver::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};

/// Which kernel to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kernel {
    /// the interior edge-flux loop alone
    Flux,
    /// whole time steps
    Step,
    /// a whole short run with its L1 error: every step from the initial state to the end
    /// time (the solver is built before the clock starts, as ANUGA's `Domain` is before
    /// `evolve` in tools/compare_codes.py)
    Run,
}

/// Which scene to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Case {
    /// Stoker dam break, 1 m | 0.1 m at x = 50 m, walls
    DamBreak,
    /// Thacker's planar oscillation in a paraboloid, walls
    Thacker,
}

/// Which model member.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Member {
    /// the shallow-water solver (src/solver/shallow_water.rs)
    ShallowWater,
    /// the two-phase solver's shallow-water member (φ ≡ 0)
    TpShallowWater,
    /// the two-phase solver's two-layer member (φ ≡ 1)
    TwoLayer,
    /// the two-phase solver's submarine-avalanche member (β → ∞)
    SubmarineAvalanche,
    /// the two-phase solver's dry-granular member (ρ_f = 0)
    DryGranular,
    /// the two-phase solver's two-velocity member (k_i → ∞)
    TwoVelocity,
    /// the two-phase solver's full three-velocity model
    ThreeVelocity,
}

impl Member {
    /// The two-phase member, `None` for the shallow-water solver.
    pub fn two_phase(self) -> Option<TwoPhaseMember> {
        Some(match self {
            Member::ShallowWater => return None,
            Member::TpShallowWater => TwoPhaseMember::ShallowWater,
            Member::TwoLayer => TwoPhaseMember::TwoLayer,
            Member::SubmarineAvalanche => TwoPhaseMember::SubmarineAvalanche,
            Member::DryGranular => TwoPhaseMember::DryGranular,
            Member::TwoVelocity => TwoPhaseMember::TwoVelocity,
            Member::ThreeVelocity => TwoPhaseMember::ThreeVelocity,
        })
    }

    /// Name in tables and CSV.
    pub fn name(self) -> &'static str {
        match self {
            Member::ShallowWater => "shallow-water",
            Member::TpShallowWater => "tp-shallow-water",
            m => m.two_phase().map_or("", |t| t.name()),
        }
    }
}

/// Which layers the two-phase dam break holds (the 100 m × 20 m channel, dam at x = 50 m;
/// φ = 0.6 where there is mixture, except the members that fix φ: 0 for `tp-shallow-water`,
/// 1 for `two-layer`; the dry-granular member has no top fluid).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TwoPhaseLayers {
    /// mixture everywhere: h_m = 0.5 | 0.05 m under a top fluid h_f = 0.3 | 0.05 m
    Mixture,
    /// no mixture layer (h_m ≡ 0): pure water h_f = 1 | 0.1 m, the shallow-water dam break
    PureWater,
    /// every cell dry (all thicknesses 0)
    Dry,
    /// mixture h_m = 0.5 m under h_f = 0.3 m for x < 50 m, dry for x > 50 m
    HalfDry,
}

impl TwoPhaseLayers {
    /// Name in tables and CSV.
    pub fn name(self) -> &'static str {
        match self {
            TwoPhaseLayers::Mixture => "mixture",
            TwoPhaseLayers::PureWater => "pure-water",
            TwoPhaseLayers::Dry => "dry",
            TwoPhaseLayers::HalfDry => "half-dry",
        }
    }
}

/// Arguments of `lahar bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// approximate cell counts of the generated meshes
    #[arg(long, value_delimiter = ',', default_values_t = vec![10_000usize, 50_000, 200_000])]
    pub cells: Vec<usize>,
    /// gmsh mesh files to use instead of generated meshes (repeatable)
    #[arg(long)]
    pub mesh: Vec<PathBuf>,
    /// keep the file's cell order (no Hilbert renumbering)
    #[arg(long)]
    pub no_reorder: bool,
    /// kernels to time
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![Kernel::Flux, Kernel::Step, Kernel::Run])]
    pub kernels: Vec<Kernel>,
    /// scene
    #[arg(long, value_enum, default_value_t = Case::DamBreak)]
    pub case: Case,
    /// model members (two-phase members: kernels `step` and `run`, first order)
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![Member::ShallowWater])]
    pub member: Vec<Member>,
    /// layers of the two-phase dam break (two-phase members only)
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = vec![TwoPhaseLayers::Mixture])]
    pub layers: Vec<TwoPhaseLayers>,
    /// spatial orders (1, 2)
    #[arg(long, value_delimiter = ',', default_values_t = vec![1u8, 2])]
    pub orders: Vec<u8>,
    /// thread counts (default: 1 and all cores)
    #[arg(long, value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// flux passes (`flux`) or time steps (`step`) per timed run
    #[arg(long, default_value_t = 20)]
    pub steps: u64,
    /// simulated time of the `run` kernel (s); default 0.5 s (dam break), one period (Thacker)
    #[arg(long)]
    pub t_end: Option<f64>,
    /// timed runs per configuration (the median is reported)
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// numerical flux: hll, rusanov, hllc
    #[arg(long, default_value = "hll")]
    pub flux: String,
    /// limiter: venkatakrishnan, barth-jespersen
    #[arg(long, default_value = "venkatakrishnan")]
    pub limiter: String,
    /// CFL number
    #[arg(long, default_value_t = 0.9)]
    pub cfl: f64,
    /// time integrations of order 2: runge-kutta, hancock (order 1 is forward Euler)
    #[arg(long, value_delimiter = ',', default_values_t = vec!["runge-kutta".to_string()])]
    pub stepping: Vec<String>,
    /// local time stepping: up to this many levels (1 = the global step; order 1, or order 2
    /// with `--stepping hancock`)
    #[arg(long, default_value_t = 1)]
    pub time_levels: u32,
    /// skip the memory-bandwidth measurement
    #[arg(long)]
    pub no_bandwidth: bool,
    /// shallow-water member: also measure the parallel efficiency of every thread count
    /// T > 1 in samples of three runs a fraction of a second apart (1 thread, T threads,
    /// and T independent single-thread runs at once: the host's capacity), `--repeats`
    /// samples after a discarded one; the median and range of the efficiency, of the
    /// capacity and of their ratio
    #[arg(long)]
    pub efficiency: bool,
    /// also write the rows as CSV to this file
    #[arg(long)]
    pub csv: Option<PathBuf>,
}

/// One measured configuration.
#[derive(Debug, Clone)]
pub struct BenchRow {
    /// member
    pub member: Member,
    /// scene
    pub case: Case,
    /// kernel
    pub kernel: Kernel,
    /// mesh name
    pub mesh: String,
    /// cells
    pub cells: usize,
    /// scheme options (flux, order, limiter, CFL)
    pub opts: SchemeOptions,
    /// threads
    pub threads: usize,
    /// median, min and max wall seconds of one timed run
    pub seconds: [f64; 3],
    /// steps per timed run (`flux`: passes)
    pub steps: u64,
    /// median cell-updates per second (wall clock)
    pub cell_updates_per_s: f64,
    /// median over the timed runs of the CPU seconds of all threads (None where not
    /// measurable)
    pub cpu_seconds: Option<f64>,
    /// L1 depth error against the exact solution (`run` only), (1/|Ω|) Σ |T| |h − h_exact|
    pub l1: Option<f64>,
    /// modelled memory traffic per timed run (bytes; 0 where not modelled: two-phase)
    pub bytes: f64,
    /// layers of the two-phase dam break (two-phase members)
    pub layers: Option<TwoPhaseLayers>,
    /// step attempts rejected (negative depth) and retried with half the dt, last run
    pub rejected: u64,
}

impl BenchRow {
    /// Modelled bandwidth of the median run (GB/s).
    pub fn gb_per_s(&self) -> f64 {
        self.bytes / self.seconds[0] / 1e9
    }

    /// CPU seconds per cell-update (median CPU time), `None` where not measurable.
    pub fn cpu_per_cell_update(&self) -> Option<f64> {
        self.cpu_seconds
            .map(|c| c / (self.cells as f64 * self.steps as f64))
    }

    /// Wall seconds per cell-update (median wall time).
    pub fn wall_per_cell_update(&self) -> f64 {
        1.0 / self.cell_updates_per_s
    }
}

/// The generated dam-break mesh with about `cells` triangles (100 m × 20 m).
pub fn dam_break_mesh(cells: usize) -> Mesh {
    let ny = ((cells as f64 / 10.0).sqrt().round() as usize).max(2);
    let src = MeshSource::rectangle(0.0, 0.0, 100.0, 20.0, 5 * ny, ny, 0.2);
    Mesh::build(&crate::mesh_order::hilbert_order(&src))
        .expect("valid mesh")
        .0
}

/// The generated Thacker mesh with about `cells` triangles ([0, 4]²).
pub fn thacker_mesh(cells: usize) -> Mesh {
    let n = ((cells as f64 / 2.0).sqrt().round() as usize).max(2);
    let src = MeshSource::rectangle(0.0, 0.0, 4.0, 4.0, n, n, 0.2);
    Mesh::build(&crate::mesh_order::hilbert_order(&src))
        .expect("valid mesh")
        .0
}

/// Initial state, bed and exact depth at time t of a scene.
struct Scene {
    bed: Vec<f64>,
    state: SwState,
    t_end: f64,
    exact: Box<dyn Fn([f64; 2], f64) -> f64 + Sync>,
}

fn scene(case: Case, mesh: &Mesh, g: f64, t_end: Option<f64>) -> Scene {
    let n = mesh.n_cells();
    let mut state = SwState::zeros(n);
    match case {
        Case::DamBreak => {
            // finite-volume initial data: the exact cell average of the step 1 m | 0.1 m
            // (a cell cut by the dam holds its share of each side)
            for c in 0..n {
                let left =
                    area_fraction_left_of(mesh.cell_nodes(c).map(|p| mesh.to_world(p)), 50.0);
                state.h[c] = 0.1 + 0.9 * left;
            }
            Scene {
                bed: vec![0.0; n],
                state,
                t_end: t_end.unwrap_or(0.5),
                exact: Box::new(move |p, t| dam_break(1.0, 0.1, g, 50.0, p[0], t).h),
            }
        }
        Case::Thacker => {
            let th = ThackerPlanar {
                g,
                ..Default::default()
            };
            let mut bed = vec![0.0; n];
            for c in 0..n {
                let p = mesh.centroid_world(c);
                bed[c] = th.bed(p[0], p[1]);
                let h = th.depth(p[0], p[1], 0.0);
                let v = th.velocity(p[0], p[1], 0.0);
                state.h[c] = h;
                if h > 0.0 {
                    state.hu[c] = h * v[0];
                    state.hv[c] = h * v[1];
                }
            }
            Scene {
                bed,
                state,
                t_end: t_end.unwrap_or(th.period()),
                exact: Box::new(move |p, t| th.depth(p[0], p[1], t)),
            }
        }
    }
}

/// Area-weighted L1 depth error (1/|Ω|) Σ |T| |h − h_exact(centroid, t)|.
/// Fraction of the area of triangle `t` that lies at x < `x0` (the triangle clipped by the
/// half-plane, Sutherland–Hodgman, then the shoelace area).
pub fn area_fraction_left_of(t: [[f64; 2]; 3], x0: f64) -> f64 {
    let area = |p: &[[f64; 2]]| {
        let mut a = 0.0;
        for i in 0..p.len() {
            let (q, r) = (p[i], p[(i + 1) % p.len()]);
            a += q[0] * r[1] - r[0] * q[1];
        }
        0.5 * a.abs()
    };
    let mut kept: Vec<[f64; 2]> = Vec::with_capacity(4);
    for i in 0..3 {
        let (q, r) = (t[i], t[(i + 1) % 3]);
        if q[0] < x0 {
            kept.push(q);
        }
        if (q[0] < x0) != (r[0] < x0) {
            let s = (x0 - q[0]) / (r[0] - q[0]);
            kept.push([x0, q[1] + s * (r[1] - q[1])]);
        }
    }
    if kept.len() < 3 {
        return 0.0;
    }
    (area(&kept) / area(&t)).clamp(0.0, 1.0)
}

fn l1_error(mesh: &Mesh, h: &[f64], t: f64, exact: &(dyn Fn([f64; 2], f64) -> f64 + Sync)) -> f64 {
    (0..mesh.n_cells())
        .map(|c| mesh.cell_area[c] * (h[c] - exact(mesh.centroid_world(c), t)).abs())
        .sum::<f64>()
        / mesh.total_area()
}

/// Advance to exactly `t_end`.
fn run_to(s: &mut ShallowWaterSolver, t_end: f64) -> Result<()> {
    while s.time < t_end {
        s.step(t_end - s.time)?;
        if t_end - s.time < 1e-12 * t_end {
            break;
        }
    }
    Ok(())
}

/// Measure one configuration: one warm-up and `repeats` timed runs on `threads` threads
/// (a thread pool of its own).
#[allow(clippy::too_many_arguments)]
pub fn measure(
    member: Member,
    case: Case,
    kernel: Kernel,
    mesh: &Mesh,
    opts: SchemeOptions,
    threads: usize,
    steps: u64,
    t_end: Option<f64>,
    repeats: usize,
) -> Result<BenchRow> {
    let pool = thread_pool(threads)?;
    measure_on(
        &pool, member, case, kernel, mesh, opts, steps, t_end, repeats,
    )
}

/// [`measure`] on the threads of `pool` (one warm-up run unless `repeats` is 0).
#[allow(clippy::too_many_arguments)]
pub fn measure_on(
    pool: &rayon::ThreadPool,
    member: Member,
    case: Case,
    kernel: Kernel,
    mesh: &Mesh,
    opts: SchemeOptions,
    steps: u64,
    t_end: Option<f64>,
    repeats: usize,
) -> Result<BenchRow> {
    if member != Member::ShallowWater {
        bail!(
            "measure: {} is a two-phase member (use measure_two_phase)",
            member.name()
        );
    }
    let threads = pool.current_num_threads();
    let n = mesh.n_cells();
    let sc = scene(case, mesh, opts.g, t_end);
    let opts = SchemeOptions {
        parallel: threads > 1,
        ..opts
    };
    let bcs = vec![BoundaryCondition::Wall; mesh.boundary_tags.len()];
    let make = || {
        ShallowWaterSolver::new(
            mesh,
            StaticFields {
                bed: sc.bed.clone(),
                friction: Friction::None,
            },
            bcs.clone(),
            opts,
            sc.state.clone(),
        )
    };
    let mut secs: Vec<(f64, Option<f64>)> = Vec::new();
    let mut run_steps = steps;
    let mut l1 = None;
    let mut bytes = 0.0;
    let mut rejected = 0;
    let mut lts_updates: Option<u64> = None;
    pool.install(|| -> Result<()> {
        for rep in 0..=repeats {
            // CPU seconds over exactly the timed interval
            let mut cpu = None;
            let mut stop = |t0: Instant, cpu0: Option<f64>| {
                let sec = t0.elapsed().as_secs_f64();
                cpu = cpu0.and_then(|a| process_cpu_seconds().map(|b| b - a));
                sec
            };
            let sec = match kernel {
                Kernel::Flux => {
                    let mut s = make();
                    // a state with waves in it: a few steps of the scene
                    for _ in 0..5 {
                        s.step(f64::INFINITY)?;
                    }
                    s.prepare_edge_fluxes();
                    bytes = s.edge_flux_pass_bytes() * steps as f64;
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    for _ in 0..steps {
                        s.edge_flux_pass();
                    }
                    stop(t0, cpu0)
                }
                Kernel::Step => {
                    let mut s = make();
                    bytes = s.step_bytes() * steps as f64;
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    for _ in 0..steps {
                        s.step(f64::INFINITY)?;
                    }
                    let sec = stop(t0, cpu0);
                    rejected = s.rejected_steps;
                    sec
                }
                Kernel::Run => {
                    // the solver is built before the clock starts, as ANUGA's Domain is
                    // before `evolve` in tools/compare_codes.py: the run is every step
                    // from the initial state to `t_end`, the first included
                    let mut s = make();
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    run_to(&mut s, sc.t_end)?;
                    let sec = stop(t0, cpu0);
                    run_steps = s.steps;
                    rejected = s.rejected_steps;
                    bytes = s.step_bytes() * s.steps as f64;
                    if opts.time_levels > 1 {
                        // one step is one cycle: count the cells' own steps
                        lts_updates = Some(s.lts_counters.cell_updates);
                        rejected += s.lts_counters.rejected_cycles;
                        bytes = 0.0;
                    }
                    l1 = Some(l1_error(mesh, &s.state.h, s.time, &*sc.exact));
                    sec
                }
            };
            if rep > 0 || repeats == 0 {
                secs.push((sec, cpu));
            }
        }
        Ok(())
    })?;
    let (median, cpu_seconds) = medians(&mut secs);
    let stages = match (opts.order, opts.stepping) {
        (Order::Second, Stepping::RungeKutta) => 2.0,
        _ => 1.0,
    };
    let cell_updates_per_s = match (kernel, lts_updates) {
        (Kernel::Flux, _) => n as f64 * steps as f64 / (stages * median),
        (_, Some(u)) => u as f64 / median,
        _ => n as f64 * run_steps as f64 / median,
    };
    Ok(BenchRow {
        member,
        case,
        kernel,
        mesh: mesh.source_name.clone(),
        cells: n,
        opts,
        threads,
        seconds: [median, secs[0].0, secs[secs.len() - 1].0],
        cpu_seconds,
        steps: run_steps,
        cell_updates_per_s,
        l1,
        bytes,
        layers: None,
        rejected,
    })
}

/// The paired parallel efficiency of `lahar bench --efficiency`: for every mesh, scheme,
/// kernel and thread count T > 1, `repeats` samples (after a discarded warm-up one) of
/// three timed runs a fraction of a second apart:
/// * one on 1 thread: rate(1);
/// * one on T threads: rate(T); the sample's efficiency is rate(T) / (T · rate(1));
/// * the control: T independent single-thread runs of the same problem at once, each on its
///   own thread: the host's capacity is Σ rate / (T · rate(1)). Where the host gives the
///   guest T whole cores this is about 1; where it does not (its vCPUs time-sliced on fewer
///   physical cores, or slowed by other guests) it is less, and no parallel code on those
///   threads can do better.
///
/// The median and range over the samples of the efficiency, of the capacity and of their
/// ratio are printed. On a shared machine the load of other guests changes from second to
/// second: the three runs of a sample see the same host, where the ratio of two medians
/// measured one after the other mixes two states of it.
fn efficiency_pairs(
    args: &BenchArgs,
    meshes: &[Mesh],
    schemes: &[(Order, Stepping)],
    threads: &[usize],
    sw_opts: &(dyn Fn(Order, Stepping) -> SchemeOptions + Sync),
) -> Result<()> {
    let many: Vec<usize> = threads.iter().copied().filter(|&t| t > 1).collect();
    if many.is_empty() {
        return Ok(());
    }
    println!();
    println!(
        "Parallel efficiency in pairs (shallow water): rate(T) / (T · rate(1)), wall clock; median and range of {} pairs, each a run on 1 thread then one on T threads",
        args.repeats.max(1)
    );
    println!("| kernel | cells | order | threads | efficiency (median) | min – max | host capacity (median) | min – max | efficiency / capacity (median) |");
    println!("|:--|--:|--:|--:|--:|:--|--:|:--|--:|");
    for mesh in meshes {
        for &(order, stepping) in schemes {
            for &kernel in &args.kernels {
                for &t in &many {
                    let opts = sw_opts(order, stepping);
                    // the pools live through all samples (their threads' memory stays
                    // mapped and warm from sample to sample, as in a long run)
                    let (one_pool, team_pool) = (thread_pool(1)?, thread_pool(t)?);
                    let control_pools =
                        (0..t).map(|_| thread_pool(1)).collect::<Result<Vec<_>>>()?;
                    let run = |pool: &rayon::ThreadPool| {
                        measure_on(
                            pool,
                            Member::ShallowWater,
                            args.case,
                            kernel,
                            mesh,
                            opts,
                            args.steps,
                            args.t_end,
                            0,
                        )
                    };
                    // T single-thread runs at once, each on its own thread: Σ rate
                    let control = || -> Result<f64> {
                        std::thread::scope(|sc| {
                            let runs: Vec<_> =
                                control_pools.iter().map(|p| sc.spawn(|| run(p))).collect();
                            let mut sum = 0.0;
                            for r in runs {
                                let r = r
                                    .join()
                                    .map_err(|_| anyhow::anyhow!("control run panicked"))??;
                                sum += r.cell_updates_per_s;
                            }
                            Ok(sum)
                        })
                    };
                    run(&one_pool)?;
                    run(&team_pool)?;
                    control()?;
                    let (mut e, mut cap, mut rel) = (Vec::new(), Vec::new(), Vec::new());
                    let mut shown = None;
                    for _ in 0..args.repeats.max(1) {
                        let one = run(&one_pool)?;
                        let par = run(&team_pool)?;
                        let both = control()?;
                        let full = t as f64 * one.cell_updates_per_s;
                        e.push(par.cell_updates_per_s / full);
                        cap.push(both / full);
                        rel.push(par.cell_updates_per_s / both);
                        shown = Some(par.opts);
                    }
                    for v in [&mut e, &mut cap, &mut rel] {
                        v.sort_by(f64::total_cmp);
                    }
                    let pc = |v: &[f64], k: usize| 100.0 * v[k];
                    let (mid, last) = (e.len() / 2, e.len() - 1);
                    println!(
                        "| {} | {} | {} | {t} | {:.0} % | {:.0} – {:.0} % | {:.0} % | {:.0} – {:.0} % | {:.0} % |",
                        kernel_name(kernel),
                        mesh.n_cells(),
                        shown.as_ref().map_or("", order_text),
                        pc(&e, mid),
                        pc(&e, 0),
                        pc(&e, last),
                        pc(&cap, mid),
                        pc(&cap, 0),
                        pc(&cap, last),
                        pc(&rel, mid),
                    );
                }
            }
        }
    }
    Ok(())
}

/// Median wall seconds and median CPU seconds of the timed runs; sorts `secs` by wall time.
/// The CPU time is `None` unless every run has one above zero (the kernel updates a
/// running thread's counter only at ticks and switches: a run of a millisecond can read 0).
fn medians(secs: &mut [(f64, Option<f64>)]) -> (f64, Option<f64>) {
    let mut cpu: Vec<f64> = secs
        .iter()
        .filter_map(|s| s.1.filter(|&c| c > 0.0))
        .collect();
    cpu.sort_by(f64::total_cmp);
    secs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let cpu_median = if cpu.len() == secs.len() && !cpu.is_empty() {
        Some(cpu[cpu.len() / 2])
    } else {
        None
    };
    (secs[secs.len() / 2].0, cpu_median)
}

/// Time-step bound of the two-phase benchmark steps (s): larger than any CFL step of the
/// scenes, finite so that an all-dry state (no wave speed) still advances.
pub const TWO_PHASE_DT_MAX: f64 = 1.0;

/// The two-phase dam-break solver of `lahar bench`: [`TwoPhaseLayers`] on `mesh` (dam at
/// x = 50 m, world coordinates), flat bed, walls, tan δ = 0.3; the stiff-drag debris of
/// tests/two_phase_dambreak.rs (ρ_s 2500, ρ_f 1100 kg/m³, η_f 0.01 Pa s, Kozeny–Carman with
/// d = 0.1 mm, dilatancy closure (A), viscous bed friction, k_i = 0.005 ρ_f |Δu|).
pub fn two_phase_dam_break(
    mesh: &Mesh,
    member: TwoPhaseMember,
    layers: TwoPhaseLayers,
    parallel: bool,
) -> Result<TwoPhaseSolver<'_>> {
    let n = mesh.n_cells();
    let phi = match member {
        TwoPhaseMember::ShallowWater => 0.0,
        TwoPhaseMember::TwoLayer => 1.0,
        _ => 0.6,
    };
    let top = |h: f64| {
        if member == TwoPhaseMember::DryGranular {
            0.0
        } else {
            h
        }
    };
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let left = mesh.centroid_world(c)[0] < 50.0;
        // the pure-water Stoker dam break with the shallow-water scene's cell averages
        let fraction_left =
            area_fraction_left_of(mesh.cell_nodes(c).map(|p| mesh.to_world(p)), 50.0);
        let (hm, hf) = match (layers, left) {
            (TwoPhaseLayers::Mixture, true) => (0.5, top(0.3)),
            (TwoPhaseLayers::Mixture, false) => (0.05, top(0.05)),
            (TwoPhaseLayers::PureWater, _) => (0.0, 0.1 + 0.9 * fraction_left),
            (TwoPhaseLayers::Dry, _) => (0.0, 0.0),
            (TwoPhaseLayers::HalfDry, true) => (0.5, top(0.3)),
            (TwoPhaseLayers::HalfDry, false) => (0.0, 0.0),
        };
        st.set(c, phi, hm, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let params = TwoPhaseParams {
        member,
        closures: crate::closures::ClosureParams {
            rho_s: 2500.0,
            rho_f: 1100.0,
            eta_f: 1e-2,
            permeability: crate::closures::PermeabilityLaw::KozenyCarman {
                grain_diameter: 1e-4,
            },
            ..Default::default()
        },
        dilatancy: Dilatancy::A,
        viscous_friction: true,
        k_i: FluidFriction::Quadratic(0.005),
        ..Default::default()
    };
    let statics = TwoPhaseStatics::uniform(mesh, vec![0.0; n], 0.3);
    let opts = TwoPhaseOptions {
        parallel,
        ..Default::default()
    };
    TwoPhaseSolver::new(mesh, statics, params, opts, st).with_context(|| {
        format!(
            "two-phase dam break, member {}, layers {}",
            member.name(),
            layers.name()
        )
    })
}

/// Measure a two-phase member (kernels `step` and `run`): one warm-up and `repeats` timed
/// runs on `threads` threads. `step`: `steps` steps of a solver built beforehand, each
/// bounded by [`TWO_PHASE_DT_MAX`]; `run`: build the solver and advance to `t_end`
/// (default 0.5 s).
#[allow(clippy::too_many_arguments)]
pub fn measure_two_phase(
    member: Member,
    layers: TwoPhaseLayers,
    kernel: Kernel,
    mesh: &Mesh,
    threads: usize,
    steps: u64,
    t_end: Option<f64>,
    repeats: usize,
) -> Result<BenchRow> {
    let Some(tp) = member.two_phase() else {
        bail!(
            "measure_two_phase: {} is not a two-phase member",
            member.name()
        );
    };
    if kernel == Kernel::Flux {
        bail!("--kernels flux: the two-phase solver has no separate flux pass (use step, run)");
    }
    let n = mesh.n_cells();
    let pool = thread_pool(threads)?;
    let t_end = t_end.unwrap_or(0.5);
    let mut secs: Vec<(f64, Option<f64>)> = Vec::new();
    let mut run_steps = steps;
    let mut rejected = 0;
    let mut l1 = None;
    pool.install(|| -> Result<()> {
        for rep in 0..=repeats {
            let (sec, cpu) = match kernel {
                Kernel::Step => {
                    let mut s = two_phase_dam_break(mesh, tp, layers, threads > 1)?;
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    for _ in 0..steps {
                        s.step(TWO_PHASE_DT_MAX)?;
                    }
                    let sec = t0.elapsed().as_secs_f64();
                    let cpu = cpu0.and_then(|a| process_cpu_seconds().map(|b| b - a));
                    rejected = s.rejected_steps;
                    (sec, cpu)
                }
                _ => {
                    // built before the clock starts, as the shallow-water `run`
                    let mut s = two_phase_dam_break(mesh, tp, layers, threads > 1)?;
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    while s.time < t_end {
                        s.step((t_end - s.time).min(TWO_PHASE_DT_MAX))?;
                        if t_end - s.time < 1e-12 * t_end {
                            break;
                        }
                    }
                    let sec = t0.elapsed().as_secs_f64();
                    let cpu = cpu0.and_then(|a| process_cpu_seconds().map(|b| b - a));
                    run_steps = s.steps;
                    rejected = s.rejected_steps;
                    if layers == TwoPhaseLayers::PureWater {
                        // pure water in the top layer: the Stoker dam break 1 m | 0.1 m,
                        // error of the whole column h_m + h_f (h_m stays 0)
                        let column: Vec<f64> =
                            (0..n).map(|c| s.state.h_m(c) + s.state.hf[c]).collect();
                        let g = s.params.g;
                        l1 = Some(l1_error(mesh, &column, s.time, &move |p, t| {
                            dam_break(1.0, 0.1, g, 50.0, p[0], t).h
                        }));
                    }
                    (sec, cpu)
                }
            };
            if rep > 0 || repeats == 0 {
                secs.push((sec, cpu));
            }
        }
        Ok(())
    })?;
    let (median, cpu_seconds) = medians(&mut secs);
    Ok(BenchRow {
        member,
        case: Case::DamBreak,
        kernel,
        mesh: mesh.source_name.clone(),
        cells: n,
        opts: SchemeOptions {
            order: Order::First,
            parallel: threads > 1,
            ..Default::default()
        },
        threads,
        seconds: [median, secs[0].0, secs[secs.len() - 1].0],
        cpu_seconds,
        steps: run_steps,
        cell_updates_per_s: n as f64 * run_steps as f64 / median,
        l1,
        bytes: 0.0,
        layers: Some(layers),
        rejected,
    })
}

/// CPU seconds used so far by all threads of this process (`clock_gettime` of
/// `CLOCK_PROCESS_CPUTIME_ID`, exact to the nanosecond: it includes the slice the calling
/// thread is running, which `/proc/self/task/*/schedstat` only books at the next scheduler
/// tick, 4 ms here); `None` where unavailable. Unlike wall time, it does not grow when other
/// processes share the cores.
pub fn process_cpu_seconds() -> Option<f64> {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the duration of the call.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    (rc == 0).then(|| ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9)
}

/// A rayon pool of `threads` threads for the timed runs.
fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("thread pool")
}

/// Memory bandwidth (bytes/s) of a STREAM-like triad `a = b + s c` on `threads` threads,
/// 3 × 2²⁵ doubles (768 MiB; larger than any cache), best of 5, counting 24 bytes per
/// element (no write-allocate traffic).
pub fn triad_bandwidth(threads: usize) -> f64 {
    let n = 1usize << 25;
    let pool = thread_pool(threads).expect("thread pool");
    pool.install(|| {
        let mut a = vec![0.0f64; n];
        let mut b = vec![0.0f64; n];
        let mut c = vec![0.0f64; n];
        // first touch by the worker threads
        a.par_chunks_mut(1 << 16).for_each(|x| x.fill(1.0));
        b.par_chunks_mut(1 << 16).for_each(|x| x.fill(2.0));
        c.par_chunks_mut(1 << 16).for_each(|x| x.fill(0.5));
        let mut best = f64::INFINITY;
        for rep in 0..5 {
            let s = 1.0 + rep as f64;
            let t0 = Instant::now();
            a.par_chunks_mut(1 << 16)
                .zip(b.par_chunks(1 << 16).zip(c.par_chunks(1 << 16)))
                .for_each(|(a, (b, c))| {
                    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
                        *a = b + s * c;
                    }
                });
            best = best.min(t0.elapsed().as_secs_f64());
        }
        std::hint::black_box(&a);
        24.0 * n as f64 / best
    })
}

/// Parse `--flux`.
pub fn parse_flux(s: &str) -> Result<NumericalFlux> {
    Ok(match s {
        "hll" => NumericalFlux::Hll,
        "rusanov" => NumericalFlux::Rusanov,
        "hllc" => NumericalFlux::Hllc,
        f => bail!("--flux {f}: expected hll, rusanov or hllc"),
    })
}

/// Parse one `--stepping` value.
pub fn parse_stepping(s: &str) -> Result<Stepping> {
    Ok(match s {
        "runge-kutta" | "rk2" => Stepping::RungeKutta,
        "hancock" => Stepping::Hancock,
        t => bail!("--stepping {t}: expected runge-kutta or hancock"),
    })
}

/// Order column of the tables: `1`, `2`, `2 hancock`.
fn order_text(o: &SchemeOptions) -> &'static str {
    match (o.order, o.stepping) {
        (Order::First, _) => "1",
        (Order::Second, Stepping::RungeKutta) => "2",
        (Order::Second, Stepping::Hancock) => "2 hancock",
    }
}

/// Parse `--limiter`.
pub fn parse_limiter(s: &str) -> Result<Limiter> {
    Ok(match s {
        "venkatakrishnan" | "venkat" => Limiter::Venkatakrishnan,
        "barth-jespersen" | "bj" => Limiter::BarthJespersen,
        l => bail!("--limiter {l}: expected venkatakrishnan or barth-jespersen"),
    })
}

fn kernel_name(k: Kernel) -> &'static str {
    match k {
        Kernel::Flux => "flux",
        Kernel::Step => "step",
        Kernel::Run => "run",
    }
}

fn case_name(c: Case) -> &'static str {
    match c {
        Case::DamBreak => "dam-break",
        Case::Thacker => "thacker",
    }
}

fn limiter_name(l: Limiter) -> &'static str {
    match l {
        Limiter::Venkatakrishnan => "venkatakrishnan",
        Limiter::BarthJespersen => "barth-jespersen",
    }
}

/// Run the benchmark table and print it (Markdown); optionally write CSV.
pub fn run(args: &BenchArgs) -> Result<()> {
    let flux = parse_flux(&args.flux)?;
    let limiter = parse_limiter(&args.limiter)?;
    if args.time_levels > 1 && args.kernels.iter().any(|&k| k != Kernel::Run) {
        bail!(
            "--time-levels {}: local time stepping is measured with --kernels run only (a step is a whole cycle of 2^(L-1) substeps)",
            args.time_levels
        );
    }
    let steppings = args
        .stepping
        .iter()
        .map(|s| parse_stepping(s))
        .collect::<Result<Vec<_>>>()?;
    let all = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = if args.threads.is_empty() {
        if all > 1 {
            vec![1, all]
        } else {
            vec![1]
        }
    } else {
        args.threads.clone()
    };
    let mut orders = Vec::new();
    for &o in &args.orders {
        orders.push(match o {
            1 => Order::First,
            2 => Order::Second,
            _ => bail!("--orders {o}: expected 1 or 2"),
        });
    }
    let mut meshes: Vec<Mesh> = Vec::new();
    if args.mesh.is_empty() {
        for &c in &args.cells {
            meshes.push(match args.case {
                Case::DamBreak => dam_break_mesh(c),
                Case::Thacker => thacker_mesh(c),
            });
        }
    } else {
        for p in &args.mesh {
            let order = if args.no_reorder {
                crate::mesh_order::CellOrder::File
            } else {
                crate::mesh_order::CellOrder::Hilbert
            };
            let (m, _) = crate::gmsh::load_mesh_in_order(p, order)
                .with_context(|| format!("reading mesh {}", p.display()))?;
            meshes.push(m);
        }
    }
    let bandwidth: Vec<(usize, f64)> = if args.no_bandwidth {
        Vec::new()
    } else {
        threads.iter().map(|&t| (t, triad_bandwidth(t))).collect()
    };
    let sw = args.member.contains(&Member::ShallowWater);
    let two_phase: Vec<Member> = args
        .member
        .iter()
        .copied()
        .filter(|m| m.two_phase().is_some())
        .collect();
    if !two_phase.is_empty() && args.case != Case::DamBreak {
        bail!(
            "--case {}: the two-phase members run the dam break only",
            case_name(args.case)
        );
    }
    println!(
        "lahar bench: {} / {}, flux {}, limiter {}, CFL {}, median of {} runs (steps per run: {})",
        args.member
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(", "),
        case_name(args.case),
        flux.name(),
        limiter_name(limiter),
        args.cfl,
        args.repeats,
        args.steps
    );
    for (t, b) in &bandwidth {
        println!(
            "memory bandwidth (triad, {t} thread(s)): {:.1} GB/s",
            b / 1e9
        );
    }
    let mut rows: Vec<(BenchRow, Option<f64>, Option<[f64; 2]>)> = Vec::new();
    let sw_opts = |order: Order, stepping: Stepping| SchemeOptions {
        order,
        flux,
        limiter,
        stepping,
        cfl: args.cfl,
        time_levels: args.time_levels,
        ..Default::default()
    };
    // the order-1 rows once (forward Euler whatever the stepping), order 2 per stepping
    let mut schemes: Vec<(Order, Stepping)> = Vec::new();
    for &order in &orders {
        if order == Order::First {
            schemes.push((order, Stepping::RungeKutta));
        } else {
            schemes.extend(steppings.iter().map(|&s| (order, s)));
        }
    }
    if sw {
        println!("| kernel | cells | order | threads | wall s per run (median) | min – max | CPU s | steps | cell-updates/s | per CPU-s | L1(h) | GB/s (model) | % bandwidth |");
        println!("|:--|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|");
    }
    for mesh in meshes.iter().filter(|_| sw) {
        for &(order, stepping) in &schemes {
            for &kernel in &args.kernels {
                for &t in &threads {
                    let r = measure(
                        Member::ShallowWater,
                        args.case,
                        kernel,
                        mesh,
                        sw_opts(order, stepping),
                        t,
                        args.steps,
                        args.t_end,
                        args.repeats,
                    )?;
                    let bw = bandwidth.iter().find(|(bt, _)| *bt == t).map(|b| b.1);
                    println!(
                        "| {} | {} | {} | {} | {:.4} | {:.4} – {:.4} | {} | {} | {:.3e} | {} | {} | {:.2} | {} |",
                        kernel_name(kernel),
                        r.cells,
                        order_text(&r.opts),
                        t,
                        r.seconds[0],
                        r.seconds[1],
                        r.seconds[2],
                        r.cpu_seconds.map_or("–".into(), |c| format!("{c:.4}")),
                        steps_text(&r),
                        r.cell_updates_per_s,
                        r.cpu_seconds.map_or("–".into(), |c| format!(
                            "{:.3e}",
                            r.cell_updates_per_s * r.seconds[0] / c
                        )),
                        r.l1.map_or("–".into(), |e| format!("{e:.3e}")),
                        r.gb_per_s(),
                        bw.map_or("–".into(), |b| format!(
                            "{:.0} %",
                            100.0 * r.gb_per_s() * 1e9 / b
                        )),
                    );
                    rows.push((r, bw, None));
                }
            }
        }
    }
    if sw && args.efficiency {
        efficiency_pairs(args, &meshes, &schemes, &threads, &sw_opts)?;
    }
    if !two_phase.is_empty() {
        println!();
        println!("Two-phase members, first order; × SW = cost per cell-update relative to the shallow-water solver at order 1 (same mesh, kernel and threads; CPU time, wall time)");
        println!("| member | layers | kernel | cells | threads | wall s per run (median) | min – max | CPU s | steps | cell-updates/s | per CPU-s | L1(h) | × SW (CPU) | × SW (wall) |");
        println!("|:--|:--|:--|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|");
    }
    let kernels: Vec<Kernel> = args
        .kernels
        .iter()
        .copied()
        .filter(|&k| k != Kernel::Flux)
        .collect();
    if !two_phase.is_empty() && kernels.is_empty() {
        bail!("--kernels: the two-phase members have the kernels step and run");
    }
    for mesh in meshes.iter().filter(|_| !two_phase.is_empty()) {
        for &kernel in &kernels {
            for &t in &threads {
                let sw_run = |repeats| {
                    measure(
                        Member::ShallowWater,
                        Case::DamBreak,
                        kernel,
                        mesh,
                        sw_opts(Order::First, Stepping::RungeKutta),
                        t,
                        args.steps,
                        args.t_end,
                        repeats,
                    )
                };
                let reference = sw_run(args.repeats)?;
                let mut print = |r: BenchRow, label: &str, paired: Option<[f64; 2]>| {
                    let ratio = paired.unwrap_or([
                        r.cpu_per_cell_update()
                            .zip(reference.cpu_per_cell_update())
                            .map_or(f64::NAN, |(a, b)| a / b),
                        r.wall_per_cell_update() / reference.wall_per_cell_update(),
                    ]);
                    println!(
                        "| {} | {} | {} | {} | {} | {:.4} | {:.4} – {:.4} | {} | {} | {:.3e} | {} | {} | {:.2} | {:.2} |",
                        r.member.name(),
                        label,
                        kernel_name(kernel),
                        r.cells,
                        t,
                        r.seconds[0],
                        r.seconds[1],
                        r.seconds[2],
                        r.cpu_seconds.map_or("–".into(), |c| format!("{c:.4}")),
                        steps_text(&r),
                        r.cell_updates_per_s,
                        r.cpu_per_cell_update().map_or("–".into(), |c| format!("{:.3e}", 1.0 / c)),
                        r.l1.map_or("–".into(), |e| format!("{e:.3e}")),
                        ratio[0],
                        ratio[1],
                    );
                    rows.push((r, None, Some(ratio)));
                };
                print(reference.clone(), "(SW solver, order 1)", None);
                for &member in &two_phase {
                    for &layers in &args.layers {
                        let tp = member.two_phase().expect("two-phase member");
                        if let Err(e) = two_phase_dam_break(mesh, tp, layers, false) {
                            println!(
                                "| {} | {} | {} | {} | {t} | skipped: {:#} |",
                                member.name(),
                                layers.name(),
                                kernel_name(kernel),
                                mesh.n_cells(),
                                e
                            );
                            continue;
                        }
                        // the member's timed runs, each right after a timed run of the
                        // reference: the cost relative to SW is the median of the pairs'
                        // ratios (a burst of load from other processes then weighs on both
                        // sides of a pair); one discarded warm-up of each first
                        let tp_run = |repeats| {
                            measure_two_phase(
                                member, layers, kernel, mesh, t, args.steps, args.t_end, repeats,
                            )
                        };
                        sw_run(0)?;
                        tp_run(0)?;
                        let mut runs = Vec::new();
                        let (mut cpu_ratios, mut wall_ratios) = (Vec::new(), Vec::new());
                        for _ in 0..args.repeats.max(1) {
                            let sw = sw_run(0)?;
                            let r = tp_run(0)?;
                            if let (Some(a), Some(b)) =
                                (r.cpu_per_cell_update(), sw.cpu_per_cell_update())
                            {
                                cpu_ratios.push(a / b);
                            }
                            wall_ratios.push(r.wall_per_cell_update() / sw.wall_per_cell_update());
                            runs.push(r);
                        }
                        let median = |v: &mut Vec<f64>| {
                            v.sort_by(f64::total_cmp);
                            v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
                        };
                        let ratio = [median(&mut cpu_ratios), median(&mut wall_ratios)];
                        // the row of the run with the median wall time, the range of all
                        runs.sort_by(|a, b| a.seconds[0].total_cmp(&b.seconds[0]));
                        let mut r = runs[runs.len() / 2].clone();
                        r.seconds[1] = runs[0].seconds[0];
                        r.seconds[2] = runs[runs.len() - 1].seconds[0];
                        let mut cpu: Vec<f64> = runs.iter().filter_map(|x| x.cpu_seconds).collect();
                        if cpu.len() == runs.len() {
                            r.cpu_seconds = Some(median(&mut cpu));
                        }
                        print(r, layers.name(), Some(ratio));
                    }
                }
            }
        }
    }
    if let Some(path) = &args.csv {
        let mut s = String::from("member,layers,case,kernel,mesh,cells,order,flux,limiter,cfl,threads,median_s,min_s,max_s,cpu_s,steps,cell_updates_per_s,l1,model_gb_per_s,bandwidth_gb_per_s,cost_vs_sw_cpu,cost_vs_sw_wall,stepping,rejected,time_levels\n");
        for (r, bw, ratio) in &rows {
            let two_phase = r.member != Member::ShallowWater;
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{},{},{:e},{},{},{},{},{},{},{},{}\n",
                r.member.name(),
                r.layers.map_or("", |l| l.name()),
                case_name(r.case),
                kernel_name(r.kernel),
                r.mesh.replace(',', ";"),
                r.cells,
                if r.opts.order == Order::First { 1 } else { 2 },
                if two_phase { "hll" } else { r.opts.flux.name() },
                if two_phase {
                    ""
                } else {
                    limiter_name(r.opts.limiter)
                },
                if two_phase { 0.9 } else { r.opts.cfl },
                r.threads,
                r.seconds[0],
                r.seconds[1],
                r.seconds[2],
                r.cpu_seconds.map_or(String::new(), |c| format!("{c:e}")),
                r.steps,
                r.cell_updates_per_s,
                r.l1.map_or(String::new(), |e| format!("{e:e}")),
                if r.bytes > 0.0 {
                    format!("{:e}", r.gb_per_s())
                } else {
                    String::new()
                },
                bw.map_or(String::new(), |b| format!("{:e}", b / 1e9)),
                ratio.map_or(String::new(), |x| format!("{:e}", x[0])),
                ratio.map_or(String::new(), |x| format!("{:e}", x[1])),
                if r.opts.order == Order::Second {
                    r.opts.stepping.name()
                } else {
                    ""
                },
                r.rejected,
                if two_phase { 1 } else { r.opts.time_levels },
            ));
        }
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, s).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Steps of a row, with the rejected attempts if any.
fn steps_text(r: &BenchRow) -> String {
    if r.rejected > 0 {
        format!("{} ({} rejected)", r.steps, r.rejected)
    } else {
        r.steps.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stoker_middle_depth_matches_the_python_copy() {
        // tools/compare_codes.py computes the same Stoker state in Python (h_m = 0.3961748168)
        let s = dam_break(1.0, 0.1, 9.81, 50.0, 55.0, 5.0);
        assert!((s.h - 0.396_174_816_8).abs() < 1e-9, "h_m = {}", s.h);
    }

    #[test]
    fn dam_break_starts_from_exact_cell_averages() {
        // a cut triangle: (0,0) (2,0) (0,2) cut at x = 1 keeps 3/4 of its area on the left
        let t = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]];
        assert!((area_fraction_left_of(t, 1.0) - 0.75).abs() < 1e-15);
        assert_eq!(area_fraction_left_of(t, -1.0), 0.0);
        assert_eq!(area_fraction_left_of(t, 3.0), 1.0);
        // the scene holds exactly the volume of the step: 50 m × 20 m × 1 m + 50 × 20 × 0.1
        let mesh = dam_break_mesh(2000);
        let sc = scene(Case::DamBreak, &mesh, 9.81, None);
        let cut = sc.state.h.iter().filter(|&&h| h > 0.1 && h < 1.0).count();
        assert!(
            cut > 0,
            "no triangle is cut by the dam: the test would prove nothing"
        );
        let volume: f64 = (0..mesh.n_cells())
            .map(|c| mesh.cell_area[c] * sc.state.h[c])
            .sum();
        assert!((volume - 1100.0).abs() < 1e-10, "volume {volume}");
    }

    #[test]
    fn bench_rows_count_cell_updates() {
        let mesh = dam_break_mesh(400);
        let opts = SchemeOptions::default();
        let r = measure(
            Member::ShallowWater,
            Case::DamBreak,
            Kernel::Run,
            &mesh,
            opts,
            1,
            3,
            Some(0.2),
            1,
        )
        .unwrap();
        assert!(r.steps > 0);
        let expect = r.cells as f64 * r.steps as f64 / r.seconds[0];
        assert!((r.cell_updates_per_s / expect - 1.0).abs() < 1e-12);
        // a coarse dam break after 0.2 s: error well below the 0.9 m jump, above zero
        let l1 = r.l1.unwrap();
        assert!(l1 > 0.0 && l1 < 0.05, "L1 {l1}");
        assert!(r.bytes > 0.0);
    }

    /// `measure_on` a pool of two threads takes the same steps to the same L1 error as on
    /// a pool of one (the run is bitwise the same whatever the threads), and the
    /// paired efficiency of `--efficiency` runs through on a small mesh (its figures are
    /// timings: not checked here).
    #[test]
    fn measure_on_a_pool_and_the_efficiency_pairs() {
        use clap::Parser;
        let mesh = dam_break_mesh(400);
        let opts = SchemeOptions::default();
        let run = |threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let (case, kernel) = (Case::DamBreak, Kernel::Run);
            measure_on(
                &pool,
                Member::ShallowWater,
                case,
                kernel,
                &mesh,
                opts,
                3,
                Some(0.2),
                0,
            )
            .unwrap()
        };
        let (one, two) = (run(1), run(2));
        assert_eq!((one.threads, two.threads), (1, 2));
        assert_eq!(one.steps, two.steps);
        assert_eq!(one.l1.unwrap().to_bits(), two.l1.unwrap().to_bits());
        #[derive(clap::Parser)]
        struct Wrap {
            #[command(flatten)]
            args: BenchArgs,
        }
        let w = Wrap::parse_from([
            "bench",
            "--kernels",
            "run",
            "--t-end",
            "0.05",
            "--repeats",
            "1",
        ]);
        let sw_opts = |order, stepping| SchemeOptions {
            order,
            stepping,
            ..Default::default()
        };
        let schemes = [(Order::First, Stepping::RungeKutta)];
        efficiency_pairs(&w.args, &[mesh], &schemes, &[1, 2], &sw_opts).unwrap();
    }

    #[test]
    fn two_phase_rows_for_every_member_and_layer_set() {
        let mesh = dam_break_mesh(400);
        for member in [
            Member::TpShallowWater,
            Member::TwoLayer,
            Member::SubmarineAvalanche,
            Member::DryGranular,
            Member::TwoVelocity,
            Member::ThreeVelocity,
        ] {
            for layers in [
                TwoPhaseLayers::Mixture,
                TwoPhaseLayers::PureWater,
                TwoPhaseLayers::Dry,
                TwoPhaseLayers::HalfDry,
            ] {
                let tp = member.two_phase().unwrap();
                if member == Member::DryGranular && layers == TwoPhaseLayers::PureWater {
                    // the dry-granular member has no fluid to carry
                    assert!(two_phase_dam_break(&mesh, tp, layers, false).is_err());
                    continue;
                }
                let r =
                    measure_two_phase(member, layers, Kernel::Step, &mesh, 1, 3, None, 0).unwrap();
                assert_eq!(r.steps, 3);
                assert_eq!(r.rejected, 0, "{} {}", member.name(), layers.name());
                let expect = r.cells as f64 * 3.0 / r.seconds[0];
                assert!((r.cell_updates_per_s / expect - 1.0).abs() < 1e-12);
                // the state after the steps is finite and non-negative (an all-dry state
                // advances by TWO_PHASE_DT_MAX without producing NaN)
                let mut s = two_phase_dam_break(&mesh, tp, layers, false).unwrap();
                for _ in 0..3 {
                    s.step(TWO_PHASE_DT_MAX).unwrap();
                }
                assert!(s.time > 0.0 && s.time.is_finite());
                assert!((0..mesh.n_cells()).all(|i| s.state.sol[i] >= 0.0
                    && s.state.mw[i] >= 0.0
                    && s.state.hf[i] >= 0.0
                    && s.state.sv[0][i].is_finite()));
            }
        }
        let r = measure_two_phase(
            Member::ThreeVelocity,
            TwoPhaseLayers::HalfDry,
            Kernel::Run,
            &mesh,
            1,
            0,
            Some(0.1),
            0,
        )
        .unwrap();
        assert!(r.steps > 0);
        assert!(r.l1.is_none(), "no exact solution for a mixture dam break");
        // pure water in the three-velocity member is the shallow-water dam break: its L1
        // error against Stoker equals the SW solver's at order 1 (same scheme, same steps)
        let tp = measure_two_phase(
            Member::ThreeVelocity,
            TwoPhaseLayers::PureWater,
            Kernel::Run,
            &mesh,
            1,
            0,
            Some(1.0),
            0,
        )
        .unwrap();
        let sw = measure(
            Member::ShallowWater,
            Case::DamBreak,
            Kernel::Run,
            &mesh,
            SchemeOptions {
                order: Order::First,
                ..Default::default()
            },
            1,
            0,
            Some(1.0),
            0,
        )
        .unwrap();
        let (a, b) = (tp.l1.unwrap(), sw.l1.unwrap());
        assert!(a > 1e-4 && (a / b - 1.0).abs() < 1e-9, "L1 {a} vs {b}");
        assert_eq!(tp.steps, sw.steps);
        assert!(measure_two_phase(
            Member::ShallowWater,
            TwoPhaseLayers::Mixture,
            Kernel::Step,
            &mesh,
            1,
            1,
            None,
            0
        )
        .is_err());
    }
}
