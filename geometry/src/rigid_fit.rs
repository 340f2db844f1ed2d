//! The rigid transform (no scale) that best maps one point set onto another
//! in the least-squares sense (Kabsch).

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion};

use crate::Pose;

/// `to_from_from` minimising Σ |T · from_k − to_k|², or `None` with fewer
/// than three points or collinear ones.
pub fn rigid_fit(from: &[Point3<f64>], to: &[Point3<f64>]) -> Option<Pose> {
    if from.len() != to.len() || from.len() < 3 {
        return None;
    }
    let count = from.len() as f64;
    let centroid_from = from
        .iter()
        .fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords)
        / count;
    let centroid_to = to
        .iter()
        .fold(nalgebra::Vector3::zeros(), |s, p| s + p.coords)
        / count;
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
}
