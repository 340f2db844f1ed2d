//! The rubber band's `[band]` table (contract section 3): which board and
//! camera, the band's size and colour, the pegs, and the optional target
//! shape.

use std::path::Path;

use nalgebra::Point2;
use serde::{Deserialize, Serialize};

use crate::{CameraSpec, RigError, TargetSpec};

/// OpenCV's hue range for 8-bit HSV images.
const MAX_HUE: f64 = 180.0;
/// Saturation and value range.
const MAX_SATURATION_VALUE: f64 = 255.0;

/// `[band]` as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandEntry {
    pub board: String,
    pub camera: String,
    /// Band centreline above the board surface, metres.
    pub height: f64,
    /// Band width, metres.
    pub width: f64,
    /// Shortest and longest the band's centreline can be, metres: unstretched
    /// round one peg, and stretched as far as it goes. Default: once round
    /// the thinnest peg, and the board area's perimeter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<[f64; 2]>,
    /// OpenCV HSV ranges `[[lo], [hi]]`, H in 0–180.
    pub color_hsv: Vec<[[f64; 3]; 2]>,
    pub pegs: Vec<PegEntry>,
    /// Target shape: peg names in cyclic order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<Vec<String>>,
}

/// One peg as written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PegEntry {
    pub name: String,
    /// Centre in the board frame's x–y plane, metres.
    pub center: [f64; 2],
    pub radius: f64,
    pub height: f64,
}

/// A validated peg.
#[derive(Debug, Clone, PartialEq)]
pub struct Peg {
    pub name: String,
    pub centre_in_board: Point2<f64>,
    pub radius_m: f64,
    pub height_m: f64,
}

/// An HSV range, OpenCV units (H 0–180, S and V 0–255).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HsvRange {
    pub low: [f64; 3],
    pub high: [f64; 3],
}

/// The validated `[band]`.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSpec {
    /// Index of the board target in the rig.
    pub board: usize,
    /// Index of the camera in the rig.
    pub camera: usize,
    pub height_m: f64,
    pub width_m: f64,
    pub colour: Vec<HsvRange>,
    pub pegs: Vec<Peg>,
    /// Indices into `pegs`, in cyclic order.
    pub target: Option<Vec<usize>>,
    /// Where a band can be: the board's markers and pegs.
    pub board_area: BoardArea,
    /// Shortest and longest centreline the band can have, metres.
    pub length_range_m: (f64, f64),
}

/// Without `length` in `[band]`: a band at least goes once round the
/// thinnest peg (a smaller loop is not a band round a peg) and at most
/// round the whole board area.
fn default_length_range(pegs: &[Peg], width_m: f64, area: &BoardArea) -> (f64, f64) {
    let thinnest = pegs
        .iter()
        .map(|peg| peg.radius_m)
        .fold(f64::INFINITY, f64::min);
    let shortest = if thinnest.is_finite() {
        std::f64::consts::TAU * (thinnest + 0.5 * width_m)
    } else {
        std::f64::consts::TAU * width_m
    };
    let size = area.max_in_board - area.min_in_board;
    (shortest, (2.0 * (size.x + size.y)).max(2.0 * shortest))
}

/// The rectangle of the band board's x–y plane its markers and pegs span:
/// a band-coloured loop outside it is not the band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardArea {
    pub min_in_board: Point2<f64>,
    pub max_in_board: Point2<f64>,
}

impl BoardArea {
    /// The rectangle round `points`.
    pub fn around(points: impl IntoIterator<Item = Point2<f64>>) -> Option<BoardArea> {
        points.into_iter().fold(None, |area, point| {
            Some(match area {
                None => BoardArea {
                    min_in_board: point,
                    max_in_board: point,
                },
                Some(BoardArea {
                    min_in_board,
                    max_in_board,
                }) => BoardArea {
                    min_in_board: Point2::new(
                        min_in_board.x.min(point.x),
                        min_in_board.y.min(point.y),
                    ),
                    max_in_board: Point2::new(
                        max_in_board.x.max(point.x),
                        max_in_board.y.max(point.y),
                    ),
                },
            })
        })
    }

    /// How far `point` lies outside the rectangle, metres (0 inside).
    pub fn distance_outside(&self, point: &Point2<f64>) -> f64 {
        let dx = (self.min_in_board.x - point.x)
            .max(point.x - self.max_in_board.x)
            .max(0.0);
        let dy = (self.min_in_board.y - point.y)
            .max(point.y - self.max_in_board.y)
            .max(0.0);
        dx.hypot(dy)
    }
}

impl BandSpec {
    /// Validates `entry` against the rig's targets and cameras; `path` names
    /// the rig file in errors.
    pub fn new(
        entry: &BandEntry,
        targets: &[TargetSpec],
        cameras: &[CameraSpec],
        path: &Path,
    ) -> Result<BandSpec, RigError> {
        let invalid = |message: String| RigError::invalid(path, format!("[band]: {message}"));
        let Some(board) = targets.iter().position(|t| t.name == entry.board) else {
            return Err(invalid(format!(
                "board {:?} is not a target of the rig",
                entry.board
            )));
        };
        let Some(camera) = cameras.iter().position(|c| c.name == entry.camera) else {
            return Err(invalid(format!(
                "camera {:?} is not a camera of the rig",
                entry.camera
            )));
        };
        if !(entry.height.is_finite() && entry.height >= 0.0) {
            return Err(invalid(format!(
                "height must be ≥ 0 metres, got {}",
                entry.height
            )));
        }
        if !(entry.width.is_finite() && entry.width > 0.0) {
            return Err(invalid(format!(
                "width must be > 0 metres, got {}",
                entry.width
            )));
        }
        if entry.color_hsv.is_empty() {
            return Err(invalid(
                "color_hsv needs at least one [[h, s, v], [h, s, v]] range".into(),
            ));
        }
        let mut colour = Vec::new();
        for (index, [low, high]) in entry.color_hsv.iter().enumerate() {
            let limits = [MAX_HUE, MAX_SATURATION_VALUE, MAX_SATURATION_VALUE];
            for channel in 0..3 {
                let in_range =
                    |value: f64| value.is_finite() && (0.0..=limits[channel]).contains(&value);
                if !in_range(low[channel])
                    || !in_range(high[channel])
                    || low[channel] > high[channel]
                {
                    return Err(invalid(format!(
                        "color_hsv range {index} is not low ≤ high within H 0–180, S and V 0–255: {low:?} … {high:?}"
                    )));
                }
            }
            colour.push(HsvRange {
                low: *low,
                high: *high,
            });
        }
        let mut pegs: Vec<Peg> = Vec::new();
        for peg in &entry.pegs {
            if peg.name.is_empty() || pegs.iter().any(|p| p.name == peg.name) {
                return Err(invalid(format!(
                    "peg name {:?} is empty or used twice",
                    peg.name
                )));
            }
            let positive = |value: f64| value > 0.0 && value.is_finite();
            let well_formed = peg.center.iter().all(|c| c.is_finite())
                && positive(peg.radius)
                && positive(peg.height);
            if !well_formed {
                return Err(invalid(format!(
                    "peg {:?} needs a finite centre and a positive radius and height",
                    peg.name
                )));
            }
            pegs.push(Peg {
                name: peg.name.clone(),
                centre_in_board: Point2::new(peg.center[0], peg.center[1]),
                radius_m: peg.radius,
                height_m: peg.height,
            });
        }
        for (index, a) in pegs.iter().enumerate() {
            for b in &pegs[index + 1..] {
                if (a.centre_in_board - b.centre_in_board).norm() < a.radius_m + b.radius_m {
                    return Err(invalid(format!(
                        "pegs {:?} and {:?} overlap",
                        a.name, b.name
                    )));
                }
            }
        }
        let target = match &entry.target {
            None => None,
            Some(names) => {
                let mut indices = Vec::new();
                for name in names {
                    let Some(index) = pegs.iter().position(|p| &p.name == name) else {
                        return Err(invalid(format!(
                            "target names peg {name:?}, which is not in pegs"
                        )));
                    };
                    if indices.contains(&index) {
                        return Err(invalid(format!("target names peg {name:?} twice")));
                    }
                    indices.push(index);
                }
                if indices.is_empty() {
                    return Err(invalid("target names no peg".into()));
                }
                Some(indices)
            }
        };
        // The markers' corners and the pegs' discs.
        let corners = targets[board]
            .markers()
            .into_iter()
            .flat_map(|marker| marker.corners_in_target)
            .map(|corner| Point2::new(corner.x, corner.y));
        let discs = pegs.iter().flat_map(|peg| {
            [(-1.0, -1.0), (1.0, 1.0)]
                .map(|(sx, sy)| peg.centre_in_board + nalgebra::Vector2::new(sx, sy) * peg.radius_m)
        });
        let Some(board_area) = BoardArea::around(corners.chain(discs)) else {
            return Err(invalid(format!(
                "board {:?} has no markers and the band no pegs: nothing says where the band can be",
                entry.board
            )));
        };
        let length_range_m = match entry.length {
            Some([shortest, longest]) => {
                if !(shortest.is_finite()
                    && longest.is_finite()
                    && 0.0 < shortest
                    && shortest < longest)
                {
                    return Err(invalid(format!(
                        "length must be [shortest, longest] in metres with 0 < shortest < longest, got {:?}",
                        [shortest, longest]
                    )));
                }
                (shortest, longest)
            }
            None => default_length_range(&pegs, entry.width, &board_area),
        };
        Ok(BandSpec {
            board,
            camera,
            height_m: entry.height,
            width_m: entry.width,
            colour,
            pegs,
            target,
            board_area,
            length_range_m,
        })
    }
}
