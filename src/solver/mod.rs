//! Solvers: each composes a model's physics, the mesh, a numerical flux and a time
//! integrator into a fixed, timed step pipeline.

pub mod shallow_water;
pub mod two_phase;

pub use shallow_water::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState,
};
pub use two_phase::{
    Member, TwoPhaseOptions, TwoPhaseParams, TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics,
};
