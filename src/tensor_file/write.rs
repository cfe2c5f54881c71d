//! Writing a tensor file: the safetensors container laid out as `safetensors::serialize` lays
//! it out (tensors by descending dtype alignment, then name; the header padded with spaces to
//! 8 bytes), except that the metadata's keys are in sorted order, so the same tensors and
//! metadata always give the same bytes (the crate's `HashMap` gives them in any order).

use super::{CHECKSUM_FIELD, Format, Tensor, TensorFileError, checksum};
use safetensors::tensor::{TensorInfo, TensorView};
use serde::ser::{Serialize, SerializeMap, Serializer};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// Writes `tensors` with `metadata` to `path` atomically (see [`crate::io`]); returns the
/// file's size in bytes. The metadata's `format`, `format_version` and `checksum` are the
/// writer's, from `format` and the tensors; `metadata` holds the store's own fields.
pub fn write(
    path: &Path,
    format: Format,
    metadata: &[(&str, String)],
    mut tensors: Vec<Tensor>,
) -> Result<usize, TensorFileError> {
    tensors.sort_by(|a, b| a.name.cmp(&b.name));
    check_tensors(path, &tensors)?;
    let layout = layout_order(&tensors);
    let header = header_bytes(format, metadata, &tensors, &layout);
    let data_len: usize = tensors.iter().map(|t| t.bytes.len()).sum();
    crate::io::write_atomically(path, |out| {
        out.write_all(&(header.len() as u64).to_le_bytes())?;
        out.write_all(&header)?;
        layout.iter().try_for_each(|t| out.write_all(&t.bytes))
    })
    .map_err(|source| TensorFileError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(HEADER_LEN_BYTES + header.len() + data_len)
}

/// The container's leading little-endian u64: the header's length.
const HEADER_LEN_BYTES: usize = 8;

/// Every tensor's bytes fill its shape, and no name repeats (`tensors` in name order).
fn check_tensors(path: &Path, tensors: &[Tensor]) -> Result<(), TensorFileError> {
    let invalid = |t: &Tensor, reason: String| TensorFileError::InvalidTensor {
        path: path.to_owned(),
        name: t.name.clone(),
        reason,
    };
    for pair in tensors.windows(2) {
        if pair[0].name == pair[1].name {
            return Err(invalid(&pair[1], "the name is given twice".into()));
        }
    }
    for t in tensors {
        TensorView::new(t.dtype, t.shape.clone(), &t.bytes)
            .map_err(|e| invalid(t, e.to_string()))?;
    }
    Ok(())
}

/// The tensors in the order their bytes follow the header: by descending dtype (alignment),
/// then by name, as `safetensors::serialize` orders them.
fn layout_order(tensors: &[Tensor]) -> Vec<&Tensor> {
    let mut order: Vec<&Tensor> = tensors.iter().collect();
    order.sort_by(|a, b| b.dtype.cmp(&a.dtype).then(a.name.cmp(&b.name)));
    order
}

/// The header JSON, padded with spaces to a multiple of 8 bytes.
fn header_bytes(
    format: Format,
    metadata: &[(&str, String)],
    by_name: &[Tensor],
    layout: &[&Tensor],
) -> Vec<u8> {
    let mut fields: BTreeMap<&str, String> =
        metadata.iter().map(|(k, v)| (*k, v.clone())).collect();
    debug_assert!(
        ["format", "format_version", CHECKSUM_FIELD]
            .iter()
            .all(|k| !fields.contains_key(k)),
        "the writer's own fields"
    );
    fields.insert("format", format.name.to_owned());
    fields.insert("format_version", format.version.to_string());
    let sum = checksum(
        fields.iter().map(|(k, v)| (*k, v.as_str())),
        by_name.iter().map(|t| {
            (
                t.name.as_str(),
                t.dtype,
                t.shape.as_slice(),
                t.bytes.as_slice(),
            )
        }),
    );
    fields.insert(CHECKSUM_FIELD, sum);
    let mut offset = 0;
    let tensors = layout
        .iter()
        .map(|t| {
            let end = offset + t.bytes.len();
            let info = TensorInfo {
                dtype: t.dtype,
                shape: t.shape.clone(),
                data_offsets: (offset, end),
            };
            offset = end;
            (t.name.as_str(), info)
        })
        .collect();
    let mut json = serde_json::to_vec(&Header {
        metadata: fields,
        tensors,
    })
    .expect("strings and numbers serialise");
    json.resize(json.len().next_multiple_of(HEADER_LEN_BYTES), b' ');
    json
}

/// The header as safetensors has it: `__metadata__` first, then each tensor in layout order.
struct Header<'a> {
    metadata: BTreeMap<&'a str, String>,
    tensors: Vec<(&'a str, TensorInfo)>,
}

impl Serialize for Header<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(1 + self.tensors.len()))?;
        map.serialize_entry("__metadata__", &self.metadata)?;
        for (name, info) in &self.tensors {
            map.serialize_entry(name, info)?;
        }
        map.end()
    }
}
