//! Shared geometry of benchvision: rigid poses with covariance.
//!
//! # Conventions
//! - A pose is `parent_from_child`: it maps points given in the child frame
//!   into the parent frame (`point_in_parent = parent_from_child * point_in_child`).
//! - A 6×6 covariance is ordered (x, y, z, rot_x, rot_y, rot_z), in m² and rad².
//! - Errors are taken about the parent frame's fixed axes (ROS
//!   `PoseWithCovariance`): with the truth (R*, t*) and the estimate (R, t),
//!   `δt = t* − t` and `δθ = log(R* Rᵀ)`. A perturbation `δ` of a pose therefore
//!   acts as `t ← t + δt`, `R ← exp(δθ) R`.
//!
//! This crate is the only place where SE(3) algebra and covariance propagation
//! live; every other crate calls it.

mod camera;
mod covariance;
mod fusion;
mod lie;
mod pose;
mod rigid_fit;

pub use camera::CameraModel;
pub use covariance::{nees, PoseWithCovariance};
pub use fusion::fuse_information_weighted;
pub use lie::{compose_jacobians, inverse_jacobian, so3_left_jacobian, so3_left_jacobian_inverse};
pub use pose::{
    perturb, point_jacobian, pose_error, pose_from_rotation_translation, quaternion_xyzw,
    rotation_error_rad, skew, translation_error_m, unit_quaternion_from_xyzw,
};
pub use rigid_fit::{rigid_fit, rigid_fit_covariance, similarity_fit_covariance, similarity_scale};

/// A rigid transform `parent_from_child`.
pub type Pose = nalgebra::Isometry3<f64>;
/// A 6×6 pose covariance in the crate's convention.
pub type Covariance6 = nalgebra::Matrix6<f64>;
/// A 6-vector pose error or perturbation `(δt, δθ)`.
pub type Tangent6 = nalgebra::Vector6<f64>;

/// Why a geometric operation had no answer.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GeometryError {
    /// A covariance could not be inverted (it is singular or not positive definite).
    #[error("covariance is not positive definite")]
    CovarianceNotPositiveDefinite,
    /// Fusion was asked to combine no estimate at all.
    #[error("no estimate to fuse")]
    NothingToFuse,
}
