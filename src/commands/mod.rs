//! One module per subcommand.

pub mod demo;
pub mod render;
pub mod score;
pub mod survey;
pub mod track;
