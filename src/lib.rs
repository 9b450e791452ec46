//! # lahar
//!
//! A finite-volume solver for the two-phase two-layer debris-flow model with dilatancy of
//! Bouchut, Fernández-Nieto, Mangeney & Narbona-Reina (J. Fluid Mech. 2016) and the
//! hierarchy of simpler members around it, on unstructured triangle meshes.
//!
//! Layout: [`mesh`] (geometry) and [`raster`] (DEMs) know nothing of the physics;
//! [`flux`] holds one numerical flux per file; [`solver`] composes mesh, static fields,
//! boundary conditions ([`boundary`]) and a flux into a timed step pipeline; [`run`] reads a
//! [`scene`] and drives the [`output`] observers.
#![warn(missing_docs)]

pub mod advise;
pub mod bench;
pub mod boundary;
pub mod checkpoint;
pub mod closures;
pub mod convergence;
pub mod data;
pub mod exact;
pub mod flux;
pub mod gmsh;
pub mod guard;
pub mod mesh;
pub mod mesh_order;
pub mod output;
pub mod raster;
pub mod run;
pub mod scene;
pub mod solver;
pub mod stress;
pub mod uniform;
