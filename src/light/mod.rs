//! Light: the sun, attenuation through yarns, shadow masks, radiance L1, L2, L3.

pub mod sky;
pub mod sun;
