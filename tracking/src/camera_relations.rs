//! Rigidly mounted cameras: their relative poses, learned from the frames in
//! which both see the reference board, refined as the run goes on.

use std::collections::BTreeMap;

use geometry::{fuse_information_weighted, Covariance6, PoseWithCovariance};

/// The relative pose of two rigid cameras cannot be known better than the
/// systematic errors of one board observation allow, however many frames
/// are averaged: per-axis floors of 0.2 mm and 0.01°.
const RELATION_TRANSLATION_FLOOR_M: f64 = 2e-4;
const RELATION_ROTATION_FLOOR_RAD: f64 = 1.75e-4;

/// Learned `first_from_second` poses for camera pairs (first < second by name).
#[derive(Debug, Clone, Default)]
pub struct CameraRelations {
    relations: BTreeMap<(String, String), PoseWithCovariance>,
}

impl CameraRelations {
    /// Adds one simultaneous observation: both cameras placed in the
    /// reference frame in the same frame.
    pub fn observe(
        &mut self,
        name_a: &str,
        reference_from_a: &PoseWithCovariance,
        name_b: &str,
        reference_from_b: &PoseWithCovariance,
    ) {
        let (first, reference_from_first, second, reference_from_second) = if name_a < name_b {
            (name_a, reference_from_a, name_b, reference_from_b)
        } else {
            (name_b, reference_from_b, name_a, reference_from_a)
        };
        let measured = reference_from_first
            .inverse()
            .compose(reference_from_second);
        let key = (first.to_string(), second.to_string());
        let updated = match self.relations.get(&key) {
            Some(previous) => fuse_information_weighted(&[*previous, measured]).unwrap_or(measured),
            None => measured,
        };
        self.relations.insert(key, with_floor(updated));
    }

    /// Sets a relation known beforehand (from `benchvision calibrate
    /// extrinsics`): `a_from_b` with its covariance, floored as a learned
    /// one is. Observations made later in the run are fused into it.
    pub fn insert_known(&mut self, name_a: &str, name_b: &str, a_from_b: &PoseWithCovariance) {
        let (key, first_from_second) = if name_a < name_b {
            ((name_a.to_string(), name_b.to_string()), *a_from_b)
        } else {
            ((name_b.to_string(), name_a.to_string()), a_from_b.inverse())
        };
        self.relations.insert(key, with_floor(first_from_second));
    }

    /// `a_from_b`, when learned.
    pub fn a_from_b(&self, name_a: &str, name_b: &str) -> Option<PoseWithCovariance> {
        if name_a < name_b {
            self.relations
                .get(&(name_a.to_string(), name_b.to_string()))
                .copied()
        } else {
            self.relations
                .get(&(name_b.to_string(), name_a.to_string()))
                .map(PoseWithCovariance::inverse)
        }
    }
}

fn with_floor(estimate: PoseWithCovariance) -> PoseWithCovariance {
    let mut floor = Covariance6::zeros();
    for axis in 0..3 {
        floor[(axis, axis)] = RELATION_TRANSLATION_FLOOR_M.powi(2);
        floor[(axis + 3, axis + 3)] = RELATION_ROTATION_FLOOR_RAD.powi(2);
    }
    let mut covariance = estimate.covariance;
    for axis in 0..6 {
        covariance[(axis, axis)] = covariance[(axis, axis)].max(floor[(axis, axis)]);
    }
    PoseWithCovariance::new(estimate.pose, covariance)
}

#[cfg(test)]
mod tests {
    use super::*;
    use geometry::Pose;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn relation_is_learned_in_both_directions() {
        let covariance = Covariance6::identity() * 1e-6;
        let table_from_front = PoseWithCovariance::new(
            Pose::from_parts(
                Translation3::new(0.1, 0.2, -1.0),
                UnitQuaternion::from_euler_angles(3.0, 0.1, 0.2),
            ),
            covariance,
        );
        let table_from_top = PoseWithCovariance::new(
            Pose::from_parts(
                Translation3::new(0.5, 0.1, -1.2),
                UnitQuaternion::from_euler_angles(3.1, -0.1, 1.2),
            ),
            covariance,
        );
        let mut relations = CameraRelations::default();
        relations.observe("top", &table_from_top, "front", &table_from_front);
        let front_from_top = relations.a_from_b("front", "top").expect("learned");
        let placed = table_from_front.compose(&front_from_top);
        assert!(geometry::translation_error_m(&table_from_top.pose, &placed.pose) < 1e-12);
        let mut known = CameraRelations::default();
        known.insert_known("top", "front", &placed.inverse().compose(&table_from_front));
        let known_front_from_top = known.a_from_b("front", "top").expect("inserted");
        assert!(
            geometry::translation_error_m(&known_front_from_top.pose, &front_from_top.pose) < 1e-12
        );
        assert!(known_front_from_top.covariance[(0, 0)] >= RELATION_TRANSLATION_FLOOR_M.powi(2));
        let top_from_front = relations.a_from_b("top", "front").expect("learned");
        assert!(
            geometry::rotation_error_rad(&top_from_front.pose, &front_from_top.pose.inverse())
                < 1e-12
        );
    }
}
