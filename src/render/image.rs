//! Rendered images on disk: linear-light OpenEXR with named extra layers and string metadata,
//! and sRGB PNG previews.
//!
//! The EXR is the result: 32-bit float, scene-linear Rec. 709 / sRGB primaries, ZIP-compressed
//! scan lines. The beauty image is the `R`, `G`, `B` channels; extra layers follow the usual
//! `layer.channel` naming (`L1.R`, `L2.G`, `shadow.Y`, …) in the same part, which compositing
//! tools show as separate layers. Metadata are EXR `string` attributes holding UTF-8.
//!
//! The PNG is only a preview: exposure in stops, clip to [0, 1], then the sRGB transfer
//! function of IEC 61966-2-1, 8 bits per channel.
//!
//! Both are written atomically (`crate::io::write_atomically`): a reader never sees a
//! half-written file.

use exr::prelude::{self as x, ReadChannels, ReadLayers, WritableImage};
use std::io;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why an image could not be built, written or read.
#[derive(Debug, Error)]
pub enum ImageError {
    /// The image size is 0 or above [`MAX_SIDE`].
    #[error("image size {width} × {height} is empty or too large")]
    Size {
        /// Width given, pixels.
        width: usize,
        /// Height given, pixels.
        height: usize,
    },
    /// A layer's length differs from the image's pixel count.
    #[error("layer {name:?} has {got} values, the image needs {want}")]
    LayerSize {
        /// The layer's name.
        name: String,
        /// Values it has.
        got: usize,
        /// Pixels of the image.
        want: usize,
    },
    /// A layer or metadata name (held) EXR cannot store, or one used twice.
    #[error("name {0:?} is not usable in EXR: printable ASCII, 1–255 bytes, no clash")]
    Name(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the I/O reported.
        source: io::Error,
    },
    /// A file is not an EXR this crate can read.
    #[error("{path}: not a readable EXR: {reason}")]
    Exr {
        /// The file.
        path: PathBuf,
        /// What the EXR reader reported.
        reason: String,
    },
}

/// A linear-light image: an RGB beauty pass, optional named single-channel layers, and
/// string metadata. Pixels are row-major from the top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearImage {
    width: usize,
    height: usize,
    rgb: Vec<[f32; 3]>,
    /// Extra channels by full EXR name (`"L2.R"`, `"shadow.Y"`), in insertion order.
    channels: Vec<(String, Vec<f32>)>,
    metadata: Vec<(String, String)>,
    /// OpenEXR's standard attributes, which other tools read by name.
    pub standard: StandardAttributes,
}

/// The OpenEXR standard attributes an image carries (each written only when set): what
/// Nuke, Blender, OpenImageIO and `exrheader` show as the date, place and camera.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StandardAttributes {
    /// `capDate`: local date and time of the scene, `YYYY:MM:DD hh:mm:ss`.
    pub capture_date: Option<String>,
    /// `utcOffset`: UTC minus local time, seconds (OpenEXR's sign: −10800 for UTC+3).
    pub utc_offset_s: Option<f32>,
    /// `latitude`, degrees north.
    pub latitude_deg: Option<f32>,
    /// `longitude`, degrees east.
    pub longitude_deg: Option<f32>,
    /// `altitude`, metres above sea level.
    pub altitude_m: Option<f32>,
    /// `worldToCamera`, Imath row-vector order (see `Camera::world_to_camera`), world in mm.
    pub world_to_camera: Option<[[f32; 4]; 4]>,
    /// `worldToNDC`, Imath row-vector order (see `Camera::world_to_ndc`).
    pub world_to_ndc: Option<[[f32; 4]; 4]>,
    /// `owner`.
    pub owner: Option<String>,
    /// `comments`.
    pub comments: Option<String>,
}

/// Largest side accepted (EXR allows more; this guards against absurd allocations).
pub const MAX_SIDE: usize = 1 << 16;

fn valid_name(name: &str) -> bool {
    (1..=255).contains(&name.len()) && name.bytes().all(|b| b.is_ascii_graphic() || b == b' ')
}

impl LinearImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Result<Self, ImageError> {
        if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
            return Err(ImageError::Size { width, height });
        }
        Ok(Self {
            width,
            height,
            rgb: vec![[0.0; 3]; width * height],
            channels: Vec::new(),
            metadata: Vec::new(),
            standard: StandardAttributes::default(),
        })
    }

    /// An image from its beauty pass, `width × height` RGB triples, row-major from the top.
    pub fn from_rgb(width: usize, height: usize, rgb: Vec<[f32; 3]>) -> Result<Self, ImageError> {
        let mut image = Self::new(width, height)?;
        if rgb.len() != image.rgb.len() {
            return Err(ImageError::LayerSize {
                name: "RGB".into(),
                got: rgb.len(),
                want: image.rgb.len(),
            });
        }
        image.rgb = rgb;
        Ok(image)
    }

    /// Width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The beauty pass.
    pub fn rgb(&self) -> &[[f32; 3]] {
        &self.rgb
    }

    /// The beauty pass, mutable (linear RGB, row-major from the top).
    pub fn rgb_mut(&mut self) -> &mut [[f32; 3]] {
        &mut self.rgb
    }

    /// Adds one extra channel under its full EXR name (e.g. `"shadow.Y"`, `"depth.Z"`).
    pub fn add_channel(&mut self, name: &str, values: Vec<f32>) -> Result<(), ImageError> {
        let taken = ["R", "G", "B"].contains(&name) || self.channel(name).is_some();
        if !valid_name(name) || taken {
            return Err(ImageError::Name(name.to_owned()));
        }
        if values.len() != self.rgb.len() {
            return Err(ImageError::LayerSize {
                name: name.to_owned(),
                got: values.len(),
                want: self.rgb.len(),
            });
        }
        self.channels.push((name.to_owned(), values));
        Ok(())
    }

    /// Adds an RGB layer as channels `layer.R`, `layer.G`, `layer.B`.
    pub fn add_rgb_layer(&mut self, layer: &str, rgb: &[[f32; 3]]) -> Result<(), ImageError> {
        if rgb.len() != self.rgb.len() {
            return Err(ImageError::LayerSize {
                name: layer.to_owned(),
                got: rgb.len(),
                want: self.rgb.len(),
            });
        }
        for (c, suffix) in ["R", "G", "B"].into_iter().enumerate() {
            self.add_channel(
                &format!("{layer}.{suffix}"),
                rgb.iter().map(|p| p[c]).collect(),
            )?;
        }
        Ok(())
    }

    /// An extra channel by full name.
    pub fn channel(&self, name: &str) -> Option<&[f32]> {
        self.channels
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Names of the extra channels, in the order added.
    pub fn channel_names(&self) -> impl Iterator<Item = &str> {
        self.channels.iter().map(|(n, _)| n.as_str())
    }

    /// Sets a string attribute (replacing one of the same key).
    pub fn set_metadata(&mut self, key: &str, value: &str) -> Result<(), ImageError> {
        if !valid_name(key) {
            return Err(ImageError::Name(key.to_owned()));
        }
        self.metadata.retain(|(k, _)| k != key);
        self.metadata.push((key.to_owned(), value.to_owned()));
        Ok(())
    }

    /// A string attribute by key.
    pub fn metadata(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Puts the attributes of a single-part EXR's header in name order, in place. Each attribute is
/// `name\0 type\0 size:i32le value`, the list ends with a zero byte, and the chunk offsets
/// that follow are absolute: reordering the same attributes keeps the header's length, so the
/// offsets stay valid.
fn sort_header_attributes(file: &mut [u8]) -> io::Result<()> {
    let bad =
        |what: &str| io::Error::new(io::ErrorKind::InvalidData, format!("EXR header: {what}"));
    const MULTIPART: u32 = 1 << 12;
    let version = file.get(4..8).ok_or_else(|| bad("truncated"))?;
    if u32::from_le_bytes(version.try_into().expect("4 bytes")) & MULTIPART != 0 {
        return Ok(()); // one header per part: not written here
    }
    let start = 8;
    let mut at = start;
    let mut attributes: Vec<(usize, usize)> = Vec::new();
    let nul = |from: usize| -> io::Result<usize> {
        let rest = file.get(from..).ok_or_else(|| bad("truncated"))?;
        let n = rest
            .iter()
            .position(|&b| b == 0)
            .ok_or_else(|| bad("unterminated"))?;
        Ok(from + n)
    };
    while *file.get(at).ok_or_else(|| bad("truncated"))? != 0 {
        let type_start = nul(at)? + 1;
        let size_at = nul(type_start)? + 1;
        let size = file
            .get(size_at..size_at + 4)
            .ok_or_else(|| bad("truncated"))?;
        let size = i32::from_le_bytes(size.try_into().expect("4 bytes"));
        let end = size_at + 4 + usize::try_from(size).map_err(|_| bad("negative size"))?;
        if end > file.len() {
            return Err(bad("attribute past the end"));
        }
        attributes.push((at, end));
        at = end;
    }
    let name = |&(a, _): &(usize, usize)| -> &[u8] {
        let n = file[a..]
            .iter()
            .position(|&b| b == 0)
            .expect("checked above");
        &file[a..a + n]
    };
    let mut sorted = attributes.clone();
    sorted.sort_by(|a, b| name(a).cmp(name(b)));
    let header: Vec<u8> = sorted
        .iter()
        .flat_map(|&(a, b)| file[a..b].iter().copied())
        .collect();
    file[start..at].copy_from_slice(&header);
    Ok(())
}

fn text(s: &str) -> x::Text {
    // EXR strings are length-prefixed bytes; store UTF-8 as is (exr's own constructor
    // accepts Latin-1 only).
    x::Text::from_slice_unchecked(s.as_bytes())
}

/// Writes `image` as a linear-light EXR at `path`, atomically.
pub fn write_exr(path: &Path, image: &LinearImage) -> Result<(), ImageError> {
    let size = (image.width, image.height);
    let beauty = ["R", "G", "B"]
        .into_iter()
        .enumerate()
        .map(|(c, name)| (name.to_owned(), image.rgb.iter().map(|p| p[c]).collect()));
    let extra = image.channels.iter().cloned();
    let channels: x::SmallVec<[_; 4]> = beauty
        .chain(extra)
        .map(|(name, values)| {
            let mut channel = x::AnyChannel::new(text(&name), x::FlatSamples::F32(values));
            // Linear light, depths and ids: nothing here is perceptually quantised (`pLinear`).
            channel.quantize_linearly = false;
            channel
        })
        .collect();
    let mut attributes = x::LayerAttributes::default();
    for (key, value) in &image.metadata {
        attributes
            .other
            .insert(text(key), x::AttributeValue::Text(text(value)));
    }
    let st = &image.standard;
    attributes.capture_date = st.capture_date.as_deref().map(text);
    attributes.utc_offset = st.utc_offset_s;
    attributes.latitude = st.latitude_deg;
    attributes.longitude = st.longitude_deg;
    attributes.altitude = st.altitude_m;
    attributes.world_to_camera = st
        .world_to_camera
        .map(|m| *m.as_flattened().first_chunk().expect("16"));
    attributes.world_to_normalized_device = st
        .world_to_ndc
        .map(|m| *m.as_flattened().first_chunk().expect("16"));
    attributes.owner = st.owner.as_deref().map(text);
    attributes.comments = st.comments.as_deref().map(text);
    let layer = x::Layer::new(
        size,
        attributes,
        x::Encoding::SMALL_LOSSLESS,
        x::AnyChannels::sort(channels),
    );
    let mut exr_image = x::Image::from_layer(layer);
    // Say so in the file: Rec. 709 primaries, D65 white (what "linear sRGB" means).
    exr_image.attributes.chromaticities = Some(x::attribute::Chromaticities {
        red: x::Vec2(0.64, 0.33),
        green: x::Vec2(0.30, 0.60),
        blue: x::Vec2(0.15, 0.06),
        white: x::Vec2(0.3127, 0.3290),
    });
    // In memory first: the exr crate writes attributes in its hash map's order, which changes
    // from run to run; sorted here, the same image gives the same bytes.
    let mut bytes = io::Cursor::new(Vec::new());
    exr_image
        .write()
        .to_buffered(&mut bytes)
        .map_err(io::Error::other)
        .and_then(|()| {
            let mut bytes = bytes.into_inner();
            sort_header_attributes(&mut bytes)?;
            crate::io::write_bytes_atomically(path, &bytes)
        })
        .map_err(|source| ImageError::Io {
            path: path.to_owned(),
            source,
        })
}

/// Reads an EXR written by [`write_exr`] (or any single-part float/half EXR with R, G, B).
pub fn read_exr(path: &Path) -> Result<LinearImage, ImageError> {
    let fail = |reason: String| ImageError::Exr {
        path: path.to_owned(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|source| ImageError::Io {
        path: path.to_owned(),
        source,
    })?;
    let exr_image = x::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(io::BufReader::new(file))
        .map_err(|e| fail(e.to_string()))?;
    let layer = exr_image.layer_data;
    let (width, height) = (layer.size.width(), layer.size.height());
    let mut image = LinearImage::new(width, height)?;
    let mut found = [false; 3];
    for channel in &layer.channel_data.list {
        let name = String::from_utf8_lossy(channel.name.bytes()).into_owned();
        let values: Vec<f32> = channel.sample_data.values_as_f32().collect();
        if values.len() != width * height {
            // A subsampled channel (e.g. chroma in a YC file) is not ours to read.
            return Err(fail(format!("channel {name:?} is subsampled")));
        }
        match ["R", "G", "B"].iter().position(|&c| c == name) {
            Some(c) => {
                found[c] = true;
                for (p, v) in image.rgb.iter_mut().zip(values) {
                    p[c] = v;
                }
            }
            None => image.add_channel(&name, values)?,
        }
    }
    if found != [true; 3] {
        return Err(fail("no R, G, B channels".into()));
    }
    let mut metadata: Vec<(String, String)> = layer
        .attributes
        .other
        .iter()
        .filter_map(|(k, v)| match v {
            x::AttributeValue::Text(t) => Some((
                String::from_utf8_lossy(k.bytes()).into_owned(),
                String::from_utf8_lossy(t.bytes()).into_owned(),
            )),
            _ => None,
        })
        .collect();
    metadata.sort();
    image.metadata = metadata;
    let a = &layer.attributes;
    let string = |t: &Option<x::Text>| {
        t.as_ref()
            .map(|t| String::from_utf8_lossy(t.bytes()).into_owned())
    };
    let matrix = |m: &Option<exr::meta::attribute::Matrix4x4>| {
        m.map(|m| std::array::from_fn(|i| std::array::from_fn(|j| m[4 * i + j])))
    };
    image.standard = StandardAttributes {
        capture_date: string(&a.capture_date),
        utc_offset_s: a.utc_offset,
        latitude_deg: a.latitude,
        longitude_deg: a.longitude,
        altitude_m: a.altitude,
        world_to_camera: matrix(&a.world_to_camera),
        world_to_ndc: matrix(&a.world_to_normalized_device),
        owner: string(&a.owner),
        comments: string(&a.comments),
    };
    Ok(image)
}

/// The sRGB transfer function (IEC 61966-2-1): linear `[0, 1]` to encoded `[0, 1]`.
pub fn srgb_encode(linear: f32) -> f32 {
    // In f64, so that 1 encodes to exactly 1 (in f32, 1.055 − 0.055 rounds below it).
    let l = f64::from(linear.clamp(0.0, 1.0));
    let encoded = if l <= 0.003_130_8 {
        12.92 * l
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    };
    encoded as f32
}

/// The inverse of [`srgb_encode`].
pub fn srgb_decode(encoded: f32) -> f32 {
    let e = f64::from(encoded.clamp(0.0, 1.0));
    let linear = if e <= 0.040_45 {
        e / 12.92
    } else {
        ((e + 0.055) / 1.055).powf(2.4)
    };
    linear as f32
}

/// Writes an 8-bit sRGB PNG preview of the beauty pass at `path`, atomically: each linear
/// value is multiplied by `2^exposure_stops`, clipped to [0, 1] (NaN to 0) and sRGB-encoded.
pub fn write_png_preview(
    path: &Path,
    image: &LinearImage,
    exposure_stops: f32,
) -> Result<(), ImageError> {
    let gain = exposure_stops.exp2();
    let bytes: Vec<u8> = image
        .rgb
        .iter()
        .flat_map(|p| {
            p.map(|c| {
                let v = if c.is_nan() { 0.0 } else { c * gain };
                (srgb_encode(v) * 255.0).round() as u8
            })
        })
        .collect();
    let (w, h) = (image.width as u32, image.height as u32);
    let buffer = image::RgbImage::from_raw(w, h, bytes).ok_or(ImageError::Size {
        width: image.width,
        height: image.height,
    })?;
    crate::io::write_atomically(path, |out| {
        buffer
            .write_to(out, image::ImageFormat::Png)
            .map_err(io::Error::other)
    })
    .map_err(|source| ImageError::Io {
        path: path.to_owned(),
        source,
    })
}
