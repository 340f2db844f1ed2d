//! Ready-made benchmark scenes.

pub mod sahr;
