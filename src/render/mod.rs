//! Render: camera rays, shading from a bake, linear EXR and sRGB PNG output.

pub mod camera;
pub mod direct;
pub mod image;
pub mod integrator;
pub mod reference;
