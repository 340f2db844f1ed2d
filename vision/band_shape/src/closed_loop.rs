//! A closed polyline in the board plane.

use nalgebra::{Point2, Vector2};

/// An ordered closed polyline; the last point connects back to the first.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoop {
    pub points_in_board: Vec<Point2<f64>>,
}

impl ClosedLoop {
    /// A loop through `points`, made counter-clockwise.
    pub fn counter_clockwise(mut points: Vec<Point2<f64>>) -> ClosedLoop {
        if signed_area(&points) < 0.0 {
            points.reverse();
        }
        ClosedLoop {
            points_in_board: points,
        }
    }

    /// Number of vertices.
    pub fn len(&self) -> usize {
        self.points_in_board.len()
    }

    /// True without vertices.
    pub fn is_empty(&self) -> bool {
        self.points_in_board.is_empty()
    }

    /// The segments `(start, end)`, closing segment included.
    pub fn segments(&self) -> impl Iterator<Item = (Point2<f64>, Point2<f64>)> + '_ {
        let n = self.points_in_board.len();
        (0..n).map(move |i| (self.points_in_board[i], self.points_in_board[(i + 1) % n]))
    }

    /// Perimeter, metres.
    pub fn length_m(&self) -> f64 {
        self.segments().map(|(a, b)| (b - a).norm()).sum()
    }

    /// Enclosed area, m² (positive for counter-clockwise loops).
    pub fn signed_area_m2(&self) -> f64 {
        signed_area(&self.points_in_board)
    }

    /// Distance from `point` to the loop, metres, and the arc length (from
    /// the first vertex) of the closest point on it.
    pub fn distance_and_arc(&self, point: &Point2<f64>) -> (f64, f64) {
        let mut best = (f64::INFINITY, 0.0);
        let mut arc = 0.0;
        for (a, b) in self.segments() {
            let along = b - a;
            let length = along.norm();
            let t = if length > 0.0 {
                ((point - a).dot(&along) / (length * length)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let distance = (a + along * t - point).norm();
            if distance < best.0 {
                best = (distance, arc + t * length);
            }
            arc += length;
        }
        best
    }

    /// Distance from `point` to the loop, metres.
    pub fn distance_to(&self, point: &Point2<f64>) -> f64 {
        self.distance_and_arc(point).0
    }

    /// True when every vertex of `other` lies within `tolerance_m` of this
    /// loop. Neighbouring vertices of `other` lie near neighbouring
    /// segments here, so each search starts where the last one ended and
    /// widens both ways: linear time for loops that run side by side.
    pub fn holds_within(&self, other: &ClosedLoop, tolerance_m: f64) -> bool {
        let n = self.points_in_board.len();
        if n == 0 {
            return other.is_empty();
        }
        let segment_distance = |k: usize, point: &Point2<f64>| {
            let a = self.points_in_board[k];
            let along = self.points_in_board[(k + 1) % n] - a;
            let length_sq = along.norm_squared();
            let t = if length_sq > 0.0 {
                ((point - a).dot(&along) / length_sq).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a + along * t - point).norm()
        };
        let mut hint = 0;
        other.points_in_board.iter().all(|point| {
            // Segments hint, hint + 1, hint − 1, hint + 2, …
            let found = (0..n).find_map(|offset| {
                let reach = offset.div_ceil(2);
                let k = if offset % 2 == 1 {
                    (hint + reach) % n
                } else {
                    (hint + n - reach % n) % n
                };
                (segment_distance(k, point) < tolerance_m).then_some(k)
            });
            if let Some(k) = found {
                hint = k;
            }
            found.is_some()
        })
    }

    /// Even-odd point-in-polygon test.
    pub fn contains(&self, point: &Point2<f64>) -> bool {
        let mut inside = false;
        for (a, b) in self.segments() {
            if (a.y > point.y) != (b.y > point.y) {
                let x = a.x + (point.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if x > point.x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// The loop resampled at a spacing of at most `spacing_m`, keeping every
    /// vertex (so corners are not cut).
    pub fn densified(&self, spacing_m: f64) -> ClosedLoop {
        let mut points = Vec::new();
        for (a, b) in self.segments() {
            let steps = ((b - a).norm() / spacing_m).ceil().max(1.0) as usize;
            for step in 0..steps {
                points.push(a + (b - a) * (step as f64 / steps as f64));
            }
        }
        ClosedLoop {
            points_in_board: points,
        }
    }

    /// The x-coordinates where the horizontal line at `y` crosses the loop,
    /// sorted (pairs bound the inside, even-odd).
    pub(crate) fn crossings_at(&self, y: f64) -> Vec<f64> {
        let mut xs: Vec<f64> = self
            .segments()
            .filter(|(a, b)| (a.y > y) != (b.y > y))
            .map(|(a, b)| a.x + (y - a.y) / (b.y - a.y) * (b.x - a.x))
            .collect();
        xs.sort_by(f64::total_cmp);
        xs
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> Option<(Point2<f64>, Point2<f64>)> {
        let first = *self.points_in_board.first()?;
        Some(
            self.points_in_board
                .iter()
                .fold((first, first), |(low, high), p| {
                    (
                        Point2::new(low.x.min(p.x), low.y.min(p.y)),
                        Point2::new(high.x.max(p.x), high.y.max(p.y)),
                    )
                }),
        )
    }
}

fn signed_area(points: &[Point2<f64>]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b): (Vector2<f64>, Vector2<f64>) =
                (points[i].coords, points[(i + 1) % n].coords);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> ClosedLoop {
        ClosedLoop::counter_clockwise(vec![
            Point2::new(0.0, 0.0),
            Point2::new(0.0, 1.0),
            Point2::new(1.0, 1.0),
            Point2::new(1.0, 0.0),
        ])
    }

    #[test]
    fn unit_square_measures_and_contains() {
        let loop_ = square();
        assert!(
            (loop_.signed_area_m2() - 1.0).abs() < 1e-12,
            "made counter-clockwise"
        );
        assert!((loop_.length_m() - 4.0).abs() < 1e-12);
        assert!(loop_.contains(&Point2::new(0.5, 0.5)));
        assert!(!loop_.contains(&Point2::new(1.5, 0.5)));
        assert!((loop_.distance_to(&Point2::new(0.5, 1.25)) - 0.25).abs() < 1e-12);
        assert_eq!(loop_.densified(0.1).len(), 40);
        let fine = loop_.densified(0.01);
        assert!(loop_.holds_within(&fine, 1e-9) && fine.holds_within(&loop_, 1e-9));
        let grown = ClosedLoop::counter_clockwise(
            fine.points_in_board
                .iter()
                .map(|p| Point2::new(0.5, 0.5) + (p - Point2::new(0.5, 0.5)) * 1.1)
                .collect(),
        );
        // The grown corners lie 0.05·√2 off the square.
        assert!(loop_.holds_within(&grown, 0.071) && !loop_.holds_within(&grown, 0.06));
    }
}
