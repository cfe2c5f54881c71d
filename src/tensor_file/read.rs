//! Reading a tensor file: [`TensorFile::open`] checks the container, the format, its version
//! and the checksum (of the header and the data) before anything is decoded, so a store only ever sees tensors that are
//! exactly the ones written; it then asks for each tensor by name, dtype and shape.

use super::{CHECKSUM_FIELD, Dtype, Format, TensorFileError, checksum};
use half::f16;
use safetensors::SafeTensors;
use safetensors::tensor::TensorInfo;
use serde::de::DeserializeOwned;
use std::collections::{BTreeMap, HashMap};
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// The largest tensor file read: 16 GiB, above any F ([`crate::optics::MAX_GRID_BINS`] keeps it
/// under 1 GiB) or bake of a full-size fabric, and a bound on what a file can make us allocate.
pub const MAX_FILE_BYTES: u64 = 16 << 30;

/// An open tensor file whose format, version and checksum have been checked.
#[derive(Debug)]
pub struct TensorFile {
    path: PathBuf,
    bytes: Vec<u8>,
    /// Where the tensors' bytes start in `bytes`.
    data_start: usize,
    metadata: HashMap<String, String>,
    tensors: BTreeMap<String, TensorInfo>,
}

impl TensorFile {
    /// Reads `path` and checks it is a file of `format` in its version, undamaged.
    pub fn open(path: &Path, format: Format) -> Result<Self, TensorFileError> {
        let bytes =
            crate::io::read_bounded(path, MAX_FILE_BYTES, format.name).map_err(|source| {
                TensorFileError::Io {
                    path: path.to_owned(),
                    source,
                }
            })?;
        Self::from_bytes(path, bytes, format)
    }

    /// Checks that `bytes`, read from `path` (named in errors only), are a file of `format` in
    /// its version, undamaged: what [`TensorFile::open`] does once the file is read.
    pub fn from_bytes(
        path: &Path,
        bytes: Vec<u8>,
        format: Format,
    ) -> Result<Self, TensorFileError> {
        let file = Self::container(path, bytes)?;
        file.check_format(format)?;
        file.check_checksum()?;
        Ok(file)
    }

    /// The safetensors container of `bytes`, nothing checked past its own structure.
    fn container(path: &Path, bytes: Vec<u8>) -> Result<Self, TensorFileError> {
        let (header_len, header) =
            SafeTensors::read_metadata(&bytes).map_err(|e| TensorFileError::Container {
                path: path.to_owned(),
                reason: e.to_string(),
            })?;
        let metadata = header.metadata().clone().unwrap_or_default();
        let tensors = header
            .tensors()
            .into_iter()
            .map(|(name, info)| (name, info.clone()))
            .collect();
        Ok(Self {
            path: path.to_owned(),
            bytes,
            data_start: 8 + header_len,
            metadata,
            tensors,
        })
    }

    fn check_format(&self, format: Format) -> Result<(), TensorFileError> {
        let found = match self.metadata.get("format") {
            Some(name) if name == format.name => None,
            Some(name) => Some(format!("format is `{name}`")),
            None => Some("no `format` in its metadata".to_owned()),
        };
        if let Some(found) = found {
            return Err(TensorFileError::Foreign {
                path: self.path.clone(),
                expected: format.name,
                found,
            });
        }
        let version = self.field("format_version")?;
        if version != format.version.to_string() {
            return Err(TensorFileError::Version {
                path: self.path.clone(),
                found: version.to_owned(),
                expected: format.version,
            });
        }
        Ok(())
    }

    fn check_checksum(&self) -> Result<(), TensorFileError> {
        let computed = self.computed_checksum();
        let stored = self.field(CHECKSUM_FIELD)?;
        if stored != computed {
            return Err(TensorFileError::Checksum {
                path: self.path.clone(),
                stored: stored.to_owned(),
                computed,
            });
        }
        Ok(())
    }

    /// The [`checksum`] of what the file holds, as the writer would store it.
    fn computed_checksum(&self) -> String {
        // BTreeMaps: key and name order, as the writer summed them.
        let metadata: BTreeMap<&str, &str> = self
            .metadata
            .iter()
            .map(|(k, v)| (k.as_str(), v.as_str()))
            .collect();
        checksum(
            metadata.into_iter(),
            self.tensors.iter().map(|(name, info)| {
                (
                    name.as_str(),
                    info.dtype,
                    info.shape.as_slice(),
                    self.data(info),
                )
            }),
        )
    }

    fn data(&self, info: &TensorInfo) -> &[u8] {
        let (start, end) = info.data_offsets;
        &self.bytes[self.data_start + start..self.data_start + end]
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The metadata field `key`.
    pub fn field(&self, key: &str) -> Result<&str, TensorFileError> {
        self.metadata
            .get(key)
            .map(String::as_str)
            .ok_or_else(|| TensorFileError::MissingField {
                path: self.path.clone(),
                field: key.to_owned(),
            })
    }

    /// The metadata field `key` parsed as JSON.
    pub fn json_field<T: DeserializeOwned>(&self, key: &str) -> Result<T, TensorFileError> {
        serde_json::from_str(self.field(key)?).map_err(|e| self.field_error(key, e))
    }

    /// The error for a metadata field `key` whose value is wrong for `reason`.
    pub fn field_error(&self, key: &str, reason: impl Display) -> TensorFileError {
        TensorFileError::BadField {
            path: self.path.clone(),
            field: key.to_owned(),
            reason: reason.to_string(),
        }
    }

    /// How many tensors the file holds.
    pub fn tensor_count(&self) -> usize {
        self.tensors.len()
    }

    /// The tensor `name`, if the file has one, checked to be of `dtype`.
    pub fn optional_tensor(
        &self,
        name: &str,
        dtype: Dtype,
    ) -> Result<Option<StoredTensor<'_>>, TensorFileError> {
        let Some((name, info)) = self.tensors.get_key_value(name) else {
            return Ok(None);
        };
        if info.dtype != dtype {
            return Err(TensorFileError::WrongDtype {
                path: self.path.clone(),
                name: name.clone(),
                found: info.dtype,
                expected: dtype,
            });
        }
        Ok(Some(StoredTensor {
            path: &self.path,
            name,
            shape: &info.shape,
            bytes: self.data(info),
        }))
    }

    /// The tensor `name`, checked to be of `dtype`; its shape is the caller's to check.
    pub fn tensor(&self, name: &str, dtype: Dtype) -> Result<StoredTensor<'_>, TensorFileError> {
        self.optional_tensor(name, dtype)?
            .ok_or_else(|| TensorFileError::MissingTensor {
                path: self.path.clone(),
                name: name.to_owned(),
            })
    }

    /// The tensor `name`, checked to be of `dtype` and `shape`.
    pub fn tensor_shaped(
        &self,
        name: &str,
        dtype: Dtype,
        shape: &[usize],
    ) -> Result<StoredTensor<'_>, TensorFileError> {
        self.tensor(name, dtype)?.expect_shape(shape)
    }
}

/// One tensor of a [`TensorFile`]: its shape and little-endian bytes, dtype already checked.
#[derive(Clone, Copy, Debug)]
pub struct StoredTensor<'a> {
    path: &'a Path,
    name: &'a str,
    shape: &'a [usize],
    bytes: &'a [u8],
}

impl<'a> StoredTensor<'a> {
    /// Its shape, outermost axis first.
    pub fn shape(&self) -> &'a [usize] {
        self.shape
    }

    /// Its raw little-endian bytes.
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }

    /// Itself if its shape is `shape`, else [`TensorFileError::WrongShape`].
    pub fn expect_shape(self, shape: &[usize]) -> Result<Self, TensorFileError> {
        if self.shape == shape {
            Ok(self)
        } else {
            Err(self.shape_error(format!("{shape:?}")))
        }
    }

    /// The error for a shape other than the `expected` one(s), e.g. `[nv, nu, 3]`.
    pub fn shape_error(&self, expected: impl Display) -> TensorFileError {
        TensorFileError::WrongShape {
            path: self.path.to_owned(),
            name: self.name.to_owned(),
            found: self.shape.to_vec(),
            expected: expected.to_string(),
        }
    }

    /// Its elements as f64 (an F64 tensor).
    pub fn f64s(&self) -> Vec<f64> {
        self.elements(f64::from_le_bytes)
    }

    /// Its elements as f32 (an F32 tensor).
    pub fn f32s(&self) -> Vec<f32> {
        self.elements(f32::from_le_bytes)
    }

    /// Its elements widened to f32 (an F16 tensor).
    pub fn f16s_as_f32(&self) -> Vec<f32> {
        self.elements(|b| f16::from_le_bytes(b).to_f32())
    }

    /// Its elements as u32 (a U32 tensor).
    pub fn u32s(&self) -> Vec<u32> {
        self.elements(u32::from_le_bytes)
    }

    fn elements<const N: usize, T>(&self, decode: impl Fn([u8; N]) -> T) -> Vec<T> {
        self.bytes
            .chunks_exact(N)
            .map(|c| decode(c.try_into().expect("chunks of N bytes")))
            .collect()
    }
}

/// `bytes` with the checksum they should carry written into their metadata, or `None` when
/// they are no safetensors container (or its header is no JSON object).
///
/// Only the fuzz targets need this: a mutated header or tensor byte is otherwise refused by
/// the checksum before the reader behind it sees it, so the fuzzer could not reach the checks
/// of the formats' fields and shapes (`crate::fuzzing`).
pub(crate) fn with_checksum_repaired(bytes: &[u8]) -> Option<Vec<u8>> {
    let file = TensorFile::container(Path::new(""), bytes.to_vec()).ok()?;
    let computed = file.computed_checksum();
    let header = bytes.get(8..file.data_start)?;
    let mut json: serde_json::Value = serde_json::from_slice(header).ok()?;
    let metadata = json
        .as_object_mut()?
        .entry("__metadata__")
        .or_insert_with(|| serde_json::Value::Object(Default::default()))
        .as_object_mut()?;
    metadata.insert(CHECKSUM_FIELD.to_owned(), computed.into());
    let header = serde_json::to_vec(&json).ok()?;
    let mut repaired = Vec::with_capacity(8 + header.len() + bytes.len() - file.data_start);
    repaired.extend_from_slice(&(header.len() as u64).to_le_bytes());
    repaired.extend_from_slice(&header);
    repaired.extend_from_slice(&bytes[file.data_start..]);
    Some(repaired)
}
