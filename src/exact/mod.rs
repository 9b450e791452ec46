//! Exact and reference solutions used to verify the shallow-water solver.
//!
//! All functions are pure and cheap enough to be sampled at every cell of a large mesh; gravity
//! `g` is always a parameter and all quantities are SI.
//!
//! * [`riemann`]: exact Riemann solver of the 1D shallow-water equations (Toro 2001), with dry
//!   states and dry-bed generation; Ritter and Stoker dam breaks.
//! * [`thacker`]: Thacker's planar oscillation in a paraboloid (SWASHES §4.2.2), 2D with
//!   moving shoreline.
//! * [`bump`]: steady flows over a bump (SWASHES §3.1.1–3.1.3): subcritical, transcritical,
//!   transcritical with a hydraulic jump.
//! * [`granular`]: granular dam break on an incline with Coulomb friction (Mangeney et al.
//!   2000).

pub mod bump;
pub mod granular;
pub mod riemann;
pub mod thacker;

pub use bump::{BumpCase, BumpError, BumpSolution, FlowRegime};
pub use granular::GranularDamBreak;
pub use riemann::{dam_break, riemann_sample, RiemannSolution, RiemannStructure, SwState, Wave};
pub use thacker::ThackerPlanar;
