use std::path::PathBuf;

use crate::{CameraError, FrameResult, Source};

/// The frames of all cameras that share one index.
#[derive(Debug)]
pub struct FrameSet {
    pub index: u64,
    /// Stamp of the first camera (in input order) whose frame decoded; when
    /// none did, `index / fps` of the first camera with a known fps, else
    /// `index`.
    pub stamp_secs: f64,
    /// One entry per camera that has not ended yet, in input order.
    pub frames: Vec<(String, FrameResult)>,
}

/// Several named sources read in step, pairing frames by index.
///
/// Every source yields exactly one result (frame or error) per index from 0
/// on, so the n-th result of each source belongs to set n.
#[derive(Debug)]
pub struct RigInputs {
    cameras: Vec<Camera>,
    next_index: u64,
}

#[derive(Debug)]
struct Camera {
    name: String,
    source: Source,
    ended: bool,
}

impl RigInputs {
    /// Opens every `(camera name, path)`; the first failure is returned,
    /// wrapped with the camera's name.
    pub fn open(inputs: &[(String, PathBuf)]) -> Result<RigInputs, CameraError> {
        let mut sources = Vec::with_capacity(inputs.len());
        for (name, path) in inputs {
            let source = Source::open(path).map_err(|error| CameraError::Camera {
                name: name.clone(),
                source: Box::new(error),
            })?;
            sources.push((name.clone(), source));
        }
        RigInputs::from_sources(sources)
    }

    /// Uses sources opened by the caller (e.g. image folders with an fps).
    pub fn from_sources(sources: Vec<(String, Source)>) -> Result<RigInputs, CameraError> {
        if sources.is_empty() {
            return Err(CameraError::NoInputs);
        }
        let mut cameras: Vec<Camera> = Vec::with_capacity(sources.len());
        for (name, source) in sources {
            if cameras.iter().any(|camera| camera.name == name) {
                return Err(CameraError::DuplicateCamera { name });
            }
            cameras.push(Camera {
                name,
                source,
                ended: false,
            });
        }
        Ok(RigInputs {
            cameras,
            next_index: 0,
        })
    }

    /// Camera names in input order.
    pub fn camera_names(&self) -> Vec<&str> {
        self.cameras
            .iter()
            .map(|camera| camera.name.as_str())
            .collect()
    }

    /// The source of a camera, by name.
    pub fn source(&self, name: &str) -> Option<&Source> {
        self.cameras
            .iter()
            .find(|camera| camera.name == name)
            .map(|camera| &camera.source)
    }

    /// The longest source's frame count, when any is known.
    pub fn len_hint(&self) -> Option<u64> {
        self.cameras
            .iter()
            .filter_map(|camera| camera.source.len_hint())
            .max()
    }

    /// Next set of frames; `None` once every source has ended. A source that
    /// ends early simply has no entry in later sets.
    pub fn next_set(&mut self) -> Option<FrameSet> {
        let mut frames = Vec::with_capacity(self.cameras.len());
        for camera in self.cameras.iter_mut().filter(|camera| !camera.ended) {
            match camera.source.next_frame() {
                Some(result) => frames.push((camera.name.clone(), result)),
                None => camera.ended = true,
            }
        }
        if frames.is_empty() {
            return None;
        }
        let index = self.next_index;
        self.next_index += 1;
        let stamp_secs = frames
            .iter()
            .find_map(|(_, result)| result.as_ref().ok().map(|frame| frame.stamp_secs))
            .unwrap_or_else(|| self.index_stamp_secs(index));
        Some(FrameSet {
            index,
            stamp_secs,
            frames,
        })
    }

    fn index_stamp_secs(&self, index: u64) -> f64 {
        match self.cameras.iter().find_map(|camera| camera.source.fps()) {
            Some(fps) => index as f64 / fps,
            None => index as f64,
        }
    }
}

impl Iterator for RigInputs {
    type Item = FrameSet;

    fn next(&mut self) -> Option<FrameSet> {
        self.next_set()
    }
}
