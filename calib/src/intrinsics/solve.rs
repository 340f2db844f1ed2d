//! Intrinsics from selected views: OpenCV's calibration, then views whose
//! residual is far above the others' rejected and the calibration re-run.

use opencv::calib3d;
use rig::{DistortionModel, Intrinsics};
use serde_json::{json, Value};

use super::cv_calibrate::calibrate;
use super::{CalibrationView, Coverage};
use crate::CalibError;

/// Views needed for intrinsics worth writing down.
const MIN_VIEWS: usize = 3;
/// Below this share of the grid covered, or of its border, the calibration
/// extrapolates the lens over much of the image: warn.
const MIN_COVERED_SHARE: f64 = 0.5;
const MIN_BORDER_SHARE: f64 = 0.3;

/// The lens model fitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LensModel {
    /// k1 k2 p1 p2 k3 (ROS `plumb_bob`).
    Brown5,
    /// k1 k2 p1 p2 without k3, for narrow lenses where k3 only fits noise.
    Brown4,
    /// k1 k2 p1 p2 k3 k4 k5 k6 (ROS `rational_polynomial`), wide lenses.
    Rational8,
}

impl LensModel {
    fn flags(self) -> i32 {
        match self {
            LensModel::Brown5 => 0,
            LensModel::Brown4 => calib3d::CALIB_FIX_K3,
            LensModel::Rational8 => calib3d::CALIB_RATIONAL_MODEL,
        }
    }

    fn parameter_names(self) -> &'static [&'static str] {
        match self {
            LensModel::Brown5 | LensModel::Brown4 => {
                &["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"]
            }
            LensModel::Rational8 => &[
                "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
            ],
        }
    }
}

/// How to calibrate.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsOptions {
    pub model: LensModel,
    /// A view whose RMS is more than this many times the median view's is
    /// an outlier (a misread corner, motion blur).
    pub outlier_factor: f64,
    /// ... and more than this, px: a good calibration's views all sit far
    /// below it, whatever their ratio.
    pub outlier_floor_px: f64,
    /// Rounds of rejection and re-calibration.
    pub max_rounds: usize,
}

impl Default for IntrinsicsOptions {
    fn default() -> Self {
        IntrinsicsOptions {
            model: LensModel::Brown5,
            outlier_factor: 3.0,
            outlier_floor_px: 0.3,
            max_rounds: 3,
        }
    }
}

/// The calibration and what it rests on.
#[derive(Debug, Clone, PartialEq)]
pub struct IntrinsicsResult {
    pub intrinsics: Intrinsics,
    /// RMS reprojection residual over every corner of the used views, px.
    pub rms_px: f64,
    /// Standard deviation of each parameter (fx, fy, cx, cy, k1, …).
    pub std_deviations: Vec<(String, f64)>,
    /// RMS residual per used view, px.
    pub per_view_rms_px: Vec<(String, f64)>,
    /// Views rejected as outliers, with the reason.
    pub rejected: Vec<(String, String)>,
    pub coverage: Coverage,
    pub warnings: Vec<String>,
}

/// Calibrates from `views` of an image `width` × `height` pixels.
pub fn calibrate_intrinsics(
    mut views: Vec<CalibrationView>,
    width: u32,
    height: u32,
    options: &IntrinsicsOptions,
) -> Result<IntrinsicsResult, CalibError> {
    if views.len() < MIN_VIEWS {
        return Err(CalibError::TooFewViews {
            what: "views with the target for intrinsics".into(),
            found: views.len(),
            needed: MIN_VIEWS,
        });
    }
    let mut rejected = Vec::new();
    let mut warnings = Vec::new();
    let mut result = calibrate(&views, width, height, options.model.flags())?;
    for _ in 0..options.max_rounds {
        let mut sorted = result.per_view_rms_px.clone();
        sorted.sort_by(f64::total_cmp);
        let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
        let limit = (options.outlier_factor * median).max(options.outlier_floor_px);
        let outliers: Vec<usize> = (0..views.len())
            .filter(|&i| {
                result
                    .per_view_rms_px
                    .get(i)
                    .is_some_and(|&rms| rms > limit)
            })
            .collect();
        if outliers.is_empty() {
            break;
        }
        if views.len() - outliers.len() < MIN_VIEWS {
            warnings.push(format!(
                "{} views have residuals above {limit:.2} px, but rejecting them would leave fewer than {MIN_VIEWS} views",
                outliers.len()
            ));
            break;
        }
        for &index in outliers.iter().rev() {
            let view = views.remove(index);
            rejected.push((
                view.name,
                format!(
                    "RMS {:.2} px, more than {:.1}× the median view's {median:.2} px",
                    result.per_view_rms_px[index], options.outlier_factor
                ),
            ));
        }
        result = calibrate(&views, width, height, options.model.flags())?;
    }
    let coverage = Coverage::of(&views, width, height);
    if coverage.covered_share < MIN_COVERED_SHARE || coverage.border_share < MIN_BORDER_SHARE {
        warnings.push(format!(
            "corners cover {:.0} % of the image ({:.0} % of its border): the lens is extrapolated where none were seen; add views with the target near the edges",
            100.0 * coverage.covered_share,
            100.0 * coverage.border_share
        ));
    }
    let names = options.model.parameter_names();
    let std_deviations = names
        .iter()
        .zip(&result.std_deviations)
        .map(|(name, sigma)| (name.to_string(), *sigma))
        .collect();
    let distortion: Vec<f64> = result
        .distortion
        .iter()
        .copied()
        .take(names.len() - 4)
        .collect();
    Ok(IntrinsicsResult {
        intrinsics: Intrinsics {
            image_width: width,
            image_height: height,
            camera_matrix: result.camera_matrix,
            distortion,
            model: DistortionModel::OpenCvPolynomial,
        },
        rms_px: result.rms_px,
        std_deviations,
        per_view_rms_px: views
            .iter()
            .map(|view| view.name.clone())
            .zip(result.per_view_rms_px.iter().copied())
            .collect(),
        rejected,
        coverage,
        warnings,
    })
}

impl IntrinsicsResult {
    /// The calibration result JSON (contract section 4), for camera `camera`.
    pub fn to_contract_json(&self, camera: &str) -> Value {
        let (fx, fy, cx, cy) = self.intrinsics.focal_and_centre();
        let max_view = self
            .per_view_rms_px
            .iter()
            .map(|(_, rms)| *rms)
            .fold(0.0, f64::max);
        json!({
            "kind": "intrinsics",
            "camera": camera,
            "image_size": [self.intrinsics.image_width, self.intrinsics.image_height],
            "fx": fx, "fy": fy, "cx": cx, "cy": cy,
            "distortion": self.intrinsics.distortion,
            "std_deviations": self.std_deviations.iter().map(|(name, sigma)| (name.clone(), json!(sigma))).collect::<serde_json::Map<_, _>>(),
            "views_used": self.per_view_rms_px.len(),
            "views": self.per_view_rms_px.iter().map(|(view, rms)| json!({"view": view, "rms_px": rms})).collect::<Vec<_>>(),
            "views_rejected": self.rejected.iter().map(|(view, reason)| json!({"view": view, "reason": reason})).collect::<Vec<_>>(),
            "residual_px": {"rms": self.rms_px, "max_view_rms": max_view},
            "coverage": self.coverage,
            "warnings": self.warnings,
        })
    }
}
