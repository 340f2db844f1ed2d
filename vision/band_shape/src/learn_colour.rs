//! The band's colour model learned from one frame with the board empty of
//! tools: the board, its markers and the pegs are white, black and gray, so
//! the saturated pixels round the pegs are the band. Their hue peak, widened
//! to its spread, becomes the rig's `color_hsv`.

use geometry::{CameraModel, Pose};
use nalgebra::{Point2, Point3};
use opencv::core::{Mat, Vec3b};
use opencv::imgproc;
use opencv::prelude::*;
use rig::{BandSpec, HsvRange};

use crate::extract::{opencv, pixel_footprint_m};
use crate::BandError;

/// Below this saturation (OpenCV 0–255) a pixel is the board, a marker or
/// a peg, whatever its hue.
const MIN_SATURATION: u8 = 80;
/// Below this value a pixel is too dark for its hue to mean anything.
const MIN_VALUE: u8 = 40;
/// How far round the pegs the band is looked for, metres.
const SEARCH_MARGIN_M: f64 = 0.05;
/// Half-width of the learned hue range, in hue standard deviations, and
/// its floor in OpenCV hue steps (2° each).
const HUE_SIGMAS: f64 = 4.0;
const MIN_HUE_HALF_WIDTH: f64 = 6.0;
/// Share of the band's expected pixels that must be found.
const MIN_FOUND_SHARE: f64 = 0.2;
/// Saturation and value floors keep this share of the band's pixels in the
/// learning frame...
const FLOOR_PERCENTILE: f64 = 0.02;
/// ...lowered to these shares of it, for darker frames.
const SATURATION_KEPT: f64 = 0.8;
const VALUE_KEPT: f64 = 0.5;

/// The HSV ranges of the band in `image` (BGR) of an empty board; an error
/// when too few band-coloured pixels are seen for the band's size.
pub fn learn_band_colour(
    image: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
) -> Result<Vec<HsvRange>, BandError> {
    let mut hsv = Mat::default();
    imgproc::cvt_color(image, &mut hsv, imgproc::COLOR_BGR2HSV, 0).map_err(opencv("cvtColor"))?;
    let (low, high) = search_box(band);
    let camera_from_board = board_from_camera.inverse();
    let corners = [
        Point2::new(low.x, low.y),
        Point2::new(high.x, low.y),
        Point2::new(high.x, high.y),
        Point2::new(low.x, high.y),
    ];
    // The search box's pixel bounds (the band plane is seen whole).
    let pixels: Vec<Point2<f64>> = corners
        .iter()
        .filter_map(|c| camera.project(&(camera_from_board * Point3::new(c.x, c.y, band.height_m))))
        .collect();
    if pixels.len() < 4 {
        return Err(BandError::NoColour {
            reason: "the board's peg area is not in front of the camera".into(),
        });
    }
    let clamp = |v: f64, limit: i32| (v.max(0.0) as i32).min(limit - 1);
    let (u0, u1) = (
        clamp(
            pixels.iter().map(|p| p.x).fold(f64::INFINITY, f64::min),
            hsv.cols(),
        ),
        clamp(pixels.iter().map(|p| p.x).fold(0.0, f64::max), hsv.cols()),
    );
    let (v0, v1) = (
        clamp(
            pixels.iter().map(|p| p.y).fold(f64::INFINITY, f64::min),
            hsv.rows(),
        ),
        clamp(pixels.iter().map(|p| p.y).fold(0.0, f64::max), hsv.rows()),
    );
    let mut samples: Vec<[u8; 3]> = Vec::new();
    for v in v0..=v1 {
        for u in u0..=u1 {
            let pixel = hsv.at_2d::<Vec3b>(v, u).map_err(opencv("at_2d"))?;
            if pixel[1] >= MIN_SATURATION && pixel[2] >= MIN_VALUE {
                samples.push([pixel[0], pixel[1], pixel[2]]);
            }
        }
    }
    let footprint = pixel_footprint_m(camera, board_from_camera, band.height_m);
    let expected = band_length_m(band) * band.width_m / (footprint * footprint);
    if (samples.len() as f64) < MIN_FOUND_SHARE * expected {
        return Err(BandError::NoColour {
            reason: format!(
                "only {} saturated pixels round the pegs, about {expected:.0} expected for the band",
                samples.len()
            ),
        });
    }
    Ok(ranges_of(&samples))
}

/// The band's length when it is round its target shape, else the shortest
/// band worth tracking.
fn band_length_m(band: &BandSpec) -> f64 {
    const SHORTEST_BAND_M: f64 = 0.1;
    band.target
        .as_ref()
        .and_then(|target| {
            let circles: Vec<_> = target
                .iter()
                .map(|&index| (band.pegs[index].centre_in_board, band.pegs[index].radius_m))
                .collect();
            crate::TautLoop::around(&circles, band.width_m).ok()
        })
        .map_or(SHORTEST_BAND_M, |taut| taut.length_m().max(SHORTEST_BAND_M))
}

/// The board-plane box round every peg.
fn search_box(band: &BandSpec) -> (Point2<f64>, Point2<f64>) {
    let mut low = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut high = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    for peg in &band.pegs {
        low = low.inf(&peg.centre_in_board);
        high = high.sup(&peg.centre_in_board);
    }
    let margin = nalgebra::Vector2::new(SEARCH_MARGIN_M, SEARCH_MARGIN_M);
    (low - margin, high + margin)
}

/// HSV ranges round the dominant hue of `samples` (hue is circular: a red
/// band straddles 0/180 and gives two ranges).
fn ranges_of(samples: &[[u8; 3]]) -> Vec<HsvRange> {
    let mut histogram = [0usize; 180];
    for sample in samples {
        histogram[usize::from(sample[0]).min(179)] += 1;
    }
    let peak = (0..180).max_by_key(|&h| histogram[h]).unwrap_or(0);
    // Hue offsets from the peak, circular, of the samples near it.
    let offsets: Vec<(f64, &[u8; 3])> = samples
        .iter()
        .map(|s| {
            let mut offset = f64::from(s[0]) - peak as f64;
            if offset > 90.0 {
                offset -= 180.0;
            } else if offset < -90.0 {
                offset += 180.0;
            }
            (offset, s)
        })
        .filter(|(offset, _)| offset.abs() <= 20.0)
        .collect();
    let count = offsets.len().max(1) as f64;
    let mean = offsets.iter().map(|(o, _)| o).sum::<f64>() / count;
    let sigma = (offsets.iter().map(|(o, _)| (o - mean).powi(2)).sum::<f64>() / count).sqrt();
    let half = (HUE_SIGMAS * sigma).max(MIN_HUE_HALF_WIDTH);
    let centre = peak as f64 + mean;
    let floor = |channel: usize| -> f64 {
        let mut values: Vec<u8> = offsets.iter().map(|(_, s)| s[channel]).collect();
        values.sort_unstable();
        let index = ((values.len() as f64) * FLOOR_PERCENTILE) as usize;
        f64::from(values.get(index).copied().unwrap_or(0))
    };
    // Lighting changes from frame to frame dim the band; its saturation
    // changes less.
    let (saturation, value) = (
        (SATURATION_KEPT * floor(1)).max(f64::from(MIN_SATURATION)),
        (VALUE_KEPT * floor(2)).max(f64::from(MIN_VALUE)),
    );
    let (low_hue, high_hue) = (centre - half, centre + half);
    let range = |low: f64, high: f64| HsvRange {
        low: [low.max(0.0).floor(), saturation, value],
        high: [high.min(180.0).ceil(), 255.0, 255.0],
    };
    if low_hue < 0.0 {
        vec![range(0.0, high_hue), range(180.0 + low_hue, 180.0)]
    } else if high_hue > 180.0 {
        vec![range(low_hue, 180.0), range(0.0, high_hue - 180.0)]
    } else {
        vec![range(low_hue, high_hue)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_red_band_straddling_hue_zero_gives_two_ranges() {
        let samples: Vec<[u8; 3]> = (0..200)
            .map(|k| [if k % 2 == 0 { 178 } else { 2 }, 200, 180])
            .collect();
        let ranges = ranges_of(&samples);
        assert_eq!(ranges.len(), 2, "{ranges:?}");
        assert!(ranges.iter().any(|r| r.low[0] == 0.0));
        assert!(ranges.iter().any(|r| r.high[0] == 180.0));
    }

    #[test]
    fn a_green_band_gives_one_range_round_its_hue() {
        let samples: Vec<[u8; 3]> = (0..200).map(|k| [60 + (k % 3) as u8, 150, 120]).collect();
        let ranges = ranges_of(&samples);
        assert_eq!(ranges.len(), 1);
        assert!(ranges[0].low[0] <= 60.0 && ranges[0].high[0] >= 62.0);
        assert!(ranges[0].low[1] >= 80.0);
    }
}
