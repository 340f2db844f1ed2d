//! The one place OpenCV's `calibrateCamera` is called: views in, the
//! camera matrix, distortion, their standard deviations and the per-view
//! RMS out.

use nalgebra::Matrix3;
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Point3f, Size, TermCriteria, TermCriteria_Type, Vector};
use opencv::prelude::*;

use super::CalibrationView;
use crate::CalibError;

/// What `calibrateCamera` found.
pub(crate) struct CvCalibration {
    pub rms_px: f64,
    pub camera_matrix: Matrix3<f64>,
    pub distortion: Vec<f64>,
    /// OpenCV's order: fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6, …
    pub std_deviations: Vec<f64>,
    pub per_view_rms_px: Vec<f64>,
}

fn cv(operation: &'static str) -> impl FnOnce(opencv::Error) -> CalibError {
    move |error| CalibError::NotConverged {
        reason: format!("OpenCV {operation}: {}", error.message),
    }
}

pub(crate) fn calibrate(
    views: &[CalibrationView],
    width: u32,
    height: u32,
    flags: i32,
) -> Result<CvCalibration, CalibError> {
    let mut object_points: Vector<Vector<Point3f>> = Vector::new();
    let mut image_points: Vector<Vector<Point2f>> = Vector::new();
    for view in views {
        object_points.push(
            view.corners
                .iter()
                .map(|c| {
                    Point3f::new(
                        c.in_target.x as f32,
                        c.in_target.y as f32,
                        c.in_target.z as f32,
                    )
                })
                .collect(),
        );
        image_points.push(
            view.corners
                .iter()
                .map(|c| Point2f::new(c.pixel.x as f32, c.pixel.y as f32))
                .collect(),
        );
    }
    let mut camera_matrix = Mat::default();
    let mut distortion = Mat::default();
    let (mut rvecs, mut tvecs) = (Mat::default(), Mat::default());
    let (mut std_intrinsics, mut std_extrinsics) = (Mat::default(), Mat::default());
    let mut per_view = Mat::default();
    let criteria = TermCriteria::new(
        TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
        100,
        1e-12,
    )
    .map_err(cv("TermCriteria"))?;
    let rms_px = calib3d::calibrate_camera_extended(
        &object_points,
        &image_points,
        Size::new(width as i32, height as i32),
        &mut camera_matrix,
        &mut distortion,
        &mut rvecs,
        &mut tvecs,
        &mut std_intrinsics,
        &mut std_extrinsics,
        &mut per_view,
        flags,
        criteria,
    )
    .map_err(cv("calibrateCamera"))?;
    let values = |mat: &Mat, name: &'static str| -> Result<Vec<f64>, CalibError> {
        let mut converted = Mat::default();
        mat.convert_to(&mut converted, opencv::core::CV_64F, 1.0, 0.0)
            .map_err(cv(name))?;
        let flat = converted.reshape(1, 1).map_err(cv(name))?;
        Ok(flat.data_typed::<f64>().map_err(cv(name))?.to_vec())
    };
    let k = values(&camera_matrix, "camera matrix")?;
    if k.len() != 9 {
        return Err(CalibError::NotConverged {
            reason: "calibrateCamera returned no camera matrix".into(),
        });
    }
    Ok(CvCalibration {
        rms_px,
        camera_matrix: Matrix3::from_row_slice(&k),
        distortion: values(&distortion, "distortion")?,
        std_deviations: values(&std_intrinsics, "standard deviations")?,
        per_view_rms_px: values(&per_view, "per-view errors")?,
    })
}
