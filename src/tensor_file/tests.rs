//! The tensor-file layer on its own: a round trip, the container as safetensors lays it out,
//! and each kind of bad file refused with its own error.

use super::*;
use std::path::Path;

const FORMAT: Format = Format {
    name: "weavelight.test",
    version: 3,
};

fn tensors() -> Vec<Tensor> {
    vec![
        Tensor::f64s("b.values", vec![2, 2], &[1.0, -2.5, 3.25, 1e-300]),
        Tensor::new("a.bytes", Dtype::U8, vec![3], vec![7, 8, 9]),
        Tensor::f32s("c", vec![1], &[0.5]),
        Tensor::new(
            "d",
            Dtype::U32,
            vec![2],
            [5u32, 6].map(u32::to_le_bytes).concat(),
        ),
    ]
}

fn written(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("t.safetensors");
    let metadata = [
        ("note", "a \"quoted\" ünïcode value".to_owned()),
        ("alpha", "1".into()),
    ];
    let size = write(&path, FORMAT, &metadata, tensors()).unwrap();
    assert_eq!(size as u64, std::fs::metadata(&path).unwrap().len());
    path
}

/// `path` with its bytes changed by `edit`.
fn edited(path: &Path, edit: impl FnOnce(&mut Vec<u8>)) -> &Path {
    let mut bytes = std::fs::read(path).unwrap();
    edit(&mut bytes);
    std::fs::write(path, bytes).unwrap();
    path
}

/// `path` with `from` replaced by `to` in its header (same length, so offsets hold).
fn header_replaced(path: &Path, from: &str, to: &str) {
    assert_eq!(from.len(), to.len());
    edited(path, |bytes| {
        let at = bytes
            .windows(from.len())
            .position(|w| w == from.as_bytes())
            .expect("in the header");
        bytes[at..at + from.len()].copy_from_slice(to.as_bytes());
    });
}

#[test]
fn round_trip_gives_the_tensors_and_fields_back() {
    let dir = tempfile::tempdir().unwrap();
    let file = TensorFile::open(&written(dir.path()), FORMAT).unwrap();
    assert_eq!(file.field("note").unwrap(), "a \"quoted\" ünïcode value");
    assert_eq!(file.json_field::<u32>("alpha").unwrap(), 1);
    assert_eq!(file.tensor_count(), 4);
    let b = file.tensor_shaped("b.values", Dtype::F64, &[2, 2]).unwrap();
    assert_eq!(b.f64s(), [1.0, -2.5, 3.25, 1e-300]);
    assert_eq!(
        file.tensor("a.bytes", Dtype::U8).unwrap().bytes(),
        [7, 8, 9]
    );
    assert_eq!(file.tensor("c", Dtype::F32).unwrap().f32s(), [0.5]);
    assert_eq!(file.tensor("d", Dtype::U32).unwrap().u32s(), [5, 6]);
    assert!(file.optional_tensor("e", Dtype::U8).unwrap().is_none());
}

#[test]
fn the_container_is_safetensors_own_layout_with_sorted_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path());
    let ours = std::fs::read(&path).unwrap();
    let file = TensorFile::open(&path, FORMAT).unwrap();
    let views: Vec<_> = tensors()
        .into_iter()
        .map(|t| (t.name, t.dtype, t.shape, t.bytes))
        .collect();
    let metadata: std::collections::HashMap<String, String> =
        ["note", "alpha", "format", "format_version", "checksum"]
            .map(|k| (k.to_owned(), file.field(k).unwrap().to_owned()))
            .into();
    let theirs = safetensors::serialize(
        views.iter().map(|(name, dtype, shape, bytes)| {
            let view = safetensors::tensor::TensorView::new(*dtype, shape.clone(), bytes);
            (name.as_str(), view.unwrap())
        }),
        Some(metadata),
    )
    .unwrap();
    // The same length, header and data; only the metadata's key order is the crate's own.
    assert_eq!(ours.len(), theirs.len());
    let header_end = 8 + u64::from_le_bytes(ours[..8].try_into().unwrap()) as usize;
    assert_eq!(ours[..8], theirs[..8]);
    assert_eq!(ours[header_end..], theirs[header_end..]);
    let json = |b: &[u8]| serde_json::from_slice::<serde_json::Value>(&b[8..header_end]).unwrap();
    assert_eq!(json(&ours), json(&theirs));
    let header = std::str::from_utf8(&ours[8..header_end]).unwrap();
    let keys = ["alpha", "checksum", "format", "format_version", "note"];
    let at: Vec<usize> = keys
        .map(|k| header.find(&format!("\"{k}\":")).unwrap())
        .into();
    assert!(at.is_sorted(), "metadata keys in sorted order: {header}");
    // The same inputs give the same bytes.
    let again = dir.path().join("again.safetensors");
    let metadata = [
        ("alpha", "1".to_owned()),
        ("note", file.field("note").unwrap().into()),
    ];
    write(&again, FORMAT, &metadata, tensors()).unwrap();
    assert_eq!(std::fs::read(&again).unwrap(), ours);
}

#[test]
fn a_corrupt_byte_is_a_checksum_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = edited(&written(dir.path()), |b| {
        let n = b.len();
        b[n - 2] ^= 0x40;
    })
    .to_owned();
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Checksum { .. }), "{err}");
    assert!(err.to_string().contains("t.safetensors"), "{err}");
}

#[test]
fn a_truncated_file_is_a_container_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = edited(&written(dir.path()), |b| b.truncate(b.len() - 1)).to_owned();
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Container { .. }), "{err}");
    let missing = TensorFile::open(&dir.path().join("none"), FORMAT).unwrap_err();
    assert!(matches!(missing, TensorFileError::Io { .. }), "{missing}");
}

#[test]
fn another_format_name_is_foreign() {
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path());
    header_replaced(&path, "weavelight.test", "weavelight.tess");
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Foreign { .. }), "{err}");
    assert!(err.to_string().contains("weavelight.tess"), "{err}");
}

#[test]
fn another_version_is_a_version_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path());
    header_replaced(
        &path,
        "\"format_version\":\"3\"",
        "\"format_version\":\"4\"",
    );
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(
        matches!(&err, TensorFileError::Version { found, expected: 3, .. } if found == "4"),
        "{err}"
    );
}

#[test]
fn a_missing_field_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = TensorFile::open(&written(dir.path()), FORMAT).unwrap();
    let err = file.field("params").unwrap_err();
    assert!(
        matches!(&err, TensorFileError::MissingField { field, .. } if field == "params"),
        "{err}"
    );
    let err = file.json_field::<Vec<u32>>("note").unwrap_err();
    assert!(matches!(&err, TensorFileError::BadField { field, .. } if field == "note"));
}

#[test]
fn a_wrong_shape_a_wrong_dtype_and_a_missing_tensor_each_have_their_error() {
    let dir = tempfile::tempdir().unwrap();
    let file = TensorFile::open(&written(dir.path()), FORMAT).unwrap();
    let shape = file
        .tensor_shaped("b.values", Dtype::F64, &[4])
        .unwrap_err();
    assert!(
        matches!(&shape, TensorFileError::WrongShape { name, found, .. }
            if name == "b.values" && found == &[2, 2]),
        "{shape}"
    );
    let dtype = file.tensor("b.values", Dtype::F32).unwrap_err();
    assert!(
        matches!(
            dtype,
            TensorFileError::WrongDtype {
                found: Dtype::F64,
                ..
            }
        ),
        "{dtype}"
    );
    let missing = file.tensor("e", Dtype::F64).unwrap_err();
    assert!(
        matches!(&missing, TensorFileError::MissingTensor { name, .. } if name == "e"),
        "{missing}"
    );
}

#[test]
fn tensors_that_do_not_fill_their_shape_or_repeat_a_name_are_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.safetensors");
    let short = vec![Tensor::f64s("x", vec![3], &[1.0, 2.0])];
    let err = write(&path, FORMAT, &[], short).unwrap_err();
    assert!(
        matches!(err, TensorFileError::InvalidTensor { .. }),
        "{err}"
    );
    let twice = vec![
        Tensor::f64s("x", vec![1], &[1.0]),
        Tensor::f64s("x", vec![1], &[2.0]),
    ];
    let err = write(&path, FORMAT, &[], twice).unwrap_err();
    assert!(
        matches!(err, TensorFileError::InvalidTensor { .. }),
        "{err}"
    );
    assert!(!path.exists());
}

#[test]
fn an_edited_header_is_a_checksum_error() {
    // A metadata field, then a tensor's shape (same byte count, so the container still parses).
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path());
    header_replaced(&path, "\"alpha\":\"1\"", "\"alpha\":\"2\"");
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Checksum { .. }), "{err}");

    let path = written(dir.path());
    header_replaced(&path, "\"shape\":[2,2]", "\"shape\":[4,1]");
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Checksum { .. }), "{err}");

    let path = written(dir.path());
    header_replaced(&path, "\"dtype\":\"U32\"", "\"dtype\":\"I32\"");
    let err = TensorFile::open(&path, FORMAT).unwrap_err();
    assert!(matches!(err, TensorFileError::Checksum { .. }), "{err}");
}

#[test]
fn a_device_is_refused_before_it_is_read() {
    let err = TensorFile::open(Path::new("/dev/zero"), FORMAT).unwrap_err();
    assert!(
        err.to_string().contains("/dev/zero: not a regular file"),
        "{err}"
    );
}

#[test]
fn a_repaired_checksum_lets_an_edited_file_reach_the_reader() {
    // What the fuzz targets rely on: an edit that only the checksum caught opens once repaired,
    // with the edit in place, and bytes that are no container are not "repaired".
    let dir = tempfile::tempdir().unwrap();
    let path = written(dir.path());
    header_replaced(&path, "\"alpha\":\"1\"", "\"alpha\":\"2\"");
    edited(&path, |bytes| *bytes.last_mut().unwrap() ^= 0xff);
    let bytes = std::fs::read(&path).unwrap();
    assert!(matches!(
        TensorFile::from_bytes(&path, bytes.clone(), FORMAT),
        Err(TensorFileError::Checksum { .. })
    ));
    let repaired = with_checksum_repaired(&bytes).expect("a container");
    let data = |b: &[u8]| b[8 + u64::from_le_bytes(b[..8].try_into().unwrap()) as usize..].to_vec();
    assert_eq!(
        data(&repaired),
        data(&bytes),
        "the tensors' bytes, edit and all"
    );
    let file = TensorFile::from_bytes(&path, repaired, FORMAT).unwrap();
    assert_eq!(file.field("alpha").unwrap(), "2");

    let valid = std::fs::read(written(dir.path())).unwrap();
    let again = with_checksum_repaired(&valid).unwrap();
    assert!(TensorFile::from_bytes(&path, again, FORMAT).is_ok());
    assert_eq!(with_checksum_repaired(b"not a tensor file"), None);
}
