//! Raw Embree declarations: bindgen output over `ffi/embree{3,4}.h` (see `build.rs`), or the
//! `embree4-sys` crate's with the `embree4-sys` feature. Both name enum variants the same way
//! (`RTCGeometryType::ROUND_LINEAR_CURVE`), so the wrapper compiles against either; only
//! `cfg(embree4)` tells the API versions apart.

#![allow(
    non_camel_case_types,
    non_snake_case,
    non_upper_case_globals,
    dead_code,
    clippy::all,
    unsafe_op_in_unsafe_fn
)]

#[cfg(not(feature = "embree4-sys"))]
include!(concat!(env!("OUT_DIR"), "/embree_bindings.rs"));

#[cfg(feature = "embree4-sys")]
pub use embree4_sys::*;

/// `RTC_INVALID_GEOMETRY_ID` (a cast macro bindgen does not translate).
pub const INVALID_ID: u32 = u32::MAX;
