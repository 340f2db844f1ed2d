//! Frame sources with timestamps: folders of PNG / JPEG images and video
//! files, one per camera, read in step by [`RigInputs`].
//!
//! ```no_run
//! use std::path::Path;
//! # fn main() -> Result<(), cameras::CameraError> {
//! let mut source = cameras::Source::open(Path::new("front.mp4"))?;
//! while let Some(result) = source.next_frame() {
//!     match result {
//!         Ok(frame) => println!("{} at {:.3} s", frame.origin, frame.stamp_secs),
//!         Err(skipped) => eprintln!("{skipped}"),
//!     }
//! }
//! # Ok(())
//! # }
//! ```
//!
//! # Conventions
//! - Frame `index` counts from 0 and includes unreadable frames: frame i of
//!   a folder is its i-th image file, whether or not it decodes.
//! - `stamp_secs` is seconds since the source's first frame: from the video
//!   container's timestamps where they are usable (strictly increasing),
//!   else `index / fps`, else `index`.
//! - Images are 8-bit BGR with 3 channels (OpenCV's `IMREAD_COLOR`); gray
//!   files come out as BGR too.
//! - An image folder holds the files ending in `.png`, `.jpg` or `.jpeg`
//!   (any case), in plain lexical order of the file name; other files and
//!   hidden files (`.name`) are ignored.
//! - Errors opening an input end the run ([`CameraError`]); a frame that does
//!   not decode is a [`FrameError`] to report and skip, and reading goes on.
//! - Every error message names the file or folder it is about.

mod error;
mod frame;
mod image_folder;
mod opencv_path;
mod rig_inputs;
mod source;
mod video_file;
mod video_stamps;

pub use error::{CameraError, FrameError};
pub use frame::{Frame, FrameResult};
pub use image_folder::ImageFolder;
pub use rig_inputs::{FrameSet, RigInputs};
pub use source::Source;
pub use video_file::VideoFile;
