//! The band's colour as the tracker sees it, frame after frame: the rig's
//! HSV ranges, narrowed by a saturation floor where the board itself falls
//! in them (a salmon or pink board near the band's hue). The floor is split
//! off the board's own pixels when the band is first looked for, then
//! re-learned from every band found: the band's pixels along its centreline
//! against the board's pixels beside it, so changing light moves it too.

use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3, Vector2};
use opencv::core::{Mat, Point, Scalar, Vector, CV_8UC1};
use opencv::imgproc;
use opencv::prelude::*;
use rig::BandSpec;

use crate::extract::{close_mask, drawing_pixel, opencv, pixel_footprint_m, range_mask};
use crate::{BandError, ClosedLoop};

/// More than this share of the board area in the rig's band colour, and
/// the board itself is band-coloured: a floor must split it off.
const BOARD_IN_RANGE_SHARE: f64 = 0.2;
/// The band-coloured part above a split floor may cover at most this share
/// of the board area (a band is a thin loop).
const MAX_BAND_SHARE: f64 = 0.15;
/// Least gap between the mean saturations of the two sides of a split, and
/// between the band's and the board's saturations when re-learned.
const MIN_SATURATION_GAP: f64 = 30.0;
/// Share of a side's samples the floor leaves on the wrong side.
const TAIL_SHARE: f64 = 0.05;
/// How far beside the band's edge the board is sampled, in band widths.
const BOARD_SAMPLE_OFFSET_WIDTHS: f64 = 1.0;

/// The tracker's colour model of its band.
#[derive(Debug, Clone, Default)]
pub(crate) struct ColourModel {
    /// Pixels less saturated than this (OpenCV 0–255) are not the band.
    saturation_floor: Option<u8>,
}

/// One frame's colour images: its HSV, the pixels in the rig's ranges, and
/// the band mask from them.
pub(crate) struct ColourFrame {
    pub hsv: Mat,
    pub in_range: Mat,
    pub mask: Mat,
}

impl ColourModel {
    /// The band mask of `image` (BGR): the rig's ranges above the floor.
    /// With no floor yet, a board found band-coloured gets one split off
    /// its own pixels.
    pub(crate) fn frame(
        &mut self,
        image: &Mat,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
    ) -> Result<ColourFrame, BandError> {
        let mut hsv = Mat::default();
        imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0)
            .map_err(opencv("cvtColor"))?;
        let in_range = range_mask(&hsv, band)?;
        if self.saturation_floor.is_none() {
            self.saturation_floor = board_split(&hsv, &in_range, camera, board_from_camera, band)?;
        }
        let mask = match self.saturation_floor {
            Some(floor) => close_mask(&above_floor(&hsv, &in_range, floor)?)?,
            None => close_mask(&in_range)?,
        };
        Ok(ColourFrame {
            mask,
            hsv,
            in_range,
        })
    }

    /// Re-learns the floor from a band found in this frame: the band's
    /// pixels along `centreline` against the board's beside it. Kept when
    /// the board beside the band is not in the rig's colour (nothing to
    /// split) or the two do not separate.
    pub(crate) fn learn(
        &mut self,
        frame: &ColourFrame,
        centreline: &ClosedLoop,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
    ) -> Result<(), BandError> {
        let samples = Samples::new(&frame.hsv)?;
        let in_rig_range = frame.in_range.data_bytes().map_err(opencv("range mask"))?;
        let camera_from_board = board_from_camera.inverse();
        // A point's saturation, and whether the rig's ranges take it for band.
        let pixel_of = |point: Point2<f64>| {
            camera
                .project(&(camera_from_board * Point3::new(point.x, point.y, band.height_m)))
                .and_then(|pixel| samples.index_at(pixel))
                .map(|index| (samples.saturation(index), in_rig_range[index] != 0))
        };
        let offset = 0.5 * band.width_m
            + (BOARD_SAMPLE_OFFSET_WIDTHS * band.width_m)
                .max(3.0 * pixel_footprint_m(camera, board_from_camera, band.height_m));
        let nodes = &centreline.points_in_board;
        let n = nodes.len();
        let mut band_saturation = Vec::with_capacity(n);
        let mut beside = Vec::with_capacity(2 * n);
        for i in 0..n {
            let Some(tangent) = (nodes[(i + 1) % n] - nodes[(i + n - 1) % n]).try_normalize(1e-12)
            else {
                continue;
            };
            let normal = Vector2::new(-tangent.y, tangent.x);
            if let Some((saturation, _)) = pixel_of(nodes[i]) {
                band_saturation.push(saturation);
            }
            for side in [-1.0, 1.0] {
                if let Some(sample) = pixel_of(nodes[i] + normal * (side * offset)) {
                    beside.push(sample);
                }
            }
        }
        // Only the board pixels the rig's ranges take for band need a floor.
        let board_in_range: Vec<u8> = beside
            .iter()
            .filter(|(_, in_range)| *in_range)
            .map(|(saturation, _)| *saturation)
            .collect();
        if (board_in_range.len() as f64) < 0.1 * beside.len() as f64 {
            return Ok(());
        }
        let (Some(band_low), Some(board_high)) = (
            quantile(&band_saturation, TAIL_SHARE),
            quantile(&board_in_range, 1.0 - TAIL_SHARE),
        ) else {
            return Ok(());
        };
        if f64::from(band_low) - f64::from(board_high) >= MIN_SATURATION_GAP {
            self.saturation_floor = Some(((u16::from(band_low) + u16::from(board_high)) / 2) as u8);
        }
        Ok(())
    }
}

/// A floor splitting the band off a board whose own pixels are in the rig's
/// band colour (Otsu on the saturation of the board area's in-range
/// pixels), or `None` when the board is not band-coloured or no split
/// leaves a band-sized part clearly more saturated than the rest.
fn board_split(
    hsv: &Mat,
    in_range: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
) -> Result<Option<u8>, BandError> {
    // Most frames: far fewer band-coloured pixels in the whole image than
    // the board area would hold, nothing to split (no per-pixel pass).
    let outline = board_area_outline(camera, board_from_camera, band);
    let in_range_pixels = opencv::core::count_non_zero(in_range).map_err(opencv("countNonZero"))?;
    if outline.len() < 4
        || f64::from(in_range_pixels) < BOARD_IN_RANGE_SHARE * polygon_area(&outline)
    {
        return Ok(None);
    }
    let board = board_area_mask(hsv, &outline)?;
    let board_pixels = opencv::core::count_non_zero(&board).map_err(opencv("countNonZero"))?;
    if board_pixels == 0 {
        return Ok(None);
    }
    let samples = Samples::new(hsv)?;
    let area = board.data_bytes().map_err(opencv("board mask"))?;
    let range = in_range.data_bytes().map_err(opencv("range mask"))?;
    let mut histogram = [0u64; 256];
    for (index, (&inside, &coloured)) in area.iter().zip(range).enumerate() {
        if inside != 0 && coloured != 0 {
            histogram[usize::from(samples.saturation(index))] += 1;
        }
    }
    let in_range_count: u64 = histogram.iter().sum();
    if (in_range_count as f64) < BOARD_IN_RANGE_SHARE * f64::from(board_pixels) {
        return Ok(None);
    }
    let Some((floor, low_mean, high_mean, high_count)) = otsu(&histogram) else {
        return Ok(None);
    };
    let band_sized = (high_count as f64) <= MAX_BAND_SHARE * f64::from(board_pixels);
    Ok((band_sized && high_mean - low_mean >= MIN_SATURATION_GAP).then_some(floor))
}

/// Otsu's threshold of a histogram: the floor (first bin of the upper
/// class), both classes' means and the upper class's count.
fn otsu(histogram: &[u64; 256]) -> Option<(u8, f64, f64, u64)> {
    let total: u64 = histogram.iter().sum();
    let weighted: f64 = histogram
        .iter()
        .enumerate()
        .map(|(value, &count)| value as f64 * count as f64)
        .sum();
    let (mut below, mut below_weighted) = (0u64, 0.0);
    let mut best: Option<(f64, u8, f64, f64, u64)> = None;
    for floor in 1..256usize {
        below += histogram[floor - 1];
        below_weighted += (floor - 1) as f64 * histogram[floor - 1] as f64;
        let above = total - below;
        if below == 0 || above == 0 {
            continue;
        }
        let low_mean = below_weighted / below as f64;
        let high_mean = (weighted - below_weighted) / above as f64;
        let between = below as f64 * above as f64 * (high_mean - low_mean).powi(2);
        if best.is_none_or(|(kept, ..)| between > kept) {
            best = Some((between, floor as u8, low_mean, high_mean, above));
        }
    }
    best.map(|(_, floor, low, high, count)| (floor, low, high, count))
}

/// The in-range mask without the pixels less saturated than `floor`.
fn above_floor(hsv: &Mat, in_range: &Mat, floor: u8) -> Result<Mat, BandError> {
    let mut saturated = Mat::default();
    opencv::core::in_range(
        hsv,
        &Scalar::new(0.0, f64::from(floor), 0.0, 0.0),
        &Scalar::new(255.0, 255.0, 255.0, 0.0),
        &mut saturated,
    )
    .map_err(opencv("inRange"))?;
    let mut mask = Mat::default();
    opencv::core::bitwise_and(in_range, &saturated, &mut mask, &opencv::core::no_array())
        .map_err(opencv("bitwise_and"))?;
    Ok(mask)
}

/// The image of the rig's board area (the rectangle its markers and pegs
/// span): its corners' pixels, those the camera sees.
fn board_area_outline(
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
) -> Vector<Point> {
    let (low, high) = (band.board_area.min_in_board, band.board_area.max_in_board);
    let camera_from_board = board_from_camera.inverse();
    [
        (low.x, low.y),
        (high.x, low.y),
        (high.x, high.y),
        (low.x, high.y),
    ]
    .iter()
    .filter_map(|&(x, y)| drawing_pixel(camera, &camera_from_board, Point2::new(x, y), 0.0))
    .collect()
}

/// The area of a polygon, pixels² (shoelace).
fn polygon_area(outline: &Vector<Point>) -> f64 {
    let corners: Vec<Point> = outline.iter().collect();
    let n = corners.len();
    0.5 * (0..n)
        .map(|i| {
            let (a, b) = (corners[i], corners[(i + 1) % n]);
            f64::from(a.x) * f64::from(b.y) - f64::from(b.x) * f64::from(a.y)
        })
        .sum::<f64>()
        .abs()
}

/// `outline` filled, in an image the size of `like`.
fn board_area_mask(like: &Mat, outline: &Vector<Point>) -> Result<Mat, BandError> {
    let mut mask =
        Mat::new_rows_cols_with_default(like.rows(), like.cols(), CV_8UC1, Scalar::all(0.0))
            .map_err(opencv("board mask"))?;
    let polygons: Vector<Vector<Point>> = std::iter::once(outline.clone()).collect();
    imgproc::fill_poly(
        &mut mask,
        &polygons,
        Scalar::all(255.0),
        imgproc::LINE_8,
        0,
        Point::new(0, 0),
    )
    .map_err(opencv("fillPoly"))?;
    Ok(mask)
}

/// Pixel lookups in an HSV image.
struct Samples<'a> {
    bytes: &'a [u8],
    width: usize,
    height: usize,
}

impl<'a> Samples<'a> {
    fn new(hsv: &'a Mat) -> Result<Samples<'a>, BandError> {
        Ok(Samples {
            bytes: hsv.data_bytes().map_err(opencv("HSV data"))?,
            width: hsv.cols().max(0) as usize,
            height: hsv.rows().max(0) as usize,
        })
    }

    fn saturation(&self, index: usize) -> u8 {
        self.bytes[3 * index + 1]
    }

    /// The pixel index (row-major) nearest `pixel`, inside the image.
    fn index_at(&self, pixel: Point2<f64>) -> Option<usize> {
        let (u, v) = (pixel.x.round(), pixel.y.round());
        if u < 0.0 || v < 0.0 || u >= self.width as f64 || v >= self.height as f64 {
            return None;
        }
        Some(v as usize * self.width + u as usize)
    }
}

/// The `share` quantile of `values`, `None` when empty.
fn quantile(values: &[u8], share: f64) -> Option<u8> {
    let mut sorted = values.to_vec();
    sorted.sort_unstable();
    let last = sorted.len().checked_sub(1)?;
    Some(sorted[((last as f64) * share).round() as usize])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_splits_a_board_peak_from_a_band_peak() {
        let mut histogram = [0u64; 256];
        histogram[135..145]
            .iter_mut()
            .for_each(|count| *count = 1000);
        histogram[220..235].iter_mut().for_each(|count| *count = 60);
        let (floor, low, high, count) = otsu(&histogram).unwrap();
        assert!((145..=220).contains(&floor), "{floor}");
        assert!((low - 139.5).abs() < 1.0 && (high - 227.0).abs() < 1.0);
        assert_eq!(count, 900);
    }

    #[test]
    fn quantiles_of_a_few_values() {
        assert_eq!(quantile(&[5, 1, 9, 3], 0.0), Some(1));
        assert_eq!(quantile(&[5, 1, 9, 3], 1.0), Some(9));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
