//! The rubber band of the benchmark's second task, on its board.
//!
//! This crate holds the band's geometry in the board frame: closed loops,
//! the taut loop a band makes round pegs in a given cyclic order, which pegs
//! a loop encloses and touches, and the shape error of a loop against the
//! taut target loop — and the image side: the band found by colour as a
//! closed ring of pixels, its centreline mapped onto the plane of the band's
//! own height.
//!
//! # Conventions
//! - Points are in the board frame's x–y plane, metres (`*_in_board`).
//! - A closed loop is an ordered polyline whose last point connects back to
//!   the first; loops are counter-clockwise seen from +z of the board (the
//!   camera's side for a `marker_square` board), i.e. positive signed area.

mod board_uncertainty;
mod closed_loop;
mod colour_model;
mod extract;
mod hidden;
mod learn_colour;
mod pegs;
mod plausibility;
mod point_grid;
mod shape_error;
mod taut_bridge;
mod taut_loop;
mod tracker;
mod unexplained;

pub use board_uncertainty::add_board_pose_uncertainty;
pub use closed_loop::ClosedLoop;
pub use extract::{extract_band, BandError, BandEstimate, BandOutcome};
pub use hidden::HiddenDisc;
pub use learn_colour::learn_band_colour;
pub use pegs::{pegs_inside, pegs_touched};
pub use plausibility::{implausible_band, PegCheck};
pub use shape_error::{shape_error, ShapeError};
pub use taut_loop::{taut_loop, LoopPiece, TautLoop, TautLoopError};
pub use tracker::BandTracker;
