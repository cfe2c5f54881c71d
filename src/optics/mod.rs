//! Yarn optics: the BSSRDF of a yarn by a Monte Carlo photon random walk.
//!
//! [`medium`] holds the medium's parameters, [`phase`] and [`fresnel`] what happens at a
//! scattering event and at the boundary, [`shape`] the slab and cylinder, [`walker`] the walk
//! and its tallies, [`grid`] the grid function F and [`store`] its file.
//!
//! F for a yarn, baked once and reused only when its file was made with the same parameters:
//!
//! ```no_run
//! use weavelight::optics::{BssrdfGrid, BssrdfParams, store};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let params = BssrdfParams::paper_yarn();
//! let path = std::path::Path::new("yarn.safetensors");
//! let grid = match store::load_expecting(path, &params) {
//!     Ok(grid) => grid,
//!     Err(_) => {
//!         let (grid, _stats) = BssrdfGrid::bake(&params, || {})?;
//!         store::save(path, &grid)?;
//!         grid
//!     }
//! };
//! // Light arriving along the normal, leaving along the normal, a tenth of a millimetre on.
//! let f = grid.lookup(glam::DVec3::Z, [0.0, 0.1], glam::DVec3::Z);
//! # let _ = f; Ok(()) }
//! ```

pub mod fresnel;
pub mod grid;
pub mod medium;
pub mod phase;
pub mod shape;
pub mod store;
pub mod walker;

pub use grid::{BakeStats, BssrdfGrid, BssrdfParams, GridSpec, MAX_AXIS_CELLS, MAX_GRID_BINS};
pub use medium::{Medium, MediumError};
pub use shape::{Shape, ShapeError, Side};
pub use walker::{Launch, WalkSummary, Walker};
