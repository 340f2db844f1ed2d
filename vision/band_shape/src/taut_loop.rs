//! The loop a taut band makes round pegs taken in a cyclic order: tangent
//! segments between consecutive pegs and arcs round each, exactly (the
//! renderer draws the band from it, the tracker compares against it). A peg
//! at a convex corner of the order sits inside the band; one at a reflex
//! corner pushes the band in from outside.

use std::f64::consts::TAU;

use nalgebra::{Point2, Vector2};

use crate::ClosedLoop;

/// Largest spacing of the polyline's points along the arcs, metres.
const ARC_SPACING_M: f64 = 0.5e-3;

/// Why no taut loop exists.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TautLoopError {
    #[error("a taut loop needs at least one peg")]
    NoPegs,
    #[error("the band's centreline needs a positive distance from the peg axes")]
    NoRadius,
    #[error(
        "pegs {first} and {second} of the loop are too close for the band to pass between them"
    )]
    PegsTooClose { first: usize, second: usize },
}

/// One piece of a loop, in the loop's direction of travel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopPiece {
    /// The straight segment from `a` to `b`.
    Segment { a: Point2<f64>, b: Point2<f64> },
    /// The arc of `radius` round `centre` from angle `start`, turning by
    /// `sweep` radians (positive counter-clockwise).
    Arc {
        centre: Point2<f64>,
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl LoopPiece {
    /// Length, metres.
    pub fn length_m(&self) -> f64 {
        match *self {
            LoopPiece::Segment { a, b } => (b - a).norm(),
            LoopPiece::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// The point at the fraction `t ∈ [0, 1]` of the piece's length.
    pub fn at(&self, t: f64) -> Point2<f64> {
        match *self {
            LoopPiece::Segment { a, b } => a + (b - a) * t,
            LoopPiece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => {
                let angle = start + t * sweep;
                centre + Vector2::new(angle.cos(), angle.sin()) * radius
            }
        }
    }

    /// Distance from `point` to the piece, metres.
    pub fn distance_to(&self, point: &Point2<f64>) -> f64 {
        match *self {
            LoopPiece::Segment { a, b } => {
                let along = b - a;
                let length2 = along.norm_squared();
                let t = if length2 > 0.0 {
                    ((point - a).dot(&along) / length2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (point - (a + along * t)).norm()
            }
            LoopPiece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => {
                let offset = point - centre;
                // The arc as a counter-clockwise one from `low`.
                let low = if sweep >= 0.0 { start } else { start + sweep };
                let turned = (offset.y.atan2(offset.x) - low).rem_euclid(TAU);
                if turned <= sweep.abs() {
                    (offset.norm() - radius).abs()
                } else {
                    (point - self.at(0.0))
                        .norm()
                        .min((point - self.at(1.0)).norm())
                }
            }
        }
    }
}

/// A closed loop of segments and arcs, counter-clockwise.
#[derive(Debug, Clone, PartialEq)]
pub struct TautLoop {
    /// The pieces, in order, each starting where the previous one ends.
    pub pieces: Vec<LoopPiece>,
    /// The indices (into the circles given to [`TautLoop::around`]) of the
    /// pegs in the loop's counter-clockwise order.
    pub order: Vec<usize>,
}

impl TautLoop {
    /// The centreline of a band of width `width_m` stretched round circles
    /// (`centre`, `radius`) in the given cyclic order (either orientation):
    /// it runs half a width off each peg's surface.
    pub fn around(circles: &[(Point2<f64>, f64)], width_m: f64) -> Result<TautLoop, TautLoopError> {
        if circles.is_empty() {
            return Err(TautLoopError::NoPegs);
        }
        let mut order: Vec<usize> = (0..circles.len()).collect();
        if polygon_area(circles) < 0.0 {
            order.reverse();
        }
        let centres: Vec<Point2<f64>> = order.iter().map(|&i| circles[i].0).collect();
        let radii: Vec<f64> = order
            .iter()
            .map(|&i| circles[i].1 + 0.5 * width_m)
            .collect();
        if radii.iter().any(|r| r.is_nan() || *r <= 0.0) {
            return Err(TautLoopError::NoRadius);
        }
        let n = centres.len();
        if n == 1 {
            return Ok(TautLoop {
                pieces: vec![LoopPiece::Arc {
                    centre: centres[0],
                    radius: radii[0],
                    start: 0.0,
                    sweep: TAU,
                }],
                order,
            });
        }
        // +1 where the band goes round the peg's outside (convex corner),
        // −1 where it is pushed in by the peg (reflex corner).
        let sides: Vec<f64> = (0..n)
            .map(|i| {
                if n < 3 {
                    return 1.0;
                }
                let previous = centres[(i + n - 1) % n];
                let next = centres[(i + 1) % n];
                let turn = cross(&(centres[i] - previous), &(next - centres[i]));
                if turn >= 0.0 {
                    1.0
                } else {
                    -1.0
                }
            })
            .collect();
        // Tangent points: leaving circle i and arriving at circle i + 1.
        let mut leave = Vec::with_capacity(n);
        let mut arrive = Vec::with_capacity(n);
        for i in 0..n {
            let j = (i + 1) % n;
            let difference = centres[j] - centres[i];
            let distance = difference.norm();
            let offset = sides[j] * radii[j] - sides[i] * radii[i];
            if distance <= offset.abs() + 1e-12 {
                return Err(TautLoopError::PegsTooClose {
                    first: order[i],
                    second: order[j],
                });
            }
            let heading = difference.y.atan2(difference.x) - (offset / distance).asin();
            let direction = Vector2::new(heading.cos(), heading.sin());
            let left = Vector2::new(-direction.y, direction.x);
            leave.push(centres[i] - left * (sides[i] * radii[i]));
            arrive.push(centres[j] - left * (sides[j] * radii[j]));
        }
        let mut pieces = Vec::with_capacity(2 * n);
        for i in 0..n {
            // Round circle i from where the band arrives to where it leaves,
            // then on to the next circle.
            let incoming = arrive[(i + n - 1) % n] - centres[i];
            let outgoing = leave[i] - centres[i];
            let start = incoming.y.atan2(incoming.x);
            let turn = outgoing.y.atan2(outgoing.x) - start;
            let mut sweep = if sides[i] > 0.0 {
                turn.rem_euclid(TAU)
            } else {
                -(-turn).rem_euclid(TAU)
            };
            // Two pegs: each end is a half turn (rounding may give ~2π).
            if sweep.abs() > TAU - 1e-12 {
                sweep = 0.0;
            }
            pieces.push(LoopPiece::Arc {
                centre: centres[i],
                radius: radii[i],
                start,
                sweep,
            });
            pieces.push(LoopPiece::Segment {
                a: leave[i],
                b: arrive[i],
            });
        }
        Ok(TautLoop { pieces, order })
    }

    /// Total length, metres.
    pub fn length_m(&self) -> f64 {
        self.pieces.iter().map(LoopPiece::length_m).sum()
    }

    /// Distance from `point` to the loop, metres.
    #[inline]
    pub fn distance_to(&self, point: &Point2<f64>) -> f64 {
        self.pieces
            .iter()
            .map(|piece| piece.distance_to(point))
            .fold(f64::INFINITY, f64::min)
    }

    /// Points along the loop in order (the last connects back to the
    /// first), consecutive points at most `max_spacing_m` apart.
    pub fn sample(&self, max_spacing_m: f64) -> Vec<Point2<f64>> {
        let mut points = Vec::new();
        for piece in &self.pieces {
            let length = piece.length_m();
            if length <= 0.0 {
                continue;
            }
            let steps = (length / max_spacing_m).ceil().max(1.0) as usize;
            points.extend((0..steps).map(|k| piece.at(k as f64 / steps as f64)));
        }
        points
    }

    /// The loop as a polyline (arcs at most 0.5 mm between points).
    pub fn to_closed_loop(&self) -> ClosedLoop {
        let mut points = Vec::new();
        for piece in &self.pieces {
            match piece {
                LoopPiece::Segment { a, .. } => points.push(*a),
                LoopPiece::Arc { radius, sweep, .. } => {
                    let steps = ((sweep.abs() * radius) / ARC_SPACING_M).ceil().max(1.0) as usize;
                    points.extend((0..steps).map(|k| piece.at(k as f64 / steps as f64)));
                }
            }
        }
        ClosedLoop::counter_clockwise(points)
    }

    /// The bounding rectangle `(min, max)`.
    pub fn bounds(&self) -> (Point2<f64>, Point2<f64>) {
        let mut low = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut high = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut take = |p: Point2<f64>| {
            low = low.inf(&p);
            high = high.sup(&p);
        };
        for piece in &self.pieces {
            match *piece {
                LoopPiece::Segment { a, b } => {
                    take(a);
                    take(b);
                }
                LoopPiece::Arc { centre, radius, .. } => {
                    take(centre - Vector2::new(radius, radius));
                    take(centre + Vector2::new(radius, radius));
                }
            }
        }
        (low, high)
    }
}

/// The centreline of a band of width `width_m` stretched round circles
/// (`centre`, `radius`) in the given cyclic order, as a counter-clockwise
/// polyline.
pub fn taut_loop(
    circles: &[(Point2<f64>, f64)],
    width_m: f64,
) -> Result<ClosedLoop, TautLoopError> {
    Ok(TautLoop::around(circles, width_m)?.to_closed_loop())
}

fn cross(a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn polygon_area(circles: &[(Point2<f64>, f64)]) -> f64 {
    let n = circles.len();
    (0..n)
        .map(|i| cross(&circles[i].0.coords, &circles[(i + 1) % n].0.coords))
        .sum::<f64>()
        * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_round_two_pegs_is_a_stadium() {
        let pegs = [
            (Point2::new(0.08, 0.0), 0.005),
            (Point2::new(-0.08, 0.0), 0.005),
        ];
        let loop_ = taut_loop(&pegs, 0.004).expect("loop");
        let radius = 0.005 + 0.002;
        let expected = 2.0 * 0.16 + TAU * radius;
        assert!(
            (loop_.length_m() - expected).abs() < 1e-5,
            "{} vs {expected}",
            loop_.length_m()
        );
        let exact = TautLoop::around(&pegs, 0.004).expect("loop");
        assert!((exact.length_m() - expected).abs() < 1e-12);
        for point in &loop_.points_in_board {
            let to_axis = if point.x.abs() <= 0.08 {
                point.y.abs()
            } else {
                (point - Point2::new(0.08f64.copysign(point.x), 0.0)).norm()
            };
            assert!((to_axis - radius).abs() < 1e-9);
            assert!(exact.distance_to(point) < 1e-9);
        }
        assert!(loop_.signed_area_m2() > 0.0);
    }

    #[test]
    fn a_square_of_pegs_given_clockwise_is_counter_clockwise_with_quarter_arcs() {
        let h = 0.08;
        let pegs: Vec<(Point2<f64>, f64)> = [[-h, -h], [-h, h], [h, h], [h, -h]]
            .iter()
            .map(|c| (Point2::new(c[0], c[1]), 0.005))
            .collect();
        let taut = TautLoop::around(&pegs, 0.004).expect("loop");
        assert_eq!(taut.order, vec![3, 2, 1, 0]);
        assert!((taut.length_m() - (8.0 * h + TAU * 0.007)).abs() < 1e-12);
        let points = taut.sample(0.001);
        for pair in points.windows(2) {
            assert!((pair[1] - pair[0]).norm() <= 0.001 + 1e-12);
            assert!(taut.distance_to(&pair[0]) < 1e-12);
        }
        assert!(ClosedLoop::counter_clockwise(points.clone()).points_in_board == points);
        assert!((taut.distance_to(&Point2::new(0.0, h + 0.009)) - 0.002).abs() < 1e-12);
        let (low, high) = taut.bounds();
        assert!((high.x - (h + 0.007)).abs() < 1e-12 && (low.y + h + 0.007).abs() < 1e-12);
    }

    #[test]
    fn a_reflex_peg_pushes_the_band_in_from_outside() {
        // A square of pegs with one pushed towards the centre: that peg is
        // outside the band, the others inside.
        let pegs = [
            (Point2::new(0.1, 0.1), 0.005),
            (Point2::new(-0.1, 0.1), 0.005),
            (Point2::new(-0.1, -0.1), 0.005),
            (Point2::new(0.0, 0.0), 0.005),
            (Point2::new(0.1, -0.1), 0.005),
        ];
        let loop_ = taut_loop(&pegs, 0.004).expect("loop");
        let exact = TautLoop::around(&pegs, 0.004).expect("loop");
        assert!(
            !loop_.contains(&Point2::new(0.0, 0.0)),
            "the pushed peg is outside"
        );
        for (centre, _) in &pegs[..3] {
            assert!(loop_.contains(centre));
        }
        for (centre, radius) in &pegs {
            let distance = loop_.distance_to(centre);
            // Chords of the 0.5 mm arc sampling sag by s²/8R ≈ 4.5 µm.
            assert!((distance - (radius + 0.002)).abs() < 5e-6, "{distance}");
            assert!((exact.distance_to(centre) - (radius + 0.002)).abs() < 1e-12);
        }
        assert!((exact.length_m() - loop_.length_m()).abs() < 1e-4);
    }

    #[test]
    fn refuses_overlapping_pegs_and_no_pegs() {
        assert_eq!(taut_loop(&[], 0.004), Err(TautLoopError::NoPegs));
        let touching = [
            (Point2::new(0.0, 0.0), 0.01),
            (Point2::new(0.001, 0.0), 0.001),
        ];
        assert!(matches!(
            taut_loop(&touching, 0.004),
            Err(TautLoopError::PegsTooClose { .. })
        ));
        assert_eq!(
            TautLoop::around(&[(Point2::new(0.0, 0.0), -0.01)], 0.004),
            Err(TautLoopError::NoRadius)
        );
    }
}
