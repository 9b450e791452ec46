//! Adversarial scenes: the known breaking points of depth-averaged schemes, run for every
//! shipped scheme option, with the figures that say whether the option survived.
//!
//! `lahar stress` prints the tables (Markdown); `tests/stress_suite.rs` (shallow water) and
//! `tests/two_phase_stress.rs` (the two-phase scenes of [`two_phase`]) check the acceptance
//! rules; `tools/stress_table` regenerates `docs/stress.md`.
//!
//! Each scene is small (≤ a few thousand cells, a few hundred steps) so the whole suite runs in
//! CI. For each scene × option the record is: ran to the end or stopped with a message; the
//! smallest depth; the volume error; the largest velocity where the exact answer is rest; the
//! error against a reference where the scene has one; wall time.

pub mod two_phase;

use std::fmt::Write as _;
use std::time::Instant;

use crate::boundary::BoundaryCondition;
use crate::exact::riemann::{RiemannSolution, SwState as ExactState};
use crate::flux::NumericalFlux;
use crate::mesh::{Mesh, MeshSource};
use crate::raster::Raster;
use crate::solver::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};

/// A scheme option of the shallow-water member.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SchemeChoice {
    /// numerical flux
    pub flux: NumericalFlux,
    /// order
    pub order: Order,
    /// limiter (order 2)
    pub limiter: Limiter,
    /// CFL number
    pub cfl: f64,
    /// local time stepping levels (1: one global step)
    pub time_levels: u32,
    /// time integration of order 2
    pub stepping: Stepping,
}

impl SchemeChoice {
    /// The default options of a scene file.
    pub fn default_options() -> Self {
        let d = SchemeOptions::default();
        Self {
            flux: d.flux,
            order: d.order,
            limiter: d.limiter,
            cfl: d.cfl,
            time_levels: d.time_levels,
            stepping: d.stepping,
        }
    }
    /// Every shipped option at the default CFL.
    pub fn all() -> Vec<Self> {
        let mut v = Vec::new();
        for flux in [
            NumericalFlux::Hll,
            NumericalFlux::Rusanov,
            NumericalFlux::Hllc,
        ] {
            v.push(Self {
                flux,
                order: Order::First,
                limiter: Limiter::default(),
                cfl: 0.9,
                time_levels: 1,
                stepping: Stepping::default(),
            });
            if flux == NumericalFlux::Hll {
                // local time stepping, first order only
                v.push(Self {
                    flux,
                    order: Order::First,
                    limiter: Limiter::default(),
                    cfl: 0.9,
                    time_levels: 4,
                    stepping: Stepping::default(),
                });
            }
            for limiter in [Limiter::Venkatakrishnan, Limiter::BarthJespersen] {
                v.push(Self {
                    flux,
                    order: Order::Second,
                    limiter,
                    cfl: 0.9,
                    time_levels: 1,
                    stepping: Stepping::default(),
                });
            }
            if flux == NumericalFlux::Hll {
                // local time stepping of MUSCL–Hancock
                v.push(Self {
                    flux,
                    order: Order::Second,
                    limiter: Limiter::default(),
                    cfl: 0.9,
                    time_levels: 4,
                    stepping: Stepping::Hancock,
                });
            }
        }
        v
    }
    /// Short label.
    pub fn label(&self) -> String {
        match self.order {
            Order::First if self.time_levels > 1 => {
                format!("{} o1 lts{}", self.flux.name(), self.time_levels)
            }
            Order::First => format!("{} o1", self.flux.name()),
            Order::Second if self.time_levels > 1 => {
                format!(
                    "{} o2 {} lts{}",
                    self.flux.name(),
                    self.stepping.name(),
                    self.time_levels
                )
            }
            Order::Second => format!(
                "{} o2 {}",
                self.flux.name(),
                if self.limiter == Limiter::BarthJespersen {
                    "BJ"
                } else {
                    "VK"
                }
            ),
        }
    }
}

/// What a scene expects of a good answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reference {
    /// Rest must be kept: largest velocity ≤ tolerance (m/s).
    Rest(f64),
    /// 1D Riemann problem along x (left state, right state, position of the jump), L1 depth
    /// error ≤ tolerance (m).
    Riemann(ExactState, ExactState, f64, f64),
    /// The mass-weighted mean x velocity must equal the given value (m/s) within a relative
    /// tolerance (frictionless sheet on a uniform incline: U(t) = g tanθ t exactly).
    MeanVelocity(f64, f64),
    /// No reference: survival (positivity, finiteness, conservation) only.
    None,
}

/// One adversarial scene.
pub struct StressScene {
    /// name
    pub name: &'static str,
    /// what breaks here
    pub what: &'static str,
    /// mesh
    pub mesh: Mesh,
    /// bed per cell
    pub bed: Vec<f64>,
    /// initial state
    pub state: SwState,
    /// `open` on the `west` and `east` tags (walls elsewhere); otherwise walls everywhere
    pub open_ends: bool,
    /// end time (s)
    pub t_end: f64,
    /// reference
    pub reference: Reference,
}

/// The figures of one scene × option.
#[derive(Debug, Clone)]
pub struct StressRecord {
    /// scene name
    pub scene: &'static str,
    /// option label
    pub option: String,
    /// `None` if it ran to the end, else the message it stopped with
    pub stopped: Option<String>,
    /// steps taken
    pub steps: u64,
    /// step attempts rejected (negative depth) and retried
    pub rejected: u64,
    /// smallest depth at the end (m)
    pub min_depth: f64,
    /// all values finite at the end
    pub finite: bool,
    /// relative volume balance error, boundary fluxes included
    pub mass_error: f64,
    /// largest velocity (m/s) where the reference is rest, else NaN
    pub spurious_velocity: f64,
    /// error against the reference (L1 depth in m, or relative mean-velocity error), NaN
    /// without one
    pub reference_error: f64,
    /// the reference tolerance was met (true without a reference)
    pub within_tolerance: bool,
    /// wall time (s)
    pub seconds: f64,
}

impl StressRecord {
    /// Survived: ran to the end with depth ≥ 0, finite values, volume to 1e-12 and the reference
    /// tolerance met.
    pub fn survived(&self) -> bool {
        self.stopped.is_none()
            && self.finite
            && self.min_depth >= 0.0
            && self.mass_error.abs() < 1e-12
            && self.within_tolerance
    }
}

fn rect(lx: f64, ly: f64, nx: usize, ny: usize, jitter: f64) -> Mesh {
    Mesh::build(&MeshSource::rectangle(0.0, 0.0, lx, ly, nx, ny, jitter))
        .expect("mesh")
        .0
}

/// A channel [0, lx] × [0, ly] whose x spacing grows geometrically so that the largest cell is
/// `ratio` times the smallest (smallest cells at x = lx/2).
fn graded_channel(lx: f64, ly: f64, nx_half: usize, ratio: f64) -> Mesh {
    let q = ratio.powf(1.0 / (nx_half as f64 - 1.0));
    let mut w: Vec<f64> = (0..nx_half).map(|k| q.powi(k as i32)).collect();
    let s: f64 = w.iter().sum();
    for x in w.iter_mut() {
        *x *= 0.5 * lx / s;
    }
    let mut xs = vec![0.5 * lx];
    let mut x = 0.5 * lx;
    for d in &w {
        x += d;
        xs.push(x);
    }
    let mut left = vec![];
    let mut x = 0.5 * lx;
    for d in &w {
        x -= d;
        left.push(x);
    }
    left.reverse();
    let mut all = left;
    all.extend(xs);
    let nx = all.len() - 1;
    let ny = 2;
    let mut src = MeshSource::rectangle(0.0, 0.0, 1.0, ly, nx, ny, 0.0);
    for p in src.nodes.iter_mut() {
        let i = (p[0] * nx as f64).round() as usize;
        p[0] = all[i.min(nx)];
    }
    Mesh::build(&src).expect("graded mesh").0
}

fn riemann_init(m: &Mesh, l: ExactState, r: ExactState, x0: f64) -> SwState {
    let n = m.n_cells();
    let mut st = SwState::zeros(n);
    for c in 0..n {
        let s = if m.centroid_world(c)[0] < x0 { l } else { r };
        st.h[c] = s.h;
        st.hu[c] = s.h * s.u;
    }
    st
}

/// The shallow-water scenes of the suite. `colima` is the Colima 5 m DEM when available.
pub fn shallow_water_scenes(colima: Option<&Raster>) -> Vec<StressScene> {
    let mut v = Vec::new();
    let st = |h: f64, u: f64| ExactState { h, u };
    // 1. near vacuum
    for (name, hr) in [
        ("ritter-dry", 0.0),
        ("ritter-1e-12", 1e-12),
        ("ritter-1e-6", 1e-6),
    ] {
        let m = rect(100.0, 2.0, 200, 4, 0.2);
        let state = riemann_init(&m, st(1.0, 0.0), st(hr, 0.0), 50.0);
        v.push(StressScene {
            name,
            what: "dam break into a (near) vacuum: the dry front",
            bed: vec![0.0; m.n_cells()],
            mesh: m,
            state,
            open_ends: false,
            t_end: 4.0,
            reference: Reference::Riemann(st(1.0, 0.0), st(hr, 0.0), 50.0, 8e-3),
        });
    }
    {
        let m = rect(100.0, 2.0, 200, 4, 0.2);
        let state = riemann_init(&m, st(1.0, -7.0), st(1.0, 7.0), 50.0);
        v.push(StressScene {
            name: "dry-gap",
            what: "two rarefactions pulling apart open a dry gap (open ends)",
            bed: vec![0.0; m.n_cells()],
            mesh: m,
            state,
            open_ends: true,
            t_end: 2.0,
            reference: Reference::Riemann(st(1.0, -7.0), st(1.0, 7.0), 50.0, 2e-2),
        });
    }
    // 2. thin fast layers on steep slopes
    if let Some(dem) = colima {
        // 400 m × 400 m on the steep upper cone west of the summit (slopes up to ~40°)
        let (x0, y0) = (644_500.0, 2_157_800.0);
        let m = Mesh::build(&MeshSource::rectangle(x0, y0, 400.0, 400.0, 40, 40, 0.2))
            .expect("mesh")
            .0;
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n)
            .map(|c| {
                dem.triangle_average(m.cell_nodes(c).map(|p| m.to_world(p)))
                    .expect("inside DEM")
            })
            .collect();
        let mut state = SwState::zeros(n);
        for c in 0..n {
            let p = m.centroid_world(c);
            if (p[0] - x0 - 300.0).hypot(p[1] - y0 - 200.0) < 60.0 {
                state.h[c] = 0.01;
            }
        }
        v.push(StressScene {
            name: "colima-sheet",
            what: "1 cm sheet released on the steep Colima cone (real 5 m DEM)",
            mesh: m,
            bed,
            state,
            open_ends: false,
            t_end: 20.0,
            reference: Reference::None,
        });
    }
    for (name, h0) in [("sheet-incline-1m", 1.0), ("sheet-incline-1cm", 0.01)] {
        // a frictionless sheet on a uniform 30° incline (bed b = −x tanθ, vertical depth):
        // the mean velocity grows exactly as g tanθ t while the sheet is away from the walls
        let m = rect(400.0, 20.0, 160, 8, 0.2);
        let n = m.n_cells();
        let tan = 30f64.to_radians().tan();
        let bed: Vec<f64> = (0..n).map(|c| -tan * m.cell_centroid[c][0]).collect();
        let mut state = SwState::zeros(n);
        for c in 0..n {
            let x = m.cell_centroid[c][0];
            if (50.0..100.0).contains(&x) {
                state.h[c] = h0;
            }
        }
        let t_end = 3.0;
        v.push(StressScene {
            name,
            what: "frictionless sheet accelerating down a uniform 30° incline (thin layer: the hydrostatic reconstruction's known weakness on steep slopes)",
            mesh: m,
            bed,
            state,
            open_ends: false,
            t_end,
            reference: Reference::MeanVelocity(9.81 * tan * t_end, 0.02),
        });
    }
    {
        // a 20° incline with ±0.5 m pixel noise (5 m pixels, nearest-pixel bed)
        let m = rect(200.0, 40.0, 80, 16, 0.2);
        let n = m.n_cells();
        let slope = 20f64.to_radians().tan();
        let noise = |x: f64, y: f64| {
            let (i, j) = ((x / 5.0).floor() as i64, (y / 5.0).floor() as i64);
            let mut z = (i * 73_856_093 ^ j * 19_349_663) as u64;
            z = (z ^ (z >> 33)).wrapping_mul(0xff51_afd7_ed55_8ccd);
            z ^= z >> 33;
            (z % 1000) as f64 / 1000.0 - 0.5
        };
        let bed: Vec<f64> = (0..n)
            .map(|c| {
                let p = m.cell_centroid[c];
                -slope * p[0] + noise(p[0], p[1])
            })
            .collect();
        let mut state = SwState::zeros(n);
        for c in 0..n {
            if m.cell_centroid[c][0] < 40.0 {
                state.h[c] = 0.05;
            }
        }
        v.push(StressScene {
            name: "noisy-incline",
            what: "5 cm sheet on a 20° incline with ±0.5 m DEM pixel noise",
            mesh: m,
            bed,
            state,
            open_ends: false,
            t_end: 10.0,
            reference: Reference::None,
        });
        // and rest over the same noisy ground, partly flooded
        let m = rect(200.0, 40.0, 80, 16, 0.2);
        let bed: Vec<f64> = (0..m.n_cells())
            .map(|c| {
                let p = m.cell_centroid[c];
                -0.05 * p[0] + 2.0 * noise(p[0], p[1])
            })
            .collect();
        let mut state = SwState::zeros(m.n_cells());
        for c in 0..m.n_cells() {
            state.h[c] = (-5.0 - bed[c]).max(0.0);
        }
        v.push(StressScene {
            name: "noisy-lake",
            what: "lake at rest over ±1 m pixel noise, wet and dry cells",
            mesh: m,
            bed,
            state,
            open_ends: false,
            t_end: 5.0,
            reference: Reference::Rest(1e-10),
        });
    }
    // 7. mesh pathologies
    {
        let m = rect(100.0, 4.0, 400, 1, 0.0); // 0.25 m × 4 m quads: angles 3.6°
        let state = riemann_init(&m, st(1.0, 0.0), st(0.1, 0.0), 50.0);
        v.push(StressScene {
            name: "slivers",
            what: "Stoker dam break on slivers (smallest angle 3.6°)",
            bed: vec![0.0; m.n_cells()],
            mesh: m,
            state,
            open_ends: false,
            t_end: 4.0,
            reference: Reference::Riemann(st(1.0, 0.0), st(0.1, 0.0), 50.0, 2e-2),
        });
        let m = graded_channel(100.0, 2.0, 60, 100.0);
        let state = riemann_init(&m, st(1.0, 0.0), st(0.1, 0.0), 50.0);
        v.push(StressScene {
            name: "graded-100",
            what: "Stoker dam break across a mesh graded by a size ratio of 100",
            bed: vec![0.0; m.n_cells()],
            mesh: m,
            state,
            open_ends: false,
            t_end: 4.0,
            reference: Reference::Riemann(st(1.0, 0.0), st(0.1, 0.0), 50.0, 4e-2),
        });
        let m = rect(100.0, 1.0, 100, 1, 0.0);
        let state = riemann_init(&m, st(1.0, 0.0), st(0.0, 0.0), 50.0);
        v.push(StressScene {
            name: "one-cell-channel",
            what: "Ritter dam break in a channel one cell wide",
            bed: vec![0.0; m.n_cells()],
            mesh: m,
            state,
            open_ends: false,
            t_end: 4.0,
            reference: Reference::Riemann(st(1.0, 0.0), st(0.0, 0.0), 50.0, 2e-2),
        });
    }
    v
}

/// Run one scene with one option.
pub fn run_scene(scene: &StressScene, opt: SchemeChoice, parallel: bool) -> StressRecord {
    let m = &scene.mesh;
    let opts = SchemeOptions {
        flux: opt.flux,
        order: opt.order,
        limiter: opt.limiter,
        cfl: opt.cfl,
        parallel,
        time_levels: opt.time_levels,
        stepping: opt.stepping,
        ..Default::default()
    };
    let mut rec = StressRecord {
        scene: scene.name,
        option: opt.label(),
        stopped: None,
        steps: 0,
        rejected: 0,
        min_depth: f64::NAN,
        finite: true,
        mass_error: f64::NAN,
        spurious_velocity: f64::NAN,
        reference_error: f64::NAN,
        within_tolerance: true,
        seconds: 0.0,
    };
    if !(opt.cfl > 0.0 && opt.cfl <= crate::solver::shallow_water::CFL_MAX) {
        rec.stopped = Some(format!(
            "refused: cfl = {} is above the linear stability bound {}",
            opt.cfl,
            crate::solver::shallow_water::CFL_MAX
        ));
        return rec;
    }
    let mut s = ShallowWaterSolver::new(
        m,
        StaticFields {
            bed: scene.bed.clone(),
            friction: Friction::None,
        },
        m.boundary_tags
            .iter()
            .map(|t| {
                if scene.open_ends && (t == "west" || t == "east") {
                    BoundaryCondition::Open
                } else {
                    BoundaryCondition::Wall
                }
            })
            .collect(),
        opts,
        scene.state.clone(),
    );
    let v0 = s.volume();
    let t0 = Instant::now();
    while s.time < scene.t_end * (1.0 - 1e-12) {
        if let Err(e) = s.step(scene.t_end - s.time) {
            rec.stopped = Some(e.to_string());
            break;
        }
        if s.steps > 200_000 {
            rec.stopped = Some("more than 200 000 steps".into());
            break;
        }
    }
    rec.seconds = t0.elapsed().as_secs_f64();
    rec.steps = s.steps;
    rec.rejected = s.rejected_steps;
    let st = &s.state;
    rec.finite =
        st.h.iter()
            .chain(&st.hu)
            .chain(&st.hv)
            .all(|v| v.is_finite());
    rec.min_depth = st.h.iter().cloned().fold(f64::INFINITY, f64::min);
    let inflow: f64 = s.boundary_inflow.iter().sum();
    rec.mass_error = (s.volume() - v0 - inflow - s.clipped_volume) / v0;
    match scene.reference {
        Reference::Rest(tol) => {
            let u = (0..m.n_cells())
                .map(|c| {
                    let v = st.velocity(c, s.opts.dry_depth);
                    v[0].hypot(v[1])
                })
                .fold(0.0, f64::max);
            rec.spurious_velocity = u;
            rec.within_tolerance = u <= tol;
        }
        Reference::Riemann(l, r, x0, tol) => {
            let sol = RiemannSolution::new(l, r, s.opts.g);
            let e = (0..m.n_cells())
                .map(|c| {
                    let xi = (m.centroid_world(c)[0] - x0) / s.time;
                    m.cell_area[c] * (st.h[c] - sol.sample(xi).h).abs()
                })
                .sum::<f64>()
                / m.total_area();
            rec.reference_error = e;
            rec.within_tolerance = e <= tol;
        }
        Reference::MeanVelocity(u_exact, tol) => {
            let (mut hu, mut h) = (0.0, 0.0);
            for c in 0..m.n_cells() {
                hu += m.cell_area[c] * st.hu[c];
                h += m.cell_area[c] * st.h[c];
            }
            let e = (hu / h - u_exact).abs() / u_exact;
            rec.reference_error = e;
            rec.within_tolerance = e <= tol;
        }
        Reference::None => {}
    }
    rec
}

/// A table figure: one significant decimal in scientific notation, "–" for "not measured" (NaN).
pub(crate) fn sci(x: f64) -> String {
    if x.is_nan() {
        "–".to_string()
    } else {
        format!("{x:.1e}")
    }
}

/// The Markdown table of records.
pub fn table(records: &[StressRecord]) -> String {
    let mut t = String::from(
        "| scene | option | result | steps (rejected) | min depth (m) | volume error | spurious velocity (m/s) | reference L1 error (m) | wall (s) |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let f = sci;
    for r in records {
        let res = match &r.stopped {
            None if r.survived() => "ok".to_string(),
            None => "ran, out of tolerance".to_string(),
            Some(m) => format!("stopped: {}", m.replace('|', "/")),
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} ({}) | {} | {} | {} | {} | {:.2} |",
            r.scene,
            r.option,
            res,
            r.steps,
            r.rejected,
            f(r.min_depth),
            f(r.mass_error),
            f(r.spurious_velocity),
            f(r.reference_error),
            r.seconds
        );
    }
    t
}

/// Arguments of `lahar stress`.
#[derive(Debug, Clone, clap::Args)]
pub struct StressArgs {
    /// only the default options (faster)
    #[arg(long)]
    pub defaults_only: bool,
    /// CFL number of every option (default: each option's own, 0.9); up to 2
    #[arg(long)]
    pub cfl: Option<f64>,
}

/// Run the suite and print the table plus the CFL-edge checks.
pub fn run(args: &StressArgs) -> anyhow::Result<()> {
    let colima = crate::data::shared_data_dir().join("colima_dem/colimafinemini_5m_utm13n.tif");
    let dem = if colima.exists() {
        Some(Raster::read(&colima)?)
    } else {
        eprintln!(
            "shared data not found ({}): the Colima scene is SKIPPED",
            colima.display()
        );
        None
    };
    let scenes = shallow_water_scenes(dem.as_ref());
    let options = if args.defaults_only {
        vec![SchemeChoice::default_options()]
    } else {
        SchemeChoice::all()
    };
    let options: Vec<SchemeChoice> = options
        .into_iter()
        .map(|mut o| {
            if let Some(c) = args.cfl {
                o.cfl = c;
            }
            o
        })
        .collect();
    let mut records = Vec::new();
    for sc in &scenes {
        for o in &options {
            records.push(run_scene(sc, *o, true));
        }
    }
    // 8. time-step edges on the Stoker slivers scene
    let sliver = scenes
        .iter()
        .find(|s| s.name == "slivers")
        .expect("slivers scene");
    for cfl in [1.0, 1.8, 2.1] {
        let mut o = SchemeChoice::default_options();
        o.cfl = cfl;
        let mut r = run_scene(sliver, o, true);
        r.option = format!("{} cfl {cfl}", o.label());
        records.push(r);
    }
    println!("{}", table(&records));
    println!();
    println!("## Two-phase scenes\n");
    let tp = two_phase::run_all(args.defaults_only, true);
    println!("{}", two_phase::two_phase_table(&tp));
    if !args.defaults_only {
        println!("### Stiff drag (three-velocity, dilatancy off)\n");
        println!("{}", two_phase::drag_summary(&tp));
    }
    Ok(())
}
