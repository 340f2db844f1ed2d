//! Where the robots' gripper tips are, from their kinematics: a JSON Lines
//! file, one line per stamp, that lets the band tracker ignore the band
//! where a gripper holds it (a gripper's pads may even be band-coloured).
//!
//! ```json
//! {"stamp": 12.345, "tips": [{"frame": "robot_right", "position": [0.41, 0.02, 0.13], "radius": 0.02}]}
//! ```
//! `frame` is the rig's reference (table) frame or any target of the rig
//! (a robot base, the band board); `position` is the tip in that frame,
//! metres; `radius` is the radius of the sphere round it that hides the
//! band, metres.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::RigError;

/// One gripper tip at one stamp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperTip {
    /// The frame `position` is given in: the reference frame or a target.
    pub frame: String,
    /// Metres.
    pub position: [f64; 3],
    /// Metres.
    pub radius: f64,
}

/// One line of a gripper-tips file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperTipsRecord {
    /// Seconds, on the clock of the images' stamps.
    pub stamp: f64,
    pub tips: Vec<GripperTip>,
}

/// A gripper-tips file, sorted by stamp.
#[derive(Debug, Clone, PartialEq)]
pub struct GripperTips {
    pub path: PathBuf,
    records: Vec<GripperTipsRecord>,
}

impl GripperTips {
    /// Reads and checks a gripper-tips file; errors name the file and line.
    pub fn load(path: &Path) -> Result<GripperTips, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut records = Vec::new();
        for (index, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let at_line = |message: String| RigError::Parse {
                path: path.to_path_buf(),
                message: format!("line {}: {message}", index + 1),
            };
            let record: GripperTipsRecord =
                serde_json::from_str(line).map_err(|error| at_line(error.to_string()))?;
            if !record.stamp.is_finite() {
                return Err(at_line("the stamp is not a finite number".into()));
            }
            for tip in &record.tips {
                if !tip.position.iter().all(|v| v.is_finite()) {
                    return Err(at_line(format!(
                        "tip in {:?} has a position that is not finite",
                        tip.frame
                    )));
                }
                if !(tip.radius.is_finite() && tip.radius > 0.0 && tip.radius < 1.0) {
                    return Err(at_line(format!(
                        "tip in {:?} has radius {} m: metres in (0, 1) expected",
                        tip.frame, tip.radius
                    )));
                }
            }
            records.push(record);
        }
        records.sort_by(|a, b| a.stamp.total_cmp(&b.stamp));
        Ok(GripperTips {
            path: path.to_path_buf(),
            records,
        })
    }

    /// The tips of the record nearest `stamp`, when it is within
    /// `tolerance_secs`; `None` otherwise (the tips are not known then).
    pub fn at(&self, stamp: f64, tolerance_secs: f64) -> Option<&[GripperTip]> {
        let after = self.records.partition_point(|record| record.stamp < stamp);
        let candidates = [after.checked_sub(1), Some(after)];
        candidates
            .into_iter()
            .flatten()
            .filter_map(|index| self.records.get(index))
            .filter(|record| (record.stamp - stamp).abs() <= tolerance_secs)
            .min_by(|a, b| (a.stamp - stamp).abs().total_cmp(&(b.stamp - stamp).abs()))
            .map(|record| record.tips.as_slice())
    }

    /// Number of stamps.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// True without stamps.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("tips.jsonl");
        std::fs::write(&path, text).unwrap();
        (dir, path)
    }

    #[test]
    fn finds_the_nearest_stamp_within_tolerance() {
        let (_dir, path) = file(concat!(
            "{\"stamp\": 1.0, \"tips\": [{\"frame\": \"table\", \"position\": [0.1, 0.2, 0.05], \"radius\": 0.02}]}\n",
            "{\"stamp\": 0.0, \"tips\": []}\n",
        ));
        let tips = GripperTips::load(&path).unwrap();
        assert_eq!(tips.len(), 2);
        assert_eq!(tips.at(0.98, 0.05).unwrap().len(), 1);
        assert_eq!(tips.at(0.01, 0.05).unwrap().len(), 0);
        assert!(tips.at(0.5, 0.05).is_none());
    }

    #[test]
    fn bad_lines_name_the_file_and_line() {
        let (_dir, path) = file(concat!(
            "{\"stamp\": 0.0, \"tips\": []}\n",
            "{\"stamp\": 1.0, \"tips\": [{\"frame\": \"table\", \"position\": [0.1, 0.2, 0.05], \"radius\": 20}]}\n",
        ));
        let message = GripperTips::load(&path).unwrap_err().to_string();
        assert!(
            message.contains("line 2") && message.contains("tips.jsonl"),
            "{message}"
        );
        let (_dir, path) = file("{\"stamp\": 0.0, \"tipz\": []}\n");
        let message = GripperTips::load(&path).unwrap_err().to_string();
        assert!(message.contains("line 1"), "{message}");
    }
}
