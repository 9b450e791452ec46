//! Solvers: each composes a model's physics, the mesh, a numerical flux and a time
//! integrator into a fixed, timed step pipeline.

#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes;
#[cfg(target_arch = "x86_64")]
pub(crate) mod lanes8;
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

/// Whether the CPU runs AVX2 (x86-64; each solver checks once at construction). The solvers'
/// AVX2 copies of their kernels are the same source compiled for wider vectors: without FMA
/// contraction the results are bitwise identical to the baseline build.
pub(crate) fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the CPU runs AVX-512F and AVX-512VL (the solvers' AVX-512 copies of their AVX2
/// lane kernels: the same source with 32 vector registers and mask registers).
pub(crate) fn detect_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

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
