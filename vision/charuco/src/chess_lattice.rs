//! A ChArUco board found by its chessboard alone, for views where none of
//! its markers can be read (a far, oblique board at 720p has code cells of
//! one or two pixels) while its black squares are still plain dark quads.
//!
//! The black squares of a chessboard touch their diagonal neighbours corner
//! to corner. Thresholded and eroded by a pixel they come apart into quads;
//! each quad's diagonal neighbours lie beyond its corners, which links them
//! into a lattice. A lattice spanning exactly the board's squares is placed
//! on the board by colour: only the placements that put every quad on a
//! black square remain (for the benchmark's 9×6 board, the true one and its
//! mirror image, which the caller tells apart by which side of the board
//! faces the camera). The quads' corners then predict the board's pose, and
//! the caller refines and verifies it on the saddle points.

use std::collections::VecDeque;

use geometry::{CameraModel, Pose};
use nalgebra::{Matrix2, Point2, Point3, Vector2};
use opencv::core::{Mat, Point, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rig::CharucoSpec;

use crate::gray_image::GrayImage;
use crate::pnp::PointObservation;
use crate::CharucoError;

/// One thresholding of the image for black squares: window (odd, px) and
/// erosions that cut the corner contacts between diagonal squares.
#[derive(Debug, Clone, Copy)]
struct SquarePass {
    window_px: i32,
    erosions: i32,
}

/// A small window keeps the thin white gap between a square and the marker
/// beside it; a wider one holds up under blur; a second erosion separates
/// squares whose corners the blur has merged more widely.
const SQUARE_PASSES: [SquarePass; 3] = [
    SquarePass {
        window_px: 11,
        erosions: 1,
    },
    SquarePass {
        window_px: 21,
        erosions: 1,
    },
    SquarePass {
        window_px: 11,
        erosions: 2,
    },
];
/// A pixel is dark when this many gray levels below its window's mean
/// (OpenCV's ArUco offset).
const THRESHOLD_OFFSET: f64 = 7.0;
/// Smallest eroded square considered, px² (a 720p board square seen at a
/// grazing angle is 6 × 17 px before erosion).
const MIN_SQUARE_AREA_PX: f64 = 6.0;
/// Polygon approximation tolerance as a share of the perimeter.
const POLYGON_ACCURACY: f64 = 0.05;
/// A diagonal neighbour lies beyond a quad's corner: within this cosine of
/// the centre-to-corner direction, between these multiples of that distance
/// (two half-diagonals apart, less the erosion's shrinkage).
const MIN_NEIGHBOUR_COSINE: f64 = 0.9;
const NEIGHBOUR_DISTANCE_RANGE: (f64, f64) = (1.3, 3.5);
/// Neighbouring squares differ this little in image area.
const MAX_NEIGHBOUR_AREA_RATIO: f64 = 2.0;
/// A neighbour's offset in the quad's own edge axes, per axis (the quad is
/// shrunk by the erosion, so a square's step reads a little over one).
const NEIGHBOUR_STEP_RANGE: (f64, f64) = (0.9, 2.2);
const MAX_STEP_ASYMMETRY: f64 = 1.6;
/// A lattice must hold at least this share of the board's black squares.
const MIN_SQUARE_SHARE: f64 = 0.75;

/// A board placement found from its black squares: the image corners of
/// those squares with their points on the board, whole-pixel accurate and
/// shrunk by the erosion (a prediction, to be refined on the saddles).
#[derive(Debug, Clone)]
pub(crate) struct LatticePlacement {
    pub square_corners: Vec<PointObservation>,
    /// Black squares the lattice holds.
    pub squares: usize,
}

/// Every placement of `board` that a lattice of dark squares in `gray`
/// allows, from the largest lattice of the first threshold pass that gives
/// one holding every black square (else of all passes).
pub(crate) fn board_placements(
    gray: &Mat,
    board: &CharucoSpec,
) -> Result<Vec<LatticePlacement>, CharucoError> {
    let black_squares = (0..board.squares_y)
        .flat_map(|row| (0..board.squares_x).map(move |column| (column, row)))
        .filter(|&(column, row)| board.is_black(column, row))
        .count();
    let min_squares = ((MIN_SQUARE_SHARE * black_squares as f64).ceil() as usize).max(4);
    let mut best: Vec<LatticePlacement> = Vec::new();
    for pass in SQUARE_PASSES {
        let quads = dark_quads(gray, pass)?;
        for lattice in lattices(&quads, min_squares) {
            let placements = place_on_board(&lattice, board);
            let squares = lattice.len();
            if !placements.is_empty() && best.first().is_none_or(|kept| squares > kept.squares) {
                best = placements;
            }
        }
        if best
            .first()
            .is_some_and(|kept| kept.squares == black_squares)
        {
            break;
        }
    }
    Ok(best)
}

/// A dark quad: corners clockwise on screen, and its area.
#[derive(Debug, Clone)]
struct DarkQuad {
    corners: [Point2<f64>; 4],
    centre: Point2<f64>,
    area: f64,
}

impl DarkQuad {
    fn new(corners: [Point2<f64>; 4]) -> DarkQuad {
        let centre = Point2::from(corners.iter().map(|c| c.coords).sum::<Vector2<f64>>() / 4.0);
        let diagonal_a = corners[2] - corners[0];
        let diagonal_b = corners[3] - corners[1];
        let area = 0.5 * (diagonal_a.x * diagonal_b.y - diagonal_a.y * diagonal_b.x).abs();
        DarkQuad {
            corners,
            centre,
            area,
        }
    }

    /// The quad's two edge directions, each averaged over its opposite
    /// edges: `u` from corner 0 to 1, `v` from corner 0 to 3.
    fn axes(corners: &[Point2<f64>; 4]) -> (Vector2<f64>, Vector2<f64>) {
        let u = 0.5 * ((corners[1] - corners[0]) + (corners[2] - corners[3]));
        let v = 0.5 * ((corners[3] - corners[0]) + (corners[2] - corners[1]));
        (u, v)
    }
}

/// Thresholds, erodes and outlines: the convex dark quads of one pass.
fn dark_quads(gray: &Mat, pass: SquarePass) -> Result<Vec<DarkQuad>, CharucoError> {
    let mut dark = Mat::default();
    imgproc::adaptive_threshold(
        gray,
        &mut dark,
        255.0,
        imgproc::ADAPTIVE_THRESH_MEAN_C,
        imgproc::THRESH_BINARY_INV,
        pass.window_px,
        THRESHOLD_OFFSET,
    )
    .map_err(CharucoError::opencv("adaptiveThreshold"))?;
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_CROSS,
        opencv::core::Size::new(3, 3),
        Point::new(-1, -1),
    )
    .map_err(CharucoError::opencv("getStructuringElement"))?;
    let mut eroded = Mat::default();
    imgproc::erode(
        &dark,
        &mut eroded,
        &kernel,
        Point::new(-1, -1),
        pass.erosions,
        opencv::core::BORDER_CONSTANT,
        imgproc::morphology_default_border_value()
            .map_err(CharucoError::opencv("morphologyDefaultBorderValue"))?,
    )
    .map_err(CharucoError::opencv("erode"))?;
    let mut contours: Vector<Vector<Point>> = Vector::new();
    imgproc::find_contours(
        &eroded,
        &mut contours,
        imgproc::RETR_EXTERNAL,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::new(0, 0),
    )
    .map_err(CharucoError::opencv("findContours"))?;
    let max_area = f64::from(gray.cols()) * f64::from(gray.rows()) / 16.0;
    let mut polygon: Vector<Point> = Vector::new();
    let mut quads = Vec::new();
    for contour in contours.iter() {
        if contour.len() < 4 {
            continue;
        }
        let area =
            imgproc::contour_area(&contour, false).map_err(CharucoError::opencv("contourArea"))?;
        if !(MIN_SQUARE_AREA_PX..=max_area).contains(&area) {
            continue;
        }
        let length =
            imgproc::arc_length(&contour, true).map_err(CharucoError::opencv("arcLength"))?;
        imgproc::approx_poly_dp(
            &contour,
            &mut polygon,
            (POLYGON_ACCURACY * length).max(1.0),
            true,
        )
        .map_err(CharucoError::opencv("approxPolyDP"))?;
        if polygon.len() != 4
            || !imgproc::is_contour_convex(&polygon)
                .map_err(CharucoError::opencv("isContourConvex"))?
        {
            continue;
        }
        let mut corners = [Point2::origin(); 4];
        for (slot, point) in corners.iter_mut().zip(polygon.iter()) {
            *slot = Point2::new(f64::from(point.x), f64::from(point.y));
        }
        let first = corners[1] - corners[0];
        let second = corners[2] - corners[0];
        if first.x * second.y - first.y * second.x < 0.0 {
            corners.swap(1, 3);
        }
        quads.push(DarkQuad::new(corners));
    }
    Ok(quads)
}

/// A quad of a lattice: its corners re-ordered so that its axes agree
/// with the lattice's, and its square there.
#[derive(Debug, Clone)]
struct LatticeSquare {
    corners: [Point2<f64>; 4],
    column: i32,
    row: i32,
}

/// For each quad, the quads beyond its corners (the nearest one within the
/// cone of each corner), kept only where the link is mutual.
fn diagonal_links(quads: &[DarkQuad]) -> Vec<Vec<usize>> {
    let beyond: Vec<Vec<usize>> = quads
        .iter()
        .enumerate()
        .map(|(index, quad)| {
            quad.corners
                .iter()
                .filter_map(|corner| {
                    let reach = corner - quad.centre;
                    let reach_px = reach.norm();
                    quads
                        .iter()
                        .enumerate()
                        .filter(|&(other, _)| other != index)
                        .filter_map(|(other, candidate)| {
                            let offset = candidate.centre - quad.centre;
                            let distance = offset.norm();
                            let area_ratio =
                                candidate.area.max(quad.area) / candidate.area.min(quad.area);
                            let in_cone =
                                offset.dot(&reach) > MIN_NEIGHBOUR_COSINE * distance * reach_px;
                            let in_range = distance > NEIGHBOUR_DISTANCE_RANGE.0 * reach_px
                                && distance < NEIGHBOUR_DISTANCE_RANGE.1 * reach_px;
                            (in_cone && in_range && area_ratio <= MAX_NEIGHBOUR_AREA_RATIO)
                                .then_some((other, distance))
                        })
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .map(|(other, _)| other)
                })
                .collect()
        })
        .collect();
    beyond
        .iter()
        .enumerate()
        .map(|(index, links)| {
            links
                .iter()
                .copied()
                .filter(|&other| beyond[other].contains(&index))
                .collect()
        })
        .collect()
}

/// The connected lattices of at least `min_squares` quads, each square at
/// its lattice column and row (diagonal neighbours differ by one in both).
fn lattices(quads: &[DarkQuad], min_squares: usize) -> Vec<Vec<LatticeSquare>> {
    let links = diagonal_links(quads);
    let mut placed: Vec<Option<LatticeSquare>> = vec![None; quads.len()];
    let mut found = Vec::new();
    for start in 0..quads.len() {
        if placed[start].is_some() || links[start].is_empty() {
            continue;
        }
        placed[start] = Some(LatticeSquare {
            corners: quads[start].corners,
            column: 0,
            row: 0,
        });
        let mut members = vec![start];
        let mut queue = VecDeque::from([start]);
        while let Some(index) = queue.pop_front() {
            let Some(square) = placed[index].clone() else {
                continue;
            };
            let (u, v) = DarkQuad::axes(&square.corners);
            let Some(to_axes) = Matrix2::from_columns(&[u, v]).try_inverse() else {
                continue;
            };
            for &other in &links[index] {
                if placed[other].is_some() {
                    continue;
                }
                let step = to_axes * (quads[other].centre - quads[index].centre);
                let (along_u, along_v) = (step.x.abs(), step.y.abs());
                let in_range = |s: f64| s > NEIGHBOUR_STEP_RANGE.0 && s < NEIGHBOUR_STEP_RANGE.1;
                if !in_range(along_u)
                    || !in_range(along_v)
                    || along_u.max(along_v) / along_u.min(along_v) > MAX_STEP_ASYMMETRY
                {
                    continue;
                }
                placed[other] = Some(LatticeSquare {
                    corners: aligned_corners(&quads[other].corners, u),
                    column: square.column + step.x.signum() as i32,
                    row: square.row + step.y.signum() as i32,
                });
                members.push(other);
                queue.push_back(other);
            }
        }
        if members.len() >= min_squares {
            let lattice: Vec<LatticeSquare> = members
                .iter()
                .filter_map(|&index| placed[index].clone())
                .collect();
            // Two quads on one lattice square: the lattice folded over
            // clutter.
            let mut cells: Vec<(i32, i32)> = lattice.iter().map(|s| (s.column, s.row)).collect();
            cells.sort_unstable();
            cells.dedup();
            if cells.len() == lattice.len() {
                found.push(lattice);
            }
        }
    }
    found
}

/// `corners` turned (cyclically, the order stays clockwise) so that their
/// first edge runs along `u`.
fn aligned_corners(corners: &[Point2<f64>; 4], u: Vector2<f64>) -> [Point2<f64>; 4] {
    (0..4)
        .map(|shift| {
            let turned: [Point2<f64>; 4] = std::array::from_fn(|k| corners[(k + shift) % 4]);
            let (own_u, _) = DarkQuad::axes(&turned);
            (own_u.dot(&u) / own_u.norm().max(f64::EPSILON), turned)
        })
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(*corners, |(_, turned)| turned)
}

/// The placements of a lattice on the board: the lattice must span exactly
/// the board's squares (either way round), and every quad must land on a
/// black square.
fn place_on_board(lattice: &[LatticeSquare], board: &CharucoSpec) -> Vec<LatticePlacement> {
    let min_column = lattice.iter().map(|s| s.column).min().unwrap_or(0);
    let min_row = lattice.iter().map(|s| s.row).min().unwrap_or(0);
    let span_columns = lattice.iter().map(|s| s.column).max().unwrap_or(0) - min_column + 1;
    let span_rows = lattice.iter().map(|s| s.row).max().unwrap_or(0) - min_row + 1;
    let (board_columns, board_rows) = (board.squares_x as i32, board.squares_y as i32);
    let mut placements = Vec::new();
    for swap in [false, true] {
        let spans = if swap {
            (span_rows, span_columns)
        } else {
            (span_columns, span_rows)
        };
        if spans != (board_columns, board_rows) {
            continue;
        }
        for flip_x in [false, true] {
            for flip_y in [false, true] {
                // A lattice corner (x, y), in squares from the lattice's
                // first corner, on the board.
                let to_board = |x: i32, y: i32| -> (i32, i32) {
                    let (mut bx, mut by) = if swap { (y, x) } else { (x, y) };
                    if flip_x {
                        bx = board_columns - bx;
                    }
                    if flip_y {
                        by = board_rows - by;
                    }
                    (bx, by)
                };
                let on_black = lattice.iter().all(|square| {
                    let (x, y) = (square.column - min_column, square.row - min_row);
                    // The square's board column and row: the least corner.
                    let (ax, ay) = to_board(x, y);
                    let (bx, by) = to_board(x + 1, y + 1);
                    let (column, row) = (ax.min(bx), ay.min(by));
                    column >= 0 && row >= 0 && board.is_black(column as u32, row as u32)
                });
                if !on_black {
                    continue;
                }
                let square_corners = lattice
                    .iter()
                    .flat_map(|square| {
                        let (x, y) = (square.column - min_column, square.row - min_row);
                        let offsets = [(0, 0), (1, 0), (1, 1), (0, 1)];
                        square
                            .corners
                            .iter()
                            .zip(offsets)
                            .map(move |(pixel, (dx, dy))| {
                                let (bx, by) = to_board(x + dx, y + dy);
                                PointObservation {
                                    point_in_target: Point3::new(
                                        f64::from(bx) * board.square_length_m,
                                        f64::from(by) * board.square_length_m,
                                        0.0,
                                    ),
                                    pixel: *pixel,
                                }
                            })
                            .collect::<Vec<_>>()
                    })
                    .collect();
                placements.push(LatticePlacement {
                    square_corners,
                    squares: lattice.len(),
                });
            }
        }
    }
    placements
}

/// True when the camera looks at the board's printed face (the board's z
/// points into the board, away from anyone reading it): the mirror image of
/// a true placement fits as well, seen from behind.
pub(crate) fn faces_camera(camera_from_board: &Pose) -> bool {
    let camera_in_board = camera_from_board.inverse() * Point3::origin();
    camera_in_board.z < 0.0
}

/// Shares of sample points, across the board's white squares, darker than
/// midway between its black squares and its brightest white-square samples:
/// a ChArUco board's white squares hold markers (about three quarters of a
/// marker is black), a plain chessboard's are white. `None` when the board
/// is not in view or shows no contrast.
pub(crate) fn dark_share_of_white_squares(
    gray: &GrayImage,
    camera: &CameraModel,
    board: &CharucoSpec,
    camera_from_board: &Pose,
) -> Option<f64> {
    // Sample grids over the middle of each square: the marker's area in a
    // white one (short of the white gap), the middle of a black one.
    let marker_share = board.marker_length_m / board.square_length_m;
    let sample = |column: u32, row: u32, extent: f64, steps: u32| -> Option<Vec<f64>> {
        let mut values = Vec::new();
        for i in 0..steps {
            for j in 0..steps {
                let along = |k: u32| 0.5 + extent * ((f64::from(k) + 0.5) / f64::from(steps) - 0.5);
                let point = Point3::new(
                    (f64::from(column) + along(i)) * board.square_length_m,
                    (f64::from(row) + along(j)) * board.square_length_m,
                    0.0,
                );
                let pixel = camera.project(&(camera_from_board * point))?;
                values.push(gray.sample(pixel.x, pixel.y)?);
            }
        }
        Some(values)
    };
    let (mut black, mut white) = (Vec::new(), Vec::new());
    for row in 0..board.squares_y {
        for column in 0..board.squares_x {
            if board.is_black(column, row) {
                black.extend(sample(column, row, 0.5, 3)?);
            } else {
                white.extend(sample(column, row, 0.8 * marker_share, 5)?);
            }
        }
    }
    black.sort_by(f64::total_cmp);
    white.sort_by(f64::total_cmp);
    let dark_level = *black.get(black.len() / 2)?;
    let bright_level = *white.get(white.len() * 9 / 10)?;
    if bright_level - dark_level < MIN_SQUARE_CONTRAST {
        return None;
    }
    let threshold = 0.5 * (dark_level + bright_level);
    let dark = white.iter().filter(|&&value| value < threshold).count();
    Some(dark as f64 / white.len() as f64)
}

/// Gray levels between a board's black squares and its white squares' bright
/// samples below which its colours say nothing.
const MIN_SQUARE_CONTRAST: f64 = 20.0;

#[cfg(test)]
mod tests {
    use super::*;
    use rig::CharucoLayout;

    fn board() -> CharucoSpec {
        CharucoSpec {
            squares_x: 9,
            squares_y: 6,
            square_length_m: 0.032,
            marker_length_m: 0.024,
            layout: CharucoLayout::OpenCv,
        }
    }

    /// The black squares of `board` as eroded quads in an oblique view
    /// (a shear and a foreshortening), skipping `columns_cut` board columns
    /// on the right.
    fn seen_squares(board: &CharucoSpec, columns_cut: u32) -> Vec<DarkQuad> {
        let to_image = |x: f64, y: f64| Point2::new(300.0 + 19.0 * x + 4.0 * y, 200.0 + 8.0 * y);
        let mut quads = Vec::new();
        for row in 0..board.squares_y {
            for column in 0..board.squares_x - columns_cut {
                if !board.is_black(column, row) {
                    continue;
                }
                let (x, y) = (f64::from(column), f64::from(row));
                // Eroded: a tenth of a square in from each side.
                let inset = 0.1;
                let corners = [
                    to_image(x + inset, y + inset),
                    to_image(x + 1.0 - inset, y + inset),
                    to_image(x + 1.0 - inset, y + 1.0 - inset),
                    to_image(x + inset, y + 1.0 - inset),
                ];
                // Contours start anywhere: turn some.
                let shift = ((column + 2 * row) % 4) as usize;
                quads.push(DarkQuad::new(std::array::from_fn(|k| {
                    corners[(k + shift) % 4]
                })));
            }
        }
        quads
    }

    #[test]
    fn a_whole_board_lattice_has_its_true_placement_and_its_mirror_only() {
        let board = board();
        let quads = seen_squares(&board, 0);
        let found = lattices(&quads, 20);
        assert_eq!(found.len(), 1);
        assert_eq!(found[0].len(), 27);
        let placements = place_on_board(&found[0], &board);
        // The 180° twin puts the squares on white ones: only the true
        // placement and its mirror image remain.
        assert_eq!(placements.len(), 2);
        let to_image = |x: f64, y: f64| Point2::new(300.0 + 19.0 * x + 4.0 * y, 200.0 + 8.0 * y);
        let true_placements = placements
            .iter()
            .filter(|placement| {
                placement.square_corners.iter().all(|observation| {
                    let x = observation.point_in_target.x / board.square_length_m;
                    let y = observation.point_in_target.y / board.square_length_m;
                    // Within the erosion of the true corner.
                    (observation.pixel - to_image(x, y)).norm() < 3.0
                })
            })
            .count();
        assert_eq!(true_placements, 1);
    }

    #[test]
    fn a_lattice_short_of_the_board_is_not_placed() {
        // Eight of nine columns: it could sit one column either way.
        let board = board();
        let quads = seen_squares(&board, 1);
        let found = lattices(&quads, 20);
        assert_eq!(found.len(), 1);
        assert!(place_on_board(&found[0], &board).is_empty());
    }
}
