//! weavelight: renders woven cloth from the physics of its yarns.
//!
//! The modules follow the flow of data, after the Keldysh Institute paper restated in
//! `docs/METHOD.md`:
//!
//! weave (control points, patterns, WIF) → geometry (spline axes, tubes, `(u,v)` grids)
//! → rays (Embree, obvhs and an exact reference behind one trait) → optics (the yarn's BSSRDF by
//! a photon random walk) → light (sun, shadow masks, L1/L2/L3) → bake → render. A [`scene`] is
//! a fabric with its geometry and ray backend, built in one call; [`pipeline`] renders a scene
//! to images with typed metadata, which is all the command line's `render` calls.
//!
//! Units: lengths in millimetres, extinction in 1/mm, angles in radians unless a name says `_deg`.

// All `unsafe` lives in `rays::embree`, the one wrapper around Embree's C API.
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod bake;
pub mod chart;
pub mod geometry;
pub mod light;
pub mod optics;
pub mod pipeline;
pub mod quadratic;
pub mod rays;
pub mod render;
pub mod scene;
pub mod weave;

pub mod fuzzing;
pub mod io;
pub mod tensor_file;
pub mod timing;
