//! Shared by the tests that read `../shared`: find a data folder, or say
//! visibly that the test is skipped (a user's fresh clone has no `../shared`).

use std::path::{Path, PathBuf};

/// `../shared/<relative>` beside the checkout, or `None` after printing
/// `SKIPPED: …`.
pub fn shared_folder(relative: &str) -> Option<PathBuf> {
    let folder = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared")
        .join(relative);
    if folder.is_dir() {
        Some(folder)
    } else {
        eprintln!(
            "SKIPPED: {} not found (a fresh clone has no ../shared)",
            folder.display()
        );
        None
    }
}
