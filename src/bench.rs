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
//! Members ([`Member`]): the shallow-water member. The two-phase members join by adding a
//! variant and its `setup`/`advance` in [`measure`] (same scenes, same table).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use rayon::prelude::*;

use crate::boundary::BoundaryCondition;
use crate::exact::riemann::dam_break;
use crate::exact::thacker::ThackerPlanar;
use crate::flux::NumericalFlux;
use crate::mesh::{Mesh, MeshSource};
use crate::solver::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState,
};

/// Which kernel to time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Kernel {
    /// the interior edge-flux loop alone
    Flux,
    /// whole time steps
    Step,
    /// a whole short run with its L1 error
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
    /// the shallow-water member
    ShallowWater,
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
    /// model member
    #[arg(long, value_enum, default_value_t = Member::ShallowWater)]
    pub member: Member,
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
    /// skip the memory-bandwidth measurement
    #[arg(long)]
    pub no_bandwidth: bool,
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
    /// CPU seconds of all threads in the median run (None where not measurable)
    pub cpu_seconds: Option<f64>,
    /// L1 depth error against the exact solution (`run` only), (1/|Ω|) Σ |T| |h − h_exact|
    pub l1: Option<f64>,
    /// modelled memory traffic per timed run (bytes)
    pub bytes: f64,
    /// step attempts rejected (negative depth) and retried with half the dt, last run
    pub rejected: u64,
}

impl BenchRow {
    /// Modelled bandwidth of the median run (GB/s).
    pub fn gb_per_s(&self) -> f64 {
        self.bytes / self.seconds[0] / 1e9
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
            for c in 0..n {
                state.h[c] = if mesh.centroid_world(c)[0] < 50.0 {
                    1.0
                } else {
                    0.1
                };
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

/// Measure one configuration: one warm-up and `repeats` timed runs on `threads` threads.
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
    let Member::ShallowWater = member;
    let n = mesh.n_cells();
    let sc = scene(case, mesh, opts.g, t_end);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("thread pool")?;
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
                    let cpu0 = process_cpu_seconds();
                    let t0 = Instant::now();
                    let mut s = make();
                    run_to(&mut s, sc.t_end)?;
                    let sec = stop(t0, cpu0);
                    run_steps = s.steps;
                    rejected = s.rejected_steps;
                    bytes = s.step_bytes() * s.steps as f64;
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
    secs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (median, cpu_seconds) = secs[secs.len() / 2];
    let stages = if opts.order == Order::Second {
        2.0
    } else {
        1.0
    };
    let cell_updates_per_s = match kernel {
        Kernel::Flux => n as f64 * steps as f64 / (stages * median),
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
        rejected,
    })
}

/// CPU seconds used so far by the live threads of this process (Linux: the run times in
/// `/proc/self/task/*/schedstat`, in ns); `None` where unavailable. Unlike wall time, it
/// does not grow when other processes share the cores.
pub fn process_cpu_seconds() -> Option<f64> {
    let mut total = 0u64;
    for entry in std::fs::read_dir("/proc/self/task").ok()? {
        let path = entry.ok()?.path().join("schedstat");
        let text = std::fs::read_to_string(path).ok()?;
        total += text.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total as f64 * 1e-9)
}

/// Memory bandwidth (bytes/s) of a STREAM-like triad `a = b + s c` on `threads` threads,
/// 3 × 2²⁵ doubles (768 MiB; larger than any cache), best of 5, counting 24 bytes per
/// element (no write-allocate traffic).
pub fn triad_bandwidth(threads: usize) -> f64 {
    let n = 1usize << 25;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool");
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
            let src = crate::gmsh::read_msh(p)
                .with_context(|| format!("reading mesh {}", p.display()))?;
            let src = if args.no_reorder {
                src
            } else {
                crate::mesh_order::hilbert_order(&src)
            };
            let (m, _) = Mesh::build(&src).with_context(|| format!("mesh {}", p.display()))?;
            meshes.push(m);
        }
    }
    let bandwidth: Vec<(usize, f64)> = if args.no_bandwidth {
        Vec::new()
    } else {
        threads.iter().map(|&t| (t, triad_bandwidth(t))).collect()
    };
    println!(
        "lahar bench: {} / {}, flux {}, limiter {}, CFL {}, median of {} runs (steps per run: {})",
        match args.member {
            Member::ShallowWater => "shallow water",
        },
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
    println!("| kernel | cells | order | threads | wall s per run (median) | min – max | CPU s | steps | cell-updates/s | per CPU-s | L1(h) | GB/s (model) | % bandwidth |");
    println!("|:--|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|");
    let mut rows = Vec::new();
    for mesh in &meshes {
        for &order in &orders {
            for &kernel in &args.kernels {
                for &t in &threads {
                    let opts = SchemeOptions {
                        order,
                        flux,
                        limiter,
                        cfl: args.cfl,
                        ..Default::default()
                    };
                    let r = measure(
                        args.member,
                        args.case,
                        kernel,
                        mesh,
                        opts,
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
                        if order == Order::First { 1 } else { 2 },
                        t,
                        r.seconds[0],
                        r.seconds[1],
                        r.seconds[2],
                        r.cpu_seconds.map_or("–".into(), |c| format!("{c:.4}")),
                        if r.rejected > 0 { format!("{} ({} rejected)", r.steps, r.rejected) } else { r.steps.to_string() },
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
                    rows.push((r, bw));
                }
            }
        }
    }
    if let Some(path) = &args.csv {
        let mut s = String::from("member,case,kernel,mesh,cells,order,flux,limiter,cfl,threads,median_s,min_s,max_s,cpu_s,steps,cell_updates_per_s,l1,model_gb_per_s,bandwidth_gb_per_s\n");
        for (r, bw) in &rows {
            s.push_str(&format!(
                "shallow-water,{},{},{},{},{},{},{},{},{},{:e},{:e},{:e},{},{},{:e},{},{:e},{}\n",
                case_name(r.case),
                kernel_name(r.kernel),
                r.mesh.replace(',', ";"),
                r.cells,
                if r.opts.order == Order::First { 1 } else { 2 },
                r.opts.flux.name(),
                limiter_name(r.opts.limiter),
                r.opts.cfl,
                r.threads,
                r.seconds[0],
                r.seconds[1],
                r.seconds[2],
                r.cpu_seconds.map_or(String::new(), |c| format!("{c:e}")),
                r.steps,
                r.cell_updates_per_s,
                r.l1.map_or(String::new(), |e| format!("{e:e}")),
                r.gb_per_s(),
                bw.map_or(String::new(), |b| format!("{:e}", b / 1e9)),
            ));
        }
        let tmp = path.with_extension("csv.tmp");
        std::fs::write(&tmp, s).with_context(|| format!("writing {}", tmp.display()))?;
        std::fs::rename(&tmp, path).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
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
}
