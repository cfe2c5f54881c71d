//! The safetensors container shared by every stored grid (the BSSRDF `F` and the bake): a
//! CRC-32 over tensor names and bytes, and serialisation of owned tensors with string
//! metadata. Each store keeps its own format name, version and validation; this is the part
//! that is the same for both.

use safetensors::tensor::{Dtype, SafeTensorError, TensorView};
use std::collections::HashMap;

/// CRC-32 over the tensors' names and bytes, in the order given, as `crc32:xxxxxxxx`.
pub fn checksum<'a>(named: impl Iterator<Item = (&'a str, &'a [u8])>) -> String {
    let mut h = crc32fast::Hasher::new();
    for (name, bytes) in named {
        h.update(name.as_bytes());
        h.update(bytes);
    }
    format!("crc32:{:08x}", h.finalize())
}

/// The safetensors file of `tensors` (name, dtype, shape, little-endian bytes) with `metadata`.
pub fn serialize<N: AsRef<str>>(
    tensors: &[(N, Dtype, Vec<usize>, Vec<u8>)],
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>, SafeTensorError> {
    let views = tensors
        .iter()
        .map(|(name, dtype, shape, bytes)| {
            TensorView::new(*dtype, shape.clone(), bytes).map(|view| (name.as_ref(), view))
        })
        .collect::<Result<Vec<_>, _>>()?;
    safetensors::serialize(views, Some(metadata))
}
