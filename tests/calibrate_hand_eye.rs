//! `benchvision calibrate hand-eye` end to end: rendered views from a robot
//! in both setups against the renderer's truth, real data of
//! `../shared/data/real` (skipped, visibly, without it), and bad input.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::{benchvision, shared_folder, stderr, stdout, text};
use geometry::{rotation_error_rad, translation_error_m, unit_quaternion_from_xyzw, Pose};
use nalgebra::Translation3;
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn pose(value: &Value) -> Pose {
    let t: Vec<f64> = (0..3)
        .map(|i| value["translation"][i].as_f64().unwrap())
        .collect();
    let q: [f64; 4] = std::array::from_fn(|i| value["rotation"][i].as_f64().unwrap());
    Pose::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        unit_quaternion_from_xyzw(q).unwrap(),
    )
}

fn render_hand_eye(dir: &Path, seed: u64, setup: &str, extra: &[&str]) {
    let seed = seed.to_string();
    let mut args = vec![
        "render", "--preset", "hand-eye", "--frames", "20", "--seed", &seed, "--setup", setup,
        "--out",
    ];
    let out = text(dir);
    args.push(&out);
    args.extend_from_slice(extra);
    let output = benchvision(&args);
    assert!(output.status.success(), "{}", stderr(&output));
}

fn calibrate(dir: &Path, setup: &str, poses: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "calibrate".to_string(),
        "hand-eye".into(),
        "--setup".into(),
        setup.into(),
        "--rig".into(),
        text(&dir.join("rig.toml")),
        "--camera".into(),
        "cam".into(),
        "--target".into(),
        "board".into(),
        "--robot-poses".into(),
        text(poses),
        "--input".into(),
        text(&dir.join("frames")),
        "--out".into(),
        text(&dir.join("result.json")),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let borrowed: Vec<&str> = args.iter().map(String::as_str).collect();
    benchvision(&borrowed)
}

const UNITS: [&str; 4] = ["--units", "m", "--rotation", "quat-xyzw"];

/// NEES of the refined camera transform against the truth.
fn camera_nees(dir: &Path) -> f64 {
    let truth = json(&dir.join("truth.json"));
    let result = json(&dir.join("result.json"));
    let key = if truth["setup"] == "eye-in-hand" {
        "flange_from_cam"
    } else {
        "base_from_cam"
    };
    let camera = result["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["child"] == "cam")
        .unwrap();
    let covariance: Vec<f64> = camera["covariance"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let estimate = geometry::PoseWithCovariance::new(
        pose(camera),
        nalgebra::Matrix6::from_row_slice(&covariance),
    );
    geometry::nees(&pose(&truth[key]), &estimate).unwrap()
}

/// Errors of the refined and of each closed-form camera transform, (mm, °).
fn errors(dir: &Path) -> Vec<(String, f64, f64)> {
    let truth = json(&dir.join("truth.json"));
    let result = json(&dir.join("result.json"));
    let key = if truth["setup"] == "eye-in-hand" {
        "flange_from_cam"
    } else {
        "base_from_cam"
    };
    let true_pose = pose(&truth[key]);
    let error = |estimate: &Pose| {
        (
            1e3 * translation_error_m(&true_pose, estimate),
            rotation_error_rad(&true_pose, estimate).to_degrees(),
        )
    };
    let camera = result["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["child"] == "cam")
        .unwrap();
    let (t, r) = error(&pose(camera));
    let mut all = vec![("refined".to_string(), t, r)];
    for estimate in result["closed_form"].as_array().unwrap() {
        let (t, r) = error(&pose(&estimate["camera"]["pose"]));
        all.push((estimate["method"].as_str().unwrap().to_string(), t, r));
    }
    all
}

#[test]
fn rendered_views_from_a_robot_give_the_hand_eye_within_a_tenth_of_a_millimetre() {
    let mut nees = Vec::new();
    for setup in ["eye-in-hand", "eye-to-hand"] {
        let mut squares: Vec<(String, f64, f64, usize)> = Vec::new();
        for seed in [61, 62, 63] {
            let dir = tempfile::tempdir().unwrap();
            render_hand_eye(dir.path(), seed, setup, &[]);
            let output = calibrate(
                dir.path(),
                setup,
                &dir.path().join("robot_poses.csv"),
                &UNITS,
            );
            assert!(output.status.success(), "{}", stderr(&output));
            let result = json(&dir.path().join("result.json"));
            assert_eq!(result["kind"], "hand-eye");
            assert_eq!(result["setup"], setup);
            let names: Vec<(String, String)> = result["transforms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|t| {
                    (
                        t["parent"].as_str().unwrap().to_string(),
                        t["child"].as_str().unwrap().to_string(),
                    )
                })
                .collect();
            let expected = if setup == "eye-in-hand" {
                [("flange", "cam"), ("base", "board")]
            } else {
                [("base", "cam"), ("flange", "board")]
            };
            for (parent, child) in expected {
                assert!(
                    names.contains(&(parent.to_string(), child.to_string())),
                    "{names:?}"
                );
            }
            nees.push(camera_nees(dir.path()));
            for (method, t_mm, r_deg) in errors(dir.path()) {
                eprintln!("{setup} seed {seed}: {method:<12} {t_mm:.3} mm {r_deg:.4}°");
                match squares.iter_mut().find(|(m, ..)| *m == method) {
                    Some(entry) => {
                        entry.1 += t_mm * t_mm;
                        entry.2 += r_deg * r_deg;
                        entry.3 += 1;
                    }
                    None => squares.push((method.clone(), t_mm * t_mm, r_deg * r_deg, 1)),
                }
                if method == "refined" {
                    assert!(
                        t_mm <= 0.1 && r_deg <= 0.03,
                        "{setup} seed {seed}: {t_mm:.3} mm, {r_deg:.4}°"
                    );
                }
            }
        }
        for (method, t2, r2, n) in &squares {
            eprintln!(
                "{setup} RMS over {n} scenes: {method:<12} {:.3} mm {:.4}°",
                (t2 / *n as f64).sqrt(),
                (r2 / *n as f64).sqrt()
            );
        }
    }
    // Six draws of a χ²₆ average 6 ± 1.4: the covariance is honest, not
    // tuned (the calib crate's synthetic test checks 50 trials).
    let mean = nees.iter().sum::<f64>() / nees.len() as f64;
    eprintln!("NEES of the camera transform: {nees:.2?}, mean {mean:.2}");
    assert!((2.0..=12.0).contains(&mean), "mean NEES {mean:.2}");
}

#[test]
fn rotations_about_one_axis_are_refused_naming_the_axis() {
    let dir = tempfile::tempdir().unwrap();
    render_hand_eye(dir.path(), 64, "eye-in-hand", &["--single-axis"]);
    let output = calibrate(
        dir.path(),
        "eye-in-hand",
        &dir.path().join("robot_poses.csv"),
        &UNITS,
    );
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("one axis") && message.contains("axis ("),
        "{message}"
    );
    assert!(
        !dir.path().join("result.json").exists(),
        "no result written"
    );
}

/// Rewrites `robot_poses.csv` with `change` applied to each data line.
fn rewrite(dir: &Path, name: &str, change: impl Fn(usize, &str) -> String) -> std::path::PathBuf {
    let text = std::fs::read_to_string(dir.join("robot_poses.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for (index, line) in lines.iter_mut().enumerate().skip(1) {
        *line = change(index, line);
    }
    let path = dir.join(name);
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    path
}

#[test]
fn bad_robot_poses_and_counts_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    render_hand_eye(dir.path(), 65, "eye-to-hand", &[]);
    // Millimetres declared as metres.
    let millimetres = rewrite(dir.path(), "mm.csv", |_, line| {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        for value in &mut fields[1..4] {
            *value = (value.parse::<f64>().unwrap() * 1e3).to_string();
        }
        fields.join(",")
    });
    let output = calibrate(dir.path(), "eye-to-hand", &millimetres, &UNITS);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("mm.csv") && message.contains("millimetres"),
        "{message}"
    );
    // NaN in the file (line 5: the header is line 1).
    let nan = rewrite(dir.path(), "nan.csv", |index, line| {
        if index == 4 {
            let mut fields: Vec<&str> = line.split(',').collect();
            fields[2] = "NaN";
            fields.join(",")
        } else {
            line.to_string()
        }
    });
    let output = calibrate(dir.path(), "eye-to-hand", &nan, &UNITS);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("nan.csv") && message.contains("line 5"),
        "{message}"
    );
    // Inverted robot poses: caught by the convention check.
    let inverted = rewrite(dir.path(), "inverted.csv", |_, line| {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        let pose = Pose::from_parts(
            Translation3::new(f[1], f[2], f[3]),
            unit_quaternion_from_xyzw([f[4], f[5], f[6], f[7]]).unwrap(),
        )
        .inverse();
        let t = pose.translation.vector;
        let q = geometry::quaternion_xyzw(&pose.rotation);
        format!(
            "{},{},{},{},{},{},{},{}",
            f[0], t.x, t.y, t.z, q[0], q[1], q[2], q[3]
        )
    });
    let output = calibrate(dir.path(), "eye-to-hand", &inverted, &UNITS);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(message.contains("inverted"), "{message}");
    // One image fewer than poses.
    std::fs::remove_file(dir.path().join("frames/000019.png")).unwrap();
    let output = calibrate(
        dir.path(),
        "eye-to-hand",
        &dir.path().join("robot_poses.csv"),
        &UNITS,
    );
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("19 images") && message.contains("20 robot poses"),
        "{message}"
    );
}

#[test]
fn kuka_eye_in_hand_reproduces_the_reference_closed_form_and_states_its_spread() {
    let Some(folder) = shared_folder("data/real/handeye-ali2019-kuka2-eyeinhand") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let intrinsics = dir.path().join("kuka.yaml");
    let output = benchvision(&[
        "calibrate",
        "intrinsics",
        "--chessboard",
        "24x17",
        "--square",
        "0.015",
        "--input",
        &text(&folder.join("images")),
        "--out",
        &text(&intrinsics),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let out = dir.path().join("hand_eye.json");
    let output = benchvision(&[
        "calibrate",
        "hand-eye",
        "--setup",
        "eye-in-hand",
        "--chessboard",
        "24x17",
        "--square",
        "0.015",
        "--intrinsics",
        &text(&intrinsics),
        "--robot-poses",
        &text(&folder.join("RobotPosesVec.txt")),
        "--units",
        "m",
        "--rotation",
        "matrix",
        "--input",
        &text(&folder.join("images")),
        "--out",
        &text(&out),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    eprintln!("{}", stdout(&output));
    let result = json(&out);
    // The README's Park row (OpenCV 5.1): T_cam2gripper t = (0.0144,
    // −0.1079, −0.0819) m, rvec (−1.2074, 1.2836, −1.1828).
    let reference = Pose::from_parts(
        Translation3::new(0.0144, -0.1079, -0.0819),
        nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(
            -1.2074, 1.2836, -1.1828,
        )),
    );
    let park = result["closed_form"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["method"] == "Park–Martin")
        .unwrap();
    let park = pose(&park["camera"]["pose"]);
    let refined = pose(
        result["transforms"]
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["parent"] == "flange")
            .unwrap(),
    );
    let (park_mm, park_deg) = (
        1e3 * translation_error_m(&reference, &park),
        rotation_error_rad(&reference, &park).to_degrees(),
    );
    let (refined_mm, refined_deg) = (
        1e3 * translation_error_m(&reference, &refined),
        rotation_error_rad(&reference, &refined).to_degrees(),
    );
    eprintln!(
        "KUKA: our Park–Martin {park_mm:.2} mm / {park_deg:.3}° from the reference Park row, refined {refined_mm:.2} mm / {refined_deg:.3}°"
    );
    // The reference is rounded to 0.1 mm and 1e-4 rad (0.006°).
    assert!(park_mm < 0.3 && park_deg < 0.02);
    let spread_mm = result["target_spread"]["translation_mm"].as_f64().unwrap();
    let spread_deg = result["target_spread"]["rotation_deg"].as_f64().unwrap();
    eprintln!("KUKA: base_from_target spread {spread_mm:.2} mm / {spread_deg:.3}° (README: Park 0.67 mm / 0.045°)");
    assert!(refined_mm < 1.0 && refined_deg < 0.1);
    assert!(spread_mm < 1.0 && spread_deg < 0.1);
    assert_eq!(result["views_used"], 28);
}

#[test]
fn industrial_charuco_eye_to_hand_is_consistent_over_its_views() {
    let Some(folder) = shared_folder("data/real/handeye-industrialcal-charuco-eyetohand") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // cal_data.yaml: rows 7, cols 5 squares, 0.036195 / 0.018256 m,
    // DICT_6X6_250; its intrinsics have no distortion, so the lens is
    // calibrated from the same nine images first (as the README advises).
    let rig = dir.path().join("rig.toml");
    std::fs::write(
        &rig,
        "reference = \"board\"\n\n[[camera]]\nname = \"mako\"\nintrinsics = \"mako.yaml\"\n\n[[target]]\nname = \"board\"\nkind = \"charuco\"\ndictionary = \"DICT_6X6_250\"\nsquares = [5, 7]\nsquare_length = 0.036195\nmarker_length = 0.018256\n",
    )
    .unwrap();
    let output = benchvision(&[
        "calibrate",
        "intrinsics",
        "--rig",
        &text(&rig),
        "--target",
        "board",
        "--input",
        &text(&folder.join("images")),
        "--out",
        &text(&dir.path().join("mako.yaml")),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let out = dir.path().join("hand_eye.json");
    let output = benchvision(&[
        "calibrate",
        "hand-eye",
        "--setup",
        "eye-to-hand",
        "--rig",
        &text(&rig),
        "--camera",
        "mako",
        "--target",
        "board",
        "--robot-poses",
        &text(&folder.join("poses")),
        "--units",
        "m",
        "--rotation",
        "quat-xyzw",
        "--input",
        &text(&folder.join("images")),
        "--refine-lens",
        "--out",
        &text(&out),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    eprintln!("{}", stdout(&output));
    let result = json(&out);
    let spread_mm = result["target_spread"]["translation_mm"].as_f64().unwrap();
    let spread_deg = result["target_spread"]["rotation_deg"].as_f64().unwrap();
    assert!(dir.path().join("hand_eye.intrinsics.yaml").exists());
    // The README's Park row with recalibrated intrinsics (OpenCV 5.1):
    // base_from_camera t = (−0.0177, 1.2595, 0.2905) m, spread 0.20° /
    // 1.35 mm; the other methods 0.9–1.35 mm.
    let reference = nalgebra::Vector3::new(-0.0177, 1.2595, 0.2905);
    let camera = result["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["child"] == "mako")
        .unwrap();
    let ours = pose(camera).translation.vector;
    let offset_mm = 1e3 * (ours - reference).norm();
    eprintln!(
        "industrial: flange_from_board spread {spread_mm:.2} mm / {spread_deg:.3}° over {} views; base_from_camera {:.2} mm from the README's Park row",
        result["views_used"], offset_mm
    );
    assert_eq!(result["views_used"], 9);
    // The bar: 1 mm / 0.2° (lens refined with the hand-eye, the
    // robot's noise measured from the data).
    assert!(
        spread_mm <= 1.0 && spread_deg <= 0.2,
        "{spread_mm:.2} mm / {spread_deg:.3}°"
    );
    assert!(offset_mm < 8.0, "{offset_mm:.1} mm");
}

#[test]
fn given_target_poses_replace_the_images() {
    let dir = tempfile::tempdir().unwrap();
    render_hand_eye(dir.path(), 66, "eye-in-hand", &[]);
    // camera_from_board per frame from the renderer's truth, perturbed by
    // 0.2 mm / 0.02° as a detector would leave it.
    let truth = std::fs::read_to_string(dir.path().join("truth.jsonl")).unwrap();
    let mut csv = String::from("frame,x,y,z,qx,qy,qz,qw\n");
    for (index, line) in truth.lines().enumerate() {
        let record: Value = serde_json::from_str(line).unwrap();
        let board_from_cam = record["poses"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["child"] == "cam")
            .unwrap();
        let wobble = 2e-4 * if index % 2 == 0 { 1.0 } else { -1.0 };
        let delta =
            geometry::Tangent6::new(wobble, -wobble, wobble, 3.5e-4 * wobble / 2e-4, 0.0, 0.0);
        let camera_from_board = geometry::perturb(&pose(board_from_cam).inverse(), &delta);
        let t = camera_from_board.translation.vector;
        let q = geometry::quaternion_xyzw(&camera_from_board.rotation);
        csv += &format!(
            "{index},{},{},{},{},{},{},{}\n",
            t.x, t.y, t.z, q[0], q[1], q[2], q[3]
        );
    }
    let target_poses = dir.path().join("target_poses.csv");
    std::fs::write(&target_poses, csv).unwrap();
    let output = benchvision(&[
        "calibrate",
        "hand-eye",
        "--setup",
        "eye-in-hand",
        "--camera",
        "cam",
        "--target",
        "board",
        "--robot-poses",
        &text(&dir.path().join("robot_poses.csv")),
        "--units",
        "m",
        "--rotation",
        "quat-xyzw",
        "--target-poses",
        &text(&target_poses),
        "--target-pose-sigma-mm",
        "0.2",
        "--target-pose-sigma-deg",
        "0.02",
        "--out",
        &text(&dir.path().join("result.json")),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let (_, t_mm, r_deg) = errors(dir.path()).remove(0);
    eprintln!("from given target poses: {t_mm:.3} mm, {r_deg:.4}°");
    assert!(t_mm < 0.5 && r_deg < 0.05, "{t_mm:.3} mm, {r_deg:.4}°");
    let result = json(&dir.path().join("result.json"));
    assert_eq!(result["views_used"], 20);
    assert!(result["residual_px"]["rms"].is_null());
}

#[test]
fn a_lens_one_percent_off_is_refined_with_the_hand_eye() {
    let dir = tempfile::tempdir().unwrap();
    render_hand_eye(dir.path(), 67, "eye-in-hand", &[]);
    // The truth, then the camera's intrinsics file with fx and fy 1 % off.
    let true_lens = rig::Intrinsics::load(&dir.path().join("cam.yaml")).unwrap();
    let mut wrong = true_lens.clone();
    wrong.camera_matrix[(0, 0)] *= 1.01;
    wrong.camera_matrix[(1, 1)] *= 1.01;
    wrong
        .write_opencv_yaml(&dir.path().join("cam.yaml"))
        .unwrap();
    let output = calibrate(
        dir.path(),
        "eye-in-hand",
        &dir.path().join("robot_poses.csv"),
        &UNITS,
    );
    assert!(output.status.success(), "{}", stderr(&output));
    let (_, fixed_mm, _) = errors(dir.path()).remove(0);
    let mut refine = UNITS.to_vec();
    refine.push("--refine-lens");
    let output = calibrate(
        dir.path(),
        "eye-in-hand",
        &dir.path().join("robot_poses.csv"),
        &refine,
    );
    assert!(output.status.success(), "{}", stderr(&output));
    let (_, t_mm, r_deg) = errors(dir.path()).remove(0);
    let refined = rig::Intrinsics::load(&dir.path().join("result.intrinsics.yaml")).unwrap();
    let (fx, _, _, _) = refined.focal_and_centre();
    let (true_fx, _, _, _) = true_lens.focal_and_centre();
    let focal_error = (fx - true_fx).abs() / true_fx;
    eprintln!(
        "lens 1 % off: hand-eye {fixed_mm:.2} mm with it fixed, {t_mm:.3} mm / {r_deg:.4}° refined; fx {fx:.2} vs true {true_fx:.2} ({:.4} %)",
        100.0 * focal_error
    );
    assert!(
        fixed_mm > 1.0,
        "the wrong lens should cost millimetres: {fixed_mm:.3} mm"
    );
    assert!(t_mm <= 0.1 && r_deg <= 0.03, "{t_mm:.3} mm, {r_deg:.4}°");
    assert!(focal_error < 5e-4, "fx {fx:.2} vs {true_fx:.2}");
}
