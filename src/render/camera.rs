//! Cameras: where the eye is, where it looks, and which ray leaves it through each pixel.
//!
//! Scene frame as everywhere in the crate: x east, y north, z up, millimetres; the fabric lies
//! in `z ≈ 0` facing `+z`. Image pixels are row-major from the top-left; pixel `(px, py)`
//! covers `[px, px + 1] × [py, py + 1]` of the image plane, so its centre is at offset
//! `(0.5, 0.5)`.
//!
//! [`View`] gives the paper's two viewpoints, framed on the fabric's bounds by
//! [`Camera::framing`]: straight down, and 45° oblique from the south.

use crate::rays::Ray;
use glam::DVec3;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_pcg::Pcg64Mcg;
use thiserror::Error;

/// How the image plane maps to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// A pinhole with this vertical field of view, degrees (0, 180).
    Perspective {
        /// Vertical field of view, degrees.
        vertical_fov_deg: f64,
    },
    /// Parallel rays; the image spans this height in mm.
    Orthographic {
        /// Height the image spans, mm.
        height_mm: f64,
    },
}

/// Why a camera could not be set up.
#[derive(Debug, Error, PartialEq)]
pub enum CameraError {
    /// The image size is 0 or above [`super::image::MAX_SIDE`].
    #[error("image size {width} × {height}: both sides must be 1 to {max}", max = super::image::MAX_SIDE)]
    Size {
        /// Width given, pixels.
        width: usize,
        /// Height given, pixels.
        height: usize,
    },
    /// Eye and target are equal or not finite.
    #[error("camera eye {eye} and target {target} must be finite and distinct")]
    Placement {
        /// The eye, mm.
        eye: DVec3,
        /// The point looked at, mm.
        target: DVec3,
    },
    /// The up vector (held) is zero, not finite or parallel to the view direction.
    #[error("camera up vector {0} is zero, not finite or parallel to the view direction")]
    Up(DVec3),
    /// The field of view (held, degrees) is not strictly between 0° and 180°.
    #[error("field of view {0}° must lie strictly between 0° and 180°")]
    FieldOfView(f64),
    /// The orthographic height (held, mm) is not a positive number.
    #[error("orthographic height {0} mm must be a positive number")]
    OrthographicHeight(f64),
    /// A `--region` that holds none of the scene.
    #[error(
        "region {region} (mm) holds none of the fabric, which spans x {} to {}, y {} to {}",
        lo.x, hi.x, lo.y, hi.y
    )]
    Region {
        /// The region asked for.
        region: Region,
        /// The scene's lower corner, mm.
        lo: DVec3,
        /// Its upper corner, mm.
        hi: DVec3,
    },
    /// The scene bounds are empty or not finite.
    #[error("scene bounds {lo} – {hi} are empty or not finite")]
    Bounds {
        /// Lower corner, mm.
        lo: DVec3,
        /// Upper corner, mm.
        hi: DVec3,
    },
}

/// The paper shows the fabric from two viewpoints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Straight down onto the fabric, north up in the image.
    Top,
    /// From the south, 45° above the fabric's plane, looking at its centre.
    Oblique,
}

impl View {
    /// Short stable name, used in file names (`paper-1200-top.exr`).
    pub fn name(self) -> &'static str {
        match self {
            View::Top => "top",
            View::Oblique => "oblique",
        }
    }

    /// Unit direction from the fabric's centre towards the eye, and the world direction that
    /// should point up in the image.
    fn placement(self) -> (DVec3, DVec3) {
        match self {
            View::Top => (DVec3::Z, DVec3::Y),
            View::Oblique => {
                let (s, c) = 45f64.to_radians().sin_cos();
                (DVec3::new(0.0, -c, s), DVec3::Z)
            }
        }
    }
}

/// A camera placed by hand (`--camera EYE:TARGET[:FOV]`): eye and target in mm, the vertical
/// field of view of its pinhole in degrees. Up in the image is +z (north, +y, when looking
/// straight down or up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LookAt {
    /// Where the eye is, mm.
    pub eye: DVec3,
    /// The point it looks at, mm (the image's centre).
    pub target: DVec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
}

impl std::str::FromStr for LookAt {
    type Err = String;

    /// `EX,EY,EZ:TX,TY,TZ[:FOV]`, mm and degrees (default [`DEFAULT_FOV_DEG`]).
    fn from_str(spec: &str) -> Result<Self, String> {
        let point = |text: &str, what: &str| -> Result<DVec3, String> {
            let v: Vec<f64> = text
                .split(',')
                .map(|x| x.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| format!("{what} `{text}`: {e}"))?;
            match v[..] {
                [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(DVec3::new(x, y, z)),
                _ => Err(format!(
                    "{what} `{text}` must be three finite numbers x,y,z (mm)"
                )),
            }
        };
        let parts: Vec<&str> = spec.split(':').collect();
        let (eye, target, fov) = match parts[..] {
            [e, t] => (e, t, None),
            [e, t, f] => (e, t, Some(f)),
            _ => {
                return Err(format!(
                    "`{spec}`: expected EYE_X,EYE_Y,EYE_Z:TARGET_X,TARGET_Y,TARGET_Z[:FOV_DEG]"
                ));
            }
        };
        let fov_deg = match fov {
            None => DEFAULT_FOV_DEG,
            Some(f) => f
                .trim()
                .parse()
                .map_err(|e| format!("field of view `{f}`: {e}"))?,
        };
        Ok(Self {
            eye: point(eye, "eye")?,
            target: point(target, "target")?,
            fov_deg,
        })
    }
}

/// A rectangle of the fabric's plane that a preset view frames instead of the whole fabric
/// (`--region X0,Y0,X1,Y1`, mm): part of a large cloth at a pixel size that shows its yarns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    /// West and south edges, mm.
    pub min: glam::DVec2,
    /// East and north edges, mm.
    pub max: glam::DVec2,
}

impl Region {
    /// The box a preset frames for this region of a scene within `bounds`: the region across,
    /// the scene's own height. Refused when the region holds none of the scene.
    pub fn frame(&self, bounds: (DVec3, DVec3)) -> Result<(DVec3, DVec3), CameraError> {
        let (lo, hi) = bounds;
        let overlaps =
            self.min.x < hi.x && self.max.x > lo.x && self.min.y < hi.y && self.max.y > lo.y;
        if !overlaps {
            return Err(CameraError::Region {
                region: *self,
                lo,
                hi,
            });
        }
        Ok((self.min.extend(lo.z), self.max.extend(hi.z)))
    }
}

impl std::fmt::Display for Region {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{},{},{},{}",
            self.min.x, self.min.y, self.max.x, self.max.y
        )
    }
}

impl std::str::FromStr for Region {
    type Err = String;

    /// `X0,Y0,X1,Y1`, mm: finite, with `X0 < X1` and `Y0 < Y1`.
    fn from_str(spec: &str) -> Result<Self, String> {
        let v: Vec<f64> = spec
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("`{spec}`: {e}"))?;
        let [x0, y0, x1, y1] = v[..] else {
            return Err(format!("`{spec}`: expected four numbers X0,Y0,X1,Y1 (mm)"));
        };
        if !v.iter().all(|c| c.is_finite()) {
            return Err(format!("`{spec}`: the corners must be finite"));
        }
        if !(x0 < x1 && y0 < y1) {
            return Err(format!(
                "`{spec}`: the region must have X0 < X1 and Y0 < Y1 (west–south corner first)"
            ));
        }
        Ok(Self {
            min: glam::DVec2::new(x0, y0),
            max: glam::DVec2::new(x1, y1),
        })
    }
}

/// Where an image is seen from: one of the paper's [`View`]s, framed on the scene, or a camera
/// placed by hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Viewpoint {
    /// A preset framed on the scene's bounds ([`Camera::framing`]).
    Preset(View),
    /// A camera placed by hand.
    LookAt(LookAt),
}

impl Viewpoint {
    /// Short stable name, used in file names: the preset's, or `camera`.
    pub fn name(&self) -> &'static str {
        match self {
            Viewpoint::Preset(view) => view.name(),
            Viewpoint::LookAt(_) => "camera",
        }
    }

    /// The camera for an image of `width × height` of a scene within `bounds`: perspective, or
    /// parallel with `orthographic`. An orthographic image spans `ortho_width_mm` across when
    /// given; otherwise a preset covers the bounds and a hand-placed camera spans what its
    /// pinhole would show at the target.
    pub fn camera(
        &self,
        bounds: (DVec3, DVec3),
        orthographic: bool,
        ortho_width_mm: Option<f64>,
        width: usize,
        height: usize,
    ) -> Result<Camera, CameraError> {
        let aspect = width as f64 / height.max(1) as f64;
        let ortho_height = ortho_width_mm.map(|w| w / aspect);
        match *self {
            Viewpoint::Preset(view) => {
                let mut camera = Camera::framing(view, bounds, orthographic, width, height)?;
                if let (true, Some(height_mm)) = (orthographic, ortho_height) {
                    camera = Camera::look_at(
                        camera.eye,
                        camera.eye + camera.forward,
                        camera.up,
                        Projection::Orthographic { height_mm },
                        width,
                        height,
                    )?;
                }
                Ok(camera)
            }
            Viewpoint::LookAt(LookAt {
                eye,
                target,
                fov_deg,
            }) => {
                let view = target - eye;
                let vertical = view.normalize_or_zero().z.abs() > 1.0 - 1e-9;
                let up = if vertical { DVec3::Y } else { DVec3::Z };
                let projection = if orthographic {
                    let at_target = 2.0 * view.length() * (fov_deg.to_radians() / 2.0).tan();
                    Projection::Orthographic {
                        height_mm: ortho_height.unwrap_or(at_target),
                    }
                } else {
                    Projection::Perspective {
                        vertical_fov_deg: fov_deg,
                    }
                };
                Camera::look_at(eye, target, up, projection, width, height)
            }
        }
    }
}

/// Vertical field of view of the default pinhole, degrees: a moderate telephoto, so that
/// perspective foreshortening across the sample stays small, as in a photograph of cloth.
pub const DEFAULT_FOV_DEG: f64 = 30.0;

/// Fraction of the image left free around the framed bounds, on each side.
const FRAMING_MARGIN: f64 = 0.03;

/// A camera: eye, orthonormal basis and projection, for an image of `width × height` pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    eye: DVec3,
    /// Unit view direction.
    forward: DVec3,
    /// Unit image-plane axes: `right` along +px, `up` along −py.
    right: DVec3,
    up: DVec3,
    projection: Projection,
    width: usize,
    height: usize,
}

impl Camera {
    /// A camera at `eye` looking at `target`, with `up` (not parallel to the view) up in the image.
    pub fn look_at(
        eye: DVec3,
        target: DVec3,
        up: DVec3,
        projection: Projection,
        width: usize,
        height: usize,
    ) -> Result<Self, CameraError> {
        if width == 0
            || height == 0
            || width > super::image::MAX_SIDE
            || height > super::image::MAX_SIDE
        {
            return Err(CameraError::Size { width, height });
        }
        let view = target - eye;
        if !(eye.is_finite() && target.is_finite() && view.length_squared() > 0.0) {
            return Err(CameraError::Placement { eye, target });
        }
        match projection {
            Projection::Perspective {
                vertical_fov_deg: f,
            } if !(f > 0.0 && f < 180.0) => {
                return Err(CameraError::FieldOfView(f));
            }
            Projection::Orthographic { height_mm: h } if !(h.is_finite() && h > 0.0) => {
                return Err(CameraError::OrthographicHeight(h));
            }
            _ => {}
        }
        let forward = view.normalize();
        let right = forward.cross(up);
        if !(right.is_finite() && right.length_squared() > 1e-12) {
            return Err(CameraError::Up(up));
        }
        let right = right.normalize();
        Ok(Self {
            eye,
            forward,
            right,
            up: right.cross(forward),
            projection,
            width,
            height,
        })
    }

    /// A camera for `view` that frames the box `bounds` (mm) as tightly as the image's aspect
    /// allows, with a small margin: for a pinhole, the distance is the least that keeps all
    /// eight corners inside the frustum; orthographically, the height covers them.
    pub fn framing(
        view: View,
        bounds: (DVec3, DVec3),
        orthographic: bool,
        width: usize,
        height: usize,
    ) -> Result<Self, CameraError> {
        let (lo, hi) = bounds;
        if !(lo.is_finite() && hi.is_finite() && lo.cmple(hi).all()) {
            return Err(CameraError::Bounds { lo, hi });
        }
        let centre = 0.5 * (lo + hi);
        let (to_eye, up_hint) = view.placement();
        let aspect = width as f64 / height.max(1) as f64;
        // The basis depends only on the direction, so find it with a unit-distance camera.
        let probe = Self::look_at(
            centre + to_eye,
            centre,
            up_hint,
            Projection::Orthographic { height_mm: 1.0 },
            width,
            height,
        )?;
        let corners = (0..8).map(|i| {
            let pick = |bit: usize, a: f64, b: f64| if i & bit == 0 { a } else { b };
            DVec3::new(
                pick(1, lo.x, hi.x),
                pick(2, lo.y, hi.y),
                pick(4, lo.z, hi.z),
            ) - centre
        });
        let scale = 1.0 + 2.0 * FRAMING_MARGIN;
        let radius = (hi - lo).length().max(1e-3);
        if orthographic {
            let half = corners
                .map(|c| c.dot(probe.up).abs().max(c.dot(probe.right).abs() / aspect))
                .fold(0.0, f64::max);
            let height_mm = (2.0 * half * scale).max(1e-3);
            // Far enough back that nothing of the box lies behind the eye.
            let eye = centre + to_eye * 2.0 * radius;
            return Self::look_at(
                eye,
                centre,
                up_hint,
                Projection::Orthographic { height_mm },
                width,
                height,
            );
        }
        let tan_v = (DEFAULT_FOV_DEG.to_radians() / 2.0).tan() / scale;
        let tan_h = tan_v * aspect;
        // A corner at camera coordinates (r, u, f) relative to the centre is inside when
        // |r| ≤ tan_h (d + f) and |u| ≤ tan_v (d + f), d the eye's distance from the centre.
        let distance = corners
            .map(|c| {
                let f = c.dot(probe.forward);
                (c.dot(probe.right).abs() / tan_h - f).max(c.dot(probe.up).abs() / tan_v - f)
            })
            .fold(1e-3, f64::max);
        Self::look_at(
            centre + to_eye * distance,
            centre,
            up_hint,
            Projection::Perspective {
                vertical_fov_deg: DEFAULT_FOV_DEG,
            },
            width,
            height,
        )
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Position of the eye (the pinhole; for orthographic, the centre of the image plane), mm.
    pub fn eye(&self) -> DVec3 {
        self.eye
    }
    /// Unit view direction.
    pub fn forward(&self) -> DVec3 {
        self.forward
    }
    /// Unit image-plane axis pointing up in the image.
    pub fn up(&self) -> DVec3 {
        self.up
    }
    /// How rays leave the eye.
    pub fn projection(&self) -> Projection {
        self.projection
    }

    /// OpenEXR's `worldToCamera` for this camera: a point (mm) times the matrix, in Imath's
    /// row-vector convention (translation in the last row), gives camera space, which is
    /// left-handed with x right, y up and z forward, as OpenEXR defines it (and as the camera's
    /// own axes are).
    pub fn world_to_camera(&self) -> [[f64; 4]; 4] {
        let (r, u, f, e) = (self.right, self.up, self.forward, self.eye);
        [
            [r.x, u.x, f.x, 0.0],
            [r.y, u.y, f.y, 0.0],
            [r.z, u.z, f.z, 0.0],
            [-r.dot(e), -u.dot(e), -f.dot(e), 1.0],
        ]
    }

    /// OpenEXR's `worldToNDC`: [`world_to_camera`](Self::world_to_camera) followed by the
    /// projection, so that after the division by `w` the image spans `[−1, 1]` in x (left to
    /// right) and in y (bottom to top); `z` is the distance along the view direction.
    pub fn world_to_ndc(&self) -> [[f64; 4]; 4] {
        let aspect = self.width as f64 / self.height as f64;
        let (half_height, w_from_z) = match self.projection {
            Projection::Perspective { vertical_fov_deg } => {
                ((vertical_fov_deg.to_radians() / 2.0).tan(), 1.0)
            }
            Projection::Orthographic { height_mm } => (height_mm / 2.0, 0.0),
        };
        let projection = [
            [1.0 / (half_height * aspect), 0.0, 0.0, 0.0],
            [0.0, 1.0 / half_height, 0.0, 0.0],
            [0.0, 0.0, 1.0, w_from_z],
            [0.0, 0.0, 0.0, 1.0 - w_from_z],
        ];
        let a = self.world_to_camera();
        std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..4).map(|k| a[i][k] * projection[k][j]).sum())
        })
    }

    /// The ray through image point `(px + offset[0], py + offset[1])`; `offset = [0.5, 0.5]`
    /// is the pixel's centre. Built in `f64` and rounded once.
    pub fn ray(&self, px: usize, py: usize, offset: [f64; 2]) -> Ray {
        let h = self.height as f64;
        // Image-plane coordinates in units of half the image height, +y up.
        let sx = (2.0 * (px as f64 + offset[0]) - self.width as f64) / h;
        let sy = (h - 2.0 * (py as f64 + offset[1])) / h;
        let (origin, dir) = match self.projection {
            Projection::Perspective { vertical_fov_deg } => {
                let t = (vertical_fov_deg.to_radians() / 2.0).tan();
                let d = self.forward + self.right * (sx * t) + self.up * (sy * t);
                (self.eye, d)
            }
            Projection::Orthographic { height_mm } => {
                let half = height_mm / 2.0;
                let o = self.eye + self.right * (sx * half) + self.up * (sy * half);
                (o, self.forward)
            }
        };
        Ray::infinite(origin.as_vec3(), dir.as_vec3())
            .expect("a validated camera gives finite rays with non-zero directions")
    }
}

/// Sub-pixel sample positions of one pixel, each in `[0, 1)²`.
///
/// One sample is the pixel centre. `n > 1` samples are stratified in both axes (N-rooks:
/// sample `i` lies in column stratum `i` and row stratum `π(i)` of an `n × n` grid, jittered
/// within it), from a generator seeded by `seed` and the pixel's index alone: the pattern does
/// not depend on which thread renders the pixel, or in what order.
pub fn pixel_samples(n: usize, seed: u64, pixel: u64) -> Vec<[f64; 2]> {
    pixel_sample_batches(1, n, seed, pixel)
}

/// `batches` independent sets of [`pixel_samples`]' N-rooks pattern, `per_batch` samples each,
/// one after the other (a set of one sample is uniform over the pixel; one sample in all is the
/// pixel centre, as for [`pixel_samples`]).
///
/// Stratification lowers the variance of a pixel's mean below what the spread of its samples
/// says, so that spread overstates the noise (by 14–25 % in the reference's images). The means
/// of independent batches scatter by exactly their variance: the reference takes its standard
/// error from them.
pub fn pixel_sample_batches(
    batches: usize,
    per_batch: usize,
    seed: u64,
    pixel: u64,
) -> Vec<[f64; 2]> {
    if batches * per_batch <= 1 {
        return vec![[0.5, 0.5]];
    }
    let mut rng = pixel_rng(seed, pixel);
    (0..batches)
        .flat_map(|_| n_rooks(per_batch, &mut rng))
        .collect()
}

/// The generator of one pixel's sub-pixel positions: SplitMix64-style mixing of seed and
/// pixel, so that neighbouring pixels get unrelated streams.
fn pixel_rng(seed: u64, pixel: u64) -> Pcg64Mcg {
    let mut z = seed ^ pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    Pcg64Mcg::seed_from_u64(z ^ (z >> 31))
}

/// `n` jittered N-rooks positions in `[0, 1)²`.
fn n_rooks(n: usize, rng: &mut Pcg64Mcg) -> Vec<[f64; 2]> {
    use rand::Rng;
    let mut rows: Vec<usize> = (0..n).collect();
    rows.shuffle(rng);
    let cell = 1.0 / n as f64;
    rows.into_iter()
        .enumerate()
        .map(|(col, row)| {
            [
                (col as f64 + rng.random::<f64>()) * cell,
                (row as f64 + rng.random::<f64>()) * cell,
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fabric_box() -> (DVec3, DVec3) {
        (DVec3::new(-10.0, -5.0, -0.4), DVec3::new(10.0, 5.0, 0.4))
    }

    #[test]
    fn centre_pixel_ray_looks_at_the_target() {
        let cam = Camera::framing(View::Oblique, fabric_box(), false, 101, 51).unwrap();
        let ray = cam.ray(50, 25, [0.5, 0.5]);
        let to_centre = (-cam.eye()).normalize().as_vec3();
        assert!(ray.dir().dot(to_centre) > 1.0 - 1e-6);
        // 45° above the plane, from the south.
        assert!((cam.forward().z + 45f64.to_radians().sin()).abs() < 1e-12);
        assert!(cam.forward().y > 0.0);
    }

    #[test]
    fn framing_keeps_every_corner_inside_and_touches_one_side() {
        for view in [View::Top, View::Oblique] {
            for ortho in [false, true] {
                let (w, h) = (64, 48);
                let cam = Camera::framing(view, fabric_box(), ortho, w, h).unwrap();
                let (lo, hi) = fabric_box();
                // Project each corner back to pixel coordinates.
                let mut max_extent: f64 = 0.0;
                for i in 0..8 {
                    let pick = |bit: usize, a: f64, b: f64| if i & bit == 0 { a } else { b };
                    let c = DVec3::new(
                        pick(1, lo.x, hi.x),
                        pick(2, lo.y, hi.y),
                        pick(4, lo.z, hi.z),
                    );
                    let rel = c - cam.eye;
                    let f = rel.dot(cam.forward);
                    assert!(f > 0.0, "{view:?} corner behind the eye");
                    let (sx, sy) = match cam.projection {
                        Projection::Perspective { vertical_fov_deg } => {
                            let t = (vertical_fov_deg.to_radians() / 2.0).tan();
                            (rel.dot(cam.right) / (f * t), rel.dot(cam.up) / (f * t))
                        }
                        Projection::Orthographic { height_mm } => (
                            rel.dot(cam.right) / (height_mm / 2.0),
                            rel.dot(cam.up) / (height_mm / 2.0),
                        ),
                    };
                    let aspect = w as f64 / h as f64;
                    assert!(sx.abs() <= aspect + 1e-9 && sy.abs() <= 1.0 + 1e-9);
                    max_extent = max_extent.max((sx / aspect).abs()).max(sy.abs());
                }
                // Tight: the outermost corner sits at the margin.
                let expected = 1.0 / (1.0 + 2.0 * FRAMING_MARGIN);
                assert!(
                    (max_extent - expected).abs() < 1e-9,
                    "{view:?} {ortho}: {max_extent}"
                );
            }
        }
    }

    #[test]
    fn top_view_has_north_up_and_east_right() {
        let cam = Camera::framing(View::Top, fabric_box(), false, 32, 32).unwrap();
        let top = cam.ray(16, 0, [0.5, 0.5]).dir();
        let right = cam.ray(31, 16, [0.5, 0.5]).dir();
        assert!(top.y > 0.0 && right.x > 0.0);
        assert!(cam.forward().z < -1.0 + 1e-12);
    }

    #[test]
    fn bad_cameras_are_refused() {
        let p = Projection::Perspective {
            vertical_fov_deg: 30.0,
        };
        let e = Camera::look_at(DVec3::Z, DVec3::ZERO, DVec3::Z, p, 8, 8);
        assert_eq!(e, Err(CameraError::Up(DVec3::Z)));
        let e = Camera::look_at(DVec3::Z, DVec3::Z, DVec3::Y, p, 8, 8);
        assert!(matches!(e, Err(CameraError::Placement { .. })));
        let bad_fov = Projection::Perspective {
            vertical_fov_deg: 180.0,
        };
        let e = Camera::look_at(DVec3::Z, DVec3::ZERO, DVec3::Y, bad_fov, 8, 8);
        assert_eq!(e, Err(CameraError::FieldOfView(180.0)));
        let e = Camera::look_at(DVec3::Z, DVec3::ZERO, DVec3::Y, p, 0, 8);
        assert!(matches!(e, Err(CameraError::Size { .. })));
        let nan = (DVec3::NAN, DVec3::ONE);
        assert!(Camera::framing(View::Top, nan, false, 8, 8).is_err());
    }

    #[test]
    fn a_region_frames_its_rectangle_at_the_fabric_s_height_and_is_refused_off_it() {
        let bounds = (DVec3::new(-10.0, -8.0, -0.3), DVec3::new(10.0, 8.0, 0.3));
        let region: Region = "2, -1, 6, 3".parse().unwrap();
        assert_eq!(region.to_string(), "2,-1,6,3");
        let framed = region.frame(bounds).unwrap();
        assert_eq!(
            framed,
            (DVec3::new(2.0, -1.0, -0.3), DVec3::new(6.0, 3.0, 0.3))
        );
        // The top view of it looks down at the region's centre and spans its 4 mm.
        let camera = Camera::framing(View::Top, framed, true, 64, 64).unwrap();
        let ray = camera.ray(32, 32, [0.0, 0.0]);
        let at = ray.origin() - ray.dir() * (ray.origin().z / ray.dir().z);
        assert!(
            (at.x - 4.0).abs() < 1e-4 && (at.y - 1.0).abs() < 1e-4,
            "{at}"
        );
        let Projection::Orthographic { height_mm } = camera.projection() else {
            panic!("orthographic")
        };
        assert!((height_mm - 4.0 * (1.0 + 2.0 * FRAMING_MARGIN)).abs() < 1e-9);

        let outside: Region = "11,0,12,1".parse().unwrap();
        let e = outside.frame(bounds).unwrap_err();
        assert!(matches!(e, CameraError::Region { .. }));
        assert!(e.to_string().contains("holds none of the fabric"), "{e}");
        for bad in ["1,2,3", "1,2,3,x", "3,0,1,1", "0,0,1,NaN", "0,1,1,1"] {
            assert!(bad.parse::<Region>().is_err(), "{bad}");
        }
    }

    #[test]
    fn samples_are_stratified_and_depend_only_on_seed_and_pixel() {
        assert_eq!(pixel_samples(1, 7, 3), vec![[0.5, 0.5]]);
        let n = 9;
        let s = pixel_samples(n, 7, 12345);
        assert_eq!(s, pixel_samples(n, 7, 12345));
        assert_ne!(s, pixel_samples(n, 7, 12346));
        let mut cols: Vec<usize> = s.iter().map(|p| (p[0] * n as f64) as usize).collect();
        let mut rows: Vec<usize> = s.iter().map(|p| (p[1] * n as f64) as usize).collect();
        cols.sort();
        rows.sort();
        assert_eq!(cols, (0..n).collect::<Vec<_>>());
        assert_eq!(rows, (0..n).collect::<Vec<_>>());
    }

    /// A point on a pixel's ray lands, through `worldToNDC`, on that pixel's NDC position, for
    /// both projections; `worldToCamera` puts it straight ahead at its distance.
    #[test]
    fn world_to_ndc_maps_a_pixel_s_ray_to_its_position() {
        let row = |p: DVec3, m: &[[f64; 4]; 4]| -> [f64; 4] {
            std::array::from_fn(|j| p.x * m[0][j] + p.y * m[1][j] + p.z * m[2][j] + m[3][j])
        };
        for projection in [
            Projection::Perspective {
                vertical_fov_deg: 30.0,
            },
            Projection::Orthographic { height_mm: 3.0 },
        ] {
            let eye = DVec3::new(1.0, -4.0, 3.0);
            let camera = Camera::look_at(eye, DVec3::ZERO, DVec3::Z, projection, 40, 20).unwrap();
            let (px, py) = (31, 4);
            let ray = camera.ray(px, py, [0.5, 0.5]);
            let point = ray.origin().as_dvec3() + 2.5 * ray.dir().as_dvec3().normalize();
            let [x, y, _, w] = row(point, &camera.world_to_ndc());
            let ndc = (x / w, y / w);
            let want = (
                (px as f64 + 0.5) / 40.0 * 2.0 - 1.0,
                1.0 - (py as f64 + 0.5) / 20.0 * 2.0,
            );
            assert!(
                (ndc.0 - want.0).abs() < 1e-5 && (ndc.1 - want.1).abs() < 1e-5,
                "{ndc:?} vs {want:?}"
            );
            let centre = row(eye + 2.0 * camera.forward(), &camera.world_to_camera());
            assert!((centre[0].abs() + centre[1].abs()) < 1e-9 && (centre[2] - 2.0).abs() < 1e-9);
        }
    }

    #[test]
    fn a_hand_placed_camera_parses_and_looks_where_it_is_told() {
        let spec: LookAt = "0,-10,5:0,0,0:20".parse().unwrap();
        assert_eq!(spec.eye, DVec3::new(0.0, -10.0, 5.0));
        assert_eq!(spec.fov_deg, 20.0);
        let default_fov: LookAt = "1,2,3:0,0,0".parse().unwrap();
        assert_eq!(default_fov.fov_deg, DEFAULT_FOV_DEG);
        for bad in [
            "1,2:0,0,0",
            "1,2,3",
            "1,2,3:0,0,nan",
            "a,b,c:0,0,0",
            "1,2,3:0,0,0:x:y",
        ] {
            assert!(bad.parse::<LookAt>().is_err(), "{bad}");
        }
        let bounds = (DVec3::splat(-1.0), DVec3::splat(1.0));
        let camera = Viewpoint::LookAt(spec)
            .camera(bounds, false, None, 64, 32)
            .unwrap();
        let centre = camera.ray(31, 15, [1.0, 1.0]);
        let to_target = (spec.target - spec.eye).normalize();
        assert!((centre.dir().as_dvec3().normalize() - to_target).length() < 1e-6);
        // Straight down: north up in the image; orthographic: the given width.
        let down: LookAt = "0,0,10:0,0,0".parse().unwrap();
        let ortho = Viewpoint::LookAt(down)
            .camera(bounds, true, Some(8.0), 64, 32)
            .unwrap();
        assert_eq!(ortho.up(), DVec3::Y);
        assert_eq!(
            ortho.projection(),
            Projection::Orthographic { height_mm: 4.0 }
        );
        // The same eye and target twice is refused, as for any camera.
        let nowhere: LookAt = "1,1,1:1,1,1".parse().unwrap();
        assert!(
            Viewpoint::LookAt(nowhere)
                .camera(bounds, false, None, 8, 8)
                .is_err()
        );
    }
}
