//! The rubber-band scene (the benchmark's second task): a top camera looks
//! down at the band board, a white board with four DICT_4X4_50 markers at
//! the corners of a 0.40 m square (the target `band_board`), cylindrical
//! pegs, and a red rubber band stretched taut around some of the pegs; tools
//! (tweezers, gripper tips) held above the board hide parts of the band in
//! some frames. Rendered in colour ([`crate::render::render_rgb`]).
//!
//! # Frames and placement (band_board frame, metres)
//! The scene's reference frame is the `band_board` target's contract frame:
//! origin at the marker square's centre, markers facing +z, +z towards the
//! camera. The markers' white cards lie in z = 0; the white board 0.3 mm
//! below; the table 15 mm below. Pegs stand on the board; the band's
//! centreline lies at z = `band_height_m` and is the taut loop of
//! [`band_shape::TautLoop`] around the frame's target pegs, at distance
//! `peg radius + width / 2` from their axes.
//!
//! # Pegs: the approximation
//! A peg is not planar; it is rendered as three planar objects: its top disc
//! (at z = height, light gray), its foot disc (z = 0.1 mm, the side's gray)
//! and one vertical rectangle `2r` wide from the foot to the top through the
//! peg's axis, facing the camera horizontally (a billboard, turned per frame
//! to the camera). Seen from the camera, the union is the convex hull of the
//! top and foot discs — the cylinder's silhouette — up to the rays'
//! divergence across the peg (< 1°), and a ray crossing the cylinder crosses
//! the top disc or the billboard, so the band passing behind a peg is hidden
//! where the real cylinder would hide it (to a fraction of a millimetre).
//! The side is shaded flat (no cylindrical shading).
//!
//! # Camera
//! `camera_height_m` above the board, tilted up to `max_tilt_deg` from
//! looking straight down (random azimuth), at a point jittered around the
//! board centre, with a random turn about the optical axis.
//!
//! # Randomness
//! Intrinsics once per sequence; camera, tools, lighting, blur and jitter
//! per frame (once for all frames with `static_camera`); sensor noise per
//! frame.

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use geometry::Pose;
use image::RgbImage;
use nalgebra::{Matrix3, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rig::{Dictionary, GripperTip, GripperTipsRecord, Intrinsics, TargetGeometry, TargetSpec};

use crate::band::{inside_polygon, BandPrint, Peg};
use crate::markers::{MarkerBits, MarkerPrint};
use crate::material::{MarkerCard, Material};
use crate::presets::check_psf_sigma;
use crate::presets::sequence_writer::SequenceWriter;
use crate::render::{render_rgb, Illumination, RenderSettings};
use crate::scene::{Extent, PlanarObject, Scene, SceneView};
use crate::seeding::{stream, uniform, Purpose};
use crate::truth::truth_record;
use crate::{CameraModel, DatasetError, RayMap};
use band_shape::TautLoop;

/// The camera's name in the rig.
pub const TOP_CAMERA: &str = "top";
/// The band board target's name in the rig.
pub const BAND_BOARD: &str = "band_board";
/// The board's dictionary.
pub const BAND_DICTIONARY: &str = "DICT_4X4_50";
/// Marker edge, metres.
pub const BAND_MARKER_LENGTH_M: f64 = 0.040;
/// Side of the square of marker centres, metres.
pub const BAND_SQUARE_SIDE_M: f64 = 0.40;
/// OpenCV HSV ranges (H in 0–180) of the band's red, as in the rig.
pub const BAND_COLOR_HSV: [[[u8; 3]; 2]; 2] = [
    [[0, 120, 70], [10, 255, 255]],
    [[170, 120, 70], [180, 255, 255]],
];
/// Edge of the white card each marker is printed on (the board's white).
const CARD_M: f64 = 0.06;
/// Half the white board's edge.
const BOARD_HALF_M: f64 = 0.26;
/// The white board lies this far below the marker cards.
const BOARD_Z: f64 = -0.0003;
/// The table top lies this far below the board frame.
const TABLE_Z: f64 = -0.015;
/// Height of a peg's foot disc.
const PEG_FOOT_Z: f64 = 0.0001;
/// Spacing of the truth centreline, metres.
const TRUTH_SPACING_M: f64 = 0.001;

/// Options of the band scene.
#[derive(Debug, Clone, PartialEq)]
pub struct BandOptions {
    /// Frames to write (for [`write_band_scene`]).
    pub frames: u32,
    /// The seed of everything random.
    pub seed: u64,
    /// Image width, pixels.
    pub image_width: u32,
    /// Image height, pixels.
    pub image_height: u32,
    /// Range of the focal length (fx = fy), pixels.
    pub focal_px: (f64, f64),
    /// Range of the camera centre's height above the board, metres.
    pub camera_height_m: (f64, f64),
    /// Largest tilt of the optical axis from straight down, degrees.
    pub max_tilt_deg: f64,
    /// ± jitter of the point looked at around the board centre, metres.
    pub look_at_jitter_m: f64,
    /// The same camera, tools, lighting and blur in every frame (only the
    /// band's shape and the sensor noise change).
    pub static_camera: bool,
    /// The pegs.
    pub pegs: Vec<Peg>,
    /// Height of the band's centreline above the board, metres.
    pub band_height_m: f64,
    /// Width of the band, metres.
    pub band_width_m: f64,
    /// The band's shapes, each the names of the pegs it goes round in
    /// cyclic order (either orientation); frame `f` shows shape
    /// `(f / frames_per_shape) % shapes.len()`. The rig's `target` is the
    /// first shape.
    pub shapes: Vec<Vec<String>>,
    /// Consecutive frames showing one shape.
    pub frames_per_shape: u32,
    /// Per frame, the probability that a tool hides part of the band (and,
    /// independently, half of it that a second tool does).
    pub tool_probability: f64,
    /// Every tool is a gripper whose jaws have the band's colour (rubber
    /// pads): only the gripper tips from kinematics tell them apart.
    pub band_coloured_jaws: bool,
    /// Supersamples per axis of pixels where outlines cross (band edges).
    pub edge_samples_per_axis: u32,
    /// The Gaussian PSF's σ in pixels; `None` draws it in [0.6, 1.1] per
    /// frame; `Some(0.0)` disables blur.
    pub psf_sigma_px: Option<f64>,
    /// Read and shot noise (independent per channel).
    pub sensor_noise: bool,
    /// Band-coloured rings lying on the table beside the board, per frame
    /// (rubber bands, O-rings): clutter that looks like the band, off the
    /// board, larger than the band may be.
    pub band_coloured_clutter: u32,
    /// A gripper pulls the band outward off the straight run between two
    /// of its pegs, deeper in each frame of a shape (none in the shape's
    /// first frame, [`PULL_DEPTH_M`] in its last); its fingers hold the
    /// band at the apex and its palm hides the apex from the camera.
    pub band_pull: bool,
    /// The band board's colour (linear RGB, each 0–1; white by default): a
    /// saturated board near the band's hue (salmon, pink) tests that the
    /// band's colour model does not take the board for the band.
    pub board_colour: [f32; 3],
    /// Range of the sensor gain drawn per frame (lighting that changes from
    /// frame to frame when wide).
    pub gain_range: (f64, f64),
}

/// How far the pulling gripper draws the band out in a shape's last frame
/// (the least of this and what the board and the other pegs allow), metres.
pub const PULL_DEPTH_M: f64 = 0.045;
/// Radius of the pulling gripper's fingers: the band turns round them.
const PULL_FINGER_RADIUS_M: f64 = 0.0015;
/// Clearance the pulled band keeps from pegs it does not go round, metres.
const PULL_PEG_CLEARANCE_M: f64 = 0.004;

/// The default pegs: a 3×3 grid at ±0.08 m (`A`–`I`; `A` = (0.08, 0.08),
/// `B` = (−0.08, 0.08) as in the contract's example) and four more (`J`–`M`),
/// radius 5 mm, height 30 mm.
pub fn default_pegs() -> Vec<Peg> {
    let centres: [(&str, [f64; 2]); 13] = [
        ("A", [0.08, 0.08]),
        ("B", [-0.08, 0.08]),
        ("C", [-0.08, -0.08]),
        ("D", [0.08, -0.08]),
        ("E", [0.0, 0.0]),
        ("F", [0.0, 0.08]),
        ("G", [-0.08, 0.0]),
        ("H", [0.0, -0.08]),
        ("I", [0.08, 0.0]),
        ("J", [0.15, 0.02]),
        ("K", [-0.03, 0.15]),
        ("L", [-0.15, -0.05]),
        ("M", [0.05, -0.15]),
    ];
    centres
        .iter()
        .map(|(name, center)| Peg {
            name: (*name).to_string(),
            center: *center,
            radius: 0.005,
            height: 0.030,
        })
        .collect()
}

/// The default shapes (convex, counter-clockwise, and every other default
/// peg at least 4.5 mm clear of the band).
pub fn default_shapes() -> Vec<Vec<String>> {
    [
        &["C", "M", "J", "F"][..],
        &["G", "M", "J", "A", "K"],
        &["L", "M", "J", "F", "B"],
        &["G", "D", "J", "A", "K"],
    ]
    .iter()
    .map(|shape| shape.iter().map(|name| (*name).to_string()).collect())
    .collect()
}

impl Default for BandOptions {
    fn default() -> Self {
        BandOptions {
            frames: 8,
            seed: 0,
            image_width: 1280,
            image_height: 960,
            focal_px: (950.0, 1050.0),
            camera_height_m: (0.5, 0.8),
            max_tilt_deg: 20.0,
            look_at_jitter_m: 0.03,
            static_camera: false,
            pegs: default_pegs(),
            band_height_m: 0.010,
            band_width_m: 0.004,
            shapes: default_shapes(),
            frames_per_shape: 2,
            tool_probability: 0.3,
            band_coloured_jaws: false,
            edge_samples_per_axis: 8,
            psf_sigma_px: None,
            sensor_noise: true,
            band_coloured_clutter: 0,
            band_pull: false,
            board_colour: [1.0, 1.0, 1.0],
            gain_range: (180.0, 215.0),
        }
    }
}

/// Everything one frame is made of, before rendering.
#[derive(Debug, Clone, PartialEq)]
pub struct BandFrameSetup {
    /// Frame index.
    pub frame: u64,
    /// The objects.
    pub scene: Scene,
    /// `band_board_from_top` (OpenCV camera frame).
    pub board_from_top: Pose,
    /// The peg names of the band's shape, counter-clockwise.
    pub shape: Vec<String>,
    /// The band's centreline loop (board frame x–y).
    pub centreline: TautLoop,
    /// Index of the band in `scene.objects`.
    pub band_object: usize,
    /// Number of tools in the scene.
    pub tools: u32,
    /// Each tool's tip as the robot's kinematics would give it: a sphere
    /// round the tool's working end (the gripper's jaws, the tweezers'
    /// points), in the band board's frame.
    pub tool_tips: Vec<GripperTip>,
    /// Lighting, blur, noise and sampling of the frame.
    pub settings: RenderSettings,
}

/// The truth of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct BandTruth {
    /// Frame index (also the stamp, in seconds).
    pub frame: u64,
    /// `band_board_from_top`.
    pub board_from_camera: Pose,
    /// The true centreline in the board frame's x–y plane, metres, ordered
    /// counter-clockwise seen from the camera, closing from the last point
    /// back to the first; consecutive points at most 1 mm apart.
    pub centreline: Vec<[f64; 2]>,
    /// The frame's target shape (peg names, counter-clockwise).
    pub target: Vec<String>,
    /// Pegs whose axis lies inside the loop (rig order).
    pub pegs_inside: Vec<String>,
    /// Pegs the band touches, in the cyclic order it meets them.
    pub pegs_touched: Vec<String>,
    /// Fraction of the centreline points inside the image and not hidden
    /// (by a tool, a peg or anything else) from the camera.
    pub visible_fraction: f64,
    /// Per centreline point, whether it is visible.
    pub visible: Vec<bool>,
}

impl BandTruth {
    /// The line of `truth_band.jsonl`: a contract frame record (`frame`,
    /// `stamp`, `poses` = [`band_board_from_top`, exact]) with the output's
    /// `band` member (`board`, `camera`, `status` "tracked", `points`,
    /// `pegs_inside`, `pegs_touched`), plus `target` (the frame's shape)
    /// and `visible_fraction`.
    pub fn to_json(&self) -> serde_json::Value {
        let pose = truth_record(
            BAND_BOARD,
            TOP_CAMERA,
            &self.board_from_camera,
            &[TOP_CAMERA.to_string()],
        );
        serde_json::json!({
            "frame": self.frame,
            "stamp": self.frame as f64,
            "poses": [pose],
            "band": {
                "board": BAND_BOARD,
                "camera": TOP_CAMERA,
                "status": "tracked",
                "points": self.centreline,
                "pegs_inside": self.pegs_inside,
                "pegs_touched": self.pegs_touched,
            },
            "target": self.target,
            "visible_fraction": self.visible_fraction,
        })
    }
}

/// A rendered frame with its truth.
#[derive(Debug, Clone)]
pub struct BandFrame {
    /// The 8-bit RGB image.
    pub image: RgbImage,
    /// Its truth.
    pub truth: BandTruth,
    /// What was rendered.
    pub setup: BandFrameSetup,
}

/// What [`write_band_scene`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct BandSceneSummary {
    /// `out_dir/rig.toml`.
    pub rig_path: PathBuf,
    /// `out_dir/top.yaml`.
    pub intrinsics_path: PathBuf,
    /// `out_dir/truth_band.jsonl`.
    pub truth_path: PathBuf,
    /// `out_dir/frames/000000.png`, ….
    pub frame_paths: Vec<PathBuf>,
}

/// The band board target.
pub fn band_board_target() -> Result<TargetSpec, DatasetError> {
    Ok(TargetSpec {
        name: BAND_BOARD.into(),
        dictionary: Dictionary::from_name(BAND_DICTIONARY).ok_or_else(|| {
            DatasetError::invalid("dictionary", format!("{BAND_DICTIONARY} is unknown"))
        })?,
        geometry: TargetGeometry::MarkerSquare {
            ids: [0, 1, 2, 3],
            marker_length_m: BAND_MARKER_LENGTH_M,
            side_m: BAND_SQUARE_SIDE_M,
        },
    })
}

/// A sequence of the band scene, ready to render any frame.
#[derive(Debug, Clone)]
pub struct BandRenderer {
    options: BandOptions,
    camera: CameraModel,
    rays: RayMap,
    target: TargetSpec,
    bits: BTreeMap<u32, MarkerBits>,
}

impl BandRenderer {
    /// Checks the options, draws the intrinsics and prepares the ray map.
    pub fn new(options: &BandOptions) -> Result<BandRenderer, DatasetError> {
        validate(options)?;
        let mut rng = stream(options.seed, Purpose::Intrinsics, 0);
        let focal = uniform(&mut rng, options.focal_px);
        let (width, height) = (options.image_width, options.image_height);
        let cx = (f64::from(width) - 1.0) / 2.0 + rng.gen_range(-10.0..=10.0);
        let cy = (f64::from(height) - 1.0) / 2.0 + rng.gen_range(-10.0..=10.0);
        let intrinsics = Intrinsics {
            image_width: width,
            image_height: height,
            camera_matrix: Matrix3::new(focal, 0.0, cx, 0.0, focal, cy, 0.0, 0.0, 1.0),
            distortion: vec![0.0; 5],
            model: rig::DistortionModel::OpenCvPolynomial,
        };
        let camera = CameraModel::from_intrinsics(&intrinsics)?;
        let rays = RayMap::new(&camera)?;
        let target = band_board_target()?;
        let mut bits = BTreeMap::new();
        for id in target.marker_ids() {
            bits.insert(id, MarkerBits::from_opencv(&target.dictionary, id)?);
        }
        Ok(BandRenderer {
            options: options.clone(),
            camera,
            rays,
            target,
            bits,
        })
    }

    /// The options.
    pub fn options(&self) -> &BandOptions {
        &self.options
    }

    /// The camera intrinsics of the sequence.
    pub fn intrinsics(&self) -> &Intrinsics {
        self.camera.intrinsics()
    }

    /// The camera model.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// The band board target.
    pub fn target(&self) -> &TargetSpec {
        &self.target
    }

    /// The shape (peg names, as given) of frame `frame`.
    pub fn shape_of(&self, frame: u64) -> &[String] {
        let options = &self.options;
        let index = (frame / u64::from(options.frames_per_shape)) % options.shapes.len() as u64;
        &options.shapes[index as usize]
    }

    /// The text of `rig.toml`: reference `band_board`, camera `top`
    /// (`top.yaml`), the `band_board` target and the `[band]` table of the
    /// contract (its `target` is the first shape).
    pub fn rig_toml(&self) -> String {
        let options = &self.options;
        let mut text = String::new();
        let _ = writeln!(text, "reference = \"{BAND_BOARD}\"\n");
        // A camera that never moves is declared static: its board pose is
        // fused over time and places the band when a tool covers the markers.
        let declared_static = if options.static_camera {
            "static = true\n"
        } else {
            ""
        };
        let _ = writeln!(
            text,
            "[[camera]]\nname = \"{TOP_CAMERA}\"\nintrinsics = \"{TOP_CAMERA}.yaml\"\n{declared_static}"
        );
        let _ = writeln!(
            text,
            "[[target]]\nname = \"{BAND_BOARD}\"\nkind = \"marker_square\"\n\
             dictionary = \"{BAND_DICTIONARY}\"\nids = [0, 1, 2, 3]\n\
             marker_length = {BAND_MARKER_LENGTH_M:?}\nside = {BAND_SQUARE_SIDE_M:?}\n"
        );
        let _ = writeln!(text, "[band]");
        let _ = writeln!(text, "board = \"{BAND_BOARD}\"");
        let _ = writeln!(text, "camera = \"{TOP_CAMERA}\"");
        let _ = writeln!(text, "height = {:?}", options.band_height_m);
        let _ = writeln!(text, "width = {:?}", options.band_width_m);
        let ranges: Vec<String> = BAND_COLOR_HSV
            .iter()
            .map(|[low, high]| {
                format!(
                    "[[{}, {}, {}], [{}, {}, {}]]",
                    low[0], low[1], low[2], high[0], high[1], high[2]
                )
            })
            .collect();
        let _ = writeln!(text, "color_hsv = [{}]", ranges.join(", "));
        let _ = writeln!(text, "pegs = [");
        for peg in &options.pegs {
            let _ = writeln!(
                text,
                "  {{ name = {}, center = [{:?}, {:?}], radius = {:?}, height = {:?} }},",
                toml_string(&peg.name),
                peg.center[0],
                peg.center[1],
                peg.radius,
                peg.height
            );
        }
        let _ = writeln!(text, "]");
        let target: Vec<String> = options.shapes[0].iter().map(|n| toml_string(n)).collect();
        let _ = writeln!(text, "target = [{}]", target.join(", "));
        text
    }

    /// Builds frame `frame`: camera, board, pegs, band, tools and lighting.
    pub fn frame_setup(&self, frame: u64) -> Result<BandFrameSetup, DatasetError> {
        let options = &self.options;
        let scene_index = if options.static_camera { 0 } else { frame };
        let mut rng = stream(options.seed, Purpose::Scene, scene_index);
        let board_from_top = draw_camera(&mut rng, options)?;
        let camera_centre = board_from_top.translation.vector;
        let mut objects = Vec::new();

        // Table and board.
        let mut table = PlanarObject::new(
            "table top",
            Pose::translation(0.0, 0.0, TABLE_Z),
            Extent::centred(2.0, 2.0),
            Material::Uniform {
                albedo: rng.gen_range(0.3f32..0.4),
            },
        );
        table.color = [0.9, 0.95, 1.0];
        objects.push(table);
        let white: f32 = rng.gen_range(0.85..0.92);
        let black: f32 = rng.gen_range(0.05..0.09);
        let mut board = PlanarObject::new(
            "band board",
            Pose::translation(0.0, 0.0, BOARD_Z),
            Extent::centred(2.0 * BOARD_HALF_M, 2.0 * BOARD_HALF_M),
            Material::Uniform { albedo: white },
        );
        board.color = options.board_colour;
        objects.push(board);
        for (marker, placement) in self.target.markers().iter().zip(self.target.placements()) {
            let bits = self.bits.get(&marker.id).cloned().ok_or_else(|| {
                DatasetError::invalid(BAND_BOARD, format!("no cells for marker {}", marker.id))
            })?;
            let marker_from_target = placement.target_from_marker.inverse();
            let corners = marker
                .corners_in_target
                .map(|corner| marker_from_target * corner);
            let mut card = PlanarObject::new(
                format!("{BAND_BOARD}/marker {}", marker.id),
                placement.target_from_marker,
                Extent::centred(CARD_M, CARD_M),
                Material::MarkerCard(Box::new(MarkerCard {
                    marker: MarkerPrint::new(marker.id, &corners, bits)?,
                    black,
                    white,
                })),
            );
            card.carries = Some(BAND_BOARD.to_string());
            objects.push(card);
        }

        // Pegs: top disc, foot disc and a billboard facing the camera.
        for peg in &options.pegs {
            objects.extend(peg_objects(peg, &camera_centre));
        }

        // The band.
        let shape = self.shape_of(frame).to_vec();
        let circles: Vec<(Point2<f64>, f64)> = shape
            .iter()
            .map(|name| {
                options
                    .pegs
                    .iter()
                    .find(|peg| &peg.name == name)
                    .map(|peg| (Point2::new(peg.center[0], peg.center[1]), peg.radius))
                    .ok_or_else(|| DatasetError::invalid("band shape", format!("no peg {name}")))
            })
            .collect::<Result<_, _>>()?;
        let half_width = options.band_width_m / 2.0;
        let unpulled = TautLoop::around(&circles, options.band_width_m)
            .map_err(|error| DatasetError::invalid("band shape", error.to_string()))?;
        let pull = if options.band_pull {
            self.pull_of(frame, &unpulled, &circles)?
        } else {
            None
        };
        // The circles the band goes round, in order: the pegs, and the
        // pulling finger between the two pegs it pulls the band from.
        let mut names: Vec<Option<String>> = shape.iter().cloned().map(Some).collect();
        let centreline = match pull {
            Some((position, apex)) => {
                let mut pulled = circles.clone();
                pulled.insert(position, (apex, PULL_FINGER_RADIUS_M));
                names.insert(position, None);
                TautLoop::around(&pulled, options.band_width_m)
                    .map_err(|error| DatasetError::invalid("band pull", error.to_string()))?
            }
            None => unpulled,
        };
        let pull = pull.map(|(_, apex)| apex);
        // The pegs in the band's order (the pulling finger is none).
        let shape: Vec<String> = centreline
            .order
            .iter()
            .filter_map(|&i| names.get(i).cloned().flatten())
            .collect();
        let (low, high) = centreline.bounds();
        let bounds = [low.x, low.y, high.x, high.y];
        let margin = half_width + 1e-3;
        let band_albedo: f32 = rng.gen_range(0.7..0.8);
        let mut band = PlanarObject::new(
            "band",
            Pose::translation(0.0, 0.0, options.band_height_m),
            Extent::rectangle(
                [bounds[0] - margin, bounds[1] - margin],
                [bounds[2] + margin, bounds[3] + margin],
            ),
            Material::Band(Box::new(BandPrint {
                centreline: centreline.clone(),
                half_width,
                albedo: band_albedo,
            })),
        );
        let band_color = [1.0, rng.gen_range(0.07..0.12), rng.gen_range(0.07..0.12)];
        band.color = band_color;
        let band_object = objects.len();
        objects.push(band);

        // Tools.
        let samples = centreline.sample(0.005);
        let mut tools = 0;
        let mut tool_tips = Vec::new();
        for k in 0..2 {
            let probability = if k == 0 {
                options.tool_probability
            } else {
                options.tool_probability / 2.0
            };
            let draw: f64 = rng.gen();
            let point = samples[rng.gen_range(0..samples.len())];
            let height = rng.gen_range(0.04..0.08);
            let yaw = rng.gen_range(0.0..2.0 * PI);
            let kind = if options.band_coloured_jaws {
                rng.gen_range(0..2u32).max(1)
            } else {
                rng.gen_range(0..2u32)
            };
            let metallic = rng.gen_bool(0.5);
            let albedo = if metallic {
                rng.gen_range(0.35f32..0.55)
            } else {
                rng.gen_range(0.06f32..0.15)
            };
            if draw >= probability {
                continue;
            }
            let target = Vector3::new(point[0], point[1], options.band_height_m);
            let to_camera = camera_centre - target;
            if to_camera.z < 2.0 * height {
                continue;
            }
            let position = target + to_camera * ((height - options.band_height_m) / to_camera.z);
            let mut parts = tool_objects(kind, &position, yaw, albedo, tools);
            if options.band_coloured_jaws {
                for part in parts.iter_mut().filter(|part| part.label.contains("jaw")) {
                    part.color = band_color;
                    part.material = Material::Uniform {
                        albedo: band_albedo,
                    };
                }
            }
            objects.extend(parts);
            tool_tips.push(tool_tip(kind, &position, yaw));
            tools += 1;
        }

        // The pulling gripper: fingers at the apex, the palm above hiding it.
        if let Some(apex) = pull {
            let outward = (apex - Point2::new(0.0, 0.0))
                .try_normalize(1e-12)
                .unwrap_or(nalgebra::Vector2::x());
            let yaw = outward.y.atan2(outward.x);
            let albedo = rng.gen_range(0.06f32..0.15);
            let at = |along: f64, z: f64| {
                Pose::from_parts(
                    Translation3::new(apex.x + outward.x * along, apex.y + outward.y * along, z),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                )
            };
            objects.push(PlanarObject::new(
                "pulling gripper palm",
                at(0.012, options.band_height_m + 0.03),
                Extent::centred(0.085, 0.07),
                Material::Uniform { albedo },
            ));
            tool_tips.push(GripperTip {
                frame: BAND_BOARD.into(),
                position: [apex.x, apex.y, options.band_height_m],
                radius: 0.03,
            });
            tools += 1;
        }

        // Band-coloured rings on the table just beside the board (their own
        // stream: scenes without them are unchanged).
        let mut clutter_rng = stream(options.seed, Purpose::BandClutter, frame);
        for k in 0..options.band_coloured_clutter {
            let side = clutter_rng.gen_range(0..4u32);
            let along = clutter_rng.gen_range(-BOARD_HALF_M..BOARD_HALF_M);
            let away = BOARD_HALF_M + clutter_rng.gen_range(0.04..0.10);
            let (x, y) = match side {
                0 => (away, along),
                1 => (-away, along),
                2 => (along, away),
                _ => (along, -away),
            };
            let radius = clutter_rng.gen_range(0.015..0.05);
            let width = clutter_rng.gen_range(0.003..0.008);
            let ring = TautLoop::around(&[(Point2::new(x, y), radius)], width)
                .map_err(|error| DatasetError::invalid("band clutter", error.to_string()))?;
            let reach = radius + width + 1e-3;
            let mut object = PlanarObject::new(
                format!("band-coloured ring {k}"),
                Pose::translation(0.0, 0.0, TABLE_Z + 0.002),
                Extent::rectangle([x - reach, y - reach], [x + reach, y + reach]),
                Material::Band(Box::new(BandPrint {
                    centreline: ring,
                    half_width: width / 2.0,
                    albedo: band_albedo,
                })),
            );
            object.color = [
                1.0,
                clutter_rng.gen_range(0.07..0.2),
                clutter_rng.gen_range(0.07..0.2),
            ];
            objects.push(object);
        }

        // Lighting and sensor.
        let direction = rng.gen_range(0.0..2.0 * PI);
        let strength = rng.gen_range(0.1..0.3);
        let psf = rng.gen_range(0.6..1.1);
        let read_noise = rng.gen_range(1.5..3.0);
        let shot_noise = rng.gen_range(0.1..0.2);
        let settings = RenderSettings {
            samples_per_axis: 4,
            edge_samples_per_axis: options.edge_samples_per_axis,
            adaptive: true,
            gain: uniform(&mut rng, options.gain_range),
            offset: rng.gen_range(4.0..12.0),
            illumination: Illumination {
                centre: [0.0, 0.0],
                gradient_per_m: [strength * direction.cos(), strength * direction.sin()],
                max_deviation: 0.15,
            },
            background_albedo: 0.2,
            psf_sigma_px: options.psf_sigma_px.unwrap_or(psf),
            read_noise: if options.sensor_noise {
                read_noise
            } else {
                0.0
            },
            shot_noise: if options.sensor_noise {
                shot_noise
            } else {
                0.0
            },
            seed: stream(options.seed, Purpose::Sensor, frame).gen(),
            jitter_seed: rng.gen(),
        };
        Ok(BandFrameSetup {
            frame,
            scene: Scene { objects },
            board_from_top,
            shape,
            centreline,
            band_object,
            tools,
            tool_tips,
            settings,
        })
    }

    /// Where the pulling gripper holds the band in frame `frame` (`None` in
    /// a shape's first frame, or where no run of the shape can be pulled):
    /// off the middle of one straight run, outward, as deep as the frame's
    /// share of [`PULL_DEPTH_M`], the board and the other pegs allow; with
    /// the index in `circles` the finger goes in at (between the run's two
    /// pegs).
    fn pull_of(
        &self,
        frame: u64,
        unpulled: &TautLoop,
        circles: &[(Point2<f64>, f64)],
    ) -> Result<Option<(usize, Point2<f64>)>, DatasetError> {
        let options = &self.options;
        let per_shape = u64::from(options.frames_per_shape);
        let step = frame % per_shape;
        if step == 0 || per_shape < 2 {
            return Ok(None);
        }
        // The first pull already draws the band out by a centimetre.
        let share = step as f64 / (per_shape - 1) as f64;
        let mut rng = stream(options.seed, Purpose::BandPull, frame / per_shape);
        let order = &unpulled.order;
        let first = rng.gen_range(0..order.len());
        let reach_of = |radius: f64| radius + options.band_width_m / 2.0;
        let unpulled_polygon: Vec<[f64; 2]> =
            unpulled.sample(0.001).iter().map(|p| [p.x, p.y]).collect();
        for offset in 0..order.len() {
            let (from, to) = (
                order[(first + offset) % order.len()],
                order[(first + offset + 1) % order.len()],
            );
            // The finger goes between the two pegs in the shape's own order.
            let count = circles.len();
            let position = if (from + 1) % count == to {
                from + 1
            } else if (to + 1) % count == from {
                to + 1
            } else {
                continue;
            };
            let (a, b) = (circles[from], circles[to]);
            let along = b.0 - a.0;
            let Some(direction) = along.try_normalize(1e-12) else {
                continue;
            };
            // A counter-clockwise loop has its outside on the right.
            let outward = nalgebra::Vector2::new(direction.y, -direction.x);
            let middle = a.0 + along * 0.5 + outward * reach_of(0.5 * (a.1 + b.1));
            let mut depth = PULL_DEPTH_M * share;
            while depth >= 0.005 {
                let apex = middle + outward * depth;
                let on_board = apex.x.abs() < BAND_SQUARE_SIDE_M / 2.0 - 0.02
                    && apex.y.abs() < BAND_SQUARE_SIDE_M / 2.0 - 0.02;
                let mut pulled = circles.to_vec();
                pulled.insert(position, (apex, PULL_FINGER_RADIUS_M));
                let clear = on_board
                    && TautLoop::around(&pulled, options.band_width_m).is_ok_and(|band| {
                        let samples = band.sample(0.001);
                        let polygon: Vec<[f64; 2]> = samples.iter().map(|p| [p.x, p.y]).collect();
                        band.order.len() == circles.len() + 1
                            && options.pegs.iter().all(|peg| {
                                let centre = Point2::new(peg.center[0], peg.center[1]);
                                let in_shape = circles.iter().any(|c| (c.0 - centre).norm() < 1e-9);
                                in_shape
                                    || (band.distance_to(&centre)
                                        > reach_of(peg.radius) + PULL_PEG_CLEARANCE_M
                                        && inside_polygon(&polygon, peg.center)
                                            == inside_polygon(&unpulled_polygon, peg.center))
                            })
                    });
                if clear {
                    return Ok(Some((position, apex)));
                }
                depth -= 0.005;
            }
        }
        Ok(None)
    }

    /// The truth of a frame.
    pub fn truth(&self, setup: &BandFrameSetup) -> BandTruth {
        let options = &self.options;
        let centreline: Vec<[f64; 2]> = setup
            .centreline
            .sample(TRUTH_SPACING_M)
            .iter()
            .map(|p| [p.x, p.y])
            .collect();
        let view = SceneView::new(&setup.scene, &setup.board_from_top);
        let top_from_board = setup.board_from_top.inverse();
        let visible: Vec<bool> = centreline
            .iter()
            .map(|p| {
                let point = top_from_board * Point3::new(p[0], p[1], options.band_height_m);
                let inside = self
                    .camera
                    .project(&point)
                    .is_some_and(|pixel| self.camera.contains(&pixel, 0.0));
                inside
                    && view.first_hit(&point.coords).is_some_and(|hit| {
                        hit.object == setup.band_object && (hit.depth - 1.0).abs() < 1e-6
                    })
            })
            .collect();
        let visible_fraction = if visible.is_empty() {
            0.0
        } else {
            visible.iter().filter(|&&v| v).count() as f64 / visible.len() as f64
        };
        let pegs_inside = options
            .pegs
            .iter()
            .filter(|peg| inside_polygon(&centreline, peg.center))
            .map(|peg| peg.name.clone())
            .collect();
        BandTruth {
            frame: setup.frame,
            board_from_camera: setup.board_from_top,
            centreline,
            target: setup.shape.clone(),
            pegs_inside,
            pegs_touched: setup.shape.clone(),
            visible_fraction,
            visible,
        }
    }

    /// Renders frame `frame` (RGB) and its truth.
    pub fn render_frame(&self, frame: u64) -> Result<BandFrame, DatasetError> {
        let setup = self.frame_setup(frame)?;
        let image = render_rgb(
            &setup.scene,
            &self.rays,
            &setup.board_from_top,
            &setup.settings,
        )?;
        let truth = self.truth(&setup);
        Ok(BandFrame {
            image,
            truth,
            setup,
        })
    }
}

/// Writes a sequence: `out_dir/frames/000000.png …` (RGB), `rig.toml`,
/// `top.yaml`, `truth_band.jsonl` (one [`BandTruth::to_json`] per line) and
/// `gripper_tips.jsonl` (the tools' tips, as robot kinematics would give them).
pub fn write_band_scene(
    out_dir: &Path,
    options: &BandOptions,
) -> Result<BandSceneSummary, DatasetError> {
    let renderer = BandRenderer::new(options)?;
    let mut sequence = SequenceWriter::create(out_dir, "truth_band.jsonl")?;
    let rig_path = out_dir.join("rig.toml");
    std::fs::write(&rig_path, renderer.rig_toml()).map_err(|source| DatasetError::Write {
        path: rig_path.clone(),
        source,
    })?;
    let intrinsics_path = out_dir.join(format!("{TOP_CAMERA}.yaml"));
    renderer.intrinsics().write_opencv_yaml(&intrinsics_path)?;
    let tips_path = out_dir.join("gripper_tips.jsonl");
    let mut tips = String::new();
    for frame in 0..u64::from(options.frames) {
        let rendered = renderer.render_frame(frame)?;
        let record = GripperTipsRecord {
            stamp: frame as f64,
            tips: rendered.setup.tool_tips.clone(),
        };
        tips.push_str(
            &serde_json::to_string(&record)
                .map_err(|error| DatasetError::invalid("gripper tips", error.to_string()))?,
        );
        tips.push('\n');
        sequence.write(
            frame,
            &rendered.image,
            &rendered.truth.to_json().to_string(),
        )?;
    }
    let (truth_path, frame_paths) = sequence.finish()?;
    std::fs::write(&tips_path, tips).map_err(|source| DatasetError::Write {
        path: tips_path.clone(),
        source,
    })?;
    Ok(BandSceneSummary {
        rig_path,
        intrinsics_path,
        truth_path,
        frame_paths,
    })
}

/// A TOML basic string.
fn toml_string(text: &str) -> String {
    serde_json::to_string(text).unwrap_or_else(|_| format!("\"{text}\""))
}

fn validate(options: &BandOptions) -> Result<(), DatasetError> {
    if !(0.0..=1.0).contains(&options.tool_probability) {
        return Err(DatasetError::invalid(
            "tool_probability",
            format!("{} is not a probability", options.tool_probability),
        ));
    }
    for (name, (low, high)) in [
        ("focal_px", options.focal_px),
        ("camera_height_m", options.camera_height_m),
    ] {
        if !(low.is_finite() && high.is_finite() && low > 0.0 && low <= high) {
            return Err(DatasetError::invalid(
                name,
                format!("[{low}, {high}] is not a positive range"),
            ));
        }
    }
    if !(0.0..=60.0).contains(&options.max_tilt_deg) {
        return Err(DatasetError::invalid("max_tilt_deg", "0 to 60 degrees"));
    }
    if options.image_width < 16 || options.image_height < 16 {
        return Err(DatasetError::invalid("image size", "at least 16×16 pixels"));
    }
    if options.shapes.is_empty() || options.shapes.iter().any(Vec::is_empty) {
        return Err(DatasetError::invalid(
            "shapes",
            "at least one shape, each of at least one peg",
        ));
    }
    if options.frames_per_shape == 0 {
        return Err(DatasetError::invalid("frames_per_shape", "at least 1"));
    }
    if !(options.band_width_m > 0.0 && options.band_height_m > 0.0) {
        return Err(DatasetError::invalid(
            "band",
            "width and height must be positive",
        ));
    }
    for peg in &options.pegs {
        if !(peg.radius > 0.0 && peg.height > PEG_FOOT_Z) {
            return Err(DatasetError::invalid(
                format!("peg {}", peg.name),
                "radius and height must be positive",
            ));
        }
    }
    check_psf_sigma(options.psf_sigma_px)?;
    Ok(())
}

/// The camera pose `band_board_from_top` (see the module documentation).
fn draw_camera(rng: &mut ChaCha8Rng, options: &BandOptions) -> Result<Pose, DatasetError> {
    let height = uniform(rng, options.camera_height_m);
    let tilt = uniform(rng, (0.0, options.max_tilt_deg)).to_radians();
    let azimuth = rng.gen_range(0.0..2.0 * PI);
    let turn = rng.gen_range(0.0..2.0 * PI);
    let jitter = options.look_at_jitter_m;
    let look_at = Vector3::new(
        uniform(rng, (-jitter, jitter)),
        uniform(rng, (-jitter, jitter)),
        0.0,
    );
    let up = Vector3::new(
        tilt.sin() * azimuth.cos(),
        tilt.sin() * azimuth.sin(),
        tilt.cos(),
    );
    let centre = look_at + up * (height / tilt.cos());
    let z = -up;
    let reference = Vector3::new(turn.cos(), turn.sin(), 0.0);
    let x = reference - z * reference.dot(&z);
    if x.norm() < 1e-6 {
        return Err(DatasetError::invalid("camera", "degenerate orientation"));
    }
    let x = x.normalize();
    let y = z.cross(&x);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Ok(Pose::from_parts(
        Translation3::from(centre),
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

/// A peg's top disc, foot disc and camera-facing side billboard.
fn peg_objects(peg: &Peg, camera_centre: &Vector3<f64>) -> Vec<PlanarObject> {
    let (r, h) = (peg.radius, peg.height);
    let [px, py] = peg.center;
    let top_albedo = 0.82;
    let side_albedo = 0.62;
    let top = PlanarObject::new(
        format!("peg {} top", peg.name),
        Pose::translation(px, py, h),
        Extent::ellipse(2.0 * r, 2.0 * r),
        Material::Uniform { albedo: top_albedo },
    );
    let foot = PlanarObject::new(
        format!("peg {} foot", peg.name),
        Pose::translation(px, py, PEG_FOOT_Z),
        Extent::ellipse(2.0 * r, 2.0 * r),
        Material::Uniform {
            albedo: side_albedo,
        },
    );
    let towards = Vector3::new(camera_centre.x - px, camera_centre.y - py, 0.0);
    let normal = if towards.norm() > 1e-9 {
        towards.normalize()
    } else {
        Vector3::x()
    };
    let up = Vector3::z();
    let along = up.cross(&normal);
    let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[along, up, normal]));
    let side = PlanarObject::new(
        format!("peg {} side", peg.name),
        Pose::from_parts(
            Translation3::new(px, py, 0.0),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ),
        Extent::rectangle([-r, PEG_FOOT_Z], [r, h]),
        Material::Uniform {
            albedo: side_albedo,
        },
    );
    vec![top, foot, side]
}

/// The sphere round a tool's working end (see [`tool_objects`]): the two
/// jaws of a gripper, the converging points of tweezers.
fn tool_tip(kind: u32, tip: &Vector3<f64>, yaw: f64) -> GripperTip {
    // Offset of the working end's centre from `tip` and its radius, metres.
    let (offset, radius) = if kind == 0 {
        ([0.02, 0.002], 0.025)
    } else {
        ([0.0, 0.01], 0.022)
    };
    let (c, s) = (yaw.cos(), yaw.sin());
    GripperTip {
        frame: BAND_BOARD.into(),
        position: [
            tip.x + c * offset[0] - s * offset[1],
            tip.y + s * offset[0] + c * offset[1],
            tip.z,
        ],
        radius,
    }
}

/// A tool whose tip is at `tip` (board frame): tweezers (`kind` 0: two
/// 100 × 5 mm prongs converging to the tip) or gripper tips (two 25 × 12 mm
/// jaws 20 mm apart), turned by `yaw`. `index` separates the heights of
/// several tools.
fn tool_objects(
    kind: u32,
    tip: &Vector3<f64>,
    yaw: f64,
    albedo: f32,
    index: u32,
) -> Vec<PlanarObject> {
    let lift = 0.002 * f64::from(index);
    let place = |offset: [f64; 2], angle: f64, dz: f64| {
        let (c, s) = (yaw.cos(), yaw.sin());
        Pose::from_parts(
            Translation3::new(
                tip.x + c * offset[0] - s * offset[1],
                tip.y + s * offset[0] + c * offset[1],
                tip.z + dz + lift,
            ),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw + angle),
        )
    };
    let mut parts = Vec::new();
    if kind == 0 {
        for (k, (lateral, angle)) in [(0.0, 0.0), (0.007, 0.06)].iter().enumerate() {
            parts.push(PlanarObject::new(
                "tool tweezers prong",
                place([0.048, *lateral], *angle, 0.001 * k as f64),
                Extent::centred(0.1, 0.005),
                Material::Uniform { albedo },
            ));
        }
    } else {
        for (k, lateral) in [0.0, 0.02].iter().enumerate() {
            parts.push(PlanarObject::new(
                "tool gripper jaw",
                place([0.0, *lateral], 0.0, 0.001 * k as f64),
                Extent::centred(0.025, 0.012),
                Material::Uniform { albedo },
            ));
        }
        parts.push(PlanarObject::new(
            "tool gripper body",
            place([0.02, 0.01], 0.0, 0.004),
            Extent::centred(0.03, 0.045),
            Material::Uniform {
                albedo: albedo * 0.8,
            },
        ));
    }
    parts
}
