//! Helpers shared by the tracker's rendered-scene tests.
#![allow(dead_code, clippy::unwrap_used)]

use datasets::scene::Scene;
use opencv::core::Mat;
use opencv::prelude::*;

/// An 8-bit gray image as an OpenCV matrix (a copy).
pub fn mat_of(image: &image::GrayImage) -> Mat {
    let (width, height) = image.dimensions();
    Mat::new_rows_cols_with_data(height as i32, width as i32, image.as_raw())
        .unwrap()
        .try_clone()
        .unwrap()
}

/// The scene without the objects that carry `target`.
pub fn without(scene: &Scene, target: &str) -> Scene {
    Scene {
        objects: scene
            .objects
            .iter()
            .filter(|object| object.carries.as_deref() != Some(target))
            .cloned()
            .collect(),
    }
}
