//! Calibration views from images: the target's corners found with the
//! project's own detector (ChArUco boards, Kalibr AprilGrids) or OpenCV's
//! chessboard finder (plain chessboards), and each image's sharpness.
//!
//! An AprilGrid's points are the four corners of every tag read (by
//! libapriltag, refined on the tag's edges), numbered as Kalibr numbers
//! them ([`rig::AprilGridSpec::corner_id`]); every pass reads the same
//! corners, the later ones with the lens of the pass before for the edges.
//!
//! Our ChArUco detector predicts and verifies corners through the camera
//! model, which is what is being calibrated; so the first pass uses only the
//! refined corners of the board's markers (read without any model), and
//! later passes detect the chessboard corners with the intrinsics of the
//! pass before.

use charuco::{
    DetectorParams, ImageDetections, LensKnowledge, MarkerPolarity, RigDetector, TargetOutcome,
};
use nalgebra::{Matrix3, Point2, Point3};
use opencv::calib3d;
use opencv::core::{Mat, Point2f, Scalar, Size, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rig::{CameraSpec, DistortionModel, Intrinsics, Rig, TargetSpec};

use super::{CalibrationView, PlanarCorner, ViewCandidate};
use crate::CalibError;

/// The first guess of the focal length, in image widths (a ~55° lens): only
/// the first pass's marker edges are undistorted with it.
const GUESS_FOCAL_WIDTHS: f64 = 1.0;
/// Name of the camera the detector is built for while calibrating.
const CALIBRATING: &str = "calibrating";

fn cv(operation: &'static str) -> impl FnOnce(opencv::Error) -> CalibError {
    move |error| CalibError::NotConverged {
        reason: format!("OpenCV {operation}: {}", error.message),
    }
}

/// A pinhole guess for an image of `width` × `height`.
pub fn guess_intrinsics(width: u32, height: u32) -> Intrinsics {
    let focal = GUESS_FOCAL_WIDTHS * f64::from(width.max(height));
    Intrinsics {
        image_width: width,
        image_height: height,
        camera_matrix: Matrix3::new(
            focal,
            0.0,
            (f64::from(width) - 1.0) / 2.0,
            0.0,
            focal,
            (f64::from(height) - 1.0) / 2.0,
            0.0,
            0.0,
            1.0,
        ),
        distortion: vec![0.0; 5],
        model: DistortionModel::OpenCvPolynomial,
    }
}

/// What corners a pass reads from a ChArUco board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoardCorners {
    /// The four corners of each refined marker (no camera model needed).
    MarkerCorners,
    /// The chessboard corners of an accepted board pose.
    ChessboardCorners,
}

/// Finds one ChArUco target of a rig in images, with given intrinsics.
pub struct BoardViewDetector {
    detector: RigDetector,
    target: TargetSpec,
}

impl BoardViewDetector {
    /// A detector of `target` (a ChArUco board of `rig`) for a camera with
    /// `intrinsics`, known as well as `lens` says, its markers printed as
    /// `polarity` says.
    pub fn new(
        rig: &Rig,
        target: &str,
        intrinsics: Intrinsics,
        lens: LensKnowledge,
        polarity: MarkerPolarity,
    ) -> Result<Self, CalibError> {
        let Some(spec) = rig.target(target) else {
            let known: Vec<&str> = rig.targets.iter().map(|t| t.name.as_str()).collect();
            return Err(CalibError::BadInput {
                what: rig.path.display().to_string(),
                problem: format!("no target {target:?} (targets: {})", known.join(", ")),
            });
        };
        if spec.charuco().is_none() && spec.aprilgrid().is_none() {
            return Err(CalibError::BadInput {
                what: rig.path.display().to_string(),
                problem: format!(
                    "target {target:?} is not a ChArUco board or an AprilGrid: intrinsics need a board (or --chessboard)"
                ),
            });
        }
        let mut only_this = rig.clone();
        only_this.targets = vec![spec.clone()];
        only_this.reference = spec.name.clone();
        only_this.band = None;
        only_this.cameras = vec![CameraSpec {
            name: CALIBRATING.into(),
            intrinsics_path: "(being calibrated)".into(),
            intrinsics,
            static_camera: false,
        }];
        let params = DetectorParams {
            lens,
            polarity,
            ..DetectorParams::default()
        };
        let detector = RigDetector::new(&only_this, CALIBRATING, params).map_err(|error| {
            CalibError::BadInput {
                what: rig.path.display().to_string(),
                problem: error.to_string(),
            }
        })?;
        Ok(BoardViewDetector {
            detector,
            target: spec.clone(),
        })
    }

    /// The board's corners in `image` (named `name`), or `None` when there
    /// are none of the kind asked for.
    pub fn view(
        &self,
        name: &str,
        image: &Mat,
        corners: BoardCorners,
    ) -> Result<Option<CalibrationView>, CalibError> {
        let detections = self
            .detector
            .detect(image)
            .map_err(|error| CalibError::BadInput {
                what: name.to_string(),
                problem: error.to_string(),
            })?;
        // An AprilGrid has no chessboard: every pass reads its tags' corners.
        let found = if corners == BoardCorners::MarkerCorners || self.is_aprilgrid() {
            self.marker_corners(&detections)
        } else {
            self.chessboard_corners(&detections)
        };
        Ok((!found.is_empty()).then(|| CalibrationView {
            name: name.to_string(),
            corners: found,
        }))
    }

    /// True when the target is an AprilGrid (every pass reads its tags'
    /// corners; there is no chessboard).
    pub fn is_aprilgrid(&self) -> bool {
        self.target.aprilgrid().is_some()
    }

    fn marker_corners(&self, detections: &ImageDetections) -> Vec<PlanarCorner> {
        let models = self.target.markers();
        let grid = self.target.aprilgrid();
        detections
            .markers
            .iter()
            .filter(|marker| marker.refined)
            .filter_map(|marker| {
                let model = models.iter().find(|m| m.id == marker.id)?;
                Some((0..4).map(move |k| PlanarCorner {
                    id: match grid {
                        Some(grid) => grid.corner_id(marker.id - grid.first_id, k),
                        None => marker.id * 4 + k as u32,
                    },
                    in_target: model.corners_in_target[k],
                    pixel: marker.corners_px[k],
                }))
            })
            .flatten()
            .collect()
    }

    fn chessboard_corners(&self, detections: &ImageDetections) -> Vec<PlanarCorner> {
        let Some(board) = self.target.charuco() else {
            return Vec::new();
        };
        let Some(result) = detections.targets.first() else {
            return Vec::new();
        };
        if !matches!(result.outcome, TargetOutcome::Pose(_)) {
            return Vec::new();
        }
        result
            .charuco_corners
            .iter()
            .map(|corner| PlanarCorner {
                id: corner.id,
                in_target: board.corner_in_board(corner.id),
                pixel: corner.pixel,
            })
            .collect()
    }
}

/// A plain chessboard of `columns` × `rows` inner corners, `square_m` apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chessboard {
    pub columns: u32,
    pub rows: u32,
    pub square_m: f64,
}

impl Chessboard {
    /// The chessboard's corners in `image` (OpenCV's sector-based finder),
    /// or `None` when the whole board is not found.
    pub fn view(&self, name: &str, image: &Mat) -> Result<Option<CalibrationView>, CalibError> {
        let gray = gray(image)?;
        let mut corners: Vector<Point2f> = Vector::new();
        let found = calib3d::find_chessboard_corners_sb(
            &gray,
            Size::new(self.columns as i32, self.rows as i32),
            &mut corners,
            calib3d::CALIB_CB_EXHAUSTIVE | calib3d::CALIB_CB_ACCURACY,
        )
        .map_err(cv("findChessboardCornersSB"))?;
        if !found || corners.len() != (self.columns * self.rows) as usize {
            return Ok(None);
        }
        let view = corners
            .iter()
            .enumerate()
            .map(|(index, pixel)| {
                let index = index as u32;
                let (column, row) = (index % self.columns, index / self.columns);
                PlanarCorner {
                    id: index,
                    in_target: Point3::new(
                        f64::from(column) * self.square_m,
                        f64::from(row) * self.square_m,
                        0.0,
                    ),
                    pixel: Point2::new(f64::from(pixel.x), f64::from(pixel.y)),
                }
            })
            .collect();
        Ok(Some(CalibrationView {
            name: name.to_string(),
            corners: view,
        }))
    }
}

fn gray(image: &Mat) -> Result<Mat, CalibError> {
    if image.channels() == 1 {
        return Ok(image.clone());
    }
    let mut gray = Mat::default();
    imgproc::cvt_color(image, &mut gray, imgproc::COLOR_BGR2GRAY, 0).map_err(cv("cvtColor"))?;
    Ok(gray)
}

/// The variance of the image's Laplacian: low for blurred images.
pub fn sharpness(image: &Mat) -> Result<f64, CalibError> {
    let gray = gray(image)?;
    let mut laplacian = Mat::default();
    imgproc::laplacian(
        &gray,
        &mut laplacian,
        opencv::core::CV_64F,
        3,
        1.0,
        0.0,
        opencv::core::BORDER_DEFAULT,
    )
    .map_err(cv("Laplacian"))?;
    let (mut mean, mut deviation) = (Scalar::default(), Scalar::default());
    opencv::core::mean_std_dev(
        &laplacian,
        &mut mean,
        &mut deviation,
        &opencv::core::no_array(),
    )
    .map_err(cv("meanStdDev"))?;
    Ok(deviation[0] * deviation[0])
}

/// A candidate view of `image`, with its sharpness.
pub fn candidate(view: CalibrationView, image: &Mat) -> Result<ViewCandidate, CalibError> {
    Ok(ViewCandidate {
        view,
        sharpness: sharpness(image)?,
    })
}
