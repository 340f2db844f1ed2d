//! Exact area integration of a piecewise-constant albedo over a pixel's
//! footprint.
//!
//! The footprint of a pixel is a parallelogram in undistorted normalised
//! coordinates (the ray map's linearisation). Mapped into an object's plane it
//! is a convex quadrilateral (a projective map keeps straight lines straight).
//! That quadrilateral is cut along every straight cell boundary of the
//! material; each convex piece has one albedo, and its weight is its area
//! mapped back into the normalised image plane, where the pixel's uniform
//! weighting lives. The result is the exact area average, with no sampling
//! noise.

/// A straight line `a·x + b·y = c` in an object's local plane.
pub type Line = [f64; 3];

/// A convex polygon's vertices.
pub(crate) type Polygon = Vec<[f64; 2]>;

/// Splits a convex polygon by `line` into the parts with `a·x + b·y ≤ c` and
/// `≥ c` (either may be empty).
fn split(polygon: &[[f64; 2]], line: &Line) -> (Polygon, Polygon) {
    let distance = |p: &[f64; 2]| line[0] * p[0] + line[1] * p[1] - line[2];
    let mut below = Vec::with_capacity(polygon.len() + 2);
    let mut above = Vec::with_capacity(polygon.len() + 2);
    let n = polygon.len();
    for i in 0..n {
        let p = polygon[i];
        let q = polygon[(i + 1) % n];
        let (dp, dq) = (distance(&p), distance(&q));
        if dp <= 0.0 {
            below.push(p);
        }
        if dp >= 0.0 {
            above.push(p);
        }
        if (dp < 0.0 && dq > 0.0) || (dp > 0.0 && dq < 0.0) {
            let s = dp / (dp - dq);
            let crossing = [p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])];
            below.push(crossing);
            above.push(crossing);
        }
    }
    (below, above)
}

/// True when `line` passes through the interior of `polygon`.
fn crosses(polygon: &[[f64; 2]], line: &Line) -> bool {
    let mut negative = false;
    let mut positive = false;
    for p in polygon {
        let d = line[0] * p[0] + line[1] * p[1] - line[2];
        negative |= d < 0.0;
        positive |= d > 0.0;
    }
    negative && positive
}

/// Cuts `polygon` along every line in `lines` into convex pieces.
pub(crate) fn cut(polygon: Polygon, lines: &[Line]) -> Vec<Polygon> {
    let mut pieces = vec![polygon];
    for line in lines {
        if !pieces.iter().any(|piece| crosses(piece, line)) {
            continue;
        }
        let mut next = Vec::with_capacity(pieces.len() + 2);
        for piece in pieces {
            if crosses(&piece, line) {
                let (below, above) = split(&piece, line);
                if below.len() >= 3 {
                    next.push(below);
                }
                if above.len() >= 3 {
                    next.push(above);
                }
            } else {
                next.push(piece);
            }
        }
        pieces = next;
    }
    pieces
}

/// Area of a polygon (shoelace, absolute value).
pub(crate) fn area(polygon: &[[f64; 2]]) -> f64 {
    let n = polygon.len();
    let mut twice = 0.0;
    for i in 0..n {
        let (p, q) = (polygon[i], polygon[(i + 1) % n]);
        twice += p[0] * q[1] - q[0] * p[1];
    }
    0.5 * twice.abs()
}

/// A point strictly inside a convex polygon (its vertex mean).
pub(crate) fn inner_point(polygon: &[[f64; 2]]) -> [f64; 2] {
    let n = polygon.len() as f64;
    let (sx, sy) = polygon
        .iter()
        .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
    [sx / n, sy / n]
}

/// The area-weighted mean albedo of `quad` (object-plane coordinates) cut
/// along `lines`: each piece weighs its area after `to_image` maps its
/// vertices into the image plane, and has the albedo `albedo_at` gives at a
/// point inside it.
pub(crate) fn mean_albedo(
    quad: [[f64; 2]; 4],
    lines: &[Line],
    albedo_at: impl Fn(f64, f64) -> f32,
    to_image: impl Fn([f64; 2]) -> [f64; 2],
) -> Option<f64> {
    let mut total = 0.0;
    let mut weighted = 0.0;
    for piece in cut(quad.to_vec(), lines) {
        let inside = inner_point(&piece);
        let image: Polygon = piece.iter().map(|&p| to_image(p)).collect();
        let weight = area(&image);
        total += weight;
        weighted += weight * f64::from(albedo_at(inside[0], inside[1]));
    }
    (total > 0.0).then(|| weighted / total)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cutting_a_square_into_a_grid_keeps_its_area() {
        let square = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let lines = [
            [1.0, 0.0, 0.25],
            [1.0, 0.0, 0.5],
            [0.0, 1.0, 0.3],
            [1.0, 1.0, 1.0],
        ];
        let pieces = cut(square, &lines);
        // 3 × 2 grid pieces, four of which the diagonal cuts again.
        assert_eq!(pieces.len(), 10);
        let total: f64 = pieces.iter().map(|p| area(p)).sum();
        assert!((total - 1.0).abs() < 1e-15);
        // A line missing the polygon leaves it whole.
        assert_eq!(
            cut(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], &[[1.0, 0.0, 2.0]]).len(),
            1
        );
    }

    #[test]
    fn mean_albedo_of_a_half_black_square_is_a_half_under_any_affine_image() {
        let quad = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]];
        let mean = mean_albedo(
            quad,
            &[[1.0, 0.0, 0.5]],
            |x, _| if x < 0.5 { 0.0 } else { 1.0 },
            |p| [3.0 * p[0] + p[1], 0.5 * p[1] - 7.0],
        )
        .expect("area");
        assert!((mean - 0.75).abs() < 1e-12);
    }
}
