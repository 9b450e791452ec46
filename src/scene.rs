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
use crate::solver::{Limiter, Order, Stepping};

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
    /// Material of the two-phase members.
    #[serde(default)]
    pub material: MaterialSection,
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

/// `[model]`: the member of the model hierarchy and its physics switches.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSection {
    /// the member: `"shallow-water"` (default), `"two-layer"`, `"submarine-avalanche"`,
    /// `"dry-granular"`, `"two-velocity"`, `"three-velocity"`, or `"auto"` (the advisor picks
    /// the simplest member valid for the scene and the log says why)
    #[serde(default = "default_kind")]
    pub kind: ModelKind,
    /// gravity (m/s²)
    #[serde(default = "default_g")]
    pub gravity: f64,
    /// inclination θ of the reference plane (degrees, default 0: the DEM is the bed b and
    /// thicknesses are vertical). θ > 0 tilts the plane down towards +x.
    #[serde(default)]
    pub slope_angle: f64,
    /// dilatancy closure (§4.6): `"off"` (default), `"A"` (4.52), `"B"` (4.54), `"C"` (4.55–4.56)
    #[serde(default)]
    pub dilatancy: DilatancyKind,
    /// excess pore pressure expansion: `"case-I"` (4.15), the only one implemented
    #[serde(default)]
    pub pore_pressure: PorePressureKind,
    /// Coulomb friction of the solid on the bed (4.10b) (default true)
    #[serde(default = "yes")]
    pub coulomb: bool,
    /// the viscous bed friction K₁η_fγ̇ of (5.4b) (default false)
    #[serde(default)]
    pub viscous_friction: bool,
    /// interface friction k_i (2.40): a constant (kg m⁻² s⁻¹) or `{ quadratic = c }` for
    /// k_i = c ρ_f |u_f − u| (default 0)
    #[serde(default)]
    pub k_i: FrictionCoefficient,
    /// bed friction of the pore fluid k_b (2.33), same forms (default 0)
    #[serde(default)]
    pub k_b: FrictionCoefficient,
    /// lower bound of φ_c^eq in closure (A) (numerical safeguard, default 0.4)
    #[serde(default = "default_min_critical")]
    pub min_critical_fraction: f64,
    /// where the two-layer shear passes the Kelvin–Helmholtz limit (loss of hyperbolicity):
    /// `"detect"` (flag only, default) or `"interface-friction"` (bring the shear back to the
    /// limit, momentum conserved)
    #[serde(default)]
    pub shear_treatment: ShearTreatmentKind,
}

/// `[model] shear_treatment`
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ShearTreatmentKind {
    /// flag the cells only
    #[default]
    Detect,
    /// interface friction where F > 1
    InterfaceFriction,
}

fn default_kind() -> ModelKind {
    ModelKind::ShallowWater
}
fn default_g() -> f64 {
    9.81
}
fn default_min_critical() -> f64 {
    0.4
}

impl Default for ModelSection {
    fn default() -> Self {
        Self {
            kind: ModelKind::ShallowWater,
            gravity: 9.81,
            slope_angle: 0.0,
            dilatancy: DilatancyKind::Off,
            pore_pressure: PorePressureKind::CaseI,
            coulomb: true,
            viscous_friction: false,
            k_i: FrictionCoefficient::default(),
            k_b: FrictionCoefficient::default(),
            min_critical_fraction: 0.4,
            shear_treatment: ShearTreatmentKind::Detect,
        }
    }
}

/// The members of the model hierarchy that a scene can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// φ ≡ 0: shallow water (paper §4.6), solved by the shallow-water solver (order 1 or 2).
    ShallowWater,
    /// φ ≡ 1: two-layer shallow water.
    TwoLayer,
    /// β → ∞, Φ = 0: submarine avalanche (Fernández-Nieto et al. 2008).
    SubmarineAvalanche,
    /// ρ_f = 0: dry granular flow with dilatancy.
    DryGranular,
    /// k_i → ∞: the two-velocity model (§4.3).
    TwoVelocity,
    /// the full three-velocity model (§4.1).
    ThreeVelocity,
    /// the simplest member valid for the scene (`lahar advise` explains the choice).
    Auto,
}

impl ModelKind {
    /// Name as written in scene files.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::ShallowWater => "shallow-water",
            ModelKind::TwoLayer => "two-layer",
            ModelKind::SubmarineAvalanche => "submarine-avalanche",
            ModelKind::DryGranular => "dry-granular",
            ModelKind::TwoVelocity => "two-velocity",
            ModelKind::ThreeVelocity => "three-velocity",
            ModelKind::Auto => "auto",
        }
    }
}

/// `[model] dilatancy`
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
pub enum DilatancyKind {
    /// Φ = 0
    #[default]
    #[serde(rename = "off")]
    Off,
    /// closure (A) (4.52)
    A,
    /// closure (B) (4.54)
    B,
    /// closure (C) (4.55–4.56), case (I) form
    C,
}

/// `[model] pore_pressure`
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
pub enum PorePressureKind {
    /// case (I), (4.15): strong drag
    #[default]
    #[serde(rename = "case-I")]
    CaseI,
}

/// A friction coefficient between fluid layers or at the bed: a number or `{ quadratic = c }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum FrictionCoefficient {
    /// a constant coefficient (kg m⁻² s⁻¹)
    Constant(f64),
    /// k = c ρ_f |Δu|
    Quadratic {
        /// the dimensionless c
        quadratic: f64,
    },
}

impl Default for FrictionCoefficient {
    fn default() -> Self {
        FrictionCoefficient::Constant(0.0)
    }
}

/// `[material]`: the grains, the fluid and the closure constants of the two-phase members
/// (defaults: the dense high-viscosity data of §5 for the constants, water for the fluid).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSection {
    /// grain density ρ_s (kg m⁻³, default 2500)
    #[serde(default = "default_rho_s")]
    pub rho_s: f64,
    /// fluid density ρ_f (kg m⁻³, default 1000; the dry-granular member uses 0)
    #[serde(default = "default_rho_f")]
    pub rho_f: f64,
    /// fluid viscosity η_f (Pa s, default 1e-3)
    #[serde(default = "default_eta_f")]
    pub eta_f: f64,
    /// permeability law κ(φ) (default Kozeny–Carman with d = 1 mm)
    #[serde(default)]
    pub permeability: PermeabilitySpec,
    /// static friction coefficient tan δ: a number, raster or polygons (default 0.58 ≈ tan 30°)
    #[serde(default = "default_tan_delta")]
    pub tan_delta: FieldSpec,
    /// static critical volume fraction φ_c^stat of (4.52) (default 0.582)
    #[serde(default = "default_phi_c")]
    pub phi_c_stat: f64,
    /// dilatancy constant K of (2.17), (4.51) (default 4.09)
    #[serde(default = "default_k")]
    pub dilatancy_k: f64,
    /// K₁ of (5.4b) (default 90.5)
    #[serde(default = "default_k1")]
    pub k1: f64,
    /// K₂ of (4.52) (default 25)
    #[serde(default = "default_k2")]
    pub k2: f64,
    /// shear-rate factor c in γ̇ = c|v|/h_m: 1 (§4.6) or 3 ((5.9), the default)
    #[serde(default = "default_shear_factor")]
    pub shear_rate_factor: f64,
    /// critical-pressure law p_c^eq(φ) = p₀(exp((φ−φ_min)/a) − 1) of closures (B), (C)
    #[serde(default)]
    pub critical_pressure: Option<CriticalPressureSpec>,
    /// K_p of (2.25) for closure (C) (Pa⁻¹)
    #[serde(default)]
    pub k_p: Option<f64>,
}

fn default_rho_s() -> f64 {
    2500.0
}
fn default_rho_f() -> f64 {
    1000.0
}
fn default_eta_f() -> f64 {
    1e-3
}
fn default_tan_delta() -> FieldSpec {
    FieldSpec::Constant(0.58)
}
fn default_phi_c() -> f64 {
    0.582
}
fn default_k() -> f64 {
    4.09
}
fn default_k1() -> f64 {
    90.5
}
fn default_k2() -> f64 {
    25.0
}
fn default_shear_factor() -> f64 {
    3.0
}

impl Default for MaterialSection {
    fn default() -> Self {
        Self {
            rho_s: default_rho_s(),
            rho_f: default_rho_f(),
            eta_f: default_eta_f(),
            permeability: PermeabilitySpec::default(),
            tan_delta: default_tan_delta(),
            phi_c_stat: default_phi_c(),
            dilatancy_k: default_k(),
            k1: default_k1(),
            k2: default_k2(),
            shear_rate_factor: default_shear_factor(),
            critical_pressure: None,
            k_p: None,
        }
    }
}

/// `[material] permeability`: the law and its parameter, which may vary in space (a number,
/// raster or polygons): `{ law = "kozeny-carman", grain_diameter = 1e-3 }` (5.6b),
/// `{ law = "iverson-george", kappa0 = 1e-10, phi_ref = 0.6, scale = 0.04 }` (§3.3),
/// `{ law = "constant", kappa = 1e-9 }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "law", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PermeabilitySpec {
    /// κ = (1−φ)³d²/(150φ²) (5.6b)
    KozenyCarman {
        /// grain diameter d (m)
        grain_diameter: FieldSpec,
    },
    /// κ = κ₀ exp((φ_ref − φ)/scale)
    IversonGeorge {
        /// κ₀ (m²)
        kappa0: FieldSpec,
        /// reference fraction (default 0.6)
        #[serde(default = "default_phi_ref")]
        phi_ref: f64,
        /// e-folding scale (default 0.04)
        #[serde(default = "default_ig_scale")]
        scale: f64,
    },
    /// a constant κ (m²)
    Constant {
        /// κ (m²)
        kappa: FieldSpec,
    },
}

fn default_phi_ref() -> f64 {
    0.6
}
fn default_ig_scale() -> f64 {
    0.04
}

impl Default for PermeabilitySpec {
    fn default() -> Self {
        PermeabilitySpec::KozenyCarman {
            grain_diameter: FieldSpec::Constant(1e-3),
        }
    }
}

/// `[material] critical_pressure = { p0 = 100, phi_min = 0.5, a = 0.03 }`
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CriticalPressureSpec {
    /// p₀ (Pa)
    pub p0: f64,
    /// φ_min
    pub phi_min: f64,
    /// a
    pub a: f64,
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
    /// CFL number in (0, 2] (default 0.9): `dt = cfl · min_i |T_i| / (3 max_e l_e s_e)`;
    /// cfl ≤ 1 keeps the depth positive by construction, 1 < cfl ≤ 2 (shallow-water member
    /// only) relies on the step rejection (a step with a negative depth is redone with half
    /// the dt)
    #[serde(default = "default_cfl")]
    pub cfl: f64,
    /// slope limiter of order 2: `"venkatakrishnan"` (default) or `"barth-jespersen"`
    #[serde(default)]
    pub limiter: Limiter,
    /// time integration of order 2: `"runge-kutta"` (SSP-RK2, default) or `"hancock"`
    /// (MUSCL–Hancock: one flux evaluation per step); order 1 is forward Euler either way
    #[serde(default)]
    pub stepping: Stepping,
    /// depth below which a cell is dry (m, default 1e-6)
    #[serde(default = "default_dry")]
    pub dry_depth: f64,
    /// threads: 0 = all cores (default), 1 = serial
    #[serde(default)]
    pub threads: usize,
    /// local time stepping (shallow-water member, order 1, or order 2 with
    /// `stepping = "hancock"`): number of step levels L; each
    /// cell advances with `2^k dt_0`, `k < L`, chosen from its own stable step (1 = one global
    /// step, default; at most 8). See `lahar::solver::shallow_water::lts`.
    #[serde(default = "default_time_levels")]
    pub time_levels: u32,
}

fn default_time_levels() -> u32 {
    1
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
            stepping: Stepping::RungeKutta,
            dry_depth: 1e-6,
            threads: 0,
            time_levels: 1,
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

/// `[initial]`. Shallow water: exactly one of `eta` (free-surface elevation) or `depth`.
/// Two-phase members: the mixture layer from `h_m` and `phi` and/or `releases`; the top fluid
/// from `eta` (its free surface: h_f = max(0, η − b − h_m)) or `depth` (h_f), both optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSection {
    /// Free-surface elevation (m); depth = max(0, η − b) (two-phase: of the top fluid).
    #[serde(default)]
    pub eta: Option<FieldSpec>,
    /// Flow depth (m), must be ≥ 0 (two-phase: the top-fluid thickness h_f).
    #[serde(default)]
    pub depth: Option<FieldSpec>,
    /// Initial velocity x component (m/s), default 0 (every phase).
    #[serde(default)]
    pub u: Option<FieldSpec>,
    /// Initial velocity y component (m/s), default 0 (every phase).
    #[serde(default)]
    pub v: Option<FieldSpec>,
    /// Two-phase: mixture thickness h_m (m), default 0.
    #[serde(default)]
    pub h_m: Option<FieldSpec>,
    /// Two-phase: solid volume fraction φ of the mixture (default 0.6).
    #[serde(default)]
    pub phi: Option<FieldSpec>,
    /// Two-phase: released masses of mixture, added to `h_m`.
    #[serde(default)]
    pub releases: Vec<ReleaseSpec>,
}

/// A release: a polygon filled with mixture of a uniform thickness, given directly or as the
/// total (bulk) volume over the cells whose centroid lies inside.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReleaseSpec {
    /// name (for the log and the summary; default `release<N>`)
    #[serde(default)]
    pub name: Option<String>,
    /// vertices `[[x, y], ...]` in world coordinates
    pub points: Vec<[f64; 2]>,
    /// mixture thickness (m)
    #[serde(default)]
    pub thickness: Option<f64>,
    /// bulk volume of mixture (m³)
    #[serde(default)]
    pub volume: Option<f64>,
    /// solid volume fraction φ (default: `[initial] phi`, or 0.6)
    #[serde(default)]
    pub phi: Option<f64>,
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
    /// stop when the flow has stopped: kinetic energy below this fraction of its peak
    /// (e.g. 0.001; default: run to `end`)
    #[serde(default)]
    pub stop_kinetic_fraction: Option<f64>,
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
    /// thickness (m) above which a cell counts as deposit / reached in the run summary
    /// (default 0.05)
    #[serde(default = "default_deposit")]
    pub deposit_threshold: f64,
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
fn default_deposit() -> f64 {
    0.05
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
            deposit_threshold: default_deposit(),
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
        fix_field(&mut self.initial.h_m);
        fix_field(&mut self.initial.phi);
        let fix_spec = |f: &mut FieldSpec| {
            if let FieldSpec::Raster { raster } = f {
                if raster.is_relative() {
                    *raster = normalize(&folder.join(&*raster));
                }
            }
        };
        fix_spec(&mut self.material.tan_delta);
        match &mut self.material.permeability {
            PermeabilitySpec::KozenyCarman { grain_diameter: f }
            | PermeabilitySpec::IversonGeorge { kappa0: f, .. }
            | PermeabilitySpec::Constant { kappa: f } => fix_spec(f),
        }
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
        let two_phase = self.model.kind != ModelKind::ShallowWater;
        match (&self.initial.eta, &self.initial.depth) {
            (Some(_), Some(_)) => {
                return Err(
                    "[initial]: give exactly one of `eta` (free-surface elevation) or `depth`"
                        .into(),
                )
            }
            (None, None) if !two_phase => {
                return Err(
                    "[initial]: give exactly one of `eta` (free-surface elevation) or `depth`"
                        .into(),
                )
            }
            _ => {}
        }
        if !two_phase
            && (self.initial.h_m.is_some()
                || self.initial.phi.is_some()
                || !self.initial.releases.is_empty())
        {
            return Err(
                "[initial] h_m / phi / releases describe a mixture layer: they need a two-phase member ([model] kind = \"three-velocity\", \"two-velocity\", \"submarine-avalanche\", \"dry-granular\", \"two-layer\" or \"auto\")"
                    .into(),
            );
        }
        if two_phase {
            self.validate_two_phase()?;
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
        if let Some(f) = self.time.stop_kinetic_fraction {
            if !(f > 0.0 && f < 1.0) {
                return Err(format!(
                    "[time] stop_kinetic_fraction = {f}: expected a fraction of the peak kinetic energy, 0 < f < 1"
                ));
            }
        }
        let c = &self.numerics;
        if !(c.cfl > 0.0 && c.cfl <= crate::solver::shallow_water::CFL_MAX) {
            return Err(format!(
                "[numerics] cfl = {}: expected 0 < cfl ≤ {} (cfl ≤ 1: positive depths by construction; up to {}: the linear stability bound, positivity enforced by step rejection)",
                c.cfl,
                crate::solver::shallow_water::CFL_MAX,
                crate::solver::shallow_water::CFL_MAX
            ));
        }
        if c.order != 1 && c.order != 2 {
            return Err(format!("[numerics] order = {}: expected 1 or 2", c.order));
        }
        let lmax = crate::solver::shallow_water::TIME_LEVELS_MAX;
        if !(1..=lmax).contains(&c.time_levels) {
            return Err(format!(
                "[numerics] time_levels = {}: expected 1 (one global time step) to {lmax} (local time stepping with steps dt_0 · 2^k, k < time_levels)",
                c.time_levels
            ));
        }
        if c.time_levels > 1 && c.order != 1 && c.stepping != Stepping::Hancock {
            return Err(format!(
                "[numerics] time_levels = {}: local time stepping is built for order = 1 and for order = 2 with stepping = \"hancock\" only (this scene has order = {}, stepping = \"{}\"); set stepping = \"hancock\", order = 1 or time_levels = 1",
                c.time_levels,
                c.order,
                c.stepping.name()
            ));
        }
        if c.time_levels > 1 && two_phase {
            return Err(format!(
                "[numerics] time_levels = {}: local time stepping is built for the shallow-water member only; this scene needs a two-phase member",
                c.time_levels
            ));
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

    fn validate_two_phase(&self) -> Result<(), String> {
        for (k, r) in self.initial.releases.iter().enumerate() {
            let name = r.name.clone().unwrap_or(format!("release{k}"));
            if r.points.len() < 3 {
                return Err(format!(
                    "[initial] releases[{k}] ({name}): a polygon needs at least 3 points, got {}",
                    r.points.len()
                ));
            }
            if r.points.iter().flatten().any(|x| !x.is_finite()) {
                return Err(format!(
                    "[initial] releases[{k}] ({name}): a point is not a finite number"
                ));
            }
            match (r.thickness, r.volume) {
                (Some(h), None) if h > 0.0 && h.is_finite() => {}
                (None, Some(v)) if v > 0.0 && v.is_finite() => {}
                _ => {
                    return Err(format!(
                        "[initial] releases[{k}] ({name}): give exactly one of `thickness` (m, > 0) or `volume` (m³, > 0)"
                    ))
                }
            }
            if let Some(p) = r.phi {
                if !(0.0..=1.0).contains(&p) {
                    return Err(format!(
                        "[initial] releases[{k}] ({name}): phi = {p}: expected 0 ≤ φ ≤ 1"
                    ));
                }
            }
        }
        if let Some(FieldSpec::Constant(p)) = self.initial.phi {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("[initial] phi = {p}: expected 0 ≤ φ ≤ 1"));
            }
        }
        if let Some(FieldSpec::Constant(h)) = self.initial.h_m {
            if !(h >= 0.0) {
                return Err(format!("[initial] h_m = {h}: a thickness must be ≥ 0"));
            }
        }
        let m = &self.material;
        let positive = [
            ("rho_s", m.rho_s),
            ("eta_f", m.eta_f),
            ("shear_rate_factor", m.shear_rate_factor),
        ];
        for (k, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("[material] {k} = {v}: expected > 0"));
            }
        }
        let non_negative = [
            ("rho_f", m.rho_f),
            ("dilatancy_k", m.dilatancy_k),
            ("k1", m.k1),
            ("k2", m.k2),
        ];
        for (k, v) in non_negative {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("[material] {k} = {v}: expected ≥ 0"));
            }
        }
        if !(m.rho_f < m.rho_s) {
            return Err(format!(
                "[material] rho_f = {} ≥ rho_s = {}: the grains must be denser than the fluid",
                m.rho_f, m.rho_s
            ));
        }
        if !(0.0 < m.phi_c_stat && m.phi_c_stat < 1.0) {
            return Err(format!(
                "[material] phi_c_stat = {}: expected 0 < φ_c^stat < 1",
                m.phi_c_stat
            ));
        }
        if let FieldSpec::Constant(t) = m.tan_delta {
            if !(t >= 0.0 && t.is_finite()) {
                return Err(format!("[material] tan_delta = {t}: expected ≥ 0"));
            }
        }
        let dil = self.model.dilatancy;
        if matches!(dil, DilatancyKind::B | DilatancyKind::C) && m.critical_pressure.is_none() {
            return Err(format!(
                "[model] dilatancy = \"{dil:?}\" needs [material] critical_pressure = {{ p0 = …, phi_min = …, a = … }} (the law p_c^eq(φ) of §2.4)"
            ));
        }
        if dil == DilatancyKind::C && m.k_p.is_none() {
            return Err("[model] dilatancy = \"C\" needs [material] k_p (Pa⁻¹, (2.25))".into());
        }
        if let Some(c) = m.critical_pressure {
            if !(c.p0 > 0.0 && c.a > 0.0 && (0.0..1.0).contains(&c.phi_min)) {
                return Err(format!(
                    "[material] critical_pressure = {{ p0 = {}, phi_min = {}, a = {} }}: expected p0 > 0, a > 0, 0 ≤ phi_min < 1",
                    c.p0, c.phi_min, c.a
                ));
            }
        }
        let th = self.model.slope_angle;
        if !(th.abs() < 89.0) {
            return Err(format!(
                "[model] slope_angle = {th}: expected an inclination in degrees, |θ| < 89"
            ));
        }
        for (k, f) in [("k_i", self.model.k_i), ("k_b", self.model.k_b)] {
            let v = match f {
                FrictionCoefficient::Constant(v) => v,
                FrictionCoefficient::Quadratic { quadratic } => quadratic,
            };
            if !(v >= 0.0 && v.is_finite()) {
                return Err(format!("[model] {k} = {v}: expected ≥ 0"));
            }
        }
        for (tag, b) in &self.boundary {
            let ok = matches!(b, BoundarySpec::Simple(SimpleBoundary::Wall))
                || matches!(b, BoundarySpec::Table(t) if t.kind == "wall");
            if !ok {
                return Err(format!(
                    "[boundary] {tag}: the two-phase members take walls only (open, stage and inflow boundaries need per-phase boundary fluxes, not implemented); make the mesh large enough for the flow to stay inside"
                ));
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
    fn stepping_key() {
        let s = Scene::from_str(BASE, Path::new("s.toml")).unwrap();
        assert_eq!(s.numerics.stepping, Stepping::RungeKutta);
        for (text, want) in [
            ("runge-kutta", Stepping::RungeKutta),
            ("hancock", Stepping::Hancock),
        ] {
            let t = format!("{BASE}[numerics]\nstepping = \"{text}\"\n");
            let s = Scene::from_str(&t, Path::new("s.toml")).unwrap();
            assert_eq!(s.numerics.stepping, want);
        }
        let t = format!("{BASE}[numerics]\nstepping = \"rk4\"\n");
        let e = Scene::from_str(&t, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("stepping") || (e.contains("runge-kutta") && e.contains("hancock")),
            "{e}"
        );
    }

    #[test]
    fn time_levels_key() {
        let s = Scene::from_str(BASE, Path::new("s.toml")).unwrap();
        assert_eq!(s.numerics.time_levels, 1);
        let t = format!("{BASE}[numerics]\norder = 1\ntime_levels = 4\n");
        let s = Scene::from_str(&t, Path::new("s.toml")).unwrap();
        assert_eq!(s.numerics.time_levels, 4);
        let t = format!("{BASE}[numerics]\norder = 2\nstepping = \"hancock\"\ntime_levels = 4\n");
        let s = Scene::from_str(&t, Path::new("s.toml")).unwrap();
        assert_eq!(s.numerics.time_levels, 4);
        assert_eq!(s.numerics.stepping, Stepping::Hancock);
        for (bad, want) in [
            ("order = 1\ntime_levels = 0", "expected 1"),
            ("order = 1\ntime_levels = 9", "expected 1"),
            ("order = 2\ntime_levels = 3", "stepping = \"hancock\""),
            (
                "order = 2\nstepping = \"runge-kutta\"\ntime_levels = 3",
                "stepping = \"runge-kutta\"",
            ),
        ] {
            let t = format!("{BASE}[numerics]\n{bad}\n");
            let e = Scene::from_str(&t, Path::new("s.toml"))
                .unwrap_err()
                .to_string();
            assert!(e.contains("time_levels") && e.contains(want), "{bad}: {e}");
        }
    }

    #[test]
    fn cfl_above_two_is_refused() {
        let text = format!("{BASE}[numerics]\ncfl = 1.8\n");
        assert!(Scene::from_str(&text, Path::new("s.toml")).is_ok());
        let text = format!("{BASE}[numerics]\ncfl = 2.1\n");
        let e = Scene::from_str(&text, Path::new("s.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("cfl"), "{e}");
    }
}
