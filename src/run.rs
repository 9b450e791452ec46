//! `lahar run`: read a scene, check every input, then run it with outputs scheduled by
//! simulated time, a progress bar and a run log with the mass balance at each snapshot.
//!
//! All input is read and checked **before** the output folder is touched, so bad input
//! leaves no output file behind.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{anyhow, bail, Context, Result};

use crate::boundary::{BoundaryCondition, TimeSeries};
use crate::gmsh::load_mesh;
use crate::mesh::{CellLocator, Mesh};
use crate::output::{
    write_map_geotiffs, FieldMeta, Gauge, GaugeRecorder, MaxMaps, Observer, OutputContext,
    Snapshot, UgridNetcdf, VtkSeries,
};
use crate::raster::{crs_disagreement, Crs, Raster};
use crate::scene::{BoundarySpec, FieldSpec, Scene, SimpleBoundary};
use crate::solver::{Friction, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

/// Options from the command line.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// override of `[output] dir`
    pub out_dir: Option<PathBuf>,
    /// no progress bar, no log on stderr
    pub quiet: bool,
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
    /// relative volume balance error at the end: (V − V0 − boundary inflow)/V0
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

/// Everything a run needs, read and checked.
pub struct Prepared {
    /// the scene
    pub scene: Scene,
    /// the mesh
    pub mesh: Mesh,
    /// bed per cell
    pub bed: Vec<f64>,
    /// friction
    pub friction: Friction,
    /// initial state
    pub state: SwState,
    /// boundary condition per tag
    pub boundaries: Vec<BoundaryCondition>,
    /// CRS of the run
    pub crs: Crs,
    /// cell size of the DEM, if any
    pub dem_cell: Option<f64>,
    /// log lines gathered while preparing
    pub log: Vec<String>,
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

/// As [`prepare`], for a scene already read and a mesh given by the caller (e.g. a refined
/// mesh in a convergence study).
pub fn prepare_with_mesh(
    scene: Scene,
    mesh: Mesh,
    report: &crate::mesh::BuildReport,
) -> Result<Prepared> {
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
        scene,
        mesh,
        bed,
        friction,
        state,
        boundaries,
        crs,
        dem_cell,
        log,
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
}

/// Run a scene end to end.
pub fn run_scene(scene_path: &Path, opts: &RunOptions) -> Result<RunSummary> {
    let prep = prepare(scene_path)?;
    let threads = prep.scene.numerics.threads;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| run_prepared(prep, opts))
}

/// Run prepared inputs (in the current rayon pool).
pub fn run_prepared(prep: Prepared, opts: &RunOptions) -> Result<RunSummary> {
    let Prepared {
        scene,
        mesh,
        bed,
        friction,
        state,
        boundaries,
        crs,
        dem_cell,
        log: prep_log,
    } = prep;
    let out_dir = opts
        .out_dir
        .clone()
        .unwrap_or_else(|| scene.output.dir.clone());
    let name = scene.name.clone();
    let locator = CellLocator::new(&mesh);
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
        if locator.locate(&mesh, g.x, g.y).is_none() {
            bail!(
                "{}: gauge `{}` at ({}, {}) lies outside the mesh",
                scene.path.display(),
                g.name,
                g.x,
                g.y
            );
        }
    }

    // outputs
    std::fs::create_dir_all(&out_dir)
        .with_context(|| format!("cannot create the output folder {}", out_dir.display()))?;
    let log_path = out_dir.join(format!("{name}.log"));
    let file = std::fs::File::create(&log_path)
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
    for l in &prep_log {
        log.line(l);
    }
    let opts_s = SchemeOptions {
        flux: scene.numerics.flux,
        order: scene.numerics.order(),
        cfl: scene.numerics.cfl,
        limiter: scene.numerics.limiter,
        dry_depth: scene.numerics.dry_depth,
        g: scene.model.gravity,
        parallel: rayon::current_num_threads() > 1,
    };
    log.line(&format!(
        "model: shallow-water (φ ≡ 0 member of the hierarchy, paper §4.6): the scene asks for pure water, so the cheapest member is used; flux {}, order {}, CFL {}, {} thread(s)",
        opts_s.flux.name(),
        scene.numerics.order,
        opts_s.cfl,
        rayon::current_num_threads()
    ));
    log.line(&format!(
        "CRS: {}",
        crs.epsg
            .map_or("unknown".to_string(), |e| format!("EPSG:{e}"))
    ));

    let ctx = OutputContext {
        mesh: &mesh,
        crs: &crs,
        bed: &bed,
        name: &name,
        dir: &out_dir,
        fields: &SW_FIELDS,
    };
    let mut observers: Vec<Box<dyn Observer>> = Vec::new();
    if scene.output.vtk {
        observers.push(Box::new(VtkSeries::new(&ctx)?));
    }
    if scene.output.netcdf {
        observers.push(Box::new(UgridNetcdf::new(&ctx)?));
    }
    let mut gauge_rec = if gauges.is_empty() {
        None
    } else {
        Some(GaugeRecorder::new(&ctx, gauges.clone(), &locator)?)
    };
    let mut maps = MaxMaps::new(mesh.n_cells(), scene.output.arrival_threshold);

    let mut solver = ShallowWaterSolver::new(
        &mesh,
        StaticFields {
            bed: bed.clone(),
            friction,
        },
        boundaries,
        opts_s,
        state,
    );
    let v0 = solver.volume();
    let n = mesh.n_cells();
    let mut fields: Vec<Vec<f64>> = vec![vec![0.0; n]; SW_FIELDS.len()];
    let fill = |s: &ShallowWaterSolver, f: &mut Vec<Vec<f64>>| {
        let dry = s.opts.dry_depth;
        for c in 0..n {
            let h = s.state.h[c];
            let v = s.state.velocity(c, dry);
            f[0][c] = h;
            f[1][c] = h + bed[c];
            f[2][c] = v[0];
            f[3][c] = v[1];
            f[4][c] = v[0].hypot(v[1]);
        }
    };
    let t_end = scene.time.end;
    let interval = scene.snapshot_interval();
    let max_dt = scene.time.max_dt.unwrap_or(f64::INFINITY);
    let gauge_dt = scene.output.gauge_interval;
    let mut next_snap = 0.0;
    let mut snap_index = 0u64;
    let mut next_gauge = 0.0;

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
    let mut speed = vec![0.0; n];
    let wall0 = Instant::now();
    let mut last_bar = Instant::now();
    loop {
        let t = solver.time;
        if t >= next_snap - 1e-12 * t_end.max(1.0) {
            fill(&solver, &mut fields);
            let vals: Vec<&[f64]> = fields.iter().map(|v| v.as_slice()).collect();
            let snap = Snapshot {
                time: t,
                step: solver.steps,
                values: &vals,
            };
            for o in observers.iter_mut() {
                o.snapshot(&snap)?;
            }
            let inflow: f64 = solver.boundary_inflow.iter().sum();
            let v = solver.volume();
            let err = (v - v0 - inflow - solver.clipped_volume) / v0.max(f64::MIN_POSITIVE);
            let mut line = format!(
                "snapshot {snap_index} t = {t:.6} s, step {}: volume {v:.12e} m³ (initial {v0:.12e}, boundary net inflow {inflow:+.9e}",
                solver.steps
            );
            for (tag, f) in mesh.boundary_tags.iter().zip(&solver.boundary_inflow) {
                if *f != 0.0 {
                    let _ = write!(line, "; {tag} {f:+.9e}");
                }
            }
            let _ = write!(line, "), balance error {err:.3e} relative");
            if solver.clipped_volume != 0.0 {
                let _ = write!(
                    line,
                    " (round-off clipping added {:.3e} m³)",
                    solver.clipped_volume
                );
            }
            log.line(&line);
            snap_index += 1;
            next_snap = (snap_index as f64 * interval).min(t_end);
            if t >= t_end - 1e-12 * t_end.max(1.0) {
                break;
            }
        }
        if let Some(g) = gauge_rec.as_mut() {
            if t >= next_gauge - 1e-12 {
                fill(&solver, &mut fields);
                let vals: Vec<&[f64]> = fields.iter().map(|v| v.as_slice()).collect();
                g.record(t, &vals)?;
                next_gauge = if gauge_dt > 0.0 { t + gauge_dt } else { t };
            }
        }
        let dt_max = (next_snap - t).min(max_dt);
        solver
            .step(dt_max)
            .map_err(|e| anyhow!("the run stopped: {e}"))?;
        // maxima every step
        {
            let dry = solver.opts.dry_depth;
            let st = &solver.state;
            for (c, s) in speed.iter_mut().enumerate() {
                let v = st.velocity(c, dry);
                *s = v[0].hypot(v[1]);
            }
            maps.update(solver.time, &st.h, &speed);
        }
        if let Some(b) = &bar {
            if last_bar.elapsed().as_millis() > 200 {
                last_bar = Instant::now();
                let el = wall0.elapsed().as_secs_f64();
                b.set_position((1000.0 * solver.time / t_end) as u64);
                b.set_message(format!(
                    "{:.3}/{t_end} s, dt {:.2e} s, {:.0} steps/s",
                    solver.time,
                    solver.time - t,
                    solver.steps as f64 / el.max(1e-9)
                ));
            }
        }
    }
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    log.bar = None;
    let wall = wall0.elapsed().as_secs_f64();
    for o in observers.iter_mut() {
        o.finish(&maps)?;
    }
    if let Some(g) = gauge_rec.as_mut() {
        g.finish(&maps)?;
    }
    let res = scene.output.map_resolution.or(dem_cell);
    if let Some(r) = res {
        if r > 0.0 {
            write_map_geotiffs(&ctx, &maps, r)?;
            log.line(&format!(
                "maps: GeoTIFF max_depth, max_speed, arrival_time at {r} m"
            ));
        }
    }
    let inflow: f64 = solver.boundary_inflow.iter().sum();
    let mass_error =
        (solver.volume() - v0 - inflow - solver.clipped_volume) / v0.max(f64::MIN_POSITIVE);
    log.line(&format!(
        "done: {} steps ({} rejected and retried), t = {:.6} s, wall {:.3} s, {:.3e} cell-updates/s, balance error {:.3e}",
        solver.steps,
        solver.rejected_steps,
        solver.time,
        wall,
        (n as f64 * solver.steps as f64) / wall.max(1e-9),
        mass_error
    ));
    let total: f64 = solver.timers.total.iter().map(|d| d.as_secs_f64()).sum();
    let mut tl = String::from("time per phase:");
    for (p, d) in crate::solver::shallow_water::PHASES
        .iter()
        .zip(&solver.timers.total)
    {
        let _ = write!(
            tl,
            " {} {:.1}%",
            p.name(),
            100.0 * d.as_secs_f64() / total.max(1e-12)
        );
    }
    log.line(&tl);
    Ok(RunSummary {
        steps: solver.steps,
        time: solver.time,
        wall_seconds: wall,
        n_cells: n,
        mass_error,
        out_dir,
        final_depth: solver.state.h.clone(),
        maps,
        cell_area: mesh.cell_area.clone(),
        cell_centroid: (0..n).map(|c| mesh.centroid_world(c)).collect(),
    })
}
