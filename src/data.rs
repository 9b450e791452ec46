//! Where the shared real data sets live (`../shared/data` beside the clone, or `$LAHAR_DATA`).
//!
//! Tests that need them are marked
//! `#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]`; the
//! build script sets `shared_data` only when the folder exists, so where it is absent those
//! tests are reported as ignored (skipped), never as passed.

use std::path::PathBuf;

/// The shared data folder: `$LAHAR_DATA` if set, otherwise `../shared/data` relative to the
/// crate root.
pub fn shared_data_dir() -> PathBuf {
    match std::env::var_os("LAHAR_DATA") {
        Some(d) => PathBuf::from(d),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("..")
            .join("shared")
            .join("data"),
    }
}

/// Path of a file in the shared data folder. Panics with a loud message if it is missing
/// (only called from tests that the build script did not mark as ignored).
pub fn shared_data(rel: &str) -> PathBuf {
    let p = shared_data_dir().join(rel);
    assert!(
        p.exists(),
        "SHARED DATA MISSING: {} (set LAHAR_DATA to the folder holding the shared data sets)",
        p.display()
    );
    p
}
