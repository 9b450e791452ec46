//! Solvers: each composes a model's physics, the mesh, a numerical flux and a time
//! integrator into a fixed, timed step pipeline.

pub mod shallow_water;

pub use shallow_water::{
    Friction, Limiter, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState,
};
