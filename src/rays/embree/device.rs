//! The Embree device: creation, errors as `Result`s, and the start-up property check.

use super::sys;
use std::ffi::{CStr, CString, c_char, c_void};
use std::ptr::NonNull;
use std::sync::{Arc, Mutex};
use thiserror::Error;

/// Why Embree could not build or serve a scene.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EmbreeError {
    /// Embree reported an error through its callback (or returned a null handle).
    #[error("Embree error {code} during {during}: {message}")]
    Api {
        /// Embree's error code.
        code: String,
        /// What weavelight was doing at the time.
        during: &'static str,
        /// Embree's message.
        message: String,
    },
    /// The library was built without something the queries depend on.
    #[error(
        "this Embree ({version}) cannot serve weavelight's queries: {what}; use an Embree built with default options"
    )]
    Unsupported {
        /// Embree's version.
        version: String,
        /// The feature missing.
        what: &'static str,
    },
    /// Geometry refused before upload (Embree does not check it and would read out of bounds).
    #[error("geometry {id}: {reason}")]
    BadGeometry {
        /// The geometry's id.
        id: u32,
        /// Why it was refused.
        reason: String,
    },
    /// The tubes cannot be represented as asked.
    #[error("yarn {yarn}: {reason}")]
    BadTube {
        /// The yarn's index.
        yarn: usize,
        /// Why it cannot be represented.
        reason: String,
    },
}

/// What the error callback last saw; Embree may call it from any thread.
#[derive(Default)]
struct ErrorSlot(Mutex<Option<(sys::RTCError, String)>>);

struct DeviceInner {
    handle: NonNull<sys::RTCDeviceTy>,
    version: String,
    isa: Isa,
    config: String,
    // Dropped after `handle` is released (see `Drop`), since Embree holds a pointer to it.
    errors: Box<ErrorSlot>,
}

// SAFETY: an Embree device is thread-safe (Embree's documentation: all API calls on a device may
// be made from any thread); `errors` is behind a mutex.
unsafe impl Send for DeviceInner {}
unsafe impl Sync for DeviceInner {}

impl Drop for DeviceInner {
    fn drop(&mut self) {
        // SAFETY: the handle came from rtcNewDevice and every scene holds an `Arc` to us, so no
        // object of this device outlives this call.
        unsafe { sys::rtcReleaseDevice(self.handle.as_ptr()) };
    }
}

/// An Embree device, checked at creation to support everything the queries rely on.
/// Cheap to clone (shared handle).
#[derive(Clone)]
pub struct Device(Arc<DeviceInner>);

unsafe extern "C" fn record_error(user: *mut c_void, code: sys::RTCError, message: *const c_char) {
    // SAFETY: `user` is the `ErrorSlot` the device owns for its whole life (see `Device::new`);
    // `message` is a NUL-terminated string or null.
    let slot = unsafe { &*(user as *const ErrorSlot) };
    let text = if message.is_null() {
        String::new()
    } else {
        unsafe { CStr::from_ptr(message) }
            .to_string_lossy()
            .into_owned()
    };
    if let Ok(mut last) = slot.0.lock() {
        last.get_or_insert((code, text));
    }
}

/// The environment variable whose value [`Device::new`] passes to Embree as its device
/// configuration, e.g. `isa=sse4.2` or `isa=avx2` to force an instruction set (Embree's
/// `rtcNewDevice` documentation lists the options).
pub const CONFIG_ENV: &str = "WEAVELIGHT_EMBREE_CONFIG";

/// The widest SIMD kernels the device runs, as Embree reports them through its native packet
/// properties (Embree picks its kernels from the CPU, or from an `isa=` configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Isa {
    /// 4-wide kernels: SSE2 or SSE4.2.
    Sse,
    /// 8-wide kernels: AVX or AVX2.
    Avx,
    /// 16-wide kernels: AVX-512.
    Avx512,
}

impl std::fmt::Display for Isa {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Isa::Sse => "sse",
            Isa::Avx => "avx/avx2",
            Isa::Avx512 => "avx512",
        })
    }
}

impl Device {
    /// Creates the device with the configuration in [`CONFIG_ENV`] (Embree's defaults when it
    /// is unset) and checks its properties; see [`Device::with_config`].
    pub fn new() -> Result<Self, EmbreeError> {
        Self::with_config(&std::env::var(CONFIG_ENV).unwrap_or_default())
    }

    /// Creates the device with an Embree configuration string (empty: the defaults) and checks
    /// its properties: curve and triangle back-face culling off (or exits are never reported),
    /// filter functions, ray masks and the geometry types weavelight uploads.
    pub fn with_config(config: &str) -> Result<Self, EmbreeError> {
        let config_c = CString::new(config).map_err(|_| EmbreeError::Api {
            code: "RTC_ERROR_INVALID_ARGUMENT".into(),
            during: "rtcNewDevice",
            message: "the device configuration contains a NUL byte".into(),
        })?;
        let errors = Box::new(ErrorSlot::default());
        // SAFETY: a NUL-terminated configuration string that outlives the call.
        let raw = unsafe { sys::rtcNewDevice(config_c.as_ptr()) };
        let Some(handle) = NonNull::new(raw) else {
            // SAFETY: rtcGetDeviceError accepts null and returns the thread's creation error.
            let code = unsafe { sys::rtcGetDeviceError(std::ptr::null_mut()) };
            return Err(EmbreeError::Api {
                code: format!("{code:?}"),
                during: "rtcNewDevice",
                message: format!("could not create the device (configuration {config:?})"),
            });
        };
        let slot_ptr = &*errors as *const ErrorSlot as *mut c_void;
        // SAFETY: the slot is boxed (stable address) and lives as long as the device.
        unsafe { sys::rtcSetDeviceErrorFunction(handle.as_ptr(), Some(record_error), slot_ptr) };
        let mut inner = DeviceInner {
            handle,
            version: String::new(),
            isa: Isa::Sse,
            config: config.to_owned(),
            errors,
        };
        let property = |p: sys::RTCDeviceProperty| {
            // SAFETY: valid device, valid property enum.
            unsafe { sys::rtcGetDeviceProperty(handle.as_ptr(), p) }
        };
        let v = property(sys::RTCDeviceProperty::VERSION);
        inner.version = format!("Embree {}.{}.{}", v / 10000, v / 100 % 100, v % 100);
        use sys::RTCDeviceProperty as P;
        inner.isa = if property(P::NATIVE_RAY16_SUPPORTED) != 0 {
            Isa::Avx512
        } else if property(P::NATIVE_RAY8_SUPPORTED) != 0 {
            Isa::Avx
        } else {
            Isa::Sse
        };
        let requirements: [(P, bool, &'static str); 7] = [
            (
                P::BACKFACE_CULLING_CURVES_ENABLED,
                false,
                "back-face culling of curves is on, so tube exits would be missed",
            ),
            (
                P::BACKFACE_CULLING_ENABLED,
                false,
                "back-face culling of triangles is on, so tube exits would be missed",
            ),
            (
                P::FILTER_FUNCTION_SUPPORTED,
                true,
                "filter functions are off, so crossings cannot be collected",
            ),
            (
                P::RAY_MASK_SUPPORTED,
                true,
                "ray masks are off (the queries set all mask bits and rely on them being honoured)",
            ),
            (
                P::CURVE_GEOMETRY_SUPPORTED,
                true,
                "curve geometry is not compiled in",
            ),
            (
                P::POINT_GEOMETRY_SUPPORTED,
                true,
                "point geometry (the discs closing curve tubes) is not compiled in",
            ),
            (
                P::TRIANGLE_GEOMETRY_SUPPORTED,
                true,
                "triangle geometry is not compiled in",
            ),
        ];
        for (p, wanted, what) in requirements {
            if (property(p) != 0) != wanted {
                return Err(EmbreeError::Unsupported {
                    version: inner.version.clone(),
                    what,
                });
            }
        }
        let device = Self(Arc::new(inner));
        device.check("device properties")?;
        Ok(device)
    }

    /// `Embree 3.13.5`, `Embree 4.4.0`, … as the library reports it.
    pub fn version(&self) -> &str {
        &self.0.version
    }

    /// The widest kernels Embree chose for this CPU and configuration.
    pub fn isa(&self) -> Isa {
        self.0.isa
    }

    /// The configuration string the device was created with (empty: Embree's defaults).
    pub fn config(&self) -> &str {
        &self.0.config
    }

    pub(crate) fn raw(&self) -> sys::RTCDevice {
        self.0.handle.as_ptr()
    }

    /// Turns the error Embree recorded since the last check (if any) into an `Err`.
    pub(crate) fn check(&self, during: &'static str) -> Result<(), EmbreeError> {
        // SAFETY: valid device; this also clears the per-thread error code.
        let code = unsafe { sys::rtcGetDeviceError(self.raw()) };
        let recorded = self.0.errors.0.lock().ok().and_then(|mut e| e.take());
        match (code, recorded) {
            (sys::RTCError::NONE, None) => Ok(()),
            (_, Some((code, message))) => Err(EmbreeError::Api {
                code: format!("{code:?}"),
                during,
                message,
            }),
            (code, None) => Err(EmbreeError::Api {
                code: format!("{code:?}"),
                during,
                message: String::new(),
            }),
        }
    }
}

impl std::fmt::Debug for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Device")
            .field("version", &self.0.version)
            .field("isa", &self.0.isa)
            .field("config", &self.0.config)
            .finish()
    }
}

/// Sets flush-to-zero and denormals-are-zero on the calling thread, once per thread: Embree
/// runs much slower on denormals and asks every thread that traces rays to set both.
#[inline]
pub(crate) fn ensure_ftz_daz() {
    thread_local!(static DONE: std::cell::Cell<bool> = const { std::cell::Cell::new(false) });
    DONE.with(|done| {
        if !done.get() {
            set_ftz_daz();
            done.set(true);
        }
    });
}

#[cfg(target_arch = "x86_64")]
fn set_ftz_daz() {
    const FTZ: u32 = 1 << 15;
    const DAZ: u32 = 1 << 6;
    let mut csr: u32 = 0;
    // SAFETY: reads and writes this thread's MXCSR through a valid local; setting FTZ and DAZ
    // only changes how denormals are rounded, which no code here relies on.
    unsafe {
        std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack));
        csr |= FTZ | DAZ;
        std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, readonly));
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn set_ftz_daz() {}

/// The MXCSR FTZ and DAZ bits of the calling thread, for tests.
#[cfg(target_arch = "x86_64")]
pub fn ftz_daz_set() -> bool {
    let mut csr: u32 = 0;
    // SAFETY: stores this thread's MXCSR into a valid local.
    unsafe { std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack)) };
    csr & (1 << 15) != 0 && csr & (1 << 6) != 0
}
