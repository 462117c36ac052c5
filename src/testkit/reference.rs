//! Reference data for tests: the authors' published data sets, looked up at run time, and a
//! visible notice when a test skips for want of them.

use std::path::{Path, PathBuf};

/// The reference data folder for tests and examples: `$REGIMEWATCH_REFERENCE` if set, else
/// `../shared/reference` relative to the repository root. `None` when that is not a folder.
pub fn reference_dir() -> Option<PathBuf> {
    let dir = match std::env::var_os("REGIMEWATCH_REFERENCE") {
        Some(p) => PathBuf::from(p),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/reference"),
    };
    dir.is_dir().then_some(dir)
}

/// The reference-data root when its subfolder `sub` exists; otherwise prints a skip notice
/// naming what is missing and where it looked (tests use this to skip visibly).
pub fn reference_or_skip(sub: &str) -> Option<PathBuf> {
    match reference_dir() {
        Some(root) if root.join(sub).is_dir() => Some(root),
        _ => {
            skip_notice(format_args!(
                "skipping: no reference data {sub}/ (looked in $REGIMEWATCH_REFERENCE, else \
                 ../shared/reference from the repository root)"
            ));
            None
        }
    }
}

/// Tells the person running the tests that a test is skipped (e.g. reference data absent).
/// Writes straight to the process's stderr, which the test harness does not capture, so the
/// notice is visible in `cargo test` output even when the test passes.
pub fn skip_notice(message: std::fmt::Arguments) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "{message}");
}
