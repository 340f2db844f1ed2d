//! Cross-camera consistency on caliscope's real four-camera session of
//! `../shared/data/real/caliscope-charuco-4cam`: one hand-held, inverted
//! (white-on-black) 4×5 ChArUco board filmed by four synchronised webcams
//! whose intrinsics and extrinsics caliscope calibrated from these same
//! videos. Each camera's board pose, mapped into caliscope's world with its
//! extrinsics, must agree with the other cameras' in the same sync index.
//! Skips, visibly, when `../shared` is not there.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use charuco::{DetectorParams, MarkerPolarity, RigDetector, TargetOutcome};
use geometry::Pose;
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{Mat, Point2f, Vector};
use opencv::prelude::*;
use opencv::videoio;

const CAMERAS: usize = 4;
/// The contract's bar on the median cross-camera board-origin disagreement.
/// It sits at the calibration's own floor: plain OpenCV 4.6 measures 5.03 mm
/// on these frames, and for both detectors the pairs with cam_1 disagree most
/// (medians 7–9 mm against 2.5–5.5 mm for the others).
const MAX_MEDIAN_ORIGIN_MM: f64 = 5.0;
/// Fewest frames with a board pose per camera (plain OpenCV: 46/32/44/44).
const MIN_FRAMES_PER_CAMERA: usize = 30;

fn session_folder() -> Option<PathBuf> {
    common::shared_folder("data/real/caliscope-charuco-4cam")
}

/// One camera of caliscope's `camera_array.toml`.
struct CaliscopeCamera {
    size: [u32; 2],
    matrix: Matrix3<f64>,
    distortions: Vec<f64>,
    /// x_cam = R·x_world + t.
    camera_from_world: Pose,
}

fn numbers(value: &toml::Value) -> Vec<f64> {
    value
        .as_array()
        .expect("array")
        .iter()
        .map(|v| {
            v.as_float()
                .or(v.as_integer().map(|i| i as f64))
                .expect("number")
        })
        .collect()
}

fn matrix3(value: &toml::Value) -> Matrix3<f64> {
    let rows: Vec<Vec<f64>> = value
        .as_array()
        .expect("rows")
        .iter()
        .map(numbers)
        .collect();
    assert_eq!(rows.len(), 3);
    Matrix3::from_fn(|r, c| rows[r][c])
}

fn caliscope_cameras(folder: &Path) -> Vec<CaliscopeCamera> {
    let text = std::fs::read_to_string(folder.join("camera_array.toml")).expect("camera_array");
    let document: toml::Value = toml::from_str(&text).expect("toml");
    (0..CAMERAS)
        .map(|k| {
            let camera = &document["cameras"][k.to_string().as_str()];
            let size = numbers(&camera["size"]);
            let rotation = matrix3(&camera["rotation"]);
            let translation = numbers(&camera["translation"]);
            // Refuse a rotation that is not orthonormal rather than
            // orthonormalising it silently.
            assert!(
                (rotation.transpose() * rotation - Matrix3::identity()).norm() < 1e-6,
                "cam_{k}: rotation is not orthonormal"
            );
            let rotation =
                UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rotation));
            CaliscopeCamera {
                size: [size[0] as u32, size[1] as u32],
                matrix: matrix3(&camera["matrix"]),
                distortions: numbers(&camera["distortions"]),
                camera_from_world: Pose::from_parts(
                    Translation3::new(translation[0], translation[1], translation[2]),
                    rotation,
                ),
            }
        })
        .collect()
}

/// OpenCV FileStorage YAML of one caliscope camera.
fn opencv_yaml(camera: &CaliscopeCamera) -> String {
    rig::Intrinsics {
        image_width: camera.size[0],
        image_height: camera.size[1],
        camera_matrix: camera.matrix,
        distortion: camera.distortions.clone(),
        model: rig::DistortionModel::OpenCvPolynomial,
    }
    .to_opencv_yaml()
}

/// The rig: cameras cam_0..cam_3 and the board (`charuco.toml`: 4 columns ×
/// 5 rows, DICT_4X4_1000, 5.4 cm squares, markers 0.75 × square).
fn session_rig(cameras: &[CaliscopeCamera]) -> (tempfile::TempDir, rig::Rig) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut text = String::from("reference = \"board\"\n");
    for (k, camera) in cameras.iter().enumerate() {
        let name = format!("cam_{k}.yaml");
        std::fs::write(dir.path().join(&name), opencv_yaml(camera)).expect("write intrinsics");
        text += &format!("\n[[camera]]\nname = \"cam_{k}\"\nintrinsics = \"{name}\"\n");
    }
    text += "\n[[target]]\nname = \"board\"\nkind = \"charuco\"\ndictionary = \"DICT_4X4_1000\"\nsquares = [4, 5]\nsquare_length = 0.054\nmarker_length = 0.0405\nlayout = \"opencv\"\n";
    let path = dir.path().join("rig.toml");
    std::fs::write(&path, text).expect("write rig");
    let rig = match rig::Rig::load(&path) {
        Ok(rig) => rig,
        Err(error) => panic!("{error}"),
    };
    (dir, rig)
}

/// Per camera, the sync index of each video frame in order, from
/// `timestamps.csv`. The csv's `frame_index` counts the original recording's
/// frames (26..=136 here, equal to `sync_index`); the mp4 holds exactly those
/// frames, so the p-th decoded frame is the camera's p-th smallest
/// `frame_index`.
fn sync_indices(folder: &Path) -> Vec<Vec<usize>> {
    let text = std::fs::read_to_string(folder.join("timestamps.csv")).expect("timestamps");
    let mut lines = text.lines();
    assert_eq!(
        lines.next().map(str::trim),
        Some("sync_index,cam_id,frame_index,frame_time")
    );
    let mut rows: Vec<Vec<(usize, usize)>> = vec![Vec::new(); CAMERAS];
    for line in lines.filter(|line| !line.trim().is_empty()) {
        let fields: Vec<usize> = line
            .split(',')
            .take(3)
            .map(|field| field.trim().parse().expect("integer"))
            .collect();
        rows[fields[1]].push((fields[2], fields[0]));
    }
    rows.into_iter()
        .map(|mut camera| {
            camera.sort_unstable();
            camera.into_iter().map(|(_, sync)| sync).collect()
        })
        .collect()
}

/// Every frame of a video, in order.
fn video_frames(path: &Path) -> Vec<Mat> {
    let mut capture =
        videoio::VideoCapture::from_file(&path.to_string_lossy(), videoio::CAP_ANY).expect("open");
    assert!(
        capture.is_opened().expect("opened"),
        "{} does not open",
        path.display()
    );
    let mut frames = Vec::new();
    loop {
        let mut frame = Mat::default();
        if !capture.read(&mut frame).expect("read") || frame.empty() {
            break;
        }
        frames.push(frame);
    }
    frames
}

/// One camera's board pose in one frame.
struct BoardView {
    world_from_board: Pose,
    corners: usize,
    residual_px: f64,
    /// σ of the board origin from the pose's covariance, mm (`None` for
    /// OpenCV's poses, which have none).
    origin_sigma_mm: Option<f64>,
}

/// Linear-interpolated percentile (numpy's default), `q` in [0, 1].
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let position = q * (sorted.len() - 1) as f64;
    let below = position.floor() as usize;
    let above = position.ceil() as usize;
    sorted[below] + (sorted[above] - sorted[below]) * (position - below as f64)
}

struct Agreement {
    origin_mm: Vec<f64>,
    rotation_deg: Vec<f64>,
    frames_compared: usize,
}

/// All camera pairs of every sync index seen by at least two cameras.
fn cross_camera_agreement(views: &[BTreeMap<usize, BoardView>]) -> Agreement {
    let mut sync: BTreeMap<usize, Vec<&BoardView>> = BTreeMap::new();
    for camera in views {
        for (index, view) in camera {
            sync.entry(*index).or_default().push(view);
        }
    }
    let mut agreement = Agreement {
        origin_mm: Vec::new(),
        rotation_deg: Vec::new(),
        frames_compared: 0,
    };
    for seen in sync.values().filter(|seen| seen.len() >= 2) {
        agreement.frames_compared += 1;
        for a in 0..seen.len() {
            for b in a + 1..seen.len() {
                let (pa, pb) = (&seen[a].world_from_board, &seen[b].world_from_board);
                agreement
                    .origin_mm
                    .push(1000.0 * (pa.translation.vector - pb.translation.vector).norm());
                agreement
                    .rotation_deg
                    .push(pa.rotation.angle_to(&pb.rotation).to_degrees());
            }
        }
    }
    agreement.origin_mm.sort_by(f64::total_cmp);
    agreement.rotation_deg.sort_by(f64::total_cmp);
    agreement
}

fn summary(values: &[f64]) -> String {
    format!(
        "median {:.2}, p90 {:.2}, max {:.2}",
        percentile(values, 0.5),
        percentile(values, 0.9),
        values.last().copied().unwrap_or(f64::NAN)
    )
}

fn load_frames(folder: &Path) -> Vec<Vec<(usize, Mat)>> {
    let sync = sync_indices(folder);
    (0..CAMERAS)
        .map(|k| {
            let frames = video_frames(&folder.join(format!("cam_{k}.mp4")));
            assert_eq!(
                frames.len(),
                sync[k].len(),
                "cam_{k}: video frames against timestamps.csv rows"
            );
            sync[k].iter().copied().zip(frames).collect()
        })
        .collect()
}

/// Our board pose per camera and sync index, mapped into caliscope's world;
/// prints one line per camera.
fn our_views(
    rig: &rig::Rig,
    cameras: &[CaliscopeCamera],
    frames: &[Vec<(usize, Mat)>],
    params: &DetectorParams,
) -> Vec<BTreeMap<usize, BoardView>> {
    let mut views = Vec::new();
    for (k, camera) in cameras.iter().enumerate() {
        let detector =
            RigDetector::new(rig, &format!("cam_{k}"), params.clone()).expect("detector");
        let world_from_camera = camera.camera_from_world.inverse();
        let mut camera_views = BTreeMap::new();
        let (mut with_markers, mut markers, mut rejected) = (0, 0, Vec::new());
        for (index, image) in &frames[k] {
            let detections = detector.detect(image).expect("detects");
            let board = &detections.targets[0];
            if board.markers_seen > 0 {
                with_markers += 1;
            }
            markers += board.markers_seen;
            match &board.outcome {
                TargetOutcome::Pose(estimate) => {
                    camera_views.insert(
                        *index,
                        BoardView {
                            world_from_board: world_from_camera * estimate.camera_from_target.pose,
                            corners: board.charuco_corners.len(),
                            residual_px: estimate.residual_px,
                            origin_sigma_mm: Some(
                                1e3 * estimate
                                    .camera_from_target
                                    .covariance
                                    .fixed_view::<3, 3>(0, 0)
                                    .trace()
                                    .sqrt(),
                            ),
                        },
                    );
                }
                TargetOutcome::Rejected(reason) => rejected.push(format!(
                    "{index} ({} markers, {} corners: {reason})",
                    board.markers_seen,
                    board.charuco_corners.len()
                )),
                TargetOutcome::NotSeen => {}
            }
        }
        let corners: usize = camera_views.values().map(|v: &BoardView| v.corners).sum();
        let residual: f64 = camera_views.values().map(|v| v.residual_px).sum();
        let count = camera_views.len().max(1) as f64;
        eprintln!(
            "cam_{k}: {} frames, {markers} board markers in {with_markers} frames, board pose in {} frames (README, OpenCV 4.6: 46/32/44/44), mean {:.1} of 12 corners, mean residual {:.3} px; rejected: {}",
            frames[k].len(),
            camera_views.len(),
            corners as f64 / count,
            residual / count,
            if rejected.is_empty() { "none".to_string() } else { rejected.join(", ") }
        );
        views.push(camera_views);
    }
    views
}

/// The `count` most disagreeing camera pairs: sync index, cameras, origin
/// disagreement, and each pose's corners and origin σ (is the worst pair a
/// wrong pose, or an uncertain one?).
fn worst_pairs(views: &[BTreeMap<usize, BoardView>], count: usize) -> String {
    let mut pairs = Vec::new();
    for a in 0..CAMERAS {
        for b in a + 1..CAMERAS {
            for (index, view_a) in &views[a] {
                let Some(view_b) = views[b].get(index) else {
                    continue;
                };
                let origin_mm = 1000.0
                    * (view_a.world_from_board.translation.vector
                        - view_b.world_from_board.translation.vector)
                        .norm();
                pairs.push((origin_mm, *index, a, b, view_a, view_b));
            }
        }
    }
    pairs.sort_by(|x, y| y.0.total_cmp(&x.0));
    let sigma = |view: &BoardView| {
        view.origin_sigma_mm
            .map_or("-".to_string(), |sigma| format!("{sigma:.1}"))
    };
    pairs
        .iter()
        .take(count)
        .map(|(origin_mm, index, a, b, view_a, view_b)| {
            format!(
                "sync {index} cam_{a}-cam_{b}: {origin_mm:.1} mm ({} / {} corners, σ {} / {} mm)",
                view_a.corners,
                view_b.corners,
                sigma(view_a),
                sigma(view_b)
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Pair statistics per camera pair: which camera dominates the disagreement.
fn per_pair(views: &[BTreeMap<usize, BoardView>]) -> String {
    let mut lines = Vec::new();
    for a in 0..CAMERAS {
        for b in a + 1..CAMERAS {
            let mut origin: Vec<f64> = views[a]
                .iter()
                .filter_map(|(index, view)| {
                    views[b].get(index).map(|other| {
                        1000.0
                            * (view.world_from_board.translation.vector
                                - other.world_from_board.translation.vector)
                                .norm()
                    })
                })
                .collect();
            origin.sort_by(f64::total_cmp);
            lines.push(format!(
                "{a}-{b}: {} pairs, median {:.1} mm",
                origin.len(),
                percentile(&origin, 0.5)
            ));
        }
    }
    lines.join("; ")
}

/// Sync indices with a board pose in `a` and not in `b`.
fn only_in(a: &BTreeMap<usize, BoardView>, b: &BTreeMap<usize, BoardView>) -> Vec<usize> {
    a.keys()
        .filter(|index| !b.contains_key(index))
        .copied()
        .collect()
}

#[test]
fn board_poses_of_four_cameras_agree_in_caliscopes_world() {
    let Some(folder) = session_folder() else {
        return;
    };
    let cameras = caliscope_cameras(&folder);
    let (_dir, rig) = session_rig(&cameras);
    let frames = load_frames(&folder);
    // The board is printed white on black; `Either` finds exactly the same
    // markers here (no black-on-white marker in these videos).
    let params = DetectorParams {
        polarity: MarkerPolarity::WhiteOnBlack,
        ..Default::default()
    };
    let views = our_views(&rig, &cameras, &frames, &params);
    let agreement = cross_camera_agreement(&views);
    eprintln!(
        "ours: {} sync indices seen by >= 2 cameras, {} camera pairs compared (README, OpenCV 4.6: 45 / 199)",
        agreement.frames_compared,
        agreement.origin_mm.len()
    );
    eprintln!(
        "ours: board origin disagreement, mm: {} (README, OpenCV 4.6 SUBPIX: median 5.0, p90 11.5, max 25.7)",
        summary(&agreement.origin_mm)
    );
    eprintln!("ours: worst pairs: {}", worst_pairs(&views, 5));
    eprintln!(
        "ours: board rotation disagreement, deg: {} (README, OpenCV 4.6 SUBPIX: median 1.08, p90 2.12)",
        summary(&agreement.rotation_deg)
    );
    eprintln!("ours: per camera pair: {}", per_pair(&views));

    // Plain OpenCV 4.6 on the same frames, for comparison only.
    let reference = opencv_views(&cameras, &frames);
    let reference_agreement = cross_camera_agreement(&reference);
    eprintln!(
        "OpenCV 4.6: {} sync indices, {} pairs; origin mm: {}; rotation deg: {}",
        reference_agreement.frames_compared,
        reference_agreement.origin_mm.len(),
        summary(&reference_agreement.origin_mm),
        summary(&reference_agreement.rotation_deg)
    );
    eprintln!("OpenCV 4.6: worst pairs: {}", worst_pairs(&reference, 5));
    eprintln!("OpenCV 4.6: per camera pair: {}", per_pair(&reference));
    for k in 0..CAMERAS {
        eprintln!(
            "cam_{k}: board pose only in ours at {:?}, only in OpenCV's at {:?}",
            only_in(&views[k], &reference[k]),
            only_in(&reference[k], &views[k])
        );
    }

    let mut failures = Vec::new();
    for (k, camera_views) in views.iter().enumerate() {
        if camera_views.len() < MIN_FRAMES_PER_CAMERA {
            failures.push(format!(
                "cam_{k}: board pose in only {} frames (< {MIN_FRAMES_PER_CAMERA}; OpenCV 4.6: {})",
                camera_views.len(),
                reference[k].len()
            ));
        }
    }
    if agreement.origin_mm.len() < 100 {
        failures.push(format!("only {} camera pairs", agreement.origin_mm.len()));
    }
    let median = percentile(&agreement.origin_mm, 0.5);
    if median.is_nan() || median > MAX_MEDIAN_ORIGIN_MM {
        failures.push(format!(
            "median board-origin disagreement {median:.3} mm > {MAX_MEDIAN_ORIGIN_MM} mm"
        ));
    }
    // Every pose we give, including those OpenCV gives none for, agrees at
    // least as well as OpenCV's worst: no pose far off the others.
    let (worst, opencv_worst) = (
        agreement.origin_mm.last().copied().unwrap_or(f64::NAN),
        reference_agreement
            .origin_mm
            .last()
            .copied()
            .unwrap_or(f64::NAN),
    );
    if worst.is_nan() || worst > opencv_worst {
        failures.push(format!(
            "worst board-origin disagreement {worst:.1} mm > OpenCV's {opencv_worst:.1} mm: {}",
            worst_pairs(&views, 3)
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("; "));
}

/// Plain OpenCV 4.6's board pose per camera and sync index, in caliscope's
/// world.
fn opencv_views(
    cameras: &[CaliscopeCamera],
    frames: &[Vec<(usize, Mat)>],
) -> Vec<BTreeMap<usize, BoardView>> {
    let dictionary = opencv::aruco::get_predefined_dictionary(
        opencv::aruco::PREDEFINED_DICTIONARY_NAME::DICT_4X4_1000,
    )
    .expect("dictionary");
    let board =
        opencv::aruco::CharucoBoard::create(4, 5, 0.054, 0.0405, &dictionary).expect("board");
    let mut parameters = opencv::aruco::DetectorParameters::create().expect("params");
    parameters.set_detect_inverted_marker(true);
    parameters.set_corner_refinement_method(opencv::aruco::CORNER_REFINE_SUBPIX);
    let mut views: Vec<BTreeMap<usize, BoardView>> = Vec::new();
    for (k, camera) in cameras.iter().enumerate() {
        let m = &camera.matrix;
        let matrix = Mat::from_slice_2d(&[
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ])
        .expect("K");
        let distortion = Mat::from_slice(&camera.distortions)
            .expect("D")
            .try_clone()
            .expect("D");
        let world_from_camera = camera.camera_from_world.inverse();
        let mut camera_views = BTreeMap::new();
        for (index, image) in &frames[k] {
            let mut corners: Vector<Vector<Point2f>> = Vector::new();
            let mut ids: Vector<i32> = Vector::new();
            let mut rejected: Vector<Vector<Point2f>> = Vector::new();
            opencv::aruco::detect_markers(
                image,
                &dictionary,
                &mut corners,
                &mut ids,
                &parameters,
                &mut rejected,
            )
            .expect("detectMarkers");
            if ids.is_empty() {
                continue;
            }
            let mut charuco_corners: Vector<Point2f> = Vector::new();
            let mut charuco_ids: Vector<i32> = Vector::new();
            opencv::aruco::interpolate_corners_charuco(
                &corners,
                &ids,
                image,
                &board,
                &mut charuco_corners,
                &mut charuco_ids,
                &matrix,
                &distortion,
                2,
            )
            .expect("interpolate");
            if charuco_ids.len() < 4 {
                continue;
            }
            let mut rvec = Mat::default();
            let mut tvec = Mat::default();
            let found = opencv::aruco::estimate_pose_charuco_board(
                &charuco_corners,
                &charuco_ids,
                &board,
                &matrix,
                &distortion,
                &mut rvec,
                &mut tvec,
                false,
            )
            .expect("estimatePoseCharucoBoard");
            if !found {
                continue;
            }
            let r = Vector3::new(
                *rvec.at::<f64>(0).expect("r"),
                *rvec.at::<f64>(1).expect("r"),
                *rvec.at::<f64>(2).expect("r"),
            );
            let t = Vector3::new(
                *tvec.at::<f64>(0).expect("t"),
                *tvec.at::<f64>(1).expect("t"),
                *tvec.at::<f64>(2).expect("t"),
            );
            let camera_from_board =
                Pose::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(r));
            camera_views.insert(
                *index,
                BoardView {
                    world_from_board: world_from_camera * camera_from_board,
                    corners: charuco_ids.len(),
                    residual_px: 0.0,
                    origin_sigma_mm: None,
                },
            );
        }
        let corners: usize = camera_views.values().map(|v: &BoardView| v.corners).sum();
        eprintln!(
            "OpenCV 4.6 cam_{k}: board (>= 4 corners) in {} frames, mean {:.1} corners",
            camera_views.len(),
            corners as f64 / camera_views.len().max(1) as f64
        );
        views.push(camera_views);
    }
    views
}
