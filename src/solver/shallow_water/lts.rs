//! Local time stepping (LTS) of the first-order shallow-water scheme and of MUSCL–Hancock
//! (`[numerics] time_levels = L`, L > 1; second order with `stepping = "hancock"` only: the
//! Runge–Kutta stages have no local form here). The first-order scheme is described first;
//! the section **MUSCL–Hancock** below gives what changes for the second order.
//!
//! The global scheme advances every cell with the step of the most constrained cell,
//! `dt_0 = CFL / max_i r_i` with the cell rate `r_i = 3 max_{e∈i} l_e s_e / |T_i|`. On a
//! graded mesh (Malpasset: inradius 0.5 m near the dam, 20 m in the valley) most cells
//! could take steps several times longer. Here each cycle of length `2^{L'-1} dt_0`
//! (L' ≤ L, see below) gives every cell a **level** `m_i ∈ {0, …, L'-1}` and the step
//! `2^{m_i} dt_0 ≤ CFL / r_i`:
//!
//! ```text
//!   m_i = min(L'-1, ⌊log2(max_j r_j / r_i)⌋),   then m_i ≤ m_j + 1 across every edge
//! ```
//!
//! (the second rule, applied until nothing changes, keeps the levels graded). An edge takes
//! the smaller level of its two cells, `m_e = min(m_a, m_b)`; a boundary edge its cell's.
//! Substep `s = 0 … 2^{L'-1}−1` of the cycle is at time `t + s dt_0`; the edges **active** at
//! `s` are those with `s mod 2^{m_e} = 0`. Each active edge evaluates its flux `F_e` (the
//! hydrostatic reconstruction and numerical flux of the global scheme) from the current
//! cell values and adds it, weighted by its own step, to the accumulators of **both** cells:
//!
//! ```text
//!   A_a −= 2^{m_e} l_e F_e,     A_b += 2^{m_e} l_e F_e
//! ```
//!
//! A cell's state changes only when its own step ends (`(s+1) mod 2^{m_i} = 0`):
//! `q_i += dt_0 A_i / |T_i|`, then `A_i = 0` — so during its step every flux it takes part in
//! sees its value at the start of the step, as in the global scheme. Every exchange is the
//! same amount on both sides, so the volume is conserved to round-off whatever the levels;
//! over its step a cell receives from each of its edges a total step of exactly its own
//! step, so the scheme is consistent (first order in time at level interfaces, like the
//! scheme it accelerates). (Updating the cells after every substep instead — the other
//! common variant — loses the lake at rest: a cell whose edges have different levels gets
//! a momentum kick from the partial sum of its hydrostatic fluxes, measured 1e-2 m in
//! tests/sw_local_time_stepping.rs.) Implicit Manning friction is applied with the cell's
//! own step `2^{m_i} dt_0` at the end of each of its steps, followed by the positivity pass
//! of the global scheme (clip round-off negatives, dry cells lose their velocity).
//!
//! **Positivity.** Over its step a cell loses through each edge at most what that edge's
//! speed allows with the cell's own step, from its own step-start content (its value does not
//! change meanwhile), and `2^{m_i} dt_0 ≤ CFL / r_i`: the global scheme's bound, as long as
//! the speeds stay those the levels were chosen with. They can grow during a cycle (a bore
//! entering a coarse cell): an update that makes a depth negative beyond round-off rejects
//! the **whole cycle**, which is redone from its start with one level fewer (and, at one
//! level, with half the dt — the global scheme's retry). Levels are chosen afresh at the
//! start of every cycle from the current speeds.
//!
//! **Output times.** The cycle never passes `dt_max` (the next output, gauge or end time):
//! `L' = min(L, 1 + ⌊log2(dt_max / dt_0)⌋)`; with `dt_max < dt_0` the cycle is one global
//! step of `dt_max`.
//!
//! **Equivalence.** With one level (`time_levels = 1`, or `L' = 1` in a cycle) the cycle is
//! bit for bit the global forward-Euler step: the weights `2^{m_e}` are powers of two
//! (exact), so the gather sums the same values in the same order.
//!
//! **Cost.** A substep evaluates the edges of level ≤ ν and accumulates into the cells of
//! level ≤ ν + 1, where `ν = min(L'-1, trailing_zeros(s))` (ν = L'−1 at s = 0), and ends the
//! steps of the cells of level ≤ trailing_zeros(s + 1); cells and edges are kept sorted by
//! level (counting sort, stable: the cell order within a level is the mesh's) so that these
//! are prefixes. The run log reports the cell-updates taken against the global scheme's.
//! Results are bitwise the same serially and with rayon (each cell and edge is computed
//! independently; reductions are over fixed chunks in order).
//!
//! **MUSCL–Hancock** (a local space-time predictor; levels, lists, accumulation, the update
//! at the end of a cell's own step, friction, positivity and rejection as above):
//!
//! - *Levels* come from the rates of the unpredicted reconstruction at the cycle start: every
//!   cell is reconstructed (limited midpoint values, bed-slope source `src`, predictor data
//!   `pred`, as the global step), every edge gets the signal speed of the global rate pass,
//!   and `r_i = 3 max_e l_e s_e / |T_i|` (so `dt_0` is the global Hancock dt bit for bit).
//! - *Reconstruction at the start of each own step*: a cell of level m reconstructs from
//!   its current value at every substep with `s mod 2^m = 0` and keeps its midpoint values,
//!   source and predictor data for the whole step. A neighbour in the middle of its own step
//!   enters with its step-start value advanced to the current time by its cell-centre time
//!   derivatives (`q_j + (t − t_j) ∂t q_j`, depth clipped at 0; its step-start value if it
//!   holds, below). (The simpler choice, the neighbour's step-start value, is first order in
//!   time at level interfaces; measured on Thacker's oscillation it gave 1.11× the global
//!   L1 error on thacker_0.1.msh against 1.09× with the advanced value.)
//! - *Edges at their midpoint times*: an edge active at substep s is evaluated at
//!   `τ_e = s dt_0 + dt_e / 2`; each side is its cell's midpoint value predicted from the start
//!   of that cell's own step, `side + (τ_e − t_c) (∂t h, ·, ∂t u, ∂t v)` (all offsets are
//!   exact multiples of dt_0/2). Boundary edges likewise, their ghost states at `τ_e`.
//! - *Fallback*: a cell keeps its unpredicted midpoint values for its whole step when a
//!   predicted midpoint depth would be negative at the latest time one of its edges is
//!   evaluated, `dt_c − dt_{e,min}/2` into its step (the depths are linear in time, so all
//!   evaluated depths are ≥ 0); counted in `predictor_fallbacks`. With one level this is the
//!   global test at dt/2.
//! - *Source*: the bed-slope source of a cell is taken at the middle of its own step,
//!   `src + Δh(dt_c/2) sb` (unpredicted if the cell holds), and added once per own step with
//!   the weight `2^{m_i}`, after its edges of that substep (the global gather's order).
//! - With one level a cycle is the global Hancock step bit for bit (same reconstruction,
//!   dt, predicted values, sums and update); the lake at rest is kept (all derivatives are
//!   exactly zero, every edge contributes `2^{m_i}` times its at-rest flux over the cell's
//!   step, which the source cancels). Positivity is not guaranteed (as for the global
//!   Hancock step): a negative depth rejects the cycle, as above.

use rayon::prelude::*;

use super::super::par::SharedSlice;
use super::{
    boundary_states, clean_cell, fmax, friction_cell, hydrostatic_flux, limiter_lanes,
    predictor_data, prim_of, reconstruct_cell, signal_speed, BoundaryCtx, Clean, EdgeFlux,
    Friction, Phase, Pred, Prim, ShallowWaterSolver, SideValue, StepError, EDGE_CHUNK, H, H_SIDE,
    POSITIVITY_CHUNK, U, U_SIDE, V, V_SIDE,
};
use crate::flux::Sw1d;
use std::time::Instant;

/// Largest accepted number of levels (cycle of 2^7 = 128 smallest steps).
pub const TIME_LEVELS_MAX: u32 = 8;

/// Items per task of the LTS passes (the split does not change any value).
const LTS_CHUNK: usize = 1024;

/// Lists shorter than this run serially even in a parallel run (the fine levels hold a few
/// hundred cells: waking the pool would cost more than the work; values are the same).
const LTS_PAR_MIN: usize = 4096;

/// Work arrays of local time stepping, owned by the solver (allocated once; nothing is
/// allocated inside a cycle). Empty when `time_levels = 1`.
#[derive(Debug, Default)]
pub(super) struct LtsWork {
    /// the three neighbours of each cell (the cell itself across a boundary edge): a
    /// compact copy for the grading passes
    nb: Vec<[u32; 3]>,
    /// rate `3 max_e l_e s_e / |T|` of each cell at the start of the cycle (1/s)
    rate: Vec<f64>,
    /// level of each cell in the current cycle
    level: Vec<u8>,
    /// the cell levels the sorted lists below were made for, and their number of levels
    /// (0: none yet)
    sorted_level: Vec<u8>,
    sorted_levels: usize,
    /// both cells of each edge (boundary edges: the cell twice), a compact copy
    edge_cells: Vec<[u32; 2]>,
    /// level of each edge (interior and boundary)
    edge_level: Vec<u8>,
    /// cells of level below the top, sorted by level (stable)
    cells: Vec<u32>,
    /// every cell, in index order
    all_cells: Vec<u32>,
    /// every boundary edge, in index order
    all_bedges: Vec<u32>,
    /// `cells[cell_off[m]..cell_off[m + 1]]` have level m
    cell_off: Vec<usize>,
    /// interior edges sorted by level (stable)
    edges: Vec<u32>,
    /// `edges[edge_off[m]..edge_off[m + 1]]` have level m
    edge_off: Vec<usize>,
    /// boundary edges sorted by level (stable)
    bedges: Vec<u32>,
    /// `bedges[bedge_off[m]..bedge_off[m + 1]]` have level m
    bedge_off: Vec<usize>,
    /// boundary volume per tag exchanged in the current cycle (m³, positive into the domain)
    inflow: Vec<f64>,
    /// MUSCL–Hancock: the cell keeps its unpredicted midpoint values for its current step
    /// (a predicted midpoint depth would be negative within the step)
    hold: Vec<bool>,
}

/// Counters of local time stepping over a run (diagnostics for the run log).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LtsCounters {
    /// cycles taken (each is one solver step)
    pub cycles: u64,
    /// substeps taken (accepted cycles only)
    pub substeps: u64,
    /// cell-updates taken: Σ over accepted cycles of Σ_i 2^{L'-1-m_i}
    pub cell_updates: u64,
    /// cell-updates the global scheme would have taken for the same cycles: Σ N 2^{L'-1}
    pub global_cell_updates: u64,
    /// cycles redone with fewer levels (a depth went negative)
    pub rejected_cycles: u64,
    /// cells per level, summed over accepted cycles (index = level)
    pub cells_per_level: [u64; TIME_LEVELS_MAX as usize],
}

impl LtsWork {
    pub(super) fn new(
        nb: Vec<[u32; 3]>,
        edge_cells: Vec<[u32; 2]>,
        n_interior: usize,
        n_tags: usize,
    ) -> Self {
        let n_cells = nb.len();
        let n_edges = edge_cells.len();
        Self {
            all_cells: (0..n_cells as u32).collect(),
            all_bedges: (n_interior as u32..n_edges as u32).collect(),
            nb,
            sorted_level: vec![0; n_cells],
            sorted_levels: 0,
            edge_cells,
            rate: vec![0.0; n_cells],
            level: vec![0; n_cells],
            edge_level: vec![0; n_edges],
            cells: vec![0; n_cells],
            cell_off: vec![0; TIME_LEVELS_MAX as usize + 1],
            edges: Vec::with_capacity(n_edges),
            edge_off: vec![0; TIME_LEVELS_MAX as usize + 1],
            bedges: Vec::with_capacity(n_edges),
            bedge_off: vec![0; TIME_LEVELS_MAX as usize + 1],
            inflow: vec![0.0; n_tags],
            hold: vec![false; n_cells],
        }
    }

    /// The top level of the current lists.
    fn top(&self) -> usize {
        self.sorted_levels - 1
    }

    /// Cells of level ≤ m: a prefix of the sorted cells, or every cell in index order.
    fn cells_upto(&self, m: usize) -> &[u32] {
        if m >= self.top() {
            &self.all_cells
        } else {
            &self.cells[..self.cell_off[m + 1]]
        }
    }

    /// Interior edges of level ≤ m < top (a prefix of the sorted edges).
    fn edges_upto(&self, m: usize) -> &[u32] {
        &self.edges[..self.edge_off[m + 1]]
    }

    /// Boundary edges of level ≤ m: a prefix of the sorted ones, or all of them.
    fn bedges_upto(&self, m: usize) -> &[u32] {
        if m >= self.top() {
            &self.all_bedges
        } else {
            &self.bedges[..self.bedge_off[m + 1]]
        }
    }

    /// Cells of each level in the current lists (index = level).
    fn level_counts(&self) -> [u64; TIME_LEVELS_MAX as usize] {
        let top = self.top();
        let mut k = [0u64; TIME_LEVELS_MAX as usize];
        for (m, km) in k.iter_mut().enumerate().take(top) {
            *km = (self.cell_off[m + 1] - self.cell_off[m]) as u64;
        }
        k[top] = (self.all_cells.len() - self.cell_off[top]) as u64;
        k
    }
}

/// Stable counting sort by `key` of the indices `0..n` whose key is below `top`, into
/// `items`; `off[m]` (m ≤ top) is where level m starts, `off[top]` the number listed. (The
/// top level is most of the mesh; the passes that need it take every cell or edge in
/// index order.)
fn sort_by_level(
    items: &mut Vec<u32>,
    n: usize,
    key: impl Fn(usize) -> u8,
    off: &mut [usize],
    top: usize,
) {
    let mut count = [0usize; TIME_LEVELS_MAX as usize];
    for i in 0..n {
        let k = key(i) as usize;
        if k < top {
            count[k] += 1;
        }
    }
    off[0] = 0;
    for m in 0..top {
        off[m + 1] = off[m] + count[m];
    }
    let mut next = [0usize; TIME_LEVELS_MAX as usize];
    next[..top].copy_from_slice(&off[..top]);
    items.clear();
    items.resize(off[top], 0);
    for i in 0..n {
        let k = key(i) as usize;
        if k < top {
            items[next[k]] = i as u32;
            next[k] += 1;
        }
    }
}

impl ShallowWaterSolver<'_> {
    /// One local-time-stepping cycle of at most `dt_max` (s); returns the cycle length.
    /// See the module documentation.
    pub(super) fn step_lts(&mut self, dt_max: f64) -> Result<f64, StepError> {
        // full evaluation at the start of the cycle (q0 ← state): all edges, their speeds
        let max_rate = self.cycle_start();
        let mut dt0 = (self.opts.cfl / max_rate).min(dt_max);
        if !(dt0 > 0.0) {
            dt0 = dt_max;
        }
        let want = self.opts.time_levels.clamp(1, TIME_LEVELS_MAX) as usize;
        let mut levels = want.min(1 + ((dt_max / dt0).log2().floor().max(0.0) as usize));
        self.assign_levels(max_rate, levels);
        let mut attempts = 0u32;
        loop {
            match self.lts_cycle(dt0, levels) {
                Ok(()) => break,
                Err(cell) => {
                    attempts += 1;
                    self.rejected_steps += 1;
                    self.lts_counters.rejected_cycles += 1;
                    // the offending values, then back to the start of the cycle
                    let (h, hu, hv) =
                        (self.state.h[cell], self.state.hu[cell], self.state.hv[cell]);
                    self.state.h.copy_from_slice(&self.q0.h);
                    self.state.hu.copy_from_slice(&self.q0.hu);
                    self.state.hv.copy_from_slice(&self.q0.hv);
                    if attempts > 30 || dt0 < 1e-12 {
                        let p = self.mesh.centroid_world(cell);
                        return Err(StepError::Invalid {
                            cell,
                            x: p[0],
                            y: p[1],
                            what: format!(
                                "{} after {attempts} attempts of a local-time-stepping cycle, dt_0 down to {dt0:e} s",
                                super::describe_invalid(h, hu, hv)
                            ),
                            h,
                            hu,
                            hv,
                            time: self.time,
                            step: self.steps,
                        });
                    }
                    if levels > 1 {
                        levels -= 1;
                    } else {
                        dt0 *= 0.5;
                    }
                    // the substeps overwrote the edge records (and the reconstruction) of
                    // the cycle start
                    let max_rate = self.cycle_start();
                    self.assign_levels(max_rate, levels);
                }
            }
        }
        let cycle = dt0 * (1u64 << (levels - 1)) as f64;
        for (acc, f) in self.boundary_inflow.iter_mut().zip(&self.lts.inflow) {
            *acc += f;
        }
        let c = &mut self.lts_counters;
        c.cycles += 1;
        c.substeps += 1 << (levels - 1);
        let n = self.mesh.n_cells() as u64;
        c.global_cell_updates += n << (levels - 1);
        for (m, k) in self.lts.level_counts().iter().enumerate().take(levels) {
            c.cells_per_level[m] += k;
            c.cell_updates += k << (levels - 1 - m);
        }
        self.time += cycle;
        self.steps += 1;
        Ok(cycle)
    }

    /// Inner and ghost states of boundary edge `e` for the cell value `[h, b, u, v]` at
    /// `time` (the global scheme's boundary conditions).
    fn lts_boundary_states(&self, e: usize, value: SideValue, time: f64) -> (Sw1d, Sw1d) {
        let bc = BoundaryCtx {
            mesh: self.mesh,
            boundaries: &self.boundaries,
            edge_geom: &self.edge_geom,
            tag_length: &self.tag_length,
            g: self.opts.g,
        };
        boundary_states(&bc, e, value, time)
    }

    /// The record of boundary edge `e` (flux of the cell value `[h, b, u, v]` against its
    /// ghost state at `time`, times the edge length), as the global scheme's.
    fn lts_boundary_record(&self, e: usize, value: SideValue, time: f64) -> EdgeFlux {
        let (sin, ghost) = self.lts_boundary_states(e, value, time);
        let fl = self.opts.flux.eval(&sin, &ghost, self.opts.g);
        let (n, l) = (self.edge_geom[e].n, self.edge_geom[e].l);
        let mom = [
            l * (fl.mom_n * n[0] - fl.mom_t * n[1]),
            l * (fl.mom_n * n[1] + fl.mom_t * n[0]),
        ];
        EdgeFlux {
            mass: l * fl.mass,
            mom_first: mom,
            mom_second: mom,
            rate: l * fl.speed,
        }
    }

    /// The evaluation at the start of a cycle (the current state), and the largest cell
    /// rate: first order, [`Self::full_fluxes`]; MUSCL–Hancock, the reconstruction of every
    /// cell and the signal speeds of its unpredicted midpoint values
    /// ([`Self::hancock_edge_rates`]).
    fn cycle_start(&mut self) -> f64 {
        if self.hancock() {
            let t = Instant::now();
            self.reconstruct();
            let t = self.timers.add(Phase::Reconstruct, t);
            self.hancock_edge_rates(self.time);
            self.timers.add(Phase::EdgeFluxes, t);
        } else {
            self.full_fluxes(self.time);
        }
        self.cell_rates_max()
    }

    /// `l_e s_e` of every edge (into the edge records' `rate`) from the unpredicted
    /// midpoint values of the current reconstruction, boundary edges with their ghost states
    /// at `time`: the signal speeds of the global scheme's rate pass, so the largest cell
    /// rate is bit for bit its value (3 max_e l_e s_e / |T| is monotone in each term).
    fn hancock_edge_rates(&mut self, time: f64) {
        let m = self.mesh;
        let ni = m.n_interior;
        let side = self.side.as_flattened();
        let (geom, flux, g) = (&self.edge_geom, self.opts.flux, self.opts.g);
        let f = |base: usize, out: &mut [EdgeFlux]| {
            for (i, rec) in out.iter_mut().enumerate() {
                let e = &geom[base + i];
                let [lh, lb, lu, lv] = side[e.slots[0] as usize];
                let [rh, rb, ru, rv] = side[e.slots[1] as usize];
                // as in `hydrostatic_flux`
                let bstar = fmax(lb, rb);
                let hl = fmax(lh + lb - bstar, 0.0);
                let hr = fmax(rh + rb - bstar, 0.0);
                let n = e.n;
                let unl = lu * n[0] + lv * n[1];
                let unr = ru * n[0] + rv * n[1];
                rec.rate = e.l * signal_speed(flux, hl, unl, hr, unr, g);
            }
        };
        let out = &mut self.edge[..ni];
        if self.opts.parallel {
            out.par_chunks_mut(EDGE_CHUNK)
                .enumerate()
                .for_each(|(k, o)| f(k * EDGE_CHUNK, o));
        } else {
            out.chunks_mut(EDGE_CHUNK)
                .enumerate()
                .for_each(|(k, o)| f(k * EDGE_CHUNK, o));
        }
        for e in ni..m.n_edges() {
            let eg = self.edge_geom[e];
            let (sin, ghost) = self.lts_boundary_states(e, side[eg.slots[0] as usize], time);
            self.edge[e].rate = eg.l * signal_speed(flux, sin.h, sin.un, ghost.h, ghost.un, g);
        }
    }

    /// Primitive values of every cell, every interior edge flux and every boundary flux at
    /// the current state (the start of a cycle); also `q0 ← state` (the global step's first
    /// phase).
    fn full_fluxes(&mut self, time: f64) {
        self.with_team(|s, team| {
            let t = Instant::now();
            s.phase_start(team);
            let t = s.timers.add(Phase::Reconstruct, t);
            s.phase_edges(team, Some(time));
            s.timers.add(Phase::EdgeFluxes, t);
        });
    }

    /// Every cell's rate `3 max_e l_e s_e / |T|` from the current edge records (into the
    /// work array), and the largest.
    fn cell_rates_max(&mut self) -> f64 {
        let (links, edge, area) = (&self.cell_links, &self.edge, &self.mesh.cell_area);
        let rate = |(c, r): (usize, &mut f64)| {
            let lk = &links[c];
            let mut m: f64 = 0.0;
            for &e in &lk.edges {
                m = fmax(m, edge[e as usize].rate);
            }
            *r = 3.0 * m / area[c];
            *r
        };
        if self.opts.parallel {
            self.lts
                .rate
                .par_chunks_mut(LTS_CHUNK)
                .enumerate()
                .map(|(k, ch)| {
                    ch.iter_mut()
                        .enumerate()
                        .map(|(i, r)| rate((k * LTS_CHUNK + i, r)))
                        .fold(0.0, fmax)
                })
                .reduce(|| 0.0, fmax)
        } else {
            self.lts
                .rate
                .iter_mut()
                .enumerate()
                .map(rate)
                .fold(0.0, fmax)
        }
    }

    /// Levels of cells and edges for a cycle of `levels` levels from the cell rates, and
    /// the sorted lists.
    fn assign_levels(&mut self, max_rate: f64, levels: usize) {
        let top = (levels - 1) as u8;
        let m = self.mesh;
        let w = &mut self.lts;
        // m_i = min(top, ⌊log2(max_rate / r_i)⌋): the largest k with 2^k r_i ≤ max_rate
        for (lv, &r) in w.level.iter_mut().zip(&w.rate) {
            let mut k = 0u8;
            let mut scaled = 2.0 * r;
            while k < top && scaled <= max_rate {
                k += 1;
                scaled *= 2.0;
            }
            *lv = k;
        }
        // graded levels, m_i ≤ m_j + 1 for neighbours: the fixpoint is
        // min_j (m_j + dist(i, j)), reached after top passes (in place, each pass can only
        // lower a level, and no level goes below the fixpoint)
        for _ in 0..top {
            let mut changed = false;
            for (c, nb) in w.nb.iter().enumerate() {
                let old = w.level[c];
                let mut lv = old;
                for &j in nb {
                    lv = lv.min(w.level[j as usize] + 1);
                }
                if lv != old {
                    w.level[c] = lv;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        // the levels change slowly: keep the edge levels and sorted lists when no cell
        // level changed since the last cycle
        if w.sorted_levels == levels && w.level == w.sorted_level {
            return;
        }
        w.sorted_levels = levels;
        w.sorted_level.copy_from_slice(&w.level);
        for (el, c) in w.edge_level.iter_mut().zip(&w.edge_cells) {
            *el = w.level[c[0] as usize].min(w.level[c[1] as usize]);
        }
        let n = m.n_cells();
        let ni = m.n_interior;
        let nb = m.n_edges() - ni;
        let (level, edge_level) = (&w.level, &w.edge_level);
        let top = levels - 1;
        sort_by_level(&mut w.cells, n, |c| level[c], &mut w.cell_off, top);
        sort_by_level(&mut w.edges, ni, |e| edge_level[e], &mut w.edge_off, top);
        sort_by_level(
            &mut w.bedges,
            nb,
            |k| edge_level[ni + k],
            &mut w.bedge_off,
            top,
        );
        for b in w.bedges.iter_mut() {
            *b += ni as u32;
        }
    }

    /// The substeps of one cycle from `q0` (the state holds `q0` on entry); `Err(cell)` if a
    /// depth went negative beyond round-off or a value is not finite.
    fn lts_cycle(&mut self, dt0: f64, levels: usize) -> Result<(), usize> {
        for f in self.lts.inflow.iter_mut() {
            *f = 0.0;
        }
        for a in self.lts_acc.iter_mut() {
            *a = [0.0; 3];
        }
        let substeps = 1usize << (levels - 1);
        let hancock = self.hancock();
        for s in 0..substeps {
            let nu = if s == 0 {
                levels - 1
            } else {
                (s.trailing_zeros() as usize).min(levels - 1)
            };
            if hancock {
                // the cells of level ≤ ν start a step: reconstruct them (at s = 0 the cycle
                // start did), then the active edges at their midpoint times
                let t = Instant::now();
                if s > 0 {
                    self.lts_reconstruct(s, nu, dt0);
                } else {
                    self.lts_prepare_all(dt0);
                }
                self.timers.add(Phase::Reconstruct, t);
                self.lts_hancock_fluxes(s, nu, dt0);
            } else if s > 0 {
                self.lts_fluxes(nu, self.time + s as f64 * dt0);
            }
            let t = Instant::now();
            self.lts_accumulate(nu, dt0, hancock);
            self.timers.add(Phase::Sources, t);
            // cells whose own step ends with this substep
            let done = ((s + 1).trailing_zeros() as usize).min(levels - 1);
            self.lts_update(done, dt0)?;
        }
        Ok(())
    }

    /// Primitive values of the cells of level ≤ m from their current state.
    fn lts_prim(&mut self, m: usize) {
        let par = self.opts.parallel;
        let dry = self.opts.dry_depth;
        let (st, bed) = (&self.state, &self.statics.bed);
        let cells = self.lts.cells_upto(m);
        let prim = SharedSlice::new(&mut self.prim);
        let fp = |c: &u32| {
            let c = *c as usize;
            // SAFETY: `cells` lists distinct cells; `prim` is not read in this pass.
            unsafe { *prim.get_mut(c) = prim_of(st.h[c], st.hu[c], st.hv[c], bed[c], dry) };
        };
        if par && cells.len() >= LTS_PAR_MIN {
            cells
                .par_chunks(LTS_CHUNK)
                .for_each(|ch| ch.iter().for_each(fp));
        } else {
            cells.iter().for_each(fp);
        }
    }

    /// Primitive values of the cells of level ≤ ν + 1 and the fluxes of the edges of level
    /// ≤ ν (interior and boundary) at `time`.
    fn lts_fluxes(&mut self, nu: usize, time: f64) {
        let t = Instant::now();
        let par = self.opts.parallel;
        self.lts_prim(nu + 1);
        let bed = &self.statics.bed;
        let t = self.timers.add(Phase::Reconstruct, t);
        let w = &self.lts;
        let active = w.edges_upto(nu);
        let (prim, geom) = (&self.prim, &self.edge_geom);
        let (flux, g) = (self.opts.flux, self.opts.g);
        let out = SharedSlice::new(&mut self.edge);
        let value = |c: u32| {
            let (p, b): (&Prim, f64) = (&prim[c as usize], bed[c as usize]);
            [p[H], b, p[U], p[V]]
        };
        let fe = |e: &u32| {
            let eg = &geom[*e as usize];
            let r = hydrostatic_flux(flux, g, eg.n, eg.l, value(eg.cells[0]), value(eg.cells[1]));
            // SAFETY: `active` lists distinct edges; `edge` is not read in this pass.
            unsafe { *out.get_mut(*e as usize) = r };
        };
        if par && active.len() >= LTS_PAR_MIN {
            active
                .par_chunks(LTS_CHUNK)
                .for_each(|ch| ch.iter().for_each(fe));
        } else {
            active.iter().for_each(fe);
        }
        let t = self.timers.add(Phase::EdgeFluxes, t);
        let nb_active = self.lts.bedges_upto(nu).len();
        for k in 0..nb_active {
            let e = self.lts.bedges_upto(nu)[k] as usize;
            let eg = self.edge_geom[e];
            let c = eg.cells[0] as usize;
            let p = self.prim[c];
            self.edge[e] =
                self.lts_boundary_record(e, [p[H], self.statics.bed[c], p[U], p[V]], time);
        }
        self.timers.add(Phase::Boundaries, t);
    }

    /// Add to the accumulators of the cells of level ≤ ν + 1 the records of their active
    /// edges (level ≤ ν), each weighted by `2^{m_e}` (its step in units of dt_0); with
    /// `source` (MUSCL–Hancock) the cells of level ≤ ν, which start their step, also add
    /// their bed-slope source at the middle of the step, weighted by `2^{m_i}`; book the
    /// boundary volumes.
    fn lts_accumulate(&mut self, nu: usize, dt0: f64, source: bool) {
        let par = self.opts.parallel;
        let w = &mut self.lts;
        let cells = w.cells_upto(nu + 1);
        let (links, edge, src) = (&self.cell_links, &self.edge, &self.src);
        let (elev, level) = (&w.edge_level, &w.level);
        let nu8 = nu as u8;
        let acc = SharedSlice::new(&mut self.lts_acc);
        let f = |c: &u32| {
            let c = *c as usize;
            let lk = &links[c];
            // SAFETY: `cells` lists distinct cells; only this task touches acc[c].
            let r = unsafe { acc.get_mut(c) };
            for k in 0..3 {
                let e = lk.edges[k] as usize;
                let m = elev[e];
                if m > nu8 {
                    continue;
                }
                // 2^m: exact, so one level gives the global scheme's sums bit for bit
                let wgt = (1u64 << m) as f64;
                let ef = &edge[e];
                if lk.first & (1 << k) != 0 {
                    r[0] -= ef.mass * wgt;
                    r[1] -= ef.mom_first[0] * wgt;
                    r[2] -= ef.mom_first[1] * wgt;
                } else {
                    r[0] += ef.mass * wgt;
                    r[1] += ef.mom_second[0] * wgt;
                    r[2] += ef.mom_second[1] * wgt;
                }
            }
            // after the edges, as in the global gather (one level: the same sums)
            if source && level[c] <= nu8 {
                let wgt = (1u64 << level[c]) as f64;
                r[1] += src[c][0] * wgt;
                r[2] += src[c][1] * wgt;
            }
        };
        if par && cells.len() >= LTS_PAR_MIN {
            cells
                .par_chunks(LTS_CHUNK)
                .for_each(|ch| ch.iter().for_each(f));
        } else {
            cells.iter().for_each(f);
        }
        // boundary volumes of the active boundary edges (serial, in a fixed order)
        let nb_active = w.bedges_upto(nu).len();
        for k in 0..nb_active {
            let e = w.bedges_upto(nu)[k] as usize;
            let wgt = (1u64 << w.edge_level[e]) as f64;
            let tag = self.mesh.boundary_tag_of(e);
            w.inflow[tag] -= dt0 * (self.edge[e].mass * wgt);
        }
    }

    /// End of the step of the cells of level ≤ `done`: `q += dt_0 acc / |T|`, implicit
    /// Manning friction with the cell's own step `2^{m} dt_0`, positivity (round-off
    /// negatives clipped and booked, dry cells lose their velocity); the accumulators are
    /// reset. `Err(cell)`: the first cell (in the sorted order) with a negative depth beyond
    /// round-off or a non-finite value.
    fn lts_update(&mut self, done: usize, dt0: f64) -> Result<(), usize> {
        let t = Instant::now();
        let par = self.opts.parallel;
        let (g, dry) = (self.opts.g, self.opts.dry_depth);
        let manning = match &self.statics.friction {
            Friction::Manning(n) => Some(n.as_slice()),
            Friction::None => None,
        };
        let area = &self.mesh.cell_area;
        let q0h = &self.q0.h;
        let w = &mut self.lts;
        let cells = w.cells_upto(done);
        let level = &w.level;
        let st = &mut self.state;
        let (h, hu, hv) = (
            SharedSlice::new(&mut st.h),
            SharedSlice::new(&mut st.hu),
            SharedSlice::new(&mut st.hv),
        );
        let acc = SharedSlice::new(&mut self.lts_acc);
        let chunk = |ch: &[u32]| {
            let mut clipped = 0.0;
            for &c in ch {
                let c = c as usize;
                // SAFETY: distinct cells per task; nothing else touches the state or the
                // accumulators of these cells meanwhile.
                let (h, hu, hv, a) =
                    unsafe { (h.get_mut(c), hu.get_mut(c), hv.get_mut(c), acc.get_mut(c)) };
                let inv = 1.0 / area[c];
                *h += dt0 * (a[0] * inv);
                *hu += dt0 * (a[1] * inv);
                *hv += dt0 * (a[2] * inv);
                *a = [0.0; 3];
                if let Some(n) = manning {
                    let dt = dt0 * (1u64 << level[c]) as f64;
                    friction_cell(*h, hu, hv, n[c], dt, g, dry);
                }
                match clean_cell(h, hu, hv, q0h[c], area[c], dry) {
                    Clean::Bad => return (Some(c), clipped),
                    Clean::Clipped(v) => clipped -= v,
                    Clean::Kept => {}
                }
            }
            (None, clipped)
        };
        let out = &mut self.lts_clip;
        out.clear();
        if par && cells.len() >= LTS_PAR_MIN {
            cells
                .par_chunks(POSITIVITY_CHUNK)
                .map(chunk)
                .collect_into_vec(out);
        } else {
            out.extend(cells.chunks(POSITIVITY_CHUNK).map(chunk));
        }
        self.timers.add(Phase::Positivity, t);
        let mut clipped = 0.0;
        let mut bad_cell = None;
        for &(bad, c) in &self.lts_clip {
            if bad.is_some() {
                bad_cell = bad;
                break;
            }
            clipped += c;
        }
        if let Some(cell) = bad_cell {
            return Err(cell);
        }
        self.clipped_volume += clipped;
        Ok(())
    }
}

/// MUSCL–Hancock under local time stepping: at the start of its step of `2^m dt_0`, whether
/// cell of level `m` keeps its unpredicted midpoint values `side` for the whole step
/// (returns true), else its bed-slope source `src` moves to the middle of the step,
/// `src += Δh(dt_c/2) sb`. The latest time any of its edges is evaluated at is
/// `dt_c − dt_{e,min}/2` into the step (`emin`: the smallest level of its edges); the
/// predicted midpoint depths are linear in time and start non-negative, so checking them
/// there keeps every evaluated depth non-negative. With one level this is the global
/// predictor's test at dt/2, bit for bit.
#[inline(always)]
fn prepare_cell(
    side: &[SideValue; 3],
    src: &mut [f64; 2],
    pred: &Pred,
    m: u8,
    emin: u8,
    dt0: f64,
) -> bool {
    // exact: small integers and halves
    let last = (1u64 << m) as f64 - 0.5 * (1u64 << emin) as f64;
    let dh = (last * dt0) * pred[0];
    if side[0][H_SIDE] + dh >= 0.0 && side[1][H_SIDE] + dh >= 0.0 && side[2][H_SIDE] + dh >= 0.0 {
        let dh = (0.5 * (dt0 * (1u64 << m) as f64)) * pred[0];
        src[0] += dh * pred[3];
        src[1] += dh * pred[4];
        false
    } else {
        true
    }
}

impl ShallowWaterSolver<'_> {
    /// MUSCL–Hancock, substep 0: every cell starts its step on the reconstruction of the
    /// cycle start ([`prepare_cell`]); the fallbacks are counted.
    fn lts_prepare_all(&mut self, dt0: f64) {
        let w = &mut self.lts;
        let (links, side, pred) = (&self.cell_links, &self.side, &self.pred);
        let (level, elev) = (&w.level, &w.edge_level);
        let f = |(k, (src, hold)): (usize, (&mut [[f64; 2]], &mut [bool]))| {
            let mut fallbacks = 0u64;
            for (i, (sr, hd)) in src.iter_mut().zip(hold.iter_mut()).enumerate() {
                let c = k * LTS_CHUNK + i;
                let e = &links[c].edges;
                let emin = elev[e[0] as usize]
                    .min(elev[e[1] as usize])
                    .min(elev[e[2] as usize]);
                *hd = prepare_cell(&side[c], sr, &pred[c], level[c], emin, dt0);
                fallbacks += *hd as u64;
            }
            fallbacks
        };
        let fallbacks: u64 = if self.opts.parallel {
            self.src
                .par_chunks_mut(LTS_CHUNK)
                .zip(w.hold.par_chunks_mut(LTS_CHUNK))
                .enumerate()
                .map(f)
                .sum()
        } else {
            self.src
                .chunks_mut(LTS_CHUNK)
                .zip(w.hold.chunks_mut(LTS_CHUNK))
                .enumerate()
                .map(f)
                .sum()
        };
        self.predictor_fallbacks += fallbacks;
    }

    /// MUSCL–Hancock, substep s > 0: the cells of level ≤ ν < top start a step. Their
    /// primitive values from their current state, then their reconstruction (the
    /// neighbours' primitive values are those of the start of their own step), predictor
    /// data and [`prepare_cell`]; the fallbacks are counted.
    fn lts_reconstruct(&mut self, s: usize, nu: usize, dt0: f64) {
        let par = self.opts.parallel;
        let (dry, g) = (self.opts.dry_depth, self.opts.g);
        let venkat_k = limiter_lanes(self.opts.limiter);
        self.lts_prim(nu);
        let bed = &self.statics.bed;
        // moved out for the pass (no allocation): the pass writes it while reading the lists
        let mut hold_flags = std::mem::take(&mut self.lts.hold);
        let hold = SharedSlice::new(&mut hold_flags);
        let w = &self.lts;
        let cells = w.cells_upto(nu);
        let (geom, links, area, prim) = (
            &self.cell_geom,
            &self.cell_links,
            &self.mesh.cell_area,
            &self.prim,
        );
        let (level, elev) = (&w.level, &w.edge_level);
        let side = SharedSlice::new(&mut self.side);
        let src = SharedSlice::new(&mut self.src);
        let pred = SharedSlice::new(&mut self.pred);
        let fr = |ch: &[u32]| {
            let mut fallbacks = 0u64;
            for &c in ch {
                let c = c as usize;
                // SAFETY: `cells` lists distinct cells, one task per chunk; the neighbours'
                // side values, sources and predictor data are not read in this pass.
                let (sd, sr, pr, hd) = unsafe {
                    (
                        side.get_mut(c),
                        src.get_mut(c),
                        pred.get_mut(c),
                        hold.get_mut(c),
                    )
                };
                // the cell and its neighbours at the current time: a neighbour in the
                // middle of its step gives its step-start values advanced by its centre
                // time derivatives (unless it holds); local indices 0 (the cell), 1..=3
                let gc = &geom[c];
                let mut lg = *gc;
                let mut loc = [prim[c]; 4];
                for k in 0..3 {
                    let j = gc.nb[k] as usize;
                    if j == c {
                        lg.nb[k] = 0;
                        continue;
                    }
                    lg.nb[k] = k as u32 + 1;
                    let mj = level[j];
                    // SAFETY: j is in the middle of its step (level above ν), so no task
                    // writes its predictor data or hold flag in this pass
                    if mj as usize > nu && !unsafe { *hold.get(j) } {
                        let tau = (s & ((1usize << mj) - 1)) as f64 * dt0;
                        let pr = unsafe { pred.get(j) };
                        let p = &prim[j];
                        let h = fmax(p[H] + tau * pr[0], 0.0);
                        loc[k + 1] = [h + bed[j], h, p[U] + tau * pr[1], p[V] + tau * pr[2]];
                    } else {
                        loc[k + 1] = prim[j];
                    }
                }
                let (gx, gy) = reconstruct_cell(&lg, &loc, 0, area[c], dry, g, venkat_k, sd, sr);
                *pr = predictor_data(&prim[c], &gx, &gy, g, area[c]);
                let e = &links[c].edges;
                let emin = elev[e[0] as usize]
                    .min(elev[e[1] as usize])
                    .min(elev[e[2] as usize]);
                *hd = prepare_cell(sd, sr, pr, level[c], emin, dt0);
                fallbacks += *hd as u64;
            }
            fallbacks
        };
        let fallbacks: u64 = if par {
            cells.par_chunks(LTS_CHUNK).map(fr).sum()
        } else {
            cells.chunks(LTS_CHUNK).map(fr).sum()
        };
        self.lts.hold = hold_flags;
        self.predictor_fallbacks += fallbacks;
    }

    /// MUSCL–Hancock: the fluxes of the edges active at substep `s` (level ≤ ν, interior
    /// and boundary), each at its midpoint time `τ_e = s dt_0 + dt_e/2`: either side is its
    /// cell's midpoint value predicted from the start of the cell's own step to τ_e
    /// (unpredicted for a cell that holds).
    fn lts_hancock_fluxes(&mut self, s: usize, nu: usize, dt0: f64) {
        let t = Instant::now();
        let par = self.opts.parallel;
        let (flux, g) = (self.opts.flux, self.opts.g);
        let w = &self.lts;
        let (level, elev, hold) = (&w.level, &w.edge_level, &w.hold);
        let (side, pred) = (self.side.as_flattened(), &self.pred);
        let side_at = |c: u32, slot: u32, me: u8| -> SideValue {
            let v = side[slot as usize];
            let c = c as usize;
            if hold[c] {
                return v;
            }
            // τ_e minus the start of the cell's step, in units of dt_0 (exact)
            let into = (s & ((1usize << level[c]) - 1)) as f64 + 0.5 * (1u64 << me) as f64;
            let dt = into * dt0;
            let p = &pred[c];
            [
                v[H_SIDE] + dt * p[0],
                v[1],
                v[U_SIDE] + dt * p[1],
                v[V_SIDE] + dt * p[2],
            ]
        };
        let geom = &self.edge_geom;
        let fe = |e: usize| -> EdgeFlux {
            let eg = &geom[e];
            let me = elev[e];
            let l = side_at(eg.cells[0], eg.slots[0], me);
            let r = side_at(eg.cells[1], eg.slots[1], me);
            hydrostatic_flux(flux, g, eg.n, eg.l, l, r)
        };
        let ni = self.mesh.n_interior;
        if nu >= w.top() {
            let out = &mut self.edge[..ni];
            let f = |(k, o): (usize, &mut [EdgeFlux])| {
                for (i, rec) in o.iter_mut().enumerate() {
                    *rec = fe(k * LTS_CHUNK + i);
                }
            };
            if par {
                out.par_chunks_mut(LTS_CHUNK).enumerate().for_each(f);
            } else {
                out.chunks_mut(LTS_CHUNK).enumerate().for_each(f);
            }
        } else {
            let active = w.edges_upto(nu);
            let out = SharedSlice::new(&mut self.edge);
            let f = |e: &u32| {
                // SAFETY: `active` lists distinct edges; `edge` is not read in this pass.
                unsafe { *out.get_mut(*e as usize) = fe(*e as usize) };
            };
            if par {
                active
                    .par_chunks(LTS_CHUNK)
                    .for_each(|ch| ch.iter().for_each(f));
            } else {
                active.iter().for_each(f);
            }
        }
        let t = self.timers.add(Phase::EdgeFluxes, t);
        let nb_active = w.bedges_upto(nu).len();
        for k in 0..nb_active {
            let e = w.bedges_upto(nu)[k] as usize;
            let eg = self.edge_geom[e];
            let me = elev[e];
            let value = side_at(eg.cells[0], eg.slots[0], me);
            let tau = s as f64 + 0.5 * (1u64 << me) as f64;
            self.edge[e] = self.lts_boundary_record(e, value, self.time + tau * dt0);
        }
        self.timers.add(Phase::Boundaries, t);
    }
}
