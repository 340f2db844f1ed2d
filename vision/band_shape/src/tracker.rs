//! The band over time: the last loop is the shape prior. Each node looks
//! across the band along its normal for the band's two edges; nodes that
//! find them move to the edges' midpoint, nodes hidden by a tool or a
//! gripper follow their visible neighbours with an uncertainty that grows
//! with the gap. Too much hidden, and the band is reported lost.

use geometry::{CameraModel, Pose};
use nalgebra::{Matrix2, Point2, Point3, Vector2};
use opencv::core::Mat;
use opencv::prelude::*;
use rig::BandSpec;

use crate::extract::{
    colour_mask, extract_band, opencv, pixel_footprint_m, resample, NODE_SPACING_M,
};
use crate::{BandError, BandEstimate, BandOutcome, ClosedLoop};

/// How far a node looks across the band for its edges, metres: the band
/// moves less than this between frames.
const SEARCH_RADIUS_M: f64 = 8e-3;
/// The wider search after the ring is found afresh, and how many rounds.
const FIND_SEARCH_RADIUS_M: f64 = 16e-3;
const FIND_FOLLOW_ROUNDS: usize = 3;
/// A stroke counts as the band when its width is within this factor of the
/// band's width (tools and reflections are narrower or wider).
const WIDTH_TOLERANCE: f64 = 0.6;
/// More hidden than this share, and the band is lost rather than guessed.
const MAX_HIDDEN_SHARE: f64 = 0.3;
/// A hidden node's standard deviation grows by this share of its distance
/// to the nearest measured node.
const HIDDEN_SIGMA_PER_METRE: f64 = 0.25;

/// Follows one band from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct BandTracker {
    prior: Option<ClosedLoop>,
}

impl BandTracker {
    /// The band in this frame, from the last loop when there is one.
    pub fn update(
        &mut self,
        image: &Mat,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
    ) -> Result<BandOutcome, BandError> {
        let outcome = match &self.prior {
            Some(prior) => match follow(
                prior,
                image,
                camera,
                board_from_camera,
                band,
                SEARCH_RADIUS_M,
            )? {
                tracked @ BandOutcome::Tracked(_) => tracked,
                // The band may have jumped: look for the whole ring.
                lost => match self.find(image, camera, board_from_camera, band)? {
                    tracked @ BandOutcome::Tracked(_) => tracked,
                    BandOutcome::Lost { .. } => lost,
                },
            },
            None => self.find(image, camera, board_from_camera, band)?,
        };
        self.prior = match &outcome {
            BandOutcome::Tracked(estimate) => Some(estimate.centreline.clone()),
            BandOutcome::Lost { .. } => None,
        };
        Ok(outcome)
    }
}

impl BandTracker {
    /// The whole ring found afresh, then its edges followed once: the ring's
    /// centreline bridges the gaps pegs and tools cut, following measures
    /// the visible stretches and gives the hidden ones their uncertainty.
    fn find(
        &self,
        image: &Mat,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
    ) -> Result<BandOutcome, BandError> {
        let mut found = match extract_band(image, camera, board_from_camera, band)? {
            BandOutcome::Tracked(found) => found,
            lost => return Ok(lost),
        };
        keep_off_pegs(&mut found.centreline.points_in_board, band);
        // Stretches bridged across a tool or a peg may lie well off the band:
        // follow with a wider search, a few times, as they settle.
        for _ in 0..FIND_FOLLOW_ROUNDS {
            match follow(
                &found.centreline,
                image,
                camera,
                board_from_camera,
                band,
                FIND_SEARCH_RADIUS_M,
            )? {
                BandOutcome::Tracked(better) => found = better,
                BandOutcome::Lost { .. } => break,
            }
        }
        Ok(BandOutcome::Tracked(found))
    }
}

fn follow(
    prior: &ClosedLoop,
    image: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    search_radius_m: f64,
) -> Result<BandOutcome, BandError> {
    let mask = colour_mask(image, band)?;
    let pixels = mask.data_bytes().map_err(opencv("mask data"))?;
    let (width, height) = (mask.cols(), mask.rows());
    let camera_from_board = board_from_camera.inverse();
    let is_band = |point: &Point2<f64>| -> Option<bool> {
        let pixel =
            camera.project(&(camera_from_board * Point3::new(point.x, point.y, band.height_m)))?;
        let (u, v) = (pixel.x.round(), pixel.y.round());
        if u < 0.0 || v < 0.0 || u >= f64::from(width) || v >= f64::from(height) {
            return None;
        }
        Some(pixels[v as usize * width as usize + u as usize] != 0)
    };
    let footprint_m = pixel_footprint_m(camera, board_from_camera, band.height_m);
    let step = (0.5 * footprint_m).max(0.1e-3);
    let nodes = &prior.points_in_board;
    let n = nodes.len();
    let mut measured: Vec<Option<Point2<f64>>> = Vec::with_capacity(n);
    for i in 0..n {
        let tangent = nodes[(i + 1) % n] - nodes[(i + n - 1) % n];
        let Some(tangent) = tangent.try_normalize(1e-12) else {
            measured.push(None);
            continue;
        };
        let normal = Vector2::new(-tangent.y, tangent.x);
        measured.push(edges_midpoint(
            nodes[i],
            normal,
            step,
            search_radius_m,
            band.width_m,
            &is_band,
        ));
    }
    let visible = measured.iter().filter(|m| m.is_some()).count();
    let hidden_share = 1.0 - visible as f64 / n.max(1) as f64;
    if visible < 3 || hidden_share > MAX_HIDDEN_SHARE {
        return Ok(BandOutcome::Lost {
            reason: format!(
                "{:.0} % of the band hidden or out of view",
                100.0 * hidden_share
            ),
        });
    }
    // Hidden nodes follow the displacement of their nearest measured
    // neighbours, interpolated along the loop.
    let mut points = Vec::with_capacity(n);
    let mut gaps = Vec::with_capacity(n);
    for i in 0..n {
        if let Some(point) = measured[i] {
            points.push(point);
            gaps.push(0.0);
            continue;
        }
        let (back, back_distance) = nearest_measured(&measured, nodes, i, n - 1);
        let (ahead, ahead_distance) = nearest_measured(&measured, nodes, i, 1);
        let displacement = |j: usize| measured[j].map_or(Vector2::zeros(), |m| m - nodes[j]);
        let total = back_distance + ahead_distance;
        let weight = if total > 0.0 {
            back_distance / total
        } else {
            0.5
        };
        points.push(nodes[i] + displacement(back) * (1.0 - weight) + displacement(ahead) * weight);
        gaps.push(back_distance.min(ahead_distance));
    }
    keep_off_pegs(&mut points, band);
    let raw = ClosedLoop::counter_clockwise(points.clone());
    let flipped = raw.points_in_board != points;
    if flipped {
        gaps.reverse();
    }
    let centreline = resample(&raw, NODE_SPACING_M);
    // Two edges each quantised to a pixel: σ² = footprint² / 24 per node.
    let floor = footprint_m * footprint_m / 24.0;
    let covariances = centreline
        .points_in_board
        .iter()
        .map(|node| {
            let (_, arc) = raw.distance_and_arc(node);
            let gap = gap_at(&raw, &gaps, arc);
            let sigma = floor.sqrt() + HIDDEN_SIGMA_PER_METRE * gap;
            Matrix2::identity() * sigma * sigma
        })
        .collect();
    Ok(BandOutcome::Tracked(BandEstimate {
        centreline,
        covariances,
    }))
}

/// The band cannot pass through a peg: where a hidden stretch was bridged
/// across a peg's corner, it wraps the peg instead.
fn keep_off_pegs(points: &mut [Point2<f64>], band: &BandSpec) {
    for point in points.iter_mut() {
        for peg in &band.pegs {
            let reach = peg.radius_m + 0.5 * band.width_m;
            let offset = *point - peg.centre_in_board;
            let distance = offset.norm();
            if distance < reach && distance > 1e-9 {
                *point = peg.centre_in_board + offset * (reach / distance);
            }
        }
    }
}

/// The midpoint of the band's two edges crossing the line `origin + s·normal`
/// (|s| ≤ search radius), when a stroke of about the band's width is found
/// there.
fn edges_midpoint(
    origin: Point2<f64>,
    normal: Vector2<f64>,
    step: f64,
    search_radius_m: f64,
    band_width_m: f64,
    is_band: &dyn Fn(&Point2<f64>) -> Option<bool>,
) -> Option<Point2<f64>> {
    let steps = (search_radius_m / step).ceil() as i64;
    let samples: Vec<Option<bool>> = (-steps..=steps)
        .map(|k| is_band(&(origin + normal * (k as f64 * step))))
        .collect();
    // Runs of band samples; take the one nearest the prior position.
    let mut best: Option<(f64, f64)> = None;
    let mut k = 0usize;
    while k < samples.len() {
        if samples[k] != Some(true) {
            k += 1;
            continue;
        }
        let start = k;
        while k < samples.len() && samples[k] == Some(true) {
            k += 1;
        }
        // A run touching the search window or the image edge is not measured.
        if start == 0 || k == samples.len() || samples[start - 1].is_none() || samples[k].is_none()
        {
            continue;
        }
        // Edges half a step outside the first and last band samples.
        let first = (start as i64 - steps) as f64 * step - 0.5 * step;
        let last = ((k - 1) as i64 - steps) as f64 * step + 0.5 * step;
        let run_width = last - first;
        if (run_width - band_width_m).abs() > WIDTH_TOLERANCE * band_width_m + 2.0 * step {
            continue;
        }
        let centre = 0.5 * (first + last);
        if best.is_none_or(|(kept, _)| centre.abs() < kept.abs()) {
            best = Some((centre, run_width));
        }
    }
    best.map(|(centre, _)| origin + normal * centre)
}

/// The nearest measured node from `i` going round by `direction` (1 ahead,
/// n − 1 back), and its distance along the prior loop.
fn nearest_measured(
    measured: &[Option<Point2<f64>>],
    nodes: &[Point2<f64>],
    i: usize,
    direction: usize,
) -> (usize, f64) {
    let n = nodes.len();
    let mut j = i;
    let mut distance = 0.0;
    for _ in 0..n {
        let next = (j + direction) % n;
        distance += (nodes[next] - nodes[j]).norm();
        j = next;
        if measured[j].is_some() {
            return (j, distance);
        }
    }
    (i, 0.0)
}

/// The gap (distance to the nearest measured node) at arc length `arc` of
/// `raw`, whose vertex `k` has gap `gaps[k]`.
fn gap_at(raw: &ClosedLoop, gaps: &[f64], arc: f64) -> f64 {
    let mut walked = 0.0;
    for (k, (a, b)) in raw.segments().enumerate() {
        let length = (b - a).norm();
        if arc <= walked + length {
            let t = if length > 0.0 {
                (arc - walked) / length
            } else {
                0.0
            };
            return gaps[k] * (1.0 - t) + gaps[(k + 1) % gaps.len()] * t;
        }
        walked += length;
    }
    gaps.last().copied().unwrap_or(0.0)
}
