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
//! Time integration: forward Euler (first order) or SSP-RK2 (Heun; second order).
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
//! Parallelism: the edge loop writes one record per edge and the cell loop gathers its three
//! edges in a fixed order, so the serial and the rayon paths give **bitwise identical** results.

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::boundary::{inflow_ghost_depth, BoundaryCondition};
use crate::flux::{NumericalFlux, Sw1d};
use crate::mesh::Mesh;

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

/// K of the Venkatakrishnan limiter, relative to the local range of the variable.
pub const VENKAT_K: f64 = 0.3;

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
    /// depth below which a cell is dry: its velocity is zero (m)
    pub dry_depth: f64,
    /// gravity (m/s²)
    pub g: f64,
    /// use rayon for the loops
    pub parallel: bool,
}

impl Default for SchemeOptions {
    fn default() -> Self {
        Self {
            flux: NumericalFlux::Hll,
            order: Order::Second,
            cfl: 0.9,
            limiter: Limiter::Venkatakrishnan,
            dry_depth: 1e-6,
            g: 9.81,
            parallel: true,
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

/// The named phases of one step, timed separately.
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

/// Wall time spent per phase.
#[derive(Debug, Clone, Default)]
pub struct PhaseTimers {
    /// durations indexed like [`PHASES`]
    pub total: [Duration; 6],
}

impl PhaseTimers {
    fn add(&mut self, p: Phase, since: Instant) -> Instant {
        let now = Instant::now();
        self.total[p as usize] += now - since;
        now
    }
}

/// Per-edge record written by the edge loop (each flux computed once).
#[derive(Debug, Clone, Copy, Default)]
struct EdgeFlux {
    mass: f64,
    mx: f64,
    my: f64,
    /// hydrostatic pressure correction g/2 (h² − h*²) of the first and second cell
    corr_l: f64,
    corr_r: f64,
    speed: f64,
}

/// Limited cell gradients of η, h, u, v (zero in first order and at the shoreline).
#[derive(Debug, Clone, Copy, Default)]
struct CellGrad {
    eta: [f64; 2],
    h: [f64; 2],
    u: [f64; 2],
    v: [f64; 2],
}

/// Primitive cell values used by the reconstruction.
#[derive(Debug, Clone, Copy, Default)]
struct Prim {
    h: f64,
    eta: f64,
    u: f64,
    v: f64,
}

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
    // work arrays
    prim: Vec<Prim>,
    grad: Vec<CellGrad>,
    edge: Vec<EdgeFlux>,
    res: SwState,
    res1: SwState,
    flux1: Vec<f64>,
    q0: SwState,
    tag_length: Vec<f64>,
    stage_flux: Vec<f64>,
    step_flux: Vec<f64>,
    cell_rate: Vec<f64>,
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
        let n = mesh.n_cells();
        let nt = mesh.boundary_tags.len();
        let mut tag_length = vec![0.0; nt];
        for e in mesh.n_interior..mesh.n_edges() {
            tag_length[mesh.boundary_tag_of(e)] += mesh.edge_length[e];
        }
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
            prim: vec![Prim::default(); n],
            grad: vec![CellGrad::default(); n],
            edge: vec![EdgeFlux::default(); mesh.n_edges()],
            tag_length,
            stage_flux: vec![0.0; nt],
            step_flux: vec![0.0; nt],
            cell_rate: vec![0.0; n],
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

    /// Advance one step of at most `dt_max` (s). Returns the dt taken.
    pub fn step(&mut self, dt_max: f64) -> Result<f64, StepError> {
        self.q0.h.copy_from_slice(&self.state.h);
        self.q0.hu.copy_from_slice(&self.state.hu);
        self.q0.hv.copy_from_slice(&self.state.hv);
        // stage 1 residual at q0, and the stable dt
        self.residual(self.time);
        let mut dt = (self.opts.cfl / self.max_rate()).min(dt_max);
        if !(dt > 0.0) {
            dt = dt_max;
        }
        std::mem::swap(&mut self.res, &mut self.res1);
        self.flux1.copy_from_slice(&self.stage_flux);
        let mut rejections = 0u32;
        loop {
            match self.try_step(dt) {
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
                    self.state.h.copy_from_slice(&self.q0.h);
                    self.state.hu.copy_from_slice(&self.q0.hu);
                    self.state.hv.copy_from_slice(&self.q0.hv);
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
    fn try_step(&mut self, dt: f64) -> Result<(), usize> {
        let par = self.opts.parallel;
        // stage 1: q1 = q0 + dt R(q0)   (R(q0) is kept in res1 across retries)
        let t = Instant::now();
        axpy(&mut self.state, &self.q0, &self.res1, dt, par);
        self.step_flux.copy_from_slice(&self.flux1);
        self.timers.add(Phase::Sources, t);
        if self.opts.order == Order::Second {
            self.check_and_clean()?;
            self.residual(self.time + dt);
            let t = Instant::now();
            // q = (q0 + q1 + dt R(q1)) / 2
            heun_finish(&mut self.state, &self.q0, &self.res, dt, par);
            for (s, f) in self.step_flux.iter_mut().zip(&self.stage_flux) {
                *s = 0.5 * (*s + *f);
            }
            self.timers.add(Phase::Sources, t);
        }
        let t = Instant::now();
        self.apply_friction(dt);
        self.timers.add(Phase::Friction, t);
        self.check_and_clean()
    }

    fn max_rate(&mut self) -> f64 {
        let m = self.mesh;
        let edge = &self.edge;
        let f = |c: usize| {
            let mut r: f64 = 0.0;
            for &e in &m.cell_edges[c] {
                let e = e as usize;
                r = r.max(m.edge_length[e] * edge[e].speed);
            }
            3.0 * r / m.cell_area[c]
        };
        if self.opts.parallel {
            self.cell_rate
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, r)| *r = f(c));
        } else {
            self.cell_rate
                .iter_mut()
                .enumerate()
                .for_each(|(c, r)| *r = f(c));
        }
        self.cell_rate.iter().cloned().fold(0.0, f64::max)
    }

    /// Positivity: depths negative beyond round-off reject the step; round-off negatives
    /// are set to 0 (volume booked in `clipped_volume`); dry cells lose their velocity.
    fn check_and_clean(&mut self) -> Result<(), usize> {
        let t = Instant::now();
        let dry = self.opts.dry_depth;
        let n = self.state.len();
        let mut bad = None;
        let mut clipped = 0.0;
        for i in 0..n {
            let (h, hu, hv) = (self.state.h[i], self.state.hu[i], self.state.hv[i]);
            if !(h.is_finite() && hu.is_finite() && hv.is_finite()) {
                bad = Some(i);
                break;
            }
            if h < 0.0 {
                // round-off relative to the depths around
                let scale = self.q0.h[i].max(1e-3);
                if h < -1e-10 * scale {
                    bad = Some(i);
                    break;
                }
                clipped -= h * self.mesh.cell_area[i];
                self.state.h[i] = 0.0;
            }
            if self.state.h[i] <= dry {
                self.state.hu[i] = 0.0;
                self.state.hv[i] = 0.0;
            }
        }
        self.timers.add(Phase::Positivity, t);
        if let Some(c) = bad {
            return Err(c);
        }
        self.clipped_volume += clipped;
        Ok(())
    }

    fn apply_friction(&mut self, dt: f64) {
        let Friction::Manning(n) = &self.statics.friction else {
            return;
        };
        let (g, dry) = (self.opts.g, self.opts.dry_depth);
        let st = &mut self.state;
        let f = |((h, hu), (hv, n)): ((&f64, &mut f64), (&mut f64, &f64))| {
            if *h > dry {
                let speed = (*hu * *hu + *hv * *hv).sqrt() / h;
                let k = 1.0 + dt * g * n * n * speed / h.powf(4.0 / 3.0);
                *hu /= k;
                *hv /= k;
            }
        };
        if self.opts.parallel {
            st.h.par_iter()
                .zip(st.hu.par_iter_mut())
                .zip(st.hv.par_iter_mut().zip(n.par_iter()))
                .for_each(f);
        } else {
            st.h.iter()
                .zip(st.hu.iter_mut())
                .zip(st.hv.iter_mut().zip(n.iter()))
                .for_each(f);
        }
    }

    /// Compute the residual R(state) into `self.res` (dq/dt per cell) and the boundary
    /// fluxes per tag into `stage_flux` (m³/s, positive into the domain).
    fn residual(&mut self, time: f64) {
        let t = Instant::now();
        self.reconstruct();
        let t = self.timers.add(Phase::Reconstruct, t);
        self.edge_fluxes();
        let t = self.timers.add(Phase::EdgeFluxes, t);
        self.boundary_fluxes(time);
        let t = self.timers.add(Phase::Boundaries, t);
        self.gather();
        self.timers.add(Phase::Sources, t);
    }

    fn reconstruct(&mut self) {
        let (dry, par) = (self.opts.dry_depth, self.opts.parallel);
        let st = &self.state;
        let bed = &self.statics.bed;
        let fp = |(i, p): (usize, &mut Prim)| {
            let h = st.h[i];
            let (u, v) = if h > dry {
                (st.hu[i] / h, st.hv[i] / h)
            } else {
                (0.0, 0.0)
            };
            *p = Prim {
                h,
                eta: h + bed[i],
                u,
                v,
            };
        };
        if par {
            self.prim.par_iter_mut().enumerate().for_each(fp);
        } else {
            self.prim.iter_mut().enumerate().for_each(fp);
        }
        if self.opts.order == Order::First {
            return;
        }
        let m = self.mesh;
        let prim = &self.prim;
        let limiter = self.opts.limiter;
        let fg = |(c, g): (usize, &mut CellGrad)| *g = limited_gradient(m, prim, c, dry, limiter);
        if par {
            self.grad.par_iter_mut().enumerate().for_each(fg);
        } else {
            self.grad.iter_mut().enumerate().for_each(fg);
        }
    }

    fn edge_fluxes(&mut self) {
        let m = self.mesh;
        let (prim, grad, bed) = (&self.prim, &self.grad, &self.statics.bed);
        let second = self.opts.order == Order::Second;
        let (g, flux) = (self.opts.g, self.opts.flux);
        let f = |(e, out): (usize, &mut EdgeFlux)| {
            let [a, b] = m.edge_cells[e];
            let (a, b) = (a as usize, b as usize);
            let mid = m.edge_midpoint[e];
            let l = edge_value(m, prim, grad, bed, a, mid, second);
            let r = edge_value(m, prim, grad, bed, b, mid, second);
            *out = hydrostatic_flux(flux, g, m.edge_normal[e], l, r);
        };
        let ni = m.n_interior;
        if self.opts.parallel {
            self.edge[..ni].par_iter_mut().enumerate().for_each(f);
        } else {
            self.edge[..ni].iter_mut().enumerate().for_each(f);
        }
    }

    fn boundary_fluxes(&mut self, time: f64) {
        let m = self.mesh;
        let (prim, grad, bed) = (&self.prim, &self.grad, &self.statics.bed);
        let second = self.opts.order == Order::Second;
        let (g, flux) = (self.opts.g, self.opts.flux);
        // per-tag prescribed values at this time
        for s in self.stage_flux.iter_mut() {
            *s = 0.0;
        }
        for e in m.n_interior..m.n_edges() {
            let tag = m.boundary_tag_of(e);
            let c = m.edge_cells[e][0] as usize;
            let mid = m.edge_midpoint[e];
            let inside = edge_value(m, prim, grad, bed, c, mid, second);
            let n = m.edge_normal[e];
            let un = inside.u * n[0] + inside.v * n[1];
            let ut = -inside.u * n[1] + inside.v * n[0];
            let sin = Sw1d {
                h: inside.h,
                un,
                ut,
            };
            let ghost = match &self.boundaries[tag] {
                BoundaryCondition::Wall => Sw1d {
                    h: inside.h,
                    un: -un,
                    ut,
                },
                BoundaryCondition::Open => sin,
                BoundaryCondition::Stage(series) => Sw1d {
                    h: (series.at(time) - inside.b).max(0.0),
                    un,
                    ut,
                },
                BoundaryCondition::Inflow(series) => {
                    let q = series.at(time) / self.tag_length[tag];
                    if q > 0.0 {
                        let hb = inflow_ghost_depth(q, inside.h, un, g);
                        Sw1d {
                            h: hb,
                            un: -q / hb,
                            ut: 0.0,
                        }
                    } else {
                        Sw1d {
                            h: inside.h,
                            un: -un,
                            ut,
                        }
                    }
                }
            };
            let fl = flux.eval(&sin, &ghost, g);
            self.edge[e] = EdgeFlux {
                mass: fl.mass,
                mx: fl.mom_n * n[0] - fl.mom_t * n[1],
                my: fl.mom_n * n[1] + fl.mom_t * n[0],
                corr_l: 0.0,
                corr_r: 0.0,
                speed: fl.speed,
            };
            self.stage_flux[tag] -= fl.mass * m.edge_length[e];
        }
    }

    fn gather(&mut self) {
        let m = self.mesh;
        let (edge, prim, grad) = (&self.edge, &self.prim, &self.grad);
        let second = self.opts.order == Order::Second;
        let g = self.opts.g;
        let dry = self.opts.dry_depth;
        let f = |c: usize| -> [f64; 3] {
            let mut r = [0.0; 3];
            let cen = m.cell_centroid[c];
            let gr = &grad[c];
            for &e in &m.cell_edges[c] {
                let e = e as usize;
                let ef = &edge[e];
                let n = m.edge_normal[e];
                let l = m.edge_length[e];
                if m.edge_cells[e][0] as usize == c {
                    r[0] -= l * ef.mass;
                    r[1] -= l * (ef.mx + ef.corr_l * n[0]);
                    r[2] -= l * (ef.my + ef.corr_l * n[1]);
                } else {
                    r[0] += l * ef.mass;
                    r[1] += l * (ef.mx + ef.corr_r * n[0]);
                    r[2] += l * (ef.my + ef.corr_r * n[1]);
                }
                if second && prim[c].h > dry {
                    // Σ_e l_e g/2 h_{c,e}² n_out
                    let d = [
                        m.edge_midpoint[e][0] - cen[0],
                        m.edge_midpoint[e][1] - cen[1],
                    ];
                    let he = prim[c].h + gr.h[0] * d[0] + gr.h[1] * d[1];
                    let s = m.normal_sign(c, e) * l * 0.5 * g * he * he;
                    r[1] += s * n[0];
                    r[2] += s * n[1];
                }
            }
            let inv = 1.0 / m.cell_area[c];
            if second && prim[c].h > dry {
                let a = m.cell_area[c] * g * prim[c].h;
                r[1] -= a * gr.eta[0];
                r[2] -= a * gr.eta[1];
            }
            [r[0] * inv, r[1] * inv, r[2] * inv]
        };
        let res = &mut self.res;
        if self.opts.parallel {
            res.h
                .par_iter_mut()
                .zip(res.hu.par_iter_mut())
                .zip(res.hv.par_iter_mut())
                .enumerate()
                .for_each(|(c, ((a, b), d))| {
                    let r = f(c);
                    (*a, *b, *d) = (r[0], r[1], r[2]);
                });
        } else {
            for c in 0..m.n_cells() {
                let r = f(c);
                (res.h[c], res.hu[c], res.hv[c]) = (r[0], r[1], r[2]);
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

/// state = q0 + dt r
fn axpy(state: &mut SwState, q0: &SwState, r: &SwState, dt: f64, par: bool) {
    let go = |s: &mut [f64], a: &[f64], b: &[f64]| {
        if par {
            s.par_iter_mut()
                .zip(a.par_iter().zip(b.par_iter()))
                .for_each(|(s, (a, b))| *s = a + dt * b);
        } else {
            s.iter_mut()
                .zip(a.iter().zip(b.iter()))
                .for_each(|(s, (a, b))| *s = a + dt * b);
        }
    };
    go(&mut state.h, &q0.h, &r.h);
    go(&mut state.hu, &q0.hu, &r.hu);
    go(&mut state.hv, &q0.hv, &r.hv);
}

/// state = (q0 + state + dt r) / 2
fn heun_finish(state: &mut SwState, q0: &SwState, r: &SwState, dt: f64, par: bool) {
    let go = |s: &mut [f64], a: &[f64], b: &[f64]| {
        if par {
            s.par_iter_mut()
                .zip(a.par_iter().zip(b.par_iter()))
                .for_each(|(s, (a, b))| *s = 0.5 * (a + *s + dt * b));
        } else {
            s.iter_mut()
                .zip(a.iter().zip(b.iter()))
                .for_each(|(s, (a, b))| *s = 0.5 * (a + *s + dt * b));
        }
    };
    go(&mut state.h, &q0.h, &r.h);
    go(&mut state.hu, &q0.hu, &r.hu);
    go(&mut state.hv, &q0.hv, &r.hv);
}

/// Reconstructed values of one cell at an edge midpoint.
#[derive(Debug, Clone, Copy)]
struct EdgeValue {
    h: f64,
    b: f64,
    u: f64,
    v: f64,
}

#[inline(always)]
fn edge_value(
    m: &Mesh,
    prim: &[Prim],
    grad: &[CellGrad],
    bed: &[f64],
    c: usize,
    mid: [f64; 2],
    second: bool,
) -> EdgeValue {
    let p = prim[c];
    if !second {
        return EdgeValue {
            h: p.h,
            b: bed[c],
            u: p.u,
            v: p.v,
        };
    }
    let g = &grad[c];
    let cen = m.cell_centroid[c];
    let d = [mid[0] - cen[0], mid[1] - cen[1]];
    let dot = |a: [f64; 2]| a[0] * d[0] + a[1] * d[1];
    let h = (p.h + dot(g.h)).max(0.0);
    let eta = p.eta + dot(g.eta);
    EdgeValue {
        h,
        b: eta - h,
        u: p.u + dot(g.u),
        v: p.v + dot(g.v),
    }
}

/// Hydrostatic reconstruction + numerical flux at an interior edge.
#[inline(always)]
fn hydrostatic_flux(
    flux: NumericalFlux,
    g: f64,
    n: [f64; 2],
    l: EdgeValue,
    r: EdgeValue,
) -> EdgeFlux {
    let bstar = l.b.max(r.b);
    let hl = (l.h + l.b - bstar).max(0.0);
    let hr = (r.h + r.b - bstar).max(0.0);
    let sl = Sw1d {
        h: hl,
        un: l.u * n[0] + l.v * n[1],
        ut: -l.u * n[1] + l.v * n[0],
    };
    let sr = Sw1d {
        h: hr,
        un: r.u * n[0] + r.v * n[1],
        ut: -r.u * n[1] + r.v * n[0],
    };
    let f = flux.eval(&sl, &sr, g);
    EdgeFlux {
        mass: f.mass,
        mx: f.mom_n * n[0] - f.mom_t * n[1],
        my: f.mom_n * n[1] + f.mom_t * n[0],
        corr_l: 0.5 * g * (l.h * l.h - hl * hl),
        corr_r: 0.5 * g * (r.h * r.h - hr * hr),
        speed: f.speed,
    }
}

/// Least-squares gradient of η, h, u, v from the neighbouring centroids, Barth–Jespersen
/// limited per variable; zero if the cell or any neighbour is dry.
fn limited_gradient(m: &Mesh, prim: &[Prim], c: usize, dry: f64, limiter: Limiter) -> CellGrad {
    let pc = prim[c];
    if pc.h <= dry {
        return CellGrad::default();
    }
    let cen = m.cell_centroid[c];
    let mut nb = [(0usize, [0.0f64; 2]); 3];
    let mut k = 0;
    for &e in &m.cell_edges[c] {
        if let Some(j) = m.neighbour(c, e as usize) {
            if prim[j].h <= dry {
                return CellGrad::default();
            }
            let cj = m.cell_centroid[j];
            nb[k] = (j, [cj[0] - cen[0], cj[1] - cen[1]]);
            k += 1;
        }
    }
    if k < 2 {
        return CellGrad::default();
    }
    let nb = &nb[..k];
    let (mut a11, mut a12, mut a22) = (0.0, 0.0, 0.0);
    for (_, d) in nb {
        a11 += d[0] * d[0];
        a12 += d[0] * d[1];
        a22 += d[1] * d[1];
    }
    let det = a11 * a22 - a12 * a12;
    if !(det > 1e-12 * (a11 + a22) * (a11 + a22)) {
        return CellGrad::default();
    }
    let get = |p: &Prim, k: usize| match k {
        0 => p.eta,
        1 => p.h,
        2 => p.u,
        _ => p.v,
    };
    let mut out = [[0.0; 2]; 4];
    for (var, o) in out.iter_mut().enumerate() {
        let q = get(&pc, var);
        let (mut b1, mut b2) = (0.0, 0.0);
        let (mut qmin, mut qmax) = (q, q);
        for (j, d) in nb {
            let dq = get(&prim[*j], var) - q;
            b1 += d[0] * dq;
            b2 += d[1] * dq;
            qmin = qmin.min(q + dq);
            qmax = qmax.max(q + dq);
        }
        let gx = (a22 * b1 - a12 * b2) / det;
        let gy = (a11 * b2 - a12 * b1) / det;
        // limiter factor from the edge midpoints
        let eps2 = match limiter {
            Limiter::BarthJespersen => 0.0,
            Limiter::Venkatakrishnan => {
                let r = VENKAT_K * (qmax - qmin);
                r * r
            }
        };
        let mut phi: f64 = 1.0;
        for &e in &m.cell_edges[c] {
            let mid = m.edge_midpoint[e as usize];
            let d2 = gx * (mid[0] - cen[0]) + gy * (mid[1] - cen[1]);
            let d1 = if d2 > 1e-300 {
                qmax - q
            } else if d2 < -1e-300 {
                qmin - q
            } else {
                continue;
            };
            // d1/d2 ≥ 2 leaves both limiters at 1: skip the division (the common, smooth case)
            if d1.abs() >= 2.0 * d2.abs() {
                continue;
            }
            let f = if eps2 > 0.0 && var != 1 {
                // Venkatakrishnan (1995): a smooth version of min(1, d1/d2)
                (d1 * d1 + eps2 + 2.0 * d1 * d2) / (d1 * d1 + 2.0 * d2 * d2 + d1 * d2 + eps2)
            } else {
                // Barth–Jespersen: min(1, d1/d2); for the depth always (positivity)
                d1 / d2
            };
            phi = phi.min(f);
        }
        let phi = phi.clamp(0.0, 1.0);
        *o = [phi * gx, phi * gy];
    }
    CellGrad {
        eta: out[0],
        h: out[1],
        u: out[2],
        v: out[3],
    }
}
