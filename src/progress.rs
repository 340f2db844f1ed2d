//! A progress bar on stderr that stays silent when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar for `total` frames (a spinner when the total is unknown).
pub fn frame_bar(total: Option<u64>) -> ProgressBar {
    let bar = match total {
        Some(total) => ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr()),
        None => ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr()),
    };
    if let Ok(style) =
        ProgressStyle::with_template("{spinner} {pos}/{len} frames {per_sec} eta {eta} {wide_bar}")
    {
        bar.set_style(style);
    }
    bar
}
