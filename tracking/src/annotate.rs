//! Frames drawn for people: detected markers, ChArUco corners, target axes
//! and the corners reprojected from the solved poses.

use charuco::{ImageDetections, TargetOutcome};
use geometry::CameraModel;
use nalgebra::{Point2, Point3};
use opencv::core::{Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;
use rig::Rig;

const DETECTED: (f64, f64, f64) = (0.0, 255.0, 0.0);
const REPROJECTED: (f64, f64, f64) = (255.0, 0.0, 255.0);
const CHARUCO: (f64, f64, f64) = (0.0, 200.0, 255.0);

fn colour((b, g, r): (f64, f64, f64)) -> Scalar {
    Scalar::new(b, g, r, 0.0)
}

fn pixel(point: Point2<f64>) -> Point {
    Point::new(point.x.round() as i32, point.y.round() as i32)
}

/// Draws one camera's detections onto a BGR copy of its image.
pub fn annotate_image(
    image: &Mat,
    rig: &Rig,
    camera: &CameraModel,
    detections: &ImageDetections,
) -> opencv::Result<Mat> {
    let mut canvas = Mat::default();
    if image.channels() == 1 {
        imgproc::cvt_color(image, &mut canvas, imgproc::COLOR_GRAY2BGR, 0)?;
    } else {
        canvas = image.try_clone()?;
    }
    for marker in &detections.markers {
        for k in 0..4 {
            imgproc::line(
                &mut canvas,
                pixel(marker.corners_px[k]),
                pixel(marker.corners_px[(k + 1) % 4]),
                colour(DETECTED),
                1,
                imgproc::LINE_AA,
                0,
            )?;
        }
        imgproc::put_text(
            &mut canvas,
            &format!("{}:{}", rig.targets[marker.target].name, marker.id),
            pixel(marker.corners_px[0]),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.4,
            colour(DETECTED),
            1,
            imgproc::LINE_AA,
            false,
        )?;
    }
    for result in &detections.targets {
        for corner in &result.charuco_corners {
            imgproc::circle(
                &mut canvas,
                pixel(corner.pixel),
                3,
                colour(CHARUCO),
                1,
                imgproc::LINE_AA,
                0,
            )?;
        }
        let TargetOutcome::Pose(estimate) = &result.outcome else {
            continue;
        };
        let spec = &rig.targets[result.target];
        let camera_from_target = estimate.camera_from_target.pose;
        for marker in spec.markers() {
            for corner in marker.corners_in_target {
                if let Some(projected) = camera.project(&(camera_from_target * corner)) {
                    imgproc::circle(
                        &mut canvas,
                        pixel(projected),
                        2,
                        colour(REPROJECTED),
                        -1,
                        imgproc::LINE_AA,
                        0,
                    )?;
                }
            }
        }
        let axis_length = 0.5 * spec.extent_m();
        let Some(origin) = camera.project(&(camera_from_target * Point3::origin())) else {
            continue;
        };
        for (axis, axis_colour) in [
            (Point3::new(axis_length, 0.0, 0.0), (0.0, 0.0, 255.0)),
            (Point3::new(0.0, axis_length, 0.0), (0.0, 255.0, 0.0)),
            (Point3::new(0.0, 0.0, axis_length), (255.0, 0.0, 0.0)),
        ] {
            if let Some(end) = camera.project(&(camera_from_target * axis)) {
                imgproc::arrowed_line(
                    &mut canvas,
                    pixel(origin),
                    pixel(end),
                    colour(axis_colour),
                    2,
                    imgproc::LINE_AA,
                    0,
                    0.1,
                )?;
            }
        }
        imgproc::put_text(
            &mut canvas,
            &spec.name,
            pixel(origin),
            imgproc::FONT_HERSHEY_SIMPLEX,
            0.6,
            colour((255.0, 255.0, 255.0)),
            2,
            imgproc::LINE_AA,
            false,
        )?;
    }
    Ok(canvas)
}

const BAND: (f64, f64, f64) = (255.0, 255.0, 0.0);
const PEG_TOUCHED: (f64, f64, f64) = (0.0, 255.0, 0.0);
const PEG_INSIDE: (f64, f64, f64) = (0.0, 200.0, 255.0);
const PEG_FREE: (f64, f64, f64) = (128.0, 128.0, 128.0);

/// Draws the band of a frame onto `canvas` (the band camera's annotated
/// image): the centreline, a 2σ circle every few nodes, and every peg —
/// green when touched, orange when only inside, gray otherwise.
pub fn annotate_band(
    canvas: &mut Mat,
    rig: &Rig,
    camera: &CameraModel,
    detections: &ImageDetections,
    band: &rig::BandRecord,
) -> opencv::Result<()> {
    let Some(spec) = &rig.band else { return Ok(()) };
    let TargetOutcome::Pose(board) = &detections.targets[spec.board].outcome else {
        return Ok(());
    };
    let camera_from_board = board.camera_from_target.pose;
    let project =
        |x: f64, y: f64, z: f64| camera.project(&(camera_from_board * Point3::new(x, y, z)));
    let label = format!("band: {}", band.status);
    imgproc::put_text(
        canvas,
        &label,
        Point::new(20, 40),
        imgproc::FONT_HERSHEY_SIMPLEX,
        0.9,
        colour(BAND),
        2,
        imgproc::LINE_AA,
        false,
    )?;
    let points: Vec<Point> = band
        .points
        .iter()
        .filter_map(|p| project(p[0], p[1], spec.height_m).map(pixel))
        .collect();
    for k in 0..points.len() {
        imgproc::line(
            canvas,
            points[k],
            points[(k + 1) % points.len()],
            colour(BAND),
            1,
            imgproc::LINE_AA,
            0,
        )?;
    }
    for (point, covariance) in band.points.iter().zip(&band.covariance).step_by(10) {
        let sigma = covariance[0].max(covariance[2]).sqrt();
        if let (Some(centre), Some(edge)) = (
            project(point[0], point[1], spec.height_m),
            project(point[0] + 2.0 * sigma, point[1], spec.height_m),
        ) {
            let radius = (edge - centre).norm().round().max(1.0) as i32;
            imgproc::circle(
                canvas,
                pixel(centre),
                radius,
                colour(BAND),
                1,
                imgproc::LINE_AA,
                0,
            )?;
        }
    }
    for peg in &spec.pegs {
        let state = if band.pegs_touched.contains(&peg.name) {
            PEG_TOUCHED
        } else if band.pegs_inside.contains(&peg.name) {
            PEG_INSIDE
        } else {
            PEG_FREE
        };
        let (x, y) = (peg.centre_in_board.x, peg.centre_in_board.y);
        if let (Some(centre), Some(edge)) = (
            project(x, y, peg.height_m),
            project(x + peg.radius_m, y, peg.height_m),
        ) {
            let radius = (edge - centre).norm().round().max(2.0) as i32;
            imgproc::circle(
                canvas,
                pixel(centre),
                radius,
                colour(state),
                2,
                imgproc::LINE_AA,
                0,
            )?;
            imgproc::put_text(
                canvas,
                &peg.name,
                pixel(centre),
                imgproc::FONT_HERSHEY_SIMPLEX,
                0.5,
                colour(state),
                1,
                imgproc::LINE_AA,
                false,
            )?;
        }
    }
    Ok(())
}
