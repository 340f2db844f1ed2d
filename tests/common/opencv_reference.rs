//! Plain OpenCV 4.6, as a user would run it on the same image: the reference
//! that benchvision's marker recall is held against.
#![allow(dead_code, clippy::unwrap_used)]

use std::collections::BTreeMap;

use nalgebra::Point2;

use opencv::core::{Mat, Point2f, Point3f, Vector};
use opencv::prelude::*;

/// `(target index, marker id)` of every rig marker OpenCV 4.6 decodes in
/// `image`: `detectMarkers` with default parameters per dictionary of the
/// rig, then `refineDetectedMarkers` with each target's markers as a
/// `Board` (its own model, so the legacy ChArUco layout is right), given K
/// and the distortion.
pub fn opencv_rig_markers(
    image: &Mat,
    rig: &rig::Rig,
    camera: &str,
) -> BTreeMap<(usize, u32), [Point2<f64>; 4]> {
    let intrinsics = &rig.camera(camera).unwrap().intrinsics;
    let k = intrinsics.camera_matrix;
    let camera_matrix = Mat::from_slice_2d(&[
        [k[(0, 0)], k[(0, 1)], k[(0, 2)]],
        [k[(1, 0)], k[(1, 1)], k[(1, 2)]],
        [k[(2, 0)], k[(2, 1)], k[(2, 2)]],
    ])
    .unwrap();
    let distortion = Mat::from_slice(&intrinsics.distortion)
        .unwrap()
        .try_clone()
        .unwrap();
    let parameters = opencv::aruco::DetectorParameters::create().unwrap();
    let mut found = BTreeMap::new();
    for dictionary in rig.dictionaries() {
        if dictionary.is_apriltag() {
            continue;
        }
        let opencv_dictionary = charuco::opencv_dictionary(dictionary).unwrap();
        let mut corners: Vector<Vector<Point2f>> = Vector::new();
        let mut ids: Vector<i32> = Vector::new();
        let mut rejected: Vector<Vector<Point2f>> = Vector::new();
        opencv::aruco::detect_markers(
            image,
            &opencv_dictionary,
            &mut corners,
            &mut ids,
            &parameters,
            &mut rejected,
        )
        .unwrap();
        for (index, target) in rig.targets.iter().enumerate() {
            if target.dictionary != dictionary {
                continue;
            }
            let models = target.markers();
            let mut object_points: Vector<Vector<Point3f>> = Vector::new();
            let mut board_ids: Vector<i32> = Vector::new();
            for model in &models {
                let corners: Vector<Point3f> = model
                    .corners_in_target
                    .iter()
                    .map(|c| Point3f::new(c.x as f32, c.y as f32, c.z as f32))
                    .collect();
                object_points.push(corners);
                board_ids.push(model.id as i32);
            }
            let board =
                opencv::aruco::Board::create(&object_points, &opencv_dictionary, &board_ids)
                    .unwrap();
            let mut recovered: Vector<i32> = Vector::new();
            opencv::aruco::refine_detected_markers(
                image,
                &board,
                &mut corners,
                &mut ids,
                &mut rejected,
                &camera_matrix,
                &distortion,
                10.0,
                3.0,
                true,
                &mut recovered,
                &parameters,
            )
            .unwrap();
            for (id, marker_corners) in ids.iter().zip(corners.iter()) {
                let Ok(id) = u32::try_from(id) else { continue };
                if models.iter().any(|model| model.id == id) {
                    let corner = |k: usize| {
                        let point = marker_corners.get(k).unwrap();
                        Point2::new(f64::from(point.x), f64::from(point.y))
                    };
                    found.insert((index, id), [corner(0), corner(1), corner(2), corner(3)]);
                }
            }
        }
    }
    found
}
