//! A camera the rig declares static (`static = true`): its pose in the
//! reference frame is fused over the frames that measure it, so a frame whose
//! board is unreadable is still placed and every target's pose gains from the
//! averaged camera; a bump restarts the fusion.
//!
//! The covariance stays honest under fusion. A frame's covariance covers both
//! what varies from frame to frame (corner noise) and what does not (the
//! lens model's and the corner detector's systematic errors in one view),
//! and only the first averages out. The observed scatter of the per-frame
//! poses measures the first; the rest of the mean per-frame covariance is
//! kept as a floor the fused covariance never goes below.

use geometry::{fuse_information_weighted, pose_error, Covariance6, PoseWithCovariance, Tangent6};
use nalgebra::{Matrix6, SymmetricEigen};

/// Mahalanobis² beyond which a frame's board pose is not the fused one
/// (χ²₆ at 99.9 %): the camera was bumped.
pub const BUMP_GATE: f64 = 22.46;
/// Frames before the scatter between them is trusted to say how much of the
/// per-frame covariance averages out; until then none is assumed to.
const MIN_FRAMES_FOR_SCATTER: usize = 10;
/// Frames kept for the scatter (the newest; older ones are summarised in
/// the fused pose).
const MAX_FRAMES_KEPT: usize = 300;

/// What the fusion did with one frame's measurement.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticUpdate {
    /// Fused with the frames before it.
    Fused { frames: usize },
    /// The first measurement (or the first after a bump).
    Started,
    /// The measurement contradicts the fused pose: the camera moved, and
    /// the fusion restarts from this frame.
    Bumped { mahalanobis_squared: f64 },
}

/// The fused pose of one static camera.
#[derive(Debug, Clone, Default)]
pub struct StaticCamera {
    /// The per-frame measurements since the last (re)start, newest last.
    measurements: Vec<PoseWithCovariance>,
    /// The current fused estimate.
    fused: Option<PoseWithCovariance>,
}

impl StaticCamera {
    /// The fused pose, when at least one frame measured the camera since the
    /// last restart.
    pub fn fused(&self) -> Option<&PoseWithCovariance> {
        self.fused.as_ref()
    }

    /// Frames fused since the last restart.
    pub fn frames(&self) -> usize {
        self.measurements.len()
    }

    /// Forgets everything: the camera may have moved while nothing measured
    /// it.
    pub fn restart(&mut self) {
        self.measurements.clear();
        self.fused = None;
    }

    /// Adds a frame's measurement of `reference_from_camera`.
    pub fn update(&mut self, measured: PoseWithCovariance) -> StaticUpdate {
        let Some(fused) = &self.fused else {
            self.start(measured);
            return StaticUpdate::Started;
        };
        let combined = PoseWithCovariance::new(fused.pose, fused.covariance + measured.covariance);
        let distance = geometry::nees(&measured.pose, &combined).unwrap_or(f64::INFINITY);
        if distance > BUMP_GATE {
            self.start(measured);
            return StaticUpdate::Bumped {
                mahalanobis_squared: distance,
            };
        }
        self.measurements.push(measured);
        if self.measurements.len() > MAX_FRAMES_KEPT {
            self.measurements.remove(0);
        }
        self.fused = fuse(&self.measurements).or(Some(measured));
        StaticUpdate::Fused {
            frames: self.measurements.len(),
        }
    }

    fn start(&mut self, measured: PoseWithCovariance) {
        self.measurements = vec![measured];
        self.fused = Some(measured);
    }
}

/// The information-weighted mean of the measurements, with the covariance
/// of a mean whose random part is the observed scatter and whose remaining
/// per-frame uncertainty does not average out.
fn fuse(measurements: &[PoseWithCovariance]) -> Option<PoseWithCovariance> {
    let mean = fuse_information_weighted(measurements).ok()?;
    let count = measurements.len();
    let per_frame: Covariance6 = measurements
        .iter()
        .map(|measurement| measurement.covariance)
        .sum::<Matrix6<f64>>()
        / count as f64;
    if count < MIN_FRAMES_FOR_SCATTER {
        return Some(PoseWithCovariance::new(mean.pose, per_frame));
    }
    let mut scatter = Matrix6::zeros();
    for measurement in measurements {
        let error: Tangent6 = pose_error(&measurement.pose, &mean.pose);
        scatter += error * error.transpose();
    }
    scatter /= (count - 1) as f64;
    // In the per-frame covariance's own metric: the share of each direction
    // that the frames' scatter explains averages out, the rest stays.
    let systematic = positive_part(&(per_frame - scatter));
    let covariance = systematic + scatter / count as f64;
    Some(PoseWithCovariance::new(
        mean.pose,
        (covariance + covariance.transpose()) * 0.5,
    ))
}

/// The positive semi-definite part of a symmetric matrix (negative
/// eigenvalues set to zero).
fn positive_part(matrix: &Matrix6<f64>) -> Matrix6<f64> {
    let symmetric = (matrix + matrix.transpose()) * 0.5;
    let eigen = SymmetricEigen::new(symmetric);
    let clamped = eigen.eigenvalues.map(|value| value.max(0.0));
    eigen.eigenvectors * Matrix6::from_diagonal(&clamped) * eigen.eigenvectors.transpose()
}

#[cfg(test)]
mod tests {
    use super::*;
    use geometry::Pose;
    use nalgebra::{Translation3, UnitQuaternion};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn camera_pose() -> Pose {
        Pose::from_parts(
            Translation3::new(0.3, -1.2, -0.9),
            UnitQuaternion::from_euler_angles(2.2, 0.1, 0.3),
        )
    }

    /// Measurements of `truth` with a random part of σ `random` and a
    /// constant `bias` (in the contract's convention), each reported with
    /// the covariance of both.
    fn measurements(
        truth: &Pose,
        random: f64,
        bias: &Tangent6,
        count: usize,
        seed: u64,
    ) -> Vec<PoseWithCovariance> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, random).unwrap_or_else(|_| unreachable!());
        let bias_variance = bias.norm_squared() / 6.0;
        let covariance = Covariance6::identity() * (random * random + bias_variance);
        (0..count)
            .map(|_| {
                let noise = Tangent6::from_fn(|_, _| normal.sample(&mut rng));
                PoseWithCovariance::new(geometry::perturb(truth, &(bias + noise)), covariance)
            })
            .collect()
    }

    #[test]
    fn random_errors_average_out_and_the_covariance_shrinks_with_them() {
        let truth = camera_pose();
        let mut camera = StaticCamera::default();
        for measured in measurements(&truth, 1e-3, &Tangent6::zeros(), 100, 1) {
            assert!(!matches!(
                camera.update(measured),
                StaticUpdate::Bumped { .. }
            ));
        }
        let fused = camera.fused().copied().unwrap_or_else(|| unreachable!());
        let error_m = geometry::translation_error_m(&truth, &fused.pose);
        assert!(error_m < 4e-4, "fused error {error_m} m");
        let sigma = fused.covariance[(0, 0)].sqrt();
        assert!(sigma < 3e-4, "σ {sigma} did not shrink from 1e-3");
    }

    #[test]
    fn a_constant_error_keeps_its_share_of_the_covariance() {
        let truth = camera_pose();
        let bias = Tangent6::new(2e-3, -1e-3, 2e-3, 1e-3, -2e-3, 1e-3);
        let mut camera = StaticCamera::default();
        for measured in measurements(&truth, 2e-4, &bias, 200, 2) {
            camera.update(measured);
        }
        let fused = camera.fused().copied().unwrap_or_else(|| unreachable!());
        // The bias stays in the estimate, and so must stay in its covariance.
        let nees = geometry::nees(&truth, &fused).unwrap_or(f64::INFINITY);
        assert!(nees < 22.46, "NEES {nees} of a biased fused camera");
        assert!(fused.covariance[(0, 0)].sqrt() > 1e-3);
    }

    #[test]
    fn a_bump_restarts_the_fusion_from_the_new_pose() {
        let truth = camera_pose();
        let mut camera = StaticCamera::default();
        for measured in measurements(&truth, 3e-4, &Tangent6::zeros(), 20, 3) {
            camera.update(measured);
        }
        let bumped_truth =
            geometry::perturb(&truth, &Tangent6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.02));
        let after = measurements(&bumped_truth, 3e-4, &Tangent6::zeros(), 5, 4);
        assert!(matches!(
            camera.update(after[0]),
            StaticUpdate::Bumped { .. }
        ));
        assert_eq!(camera.frames(), 1);
        for measured in &after[1..] {
            assert!(matches!(
                camera.update(*measured),
                StaticUpdate::Fused { .. }
            ));
        }
        let fused = camera.fused().copied().unwrap_or_else(|| unreachable!());
        assert!(geometry::translation_error_m(&bumped_truth, &fused.pose) < 1e-3);
    }
}
