//! Scoring tracked poses against ground truth: detection rate, false poses,
//! translation and rotation errors, NEES and its χ² share, jitter on static
//! scenes.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::Path;

use geometry::{nees, Pose};
use rig::FrameRecord;
use serde::{Deserialize, Serialize};

use crate::truth::TruthFrame;
use crate::DatasetError;

/// 95 % quantile of χ² with 6 degrees of freedom.
pub const CHI2_6_95: f64 = 12.59;
/// A target counts as detectable when this many of its markers are fully
/// visible (three markers of a square are enough for a pose).
pub const MIN_VISIBLE_MARKERS: u32 = 3;

/// Order statistics of one error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ErrorStats {
    pub median: f64,
    pub p95: f64,
    pub max: f64,
    pub rms: f64,
}

/// The score of one target (or camera) over a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TargetScore {
    /// Frames where the truth has the target with enough visible markers.
    pub detectable_frames: u64,
    /// Of those, frames where a pose was reported.
    pub detected_frames: u64,
    /// `detected / detectable`.
    pub detection_rate: f64,
    /// Poses reported while the target was absent from the scene.
    pub false_poses: u64,
    /// Poses reported while present but with fewer visible markers (not an
    /// error; listed for completeness).
    pub poses_while_partly_visible: u64,
    /// `None` when the target never got a pose.
    pub trans_mm: Option<ErrorStats>,
    pub rot_deg: Option<ErrorStats>,
    pub nees_mean: Option<f64>,
    /// Share of scored frames with NEES ≤ 12.59.
    pub nees_under_chi2_95: f64,
    /// On a static scene (the truth never moves): RMS deviation of the
    /// estimates from their own mean, mm and degrees.
    pub jitter_mm: Option<f64>,
    pub jitter_deg: Option<f64>,
}

/// Scores of every target and camera, by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreReport {
    pub frames: u64,
    pub targets: BTreeMap<String, TargetScore>,
    /// The band, when the truth has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<BandScore>,
}

/// The band's score over a sequence.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BandScore {
    /// Frames whose truth has a band.
    pub frames: u64,
    /// Of those, frames the band was tracked in.
    pub tracked: u64,
    /// Symmetric mean centreline distance per tracked frame, mm.
    pub mean_mm: Option<ErrorStats>,
    /// Hausdorff distance per tracked frame, mm.
    pub hausdorff_mm: Option<ErrorStats>,
    /// Smallest IoU of the enclosed areas.
    pub iou_min: Option<f64>,
    /// Share of peg-frames whose inside and touched states are right, over
    /// the pegs the truth ever names.
    pub peg_states_right: f64,
    /// Share of reported points whose true centreline lies within 2σ.
    pub within_two_sigma: f64,
}

/// Reads a JSON Lines file of frame records (poses or truth).
pub fn read_json_lines<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<Vec<T>, DatasetError> {
    let file = std::fs::File::open(path).map_err(|source| DatasetError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut records = Vec::new();
    for (index, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|source| DatasetError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if line.trim().is_empty() {
            continue;
        }
        let record = serde_json::from_str(&line).map_err(|error| DatasetError::ParseLine {
            line: index + 1,
            message: error.to_string(),
            path: path.to_path_buf(),
        })?;
        records.push(record);
    }
    Ok(records)
}

struct Sample {
    estimate: geometry::PoseWithCovariance,
    truth: Pose,
}

/// Scores `poses` against `truth`, frame by frame (matched by `frame`).
pub fn score(truth: &[TruthFrame], poses: &[FrameRecord]) -> ScoreReport {
    let poses_by_frame: BTreeMap<u64, &FrameRecord> =
        poses.iter().map(|record| (record.frame, record)).collect();
    let mut names: Vec<String> = Vec::new();
    for frame in truth {
        for pose in &frame.record.poses {
            if pose.child != pose.parent && !names.contains(&pose.child) {
                names.push(pose.child.clone());
            }
        }
    }
    let mut targets = BTreeMap::new();
    for name in &names {
        let mut detectable = 0;
        let mut detected = 0;
        let mut false_poses = 0;
        let mut partly = 0;
        let mut samples = Vec::new();
        let mut truths = Vec::new();
        for frame in truth {
            let true_pose = frame.pose(name);
            let visible = frame
                .visibility
                .get(name)
                .copied()
                // A camera's own pose has no markers: detectable when the
                // reference board is.
                .or_else(|| {
                    let reference = frame.record.poses.first().map(|p| p.parent.clone())?;
                    frame.visibility.get(&reference).copied()
                })
                .unwrap_or(0);
            let estimate = poses_by_frame
                .get(&frame.record.frame)
                .and_then(|record| record.poses.iter().find(|pose| &pose.child == name))
                .and_then(|pose| pose.estimate());
            if let Some(pose) = true_pose {
                truths.push(pose);
            }
            match (true_pose, estimate) {
                (None, Some(_)) => false_poses += 1,
                (Some(truth), Some(estimate)) => {
                    if visible >= MIN_VISIBLE_MARKERS {
                        detectable += 1;
                        detected += 1;
                    } else {
                        partly += 1;
                    }
                    samples.push(Sample { estimate, truth });
                }
                (Some(_), None) if visible >= MIN_VISIBLE_MARKERS => detectable += 1,
                _ => {}
            }
        }
        targets.insert(
            name.clone(),
            target_score(detectable, detected, false_poses, partly, &samples, &truths),
        );
    }
    let truth_records: Vec<FrameRecord> = truth.iter().map(|frame| frame.record.clone()).collect();
    ScoreReport {
        frames: truth.len() as u64,
        targets,
        band: score_band(&truth_records, &poses_by_frame),
    }
}

fn band_loop(points: &[[f64; 2]]) -> band_shape::ClosedLoop {
    band_shape::ClosedLoop::counter_clockwise(
        points
            .iter()
            .map(|p| nalgebra::Point2::new(p[0], p[1]))
            .collect(),
    )
}

/// The band's score, when the truth has a band.
fn score_band(truth: &[FrameRecord], poses: &BTreeMap<u64, &FrameRecord>) -> Option<BandScore> {
    let mut pegs: Vec<String> = Vec::new();
    for band in truth.iter().filter_map(|frame| frame.band.as_ref()) {
        for name in band.pegs_inside.iter().chain(&band.pegs_touched) {
            if !pegs.contains(name) {
                pegs.push(name.clone());
            }
        }
    }
    let mut score = BandScore {
        frames: 0,
        tracked: 0,
        mean_mm: None,
        hausdorff_mm: None,
        iou_min: None,
        peg_states_right: 0.0,
        within_two_sigma: 0.0,
    };
    let (mut means, mut hausdorffs, mut ious) = (Vec::new(), Vec::new(), Vec::new());
    let (mut peg_checks, mut peg_right, mut points, mut within) = (0usize, 0usize, 0usize, 0usize);
    for frame in truth {
        let Some(true_band) = &frame.band else {
            continue;
        };
        score.frames += 1;
        let Some(band) = poses
            .get(&frame.frame)
            .and_then(|record| record.band.as_ref())
            .filter(|band| band.status == "tracked")
        else {
            continue;
        };
        score.tracked += 1;
        let true_loop = band_loop(&true_band.points);
        let ours = band_loop(&band.points);
        if let Some(error) = band_shape::shape_error(&ours, &true_loop) {
            means.push(error.mean_mm);
            hausdorffs.push(error.hausdorff_mm);
            ious.push(error.iou);
        }
        for (point, covariance) in band.points.iter().zip(&band.covariance) {
            points += 1;
            let distance = true_loop.distance_to(&nalgebra::Point2::new(point[0], point[1]));
            if distance <= 2.0 * covariance[0].max(covariance[2]).sqrt() {
                within += 1;
            }
        }
        for peg in &pegs {
            peg_checks += 2;
            peg_right +=
                usize::from(band.pegs_inside.contains(peg) == true_band.pegs_inside.contains(peg));
            peg_right += usize::from(
                band.pegs_touched.contains(peg) == true_band.pegs_touched.contains(peg),
            );
        }
    }
    if score.frames == 0 {
        return None;
    }
    score.mean_mm = stats(&means);
    score.hausdorff_mm = stats(&hausdorffs);
    score.iou_min = ious.iter().copied().reduce(f64::min);
    score.peg_states_right = if peg_checks > 0 {
        peg_right as f64 / peg_checks as f64
    } else {
        1.0
    };
    score.within_two_sigma = if points > 0 {
        within as f64 / points as f64
    } else {
        0.0
    };
    Some(score)
}

fn target_score(
    detectable: u64,
    detected: u64,
    false_poses: u64,
    partly: u64,
    samples: &[Sample],
    truths: &[Pose],
) -> TargetScore {
    let trans_mm: Vec<f64> = samples
        .iter()
        .map(|s| 1e3 * geometry::translation_error_m(&s.truth, &s.estimate.pose))
        .collect();
    let rot_deg: Vec<f64> = samples
        .iter()
        .map(|s| geometry::rotation_error_rad(&s.truth, &s.estimate.pose).to_degrees())
        .collect();
    let nees_values: Vec<f64> = samples
        .iter()
        .filter_map(|s| nees(&s.truth, &s.estimate).ok())
        .collect();
    let nees_mean = (!nees_values.is_empty()).then(|| mean(&nees_values));
    let under = nees_values.iter().filter(|v| **v <= CHI2_6_95).count();
    let is_static = truths.len() > 1
        && truths.iter().all(|pose| {
            geometry::translation_error_m(pose, &truths[0]) < 1e-9
                && geometry::rotation_error_rad(pose, &truths[0]) < 1e-9
        });
    let (jitter_mm, jitter_deg) = if is_static && samples.len() > 1 {
        let (mm, deg) = jitter(samples);
        (Some(mm), Some(deg))
    } else {
        (None, None)
    };
    TargetScore {
        detectable_frames: detectable,
        detected_frames: detected,
        detection_rate: if detectable > 0 {
            detected as f64 / detectable as f64
        } else {
            1.0
        },
        false_poses,
        poses_while_partly_visible: partly,
        trans_mm: stats(&trans_mm),
        rot_deg: stats(&rot_deg),
        nees_mean,
        nees_under_chi2_95: if nees_values.is_empty() {
            0.0
        } else {
            under as f64 / nees_values.len() as f64
        },
        jitter_mm,
        jitter_deg,
    }
}

/// RMS deviation of the estimates from their mean pose.
fn jitter(samples: &[Sample]) -> (f64, f64) {
    let reference = samples[0].estimate.pose;
    let deviations: Vec<geometry::Tangent6> = samples
        .iter()
        .map(|s| geometry::pose_error(&s.estimate.pose, &reference))
        .collect();
    let mean_deviation = deviations.iter().sum::<geometry::Tangent6>() / deviations.len() as f64;
    let mut translation = 0.0;
    let mut rotation = 0.0;
    for deviation in &deviations {
        let d = deviation - mean_deviation;
        translation += d.fixed_rows::<3>(0).norm_squared();
        rotation += d.fixed_rows::<3>(3).norm_squared();
    }
    let count = deviations.len() as f64;
    (
        1e3 * (translation / count).sqrt(),
        (rotation / count).sqrt().to_degrees(),
    )
}

fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.iter().sum::<f64>() / values.len() as f64
}

/// Median, 95th percentile (nearest rank), max and RMS; `None` for no values.
pub fn stats(values: &[f64]) -> Option<ErrorStats> {
    if values.is_empty() {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let rank =
        |q: f64| sorted[((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1];
    let middle = sorted.len() / 2;
    let median = if sorted.len().is_multiple_of(2) {
        0.5 * (sorted[middle - 1] + sorted[middle])
    } else {
        sorted[middle]
    };
    Some(ErrorStats {
        median,
        p95: rank(0.95),
        max: sorted[sorted.len() - 1],
        rms: (sorted.iter().map(|v| v * v).sum::<f64>() / sorted.len() as f64).sqrt(),
    })
}

impl ScoreReport {
    /// The report as a fixed-width table for people.
    pub fn table(&self) -> String {
        let mut out = format!(
            "{:<14} {:>7} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7}\n",
            "target",
            "detect",
            "false",
            "t_med",
            "t_p95",
            "t_max",
            "r_med",
            "r_p95",
            "NEES",
            "<12.59",
            "jitter"
        );
        out.push_str(&format!(
            "{:<14} {:>7} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7}\n",
            "", "%", "", "mm", "mm", "mm", "deg", "deg", "mean", "%", "mm"
        ));
        let cell = |value: Option<f64>, decimals: usize| {
            value.map_or("-".to_string(), |v| format!("{v:.decimals$}"))
        };
        for (name, score) in &self.targets {
            let trans = score.trans_mm.as_ref();
            let rot = score.rot_deg.as_ref();
            out.push_str(&format!(
                "{:<14} {:>7.1} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7.1} {:>7}\n",
                name,
                100.0 * score.detection_rate,
                score.false_poses,
                cell(trans.map(|t| t.median), 3),
                cell(trans.map(|t| t.p95), 3),
                cell(trans.map(|t| t.max), 3),
                cell(rot.map(|r| r.median), 4),
                cell(rot.map(|r| r.p95), 4),
                cell(score.nees_mean, 2),
                100.0 * score.nees_under_chi2_95,
                cell(score.jitter_mm, 3),
            ));
        }
        if let Some(band) = &self.band {
            out.push_str(&format!(
                "\nband: tracked {} of {} frames; mean {} mm (max {}), Hausdorff {} mm (max {}), IoU ≥ {}, peg states right {:.1} %, {:.0} % of points within 2σ\n",
                band.tracked,
                band.frames,
                cell(band.mean_mm.as_ref().map(|s| s.median), 3),
                cell(band.mean_mm.as_ref().map(|s| s.max), 3),
                cell(band.hausdorff_mm.as_ref().map(|s| s.median), 2),
                cell(band.hausdorff_mm.as_ref().map(|s| s.max), 2),
                cell(band.iou_min, 4),
                100.0 * band.peg_states_right,
                100.0 * band.within_two_sigma,
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_statistics_use_nearest_rank() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = stats(&values).expect("values");
        assert_eq!((s.median, s.p95, s.max), (50.5, 95.0, 100.0));
    }
}
