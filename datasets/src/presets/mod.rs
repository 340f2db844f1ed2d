//! Ready-made benchmark scenes.

pub mod band;
pub mod sahr;
mod sequence_writer;
