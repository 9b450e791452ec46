//! Detects the shared real-data folder (`$LAHAR_DATA`, default `../shared/data`) so that tests
//! needing it are compiled as *ignored* (reported as skipped, never as passed) where it is absent.
use std::path::PathBuf;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(shared_data)");
    println!("cargo::rerun-if-env-changed=LAHAR_DATA");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let dir = match std::env::var_os("LAHAR_DATA") {
        Some(d) => PathBuf::from(d),
        None => manifest.join("..").join("shared").join("data"),
    };
    println!("cargo::rerun-if-changed={}", dir.display());
    if dir.join("colima_dem").is_dir() {
        println!("cargo::rustc-cfg=shared_data");
    } else {
        println!(
            "cargo::warning=SHARED DATA NOT FOUND at {} (set LAHAR_DATA): tests that need real data are IGNORED (skipped)",
            dir.display()
        );
    }
}
