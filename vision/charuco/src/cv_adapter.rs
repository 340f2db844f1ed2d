//! The only place that speaks OpenCV's `rvec`/`tvec`: they are
//! `camera_from_object`, converted here once.

use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3, Translation3, UnitQuaternion, Vector3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Vector, CV_64F};
use opencv::prelude::*;

use crate::CharucoError;

/// `camera_from_object` from OpenCV's rotation vector and translation.
pub fn pose_from_rvec_tvec(rvec: &Mat, tvec: &Mat) -> Result<Pose, CharucoError> {
    let read = |mat: &Mat, index: i32| -> Result<f64, CharucoError> {
        mat.at::<f64>(index)
            .copied()
            .map_err(CharucoError::opencv("rvec/tvec access"))
    };
    let rotation_vector = Vector3::new(read(rvec, 0)?, read(rvec, 1)?, read(rvec, 2)?);
    let translation = Vector3::new(read(tvec, 0)?, read(tvec, 1)?, read(tvec, 2)?);
    Ok(Pose::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_scaled_axis(rotation_vector),
    ))
}

/// OpenCV's camera matrix and distortion coefficients of a camera model.
pub fn camera_mats(camera: &CameraModel) -> Result<(Mat, Mat), CharucoError> {
    let matrix = Mat::from_slice_2d(&[
        [camera.fx, 0.0, camera.cx],
        [0.0, camera.fy, camera.cy],
        [0.0, 0.0, 1.0],
    ])
    .map_err(CharucoError::opencv("camera matrix"))?;
    let distortion = Mat::from_slice(&camera.distortion())
        .map_err(CharucoError::opencv("distortion"))?
        .try_clone()
        .map_err(CharucoError::opencv("distortion"))?;
    Ok((matrix, distortion))
}

/// The candidate `camera_from_object` poses of OpenCV's `solvePnPGeneric`
/// (IPPE for planar points returns both solutions of the planar ambiguity).
pub fn solve_pnp_candidates(
    points_in_object: &[Point3<f64>],
    pixels: &[Point2<f64>],
    camera: &CameraModel,
    planar: bool,
) -> Result<Vec<Pose>, CharucoError> {
    let object: Vector<Point3f> = points_in_object
        .iter()
        .map(|p| Point3f::new(p.x as f32, p.y as f32, p.z as f32))
        .collect();
    let image: Vector<Point2f> = pixels
        .iter()
        .map(|p| Point2f::new(p.x as f32, p.y as f32))
        .collect();
    let (matrix, distortion) = camera_mats(camera)?;
    let mut rvecs: Vector<Mat> = Vector::new();
    let mut tvecs: Vector<Mat> = Vector::new();
    let mut errors = Mat::default();
    let method = if planar {
        calib3d::SolvePnPMethod::SOLVEPNP_IPPE
    } else {
        calib3d::SolvePnPMethod::SOLVEPNP_SQPNP
    };
    let no_guess = Mat::default();
    calib3d::solve_pnp_generic(
        &object,
        &image,
        &matrix,
        &distortion,
        &mut rvecs,
        &mut tvecs,
        false,
        method,
        &no_guess,
        &no_guess,
        &mut errors,
    )
    .map_err(CharucoError::opencv("solvePnPGeneric"))?;
    let mut poses = Vec::new();
    for (rvec, tvec) in rvecs.iter().zip(tvecs.iter()) {
        let mut rvec64 = Mat::default();
        let mut tvec64 = Mat::default();
        rvec.convert_to(&mut rvec64, CV_64F, 1.0, 0.0)
            .map_err(CharucoError::opencv("convertTo"))?;
        tvec.convert_to(&mut tvec64, CV_64F, 1.0, 0.0)
            .map_err(CharucoError::opencv("convertTo"))?;
        poses.push(pose_from_rvec_tvec(&rvec64, &tvec64)?);
    }
    Ok(poses)
}
