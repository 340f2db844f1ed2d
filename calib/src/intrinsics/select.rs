//! Views worth calibrating from, out of many (a video): sharp, with enough
//! corners, and each showing the target somewhere the others do not.

use std::collections::HashMap;

use super::CalibrationView;

/// Fewest corners a view needs: fewer constrain the lens too little for the
/// pose they also cost.
pub const MIN_CORNERS_PER_VIEW: usize = 8;
/// A view blurrier than this share of the median sharpness is motion-blurred.
const MIN_SHARPNESS_SHARE: f64 = 0.5;
/// Two views whose shared corners moved less than this share of the image
/// diagonal on average show the target in the same place.
const MIN_DISTINCT_SHARE: f64 = 0.01;
/// Shared corners needed to call two views alike.
const MIN_SHARED_CORNERS: usize = 4;

/// A view with the sharpness of its image (variance of the Laplacian).
#[derive(Debug, Clone, PartialEq)]
pub struct ViewCandidate {
    pub view: CalibrationView,
    pub sharpness: f64,
}

/// Why a candidate was not selected.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedView {
    pub name: String,
    pub reason: String,
}

/// Up to `max_views` distinct, sharp views with the most corners first, and
/// the candidates skipped with the reason.
pub fn select_views(
    candidates: Vec<ViewCandidate>,
    max_views: usize,
    image_diagonal_px: f64,
) -> (Vec<CalibrationView>, Vec<SkippedView>) {
    let mut skipped = Vec::new();
    let mut sharpness: Vec<f64> = candidates.iter().map(|c| c.sharpness).collect();
    sharpness.sort_by(f64::total_cmp);
    let median_sharpness = sharpness.get(sharpness.len() / 2).copied().unwrap_or(0.0);
    let mut usable = Vec::new();
    for candidate in candidates {
        if candidate.view.corners.len() < MIN_CORNERS_PER_VIEW {
            skipped.push(SkippedView {
                name: candidate.view.name,
                reason: format!(
                    "{} corners, {MIN_CORNERS_PER_VIEW} needed",
                    candidate.view.corners.len()
                ),
            });
        } else if candidate.sharpness < MIN_SHARPNESS_SHARE * median_sharpness {
            skipped.push(SkippedView {
                name: candidate.view.name,
                reason: format!(
                    "blurred (sharpness {:.0}, median {median_sharpness:.0})",
                    candidate.sharpness
                ),
            });
        } else {
            usable.push(candidate.view);
        }
    }
    // Most corners first; stable, so equal counts keep the input order.
    usable.sort_by_key(|view| std::cmp::Reverse(view.corners.len()));
    let mut selected: Vec<CalibrationView> = Vec::new();
    for view in usable {
        if selected.len() >= max_views {
            skipped.push(SkippedView {
                name: view.name,
                reason: format!("{max_views} views already selected"),
            });
            continue;
        }
        match selected
            .iter()
            .find(|kept| !distinct(kept, &view, image_diagonal_px))
        {
            Some(kept) => skipped.push(SkippedView {
                reason: format!("shows the target where {} does", kept.name),
                name: view.name,
            }),
            None => selected.push(view),
        }
    }
    (selected, skipped)
}

fn distinct(a: &CalibrationView, b: &CalibrationView, image_diagonal_px: f64) -> bool {
    let in_a: HashMap<u32, _> = a.corners.iter().map(|c| (c.id, c.pixel)).collect();
    let moves: Vec<f64> = b
        .corners
        .iter()
        .filter_map(|c| in_a.get(&c.id).map(|pixel| (c.pixel - pixel).norm()))
        .collect();
    if moves.len() < MIN_SHARED_CORNERS {
        return true;
    }
    let mean = moves.iter().sum::<f64>() / moves.len() as f64;
    mean > MIN_DISTINCT_SHARE * image_diagonal_px
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intrinsics::PlanarCorner;
    use nalgebra::{Point2, Point3};

    fn view(name: &str, shift: f64, count: u32) -> ViewCandidate {
        ViewCandidate {
            view: CalibrationView {
                name: name.into(),
                corners: (0..count)
                    .map(|id| PlanarCorner {
                        id,
                        in_target: Point3::origin(),
                        pixel: Point2::new(100.0 + 10.0 * f64::from(id) + shift, 200.0),
                    })
                    .collect(),
            },
            sharpness: 100.0,
        }
    }

    #[test]
    fn keeps_distinct_views_and_says_why_others_go() {
        let mut blurred = view("blurred", 300.0, 20);
        blurred.sharpness = 10.0;
        let candidates = vec![
            view("a", 0.0, 20),
            view("a_again", 2.0, 20),
            view("b", 200.0, 20),
            view("few", 400.0, 5),
            blurred,
        ];
        let (selected, skipped) = select_views(candidates, 10, 1000.0);
        let names: Vec<&str> = selected.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);
        assert_eq!(skipped.len(), 3);
        assert!(skipped
            .iter()
            .any(|s| s.name == "a_again" && s.reason.contains("where a does")));
        assert!(skipped
            .iter()
            .any(|s| s.name == "blurred" && s.reason.contains("blurred")));
        assert!(skipped
            .iter()
            .any(|s| s.name == "few" && s.reason.contains("corners")));
    }
}
