//! The SAHR benchmark scene: the 9×6 ChArUco table board, the right and left
//! robot bases (marker squares of DICT_4X4_250 and DICT_6X6_250) and the
//! watch base (DICT_7X7_250 on a raised, slightly tilted base), with clutter
//! on the table, optional occluder cards, and a random camera per frame.
//!
//! # Placement (table frame, metres)
//! - `table` board at x ∈ [0, 0.288], y ∈ [0, 0.192] (its own frame), on a
//!   white sheet with an 8 mm margin; the table top is 2 mm below it
//!   (z = +0.002, "up" being −z).
//! - `robot_right` centred near (0.75, 0.10), `robot_left` near (−0.45, 0.10),
//!   `watch` near (0.15, 0.45) on a base 0.02–0.04 m high; each ±3 cm, yaw
//!   ±10°, the watch tilted up to ±2°. A square's frame faces +z, so lying
//!   face-up `table_from_square = T(x, y, z) · tilt · Rx(π) · Rz(yaw)`.
//!   Each marker is printed on its own white card (0.161, 0.134 and 0.070 m
//!   for the 0.140, 0.104 and 0.0535 m markers, the benchmark's sheet
//!   squares).
//! - The camera ("front") looks at a point near the scene centre from 0.9–1.8
//!   m to the board centre, 35–75° above the table, from the +y side (the
//!   side a person reading the board stands on), its x axis roughly
//!   horizontal (roll ±5°).
//!
//! # Randomness
//! Intrinsics and the table texture are drawn once per sequence; targets,
//! clutter, occluders, the camera pose, lighting, blur and sample jitter once
//! per frame (or once for the whole sequence with `static_camera`); sensor
//! noise always per frame.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use geometry::Pose;
use image::GrayImage;
use nalgebra::{Matrix3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rig::{
    CharucoLayout, CharucoSpec, Dictionary, FrameRecord, Intrinsics, RigFile, TargetGeometry,
    TargetSpec,
};

use crate::markers::{MarkerBits, MarkerPrint};
use crate::material::{CharucoPrint, MarkerCard, Material, SmoothNoise};
use crate::presets::check_psf_sigma;
use crate::presets::sequence_writer::SequenceWriter;
use crate::render::{render, Illumination, RenderSettings};
use crate::scene::{Extent, PlanarObject, Scene, SceneView};
use crate::seeding::{stream, uniform, Purpose};
use crate::truth::{truth_record, visible_markers, TruthFrame};
use crate::{CameraModel, DatasetError, RayMap};

/// The camera's name in the rig.
pub const CAMERA_NAME: &str = "front";
/// Height of the table top below the board's print (the table is at
/// z = +0.002 in the table frame).
const TABLE_TOP_Z: f64 = 0.002;
/// The white paper margin around the printed ChArUco pattern.
const BOARD_MARGIN_M: f64 = 0.008;
/// The table top's outline in the table frame.
const TABLE_REGION: [f64; 4] = [-1.1, -0.6, 1.4, 1.0];

/// The random ranges of the camera pose.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewRanges {
    /// Distance from the camera centre to the board centre, metres.
    pub distance_m: (f64, f64),
    /// Elevation of the camera above the table plane, seen from the board
    /// centre, degrees.
    pub elevation_deg: (f64, f64),
    /// Azimuth about the table's up axis, degrees: the camera sits at
    /// `board_centre + d·(cos e·cos a, cos e·sin a, −sin e)`; 90° is the +y
    /// side (the front of the board).
    pub azimuth_deg: (f64, f64),
    /// Roll about the optical axis, ± degrees.
    pub roll_deg: f64,
    /// Table (x, y) the camera looks at, before jitter.
    pub look_at: [f64; 2],
    /// ± jitter of the look-at point along table x and y, metres.
    pub look_at_jitter_m: [f64; 2],
}

impl Default for ViewRanges {
    fn default() -> Self {
        ViewRanges {
            distance_m: (0.9, 1.8),
            elevation_deg: (35.0, 75.0),
            azimuth_deg: (65.0, 115.0),
            roll_deg: 5.0,
            look_at: [0.15, 0.15],
            look_at_jitter_m: [0.12, 0.08],
        }
    }
}

/// Options of the SAHR scene.
#[derive(Debug, Clone, PartialEq)]
pub struct SahrOptions {
    /// Frames to write (for [`write_scene`]).
    pub frames: u32,
    /// The seed of everything random.
    pub seed: u64,
    /// A realistic random lens distortion (k1 ∈ [−0.15, 0.05], k2 ∈ [−0.05,
    /// 0.1], |p1|, |p2| ≤ 5e-4, k3 = 0) instead of none.
    pub distortion: bool,
    /// The ChArUco layout of the table board (the benchmark's sheet is
    /// `Legacy`).
    pub layout: CharucoLayout,
    /// The same camera pose, targets, clutter, lighting and blur in every
    /// frame: only the sensor noise changes (the noiseless images are
    /// identical).
    pub static_camera: bool,
    /// Per marker square and frame, the probability that an occluder card a
    /// few centimetres above it covers exactly one of its four markers.
    pub occlude_one_marker: f64,
    /// Per frame, the probability that `robot_left`, and independently
    /// `watch`, is not in the scene at all.
    pub absent_probability: f64,
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// The frames as a lower-resolution camera of the same lens sees them:
    /// rendered at `image_width`×`image_height`, then area-downscaled to
    /// this size, with the intrinsics scaled about the pixel centres
    /// (`fx·s`, `(cx + ½)·s − ½`; the distortion is unchanged). `None`
    /// keeps the rendered size.
    pub output_size: Option<(u32, u32)>,
    /// Range of the focal length (fx = fy), pixels.
    pub focal_px: (f64, f64),
    /// Ranges of the camera pose.
    pub view: ViewRanges,
    /// Random placement offsets of the targets (±3 cm, ±10° yaw, watch tilt
    /// ±2°); without it every target sits at its nominal place.
    pub placement_jitter: bool,
    /// Random rectangles, discs, stripes and black-bordered frames on the
    /// table, away from the targets.
    pub clutter: bool,
    /// Supersamples per axis of the pixels crossed by object outlines (the
    /// renderer's `edge_samples_per_axis`; every other pixel is shaded
    /// exactly, see [`RenderSettings`]).
    pub edge_samples_per_axis: u32,
    /// The Gaussian PSF's σ in pixels; `None` draws it in [0.6, 1.1] per
    /// frame; `Some(0.0)` disables blur.
    pub psf_sigma_px: Option<f64>,
    /// Read and shot noise; without it the image is the rounded radiance.
    pub sensor_noise: bool,
    /// Markers of the three squares stuck down by hand: each displaced and
    /// turned at random (fixed for the sequence), while `rig.toml` still
    /// describes the nominal squares. The truth then follows the contract's
    /// surveyed-square frame: the nominal square fitted to the real marker
    /// centres (Kabsch).
    pub misplaced_markers: Option<MarkerMisplacement>,
    /// `robot_right` slides along the table's x axis during the sequence
    /// (for temporal filters: lag, settling, jitter at rest).
    pub slide: Option<Slide>,
    /// The watch base carried by hand about its place (a smooth 6-DoF
    /// wobble), for audits against motion capture; use with a static camera.
    pub hand_motion: Option<HandMotion>,
    /// Marker squares printed in another dictionary than the benchmark's:
    /// `(square name, dictionary name)`, e.g. `("robot_right", "tag36h11")`
    /// (AprilTag families drawn upright as libapriltag draws them, the
    /// marker's black square `marker_length` across as before).
    pub square_dictionaries: Vec<(String, String)>,
}

/// The watch base lifted and turned by hand: sums of sines at unrelated
/// frequencies, so no two instants look alike (the clock offset to a mocap
/// stream is then unique) and the rotations span all three axes (so the
/// mocap world's rotation is observable). Frame `f` is at time `f / fps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandMotion {
    pub fps: f64,
    /// Amplitude along the table's x and y, metres.
    pub shift_m: f64,
    /// Highest lift above the resting place, metres.
    pub lift_m: f64,
    /// Amplitude of the tilts about the table's x and y axes, degrees.
    pub tilt_deg: f64,
    /// Amplitude of the turn about the vertical, degrees.
    pub turn_deg: f64,
}

impl HandMotion {
    /// ±2 cm, up to 2 cm lifted, ±12° tilts, ±25° turn, periods 2–4 s.
    pub fn watch_in_hand(fps: f64) -> HandMotion {
        HandMotion {
            fps,
            shift_m: 0.02,
            lift_m: 0.02,
            tilt_deg: 12.0,
            turn_deg: 25.0,
        }
    }

    /// `table_from_watch` at `time_s`, given where it rests.
    pub fn table_from_watch(&self, resting: &Pose, time_s: f64) -> Pose {
        let t = time_s;
        let shift = Vector3::new(
            self.shift_m * (2.0 * PI * t / 3.1).sin(),
            self.shift_m * (2.0 * PI * t / 2.3 + 0.7).sin(),
            // Up is −z: the table frame's z points into the table.
            -0.5 * self.lift_m * (1.0 - (2.0 * PI * t / 2.7).cos()),
        );
        let turn = Vector3::new(
            self.tilt_deg.to_radians() * (2.0 * PI * t / 1.9 + 0.3).sin(),
            self.tilt_deg.to_radians() * (2.0 * PI * t / 2.9 + 1.1).sin(),
            self.turn_deg.to_radians() * (2.0 * PI * t / 3.7).sin(),
        );
        Pose::from_parts(
            Translation3::from(resting.translation.vector + shift),
            UnitQuaternion::from_scaled_axis(turn) * resting.rotation,
        )
    }
}

/// A slide of `robot_right`: at rest, then `distance_m` along the table's
/// x axis over `duration_secs` with a smooth (half-cosine) profile, then at
/// rest again; frame `f` is at time `f / fps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slide {
    pub distance_m: f64,
    pub start_secs: f64,
    pub duration_secs: f64,
    pub fps: f64,
}

impl Slide {
    /// The slide: 10 cm in 0.8 s, starting after 1 s, at 30 Hz.
    pub fn ten_centimetres() -> Slide {
        Slide {
            distance_m: 0.1,
            start_secs: 1.0,
            duration_secs: 0.8,
            fps: 30.0,
        }
    }

    /// How far the base has slid at frame `frame`, metres.
    pub fn offset_m(&self, frame: u64) -> f64 {
        let t = frame as f64 / self.fps;
        let s = ((t - self.start_secs) / self.duration_secs).clamp(0.0, 1.0);
        0.5 * self.distance_m * (1.0 - (PI * s).cos())
    }
}

/// How far hand-stuck markers stray from the nominal square.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MarkerMisplacement {
    /// Largest displacement of a marker centre in the square's plane, metres.
    pub max_shift_m: f64,
    /// Largest in-plane turn of a marker, degrees.
    pub max_yaw_deg: f64,
    /// Largest tilt out of the plane, degrees (a marker stuck on a bump).
    pub max_tilt_deg: f64,
}

impl Default for SahrOptions {
    fn default() -> Self {
        SahrOptions {
            frames: 10,
            seed: 0,
            distortion: false,
            layout: CharucoLayout::Legacy,
            static_camera: false,
            occlude_one_marker: 0.0,
            absent_probability: 0.0,
            image_width: 1920,
            image_height: 1080,
            output_size: None,
            focal_px: (1300.0, 1500.0),
            view: ViewRanges::default(),
            placement_jitter: true,
            clutter: true,
            edge_samples_per_axis: 8,
            psf_sigma_px: None,
            sensor_noise: true,
            misplaced_markers: None,
            slide: None,
            hand_motion: None,
            square_dictionaries: Vec::new(),
        }
    }
}

/// Everything one frame is made of, before rendering.
#[derive(Debug, Clone, PartialEq)]
pub struct SahrFrameSetup {
    /// Frame index.
    pub frame: u64,
    /// The objects.
    pub scene: Scene,
    /// The camera's pose, `table_from_front` (OpenCV camera frame).
    pub table_from_front: Pose,
    /// The targets present in this frame, in rig order, with
    /// `table_from_<target>` (the table board first, as identity).
    pub targets: Vec<(String, Pose)>,
    /// The markers covered by an occluder card: `(target, marker id)`.
    pub occluded: Vec<(String, u32)>,
    /// Lighting, blur, noise and sampling of the frame.
    pub settings: RenderSettings,
}

/// A rendered frame with its truth.
#[derive(Debug, Clone)]
pub struct SahrFrame {
    /// The 8-bit gray image.
    pub image: GrayImage,
    /// Its truth line.
    pub truth: TruthFrame,
    /// What was rendered.
    pub setup: SahrFrameSetup,
}

/// What [`write_scene`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSummary {
    /// `out_dir/rig.toml`.
    pub rig_path: PathBuf,
    /// `out_dir/front.yaml`.
    pub intrinsics_path: PathBuf,
    /// `out_dir/truth.jsonl`.
    pub truth_path: PathBuf,
    /// `out_dir/frames/000000.png`, ….
    pub frame_paths: Vec<PathBuf>,
}

/// Per marker-square target: the rig entry and the physical card.
struct SquareTarget {
    name: &'static str,
    dictionary: &'static str,
    marker_length_m: f64,
    side_m: f64,
    /// Edge of the white card each marker is printed on.
    card_m: f64,
    nominal_centre: [f64; 2],
}

const SQUARES: [SquareTarget; 3] = [
    SquareTarget {
        name: "robot_right",
        dictionary: "DICT_4X4_250",
        marker_length_m: 0.140,
        side_m: 0.50,
        card_m: 0.161,
        nominal_centre: [0.75, 0.10],
    },
    SquareTarget {
        name: "robot_left",
        dictionary: "DICT_6X6_250",
        marker_length_m: 0.104,
        side_m: 0.40,
        card_m: 0.134,
        nominal_centre: [-0.45, 0.10],
    },
    SquareTarget {
        name: "watch",
        dictionary: "DICT_7X7_250",
        marker_length_m: 0.0535,
        side_m: 0.12,
        card_m: 0.070,
        nominal_centre: [0.15, 0.45],
    },
];

/// Half the edge of the watch base's top face.
const WATCH_BASE_HALF_M: f64 = 0.105;

/// The board of the rig.
fn table_board(layout: CharucoLayout) -> CharucoSpec {
    CharucoSpec {
        squares_x: 9,
        squares_y: 6,
        square_length_m: 0.032,
        marker_length_m: 0.0265,
        layout,
    }
}

pub(crate) fn dictionary(name: &str) -> Result<Dictionary, DatasetError> {
    Dictionary::from_name(name)
        .ok_or_else(|| DatasetError::invalid("dictionary", format!("{name} is unknown")))
}

/// The rig's targets, in rig order: `table`, `robot_right`, `robot_left`,
/// `watch`.
pub fn sahr_targets(layout: CharucoLayout) -> Result<Vec<TargetSpec>, DatasetError> {
    sahr_targets_with(layout, &[])
}

/// The dictionary of square `square`: its override, else the benchmark's.
fn square_dictionary<'a>(square: &'a SquareTarget, overrides: &'a [(String, String)]) -> &'a str {
    overrides
        .iter()
        .find(|(name, _)| name == square.name)
        .map_or(square.dictionary, |(_, dictionary)| dictionary.as_str())
}

/// Checks that every override names a square of the rig and a dictionary.
fn check_square_dictionaries(overrides: &[(String, String)]) -> Result<(), DatasetError> {
    for (name, dictionary_name) in overrides {
        if !SQUARES.iter().any(|square| square.name == name) {
            return Err(DatasetError::invalid(
                "square dictionary",
                format!(
                    "{name} is not a marker square of the scene (robot_right, robot_left, watch)"
                ),
            ));
        }
        dictionary(dictionary_name)?;
    }
    Ok(())
}

/// [`sahr_targets`] with some squares in other dictionaries
/// ([`SahrOptions::square_dictionaries`]).
pub fn sahr_targets_with(
    layout: CharucoLayout,
    square_dictionaries: &[(String, String)],
) -> Result<Vec<TargetSpec>, DatasetError> {
    check_square_dictionaries(square_dictionaries)?;
    let mut targets = vec![TargetSpec {
        name: "table".into(),
        dictionary: dictionary("DICT_5X5_1000")?,
        geometry: TargetGeometry::Charuco(table_board(layout)),
    }];
    for square in &SQUARES {
        targets.push(TargetSpec {
            name: square.name.into(),
            dictionary: dictionary(square_dictionary(square, square_dictionaries))?,
            geometry: TargetGeometry::MarkerSquare {
                ids: [0, 1, 2, 3],
                marker_length_m: square.marker_length_m,
                side_m: square.side_m,
            },
        });
    }
    Ok(targets)
}

/// The `rig.toml` of the scene: reference `table`, camera `front` with
/// intrinsics `front.yaml`, and the four targets.
pub fn sahr_rig_file(layout: CharucoLayout) -> Result<RigFile, DatasetError> {
    sahr_rig_file_with(layout, &[])
}

/// [`sahr_rig_file`] with some squares in other dictionaries.
pub fn sahr_rig_file_with(
    layout: CharucoLayout,
    square_dictionaries: &[(String, String)],
) -> Result<RigFile, DatasetError> {
    check_square_dictionaries(square_dictionaries)?;
    let mut targets = vec![charuco_target_json(
        "table",
        "DICT_5X5_1000",
        &table_board(layout),
    )];
    for square in &SQUARES {
        targets.push(serde_json::json!({
            "name": square.name, "kind": "marker_square",
            "dictionary": square_dictionary(square, square_dictionaries),
            "ids": [0, 1, 2, 3], "marker_length": square.marker_length_m, "side": square.side_m,
        }));
    }
    let value = serde_json::json!({
        "reference": "table",
        "camera": [{"name": CAMERA_NAME, "intrinsics": "front.yaml"}],
        "target": targets,
    });
    serde_json::from_value(value)
        .map_err(|error| DatasetError::invalid("rig file", error.to_string()))
}

/// The `rig.toml` table of a ChArUco target.
pub(crate) fn charuco_target_json(
    name: &str,
    dictionary: &str,
    board: &CharucoSpec,
) -> serde_json::Value {
    let layout_name = match board.layout {
        CharucoLayout::OpenCv => "opencv",
        CharucoLayout::Legacy => "legacy",
    };
    serde_json::json!({
        "name": name, "kind": "charuco", "dictionary": dictionary,
        "squares": [board.squares_x, board.squares_y],
        "square_length": board.square_length_m, "marker_length": board.marker_length_m,
        "layout": layout_name,
    })
}

/// A ChArUco board printed on white paper with a [`BOARD_MARGIN_M`] margin,
/// lying in its target frame's z = 0 plane at `pose`, carrying `target`.
pub(crate) fn charuco_board_object(
    target: &TargetSpec,
    board: &CharucoSpec,
    bits: &BTreeMap<u32, MarkerBits>,
    (black, white): (f32, f32),
    pose: Pose,
) -> Result<PlanarObject, DatasetError> {
    let print = CharucoPrint::new(
        board,
        &target.markers(),
        |id| {
            bits.get(&id).cloned().ok_or_else(|| {
                DatasetError::invalid(&target.name, format!("no cells for marker {id}"))
            })
        },
        black,
        white,
    )?;
    let width = f64::from(board.squares_x) * board.square_length_m;
    let height = f64::from(board.squares_y) * board.square_length_m;
    let mut board_object = PlanarObject::new(
        format!("{} board", target.name),
        pose,
        Extent::rectangle(
            [-BOARD_MARGIN_M, -BOARD_MARGIN_M],
            [width + BOARD_MARGIN_M, height + BOARD_MARGIN_M],
        ),
        Material::Charuco(Box::new(print)),
    );
    board_object.carries = Some(target.name.clone());
    Ok(board_object)
}

/// The random lighting, blur and sensor of a frame (the illumination
/// gradient centred on `centre`), drawn from `rng`; the sensor noise from
/// the frame's own stream.
pub(crate) fn draw_settings(
    rng: &mut ChaCha8Rng,
    seed: u64,
    frame: u64,
    centre: [f64; 2],
    edge_samples_per_axis: u32,
    psf_sigma_px: Option<f64>,
    sensor_noise: bool,
) -> RenderSettings {
    let direction = rng.gen_range(0.0..2.0 * PI);
    let strength = rng.gen_range(0.1..0.2);
    let psf = rng.gen_range(0.6..1.1);
    let read_noise = rng.gen_range(1.5..3.0);
    let shot_noise = rng.gen_range(0.1..0.2);
    RenderSettings {
        samples_per_axis: 4,
        edge_samples_per_axis,
        adaptive: true,
        gain: rng.gen_range(180.0..215.0),
        offset: rng.gen_range(4.0..12.0),
        illumination: Illumination {
            centre,
            gradient_per_m: [strength * direction.cos(), strength * direction.sin()],
            max_deviation: 0.15,
        },
        background_albedo: rng.gen_range(0.15f32..0.3),
        psf_sigma_px: psf_sigma_px.unwrap_or(psf),
        read_noise: if sensor_noise { read_noise } else { 0.0 },
        shot_noise: if sensor_noise { shot_noise } else { 0.0 },
        seed: stream(seed, Purpose::Sensor, frame).gen(),
        jitter_seed: rng.gen(),
    }
}

/// The square `target` with its markers really placed: each moved and turned
/// at random, then the whole set moved rigidly so that the nominal square
/// fits the real centres best — the frame a survey recovers.
fn misplaced(
    target: &TargetSpec,
    misplacement: &MarkerMisplacement,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<TargetSpec, DatasetError> {
    use nalgebra::{Translation3, UnitQuaternion, Vector3};
    let nominal = target.placements();
    let mut moved = Vec::new();
    for placement in &nominal {
        let angle = rng.gen_range(0.0..std::f64::consts::TAU);
        let distance = misplacement.max_shift_m * rng.gen_range(0.0f64..1.0).sqrt();
        let yaw = rng
            .gen_range(-misplacement.max_yaw_deg..=misplacement.max_yaw_deg)
            .to_radians();
        let tilt_axis = rng.gen_range(0.0..std::f64::consts::TAU);
        let tilt = rng.gen_range(0.0..=misplacement.max_tilt_deg).to_radians();
        let offset = Pose::from_parts(
            Translation3::new(distance * angle.cos(), distance * angle.sin(), 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
                * UnitQuaternion::from_scaled_axis(
                    Vector3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0) * tilt,
                ),
        );
        moved.push(rig::MarkerPlacement {
            target_from_marker: offset * placement.target_from_marker,
            ..placement.clone()
        });
    }
    let centres = |placements: &[rig::MarkerPlacement]| -> Vec<nalgebra::Point3<f64>> {
        placements
            .iter()
            .map(|p| p.target_from_marker * nalgebra::Point3::origin())
            .collect()
    };
    let Some(nominal_from_moved) = geometry::rigid_fit(&centres(&moved), &centres(&nominal)) else {
        return Err(DatasetError::invalid(
            "misplaced markers",
            "degenerate square",
        ));
    };
    for placement in &mut moved {
        placement.target_from_marker = nominal_from_moved * placement.target_from_marker;
    }
    Ok(TargetSpec {
        geometry: TargetGeometry::MarkerSet(moved),
        ..target.clone()
    })
}

/// A sequence of the SAHR scene: its camera (with the ray map computed once)
/// and the marker patterns, ready to render any frame.
#[derive(Debug, Clone)]
pub struct SahrRenderer {
    options: SahrOptions,
    /// The camera the frames are seen with (scaled when
    /// [`SahrOptions::output_size`] is set).
    camera: CameraModel,
    /// The camera the scene is rendered with.
    render_camera: CameraModel,
    rays: RayMap,
    targets: Vec<TargetSpec>,
    /// Per target (rig order), per marker id, its cells.
    bits: Vec<BTreeMap<u32, MarkerBits>>,
    table_texture: SmoothNoise,
}

impl SahrRenderer {
    /// Draws the sequence's intrinsics and table texture and prepares the
    /// camera's ray map.
    pub fn new(options: &SahrOptions) -> Result<SahrRenderer, DatasetError> {
        validate(options)?;
        let intrinsics = draw_intrinsics(
            options.seed,
            (options.image_width, options.image_height),
            options.focal_px,
            options.distortion,
        )?;
        let render_camera = CameraModel::from_intrinsics(&intrinsics)?;
        let rays = RayMap::new(&render_camera)?;
        let camera = match options.output_size {
            Some(size) => CameraModel::from_intrinsics(&downscaled_intrinsics(&intrinsics, size))?,
            None => render_camera.clone(),
        };
        let mut targets = sahr_targets_with(options.layout, &options.square_dictionaries)?;
        if let Some(misplacement) = options.misplaced_markers {
            let mut rng = stream(options.seed, Purpose::Placement, 0);
            for target in targets.iter_mut().skip(1) {
                *target = misplaced(target, &misplacement, &mut rng)?;
            }
        }
        let mut bits = Vec::new();
        for target in &targets {
            let mut of_target = BTreeMap::new();
            for id in target.marker_ids() {
                of_target.insert(id, MarkerBits::of(&target.dictionary, id)?);
            }
            bits.push(of_target);
        }
        let mut rng = stream(options.seed, Purpose::Table, 0);
        let base = rng.gen_range(0.48f32..0.57);
        let table_texture = SmoothNoise::random(
            &mut rng,
            TABLE_REGION,
            base,
            &[(0.25, 0.04), (0.08, 0.025), (0.02, 0.012)],
        );
        Ok(SahrRenderer {
            options: options.clone(),
            camera,
            render_camera,
            rays,
            targets,
            bits,
            table_texture,
        })
    }

    /// The options.
    pub fn options(&self) -> &SahrOptions {
        &self.options
    }

    /// The camera intrinsics of the sequence (of the written frames).
    pub fn intrinsics(&self) -> &Intrinsics {
        self.camera.intrinsics()
    }

    /// The camera model the frames are seen with.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// The camera model the scene is rendered with (before any
    /// [`SahrOptions::output_size`] downscaling).
    pub fn render_camera(&self) -> &CameraModel {
        &self.render_camera
    }

    /// The physical targets: those of `rig.toml`, except that misplaced
    /// markers ([`SahrOptions::misplaced_markers`]) sit where they really are.
    pub fn targets(&self) -> &[TargetSpec] {
        &self.targets
    }

    /// The rig file of the sequence.
    pub fn rig_file(&self) -> Result<RigFile, DatasetError> {
        sahr_rig_file_with(self.options.layout, &self.options.square_dictionaries)
    }

    /// Builds frame `frame`: targets, clutter, occluders, camera and lighting.
    pub fn frame_setup(&self, frame: u64) -> Result<SahrFrameSetup, DatasetError> {
        let options = &self.options;
        let scene_index = if options.static_camera { 0 } else { frame };
        let mut rng = stream(options.seed, Purpose::Scene, scene_index);
        let mut objects = Vec::new();
        let mut keep_out: Vec<([f64; 2], f64)> = Vec::new();

        // The table top.
        objects.push(PlanarObject::new(
            "table top",
            Pose::translation(0.0, 0.0, TABLE_TOP_Z),
            Extent::rectangle(
                [TABLE_REGION[0], TABLE_REGION[1]],
                [TABLE_REGION[2], TABLE_REGION[3]],
            ),
            Material::Smooth(Box::new(self.table_texture.clone())),
        ));

        // The table board, which defines the table frame.
        let board_target = &self.targets[0];
        let board = table_board(options.layout);
        let (black, white) = ink(&mut rng);
        objects.push(charuco_board_object(
            board_target,
            &board,
            &self.bits[0],
            (black, white),
            Pose::identity(),
        )?);
        let width = f64::from(board.squares_x) * board.square_length_m;
        let height = f64::from(board.squares_y) * board.square_length_m;
        keep_out.push((
            [width / 2.0, height / 2.0],
            0.5 * ((width + 2.0 * BOARD_MARGIN_M).hypot(height + 2.0 * BOARD_MARGIN_M)),
        ));
        let mut present = vec![(board_target.name.clone(), Pose::identity())];

        // The marker squares.
        let jitter = if options.placement_jitter { 1.0 } else { 0.0 };
        let mut squares_present = Vec::new();
        for (k, square) in SQUARES.iter().enumerate() {
            let target = &self.targets[k + 1];
            // Draw every random number whether or not the target is present,
            // so one target's absence does not move the others.
            let absent_draw: f64 = rng.gen();
            let dx = jitter * rng.gen_range(-0.03..=0.03);
            let dy = jitter * rng.gen_range(-0.03..=0.03);
            let yaw = jitter * rng.gen_range(-10.0f64..=10.0).to_radians();
            let base_height = rng.gen_range(0.02..=0.04);
            let tilt_axis_angle = rng.gen_range(0.0..2.0 * PI);
            let tilt = jitter * rng.gen_range(-2.0f64..=2.0).to_radians();
            let (black, white) = ink(&mut rng);
            let absent = square.name != "robot_right" && absent_draw < options.absent_probability;
            if absent {
                continue;
            }
            let is_watch = square.name == "watch";
            let z = if is_watch {
                TABLE_TOP_Z - base_height
            } else {
                0.0
            };
            let tilt_rotation = if is_watch {
                UnitQuaternion::from_axis_angle(
                    &Unit::new_normalize(Vector3::new(
                        tilt_axis_angle.cos(),
                        tilt_axis_angle.sin(),
                        0.0,
                    )),
                    tilt,
                )
            } else {
                UnitQuaternion::identity()
            };
            let slid = match (&options.slide, square.name) {
                (Some(slide), "robot_right") => slide.offset_m(frame),
                _ => 0.0,
            };
            let mut table_from_square = Pose::from_parts(
                Translation3::new(
                    square.nominal_centre[0] + dx + slid,
                    square.nominal_centre[1] + dy,
                    z,
                ),
                tilt_rotation
                    * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI)
                    * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
            );
            if let (Some(motion), true) = (&options.hand_motion, is_watch) {
                table_from_square =
                    motion.table_from_watch(&table_from_square, frame as f64 / motion.fps);
            }
            // Each card lies in its own marker's plane: a hand-stuck marker
            // may be turned or tilted within its square.
            for (marker, placement) in target.markers().iter().zip(target.placements()) {
                let bits = self.bits[k + 1].get(&marker.id).cloned().ok_or_else(|| {
                    DatasetError::invalid(square.name, format!("no cells for marker {}", marker.id))
                })?;
                let marker_from_target = placement.target_from_marker.inverse();
                let corners_in_card = marker
                    .corners_in_target
                    .map(|corner| marker_from_target * corner);
                let half = square.card_m / 2.0;
                let table_from_card = table_from_square * placement.target_from_marker;
                let mut card = PlanarObject::new(
                    format!("{}/marker {}", square.name, marker.id),
                    table_from_card,
                    Extent::rectangle([-half, -half], [half, half]),
                    Material::MarkerCard(Box::new(MarkerCard {
                        marker: MarkerPrint::new(marker.id, &corners_in_card, bits)?,
                        black,
                        white,
                    })),
                );
                card.carries = Some(square.name.to_string());
                let card_centre = table_from_card * Point3::origin();
                keep_out.push(([card_centre.x, card_centre.y], half * 2f64.sqrt()));
                objects.push(card);
            }
            if is_watch {
                let base_albedo = rng.gen_range(0.2f32..0.35);
                objects.extend(watch_base(&table_from_square, base_height, base_albedo));
                let centre = table_from_square.translation.vector;
                keep_out.push(([centre.x, centre.y], WATCH_BASE_HALF_M * 2f64.sqrt()));
            }
            present.push((square.name.to_string(), table_from_square));
            squares_present.push((k, table_from_square));
        }

        // The camera.
        let table_from_front = draw_camera_pose(&mut rng, &options.view)?;
        let camera_centre = table_from_front.translation.vector;

        // Occluder cards.
        let mut occluded = Vec::new();
        for &(k, table_from_square) in &squares_present {
            let square = &SQUARES[k];
            let draw: f64 = rng.gen();
            let which = rng.gen_range(0..4usize);
            let height = rng.gen_range(0.03..=0.06);
            let spin = rng.gen_range(-20.0f64..=20.0).to_radians();
            let albedo = rng.gen_range(0.35f32..0.7);
            if draw >= options.occlude_one_marker {
                continue;
            }
            let marker = &self.targets[k + 1].markers()[which];
            let centre = table_from_square
                * Point3::from(
                    marker
                        .corners_in_target
                        .iter()
                        .fold(Vector3::zeros(), |sum, corner| sum + corner.coords)
                        / 4.0,
                );
            let up = table_from_square.rotation * Vector3::z();
            let to_camera = camera_centre - centre.coords;
            let camera_height = to_camera.dot(&up);
            if camera_height < 2.0 * height {
                continue;
            }
            // On the camera's line of sight through the marker's centre.
            let position = centre.coords + to_camera * (height / camera_height);
            let side = 1.35 * square.card_m;
            objects.push(PlanarObject::new(
                format!("occluder over {}/marker {}", square.name, marker.id),
                Pose::from_parts(
                    Translation3::from(position),
                    table_from_square.rotation
                        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin),
                ),
                Extent::centred(side, side),
                Material::Uniform { albedo },
            ));
            occluded.push((square.name.to_string(), marker.id));
        }

        // Clutter.
        if options.clutter {
            objects.extend(clutter(&mut rng, &keep_out));
        }

        // Lighting and sensor.
        let settings = draw_settings(
            &mut rng,
            options.seed,
            frame,
            options.view.look_at,
            options.edge_samples_per_axis,
            options.psf_sigma_px,
            options.sensor_noise,
        );
        Ok(SahrFrameSetup {
            frame,
            scene: Scene { objects },
            table_from_front,
            targets: present,
            occluded,
            settings,
        })
    }

    /// Renders frame `frame` and its truth.
    pub fn render_frame(&self, frame: u64) -> Result<SahrFrame, DatasetError> {
        let setup = self.frame_setup(frame)?;
        let image = render(
            &setup.scene,
            &self.rays,
            &setup.table_from_front,
            &setup.settings,
        )?;
        let image = match self.options.output_size {
            Some(size) => downscale_area(&image, size)?,
            None => image,
        };
        let truth = self.truth(&setup);
        Ok(SahrFrame {
            image,
            truth,
            setup,
        })
    }

    /// The truth line of a frame: `table_from_<target>` of every present
    /// target (the board itself as identity), `table_from_front`, and the
    /// visibility counts. The stamp is the frame index (an image folder has
    /// no timestamps, so a tracker stamps frames by index).
    pub fn truth(&self, setup: &SahrFrameSetup) -> TruthFrame {
        let cameras = vec![CAMERA_NAME.to_string()];
        let view = SceneView::new(&setup.scene, &setup.table_from_front);
        let mut poses = Vec::new();
        let mut visibility = BTreeMap::new();
        for (name, pose) in &setup.targets {
            poses.push(truth_record("table", name, pose, &cameras));
            if let Some(target) = self.targets.iter().find(|target| &target.name == name) {
                visibility.insert(
                    name.clone(),
                    visible_markers(&view, &self.render_camera, target, pose),
                );
            }
        }
        poses.push(truth_record(
            "table",
            CAMERA_NAME,
            &setup.table_from_front,
            &cameras,
        ));
        TruthFrame {
            record: FrameRecord {
                frame: setup.frame,
                stamp: setup.frame as f64,
                poses,
                band: None,
            },
            visibility,
        }
    }
}

/// Renders frame `frame_index` of the scene `options` describes, in memory:
/// the image, its truth line and everything that went into it
/// ([`SahrFrame::setup`]); the camera and targets are those of
/// [`SahrRenderer::new`] (`intrinsics()`, `targets()`). Builds the camera's
/// ray map each call: to render many frames, keep a [`SahrRenderer`].
pub fn render_sahr_frame(
    options: &SahrOptions,
    frame_index: u64,
) -> Result<SahrFrame, DatasetError> {
    SahrRenderer::new(options)?.render_frame(frame_index)
}

/// Writes a sequence: `out_dir/frames/000000.png …` (`options.frames`
/// frames), `out_dir/rig.toml`, `out_dir/front.yaml` (OpenCV FileStorage
/// YAML) and `out_dir/truth.jsonl` (one [`TruthFrame`] per line).
pub fn write_scene(out_dir: &Path, options: &SahrOptions) -> Result<SceneSummary, DatasetError> {
    let renderer = SahrRenderer::new(options)?;
    let mut sequence = SequenceWriter::create(out_dir, "truth.jsonl")?;
    let rig_path = out_dir.join("rig.toml");
    renderer.rig_file()?.write(&rig_path)?;
    let intrinsics_path = out_dir.join("front.yaml");
    renderer.intrinsics().write_opencv_yaml(&intrinsics_path)?;
    for frame in 0..u64::from(options.frames) {
        let rendered = renderer.render_frame(frame)?;
        sequence.write_json(frame, &rendered.image, &rendered.truth)?;
    }
    let (truth_path, frame_paths) = sequence.finish()?;
    Ok(SceneSummary {
        rig_path,
        intrinsics_path,
        truth_path,
        frame_paths,
    })
}

fn validate(options: &SahrOptions) -> Result<(), DatasetError> {
    let probability = |name: &str, value: f64| {
        if (0.0..=1.0).contains(&value) {
            Ok(())
        } else {
            Err(DatasetError::invalid(
                name,
                format!("{value} is not a probability"),
            ))
        }
    };
    probability("occlude_one_marker", options.occlude_one_marker)?;
    probability("absent_probability", options.absent_probability)?;
    let range = |name: &str, (low, high): (f64, f64)| {
        if low.is_finite() && high.is_finite() && low <= high {
            Ok(())
        } else {
            Err(DatasetError::invalid(
                name,
                format!("[{low}, {high}] is not a range"),
            ))
        }
    };
    range("focal_px", options.focal_px)?;
    range("view.distance_m", options.view.distance_m)?;
    range("view.elevation_deg", options.view.elevation_deg)?;
    range("view.azimuth_deg", options.view.azimuth_deg)?;
    if options.focal_px.0 <= 0.0 || options.view.distance_m.0 <= 0.05 {
        return Err(DatasetError::invalid(
            "options",
            "focal length and camera distance must be positive",
        ));
    }
    if options.view.elevation_deg.0 < 5.0 || options.view.elevation_deg.1 > 85.0 {
        return Err(DatasetError::invalid(
            "view.elevation_deg",
            "must stay within [5, 85] degrees (the camera's x axis is kept horizontal)",
        ));
    }
    if options.image_width < 16 || options.image_height < 16 {
        return Err(DatasetError::invalid("image size", "at least 16×16 pixels"));
    }
    if let Some((width, height)) = options.output_size {
        if width < 16 || height < 16 || width > options.image_width || height > options.image_height
        {
            return Err(DatasetError::invalid(
                "output size",
                format!(
                    "{width}×{height} must be at least 16×16 and at most the rendered {}×{}",
                    options.image_width, options.image_height
                ),
            ));
        }
    }
    check_psf_sigma(options.psf_sigma_px)?;
    Ok(())
}

/// The intrinsics of the same lens on a sensor read out at `size`: pixel
/// centres stay pixel centres (OpenCV's convention puts pixel i's centre at
/// i, so the scaled centre of pixel i is (i + ½)·s − ½).
pub fn downscaled_intrinsics(intrinsics: &Intrinsics, (width, height): (u32, u32)) -> Intrinsics {
    let scale_x = f64::from(width) / f64::from(intrinsics.image_width);
    let scale_y = f64::from(height) / f64::from(intrinsics.image_height);
    let mut scaled = intrinsics.clone();
    let k = &mut scaled.camera_matrix;
    k[(0, 0)] *= scale_x;
    k[(0, 1)] *= scale_x;
    k[(0, 2)] = (k[(0, 2)] + 0.5) * scale_x - 0.5;
    k[(1, 1)] *= scale_y;
    k[(1, 2)] = (k[(1, 2)] + 0.5) * scale_y - 0.5;
    scaled.image_width = width;
    scaled.image_height = height;
    scaled
}

/// `image` area-averaged down to `size` (OpenCV's INTER_AREA, what a
/// camera's own binning or scaler comes closest to).
pub fn downscale_area(
    image: &GrayImage,
    (width, height): (u32, u32),
) -> Result<GrayImage, DatasetError> {
    use opencv::prelude::*;
    let failed = |reason: String| DatasetError::invalid("output size", reason);
    let dimension =
        |value: u32| i32::try_from(value).map_err(|_| failed(format!("{value} px is too large")));
    let source = Mat::new_rows_cols_with_data(
        dimension(image.height())?,
        dimension(image.width())?,
        image.as_raw(),
    )
    .map_err(|error| failed(error.to_string()))?;
    let mut resized = Mat::default();
    opencv::imgproc::resize(
        &source,
        &mut resized,
        opencv::core::Size::new(dimension(width)?, dimension(height)?),
        0.0,
        0.0,
        opencv::imgproc::INTER_AREA,
    )
    .map_err(|error| failed(error.to_string()))?;
    let bytes = resized
        .data_bytes()
        .map_err(|error| failed(error.to_string()))?
        .to_vec();
    GrayImage::from_raw(width, height, bytes)
        .ok_or_else(|| failed("the resized image has the wrong size".into()))
}

/// Black and white ink of one print.
pub(crate) fn ink(rng: &mut ChaCha8Rng) -> (f32, f32) {
    (rng.gen_range(0.05..0.1), rng.gen_range(0.85..0.95))
}

/// The intrinsics of a sequence: fx = fy drawn in `focal_px`, the principal
/// point within ±20 px of the image centre, and with `distortion` a
/// realistic random lens (k1 ∈ [−0.15, 0.05], k2 ∈ [−0.05, 0.1], |p1|, |p2|
/// ≤ 5e-4, k3 = 0) that stays one-to-one well beyond the image corners.
pub(crate) fn draw_intrinsics(
    seed: u64,
    (width, height): (u32, u32),
    focal_px: (f64, f64),
    distortion: bool,
) -> Result<Intrinsics, DatasetError> {
    let mut rng = stream(seed, Purpose::Intrinsics, 0);
    let focal = uniform(&mut rng, focal_px);
    let cx = (f64::from(width) - 1.0) / 2.0 + rng.gen_range(-20.0..=20.0);
    let cy = (f64::from(height) - 1.0) / 2.0 + rng.gen_range(-20.0..=20.0);
    let mut intrinsics = Intrinsics {
        image_width: width,
        image_height: height,
        camera_matrix: Matrix3::new(focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0),
        distortion: vec![0.0; 5],
        model: rig::DistortionModel::OpenCvPolynomial,
    };
    if !distortion {
        return Ok(intrinsics);
    }
    for _ in 0..1000 {
        let k1 = rng.gen_range(-0.15..=0.05);
        let k2 = rng.gen_range(-0.05..=0.1);
        let p1 = rng.gen_range(-5e-4..=5e-4);
        let p2 = rng.gen_range(-5e-4..=5e-4);
        intrinsics.distortion = vec![k1, k2, p1, p2, 0.0];
        let camera = CameraModel::from_intrinsics(&intrinsics)?;
        // Keep only lenses that stay one-to-one well beyond the image corners.
        let corners_ok = [
            (-0.5, -0.5),
            (f64::from(width) - 0.5, f64::from(height) - 0.5),
            (-0.5, f64::from(height) - 0.5),
            (f64::from(width) - 0.5, -0.5),
        ]
        .iter()
        .all(|&(u, v)| {
            camera
                .normalised_of_pixel(nalgebra::Point2::new(u, v))
                .is_some_and(|ray| ray.norm() * 1.15 < camera.max_radius())
        });
        if corners_ok {
            return Ok(intrinsics);
        }
    }
    Err(DatasetError::invalid(
        "distortion",
        "no usable random lens distortion found for this image size and focal length",
    ))
}

/// A camera pose from the view ranges (see [`ViewRanges`]).
fn draw_camera_pose(rng: &mut ChaCha8Rng, view: &ViewRanges) -> Result<Pose, DatasetError> {
    let board_centre = Vector3::new(0.144, 0.096, 0.0);
    let distance = uniform(rng, view.distance_m);
    let elevation = uniform(rng, view.elevation_deg).to_radians();
    let azimuth = uniform(rng, view.azimuth_deg).to_radians();
    let roll = uniform(rng, (-view.roll_deg, view.roll_deg)).to_radians();
    let look_x =
        view.look_at[0] + uniform(rng, (-view.look_at_jitter_m[0], view.look_at_jitter_m[0]));
    let look_y =
        view.look_at[1] + uniform(rng, (-view.look_at_jitter_m[1], view.look_at_jitter_m[1]));
    let centre = board_centre
        + distance
            * Vector3::new(
                elevation.cos() * azimuth.cos(),
                elevation.cos() * azimuth.sin(),
                -elevation.sin(),
            );
    let forward = Vector3::new(look_x, look_y, 0.0) - centre;
    let up = Vector3::new(0.0, 0.0, -1.0);
    let right = forward.cross(&up);
    if forward.norm() < 1e-6 || right.norm() < 1e-6 * forward.norm() {
        return Err(DatasetError::invalid(
            "view",
            "the camera looks straight down or at its own position",
        ));
    }
    let z = forward.normalize();
    let x = right.normalize();
    let y = z.cross(&x);
    let level = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let rotation = UnitQuaternion::from_rotation_matrix(&level)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll);
    Ok(Pose::from_parts(Translation3::from(centre), rotation))
}

/// The raised base of the watch: the top face just under the cards and four
/// side faces reaching into the table.
fn watch_base(table_from_watch: &Pose, height: f64, albedo: f32) -> Vec<PlanarObject> {
    let a = WATCH_BASE_HALF_M;
    let mut faces = vec![PlanarObject::new(
        "watch base top",
        table_from_watch * Pose::translation(0.0, 0.0, -0.0005),
        Extent::centred(2.0 * a, 2.0 * a),
        Material::Uniform { albedo },
    )];
    // Each side face: local x along the edge, local y along the watch frame's
    // z (up), normal pointing outwards.
    let (ex, ey, ez) = (Vector3::x(), Vector3::y(), Vector3::z());
    let sides = [
        (Vector3::new(a, 0.0, 0.0), ey, ex, 0.7f32),
        (Vector3::new(-a, 0.0, 0.0), -ey, -ex, 0.8),
        (Vector3::new(0.0, a, 0.0), -ex, ey, 0.75),
        (Vector3::new(0.0, -a, 0.0), ex, -ey, 0.85),
    ];
    for (origin, along, normal, brightness) in sides {
        let rotation =
            Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[along, ez, normal]));
        let mut face = PlanarObject::new(
            "watch base side",
            table_from_watch
                * Pose::from_parts(
                    Translation3::from(origin),
                    UnitQuaternion::from_rotation_matrix(&rotation),
                ),
            Extent::rectangle([-a, -(height + 0.005)], [a, -0.0005]),
            Material::Uniform { albedo },
        );
        face.brightness = brightness;
        faces.push(face);
    }
    faces
}

/// Random flat things on the table away from the `keep_out` discs
/// (table-plane centre and radius): rectangles, discs, stripes, and
/// black-bordered square frames that are not markers.
fn clutter(rng: &mut ChaCha8Rng, keep_out: &[([f64; 2], f64)]) -> Vec<PlanarObject> {
    let count = rng.gen_range(14..=28);
    let mut objects = Vec::new();
    let mut placed = 0;
    let mut attempts = 0;
    while placed < count && attempts < 2000 {
        attempts += 1;
        let kind = rng.gen_range(0..4u32);
        let size = rng.gen_range(0.03..0.15);
        let aspect: f64 = if kind == 3 {
            rng.gen_range(0.85..1.15)
        } else {
            rng.gen_range(0.4..2.0)
        };
        let (w, h) = (size * aspect.sqrt(), size / aspect.sqrt());
        let x = rng.gen_range(TABLE_REGION[0] + 0.1..TABLE_REGION[2] - 0.1);
        let y = rng.gen_range(TABLE_REGION[1] + 0.1..TABLE_REGION[3] - 0.1);
        let yaw = rng.gen_range(0.0..2.0 * PI);
        let radius = 0.5 * w.hypot(h);
        let clear = keep_out.iter().all(|(centre, keep)| {
            (Vector2::new(x, y) - Vector2::from(*centre)).norm() > radius + keep + 0.03
        });
        let tone = |rng: &mut ChaCha8Rng| -> f32 {
            match rng.gen_range(0..3u32) {
                0 => rng.gen_range(0.04..0.15),
                1 => rng.gen_range(0.75..0.95),
                _ => rng.gen_range(0.25..0.65),
            }
        };
        let first = tone(rng);
        let second = tone(rng);
        let band = rng.gen_range(0.004..0.02);
        let border = rng.gen_range(0.1..0.25) * w.min(h);
        if !clear {
            continue;
        }
        // Each item a hair above the table and above the previous ones, so
        // overlapping items never tie in depth.
        let z = TABLE_TOP_Z - 0.0003 - 2e-5 * f64::from(placed);
        let pose = Pose::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        );
        let (extent, material, label) = match kind {
            0 => (
                Extent::centred(w, h),
                Material::Uniform { albedo: first },
                "clutter rectangle",
            ),
            1 => (
                Extent::ellipse(w, h),
                Material::Uniform { albedo: first },
                "clutter disc",
            ),
            2 => (
                Extent::centred(w, h),
                Material::Stripes {
                    first,
                    second: if (first - second).abs() < 0.2 {
                        1.0 - first
                    } else {
                        second
                    },
                    band_m: band,
                    start_x: -w / 2.0,
                },
                "clutter stripes",
            ),
            _ => (
                Extent::centred(w, h),
                Material::Frame {
                    outer: [-w / 2.0, -h / 2.0, w / 2.0, h / 2.0],
                    border_m: border,
                    border: rng.gen_range(0.04..0.1),
                    interior: if rng.gen_bool(0.7) {
                        rng.gen_range(0.8..0.95)
                    } else {
                        rng.gen_range(0.3..0.6)
                    },
                },
                "clutter frame",
            ),
        };
        objects.push(PlanarObject::new(label, pose, extent, material));
        placed += 1;
    }
    objects
}
