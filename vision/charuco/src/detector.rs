//! The per-camera detector of a whole rig: one candidate search for all
//! dictionaries, codes read once per bit size, sub-pixel corners, ChArUco
//! corners from the board's own model, and one joint pose per target.

use std::collections::HashMap;
use std::sync::atomic::{AtomicUsize, Ordering};

use geometry::CameraModel;
use nalgebra::{Point2, Point3};
use opencv::core::Mat;
use opencv::imgproc;
use opencv::prelude::*;
use rig::{CharucoSpec, Rig, TargetSpec};

use crate::apriltags::{
    border_levels, tag_crops, AprilTagReader, AprilTagSearch, FoundTag, TagCrop,
};
use crate::candidates::{add_quads, find_quads, CandidateParams, Quad};
use crate::chess_lattice::{board_placements, dark_share_of_white_squares, faces_camera};
use crate::decode::{code_agreement, decode_quad, DecodedMarker, MarkerPolarity};
use crate::dictionary::CodeBook;
use crate::edge_lines::{refine_corners, EdgeGeometry};
use crate::gray_image::GrayImage;
use crate::pnp::{
    solve_pose, solve_pose_candidates, solve_single_marker_pose, PointObservation, PoseEstimate,
    PoseRejection, PoseSolverParams,
};
use crate::saddle::{refine_saddle, SaddleWindow};
use crate::CharucoError;

/// White margin assumed outside a single marker's border, in code cells, when
/// the rig does not say (the benchmark's cut-out sheets leave 0.45 cells).
const ASSUMED_QUIET_ZONE_CELLS: f64 = 0.4;
/// Fewest markers for a marker square or set: one alone flips (pitfall 6).
const MIN_MARKERS_PER_TARGET: usize = 2;
/// Fewest board markers to predict ChArUco corners from: one is enough,
/// because both of its pose candidates are tried and the chessboard corners
/// decide between them.
const MIN_BOARD_MARKERS: usize = 1;
/// Fewest ChArUco corners for a board pose.
const MIN_CHARUCO_CORNERS: usize = 6;
/// A board pose must reproject its refined markers' corners this close, px
/// (a square off is tens of pixels; marker corners are good to a few tenths).
const MAX_MARKER_DISAGREEMENT_PX: f64 = 3.0;
/// Board-marker predictors reprojecting worse than this (RMS, px) mix a
/// misread marker with good ones.
const MAX_PREDICTOR_RMS_PX: f64 = 2.0;
/// Board-level check of a ChArUco pose: the cells of the board's markers,
/// read where the pose puts them, must mostly match the codes the board
/// model expects (a pose one square off or flipped reads ~50 %).
const MIN_CODE_AGREEMENT: f64 = 0.75;
/// Cells read before the check means anything.
const MIN_VERIFIED_CELLS: usize = 100;
/// Markers with smaller cells are too blurred to read reliably, px.
const MIN_VERIFIED_CELL_PX: f64 = 2.0;
/// Board markers may read with up to N²/5 wrong cells (5 of a 5×5 code).
const LENIENT_BIT_ERROR_DIVISOR: u32 = 5;
/// ChArUco corners are saddle points good to a tenth of a pixel or two; a
/// board pose fitting them worse than this is resting on something else.
const MAX_CHARUCO_RESIDUAL_PX: f64 = 0.5;
/// Without a code check, a board pose needs this many corners and this
/// many markers where it puts them.
const MIN_UNVERIFIED_CORNERS: usize = 16;
const MIN_SUPPORTING_MARKERS: usize = 2;
/// Re-predictions of the chessboard corners from those already found.
const GROWTH_ROUNDS: usize = 3;
/// A saddle that lands farther than this share of a square from its
/// prediction belongs to something else.
const MAX_SADDLE_SHIFT_SQUARES: f64 = 0.2;
/// A board marker not decoded is recovered where the board's pose puts it
/// when at least this share of its cells read as its code (a covered
/// marker, a chess square or the board's 180° twin read 50–75 %).
const MIN_RECOVERED_AGREEMENT: f64 = 0.9;
/// Markers with smaller cells are not read back at a predicted place, px.
const MIN_RECOVERED_CELL_PX: f64 = 1.2;
/// Markers tried one by one as predictors when all together fail.
const MAX_SINGLE_MARKER_PREDICTORS: usize = 6;
/// A board pose from marker corners alone must fit them this well (RMS,
/// px): edge-line corners are good to a few tenths.
const MAX_MARKER_POSE_RESIDUAL_PX: f64 = 1.0;
/// Board poses this far apart (rotation, rad; translation, share of the
/// distance) are different answers, not one answer measured twice.
const DISTINCT_POSE_RAD: f64 = 0.035;
const DISTINCT_POSE_SHARE: f64 = 0.02;
/// A rival hypothesis with this share of the accepted one's corners,
/// fitting them less than this many times worse, makes a board whose codes
/// cannot be read ambiguous (true poses fit their saddles to ~0.1 px, a
/// flip's forced saddles to 0.4–0.7 px; far 540p and 720p frames of a
/// planar flip fitted 0.46–0.49 px against the truth's 0.62–0.67 px).
const RIVAL_CORNER_SHARE: f64 = 0.8;
const RIVAL_RESIDUAL_RATIO: f64 = 1.5;
/// A board placed by its chessboard alone must show this share of its
/// corners as saddles where the pose puts them.
const MIN_LATTICE_CORNER_SHARE: f64 = 0.6;
/// Of the samples over a ChArUco board's white squares, at least this share
/// is dark (its markers are about three-quarters black; a plain
/// chessboard's white squares give none).
const MIN_MARKER_DARK_SHARE: f64 = 0.3;

/// How well the camera model is known: board poses are checked against it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum LensKnowledge {
    /// Calibrated: a board pose must fit its corners to a fraction of a pixel.
    #[default]
    Calibrated,
    /// A first estimate (while calibrating it): the lens itself may leave
    /// pixels of residual, so only the code check and looser fits guard.
    Approximate,
}

impl LensKnowledge {
    /// Largest RMS of a board pose's ChArUco corners, px.
    fn max_charuco_residual_px(self) -> f64 {
        match self {
            LensKnowledge::Calibrated => MAX_CHARUCO_RESIDUAL_PX,
            LensKnowledge::Approximate => APPROXIMATE_LENS_RESIDUAL_PX,
        }
    }

    /// Largest disagreement of a board pose with its markers, px.
    fn max_marker_disagreement_px(self) -> f64 {
        match self {
            LensKnowledge::Calibrated => MAX_MARKER_DISAGREEMENT_PX,
            LensKnowledge::Approximate => 2.0 * MAX_MARKER_DISAGREEMENT_PX,
        }
    }
}

/// With an approximate lens, a board pose may fit its corners this loosely,
/// px: an unmodelled k1 of 0.1 bends a board's edge by a few pixels.
const APPROXIMATE_LENS_RESIDUAL_PX: f64 = 3.0;

/// White margin outside an AprilTag's black square, in code cells, for its
/// edge profiles: libapriltag's own images have one cell, but tags are often
/// cut out closer (the benchmark's cards leave 0.6 cells of a tag36h11 at
/// 0.140 m), so the ArUco markers' assumption holds here too.
const APRILTAG_QUIET_ZONE_CELLS: f64 = ASSUMED_QUIET_ZONE_CELLS;

/// Tuning of the detector.
#[derive(Debug, Clone, Default)]
pub struct DetectorParams {
    pub candidates: CandidateParams,
    pub polarity: MarkerPolarity,
    pub solver: PoseSolverParams,
    pub lens: LensKnowledge,
    /// libapriltag's settings, for the rig's AprilTag families.
    pub apriltag: apriltag_detect::TagDetectorSettings,
    /// Where libapriltag looks: round the unclaimed candidate quads, or the
    /// whole image.
    pub apriltag_search: AprilTagSearch,
}

/// Whether markers found where a pose puts them get their corners fitted
/// to their edges (measurements) or keep the predicted ones (a record).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum EdgeFit {
    Fit,
    Skip,
}

/// Fruitless rescue searches in a row after which a camera (one that does
/// not see the board at all, say) tries only every `RESCUE_BACKOFF_PERIOD`th
/// frame.
const MAX_FRUITLESS_RESCUES: usize = 5;
const RESCUE_BACKOFF_PERIOD: usize = 4;

/// How the rescue search has fared in this camera's recent frames.
#[derive(Debug, Default)]
struct RescueHistory {
    /// Rescues in a row that posed no board (reset by any posed board,
    /// with or without a rescue).
    fruitless: AtomicUsize,
    /// Frames that would have been rescued while backing off.
    skipped: AtomicUsize,
}

impl RescueHistory {
    fn worth_trying(&self) -> bool {
        if self.fruitless.load(Ordering::Relaxed) < MAX_FRUITLESS_RESCUES {
            return true;
        }
        self.skipped
            .fetch_add(1, Ordering::Relaxed)
            .is_multiple_of(RESCUE_BACKOFF_PERIOD)
    }

    fn record(&self, posed: bool) {
        if posed {
            self.fruitless.store(0, Ordering::Relaxed);
        } else {
            self.fruitless.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// A rig marker found in the image.
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerDetection {
    /// Index of the target in the rig.
    pub target: usize,
    pub id: u32,
    /// Corners TL, TR, BR, BL: sub-pixel when `refined`, else whole-pixel
    /// (kept only for ChArUco boards, to predict the chessboard corners).
    pub corners_px: [Point2<f64>; 4],
    pub refined: bool,
    /// Read with more wrong cells than the dictionary corrects (a board's
    /// ids are read leniently: its pose must then confirm them).
    pub lenient: bool,
}

/// A ChArUco corner found in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharucoCorner {
    pub id: u32,
    pub pixel: Point2<f64>,
}

/// What became of one target in one image.
#[derive(Debug, Clone, PartialEq)]
pub enum TargetOutcome {
    /// No marker of the target was seen.
    NotSeen,
    /// Seen, but no trustworthy pose.
    Rejected(PoseRejection),
    /// A pose (boxed: it is ten times the size of the other outcomes).
    Pose(Box<PoseEstimate>),
}

/// One target's result.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetResult {
    pub target: usize,
    pub markers_seen: usize,
    /// ChArUco corners used (boards only).
    pub charuco_corners: Vec<CharucoCorner>,
    pub outcome: TargetOutcome,
}

/// Everything found in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct ImageDetections {
    pub markers: Vec<MarkerDetection>,
    /// Candidates read as a code of a rig dictionary that no target uses.
    pub foreign_markers: usize,
    /// Markers whose corners could not be refined (dropped, except board
    /// markers, which only predict chessboard corners).
    pub unrefined_markers: usize,
    pub targets: Vec<TargetResult>,
}

impl ImageDetections {
    /// What this image measured of target `target` (whose spec is `spec`):
    /// its ChArUco corners for a board, else the corners of its refined
    /// markers, each with its place in the target frame — the points a
    /// calibration fits.
    pub fn target_points(&self, target: usize, spec: &TargetSpec) -> Vec<PointObservation> {
        match spec.charuco() {
            Some(board) => self
                .targets
                .get(target)
                .map(|result| {
                    result
                        .charuco_corners
                        .iter()
                        .map(|corner| PointObservation {
                            point_in_target: board.corner_in_board(corner.id),
                            pixel: corner.pixel,
                        })
                        .collect()
                })
                .unwrap_or_default(),
            None => {
                let models = spec.markers();
                self.markers
                    .iter()
                    .filter(|marker| marker.target == target && marker.refined)
                    .filter_map(|marker| {
                        let model = models.iter().find(|model| model.id == marker.id)?;
                        Some((0..4).map(move |k| PointObservation {
                            point_in_target: model.corners_in_target[k],
                            pixel: marker.corners_px[k],
                        }))
                    })
                    .flatten()
                    .collect()
            }
        }
    }
}

struct TargetModel {
    spec: TargetSpec,
    /// Marker id → corners in the target frame.
    corners_by_id: HashMap<u32, [Point3<f64>; 4]>,
}

impl TargetModel {
    /// The corners of `markers` (of this target) paired with where the
    /// target frame has them.
    fn marker_observations<'a>(
        &self,
        markers: impl IntoIterator<Item = &'a MarkerDetection>,
    ) -> Vec<PointObservation> {
        markers
            .into_iter()
            .filter_map(|marker| {
                let corners = self.corners_by_id.get(&marker.id)?;
                Some(
                    corners
                        .iter()
                        .zip(marker.corners_px)
                        .map(|(point_in_target, pixel)| PointObservation {
                            point_in_target: *point_in_target,
                            pixel,
                        }),
                )
            })
            .flatten()
            .collect()
    }
}

/// A detector for one camera of a rig, built once and reused per frame.
pub struct RigDetector {
    camera_name: String,
    camera: CameraModel,
    image_size: (u32, u32),
    intrinsics_path: String,
    /// Code books of the rig's ArUco dictionaries.
    books: Vec<CodeBook>,
    /// The rig-dictionary index of each code book.
    book_dictionary: Vec<usize>,
    /// libapriltag, when the rig has AprilTag families.
    apriltags: Option<AprilTagReader>,
    targets: Vec<TargetModel>,
    /// (rig dictionary index, id) → target index.
    owner: HashMap<(usize, u32), usize>,
    params: DetectorParams,
    rescues: RescueHistory,
    /// How the chessboard-only search has fared (a camera that never sees
    /// the board backs off).
    lattice_searches: RescueHistory,
}

impl RigDetector {
    /// Builds the detector of camera `camera_name` of `rig`.
    pub fn new(
        rig: &Rig,
        camera_name: &str,
        params: DetectorParams,
    ) -> Result<RigDetector, CharucoError> {
        let camera_spec =
            rig.camera(camera_name)
                .ok_or_else(|| CharucoError::UnsupportedImage {
                    reason: format!("the rig has no camera {camera_name:?}"),
                })?;
        let dictionaries = rig.dictionaries();
        let book_dictionary: Vec<usize> = (0..dictionaries.len())
            .filter(|&index| !dictionaries[index].is_apriltag())
            .collect();
        let mut books = book_dictionary
            .iter()
            .map(|&index| CodeBook::new(dictionaries[index]))
            .collect::<Result<Vec<_>, _>>()?;
        let apriltags = AprilTagReader::new(&dictionaries, params.apriltag)?;
        // Small ChArUco markers far away often read with a few wrong cells;
        // the board's own ids are read leniently, because a board pose must
        // then pass its chessboard corners and the board-wide code check.
        for spec in &rig.targets {
            if spec.charuco().is_some() {
                if let Some(book) = books
                    .iter_mut()
                    .find(|book| book.dictionary == spec.dictionary)
                {
                    let bits = spec.dictionary.marker_bits;
                    book.set_lenient(spec.marker_ids(), bits * bits / LENIENT_BIT_ERROR_DIVISOR);
                }
            }
        }
        let mut targets = Vec::new();
        let mut owner = HashMap::new();
        for (index, spec) in rig.targets.iter().enumerate() {
            let book = dictionaries
                .iter()
                .position(|dictionary| *dictionary == spec.dictionary)
                .unwrap_or_default();
            let mut corners_by_id = HashMap::new();
            for marker in spec.markers() {
                owner.insert((book, marker.id), index);
                corners_by_id.insert(marker.id, marker.corners_in_target);
            }
            targets.push(TargetModel {
                spec: spec.clone(),
                corners_by_id,
            });
        }
        let intrinsics = &camera_spec.intrinsics;
        Ok(RigDetector {
            camera_name: camera_name.to_string(),
            camera: intrinsics.camera_model(),
            image_size: (intrinsics.image_width, intrinsics.image_height),
            intrinsics_path: camera_spec.intrinsics_path.display().to_string(),
            books,
            book_dictionary,
            apriltags,
            targets,
            owner,
            params,
            rescues: RescueHistory::default(),
            lattice_searches: RescueHistory::default(),
        })
    }

    /// The code books of the rig's ArUco dictionaries (board ids lenient).
    pub fn code_books(&self) -> &[CodeBook] {
        &self.books
    }

    /// The camera model the detector projects with.
    pub fn camera(&self) -> &CameraModel {
        &self.camera
    }

    /// Detects every target in an 8-bit image (gray or BGR).
    pub fn detect(&self, image: &Mat) -> Result<ImageDetections, CharucoError> {
        let (width, height) = (image.cols() as u32, image.rows() as u32);
        if (width, height) != self.image_size {
            return Err(CharucoError::ImageSizeMismatch {
                camera: self.camera_name.clone(),
                width,
                height,
                expected_width: self.image_size.0,
                expected_height: self.image_size.1,
                intrinsics: self.intrinsics_path.clone(),
            });
        }
        let gray_mat = to_gray(image)?;
        let gray = GrayImage::from_mat(&gray_mat)?;
        let mut quads = if self.books.is_empty() && !self.tags_in_candidates() {
            Vec::new()
        } else {
            find_quads(&gray_mat, &self.params.candidates)?
        };
        let mut detections = self.detect_in_quads(&gray, &quads)?;
        if self.unposed_boards(&detections).is_empty() {
            self.rescues.record(true);
            self.lattice_searches.record(true);
            return Ok(detections);
        }
        self.rescue_boards(&gray_mat, &gray, &mut quads, &mut detections)?;
        let unposed = self.unposed_boards(&detections);
        if !unposed.is_empty() && self.lattice_searches.worth_trying() {
            let mut posed = false;
            for index in unposed {
                posed |= self.place_board_by_lattice(&gray_mat, &gray, index, &mut detections)?;
            }
            self.lattice_searches.record(posed);
        }
        Ok(detections)
    }

    /// The rig's ChArUco boards that got no pose.
    fn unposed_boards(&self, detections: &ImageDetections) -> Vec<usize> {
        detections
            .targets
            .iter()
            .filter(|result| {
                self.is_board(result.target) && !matches!(result.outcome, TargetOutcome::Pose(_))
            })
            .map(|result| result.target)
            .collect()
    }

    /// A board left unposed: its markers may be too small or faint for the
    /// first thresholds. Finer ones add candidates; only the new ones are
    /// read, and only the unposed boards are solved again.
    fn rescue_boards(
        &self,
        gray_mat: &Mat,
        gray: &GrayImage,
        quads: &mut Vec<Quad>,
        detections: &mut ImageDetections,
    ) -> Result<(), CharucoError> {
        let rescue = &self.params.candidates.rescue_passes;
        if rescue.is_empty() || quads.is_empty() || !self.rescues.worth_trying() {
            return Ok(());
        }
        let unposed_boards = self.unposed_boards(detections);
        let first_new = quads.len();
        add_quads(gray_mat, &self.params.candidates, rescue, quads)?;
        let (decoded, _) = self.read_candidates(gray, &quads[first_new..]);
        let decoded: Vec<DecodedMarker> = decoded
            .into_iter()
            .filter(|marker| {
                self.owner
                    .get(&(marker.book, marker.id))
                    .is_some_and(|target| {
                        unposed_boards.contains(target)
                            && !detections
                                .markers
                                .iter()
                                .any(|m| m.target == *target && m.id == marker.id)
                    })
            })
            .collect();
        if decoded.is_empty() {
            self.rescues.record(false);
            return Ok(());
        }
        let (markers, _, unrefined) = self.refine_markers(gray, decoded);
        detections.markers.extend(markers);
        detections.unrefined_markers += unrefined;
        let mut posed = false;
        for index in unposed_boards {
            let (result, recovered) = self.solve_target(gray, index, &detections.markers);
            posed |= matches!(result.outcome, TargetOutcome::Pose(_));
            detections.targets[index] = result;
            merge_recovered(&mut detections.markers, index, true, recovered);
        }
        self.rescues.record(posed);
        Ok(())
    }

    /// Board `index`, still unposed, found by its chessboard alone (its
    /// markers unreadable): each placement its black squares' lattice allows
    /// predicts the saddles, and only a single verified one is kept (two
    /// would be an ambiguity, not a pose). True when it posed the board.
    fn place_board_by_lattice(
        &self,
        gray_mat: &Mat,
        gray: &GrayImage,
        index: usize,
        detections: &mut ImageDetections,
    ) -> Result<bool, CharucoError> {
        let Some(board) = self.targets[index].spec.charuco() else {
            return Ok(false);
        };
        let placements = board_placements(gray_mat, board)?;
        let seen: Vec<&MarkerDetection> = detections
            .markers
            .iter()
            .filter(|m| m.target == index)
            .collect();
        let predictor_solver = PoseSolverParams {
            min_points: MIN_CHARUCO_CORNERS,
            ..self.params.solver
        };
        let mut verified: Vec<(PoseEstimate, Vec<CharucoCorner>)> = Vec::new();
        let mut grown: Vec<CornerFit> = Vec::new();
        for placement in &placements {
            let Ok(poses) =
                solve_pose_candidates(&placement.square_corners, &self.camera, &predictor_solver)
            else {
                continue;
            };
            // Both planar flips: a far board's squares barely tell them
            // apart, its saddles do.
            for (camera_from_board, _) in &poses {
                if !faces_camera(camera_from_board) {
                    continue;
                }
                let corners = self.grow_charuco_corners(gray, board, camera_from_board, &[]);
                grown.extend(self.corner_fit(board, &corners));
                if let Some(estimate) =
                    self.verified_lattice_pose(gray, index, board, &corners, &seen)
                {
                    verified.push((estimate, corners));
                }
            }
        }
        // The same pose verified from two starts is one answer.
        if let Some((first, _)) = verified.first() {
            let first_pose = first.camera_from_target.pose;
            if verified.iter().all(|(other, _)| {
                other
                    .camera_from_target
                    .pose
                    .rotation
                    .angle_to(&first_pose.rotation)
                    <= DISTINCT_POSE_RAD
            }) {
                verified.truncate(1);
            }
        }
        if verified.len() != 1 {
            return Ok(false);
        }
        let Some((estimate, corners)) = verified.pop() else {
            return Ok(false);
        };
        if rival_ratio(&estimate, corners.len(), &grown).is_some() {
            return Ok(false);
        }
        let recovered = self.recover_board_markers(
            gray,
            index,
            &estimate.camera_from_target.pose,
            &seen,
            EdgeFit::Skip,
        );
        let markers_seen = seen.len();
        detections.targets[index] = TargetResult {
            target: index,
            markers_seen,
            charuco_corners: corners,
            outcome: TargetOutcome::Pose(Box::new(estimate)),
        };
        merge_recovered(&mut detections.markers, index, true, recovered);
        Ok(true)
    }

    /// A board pose from the saddles a lattice placement predicted, for a
    /// board whose markers could not vouch for it: nearly every corner found
    /// and fitted as tightly as a verified board's, the board's printed face
    /// towards the camera, its white squares holding markers (not a plain
    /// chessboard), and any marker or code that is readable agreeing.
    fn verified_lattice_pose(
        &self,
        gray: &GrayImage,
        index: usize,
        board: &CharucoSpec,
        corners: &[CharucoCorner],
        seen: &[&MarkerDetection],
    ) -> Option<PoseEstimate> {
        let min_corners = (MIN_LATTICE_CORNER_SHARE * f64::from(board.corner_count())).ceil();
        if (corners.len() as f64) < min_corners.max(MIN_UNVERIFIED_CORNERS as f64) {
            return None;
        }
        let solver = PoseSolverParams {
            min_points: MIN_CHARUCO_CORNERS,
            ..self.params.solver
        };
        let estimate =
            solve_pose(&corner_observations(board, corners), &self.camera, &solver).ok()?;
        let camera_from_board = estimate.camera_from_target.pose;
        if estimate.residual_px > self.params.lens.max_charuco_residual_px()
            || !faces_camera(&camera_from_board)
        {
            return None;
        }
        let model = &self.targets[index];
        if marker_disagreement(&self.camera, &estimate, seen, &model.corners_by_id)
            .is_some_and(|worst_px| worst_px > self.params.lens.max_marker_disagreement_px())
        {
            return None;
        }
        let (agreeing, read) = self.board_code_agreement(gray, index, &estimate)?;
        if read >= MIN_VERIFIED_CELLS && (agreeing as f64) < MIN_CODE_AGREEMENT * read as f64 {
            return None;
        }
        let dark_share =
            dark_share_of_white_squares(gray, &self.camera, board, &camera_from_board)?;
        (dark_share >= MIN_MARKER_DARK_SHARE).then_some(estimate)
    }

    fn is_board(&self, index: usize) -> bool {
        self.targets[index].spec.charuco().is_some()
    }

    fn tags_in_candidates(&self) -> bool {
        self.apriltags
            .as_ref()
            .is_some_and(|reader| reader.reads_candidates(self.params.apriltag_search))
    }

    /// Everything found from the candidate `quads` of one image.
    fn detect_in_quads(
        &self,
        gray: &GrayImage,
        quads: &[Quad],
    ) -> Result<ImageDetections, CharucoError> {
        let (decoded, tag_crops) = self.read_candidates(gray, quads);
        let (mut markers, mut foreign_markers, mut unrefined_markers) =
            self.refine_markers(gray, decoded);
        if let Some(reader) = &self.apriltags {
            let found = match &tag_crops {
                Some(crops) => reader.read_in(gray, crops)?,
                None => reader.read(gray)?,
            };
            let (tags, foreign, unrefined) = self.refine_tags(gray, found);
            markers.extend(tags);
            foreign_markers += foreign;
            unrefined_markers += unrefined;
        }
        let mut targets = Vec::with_capacity(self.targets.len());
        let mut recovered = Vec::new();
        for index in 0..self.targets.len() {
            let (result, found) = self.solve_target(gray, index, &markers);
            targets.push(result);
            recovered.push((index, found));
        }
        for (index, found) in recovered {
            merge_recovered(&mut markers, index, self.is_board(index), found);
        }
        Ok(ImageDetections {
            markers,
            foreign_markers,
            unrefined_markers,
            targets,
        })
    }

    /// The crops of an 8-bit image (gray or BGR) that libapriltag reads
    /// with [`AprilTagSearch::Candidates`]: round the candidate quads
    /// no ArUco marker of the rig claimed. `None` when the rig has no
    /// AprilTag families or they are read in the whole image.
    pub fn apriltag_crops(&self, image: &Mat) -> Result<Option<Vec<TagCrop>>, CharucoError> {
        let gray_mat = to_gray(image)?;
        let gray = GrayImage::from_mat(&gray_mat)?;
        let quads = find_quads(&gray_mat, &self.params.candidates)?;
        Ok(self.read_candidates(&gray, &quads).1)
    }

    /// The candidate search, run once: the quads read as ArUco codes of the
    /// rig's dictionaries, and — when AprilTags are searched round the
    /// candidates — the rectangles round the quads no marker of the rig
    /// claimed (a tag's black square is found like an ArUco marker's).
    #[allow(clippy::type_complexity)]
    fn read_candidates(
        &self,
        gray: &GrayImage,
        quads: &[Quad],
    ) -> (Vec<DecodedMarker>, Option<Vec<TagCrop>>) {
        let tags_in_candidates = self.tags_in_candidates();
        let mut decoded: Vec<DecodedMarker> = Vec::new();
        let mut unclaimed: Vec<&Quad> = Vec::new();
        // Centres of the quads read as markers of the rig.
        let mut claimed: Vec<Point2<f64>> = Vec::new();
        for quad in quads {
            let marker = if self.books.is_empty() {
                None
            } else {
                decode_quad(gray, quad, &self.books, self.params.polarity)
            };
            match marker {
                Some(marker) => {
                    let book = self.book_dictionary[marker.book];
                    // A code no target uses, or one read only leniently (a
                    // board's ids: a tag25h9 reads as a 5×5 board marker
                    // with 3–5 wrong cells), may be a tag.
                    if !self.owner.contains_key(&(book, marker.id))
                        || marker.bit_errors > self.books[marker.book].max_bit_errors()
                    {
                        unclaimed.push(quad);
                    } else {
                        claimed.push(quad.centre());
                    }
                    decoded.push(DecodedMarker { book, ..marker });
                }
                None => unclaimed.push(quad),
            }
        }
        let crops = match &self.apriltags {
            Some(reader) if tags_in_candidates => {
                // A quad round a marker of the rig is no tag (a board's
                // outline): a tag holds no marker.
                unclaimed.retain(|quad| {
                    !claimed.iter().any(|point| quad_contains(quad, point))
                        && reader.may_be_tag(gray, quad)
                });
                Some(tag_crops(unclaimed, gray.width, gray.height))
            }
            _ => None,
        };
        (decoded, crops)
    }

    fn refine_markers(
        &self,
        gray: &GrayImage,
        decoded: Vec<DecodedMarker>,
    ) -> (Vec<MarkerDetection>, usize, usize) {
        let mut best_by_key: HashMap<(usize, u32), DecodedMarker> = HashMap::new();
        let mut foreign = 0;
        for marker in decoded {
            let key = (marker.book, marker.id);
            if !self.owner.contains_key(&key) {
                foreign += 1;
                continue;
            }
            let keep = best_by_key.get(&key).is_none_or(|kept| {
                (marker.bit_errors, -perimeter(&marker.corners))
                    < (kept.bit_errors, -perimeter(&kept.corners))
            });
            if keep {
                best_by_key.insert(key, marker);
            }
        }
        let mut markers = Vec::new();
        let mut unrefined = 0;
        let mut keys: Vec<(usize, u32)> = best_by_key.keys().copied().collect();
        keys.sort_unstable();
        for key in keys {
            let Some(marker) = best_by_key.get(&key) else {
                continue;
            };
            let Some(&target) = self.owner.get(&key) else {
                continue;
            };
            let geometry = self.edge_geometry(target, marker);
            // `marker.book` is the rig's dictionary index by now.
            let lenient = self
                .book_dictionary
                .iter()
                .position(|&dictionary| dictionary == marker.book)
                .is_some_and(|book| marker.bit_errors > self.books[book].max_bit_errors());
            match refine_corners(gray, &self.camera, &marker.corners, geometry) {
                Some(corners_px) => markers.push(MarkerDetection {
                    target,
                    id: marker.id,
                    corners_px,
                    refined: true,
                    lenient,
                }),
                None => {
                    unrefined += 1;
                    // A board marker's corners only predict where the
                    // chessboard corners are, which the saddle refinement
                    // then measures: whole pixels are good enough for that.
                    if self.targets[target].spec.charuco().is_some() {
                        markers.push(MarkerDetection {
                            target,
                            id: marker.id,
                            corners_px: marker.corners,
                            refined: false,
                            lenient,
                        });
                    }
                }
            }
        }
        (markers, foreign, unrefined)
    }

    /// The rig's AprilTags among libapriltag's finds, one per (family, id),
    /// refined on their edges (libapriltag's own corners when the edges do
    /// not fit, only for AprilGrids); with the counts of tags no target uses
    /// and of tags dropped because their edges did not fit.
    fn refine_tags(
        &self,
        gray: &GrayImage,
        found: Vec<FoundTag>,
    ) -> (Vec<MarkerDetection>, usize, usize) {
        let mut best_by_key: HashMap<(usize, u32), FoundTag> = HashMap::new();
        let mut foreign = 0;
        for tag in found {
            let key = (tag.dictionary, tag.id);
            if !self.owner.contains_key(&key) {
                foreign += 1;
                continue;
            }
            let keep = best_by_key
                .get(&key)
                .is_none_or(|kept| tag.decision_margin > kept.decision_margin);
            if keep {
                best_by_key.insert(key, tag);
            }
        }
        let mut keys: Vec<(usize, u32)> = best_by_key.keys().copied().collect();
        keys.sort_unstable();
        let mut markers = Vec::new();
        let mut unrefined = 0;
        for key in keys {
            let (Some(tag), Some(&target)) = (best_by_key.get(&key), self.owner.get(&key)) else {
                continue;
            };
            let cells = f64::from(self.targets[target].spec.dictionary.marker_bits + 2);
            let refined = border_levels(gray, &tag.corners, cells).and_then(|(inside, outside)| {
                let cell_px = perimeter(&tag.corners) / 4.0 / cells;
                let geometry =
                    EdgeGeometry::for_marker(cell_px, APRILTAG_QUIET_ZONE_CELLS, inside, outside);
                refine_corners(gray, &self.camera, &tag.corners, geometry)
            });
            match refined {
                Some(corners_px) => markers.push(MarkerDetection {
                    target,
                    id: tag.id,
                    corners_px,
                    refined: true,
                    lenient: false,
                }),
                // Edges that do not fit straight lines (occluded, cut by the
                // image border, or another tag's corner squares in the way):
                // as for ArUco markers, the tag is dropped, unless it belongs
                // to an AprilGrid, whose many other tags outvote a corner
                // that libapriltag placed a little off.
                None if self.targets[target].spec.aprilgrid().is_some() => {
                    markers.push(MarkerDetection {
                        target,
                        id: tag.id,
                        corners_px: tag.corners,
                        refined: true,
                        lenient: false,
                    })
                }
                None => unrefined += 1,
            }
        }
        (markers, foreign, unrefined)
    }

    fn edge_geometry(&self, target: usize, marker: &DecodedMarker) -> EdgeGeometry {
        let model = &self.targets[target];
        let cells = f64::from(model.spec.dictionary.marker_bits + 2);
        let cell_px = perimeter(&marker.corners) / 4.0 / cells;
        EdgeGeometry::for_marker(
            cell_px,
            self.quiet_zone_cells(target),
            marker.inside_level,
            marker.outside_level,
        )
    }

    /// The target's pose from its markers (and, for a board, its ChArUco
    /// corners); with a board, also the board markers that were not decoded
    /// but read where the board's pose puts them.
    fn solve_target(
        &self,
        gray: &GrayImage,
        index: usize,
        markers: &[MarkerDetection],
    ) -> (TargetResult, Vec<MarkerDetection>) {
        let model = &self.targets[index];
        let seen: Vec<&MarkerDetection> = markers.iter().filter(|m| m.target == index).collect();
        let mut result = TargetResult {
            target: index,
            markers_seen: seen.len(),
            charuco_corners: Vec::new(),
            outcome: TargetOutcome::NotSeen,
        };
        if seen.is_empty() {
            return (result, Vec::new());
        }
        let marker_points = model.marker_observations(seen.iter().copied());
        let Some(board) = model.spec.charuco() else {
            result.outcome = if seen.len() == 1 {
                // One marker: only when the image decides its planar flip.
                outcome(solve_single_marker_pose(
                    &marker_points,
                    &self.camera,
                    &self.params.solver,
                ))
            } else if seen.len() < MIN_MARKERS_PER_TARGET {
                TargetOutcome::Rejected(PoseRejection::TooFewPoints {
                    found: marker_points.len(),
                    needed: 4 * MIN_MARKERS_PER_TARGET,
                })
            } else {
                outcome(solve_pose(
                    &marker_points,
                    &self.camera,
                    &self.params.solver,
                ))
            };
            return (result, Vec::new());
        };
        if seen.len() < MIN_BOARD_MARKERS {
            result.outcome = TargetOutcome::Rejected(PoseRejection::TooFewPoints {
                found: 4 * seen.len(),
                needed: 4 * MIN_BOARD_MARKERS,
            });
            return (result, Vec::new());
        }
        // Few, small markers often leave their pose ambiguous; each candidate
        // predicts the chessboard corners, and the one whose predictions land
        // on saddles wins (the 40-corner pose that follows is unambiguous).
        // A single marker (four points) may predict: its two candidate poses
        // are both tried.
        let predictor_solver = PoseSolverParams {
            min_points: 4,
            ..self.params.solver
        };
        let predictors =
            match solve_pose_candidates(&marker_points, &self.camera, &predictor_solver) {
                Ok(predictors) => predictors,
                Err(rejection) => {
                    result.outcome = TargetOutcome::Rejected(rejection);
                    return (result, Vec::new());
                }
            };
        // Each hypothesis is grown and checked on its own; the verified one
        // whose marker codes agree best wins. Choosing by corner count alone
        // can prefer a wrong hypothesis that lands on saddles of the
        // periodic chessboard.
        let mut best: Option<(f64, Vec<CharucoCorner>, TargetOutcome, bool)> = None;
        let mut fallback: Option<(Vec<CharucoCorner>, TargetOutcome)> = None;
        // Every hypothesis's corners, fitted only if the codes cannot say
        // which one is right.
        let mut grown: Vec<Vec<CharucoCorner>> = Vec::new();
        let mut try_predictor = |camera_from_board: &geometry::Pose,
                                 points: &[PointObservation]| {
            let corners = self.grow_charuco_corners(gray, board, camera_from_board, points);
            grown.push(corners.clone());
            let (outcome, agreement, codes_read) =
                self.verified_board_pose(gray, index, board, &corners, &seen);
            match outcome {
                TargetOutcome::Pose(_) => {
                    if best
                        .as_ref()
                        .is_none_or(|(score, _, _, _)| agreement > *score)
                    {
                        best = Some((agreement, corners, outcome, codes_read));
                    }
                    true
                }
                _ => {
                    if fallback
                        .as_ref()
                        .is_none_or(|(kept, _)| corners.len() > kept.len())
                    {
                        fallback = Some((corners, outcome));
                    }
                    false
                }
            }
        };
        let mut verified = false;
        for (camera_from_board, _) in predictors
            .iter()
            .filter(|(_, rms_px)| *rms_px <= MAX_PREDICTOR_RMS_PX)
        {
            verified |= try_predictor(camera_from_board, &marker_points);
        }
        // All markers together predicted no verified board: one of them may
        // be a misread. Each marker alone (both of its planar poses), strict
        // reads and large markers first, predicts from its own corners.
        if !verified && seen.len() > 1 {
            let mut singles: Vec<&MarkerDetection> = seen.clone();
            singles.sort_by(|a, b| {
                a.lenient
                    .cmp(&b.lenient)
                    .then(perimeter(&b.corners_px).total_cmp(&perimeter(&a.corners_px)))
            });
            for marker in singles.into_iter().take(MAX_SINGLE_MARKER_PREDICTORS) {
                let points = model.marker_observations([marker]);
                let Ok(poses) = solve_pose_candidates(&points, &self.camera, &predictor_solver)
                else {
                    continue;
                };
                for (camera_from_board, _) in &poses {
                    verified |= try_predictor(camera_from_board, &points);
                }
                if verified {
                    break;
                }
            }
        }
        let (corners, outcome) = match (best, fallback) {
            // Codes too small to read cannot tell a planar flip from the
            // true pose: a rival grown as far and fitting nearly as well
            // makes the board ambiguous.
            (Some((_, corners, TargetOutcome::Pose(estimate), false)), _) => {
                let fits: Vec<CornerFit> = grown
                    .iter()
                    .filter_map(|grown_corners| self.corner_fit(board, grown_corners))
                    .collect();
                match rival_ratio(&estimate, corners.len(), &fits) {
                    Some(ratio) => (
                        corners,
                        TargetOutcome::Rejected(PoseRejection::Ambiguous { ratio }),
                    ),
                    None => (corners, TargetOutcome::Pose(estimate)),
                }
            }
            (Some((_, corners, outcome, _)), _) => (corners, outcome),
            (None, Some(rejected)) => rejected,
            (None, None) => (
                Vec::new(),
                TargetOutcome::Rejected(PoseRejection::Degenerate {
                    reason: "the board's markers reproject too poorly to predict its corners"
                        .into(),
                }),
            ),
        };
        let (outcome, corners) = match outcome {
            TargetOutcome::Pose(_) => (outcome, corners),
            // Too few or unverifiable chessboard corners: the board's
            // decoded markers are points of the same board.
            rejected => match self.board_pose_from_markers(gray, index, &seen) {
                Some(estimate) => (TargetOutcome::Pose(Box::new(estimate)), Vec::new()),
                None => (rejected, corners),
            },
        };
        // The markers the pose puts where their codes read, for the record
        // (the pose rests on the chessboard corners, or already used them):
        // predicted corners, no edge fits.
        let recovered = match &outcome {
            TargetOutcome::Pose(estimate) => self.recover_board_markers(
                gray,
                index,
                &estimate.camera_from_target.pose,
                &seen,
                EdgeFit::Skip,
            ),
            _ => Vec::new(),
        };
        result.outcome = outcome;
        result.charuco_corners = corners;
        (result, recovered)
    }

    /// The board markers not decoded in the image but found where
    /// `camera_from_board` puts them: their cells read as their code (a
    /// covered marker or a chess square reads as noise), corners refined
    /// on the edges when they fit (else predicted, marked unrefined).
    fn recover_board_markers(
        &self,
        gray: &GrayImage,
        index: usize,
        camera_from_board: &geometry::Pose,
        seen: &[&MarkerDetection],
        edge_fit: EdgeFit,
    ) -> Vec<MarkerDetection> {
        let model = &self.targets[index];
        let Some(book) = self
            .books
            .iter()
            .find(|book| book.dictionary == model.spec.dictionary)
        else {
            return Vec::new();
        };
        let bits = model.spec.dictionary.marker_bits as usize;
        let cells = (bits + 2) as f64;
        let inverted = self.params.polarity == MarkerPolarity::WhiteOnBlack;
        let square_per_marker = model
            .spec
            .charuco()
            .map_or(1.0, |board| board.square_length_m / board.marker_length_m);
        let mut ids: Vec<u32> = model.corners_by_id.keys().copied().collect();
        ids.sort_unstable();
        let mut recovered = Vec::new();
        for id in ids {
            // Decoded markers refined on their edges stay; decoded ones
            // whose edges did not fit (their quad often traces the white
            // gap round them) are placed where the board puts them.
            let decoded = seen.iter().find(|marker| marker.id == id);
            if decoded.is_some_and(|marker| marker.refined) {
                continue;
            }
            let Some(corners_px) =
                self.projected_marker(camera_from_board, &model.corners_by_id[&id])
            else {
                continue;
            };
            let cell_px = perimeter(&corners_px) / 4.0 / cells;
            // A decoded marker the pose puts elsewhere is a misread.
            if decoded.is_some_and(|marker| {
                let square_px = cell_px * cells * square_per_marker;
                marker
                    .corners_px
                    .iter()
                    .zip(&corners_px)
                    .any(|(found, predicted)| (found - predicted).norm() > 0.3 * square_px)
            }) {
                continue;
            }
            if cell_px < MIN_RECOVERED_CELL_PX
                || !corners_px
                    .iter()
                    .all(|c| gray.contains(c.x, c.y, 2.0 * cell_px))
            {
                continue;
            }
            let Some(expected) = book.upright_bits(id) else {
                continue;
            };
            let Some(read) = code_agreement(gray, &corners_px, &expected, bits, inverted) else {
                continue;
            };
            // Its code must be the nearest to what is read, as in a strict
            // decode: a neighbouring marker's code differs in a few cells.
            if decoded.is_none()
                && ((read.agreeing as f64) < MIN_RECOVERED_AGREEMENT * read.read as f64
                    || read.inner_wrong > book.max_bit_errors() as usize)
            {
                continue;
            }
            let (inside, outside) = if inverted {
                (read.bright_level, read.dark_level)
            } else {
                (read.dark_level, read.bright_level)
            };
            let geometry =
                EdgeGeometry::for_marker(cell_px, self.quiet_zone_cells(index), inside, outside);
            let refined = match edge_fit {
                EdgeFit::Fit => refine_corners(gray, &self.camera, &corners_px, geometry),
                EdgeFit::Skip => None,
            };
            recovered.push(MarkerDetection {
                target: index,
                id,
                corners_px: refined.unwrap_or(corners_px),
                refined: refined.is_some(),
                lenient: false,
            });
        }
        recovered
    }

    /// The pixel corners of a marker whose corners in the target frame are
    /// `corners`, seen from `camera_from_target`.
    fn projected_marker(
        &self,
        camera_from_target: &geometry::Pose,
        corners: &[Point3<f64>; 4],
    ) -> Option<[Point2<f64>; 4]> {
        let mut projected = [Point2::origin(); 4];
        for (slot, corner) in projected.iter_mut().zip(corners) {
            *slot = self.camera.project(&(camera_from_target * corner))?;
        }
        Some(projected)
    }

    /// The white margin round the markers of target `index`, in code cells
    /// (a board's gap between marker and square, else the assumed one).
    fn quiet_zone_cells(&self, index: usize) -> f64 {
        let model = &self.targets[index];
        let cells = f64::from(model.spec.dictionary.marker_bits + 2);
        match model.spec.charuco() {
            Some(board) => {
                let cell_m = board.marker_length_m / cells;
                0.5 * (board.square_length_m - board.marker_length_m) / cell_m
            }
            None => ASSUMED_QUIET_ZONE_CELLS,
        }
    }

    /// A board pose from the corners of its refined markers alone (decoded
    /// ones, then those found where that pose puts them), for a board whose
    /// chessboard corners are too few or too small to verify. Never from
    /// one marker (its pose flips), nor from markers all in one row or
    /// column of the board (its tilt about that line is barely held: on
    /// caliscope's real session, two markers of a board cut by the image
    /// edge put it 29 mm from where three other cameras saw it, σ 2.5 mm);
    /// the pose must fit the corners as markers fit and, where the cells are
    /// large enough, read the board's codes.
    fn board_pose_from_markers(
        &self,
        gray: &GrayImage,
        index: usize,
        seen: &[&MarkerDetection],
    ) -> Option<PoseEstimate> {
        let model = &self.targets[index];
        let board = model.spec.charuco()?;
        let refined: Vec<&MarkerDetection> = seen.iter().copied().filter(|m| m.refined).collect();
        if refined.len() < MIN_MARKERS_PER_TARGET {
            return None;
        }
        let solver = PoseSolverParams {
            min_points: 4 * MIN_MARKERS_PER_TARGET,
            ..self.params.solver
        };
        let first = solve_pose(
            &model.marker_observations(refined.iter().copied()),
            &self.camera,
            &solver,
        )
        .ok()?;
        // More markers where the first pose puts them: a wider base.
        let recovered = self.recover_board_markers(
            gray,
            index,
            &first.camera_from_target.pose,
            seen,
            EdgeFit::Fit,
        );
        let mut all = refined.clone();
        all.extend(recovered.iter().filter(|m| m.refined));
        let estimate = if all.len() > refined.len() {
            solve_pose(
                &model.marker_observations(all.iter().copied()),
                &self.camera,
                &solver,
            )
            .ok()?
        } else {
            first
        };
        if estimate.residual_px > MAX_MARKER_POSE_RESIDUAL_PX || !spans_board_both_ways(board, &all)
        {
            return None;
        }
        if estimate.outliers > 0 && estimate.inliers < 4 * MIN_MARKERS_PER_TARGET + 4 {
            return None;
        }
        if let Some(worst_px) =
            marker_disagreement(&self.camera, &estimate, seen, &model.corners_by_id)
        {
            if worst_px > self.params.lens.max_marker_disagreement_px() {
                return None;
            }
        }
        let (agreeing, read) = self.board_code_agreement(gray, index, &estimate)?;
        if read >= MIN_VERIFIED_CELLS && (agreeing as f64) < MIN_CODE_AGREEMENT * read as f64 {
            return None;
        }
        Some(estimate)
    }

    /// `corners` fitted on their own (no verification), for comparing
    /// hypotheses.
    fn corner_fit(&self, board: &CharucoSpec, corners: &[CharucoCorner]) -> Option<CornerFit> {
        let solver = PoseSolverParams {
            min_points: MIN_CHARUCO_CORNERS,
            ..self.params.solver
        };
        let (pose, residual_px) =
            solve_pose_candidates(&corner_observations(board, corners), &self.camera, &solver)
                .ok()?
                .into_iter()
                .next()?;
        Some(CornerFit {
            pose,
            corners: corners.len(),
            residual_px,
        })
    }

    /// ChArUco corners from one predicted board pose, re-predicted from the
    /// corners found so far until no more are found: corners far from the
    /// decoded markers may lie beyond the first prediction's reach.
    fn grow_charuco_corners(
        &self,
        gray: &GrayImage,
        board: &CharucoSpec,
        camera_from_board: &geometry::Pose,
        marker_points: &[PointObservation],
    ) -> Vec<CharucoCorner> {
        let mut corners = self.charuco_corners(gray, board, camera_from_board);
        for _ in 0..GROWTH_ROUNDS {
            // While few saddles are found, the markers' corners help place
            // the next prediction; once there are many, the saddles alone
            // (far more precise) do.
            let mut observations = corner_observations(board, &corners);
            if corners.len() < MIN_CHARUCO_CORNERS * 2 {
                observations.extend(marker_points.iter().copied());
            }
            let growth_solver = PoseSolverParams {
                min_points: 4,
                ..self.params.solver
            };
            let Some(next) = solve_pose_candidates(&observations, &self.camera, &growth_solver)
                .ok()
                .and_then(|poses| poses.first().map(|(pose, _)| *pose))
            else {
                break;
            };
            let grown = self.charuco_corners(gray, board, &next);
            if grown.len() <= corners.len() {
                break;
            }
            corners = grown;
        }
        corners
    }

    /// The board pose from its ChArUco corners, accepted only when the
    /// board's refined markers reproject onto it and its marker codes read
    /// where it puts them; with the share of agreeing code cells.
    fn verified_board_pose(
        &self,
        gray: &GrayImage,
        index: usize,
        board: &CharucoSpec,
        corners: &[CharucoCorner],
        seen: &[&MarkerDetection],
    ) -> (TargetOutcome, f64, bool) {
        let model = &self.targets[index];
        let observations = corner_observations(board, corners);
        let solver = PoseSolverParams {
            min_points: MIN_CHARUCO_CORNERS,
            ..self.params.solver
        };
        let estimate = match solve_pose(&observations, &self.camera, &solver) {
            Ok(estimate) => estimate,
            Err(rejection) => return (TargetOutcome::Rejected(rejection), 0.0, false),
        };
        // The chessboard is periodic: a pose grown from a misread marker can
        // sit on saddles one square off. The markers the board pose came
        // from must agree with it, and so must the codes it predicts.
        if let Some(worst_px) =
            marker_disagreement(&self.camera, &estimate, seen, &model.corners_by_id)
        {
            if worst_px > self.params.lens.max_marker_disagreement_px() {
                let reason = format!(
                    "ChArUco corners disagree with the board's markers by {worst_px:.1} px"
                );
                return (
                    TargetOutcome::Rejected(PoseRejection::Degenerate { reason }),
                    0.0,
                    false,
                );
            }
        }
        if estimate.residual_px > self.params.lens.max_charuco_residual_px() {
            let reason = format!(
                "ChArUco corners fit the board only to {:.2} px RMS",
                estimate.residual_px
            );
            return (
                TargetOutcome::Rejected(PoseRejection::Degenerate { reason }),
                0.0,
                false,
            );
        }
        let (agreeing, read) = self
            .board_code_agreement(gray, index, &estimate)
            .unwrap_or((0, 0));
        let agreement = if read > 0 {
            agreeing as f64 / read as f64
        } else {
            0.0
        };
        if read >= MIN_VERIFIED_CELLS {
            if agreement < MIN_CODE_AGREEMENT {
                let reason = format!(
                    "the board's marker codes do not match its pose ({agreeing} of {read} cells)"
                );
                return (
                    TargetOutcome::Rejected(PoseRejection::Degenerate { reason }),
                    agreement,
                    true,
                );
            }
        } else {
            // Markers too small to read back as a whole: only a pose resting
            // on many corners and placing several markers where they were
            // decoded or read back is trusted (the chessboard's 180° twin
            // fits every corner but puts markers on black squares).
            let supporting = self.supporting_markers(gray, index, board, &estimate, seen);
            if supporting < MIN_SUPPORTING_MARKERS || corners.len() < MIN_UNVERIFIED_CORNERS {
                let reason = format!(
                    "board too small to verify ({} corners, {supporting} markers where it puts them)",
                    corners.len()
                );
                return (
                    TargetOutcome::Rejected(PoseRejection::Degenerate { reason }),
                    0.0,
                    false,
                );
            }
        }
        (
            TargetOutcome::Pose(Box::new(estimate)),
            agreement,
            read >= MIN_VERIFIED_CELLS,
        )
    }

    /// How many board markers the pose puts where they are: decoded ones
    /// read strictly (whole-pixel corners within a quarter of a square,
    /// refined ones within the usual tolerance) and undecoded or leniently
    /// read ones read back there.
    fn supporting_markers(
        &self,
        gray: &GrayImage,
        index: usize,
        board: &CharucoSpec,
        estimate: &PoseEstimate,
        seen: &[&MarkerDetection],
    ) -> usize {
        let model = &self.targets[index];
        let camera_from_board = estimate.camera_from_target.pose;
        // A lenient read may be the misread the pose was grown from: it
        // cannot vouch for it.
        let decoded = seen
            .iter()
            .filter(|marker| !marker.lenient)
            .filter(|marker| {
                let Some(corners) = model.corners_by_id.get(&marker.id) else {
                    return false;
                };
                let Some(projected) = self.projected_marker(&camera_from_board, corners) else {
                    return false;
                };
                let square_px =
                    perimeter(&projected) / 4.0 * board.square_length_m / board.marker_length_m;
                let tolerance = if marker.refined {
                    self.params.lens.max_marker_disagreement_px()
                } else {
                    (0.25 * square_px).max(self.params.lens.max_marker_disagreement_px())
                };
                projected
                    .iter()
                    .zip(&marker.corners_px)
                    .all(|(predicted, found)| (predicted - found).norm() <= tolerance)
            })
            .count();
        let strict: Vec<&MarkerDetection> = seen.iter().copied().filter(|m| !m.lenient).collect();
        let read_back = self
            .recover_board_markers(gray, index, &camera_from_board, &strict, EdgeFit::Skip)
            .iter()
            .filter(|found| !strict.iter().any(|marker| marker.id == found.id))
            .count();
        decoded + read_back
    }

    /// Reads every board marker where the pose puts it (those large enough to
    /// read) and counts the cells that match the code the board model
    /// expects there: `(agreeing, read)`.
    fn board_code_agreement(
        &self,
        gray: &GrayImage,
        target: usize,
        estimate: &PoseEstimate,
    ) -> Option<(usize, usize)> {
        let model = &self.targets[target];
        let book = self
            .books
            .iter()
            .find(|book| book.dictionary == model.spec.dictionary)?;
        let bits = model.spec.dictionary.marker_bits as usize;
        let camera_from_board = estimate.camera_from_target.pose;
        let inverted = self.params.polarity == MarkerPolarity::WhiteOnBlack;
        let (mut agreeing, mut read) = (0, 0);
        for (id, corners) in &model.corners_by_id {
            let Some(corners_px) = self.projected_marker(&camera_from_board, corners) else {
                continue;
            };
            if perimeter(&corners_px) / 4.0 < MIN_VERIFIED_CELL_PX * (bits + 2) as f64
                || !corners_px.iter().all(|c| gray.contains(c.x, c.y, 2.0))
            {
                continue;
            }
            let Some(expected) = book.upright_bits(*id) else {
                continue;
            };
            if let Some(cells) = code_agreement(gray, &corners_px, &expected, bits, inverted) {
                agreeing += cells.agreeing;
                read += cells.read;
            }
        }
        Some((agreeing, read))
    }

    /// ChArUco corners predicted from the board markers' pose with the full
    /// camera model (never by local homographies) and refined as saddle
    /// points. Every corner in view is tried, not only those next to a
    /// decoded marker: small markers are often unreadable while their
    /// chessboard corners are sharp. A corner that is occluded fails the
    /// saddle test or the shift limit; the pose's outlier test catches the
    /// rest.
    fn charuco_corners(
        &self,
        gray: &GrayImage,
        board: &CharucoSpec,
        camera_from_board: &geometry::Pose,
    ) -> Vec<CharucoCorner> {
        let gap_m = 0.5 * (board.square_length_m - board.marker_length_m);
        let mut corners = Vec::new();
        for id in 0..board.corner_count() {
            let corner_in_board = board.corner_in_board(id);
            let project = |offset_x: f64, offset_y: f64| {
                self.camera.project(
                    &(camera_from_board
                        * Point3::new(
                            corner_in_board.x + offset_x,
                            corner_in_board.y + offset_y,
                            0.0,
                        )),
                )
            };
            let (Some(predicted), Some(along_x), Some(along_y)) =
                (project(0.0, 0.0), project(gap_m, 0.0), project(0.0, gap_m))
            else {
                continue;
            };
            if !gray.contains(predicted.x, predicted.y, 8.0) {
                continue;
            }
            let gap_px = (along_x - predicted)
                .norm()
                .min((along_y - predicted).norm());
            let square_px = gap_px * board.square_length_m / gap_m;
            let Some(refined) =
                refine_saddle(gray, predicted, SaddleWindow::for_search(gap_px, square_px))
                    .and_then(|found| refine_saddle(gray, found, SaddleWindow::for_gap(gap_px)))
            else {
                continue;
            };
            if (refined - predicted).norm() > (MAX_SADDLE_SHIFT_SQUARES * square_px).max(1.0) {
                continue;
            }
            corners.push(CharucoCorner { id, pixel: refined });
        }
        corners
    }
}

/// Adds the board markers found where a pose puts them (decoded but not
/// refined ones among them).
fn merge_recovered(
    markers: &mut Vec<MarkerDetection>,
    target: usize,
    is_board: bool,
    recovered: Vec<MarkerDetection>,
) {
    // A posed board's whole-pixel markers come back placed by its pose;
    // those it did not place where they were decoded (misreads) do not.
    // Without a pose, lenient whole-pixel reads stay unconfirmed.
    if is_board {
        let posed = !recovered.is_empty();
        markers.retain(|m| m.target != target || m.refined || !(posed || m.lenient));
    }
    for marker in recovered {
        match markers
            .iter_mut()
            .find(|m| m.target == marker.target && m.id == marker.id)
        {
            Some(kept) => *kept = marker,
            None => markers.push(marker),
        }
    }
}

/// A grown set of ChArUco corners fitted on its own: the pose, how many
/// corners, their RMS residual (px).
#[derive(Debug, Clone, Copy)]
struct CornerFit {
    pose: geometry::Pose,
    corners: usize,
    residual_px: f64,
}

/// A distinct board pose (a planar flip, or a square off) that another
/// hypothesis grew nearly as many corners for, fitting them nearly as well
/// as the accepted `estimate` fits its `corners`: how much worse it fits.
fn rival_ratio(estimate: &PoseEstimate, corners: usize, grown: &[CornerFit]) -> Option<f64> {
    let pose = estimate.camera_from_target.pose;
    grown
        .iter()
        .filter(|fit| {
            fit.pose.rotation.angle_to(&pose.rotation) > DISTINCT_POSE_RAD
                || (fit.pose.translation.vector - pose.translation.vector).norm()
                    > DISTINCT_POSE_SHARE * pose.translation.vector.norm()
        })
        .filter(|fit| fit.corners as f64 >= RIVAL_CORNER_SHARE * corners as f64)
        .map(|fit| fit.residual_px / estimate.residual_px.max(1e-12))
        .filter(|ratio| *ratio < RIVAL_RESIDUAL_RATIO)
        .min_by(f64::total_cmp)
}

/// True when `markers` of `board` lie in more than one of its rows and more
/// than one of its columns.
fn spans_board_both_ways(board: &CharucoSpec, markers: &[&MarkerDetection]) -> bool {
    let squares = board.marker_squares();
    let places: Vec<(u32, u32)> = markers
        .iter()
        .filter_map(|marker| {
            squares
                .iter()
                .find(|(id, _, _)| *id == marker.id)
                .map(|&(_, column, row)| (column, row))
        })
        .collect();
    let differ = |pick: fn(&(u32, u32)) -> u32| {
        places
            .first()
            .is_some_and(|first| places.iter().any(|place| pick(place) != pick(first)))
    };
    differ(|place| place.0) && differ(|place| place.1)
}

/// The largest distance between a refined board marker corner and its
/// reprojection from the board pose, px (`None` without refined markers).
fn marker_disagreement(
    camera: &CameraModel,
    estimate: &PoseEstimate,
    seen: &[&MarkerDetection],
    corners_by_id: &HashMap<u32, [Point3<f64>; 4]>,
) -> Option<f64> {
    let camera_from_board = estimate.camera_from_target.pose;
    let mut worst: Option<f64> = None;
    for marker in seen.iter().filter(|m| m.refined) {
        let Some(model) = corners_by_id.get(&marker.id) else {
            continue;
        };
        for (corner, pixel) in model.iter().zip(&marker.corners_px) {
            let distance = camera
                .project(&(camera_from_board * corner))
                .map_or(f64::INFINITY, |projected| (projected - pixel).norm());
            worst = Some(worst.map_or(distance, |w: f64| w.max(distance)));
        }
    }
    worst
}

fn corner_observations(board: &CharucoSpec, corners: &[CharucoCorner]) -> Vec<PointObservation> {
    corners
        .iter()
        .map(|corner| PointObservation {
            point_in_target: board.corner_in_board(corner.id),
            pixel: corner.pixel,
        })
        .collect()
}

fn outcome(result: Result<PoseEstimate, PoseRejection>) -> TargetOutcome {
    match result {
        Ok(estimate) => TargetOutcome::Pose(Box::new(estimate)),
        Err(rejection) => TargetOutcome::Rejected(rejection),
    }
}

/// Whether `point` lies inside the convex `quad` (corners clockwise on
/// screen).
fn quad_contains(quad: &Quad, point: &Point2<f64>) -> bool {
    (0..4).all(|k| {
        let (a, b) = (quad.corners[k], quad.corners[(k + 1) % 4]);
        let (edge, to_point) = (b - a, point - a);
        edge.x * to_point.y - edge.y * to_point.x > 0.0
    })
}

fn perimeter(corners: &[Point2<f64>; 4]) -> f64 {
    (0..4)
        .map(|k| (corners[(k + 1) % 4] - corners[k]).norm())
        .sum()
}

/// A continuous one-channel copy (or the image itself when it already is one).
fn to_gray(image: &Mat) -> Result<Mat, CharucoError> {
    match image.channels() {
        1 if image.is_continuous() => image.try_clone().map_err(CharucoError::opencv("clone")),
        1 => image.try_clone().map_err(CharucoError::opencv("clone")),
        3 | 4 => {
            let code = if image.channels() == 3 {
                imgproc::COLOR_BGR2GRAY
            } else {
                imgproc::COLOR_BGRA2GRAY
            };
            let mut gray = Mat::default();
            imgproc::cvt_color(image, &mut gray, code, 0)
                .map_err(CharucoError::opencv("cvtColor"))?;
            Ok(gray)
        }
        channels => Err(CharucoError::UnsupportedImage {
            reason: format!("{channels} channels"),
        }),
    }
}
