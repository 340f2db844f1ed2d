//! The band's nodes are measured in the image and mapped onto the board's
//! plane through the board's pose in the camera: that pose's own
//! uncertainty moves every node, most where the band lies far from the
//! markers the pose came from (a board placed by one marker tilts by a
//! few tenths of a degree: a millimetre at 20 cm).

use geometry::{perturb, CameraModel, PoseWithCovariance, Tangent6};
use nalgebra::{Matrix2x6, Point3};

use crate::extract::on_band_plane;
use crate::BandEstimate;

/// Step of the numerical Jacobian, metres and radians.
const STEP: f64 = 1e-6;

/// Adds to every node's covariance what the uncertainty of
/// `camera_from_board` puts there: the node stays where the image saw it,
/// and the plane it is mapped onto moves with the board.
pub fn add_board_pose_uncertainty(
    estimate: &mut BandEstimate,
    camera: &CameraModel,
    camera_from_board: &PoseWithCovariance,
    height_m: f64,
) {
    let pose = &camera_from_board.pose;
    let covariance = &camera_from_board.covariance;
    // The board seen through each perturbed pose, ±STEP along each axis.
    let perturbed: Vec<[geometry::Pose; 2]> = (0..6)
        .map(|axis| {
            let mut delta = Tangent6::zeros();
            delta[axis] = STEP;
            [
                perturb(pose, &delta).inverse(),
                perturb(pose, &(-delta)).inverse(),
            ]
        })
        .collect();
    for (node, node_covariance) in estimate
        .centreline
        .points_in_board
        .iter()
        .zip(estimate.covariances.iter_mut())
    {
        let Some(pixel) = camera.project(&(pose * Point3::new(node.x, node.y, height_m))) else {
            continue;
        };
        let mut jacobian = Matrix2x6::zeros();
        let mut complete = true;
        for (axis, [plus, minus]) in perturbed.iter().enumerate() {
            match (
                on_band_plane(camera, plus, height_m, pixel),
                on_band_plane(camera, minus, height_m, pixel),
            ) {
                (Some(a), Some(b)) => {
                    let derivative = (a - b) / (2.0 * STEP);
                    jacobian[(0, axis)] = derivative.x;
                    jacobian[(1, axis)] = derivative.y;
                }
                _ => complete = false,
            }
        }
        if complete {
            *node_covariance += jacobian * covariance * jacobian.transpose();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ClosedLoop;
    use geometry::Pose;
    use nalgebra::{Matrix2, Matrix6, Point2, Rotation3, Translation3, UnitQuaternion};

    /// The added covariance matches the scatter of nodes mapped through
    /// poses drawn from the board pose's covariance.
    #[test]
    fn added_covariance_matches_the_scatter_of_sampled_board_poses() {
        let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]);
        let looking_down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let board_from_camera = Pose::from_parts(
            Translation3::new(0.02, -0.01, 0.6),
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), 0.2)
                * UnitQuaternion::from_rotation_matrix(&looking_down),
        );
        let camera_from_board = board_from_camera.inverse();
        // 0.5 mm and 0.3° (1σ) on every axis.
        let sigmas = [5e-4, 5e-4, 5e-4, 5e-3, 5e-3, 5e-3];
        let covariance =
            Matrix6::from_diagonal(&Tangent6::from_iterator(sigmas.iter().map(|s| s * s)));
        let node = Point2::new(0.15, -0.1);
        let mut estimate = BandEstimate {
            centreline: ClosedLoop {
                points_in_board: vec![node],
            },
            covariances: vec![Matrix2::zeros()],
        };
        add_board_pose_uncertainty(
            &mut estimate,
            &camera,
            &PoseWithCovariance::new(camera_from_board, covariance),
            0.01,
        );
        // Sampled: normal draws (Box–Muller on a xorshift generator).
        let pixel = camera
            .project(&(camera_from_board * Point3::new(node.x, node.y, 0.01)))
            .expect("in view");
        let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut uniform = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        let mut scatter = Matrix2::zeros();
        let draws = 4000;
        for _ in 0..draws {
            let mut delta = Tangent6::zeros();
            for (axis, sigma) in sigmas.iter().enumerate() {
                let (u1, u2) = (uniform(), uniform());
                delta[axis] = sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            }
            let seen = on_band_plane(
                &camera,
                &perturb(&camera_from_board, &delta).inverse(),
                0.01,
                pixel,
            )
            .expect("on the plane");
            let d = seen - node;
            scatter += d * d.transpose();
        }
        scatter /= draws as f64;
        let added = estimate.covariances[0];
        for (a, b) in [(0, 0), (1, 1)] {
            let ratio = added[(a, b)] / scatter[(a, b)];
            assert!((0.85..1.15).contains(&ratio), "{added:?} vs {scatter:?}");
        }
    }
}
