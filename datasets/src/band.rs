//! The rubber band's geometry: pegs, the taut loop of circles around pegs
//! listed in cyclic order, and the band's print (a material that is opaque
//! only within half the band's width of the loop).
//!
//! The taut loop itself is [`band_shape::TautLoop`], the one the tracker
//! compares against: the band is drawn from exactly the geometry it is
//! judged by (a peg at a reflex corner pushes the band in from outside).

use band_shape::TautLoop;
use nalgebra::Point2;
use serde::{Deserialize, Serialize};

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
        self.centreline.distance_to(&Point2::new(x, y)) <= self.half_width
    }

    /// How the band covers the disc of `radius` around `centre`.
    pub fn cover(&self, centre: [f64; 2], radius: f64) -> Cover {
        let distance = self
            .centreline
            .distance_to(&Point2::new(centre[0], centre[1]));
        if distance > self.half_width + radius {
            Cover::Transparent
        } else if distance + radius < self.half_width {
            Cover::Opaque
        } else {
            Cover::Partial
        }
    }
}
