//! Daniilidis, "Hand-eye calibration using dual quaternions", International
//! Journal of Robotics Research 18(3), 1999.

use geometry::{skew, Pose};
use nalgebra::{DMatrix, Quaternion, SVector, Translation3, UnitQuaternion, Vector3};

use super::Motion;

/// A motion whose quaternion scalar part is below this (rotation above
/// ~168.5°) has an ambiguous sign before X is known; the first pass leaves
/// it out and the second pass takes its sign from the first pass's X.
const SIGN_MARGIN: f64 = 0.1;

/// The dual quaternion `(q, ½ t q)` of a pose, `q` with the given sign.
fn dual_quaternion(pose: &Pose, sign: f64) -> (Quaternion<f64>, Quaternion<f64>) {
    let real = *pose.rotation.quaternion() * sign;
    let translation = pose.translation.vector;
    let dual = Quaternion::from_imag(translation) * real * 0.5;
    (real, dual)
}

/// The signs that make the quaternions of `A` and `B` share a scalar part
/// (the screw congruence Daniilidis's equations assume); with a first
/// estimate of X, the sign that makes `q_A ≈ q_X q_B q_X*`.
fn signs(motion: &Motion, estimate: Option<&UnitQuaternion<f64>>) -> Option<(f64, f64)> {
    let hand = motion.hand.rotation.quaternion();
    let hand_sign = if hand.w < 0.0 { -1.0 } else { 1.0 };
    let camera = motion.camera.rotation.quaternion();
    match estimate {
        Some(rotation) => {
            let predicted = (rotation * motion.camera.rotation * rotation.inverse()).into_inner();
            let agreement = (hand * hand_sign).dot(&predicted);
            Some((hand_sign, if agreement < 0.0 { -1.0 } else { 1.0 }))
        }
        None if hand.w.abs() < SIGN_MARGIN || camera.w.abs() < SIGN_MARGIN => None,
        None => Some((hand_sign, if camera.w < 0.0 { -1.0 } else { 1.0 })),
    }
}

/// The 6 × 8 constraint block of one motion on `(q, q')` of X:
/// `[a − b, [a + b]×, 0, 0; a' − b', [a' + b']×, a − b, [a + b]×]`.
fn constraint_rows(
    motion: &Motion,
    hand_sign: f64,
    camera_sign: f64,
    rows: &mut DMatrix<f64>,
    start: usize,
) {
    let (hand_real, hand_dual) = dual_quaternion(&motion.hand, hand_sign);
    let (camera_real, camera_dual) = dual_quaternion(&motion.camera, camera_sign);
    let block = |a: &Vector3<f64>, b: &Vector3<f64>| {
        let mut block = nalgebra::SMatrix::<f64, 3, 4>::zeros();
        block.fixed_view_mut::<3, 1>(0, 0).copy_from(&(a - b));
        block
            .fixed_view_mut::<3, 3>(0, 1)
            .copy_from(&skew(&(a + b)));
        block
    };
    let real = block(&hand_real.imag(), &camera_real.imag());
    let dual = block(&hand_dual.imag(), &camera_dual.imag());
    rows.view_mut((start, 0), (3, 4)).copy_from(&real);
    rows.view_mut((start + 3, 0), (3, 4)).copy_from(&dual);
    rows.view_mut((start + 3, 4), (3, 4)).copy_from(&real);
}

/// One solve with the given motions and signs.
fn solve_with(selected: &[(&Motion, f64, f64)]) -> Option<Pose> {
    if selected.len() < 2 {
        return None;
    }
    let mut rows = DMatrix::zeros(6 * selected.len(), 8);
    for (index, (motion, hand_sign, camera_sign)) in selected.iter().enumerate() {
        constraint_rows(motion, *hand_sign, *camera_sign, &mut rows, 6 * index);
    }
    // The two right singular vectors of the smallest singular values span
    // the solutions; the unit-norm and orthogonality constraints of a unit
    // dual quaternion pick one.
    let svd = rows.svd(false, true);
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[a].total_cmp(&svd.singular_values[b]));
    if order.len() < 8 {
        return None;
    }
    let first = SVector::<f64, 8>::from_iterator(v_t.row(order[0]).iter().copied());
    let second = SVector::<f64, 8>::from_iterator(v_t.row(order[1]).iter().copied());
    let (u1, v1) = (first.fixed_rows::<4>(0), first.fixed_rows::<4>(4));
    let (u2, v2) = (second.fixed_rows::<4>(0), second.fixed_rows::<4>(4));
    // λ1 = s λ2: s² u1·v1 + s (u1·v2 + u2·v1) + u2·v2 = 0.
    let a = u1.dot(&v1);
    let b = u1.dot(&v2) + u2.dot(&v1);
    let c = u2.dot(&v2);
    let roots = if a.abs() < 1e-12 {
        if b.abs() < 1e-12 {
            return None;
        }
        vec![-c / b]
    } else {
        let root = (b * b - 4.0 * a * c).max(0.0).sqrt();
        vec![(-b + root) / (2.0 * a), (-b - root) / (2.0 * a)]
    };
    let norm_of = |s: f64| s * s * u1.dot(&u1) + 2.0 * s * u1.dot(&u2) + u2.dot(&u2);
    let s = roots
        .into_iter()
        .max_by(|x, y| norm_of(*x).total_cmp(&norm_of(*y)))?;
    let norm = norm_of(s);
    if !norm.is_finite() || norm <= 1e-12 {
        return None;
    }
    let lambda2 = 1.0 / norm.sqrt();
    let solution = first * (s * lambda2) + second * lambda2;
    let real = Quaternion::new(solution[0], solution[1], solution[2], solution[3]);
    let dual = Quaternion::new(solution[4], solution[5], solution[6], solution[7]);
    let translation = (dual * real.conjugate() * 2.0).imag() / real.norm_squared();
    Some(Pose::from_parts(
        Translation3::from(translation),
        UnitQuaternion::from_quaternion(real),
    ))
}

/// X from all motions, in two passes: the first with the motions whose
/// quaternion sign is clear, the second with every motion signed by the
/// first pass's rotation.
pub(super) fn solve(motions: &[Motion]) -> Option<Pose> {
    let clear: Vec<(&Motion, f64, f64)> = motions
        .iter()
        .filter_map(|motion| signs(motion, None).map(|(a, b)| (motion, a, b)))
        .collect();
    let first = solve_with(&clear)?;
    let all: Vec<(&Motion, f64, f64)> = motions
        .iter()
        .filter_map(|motion| signs(motion, Some(&first.rotation)).map(|(a, b)| (motion, a, b)))
        .collect();
    solve_with(&all).or(Some(first))
}
