//! The shallow-water member (φ ≡ 0 limit of the two-phase model, paper §4.6) on triangles.
//!
//! ```text
//!   ∂t h      + ∇·(h u)                     = 0
//!   ∂t (h u)  + ∇·(h u⊗u) + ∇(g h²/2)        = −g h ∇b − g n² |u| u / h^{1/3}
//! ```
//!
//! Cell-centred finite volumes. One step is a fixed, named, timed pipeline
//! (see [`Phase`]): **reconstruct** (cell gradients of η, h, u, v, Barth–Jespersen limited;
//! first order: none) → **edge fluxes** (hydrostatic reconstruction of Audusse et al. 2004 at
//! every interior edge, numerical flux from [`crate::flux`], each flux computed once) →
//! **boundaries** (ghost states, [`crate::boundary`]) → **sources** (cell gather of the edge
//! fluxes plus the second-order well-balanced bed-slope term) → **friction** (implicit
//! Manning, cannot reverse the flow) → **positivity** (dry cells lose their velocity; a
//! negative depth beyond round-off rejects the step, which is retried with half the dt).
//! Time integration: forward Euler (first order); second order SSP-RK2 (Heun, default) or
//! MUSCL–Hancock ([`Stepping`]).
//!
//! Hydrostatic reconstruction at an edge with left/right reconstructed values
//! `(h, b = η − h, u)`: `b* = max(b_L, b_R)`, `h*_{L,R} = max(0, h_{L,R} + b_{L,R} − b*)`;
//! flux `F(h*_L, u_L; h*_R, u_R)`, and each side gets the pressure correction
//! `g/2 (h_side² − h*_side²) n`. Second order adds the cell term
//! `−g h_i |T_i| ∇η_i + Σ_e l_e g/2 h_{i,e}² n_e`, which cancels the flux terms exactly for
//! the lake at rest. Cells that are dry, or touch a dry cell, use zero gradients (first
//! order at the shoreline), so the lake at rest with wet and dry cells is kept to round-off.
//!
//! Time step: `dt = CFL · min_i |T_i| / (3 max_{e∈i} l_e s_e)`, with `s_e` the edge's fastest
//! signal speed. With CFL ≤ 1 this bounds the outflow of every edge by a third of the cell,
//! which is the positivity condition of both the first-order scheme and the midpoint
//! reconstruction (the cell mean is the mean of the three edge values).
//!
//! **MUSCL–Hancock** (`stepping = "hancock"`, second order only): one reconstruction per
//! step (the same limited gradients and midpoint values as a Runge–Kutta stage), then
//!
//! 1. *time step*: a speed-only pass over the edges computes the rate of the unpredicted
//!    midpoint values — the same signal speeds, hence bit for bit the same dt, as the first
//!    Runge–Kutta stage would give;
//! 2. *predictor*: every cell advances its three midpoint values by dt/2 with its own
//!    gradients, in primitive variables (the cell-centre time derivatives, constant over
//!    the cell):
//!    ```text
//!      ∂t h = ∂t η = −(u ∂x h + v ∂y h + h (∂x u + ∂y v))
//!      ∂t u = −(u ∂x u + v ∂y u + g ∂x η),   ∂t v = −(u ∂x v + v ∂y v + g ∂y η)
//!    ```
//!    The bed at the midpoints (η − h) is unchanged. With a flat η and u = v = 0 every
//!    derivative is exactly zero, so the predictor changes nothing (lake at rest). The
//!    bed-slope source follows the predicted depths: with h_e → h_e + Δh at the three
//!    midpoints and h → h + Δh, `Σ_e l_e g/2 h_e² n_e − g h |T| ∇η` changes by exactly
//!    `−g Δh |T| (∇η − ∇h)` (Σ_e l_e n_e = 0, Σ_e l_e h_e n_e = |T| ∇h), i.e. it becomes
//!    `−g h^{n+1/2} |T| ∇b` to second order, and the well-balanced cancellation is kept.
//!    **Wet/dry fallback**: a cell whose predictor would make a midpoint depth negative keeps
//!    its unpredicted limited values (counted in `predictor_fallbacks`); cells that are dry
//!    or touch a dry cell have zero gradients, so their predictor is zero (first order in
//!    space and time at the shoreline, as for Runge–Kutta);
//! 3. one interior edge-flux pass (hydrostatic reconstruction + the chosen flux) and the
//!    boundary fluxes at t + dt/2 from the predicted values; one gather; `q ← q0 + dt R`.
//!
//! The negative-depth rejection (halve dt and retry) is the same safety net as for
//! Runge–Kutta: the predicted midpoint depths no longer average to the cell depth, so the
//! positivity proof of the CFL ≤ 1 step does not carry over.
//!
//! Parallelism: the edge loop writes one record per edge and the cell loop gathers its three
//! edges in a fixed order, so the serial and the parallel paths give **bitwise identical**
//! results. A whole step is ONE parallel region ([`ShallowWaterSolver::step`], the team of
//! src/solver/par.rs) of fused phases — 4 per step at first order, 6 for MUSCL–Hancock, 8
//! for SSP-RK2 (was one rayon region per pass: 5, 8 and 12, plus one for friction, with
//! serial gaps between them) — over fixed units of cells and edges; every reduction (rate,
//! clipped volume, first bad cell, predictor fallbacks, boundary fluxes per tag) is made in
//! unit or edge order, so no value depends on the thread count.
//!
//! Performance layout (docs/performance.md): the geometry the kernels need is precomputed
//! per solver (least-squares weights, midpoint offsets, neighbours, gather links); the
//! reconstruction writes each cell's values at its three edge midpoints once, the edge loop
//! reads two of them (interior edges processed in the order of their larger cell), the
//! gather sums three length-scaled records and also yields the time-step rate. The
//! reconstruction and edge loops run on fixed chunks, compiled for AVX2 where the CPU has
//! it (same results bit for bit: no FMA). Cell order: [`crate::mesh_order`].

use std::ops::Range;
use std::time::Instant;

#[cfg(target_arch = "x86_64")]
use super::lanes::{transpose4, F4};
use super::par::{unit_range, SharedSlice, Team, MAX_UNITS};
use super::{detect_avx2, detect_avx512, PhaseTimers};

use crate::boundary::{inflow_ghost_depth, BoundaryCondition};
use crate::flux::{NumericalFlux, Sw1d};
use crate::mesh::Mesh;

#[cfg(target_arch = "x86_64")]
mod edge4;
pub mod lts;
pub use lts::{LtsCounters, TIME_LEVELS_MAX};

/// Spatial order of the scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, Default)]
pub enum Order {
    /// Piecewise constant, forward Euler.
    #[serde(rename = "1")]
    First,
    /// Limited linear reconstruction, SSP-RK2.
    #[default]
    #[serde(rename = "2")]
    Second,
}

/// Slope limiter of the second-order reconstruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Limiter {
    /// Barth–Jespersen (1989): the largest gradient keeping every edge value within the
    /// neighbours' range. Sharp, but not differentiable: steady shocks may flicker.
    BarthJespersen,
    /// Venkatakrishnan (1995) smooth limiter on η, u, v with ε = K·(local range), K = 0.3;
    /// Barth–Jespersen on the depth (positivity). Default.
    #[default]
    Venkatakrishnan,
}

/// Time integration of the second-order scheme (`[numerics] stepping`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Stepping {
    /// SSP-RK2 (Heun): two full stages of reconstruction, edge fluxes and gather. Default.
    #[default]
    RungeKutta,
    /// MUSCL–Hancock: one reconstruction, a local predictor advancing the midpoint values
    /// by dt/2 with the cell's own gradients, one edge-flux pass and one update
    /// (module documentation, "MUSCL–Hancock").
    Hancock,
}

impl Stepping {
    /// Name as written in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Stepping::RungeKutta => "runge-kutta",
            Stepping::Hancock => "hancock",
        }
    }
}

/// K of the Venkatakrishnan limiter, relative to the local range of the variable.
pub const VENKAT_K: f64 = 0.3;

/// Largest accepted CFL number. `dt = cfl · min_i |T_i| / (3 max_e l_e s_e)`: at cfl ≤ 1
/// every edge moves at most a third of its cell's content and the depth stays positive by
/// construction (docs/performance.md §5); cfl = 2 is about the linear stability bound of the
/// second-order scheme (ANUGA's inradius step), where positivity rests on the step rejection
/// of [`ShallowWaterSolver::step`]. Measured: Stoker and Ritter errors unchanged at cfl 1.8
/// with half the steps and no rejection; Thacker unchanged to 1.4, hundreds of rejections at
/// 1.8 on the finest mesh.
pub const CFL_MAX: f64 = 2.0;

/// Numerical options of the scheme.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SchemeOptions {
    /// numerical flux
    pub flux: NumericalFlux,
    /// spatial order
    pub order: Order,
    /// CFL number (0, 1]
    pub cfl: f64,
    /// slope limiter (second order)
    pub limiter: Limiter,
    /// time integration of the second order (the first order is forward Euler either way)
    pub stepping: Stepping,
    /// depth below which a cell is dry: its velocity is zero (m)
    pub dry_depth: f64,
    /// gravity (m/s²)
    pub g: f64,
    /// run each step on all threads of the current rayon pool (one parallel region per
    /// step, src/solver/par.rs); `false`: serially, the same values bit for bit
    pub parallel: bool,
    /// local time stepping: number of step levels (1 = one global step, default; first
    /// order, or second order with MUSCL–Hancock stepping; at most [`TIME_LEVELS_MAX`];
    /// module [`lts`])
    pub time_levels: u32,
}

impl Default for SchemeOptions {
    fn default() -> Self {
        Self {
            flux: NumericalFlux::Hll,
            order: Order::Second,
            cfl: 0.9,
            limiter: Limiter::Venkatakrishnan,
            stepping: Stepping::RungeKutta,
            dry_depth: 1e-6,
            g: 9.81,
            parallel: true,
            time_levels: 1,
        }
    }
}

/// Bed friction law.
#[derive(Debug, Clone, PartialEq)]
pub enum Friction {
    /// No bed friction.
    None,
    /// Manning, one coefficient n (s/m^{1/3}) per cell.
    Manning(Vec<f64>),
}

/// Conserved state, structure of arrays: depth h (m), discharges hu, hv (m²/s).
#[derive(Debug, Clone, PartialEq)]
pub struct SwState {
    /// depth
    pub h: Vec<f64>,
    /// x discharge
    pub hu: Vec<f64>,
    /// y discharge
    pub hv: Vec<f64>,
}

impl SwState {
    /// All-zero state for `n` cells.
    pub fn zeros(n: usize) -> Self {
        Self {
            h: vec![0.0; n],
            hu: vec![0.0; n],
            hv: vec![0.0; n],
        }
    }
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.h.len()
    }
    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.h.is_empty()
    }
    /// Velocity of cell `i` (zero where dry).
    #[inline]
    pub fn velocity(&self, i: usize, dry: f64) -> [f64; 2] {
        let h = self.h[i];
        if h > dry {
            [self.hu[i] / h, self.hv[i] / h]
        } else {
            [0.0, 0.0]
        }
    }
}

/// Static fields beside the state: bed elevation per cell (m), friction.
#[derive(Debug, Clone)]
pub struct StaticFields {
    /// bed elevation per cell (m)
    pub bed: Vec<f64>,
    /// friction law
    pub friction: Friction,
}

/// The named phases of one step, timed separately. The state update, friction and
/// positivity run fused in one pass over the cells (and, in the last stage of SSP-RK2 and of
/// MUSCL–Hancock, with the gather): that pass is booked under [`Phase::Sources`], so
/// [`Phase::Friction`] and [`Phase::Positivity`] stay at zero. The boundary edges of the
/// global step are computed inside the units of the edge phase, each with its own cells'
/// interior edges: booked under [`Phase::EdgeFluxes`] ([`Phase::Boundaries`] times the
/// boundary passes of local time stepping only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// gradients and limiters
    Reconstruct,
    /// interior edge fluxes with hydrostatic reconstruction
    EdgeFluxes,
    /// boundary edge fluxes
    Boundaries,
    /// cell gather of fluxes and bed-slope sources, state update
    Sources,
    /// implicit friction
    Friction,
    /// positivity check and dry-cell cleanup
    Positivity,
}

/// All phases in pipeline order.
pub const PHASES: [Phase; 6] = [
    Phase::Reconstruct,
    Phase::EdgeFluxes,
    Phase::Boundaries,
    Phase::Sources,
    Phase::Friction,
    Phase::Positivity,
];

impl Phase {
    /// Name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Reconstruct => "reconstruct",
            Phase::EdgeFluxes => "edge fluxes",
            Phase::Boundaries => "boundaries",
            Phase::Sources => "sources",
            Phase::Friction => "friction",
            Phase::Positivity => "positivity",
        }
    }
}

impl From<Phase> for usize {
    fn from(p: Phase) -> usize {
        p as usize
    }
}

/// Per-edge record written by the edge loop (each flux computed once), already multiplied
/// by the edge length: what the first cell loses and what the second cell gains.
#[derive(Debug, Clone, Copy, Default)]
struct EdgeFlux {
    /// l · mass flux (out of the first cell)
    mass: f64,
    /// l · (momentum flux + g/2 (h² − h*²) n) seen by the first cell
    mom_first: [f64; 2],
    /// l · (momentum flux + g/2 (h² − h*²) n) seen by the second cell
    mom_second: [f64; 2],
    /// l · fastest signal speed (for the time step)
    rate: f64,
}

/// Index of η, h, u, v in a [`Prim`].
const ETA: usize = 0;
const H: usize = 1;
const U: usize = 2;
const V: usize = 3;

/// Index of h, u, v in a [`SideValue`].
const H_SIDE: usize = 0;
const U_SIDE: usize = 2;
const V_SIDE: usize = 3;

/// Primitive cell values used by the reconstruction: `[η, h, u, v]`.
type Prim = [f64; 4];

/// Reconstructed values of one cell at one edge midpoint: `[h, b, u, v]`
/// (b = η − h, the bed seen by the hydrostatic reconstruction).
type SideValue = [f64; 4];

/// Per-cell MUSCL–Hancock predictor data written by the reconstruction:
/// `[∂t h, ∂t u, ∂t v, sb_x, sb_y]`, the cell-centre time derivatives of the depth (= of η)
/// and the velocity, and `sb = −g |T| (∇η − ∇h)`, the change of the bed-slope source per
/// unit change of the depth.
type Pred = [f64; 5];

/// Per-cell geometry of the reconstruction, precomputed once (structure of small arrays
/// indexed by the local edge k = 0, 1, 2 of the cell, in `mesh.cell_edges` order).
#[derive(Debug, Clone, Copy, Default)]
struct CellGeom {
    /// least-squares weights: ∇q = Σ_k w_k (q_{nb_k} − q_c); zero across boundary edges
    w: [[f64; 2]; 3],
    /// edge midpoint minus cell centroid (the edge vectors follow: node k+1 − node k =
    /// 2 (d_{k+1} − d_{k+2}), so l_k n_k = (E_y, −E_x) needs no storage)
    d: [[f64; 2]; 3],
    /// neighbour across the edge (the cell itself across a boundary edge)
    nb: [u32; 3],
    /// the least-squares system is regular (≥ 2 neighbours, well-conditioned)
    lsq: bool,
}

/// Per-cell topology of the gather.
#[derive(Debug, Clone, Copy, Default)]
struct CellLinks {
    /// the three edges
    edges: [u32; 3],
    /// bit k set: the cell is the first cell of its local edge k (loses the edge flux)
    first: u32,
}

/// Per-edge geometry of the flux loop.
#[derive(Debug, Clone, Copy, Default)]
struct EdgeGeom {
    /// unit normal out of the first cell
    n: [f64; 2],
    /// length (m)
    l: f64,
    /// first and second cell (boundary edges: the cell twice)
    cells: [u32; 2],
    /// index 3·cell + local edge of both sides in the flattened side values
    slots: [u32; 2],
}

/// Cells per chunk of the positivity pass: the clipped volume is summed per fixed chunk,
/// then over chunks in order, so the serial and parallel sums are bitwise identical.
const POSITIVITY_CHUNK: usize = 2048;

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// The state holds a non-finite value or a negative depth that halving dt did not cure.
    /// The solver's `state` is left at the last good state (the start of the failed step).
    #[error("cell {cell} at ({x:.3}, {y:.3}): {what} (h = {h:e}, hu = {hu:e}, hv = {hv:e}) at t = {time} s, step {step}")]
    Invalid {
        /// cell index
        cell: usize,
        /// world x
        x: f64,
        /// world y
        y: f64,
        /// description
        what: String,
        /// depth
        h: f64,
        /// discharge
        hu: f64,
        /// discharge
        hv: f64,
        /// time
        time: f64,
        /// step
        step: u64,
    },
    /// The time step collapsed.
    #[error("time step collapsed to {dt:e} s at t = {time} s (step {step})")]
    DtCollapse {
        /// dt
        dt: f64,
        /// time
        time: f64,
        /// step
        step: u64,
    },
}

/// The shallow-water solver: composes mesh, static fields, boundary conditions, numerical
/// flux and time integrator. Owns its work arrays (no allocation inside a step).
///
/// The evolving state of a run is entirely in the public fields `state`, `time`, `steps`,
/// `boundary_inflow`, `clipped_volume` and `rejected_steps` (the work arrays are recomputed
/// at every step): setting them from a checkpoint continues a run bit for bit.
pub struct ShallowWaterSolver<'m> {
    mesh: &'m Mesh,
    /// static fields
    pub statics: StaticFields,
    /// boundary condition per boundary tag (indexed like `mesh.boundary_tags`)
    pub boundaries: Vec<BoundaryCondition>,
    /// scheme options
    pub opts: SchemeOptions,
    /// the state
    pub state: SwState,
    /// simulated time (s)
    pub time: f64,
    /// steps taken
    pub steps: u64,
    /// time per phase
    pub timers: PhaseTimers,
    /// cumulative volume through each boundary tag, positive into the domain (m³)
    pub boundary_inflow: Vec<f64>,
    /// step attempts rejected (negative depth) and retried with half the dt
    pub rejected_steps: u64,
    /// cumulative volume change from clipping round-off negative depths (m³)
    pub clipped_volume: f64,
    /// MUSCL–Hancock: cumulative number of cell predictions abandoned because a predicted
    /// midpoint depth would have been negative (diagnostic; step attempts included)
    pub predictor_fallbacks: u64,
    /// local time stepping: cycles, substeps, cell-updates against the global scheme's
    pub lts_counters: LtsCounters,
    lts: lts::LtsWork,
    /// local time stepping, per cell: Σ ±2^{m_e} l_e F_e of the edges evaluated since the
    /// start of the cell's own step (applied and reset when the step ends)
    lts_acc: Vec<[f64; 3]>,
    /// local time stepping: per-chunk (first bad cell, clipped volume) of an update
    lts_clip: Vec<(Option<usize>, f64)>,
    // precomputed geometry
    cell_geom: Vec<CellGeom>,
    cell_links: Vec<CellLinks>,
    edge_geom: Vec<EdgeGeom>,
    edge_min_area: Vec<f64>,
    /// work units of the interior-edge phases: unit `k` is the edges
    /// `edge_units[k]..edge_units[k + 1]` ([`edge_units_by_cell`])
    edge_units: Vec<usize>,
    /// the boundary edges of the same units: `boundary_units[k]..boundary_units[k + 1]`
    /// (edge indices ≥ `n_interior`), those of the cells of cell unit `k`
    /// ([`edge_units_by_cell`])
    boundary_units: Vec<usize>,
    /// per edge unit and boundary tag: the unit's boundary flux (m³/s)
    unit_flux: Vec<f64>,
    // work arrays
    prim: Vec<Prim>,
    side: Vec<[SideValue; 3]>,
    src: Vec<[f64; 2]>,
    pred: Vec<Pred>,
    edge: Vec<EdgeFlux>,
    max_rate: f64,
    res: SwState,
    res1: SwState,
    flux1: Vec<f64>,
    q0: SwState,
    tag_length: Vec<f64>,
    stage_flux: Vec<f64>,
    step_flux: Vec<f64>,
    /// h·|T| of the cells clipped by the last update phase (0 elsewhere)
    clip: Vec<f64>,
    /// per work unit of a phase: largest rate, predictor fallbacks, positivity outcome
    unit_rate: Vec<f64>,
    unit_count: Vec<u64>,
    unit_check: Vec<UnitCheck>,
    /// the threads of a step (`None` only while a step runs)
    team: Option<std::sync::Arc<Team>>,
    avx2: bool,
    /// run the AVX-512 copies of the lane kernels: the same AVX2 source compiled with
    /// AVX-512F/VL enabled, bitwise the same values ([`crate::solver::detect_avx512`];
    /// only where `avx2` is set)
    avx512: bool,
}

impl<'m> ShallowWaterSolver<'m> {
    /// Compose a solver. `boundaries` must have one entry per boundary tag of the mesh.
    pub fn new(
        mesh: &'m Mesh,
        statics: StaticFields,
        boundaries: Vec<BoundaryCondition>,
        opts: SchemeOptions,
        state: SwState,
    ) -> Self {
        assert_eq!(
            boundaries.len(),
            mesh.boundary_tags.len(),
            "one boundary condition per tag"
        );
        assert_eq!(state.len(), mesh.n_cells());
        assert_eq!(statics.bed.len(), mesh.n_cells());
        assert!(
            opts.time_levels == 1
                || opts.order == Order::First
                || opts.stepping == Stepping::Hancock,
            "local time stepping (time_levels = {}) is built for the first order and MUSCL–Hancock only",
            opts.time_levels
        );
        let n = mesh.n_cells();
        let nt = mesh.boundary_tags.len();
        let mut tag_length = vec![0.0; nt];
        for e in mesh.n_interior..mesh.n_edges() {
            tag_length[mesh.boundary_tag_of(e)] += mesh.edge_length[e];
        }
        let (cell_geom, cell_links, edge_geom) = precompute_geometry(mesh);
        // work units of the phases: cells, and interior edges by the cells they belong to
        let ni = mesh.n_interior;
        // interior edges in whole lanes of 8, boundary edges one by one
        let edge_units = edge_units_by_cell(&edge_geom[..ni], 0, n, 8);
        let boundary_units = edge_units_by_cell(&edge_geom[ni..], ni, n, 1);
        let units = n.div_ceil(CELL_CHUNK);
        assert!(units <= MAX_UNITS, "mesh too large for the work units");
        let edge_min_area = edge_geom[..mesh.n_interior]
            .iter()
            .map(|e| {
                let [a, b] = e.cells;
                mesh.cell_area[a as usize].min(mesh.cell_area[b as usize])
            })
            .collect();
        Self {
            mesh,
            statics,
            boundaries,
            opts,
            q0: state.clone(),
            res: SwState::zeros(n),
            res1: SwState::zeros(n),
            flux1: vec![0.0; nt],
            state,
            time: 0.0,
            steps: 0,
            timers: PhaseTimers::default(),
            boundary_inflow: vec![0.0; nt],
            clipped_volume: 0.0,
            rejected_steps: 0,
            predictor_fallbacks: 0,
            lts_counters: LtsCounters::default(),
            lts: if opts.time_levels > 1 {
                lts::LtsWork::new(
                    cell_geom.iter().map(|g| g.nb).collect(),
                    edge_geom.iter().map(|g| g.cells).collect(),
                    mesh.n_interior,
                    nt,
                )
            } else {
                lts::LtsWork::default()
            },
            lts_acc: if opts.time_levels > 1 {
                vec![[0.0; 3]; n]
            } else {
                Vec::new()
            },
            lts_clip: Vec::with_capacity(if opts.time_levels > 1 {
                n.div_ceil(POSITIVITY_CHUNK)
            } else {
                0
            }),
            cell_geom,
            cell_links,
            edge_geom,
            edge_min_area,
            edge_units,
            boundary_units,
            unit_flux: vec![0.0; units * nt],
            prim: vec![Prim::default(); n],
            side: vec![[SideValue::default(); 3]; n],
            src: vec![[0.0; 2]; n],
            pred: vec![Pred::default(); n],
            edge: vec![EdgeFlux::default(); mesh.n_edges()],
            max_rate: 0.0,
            tag_length,
            stage_flux: vec![0.0; nt],
            step_flux: vec![0.0; nt],
            clip: vec![0.0; n],
            unit_rate: vec![0.0; units],
            unit_count: vec![0; units],
            unit_check: vec![
                UnitCheck {
                    bad: NO_CELL,
                    clips: 0
                };
                units
            ],
            team: None,
            avx2: detect_avx2(),
            avx512: detect_avx2() && detect_avx512(),
        }
    }

    /// The mesh.
    pub fn mesh(&self) -> &'m Mesh {
        self.mesh
    }

    /// Total water volume Σ h |T| (m³).
    pub fn volume(&self) -> f64 {
        self.state
            .h
            .iter()
            .zip(&self.mesh.cell_area)
            .map(|(h, a)| h * a)
            .sum()
    }

    /// Free-surface elevation of every cell (η = b + h).
    pub fn eta(&self) -> Vec<f64> {
        self.state
            .h
            .iter()
            .zip(&self.statics.bed)
            .map(|(h, b)| h + b)
            .collect()
    }

    /// Benchmark hook: compute the primitive values and the reconstruction of the current
    /// state (the inputs of the edge-flux loop), see [`Self::edge_flux_pass`].
    pub fn prepare_edge_fluxes(&mut self) {
        self.reconstruct();
    }

    /// Benchmark hook: one pass of the interior edge-flux loop alone (hydrostatic
    /// reconstruction and numerical flux at every interior edge) on the values left by
    /// [`Self::prepare_edge_fluxes`] or by the last step.
    pub fn edge_flux_pass(&mut self) {
        self.with_team(|s, team| {
            s.phase_edges(team, None);
        });
    }

    /// Primitive values of the state, then (second order) the limited reconstruction at
    /// the three edge midpoints, the bed-slope source and (MUSCL–Hancock) the predictor
    /// data. (Also sets `q0`, a work array.)
    fn reconstruct(&mut self) {
        self.with_team(|s, team| {
            s.phase_start(team);
            if s.opts.order == Order::Second {
                s.phase_reconstruct(team, s.hancock());
            }
        });
    }

    /// The MUSCL–Hancock predictor of a step `dt` on the current reconstruction.
    #[cfg(test)]
    fn predict(&mut self, dt: f64) {
        self.with_team(|s, team| s.phase_predict(team, dt));
    }

    /// Edge-flux passes per step of the time integrator (1: forward Euler and
    /// MUSCL–Hancock, 2: SSP-RK2).
    pub fn stages(&self) -> usize {
        match (self.opts.order, self.opts.stepping) {
            (Order::First, _) | (Order::Second, Stepping::Hancock) => 1,
            (Order::Second, Stepping::RungeKutta) => 2,
        }
    }

    /// Whether the step is MUSCL–Hancock (second order with `stepping = hancock`).
    fn hancock(&self) -> bool {
        self.opts.order == Order::Second && self.opts.stepping == Stepping::Hancock
    }

    /// Modelled memory traffic of one pass of the interior edge-flux loop (bytes): every
    /// array it reads or writes streamed once (side values counted per edge side).
    pub fn edge_flux_pass_bytes(&self) -> f64 {
        let m = self.mesh;
        let ni = m.n_interior as f64;
        let side = if self.opts.order == Order::Second {
            size_of::<SideValue>()
        } else {
            size_of::<Prim>() + size_of::<f64>()
        } as f64;
        ni * (size_of::<EdgeGeom>() as f64 + 2.0 * side + size_of::<EdgeFlux>() as f64)
    }

    /// Modelled memory traffic of one whole step (bytes): every pass of the pipeline
    /// streams each array it reads or writes once (neighbour re-reads assumed cached).
    /// The denominator of the "fraction of memory bandwidth" of `lahar bench`.
    pub fn step_bytes(&self) -> f64 {
        let n = self.mesh.n_cells() as f64;
        let ne = self.mesh.n_edges() as f64;
        let f = size_of::<f64>() as f64;
        let state = 3.0 * f * n;
        let second = self.opts.order == Order::Second;
        // primitive values: state + bed in, prim out
        let mut stage = state + f * n + size_of::<Prim>() as f64 * n;
        if second {
            // reconstruction: prim + geometry in, side values + source out
            stage += n
                * (size_of::<Prim>()
                    + size_of::<CellGeom>()
                    + size_of::<[SideValue; 3]>()
                    + size_of::<[f64; 2]>()) as f64;
        }
        stage += self.edge_flux_pass_bytes();
        // gather: links, edge records, source, area in, residual out
        stage += n * (size_of::<CellLinks>() + size_of::<[f64; 2]>()) as f64
            + ne * size_of::<EdgeFlux>() as f64
            + f * n
            + state;
        let stages = self.stages() as f64;
        if self.hancock() {
            // predictor data out of the reconstruction; the rate pass (edge geometry and
            // both side values in); the predictor (side values and source in and out,
            // predictor data in)
            let ni = self.mesh.n_interior as f64;
            stage += n * size_of::<Pred>() as f64
                + ni * (size_of::<EdgeGeom>() + 2 * size_of::<SideValue>() + size_of::<f64>())
                    as f64
                + n * (2 * size_of::<[SideValue; 3]>()
                    + 2 * size_of::<[f64; 2]>()
                    + size_of::<Pred>()) as f64;
        }
        // update (q0, r in, state out), positivity (state, q0 in, state out), copy of q0
        let update = stages * 3.0 * state + 3.0 * state + 2.0 * state;
        stages * stage + update
    }

    /// Advance one step of at most `dt_max` (s). Returns the dt taken.
    ///
    /// The whole step runs as one parallel region ([`Team`], src/solver/par.rs) of
    /// `rayon::current_num_threads()` members (one with `opts.parallel = false`: the same
    /// code inline), in fused phases over fixed units of cells (and, for the edges, the
    /// edges of those cells):
    /// *start* (q0 ← q, primitive values) → [*reconstruct*] → *edges* (interior and boundary
    /// edges of each unit's cells) → *gather* (residual and rate) → dt → *update* (state
    /// update, friction, positivity, and for the first Runge–Kutta stage the primitive
    /// values of q1); the last stage of SSP-RK2 and of MUSCL–Hancock fuse the gather into
    /// the update. Every value is computed per cell or per edge by the same expressions
    /// whatever the split; the reductions go in unit order: results are bitwise identical
    /// for any thread count.
    pub fn step(&mut self, dt_max: f64) -> Result<f64, StepError> {
        if self.opts.time_levels > 1 {
            return self.step_lts(dt_max);
        }
        self.with_team(|s, team| s.step_on(team, dt_max))
    }

    /// Run `f` on this solver's team (sized for the current pool; rebuilt only if that
    /// changed).
    fn with_team<R>(&mut self, f: impl FnOnce(&mut Self, &Team) -> R) -> R {
        let members = if self.opts.parallel {
            rayon::current_num_threads()
        } else {
            1
        };
        let team = match self.team.take() {
            Some(t) if t.members() == members => t,
            _ => std::sync::Arc::new(Team::new(members)),
        };
        let r = team.run(|t| f(self, t));
        self.team = Some(team);
        r
    }

    fn step_on(&mut self, team: &Team, dt_max: f64) -> Result<f64, StepError> {
        let hancock = self.hancock();
        let t = Instant::now();
        self.phase_start(team);
        let t = self.timers.add(Phase::Reconstruct, t);
        if hancock {
            // one reconstruction, and the rate of its unpredicted midpoint values
            self.phase_reconstruct(team, true);
            let t = self.timers.add(Phase::Reconstruct, t);
            self.max_rate = self.phase_rate(team, self.time);
            self.timers.add(Phase::EdgeFluxes, t);
        } else {
            // stage 1 residual at q0, and the stable dt
            self.stage_residual(team, self.time);
        }
        let mut dt = (self.opts.cfl / self.max_rate).min(dt_max);
        if !(dt > 0.0) {
            dt = dt_max;
        }
        if !hancock {
            std::mem::swap(&mut self.res, &mut self.res1);
            self.flux1.copy_from_slice(&self.stage_flux);
        }
        let mut rejections = 0u32;
        loop {
            let attempt = if hancock {
                self.try_step_hancock(team, dt)
            } else {
                self.try_step(team, dt)
            };
            match attempt {
                Ok(()) => break,
                Err(cell) => {
                    rejections += 1;
                    self.rejected_steps += 1;
                    if rejections > 30 || dt < 1e-12 {
                        let (x, y) = {
                            let p = self.mesh.centroid_world(cell);
                            (p[0], p[1])
                        };
                        let (h, hu, hv) =
                            (self.state.h[cell], self.state.hu[cell], self.state.hv[cell]);
                        let err = StepError::Invalid {
                            cell,
                            x,
                            y,
                            what: format!(
                                "{} after {rejections} attempts with dt halved down to {dt:e} s",
                                describe_invalid(h, hu, hv)
                            ),
                            h,
                            hu,
                            hv,
                            time: self.time,
                            step: self.steps,
                        };
                        // leave the last good state (the start of the step) in `state`
                        self.state.h.copy_from_slice(&self.q0.h);
                        self.state.hu.copy_from_slice(&self.q0.hu);
                        self.state.hv.copy_from_slice(&self.q0.hv);
                        return Err(err);
                    }
                    dt *= 0.5;
                    // every attempt writes the whole state from q0 (the first update reads
                    // q0 and a residual only), so the state needs no reset here
                    if hancock {
                        // the predictor overwrote the midpoint values: reconstruct q0 again
                        // (the primitive values are still those of q0)
                        let t = Instant::now();
                        self.phase_reconstruct(team, true);
                        self.timers.add(Phase::Reconstruct, t);
                    }
                }
            }
        }
        for (acc, f) in self.boundary_inflow.iter_mut().zip(&self.step_flux) {
            *acc += f * dt;
        }
        self.time += dt;
        self.steps += 1;
        Ok(dt)
    }

    /// One attempt at a step of size `dt` from `q0`; `Err(cell)` if a depth went negative
    /// beyond round-off or a value is not finite.
    fn try_step(&mut self, team: &Team, dt: f64) -> Result<(), usize> {
        let t = Instant::now();
        self.step_flux.copy_from_slice(&self.flux1);
        if self.opts.order == Order::First {
            // q = q0 + dt R(q0), friction, positivity
            let r = self.phase_update::<UPDATE_EULER>(team, dt, true, false);
            self.timers.add(Phase::Sources, t);
            return r;
        }
        // stage 1: q1 = q0 + dt R(q0)   (R(q0) is kept in res1 across retries), positivity,
        // and the primitive values of q1
        let r = self.phase_update::<UPDATE_EULER>(team, dt, false, true);
        let t = self.timers.add(Phase::Sources, t);
        r?;
        self.phase_reconstruct(team, false);
        let t = self.timers.add(Phase::Reconstruct, t);
        self.phase_edges(team, Some(self.time + dt));
        self.timers.add(Phase::EdgeFluxes, t);
        let t = Instant::now();
        // q = (q0 + q1 + dt R(q1)) / 2 with the gather of R(q1), friction, positivity
        let r = self.phase_update::<UPDATE_HEUN>(team, dt, true, false);
        for (s, f) in self.step_flux.iter_mut().zip(&self.stage_flux) {
            *s = 0.5 * (*s + *f);
        }
        self.timers.add(Phase::Sources, t);
        r
    }

    /// One MUSCL–Hancock attempt of size `dt` from `q0`, on the reconstruction of `q0` in
    /// `side`, `src`, `pred` (overwritten by the predictor); `Err(cell)` as [`Self::try_step`].
    fn try_step_hancock(&mut self, team: &Team, dt: f64) -> Result<(), usize> {
        let t = Instant::now();
        self.phase_predict(team, dt);
        let t = self.timers.add(Phase::Reconstruct, t);
        self.phase_edges(team, Some(self.time + 0.5 * dt));
        self.timers.add(Phase::EdgeFluxes, t);
        let t = Instant::now();
        // q = q0 + dt R with the gather of R, friction, positivity
        let r = self.phase_update::<UPDATE_HANCOCK>(team, dt, true, false);
        self.step_flux.copy_from_slice(&self.stage_flux);
        self.timers.add(Phase::Sources, t);
        r
    }

    /// Reconstruction, edge fluxes, boundary fluxes and gather of the state whose primitive
    /// values are in `prim`: the residual into `self.res`, the largest cell rate
    /// 3 max_e l_e s_e / |T| into `self.max_rate`, and the boundary fluxes per tag into
    /// `stage_flux` (m³/s, positive into the domain).
    fn stage_residual(&mut self, team: &Team, time: f64) {
        let t = Instant::now();
        if self.opts.order == Order::Second {
            self.phase_reconstruct(team, false);
        }
        let t = self.timers.add(Phase::Reconstruct, t);
        self.phase_edges(team, Some(time));
        self.timers.add(Phase::EdgeFluxes, t);
        let t = Instant::now();
        self.phase_gather(team);
        self.timers.add(Phase::Sources, t);
    }

    /// Phase *start*: `q0 ← state` and the primitive values of the state.
    fn phase_start(&mut self, team: &Team) {
        let n = self.mesh.n_cells();
        let dry = self.opts.dry_depth;
        let (st, bed) = (&self.state, &self.statics.bed);
        let q0h = SharedSlice::new(&mut self.q0.h);
        let q0u = SharedSlice::new(&mut self.q0.hu);
        let q0v = SharedSlice::new(&mut self.q0.hv);
        let prim = SharedSlice::new(&mut self.prim);
        team.phase(n.div_ceil(CELL_CHUNK), &|k| {
            let r = unit_range(k, CELL_CHUNK, n);
            // SAFETY (all `range_mut` in the phases): unit k is handed out once per phase,
            // and the units' ranges are disjoint.
            unsafe {
                q0h.range_mut(r.clone()).copy_from_slice(&st.h[r.clone()]);
                q0u.range_mut(r.clone()).copy_from_slice(&st.hu[r.clone()]);
                q0v.range_mut(r.clone()).copy_from_slice(&st.hv[r.clone()]);
            }
            let p = unsafe { prim.range_mut(r.clone()) };
            for (p, c) in p.iter_mut().zip(r) {
                *p = prim_of(st.h[c], st.hu[c], st.hv[c], bed[c], dry);
            }
        });
    }

    /// Phase *reconstruct* (second order): limited values at the edge midpoints and the
    /// bed-slope source of every cell from `prim`; with `predict` also the MUSCL–Hancock
    /// predictor data.
    fn phase_reconstruct(&mut self, team: &Team, predict: bool) {
        let n = self.mesh.n_cells();
        let k = ReconstructConsts {
            geom: &self.cell_geom,
            prim: &self.prim,
            area: &self.mesh.cell_area,
            dry: self.opts.dry_depth,
            g: self.opts.g,
            venkat_k: limiter_lanes(self.opts.limiter),
            avx2: self.avx2,
            avx512: self.avx512,
        };
        let side = SharedSlice::new(&mut self.side);
        let src = SharedSlice::new(&mut self.src);
        let pred = SharedSlice::new(&mut self.pred);
        team.phase(n.div_ceil(CELL_CHUNK), &|u| {
            let r = unit_range(u, CELL_CHUNK, n);
            let (sd, sr) = unsafe { (side.range_mut(r.clone()), src.range_mut(r.clone())) };
            if predict {
                let pr = unsafe { pred.range_mut(r.clone()) };
                k.run::<true>(r.start, sd, sr, pr);
            } else {
                k.run::<false>(r.start, sd, sr, &mut []);
            }
        });
    }

    /// Phase *edges*: the interior edge records and, with `boundary_time`, the boundary edge
    /// records and fluxes per tag at that time; each unit computes the edges of its own
    /// cells ([`edge_units_by_cell`]), boundary edges included, and its boundary fluxes per
    /// tag, summed over the units in unit order into `stage_flux`.
    fn phase_edges(&mut self, team: &Team, boundary_time: Option<f64>) {
        let m = self.mesh;
        let ni = m.n_interior;
        let second = self.opts.order == Order::Second;
        let k = EdgeConsts {
            geom: &self.edge_geom[..ni],
            prim: &self.prim,
            bed: &self.statics.bed,
            side: self.side.as_flattened(),
            second,
            flux: self.opts.flux,
            g: self.opts.g,
            avx2: self.avx2,
            avx512: self.avx512,
        };
        let bc = BoundaryCtx {
            mesh: m,
            boundaries: &self.boundaries,
            edge_geom: &self.edge_geom,
            tag_length: &self.tag_length,
            g: self.opts.g,
        };
        let records = SharedSlice::new(&mut self.edge);
        let (units, bunits) = (&self.edge_units, &self.boundary_units);
        debug_assert_eq!(units.len(), bunits.len());
        let nu = units.len() - 1;
        let nt = self.stage_flux.len();
        let unit_flux = SharedSlice::new(&mut self.unit_flux[..nu * nt]);
        team.phase(nu, &|u| {
            let r = units[u]..units[u + 1];
            k.run(r.start, unsafe { records.range_mut(r) });
            if let Some(time) = boundary_time {
                let r = bunits[u]..bunits[u + 1];
                let fl = unsafe { unit_flux.range_mut(u * nt..(u + 1) * nt) };
                boundary_records(
                    &bc,
                    &k,
                    time,
                    r.clone(),
                    unsafe { records.range_mut(r) },
                    fl,
                );
            }
        });
        if boundary_time.is_some() {
            // per tag, the units' sums in unit order (the same for any thread count)
            self.stage_flux.fill(0.0);
            for fl in self.unit_flux[..nu * nt].chunks_exact(nt) {
                for (s, f) in self.stage_flux.iter_mut().zip(fl) {
                    *s += f;
                }
            }
        }
    }

    /// Phase *gather* of a first stage: the residual into `self.res` and the largest cell
    /// rate into `self.max_rate`.
    fn phase_gather(&mut self, team: &Team) {
        let n = self.mesh.n_cells();
        let units = n.div_ceil(CELL_CHUNK);
        let g = GatherConsts {
            links: &self.cell_links,
            edge: &self.edge,
            src: &self.src,
            area: &self.mesh.cell_area,
            second: self.opts.order == Order::Second,
        };
        let rh = SharedSlice::new(&mut self.res.h);
        let ru = SharedSlice::new(&mut self.res.hu);
        let rv = SharedSlice::new(&mut self.res.hv);
        let rates = SharedSlice::new(&mut self.unit_rate[..units]);
        team.phase(units, &|u| {
            let r = unit_range(u, CELL_CHUNK, n);
            let (h, hu, hv) = unsafe {
                (
                    rh.range_mut(r.clone()),
                    ru.range_mut(r.clone()),
                    rv.range_mut(r.clone()),
                )
            };
            let mut rate = 0.0;
            for (i, c) in r.enumerate() {
                let (q, cr) = g.cell(c);
                (h[i], hu[i], hv[i]) = (q[0], q[1], q[2]);
                rate = f64::max(rate, cr);
            }
            unsafe { rates.range_mut(u..u + 1)[0] = rate };
        });
        self.max_rate = self.unit_rate[..units]
            .iter()
            .fold(0.0, |a, &b| f64::max(a, b));
    }

    /// Phase *rate* of MUSCL–Hancock: the largest cell rate `3 max_e l_e s_e / |T|` of the
    /// current (unpredicted) reconstruction, interior and boundary edges (at `time`) by the
    /// units of the edge phase: the signal speeds of the edge-flux loop and of the boundary
    /// fluxes, without the fluxes. Max is exact, so the value does not depend on the split,
    /// and equals the rate the gather of a first Runge–Kutta stage would give.
    fn phase_rate(&mut self, team: &Team, time: f64) -> f64 {
        let m = self.mesh;
        let ni = m.n_interior;
        let edge_units = &self.edge_units;
        let units = edge_units.len() - 1;
        let k = RateConsts {
            geom: &self.edge_geom[..ni],
            side: self.side.as_flattened(),
            min_area: &self.edge_min_area,
            flux: self.opts.flux,
            g: self.opts.g,
            avx2: self.avx2,
            avx512: self.avx512,
        };
        let bc = BoundaryCtx {
            mesh: m,
            boundaries: &self.boundaries,
            edge_geom: &self.edge_geom,
            tag_length: &self.tag_length,
            g: self.opts.g,
        };
        let rates = SharedSlice::new(&mut self.unit_rate[..units]);
        let bunits = &self.boundary_units;
        team.phase(units, &|u| {
            let mut rate = k.run(edge_units[u], edge_units[u + 1]);
            for e in bunits[u]..bunits[u + 1] {
                let eg = &bc.edge_geom[e];
                let c = eg.cells[0] as usize;
                let (sin, ghost) = boundary_states(&bc, e, k.side[eg.slots[0] as usize], time);
                let r = eg.l * signal_speed(k.flux, sin.h, sin.un, ghost.h, ghost.un, k.g);
                rate = fmax(rate, 3.0 * r / m.cell_area[c]);
            }
            unsafe { rates.range_mut(u..u + 1)[0] = rate };
        });
        self.unit_rate[..units].iter().fold(0.0, |a, &b| fmax(a, b))
    }

    /// Phase *predict* (MUSCL–Hancock): advance every cell's three midpoint values by dt/2
    /// with the time derivatives in `pred`, and its bed-slope source with the predicted
    /// depth; a cell whose predicted midpoint depth would be negative keeps its unpredicted
    /// values (counted in `predictor_fallbacks`).
    fn phase_predict(&mut self, team: &Team, dt: f64) {
        let n = self.mesh.n_cells();
        let units = n.div_ceil(CELL_CHUNK);
        let half = 0.5 * dt;
        let pred = &self.pred;
        let side = SharedSlice::new(&mut self.side);
        let src = SharedSlice::new(&mut self.src);
        let counts = SharedSlice::new(&mut self.unit_count[..units]);
        team.phase(units, &|u| {
            let r = unit_range(u, CELL_CHUNK, n);
            let (sd, sr) = unsafe { (side.range_mut(r.clone()), src.range_mut(r.clone())) };
            let fallbacks = predict_cells(sd, sr, &pred[r], half);
            unsafe { counts.range_mut(u..u + 1)[0] = fallbacks };
        });
        self.predictor_fallbacks += self.unit_count[..units].iter().sum::<u64>();
    }

    /// Phase *update* of a stage of size `dt` (`KIND`: [`UPDATE_EULER`] `q = q0 + dt R`
    /// with R in `res1`; [`UPDATE_HEUN`] `q = (q0 + q + dt R) / 2` and [`UPDATE_HANCOCK`]
    /// `q = q0 + dt R` with R gathered on the spot from the edge records), then per cell
    /// the implicit friction (`friction`, if the scene has any), the positivity check and
    /// cleanup, and (`prim`) the primitive values of the new state.
    ///
    /// Positivity: depths negative beyond round-off reject the step (`Err(first cell)`);
    /// round-off negatives are set to 0 (volume booked in `clipped_volume`, summed per
    /// fixed chunk of [`POSITIVITY_CHUNK`] cells, then over chunks, in cell order); dry
    /// cells lose their velocity.
    fn phase_update<const KIND: u8>(
        &mut self,
        team: &Team,
        dt: f64,
        friction: bool,
        prim: bool,
    ) -> Result<(), usize> {
        let n = self.mesh.n_cells();
        let units = n.div_ceil(CELL_CHUNK);
        let (dry, g) = (self.opts.dry_depth, self.opts.g);
        let area = &self.mesh.cell_area;
        let bed = &self.statics.bed;
        let manning = match (&self.statics.friction, friction) {
            (Friction::Manning(n), true) => Some(n.as_slice()),
            _ => None,
        };
        let gather = GatherConsts {
            links: &self.cell_links,
            edge: &self.edge,
            src: &self.src,
            area,
            second: self.opts.order == Order::Second,
        };
        let (q0, res1) = (&self.q0, &self.res1);
        let sh = SharedSlice::new(&mut self.state.h);
        let su = SharedSlice::new(&mut self.state.hu);
        let sv = SharedSlice::new(&mut self.state.hv);
        let prim_out = SharedSlice::new(&mut self.prim);
        let clip = SharedSlice::new(&mut self.clip);
        let checks = SharedSlice::new(&mut self.unit_check[..units]);
        team.phase(units, &|u| {
            let r = unit_range(u, CELL_CHUNK, n);
            let base = r.start;
            let (h, hu, hv, cl) = unsafe {
                (
                    sh.range_mut(r.clone()),
                    su.range_mut(r.clone()),
                    sv.range_mut(r.clone()),
                    clip.range_mut(r.clone()),
                )
            };
            let p = if prim {
                unsafe { prim_out.range_mut(r.clone()) }
            } else {
                &mut []
            };
            let mut check = UnitCheck {
                bad: NO_CELL,
                clips: 0,
            };
            for i in 0..h.len() {
                let c = base + i;
                match KIND {
                    UPDATE_EULER => {
                        h[i] = q0.h[c] + dt * res1.h[c];
                        hu[i] = q0.hu[c] + dt * res1.hu[c];
                        hv[i] = q0.hv[c] + dt * res1.hv[c];
                    }
                    UPDATE_HEUN => {
                        let (q, _) = gather.cell(c);
                        h[i] = 0.5 * (q0.h[c] + h[i] + dt * q[0]);
                        hu[i] = 0.5 * (q0.hu[c] + hu[i] + dt * q[1]);
                        hv[i] = 0.5 * (q0.hv[c] + hv[i] + dt * q[2]);
                    }
                    _ => {
                        let (q, _) = gather.cell(c);
                        h[i] = q0.h[c] + dt * q[0];
                        hu[i] = q0.hu[c] + dt * q[1];
                        hv[i] = q0.hv[c] + dt * q[2];
                    }
                }
                if let Some(nm) = manning {
                    friction_cell(h[i], &mut hu[i], &mut hv[i], nm[c], dt, g, dry);
                }
                match clean_cell(&mut h[i], &mut hu[i], &mut hv[i], q0.h[c], area[c], dry) {
                    Clean::Bad => {
                        check.bad = c;
                        break;
                    }
                    Clean::Clipped(x) => {
                        cl[i] = x;
                        check.clips += 1;
                    }
                    Clean::Kept => {}
                }
                if prim {
                    p[i] = prim_of(h[i], hu[i], hv[i], bed[c], dry);
                }
            }
            unsafe { checks.range_mut(u..u + 1)[0] = check };
        });
        self.finish_check(units)
    }

    /// The outcome of an update phase from its per-unit checks: the first bad cell (units
    /// in cell order), or the clipped volume booked as the chunked sum of
    /// [`Self::phase_update`].
    fn finish_check(&mut self, units: usize) -> Result<(), usize> {
        let mut bad = None;
        let mut clipped_any = false;
        for u in &self.unit_check[..units] {
            if bad.is_none() && u.bad != NO_CELL {
                bad = Some(u.bad);
            }
            clipped_any |= u.clips > 0;
        }
        let mut clipped = 0.0;
        if clipped_any {
            // rare: every clipped cell left h·|T| in `clip` (nonzero bits); sum and reset
            for chunk in self.clip.chunks_mut(POSITIVITY_CHUNK) {
                let mut s = 0.0;
                for x in chunk.iter_mut() {
                    if x.to_bits() != 0 {
                        s -= *x;
                        *x = 0.0;
                    }
                }
                clipped += s;
            }
        }
        if let Some(cell) = bad {
            return Err(cell);
        }
        self.clipped_volume += clipped;
        Ok(())
    }
}

/// Update kinds of [`ShallowWaterSolver::phase_update`].
const UPDATE_EULER: u8 = 0;
const UPDATE_HEUN: u8 = 1;
const UPDATE_HANCOCK: u8 = 2;

/// Per-unit outcome of an update phase.
#[derive(Debug, Clone, Copy)]
struct UnitCheck {
    /// first bad cell of the unit ([`NO_CELL`]: none)
    bad: usize,
    /// cells clipped to zero depth
    clips: u32,
}

/// No cell.
const NO_CELL: usize = usize::MAX;

/// Primitive values `[η, h, u, v]` of a cell (velocity zero where dry).
#[inline(always)]
fn prim_of(h: f64, hu: f64, hv: f64, bed: f64, dry: f64) -> Prim {
    let (u, v) = if h > dry {
        (hu / h, hv / h)
    } else {
        (0.0, 0.0)
    };
    [h + bed, h, u, v]
}

/// Implicit Manning friction of one cell (cannot reverse the flow).
#[inline(always)]
fn friction_cell(h: f64, hu: &mut f64, hv: &mut f64, n: f64, dt: f64, g: f64, dry: f64) {
    if h > dry {
        let speed = (*hu * *hu + *hv * *hv).sqrt() / h;
        let k = 1.0 + dt * g * n * n * speed / h.powf(4.0 / 3.0);
        *hu /= k;
        *hv /= k;
    }
}

/// Outcome of the positivity check of one cell.
enum Clean {
    /// non-finite, or negative beyond round-off
    Bad,
    /// a round-off negative depth set to 0; the value is h·|T| before (≤ 0)
    Clipped(f64),
    /// unchanged, or dry and stopped
    Kept,
}

/// Positivity of one cell: a depth negative beyond round-off (relative to the depth at the
/// start of the step) or a non-finite value is bad; round-off negatives are set to 0; a dry
/// cell loses its velocity.
#[inline(always)]
fn clean_cell(h: &mut f64, hu: &mut f64, hv: &mut f64, q0h: f64, area: f64, dry: f64) -> Clean {
    if !(h.is_finite() && hu.is_finite() && hv.is_finite()) {
        return Clean::Bad;
    }
    let mut out = Clean::Kept;
    if *h < 0.0 {
        // round-off relative to the depths around
        let scale = q0h.max(1e-3);
        if *h < -1e-10 * scale {
            return Clean::Bad;
        }
        out = Clean::Clipped(*h * area);
        *h = 0.0;
    }
    if *h <= dry {
        *hu = 0.0;
        *hv = 0.0;
    }
    out
}

/// The MUSCL–Hancock predictor on a range of cells (see
/// [`ShallowWaterSolver::phase_predict`]); returns the number of fallbacks.
#[inline(always)]
fn predict_cells(
    side: &mut [[SideValue; 3]],
    src: &mut [[f64; 2]],
    pred: &[Pred],
    half: f64,
) -> u64 {
    let mut fallbacks = 0u64;
    for ((sd, sr), pr) in side.iter_mut().zip(src.iter_mut()).zip(pred) {
        let dh = half * pr[0];
        let (du, dv) = (half * pr[1], half * pr[2]);
        if sd[0][H_SIDE] + dh >= 0.0 && sd[1][H_SIDE] + dh >= 0.0 && sd[2][H_SIDE] + dh >= 0.0 {
            for v in sd.iter_mut() {
                v[H_SIDE] += dh;
                v[U_SIDE] += du;
                v[V_SIDE] += dv;
            }
            sr[0] += dh * pr[3];
            sr[1] += dh * pr[4];
        } else {
            fallbacks += 1;
        }
    }
    fallbacks
}

/// Everything the gather of one cell reads.
#[derive(Clone, Copy)]
struct GatherConsts<'a> {
    links: &'a [CellLinks],
    edge: &'a [EdgeFlux],
    src: &'a [[f64; 2]],
    area: &'a [f64],
    second: bool,
}

impl GatherConsts<'_> {
    /// Residual `dq/dt` of cell `c` (its three edge records in the fixed local edge order,
    /// plus the second-order bed-slope source) and its rate `3 max_e l_e s_e / |T|`.
    #[inline(always)]
    fn cell(&self, c: usize) -> ([f64; 3], f64) {
        let (links, edge) = (self.links, self.edge);
        // the records of edges shared with cells ahead were written long ago: fetch
        // them early (the gather is otherwise bound by these cache misses)
        if let Some(ahead) = links.get(c + GATHER_PREFETCH) {
            for &e in &ahead.edges {
                if let Some(r) = edge.get(e as usize) {
                    prefetch(r);
                }
            }
        }
        let lk = &links[c];
        let mut r = [0.0; 3];
        let mut rate: f64 = 0.0;
        for k in 0..3 {
            let ef = &edge[lk.edges[k] as usize];
            if lk.first & (1 << k) != 0 {
                r[0] -= ef.mass;
                r[1] -= ef.mom_first[0];
                r[2] -= ef.mom_first[1];
            } else {
                r[0] += ef.mass;
                r[1] += ef.mom_second[0];
                r[2] += ef.mom_second[1];
            }
            rate = fmax(rate, ef.rate);
        }
        if self.second {
            r[1] += self.src[c][0];
            r[2] += self.src[c][1];
        }
        let a = self.area[c];
        let inv = 1.0 / a;
        ([r[0] * inv, r[1] * inv, r[2] * inv], 3.0 * rate / a)
    }
}

/// Everything the boundary edges read.
struct BoundaryCtx<'a> {
    mesh: &'a Mesh,
    boundaries: &'a [BoundaryCondition],
    edge_geom: &'a [EdgeGeom],
    tag_length: &'a [f64],
    g: f64,
}

/// Records of the boundary edges `edges` (`out[e − edges.start]`) and their fluxes per tag
/// into `stage_flux` (m³/s, positive into the domain), at `time`, from the values the
/// interior edge loop `k` reads (side values or primitive values).
fn boundary_records(
    bc: &BoundaryCtx,
    k: &EdgeConsts,
    time: f64,
    edges: Range<usize>,
    out: &mut [EdgeFlux],
    stage_flux: &mut [f64],
) {
    let m = bc.mesh;
    for s in stage_flux.iter_mut() {
        *s = 0.0;
    }
    let base = edges.start;
    for e in edges {
        let tag = m.boundary_tag_of(e);
        let eg = &bc.edge_geom[e];
        let c = eg.cells[0] as usize;
        let value = if k.second {
            k.side[eg.slots[0] as usize]
        } else {
            let p = &k.prim[c];
            [p[H], k.bed[c], p[U], p[V]]
        };
        let (sin, ghost) = boundary_states(bc, e, value, time);
        let n = eg.n;
        let fl = k.flux.eval(&sin, &ghost, k.g);
        let l = eg.l;
        let mom = [
            l * (fl.mom_n * n[0] - fl.mom_t * n[1]),
            l * (fl.mom_n * n[1] + fl.mom_t * n[0]),
        ];
        out[e - base] = EdgeFlux {
            mass: l * fl.mass,
            mom_first: mom,
            mom_second: mom,
            rate: l * fl.speed,
        };
        stage_flux[tag] -= l * fl.mass;
    }
}

/// Inner state (rotated to the normal of boundary edge `e`) of the cell value
/// `[h, b, u, v]` at the edge, and the ghost state of the edge's boundary condition at
/// `time`.
fn boundary_states(bc: &BoundaryCtx, e: usize, value: SideValue, time: f64) -> (Sw1d, Sw1d) {
    let tag = bc.mesh.boundary_tag_of(e);
    let [h, b, u, v] = value;
    let n = bc.edge_geom[e].n;
    let un = u * n[0] + v * n[1];
    let ut = -u * n[1] + v * n[0];
    let sin = Sw1d { h, un, ut };
    let ghost = match &bc.boundaries[tag] {
        BoundaryCondition::Wall => Sw1d { h, un: -un, ut },
        BoundaryCondition::Open => sin,
        BoundaryCondition::Stage(series) => Sw1d {
            h: (series.at(time) - b).max(0.0),
            un,
            ut,
        },
        BoundaryCondition::Inflow(series) => {
            let q = series.at(time) / bc.tag_length[tag];
            if q > 0.0 {
                let hb = inflow_ghost_depth(q, h, un, bc.g);
                Sw1d {
                    h: hb,
                    un: -q / hb,
                    ut: 0.0,
                }
            } else {
                Sw1d { h, un: -un, ut }
            }
        }
    };
    (sin, ghost)
}
/// How many cells ahead the gather prefetches edge records.
const GATHER_PREFETCH: usize = 12;

/// Hint the CPU to load the cache line of `r` (no effect on values).
#[inline(always)]
fn prefetch<T>(r: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is only a hint: it never faults and changes no memory.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(r as *const T as *const i8);
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = r;
}

/// How many cells ahead the reconstruction prefetches the neighbours' primitive values.
const RECONSTRUCT_PREFETCH: usize = 8;

/// Cells per work unit of the cell phases of a step (the split does not change any value).
const CELL_CHUNK: usize = 512;
/// Interior edges per work unit of the edge passes of local time stepping (the split does
/// not change any value).
const EDGE_CHUNK: usize = 1024;

/// Work units of the edge phases, one per cell unit ([`CELL_CHUNK`]), over the edges
/// `edges` (numbered from `first`): unit `k` is `bounds[k]..bounds[k + 1]`, the edges whose
/// larger cell lies in cell unit `k` (a boundary edge has its cell twice), each inner bound
/// rounded down to a multiple of `lanes` edges. The solver orders the interior edges by
/// their larger cell ([`interior_edges_by_larger_cell`]) and the mesh numbers the boundary
/// edges along the cells, so these are contiguous ranges (were they not, the bounds stay a
/// non-decreasing cover of the edges all the same, and any split gives the same values).
///
/// A member of the team takes the same part of every phase, so it computes the edge
/// records of its own cells and its gather reads records written by the other member only
/// across the interface between the two parts. With units of a fixed edge count (the edges
/// per cell vary) the parts of the edge phase and of the cell phases did not match: some
/// 500 edges of 15 000 (10⁴ cells) were computed on one core and gathered on the other,
/// lines that cost some 200 ns each where the two vCPUs of a guest share no cache.
fn edge_units_by_cell(edges: &[EdgeGeom], first: usize, cells: usize, lanes: usize) -> Vec<usize> {
    let units = cells.div_ceil(CELL_CHUNK).max(1);
    let larger = |e: &EdgeGeom| e.cells[0].max(e.cells[1]) as usize;
    let mut bounds = Vec::with_capacity(units + 1);
    bounds.push(first);
    for k in 1..units {
        // the first edge whose larger cell is in unit k or later
        let e = edges.partition_point(|g| larger(g) < k * CELL_CHUNK) / lanes * lanes;
        bounds.push((first + e).max(bounds[k - 1]));
    }
    bounds.push(first + edges.len());
    bounds
}

/// Everything the reconstruction of a range of cells reads.
#[derive(Clone, Copy)]
struct ReconstructConsts<'a> {
    geom: &'a [CellGeom],
    prim: &'a [Prim],
    area: &'a [f64],
    dry: f64,
    g: f64,
    venkat_k: [f64; 4],
    avx2: bool,
    /// [`ShallowWaterSolver::avx512`]
    avx512: bool,
}

impl ReconstructConsts<'_> {
    /// Reconstruct the cells `base..base + side.len()`; with `PREDICT` also write their
    /// MUSCL–Hancock predictor data into `pred` (same length; unused otherwise).
    fn run<const PREDICT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            unsafe { self.run_avx512::<PREDICT>(base, side, src, pred) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            unsafe { self.run_avx2::<PREDICT>(base, side, src, pred) };
            return;
        }
        self.run_generic::<PREDICT>(base, side, src, pred);
    }

    /// [`Self::run_generic`] with each cell's four variables on AVX lanes
    /// ([`edge4::reconstruct_cell_lanes`], bitwise the scalar values).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2<const PREDICT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        self.run_wide::<PREDICT>(base, side, src, pred)
    }

    /// [`Self::run_avx2`] compiled with AVX-512F/VL enabled (32 vector registers, mask
    /// registers; [`ShallowWaterSolver::avx512`]): the same source, bitwise the same values.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512<const PREDICT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        self.run_wide::<PREDICT>(base, side, src, pred)
    }

    /// The body of [`Self::run_avx2`] and [`Self::run_avx512`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_wide<const PREDICT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        // Barth–Jespersen on every variable: no Venkatakrishnan lane to select from
        if self.venkat_k == [0.0; 4] {
            self.run_lanes::<PREDICT, false>(base, side, src, pred);
        } else {
            self.run_lanes::<PREDICT, true>(base, side, src, pred);
        }
    }

    /// The loop of [`Self::run_avx2`]; `VENKAT` false: every lane Barth–Jespersen.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes<const PREDICT: bool, const VENKAT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        let venkat_k = F4::new(self.venkat_k);
        for (i, (sd, sr)) in side.iter_mut().zip(src.iter_mut()).enumerate() {
            let c = base + i;
            self.prefetch_ahead(c);
            let (gx, gy) = edge4::reconstruct_cell_lanes::<VENKAT>(
                &self.geom[c],
                self.prim,
                c,
                self.area[c],
                self.dry,
                self.g,
                venkat_k,
                sd,
                sr,
            );
            if PREDICT {
                pred[i] = predictor_data(&self.prim[c], &gx, &gy, self.g, self.area[c]);
            }
        }
    }

    /// The neighbours' primitive values are the loads that miss (neighbours across a fold of
    /// the cell curve are far in memory): fetch those of the cell `RECONSTRUCT_PREFETCH`
    /// ahead of `c`.
    #[inline(always)]
    fn prefetch_ahead(&self, c: usize) {
        if let Some(ahead) = self.geom.get(c + RECONSTRUCT_PREFETCH) {
            for &j in &ahead.nb {
                if let Some(p) = self.prim.get(j as usize) {
                    prefetch(p);
                }
            }
        }
    }

    #[inline(always)]
    fn run_generic<const PREDICT: bool>(
        &self,
        base: usize,
        side: &mut [[SideValue; 3]],
        src: &mut [[f64; 2]],
        pred: &mut [Pred],
    ) {
        for (i, (sd, sr)) in side.iter_mut().zip(src.iter_mut()).enumerate() {
            let c = base + i;
            self.prefetch_ahead(c);
            let (gx, gy) = reconstruct_cell(
                &self.geom[c],
                self.prim,
                c,
                self.area[c],
                self.dry,
                self.g,
                self.venkat_k,
                sd,
                sr,
            );
            if PREDICT {
                pred[i] = predictor_data(&self.prim[c], &gx, &gy, self.g, self.area[c]);
            }
        }
    }
}

/// MUSCL–Hancock predictor data of a cell with primitive values `p = [η, h, u, v]` and
/// limited gradients `(gx, gy)` (zero at the shoreline): the primitive-variable time
/// derivatives at the centre and the source change per unit depth, see [`Pred`]. With
/// ∇η = 0 and u = v = 0 (lake at rest) every derivative is exactly zero.
#[inline(always)]
fn predictor_data(p: &Prim, gx: &[f64; 4], gy: &[f64; 4], g: f64, area: f64) -> Pred {
    let (h, u, v) = (p[H], p[U], p[V]);
    let ht = -(u * gx[H] + v * gy[H] + h * (gx[U] + gy[V]));
    let ut = -(u * gx[U] + v * gy[U] + g * gx[ETA]);
    let vt = -(u * gx[V] + v * gy[V] + g * gy[ETA]);
    let ga = g * area;
    [ht, ut, vt, -ga * (gx[ETA] - gx[H]), -ga * (gy[ETA] - gy[H])]
}

/// Everything the rate pass over a range of interior edges reads.
#[derive(Clone, Copy)]
struct RateConsts<'a> {
    geom: &'a [EdgeGeom],
    side: &'a [SideValue],
    /// smaller area of the two cells of each interior edge
    min_area: &'a [f64],
    flux: NumericalFlux,
    g: f64,
    avx2: bool,
    /// [`ShallowWaterSolver::avx512`]
    avx512: bool,
}

impl RateConsts<'_> {
    /// The largest cell rate `3 l_e s_e / |T|` over the interior edges `begin..end` and
    /// both their cells.
    fn run(&self, begin: usize, end: usize) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            return unsafe { self.run_avx512(begin, end) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            return unsafe { self.run_avx2(begin, end) };
        }
        self.run_generic(begin, end)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, begin: usize, end: usize) -> f64 {
        self.run_wide(begin, end)
    }

    /// [`Self::run_avx2`] compiled with AVX-512F/VL enabled (32 vector registers, mask
    /// registers; [`ShallowWaterSolver::avx512`]): the same source, bitwise the same values.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512(&self, begin: usize, end: usize) -> f64 {
        self.run_wide(begin, end)
    }

    /// The body of [`Self::run_avx2`] and [`Self::run_avx512`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_wide(&self, begin: usize, end: usize) -> f64 {
        if matches!(self.flux, NumericalFlux::Hll | NumericalFlux::Hllc) {
            // the signal speed of HLL and HLLC is the same; four edges at a time, the rest
            // one by one (the largest rate does not depend on the order: no NaN, no −0)
            let four = begin + (end - begin) / 4 * 4;
            let rate = self.run_lanes(begin, four);
            return fmax(rate, self.run_generic(four, end));
        }
        self.run_generic(begin, end)
    }

    /// [`Self::run_generic`] with the HLL signal speed on lanes of four edges
    /// (`end − begin` a multiple of 4); bitwise the same largest rate.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes(&self, begin: usize, end: usize) -> f64 {
        let geom = &self.geom[begin..end];
        let areas = &self.min_area[begin..end];
        let mut rate = F4::splat(0.0);
        for (e, a) in geom.chunks_exact(4).zip(areas.chunks_exact(4)) {
            let (n0, n1, len) = edge_lanes(e);
            let a = F4::new([a[0], a[1], a[2], a[3]]);
            let (l, r) = side_lanes(self.side, e);
            rate = rate.gt_or(edge4::rate4(self.g, n0, n1, len, a, l, r));
        }
        rate.max_lane()
    }

    #[inline(always)]
    fn run_generic(&self, begin: usize, end: usize) -> f64 {
        let mut rate = 0.0;
        let areas = &self.min_area[begin..end];
        for (e, &a) in self.geom[begin..end].iter().zip(areas) {
            let [lh, lb, lu, lv] = self.side[e.slots[0] as usize];
            let [rh, rb, ru, rv] = self.side[e.slots[1] as usize];
            // as in `hydrostatic_flux`
            let bstar = fmax(lb, rb);
            let hl = fmax(lh + lb - bstar, 0.0);
            let hr = fmax(rh + rb - bstar, 0.0);
            let n = e.n;
            let unl = lu * n[0] + lv * n[1];
            let unr = ru * n[0] + rv * n[1];
            let r = e.l * signal_speed(self.flux, hl, unl, hr, unr, self.g);
            // = max over both cells of 3 r / |T| (division by a positive number is
            // monotone in the divisor, also after rounding)
            rate = fmax(rate, 3.0 * r / a);
        }
        rate
    }
}

/// The fastest signal speed `Flux1d::speed` the chosen flux reports for the normal states
/// (h_L, u_n,L), (h_R, u_n,R) — the same expressions as src/flux/ (`wave_speeds`, the
/// fluxes' `speed`), without the flux, with one-instruction min/max (the values are finite,
/// so the results are the same bit for bit; tests/sw_hancock.rs checks the first dt).
#[inline(always)]
fn signal_speed(flux: NumericalFlux, hl: f64, unl: f64, hr: f64, unr: f64, g: f64) -> f64 {
    if hl <= 0.0 && hr <= 0.0 {
        return 0.0;
    }
    match flux {
        NumericalFlux::Hll | NumericalFlux::Hllc => {
            let (cl, cr) = ((g * hl).sqrt(), (g * hr).sqrt());
            let (sl, sr) = if hl <= 0.0 {
                (unr - 2.0 * cr, unr + cr)
            } else if hr <= 0.0 {
                (unl - cl, unl + 2.0 * cl)
            } else {
                let cs = 0.5 * (cl + cr) + 0.25 * (unl - unr);
                let us = 0.5 * (unl + unr) + cl - cr;
                let cs = fmax(cs, 0.0);
                (fmin(unl - cl, us - cs), fmax(unr + cr, us + cs))
            };
            fmax(sl.abs(), sr.abs())
        }
        NumericalFlux::Rusanov => {
            let (cl, cr) = ((g * hl).sqrt(), (g * hr).sqrt());
            if hl <= 0.0 {
                unr.abs() + 2.0 * cr
            } else if hr <= 0.0 {
                unl.abs() + 2.0 * cl
            } else {
                (unl.abs() + cl).max(unr.abs() + cr)
            }
        }
    }
}

/// The unit normals and lengths of four edges as lanes.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn edge_lanes(e: &[EdgeGeom]) -> (F4, F4, F4) {
    let (a, b, c, d) = (&e[0], &e[1], &e[2], &e[3]);
    (
        F4::new([a.n[0], b.n[0], c.n[0], d.n[0]]),
        F4::new([a.n[1], b.n[1], c.n[1], d.n[1]]),
        F4::new([a.l, b.l, c.l, d.l]),
    )
}

/// The side values `[h, b, u, v]` of the first and of the second cell of four edges, as
/// lanes.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn side_lanes(side: &[SideValue], e: &[EdgeGeom]) -> ([F4; 4], [F4; 4]) {
    let at = |k: usize, s: usize| &side[e[k].slots[s] as usize];
    (
        transpose4([at(0, 0), at(1, 0), at(2, 0), at(3, 0)]),
        transpose4([at(0, 1), at(1, 1), at(2, 1), at(3, 1)]),
    )
}

/// First order: the cell values `[h, b, u, v]` of cell `s` (0 first, 1 second) of four
/// edges from the primitives `[η, h, u, v]` and the bed, as lanes.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn cell_lanes(prim: &[Prim], bed: &[f64], e: &[EdgeGeom], s: usize) -> [F4; 4] {
    let c = [e[0].cells[s], e[1].cells[s], e[2].cells[s], e[3].cells[s]].map(|c| c as usize);
    let p = transpose4([&prim[c[0]], &prim[c[1]], &prim[c[2]], &prim[c[3]]]);
    let b = F4::new([bed[c[0]], bed[c[1]], bed[c[2]], bed[c[3]]]);
    [p[H], b, p[U], p[V]]
}

/// Everything the interior edge-flux loop over a range of edges reads.
#[derive(Clone, Copy)]
struct EdgeConsts<'a> {
    geom: &'a [EdgeGeom],
    prim: &'a [Prim],
    bed: &'a [f64],
    side: &'a [SideValue],
    second: bool,
    flux: NumericalFlux,
    g: f64,
    avx2: bool,
    /// [`ShallowWaterSolver::avx512`]
    avx512: bool,
}

impl EdgeConsts<'_> {
    /// Fluxes of the edges `base..base + out.len()`.
    fn run(&self, base: usize, out: &mut [EdgeFlux]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            unsafe { self.run_avx512(base, out) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            unsafe { self.run_avx2(base, out) };
            return;
        }
        self.run_generic(base, out);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, base: usize, out: &mut [EdgeFlux]) {
        self.run_wide(base, out)
    }

    /// [`Self::run_avx2`] compiled with AVX-512F/VL enabled (32 vector registers, mask
    /// registers; [`ShallowWaterSolver::avx512`]): the same source, bitwise the same values.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512(&self, base: usize, out: &mut [EdgeFlux]) {
        self.run_wide(base, out)
    }

    /// The body of [`Self::run_avx2`] and [`Self::run_avx512`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_wide(&self, base: usize, out: &mut [EdgeFlux]) {
        if self.flux == NumericalFlux::Hll {
            // four edges at a time, the rest one by one
            let four = out.len() / 4 * 4;
            let (head, tail) = out.split_at_mut(four);
            if self.second {
                self.run_lanes::<true>(base, head);
            } else {
                self.run_lanes::<false>(base, head);
            }
            self.run_generic(base + four, tail);
            return;
        }
        self.run_generic(base, out);
    }

    /// [`Self::run_generic`] with the HLL flux on lanes of four edges (`out.len()` a
    /// multiple of 4); bitwise the same records.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes<const SECOND: bool>(&self, base: usize, out: &mut [EdgeFlux]) {
        let geom = &self.geom[base..base + out.len()];
        for (o, e) in out.chunks_exact_mut(4).zip(geom.chunks_exact(4)) {
            let (n0, n1, len) = edge_lanes(e);
            let (l, r) = if SECOND {
                side_lanes(self.side, e)
            } else {
                (
                    cell_lanes(self.prim, self.bed, e, 0),
                    cell_lanes(self.prim, self.bed, e, 1),
                )
            };
            let [f0, f1, f2, f3, f4, f5] = edge4::hydrostatic_hll4(self.g, n0, n1, len, l, r);
            let (f0, f1, f2) = (f0.to_array(), f1.to_array(), f2.to_array());
            let (f3, f4, f5) = (f3.to_array(), f4.to_array(), f5.to_array());
            for (k, o) in o.iter_mut().enumerate() {
                *o = EdgeFlux {
                    mass: f0[k],
                    mom_first: [f1[k], f2[k]],
                    mom_second: [f3[k], f4[k]],
                    rate: f5[k],
                };
            }
        }
    }

    #[inline(always)]
    fn run_generic(&self, base: usize, out: &mut [EdgeFlux]) {
        let geom = &self.geom[base..base + out.len()];
        let (flux, g) = (self.flux, self.g);
        if self.second {
            for (o, e) in out.iter_mut().zip(geom) {
                let l = self.side[e.slots[0] as usize];
                let r = self.side[e.slots[1] as usize];
                *o = hydrostatic_flux(flux, g, e.n, e.l, l, r);
            }
        } else {
            let value = |c: u32| {
                let (p, b) = (&self.prim[c as usize], self.bed[c as usize]);
                [p[H], b, p[U], p[V]]
            };
            for (o, e) in out.iter_mut().zip(geom) {
                *o = hydrostatic_flux(flux, g, e.n, e.l, value(e.cells[0]), value(e.cells[1]));
            }
        }
    }
}

/// Which variables of a rejected cell state are bad: `"non-finite h, hu"`,
/// `"negative depth h"`, ...
pub fn describe_invalid(h: f64, hu: f64, hv: f64) -> String {
    let non_finite: Vec<&str> = [("h", h), ("hu", hu), ("hv", hv)]
        .iter()
        .filter(|(_, v)| !v.is_finite())
        .map(|(n, _)| *n)
        .collect();
    if non_finite.is_empty() {
        "negative depth h beyond round-off".to_string()
    } else {
        format!("non-finite {}", non_finite.join(", "))
    }
}

/// `max(a, b)` for finite values: one `maxsd` (f64::max also orders NaNs, which costs
/// several instructions; the state is checked finite every step).
#[inline(always)]
fn fmax(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

/// `min(a, b)` for finite values, see [`fmax`].
#[inline(always)]
fn fmin(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// The interior edges sorted by (larger cell index, smaller cell index, edge index): the
/// order of a stable sort by the cell pair, made in one pass over the cells (each cell
/// lists the ≤ 3 edges it is the larger cell of).
fn interior_edges_by_larger_cell(m: &Mesh) -> Vec<usize> {
    let ni = m.n_interior;
    let mut order = Vec::with_capacity(ni);
    for (c, edges) in m.cell_edges.iter().enumerate() {
        let mut mine = [(0u32, 0usize); 3];
        let mut k = 0;
        for &e in edges {
            let e = e as usize;
            if e < ni {
                let [a, b] = m.edge_cells[e];
                if a.max(b) as usize == c {
                    mine[k] = (a.min(b), e);
                    k += 1;
                }
            }
        }
        let mine = &mut mine[..k];
        mine.sort_unstable();
        order.extend(mine.iter().map(|&(_, e)| e));
    }
    order
}

/// Per-cell reconstruction geometry, per-cell gather links and per-edge flux geometry.
fn precompute_geometry(m: &Mesh) -> (Vec<CellGeom>, Vec<CellLinks>, Vec<EdgeGeom>) {
    let n = m.n_cells();
    // Solver order of the interior edges: by their larger cell index, then the smaller.
    // The edge loop then streams the second cell's values and finds the first cell's
    // among those it has just read (cache hits) instead of reading ahead of the stream.
    let ni = m.n_interior;
    let mut order = interior_edges_by_larger_cell(m);
    let mut solver_id: Vec<u32> = (0..m.n_edges() as u32).collect();
    for (new, &old) in order.iter().enumerate() {
        solver_id[old] = new as u32;
    }
    order.extend(ni..m.n_edges());
    let mut geom = vec![CellGeom::default(); n];
    let mut links = vec![CellLinks::default(); n];
    for c in 0..n {
        let cen = m.cell_centroid[c];
        let g = &mut geom[c];
        let lk = &mut links[c];
        let mut dj = [[0.0f64; 2]; 3];
        let mut k_nb = 0;
        for (k, &e) in m.cell_edges[c].iter().enumerate() {
            let e = e as usize;
            lk.edges[k] = solver_id[e];
            if m.edge_cells[e][0] as usize == c {
                lk.first |= 1 << k;
            }
            let mid = m.edge_midpoint[e];
            g.d[k] = [mid[0] - cen[0], mid[1] - cen[1]];
            match m.neighbour(c, e) {
                Some(j) => {
                    g.nb[k] = j as u32;
                    let cj = m.cell_centroid[j];
                    dj[k] = [cj[0] - cen[0], cj[1] - cen[1]];
                    k_nb += 1;
                }
                None => g.nb[k] = c as u32,
            }
        }
        let (mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0);
        for d in &dj {
            a11 += d[0] * d[0];
            a12 += d[0] * d[1];
            a22 += d[1] * d[1];
        }
        let det = a11 * a22 - a12 * a12;
        g.lsq = k_nb >= 2 && det > 1e-12 * (a11 + a22) * (a11 + a22);
        if g.lsq {
            for k in 0..3 {
                let d = dj[k];
                g.w[k] = [
                    (a22 * d[0] - a12 * d[1]) / det,
                    (a11 * d[1] - a12 * d[0]) / det,
                ];
            }
        }
    }
    let edges = order
        .iter()
        .map(|&e| {
            let [a, b] = m.edge_cells[e];
            let b = if e < m.n_interior { b } else { a };
            let slot = |c: u32| {
                let k = m.cell_edges[c as usize]
                    .iter()
                    .position(|&x| x as usize == e)
                    .expect("edge of its cell");
                3 * c + k as u32
            };
            EdgeGeom {
                n: m.edge_normal[e],
                l: m.edge_length[e],
                cells: [a, b],
                slots: [slot(a), slot(b)],
            }
        })
        .collect();
    (geom, links, edges)
}

/// Hydrostatic reconstruction + numerical flux at an interior edge of length `len`,
/// from the side values `[h, b, u, v]` of the first and second cell.
#[inline(always)]
fn hydrostatic_flux(
    flux: NumericalFlux,
    g: f64,
    n: [f64; 2],
    len: f64,
    l: SideValue,
    r: SideValue,
) -> EdgeFlux {
    let ([lh, lb, lu, lv], [rh, rb, ru, rv]) = (l, r);
    let bstar = fmax(lb, rb);
    let hl = fmax(lh + lb - bstar, 0.0);
    let hr = fmax(rh + rb - bstar, 0.0);
    let sl = Sw1d {
        h: hl,
        un: lu * n[0] + lv * n[1],
        ut: -lu * n[1] + lv * n[0],
    };
    let sr = Sw1d {
        h: hr,
        un: ru * n[0] + rv * n[1],
        ut: -ru * n[1] + rv * n[0],
    };
    let f = flux.eval(&sl, &sr, g);
    let mx = f.mom_n * n[0] - f.mom_t * n[1];
    let my = f.mom_n * n[1] + f.mom_t * n[0];
    let corr_l = 0.5 * g * (lh * lh - hl * hl);
    let corr_r = 0.5 * g * (rh * rh - hr * hr);
    EdgeFlux {
        mass: len * f.mass,
        mom_first: [len * (mx + corr_l * n[0]), len * (my + corr_l * n[1])],
        mom_second: [len * (mx + corr_r * n[0]), len * (my + corr_r * n[1])],
        rate: len * f.speed,
    }
}

/// Per-variable limiter constants of the reconstruction, lanes `[η, h, u, v]`: the
/// Venkatakrishnan K of each lane (0: Barth–Jespersen, always on the depth for positivity).
#[inline(always)]
fn limiter_lanes(limiter: Limiter) -> [f64; 4] {
    match limiter {
        Limiter::Venkatakrishnan => [VENKAT_K, 0.0, VENKAT_K, VENKAT_K],
        Limiter::BarthJespersen => [0.0; 4],
    }
}

/// Second-order reconstruction of cell `c`: least-squares gradients of η, h, u, v from the
/// neighbouring centroids, limited per variable (Venkatakrishnan on η, u, v; Barth–Jespersen
/// on h, or on all with [`Limiter::BarthJespersen`]); zero if the cell or a neighbour is
/// dry. Writes the values `[h, b, u, v]` at the three edge midpoints (h clipped at 0) and
/// the bed-slope source `Σ_e l_e g/2 h_e² n_e − g h |T| ∇η` (zero for a dry cell).
///
/// Limiter: the factor φ ≤ 1 keeps every edge value within the neighbours' range
/// [q_min, q_max]: Barth–Jespersen φ = min(1, min_e d1/d2_e), Venkatakrishnan (1995) its
/// smooth version f(d1, d2) = (d1² + ε² + 2 d1 d2)/(d1² + 2 d2² + d1 d2 + ε²) with
/// ε = K (q_max − q_min), where d2_e = ∇q·(x_e − x_c) and d1 = q_max − q (d2 > 0) or
/// q_min − q (d2 < 0). Both functions decrease in |d2| wherever they are below 1
/// (|d1| < 2|d2|; at or above 2 they are ≥ 1, no limiting), so the minimum over the edges is
/// reached at the largest positive and the most negative increment: two divisions per
/// variable at most. The code is branch-free over the four variables (lanes), so it
/// vectorises.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn reconstruct_cell(
    geom: &CellGeom,
    prim: &[Prim],
    c: usize,
    area: f64,
    dry: f64,
    g: f64,
    venkat_k: [f64; 4],
    side: &mut [SideValue; 3],
    src: &mut [f64; 2],
) -> ([f64; 4], [f64; 4]) {
    let p = prim[c];
    let pn = [
        prim[geom.nb[0] as usize],
        prim[geom.nb[1] as usize],
        prim[geom.nb[2] as usize],
    ];
    let wet = p[H] > dry;
    let mut gx = [0.0f64; 4];
    let mut gy = [0.0f64; 4];
    if wet && geom.lsq && pn[0][H] > dry && pn[1][H] > dry && pn[2][H] > dry {
        let w = &geom.w;
        let d = &geom.d;
        for v in 0..4 {
            let q = p[v];
            let dq = [pn[0][v] - q, pn[1][v] - q, pn[2][v] - q];
            let ux = w[0][0] * dq[0] + w[1][0] * dq[1] + w[2][0] * dq[2];
            let uy = w[0][1] * dq[0] + w[1][1] * dq[1] + w[2][1] * dq[2];
            let qmax = fmax(fmax(q, pn[0][v]), fmax(pn[1][v], pn[2][v]));
            let qmin = fmin(fmin(q, pn[0][v]), fmin(pn[1][v], pn[2][v]));
            let d20 = ux * d[0][0] + uy * d[0][1];
            let d21 = ux * d[1][0] + uy * d[1][1];
            let d22 = ux * d[2][0] + uy * d[2][1];
            let dpos = fmax(fmax(d20, d21), fmax(d22, 0.0));
            let dneg = fmin(fmin(d20, d21), fmin(d22, 0.0));
            let (d1p, d1n) = (qmax - q, qmin - q);
            let r = venkat_k[v] * (qmax - qmin);
            let eps2 = r * r;
            let venkat = venkat_k[v] > 0.0;
            // f(d1, d2) as num/den, for both extreme increments
            let num = |d1: f64, d2: f64| {
                if venkat {
                    d1 * d1 + eps2 + 2.0 * d1 * d2
                } else {
                    d1
                }
            };
            let den = |d1: f64, d2: f64| {
                if venkat {
                    d1 * d1 + 2.0 * d2 * d2 + d1 * d2 + eps2
                } else {
                    d2
                }
            };
            let lim_p = dpos > 1e-300 && d1p < 2.0 * dpos;
            let lim_n = dneg < -1e-300 && -d1n < -2.0 * dneg;
            let fp = num(d1p, dpos) / if lim_p { den(d1p, dpos) } else { 1.0 };
            let fn_ = num(d1n, dneg) / if lim_n { den(d1n, dneg) } else { 1.0 };
            let mut phi = 1.0;
            if lim_p {
                phi = fmin(phi, fp);
            }
            if lim_n {
                phi = fmin(phi, fn_);
            }
            let phi = fmax(phi, 0.0);
            gx[v] = phi * ux;
            gy[v] = phi * uy;
        }
    }
    let mut e = [[0.0; 4]; 3];
    for (e, d) in e.iter_mut().zip(&geom.d) {
        for v in 0..4 {
            e[v] = p[v] + (gx[v] * d[0] + gy[v] * d[1]);
        }
    }
    midpoint_sides_and_source(&geom.d, &e, &p, [gx[ETA], gy[ETA]], area, g, wet, side, src);
    (gx, gy)
}

/// The end of a reconstruction, from the limited values `e[k] = [η, h, u, v]` at the three
/// edge midpoints (offsets `dd` from the centroid): the side values `[h, b, u, v]` (h clipped
/// at 0) and the bed-slope source `Σ_e l_e g/2 h_e² n_e − g h |T| ∇η` (zero for a dry cell).
/// Shared by [`reconstruct_cell`] and its lane version.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn midpoint_sides_and_source(
    dd: &[[f64; 2]; 3],
    e: &[[f64; 4]; 3],
    p: &Prim,
    grad_eta: [f64; 2],
    area: f64,
    g: f64,
    wet: bool,
    side: &mut [SideValue; 3],
    src: &mut [f64; 2],
) {
    let mut s = [0.0; 2];
    for k in 0..3 {
        let he = e[k][H];
        let h = fmax(he, 0.0);
        side[k] = [h, e[k][ETA] - h, e[k][U], e[k][V]];
        let pe = 0.5 * g * he * he;
        // l_k n_k out of the cell: the anticlockwise edge vector node k → k+1, turned
        let (d1, d2) = (dd[(k + 1) % 3], dd[(k + 2) % 3]);
        let ex = 2.0 * (d1[0] - d2[0]);
        let ey = 2.0 * (d1[1] - d2[1]);
        s[0] += pe * ey;
        s[1] -= pe * ex;
    }
    *src = if wet {
        let a = area * g * p[H];
        [s[0] - a * grad_eta[0], s[1] - a * grad_eta[1]]
    } else {
        [0.0; 2]
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::MeshSource;

    /// The one-pass edge order is the stable sort of the interior edges by (larger cell,
    /// smaller cell) it replaces.
    #[test]
    fn edge_order_is_the_stable_sort_by_cell_pair() {
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 30, 6, 0.3)).unwrap();
        let mut want: Vec<usize> = (0..m.n_interior).collect();
        want.sort_by_key(|&e| {
            let [a, b] = m.edge_cells[e];
            (a.max(b), a.min(b))
        });
        assert_eq!(interior_edges_by_larger_cell(&m), want);
    }

    /// The edge units cover the interior edges once, in order, one per cell unit; each
    /// holds the edges whose larger cell is in its cell unit, up to the 7 edges its bounds
    /// were rounded by; one step gives the same state whatever the units.
    #[test]
    fn edge_units_follow_the_cell_units() {
        let src = MeshSource::rectangle(0.0, 0.0, 100.0, 20.0, 100, 20, 0.3);
        let (m, _) = Mesh::build(&crate::mesh_order::hilbert_order(&src)).unwrap();
        let n = m.n_cells();
        assert!(n > 4 * CELL_CHUNK, "{n} cells: several units");
        let (_, _, geom) = precompute_geometry(&m);
        let ni = m.n_interior;
        let units = edge_units_by_cell(&geom[..ni], 0, n, 8);
        assert_eq!(units.len(), n.div_ceil(CELL_CHUNK) + 1);
        assert_eq!((units[0], units[units.len() - 1]), (0, ni));
        let mut outside = 0;
        for k in 0..units.len() - 1 {
            assert!(units[k] <= units[k + 1] && units[k] % 8 == 0);
            let cells = k * CELL_CHUNK..((k + 1) * CELL_CHUNK).min(n);
            let here = (units[k]..units[k + 1])
                .filter(|&e| cells.contains(&(geom[e].cells[0].max(geom[e].cells[1]) as usize)))
                .count();
            outside += units[k + 1] - units[k] - here;
        }
        assert!(
            outside <= 7 * units.len(),
            "{outside} edges outside their unit"
        );
        // the boundary edges of unit k are those of its cells
        let bunits = edge_units_by_cell(&geom[ni..], ni, n, 1);
        assert_eq!(bunits.len(), units.len());
        assert_eq!((bunits[0], bunits[bunits.len() - 1]), (ni, m.n_edges()));
        for k in 0..bunits.len() - 1 {
            let cells = k * CELL_CHUNK..((k + 1) * CELL_CHUNK).min(n);
            assert!(
                (bunits[k]..bunits[k + 1]).all(|e| cells.contains(&(geom[e].cells[0] as usize)))
            );
        }
        // the units change no value: three steps of each scheme with the units give the
        // state of three steps with the whole edge range as one unit
        let state = SwState {
            h: (0..n).map(|c| 1.0 + 0.1 * (c % 7) as f64).collect(),
            hu: (0..n).map(|c| 0.01 * (c % 5) as f64).collect(),
            hv: vec![0.0; n],
        };
        for (order, stepping) in [
            (Order::First, Stepping::RungeKutta),
            (Order::Second, Stepping::RungeKutta),
            (Order::Second, Stepping::Hancock),
        ] {
            let opts = SchemeOptions {
                order,
                stepping,
                ..Default::default()
            };
            let run = |split: bool| {
                let statics = StaticFields {
                    bed: vec![0.0; n],
                    friction: Friction::None,
                };
                let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
                let mut s = ShallowWaterSolver::new(&m, statics, bcs, opts, state.clone());
                if !split {
                    s.edge_units = vec![0, ni];
                    s.boundary_units = vec![ni, m.n_edges()];
                }
                for _ in 0..3 {
                    s.step(f64::INFINITY).unwrap();
                }
                s.state
            };
            let (a, b) = (run(true), run(false));
            for (x, y) in [(&a.h, &b.h), (&a.hu, &b.hu), (&a.hv, &b.hv)] {
                assert!(
                    x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "{order:?} {stepping:?}"
                );
            }
        }
    }

    /// The four-lane HLL edge flux and rate of src/solver/shallow_water/edge4.rs give the
    /// scalar `hydrostatic_flux` records and rates bit for bit, on 64 000 random edges
    /// covering every wet/dry case (dry sides, beds that dry a side out, ±0 velocities,
    /// equal states, waves all one way).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lane_edge_passes_are_bitwise_the_scalar_ones() {
        if !detect_avx2() {
            eprintln!(
                "no AVX2 on this CPU: the four-lane kernels are never used, nothing to check"
            );
            return;
        }
        // SAFETY: AVX2 was detected above.
        let cases = unsafe { compare_lanes() };
        assert!(
            cases.iter().all(|&c| c > 1000),
            "every case exercised: {cases:?}"
        );
    }

    /// The reconstruction with the four variables on AVX lanes gives the scalar
    /// `reconstruct_cell` midpoint values, source and gradients bit for bit: a jittered mesh,
    /// 200 random fillings (dry cells, flat and equal values, smooth and rough data) and both
    /// limiters — 72 000 cells.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lane_reconstruction_is_bitwise_the_scalar_one() {
        if !detect_avx2() {
            eprintln!(
                "no AVX2 on this CPU: the four-lane kernels are never used, nothing to check"
            );
            return;
        }
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 30, 6, 0.3)).unwrap();
        let (geom, _, _) = precompute_geometry(&m);
        // SAFETY: AVX2 was detected above.
        let (limited, total) = unsafe { compare_reconstruction(&m, &geom) };
        assert_eq!(total, 72_000);
        assert!(
            limited > 5_000 && limited < total,
            "limiter active in {limited} of {total}"
        );
    }

    /// Compare the two reconstructions; (cells where a limiter factor < 1 acted, cells).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn compare_reconstruction(m: &Mesh, geom: &[CellGeom]) -> (usize, usize) {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (dry, g) = (1e-6, 9.81);
        let n = m.n_cells();
        let (mut limited, mut total) = (0, 0);
        for fill in 0..200 {
            let rough = fill % 2 == 0;
            let prim: Vec<Prim> = (0..n)
                .map(|c| {
                    let x = m.cell_centroid[c];
                    let k = rnd();
                    let h = if k < 0.1 {
                        0.0
                    } else if k < 0.15 {
                        1e-7
                    } else if rough {
                        rnd()
                    } else {
                        0.5 + 0.1 * (0.7 * x[0]).sin()
                    };
                    let b = if rough { 0.1 * rnd() } else { 0.0 };
                    let (u, v) = if rnd() < 0.2 {
                        (0.0, 0.0)
                    } else if rough {
                        (rnd() - 0.5, rnd() - 0.5)
                    } else {
                        ((0.3 * x[1]).cos(), 0.1)
                    };
                    [h + b, h, u, v]
                })
                .collect();
            let limiter = if fill % 4 < 2 {
                Limiter::Venkatakrishnan
            } else {
                Limiter::BarthJespersen
            };
            let k = limiter_lanes(limiter);
            for c in 0..n {
                let area = m.cell_area[c];
                let (mut s1, mut r1) = ([[0.0; 4]; 3], [0.0; 2]);
                let (mut s2, mut r2) = ([[0.0; 4]; 3], [0.0; 2]);
                let (gx1, gy1) =
                    reconstruct_cell(&geom[c], &prim, c, area, dry, g, k, &mut s1, &mut r1);
                let lanes = if limiter == Limiter::BarthJespersen {
                    edge4::reconstruct_cell_lanes::<false>
                } else {
                    edge4::reconstruct_cell_lanes::<true>
                };
                let (gx2, gy2) = lanes(
                    &geom[c],
                    &prim,
                    c,
                    area,
                    dry,
                    g,
                    F4::new(k),
                    &mut s2,
                    &mut r2,
                );
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(s1.as_flattened()),
                    bits(s2.as_flattened()),
                    "side values, cell {c}"
                );
                assert_eq!(bits(&r1), bits(&r2), "source, cell {c}");
                assert_eq!(bits(&gx1), bits(&gx2), "x-gradient, cell {c}");
                assert_eq!(bits(&gy1), bits(&gy2), "y-gradient, cell {c}");
                // did a limiter factor below 1 act? (the limited gradient differs from the
                // unlimited least-squares one on some variable)
                let gq = &geom[c];
                if prim[c][H] > dry && gq.lsq && gq.nb.iter().all(|&j| prim[j as usize][H] > dry) {
                    let ux: f64 = (0..3)
                        .map(|j| gq.w[j][0] * (prim[gq.nb[j] as usize][H] - prim[c][H]))
                        .sum();
                    if (ux - gx1[H]).abs() > 1e-12 * ux.abs() {
                        limited += 1;
                    }
                }
                total += 1;
            }
        }
        (limited, total)
    }

    /// Counts of lanes compared per case: [both dry, one dry, wet–wet, s_L ≥ 0, s_R ≤ 0].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn compare_lanes() -> [usize; 5] {
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let g = 9.81;
        let mut cases = [0usize; 5];
        for _ in 0..16_000 {
            let mut edges = [([0.0; 4], [0.0; 4], [0.0; 2], 0.0, 0.0); 4];
            for e in edges.iter_mut() {
                let side = |rnd: &mut dyn FnMut() -> f64| -> SideValue {
                    let k = rnd();
                    let h = if k < 0.25 {
                        0.0
                    } else if k < 0.35 {
                        1e-9 * rnd()
                    } else {
                        2.0 * rnd()
                    };
                    let b = if rnd() < 0.3 { 0.5 } else { rnd() };
                    let mut vel = || {
                        let k = rnd();
                        if k < 0.15 {
                            0.0
                        } else if k < 0.2 {
                            -0.0
                        } else {
                            8.0 * (rnd() - 0.5)
                        }
                    };
                    [h, b, vel(), vel()]
                };
                let l = side(&mut rnd);
                let r = if rnd() < 0.1 { l } else { side(&mut rnd) };
                let t = std::f64::consts::TAU * rnd();
                *e = (l, r, [t.cos(), t.sin()], 0.1 + rnd(), 0.01 + rnd());
            }
            let n0 = F4::new(std::array::from_fn(|k| edges[k].2[0]));
            let n1 = F4::new(std::array::from_fn(|k| edges[k].2[1]));
            let len = F4::new(std::array::from_fn(|k| edges[k].3));
            let area = F4::new(std::array::from_fn(|k| edges[k].4));
            let l = transpose4(std::array::from_fn(|k| &edges[k].0));
            let r = transpose4(std::array::from_fn(|k| &edges[k].1));
            let f = edge4::hydrostatic_hll4(g, n0, n1, len, l, r).map(F4::to_array);
            let rate = edge4::rate4(g, n0, n1, len, area, l, r).to_array();
            for (k, &(sl, sr, n, len, a)) in edges.iter().enumerate() {
                let want = hydrostatic_flux(NumericalFlux::Hll, g, n, len, sl, sr);
                let got = [f[0][k], f[1][k], f[2][k], f[3][k], f[4][k], f[5][k]];
                let want_v = [
                    want.mass,
                    want.mom_first[0],
                    want.mom_first[1],
                    want.mom_second[0],
                    want.mom_second[1],
                    want.rate,
                ];
                for (i, (x, y)) in got.iter().zip(&want_v).enumerate() {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "field {i} of edge {sl:?} | {sr:?} n {n:?}: {x:e} != {y:e}"
                    );
                }
                // the rate pass: the same bstar, h*, u_n, then 3 l s / a
                let bstar = fmax(sl[1], sr[1]);
                let hl = fmax(sl[0] + sl[1] - bstar, 0.0);
                let hr = fmax(sr[0] + sr[1] - bstar, 0.0);
                let unl = sl[2] * n[0] + sl[3] * n[1];
                let unr = sr[2] * n[0] + sr[3] * n[1];
                let want_rate =
                    3.0 * (len * signal_speed(NumericalFlux::Hll, hl, unl, hr, unr, g)) / a;
                assert_eq!(
                    rate[k].to_bits(),
                    want_rate.to_bits(),
                    "rate of {sl:?} | {sr:?}"
                );
                let c = if hl <= 0.0 && hr <= 0.0 {
                    0
                } else if hl <= 0.0 || hr <= 0.0 {
                    1
                } else {
                    2
                };
                cases[c] += 1;
                let s = crate::flux::wave_speeds(
                    &Sw1d {
                        h: hl,
                        un: unl,
                        ut: 0.0,
                    },
                    &Sw1d {
                        h: hr,
                        un: unr,
                        ut: 0.0,
                    },
                    g,
                );
                if c > 0 && s.0 >= 0.0 {
                    cases[3] += 1;
                }
                if c > 0 && s.1 <= 0.0 {
                    cases[4] += 1;
                }
            }
        }
        cases
    }

    /// The AVX2 lane kernels and their AVX-512 copies (where the CPU has them) against the
    /// baseline copies of the same source, as a CPU without AVX2 runs them: a dam break over
    /// a bumpy bed that wets and dries, at orders 1 and 2, both steppings and both limiters,
    /// 60 steps each; every depth and discharge bitwise the same.
    #[test]
    fn lane_kernels_are_bitwise_the_baseline_ones() {
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 40, 8, 0.3)).unwrap();
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n)
            .map(|c| {
                let p = m.cell_centroid[c];
                0.3 * (p[0] * 1.3).sin().abs() + 0.05 * p[1]
            })
            .collect();
        let run = |opts: SchemeOptions, avx2: bool, avx512: bool| {
            let mut st = SwState::zeros(n);
            for c in 0..n {
                let x = m.cell_centroid[c][0];
                st.h[c] = ((if x < 4.0 { 1.0 } else { 0.35 }) - bed[c]).max(0.0);
            }
            let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
            let mut s = ShallowWaterSolver::new(
                &m,
                StaticFields {
                    bed: bed.clone(),
                    friction: Friction::None,
                },
                bcs,
                opts,
                st,
            );
            s.avx2 = avx2 && detect_avx2();
            s.avx512 = avx512 && s.avx2 && detect_avx512();
            for _ in 0..60 {
                s.step(1.0).unwrap();
            }
            let st = &s.state;
            [&st.h, &st.hu, &st.hv].map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        };
        for order in [Order::First, Order::Second] {
            for stepping in [Stepping::RungeKutta, Stepping::Hancock] {
                for limiter in [Limiter::Venkatakrishnan, Limiter::BarthJespersen] {
                    let opts = SchemeOptions {
                        order,
                        stepping,
                        limiter,
                        parallel: false,
                        ..Default::default()
                    };
                    let baseline = run(opts, false, false);
                    assert!(
                        run(opts, true, false) == baseline,
                        "{order:?} {stepping:?} {limiter:?}: the AVX2 kernels differ"
                    );
                    assert!(
                        run(opts, true, true) == baseline,
                        "{order:?} {stepping:?} {limiter:?}: the AVX-512 copies differ"
                    );
                }
            }
        }
        if !detect_avx512() {
            eprintln!("no AVX-512 on this CPU: only the AVX2 kernels were compared");
        }
    }

    /// Exactly flat lake at rest (dyadic bed, level 0.5; wet and dry cells): the Hancock
    /// predictor changes no midpoint value and no source, bit for bit; the time derivatives
    /// are zero.
    #[test]
    fn predictor_keeps_the_lake_at_rest_bitwise() {
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 2.0, 30, 6, 0.3)).unwrap();
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n)
            .map(|c| {
                let p = m.cell_centroid[c];
                ((0.6 * (p[0] * 1.3).sin().abs() + 0.05 * p[1]) * 1024.0).round() / 1024.0
            })
            .collect();
        let mut st = SwState::zeros(n);
        for c in 0..n {
            st.h[c] = (0.5 - bed[c]).max(0.0);
        }
        let wet = st.h.iter().filter(|&&h| h > 0.0).count();
        assert!(wet > n / 5 && wet < n);
        let opts = SchemeOptions {
            stepping: Stepping::Hancock,
            parallel: false,
            ..Default::default()
        };
        let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
        let mut s = ShallowWaterSolver::new(
            &m,
            StaticFields {
                bed,
                friction: Friction::None,
            },
            bcs,
            opts,
            st,
        );
        s.reconstruct();
        // the time derivatives vanish (sb = −g|T|(∇η − ∇h) need not: it multiplies Δh = 0)
        assert!(s.pred.iter().all(|p| p[..3].iter().all(|&x| x == 0.0)));
        let (side, src) = (s.side.clone(), s.src.clone());
        s.predict(0.37);
        for c in 0..n {
            for k in 0..3 {
                for v in 0..4 {
                    assert_eq!(
                        s.side[c][k][v].to_bits(),
                        side[c][k][v].to_bits(),
                        "cell {c}"
                    );
                }
            }
            assert_eq!(s.src[c][0].to_bits(), src[c][0].to_bits());
            assert_eq!(s.src[c][1].to_bits(), src[c][1].to_bits());
        }
        assert_eq!(s.predictor_fallbacks, 0);
    }

    /// The source change of the predictor equals the source recomputed from the predicted
    /// depths (Σ_e l_e g/2 h_e² n_e − g h |T| ∇η with h_e + Δh and h + Δh) to round-off, on
    /// a wet cell with nonzero gradients.
    #[test]
    fn predicted_source_matches_recomputed_source() {
        let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 4.0, 4.0, 8, 8, 0.25)).unwrap();
        let n = m.n_cells();
        let bed: Vec<f64> = (0..n)
            .map(|c| {
                let p = m.cell_centroid[c];
                0.1 * p[0] + 0.05 * (p[1] * 1.7).sin()
            })
            .collect();
        let mut st = SwState::zeros(n);
        for c in 0..n {
            let p = m.cell_centroid[c];
            st.h[c] = 1.0 + 0.1 * p[1] - bed[c] + 0.02 * p[0];
            st.hu[c] = st.h[c] * (0.3 + 0.05 * p[0]);
            st.hv[c] = st.h[c] * (-0.2 + 0.04 * p[1]);
        }
        let opts = SchemeOptions {
            stepping: Stepping::Hancock,
            parallel: false,
            ..Default::default()
        };
        let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
        let mut s = ShallowWaterSolver::new(
            &m,
            StaticFields {
                bed,
                friction: Friction::None,
            },
            bcs,
            opts,
            st,
        );
        s.reconstruct();
        let (side0, pred) = (s.side.clone(), s.pred.clone());
        let dt = 0.01;
        s.predict(dt);
        let mut checked = 0;
        for c in 0..n {
            let geom = &s.cell_geom[c];
            if !geom.lsq || pred[c][0] == 0.0 {
                continue;
            }
            let dh = 0.5 * dt * pred[c][0];
            // ∇η − ∇h from sb = −g |T| (∇η − ∇h); ∇η from the unpredicted source
            let ga = s.opts.g * m.cell_area[c];
            let gb = [-pred[c][3] / ga, -pred[c][4] / ga];
            let dd = &geom.d;
            let mut sum = [0.0; 2];
            let mut sum0 = [0.0; 2];
            for k in 0..3 {
                let (d1, d2) = (dd[(k + 1) % 3], dd[(k + 2) % 3]);
                let (ex, ey) = (2.0 * (d1[0] - d2[0]), 2.0 * (d1[1] - d2[1]));
                let he = side0[c][k][H_SIDE];
                let pe0 = 0.5 * s.opts.g * he * he;
                let pe = 0.5 * s.opts.g * (he + dh) * (he + dh);
                sum0[0] += pe0 * ey;
                sum0[1] -= pe0 * ex;
                sum[0] += pe * ey;
                sum[1] -= pe * ex;
            }
            // unpredicted source = sum0 − g h |T| ∇η  →  g |T| ∇η = (sum0 − src0)/h
            let h = s.prim[c][H];
            let src0 = [s.src[c][0] - dh * pred[c][3], s.src[c][1] - dh * pred[c][4]];
            let geta = [(sum0[0] - src0[0]) / h, (sum0[1] - src0[1]) / h];
            let want = [sum[0] - (h + dh) * geta[0], sum[1] - (h + dh) * geta[1]];
            let scale = sum0[0].abs() + sum0[1].abs() + 1.0;
            for a in 0..2 {
                assert!(
                    (s.src[c][a] - want[a]).abs() < 1e-12 * scale,
                    "cell {c}: {} vs {} (∇b {gb:?})",
                    s.src[c][a],
                    want[a]
                );
            }
            checked += 1;
        }
        assert!(checked > n / 2, "{checked} of {n} cells checked");
    }

    /// The fused update's positivity pass: round-off negative depths are clipped and their
    /// volume booked as the chunked sum (per [`POSITIVITY_CHUNK`] cells, then over chunks)
    /// bit for bit, the first bad cell is the lowest-numbered one, serially and on 2 and 3
    /// threads.
    #[test]
    fn update_clips_and_rejects_as_the_chunked_reference() {
        let (m, _) =
            Mesh::build(&MeshSource::rectangle(0.0, 0.0, 10.0, 10.0, 50, 50, 0.0)).unwrap();
        let n = m.n_cells();
        assert!(n > 2 * POSITIVITY_CHUNK, "{n} cells");
        let dt = 0.25;
        // q = q0 + dt r: round-off negatives on every 7th cell, a tiny depth elsewhere
        let q0h: Vec<f64> = (0..n).map(|c| 1e-3 * (1.0 + (c % 5) as f64)).collect();
        let r: Vec<f64> = (0..n)
            .map(|c| {
                let target = if c % 7 == 0 {
                    -1e-15 * (1 + c % 11) as f64
                } else {
                    1e-4
                };
                (target - q0h[c]) / dt
            })
            .collect();
        // the reference: the former check_and_clean on the same values
        let mut want = 0.0;
        for (k, chunk) in (0..n)
            .collect::<Vec<_>>()
            .chunks(POSITIVITY_CHUNK)
            .enumerate()
        {
            let mut s = 0.0;
            for &c in chunk {
                let h = q0h[c] + dt * r[c];
                assert_eq!(k, c / POSITIVITY_CHUNK);
                if h < 0.0 {
                    s -= h * m.cell_area[c];
                }
            }
            want += s;
        }
        assert!(want > 0.0);
        for (threads, bad) in [
            (1, None),
            (2, None),
            (3, None),
            (1, Some([2500, 77])),
            (2, Some([2500, 77])),
            (3, Some([2500, 77])),
        ] {
            let opts = SchemeOptions {
                order: Order::First,
                parallel: threads > 1,
                ..Default::default()
            };
            let bcs = vec![BoundaryCondition::Wall; m.boundary_tags.len()];
            let statics = StaticFields {
                bed: vec![0.0; n],
                friction: Friction::None,
            };
            let mut s = ShallowWaterSolver::new(&m, statics, bcs, opts, SwState::zeros(n));
            s.q0.h.copy_from_slice(&q0h);
            s.res1.h.copy_from_slice(&r);
            if let Some(cells) = bad {
                for c in cells {
                    s.res1.h[c] = -1.0; // far below round-off
                }
            }
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let out = pool.install(|| {
                s.with_team(|s, team| s.phase_update::<UPDATE_EULER>(team, dt, true, false))
            });
            match bad {
                None => {
                    assert_eq!(out, Ok(()));
                    assert_eq!(
                        s.clipped_volume.to_bits(),
                        want.to_bits(),
                        "{threads} threads"
                    );
                    assert!(s.state.h.iter().all(|&h| h >= 0.0));
                }
                Some(_) => {
                    assert_eq!(out, Err(77), "{threads} threads");
                    assert_eq!(s.clipped_volume, 0.0);
                }
            }
            assert!(
                s.clip.iter().all(|&x| x.to_bits() == 0),
                "clip scratch reset"
            );
        }
    }
}
