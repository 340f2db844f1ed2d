//! The band in one image: colour segmentation, the closed ring of band
//! pixels, and its centreline mapped onto the plane of the band's own height
//! above the board.

use geometry::{CameraModel, Pose};
use nalgebra::{Matrix2, Point2, Point3, Vector3};
use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::imgproc;
use opencv::prelude::*;
use rig::BandSpec;

use crate::hidden::{blank_hidden, HiddenDisc};
use crate::plausibility::{implausible_band, PegCheck};
use crate::point_grid::PointGrid;
use crate::ClosedLoop;

/// Spacing of the reported centreline, metres (the contract allows 5 mm).
pub(crate) const NODE_SPACING_M: f64 = 2e-3;
/// Gaps bridged when looking for the ring, in widths of the widest peg,
/// tried in turn: a peg's shadow first, then a tool's.
const BRIDGE_PEG_WIDTHS: [f64; 3] = [1.5, 4.0, 8.0];
/// A ring counts as the band when its mean width is within this share of
/// the band's width (plus two pixels) of it.
const RING_WIDTH_TOLERANCE: f64 = 0.6;
/// Smallest ring worth calling a band, as a share of the image's pixels.
const MIN_RING_AREA_SHARE: f64 = 1e-4;
/// How far along the inner outline the point nearest an outer one may
/// move from the last one's, metres.
const NEAREST_WINDOW_M: f64 = 0.03;

/// Failures of OpenCV calls (not of the band: those are [`BandOutcome::Lost`]).
#[derive(Debug, thiserror::Error)]
pub enum BandError {
    /// No colour model could be learned.
    #[error("no band colour learned: {reason}")]
    NoColour { reason: String },
    #[error("OpenCV {operation} failed: {message}")]
    OpenCv {
        operation: &'static str,
        message: String,
    },
}

pub(crate) fn opencv(operation: &'static str) -> impl FnOnce(opencv::Error) -> BandError {
    move |error| BandError::OpenCv {
        operation,
        message: error.message,
    }
}

/// The band's closed centreline with a 2×2 covariance per node (m²).
#[derive(Debug, Clone, PartialEq)]
pub struct BandEstimate {
    pub centreline: ClosedLoop,
    pub covariances: Vec<Matrix2<f64>>,
}

/// What one image says about the band.
#[derive(Debug, Clone, PartialEq)]
pub enum BandOutcome {
    Tracked(BandEstimate),
    /// No closed band could be measured; never a guessed contour.
    Lost {
        reason: String,
    },
}

/// Finds the band in a BGR image of the band camera, given the pose of the
/// board in that camera (`board_from_camera`), ignoring the `hidden` discs.
pub fn extract_band(
    image: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    hidden: &[HiddenDisc],
) -> Result<BandOutcome, BandError> {
    let mask = colour_mask(image, band)?;
    extract_from_mask(&mask, camera, board_from_camera, band, hidden)
}

/// [`extract_band`] from the image's band-colour mask ([`colour_mask`]).
pub(crate) fn extract_from_mask(
    colour: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    hidden: &[HiddenDisc],
) -> Result<BandOutcome, BandError> {
    let mut mask = colour.try_clone().map_err(opencv("clone"))?;
    blank_hidden(
        &mut mask,
        Point::new(0, 0),
        camera,
        board_from_camera,
        band.height_m,
        hidden,
    )?;
    let found = ring_in_mask(&mask, camera, board_from_camera, band, 0.0)?;
    if matches!(found, BandOutcome::Tracked(_)) {
        return Ok(found);
    }
    // Pegs (and tools) cut the ring where the band passes behind them. A
    // closing cannot mend a thin stroke's gap (the round kernel fits in
    // beside it), so the mask is dilated: both sides grow alike, the
    // centreline between the grown ring's outlines stays on the band, and
    // gaps up to the kernel's width join. It is only the start for following
    // the band's edges.
    let footprint_m = pixel_footprint_m(camera, board_from_camera, band.height_m);
    let widest_m = band
        .pegs
        .iter()
        .map(|peg| 2.0 * peg.radius_m)
        .fold(band.width_m, f64::max);
    let mut last = found;
    for widths in BRIDGE_PEG_WIDTHS {
        let kernel_px = ((widths * widest_m / footprint_m).ceil() as i32).clamp(3, 121) | 1;
        let bridged = morphology(&mask, imgproc::MORPH_DILATE, kernel_px)?;
        let grown_m = f64::from(kernel_px) * footprint_m;
        last = ring_in_mask(&bridged, camera, board_from_camera, band, grown_m)?;
        if matches!(last, BandOutcome::Tracked(_)) {
            break;
        }
    }
    Ok(last)
}

/// The band's ring in a mask of band pixels whose strokes a dilation grew
/// by `grown_m` across (0 for the mask as segmented).
fn ring_in_mask(
    mask: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    grown_m: f64,
) -> Result<BandOutcome, BandError> {
    let mut contours: Vector<Vector<Point>> = Vector::new();
    let mut hierarchy: Vector<opencv::core::Vec4i> = Vector::new();
    imgproc::find_contours_with_hierarchy(
        mask,
        &mut contours,
        &mut hierarchy,
        imgproc::RETR_CCOMP,
        imgproc::CHAIN_APPROX_NONE,
        Point::new(0, 0),
    )
    .map_err(opencv("findContours"))?;
    // The band is a ring: an outer outline with a hole (its largest).
    let mut rings: Vec<(f64, usize, usize)> = Vec::new();
    for (index, links) in hierarchy.iter().enumerate() {
        let (first_child, parent) = (links[2], links[3]);
        if parent >= 0 || first_child < 0 {
            continue;
        }
        let outer = contours.get(index).map_err(opencv("contour"))?;
        let area = imgproc::contour_area(&outer, false).map_err(opencv("contourArea"))?;
        let mut hole = first_child as usize;
        let mut hole_area = 0.0;
        let mut child = first_child;
        while child >= 0 {
            let inner = contours.get(child as usize).map_err(opencv("contour"))?;
            let inner_area = imgproc::contour_area(&inner, false).map_err(opencv("contourArea"))?;
            if inner_area > hole_area {
                hole_area = inner_area;
                hole = child as usize;
            }
            child = hierarchy.get(child as usize).map_err(opencv("hierarchy"))?[0];
        }
        rings.push((area, index, hole));
    }
    let image_pixels = f64::from(mask.rows() * mask.cols());
    rings.retain(|(area, _, _)| *area > MIN_RING_AREA_SHARE * image_pixels);
    rings.sort_by(|a, b| b.0.total_cmp(&a.0));
    let plane = |contour: Vector<Point>| -> Vec<Point2<f64>> {
        contour
            .iter()
            .filter_map(|p| {
                on_band_plane(
                    camera,
                    board_from_camera,
                    band.height_m,
                    Point2::new(f64::from(p.x), f64::from(p.y)),
                )
            })
            .collect()
    };
    let footprint_m = pixel_footprint_m(camera, board_from_camera, band.height_m);
    // The largest ring that can be the band: band-coloured clutter beside
    // the board may be larger.
    let mut first_refusal: Option<String> = None;
    for (_, outer_index, hole_index) in rings {
        let outer = ClosedLoop::counter_clockwise(plane(
            contours.get(outer_index).map_err(opencv("contour"))?,
        ));
        let inner = ClosedLoop::counter_clockwise(plane(
            contours.get(hole_index).map_err(opencv("contour"))?,
        ));
        if outer.len() < 8 || inner.len() < 8 {
            continue;
        }
        // A ring much wider or narrower than the band (an O-ring, a
        // tool's pad) is something else: its mean width is the area
        // between its outlines over their mean length (outlines on the
        // outermost and innermost pixels: a pixel narrower than the stroke).
        // A dilated mask's rings are as wide as the kernel made them: their
        // width is checked where the band's edges are followed.
        let ring_width_m = (outer.signed_area_m2() - inner.signed_area_m2())
            / (0.5 * (outer.length_m() + inner.length_m())).max(1e-9)
            + footprint_m;
        if grown_m == 0.0
            && (ring_width_m - band.width_m).abs()
                > RING_WIDTH_TOLERANCE * band.width_m + 2.0 * footprint_m
        {
            first_refusal.get_or_insert(format!(
                "the band-coloured ring is {:.1} mm wide; the band is {:.1} mm",
                1e3 * ring_width_m,
                1e3 * band.width_m
            ));
            continue;
        }
        let found = centreline_between(&outer, &inner, footprint_m);
        let refusal = match &found {
            // A ring bridged by dilation cuts the corners round pegs: only
            // the band's followed edges are checked against the pegs.
            BandOutcome::Tracked(estimate) => {
                implausible_band(&estimate.centreline, band, PegCheck::Around)
            }
            BandOutcome::Lost { reason } => Some(reason.clone()),
        };
        match refusal {
            None => return Ok(found),
            Some(reason) => {
                first_refusal.get_or_insert(reason);
            }
        }
    }
    Ok(BandOutcome::Lost {
        reason: first_refusal.unwrap_or_else(|| {
            "no closed ring of band colour in view (hidden, broken or out of the image)".into()
        }),
    })
}

/// Band-coloured pixels: the union of the rig's HSV ranges, closed by one
/// pixel to mend single-pixel gaps.
pub(crate) fn colour_mask(image: &Mat, band: &BandSpec) -> Result<Mat, BandError> {
    let mut hsv = Mat::default();
    imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0).map_err(opencv("cvtColor"))?;
    close_mask(&range_mask(&hsv, band)?)
}

/// The pixels of an HSV image inside any of the rig's band colour ranges.
pub(crate) fn range_mask(hsv: &Mat, band: &BandSpec) -> Result<Mat, BandError> {
    let mut mask = Mat::default();
    for range in &band.colour {
        let mut part = Mat::default();
        opencv::core::in_range(
            hsv,
            &Scalar::new(range.low[0], range.low[1], range.low[2], 0.0),
            &Scalar::new(range.high[0], range.high[1], range.high[2], 0.0),
            &mut part,
        )
        .map_err(opencv("inRange"))?;
        if mask.empty() {
            mask = part;
        } else {
            let mut union = Mat::default();
            opencv::core::bitwise_or(&mask, &part, &mut union, &opencv::core::no_array())
                .map_err(opencv("bitwise_or"))?;
            mask = union;
        }
    }
    Ok(mask)
}

/// A band mask with its pinholes (noise, glints) closed.
pub(crate) fn close_mask(mask: &Mat) -> Result<Mat, BandError> {
    morphology(mask, imgproc::MORPH_CLOSE, 3)
}

/// The mask dilated, or closed (dilated, then eroded), by a `size`-pixel
/// ellipse.
fn morphology(mask: &Mat, operation: i32, size: i32) -> Result<Mat, BandError> {
    let kernel = imgproc::get_structuring_element(
        imgproc::MORPH_ELLIPSE,
        opencv::core::Size::new(size, size),
        Point::new(-1, -1),
    )
    .map_err(opencv("getStructuringElement"))?;
    let mut closed = Mat::default();
    imgproc::morphology_ex(
        mask,
        &mut closed,
        operation,
        &kernel,
        Point::new(-1, -1),
        1,
        opencv::core::BORDER_CONSTANT,
        imgproc::morphology_default_border_value().map_err(opencv("border value"))?,
    )
    .map_err(opencv("morphologyEx"))?;
    Ok(closed)
}

/// The pixel, rounded for OpenCV's drawing, where the camera sees the point
/// `point` of the plane `z = height_m` (board frame).
pub(crate) fn drawing_pixel(
    camera: &CameraModel,
    camera_from_board: &Pose,
    point: Point2<f64>,
    height_m: f64,
) -> Option<Point> {
    let pixel = camera.project(&(camera_from_board * Point3::new(point.x, point.y, height_m)))?;
    Some(Point::new(pixel.x.round() as i32, pixel.y.round() as i32))
}

/// The point of the plane `z = height` (board frame) seen at `pixel`.
pub(crate) fn on_band_plane(
    camera: &CameraModel,
    board_from_camera: &Pose,
    height_m: f64,
    pixel: Point2<f64>,
) -> Option<Point2<f64>> {
    let normalised = camera.normalised_from_pixel(&pixel)?;
    let origin = board_from_camera.translation.vector;
    let direction = board_from_camera.rotation * Vector3::new(normalised.x, normalised.y, 1.0);
    if direction.z.abs() < 1e-9 {
        return None;
    }
    let t = (height_m - origin.z) / direction.z;
    (t > 0.0).then(|| {
        let point = Point3::from(origin + direction * t);
        Point2::new(point.x, point.y)
    })
}

/// Size of one image pixel on the band plane near the board's centre, metres.
pub(crate) fn pixel_footprint_m(
    camera: &CameraModel,
    board_from_camera: &Pose,
    height_m: f64,
) -> f64 {
    let centre = board_from_camera.inverse() * Point3::new(0.0, 0.0, height_m);
    let Some(pixel) = camera.project(&centre) else {
        return 1e-3;
    };
    let here = on_band_plane(camera, board_from_camera, height_m, pixel);
    let next = on_band_plane(
        camera,
        board_from_camera,
        height_m,
        pixel + nalgebra::Vector2::new(1.0, 0.0),
    );
    match (here, next) {
        (Some(a), Some(b)) => (b - a).norm(),
        _ => 1e-3,
    }
}

/// The centreline midway between the ring's outer and inner outlines: the
/// two outlines lie on the outermost and innermost band pixels, half a pixel
/// inside the true edges on either side, so the midpoints are unbiased.
fn centreline_between(outer: &ClosedLoop, inner: &ClosedLoop, footprint_m: f64) -> BandOutcome {
    let outer = outer.densified(footprint_m.max(0.2e-3));
    let inner_samples = inner.densified(footprint_m.max(0.2e-3));
    let inner_points = &inner_samples.points_in_board;
    let count = inner_points.len();
    let squared = |a: &Point2<f64>, b: &Point2<f64>| (a - b).norm_squared();
    // Both outlines run counter-clockwise side by side, so the nearest inner
    // point advances with the outer one: search a window round the last
    // (wide enough for the inner outline's arc round a peg it wraps while
    // the outer one turns a corner).
    let window = ((NEAREST_WINDOW_M / footprint_m.max(0.2e-3)).ceil() as usize)
        .max(16)
        .min(count / 2);
    let mut midpoints = Vec::with_capacity(outer.len());
    let mut last: Option<usize> = None;
    for point in &outer.points_in_board {
        let candidates: Box<dyn Iterator<Item = usize>> = match last {
            None => Box::new(0..count),
            Some(index) => {
                Box::new((0..=2 * window).map(move |k| (index + count + k - window) % count))
            }
        };
        let Some(nearest) = candidates.min_by(|&a, &b| {
            squared(&inner_points[a], point).total_cmp(&squared(&inner_points[b], point))
        }) else {
            continue;
        };
        last = Some(nearest);
        midpoints.push(Point2::from(
            (point.coords + inner_points[nearest].coords) * 0.5,
        ));
    }
    let raw = ClosedLoop::counter_clockwise(midpoints);
    let nodes = resample(&raw, NODE_SPACING_M);
    if nodes.len() < 3 {
        return BandOutcome::Lost {
            reason: "band ring too small to measure".into(),
        };
    }
    // Each node averages the raw midpoints within half a node spacing; its
    // uncertainty is their scatter over their count, floored by the pixel
    // quantisation of two edges (σ = footprint / √12 each, averaged).
    let floor = footprint_m * footprint_m / 24.0;
    let grid = PointGrid::new(&raw.points_in_board, NODE_SPACING_M);
    let covariances = nodes
        .points_in_board
        .iter()
        .map(|node| {
            let (mut near, mut sum_sq) = (0usize, 0.0);
            grid.for_each_within(node, NODE_SPACING_M, |distance| {
                near += 1;
                sum_sq += distance * distance;
            });
            let scatter = sum_sq / near.max(1) as f64;
            let variance = (scatter / near.max(1) as f64).max(floor);
            Matrix2::identity() * variance
        })
        .collect();
    BandOutcome::Tracked(BandEstimate {
        centreline: nodes,
        covariances,
    })
}

/// The loop resampled at equal arc-length steps of at most `spacing_m`.
pub(crate) fn resample(loop_: &ClosedLoop, spacing_m: f64) -> ClosedLoop {
    resample_with_arcs(loop_, spacing_m).0
}

/// [`resample`], with each new node's arc length along `loop_` (from its
/// first vertex): what a per-vertex quantity of `loop_` is read at.
pub(crate) fn resample_with_arcs(loop_: &ClosedLoop, spacing_m: f64) -> (ClosedLoop, Vec<f64>) {
    let length = loop_.length_m();
    let count = (length / spacing_m).ceil().max(3.0) as usize;
    let step = length / count as f64;
    let mut points = Vec::with_capacity(count);
    let mut arcs = Vec::with_capacity(count);
    let mut target = 0.0;
    let mut walked = 0.0;
    for (a, b) in loop_.segments() {
        let segment = (b - a).norm();
        while target <= walked + segment && points.len() < count {
            let t = if segment > 0.0 {
                (target - walked) / segment
            } else {
                0.0
            };
            points.push(a + (b - a) * t);
            arcs.push(target);
            target += step;
        }
        walked += segment;
    }
    let mut resampled = ClosedLoop {
        points_in_board: points,
    };
    // Made counter-clockwise as every loop is, its arcs turned with it.
    if resampled.signed_area_m2() < 0.0 {
        resampled.points_in_board.reverse();
        arcs.reverse();
    }
    (resampled, arcs)
}
