//! F's file: round trip, and every kind of bad file refused with the right error.

mod common;

use std::collections::HashMap;
use weavelight::optics::store::{self, StoreError};
use weavelight::optics::{BssrdfGrid, BssrdfParams, GridSpec, Medium};
use weavelight::tensor_file::TensorFileError;

fn params() -> BssrdfParams {
    BssrdfParams {
        medium: Medium::new(4.0, [0.9, 0.5, 0.2], 0.0, Some(1.4)).unwrap(),
        radius_mm: 0.2,
        section: None,
        grid: GridSpec {
            theta_l: 2,
            phi_l: 3,
            theta_v: 2,
            phi_v: 4,
            du: 4,
            dv: 5,
            dv_energy_tail: 1e-3,
        },
        photons_per_direction: 2000,
        seed: 3,
        multiple_only: false,
    }
}

fn saved() -> (tempfile::TempDir, std::path::PathBuf, BssrdfGrid) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("f.safetensors");
    let (grid, _) = BssrdfGrid::bake(&params(), || {}).unwrap();
    store::save(&path, &grid).unwrap();
    (dir, path, grid)
}

#[test]
fn round_trip_is_exact() {
    let (_dir, path, grid) = saved();
    assert_eq!(store::load(&path).unwrap(), grid);
    assert_eq!(store::load_expecting(&path, &params()).unwrap(), grid);
}

#[test]
fn truncated_file_is_refused() {
    let (_dir, path, _) = saved();
    let bytes = std::fs::read(&path).unwrap();
    for keep in [0, 7, 100, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&path, &bytes[..keep]).unwrap();
        let err = store::load(&path).unwrap_err();
        assert!(
            matches!(err, StoreError::File(TensorFileError::Container { .. })),
            "{keep} bytes: {err}"
        );
        assert!(err.to_string().contains("f.safetensors"));
    }
}

#[test]
fn corrupted_byte_is_refused() {
    let (_dir, path, _) = saved();
    let bytes = std::fs::read(&path).unwrap();
    // A flipped bit in the tensor data fails the checksum …
    let mut data = bytes.clone();
    let last = data.len() - 3;
    data[last] ^= 0x10;
    std::fs::write(&path, &data).unwrap();
    let err = store::load(&path).unwrap_err();
    assert!(
        matches!(err, StoreError::File(TensorFileError::Checksum { .. })),
        "{err}"
    );
    // … and one in the header fails to parse or to describe a grid.
    let mut header = bytes.clone();
    header[20] ^= 0x01;
    std::fs::write(&path, &header).unwrap();
    assert!(store::load(&path).is_err());
}

#[test]
fn foreign_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("other.safetensors");
    // A valid safetensors file of someone else's.
    let data = [0u8; 16];
    let view =
        safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![4], &data).unwrap();
    let meta: HashMap<String, String> = [("format".to_owned(), "pt".to_owned())].into();
    std::fs::write(
        &path,
        safetensors::serialize([("weights", view)], Some(meta)).unwrap(),
    )
    .unwrap();
    assert!(matches!(
        store::load(&path).unwrap_err(),
        StoreError::File(TensorFileError::Foreign { .. })
    ));
    // Not safetensors at all.
    std::fs::write(&path, b"P6\n2 2\n255\n............").unwrap();
    assert!(matches!(
        store::load(&path).unwrap_err(),
        StoreError::File(TensorFileError::Container { .. })
    ));
    // Missing.
    assert!(matches!(
        store::load(&dir.path().join("none")).unwrap_err(),
        StoreError::File(TensorFileError::Io { .. })
    ));
}

#[test]
fn other_parameters_are_not_reused() {
    let (_dir, path, _) = saved();
    let asked = BssrdfParams {
        seed: 4,
        photons_per_direction: 3000,
        ..params()
    };
    let err = store::load_expecting(&path, &asked).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, StoreError::ParamsMismatch { .. }));
    assert!(msg.contains("seed: file 3 ≠ asked 4"), "{msg}");
    assert!(msg.contains("photons_per_direction"), "{msg}");
    let other_medium = BssrdfParams {
        medium: Medium::new(4.0, [0.9, 0.5, 0.3], 0.0, Some(1.4)).unwrap(),
        ..params()
    };
    assert!(
        store::load_expecting(&path, &other_medium)
            .unwrap_err()
            .to_string()
            .contains("albedo")
    );
}

/// A header whose grid is far larger than its tensors (a few KB of file saying `phi_l` is two
/// million) is refused by the grid's limits before anything of that size is allocated.
#[test]
fn a_header_with_an_absurd_grid_size_is_refused_by_its_limit() {
    let (dir, path, grid) = saved();
    let mut params = serde_json::to_value(grid.params).unwrap();
    params["grid"]["phi_l"] = 2_000_000.into();
    let forged = dir.path().join("forged.safetensors");
    let format = (store::FORMAT, store::FORMAT_VERSION);
    common::rewrite_with_field(&path, &forged, format, "params", &params.to_string());
    let err = store::load(&forged).unwrap_err().to_string();
    assert!(
        err.contains("phi_l is 2000000, above the limit of 1024"),
        "{err}"
    );
}
