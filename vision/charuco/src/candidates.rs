//! The candidate search: dark convex quadrilaterals in a thresholded image.
//! It runs once per image, whatever the number of dictionaries — reading the
//! code of a candidate is cheap, finding candidates is not.

use nalgebra::Point2;
use opencv::core::{Mat, Point, Vector};
use opencv::imgproc;
use opencv::prelude::*;

use crate::CharucoError;

/// Two outlines are one when their perimeters differ by less than this factor
/// (the two edges of a marker's thresholded ring differ by a few per cent).
const MAX_DUPLICATE_PERIMETER_RATIO: f64 = 1.1;

/// OpenCV 4.6's default `minMarkerPerimeterRate`.
const OPENCV_MIN_PERIMETER_RATE: f64 = 0.03;

/// One thresholding of the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdPass {
    /// 1 for the full image, 2 for the image halved in each direction
    /// (a quarter of the pixels to trace; enough for large markers).
    pub downscale: u32,
    /// Adaptive-threshold window (odd), in pixels of the (scaled) image.
    pub window_px: i32,
    /// A pixel is dark when this many gray levels below its window's mean.
    pub offset: f64,
}

/// Tuning of the candidate search.
#[derive(Debug, Clone)]
pub struct CandidateParams {
    /// The thresholdings whose outlines are collected.
    pub passes: Vec<ThresholdPass>,
    /// Further thresholdings for a frame in which the first search left a
    /// target without a pose (small or low-contrast markers).
    pub rescue_passes: Vec<ThresholdPass>,
    /// Smallest marker perimeter considered, full-image px (a 5×5 marker
    /// needs about 2 px per cell to be read); lowered to OpenCV's 3 % of
    /// the larger image side in images under 1200 px.
    pub min_perimeter_px: f64,
    /// Polygon approximation tolerance as a share of the perimeter.
    pub polygon_accuracy: f64,
    /// Candidates closer than this to the image border are dropped, px.
    pub min_border_distance_px: f64,
    /// Gaussian kernel (odd, px) applied before thresholding; 0 for none.
    /// It removes noise specks (cheaper contours) but also closes the
    /// thin white gaps of small ChArUco markers, so it is off by default.
    pub presmooth_kernel_px: i32,
}

impl Default for CandidateParams {
    fn default() -> Self {
        CandidateParams {
            passes: vec![
                // A small window at full resolution keeps the thin white gap
                // around ChArUco markers.
                ThresholdPass {
                    downscale: 1,
                    window_px: 5,
                    offset: 10.0,
                },
                // A wide window (15 full-image px) closes the thresholded
                // rings of markers with wide, blurred borders (white-on-black
                // prints), whose 1-px edge lines break up under the small
                // one; such markers are large, so half resolution suffices.
                ThresholdPass {
                    downscale: 2,
                    window_px: 7,
                    offset: 10.0,
                },
            ],
            // OpenCV's smallest window and offset: it separates 12-px board
            // markers (720p, 1.7 m) from the chess squares they touch where
            // 5 px closes the gap of a third of them, but it traces every
            // noise speck, so it runs only when the first search left a
            // target unposed (30–50 % more time for such a frame).
            rescue_passes: vec![
                ThresholdPass {
                    downscale: 1,
                    window_px: 3,
                    offset: 7.0,
                },
                // OpenCV's middle window: it averages sensor noise that
                // breaks the small one's outlines of small markers.
                ThresholdPass {
                    downscale: 1,
                    window_px: 13,
                    offset: 7.0,
                },
            ],
            min_perimeter_px: 36.0,
            polygon_accuracy: 0.04,
            min_border_distance_px: 3.0,
            presmooth_kernel_px: 0,
        }
    }
}

/// A quadrilateral whose corners run clockwise on screen (image y down),
/// from an arbitrary first corner, whole-pixel accurate.
#[derive(Debug, Clone, PartialEq)]
pub struct Quad {
    pub corners: [Point2<f64>; 4],
}

impl Quad {
    /// Perimeter, px.
    pub fn perimeter(&self) -> f64 {
        (0..4)
            .map(|k| (self.corners[(k + 1) % 4] - self.corners[k]).norm())
            .sum()
    }

    /// Centroid of the corners.
    pub fn centre(&self) -> Point2<f64> {
        let sum = self
            .corners
            .iter()
            .fold(nalgebra::Vector2::zeros(), |sum, corner| {
                sum + corner.coords
            });
        Point2::from(sum / 4.0)
    }
}

/// Finds candidate quads in an 8-bit gray image with `params.passes`.
pub fn find_quads(gray: &Mat, params: &CandidateParams) -> Result<Vec<Quad>, CharucoError> {
    let mut quads = Vec::new();
    add_quads(gray, params, &params.passes, &mut quads)?;
    Ok(quads)
}

/// Adds the quads that `passes` outline in `gray` to `quads` (a quad
/// already there is kept once).
pub fn add_quads(
    gray: &Mat,
    params: &CandidateParams,
    passes: &[ThresholdPass],
    quads: &mut Vec<Quad>,
) -> Result<(), CharucoError> {
    let width = f64::from(gray.cols());
    let height = f64::from(gray.rows());
    let mut smoothed = Mat::default();
    let source = if params.presmooth_kernel_px > 1 {
        let kernel =
            opencv::core::Size::new(params.presmooth_kernel_px, params.presmooth_kernel_px);
        imgproc::gaussian_blur(
            gray,
            &mut smoothed,
            kernel,
            0.0,
            0.0,
            opencv::core::BORDER_DEFAULT,
        )
        .map_err(CharucoError::opencv("GaussianBlur"))?;
        &smoothed
    } else {
        gray
    };
    let mut halved = Mat::default();
    if passes.iter().any(|pass| pass.downscale == 2) {
        imgproc::resize(
            source,
            &mut halved,
            opencv::core::Size::new(gray.cols() / 2, gray.rows() / 2),
            0.0,
            0.0,
            imgproc::INTER_AREA,
        )
        .map_err(CharucoError::opencv("resize"))?;
    }
    for pass in passes {
        let (image, scale) = match pass.downscale {
            2 => (&halved, 2.0),
            _ => (source, 1.0),
        };
        collect_quads(image, *pass, scale, width, height, params, quads)?;
    }
    Ok(())
}

/// Thresholds `image` (the full image scaled down by `scale`) and adds the
/// quads it outlines, in full-image pixels.
fn collect_quads(
    image: &Mat,
    pass: ThresholdPass,
    scale: f64,
    width: f64,
    height: f64,
    params: &CandidateParams,
    quads: &mut Vec<Quad>,
) -> Result<(), CharucoError> {
    let max_perimeter_px = 4.0 * width.max(height);
    // OpenCV's floor (3 % of the larger image side) where it is lower: in a
    // 960×540 image a far board's markers are 9 px across.
    let min_perimeter_px = params
        .min_perimeter_px
        .min(OPENCV_MIN_PERIMETER_RATE * width.max(height));
    let mut thresholded = Mat::default();
    imgproc::adaptive_threshold(
        image,
        &mut thresholded,
        255.0,
        imgproc::ADAPTIVE_THRESH_MEAN_C,
        imgproc::THRESH_BINARY_INV,
        pass.window_px,
        pass.offset,
    )
    .map_err(CharucoError::opencv("adaptiveThreshold"))?;
    let mut contours: Vector<Vector<Point>> = Vector::new();
    imgproc::find_contours(
        &thresholded,
        &mut contours,
        imgproc::RETR_LIST,
        imgproc::CHAIN_APPROX_SIMPLE,
        Point::new(0, 0),
    )
    .map_err(CharucoError::opencv("findContours"))?;
    let mut polygon: Vector<Point> = Vector::new();
    for contour in contours.iter() {
        // With CHAIN_APPROX_SIMPLE a contour of n points spans at least n
        // pixels; a cheap pre-filter before measuring its length.
        if contour.len() < 4 {
            continue;
        }
        let length = scale
            * imgproc::arc_length(&contour, true).map_err(CharucoError::opencv("arcLength"))?;
        if length < min_perimeter_px || length > max_perimeter_px {
            continue;
        }
        imgproc::approx_poly_dp(
            &contour,
            &mut polygon,
            length / scale * params.polygon_accuracy,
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
            // Pixel centres: full-image pixel (2i + 0.5) is the centre of
            // half-image pixel i.
            *slot = Point2::new(
                scale * f64::from(point.x) + 0.5 * (scale - 1.0),
                scale * f64::from(point.y) + 0.5 * (scale - 1.0),
            );
        }
        if let Some(quad) = accept_quad(corners, width, height, params) {
            match duplicate_of(quads, &quad) {
                // The outer outline of a dark ring is the marker's edge;
                // the inner one (the hole) lies a threshold window inside.
                Some(index) if quads[index].perimeter() < quad.perimeter() => quads[index] = quad,
                Some(_) => {}
                None => quads.push(quad),
            }
        }
    }
    Ok(())
}

fn accept_quad(
    mut corners: [Point2<f64>; 4],
    width: f64,
    height: f64,
    params: &CandidateParams,
) -> Option<Quad> {
    let perimeter: f64 = (0..4)
        .map(|k| (corners[(k + 1) % 4] - corners[k]).norm())
        .sum();
    // Corners closer than 5 % of the perimeter make a sliver, not a marker.
    let min_side = 0.05 * perimeter;
    for a in 0..4 {
        for b in a + 1..4 {
            if (corners[a] - corners[b]).norm() < min_side {
                return None;
            }
        }
    }
    let margin = params.min_border_distance_px;
    if corners.iter().any(|c| {
        c.x < margin || c.y < margin || c.x > width - 1.0 - margin || c.y > height - 1.0 - margin
    }) {
        return None;
    }
    let first = corners[1] - corners[0];
    let second = corners[2] - corners[0];
    if first.x * second.y - first.y * second.x < 0.0 {
        corners.swap(1, 3);
    }
    Some(Quad { corners })
}

/// The same outline found again (by the other threshold window, or as the
/// hole inside a dark ring) is kept once: the index of its twin. Outlines of
/// clearly different size are different things even when their corners are
/// close — a ChArUco marker that nearly fills its square and the square's
/// outline around it.
fn duplicate_of(quads: &[Quad], quad: &Quad) -> Option<usize> {
    let tolerance = 0.04 * quad.perimeter();
    quads.iter().position(|other| {
        let ratio =
            other.perimeter().max(quad.perimeter()) / other.perimeter().min(quad.perimeter());
        ratio <= MAX_DUPLICATE_PERIMETER_RATIO
            && quad.corners.iter().all(|corner| {
                other
                    .corners
                    .iter()
                    .any(|other_corner| (corner - other_corner).norm() < tolerance)
            })
    })
}
