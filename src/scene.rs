//! Scene files (TOML): what to run, on which mesh and bed, from which initial state, with
//! which boundary conditions, numerics and outputs. Every key is documented in the README;
//! unknown keys are rejected with their line and column. Relative paths resolve against the
//! scene file's folder.
//!
//! ```
//! let text = r#"
//! name = "demo"
//! [mesh]
//! file = "channel.msh"
//! [topography]
//! elevation = 0.0
//! [initial]
//! depth = 1.0
//! [time]
//! end = 2.0
//! "#;
//! let scene = lahar::scene::Scene::from_str(text, std::path::Path::new("/tmp/demo.toml")).unwrap();
//! assert_eq!(scene.name, "demo");
//! assert_eq!(scene.mesh.file, std::path::PathBuf::from("/tmp/channel.msh"));
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

use crate::flux::NumericalFlux;
use crate::solver::{Limiter, Order};

/// Error reading a scene file.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The file cannot be read.
    #[error("{path}: cannot read the scene file: {source}")]
    Io {
        /// file
        path: String,
        /// cause
        source: std::io::Error,
    },
    /// TOML syntax or schema error (with line and column).
    #[error("{path}: {msg}")]
    Parse {
        /// file
        path: String,
        /// the TOML error, with line/column and the offending key
        msg: String,
    },
    /// A value is out of range.
    #[error("{path}: {msg}")]
    Invalid {
        /// file
        path: String,
        /// what was wrong and what was expected
        msg: String,
    },
}

/// A whole scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Base name of output files.
    pub name: String,
    /// Coordinate reference system of the mesh, e.g. `"EPSG:32613"` (optional; the DEM's is
    /// used when absent).
    #[serde(default)]
    pub crs: Option<String>,
    /// The mesh.
    pub mesh: MeshSection,
    /// The bed.
    pub topography: TopographySection,
    /// Which member of the model hierarchy.
    #[serde(default)]
    pub model: ModelSection,
    /// Numerical options.
    #[serde(default)]
    pub numerics: NumericsSection,
    /// Bed friction.
    #[serde(default)]
    pub friction: FrictionSection,
    /// Initial state.
    pub initial: InitialSection,
    /// Boundary conditions per boundary tag.
    #[serde(default)]
    pub boundary: BTreeMap<String, BoundarySpec>,
    /// Time span.
    pub time: TimeSection,
    /// Outputs.
    #[serde(default)]
    pub output: OutputSection,
    /// Checkpoints (restart files).
    #[serde(default)]
    pub checkpoint: CheckpointSection,
    /// Folder of the scene file (for resolving relative paths). Not a key.
    #[serde(skip)]
    pub folder: PathBuf,
    /// Path of the scene file. Not a key.
    #[serde(skip)]
    pub path: PathBuf,
}

/// `[mesh]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSection {
    /// gmsh file (MSH 2.2 or 4.1, ASCII or binary).
    pub file: PathBuf,
}

/// `[topography]`: exactly one of `file`, `elevation`, `from_mesh_nodes`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct TopographySection {
    /// DEM raster (.asc, .tif/.tiff, .nc).
    #[serde(default)]
    pub file: Option<PathBuf>,
    /// A constant bed elevation (m).
    #[serde(default)]
    pub elevation: Option<f64>,
    /// Take the bed from the mesh nodes' z coordinates (mean of the three nodes).
    #[serde(default)]
    pub from_mesh_nodes: bool,
    /// NetCDF variable name (optional, for .nc DEMs).
    #[serde(default)]
    pub variable: Option<String>,
}

/// `[model]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// `"shallow-water"` (later issues add the other members).
    #[serde(default = "default_kind")]
    pub kind: ModelKind,
    /// gravity (m/s²)
    #[serde(default = "default_g")]
    pub gravity: f64,
}

fn default_kind() -> ModelKind {
    ModelKind::ShallowWater
}
fn default_g() -> f64 {
    9.81
}

impl Default for ModelSection {
    fn default() -> Self {
        Self {
            kind: ModelKind::ShallowWater,
            gravity: 9.81,
        }
    }
}

/// The members of the model hierarchy that a scene can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// φ ≡ 0: shallow water (paper §4.6).
    ShallowWater,
}

/// `[numerics]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NumericsSection {
    /// `"hll"` (default), `"rusanov"`, `"hllc"`
    #[serde(default)]
    pub flux: NumericalFlux,
    /// 1 or 2 (default 2)
    #[serde(default = "default_order")]
    pub order: u8,
    /// CFL number in (0, 1] (default 0.9)
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// slope limiter of order 2: `"venkatakrishnan"` (default) or `"barth-jespersen"`
    #[serde(default)]
    pub limiter: Limiter,
    /// depth below which a cell is dry (m, default 1e-6)
    #[serde(default = "default_dry")]
    pub dry_depth: f64,
    /// threads: 0 = all cores (default), 1 = serial
    #[serde(default)]
    pub threads: usize,
}

fn default_order() -> u8 {
    2
}
fn default_cfl() -> f64 {
    0.9
}
fn default_dry() -> f64 {
    1e-6
}

impl Default for NumericsSection {
    fn default() -> Self {
        Self {
            flux: NumericalFlux::Hll,
            order: 2,
            cfl: 0.9,
            limiter: Limiter::Venkatakrishnan,
            dry_depth: 1e-6,
            threads: 0,
        }
    }
}

impl NumericsSection {
    /// The order as the solver's enum.
    pub fn order(&self) -> Order {
        if self.order == 1 {
            Order::First
        } else {
            Order::Second
        }
    }
}

/// `[friction]`
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FrictionSection {
    /// Manning coefficient (s/m^{1/3}): a number, a raster or polygons.
    #[serde(default)]
    pub manning: Option<FieldSpec>,
}

/// A spatial field: a number, a raster, or polygons with values.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum FieldSpec {
    /// The same value everywhere.
    Constant(f64),
    /// Sampled (bilinear, at the cell centroid) from a raster file.
    Raster {
        /// raster file
        raster: PathBuf,
    },
    /// Values inside polygons (first polygon containing the centroid wins), `default` elsewhere.
    Polygons {
        /// the polygons
        polygons: Vec<PolygonValue>,
        /// value outside every polygon
        default: f64,
    },
}

/// One polygon with a value.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolygonValue {
    /// vertices `[[x, y], ...]` in world coordinates
    pub points: Vec<[f64; 2]>,
    /// value inside
    pub value: f64,
}

/// `[initial]`: exactly one of `eta` (free-surface elevation) or `depth`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Free-surface elevation (m); depth = max(0, η − b).
    #[serde(default)]
    pub eta: Option<FieldSpec>,
    /// Flow depth (m), must be ≥ 0.
    #[serde(default)]
    pub depth: Option<FieldSpec>,
    /// Initial velocity x component (m/s), default 0.
    #[serde(default)]
    pub u: Option<FieldSpec>,
    /// Initial velocity y component (m/s), default 0.
    #[serde(default)]
    pub v: Option<FieldSpec>,
}

/// A boundary condition in the scene: `"wall"`, `"open"`, or a table.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
pub enum BoundarySpec {
    /// `"wall"` or `"open"`
    Simple(SimpleBoundary),
    /// `{ kind = "stage", value = 1.0 }`, `{ kind = "stage", file = "eta.csv" }`,
    /// `{ kind = "inflow", discharge = 2.0 }`, `{ kind = "inflow", file = "q.csv" }`
    Table(BoundaryTable),
}

/// `"wall"` or `"open"`.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SimpleBoundary {
    /// reflective
    Wall,
    /// transmissive
    Open,
}

/// A boundary condition given as a table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryTable {
    /// `"wall"`, `"open"`, `"stage"` or `"inflow"`
    pub kind: String,
    /// constant free-surface elevation (stage, m)
    #[serde(default)]
    pub value: Option<f64>,
    /// constant total discharge (inflow, m³/s)
    #[serde(default)]
    pub discharge: Option<f64>,
    /// CSV time series `time,value` (stage: m; inflow: m³/s)
    #[serde(default)]
    pub file: Option<PathBuf>,
}

/// `[time]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// end time (s)
    pub end: f64,
    /// largest time step allowed (s), default: none
    #[serde(default)]
    pub max_dt: Option<f64>,
}

/// `[output]`
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// output folder (default `out`, relative to the scene file)
    #[serde(default = "default_dir")]
    pub dir: PathBuf,
    /// simulated seconds between snapshots (default: end/10)
    #[serde(default)]
    pub interval: Option<f64>,
    /// gauges
    #[serde(default)]
    pub gauges: Vec<GaugeSpec>,
    /// simulated seconds between gauge records (default 0: every step)
    #[serde(default)]
    pub gauge_interval: f64,
    /// write VTK `.vtu` + `.pvd` (default true)
    #[serde(default = "yes")]
    pub vtk: bool,
    /// write the UGRID NetCDF file (default true)
    #[serde(default = "yes")]
    pub netcdf: bool,
    /// pixel size (m) of the GeoTIFF maximum/arrival maps; absent: the DEM's cell size (or
    /// none without a DEM); 0 = no GeoTIFF maps
    #[serde(default)]
    pub map_resolution: Option<f64>,
    /// depth (m) above which a cell counts as reached for the arrival-time map (default 0.01)
    #[serde(default = "default_arrival")]
    pub arrival_threshold: f64,
}

fn default_dir() -> PathBuf {
    PathBuf::from("out")
}
fn yes() -> bool {
    true
}
fn default_arrival() -> f64 {
    0.01
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            dir: default_dir(),
            interval: None,
            gauges: Vec::new(),
            gauge_interval: 0.0,
            vtk: true,
            netcdf: true,
            map_resolution: None,
            arrival_threshold: 0.01,
        }
    }
}

/// `[checkpoint]`: when to write restart files `<output dir>/<name>_step<N>.ckpt` (the last
/// two are kept; `lahar run SCENE --resume` continues from the newest valid one). A
/// checkpoint is also written when a run is stopped by SIGINT/SIGTERM.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointSection {
    /// simulated seconds between checkpoints (default: none)
    #[serde(default)]
    pub interval: Option<f64>,
    /// wall-clock minutes between checkpoints (default 30; 0 = none)
    #[serde(default = "default_wall_minutes")]
    pub wall_minutes: f64,
}

fn default_wall_minutes() -> f64 {
    30.0
}

impl Default for CheckpointSection {
    fn default() -> Self {
        Self {
            interval: None,
            wall_minutes: default_wall_minutes(),
        }
    }
}

/// A gauge in the scene.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaugeSpec {
    /// name
    pub name: String,
    /// world x
    pub x: f64,
    /// world y
    pub y: f64,
}

/// Lexically remove `.` and `a/..` pairs from a path (no file-system access).
pub fn normalize(p: &Path) -> PathBuf {
    use std::path::Component;
    let mut out: Vec<Component> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(out.last(), Some(Component::Normal(_))) => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    if out.is_empty() {
        PathBuf::from(".")
    } else {
        out.iter().collect()
    }
}

impl Scene {
    /// Read and validate a scene file.
    pub fn read(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_str(&text, path)
    }

    /// Parse and validate scene text as if read from `path`.
    pub fn from_str(text: &str, path: &Path) -> Result<Scene, SceneError> {
        let p = path.display().to_string();
        let mut scene: Scene = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: p.clone(),
            msg: e.to_string(),
        })?;
        let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
        scene.path = path.to_path_buf();
        scene.folder = folder.clone();
        scene.resolve_paths(&folder);
        scene
            .validate()
            .map_err(|msg| SceneError::Invalid { path: p, msg })?;
        Ok(scene)
    }

    fn resolve_paths(&mut self, folder: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = normalize(&folder.join(&*p));
            }
        };
        fix(&mut self.mesh.file);
        if let Some(f) = &mut self.topography.file {
            fix(f);
        }
        fix(&mut self.output.dir);
        let fix_field = |f: &mut Option<FieldSpec>| {
            if let Some(FieldSpec::Raster { raster }) = f {
                if raster.is_relative() {
                    *raster = normalize(&folder.join(&*raster));
                }
            }
        };
        fix_field(&mut self.initial.eta);
        fix_field(&mut self.initial.depth);
        fix_field(&mut self.initial.u);
        fix_field(&mut self.initial.v);
        fix_field(&mut self.friction.manning);
        for b in self.boundary.values_mut() {
            if let BoundarySpec::Table(t) = b {
                if let Some(f) = &mut t.file {
                    fix(f);
                }
            }
        }
    }

    fn validate(&self) -> Result<(), String> {
        let t = &self.topography;
        let n = t.file.is_some() as u8 + t.elevation.is_some() as u8 + t.from_mesh_nodes as u8;
        if n != 1 {
            return Err(
                "[topography]: give exactly one of `file`, `elevation`, `from_mesh_nodes = true`"
                    .into(),
            );
        }
        match (&self.initial.eta, &self.initial.depth) {
            (Some(_), Some(_)) | (None, None) => {
                return Err(
                    "[initial]: give exactly one of `eta` (free-surface elevation) or `depth`"
                        .into(),
                )
            }
            _ => {}
        }
        if let Some(FieldSpec::Constant(d)) = self.initial.depth {
            if d < 0.0 {
                return Err(format!("[initial] depth = {d}: a depth must be ≥ 0"));
            }
        }
        if !(self.time.end > 0.0 && self.time.end.is_finite()) {
            return Err(format!(
                "[time] end = {}: expected a positive number of seconds",
                self.time.end
            ));
        }
        let c = &self.numerics;
        if !(c.cfl > 0.0 && c.cfl <= 1.0) {
            return Err(format!(
                "[numerics] cfl = {}: expected 0 < cfl ≤ 1 (the positivity bound of the scheme; above it the scheme is not stable)",
                c.cfl
            ));
        }
        if c.order != 1 && c.order != 2 {
            return Err(format!("[numerics] order = {}: expected 1 or 2", c.order));
        }
        if !(c.dry_depth > 0.0) {
            return Err(format!(
                "[numerics] dry_depth = {}: expected a positive depth",
                c.dry_depth
            ));
        }
        if !(self.model.gravity > 0.0) {
            return Err(format!(
                "[model] gravity = {}: expected > 0",
                self.model.gravity
            ));
        }
        if let Some(i) = self.output.interval {
            if !(i > 0.0) {
                return Err(format!("[output] interval = {i}: expected > 0"));
            }
        }
        if let Some(i) = self.checkpoint.interval {
            if !(i > 0.0 && i.is_finite()) {
                return Err(format!(
                    "[checkpoint] interval = {i}: expected a positive number of simulated seconds"
                ));
            }
        }
        let w = self.checkpoint.wall_minutes;
        if !(w >= 0.0 && w.is_finite()) {
            return Err(format!(
                "[checkpoint] wall_minutes = {w}: expected ≥ 0 minutes (0 = no wall-clock checkpoints)"
            ));
        }
        for (tag, b) in &self.boundary {
            if let BoundarySpec::Table(t) = b {
                let ok = match t.kind.as_str() {
                    "wall" | "open" => {
                        t.value.is_none() && t.discharge.is_none() && t.file.is_none()
                    }
                    "stage" => t.discharge.is_none() && (t.value.is_some() ^ t.file.is_some()),
                    "inflow" => t.value.is_none() && (t.discharge.is_some() ^ t.file.is_some()),
                    _ => false,
                };
                if !ok {
                    return Err(format!(
                        "[boundary] {tag}: expected \"wall\", \"open\", {{ kind = \"stage\", value = η }} or {{ kind = \"stage\", file = \"eta.csv\" }}, {{ kind = \"inflow\", discharge = Q }} or {{ kind = \"inflow\", file = \"q.csv\" }}"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Snapshot interval (s).
    pub fn snapshot_interval(&self) -> f64 {
        self.output.interval.unwrap_or(self.time.end / 10.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    const BASE: &str = "name = \"x\"\n[mesh]\nfile = \"m.msh\"\n[topography]\nelevation = 0.0\n[initial]\ndepth = 1.0\n[time]\nend = 1.0\n";

    #[test]
    fn unknown_key_names_line_and_column() {
        let text = format!("{BASE}[output]\ndir = \"o\"\nintervall = 2.0\n");
        let e = Scene::from_str(&text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("s.toml") && e.contains("line 12") && e.contains("intervall"),
            "{e}"
        );
    }

    #[test]
    fn negative_depth_is_rejected() {
        let text = BASE.replace("depth = 1.0", "depth = -0.5");
        let e = Scene::from_str(&text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("depth") && e.contains("≥ 0"), "{e}");
    }

    #[test]
    fn boundary_forms() {
        let text = format!(
            "{BASE}[boundary]\nwest = \"wall\"\neast = {{ kind = \"stage\", value = 0.33 }}\nin = {{ kind = \"inflow\", file = \"q.csv\" }}\n"
        );
        let s = Scene::from_str(&text, Path::new("/a/s.toml")).unwrap();
        assert_eq!(s.boundary.len(), 3);
        match &s.boundary["in"] {
            BoundarySpec::Table(t) => assert_eq!(t.file.as_deref(), Some(Path::new("/a/q.csv"))),
            _ => panic!(),
        }
        let bad = format!("{BASE}[boundary]\neast = {{ kind = \"stage\" }}\n");
        assert!(Scene::from_str(&bad, Path::new("s.toml")).is_err());
    }

    #[test]
    fn checkpoint_keys() {
        let s = Scene::from_str(BASE, Path::new("s.toml")).unwrap();
        assert_eq!(s.checkpoint.interval, None);
        assert_eq!(s.checkpoint.wall_minutes, 30.0);
        let text = format!("{BASE}[checkpoint]\ninterval = 5.0\nwall_minutes = 0\n");
        let s = Scene::from_str(&text, Path::new("s.toml")).unwrap();
        assert_eq!(s.checkpoint.interval, Some(5.0));
        assert_eq!(s.checkpoint.wall_minutes, 0.0);
        for bad in [
            "interval = -1.0",
            "interval = 0.0",
            "wall_minutes = -2.0",
            "every = 3",
        ] {
            let text = format!("{BASE}[checkpoint]\n{bad}\n");
            let e = Scene::from_str(&text, Path::new("s.toml"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("checkpoint") || e.contains("every"),
                "{bad}: {e}"
            );
        }
    }

    #[test]
    fn cfl_above_one_is_refused() {
        let text = format!("{BASE}[numerics]\ncfl = 1.1\n");
        let e = Scene::from_str(&text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cfl"), "{e}");
    }
}
