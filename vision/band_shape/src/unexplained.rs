//! The image's check on a loop: band-coloured strokes that leave the loop's
//! own stroke and rejoin it further on. A band that moved beyond where
//! following looks (re-wrapped round another peg, pulled away) leaves its
//! new stretch there, while the loop bridges the old place as hidden; a
//! loop that explains the band's pixels leaves nothing but slivers.

use geometry::{CameraModel, Pose};
use opencv::core::{Mat, Point, Rect, Scalar, Vector, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;
use rig::BandSpec;

use crate::extract::{drawing_pixel, opencv, pixel_footprint_m, resample_with_arcs};
use crate::hidden::{blank_hidden, HiddenDisc};
use crate::{BandError, ClosedLoop};

/// How far the loop's stroke reaches beyond the band's half width on
/// either side, metres (a measured band is within a few tenths of a
/// millimetre, a bridged stretch within its 2σ of a few millimetres).
const EXPLAINED_MARGIN_M: f64 = 2e-3;
/// Least stretch of loop between a stroke's two places of contact for it
/// to be a way the band may run instead (a detour: it leaves the loop and
/// rejoins it further on), metres. A band that moved beyond where
/// following looks (8 mm) leaves and rejoins it further apart than this;
/// a band-coloured jaw or pad pressed on the band touches it along one
/// stretch, however wide (its contacts are a node spacing apart).
const MIN_DETOUR_GAP_M: f64 = 6e-3;
/// Spacing of the loop's points that contacts are placed at, metres.
const CONTACT_SPACING_M: f64 = 1e-3;
/// How far round the loop a stroke that touches it is looked at, metres:
/// a band re-wrapped round a peg lies up to a few centimetres off its last
/// place.
const LOOK_AROUND_M: f64 = 0.06;

/// The largest band-coloured stroke outside the loop's own stroke that
/// leaves it and rejoins it (a detour the band may take instead), as the
/// length of band it would be (its area over the band's width), metres.
/// Strokes touching the loop in one place only (a band-coloured jaw, a
/// pad) are not a way the band can run. Pixels inside `hidden` discs do
/// not count.
pub(crate) fn unexplained_stroke_m(
    mask: &Mat,
    centreline: &ClosedLoop,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    hidden: &[HiddenDisc],
) -> Result<f64, BandError> {
    let footprint_m = pixel_footprint_m(camera, board_from_camera, band.height_m);
    let camera_from_board = board_from_camera.inverse();
    let pixel_of = |point: &nalgebra::Point2<f64>| {
        drawing_pixel(camera, &camera_from_board, *point, band.height_m)
    };
    let pixels: Vec<Point> = centreline
        .points_in_board
        .iter()
        .filter_map(pixel_of)
        .collect();
    if pixels.len() < 3 {
        return Ok(0.0);
    }
    // Work in the loop's bounding box, grown by how far a moved band lies.
    let around_px = (LOOK_AROUND_M / footprint_m).ceil() as i32;
    let (mut low, mut high) = (pixels[0], pixels[0]);
    for p in &pixels {
        low = Point::new(low.x.min(p.x), low.y.min(p.y));
        high = Point::new(high.x.max(p.x), high.y.max(p.y));
    }
    let left = (low.x - around_px).max(0);
    let top = (low.y - around_px).max(0);
    let right = (high.x + around_px + 1).min(mask.cols());
    let bottom = (high.y + around_px + 1).min(mask.rows());
    if right <= left || bottom <= top {
        return Ok(0.0);
    }
    let window = Rect::new(left, top, right - left, bottom - top);
    let mut band_pixels = Mat::roi(mask, window)
        .map_err(opencv("roi"))?
        .try_clone()
        .map_err(opencv("clone"))?;
    blank_hidden(
        &mut band_pixels,
        Point::new(left, top),
        camera,
        board_from_camera,
        band.height_m,
        hidden,
    )?;
    // The loop's own stroke.
    let stroke_px = ((band.width_m + 2.0 * EXPLAINED_MARGIN_M) / footprint_m).ceil() as i32 | 1;
    let local: Vector<Point> = pixels
        .iter()
        .map(|p| Point::new(p.x - left, p.y - top))
        .collect();
    let lines: Vector<Vector<Point>> = std::iter::once(local).collect();
    let mut explained =
        Mat::new_rows_cols_with_default(window.height, window.width, CV_8UC1, Scalar::all(0.0))
            .map_err(opencv("zeros"))?;
    imgproc::polylines(
        &mut explained,
        &lines,
        true,
        Scalar::all(255.0),
        stroke_px.max(1),
        imgproc::LINE_8,
        0,
    )
    .map_err(opencv("polylines"))?;
    // Band-coloured pixels outside it, in connected strokes.
    band_pixels
        .set_to(&Scalar::all(0.0), &explained)
        .map_err(opencv("setTo"))?;
    let outside = band_pixels;
    // Strokes touching the loop's stroke: on a pixel just outside it.
    let mut reach = Mat::default();
    imgproc::dilate(
        &explained,
        &mut reach,
        &Mat::default(),
        Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        imgproc::morphology_default_border_value().map_err(opencv("border value"))?,
    )
    .map_err(opencv("dilate"))?;
    // Most frames: nothing band-coloured touches the loop outside it.
    let mut touching = Mat::default();
    opencv::core::bitwise_and(&outside, &reach, &mut touching, &opencv::core::no_array())
        .map_err(opencv("bitwise_and"))?;
    if opencv::core::count_non_zero(&touching).map_err(opencv("countNonZero"))? == 0 {
        return Ok(0.0);
    }
    let mut labels = Mat::default();
    let mut stats = Mat::default();
    let mut centroids = Mat::default();
    let count = imgproc::connected_components_with_stats(
        &outside,
        &mut labels,
        &mut stats,
        &mut centroids,
        8,
        opencv::core::CV_32S,
    )
    .map_err(opencv("connectedComponentsWithStats"))?;
    if count <= 1 {
        return Ok(0.0);
    }
    // Where along the loop each stroke touches it (placed at the loop's
    // points at most a millimetre apart, whatever its own spacing).
    let (dense, arcs) = resample_with_arcs(centreline, CONTACT_SPACING_M);
    let nodes: Vec<(Point, f64)> = dense
        .points_in_board
        .iter()
        .zip(arcs)
        .filter_map(|(point, arc)| Some((pixel_of(point)?, arc)))
        .collect();
    let mut contacts: Vec<Vec<f64>> = vec![Vec::new(); count as usize];
    let label_data = labels.data_typed::<i32>().map_err(opencv("labels"))?;
    let touching_data = touching.data_bytes().map_err(opencv("touching"))?;
    let columns = window.width as usize;
    for (index, (label, near)) in label_data.iter().zip(touching_data).enumerate() {
        if *label > 0 && *near != 0 {
            let pixel = Point::new(
                (index % columns) as i32 + left,
                (index / columns) as i32 + top,
            );
            contacts[*label as usize].push(arc_nearest(&nodes, pixel));
        }
    }
    let loop_length_m = centreline.length_m();
    let mut longest_m: f64 = 0.0;
    for (label, arcs) in contacts.iter_mut().enumerate().skip(1) {
        if stretch_between_contacts(arcs, loop_length_m) < MIN_DETOUR_GAP_M {
            continue;
        }
        let area = *stats
            .at_2d::<i32>(label as i32, imgproc::CC_STAT_AREA)
            .map_err(opencv("stats"))?;
        longest_m = longest_m.max(f64::from(area) * footprint_m * footprint_m / band.width_m);
    }
    Ok(longest_m)
}

/// The arc length along the loop of the node whose pixel is nearest `pixel`.
fn arc_nearest(nodes: &[(Point, f64)], pixel: Point) -> f64 {
    nodes
        .iter()
        .min_by_key(|(node, _)| {
            let (dx, dy) = (i64::from(node.x - pixel.x), i64::from(node.y - pixel.y));
            dx * dx + dy * dy
        })
        .map_or(0.0, |(_, arc)| *arc)
}

/// The stretch of loop between a stroke's two places of contact, when it
/// touches the loop in two places: the second-widest stretch between the
/// positions `arcs` round a closed loop `length_m` long (the widest is the
/// rest of the loop). Contact along one stretch only gives node spacings.
fn stretch_between_contacts(arcs: &mut [f64], length_m: f64) -> f64 {
    if arcs.len() < 2 {
        return 0.0;
    }
    arcs.sort_by(f64::total_cmp);
    let wrap = arcs[0] + length_m - arcs[arcs.len() - 1];
    let mut gaps: Vec<f64> = arcs.windows(2).map(|pair| pair[1] - pair[0]).collect();
    gaps.push(wrap);
    gaps.sort_by(|a, b| b.total_cmp(a));
    gaps[1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::taut_loop;
    use nalgebra::{Point2, Rotation3, Translation3, UnitQuaternion};

    const WIDTH_M: f64 = 0.004;

    fn spec() -> BandSpec {
        BandSpec {
            board: 0,
            camera: 0,
            height_m: 0.01,
            width_m: WIDTH_M,
            colour: Vec::new(),
            pegs: Vec::new(),
            target: None,
            board_area: rig::BoardArea {
                min_in_board: Point2::new(-0.22, -0.22),
                max_in_board: Point2::new(0.22, 0.22),
            },
            length_range_m: (0.04, 1.76),
        }
    }

    fn view() -> (CameraModel, Pose) {
        let looking_down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        (
            CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[]),
            Pose::from_parts(
                Translation3::new(0.0, 0.0, 0.6),
                UnitQuaternion::from_rotation_matrix(&looking_down),
            ),
        )
    }

    /// A band mask of `loops` drawn `WIDTH_M` wide.
    fn mask_of(loops: &[&ClosedLoop], camera: &CameraModel, pose: &Pose) -> Mat {
        let mut mask =
            Mat::new_rows_cols_with_default(960, 1280, CV_8UC1, Scalar::all(0.0)).expect("mask");
        let camera_from_board = pose.inverse();
        for loop_ in loops {
            let points: Vector<Point> = loop_
                .densified(0.5e-3)
                .points_in_board
                .iter()
                .filter_map(|p| drawing_pixel(camera, &camera_from_board, *p, 0.01))
                .collect();
            let lines: Vector<Vector<Point>> = std::iter::once(points).collect();
            let thickness = (WIDTH_M * 1000.0 / 0.59).round() as i32;
            imgproc::polylines(
                &mut mask,
                &lines,
                true,
                Scalar::all(255.0),
                thickness,
                imgproc::LINE_8,
                0,
            )
            .expect("draw");
        }
        mask
    }

    #[test]
    fn a_stretch_the_loop_left_behind_is_unexplained_and_a_stroke_apart_is_not() {
        let (camera, pose) = view();
        let peg = |x: f64, y: f64| (Point2::new(x, y), 0.005);
        let square = taut_loop(
            &[
                peg(0.08, 0.08),
                peg(-0.08, 0.08),
                peg(-0.08, -0.08),
                peg(0.08, -0.08),
            ],
            WIDTH_M,
        )
        .expect("square");
        let rewrapped = taut_loop(
            &[
                peg(0.08, 0.08),
                peg(0.04, 0.12),
                peg(-0.04, 0.12),
                peg(-0.08, 0.08),
                peg(-0.08, -0.08),
                peg(0.08, -0.08),
            ],
            WIDTH_M,
        )
        .expect("rewrapped");
        let band = spec();
        let measure = |mask: &Mat, loop_: &ClosedLoop| {
            unexplained_stroke_m(mask, loop_, &camera, &pose, &band, &[]).expect("measured")
        };
        let moved = mask_of(&[&rewrapped], &camera, &pose);
        // The square leaves the new stretch above its top side (its
        // corners round the two new pegs, ~0.12 m of band) unexplained.
        let left_behind = measure(&moved, &square);
        assert!(left_behind > 0.08, "{left_behind}");
        assert!(measure(&moved, &rewrapped) < 2e-3);
        // A ring lying apart from the band (15 mm off) does not touch it.
        let apart = taut_loop(&[peg(0.0, 0.0)], WIDTH_M).expect("ring");
        let apart = ClosedLoop::counter_clockwise(
            apart
                .points_in_board
                .iter()
                .map(|p| Point2::new(p.x, p.y + 0.10 + 0.005 + 0.015))
                .collect(),
        );
        let beside = mask_of(&[&square, &apart], &camera, &pose);
        assert!(measure(&beside, &square) < 2e-3);
        // A wider ring lying across the band leaves it and rejoins it
        // 27 mm further on: a way the band might run.
        let across = taut_loop(&[(Point2::new(0.0, 0.087), 0.012)], WIDTH_M).expect("ring");
        let crossed = mask_of(&[&square, &across], &camera, &pose);
        assert!(measure(&crossed, &square) > 0.02);
        // A jaw's pad (25 × 12 mm) lying across the band touches it along
        // one stretch on either side: not a way it runs.
        let pad = ClosedLoop::counter_clockwise(vec![
            Point2::new(-0.006, 0.075),
            Point2::new(0.006, 0.075),
            Point2::new(0.006, 0.1),
            Point2::new(-0.006, 0.1),
        ]);
        let mut padded = mask_of(&[&square], &camera, &pose);
        let camera_from_board = pose.inverse();
        let corners: Vector<Point> = pad
            .points_in_board
            .iter()
            .filter_map(|p| drawing_pixel(&camera, &camera_from_board, *p, 0.01))
            .collect();
        let polygons: Vector<Vector<Point>> = std::iter::once(corners).collect();
        imgproc::fill_poly(
            &mut padded,
            &polygons,
            Scalar::all(255.0),
            imgproc::LINE_8,
            0,
            Point::new(0, 0),
        )
        .expect("pad");
        assert!(measure(&padded, &square) < 2e-3);
    }
}
