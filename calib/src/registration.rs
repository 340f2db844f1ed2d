//! Registration: the transform between two frames from three or more
//! features located in both (a fixture's holes touched by the robot and known
//! on the board, features seen by a depth camera, ...).
//!
//! The fit is Kabsch's rigid fit (`geometry::rigid_fit`), optionally with the
//! scale of Umeyama's similarity. Its covariance follows the `geometry`
//! crate's convention (`δt = t* − t`, `δθ = log(R* Rᵀ)` about the `to`
//! frame's axes, order x, y, z, rot_x, rot_y, rot_z, m² and rad²), from the
//! point Jacobian and the residual scatter, never below the declared
//! measurement noise.

use std::fmt;

use geometry::{
    rigid_fit, rigid_fit_covariance, similarity_fit_covariance, similarity_scale, CameraModel,
    Pose, PoseWithCovariance,
};
use nalgebra::{Matrix3, Point2, Point3, Vector3};

use crate::CalibError;

/// Features needed to fix a rigid transform.
pub const MIN_POINTS: usize = 3;
/// A point whose residual exceeds this many declared standard deviations is
/// flagged: the norm of a 3-D isotropic Gaussian of σ per axis stays below
/// 4σ in 99.9 % of draws.
const LARGE_RESIDUAL_SIGMAS: f64 = 4.0;
/// The residual scatter is flagged when it exceeds the declared measurement
/// noise by this factor: the declaration (or a point) is then wrong.
const SCATTER_ABOVE_DECLARED_FACTOR: f64 = 3.0;

/// Whether the two point sets may differ in scale.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ScaleMode {
    /// A rigid transform: both sets are in metres (the default).
    #[default]
    Fixed,
    /// A similarity `to = s · R · from + t`: the scale is estimated too
    /// (one set in unknown units, or a camera with a depth scale error).
    Estimated,
}

/// How to register.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegistrationOptions {
    /// Fixed (rigid) or estimated scale.
    pub scale: ScaleMode,
    /// Declared standard deviation per axis of one residual `to − T·from`
    /// (the noise of both measurements together), metres. The covariance
    /// uses the larger of this and the scatter of the residuals.
    pub measurement_sigma_m: f64,
}

impl Default for RegistrationOptions {
    /// Rigid, with 0.5 mm per axis: a feature touched by a robot's tool tip
    /// or measured with a ruler.
    fn default() -> Self {
        RegistrationOptions {
            scale: ScaleMode::Fixed,
            measurement_sigma_m: 0.5e-3,
        }
    }
}

/// How far one point is from where the fitted transform puts it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PointResidual {
    /// Index of the point in the input.
    pub index: usize,
    /// `point_in_to − s · to_from_from · point_in_from`, metres in the `to` frame.
    pub residual_in_to: Vector3<f64>,
    /// Its length, metres.
    pub residual_m: f64,
}

/// Something about a registration that a user should look at.
#[derive(Debug, Clone, PartialEq)]
pub enum RegistrationWarning {
    /// Three points fix the transform with no redundancy to check it.
    MinimalPointCount,
    /// One point lies much farther from the fit than the declared noise allows.
    LargeResidual {
        index: usize,
        residual_m: f64,
        declared_sigma_m: f64,
    },
    /// The residuals scatter much more than the declared noise.
    ScatterAboveDeclared {
        scatter_sigma_m: f64,
        declared_sigma_m: f64,
    },
}

impl fmt::Display for RegistrationWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RegistrationWarning::MinimalPointCount => write!(
                f,
                "only {MIN_POINTS} points: the transform is fixed but nothing checks it; add a fourth"
            ),
            RegistrationWarning::LargeResidual {
                index,
                residual_m,
                declared_sigma_m,
            } => write!(
                f,
                "point {index}: residual {:.3} mm is more than {LARGE_RESIDUAL_SIGMAS} times the declared {:.3} mm",
                1e3 * residual_m,
                1e3 * declared_sigma_m
            ),
            RegistrationWarning::ScatterAboveDeclared {
                scatter_sigma_m,
                declared_sigma_m,
            } => write!(
                f,
                "residuals scatter {:.3} mm per axis, more than {SCATTER_ABOVE_DECLARED_FACTOR} times the declared {:.3} mm",
                1e3 * scatter_sigma_m,
                1e3 * declared_sigma_m
            ),
        }
    }
}

/// The result of [`register`].
#[derive(Debug, Clone, PartialEq)]
pub struct Registration {
    /// `to_from_from` with its 6×6 covariance (the scale's uncertainty, when
    /// estimated, marginalised out).
    pub to_from_from: PoseWithCovariance,
    /// The scale `s` of `to = s · R · from + t`; exactly 1 for
    /// [`ScaleMode::Fixed`].
    pub scale: f64,
    /// Standard deviation of the scale (0 when fixed).
    pub scale_sigma: f64,
    /// One residual per input point, in input order.
    pub residuals: Vec<PointResidual>,
    /// RMS of the residual lengths, metres.
    pub rms_m: f64,
    /// Largest residual length, metres.
    pub max_m: f64,
    /// Standard deviation per axis estimated from the residuals,
    /// `sqrt(Σ|r|² / (3N − parameters))`, metres.
    pub scatter_sigma_m: f64,
    /// The standard deviation the covariance uses: the larger of the
    /// scatter and the declared measurement noise, metres.
    pub sigma_m: f64,
    pub warnings: Vec<RegistrationWarning>,
}

impl Registration {
    /// Maps a point of the `from` frame into the `to` frame (with the scale).
    pub fn map_point(&self, point_in_from: &Point3<f64>) -> Point3<f64> {
        self.to_from_from.pose * Point3::from(point_in_from.coords * self.scale)
    }
}

/// The transform `to_from_from` that best maps `points_in_from` onto
/// `points_in_to` (pairs in the same order), with per-point residuals and
/// the pose covariance.
///
/// Errors: fewer than three points, different counts, a non-finite
/// coordinate, a declared noise that is not positive, or points (in either
/// set) that lie on one line to within the declared noise, which leaves the
/// rotation about that line free.
pub fn register(
    points_in_from: &[Point3<f64>],
    points_in_to: &[Point3<f64>],
    options: &RegistrationOptions,
) -> Result<Registration, CalibError> {
    if points_in_from.len() != points_in_to.len() {
        return Err(CalibError::PointCountMismatch {
            from: points_in_from.len(),
            to: points_in_to.len(),
        });
    }
    if points_in_from.len() < MIN_POINTS {
        return Err(CalibError::TooFewPoints {
            found: points_in_from.len(),
            needed: MIN_POINTS,
        });
    }
    let declared_sigma_m = options.measurement_sigma_m;
    if !(declared_sigma_m.is_finite() && declared_sigma_m > 0.0) {
        return Err(CalibError::InvalidOption {
            what: "measurement sigma".into(),
            reason: format!("must be a positive length in metres, got {declared_sigma_m}"),
        });
    }
    for (index, (from, to)) in points_in_from.iter().zip(points_in_to).enumerate() {
        if !(from.coords.iter().chain(to.coords.iter())).all(|value| value.is_finite()) {
            return Err(CalibError::NonFinitePoint { index });
        }
    }
    for (set, points) in [("from", points_in_from), ("to", points_in_to)] {
        let spread_m = off_line_spread_m(points);
        if spread_m < declared_sigma_m {
            return Err(CalibError::CollinearPoints {
                set: set.into(),
                spread_m,
                sigma_m: declared_sigma_m,
            });
        }
    }
    let collinear = || CalibError::CollinearPoints {
        set: "from".into(),
        spread_m: off_line_spread_m(points_in_from),
        sigma_m: declared_sigma_m,
    };
    let rigid = rigid_fit(points_in_from, points_in_to).ok_or_else(collinear)?;
    let (pose, scale, parameters) = match options.scale {
        ScaleMode::Fixed => (rigid, 1.0, 6),
        ScaleMode::Estimated => {
            let (scale, translation) =
                similarity_scale(&rigid, points_in_from, points_in_to).ok_or_else(collinear)?;
            if !(scale.is_finite() && scale > 0.0) {
                return Err(CalibError::InvalidOption {
                    what: "estimated scale".into(),
                    reason: format!("the points give a scale of {scale}: they do not correspond"),
                });
            }
            (Pose::from_parts(translation, rigid.rotation), scale, 7)
        }
    };

    let residuals: Vec<PointResidual> = points_in_from
        .iter()
        .zip(points_in_to)
        .enumerate()
        .map(|(index, (from, to))| {
            let residual_in_to = to - pose * Point3::from(from.coords * scale);
            PointResidual {
                index,
                residual_in_to,
                residual_m: residual_in_to.norm(),
            }
        })
        .collect();
    let count = residuals.len();
    let sum_squares: f64 = residuals.iter().map(|r| r.residual_m.powi(2)).sum();
    let rms_m = (sum_squares / count as f64).sqrt();
    let max_m = residuals.iter().map(|r| r.residual_m).fold(0.0, f64::max);
    let degrees_of_freedom = 3 * count - parameters;
    let scatter_sigma_m = (sum_squares / degrees_of_freedom as f64).sqrt();
    let sigma_m = scatter_sigma_m.max(declared_sigma_m);

    let (covariance, scale_sigma) = match options.scale {
        ScaleMode::Fixed => (
            rigid_fit_covariance(&pose, points_in_from, sigma_m).ok_or_else(collinear)?,
            0.0,
        ),
        ScaleMode::Estimated => {
            let (covariance, scale_variance) =
                similarity_fit_covariance(&pose, scale, points_in_from, sigma_m)
                    .ok_or_else(collinear)?;
            (covariance, scale_variance.max(0.0).sqrt())
        }
    };

    let mut warnings = Vec::new();
    if count == MIN_POINTS {
        warnings.push(RegistrationWarning::MinimalPointCount);
    }
    if scatter_sigma_m > SCATTER_ABOVE_DECLARED_FACTOR * declared_sigma_m {
        warnings.push(RegistrationWarning::ScatterAboveDeclared {
            scatter_sigma_m,
            declared_sigma_m,
        });
    }
    for residual in &residuals {
        if residual.residual_m > LARGE_RESIDUAL_SIGMAS * declared_sigma_m {
            warnings.push(RegistrationWarning::LargeResidual {
                index: residual.index,
                residual_m: residual.residual_m,
                declared_sigma_m,
            });
        }
    }
    Ok(Registration {
        to_from_from: PoseWithCovariance::new(pose, covariance),
        scale,
        scale_sigma,
        residuals,
        rms_m,
        max_m,
        scatter_sigma_m,
        sigma_m,
        warnings,
    })
}

/// RMS distance of the points from their best-fitting line, metres: how far
/// the set is from fixing a rotation about every axis.
fn off_line_spread_m(points: &[Point3<f64>]) -> f64 {
    let count = points.len() as f64;
    let centroid = points.iter().fold(Vector3::zeros(), |s, p| s + p.coords) / count;
    let scatter = points.iter().fold(Matrix3::zeros(), |s, p| {
        let d = p.coords - centroid;
        s + d * d.transpose()
    });
    let eigenvalues = scatter.symmetric_eigenvalues();
    let off_line = eigenvalues.sum() - eigenvalues.max();
    (off_line.max(0.0) / count).sqrt()
}

/// The point in the camera frame (x right, y down, z forward, metres) seen
/// at `pixel` (raw, distorted, OpenCV's convention) at `depth_m` along the
/// optical axis (the camera-frame z, as a depth camera reports it, not the
/// distance along the ray), with the full OpenCV distortion model.
pub fn deproject(
    camera: &CameraModel,
    pixel: &Point2<f64>,
    depth_m: f64,
) -> Result<Point3<f64>, CalibError> {
    if !(depth_m.is_finite() && depth_m > 0.0) {
        return Err(CalibError::NotDeprojectable {
            pixel: [pixel.x, pixel.y],
            reason: format!("depth {depth_m} m is not a positive distance"),
        });
    }
    let normalised = camera
        .normalised_from_pixel(pixel)
        .ok_or_else(|| CalibError::NotDeprojectable {
            pixel: [pixel.x, pixel.y],
            reason: "the lens distortion cannot be inverted there (outside the camera's one-to-one region)".into(),
        })?;
    Ok(Point3::new(
        normalised.x * depth_m,
        normalised.y * depth_m,
        depth_m,
    ))
}
