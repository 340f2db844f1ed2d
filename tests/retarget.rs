//! End to end: a board registered to the robot from four noisy features,
//! then a trajectory taught on the board moved into the robot's frame and
//! back, against the known transform.

#![allow(clippy::unwrap_used)]

mod common;

use std::path::Path;

use common::{benchvision, stderr, text};
use geometry::Pose;
use nalgebra::{Point3, Quaternion, Translation3, UnitQuaternion, Vector3};

fn true_base_from_table() -> Pose {
    Pose::from_parts(
        Translation3::new(0.412, -0.305, 0.018),
        UnitQuaternion::from_euler_angles(0.01, -0.015, 1.9),
    )
}

/// Four fixture features on the board (metres, board frame) and the same
/// features as the robot touched them: exact plus a few tenths of a mm.
fn features() -> Vec<(&'static str, Point3<f64>, Point3<f64>)> {
    let in_table = [
        Point3::new(0.016, 0.016, 0.0),
        Point3::new(0.272, 0.016, 0.0),
        Point3::new(0.272, 0.176, 0.0),
        Point3::new(0.016, 0.176, 0.012),
    ];
    let touch_error_m = [
        Vector3::new(0.21e-3, -0.12e-3, 0.05e-3),
        Vector3::new(-0.15e-3, 0.18e-3, -0.22e-3),
        Vector3::new(0.09e-3, 0.25e-3, 0.14e-3),
        Vector3::new(-0.19e-3, -0.08e-3, 0.11e-3),
    ];
    ["hole_a", "hole_b", "hole_c", "pin_d"]
        .into_iter()
        .zip(in_table)
        .zip(touch_error_m)
        .map(|((name, p), e)| (name, p, true_base_from_table() * p + e))
        .collect()
}

fn write_points(path: &Path, features: &[(&str, Point3<f64>, Point3<f64>)]) {
    let mut csv = String::from("name,from_x,from_y,from_z,to_x,to_y,to_z\n");
    for (name, from, to) in features {
        csv += &format!(
            "{name},{},{},{},{},{},{}\n",
            from.x, from.y, from.z, to.x, to.y, to.z
        );
    }
    std::fs::write(path, csv).unwrap();
}

/// A short taught trajectory in the board's frame: `(t, table_from_tool, gripper)`.
fn taught() -> Vec<(f64, Pose, &'static str)> {
    (0..6)
        .map(|k| {
            let s = f64::from(k) / 5.0;
            let pose = Pose::from_parts(
                Translation3::new(0.05 + 0.2 * s, 0.1 - 0.05 * s, -0.12 + 0.02 * s),
                UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.1 * s, 0.8 * s),
            );
            (
                0.5 * f64::from(k),
                pose,
                if k < 3 { "open" } else { "closed" },
            )
        })
        .collect()
}

/// Rows of a trajectory CSV: `(t, pose, gripper)`, by column name.
fn read_trajectory(path: &Path) -> Vec<(f64, Pose, String)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            let value = |name: &str| -> f64 { fields[at(name)].parse().unwrap() };
            let rotation = UnitQuaternion::from_quaternion(Quaternion::new(
                value("qw"),
                value("qx"),
                value("qy"),
                value("qz"),
            ));
            (
                value("t"),
                Pose::from_parts(
                    Translation3::new(value("x"), value("y"), value("z")),
                    rotation,
                ),
                fields[at("gripper")].to_string(),
            )
        })
        .collect()
}

#[test]
fn registers_four_noisy_features_and_moves_a_taught_trajectory_into_the_robot_frame() {
    let dir = tempfile::tempdir().unwrap();
    let points = dir.path().join("features.csv");
    write_points(&points, &features());
    let result = dir.path().join("base_from_table.json");
    let output = benchvision(&[
        "register",
        "--points",
        &text(&points),
        "--from",
        "table",
        "--to",
        "base",
        "--sigma-mm",
        "0.3",
        "--out",
        &text(&result),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    assert_eq!(json["kind"], "registration");
    let transform = &json["transforms"][0];
    assert_eq!(
        (&transform["parent"], &transform["child"]),
        (&"base".into(), &"table".into())
    );
    assert_eq!(transform["covariance"].as_array().unwrap().len(), 36);
    let number = |v: &serde_json::Value| v.as_f64().unwrap();
    let t: Vec<f64> = transform["translation"]
        .as_array()
        .unwrap()
        .iter()
        .map(number)
        .collect();
    let q: Vec<f64> = transform["rotation"]
        .as_array()
        .unwrap()
        .iter()
        .map(number)
        .collect();
    let registered = Pose::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2])),
    );
    let truth = true_base_from_table();
    let translation_error_mm = 1e3 * geometry::translation_error_m(&truth, &registered);
    let rotation_error_deg = geometry::rotation_error_rad(&truth, &registered).to_degrees();
    eprintln!("registration error: {translation_error_mm:.3} mm, {rotation_error_deg:.4} deg");
    assert!(translation_error_mm < 0.6, "{translation_error_mm} mm");
    assert!(rotation_error_deg < 0.2, "{rotation_error_deg} deg");
    // The stated covariance covers the actual error.
    let covariance: Vec<f64> = transform["covariance"]
        .as_array()
        .unwrap()
        .iter()
        .map(number)
        .collect();
    let estimate = geometry::PoseWithCovariance::new(
        registered,
        nalgebra::Matrix6::from_row_slice(&covariance),
    );
    let nees = geometry::nees(&truth, &estimate).unwrap();
    assert!(
        nees < 22.5,
        "NEES {nees} beyond the 99.9 % bound of chi-square(6)"
    );
    assert!(number(&json["residual_m"]["rms"]) < 0.5e-3);
    let names: Vec<&str> = json["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["hole_a", "hole_b", "hole_c", "pin_d"]);

    // The taught trajectory, in the board's frame, with a column to pass through.
    let taught_csv = dir.path().join("taught_on_board.csv");
    let mut csv = String::from("t,x,y,z,qx,qy,qz,qw,gripper\n");
    for (t, pose, gripper) in taught() {
        let p = pose.translation.vector;
        let q = pose.rotation.quaternion();
        csv += &format!(
            "{t},{},{},{},{},{},{},{},{gripper}\n",
            p.x, p.y, p.z, q.i, q.j, q.k, q.w
        );
    }
    std::fs::write(&taught_csv, csv).unwrap();
    let in_robot = dir.path().join("for_robot.csv");
    let output = benchvision(&[
        "retarget",
        "--trajectory",
        &text(&taught_csv),
        "--transform",
        &text(&result),
        "--direction",
        "board-to-robot",
        "--out",
        &text(&in_robot),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let moved = read_trajectory(&in_robot);
    assert_eq!(moved.len(), taught().len());
    let mut worst_mm: f64 = 0.0;
    for ((t, table_from_tool, gripper), (t_out, base_from_tool, gripper_out)) in
        taught().iter().zip(&moved)
    {
        assert_eq!(t, t_out);
        assert_eq!(gripper, gripper_out);
        // Exactly the registered transform …
        let expected = registered * table_from_tool;
        assert!(geometry::translation_error_m(&expected, base_from_tool) < 1e-9);
        assert!(geometry::rotation_error_rad(&expected, base_from_tool) < 1e-9);
        // … and within the registration's error of the truth.
        let truly = truth * table_from_tool;
        worst_mm = worst_mm.max(1e3 * geometry::translation_error_m(&truly, base_from_tool));
        assert!(geometry::rotation_error_rad(&truly, base_from_tool).to_degrees() < 0.2);
    }
    eprintln!("trajectory in the robot frame: worst {worst_mm:.3} mm from the truth");
    assert!(worst_mm < 1.0, "{worst_mm} mm");

    // And back: robot to board gives the taught poses again.
    let back = dir.path().join("back_on_board.csv");
    let output = benchvision(&[
        "retarget",
        "--trajectory",
        &text(&in_robot),
        "--transform",
        &text(&result),
        "--direction",
        "robot-to-board",
        "--out",
        &text(&back),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    for ((_, taught_pose, _), (_, back_pose, _)) in taught().iter().zip(read_trajectory(&back)) {
        assert!(geometry::translation_error_m(taught_pose, &back_pose) < 1e-9);
        assert!(geometry::rotation_error_rad(taught_pose, &back_pose) < 1e-9);
    }
}

#[test]
fn bad_trajectory_and_feature_files_are_named_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let points = dir.path().join("features.csv");
    write_points(&points, &features());
    let result = dir.path().join("result.json");
    let output = benchvision(&[
        "register",
        "--points",
        &text(&points),
        "--from",
        "table",
        "--to",
        "base",
        "--out",
        &text(&result),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));

    let trajectory = dir.path().join("taught.csv");
    std::fs::write(
        &trajectory,
        "t,x,y,z,qx,qy,qz,qw\n0,0.1,0.2,0.3,0,0,0,1\n0.5,0.1,oops,0.3,0,0,0,1\n",
    )
    .unwrap();
    let output = benchvision(&[
        "retarget",
        "--trajectory",
        &text(&trajectory),
        "--transform",
        &text(&result),
        "--direction",
        "board-to-robot",
        "--out",
        &text(&dir.path().join("out.csv")),
    ]);
    assert!(!output.status.success());
    let message = stderr(&output);
    assert!(
        message.contains("taught.csv line 3") && message.contains("column y"),
        "{message}"
    );

    std::fs::write(&trajectory, "t,x,y,z,qx,qy,qz\n0,0.1,0.2,0.3,0,0,0\n").unwrap();
    let output = benchvision(&[
        "retarget",
        "--trajectory",
        &text(&trajectory),
        "--transform",
        &text(&result),
        "--direction",
        "board-to-robot",
        "--out",
        &text(&dir.path().join("out.csv")),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("no column \"qw\""),
        "{}",
        stderr(&output)
    );

    std::fs::write(
        &trajectory,
        "t,x,y,z,qx,qy,qz,qw\n0,0.1,0.2,0.3,0,0,0,0.5\n",
    )
    .unwrap();
    let output = benchvision(&[
        "retarget",
        "--trajectory",
        &text(&trajectory),
        "--transform",
        &text(&result),
        "--direction",
        "robot-to-board",
        "--out",
        &text(&dir.path().join("out.csv")),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("not a unit quaternion"),
        "{}",
        stderr(&output)
    );

    // Two features cannot fix a transform; a feature 8 mm off is refused.
    let two = dir.path().join("two.csv");
    write_points(&two, &features()[..2]);
    let output = benchvision(&[
        "register",
        "--points",
        &text(&two),
        "--from",
        "table",
        "--to",
        "base",
        "--out",
        &text(&dir.path().join("two.json")),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("at least 3"),
        "{}",
        stderr(&output)
    );
    assert!(!dir.path().join("two.json").exists());
    let mut misplaced = features();
    misplaced[2].2 += Vector3::new(0.008, 0.0, 0.0);
    let bad = dir.path().join("misplaced.csv");
    write_points(&bad, &misplaced);
    let output = benchvision(&[
        "register",
        "--points",
        &text(&bad),
        "--from",
        "table",
        "--to",
        "base",
        "--out",
        &text(&dir.path().join("bad.json")),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("no result written"),
        "{}",
        stderr(&output)
    );
    assert!(!dir.path().join("bad.json").exists());

    let broken = dir.path().join("broken.csv");
    std::fs::write(
        &broken,
        "name,from_x,from_y,from_z,to_x,to_y,to_z\na,0,0,0,1,1,1\nb,0.1,x,0,1,1,1\n",
    )
    .unwrap();
    let output = benchvision(&[
        "register",
        "--points",
        &text(&broken),
        "--from",
        "table",
        "--to",
        "base",
        "--out",
        &text(&dir.path().join("broken.json")),
    ]);
    assert!(!output.status.success());
    assert!(
        stderr(&output).contains("broken.csv line 3"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn registers_pixels_and_depth_of_a_distorted_camera() {
    let dir = tempfile::tempdir().unwrap();
    let intrinsics = dir.path().join("front.yaml");
    std::fs::write(
        &intrinsics,
        "%YAML:1.0\n---\nimage_width: 1920\nimage_height: 1080\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1400., 0., 955., 0., 1398., 542., 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.12, 0.06, 2e-4, -1e-4, -0.01 ]\n",
    )
    .unwrap();
    let camera = rig::Intrinsics::load(&intrinsics).unwrap().camera_model();
    // base_from_front: the camera looks down at the table from 1 m.
    let base_from_front = Pose::from_parts(
        Translation3::new(0.3, 0.1, 1.0),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.05, 0.3),
    );
    let mut csv = String::from("name,u,v,depth,to_x,to_y,to_z\n");
    for (k, in_front) in [
        Point3::new(-0.3, -0.2, 1.0),
        Point3::new(0.35, -0.15, 1.05),
        Point3::new(0.25, 0.22, 0.95),
        Point3::new(-0.28, 0.18, 1.02),
        Point3::new(0.0, 0.0, 0.9),
    ]
    .iter()
    .enumerate()
    {
        let pixel = camera.project(in_front).unwrap();
        let in_base = base_from_front * in_front;
        csv += &format!(
            "f{k},{},{},{},{},{},{}\n",
            pixel.x, pixel.y, in_front.z, in_base.x, in_base.y, in_base.z
        );
    }
    let points = dir.path().join("seen.csv");
    std::fs::write(&points, csv).unwrap();
    let result = dir.path().join("base_from_front.json");
    let output = benchvision(&[
        "register",
        "--points",
        &text(&points),
        "--pixels",
        "--intrinsics",
        &text(&intrinsics),
        "--from",
        "front",
        "--to",
        "base",
        "--out",
        &text(&result),
    ]);
    assert!(output.status.success(), "{}", stderr(&output));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&result).unwrap()).unwrap();
    assert!(json["residual_m"]["max"].as_f64().unwrap() < 1e-9, "{json}");
    let t = &json["transforms"][0]["translation"];
    let found = Vector3::new(
        t[0].as_f64().unwrap(),
        t[1].as_f64().unwrap(),
        t[2].as_f64().unwrap(),
    );
    assert!((found - base_from_front.translation.vector).norm() < 1e-9);
}
