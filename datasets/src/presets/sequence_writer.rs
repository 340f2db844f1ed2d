//! Writing a rendered sequence to disk: `frames/000000.png …` and one truth
//! line per frame. Shared by every preset so the layout is the same.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::DatasetError;

/// An open sequence folder.
pub(crate) struct SequenceWriter {
    frames_dir: PathBuf,
    truth_path: PathBuf,
    truth: std::io::BufWriter<std::fs::File>,
    frame_paths: Vec<PathBuf>,
}

impl SequenceWriter {
    /// Creates `out_dir/frames` and `out_dir/<truth_name>`.
    pub(crate) fn create(out_dir: &Path, truth_name: &str) -> Result<SequenceWriter, DatasetError> {
        let frames_dir = out_dir.join("frames");
        std::fs::create_dir_all(&frames_dir).map_err(|source| DatasetError::CreateDir {
            path: frames_dir.clone(),
            source,
        })?;
        let truth_path = out_dir.join(truth_name);
        let file = std::fs::File::create(&truth_path).map_err(|source| DatasetError::Write {
            path: truth_path.clone(),
            source,
        })?;
        Ok(SequenceWriter {
            frames_dir,
            truth_path,
            truth: std::io::BufWriter::new(file),
            frame_paths: Vec::new(),
        })
    }

    /// Saves frame `frame` as PNG and appends its truth line.
    pub(crate) fn write<P, C>(
        &mut self,
        frame: u64,
        image: &image::ImageBuffer<P, C>,
        truth_line: &str,
    ) -> Result<(), DatasetError>
    where
        P: image::PixelWithColorType,
        [P::Subpixel]: image::EncodableLayout,
        C: std::ops::Deref<Target = [P::Subpixel]>,
    {
        let path = self.frames_dir.join(format!("{frame:06}.png"));
        image
            .save_with_format(&path, image::ImageFormat::Png)
            .map_err(|source| DatasetError::Image {
                path: path.clone(),
                source,
            })?;
        writeln!(self.truth, "{truth_line}").map_err(|source| DatasetError::Write {
            path: self.truth_path.clone(),
            source,
        })?;
        self.frame_paths.push(path);
        Ok(())
    }

    /// [`SequenceWriter::write`] with the truth serialised as its JSON line.
    pub(crate) fn write_json<P, C, T>(
        &mut self,
        frame: u64,
        image: &image::ImageBuffer<P, C>,
        truth: &T,
    ) -> Result<(), DatasetError>
    where
        P: image::PixelWithColorType,
        [P::Subpixel]: image::EncodableLayout,
        C: std::ops::Deref<Target = [P::Subpixel]>,
        T: serde::Serialize,
    {
        let line = serde_json::to_string(truth).map_err(|source| DatasetError::Json {
            frame,
            path: self.truth_path.clone(),
            source,
        })?;
        self.write(frame, image, &line)
    }

    /// Flushes the truth file: `(truth path, frame paths)`.
    pub(crate) fn finish(mut self) -> Result<(PathBuf, Vec<PathBuf>), DatasetError> {
        self.truth.flush().map_err(|source| DatasetError::Write {
            path: self.truth_path.clone(),
            source,
        })?;
        Ok((self.truth_path, self.frame_paths))
    }
}
