//! # lahar
//!
//! A finite-volume solver for the two-phase two-layer debris-flow model with dilatancy of
//! Bouchut, Fernández-Nieto, Mangeney & Narbona-Reina (J. Fluid Mech. 2016) and the
//! hierarchy of simpler members around it, on unstructured triangle meshes.
#![warn(missing_docs)]

pub mod closures;
pub mod data;
pub mod mesh;
pub mod output;
pub mod raster;
pub mod uniform;
