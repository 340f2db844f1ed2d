//! `track --filter`: every target's measured pose replaced by its SE(3)
//! filter's estimate. Only measured frames carry a pose (a prediction is
//! never published as current); a target silent for longer than the
//! timeout is reported lost and its filter starts afresh.

use std::collections::BTreeMap;

use clap::ValueEnum;
use rig::{FrameRecord, PoseRecord, Rig};
use tracking::{FilterOutput, FilterParams, MotionModel, PoseFilter};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum FilterChoice {
    /// The pose is constant up to a random walk.
    ConstantPose,
    /// Constant velocity with manoeuvres (starts and stops).
    ConstantVelocity,
}

/// One filter per target of the rig (cameras are not filtered: they are
/// placed anew from the board every frame).
pub struct TargetFilters {
    params: FilterParams,
    filters: BTreeMap<String, PoseFilter>,
    lost_reported: BTreeMap<String, bool>,
}

impl TargetFilters {
    pub fn new(rig: &Rig, choice: FilterChoice, timeout_secs: f64) -> TargetFilters {
        let model = match choice {
            FilterChoice::ConstantPose => MotionModel::ConstantPose,
            FilterChoice::ConstantVelocity => MotionModel::ConstantVelocity,
        };
        let params = FilterParams {
            timeout_secs,
            ..FilterParams::for_model(model)
        };
        let filters = rig
            .targets
            .iter()
            .filter(|target| target.name != rig.reference)
            .map(|target| (target.name.clone(), PoseFilter::new(params)))
            .collect();
        TargetFilters {
            params,
            filters,
            lost_reported: BTreeMap::new(),
        }
    }

    /// Filters the poses of `record` in place; returns warnings.
    pub fn apply(&mut self, record: &mut FrameRecord) -> Vec<String> {
        let mut warnings = Vec::new();
        let stamp = record.stamp;
        for (name, filter) in &mut self.filters {
            let index = record.poses.iter().position(|pose| &pose.child == name);
            let measured = index.and_then(|i| record.poses[i].estimate());
            match (filter.step(stamp, measured.as_ref()), index) {
                (FilterOutput::Tracked(estimate), Some(i)) => {
                    let old = &record.poses[i];
                    record.poses[i] = PoseRecord::new(
                        &old.parent,
                        &old.child,
                        &estimate,
                        old.cameras.clone(),
                        old.residual_px,
                    );
                    self.lost_reported.insert(name.clone(), false);
                }
                (FilterOutput::Predicted(_), Some(i)) => {
                    // Refused as an outlier: not published as current.
                    record.poses.remove(i);
                    warnings.push(format!(
                        "{name}: measured pose refused by the filter (beyond χ²₆ 99.9 % of the prediction)"
                    ));
                }
                (FilterOutput::Lost, _)
                    if !self.lost_reported.get(name).copied().unwrap_or(true) =>
                {
                    warnings.push(format!(
                        "{name}: lost (not measured for {} s)",
                        self.params.timeout_secs
                    ));
                    self.lost_reported.insert(name.clone(), true);
                }
                _ => {}
            }
        }
        warnings
    }
}
