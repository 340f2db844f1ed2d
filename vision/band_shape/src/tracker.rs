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

use crate::colour_model::ColourModel;
use crate::extract::{
    extract_from_mask, opencv, pixel_footprint_m, resample_with_arcs, NODE_SPACING_M,
};
use crate::hidden::HiddenDisc;
use crate::plausibility::{implausible_band, PegCheck};
use crate::taut_bridge::{taut_bridge, Ends, Obstacle};
use crate::unexplained::unexplained_stroke_m;
use crate::{BandError, BandEstimate, BandOutcome, ClosedLoop};

/// How far a node looks across the band for its edges, metres: the band
/// moves less than this between frames.
const SEARCH_RADIUS_M: f64 = 8e-3;
/// The wider search after the ring is found afresh, and how many rounds.
const FIND_SEARCH_RADIUS_M: f64 = 16e-3;
const FIND_FOLLOW_ROUNDS: usize = 3;
/// Fewest measured nodes in a row between hidden stretches that count.
const MIN_ISLAND_NODES: usize = 3;
/// A found ring whose followed edges move it less than this everywhere has
/// settled, metres.
const SETTLED_M: f64 = 0.1e-3;
/// A stroke counts as the band when its width is within this factor of the
/// band's width (tools and reflections are narrower or wider).
const WIDTH_TOLERANCE: f64 = 0.6;
/// How far inside a peg's reach a measured centreline point may lie before it
/// is rejected (a band wrapping a peg lies exactly at the reach).
const PEG_CONTACT_TOLERANCE_M: f64 = 0.5e-3;
/// More hidden than this share, and the band is lost rather than guessed.
const MAX_HIDDEN_SHARE: f64 = 0.3;
/// A hidden node's standard deviation grows by this share of its distance
/// to the nearest measured node.
const HIDDEN_SIGMA_PER_METRE: f64 = 0.25;
/// How far off a straight line a visible node may lie and still belong to
/// the straight run a pulled apex's heading is taken from, metres (and a
/// pixel's footprint where that is more; a run round a peg is off its
/// chord by more than a millimetre over five nodes).
const STRAIGHT_RUN_TOLERANCE_M: f64 = 0.3e-3;
/// Longest band-coloured stroke touching a loop outside it that the loop
/// may leave unexplained, as metres of band (slivers where the loop is a
/// little off, a frayed edge; a stretch the band moved to is longer).
const MAX_UNEXPLAINED_M: f64 = 10e-3;
/// Fewest visible nodes (2 mm apart) of a straight run that can pin a
/// hidden apex.
const APEX_RUN_NODES: usize = 5;

/// Follows one band from frame to frame.
#[derive(Debug, Clone, Default)]
pub struct BandTracker {
    prior: Option<ClosedLoop>,
    colour: ColourModel,
}

impl BandTracker {
    /// The band in this frame, from the last loop when there is one;
    /// nothing inside the `hidden` discs is measured.
    pub fn update(
        &mut self,
        image: &Mat,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
        hidden: &[HiddenDisc],
    ) -> Result<BandOutcome, BandError> {
        // One colour mask a frame, for following and finding alike.
        let colour = self.colour.frame(image, camera, board_from_camera, band)?;
        let mask = &colour.mask;
        let outcome = match &self.prior {
            Some(prior) => {
                let followed = plausible(
                    follow(
                        prior,
                        mask,
                        camera,
                        board_from_camera,
                        band,
                        hidden,
                        SEARCH_RADIUS_M,
                    )?,
                    band,
                );
                match explained(followed, mask, camera, board_from_camera, band, hidden)? {
                    tracked @ BandOutcome::Tracked(_) => tracked,
                    // The band may have jumped, or moved where following
                    // does not look: find the whole ring afresh.
                    lost => match self.find(mask, camera, board_from_camera, band, hidden)? {
                        tracked @ BandOutcome::Tracked(_) => tracked,
                        BandOutcome::Lost { .. } => lost,
                    },
                }
            }
            None => self.find(mask, camera, board_from_camera, band, hidden)?,
        };
        let outcome = plausible(outcome, band);
        if let BandOutcome::Tracked(estimate) = &outcome {
            self.colour.learn(
                &colour,
                &estimate.centreline,
                camera,
                board_from_camera,
                band,
            )?;
        }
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
        mask: &Mat,
        camera: &CameraModel,
        board_from_camera: &Pose,
        band: &BandSpec,
        hidden: &[HiddenDisc],
    ) -> Result<BandOutcome, BandError> {
        let mut found = match extract_from_mask(mask, camera, board_from_camera, band, hidden)? {
            BandOutcome::Tracked(found) => found,
            lost => return Ok(lost),
        };
        // Stretches bridged across a tool or a peg may lie well off the band:
        // follow with a wider search, a few times, as they settle.
        // The ring must be confirmed by the band's own edges at least once
        // (strokes of the band's width): a ring bridged by dilation may be
        // something else, or the band guessed across too much.
        for round in 0..FIND_FOLLOW_ROUNDS {
            match follow(
                &found.centreline,
                mask,
                camera,
                board_from_camera,
                band,
                hidden,
                FIND_SEARCH_RADIUS_M,
            )? {
                BandOutcome::Tracked(better) => {
                    // Settled: the next round would measure the same edges.
                    let settled = found.centreline.holds_within(&better.centreline, SETTLED_M);
                    found = better;
                    if settled {
                        break;
                    }
                }
                BandOutcome::Lost { reason } if round == 0 => {
                    return Ok(BandOutcome::Lost {
                        reason: format!("a band-coloured ring, but not the band's edges: {reason}"),
                    })
                }
                BandOutcome::Lost { .. } => break,
            }
        }
        explained(
            BandOutcome::Tracked(found),
            mask,
            camera,
            board_from_camera,
            band,
            hidden,
        )
    }
}

/// `outcome`, unless the image holds a band-coloured stroke touching its
/// loop that the loop does not explain: then lost, saying so.
fn explained(
    outcome: BandOutcome,
    mask: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    hidden: &[HiddenDisc],
) -> Result<BandOutcome, BandError> {
    let BandOutcome::Tracked(estimate) = &outcome else {
        return Ok(outcome);
    };
    let stroke_m = unexplained_stroke_m(
        mask,
        &estimate.centreline,
        camera,
        board_from_camera,
        band,
        hidden,
    )?;
    if stroke_m > MAX_UNEXPLAINED_M {
        return Ok(BandOutcome::Lost {
            reason: format!(
                "a band-coloured stroke (about {:.0} mm of band) touches the loop but lies outside it: \
                 the band moved where it could not be followed, or band-coloured clutter lies on it",
                1e3 * stroke_m
            ),
        });
    }
    Ok(outcome)
}

/// `outcome`, unless its loop cannot be the band (off the board, round no
/// peg, through one): then lost, saying why.
fn plausible(outcome: BandOutcome, band: &BandSpec) -> BandOutcome {
    match &outcome {
        BandOutcome::Tracked(estimate) => {
            match implausible_band(&estimate.centreline, band, PegCheck::AroundNotThrough) {
                Some(reason) => BandOutcome::Lost { reason },
                None => outcome,
            }
        }
        BandOutcome::Lost { .. } => outcome,
    }
}

/// The band's edges looked for across `prior`'s nodes in `mask`, the
/// image's band-colour mask.
fn follow(
    prior: &ClosedLoop,
    mask: &Mat,
    camera: &CameraModel,
    board_from_camera: &Pose,
    band: &BandSpec,
    hidden: &[HiddenDisc],
    search_radius_m: f64,
) -> Result<BandOutcome, BandError> {
    let pixels = mask.data_bytes().map_err(opencv("mask data"))?;
    let (width, height) = (mask.cols(), mask.rows());
    let camera_from_board = board_from_camera.inverse();
    let pixel_of = |point: Point2<f64>| {
        camera.project(&(camera_from_board * Point3::new(point.x, point.y, band.height_m)))
    };
    let is_band_pixel = |pixel: Point2<f64>| -> Option<bool> {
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
        let steps = (search_radius_m / step).ceil() as i64;
        let samples = samples_across(nodes[i], normal, step, steps, &pixel_of, &is_band_pixel);
        let midpoint = edges_midpoint(&samples, steps, step, band.width_m)
            .map(|offset| nodes[i] + normal * offset);
        // The band cannot pass through a peg: a stroke found there is
        // something else, and the stretch is bridged round the peg instead.
        let held = |point: &Point2<f64>| hidden.iter().any(|disc| disc.covers(point));
        if held(&nodes[i]) {
            measured.push(None);
            continue;
        }
        measured
            .push(midpoint.filter(|point| !inside_a_peg(point, band, footprint_m) && !held(point)));
    }
    drop_islands(&mut measured);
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
    let (points, mut gaps) = fill_hidden(nodes, &measured, band, hidden, footprint_m);
    let raw = ClosedLoop::counter_clockwise(points.clone());
    let flipped = raw.points_in_board != points;
    if flipped {
        gaps.reverse();
    }
    let (centreline, arcs) = resample_with_arcs(&raw, NODE_SPACING_M);
    // Two edges each quantised to a pixel: σ² = footprint² / 24 per node;
    // more where the measured nodes scatter more than that (weak colour
    // contrast against a saturated board, noise).
    let floor = (footprint_m * footprint_m / 24.0).max(measured_scatter_sq(&measured));
    let covariances = gaps_at(&raw, &gaps, &arcs)
        .into_iter()
        .map(|gap| {
            let sigma = floor.sqrt() + HIDDEN_SIGMA_PER_METRE * gap;
            Matrix2::identity() * sigma * sigma
        })
        .collect();
    Ok(BandOutcome::Tracked(BandEstimate {
        centreline,
        covariances,
    }))
}

/// True when `point` lies inside a peg's reach (its radius plus half the
/// band's width) by more than the measurement's own scatter.
fn inside_a_peg(point: &Point2<f64>, band: &BandSpec, footprint_m: f64) -> bool {
    let tolerance = PEG_CONTACT_TOLERANCE_M + footprint_m;
    band.pegs.iter().any(|peg| {
        (point - peg.centre_in_board).norm() < peg.radius_m + 0.5 * band.width_m - tolerance
    })
}

/// The midpoint of the band's two edges crossing the line `origin + s·normal`
/// (|s| ≤ search radius), when a stroke of about the band's width is found
/// there.
fn edges_midpoint(
    samples: &[Option<bool>],
    steps: i64,
    step: f64,
    band_width_m: f64,
) -> Option<f64> {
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
    best.map(|(centre, _)| centre)
}

/// Whether the mask is set at `origin + normal · k · step` for k in
/// −`steps`..=`steps` (`None` outside the image). The plane maps to the
/// image smoothly over a search this short: the points are projected every
/// [`KNOT_SAMPLES`] samples and the pixels between interpolated (a
/// hundredth of a pixel off at most), which makes following several times
/// cheaper than projecting every sample.
fn samples_across(
    origin: Point2<f64>,
    normal: Vector2<f64>,
    step: f64,
    steps: i64,
    pixel_of: &dyn Fn(Point2<f64>) -> Option<Point2<f64>>,
    is_band_pixel: &dyn Fn(Point2<f64>) -> Option<bool>,
) -> Vec<Option<bool>> {
    /// Samples between two projected knots.
    const KNOT_SAMPLES: i64 = 8;
    let at = |k: i64| origin + normal * (k as f64 * step);
    let mut samples = Vec::with_capacity((2 * steps + 1) as usize);
    let mut k = -steps;
    while k <= steps {
        let knot_end = (k + KNOT_SAMPLES).min(steps);
        match (pixel_of(at(k)), pixel_of(at(knot_end))) {
            (Some(first), Some(last)) if knot_end > k => {
                let span = (knot_end - k) as f64;
                for j in k..knot_end {
                    let t = (j - k) as f64 / span;
                    samples.push(is_band_pixel(first + (last - first) * t));
                }
            }
            _ => {
                for j in k..knot_end.max(k + 1) {
                    samples.push(pixel_of(at(j)).and_then(is_band_pixel));
                }
            }
        }
        k = knot_end.max(k + 1);
        if k == steps {
            samples.push(pixel_of(at(k)).and_then(is_band_pixel));
            break;
        }
    }
    samples
}

/// Forgets measured nodes in runs of fewer than [`MIN_ISLAND_NODES`]
/// between hidden stretches: a lone stroke inside a tool's shadow (its
/// edge, a glint) is not the band to bridge from, and would cut the
/// straight run a hidden apex is placed by.
fn drop_islands(measured: &mut [Option<Point2<f64>>]) {
    let n = measured.len();
    let Some(hidden) = measured.iter().position(Option::is_none) else {
        return;
    };
    // Walk once round from a hidden node, measuring each run of nodes.
    let mut k = 1;
    while k <= n {
        let start = (hidden + k) % n;
        if measured[start].is_none() {
            k += 1;
            continue;
        }
        let mut length = 0;
        while length < n && measured[(start + length) % n].is_some() {
            length += 1;
        }
        if length < MIN_ISLAND_NODES {
            for j in 0..length {
                measured[(start + j) % n] = None;
            }
        }
        k += length;
    }
}

/// The loop through the measured nodes, each hidden stretch bridged the
/// way a taut band runs (see [`taut_bridge`]), and for every point its gap:
/// the distance along the loop to the nearest measured node.
fn fill_hidden(
    nodes: &[Point2<f64>],
    measured: &[Option<Point2<f64>>],
    band: &BandSpec,
    hidden: &[HiddenDisc],
    footprint_m: f64,
) -> (Vec<Point2<f64>>, Vec<f64>) {
    let n = nodes.len();
    let obstacles: Vec<Obstacle> = band
        .pegs
        .iter()
        .map(|peg| Obstacle {
            centre: peg.centre_in_board,
            reach: peg.radius_m + 0.5 * band.width_m,
        })
        .collect();
    // Gripper tips that reach the band and may be pulling it (their size
    // is not known: the straight runs tangent to a tip give it, else the
    // band's own half width).
    let pullers: Vec<Obstacle> = hidden
        .iter()
        .filter(|disc| disc.holds_band)
        .map(|disc| Obstacle {
            centre: disc.centre_in_board,
            reach: 0.5 * band.width_m,
        })
        .collect();
    let straightness = STRAIGHT_RUN_TOLERANCE_M.max(footprint_m);
    // Start the walk at a measured node so every hidden run is whole.
    let Some(first) = measured.iter().position(Option::is_some) else {
        return (nodes.to_vec(), vec![0.0; n]);
    };
    let mut points = Vec::with_capacity(n);
    let mut gaps = Vec::with_capacity(n);
    let mut k = 0;
    while k < n {
        let i = (first + k) % n;
        let Some(point) = measured[i] else {
            k += 1;
            continue;
        };
        points.push(point);
        gaps.push(0.0);
        // The hidden run after node i, up to the next measured node.
        let mut run = 0;
        while run + 1 < n && measured[(i + run + 1) % n].is_none() {
            run += 1;
        }
        if run > 0 {
            let next = (i + run + 1) % n;
            let end = measured[next].unwrap_or(nodes[next]);
            let start_heading = heading(measured, nodes, i, n - 1);
            let end_heading = heading(measured, nodes, next, 1);
            let straight_runs = straight_run(measured, i, n - 1, straightness).zip(straight_run(
                measured,
                next,
                1,
                straightness,
            ));
            let inner = taut_bridge(
                Ends {
                    start: point,
                    start_heading,
                    end,
                    end_heading,
                    straight_runs,
                },
                &obstacles,
                &pullers,
            );
            // A bare chord is the band only if nothing pulls it hidden: the
            // headings it left and came back with say how far off a hidden
            // corner could be.
            let headings = inner.is_empty().then_some((start_heading, end_heading));
            let mut bridge = vec![point];
            bridge.extend(inner);
            bridge.push(end);
            append_with_gaps(&bridge, headings, &mut points, &mut gaps);
        }
        k += run + 1;
    }
    (points, gaps)
}

/// The variance of a measured node about the band, from the scatter of
/// each node off the midpoint of its two measured neighbours (i.i.d. noise
/// σ gives σ²·3/2 there); the median keeps the few nodes on a peg's curve
/// from counting. Zero with too few such triples.
fn measured_scatter_sq(measured: &[Option<Point2<f64>>]) -> f64 {
    let n = measured.len();
    let mut offsets: Vec<f64> = (0..n)
        .filter_map(|i| {
            let before = measured[(i + n - 1) % n]?;
            let here = measured[i]?;
            let after = measured[(i + 1) % n]?;
            let chord = (after - before).try_normalize(1e-12)?;
            let offset = here - nalgebra::center(&before, &after);
            Some((offset.x * chord.y - offset.y * chord.x).abs())
        })
        .collect();
    if offsets.len() < 10 {
        return 0.0;
    }
    let middle = offsets.len() / 2;
    let (_, median, _) = offsets.select_nth_unstable_by(middle, f64::total_cmp);
    // The median absolute value of a normal variable is 0.6745 σ.
    let sigma = *median / 0.6745;
    sigma * sigma / 1.5
}

/// The band's travel direction at measured node `i`, from the measured
/// nodes on the side `direction` (n − 1 behind, 1 ahead) of it: the
/// straight the band keeps once it is hidden.
fn heading(
    measured: &[Option<Point2<f64>>],
    nodes: &[Point2<f64>],
    i: usize,
    direction: usize,
) -> Vector2<f64> {
    /// Nodes back along the visible stretch the heading is taken over.
    const HEADING_NODES: usize = 3;
    let n = nodes.len();
    let here = measured[i].unwrap_or(nodes[i]);
    let mut other = None;
    let mut j = i;
    for _ in 0..HEADING_NODES {
        j = (j + direction) % n;
        match measured[j] {
            Some(point) => other = Some(point),
            None => break,
        }
    }
    let along = match other {
        Some(other) if direction == 1 => other - here,
        Some(other) => here - other,
        // No measured neighbour: the prior's own tangent.
        None => nodes[(i + 1) % n] - nodes[(i + n - 1) % n],
    };
    along.try_normalize(1e-12).unwrap_or(Vector2::x())
}

/// The straight run of visible nodes on the side `direction` (n − 1
/// behind, 1 ahead) of measured node `i`, as a line (a point on it and the
/// way the band travels), when at least [`APEX_RUN_NODES`] of them lie
/// within `straightness` of one line (a run that curves round a peg gives
/// none). The node next to the hidden stretch is left out: a tool's edge
/// narrows the band there and shifts its midpoint.
fn straight_run(
    measured: &[Option<Point2<f64>>],
    i: usize,
    direction: usize,
    straightness: f64,
) -> Option<(Point2<f64>, Vector2<f64>)> {
    /// Most nodes along the visible stretch the line is fitted to.
    const RUN_NODES: usize = 12;
    /// Longest gap in the run (a peg's top, a glint hiding a node or two).
    const RUN_GAP_NODES: usize = 2;
    let n = measured.len();
    measured[i]?;
    let mut run = Vec::with_capacity(RUN_NODES);
    let mut j = i;
    let mut gap = 0;
    for _ in 0..(RUN_NODES + 2 * RUN_GAP_NODES).min(n - 1) {
        j = (j + direction) % n;
        match measured[j] {
            Some(point) => {
                run.push(point);
                gap = 0;
            }
            None if gap < RUN_GAP_NODES => gap += 1,
            None => break,
        }
        if run.len() == RUN_NODES {
            break;
        }
    }
    // The longest run the nodes fit one line along, from the hidden end.
    let (far, mean, line) = (APEX_RUN_NODES - 1..run.len()).rev().find_map(|far| {
        let (residual, mean, line) = line_fit(&run[..=far]);
        (residual <= straightness).then_some((far, mean, line))
    })?;
    // The line's direction the way the band travels.
    let along = if direction == 1 {
        run[far] - run[0]
    } else {
        run[0] - run[far]
    };
    Some((mean, if line.dot(&along) < 0.0 { -line } else { line }))
}

/// The total-least-squares line through `points`: the largest distance of
/// a point from it, its centroid and its direction.
fn line_fit(points: &[Point2<f64>]) -> (f64, Point2<f64>, Vector2<f64>) {
    let count = points.len() as f64;
    let mean = points
        .iter()
        .fold(Vector2::zeros(), |sum, p| sum + p.coords)
        / count;
    let scatter = points.iter().fold(Matrix2::zeros(), |sum, p| {
        let offset = p.coords - mean;
        sum + offset * offset.transpose()
    });
    let eigen = scatter.symmetric_eigen();
    // The line's normal is the eigenvector of the smaller eigenvalue.
    let smaller = if eigen.eigenvalues[0] <= eigen.eigenvalues[1] {
        0
    } else {
        1
    };
    let normal: Vector2<f64> = eigen.eigenvectors.column(smaller).into_owned();
    let residual = points
        .iter()
        .map(|p| (p.coords - mean).dot(&normal).abs())
        .fold(0.0, f64::max);
    (
        residual,
        Point2::from(mean),
        Vector2::new(-normal.y, normal.x),
    )
}

/// Appends the interior points of `bridge` (its first and last are measured
/// nodes) with their distance along the bridge to the nearer end.
fn append_with_gaps(
    bridge: &[Point2<f64>],
    chord_headings: Option<(Vector2<f64>, Vector2<f64>)>,
    points: &mut Vec<Point2<f64>>,
    gaps: &mut Vec<f64>,
) {
    let mut along = vec![0.0];
    for pair in bridge.windows(2) {
        along.push(along[along.len() - 1] + (pair[1] - pair[0]).norm());
    }
    let total = along[along.len() - 1];
    let corner_offset = chord_headings.map(|(leaving, arriving)| {
        let chord = (bridge[bridge.len() - 1] - bridge[0]).normalize();
        (
            off_chord_slope(leaving, chord),
            off_chord_slope(arriving, chord),
        )
    });
    // Long straight pieces are split so their uncertainty grows smoothly.
    for (index, pair) in bridge.windows(2).enumerate() {
        let pieces = ((pair[1] - pair[0]).norm() / NODE_SPACING_M)
            .ceil()
            .max(1.0) as usize;
        for piece in 0..pieces {
            if index == 0 && piece == 0 {
                continue; // the measured start, already pushed
            }
            let t = piece as f64 / pieces as f64;
            let distance = along[index] + t * (along[index + 1] - along[index]);
            points.push(pair[0] + (pair[1] - pair[0]) * t);
            let mut gap = distance.min(total - distance);
            // Where the headings would take a band pulled out of sight (the
            // corner they make, δ off the chord), the node's 1σ reaches: the
            // headings come from a few nodes at the edge of what hides the
            // band, and a short one is off by ten degrees (a corner 17 mm
            // off where they made 14 mm, seed 9411).
            if let Some((leaving_slope, arriving_slope)) = corner_offset {
                let offset = (distance * leaving_slope).min((total - distance) * arriving_slope);
                gap = gap.max(offset / HIDDEN_SIGMA_PER_METRE);
            }
            gaps.push(gap);
        }
    }
}

/// How fast a band heading `heading` leaves the chord's line (`chord` a
/// unit vector): the tangent of the angle between them, capped where the
/// heading is nearly across it.
fn off_chord_slope(heading: Vector2<f64>, chord: Vector2<f64>) -> f64 {
    /// Steepest slope counted (80°): a heading across the chord is the
    /// end's own curvature, not where the band goes.
    const MAX_SLOPE: f64 = 5.7;
    let Some(heading) = heading.try_normalize(1e-12) else {
        return 0.0;
    };
    let along = heading.dot(&chord).abs().max(1e-9);
    let across = (heading.x * chord.y - heading.y * chord.x).abs();
    (across / along).min(MAX_SLOPE)
}

/// The gap (see [`fill_hidden`]) at each of `arcs` along `raw`, linearly
/// between its vertices' gaps.
fn gaps_at(raw: &ClosedLoop, gaps: &[f64], arcs: &[f64]) -> Vec<f64> {
    // Arc length at the start of each segment.
    let starts: Vec<f64> = raw
        .segments()
        .scan(0.0, |walked, (a, b)| {
            let start = *walked;
            *walked += (b - a).norm();
            Some(start)
        })
        .collect();
    let n = gaps.len();
    arcs.iter()
        .map(|&arc| {
            let k = starts
                .partition_point(|&start| start <= arc)
                .saturating_sub(1);
            if n == 0 || k >= n {
                return gaps.last().copied().unwrap_or(0.0);
            }
            let (a, b) = (raw.points_in_board[k], raw.points_in_board[(k + 1) % n]);
            let length = (b - a).norm();
            let t = if length > 0.0 {
                ((arc - starts[k]) / length).clamp(0.0, 1.0)
            } else {
                0.0
            };
            gaps[k] * (1.0 - t) + gaps[(k + 1) % n] * t
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};
    use std::cell::RefCell;

    /// The interpolated samples land where projecting each one would, to a
    /// hundredth of a pixel, even near the corner of a distorted lens.
    #[test]
    fn interpolated_samples_are_where_projected_ones_are() {
        let camera = CameraModel::new(1000.0, 1000.0, 639.5, 479.5, &[-0.3, 0.12, 0.001, -0.001]);
        let looking_down = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
            1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0,
        ));
        let board_from_camera = Pose::from_parts(
            Translation3::new(0.0, 0.0, 0.6),
            UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), 0.3)
                * UnitQuaternion::from_rotation_matrix(&looking_down),
        );
        let camera_from_board = board_from_camera.inverse();
        let pixel_of = |point: Point2<f64>| {
            camera.project(&(camera_from_board * Point3::new(point.x, point.y, 0.01)))
        };
        let looked_at = RefCell::new(Vec::new());
        let record = |pixel: Point2<f64>| {
            looked_at.borrow_mut().push(pixel);
            Some(false)
        };
        let (origin, normal, step, steps) =
            (Point2::new(0.2, 0.15), Vector2::new(0.6, 0.8), 0.3e-3, 54);
        let samples = samples_across(origin, normal, step, steps, &pixel_of, &record);
        assert_eq!(samples.len(), (2 * steps + 1) as usize);
        for (k, pixel) in (-steps..=steps).zip(looked_at.borrow().iter()) {
            let exact = pixel_of(origin + normal * (k as f64 * step)).unwrap();
            assert!(
                (pixel - exact).norm() < 0.01,
                "sample {k}: {pixel:?} vs {exact:?}"
            );
        }
    }

    #[test]
    fn lone_measured_nodes_between_hidden_stretches_are_dropped() {
        let point = Some(Point2::new(0.0, 0.0));
        let pattern = "##..#...###...#####.##";
        let mut measured: Vec<Option<Point2<f64>>> = pattern
            .chars()
            .map(|c| if c == '#' { point } else { None })
            .collect();
        drop_islands(&mut measured);
        let kept: String = measured
            .iter()
            .map(|m| if m.is_some() { '#' } else { '.' })
            .collect();
        // The run wrapping round the end ("##" + "##") is four long: kept.
        assert_eq!(kept, "##......###...#####.##");
    }
}
