//! For Sightline's tests only: where the shared real data lies (`SIGHTLINE_DATA`, else
//! `../shared/data` beside the workspace root), where the repository's own fixtures lie,
//! and the one rule for what a bare clone lacks. Every crate's tests take them from here,
//! so a test says the same thing whichever crate it is in.

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The workspace root (this crate lies in `crates/sightline-testdata`).
#[must_use]
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The repository's test fixtures (`tests/fixtures` at the workspace root).
#[must_use]
pub fn fixtures() -> PathBuf {
    workspace_root().join("tests/fixtures")
}

/// Where the shared real data lies: `SIGHTLINE_DATA`, else `../shared/data` beside the
/// workspace root.
#[must_use]
pub fn data_dir() -> PathBuf {
    std::env::var_os("SIGHTLINE_DATA")
        .map_or_else(|| workspace_root().join("../shared/data"), PathBuf::from)
}

/// The one rule for what a bare clone lacks (the shared data, an installed tool): where
/// it is missing, `test` prints one line saying what it skips and passes — unless `CI`
/// is set, where `.ci/run` installs everything and its absence fails the test.
pub fn skip(test: &str, missing: &str) {
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: {missing} is missing, and CI is set (.ci/run provides it)"
    );
    // Past the harness's capture (it takes only the print macros), so that a plain
    // `cargo test` shows what it did not run.
    let _ = writeln!(std::io::stderr(), "skipped {test}: {missing} is missing");
}

/// `rel` under the shared data ([`data_dir`]), or `None` after [`skip`] says so.
#[must_use]
pub fn shared_data(test: &str, rel: &str) -> Option<PathBuf> {
    let path = data_dir().join(rel);
    if path.exists() {
        return Some(path);
    }
    skip(test, &format!("{} (the shared data; SIGHTLINE_DATA)", path.display()));
    None
}
