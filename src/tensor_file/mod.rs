//! weavelight's tensor files (the BSSRDF `F` of `optics::store`, the bake of `bake::store`):
//! safetensors files whose `__metadata__` names the `format`, its `format_version` and a
//! `checksum` that covers the whole file but itself: every other metadata field and every
//! tensor's name, dtype, shape and bytes (see the private `checksum` module), so an edited
//! header is refused as surely as a damaged tensor.
//!
//! [`write()`] writes such a file atomically from named [`Tensor`]s; [`TensorFile::open`] reads
//! one back, refusing another format, another version or a damaged file, and hands out the
//! tensors by name with their dtype and shape checked. Everything either side can go wrong
//! with is a [`TensorFileError`]; what the tensors mean stays with each store.

mod read;
mod write;

#[cfg(test)]
mod tests;

pub(crate) use read::with_checksum_repaired;
pub use read::{MAX_FILE_BYTES, StoredTensor, TensorFile};
pub use safetensors::Dtype;
pub use write::write;

use std::path::PathBuf;
use thiserror::Error;

/// Which kind of tensor file, and which version of its layout this build writes and reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Format {
    /// The metadata's `format`, e.g. `weavelight.bake`.
    pub name: &'static str,
    /// The metadata's `format_version`; a file of another version is refused.
    pub version: u32,
}

/// One tensor to write: its name, element type, shape and little-endian bytes (row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Tensor {
    /// The tensor's name in the file.
    pub name: String,
    /// Element type.
    pub dtype: Dtype,
    /// Shape, outermost axis first.
    pub shape: Vec<usize>,
    /// The elements, little-endian, row-major.
    pub bytes: Vec<u8>,
}

impl Tensor {
    /// A tensor of raw little-endian `bytes`.
    pub fn new(name: impl Into<String>, dtype: Dtype, shape: Vec<usize>, bytes: Vec<u8>) -> Self {
        Self {
            name: name.into(),
            dtype,
            shape,
            bytes,
        }
    }

    /// An f64 tensor of `values`.
    pub fn f64s(name: impl Into<String>, shape: Vec<usize>, values: &[f64]) -> Self {
        let bytes = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        Self::new(name, Dtype::F64, shape, bytes)
    }

    /// An f32 tensor of `values`.
    pub fn f32s(name: impl Into<String>, shape: Vec<usize>, values: &[f32]) -> Self {
        let bytes = values.iter().flat_map(|x| x.to_le_bytes()).collect();
        Self::new(name, Dtype::F32, shape, bytes)
    }
}

/// Why a tensor file could not be written or read. Every variant names the file, and the
/// metadata field or tensor at fault where there is one.
#[derive(Debug, Error)]
pub enum TensorFileError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Not a safetensors file, or a truncated or damaged one.
    #[error("{path}: not a safetensors file or damaged ({reason})")]
    Container {
        /// The file.
        path: PathBuf,
        /// What the safetensors parser said.
        reason: String,
    },
    /// A safetensors file, but not of the format asked for.
    #[error("{path}: not a {expected} file ({found})")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// The format asked for.
        expected: &'static str,
        /// What the file says instead (its `format`, or that it has none).
        found: String,
    },
    /// The format asked for, in another version of its layout.
    #[error("{path}: format version {found}, this build reads version {expected}")]
    Version {
        /// The file.
        path: PathBuf,
        /// The file's `format_version`.
        found: String,
        /// The version this build reads.
        expected: u32,
    },
    /// The tensors' bytes are not those the checksum was made of.
    #[error(
        "{path}: checksum mismatch (stored {stored}, computed {computed}): the file is corrupted"
    )]
    Checksum {
        /// The file.
        path: PathBuf,
        /// The metadata's `checksum`.
        stored: String,
        /// The checksum of the tensors as read.
        computed: String,
    },
    /// A metadata field the format needs is absent.
    #[error("{path}: no `{field}` in its metadata")]
    MissingField {
        /// The file.
        path: PathBuf,
        /// The field's key.
        field: String,
    },
    /// A metadata field that does not parse or names something unknown.
    #[error("{path}: metadata `{field}`: {reason}")]
    BadField {
        /// The file.
        path: PathBuf,
        /// The field's key.
        field: String,
        /// What is wrong with its value.
        reason: String,
    },
    /// A tensor the format needs is absent.
    #[error("{path}: no tensor `{name}`")]
    MissingTensor {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        name: String,
    },
    /// A tensor of another element type than the format's.
    #[error("{path}: tensor `{name}` is {found:?}, expected {expected:?}")]
    WrongDtype {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        name: String,
        /// Its element type in the file.
        found: Dtype,
        /// The format's element type.
        expected: Dtype,
    },
    /// A tensor of another shape than the format's.
    #[error("{path}: tensor `{name}` has shape {found:?}, expected {expected}")]
    WrongShape {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        name: String,
        /// Its shape in the file.
        found: Vec<usize>,
        /// The shape (or shapes) the format allows.
        expected: String,
    },
    /// A tensor given to [`write()`] whose bytes do not fill its shape, or whose name repeats.
    #[error("{path}: cannot write tensor `{name}`: {reason}")]
    InvalidTensor {
        /// The file.
        path: PathBuf,
        /// The tensor's name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// `crc32:xxxxxxxx` of what a file holds but the checksum itself: each metadata field but
/// `checksum` (in key order), then each tensor (in name order) with its dtype, shape and
/// bytes. Every string and list is length-prefixed, so no two different files feed the CRC the
/// same byte stream.
fn checksum<'a>(
    metadata: impl Iterator<Item = (&'a str, &'a str)>,
    tensors: impl Iterator<Item = (&'a str, Dtype, &'a [usize], &'a [u8])>,
) -> String {
    let mut h = crc32fast::Hasher::new();
    let mut chunk = |bytes: &[u8]| {
        h.update(&(bytes.len() as u64).to_le_bytes());
        h.update(bytes);
    };
    for (key, value) in metadata.filter(|(key, _)| *key != CHECKSUM_FIELD) {
        chunk(key.as_bytes());
        chunk(value.as_bytes());
    }
    for (name, dtype, shape, bytes) in tensors {
        chunk(name.as_bytes());
        chunk(format!("{dtype:?}").as_bytes());
        let dims: Vec<u8> = shape
            .iter()
            .flat_map(|&d| (d as u64).to_le_bytes())
            .collect();
        chunk(&dims);
        chunk(bytes);
    }
    format!("crc32:{:08x}", h.finalize())
}

/// The metadata field holding the [`checksum`].
const CHECKSUM_FIELD: &str = "checksum";
