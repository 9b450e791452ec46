//! `lahar run`: read a scene, check every input, then run it with outputs scheduled by
//! simulated time, a progress bar and a run log with the mass balance at each snapshot.
//!
//! All input is read and checked **before** the output folder is touched, so bad input
//! leaves no output file behind. Then the memory and output size are estimated and the
//! output folder is proved writable (a full or unwritable folder stops the run at once).
//!
//! Robustness (see docs/robustness.md): checkpoints (`[checkpoint]` keys; the last two are
//! kept) hold the whole evolving state, so `--resume` continues bit for bit and truncates
//! every output to the records the checkpoint saw; a stop request (SIGINT/SIGTERM) finishes
//! the step, checkpoints and flushes; every value written is checked finite, and a solver
//! failure writes the last good state to `<name>_last_good_step<N>.vtu`. The NetCDF file
//! carries the mass balance per phase and boundary tag as time series.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};

pub mod advise_scene;
pub mod two_phase;

use crate::boundary::{BoundaryCondition, TimeSeries};
use crate::checkpoint::{Checkpoint, CheckpointSet, Fnv};
use crate::gmsh::load_mesh;
use crate::guard::{
    check_finite, estimate, free_space, human_bytes, probe_output_folder, RunSize, RunStopped,
    StopFlag,
};
use crate::mesh::{CellLocator, Mesh};
use crate::output::{
    write_map_geotiffs, BalanceLayout, FieldMeta, Gauge, GaugeRecorder, MaxMaps, Observer,
    OutputContext, PhaseBalance, Snapshot, UgridNetcdf, VtkSeries,
};
use crate::raster::{crs_disagreement, Crs, Raster};
use crate::scene::{BoundarySpec, FieldSpec, Scene, SimpleBoundary};
use crate::solver::shallow_water::StepError;
use crate::solver::{Friction, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

/// Options from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// override of `[output] dir`
    pub out_dir: Option<PathBuf>,
    /// no progress bar, no log on stderr
    pub quiet: bool,
    /// continue from the newest valid checkpoint in the output folder
    pub resume: bool,
    /// a stop request (e.g. from SIGINT/SIGTERM): the run finishes its step, writes a
    /// checkpoint, flushes its outputs and returns [`RunStopped::Interrupted`]
    pub stop: Option<StopFlag>,
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunSummary {
    /// steps taken
    pub steps: u64,
    /// final time
    pub time: f64,
    /// wall seconds of the time loop
    pub wall_seconds: f64,
    /// cells
    pub n_cells: usize,
    /// relative volume balance error at the end: (V − V0 − boundary inflow − clipping) /
    /// max(V0, V, Σ_tags |boundary inflow|)
    pub mass_error: f64,
    /// output folder
    pub out_dir: PathBuf,
    /// depth per cell at the end (m)
    pub final_depth: Vec<f64>,
    /// maximum depth, speed and arrival time per cell
    pub maps: MaxMaps,
    /// cell areas (m²) of the mesh that was run
    pub cell_area: Vec<f64>,
    /// cell centroids (world coordinates) of the mesh that was run
    pub cell_centroid: Vec<[f64; 2]>,
    /// cell-updates per wall second of the time loop
    pub cell_updates_per_second: f64,
    /// whether the run ended because the flow stopped (`[time] stop_kinetic_fraction`)
    pub flow_stopped: bool,
}

/// Output fields of the shallow-water member (names shared with the later members).
pub const SW_FIELDS: [FieldMeta; 5] = [
    FieldMeta {
        name: "depth",
        long_name: "flow depth (total flow thickness)",
        units: "m",
        standard_name: Some("sea_floor_depth_below_sea_surface"),
    },
    FieldMeta {
        name: "eta",
        long_name: "free-surface elevation",
        units: "m",
        standard_name: Some("sea_surface_height_above_geoid"),
    },
    FieldMeta {
        name: "u_x",
        long_name: "fluid velocity, x component",
        units: "m s-1",
        standard_name: Some("eastward_sea_water_velocity"),
    },
    FieldMeta {
        name: "u_y",
        long_name: "fluid velocity, y component",
        units: "m s-1",
        standard_name: Some("northward_sea_water_velocity"),
    },
    FieldMeta {
        name: "speed",
        long_name: "flow speed",
        units: "m s-1",
        standard_name: None,
    },
];

/// Everything a shallow-water run needs, read and checked.
pub struct Prepared {
    /// mesh, bed, CRS, scene and the log lines gathered while reading them
    pub base: Base,
    /// friction
    pub friction: Friction,
    /// initial state
    pub state: SwState,
    /// boundary condition per tag
    pub boundaries: Vec<BoundaryCondition>,
}

/// Sample a field spec at every cell centroid.
fn sample_field(spec: &FieldSpec, mesh: &Mesh, what: &str) -> Result<Vec<f64>> {
    let n = mesh.n_cells();
    Ok(match spec {
        FieldSpec::Constant(v) => vec![*v; n],
        FieldSpec::Raster { raster } => {
            let r = Raster::read(raster).with_context(|| format!("reading the {what} raster"))?;
            let mut out = Vec::with_capacity(n);
            for c in 0..n {
                let p = mesh.centroid_world(c);
                out.push(r.bilinear(p[0], p[1]).with_context(|| {
                    format!(
                        "{what}: cell {c} (element {}) centred at ({:.3}, {:.3})",
                        mesh.element_tag[c], p[0], p[1]
                    )
                })?);
            }
            out
        }
        FieldSpec::Polygons { polygons, default } => {
            use parry2d_f64::math::Vector2;
            let polys: Vec<(Vec<Vector2>, f64)> = polygons
                .iter()
                .map(|p| {
                    (
                        p.points.iter().map(|q| Vector2::new(q[0], q[1])).collect(),
                        p.value,
                    )
                })
                .collect();
            (0..n)
                .map(|c| {
                    let p = mesh.centroid_world(c);
                    let pt = Vector2::new(p[0], p[1]);
                    polys
                        .iter()
                        .find(|(poly, _)| parry2d_f64::utils::point_in_poly2d(pt, poly))
                        .map_or(*default, |(_, v)| *v)
                })
                .collect()
        }
    })
}

/// Read and check every input of a scene. Touches no output.
pub fn prepare(scene_path: &Path) -> Result<Prepared> {
    let scene = Scene::read(scene_path)?;
    let (mesh, report) = load_mesh(&scene.mesh.file)?;
    prepare_with_mesh(scene, mesh, &report)
}

/// Mesh, bed and CRS of a scene (what every member shares); touches no output.
pub fn prepare_base(scene: Scene, mesh: Mesh, report: &crate::mesh::BuildReport) -> Result<Base> {
    let mut log = Vec::new();
    log.push(format!(
        "mesh {}: {} cells, {} nodes, {} edges, area {:.6e} m², local origin ({}, {})",
        scene.mesh.file.display(),
        mesh.n_cells(),
        mesh.n_nodes(),
        mesh.n_edges(),
        mesh.total_area(),
        mesh.origin[0],
        mesh.origin[1]
    ));
    log.extend(report.warnings.iter().map(|w| format!("warning: {w}")));
    let n = mesh.n_cells();

    // bed
    let mut crs = Crs::default();
    if let Some(c) = &scene.crs {
        crs.epsg = c
            .trim()
            .to_ascii_uppercase()
            .strip_prefix("EPSG:")
            .and_then(|s| s.parse().ok());
        if crs.epsg.is_none() {
            bail!(
                "{}: crs = \"{c}\": expected \"EPSG:nnnn\"",
                scene.path.display()
            );
        }
    }
    let mut dem_cell = None;
    let bed: Vec<f64> = if let Some(z) = scene.topography.elevation {
        log.push(format!("bed: constant elevation {z} m"));
        vec![z; n]
    } else if scene.topography.from_mesh_nodes {
        log.push("bed: mean of the mesh nodes' z coordinates per triangle".into());
        (0..n)
            .map(|c| {
                mesh.triangles[c]
                    .iter()
                    .map(|&k| mesh.node_z[k as usize])
                    .sum::<f64>()
                    / 3.0
            })
            .collect()
    } else {
        let file = scene.topography.file.as_ref().expect("validated");
        let dem = Raster::read(file)?;
        dem_cell = Some(dem.dx.min(dem.dy));
        log.push(format!(
            "bed: DEM {} ({}×{} cells of {}×{} m, CRS {}); per cell: mean of the bilinear DEM at the three edge midpoints",
            file.display(),
            dem.ncols,
            dem.nrows,
            dem.dx,
            dem.dy,
            dem.crs.epsg.map_or("unknown".to_string(), |e| format!("EPSG:{e}"))
        ));
        if let Some(w) = crs_disagreement(&crs, &dem.crs) {
            log.push(format!("warning: {w}"));
        }
        if crs.epsg.is_none() {
            crs = dem.crs.clone();
        }
        let mb = mesh.bbox_world();
        let de = dem.extent();
        if mb[0] < de[0] || mb[1] < de[1] || mb[2] > de[2] || mb[3] > de[3] {
            log.push(format!(
                "warning: the mesh bounding box {mb:?} is not inside the DEM extent {de:?}"
            ));
        }
        let mut bed = Vec::with_capacity(n);
        for c in 0..n {
            let p = mesh.cell_nodes(c).map(|q| mesh.to_world(q));
            let z = dem.triangle_average(p).with_context(|| {
                let w = mesh.centroid_world(c);
                format!(
                    "mesh cell {c} (element {}) centred at ({:.3}, {:.3}) is not covered by valid DEM data",
                    mesh.element_tag[c], w[0], w[1]
                )
            })?;
            bed.push(z);
        }
        bed
    };

    Ok(Base {
        scene,
        mesh,
        bed,
        crs,
        dem_cell,
        log,
    })
}

/// As [`prepare`], for a scene already read and a mesh given by the caller (e.g. a refined
/// mesh in a convergence study). Shallow-water scenes only.
pub fn prepare_with_mesh(
    scene: Scene,
    mesh: Mesh,
    report: &crate::mesh::BuildReport,
) -> Result<Prepared> {
    if scene.model.kind != crate::scene::ModelKind::ShallowWater {
        bail!(
            "{}: [model] kind = \"{}\" is a two-phase member; this entry point prepares shallow-water scenes (use `lahar run`)",
            scene.path.display(),
            scene.model.kind.name()
        );
    }
    let Base {
        scene,
        mesh,
        bed,
        crs,
        dem_cell,
        mut log,
    } = prepare_base(scene, mesh, report)?;
    let n = mesh.n_cells();
    // initial state
    let mut state = SwState::zeros(n);
    if let Some(eta) = &scene.initial.eta {
        let eta = sample_field(eta, &mesh, "initial eta")?;
        for c in 0..n {
            state.h[c] = (eta[c] - bed[c]).max(0.0);
        }
    } else {
        let d = sample_field(
            scene.initial.depth.as_ref().expect("validated"),
            &mesh,
            "initial depth",
        )?;
        for c in 0..n {
            if !(d[c] >= 0.0) {
                let w = mesh.centroid_world(c);
                bail!(
                    "{}: [initial] depth is {} at cell {c} (element {}) centred at ({:.3}, {:.3}); a depth must be ≥ 0",
                    scene.path.display(),
                    d[c],
                    mesh.element_tag[c],
                    w[0],
                    w[1]
                );
            }
        }
        state.h = d;
    }
    for (spec, target) in [(&scene.initial.u, 0), (&scene.initial.v, 1)] {
        if let Some(spec) = spec {
            let vel = sample_field(spec, &mesh, "initial velocity")?;
            for c in 0..n {
                let q = state.h[c] * vel[c];
                if target == 0 {
                    state.hu[c] = q;
                } else {
                    state.hv[c] = q;
                }
            }
        }
    }
    for c in 0..n {
        if !(state.h[c].is_finite()
            && state.hu[c].is_finite()
            && state.hv[c].is_finite()
            && bed[c].is_finite())
        {
            let w = mesh.centroid_world(c);
            bail!(
                "initial state is not finite at cell {c} ({:.3}, {:.3})",
                w[0],
                w[1]
            );
        }
    }

    // friction
    let friction = match &scene.friction.manning {
        None => Friction::None,
        Some(spec) => {
            let nm = sample_field(spec, &mesh, "Manning coefficient")?;
            if let Some(c) = nm.iter().position(|v| !(*v >= 0.0)) {
                bail!(
                    "{}: Manning coefficient {} at cell {c}: expected ≥ 0",
                    scene.path.display(),
                    nm[c]
                );
            }
            Friction::Manning(nm)
        }
    };

    // boundaries
    for tag in scene.boundary.keys() {
        if mesh.tag_index(tag).is_none() {
            bail!(
                "{}: [boundary] {tag}: the mesh {} has no boundary tag `{tag}` (its tags: {})",
                scene.path.display(),
                scene.mesh.file.display(),
                mesh.boundary_tags.join(", ")
            );
        }
    }
    let mut boundaries = Vec::new();
    for tag in &mesh.boundary_tags {
        let bc = match scene.boundary.get(tag) {
            None => {
                log.push(format!(
                    "boundary `{tag}`: no condition given, using a wall"
                ));
                BoundaryCondition::Wall
            }
            Some(BoundarySpec::Simple(SimpleBoundary::Wall)) => BoundaryCondition::Wall,
            Some(BoundarySpec::Simple(SimpleBoundary::Open)) => BoundaryCondition::Open,
            Some(BoundarySpec::Table(t)) => {
                let series = || -> Result<TimeSeries> {
                    Ok(match (&t.file, t.value.or(t.discharge)) {
                        (Some(f), _) => TimeSeries::read_csv(f)?,
                        (None, Some(v)) => TimeSeries::constant(v),
                        _ => unreachable!("validated"),
                    })
                };
                match t.kind.as_str() {
                    "wall" => BoundaryCondition::Wall,
                    "open" => BoundaryCondition::Open,
                    "stage" => BoundaryCondition::Stage(series()?),
                    "inflow" => BoundaryCondition::Inflow(series()?),
                    _ => unreachable!("validated"),
                }
            }
        };
        log.push(format!("boundary `{tag}`: {}", bc.kind()));
        boundaries.push(bc);
    }
    Ok(Prepared {
        base: Base {
            scene,
            mesh,
            bed,
            crs,
            dem_cell,
            log,
        },
        friction,
        state,
        boundaries,
    })
}

/// The run log: lines go to `<dir>/<name>.log` and, unless quiet, to stderr.
struct RunLog {
    file: std::fs::File,
    quiet: bool,
    bar: Option<indicatif::ProgressBar>,
}

impl RunLog {
    fn line(&mut self, s: &str) {
        let _ = writeln!(self.file, "{s}");
        if !self.quiet {
            match &self.bar {
                Some(b) if !b.is_hidden() => b.println(s),
                _ => eprintln!("{s}"),
            }
        }
    }
    fn flush(&mut self) {
        let _ = self.file.flush();
        let _ = self.file.sync_data();
    }
}

/// Run a scene end to end (any member of the hierarchy).
pub fn run_scene(scene_path: &Path, opts: &RunOptions) -> Result<RunSummary> {
    let scene = Scene::read(scene_path)?;
    let threads = scene.numerics.threads;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    if scene.model.kind == crate::scene::ModelKind::ShallowWater {
        let (mesh, report) = load_mesh(&scene.mesh.file)?;
        let prep = prepare_with_mesh(scene, mesh, &report)?;
        pool.install(|| run_prepared(prep, opts))
    } else {
        let (mesh, report) = load_mesh(&scene.mesh.file)?;
        let base = prepare_base(scene, mesh, &report)?;
        pool.install(|| two_phase::run_two_phase(base, opts))
    }
}

/// Phase names of the shallow-water member in the mass balance.
pub const SW_PHASES: [&str; 1] = ["water"];

/// Fingerprint of what a checkpoint must be resumed with: mesh nodes, triangles, boundary
/// tags and bed, bit for bit.
fn run_fingerprint(mesh: &Mesh, bed: &[f64]) -> u64 {
    let mut h = Fnv::new();
    h.update_f64(&mesh.origin);
    for p in &mesh.nodes {
        h.update_f64(p);
    }
    for t in &mesh.triangles {
        for k in t {
            h.update(&k.to_le_bytes());
        }
    }
    for tag in &mesh.boundary_tags {
        h.update(tag.as_bytes());
        h.update(&[0]);
    }
    h.update_f64(bed);
    h.0
}

/// The mass balance of the shallow-water solver, relative to
/// `scale = max(V0, V, Σ_tags |inflow_tag|)` so that it is meaningful in open domains too.
fn sw_balance(s: &ShallowWaterSolver, v0: f64) -> PhaseBalance {
    let v = s.volume();
    let inflow: f64 = s.boundary_inflow.iter().sum();
    let through: f64 = s.boundary_inflow.iter().map(|x| x.abs()).sum();
    let scale = v0.max(v).max(through).max(f64::MIN_POSITIVE);
    PhaseBalance {
        volume: v,
        boundary_inflow: s.boundary_inflow.clone(),
        clipped_volume: s.clipped_volume,
        balance_error: (v - v0 - inflow - s.clipped_volume) / scale,
    }
}

/// Checkpoint entry names (documented in docs/robustness.md).
pub(crate) mod ck {
    pub const FINGERPRINT: &str = "run/fingerprint";
    pub const SCENE_HASH: &str = "run/scene_hash";
    pub const N_CELLS: &str = "run/n_cells";
    pub const TIME: &str = "solver/time";
    pub const STEPS: &str = "solver/steps";
    pub const REJECTED: &str = "solver/rejected_steps";
    pub const CLIPPED: &str = "solver/clipped_volume";
    pub const INFLOW: &str = "solver/boundary_inflow";
    pub const H: &str = "state/h";
    pub const HU: &str = "state/hu";
    pub const HV: &str = "state/hv";
    pub const V0: &str = "balance/initial_volume";
    pub const V0_PHASES: &str = "balance/initial_volumes";
    pub const KE_PEAK: &str = "driver/kinetic_energy_peak";
    pub const MAX_DEPTH: &str = "maps/max_depth";
    pub const MAX_SPEED: &str = "maps/max_speed";
    pub const ARRIVAL: &str = "maps/arrival_time";
    pub const SNAP_TIMES: &str = "driver/snapshot_times";
    pub const NEXT_GAUGE: &str = "driver/next_gauge";
    pub const WALL: &str = "driver/wall_seconds";
    pub const REC_NETCDF: &str = "records/netcdf";
    pub const REC_VTK: &str = "records/vtk";
    pub const REC_GAUGES: &str = "records/gauges";
}

/// Why a step failed, as the driver reports it.
pub(crate) struct StepFailure {
    /// the message
    pub detail: String,
    /// the offending cell, if known
    pub cell: Option<usize>,
}

impl StepFailure {
    /// From a solver's error and the cell it names.
    pub(crate) fn new(e: &dyn std::fmt::Display, cell: Option<usize>) -> Self {
        Self {
            detail: e.to_string(),
            cell,
        }
    }
}

/// What the run driver needs from a member of the hierarchy: the solver behind one
/// interface, so that the outputs, checkpoints, guards, balance and summary are written once.
pub(crate) trait RunModel {
    /// The log line naming the member and why it was chosen.
    fn member_line(&self, scene: &Scene) -> String;
    /// Output fields.
    fn fields(&self) -> &'static [FieldMeta];
    /// Fill the output fields (one vector per field).
    fn fill(&self, bed: &[f64], f: &mut [Vec<f64>]);
    /// Phase names of the mass balance.
    fn phases(&self) -> Vec<String>;
    /// Volume of each phase in the domain (m³).
    fn volumes(&self) -> Vec<f64>;
    /// Balance of each phase against the initial volumes.
    fn balances(&self, v0: &[f64]) -> Vec<PhaseBalance>;
    /// simulated time
    fn time(&self) -> f64;
    /// steps taken
    fn steps(&self) -> u64;
    /// rejected steps
    fn rejected(&self) -> u64;
    /// Advance one step of at most `dt_max`; on failure the state is the last good one.
    fn step(&mut self, dt_max: f64) -> Result<(), StepFailure>;
    /// Flow thickness and speed per cell (for the maxima and arrival maps).
    fn depth_speed(&self, depth: &mut [f64], speed: &mut [f64]);
    /// Domain kinetic energy (J, or m⁵/s² for the shallow-water member: ρ = 1).
    fn kinetic_energy(&self) -> f64;
    /// A wave-speed scale of the initial state (m/s), for output size estimates.
    fn speed_scale(&self) -> f64;
    /// Put the evolving state into a checkpoint.
    fn save(&self, c: &mut Checkpoint);
    /// Restore the evolving state from a checkpoint.
    fn restore(&mut self, c: &Checkpoint) -> Result<()>;
    /// Wall time per pipeline phase.
    fn phase_times(&self) -> Vec<(&'static str, f64)>;
    /// Called once per accepted step (e.g. per-cell flags that must be accumulated).
    fn after_step(&mut self) {}
}

/// The shallow-water member behind [`RunModel`].
struct SwModel<'m> {
    solver: ShallowWaterSolver<'m>,
}

impl RunModel for SwModel<'_> {
    fn member_line(&self, scene: &Scene) -> String {
        format!(
            "model: shallow-water (φ ≡ 0 member of the hierarchy, paper §4.6): the scene asks for pure water, so the cheapest member is used; flux {}, order {}, CFL {}, {} thread(s){}{}",
            self.solver.opts.flux.name(),
            scene.numerics.order,
            self.solver.opts.cfl,
            rayon::current_num_threads(),
            if self.solver.opts.time_levels > 1 {
                format!("; local time stepping with up to {} levels (each cell steps dt_0 · 2^k, k < {}, the largest its own signal speeds allow; one step below = one cycle)", self.solver.opts.time_levels, self.solver.opts.time_levels)
            } else {
                String::new()
            },
            if self.solver.opts.cfl > 1.0 {
                "; CFL above 1: positive depths are not guaranteed by construction, a step that produces a negative depth is rejected and redone with half the step (counted below)"
            } else {
                ""
            }
        )
    }
    fn fields(&self) -> &'static [FieldMeta] {
        &SW_FIELDS
    }
    fn fill(&self, bed: &[f64], f: &mut [Vec<f64>]) {
        let s = &self.solver;
        let dry = s.opts.dry_depth;
        for c in 0..bed.len() {
            let h = s.state.h[c];
            let v = s.state.velocity(c, dry);
            f[0][c] = h;
            f[1][c] = h + bed[c];
            f[2][c] = v[0];
            f[3][c] = v[1];
            f[4][c] = v[0].hypot(v[1]);
        }
    }
    fn phases(&self) -> Vec<String> {
        SW_PHASES.iter().map(|s| s.to_string()).collect()
    }
    fn volumes(&self) -> Vec<f64> {
        vec![self.solver.volume()]
    }
    fn balances(&self, v0: &[f64]) -> Vec<PhaseBalance> {
        vec![sw_balance(&self.solver, v0[0])]
    }
    fn time(&self) -> f64 {
        self.solver.time
    }
    fn steps(&self) -> u64 {
        self.solver.steps
    }
    fn rejected(&self) -> u64 {
        self.solver.rejected_steps
    }
    fn step(&mut self, dt_max: f64) -> Result<(), StepFailure> {
        let failed_cell = |e: &StepError| match e {
            StepError::Invalid { cell, .. } => Some(*cell),
            #[allow(unreachable_patterns)]
            _ => None,
        };
        self.solver
            .step(dt_max)
            .map(|_| ())
            .map_err(|e| StepFailure::new(&e, failed_cell(&e)))
    }
    fn depth_speed(&self, depth: &mut [f64], speed: &mut [f64]) {
        let dry = self.solver.opts.dry_depth;
        let st = &self.solver.state;
        depth.copy_from_slice(&st.h);
        for (c, s) in speed.iter_mut().enumerate() {
            let v = st.velocity(c, dry);
            *s = v[0].hypot(v[1]);
        }
    }
    fn kinetic_energy(&self) -> f64 {
        let st = &self.solver.state;
        let a = &self.solver.mesh().cell_area;
        let dry = self.solver.opts.dry_depth;
        (0..a.len())
            .filter(|&c| st.h[c] > dry)
            .map(|c| 0.5 * (st.hu[c] * st.hu[c] + st.hv[c] * st.hv[c]) / st.h[c] * a[c])
            .sum()
    }
    fn speed_scale(&self) -> f64 {
        let g = self.solver.opts.g;
        let st = &self.solver.state;
        let dry = self.solver.opts.dry_depth;
        (0..st.h.len())
            .map(|c| {
                let v = st.velocity(c, dry);
                v[0].hypot(v[1]) + (g * st.h[c].max(1.0)).sqrt()
            })
            .fold(0.0, f64::max)
    }
    fn save(&self, c: &mut Checkpoint) {
        let s = &self.solver;
        c.put_scalar(ck::TIME, s.time);
        c.put_count(ck::STEPS, s.steps);
        c.put_count(ck::REJECTED, s.rejected_steps);
        c.put_scalar(ck::CLIPPED, s.clipped_volume);
        c.put_f64(ck::INFLOW, &s.boundary_inflow);
        c.put_f64(ck::H, &s.state.h);
        c.put_f64(ck::HU, &s.state.hu);
        c.put_f64(ck::HV, &s.state.hv);
    }
    fn restore(&mut self, c: &Checkpoint) -> Result<()> {
        let s = &mut self.solver;
        let n = s.state.h.len();
        let nt = s.boundary_inflow.len();
        s.time = c.scalar(ck::TIME)?;
        s.steps = c.count(ck::STEPS)?;
        s.rejected_steps = c.count(ck::REJECTED)?;
        s.clipped_volume = c.scalar(ck::CLIPPED)?;
        s.boundary_inflow
            .copy_from_slice(c.f64s(ck::INFLOW, Some(nt))?);
        s.state.h.copy_from_slice(c.f64s(ck::H, Some(n))?);
        s.state.hu.copy_from_slice(c.f64s(ck::HU, Some(n))?);
        s.state.hv.copy_from_slice(c.f64s(ck::HV, Some(n))?);
        Ok(())
    }
    fn phase_times(&self) -> Vec<(&'static str, f64)> {
        crate::solver::shallow_water::PHASES
            .iter()
            .zip(&self.solver.timers.total)
            .map(|(p, d)| (p.name(), d.as_secs_f64()))
            .collect()
    }
}

/// Mesh, bed and CRS of a run, with the log lines gathered while reading them: what every
/// member shares.
pub struct Base {
    /// the scene
    pub scene: Scene,
    /// the mesh
    pub mesh: Mesh,
    /// bed per cell (m)
    pub bed: Vec<f64>,
    /// CRS of the run
    pub crs: Crs,
    /// cell size of the DEM, if any
    pub dem_cell: Option<f64>,
    /// log lines gathered while preparing
    pub log: Vec<String>,
}

/// Run prepared inputs (in the current rayon pool).
pub fn run_prepared(prep: Prepared, opts: &RunOptions) -> Result<RunSummary> {
    let Prepared {
        base,
        friction,
        state,
        boundaries,
    } = prep;
    let scene = &base.scene;
    let opts_s = SchemeOptions {
        flux: scene.numerics.flux,
        order: scene.numerics.order(),
        cfl: scene.numerics.cfl,
        limiter: scene.numerics.limiter,
        stepping: scene.numerics.stepping,
        dry_depth: scene.numerics.dry_depth,
        g: scene.model.gravity,
        parallel: rayon::current_num_threads() > 1,
        time_levels: scene.numerics.time_levels,
    };
    let solver = ShallowWaterSolver::new(
        &base.mesh,
        StaticFields {
            bed: base.bed.clone(),
            friction,
        },
        boundaries,
        opts_s,
        state,
    );
    let lts_report =
        |m: &SwModel, _: &MaxMaps, end: &RunEnd, sink: &mut dyn FnMut(&str)| -> Result<()> {
            let s = &m.solver;
            if s.opts.time_levels > 1 {
                sink(&lts_summary(&s.lts_counters, end));
            }
            Ok(())
        };
    drive(&base, SwModel { solver }, opts, Some(&lts_report))
}

/// The run-log line of local time stepping: cells per level, the cell-updates taken against
/// those of the global step, and the rate in cell-updates actually taken.
fn lts_summary(c: &crate::solver::shallow_water::LtsCounters, end: &RunEnd) -> String {
    let total: u64 = c.cells_per_level.iter().sum();
    let mut per = String::new();
    for (m, &k) in c.cells_per_level.iter().enumerate() {
        if k > 0 {
            let _ = write!(
                per,
                "{}level {m} {:.1}%",
                if per.is_empty() { "" } else { ", " },
                100.0 * k as f64 / total.max(1) as f64
            );
        }
    }
    let ratio = c.cell_updates as f64 / (c.global_cell_updates as f64).max(1.0);
    // the driver's rate counts cells × cycles; the work taken is cells × ratio × substeps
    let taken = end.cell_updates_per_second * c.cell_updates as f64
        / (c.cycles as f64 * (total as f64 / c.cycles.max(1) as f64)).max(1.0);
    format!(
        "local time stepping: {} cycles, {} substeps, {} cycles redone with fewer levels; cells per level (mean over cycles): {per}; cell-updates {:.4e} = {:.3} of the global step's {:.4e} (work saved ×{:.2}); {:.3e} cell-updates taken per wall second",
        c.cycles,
        c.substeps,
        c.rejected_cycles,
        c.cell_updates as f64,
        ratio,
        c.global_cell_updates as f64,
        1.0 / ratio.max(1e-300),
        taken
    )
}

/// What the driver knows at the end of a run, for a member's own end-of-run report.
pub(crate) struct RunEnd {
    /// the run ended because the flow stopped
    pub flow_stopped: bool,
    /// cell-updates per wall second of the time loop
    pub cell_updates_per_second: f64,
    /// steps taken by this process (after a resume: since the checkpoint)
    pub steps_run: u64,
}

/// Extra end-of-run reporting of a member (the two-phase run summary).
pub(crate) type Epilogue<'a, M> =
    &'a dyn Fn(&M, &MaxMaps, &RunEnd, &mut dyn FnMut(&str)) -> Result<()>;

/// The time loop shared by every member: outputs by simulated time, gauges, maxima, checkpoints,
/// guards, stop requests, the balance per phase, the stop criterion on kinetic energy.
pub(crate) fn drive<M: RunModel>(
    base: &Base,
    mut model: M,
    opts: &RunOptions,
    epilogue: Option<Epilogue<'_, M>>,
) -> Result<RunSummary> {
    let Base {
        scene,
        mesh,
        bed,
        crs,
        dem_cell,
        log: prep_log,
    } = base;
    let out_dir = opts
        .out_dir
        .clone()
        .unwrap_or_else(|| scene.output.dir.clone());
    let name = scene.name.clone();
    let locator = CellLocator::new(mesh);
    let gauges: Vec<Gauge> = scene
        .output
        .gauges
        .iter()
        .map(|g| Gauge {
            name: g.name.clone(),
            x: g.x,
            y: g.y,
        })
        .collect();
    for g in &gauges {
        if locator.locate(mesh, g.x, g.y).is_none() {
            bail!(
                "{}: gauge `{}` at ({}, {}) lies outside the mesh",
                scene.path.display(),
                g.name,
                g.x,
                g.y
            );
        }
    }
    let n = mesh.n_cells();
    let t_end = scene.time.end;
    let interval = scene.snapshot_interval();
    let gauge_dt = scene.output.gauge_interval;
    let fingerprint = run_fingerprint(mesh, bed);
    let scene_hash = {
        let mut h = Fnv::new();
        h.update(&std::fs::read(&scene.path).unwrap_or_default());
        h.0
    };
    let field_meta = model.fields();

    // size estimate, then prove the output folder writable (creating it)
    let cfl = scene.numerics.cfl;
    let n_snapshots = (t_end / interval).ceil() as u64 + 1;
    let steps_guess = {
        // a rough step count from the initial wave speeds (used for gauges every step)
        let c = model.speed_scale();
        let h = (0..n)
            .map(|c| mesh.cell_length_scale(c))
            .fold(f64::INFINITY, f64::min);
        ((t_end * c / (cfl * h / 3.0).max(1e-300)).ceil() as u64).min(u64::MAX / 2)
    };
    let gauge_records = if gauges.is_empty() {
        0
    } else if gauge_dt > 0.0 {
        (t_end / gauge_dt).ceil() as u64 + 1
    } else {
        steps_guess
    };
    let map_res = scene
        .output
        .map_resolution
        .or(*dem_cell)
        .filter(|r| *r > 0.0);
    let map_pixels = map_res.map_or(0, |r| {
        let b = mesh.bbox_world();
        (((b[2] - b[0]) / r).ceil() * ((b[3] - b[1]) / r).ceil()) as u64
    });
    let ckpt_on = scene.checkpoint.interval.is_some() || scene.checkpoint.wall_minutes > 0.0;
    let est = estimate(&RunSize {
        cells: n,
        nodes: mesh.n_nodes(),
        edges: mesh.n_edges(),
        fields: field_meta.len(),
        snapshots: n_snapshots,
        gauge_records,
        gauges: gauges.len(),
        netcdf: scene.output.netcdf,
        vtk: scene.output.vtk,
        checkpoints: ckpt_on,
        map_pixels,
    });
    probe_output_folder(&out_dir, est.output_total())?;
    let free = free_space(&out_dir);

    // checkpoints: a fresh run starts clean, a resumed one reads the newest valid one
    let ckpts = CheckpointSet::new(&out_dir, &name);
    let mut skipped_ckpts = Vec::new();
    let resume_from = if opts.resume {
        let (ck, skipped) = ckpts.newest_valid();
        skipped_ckpts = skipped;
        let Some(ck) = ck else {
            let mut msg = format!(
                "--resume: no valid checkpoint `{name}_step*.ckpt` in {}; run the scene without --resume to start it from t = 0",
                out_dir.display()
            );
            for s in &skipped_ckpts {
                let _ = write!(msg, "\n  skipped {s}");
            }
            bail!(msg);
        };
        if ck.count(ck::N_CELLS)? != n as u64 || ck.count(ck::FINGERPRINT)? != fingerprint {
            bail!(
                "--resume: {} was written for another mesh or bed than the scene {} now gives; run without --resume",
                ck.path.display(),
                scene.path.display()
            );
        }
        Some(ck)
    } else {
        ckpts.remove_all()?;
        None
    };

    // the run log: appended to when resuming
    let log_path = out_dir.join(format!("{name}.log"));
    let file = if resume_from.is_some() {
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log_path)
    } else {
        std::fs::File::create(&log_path)
    }
    .with_context(|| format!("cannot write {}", log_path.display()))?;
    let mut log = RunLog {
        file,
        quiet: opts.quiet,
        bar: None,
    };
    log.line(&format!(
        "lahar {} — scene {} ({})",
        env!("CARGO_PKG_VERSION"),
        scene.path.display(),
        name
    ));
    for l in prep_log {
        log.line(l);
    }
    log.line(&model.member_line(scene));
    log.line(&format!(
        "CRS: {}",
        crs.epsg
            .map_or("unknown".to_string(), |e| format!("EPSG:{e}"))
    ));
    log.line(&format!(
        "estimate: memory ≈ {}; outputs ≈ {} (NetCDF {}, VTK ≤ {}, gauges {}, checkpoints {}, maps {}); free space in {}: {}",
        human_bytes(est.memory),
        human_bytes(est.output_total()),
        human_bytes(est.netcdf),
        human_bytes(est.vtk),
        human_bytes(est.gauges),
        human_bytes(est.checkpoints),
        human_bytes(est.maps),
        out_dir.display(),
        free.map_or("unknown".to_string(), human_bytes)
    ));
    if let Some(f) = free {
        if f < est.output_total() {
            log.line(&format!(
                "warning: the outputs may not fit: about {} needed, {} free in {}",
                human_bytes(est.output_total()),
                human_bytes(f),
                out_dir.display()
            ));
        }
    }
    for s in &skipped_ckpts {
        log.line(&format!("warning: skipped a damaged checkpoint: {s}"));
    }

    let ctx = OutputContext {
        mesh,
        crs,
        bed,
        name: &name,
        dir: &out_dir,
        fields: field_meta,
    };
    let phases = model.phases();
    let layout = BalanceLayout {
        phases: phases.clone(),
        boundary_tags: mesh.boundary_tags.clone(),
    };
    let mut maps = MaxMaps::new(n, scene.output.arrival_threshold);
    let mut v0 = model.volumes();
    let mut snap_times: Vec<f64> = Vec::new();
    let mut next_gauge = 0.0;
    let mut wall_before = 0.0;
    let mut ke_peak = 0.0f64;
    let (mut netcdf, mut vtk, mut gauge_rec) = match &resume_from {
        None => (
            if scene.output.netcdf {
                Some(UgridNetcdf::create(&ctx, Some(&layout))?)
            } else {
                None
            },
            if scene.output.vtk {
                Some(VtkSeries::new(&ctx)?)
            } else {
                None
            },
            if gauges.is_empty() {
                None
            } else {
                Some(GaugeRecorder::new(&ctx, gauges.clone(), &locator)?)
            },
        ),
        Some(ck) => {
            model.restore(ck)?;
            v0 = if phases.len() == 1 {
                vec![ck.scalar(ck::V0)?]
            } else {
                ck.f64s(ck::V0_PHASES, Some(phases.len()))?.to_vec()
            };
            maps.max_depth
                .copy_from_slice(ck.f64s(ck::MAX_DEPTH, Some(n))?);
            maps.max_speed
                .copy_from_slice(ck.f64s(ck::MAX_SPEED, Some(n))?);
            maps.arrival_time
                .copy_from_slice(ck.f64s(ck::ARRIVAL, Some(n))?);
            snap_times = ck.f64s(ck::SNAP_TIMES, None)?.to_vec();
            next_gauge = ck.scalar(ck::NEXT_GAUGE)?;
            wall_before = ck.scalar(ck::WALL)?;
            if ck.has(ck::KE_PEAK) {
                ke_peak = ck.scalar(ck::KE_PEAK)?;
            }
            if ck.count(ck::SCENE_HASH)? != scene_hash {
                log.line(&format!(
                    "warning: the scene file {} changed since {} was written; resuming with the scene as it is now",
                    scene.path.display(),
                    ck.path.display()
                ));
            }
            let nc_rec = ck.count(ck::REC_NETCDF)? as usize;
            let vtk_rec = ck.count(ck::REC_VTK)? as usize;
            let g_rec = ck.count(ck::REC_GAUGES)? as usize;
            log.line(&format!(
                "resumed from {} at t = {} s, step {}: kept {} NetCDF record(s), {} VTK snapshot(s), {} gauge record(s); anything written after the checkpoint is dropped",
                ck.path.display(),
                model.time(),
                model.steps(),
                nc_rec,
                vtk_rec,
                g_rec
            ));
            if vtk_rec > snap_times.len() {
                bail!(
                    "{}: records {vtk_rec} VTK snapshots but only {} snapshot times",
                    ck.path.display(),
                    snap_times.len()
                );
            }
            (
                if scene.output.netcdf {
                    Some(UgridNetcdf::resume(&ctx, Some(&layout), nc_rec)?)
                } else {
                    None
                },
                if scene.output.vtk {
                    Some(VtkSeries::resume(&ctx, &snap_times[..vtk_rec])?)
                } else {
                    None
                },
                if gauges.is_empty() {
                    None
                } else {
                    Some(GaugeRecorder::resume(
                        &ctx,
                        gauges.clone(),
                        &locator,
                        g_rec,
                    )?)
                },
            )
        }
    };

    let mut fields: Vec<Vec<f64>> = vec![vec![0.0; n]; field_meta.len()];
    let field_names: Vec<&str> = field_meta.iter().map(|f| f.name).collect();
    let centroid = |c: usize| mesh.centroid_world(c);
    let max_dt = scene.time.max_dt.unwrap_or(f64::INFINITY);
    let stop_fraction = scene.time.stop_kinetic_fraction;
    let mut snap_index = snap_times.len() as u64;
    let mut next_snap = if snap_index == 0 {
        0.0
    } else {
        (snap_index as f64 * interval).min(t_end)
    };
    let ck_interval = scene.checkpoint.interval;
    let ck_wall = scene.checkpoint.wall_minutes * 60.0;
    let next_ck_after = |t: f64| ck_interval.map(|i| ((t / i).floor() + 1.0) * i);
    let mut next_ck_time = next_ck_after(model.time());
    let resume_command = {
        let mut c = format!("lahar run {}", scene.path.display());
        if let Some(o) = &opts.out_dir {
            let _ = write!(c, " --out {}", o.display());
        }
        c.push_str(" --resume");
        c
    };

    let bar = if opts.quiet {
        None
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} t = {msg} ETA {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Some(b)
    };
    log.bar = bar.clone();
    let clear_bar = |log: &mut RunLog| {
        if let Some(b) = &bar {
            b.finish_and_clear();
        }
        log.bar = None;
    };
    let mut depth = vec![0.0; n];
    let mut speed = vec![0.0; n];
    let wall0 = Instant::now();
    let mut last_bar = Instant::now();
    let mut last_ck_wall = Instant::now();
    let steps0 = model.steps();
    let mut stopped_flow: Option<(f64, f64)> = None;
    let looped: Result<()> = (|| loop {
        let t = model.time();
        let stop_now = stopped_flow.is_some();
        if t >= next_snap - 1e-12 * t_end.max(1.0) || stop_now {
            model.fill(bed, &mut fields);
            let vals: Vec<&[f64]> = fields.iter().map(|v| v.as_slice()).collect();
            check_finite("output field", &field_names, &vals, t, centroid)?;
            let bals = model.balances(&v0);
            let snap = Snapshot {
                time: t,
                step: model.steps(),
                values: &vals,
            };
            if let Some(o) = vtk.as_mut() {
                o.snapshot(&snap)?;
            }
            if let Some(o) = netcdf.as_mut() {
                o.snapshot_with_balance(&snap, Some(&bals))?;
            }
            snap_times.push(t);
            let mut line = format!(
                "snapshot {snap_index} t = {t:.6} s, step {}:",
                model.steps()
            );
            for (k, (ph, bal)) in phases.iter().zip(&bals).enumerate() {
                let inflow: f64 = bal.boundary_inflow.iter().sum();
                let _ = write!(
                    line,
                    "{} {ph} volume {:.12e} m³ (initial {:.12e}, boundary net inflow {inflow:+.9e}",
                    if k > 0 { ";" } else { "" },
                    bal.volume,
                    v0[k]
                );
                for (tag, f) in mesh.boundary_tags.iter().zip(&bal.boundary_inflow) {
                    if *f != 0.0 {
                        let _ = write!(line, "; {tag} {f:+.9e}");
                    }
                }
                let _ = write!(line, "), balance error {:.3e} relative", bal.balance_error);
                if bal.clipped_volume != 0.0 {
                    let _ = write!(line, " (round-off clipping {:.3e} m³)", bal.clipped_volume);
                }
            }
            log.line(&line);
            snap_index += 1;
            next_snap = (snap_index as f64 * interval).min(t_end);
            if t >= t_end - 1e-12 * t_end.max(1.0) || stop_now {
                return Ok(());
            }
        }
        if let Some(g) = gauge_rec.as_mut() {
            if t >= next_gauge - 1e-12 {
                model.fill(bed, &mut fields);
                let vals: Vec<&[f64]> = fields.iter().map(|v| v.as_slice()).collect();
                check_finite("gauge value", &field_names, &vals, t, centroid)?;
                g.record(t, &vals)?;
                next_gauge = if gauge_dt > 0.0 { t + gauge_dt } else { t };
            }
        }
        let dt_max = (next_snap - t).min(max_dt);
        if let Err(e) = model.step(dt_max) {
            // the solver left the last good state
            clear_bar(&mut log);
            let detail = e.detail;
            log.line(&format!("error: {detail}"));
            model.fill(bed, &mut fields);
            let mut cols: Vec<(&str, &[f64])> = field_names
                .iter()
                .zip(&fields)
                .map(|(a, b)| (*a, b.as_slice()))
                .collect();
            let mut flag = vec![0.0; n];
            if let Some(cell) = e.cell {
                flag[cell] = 1.0;
            }
            cols.push(("failed_cell", &flag));
            let diag = format!("{name}_last_good_step{}.vtu", model.steps());
            let snapshot = VtkSeries::write_single(&ctx, &diag, &cols)?;
            if let Some(g) = gauge_rec.as_mut() {
                g.flush()?;
            }
            log.line(&format!(
                "wrote the last good state (t = {} s, step {}) to {}",
                model.time(),
                model.steps(),
                snapshot.display()
            ));
            log.flush();
            return Err(RunStopped::NonFinite {
                detail,
                last_good_time: model.time(),
                last_good_step: model.steps(),
                snapshot,
            }
            .into());
        }
        model.after_step();
        // maxima every step
        model.depth_speed(&mut depth, &mut speed);
        maps.update(model.time(), &depth, &speed);
        // the flow has stopped: kinetic energy below a fraction of its peak
        if let Some(f) = stop_fraction {
            let ke = model.kinetic_energy();
            ke_peak = ke_peak.max(ke);
            if ke_peak == 0.0 {
                // nothing has moved after a whole step: the flow never starts
                stopped_flow = Some((0.0, 0.0));
                clear_bar(&mut log);
                log.line(&format!(
                    "the flow has stopped at t = {:.6} s: nothing moves (kinetic energy exactly 0 after the first step; friction holds every release) ([time] stop_kinetic_fraction)",
                    model.time()
                ));
            } else if ke < f * ke_peak {
                stopped_flow = Some((ke, ke_peak));
                clear_bar(&mut log);
                log.line(&format!(
                    "the flow has stopped at t = {:.6} s: kinetic energy {ke:.6e} J is below {f} of its peak {ke_peak:.6e} J ([time] stop_kinetic_fraction)",
                    model.time()
                ));
            }
        }
        if let Some(b) = &bar {
            if last_bar.elapsed().as_millis() > 200 {
                last_bar = Instant::now();
                let el = wall0.elapsed().as_secs_f64();
                b.set_position((1000.0 * model.time() / t_end) as u64);
                b.set_message(format!(
                    "{:.3}/{t_end} s, dt {:.2e} s, {:.0} steps/s",
                    model.time(),
                    model.time() - t,
                    (model.steps() - steps0) as f64 / el.max(1e-9)
                ));
            }
        }
        // checkpoints: by simulated time, by wall time, or on a stop request
        let stop = opts.stop.as_ref().and_then(|s| s.requested());
        let due_time = next_ck_time.is_some_and(|tc| model.time() >= tc);
        let due_wall = ck_wall > 0.0 && last_ck_wall.elapsed().as_secs_f64() >= ck_wall;
        if due_time || due_wall || stop.is_some() {
            if let Some(g) = gauge_rec.as_mut() {
                g.flush()?;
            }
            let mut c = Checkpoint::new();
            c.put_count(ck::FINGERPRINT, fingerprint);
            c.put_count(ck::SCENE_HASH, scene_hash);
            c.put_count(ck::N_CELLS, n as u64);
            model.save(&mut c);
            if v0.len() == 1 {
                c.put_scalar(ck::V0, v0[0]);
            } else {
                c.put_f64(ck::V0_PHASES, &v0);
            }
            c.put_f64(ck::MAX_DEPTH, &maps.max_depth);
            c.put_f64(ck::MAX_SPEED, &maps.max_speed);
            c.put_f64(ck::ARRIVAL, &maps.arrival_time);
            c.put_f64(ck::SNAP_TIMES, &snap_times);
            c.put_scalar(ck::NEXT_GAUGE, next_gauge);
            c.put_scalar(ck::WALL, wall_before + wall0.elapsed().as_secs_f64());
            if stop_fraction.is_some() {
                c.put_scalar(ck::KE_PEAK, ke_peak);
            }
            c.put_count(
                ck::REC_NETCDF,
                netcdf.as_ref().map_or(0, |o| o.n_records() as u64),
            );
            c.put_count(
                ck::REC_VTK,
                vtk.as_ref().map_or(0, |o| o.n_snapshots() as u64),
            );
            c.put_count(
                ck::REC_GAUGES,
                gauge_rec.as_ref().map_or(0, |o| o.n_records() as u64),
            );
            let path = ckpts.write(model.steps(), &c)?;
            log.line(&format!(
                "checkpoint t = {:.6} s, step {}: {} ({})",
                model.time(),
                model.steps(),
                path.display(),
                human_bytes(c.file_size())
            ));
            next_ck_time = next_ck_after(model.time());
            last_ck_wall = Instant::now();
            if let Some(sig) = stop {
                clear_bar(&mut log);
                let err = RunStopped::Interrupted {
                    signal: sig,
                    time: model.time(),
                    step: model.steps(),
                    checkpoint: path,
                    resume_command: resume_command.clone(),
                };
                log.line(&format!("stopped: {err}"));
                log.flush();
                return Err(err.into());
            }
        }
    })();
    if let Err(e) = looped {
        // keep what can be kept: the gauge records in memory, the reason in the log
        clear_bar(&mut log);
        if let Some(g) = gauge_rec.as_mut() {
            let _ = g.flush();
        }
        if e.downcast_ref::<RunStopped>().is_none() {
            log.line(&format!("error: {e:#}"));
        }
        log.flush();
        return Err(e);
    }
    clear_bar(&mut log);
    let wall = wall0.elapsed().as_secs_f64();
    if let Some(o) = vtk.as_mut() {
        o.finish(&maps)?;
    }
    if let Some(o) = netcdf.as_mut() {
        o.finish(&maps)?;
    }
    if let Some(g) = gauge_rec.as_mut() {
        g.finish(&maps)?;
    }
    if let Some(r) = map_res {
        write_map_geotiffs(&ctx, &maps, r)?;
        log.line(&format!(
            "maps: GeoTIFF max_depth, max_speed, arrival_time at {r} m"
        ));
    }
    let bals = model.balances(&v0);
    let mut mass_error = 0.0f64;
    for (k, (ph, bal)) in phases.iter().zip(&bals).enumerate() {
        if bal.balance_error.abs() > mass_error.abs() {
            mass_error = bal.balance_error;
        }
        let mut tl = format!("mass balance ({ph}):");
        let _ = write!(
            tl,
            " initial {:.12e} m³, final {:.12e} m³",
            v0[k], bal.volume
        );
        for (tag, f) in mesh.boundary_tags.iter().zip(&bal.boundary_inflow) {
            let _ = write!(tl, ", {tag} {f:+.12e} m³");
        }
        let _ = write!(
            tl,
            ", clipping {:+.3e} m³; error {:.3e} relative to max(initial, final, Σ|boundary|)",
            bal.clipped_volume, bal.balance_error
        );
        log.line(&tl);
    }
    let steps_run = model.steps() - steps0;
    let rate = (n as f64 * steps_run as f64) / wall.max(1e-9);
    if let Some(ep) = epilogue {
        let mut sink = |s: &str| log.line(s);
        let end = RunEnd {
            flow_stopped: stopped_flow.is_some(),
            cell_updates_per_second: rate,
            steps_run,
        };
        ep(&model, &maps, &end, &mut sink)?;
    }
    log.line(&format!(
        "done: {} steps ({} rejected and retried), t = {:.6} s, wall {:.3} s, {:.3e} cell-updates/s, balance error {:.3e}",
        model.steps(),
        model.rejected(),
        model.time(),
        wall,
        rate,
        mass_error
    ));
    let pt = model.phase_times();
    let total: f64 = pt.iter().map(|p| p.1).sum();
    let mut tl = String::from("time per phase:");
    for (p, d) in &pt {
        let _ = write!(tl, " {} {:.1}%", p, 100.0 * d / total.max(1e-12));
    }
    log.line(&tl);
    log.flush();
    model.depth_speed(&mut depth, &mut speed);
    Ok(RunSummary {
        steps: model.steps(),
        time: model.time(),
        wall_seconds: wall,
        n_cells: n,
        mass_error,
        out_dir,
        final_depth: depth,
        maps,
        cell_area: mesh.cell_area.clone(),
        cell_centroid: (0..n).map(|c| mesh.centroid_world(c)).collect(),
        cell_updates_per_second: rate,
        flow_stopped: stopped_flow.is_some(),
    })
}
