//! EXR and PNG output, read back from real files.

use weavelight::render::image::{
    ImageError, LinearImage, read_exr, srgb_decode, srgb_encode, write_exr, write_png_preview,
};

/// A 7 × 5 image whose pixels differ from each other and across channels, with values
/// beyond 1 and tiny ones that half floats would lose.
fn test_image() -> LinearImage {
    let (w, h) = (7, 5);
    let rgb = (0..w * h)
        .map(|i| {
            let f = i as f32;
            [f * 0.37, 1e-7 * (f + 1.0), 100.0 - f]
        })
        .collect();
    let mut image = LinearImage::from_rgb(w, h, rgb).unwrap();
    let l2: Vec<[f32; 3]> = (0..w * h)
        .map(|i| [i as f32, 2.0 * i as f32, -1.0])
        .collect();
    image.add_rgb_layer("L2", &l2).unwrap();
    image
        .add_channel(
            "shadow.Y",
            (0..w * h).map(|i| (i % 3) as f32 / 2.0).collect(),
        )
        .unwrap();
    image
        .set_metadata(
            "weavelight/sun",
            "55.7558° N, 37.6173° E, 2026-06-21 17:00 UTC+3",
        )
        .unwrap();
    image
        .set_metadata("weavelight/units", "W/m²/sr, linear sRGB")
        .unwrap();
    image
}

#[test]
fn exr_round_trips_every_channel_and_attribute_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("frame.exr");
    let image = test_image();
    write_exr(&path, &image).unwrap();
    let back = read_exr(&path).unwrap();
    assert_eq!((back.width(), back.height()), (7, 5));
    // 32-bit floats, lossless compression: bit-exact.
    assert_eq!(back.rgb(), image.rgb());
    for name in ["L2.R", "L2.G", "L2.B", "shadow.Y"] {
        assert_eq!(back.channel(name), image.channel(name), "{name}");
    }
    assert_eq!(
        back.metadata("weavelight/sun"),
        Some("55.7558° N, 37.6173° E, 2026-06-21 17:00 UTC+3")
    );
    assert_eq!(
        back.metadata("weavelight/units"),
        Some("W/m²/sr, linear sRGB")
    );
    // Only the file itself is left in the directory (no temporary).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    // The primaries are stated in the file: Rec. 709 / sRGB with a D65 white.
    let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
    let chroma = meta.headers[0].shared_attributes.chromaticities.unwrap();
    assert_eq!((chroma.red.x(), chroma.white.y()), (0.64, 0.3290));
    // A standard EXR: the magic number 76 2f 31 01 opens the file.
    assert_eq!(
        &std::fs::read(&path).unwrap()[..4],
        &[0x76, 0x2f, 0x31, 0x01]
    );
}

/// The exr crate keeps attributes in a hash map whose order changes from one map to the next;
/// the writer sorts them, so one image gives one file, byte for byte.
#[test]
fn the_same_image_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mut image = test_image();
    for k in 0..12 {
        image
            .set_metadata(&format!("weavelight/key{k}"), &format!("value {k}"))
            .unwrap();
    }
    let files: Vec<Vec<u8>> = (0..4)
        .map(|i| {
            let path = dir.path().join(format!("frame{i}.exr"));
            write_exr(&path, &image).unwrap();
            let back = read_exr(&path).unwrap();
            assert_eq!(back.metadata("weavelight/key7"), Some("value 7"));
            assert_eq!(back.rgb(), image.rgb());
            std::fs::read(&path).unwrap()
        })
        .collect();
    assert!(files.windows(2).all(|w| w[0] == w[1]));
    // Sorted by name in the header: "channels" before "compression" before "weavelight/…".
    let text = String::from_utf8_lossy(&files[0]);
    let (c, w) = (
        text.find("channels").unwrap(),
        text.find("weavelight/key0").unwrap(),
    );
    assert!(c < w && text.find("compression").unwrap() < w);
}

#[test]
fn png_preview_applies_exposure_and_the_srgb_curve() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.png");
    // At +1 stop: linear 0.25 → 0.5 → sRGB 0.7354 → 188; 0.09 → 18 % grey → 0.4614 → 118;
    // 0.0009 → 0.0018, on the linear toe: 12.92 · 0.0018 · 255 = 5.9 → 6. NaN and negatives
    // give 0, anything over 1 clips to 255.
    let rgb = vec![[0.25, 0.09, 0.0009], [f32::NAN, -1.0, 1e9]];
    let image = LinearImage::from_rgb(2, 1, rgb).unwrap();
    write_png_preview(&path, &image, 1.0).unwrap();
    let png = image::open(&path).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (2, 1));
    assert_eq!(png.get_pixel(0, 0).0, [188, 118, 6]);
    assert_eq!(png.get_pixel(1, 0).0, [0, 0, 255]);
}

#[test]
fn srgb_curve_matches_the_standard() {
    // IEC 61966-2-1: the two pieces meet at 0.0031308 ↔ 0.04045; 18 % grey encodes to 0.4614.
    assert!((srgb_encode(0.003_130_8) - 0.040_45).abs() < 1e-5);
    assert!((srgb_encode(0.18) - 0.461_4).abs() < 1e-4);
    assert_eq!((srgb_encode(0.0), srgb_encode(1.0)), (0.0, 1.0));
    for i in 0..=100 {
        let l = i as f32 / 100.0;
        assert!((srgb_decode(srgb_encode(l)) - l).abs() < 1e-5, "{l}");
    }
}

#[test]
fn bad_images_and_names_are_refused() {
    assert!(matches!(
        LinearImage::new(0, 4),
        Err(ImageError::Size { .. })
    ));
    assert!(matches!(
        LinearImage::from_rgb(2, 2, vec![[0.0; 3]; 3]),
        Err(ImageError::LayerSize { .. })
    ));
    let mut image = LinearImage::new(2, 2).unwrap();
    assert!(matches!(
        image.add_channel("R", vec![0.0; 4]),
        Err(ImageError::Name(_))
    ));
    assert!(matches!(
        image.add_channel("", vec![0.0; 4]),
        Err(ImageError::Name(_))
    ));
    assert!(matches!(
        image.add_channel("tab\t", vec![0.0; 4]),
        Err(ImageError::Name(_))
    ));
    assert!(matches!(
        image.add_channel("Z", vec![0.0; 3]),
        Err(ImageError::LayerSize { .. })
    ));
    image.add_channel("Z", vec![0.0; 4]).unwrap();
    assert!(matches!(
        image.add_channel("Z", vec![0.0; 4]),
        Err(ImageError::Name(_))
    ));
}

#[test]
fn unreadable_files_name_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.exr");
    let err = read_exr(&missing).unwrap_err().to_string();
    assert!(err.contains("missing.exr"), "{err}");
    let junk = dir.path().join("junk.exr");
    std::fs::write(&junk, b"not an exr").unwrap();
    let err = read_exr(&junk).unwrap_err().to_string();
    assert!(
        err.contains("junk.exr") && err.contains("not a readable EXR"),
        "{err}"
    );
    // Writing into a directory that does not exist fails with its path, leaving nothing.
    let nowhere = dir.path().join("no/such/dir/frame.exr");
    let err = write_exr(&nowhere, &LinearImage::new(1, 1).unwrap())
        .unwrap_err()
        .to_string();
    assert!(err.contains("frame.exr"), "{err}");
}
