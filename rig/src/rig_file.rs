//! `rig.toml`: parsing, validation, and writing back.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use geometry::Pose;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::{
    AprilGridSpec, BandEntry, BandSpec, CharucoLayout, CharucoSpec, Dictionary, Intrinsics,
    MarkerPlacement, RigError, TargetGeometry, TargetSpec, KALIBR_APRILGRID,
};

/// The rig file as written: the serde image of `rig.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// The target whose frame every pose is reported in.
    pub reference: String,
    /// Cameras.
    #[serde(rename = "camera", default)]
    pub cameras: Vec<CameraEntry>,
    /// Targets.
    #[serde(rename = "target", default)]
    pub targets: Vec<TargetEntry>,
    /// The rubber band, when the rig has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub band: Option<BandEntry>,
}

/// A `[[camera]]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraEntry {
    /// `[a-z0-9_]+`.
    pub name: String,
    /// Path of the intrinsics file, relative to the rig file.
    pub intrinsics: PathBuf,
    /// The camera does not move: its pose in the reference frame is fused
    /// over time (`static = true`; default false).
    #[serde(rename = "static", default, skip_serializing_if = "std::ops::Not::not")]
    pub static_camera: bool,
}

/// A `[[target]]` table, every kind's fields optional until validated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetEntry {
    pub name: String,
    pub kind: String,
    /// Empty only for `kind = "aprilgrid"` (always Kalibr's tag36h11).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub dictionary: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub squares: Option<[u32; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub square_length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker_length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ids: Option<Vec<u32>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub markers: Option<Vec<MarkerEntry>>,
    /// `kind = "aprilgrid"`: Kalibr's target YAML (relative to the rig file),
    /// read as-is; or the grid inline with `tags`, `tag_size`, `tag_spacing`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kalibr: Option<PathBuf>,
    /// `kind = "aprilgrid"`: Kalibr's `[tagCols, tagRows]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tags: Option<[u32; 2]>,
    /// `kind = "aprilgrid"`: Kalibr's `tagSize`, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag_size: Option<f64>,
    /// `kind = "aprilgrid"`: Kalibr's `tagSpacing` (a ratio of `tag_size`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag_spacing: Option<f64>,
}

/// Kalibr's AprilGrid target YAML (`kalibr_create_target_pdf`'s input):
/// unknown keys are ignored, as Kalibr does.
#[derive(Debug, Deserialize)]
struct KalibrTarget {
    target_type: String,
    #[serde(rename = "tagCols")]
    tag_cols: u32,
    #[serde(rename = "tagRows")]
    tag_rows: u32,
    #[serde(rename = "tagSize")]
    tag_size: f64,
    #[serde(rename = "tagSpacing")]
    tag_spacing: f64,
    #[serde(rename = "codeOffset", default)]
    code_offset: u32,
}

/// Fewest white code cells between two AprilGrid tags: the detector reads
/// one cell of white around each tag's border.
const MIN_APRILGRID_GAP_CELLS: f64 = 1.0;

fn aprilgrid(entry: &TargetEntry, path: &Path) -> Result<AprilGridSpec, RigError> {
    let name = &entry.name;
    if !entry.dictionary.is_empty() && entry.dictionary != "tag36h11" {
        return Err(RigError::invalid(
            path,
            format!(
                "target {name:?}: an aprilgrid is always Kalibr's tag36h11, not {:?}",
                entry.dictionary
            ),
        ));
    }
    let grid = match &entry.kalibr {
        Some(yaml) => {
            if entry.tags.is_some() || entry.tag_size.is_some() || entry.tag_spacing.is_some() {
                return Err(RigError::invalid(
                    path,
                    format!(
                        "target {name:?}: give either kalibr = \"file.yaml\" or tags, tag_size and tag_spacing, not both"
                    ),
                ));
            }
            let yaml_path = path.parent().unwrap_or(Path::new(".")).join(yaml);
            let text = std::fs::read_to_string(&yaml_path).map_err(|source| RigError::Io {
                path: yaml_path.clone(),
                source,
            })?;
            let kalibr: KalibrTarget =
                serde_yaml::from_str(&text).map_err(|error| RigError::Parse {
                    path: yaml_path.clone(),
                    message: format!("{error} (target {name:?} of {})", path.display()),
                })?;
            if kalibr.target_type != "aprilgrid" {
                return Err(RigError::invalid(
                    &yaml_path,
                    format!(
                        "target {name:?} of {}: target_type {:?} is not \"aprilgrid\"",
                        path.display(),
                        kalibr.target_type
                    ),
                ));
            }
            AprilGridSpec {
                tag_cols: kalibr.tag_cols,
                tag_rows: kalibr.tag_rows,
                tag_size_m: kalibr.tag_size,
                tag_spacing: kalibr.tag_spacing,
                first_id: kalibr.code_offset,
            }
        }
        None => {
            let Some([tag_cols, tag_rows]) = entry.tags else {
                return Err(RigError::invalid(
                    path,
                    format!(
                        "target {name:?}: an aprilgrid needs kalibr = \"file.yaml\" or tags = [cols, rows]"
                    ),
                ));
            };
            let tag_spacing = entry.tag_spacing.ok_or_else(|| {
                RigError::invalid(path, format!("target {name:?}: missing tag_spacing"))
            })?;
            AprilGridSpec {
                tag_cols,
                tag_rows,
                tag_size_m: positive(entry.tag_size, "tag_size", name, path)?,
                tag_spacing,
                first_id: 0,
            }
        }
    };
    if grid.tag_cols == 0 || grid.tag_rows == 0 || grid.tag_count() < 2 {
        return Err(RigError::invalid(
            path,
            format!(
                "target {name:?}: an aprilgrid needs at least two tags, got {} x {}",
                grid.tag_cols, grid.tag_rows
            ),
        ));
    }
    positive(Some(grid.tag_size_m), "tagSize", name, path)?;
    // Ten cells across a Kalibr tag's black square (6 code + 2 × 2 border).
    let cells_across = f64::from(KALIBR_APRILGRID.marker_bits + 2);
    let gap_cells = grid.tag_spacing * cells_across;
    if !grid.tag_spacing.is_finite() || gap_cells < MIN_APRILGRID_GAP_CELLS {
        return Err(RigError::invalid(
            path,
            format!(
                "target {name:?}: aprilgrid tagSpacing {} leaves {:.1} mm between tags of {} mm, \
                 but they need at least one code cell ({:.1} mm, tagSpacing ≥ {}) of white between them",
                grid.tag_spacing,
                1e3 * grid.tag_spacing * grid.tag_size_m,
                1e3 * grid.tag_size_m,
                1e3 * grid.tag_size_m / cells_across,
                MIN_APRILGRID_GAP_CELLS / cells_across
            ),
        ));
    }
    if grid.first_id + grid.tag_count() > KALIBR_APRILGRID.size {
        return Err(RigError::invalid(
            path,
            format!(
                "target {name:?}: an aprilgrid of {} tags from id {} needs more than tag36h11's {} ids",
                grid.tag_count(),
                grid.first_id,
                KALIBR_APRILGRID.size
            ),
        ));
    }
    Ok(grid)
}

/// One marker of a `marker_set`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerEntry {
    pub id: u32,
    pub center: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    /// `[qx, qy, qz, qw]`, maps the marker's frame into the target frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation: Option<[f64; 4]>,
    /// Overrides the target's `marker_length` for this marker.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub marker_length: Option<f64>,
}

/// A validated camera with its intrinsics loaded.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraSpec {
    pub name: String,
    /// The intrinsics file, resolved against the rig file's folder.
    pub intrinsics_path: PathBuf,
    pub intrinsics: Intrinsics,
    /// Declared static: its reference pose is fused over time.
    pub static_camera: bool,
}

/// A validated rig.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Where the rig was read from.
    pub path: PathBuf,
    /// The file as written (for writing it back with changes).
    pub file: RigFile,
    /// Name of the reference target.
    pub reference: String,
    pub cameras: Vec<CameraSpec>,
    pub targets: Vec<TargetSpec>,
    /// The rubber band's `[band]`, validated.
    pub band: Option<BandSpec>,
}

impl Rig {
    /// Reads and validates a rig file and the intrinsics it names.
    pub fn load(path: &Path) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let file: RigFile = toml::from_str(&text).map_err(|error| RigError::Parse {
            path: path.to_path_buf(),
            message: error.to_string(),
        })?;
        Rig::from_file(file, path)
    }

    /// Reads and validates a rig file's targets only: no camera's intrinsics
    /// are read (they may be what is being calibrated) and the band is left
    /// out (it names a camera).
    pub fn load_targets(path: &Path) -> Result<Rig, RigError> {
        let text = std::fs::read_to_string(path).map_err(|source| RigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut file: RigFile = toml::from_str(&text).map_err(|error| RigError::Parse {
            path: path.to_path_buf(),
            message: error.to_string(),
        })?;
        file.cameras.clear();
        file.band = None;
        Rig::from_file(file, path)
    }

    /// Validates a parsed rig file; `path` names it in errors and anchors its
    /// relative paths.
    pub fn from_file(file: RigFile, path: &Path) -> Result<Rig, RigError> {
        let folder = path.parent().unwrap_or(Path::new("."));
        let mut cameras = Vec::new();
        for entry in &file.cameras {
            if !is_frame_name(&entry.name) {
                return Err(RigError::invalid(
                    path,
                    format!("camera name {:?} must match [a-z0-9_]+", entry.name),
                ));
            }
            if cameras
                .iter()
                .any(|camera: &CameraSpec| camera.name == entry.name)
            {
                return Err(RigError::invalid(
                    path,
                    format!("camera {:?} is defined twice", entry.name),
                ));
            }
            let intrinsics_path = folder.join(&entry.intrinsics);
            let intrinsics = Intrinsics::load(&intrinsics_path)?;
            cameras.push(CameraSpec {
                name: entry.name.clone(),
                intrinsics_path,
                intrinsics,
                static_camera: entry.static_camera,
            });
        }
        let mut targets = Vec::new();
        for entry in &file.targets {
            if targets
                .iter()
                .any(|target: &TargetSpec| target.name == entry.name)
                || cameras.iter().any(|camera| camera.name == entry.name)
            {
                return Err(RigError::invalid(
                    path,
                    format!("frame name {:?} is used twice", entry.name),
                ));
            }
            targets.push(validate_target(entry, path)?);
        }
        if !targets.iter().any(|target| target.name == file.reference) {
            return Err(RigError::invalid(
                path,
                format!("reference {:?} is not a target of the rig", file.reference),
            ));
        }
        check_unique_marker_ids(&targets, path)?;
        let band = match &file.band {
            Some(entry) => Some(BandSpec::new(entry, &targets, &cameras, path)?),
            None => None,
        };
        Ok(Rig {
            path: path.to_path_buf(),
            reference: file.reference.clone(),
            file,
            cameras,
            targets,
            band,
        })
    }

    /// The target named `name`.
    pub fn target(&self, name: &str) -> Option<&TargetSpec> {
        self.targets.iter().find(|target| target.name == name)
    }

    /// The camera named `name`.
    pub fn camera(&self, name: &str) -> Option<&CameraSpec> {
        self.cameras.iter().find(|camera| camera.name == name)
    }

    /// The distinct dictionaries the rig uses, in first-use order.
    pub fn dictionaries(&self) -> Vec<Dictionary> {
        let mut dictionaries: Vec<Dictionary> = Vec::new();
        for target in &self.targets {
            if !dictionaries.contains(&target.dictionary) {
                dictionaries.push(target.dictionary);
            }
        }
        dictionaries
    }
}

impl RigFile {
    /// Writes the file as TOML.
    pub fn write(&self, path: &Path) -> Result<(), RigError> {
        let text = toml::to_string_pretty(self).map_err(|error| RigError::Parse {
            path: path.to_path_buf(),
            message: error.to_string(),
        })?;
        std::fs::write(path, text).map_err(|source| RigError::Write {
            path: path.to_path_buf(),
            source,
        })
    }
}

impl MarkerEntry {
    /// The entry describing `placement`, with its rotation as a quaternion
    /// (or a yaw when the marker is flat in the target's x–y plane).
    pub fn from_placement(placement: &MarkerPlacement, default_length_m: f64) -> MarkerEntry {
        let rotation = placement.target_from_marker.rotation;
        let (roll, pitch, yaw) = rotation.euler_angles();
        let flat = roll.abs() < 1e-12 && pitch.abs() < 1e-12;
        let t = placement.target_from_marker.translation.vector;
        MarkerEntry {
            id: placement.id,
            center: [t.x, t.y, t.z],
            yaw_deg: flat.then(|| yaw.to_degrees()),
            rotation: (!flat).then(|| geometry::quaternion_xyzw(&rotation)),
            marker_length: ((placement.marker_length_m - default_length_m).abs() > 1e-12)
                .then_some(placement.marker_length_m),
        }
    }
}

fn is_frame_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

fn positive(value: Option<f64>, field: &str, target: &str, path: &Path) -> Result<f64, RigError> {
    match value {
        Some(value) if value > 0.0 && value.is_finite() => Ok(value),
        Some(value) => Err(RigError::invalid(
            path,
            format!("target {target:?}: {field} must be a positive length in metres, got {value}"),
        )),
        None => Err(RigError::invalid(
            path,
            format!("target {target:?}: missing {field}"),
        )),
    }
}

fn validate_target(entry: &TargetEntry, path: &Path) -> Result<TargetSpec, RigError> {
    let name = &entry.name;
    if !is_frame_name(name) {
        return Err(RigError::invalid(
            path,
            format!("target name {name:?} must match [a-z0-9_]+"),
        ));
    }
    let dictionary = if entry.kind == "aprilgrid" {
        KALIBR_APRILGRID
    } else if entry.dictionary.is_empty() {
        return Err(RigError::invalid(
            path,
            format!("target {name:?}: missing dictionary"),
        ));
    } else {
        let Some(dictionary) = Dictionary::from_name(&entry.dictionary) else {
            return Err(RigError::invalid(
                path,
                format!(
                    "target {name:?}: unknown dictionary {:?} (known: {}; AprilTag families \
                     are spelled as libapriltag names them, e.g. tag36h11)",
                    entry.dictionary,
                    Dictionary::known_names().join(", ")
                ),
            ));
        };
        dictionary
    };
    let geometry = match entry.kind.as_str() {
        "charuco" => {
            let Some([squares_x, squares_y]) = entry.squares else {
                return Err(RigError::invalid(path, format!("target {name:?}: missing squares")));
            };
            if squares_x < 2 || squares_y < 2 {
                return Err(RigError::invalid(
                    path,
                    format!("target {name:?}: a ChArUco board needs at least 2×2 squares"),
                ));
            }
            let square_length_m = positive(entry.square_length, "square_length", name, path)?;
            let marker_length_m = positive(entry.marker_length, "marker_length", name, path)?;
            if marker_length_m >= square_length_m {
                return Err(RigError::invalid(
                    path,
                    format!(
                        "target {name:?}: marker_length {marker_length_m} m does not fit in its square of {square_length_m} m"
                    ),
                ));
            }
            let layout = match entry.layout.as_deref() {
                None | Some("opencv") => CharucoLayout::OpenCv,
                Some("legacy") => CharucoLayout::Legacy,
                Some(other) => {
                    return Err(RigError::invalid(
                        path,
                        format!("target {name:?}: layout {other:?} is neither \"opencv\" nor \"legacy\""),
                    ))
                }
            };
            TargetGeometry::Charuco(CharucoSpec {
                squares_x,
                squares_y,
                square_length_m,
                marker_length_m,
                layout,
            })
        }
        "marker_square" => {
            let ids: [u32; 4] = match entry.ids.as_deref() {
                Some(&[a, b, c, d]) => [a, b, c, d],
                _ => {
                    return Err(RigError::invalid(
                        path,
                        format!("target {name:?}: a marker_square needs exactly four ids"),
                    ))
                }
            };
            let marker_length_m = positive(entry.marker_length, "marker_length", name, path)?;
            let side_m = positive(entry.side, "side", name, path)?;
            if marker_length_m >= side_m {
                return Err(RigError::invalid(
                    path,
                    format!(
                        "target {name:?}: marker_length {marker_length_m} m is larger than its square's side {side_m} m (markers would overlap)"
                    ),
                ));
            }
            TargetGeometry::MarkerSquare {
                ids,
                marker_length_m,
                side_m,
            }
        }
        "marker_set" => {
            let Some(markers) = entry.markers.as_ref().filter(|m| !m.is_empty()) else {
                return Err(RigError::invalid(
                    path,
                    format!("target {name:?}: a marker_set needs markers = [...]"),
                ));
            };
            let mut placements = Vec::new();
            for marker in markers {
                let length = match marker.marker_length {
                    Some(length) => positive(Some(length), "marker_length", name, path)?,
                    None => positive(entry.marker_length, "marker_length", name, path)?,
                };
                let rotation = match (marker.yaw_deg, marker.rotation) {
                    (Some(_), Some(_)) => {
                        return Err(RigError::invalid(
                            path,
                            format!("target {name:?}: marker {} gives both yaw_deg and rotation", marker.id),
                        ))
                    }
                    (None, Some(xyzw)) => geometry::unit_quaternion_from_xyzw(xyzw).ok_or_else(|| {
                        RigError::invalid(
                            path,
                            format!("target {name:?}: marker {} has a zero rotation quaternion", marker.id),
                        )
                    })?,
                    (yaw, None) => UnitQuaternion::from_axis_angle(
                        &Vector3::z_axis(),
                        yaw.unwrap_or(0.0).to_radians(),
                    ),
                };
                let [x, y, z] = marker.center;
                placements.push(MarkerPlacement {
                    id: marker.id,
                    marker_length_m: length,
                    target_from_marker: Pose::from_parts(Translation3::new(x, y, z), rotation),
                });
            }
            TargetGeometry::MarkerSet(placements)
        }
        "aprilgrid" => TargetGeometry::AprilGrid(aprilgrid(entry, path)?),
        other => {
            return Err(RigError::invalid(
                path,
                format!(
                    "target {name:?}: unknown kind {other:?} (expected charuco, marker_square, marker_set or aprilgrid)"
                ),
            ))
        }
    };
    let target = TargetSpec {
        name: name.clone(),
        dictionary,
        geometry,
    };
    for id in target.marker_ids() {
        if id >= dictionary.size {
            return Err(RigError::invalid(
                path,
                format!(
                    "target {name:?}: marker id {id} is outside {} (ids 0..{})",
                    dictionary.name, dictionary.size
                ),
            ));
        }
    }
    Ok(target)
}

/// Two targets (or one target twice) with the same id in one dictionary
/// cannot be told apart in an image.
fn check_unique_marker_ids(targets: &[TargetSpec], path: &Path) -> Result<(), RigError> {
    let mut owners: HashMap<(&str, u32), &str> = HashMap::new();
    for target in targets {
        for id in target.marker_ids() {
            if let Some(owner) = owners.insert((target.dictionary.name, id), &target.name) {
                return Err(RigError::invalid(
                    path,
                    format!(
                        "marker id {id} of {} is used by both {owner:?} and {:?}",
                        target.dictionary.name, target.name
                    ),
                ));
            }
        }
    }
    Ok(())
}
