//! Solvers: each composes a model's physics, the mesh, a numerical flux and a time
//! integrator into a fixed, timed step pipeline.

pub(crate) mod par;
pub mod shallow_water;
pub mod two_phase;

pub use shallow_water::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, Stepping, SwState,
};
pub use two_phase::{
    Member, TwoPhaseOptions, TwoPhaseParams, TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics,
};

use std::time::{Duration, Instant};

/// Wall time spent per named phase of a solver's step pipeline (indexed like the solver's
/// `PHASES`).
#[derive(Debug, Clone, Default)]
pub struct PhaseTimers {
    /// durations, one per phase
    pub total: [Duration; 6],
}

impl PhaseTimers {
    /// Add the time since `since` to phase `p`; returns now.
    pub(crate) fn add(&mut self, p: impl Into<usize>, since: Instant) -> Instant {
        let now = Instant::now();
        self.total[p.into()] += now - since;
        now
    }
}
