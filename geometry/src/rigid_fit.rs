//! The rigid transform (no scale) that best maps one point set onto another
//! in the least-squares sense (Kabsch), its scale when the two sets may
//! differ in scale (Umeyama), and the first-order covariance of such fits.

use nalgebra::{DMatrix, Matrix3, Point3, Rotation3, SMatrix, Translation3, UnitQuaternion};

use crate::{point_jacobian, Covariance6, Pose};

/// The mean of `points` (at least one).
fn centroid(points: &[Point3<f64>]) -> nalgebra::Vector3<f64> {
    points
        .iter()
        .fold(nalgebra::Vector3::zeros(), |sum, point| sum + point.coords)
        / points.len() as f64
}

/// `to_from_from` minimising Σ |T · from_k − to_k|², or `None` with fewer
/// than three points or collinear ones.
pub fn rigid_fit(from: &[Point3<f64>], to: &[Point3<f64>]) -> Option<Pose> {
    if from.len() != to.len() || from.len() < 3 {
        return None;
    }
    let (centroid_from, centroid_to) = (centroid(from), centroid(to));
    let mut covariance = Matrix3::zeros();
    for (a, b) in from.iter().zip(to) {
        covariance += (b.coords - centroid_to) * (a.coords - centroid_from).transpose();
    }
    let svd = covariance.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut singular = svd.singular_values;
    singular.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    if singular[1] <= 1e-12 * singular[0].max(1e-300) {
        return None;
    }
    // Flip the least significant axis if the best orthogonal map is a reflection.
    let sign = (u * v_t).determinant().signum();
    let correction = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, 1.0, sign));
    let rotation = u * correction * v_t;
    let rotation =
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
    let translation = centroid_to - rotation * centroid_from;
    Some(Pose::from_parts(Translation3::from(translation), rotation))
}

/// The scale `s` of the similarity `to = s · R · from + t` that best fits the
/// two point sets, given the rotation of `to_from_from` (Umeyama: the
/// least-squares rotation does not depend on the scale, so it is
/// [`rigid_fit`]'s), and the translation that goes with it. `None` with fewer
/// than three points, mismatched counts, or a `from` set with no extent.
pub fn similarity_scale(
    to_from_from: &Pose,
    from: &[Point3<f64>],
    to: &[Point3<f64>],
) -> Option<(f64, Translation3<f64>)> {
    if from.len() != to.len() || from.len() < 3 {
        return None;
    }
    let (centroid_from, centroid_to) = (centroid(from), centroid(to));
    let (mut correlation, mut spread) = (0.0, 0.0);
    for (a, b) in from.iter().zip(to) {
        let rotated = to_from_from.rotation * (a.coords - centroid_from);
        correlation += (b.coords - centroid_to).dot(&rotated);
        spread += rotated.norm_squared();
    }
    if spread <= 1e-300 {
        return None;
    }
    let scale = correlation / spread;
    let translation = centroid_to - scale * (to_from_from.rotation * centroid_from);
    Some((scale, Translation3::from(translation)))
}

/// First-order covariance of the pose found by [`rigid_fit`], when every
/// residual `to_k − T·from_k` is isotropic noise of standard deviation
/// `sigma_m` per axis (noise on both sets adds: σ² = σ_from² + σ_to²).
///
/// Gauss–Newton: `Σ = σ² (Σ_k J_kᵀ J_k)⁻¹` with `J_k` the
/// [`point_jacobian`] at `from_k`, in the crate's convention (errors about
/// the `to` frame's axes). `None` when the points do not fix the pose
/// (fewer than three, or collinear).
pub fn rigid_fit_covariance(
    to_from_from: &Pose,
    points_in_from: &[Point3<f64>],
    sigma_m: f64,
) -> Option<Covariance6> {
    let mut information = Covariance6::zeros();
    for point in points_in_from {
        let jacobian = point_jacobian(to_from_from, point);
        information += jacobian.transpose() * jacobian;
    }
    let covariance = invert_information(information)?;
    Some(crate::covariance::symmetrised(
        &(covariance * sigma_m * sigma_m),
    ))
}

/// First-order covariance of a similarity fit `to = s · T · from`: the 6×6
/// covariance of the pose `T` with the scale's uncertainty marginalised out,
/// and the variance of the scale. The noise model is
/// [`rigid_fit_covariance`]'s.
pub fn similarity_fit_covariance(
    to_from_from: &Pose,
    scale: f64,
    points_in_from: &[Point3<f64>],
    sigma_m: f64,
) -> Option<(Covariance6, f64)> {
    let mut information = SMatrix::<f64, 7, 7>::zeros();
    for point in points_in_from {
        let scaled = Point3::from(point.coords * scale);
        let mut jacobian = SMatrix::<f64, 3, 7>::zeros();
        jacobian
            .fixed_view_mut::<3, 6>(0, 0)
            .copy_from(&point_jacobian(to_from_from, &scaled));
        jacobian
            .fixed_view_mut::<3, 1>(0, 6)
            .copy_from(&(to_from_from.rotation * point.coords));
        information += jacobian.transpose() * jacobian;
    }
    let covariance = invert_information(information)? * sigma_m * sigma_m;
    let pose: Covariance6 = covariance.fixed_view::<6, 6>(0, 0).into();
    Some((crate::covariance::symmetrised(&pose), covariance[(6, 6)]))
}

/// The inverse of a positive-definite information matrix whose smallest
/// eigenvalue is not negligible next to its largest.
fn invert_information<const N: usize>(
    information: SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let dynamic = DMatrix::from_column_slice(N, N, information.as_slice());
    let eigenvalues = dynamic.clone().symmetric_eigenvalues();
    let largest = eigenvalues.max();
    if largest.is_nan() || largest <= 0.0 || eigenvalues.min() <= 1e-12 * largest {
        return None;
    }
    let inverse = dynamic.cholesky()?.inverse();
    Some(SMatrix::<f64, N, N>::from_column_slice(inverse.as_slice()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_rigid_transform_of_coplanar_points() {
        let truth = Pose::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1),
        );
        let from = [
            Point3::new(0.25, 0.25, 0.0),
            Point3::new(-0.25, 0.25, 0.0),
            Point3::new(-0.25, -0.25, 0.0),
            Point3::new(0.25, -0.25, 0.0),
        ];
        let to: Vec<Point3<f64>> = from.iter().map(|p| truth * p).collect();
        let fitted = rigid_fit(&from, &to).expect("fits");
        assert!(crate::translation_error_m(&truth, &fitted) < 1e-12);
        assert!(crate::rotation_error_rad(&truth, &fitted) < 1e-12);
        let collinear = [
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ];
        assert!(rigid_fit(&collinear, &collinear).is_none());
    }

    fn noisy(
        rng: &mut rand_chacha::ChaCha8Rng,
        points: &[Point3<f64>],
        sigma: f64,
    ) -> Vec<Point3<f64>> {
        use rand_distr::{Distribution, Normal};
        let normal = Normal::new(0.0, sigma).expect("valid sigma");
        points
            .iter()
            .map(|p| p + nalgebra::Vector3::from_fn(|_, _| normal.sample(rng)))
            .collect()
    }

    #[test]
    fn fit_covariance_matches_monte_carlo() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let truth = Pose::from_parts(
            Translation3::new(0.4, -0.1, 0.8),
            UnitQuaternion::from_euler_angles(-0.5, 0.2, 2.1),
        );
        let from = [
            Point3::new(0.1, 0.05, 0.0),
            Point3::new(-0.2, 0.1, 0.02),
            Point3::new(-0.1, -0.15, 0.0),
            Point3::new(0.2, -0.1, 0.05),
            Point3::new(0.0, 0.0, 0.1),
        ];
        let sigma = 1e-3;
        let predicted = rigid_fit_covariance(&truth, &from, sigma).expect("fixed");
        let exact_to: Vec<Point3<f64>> = from.iter().map(|p| truth * p).collect();
        let count = 20_000;
        let mut sampled = Covariance6::zeros();
        for _ in 0..count {
            let to = noisy(&mut rng, &exact_to, sigma);
            let fitted = rigid_fit(&from, &to).expect("fits");
            let error = crate::pose_error(&truth, &fitted);
            sampled += error * error.transpose();
        }
        sampled /= f64::from(count);
        for row in 0..6 {
            for col in 0..6 {
                let scale = (predicted[(row, row)] * predicted[(col, col)]).sqrt();
                assert!(
                    (predicted[(row, col)] - sampled[(row, col)]).abs() < 0.05 * scale,
                    "({row},{col}): predicted {} sampled {}",
                    predicted[(row, col)],
                    sampled[(row, col)]
                );
            }
        }
        let collinear = [
            Point3::origin(),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(2.0, 0.0, 0.0),
        ];
        assert!(rigid_fit_covariance(&truth, &collinear, sigma).is_none());
    }

    #[test]
    fn similarity_scale_recovers_a_known_scale() {
        let truth = Pose::from_parts(
            Translation3::new(0.1, 0.2, -0.3),
            UnitQuaternion::from_euler_angles(0.1, 0.7, -0.4),
        );
        let from = [
            Point3::new(0.1, 0.05, 0.0),
            Point3::new(-0.2, 0.1, 0.02),
            Point3::new(-0.1, -0.15, 0.0),
            Point3::new(0.2, -0.1, 0.05),
        ];
        let to: Vec<Point3<f64>> = from
            .iter()
            .map(|p| truth * Point3::from(p.coords * 1.25))
            .collect();
        let rotation_only = rigid_fit(&from, &to).expect("fits");
        let (scale, translation) = similarity_scale(&rotation_only, &from, &to).expect("scale");
        assert!((scale - 1.25).abs() < 1e-12);
        assert!((translation.vector - truth.translation.vector).norm() < 1e-12);
        let (pose, scale_variance) =
            similarity_fit_covariance(&truth, scale, &from, 1e-3).expect("fixed");
        assert!(scale_variance > 0.0);
        let scaled: Vec<Point3<f64>> = from
            .iter()
            .map(|p| Point3::from(p.coords * scale))
            .collect();
        let rigid = rigid_fit_covariance(&truth, &scaled, 1e-3).expect("fixed");
        // Not knowing the scale can only add uncertainty.
        assert!(pose.trace() >= rigid.trace());
    }
}
