//! Helpers shared by the integration tests: write small images and measure
//! them back.
#![allow(dead_code)]

use std::path::Path;

use opencv::core::{self, Mat, MatTraitConst, Scalar, Vec3b, Vector};
use opencv::imgcodecs;

pub const WIDTH: i32 = 64;
pub const HEIGHT: i32 = 48;

/// A uniform image of `gray_level`, BGR or single-channel.
pub fn uniform_image(gray_level: u8, channels: i32) -> Mat {
    let mat_type = if channels == 1 {
        core::CV_8UC1
    } else {
        core::CV_8UC3
    };
    Mat::new_rows_cols_with_default(HEIGHT, WIDTH, mat_type, Scalar::all(f64::from(gray_level)))
        .unwrap()
}

/// Writes a uniform image; the format follows the extension.
pub fn write_uniform_image(path: &Path, gray_level: u8, channels: i32) {
    let image = uniform_image(gray_level, channels);
    let written = imgcodecs::imwrite(path.to_str().unwrap(), &image, &Vector::new()).unwrap();
    assert!(written, "imwrite failed for {}", path.display());
}

/// Bytes that start like a PNG but are garbage after the signature.
pub fn write_corrupt_png(path: &Path) {
    let mut bytes = vec![0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    let mut state: u32 = 0x1234_5678;
    for _ in 0..2000 {
        // xorshift32: deterministic "random" bytes.
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        bytes.push((state >> 24) as u8);
    }
    std::fs::write(path, bytes).unwrap();
}

/// Asserts the image is 8-bit BGR and every channel's mean is within
/// `tolerance` of `gray_level`, and the centre pixel too.
pub fn assert_gray_level(image: &Mat, gray_level: u8, tolerance: f64) {
    assert_eq!(image.typ(), core::CV_8UC3, "image must be 8-bit BGR");
    let mean = core::mean(image, &core::no_array()).unwrap();
    for channel in 0..3 {
        let difference = (mean[channel] - f64::from(gray_level)).abs();
        assert!(
            difference <= tolerance,
            "channel {channel} mean {} is not {gray_level} ± {tolerance}",
            mean[channel]
        );
    }
    let centre = image
        .at_2d::<Vec3b>(image.rows() / 2, image.cols() / 2)
        .unwrap();
    for channel in 0..3 {
        let difference = (f64::from(centre[channel]) - f64::from(gray_level)).abs();
        assert!(
            difference <= tolerance,
            "centre pixel {centre:?} is not {gray_level} ± {tolerance}"
        );
    }
}
