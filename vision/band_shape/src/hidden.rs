//! Where the band is known to be hidden or held: discs of the band's plane
//! placed from the robots' kinematics (gripper tips).

use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Vector2};
use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::imgproc;

use crate::extract::{drawing_pixel, opencv};
use crate::BandError;

/// Points on a disc's outline when it is blanked out of a mask.
const OUTLINE_POINTS: usize = 48;

/// A disc of the band's plane where a gripper holds or hides the band
/// (placed from the robot's kinematics): nothing measured there counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HiddenDisc {
    pub centre_in_board: Point2<f64>,
    pub radius_m: f64,
    /// The tip reaches down to the band's plane (it can hold and pull the
    /// band, not only hide it): a hidden stretch whose runs do not pin an
    /// apex is bridged round it.
    pub holds_band: bool,
}

impl HiddenDisc {
    pub(crate) fn covers(&self, point: &Point2<f64>) -> bool {
        (point - self.centre_in_board).norm() <= self.radius_m
    }
}

/// Blanks the image of every disc (on the plane `z = height_m` of the board)
/// out of a band mask whose top-left pixel is the image's `origin`.
pub(crate) fn blank_hidden(
    mask: &mut Mat,
    origin: Point,
    camera: &CameraModel,
    board_from_camera: &Pose,
    height_m: f64,
    hidden: &[HiddenDisc],
) -> Result<(), BandError> {
    let camera_from_board = board_from_camera.inverse();
    for disc in hidden {
        let outline: Vector<Point> = (0..OUTLINE_POINTS)
            .filter_map(|k| {
                let angle = std::f64::consts::TAU * k as f64 / OUTLINE_POINTS as f64;
                let on_plane =
                    disc.centre_in_board + Vector2::new(angle.cos(), angle.sin()) * disc.radius_m;
                drawing_pixel(camera, &camera_from_board, on_plane, height_m)
            })
            .collect();
        if outline.len() < 3 {
            continue;
        }
        let polygons: Vector<Vector<Point>> = std::iter::once(outline).collect();
        imgproc::fill_poly(
            mask,
            &polygons,
            Scalar::all(0.0),
            imgproc::LINE_8,
            0,
            Point::new(-origin.x, -origin.y),
        )
        .map_err(opencv("fillPoly"))?;
    }
    Ok(())
}
