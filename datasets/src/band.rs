//! The rubber band's geometry: pegs, the taut loop of circles around pegs
//! listed in cyclic order, and the band's print (a material that is opaque
//! only within half the band's width of the loop).
//!
//! # The taut loop
//! The band's centreline runs at distance `R = peg radius + width / 2` from
//! the axes of the pegs it goes round. For pegs `c_0 … c_{n−1}` in cyclic
//! order, oriented counter-clockwise (the order is reversed when the pegs'
//! polygon has negative signed area), the loop is, for every consecutive pair
//! `(c_i, c_{i+1})`, the straight tangent segment offset by `R` to the right
//! of the travel direction (outwards for a counter-clockwise loop), followed
//! by the arc of radius `R` around `c_{i+1}` turning counter-clockwise from
//! the incoming to the outgoing tangent point. Every peg is wrapped with the
//! loop's orientation: at a convex peg the arc turns by the exterior angle;
//! at a reflex peg of a non-convex order the arc sweeps `2π − |turn|`, i.e.
//! the band goes once round that peg (the general rule, applied
//! consistently; the presets use convex orders). One peg gives a circle.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::DatasetError;

/// A cylindrical peg standing on the band board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Peg {
    /// Its name in the rig (`"A"`).
    pub name: String,
    /// Its axis in the board frame's x–y plane, metres.
    pub center: [f64; 2],
    /// Radius, metres.
    pub radius: f64,
    /// Height above the board, metres.
    pub height: f64,
}

/// One piece of a loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopPiece {
    /// The straight segment from `a` to `b`.
    Segment {
        /// Start.
        a: [f64; 2],
        /// End.
        b: [f64; 2],
    },
    /// A counter-clockwise arc.
    Arc {
        /// Centre.
        centre: [f64; 2],
        /// Radius.
        radius: f64,
        /// Angle of the start point, radians.
        start: f64,
        /// Counter-clockwise sweep, radians, in `[0, 2π]`.
        sweep: f64,
    },
}

impl LoopPiece {
    fn length(&self) -> f64 {
        match *self {
            LoopPiece::Segment { a, b } => (b[0] - a[0]).hypot(b[1] - a[1]),
            LoopPiece::Arc { radius, sweep, .. } => radius * sweep,
        }
    }

    /// The point at arc length fraction `t ∈ [0, 1]`.
    fn at(&self, t: f64) -> [f64; 2] {
        match *self {
            LoopPiece::Segment { a, b } => [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])],
            LoopPiece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => {
                let angle = start + t * sweep;
                [
                    centre[0] + radius * angle.cos(),
                    centre[1] + radius * angle.sin(),
                ]
            }
        }
    }

    fn distance(&self, p: [f64; 2]) -> f64 {
        match *self {
            LoopPiece::Segment { a, b } => {
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let length2 = dx * dx + dy * dy;
                let t = if length2 > 0.0 {
                    (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / length2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
            }
            LoopPiece::Arc {
                centre,
                radius,
                start,
                sweep,
            } => {
                let (dx, dy) = (p[0] - centre[0], p[1] - centre[1]);
                let offset = (dy.atan2(dx) - start).rem_euclid(TAU);
                if offset <= sweep {
                    (dx.hypot(dy) - radius).abs()
                } else {
                    let a = self.at(0.0);
                    let b = self.at(1.0);
                    (p[0] - a[0])
                        .hypot(p[1] - a[1])
                        .min((p[0] - b[0]).hypot(p[1] - b[1]))
                }
            }
        }
    }
}

/// A closed loop of segments and arcs in a plane.
#[derive(Debug, Clone, PartialEq)]
pub struct TautLoop {
    /// The pieces, in order, each starting where the previous one ends.
    pub pieces: Vec<LoopPiece>,
    /// The indices (into the `centres` given to [`TautLoop::around`]) of
    /// the pegs wrapped, in the loop's counter-clockwise order.
    pub order: Vec<usize>,
}

impl TautLoop {
    /// The taut loop at distance `radius` around circles `centres` listed in
    /// cyclic order (see the module documentation); counter-clockwise.
    pub fn around(centres: &[[f64; 2]], radius: f64) -> Result<TautLoop, DatasetError> {
        if centres.is_empty() || radius.is_nan() || radius <= 0.0 {
            return Err(DatasetError::invalid(
                "band loop",
                "needs at least one peg and a positive radius",
            ));
        }
        let n = centres.len();
        let area: f64 = (0..n)
            .map(|i| {
                let (a, b) = (centres[i], centres[(i + 1) % n]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        let mut order: Vec<usize> = (0..n).collect();
        if area < 0.0 {
            order.reverse();
        }
        if n == 1 {
            return Ok(TautLoop {
                pieces: vec![LoopPiece::Arc {
                    centre: centres[0],
                    radius,
                    start: 0.0,
                    sweep: TAU,
                }],
                order,
            });
        }
        // The outward normal (right of the travel direction) of each edge.
        let mut normals = Vec::with_capacity(n);
        for i in 0..n {
            let (a, b) = (centres[order[i]], centres[order[(i + 1) % n]]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let length = dx.hypot(dy);
            if length < 1e-9 {
                return Err(DatasetError::invalid(
                    "band loop",
                    "two consecutive pegs coincide",
                ));
            }
            normals.push([dy / length, -dx / length]);
        }
        let mut pieces = Vec::with_capacity(2 * n);
        for i in 0..n {
            let (a, b) = (centres[order[i]], centres[order[(i + 1) % n]]);
            let normal = normals[i];
            pieces.push(LoopPiece::Segment {
                a: [a[0] + radius * normal[0], a[1] + radius * normal[1]],
                b: [b[0] + radius * normal[0], b[1] + radius * normal[1]],
            });
            let next = normals[(i + 1) % n];
            let start = normal[1].atan2(normal[0]);
            let end = next[1].atan2(next[0]);
            let mut sweep = (end - start).rem_euclid(TAU);
            // Two pegs: each end is a half turn (the rounding may give ~2π).
            if sweep > TAU - 1e-12 {
                sweep = 0.0;
            }
            pieces.push(LoopPiece::Arc {
                centre: b,
                radius,
                start,
                sweep,
            });
        }
        // Start at the first peg's outgoing tangent point: rotate so the arc
        // around order[0] comes last (it already does).
        Ok(TautLoop { pieces, order })
    }

    /// Total length.
    pub fn length(&self) -> f64 {
        self.pieces.iter().map(LoopPiece::length).sum()
    }

    /// The distance from `p` to the loop.
    #[inline]
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.pieces
            .iter()
            .map(|piece| piece.distance(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Points along the loop in order (the loop closes from the last back to
    /// the first), consecutive points at most `max_spacing` apart (chord).
    pub fn sample(&self, max_spacing: f64) -> Vec<[f64; 2]> {
        let mut points = Vec::new();
        for piece in &self.pieces {
            let length = piece.length();
            if length <= 0.0 {
                continue;
            }
            let steps = (length / max_spacing).ceil().max(1.0) as usize;
            for k in 0..steps {
                points.push(piece.at(k as f64 / steps as f64));
            }
        }
        points
    }

    /// The bounding rectangle `[min_x, min_y, max_x, max_y]`.
    pub fn bounds(&self) -> [f64; 4] {
        let mut bounds = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for piece in &self.pieces {
            let (centre, reach) = match *piece {
                LoopPiece::Segment { a, b } => {
                    for p in [a, b] {
                        bounds = [
                            bounds[0].min(p[0]),
                            bounds[1].min(p[1]),
                            bounds[2].max(p[0]),
                            bounds[3].max(p[1]),
                        ];
                    }
                    continue;
                }
                LoopPiece::Arc { centre, radius, .. } => (centre, radius),
            };
            bounds = [
                bounds[0].min(centre[0] - reach),
                bounds[1].min(centre[1] - reach),
                bounds[2].max(centre[0] + reach),
                bounds[3].max(centre[1] + reach),
            ];
        }
        bounds
    }
}

/// True when `p` is inside the closed polygon `polygon` (even–odd rule).
pub fn inside_polygon(polygon: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// A band printed on a transparent plane: opaque within `half_width` of the
/// loop, transparent elsewhere.
#[derive(Debug, Clone, PartialEq)]
pub struct BandPrint {
    /// The centreline in the object's x–y plane.
    pub centreline: TautLoop,
    /// Half the band's width, metres.
    pub half_width: f64,
    /// Albedo of the band (its colour is the object's `color`).
    pub albedo: f32,
}

/// How much of a disc of the object plane a material covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Cover {
    /// Opaque everywhere in it.
    Opaque,
    /// Transparent everywhere in it.
    Transparent,
    /// Both, or unknown.
    Partial,
}

impl BandPrint {
    /// True when the band covers local `(x, y)`.
    #[inline]
    pub fn covers(&self, x: f64, y: f64) -> bool {
        self.centreline.distance([x, y]) <= self.half_width
    }

    /// How the band covers the disc of `radius` around `centre`.
    pub fn cover(&self, centre: [f64; 2], radius: f64) -> Cover {
        let distance = self.centreline.distance(centre);
        if distance > self.half_width + radius {
            Cover::Transparent
        } else if distance + radius < self.half_width {
            Cover::Opaque
        } else {
            Cover::Partial
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_loop_is_counter_clockwise_with_quarter_arcs() {
        let h = 0.08;
        // Clockwise input: reversed.
        let centres = [[-h, -h], [-h, h], [h, h], [h, -h]];
        let taut = TautLoop::around(&centres, 0.007).expect("loop");
        let expected = 4.0 * 2.0 * h + TAU * 0.007;
        assert!((taut.length() - expected).abs() < 1e-12);
        let points = taut.sample(0.001);
        let area: f64 = (0..points.len())
            .map(|i| {
                let (a, b) = (points[i], points[(i + 1) % points.len()]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        assert!(area > 0.0);
        for i in 0..points.len() {
            let (a, b) = (points[i], points[(i + 1) % points.len()]);
            assert!((a[0] - b[0]).hypot(a[1] - b[1]) <= 0.001 + 1e-12);
            assert!(taut.distance(a) < 1e-12);
        }
        // Every point at distance ≥ R from every peg, = R on the arcs.
        for p in &points {
            let nearest = centres
                .iter()
                .map(|c| (p[0] - c[0]).hypot(p[1] - c[1]))
                .fold(f64::INFINITY, f64::min);
            assert!(nearest >= 0.007 - 1e-12);
        }
        assert!(inside_polygon(&points, [0.0, 0.0]));
        assert!(!inside_polygon(&points, [0.1, 0.0]));
        assert!((taut.distance([0.0, h + 0.007 + 0.002]) - 0.002).abs() < 1e-12);
    }

    #[test]
    fn one_and_two_pegs() {
        let circle = TautLoop::around(&[[0.0, 0.0]], 0.01).expect("loop");
        assert!((circle.length() - TAU * 0.01).abs() < 1e-12);
        let stadium = TautLoop::around(&[[0.0, 0.0], [0.1, 0.0]], 0.01).expect("loop");
        assert!((stadium.length() - (0.2 + TAU * 0.01)).abs() < 1e-12);
        assert!(TautLoop::around(&[[0.0, 0.0], [0.0, 0.0]], 0.01).is_err());
    }
}
