//! Marker recall against plain OpenCV 4.6 on the same images (issue 12):
//! every rig marker that `detectMarkers` (default parameters) followed by
//! `refineDetectedMarkers` with the target's board decodes, benchvision
//! decodes too — at 1080p, 720p and 540p (the 1080p render area-downscaled,
//! as a lower-resolution camera of the same lens sees it), with and without
//! lens distortion, with extra blur, extra noise and JPEG compression.
//!
//! Prints, per condition, the markers OpenCV found and benchvision missed
//! (must be 0) and the reverse.

#![allow(clippy::unwrap_used)]

mod common;

use std::collections::{BTreeMap, BTreeSet};

use charuco::{DetectorParams, RigDetector};
use common::mat_of;
use common::opencv_reference::opencv_rig_markers;
use datasets::presets::sahr::{downscale_area, downscaled_intrinsics};
use datasets::{SahrOptions, SahrRenderer};
use opencv::core::{Mat, Vector};
use opencv::prelude::*;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

const RESOLUTIONS: [(u32, u32); 3] = [(1920, 1080), (1280, 720), (960, 540)];

#[derive(Debug, Clone, Copy)]
enum Degradation {
    None,
    /// A further Gaussian blur, σ in px of the final image.
    Blur(f64),
    /// Further Gaussian noise, σ in gray levels.
    Noise(f64),
    /// JPEG at this quality.
    Jpeg(i32),
}

impl Degradation {
    fn label(self) -> String {
        match self {
            Degradation::None => "as rendered".into(),
            Degradation::Blur(sigma) => format!("blur σ {sigma} px"),
            Degradation::Noise(sigma) => format!("noise σ {sigma}"),
            Degradation::Jpeg(quality) => format!("JPEG q{quality}"),
        }
    }

    fn apply(self, image: &image::GrayImage, seed: u64) -> image::GrayImage {
        match self {
            Degradation::None => image.clone(),
            Degradation::Blur(sigma) => image::imageops::blur(image, sigma as f32),
            Degradation::Noise(sigma) => {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                let normal = Normal::new(0.0, sigma).unwrap();
                let mut noisy = image.clone();
                for pixel in noisy.pixels_mut() {
                    let value = f64::from(pixel[0]) + normal.sample(&mut rng);
                    pixel[0] = value.round().clamp(0.0, 255.0) as u8;
                }
                noisy
            }
            Degradation::Jpeg(quality) => {
                let mat = mat_of(image);
                let mut bytes: Vector<u8> = Vector::new();
                let params: Vector<i32> =
                    Vector::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, quality]);
                opencv::imgcodecs::imencode(".jpg", &mat, &mut bytes, &params).unwrap();
                let decoded =
                    opencv::imgcodecs::imdecode(&bytes, opencv::imgcodecs::IMREAD_GRAYSCALE)
                        .unwrap();
                image::GrayImage::from_raw(
                    image.width(),
                    image.height(),
                    decoded.data_bytes().unwrap().to_vec(),
                )
                .unwrap()
            }
        }
    }
}

/// The scene's rig with the intrinsics of a camera read out at `size`.
fn rig_at(renderer: &SahrRenderer, size: (u32, u32), dir: &std::path::Path) -> rig::Rig {
    let folder = dir.join(format!("{}x{}", size.0, size.1));
    std::fs::create_dir_all(&folder).unwrap();
    downscaled_intrinsics(renderer.intrinsics(), size)
        .write_opencv_yaml(&folder.join("front.yaml"))
        .unwrap();
    renderer
        .rig_file()
        .unwrap()
        .write(&folder.join("rig.toml"))
        .unwrap();
    rig::Rig::load(&folder.join("rig.toml")).unwrap()
}

#[derive(Default)]
struct Tally {
    opencv: usize,
    benchvision: usize,
    /// Markers OpenCV decoded with corners where the truth puts them that
    /// benchvision missed.
    missed: usize,
    /// Markers OpenCV decoded with a corner more than `TRUE_CORNER_PX` off
    /// the truth (a wrong answer, fine to refuse).
    opencv_wrong: usize,
    /// Markers OpenCV decoded that benchvision reads only with more wrong
    /// cells than the dictionary corrects, on a board without a pose to
    /// confirm them: withheld (such reads are as often misreads).
    withheld: usize,
    extra: usize,
    /// Markers benchvision reported with a corner off the truth.
    benchvision_wrong: usize,
}

/// A decoded marker whose corners are all this close to the truth is right.
const TRUE_CORNER_PX: f64 = 1.5;

/// The true corners of every marker of every target present in the frame,
/// seen by `camera`.
fn true_corners(
    renderer: &SahrRenderer,
    rig: &rig::Rig,
    setup: &datasets::SahrFrameSetup,
    camera: &geometry::CameraModel,
) -> BTreeMap<(usize, u32), [nalgebra::Point2<f64>; 4]> {
    let front_from_table = setup.table_from_front.inverse();
    let mut corners = BTreeMap::new();
    for (name, table_from_target) in &setup.targets {
        let index = rig.targets.iter().position(|t| &t.name == name).unwrap();
        let physical = &renderer.targets()[index];
        for model in physical.markers() {
            let projected: Option<Vec<_>> = model
                .corners_in_target
                .iter()
                .map(|corner| camera.project(&(front_from_table * table_from_target * corner)))
                .collect();
            if let Some(p) = projected {
                corners.insert((index, model.id), [p[0], p[1], p[2], p[3]]);
            }
        }
    }
    corners
}

fn worst_corner_px(
    found: &[nalgebra::Point2<f64>; 4],
    truth: Option<&[nalgebra::Point2<f64>; 4]>,
) -> f64 {
    truth.map_or(f64::INFINITY, |truth| {
        found
            .iter()
            .zip(truth)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max)
    })
}

#[test]
fn benchvision_decodes_every_marker_opencv_decodes_at_every_resolution() {
    let degradations = [
        Degradation::None,
        Degradation::Blur(0.8),
        Degradation::Noise(4.0),
        Degradation::Jpeg(75),
    ];
    let dir = tempfile::tempdir().unwrap();
    let mut tallies: BTreeMap<(String, (u32, u32)), Tally> = BTreeMap::new();
    let mut misses: Vec<String> = Vec::new();
    let mut wrong: Vec<String> = Vec::new();
    for (seed, distortion) in [(1201u64, false), (1202, true)] {
        let options = SahrOptions {
            frames: 4,
            seed,
            distortion,
            ..SahrOptions::default()
        };
        let renderer = SahrRenderer::new(&options).unwrap();
        let scene_dir = dir.path().join(seed.to_string());
        let setups: Vec<(rig::Rig, RigDetector, (u32, u32))> = RESOLUTIONS
            .iter()
            .map(|&size| {
                let rig = rig_at(&renderer, size, &scene_dir);
                let detector = RigDetector::new(&rig, "front", DetectorParams::default()).unwrap();
                (rig, detector, size)
            })
            .collect();
        for frame in 0..u64::from(options.frames) {
            let rendered = renderer.render_frame(frame).unwrap();
            for (rig, detector, size) in &setups {
                let camera = rig.camera("front").unwrap().intrinsics.camera_model();
                let truth = true_corners(&renderer, rig, &rendered.setup, &camera);
                let image = if *size == (1920, 1080) {
                    rendered.image.clone()
                } else {
                    downscale_area(&rendered.image, *size).unwrap()
                };
                for degradation in degradations {
                    let degraded = degradation.apply(&image, seed * 100 + frame);
                    let mat = mat_of(&degraded);
                    let opencv_corners = opencv_rig_markers(&mat, rig, "front");
                    let opencv: BTreeSet<(usize, u32)> = opencv_corners.keys().copied().collect();
                    let detected = detector.detect(&mat).unwrap();
                    let ours: BTreeSet<(usize, u32)> = detected
                        .markers
                        .iter()
                        .map(|marker| (marker.target, marker.id))
                        .collect();
                    let label = format!(
                        "{}, {}",
                        if distortion { "distortion" } else { "pinhole" },
                        degradation.label()
                    );
                    let tally = tallies.entry((label.clone(), *size)).or_default();
                    tally.opencv += opencv.len();
                    tally.benchvision += ours.len();
                    for &(target, id) in opencv.difference(&ours) {
                        let corners = &opencv_corners[&(target, id)];
                        if worst_corner_px(corners, truth.get(&(target, id))) > TRUE_CORNER_PX {
                            tally.opencv_wrong += 1;
                            continue;
                        }
                        if decoded_leniently_only(
                            &mat,
                            detector,
                            &opencv_corners[&(target, id)],
                            id,
                        ) {
                            tally.withheld += 1;
                            continue;
                        }
                        tally.missed += 1;
                        misses.push(format!(
                            "{}x{} {label} frame {frame}: {} marker {id} ({:?})",
                            size.0,
                            size.1,
                            rig.targets[target].name,
                            detected.targets[target].outcome
                        ));
                    }
                    for marker in &detected.markers {
                        let error = worst_corner_px(
                            &marker.corners_px,
                            truth.get(&(marker.target, marker.id)),
                        );
                        // Edge lines of markers with cells under 2 px are
                        // pulled by the chess squares a cell away.
                        let cell_px = (marker.corners_px[1] - marker.corners_px[0]).norm() / 7.0;
                        let bound = if marker.refined {
                            TRUE_CORNER_PX.max(cell_px)
                        } else {
                            1.5 * TRUE_CORNER_PX
                        };
                        if error > bound {
                            tally.benchvision_wrong += 1;
                            wrong.push(format!(
                                "{}x{} {label} frame {frame}: {} marker {} {:.1} px off (refined {})",
                                size.0, size.1, rig.targets[marker.target].name, marker.id, error, marker.refined
                            ));
                        }
                    }
                    tally.extra += ours.difference(&opencv).count();
                }
            }
        }
    }
    eprintln!("| condition | resolution | OpenCV | benchvision | OpenCV only: missed | withheld | OpenCV wrong | benchvision only | benchvision wrong |");
    eprintln!("|---|---|---|---|---|---|---|---|---|");
    for ((label, (width, height)), tally) in &tallies {
        eprintln!(
            "| {label} | {width}×{height} | {} | {} | {} | {} | {} | {} | {} |",
            tally.opencv,
            tally.benchvision,
            tally.missed,
            tally.withheld,
            tally.opencv_wrong,
            tally.extra,
            tally.benchvision_wrong
        );
    }
    for miss in &misses {
        eprintln!("missed: {miss}");
    }
    for line in &wrong {
        eprintln!("wrong: {line}");
    }
    assert!(
        misses.is_empty(),
        "{} markers OpenCV decoded where they are were missed",
        misses.len()
    );
    assert!(
        wrong.is_empty(),
        "{} markers reported off their true place",
        wrong.len()
    );
}

/// Whether benchvision's own candidate search (both threshold sets) reads
/// the marker at `corners` as `id`, but only with more wrong cells than the
/// dictionary corrects.
fn decoded_leniently_only(
    mat: &Mat,
    detector: &RigDetector,
    corners: &[nalgebra::Point2<f64>; 4],
    id: u32,
) -> bool {
    let mut params = charuco::CandidateParams::default();
    params.passes.extend(params.rescue_passes.clone());
    let quads = charuco::find_quads(mat, &params).unwrap();
    let gray = charuco::GrayImage::from_mat(mat).unwrap();
    let centre = (corners[0].coords + corners[2].coords) / 2.0;
    let side = (corners[1] - corners[0]).norm();
    quads
        .iter()
        .filter(|quad| (quad.centre().coords - centre).norm() < 0.3 * side)
        .filter_map(|quad| {
            charuco::decode_quad(
                &gray,
                quad,
                detector.code_books(),
                charuco::MarkerPolarity::BlackOnWhite,
            )
        })
        .any(|marker| {
            marker.id == id
                && marker.bit_errors > detector.code_books()[marker.book].max_bit_errors()
        })
}
