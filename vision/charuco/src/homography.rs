//! The projective map of a unit square onto four image points.

use nalgebra::{Matrix3, Point2, SMatrix, SVector, Vector3};

/// A plane-to-image homography.
#[derive(Debug, Clone, Copy)]
pub struct Homography(Matrix3<f64>);

impl Homography {
    /// The homography taking `source[k]` to `target[k]`, or `None` for a
    /// degenerate configuration.
    pub fn from_four_points(source: &[Point2<f64>; 4], target: &[Point2<f64>; 4]) -> Option<Self> {
        let mut system = SMatrix::<f64, 8, 8>::zeros();
        let mut right = SVector::<f64, 8>::zeros();
        for k in 0..4 {
            let (x, y) = (source[k].x, source[k].y);
            let (u, v) = (target[k].x, target[k].y);
            let row = 2 * k;
            system
                .row_mut(row)
                .copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y]);
            system
                .row_mut(row + 1)
                .copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y]);
            right[row] = u;
            right[row + 1] = v;
        }
        let h = system.lu().solve(&right)?;
        Some(Homography(Matrix3::new(
            h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0,
        )))
    }

    /// Maps a plane point into the image.
    #[inline]
    pub fn apply(&self, point: Point2<f64>) -> Point2<f64> {
        let mapped = self.0 * Vector3::new(point.x, point.y, 1.0);
        Point2::new(mapped.x / mapped.z, mapped.y / mapped.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_four_points_exactly() {
        let square = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 1.0),
            Point2::new(0.0, 1.0),
        ];
        let quad = [
            Point2::new(10.0, 12.0),
            Point2::new(50.0, 9.0),
            Point2::new(55.0, 61.0),
            Point2::new(8.0, 50.0),
        ];
        let homography = Homography::from_four_points(&square, &quad).expect("regular");
        for k in 0..4 {
            assert!((homography.apply(square[k]) - quad[k]).norm() < 1e-9);
        }
    }
}
