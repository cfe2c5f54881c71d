//! Yarn optics: the BSSRDF of a yarn by a Monte Carlo photon random walk.
//!
//! [`medium`] holds the medium's parameters, [`phase`] and [`fresnel`] what happens at a
//! scattering event and at the boundary, [`shape`] the slab and cylinder, [`walker`] the walk
//! and its tallies, [`grid`] the grid function F and [`store`] its file.

pub mod fresnel;
pub mod grid;
pub mod medium;
pub mod phase;
pub mod shape;
pub mod store;
pub mod walker;

pub use grid::{BakeStats, BssrdfGrid, BssrdfParams, GridSpec};
pub use medium::{Medium, MediumError};
pub use shape::{Shape, ShapeError, Side};
pub use walker::{Launch, WalkSummary, Walker};
