//! Helpers of the robustness tests: temporary run folders, scenes on the shipped channel
//! mesh, the `lahar` binary, NetCDF contents.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A fresh, empty folder for one test.
pub fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar_robust_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A mesh shipped in `meshes/`.
pub fn shipped(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("meshes")
        .join(name)
}

/// The `lahar` binary.
pub fn lahar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lahar"))
}

/// The channel scene (100 m × 4 m, 1006 cells): 0.2 m of water moving east at 0.5 m/s, a
/// hydrograph entering in the west (0.5 → 2 → 1 m³/s), an open east end, a gauge, output
/// every `interval` s to `out/`; `extra` is appended (e.g. a `[checkpoint]` table).
pub fn channel_scene(dir: &Path, t_end: f64, interval: f64, max_dt: f64, extra: &str) -> PathBuf {
    std::fs::write(dir.join("q.csv"), "time,discharge\n0,0.5\n5,2.0\n10,1.0\n").unwrap();
    let text = format!(
        r#"name = "ch"
[mesh]
file = "{mesh}"
[topography]
elevation = 0.0
[initial]
depth = 0.2
u = 0.5
[boundary]
west = {{ kind = "inflow", file = "q.csv" }}
east = "open"
[time]
end = {t_end}
max_dt = {max_dt}
[output]
dir = "out"
interval = {interval}
gauges = [ {{ name = "mid", x = 50.0, y = 2.0 }} ]
gauge_interval = 0.1
{extra}
"#,
        mesh = shipped("channel_1.msh").display()
    );
    let p = dir.join("scene.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// Every variable of a NetCDF file that reads as numbers, as f64 (ints convert exactly).
pub fn nc_numbers(path: &Path) -> BTreeMap<String, Vec<f64>> {
    let f = netcdf::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut out = BTreeMap::new();
    for v in f.variables() {
        if let Ok(x) = v.get_values::<f64, _>(..) {
            out.insert(v.name(), x);
        }
    }
    out
}

/// Files in a folder (names), sorted.
pub fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}
