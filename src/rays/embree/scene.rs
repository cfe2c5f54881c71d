//! Scenes: geometry upload and the three queries, the same on Embree 3 and 4.
//!
//! Misuse that Debian's assertion-enabled Embree would abort on cannot be expressed here:
//! geometry is validated before upload (indices in range, finite values, positive radii),
//! queries exist only on a committed [`Scene`], every filter is a per-geometry filter (no scene
//! flag needed), and the context handed to Embree is always the one the filter expects.

use super::device::{Device, EmbreeError, ensure_ftz_daz};
use super::segments;
use super::sys;
use crate::rays::Ray;
use crate::rays::solid::YarnPieces;
use glam::Vec3;
use std::ptr::NonNull;

/// Curve bases for round (swept-sphere) curves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveBasis {
    /// Cubic Catmull-Rom: passes through its control points; segment `i` runs from control
    /// point `i + 1` to `i + 2`.
    CatmullRom,
    /// Cubic uniform B-spline: approximates its control points (segment `i` uses points
    /// `i..i + 4`).
    BSpline,
    /// Linear cones between consecutive points, closed by spheres where a segment has no
    /// neighbour (neighbours are consecutive indices).
    Linear,
}

/// A place where a ray meets a surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Distance along the ray.
    pub t: f32,
    /// Geometry id, in the order geometries were added (0, 1, …).
    pub geometry: u32,
    /// Primitive index within the geometry (segment or triangle).
    pub primitive: u32,
    /// Geometric normal as Embree reports it (not normalised; outward on tubes).
    pub normal: Vec3,
    /// `normal · dir < 0`.
    pub entering: bool,
}

/// Builds a scene; [`commit`](Self::commit) turns it into a queryable [`Scene`].
pub struct SceneBuilder {
    scene: Scene,
    next_id: u32,
}

/// A committed scene: immutable, queried from any number of threads.
pub struct Scene {
    device: Device,
    handle: NonNull<sys::RTCSceneTy>,
    /// The pieces user geometries point at; dropped after the scene is released. Boxed: Embree
    /// holds a pointer to each, which must not move when the list grows.
    #[allow(clippy::vec_box)]
    pieces: Vec<Box<YarnPieces>>,
}

// SAFETY: Embree allows concurrent queries on a committed scene from any thread, and `Scene`
// offers no way to modify it after commit. Release happens once, in `Drop`.
unsafe impl Send for Scene {}
unsafe impl Sync for Scene {}

impl Drop for Scene {
    fn drop(&mut self) {
        // SAFETY: handle from rtcNewScene, released exactly once; the device outlives it.
        unsafe { sys::rtcReleaseScene(self.handle.as_ptr()) };
    }
}

fn bad(id: u32, reason: impl Into<String>) -> EmbreeError {
    EmbreeError::BadGeometry {
        id,
        reason: reason.into(),
    }
}

impl SceneBuilder {
    /// An empty scene with high build quality; `robust` asks for Embree's watertight (slower)
    /// intersection, worth it for triangle tubes whose shared edges must not leak.
    pub fn new(device: &Device, robust: bool) -> Result<Self, EmbreeError> {
        // SAFETY: valid device.
        let raw = unsafe { sys::rtcNewScene(device.raw()) };
        device.check("rtcNewScene")?;
        let handle = NonNull::new(raw).ok_or_else(|| bad(0, "rtcNewScene returned null"))?;
        let scene = Scene {
            device: device.clone(),
            handle,
            pieces: Vec::new(),
        };
        // COMPACT: Embree's smaller BVH layout. On a 641 × 641 draft's 10.7 M lens pieces it
        // holds 110 MiB less at the same render time (docs/bench/scale.md).
        let flags = if robust {
            sys::RTCSceneFlags(sys::RTCSceneFlags::ROBUST.0 | sys::RTCSceneFlags::COMPACT.0)
        } else {
            sys::RTCSceneFlags::COMPACT
        };
        // SAFETY: valid scene; flags and quality are valid enum values.
        unsafe {
            sys::rtcSetSceneFlags(raw, flags);
            sys::rtcSetSceneBuildQuality(raw, sys::RTCBuildQuality::HIGH);
        }
        device.check("scene set-up")?;
        Ok(Self { scene, next_id: 0 })
    }

    /// Adds round curves with control points `(x, y, z, radius)`; `segment_starts` holds each
    /// segment's first control point. Returns the geometry id.
    pub fn add_round_curves(
        &mut self,
        basis: CurveBasis,
        control: &[[f32; 4]],
        segment_starts: &[u32],
    ) -> Result<u32, EmbreeError> {
        let id = self.next_id;
        let span = match basis {
            CurveBasis::CatmullRom | CurveBasis::BSpline => 4,
            CurveBasis::Linear => 2,
        };
        check_points(id, control)?;
        if segment_starts.is_empty() {
            return Err(bad(id, "no curve segments"));
        }
        if let Some(&s) = segment_starts
            .iter()
            .find(|&&s| s as usize + span > control.len())
        {
            return Err(bad(
                id,
                format!(
                    "segment starting at control point {s} needs {span} of the {} points",
                    control.len()
                ),
            ));
        }
        let kind = match basis {
            CurveBasis::CatmullRom => sys::RTCGeometryType::ROUND_CATMULL_ROM_CURVE,
            CurveBasis::BSpline => sys::RTCGeometryType::ROUND_BSPLINE_CURVE,
            CurveBasis::Linear => sys::RTCGeometryType::ROUND_LINEAR_CURVE,
        };
        let geometry = self.new_geometry(kind)?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::VERTEX,
                sys::RTCFormat::FLOAT4,
                control,
            )
        }?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::INDEX,
                sys::RTCFormat::UINT,
                segment_starts,
            )
        }?;
        self.attach(geometry)
    }

    /// Adds flat discs `(centre, radius)` facing along `normals`. Returns the geometry id.
    pub fn add_oriented_discs(
        &mut self,
        discs: &[[f32; 4]],
        normals: &[[f32; 3]],
    ) -> Result<u32, EmbreeError> {
        let id = self.next_id;
        check_points(id, discs)?;
        if discs.is_empty() || discs.len() != normals.len() {
            return Err(bad(id, "need one normal per disc, and at least one disc"));
        }
        if normals
            .iter()
            .any(|n| !Vec3::from(*n).is_finite() || Vec3::from(*n).length() < 1e-6)
        {
            return Err(bad(id, "disc normal zero or not finite"));
        }
        let geometry = self.new_geometry(sys::RTCGeometryType::ORIENTED_DISC_POINT)?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::VERTEX,
                sys::RTCFormat::FLOAT4,
                discs,
            )
        }?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::NORMAL,
                sys::RTCFormat::FLOAT3,
                normals,
            )
        }?;
        self.attach(geometry)
    }

    /// Adds a triangle mesh. Returns the geometry id.
    pub fn add_triangles(
        &mut self,
        positions: &[Vec3],
        triangles: &[[u32; 3]],
    ) -> Result<u32, EmbreeError> {
        let id = self.next_id;
        if positions.iter().any(|p| !p.is_finite()) {
            return Err(bad(id, "vertex not finite"));
        }
        if triangles.is_empty() {
            return Err(bad(id, "no triangles"));
        }
        if triangles
            .iter()
            .flatten()
            .any(|&i| i as usize >= positions.len())
        {
            return Err(bad(id, "triangle index out of range"));
        }
        let points: Vec<[f32; 3]> = positions.iter().map(|p| p.to_array()).collect();
        let geometry = self.new_geometry(sys::RTCGeometryType::TRIANGLE)?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::VERTEX,
                sys::RTCFormat::FLOAT3,
                &points,
            )
        }?;
        // SAFETY: the element type matches the format.
        unsafe {
            self.fill(
                &geometry,
                sys::RTCBufferType::INDEX,
                sys::RTCFormat::UINT3,
                triangles,
            )
        }?;
        self.attach(geometry)
    }

    /// Adds user geometry, one primitive per piece, intersected exactly (f64) by our callbacks.
    /// Returns the geometry id.
    pub fn add_clipped_cylinders(&mut self, pieces: YarnPieces) -> Result<u32, EmbreeError> {
        let id = self.next_id;
        if pieces.is_empty() {
            return Err(bad(id, "no pieces"));
        }
        // Every piece is valid by construction (`YarnPieces::new` checks).
        let count = u32::try_from(pieces.len()).map_err(|_| bad(id, "too many pieces"))?;
        let pieces: Box<YarnPieces> = Box::new(pieces);
        let user = std::ptr::from_ref::<YarnPieces>(&*pieces) as *mut std::ffi::c_void;
        let geometry = self.new_geometry(sys::RTCGeometryType::USER)?;
        // SAFETY: valid geometry; `user` points at `count` pieces that live in `self.scene`
        // (boxed, so they do not move) until after the scene is released; the callbacks read
        // only `pieces[primID]` with primID < count.
        unsafe {
            sys::rtcSetGeometryUserPrimitiveCount(geometry.0.as_ptr(), count);
            sys::rtcSetGeometryUserData(geometry.0.as_ptr(), user);
            sys::rtcSetGeometryBoundsFunction(geometry.0.as_ptr(), Some(piece_bounds), user);
            sys::rtcSetGeometryIntersectFunction(geometry.0.as_ptr(), Some(piece_intersect));
            sys::rtcSetGeometryOccludedFunction(geometry.0.as_ptr(), Some(piece_occluded));
        }
        self.scene.device.check("user geometry set-up")?;
        self.scene.pieces.push(pieces);
        self.attach(geometry)
    }

    /// Builds the acceleration structure.
    pub fn commit(self) -> Result<Scene, EmbreeError> {
        // SAFETY: valid scene; every geometry attached is committed.
        unsafe { sys::rtcCommitScene(self.scene.handle.as_ptr()) };
        self.scene.device.check("rtcCommitScene")?;
        Ok(self.scene)
    }

    fn new_geometry(&self, kind: sys::RTCGeometryType) -> Result<Geometry, EmbreeError> {
        let device = &self.scene.device;
        // SAFETY: valid device and geometry type.
        let raw = unsafe { sys::rtcNewGeometry(device.raw(), kind) };
        device.check("rtcNewGeometry")?;
        let handle = NonNull::new(raw).ok_or_else(|| bad(self.next_id, "rtcNewGeometry failed"))?;
        // SAFETY: valid geometry; `collect_crossings` has the filter signature and reads only
        // the arguments Embree passes (see there).
        unsafe { sys::rtcSetGeometryIntersectFilterFunction(raw, Some(collect_crossings)) };
        Ok(Geometry(handle))
    }

    /// Copies `items` into a new Embree-owned buffer (which Embree pads as its SIMD loads need).
    ///
    /// # Safety
    /// `T` must have the layout of `format` (`[f32; 4]` for FLOAT4, `[u32; 3]` for UINT3, …).
    unsafe fn fill<T: Copy>(
        &self,
        geometry: &Geometry,
        kind: sys::RTCBufferType,
        format: sys::RTCFormat,
        items: &[T],
    ) -> Result<(), EmbreeError> {
        let device = &self.scene.device;
        // SAFETY: valid geometry; the buffer is `items.len()` elements of `size_of::<T>()`
        // bytes, and `T` is the layout of `format` (the caller's promise).
        unsafe {
            let dst = sys::rtcSetNewGeometryBuffer(
                geometry.0.as_ptr(),
                kind,
                0,
                format,
                size_of::<T>(),
                items.len(),
            );
            device.check("rtcSetNewGeometryBuffer")?;
            if dst.is_null() {
                return Err(bad(self.next_id, "rtcSetNewGeometryBuffer returned null"));
            }
            std::ptr::copy_nonoverlapping(items.as_ptr(), dst as *mut T, items.len());
        }
        Ok(())
    }

    fn attach(&mut self, geometry: Geometry) -> Result<u32, EmbreeError> {
        let id = self.next_id;
        let device = &self.scene.device;
        // SAFETY: valid geometry and scene; the scene takes its own reference, and ours is
        // released when `geometry` drops at the end of this function.
        unsafe {
            sys::rtcCommitGeometry(geometry.0.as_ptr());
            sys::rtcAttachGeometryByID(self.scene.handle.as_ptr(), geometry.0.as_ptr(), id);
        }
        device.check("rtcAttachGeometryByID")?;
        self.next_id += 1;
        Ok(id)
    }
}

/// Our reference to a geometry between creation and attachment (released on drop; the scene
/// holds its own once attached).
struct Geometry(NonNull<sys::RTCGeometryTy>);

impl Drop for Geometry {
    fn drop(&mut self) {
        // SAFETY: handle from rtcNewGeometry, our one reference, released once.
        unsafe { sys::rtcReleaseGeometry(self.0.as_ptr()) };
    }
}

fn check_points(id: u32, points: &[[f32; 4]]) -> Result<(), EmbreeError> {
    match points
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()) || p[3] <= 0.0)
    {
        Some(k) => Err(bad(
            id,
            format!("point {k} {:?} is not finite or has radius ≤ 0", points[k]),
        )),
        None => Ok(()),
    }
}

// ---------------------------------------------------------------------------------------------
// Queries

/// What the filter function does with a candidate hit.
struct Collector<'a> {
    crossings: &'a mut Vec<Crossing>,
    /// Sum of the exact chords of user-geometry pieces, skipping geometry `skip_geometry`.
    length: f64,
    skip_geometry: u32,
    /// Only `length` is wanted: pieces need not record their crossings.
    length_only: bool,
    dir: Vec3,
    /// Candidates within this distance of a stored crossing of the same geometry and the same
    /// sense (entry/exit) are the same crossing reported again (by two segments at a joint, or
    /// hundreds of times by a curve hit at grazing incidence) and are merged.
    merge_distance: f32,
}

#[cfg(not(embree4))]
type BaseContext = sys::RTCIntersectContext;
#[cfg(embree4)]
type BaseContext = sys::RTCRayQueryContext;

/// The context Embree hands back to our filter: Embree's own context first (C layout), then
/// our collector. Null collector: a plain query, every hit is accepted as it comes.
#[repr(C)]
struct QueryContext<'a> {
    base: BaseContext,
    /// Room for context fields a newer Embree 4 than our 4.2 headers may have (4.3 added
    /// `instPrimID`), filled as Embree's initialiser fills them.
    reserved: [u32; 4],
    collector: Option<&'a mut Collector<'a>>,
}

impl<'a> QueryContext<'a> {
    fn new(collector: Option<&'a mut Collector<'a>>) -> Self {
        // SAFETY: both context structs are plain C data for which all-zero is valid; the
        // fields Embree's rtcInit* helpers set are set below.
        let mut base: BaseContext = unsafe { std::mem::zeroed() };
        base.instID.fill(sys::INVALID_ID);
        #[cfg(not(embree4))]
        {
            base.flags = sys::RTCIntersectContextFlags::INCOHERENT;
            base.filter = None;
        }
        Self {
            base,
            reserved: [sys::INVALID_ID; 4],
            collector,
        }
    }

    /// The pointer handed to Embree, taken from the whole struct (not from `base`) so the
    /// filter may reach `collector` through it.
    fn as_ptr(&mut self) -> *mut BaseContext {
        (self as *mut Self).cast()
    }
}

/// `RTCRayHit` with room for hit fields a newer Embree 4 may write (see `QueryContext`).
#[repr(C)]
struct PaddedRayHit {
    rayhit: sys::RTCRayHit,
    reserved: [u32; 4],
}

fn rtc_ray(ray: &Ray) -> sys::RTCRay {
    let (o, d) = (ray.origin(), ray.dir());
    sys::RTCRay {
        org_x: o.x,
        org_y: o.y,
        org_z: o.z,
        tnear: ray.t_min(),
        dir_x: d.x,
        dir_y: d.y,
        dir_z: d.z,
        time: 0.0,
        tfar: ray.t_max(),
        mask: u32::MAX, // Embree 4's default geometry mask is 1, Embree 3's all bits.
        id: 0,
        flags: 0,
    }
}

fn padded_ray_hit(ray: &Ray) -> PaddedRayHit {
    // SAFETY: RTCHit is plain C data; the ids Embree reads are set below.
    let mut hit: sys::RTCHit = unsafe { std::mem::zeroed() };
    hit.geomID = sys::INVALID_ID;
    hit.primID = sys::INVALID_ID;
    hit.instID.fill(sys::INVALID_ID);
    PaddedRayHit {
        rayhit: sys::RTCRayHit {
            ray: rtc_ray(ray),
            hit,
        },
        reserved: [sys::INVALID_ID; 4],
    }
}

/// The per-geometry intersect filter of every geometry we create.
///
/// # Safety
/// Called by Embree only, with `args` valid for the call and `args.context` pointing at the
/// `QueryContext` the query passed (every query path in this file passes one).
unsafe extern "C" fn collect_crossings(args: *const sys::RTCFilterFunctionNArguments) {
    // SAFETY: see the function's contract.
    let args = unsafe { &*args };
    let context = unsafe { &mut *(args.context as *mut QueryContext) };
    let Some(collector) = context.collector.as_deref_mut() else {
        return; // plain query: accept the hit
    };
    if args.N != 1 {
        return; // crossings are only collected by single-ray queries
    }
    // SAFETY: for N = 1 the SOA ray and hit are laid out as RTCRay and RTCHit.
    let (ray, hit) = unsafe {
        (
            &*(args.ray as *const sys::RTCRay),
            &*(args.hit as *const sys::RTCHit),
        )
    };
    let normal = Vec3::new(hit.Ng_x, hit.Ng_y, hit.Ng_z);
    let crossing = Crossing {
        t: ray.tfar,
        geometry: hit.geomID,
        primitive: hit.primID,
        normal,
        entering: normal.dot(collector.dir) < 0.0,
    };
    // A repeat keeps the innermost of the two distances: the latest entry, the earliest exit.
    match collector.crossings.iter_mut().find(|c| {
        c.geometry == crossing.geometry
            && c.entering == crossing.entering
            && (c.t - crossing.t).abs() <= collector.merge_distance
    }) {
        Some(c) if c.entering => c.t = c.t.max(crossing.t),
        Some(c) => c.t = c.t.min(crossing.t),
        None => collector.crossings.push(crossing),
    }
    // SAFETY: valid[0] exists for N = 1; zero rejects the hit so traversal goes on.
    unsafe { *args.valid = 0 };
}

impl Scene {
    /// The device the scene was built on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// The nearest surface in `[t_min, t_max]`.
    pub fn closest(&self, ray: &Ray) -> Option<Crossing> {
        ensure_ftz_daz();
        let mut context = QueryContext::new(None);
        let mut rh = padded_ray_hit(ray);
        self.intersect1(&mut context, &mut rh);
        let hit = &rh.rayhit.hit;
        (hit.geomID != sys::INVALID_ID).then(|| {
            let normal = Vec3::new(hit.Ng_x, hit.Ng_y, hit.Ng_z);
            Crossing {
                t: rh.rayhit.ray.tfar,
                geometry: hit.geomID,
                primitive: hit.primID,
                normal,
                entering: normal.dot(ray.dir()) < 0.0,
            }
        })
    }

    /// Appends to `out` every distinct crossing in `[t_min, t_max]`, in traversal order (not
    /// sorted); repeats within `merge_distance` are dropped (see `Collector`).
    pub fn crossings(&self, ray: &Ray, merge_distance: f32, out: &mut Vec<Crossing>) {
        ensure_ftz_daz();
        let mut collector = Collector {
            crossings: out,
            length: 0.0,
            skip_geometry: sys::INVALID_ID,
            length_only: false,
            dir: ray.dir(),
            merge_distance,
        };
        let mut context = QueryContext::new(Some(&mut collector));
        let mut rh = padded_ray_hit(ray);
        self.intersect1(&mut context, &mut rh);
    }

    /// Sum over user-geometry pieces (see [`SceneBuilder::add_clipped_cylinders`]) of the
    /// exact length of `[t_min, t_max]` inside each, skipping geometry `skip`. Other
    /// geometry's crossings are ignored.
    pub fn pieces_length(&self, ray: &Ray, skip: Option<u32>) -> f64 {
        ensure_ftz_daz();
        let mut ignored = Vec::new();
        let mut collector = Collector {
            crossings: &mut ignored,
            length: 0.0,
            skip_geometry: skip.unwrap_or(sys::INVALID_ID),
            length_only: true,
            dir: ray.dir(),
            merge_distance: 0.0,
        };
        let mut context = QueryContext::new(Some(&mut collector));
        let mut rh = padded_ray_hit(ray);
        self.intersect1(&mut context, &mut rh);
        context.collector.map_or(0.0, |c| c.length)
    }

    /// The alternative to [`crossings`](Self::crossings) (kept to measure it against, see
    /// `docs/bench/embree.md`): one `rtcIntersect1` per crossing, each starting just past the
    /// last. Slower, and it would loop on repeats at one distance without stepping past them.
    pub fn crossings_by_recasting(&self, ray: &Ray, out: &mut Vec<Crossing>) {
        let mut t_min = ray.t_min();
        while let Ok(rest) = Ray::new(ray.origin(), ray.dir(), t_min, ray.t_max()) {
            let Some(c) = self.closest(&rest) else { break };
            out.push(c);
            // The next f32 up (f32::next_up needs Rust 1.86; t ≥ 0 here).
            t_min = f32::from_bits(c.t.max(0.0).to_bits() + 1);
        }
    }

    /// True if any surface lies in `[t_min, t_max]`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        ensure_ftz_daz();
        let mut r = rtc_ray(ray);
        let mut context = QueryContext::new(None);
        // SAFETY: committed scene, valid ray; no occlusion filter is ever set, and the
        // context is ours.
        unsafe {
            #[cfg(not(embree4))]
            sys::rtcOccluded1(self.raw(), context.as_ptr(), &mut r);
            #[cfg(embree4)]
            {
                let mut args = occluded_args(&mut context);
                sys::rtcOccluded1(self.raw(), &mut r, &mut args);
            }
        }
        r.tfar == f32::NEG_INFINITY
    }

    /// [`occluded`](Self::occluded) for up to 16 rays in one packet query.
    pub fn occluded16(&self, rays: &[Ray], out: &mut [bool]) {
        assert!(rays.len() <= 16 && out.len() >= rays.len());
        ensure_ftz_daz();
        // SAFETY: RTCRay16 is plain C data.
        let mut packet: sys::RTCRay16 = unsafe { std::mem::zeroed() };
        let mut valid = Valid16([0; 16]);
        for (k, ray) in rays.iter().enumerate() {
            let r = rtc_ray(ray);
            valid.0[k] = -1;
            packet.org_x[k] = r.org_x;
            packet.org_y[k] = r.org_y;
            packet.org_z[k] = r.org_z;
            packet.tnear[k] = r.tnear;
            packet.dir_x[k] = r.dir_x;
            packet.dir_y[k] = r.dir_y;
            packet.dir_z[k] = r.dir_z;
            packet.tfar[k] = r.tfar;
            packet.mask[k] = r.mask;
        }
        let mut context = QueryContext::new(None);
        // SAFETY: committed scene; `valid` marks the filled lanes and is 64-byte aligned as
        // Embree's 16-wide loads require.
        unsafe {
            #[cfg(not(embree4))]
            sys::rtcOccluded16(valid.0.as_ptr(), self.raw(), context.as_ptr(), &mut packet);
            #[cfg(embree4)]
            {
                let mut args = occluded_args(&mut context);
                sys::rtcOccluded16(valid.0.as_ptr(), self.raw(), &mut packet, &mut args);
            }
        }
        for (k, o) in out.iter_mut().take(rays.len()).enumerate() {
            *o = packet.tfar[k] == f32::NEG_INFINITY;
        }
    }

    fn intersect1(&self, context: &mut QueryContext, rh: &mut PaddedRayHit) {
        // SAFETY: committed scene; `rh` has room for any RTCRayHit layout of Embree 4.x, and the
        // context is the QueryContext our filter expects.
        unsafe {
            #[cfg(not(embree4))]
            sys::rtcIntersect1(self.raw(), context.as_ptr(), &mut rh.rayhit);
            #[cfg(embree4)]
            {
                let mut args: sys::RTCIntersectArguments = std::mem::zeroed();
                args.flags = sys::RTCRayQueryFlags::INCOHERENT;
                args.feature_mask = sys::RTCFeatureFlags::RTC_FEATURE_FLAG_ALL;
                args.context = context.as_ptr();
                sys::rtcIntersect1(self.raw(), &mut rh.rayhit, &mut args);
            }
        }
    }

    fn raw(&self) -> sys::RTCScene {
        self.handle.as_ptr()
    }
}

#[repr(C, align(64))]
struct Valid16([i32; 16]);

/// # Safety
/// Called by Embree with the user pointer set in `add_clipped_cylinders` (a `YarnPieces`) and
/// a primID below its length.
unsafe extern "C" fn piece_bounds(args: *const sys::RTCBoundsFunctionArguments) {
    // SAFETY: see the contract.
    let args = unsafe { &*args };
    let pieces = unsafe { &*(args.geometryUserPtr as *const YarnPieces) };
    let piece = &pieces.piece(args.primID as usize);
    let (lo, hi) = segments::bounds(piece);
    let out = unsafe { &mut *args.bounds_o };
    (out.lower_x, out.lower_y, out.lower_z) = (lo.x, lo.y, lo.z);
    (out.upper_x, out.upper_y, out.upper_z) = (hi.x, hi.y, hi.z);
}

/// Intersect callback of the pieces: with a collector, adds the piece's chord to the sum (or
/// its surface points to the crossings) and reports nothing, so traversal visits every piece
/// on the ray; without, reports the nearest surface point as a hit.
///
/// # Safety
/// Called by Embree only: valid arguments, user pointer and primID as for `piece_bounds`,
/// and `args.context` our `QueryContext` (every query path passes one).
unsafe extern "C" fn piece_intersect(args: *const sys::RTCIntersectFunctionNArguments) {
    // SAFETY: see the contract; for N = 1 the SOA ray-hit is laid out as RTCRayHit.
    let args = unsafe { &*args };
    if args.N != 1 || unsafe { *args.valid } == 0 {
        return;
    }
    let pieces = unsafe { &*(args.geometryUserPtr as *const YarnPieces) };
    let piece = &pieces.piece(args.primID as usize);
    let context = unsafe { &mut *(args.context as *mut QueryContext) };
    let rh = unsafe { &mut *(args.rayhit as *mut sys::RTCRayHit) };
    let o = Vec3::new(rh.ray.org_x, rh.ray.org_y, rh.ray.org_z);
    let d = Vec3::new(rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z);
    let (t_min, t_max) = (rh.ray.tnear, rh.ray.tfar);
    match context.collector.as_deref_mut() {
        Some(c) => {
            if args.geomID != c.skip_geometry {
                c.length += segments::chord_length(piece, o, d, t_min, t_max);
            }
            if c.length_only {
                return;
            }
            for h in segments::surface_hits(piece, o, d, t_min, t_max) {
                c.crossings.push(Crossing {
                    t: h.t,
                    geometry: args.geomID,
                    primitive: args.primID,
                    normal: h.normal,
                    entering: h.normal.dot(d) < 0.0,
                });
            }
        }
        None => {
            if let Some(h) = segments::surface_hits(piece, o, d, t_min, t_max).next() {
                rh.ray.tfar = h.t;
                rh.hit.Ng_x = h.normal.x;
                rh.hit.Ng_y = h.normal.y;
                rh.hit.Ng_z = h.normal.z;
                rh.hit.u = 0.0;
                rh.hit.v = 0.0;
                rh.hit.primID = args.primID;
                rh.hit.geomID = args.geomID;
                rh.hit.instID[0] = sys::INVALID_ID;
            }
        }
    }
}

/// # Safety
/// As for `piece_intersect`; for N = 1 the SOA ray is laid out as RTCRay.
unsafe extern "C" fn piece_occluded(args: *const sys::RTCOccludedFunctionNArguments) {
    // SAFETY: see the contract.
    let args = unsafe { &*args };
    if args.N != 1 || unsafe { *args.valid } == 0 {
        return;
    }
    let pieces = unsafe { &*(args.geometryUserPtr as *const YarnPieces) };
    let piece = &pieces.piece(args.primID as usize);
    let ray = unsafe { &mut *(args.ray as *mut sys::RTCRay) };
    let o = Vec3::new(ray.org_x, ray.org_y, ray.org_z);
    let d = Vec3::new(ray.dir_x, ray.dir_y, ray.dir_z);
    if segments::surface_hits(piece, o, d, ray.tnear, ray.tfar)
        .next()
        .is_some()
    {
        ray.tfar = f32::NEG_INFINITY;
    }
}

#[cfg(embree4)]
fn occluded_args(context: &mut QueryContext) -> sys::RTCOccludedArguments {
    // SAFETY: plain C data; the fields rtcInitOccludedArguments sets are set here.
    let mut args: sys::RTCOccludedArguments = unsafe { std::mem::zeroed() };
    args.flags = sys::RTCRayQueryFlags::INCOHERENT;
    args.feature_mask = sys::RTCFeatureFlags::RTC_FEATURE_FLAG_ALL;
    args.context = context.as_ptr();
    args
}
