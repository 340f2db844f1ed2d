//! The result of a hand-eye calibration and its contract JSON (section 4).

use geometry::{quaternion_xyzw, PoseWithCovariance};
use nalgebra::SMatrix;
use serde_json::{json, Value};

use super::averaging::PoseSpread;
use super::closed_form::ClosedFormEstimate;
use super::observability::MotionSummary;
use super::refine::ViewResidual;
use super::HandEyeSetup;

/// A view left out, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RejectedView {
    pub view: String,
    pub reason: String,
}

/// Reprojection residuals over all target points of the views used, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelResidual {
    pub rms_px: f64,
    pub max_px: f64,
}

/// A hand-eye calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeResult {
    pub setup: HandEyeSetup,
    /// `flange_from_camera` (eye-in-hand) or `base_from_camera` (eye-to-hand),
    /// with its marginal covariance (robot and observation noise).
    pub parent_from_camera: PoseWithCovariance,
    /// `base_from_target` (eye-in-hand) or `flange_from_target` (eye-to-hand).
    pub parent_from_target: PoseWithCovariance,
    /// Joint 12×12 covariance of (camera transform, target transform), the
    /// camera transform first, each in the geometry crate's convention.
    pub joint_covariance: SMatrix<f64, 12, 12>,
    /// Every closed-form method's solution on the same views, for comparison.
    pub closed_form: Vec<ClosedFormEstimate>,
    /// Residuals of the views used, in input order.
    pub views: Vec<ViewResidual>,
    pub views_rejected: Vec<RejectedView>,
    /// `None` when no view observed target points.
    pub residual_px: Option<PixelResidual>,
    /// σ̂ of a pixel coordinate the covariance uses (after the floor).
    pub pixel_sigma_px: Option<f64>,
    /// Factor (≥ 1) the given target-pose covariances were scaled by.
    pub pose_variance_factor: Option<f64>,
    /// How much the robot turned between the views used.
    pub motion: MotionSummary,
    /// Spread of the target's pose in its parent over the kept views, from
    /// each view's own target pose and the refined camera transform.
    pub target_spread: PoseSpread,
    /// The lens, when it was refined with the hand-eye transforms.
    pub refined_camera: Option<geometry::CameraModel>,
    pub warnings: Vec<String>,
}

impl HandEyeResult {
    /// Views that entered the result.
    pub fn views_used(&self) -> usize {
        self.views.len()
    }

    /// The result as the contract's JSON (interface section 4): transforms as
    /// `parent_from_child` pose objects (translation m, quaternion xyzw,
    /// 36-number row-major covariance), the camera transform first.
    /// `residual_px` holds nulls when no view observed target points.
    pub fn to_contract_json(&self) -> Value {
        let mounting = self.setup.mounting;
        let transform = |parent: &str, child: &str, estimate: &PoseWithCovariance| {
            let t = estimate.pose.translation.vector;
            let covariance: Vec<f64> = (0..36)
                .map(|index| estimate.covariance[(index / 6, index % 6)])
                .collect();
            json!({
                "parent": parent,
                "child": child,
                "translation": [t.x, t.y, t.z],
                "rotation": quaternion_xyzw(&estimate.pose.rotation),
                "covariance": covariance,
            })
        };
        let rejected: Vec<Value> = self
            .views_rejected
            .iter()
            .map(|rejected| json!({"view": rejected.view, "reason": rejected.reason}))
            .collect();
        let residual = match self.residual_px {
            Some(residual) => json!({"rms": residual.rms_px, "max": residual.max_px}),
            None => json!({"rms": null, "max": null}),
        };
        json!({
            "kind": "hand-eye",
            "setup": mounting.contract_name(),
            "transforms": [
                transform(mounting.camera_parent(), &self.setup.camera, &self.parent_from_camera),
                transform(mounting.target_parent(), &self.setup.target, &self.parent_from_target),
            ],
            "views_used": self.views_used(),
            "views_rejected": rejected,
            "residual_px": residual,
            "target_spread": {
                "translation_mm": 1e3 * self.target_spread.translation_m,
                "rotation_deg": self.target_spread.rotation_rad.to_degrees(),
            },
            "warnings": self.warnings,
        })
    }

    /// A plain-text table of every closed-form solution against the refined
    /// one: translation, rotation vector, and their differences.
    pub fn comparison_table(&self) -> String {
        let camera_name = self.setup.camera_transform_name();
        let refined = &self.parent_from_camera.pose;
        let mut lines = vec![format!(
            "{:<12} {:>28} {:>28} {:>10} {:>9} {:>16}",
            "method",
            format!("{camera_name} t (m)"),
            "rotation vector (rad)",
            "Δt (mm)",
            "Δθ (°)",
            "target spread"
        )];
        let row = |name: &str, pose: &geometry::Pose, spread: String| {
            let t = pose.translation.vector;
            let r = pose.rotation.scaled_axis();
            format!(
                "{:<12} ({:>8.5}, {:>8.5}, {:>8.5}) ({:>8.5}, {:>8.5}, {:>8.5}) {:>10.3} {:>9.4} {:>16}",
                name,
                t.x,
                t.y,
                t.z,
                r.x,
                r.y,
                r.z,
                geometry::translation_error_m(refined, pose) * 1e3,
                geometry::rotation_error_rad(refined, pose).to_degrees(),
                spread
            )
        };
        for estimate in &self.closed_form {
            lines.push(row(
                estimate.method.name(),
                &estimate.parent_from_camera,
                estimate.target_spread.describe(),
            ));
        }
        let (translation_sigma, rotation_sigma) = self.parent_from_camera.sigmas();
        lines.push(row("refined", refined, self.target_spread.describe()));
        lines.push(format!(
            "refined 1σ: {:.3} mm / {:.4}°",
            translation_sigma * 1e3,
            rotation_sigma.to_degrees()
        ));
        lines.join("\n")
    }
}
