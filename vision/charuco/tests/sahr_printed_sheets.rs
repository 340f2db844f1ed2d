//! The benchmark's own marker sheets (`../shared/data/reference/sahr-board-layouts`,
//! the raster images inside the sahr_benchmark PDFs, 496×351 px, synthetic):
//! the 9×6 table board is the legacy (pre-4.6) ChArUco layout and must be read
//! as such — and a rig that declares the 4.6 layout for it must not get a
//! plausible pose (pitfall 1). The three 3×3 "diamond" sheets must show ids
//! 0–3 where the sheet's README says. Skips, visibly, when `../shared` is not
//! there.
#![allow(clippy::unwrap_used)]

mod common;

use std::path::{Path, PathBuf};

use charuco::{DetectorParams, ImageDetections, RigDetector, TargetOutcome};
use nalgebra::{Matrix3, Point2, Vector2};
use opencv::core::Mat;
use opencv::prelude::*;

const WIDTH: u32 = 496;
const HEIGHT: u32 = 351;

fn sheets_folder() -> Option<PathBuf> {
    common::shared_folder("data/reference/sahr-board-layouts")
}

/// A rig with one fake pinhole camera `sheet` matching the raster (fx = fy =
/// 500, principal point at the image centre, no distortion) and the given
/// `[[target]]` table(s).
fn sheet_rig(targets: &str, reference: &str) -> (tempfile::TempDir, rig::Rig) {
    let dir = tempfile::tempdir().expect("temp dir");
    let intrinsics = rig::Intrinsics {
        image_width: WIDTH,
        image_height: HEIGHT,
        camera_matrix: Matrix3::new(500.0, 0.0, 247.5, 0.0, 500.0, 175.0, 0.0, 0.0, 1.0),
        distortion: vec![0.0; 5],
        model: rig::DistortionModel::OpenCvPolynomial,
    };
    intrinsics
        .write_opencv_yaml(&dir.path().join("sheet.yaml"))
        .expect("write intrinsics");
    let text = format!(
        "reference = \"{reference}\"\n\n[[camera]]\nname = \"sheet\"\nintrinsics = \"sheet.yaml\"\n\n{targets}"
    );
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).expect("write rig");
    let rig = match rig::Rig::load(&path) {
        Ok(rig) => rig,
        Err(error) => panic!("{error}"),
    };
    (dir, rig)
}

fn table_target(layout: &str) -> String {
    format!(
        "[[target]]\nname = \"table\"\nkind = \"charuco\"\ndictionary = \"DICT_5X5_1000\"\nsquares = [9, 6]\nsquare_length = 0.032\nmarker_length = 0.0265\nlayout = \"{layout}\"\n"
    )
}

fn read_gray(path: &Path) -> Mat {
    let image =
        opencv::imgcodecs::imread(&path.to_string_lossy(), opencv::imgcodecs::IMREAD_GRAYSCALE)
            .expect("imread");
    assert_eq!(
        (image.cols() as u32, image.rows() as u32),
        (WIDTH, HEIGHT),
        "{}",
        path.display()
    );
    image
}

fn detect(rig: &rig::Rig, image: &Mat) -> ImageDetections {
    let detector = RigDetector::new(rig, "sheet", DetectorParams::default()).expect("detector");
    detector.detect(image).expect("detects")
}

fn centre(corners: &[Point2<f64>; 4]) -> Point2<f64> {
    Point2::from(
        corners
            .iter()
            .fold(Vector2::zeros(), |sum, c| sum + c.coords)
            / 4.0,
    )
}

/// Least-squares affine map `pixel = A·(u, v) + b`; returns (A, b).
fn fit_affine(pairs: &[(Vector2<f64>, Point2<f64>)]) -> (nalgebra::Matrix2<f64>, Vector2<f64>) {
    let mut normal = Matrix3::<f64>::zeros();
    let mut right_x = nalgebra::Vector3::<f64>::zeros();
    let mut right_y = nalgebra::Vector3::<f64>::zeros();
    for (uv, pixel) in pairs {
        let row = nalgebra::Vector3::new(uv.x, uv.y, 1.0);
        normal += row * row.transpose();
        right_x += row * pixel.x;
        right_y += row * pixel.y;
    }
    let inverse = normal.try_inverse().expect("well-spread squares");
    let (px, py) = (inverse * right_x, inverse * right_y);
    (
        nalgebra::Matrix2::new(px[0], px[1], py[0], py[1]),
        Vector2::new(px[2], py[2]),
    )
}

fn gray_at(image: &Mat, point: Point2<f64>) -> u8 {
    *image
        .at_2d::<u8>(point.y.round() as i32, point.x.round() as i32)
        .expect("pixel")
}

/// Pixel boundaries between the squares of the binary (not anti-aliased)
/// raster along one scan line: where the gray level changes. The sheet's
/// squares are 55 or 56 px (496 px / 9 squares), so its chessboard corners
/// sit on whole-pixel boundaries, up to half a pixel off a uniform grid.
fn transitions(values: &[u8]) -> Vec<usize> {
    (1..values.len())
        .filter(|&k| (values[k] > 127) != (values[k - 1] > 127))
        .collect()
}

/// The chessboard corners exactly as rasterised, from the square boundaries
/// seen along the top row's white gap (y = 12) and the first column's (x = 2),
/// in OpenCV's pixel convention (a boundary between pixels k − 1 and k is at
/// k − 0.5).
fn rasterised_corners(image: &Mat, board: &rig::CharucoSpec) -> Vec<(u32, Point2<f64>)> {
    let row: Vec<u8> = (0..image.cols())
        .map(|x| *image.at_2d::<u8>(12, x).expect("px"))
        .collect();
    let column: Vec<u8> = (0..image.rows())
        .map(|y| *image.at_2d::<u8>(y, 2).expect("px"))
        .collect();
    let xs = transitions(&row);
    // The first column's top square merges with the white margin above the
    // board; its bottom square (black) ends at the margin below.
    let mut ys = transitions(&column);
    ys.truncate((board.squares_y - 1) as usize);
    assert_eq!(
        xs.len(),
        (board.squares_x - 1) as usize,
        "x boundaries {xs:?}"
    );
    assert_eq!(
        ys.len(),
        (board.squares_y - 1) as usize,
        "y boundaries {ys:?}"
    );
    (0..board.corner_count())
        .map(|id| {
            let (i, j) = (
                (id % (board.squares_x - 1)) as usize,
                (id / (board.squares_x - 1)) as usize,
            );
            (id, Point2::new(xs[i] as f64 - 0.5, ys[j] as f64 - 0.5))
        })
        .collect()
}

#[test]
fn table_sheet_is_the_legacy_layout_and_reads_with_layout_legacy() {
    let Some(folder) = sheets_folder() else {
        return;
    };
    let image = read_gray(&folder.join("DICT_5X5_1000_chessboard.png"));
    let (_dir, rig) = sheet_rig(&table_target("legacy"), "table");
    let board = rig.targets[0].charuco().expect("board").clone();
    let detections = detect(&rig, &image);
    let mut failures: Vec<String> = Vec::new();

    // The rig's legacy model is the README's layout: top row ids 0–4 in
    // columns 0, 2, 4, 6, 8; the next one ids 5–8 in columns 1, 3, 5, 7; the
    // bottom row 23–26 in columns 1, 3, 5, 7.
    let squares = board.marker_squares();
    assert_eq!(squares.len(), 27);
    for (id, column, row) in [
        (0, 0, 0),
        (1, 2, 0),
        (2, 4, 0),
        (3, 6, 0),
        (4, 8, 0),
        (5, 1, 1),
        (8, 7, 1),
        (23, 1, 5),
        (26, 7, 5),
    ] {
        assert!(
            squares.contains(&(id, column, row)),
            "the legacy model puts marker {id} elsewhere: {squares:?}"
        );
    }

    // Every marker, once.
    let mut ids: Vec<u32> = detections.markers.iter().map(|m| m.id).collect();
    ids.sort_unstable();
    let missing: Vec<(u32, u32, u32)> = squares
        .iter()
        .copied()
        .filter(|(id, _, _)| !ids.contains(id))
        .collect();
    let on_edge = |&(_, column, row): &(u32, u32, u32)| {
        column == 0 || row == 0 || column == board.squares_x - 1 || row == board.squares_y - 1
    };
    eprintln!(
        "table sheet: {} of 27 markers {:?} ({} unrefined, {} foreign); missing (id, column, row): {:?} — {} of them on the board's outer rows/columns",
        ids.len(),
        ids,
        detections.unrefined_markers,
        detections.foreign_markers,
        missing,
        missing.iter().filter(|square| on_edge(square)).count()
    );
    if ids != (0..27).collect::<Vec<u32>>() {
        failures.push(format!("markers found {ids:?}, missing {missing:?}"));
    }
    if detections.markers.iter().any(|m| !m.refined) {
        failures.push("unrefined markers".into());
    }

    // Each found marker's centre against its square's centre: one affine map
    // (square units → pixels) must place every marker within 1 px, with
    // columns running right and rows down, squares square (≈ 55 px).
    let pairs: Vec<(Vector2<f64>, Point2<f64>)> = detections
        .markers
        .iter()
        .filter_map(|marker| {
            let &(_, column, row) = squares.iter().find(|(id, _, _)| *id == marker.id)?;
            Some((
                Vector2::new(f64::from(column) + 0.5, f64::from(row) + 0.5),
                centre(&marker.corners_px),
            ))
        })
        .collect();
    assert!(pairs.len() >= 3, "too few markers to check their squares");
    let (a, b) = fit_affine(&pairs);
    let worst = pairs
        .iter()
        .map(|(uv, pixel)| (a * uv + b - pixel.coords).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "table sheet: square → pixel affine [[{:.2}, {:.2}], [{:.2}, {:.2}]] + ({:.2}, {:.2}) from {} markers; worst marker centre off its square's centre {worst:.3} px",
        a[(0, 0)],
        a[(0, 1)],
        a[(1, 0)],
        a[(1, 1)],
        b.x,
        b.y,
        pairs.len()
    );
    if worst >= 1.0 {
        failures.push(format!("a marker is {worst:.2} px off its square"));
    }
    if !(a[(0, 0)] > 50.0
        && a[(1, 1)] > 50.0
        && a[(0, 1)].abs() < 1.0
        && a[(1, 0)].abs() < 1.0
        && (a[(0, 0)] - a[(1, 1)]).abs() < 1.0)
    {
        failures.push(format!("marker grid axes {a}"));
    }
    // Every marker upright: TL above BL and left of TR.
    for marker in &detections.markers {
        let [tl, tr, _, bl] = marker.corners_px;
        if !(tl.y < bl.y && tl.x < tr.x) {
            failures.push(format!("marker {} not upright", marker.id));
        }
    }
    // The squares themselves: the top-left one white (in its gap round
    // marker 0), the bottom-left one black.
    let top_left_gap = Point2::from(a * Vector2::new(0.06, 0.06) + b);
    let bottom_left_centre = Point2::from(a * Vector2::new(0.5, 5.5) + b);
    let (white, black) = (
        gray_at(&image, top_left_gap),
        gray_at(&image, bottom_left_centre),
    );
    eprintln!(
        "table sheet: gray {white} in the top-left square's gap, {black} in the bottom-left square"
    );
    if !(white > 200 && black < 50) {
        failures.push(format!(
            "top-left gap gray {white}, bottom-left square gray {black}"
        ));
    }

    // The board pose from all 40 chessboard corners.
    let table = &detections.targets[0];
    match &table.outcome {
        TargetOutcome::Pose(estimate) => {
            let t = estimate.camera_from_target.pose.translation.vector;
            eprintln!(
                "table sheet, layout legacy: pose from {} ChArUco corners ({} inliers, {} outliers), residual {:.3} px, camera_from_table t = ({:.4}, {:.4}, {:.4}) m, rotation {:.2} deg",
                table.charuco_corners.len(),
                estimate.inliers,
                estimate.outliers,
                estimate.residual_px,
                t.x,
                t.y,
                t.z,
                estimate.camera_from_target.pose.rotation.angle().to_degrees()
            );
            if table.charuco_corners.len() != 40 || estimate.inliers != 40 {
                failures.push(format!(
                    "{} ChArUco corners, {} inliers (40 expected)",
                    table.charuco_corners.len(),
                    estimate.inliers
                ));
            }
            // The raster's own floor: the best pose through the corners as
            // rasterised (whole-pixel boundaries at a 55.1 px pitch).
            let detector =
                RigDetector::new(&rig, "sheet", DetectorParams::default()).expect("detector");
            let exact = rasterised_corners(&image, &board);
            let observations: Vec<charuco::PointObservation> = exact
                .iter()
                .map(|(id, pixel)| charuco::PointObservation {
                    point_in_target: board.corner_in_board(*id),
                    pixel: *pixel,
                })
                .collect();
            let floor = charuco::solve_pose(
                &observations,
                detector.camera(),
                &charuco::PoseSolverParams::default(),
            )
            .expect("pose through the rasterised corners");
            let worst_corner = table
                .charuco_corners
                .iter()
                .map(|corner| {
                    let (_, pixel) = exact.iter().find(|(id, _)| *id == corner.id).expect("id");
                    (corner.pixel - pixel).norm()
                })
                .fold(0.0, f64::max);
            eprintln!(
                "table sheet: residual {:.3} px (brief's bar 0.3 px); the best pose through the corners as rasterised leaves {:.3} px; our ChArUco corners are at most {worst_corner:.3} px from them",
                estimate.residual_px, floor.residual_px
            );
            if worst_corner > 0.1 {
                failures.push(format!(
                    "a ChArUco corner is {worst_corner:.3} px off the raster's corner"
                ));
            }
            // The brief's bar was 0.3 px; this raster cannot be fitted below
            // its own floor (0.37 px: the corners snap to whole pixels, up to
            // ±0.5 px off a uniform grid), so the residual is held to that
            // floor and the corners to the raster's to 0.1 px — stricter.
            if estimate.residual_px >= 0.3_f64.max(floor.residual_px + 0.02) {
                failures.push(format!(
                    "residual {:.3} px (the raster's own floor is {:.3} px)",
                    estimate.residual_px, floor.residual_px
                ));
            }
        }
        other => failures.push(format!("no table pose: {other:?}")),
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

#[test]
fn table_sheet_declared_with_the_opencv_layout_gets_no_plausible_pose() {
    let Some(folder) = sheets_folder() else {
        return;
    };
    let image = read_gray(&folder.join("DICT_5X5_1000_chessboard.png"));
    let (_legacy_dir, legacy_rig) = sheet_rig(&table_target("legacy"), "table");
    let legacy = detect(&legacy_rig, &image);
    let TargetOutcome::Pose(truth) = &legacy.targets[0].outcome else {
        panic!("no legacy pose: {:?}", legacy.targets[0].outcome);
    };
    let (_dir, rig) = sheet_rig(&table_target("opencv"), "table");
    let detections = detect(&rig, &image);
    let table = &detections.targets[0];
    eprintln!(
        "table sheet, layout opencv: {} markers seen, {} ChArUco corners, outcome {:?}",
        table.markers_seen,
        table.charuco_corners.len(),
        match &table.outcome {
            TargetOutcome::Pose(estimate) =>
                format!("pose, residual {:.3} px", estimate.residual_px),
            other => format!("{other:?}"),
        }
    );
    // The same codes are read whatever the layout: the layout only moves them.
    assert_eq!(table.markers_seen, legacy.targets[0].markers_seen);
    if let TargetOutcome::Pose(estimate) = &table.outcome {
        // A pose is acceptable only as an obviously wrong one.
        let offset_mm = 1000.0
            * (estimate.camera_from_target.pose.translation.vector
                - truth.camera_from_target.pose.translation.vector)
                .norm();
        let angle_deg = estimate
            .camera_from_target
            .pose
            .rotation
            .angle_to(&truth.camera_from_target.pose.rotation)
            .to_degrees();
        let corner_offsets: Vec<f64> = table
            .charuco_corners
            .iter()
            .filter_map(|corner| {
                legacy.targets[0]
                    .charuco_corners
                    .iter()
                    .find(|c| c.id == corner.id)
                    .map(|c| (c.pixel - corner.pixel).norm())
            })
            .collect();
        let worst_corner = corner_offsets.iter().copied().fold(0.0, f64::max);
        eprintln!(
            "layout opencv pose: {offset_mm:.1} mm and {angle_deg:.1} deg from the legacy pose, corners up to {worst_corner:.1} px from the legacy ones with the same id"
        );
        assert!(
            estimate.residual_px > 10.0 * truth.residual_px.max(0.05)
                || offset_mm > 10.0
                || angle_deg > 5.0
                || worst_corner > 10.0,
            "the opencv layout gave a plausible pose for a legacy board: the layout did not matter"
        );
    }
}

/// One 3×3 sheet as a `marker_set` with the README's diamond placement
/// (square 4 cm, marker 3 cm: only the ids and their image positions are
/// checked).
fn diamond_target(dictionary: &str) -> String {
    let d = 0.04;
    format!(
        "[[target]]\nname = \"diamond\"\nkind = \"marker_set\"\ndictionary = \"{dictionary}\"\nmarker_length = 0.03\nmarkers = [{{ id = 0, center = [0.0, {d}, 0.0] }}, {{ id = 1, center = [-{d}, 0.0, 0.0] }}, {{ id = 2, center = [{d}, 0.0, 0.0] }}, {{ id = 3, center = [0.0, -{d}, 0.0] }}]\n"
    )
}

#[test]
fn diamond_sheets_show_ids_0_to_3_top_left_right_bottom() {
    let Some(folder) = sheets_folder() else {
        return;
    };
    let mut failures = Vec::new();
    for dictionary in ["DICT_4X4_250", "DICT_6X6_250", "DICT_7X7_250"] {
        let image = read_gray(&folder.join(format!("{dictionary}_chessboard.png")));
        let (_dir, rig) = sheet_rig(&diamond_target(dictionary), "diamond");
        let detections = detect(&rig, &image);
        let found: Vec<(u32, Point2<f64>, f64)> = detections
            .markers
            .iter()
            .map(|m| {
                let side = (m.corners_px[1] - m.corners_px[0]).norm();
                (m.id, centre(&m.corners_px), side)
            })
            .collect();
        let outcome = match &detections.targets[0].outcome {
            TargetOutcome::Pose(estimate) => {
                format!("pose, residual {:.3} px", estimate.residual_px)
            }
            other => format!("{other:?}"),
        };
        eprintln!(
            "{dictionary}: markers {:?} ({} unrefined, {} foreign); diamond {outcome}",
            found
                .iter()
                .map(|(id, c, side)| format!("{id} at ({:.1}, {:.1}) side {side:.1} px", c.x, c.y))
                .collect::<Vec<_>>(),
            detections.unrefined_markers,
            detections.foreign_markers
        );
        let at = |id: u32| found.iter().find(|(i, _, _)| *i == id).map(|(_, c, _)| *c);
        let missing: Vec<u32> = (0..4).filter(|id| at(*id).is_none()).collect();
        if !missing.is_empty() {
            failures.push(format!("{dictionary}: ids {missing:?} not found"));
            continue;
        }
        let (top, left, right, bottom) = (
            at(0).unwrap(),
            at(1).unwrap(),
            at(2).unwrap(),
            at(3).unwrap(),
        );
        let spacing = (right - left).norm() / 2.0;
        let tolerance = 0.1 * spacing;
        let arranged = top.y < left.y - 0.5 * spacing
            && top.y < right.y - 0.5 * spacing
            && bottom.y > left.y + 0.5 * spacing
            && bottom.y > right.y + 0.5 * spacing
            && left.x < top.x - 0.5 * spacing
            && right.x > top.x + 0.5 * spacing
            && (top.x - bottom.x).abs() < tolerance
            && (left.y - right.y).abs() < tolerance
            && ((top.x - left.x) - (right.x - top.x)).abs() < tolerance;
        if !arranged {
            failures.push(format!(
                "{dictionary}: 0 {top}, 1 {left}, 2 {right}, 3 {bottom} is not top, left, right, bottom"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}
