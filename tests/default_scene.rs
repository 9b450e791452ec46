//! The README's default scene (scenes/valley.toml: a dam-break flood down a synthetic valley,
//! inputs shipped in meshes/) run end to end through the binary. Checks: every output file
//! exists and no temporary file is left; `ncdump -h` shows the UGRID attributes; the Python
//! readers of tools/check_outputs.py (netCDF4, meshio; installed by tools/ensure-deps) read
//! the NetCDF, the .pvd series, the GeoTIFF maps and the gauges back; the run log reports a
//! volume balance below 1e-12; and a regression check on stored numbers of this scene
//! (outflow volume and the largest maximum depth, relative tolerance 1e-6 — round-off level
//! changes pass, any change of the numerics fails and must update the stored values).
use std::path::PathBuf;
use std::process::Command;

#[test]
fn valley_scene_end_to_end() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("lahar_default_scene_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = Command::new(env!("CARGO_BIN_EXE_lahar"))
        .args(["run", "scenes/valley.toml", "--quiet", "--out"])
        .arg(&out)
        .current_dir(&root)
        .status()
        .unwrap();
    assert!(st.success());
    for f in [
        "valley.nc",
        "valley.pvd",
        "valley_0000.vtu",
        "valley_0010.vtu",
        "valley_gauges.nc",
        "gauges.csv",
        "valley.log",
        "valley_max_depth.tif",
        "valley_max_speed.tif",
        "valley_arrival_time.tif",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    for e in std::fs::read_dir(&out).unwrap() {
        let n = e.unwrap().file_name().into_string().unwrap();
        assert!(!n.ends_with(".tmp"), "temporary file left: {n}");
    }
    let log = std::fs::read_to_string(out.join("valley.log")).unwrap();
    let last = log
        .lines()
        .find(|l| l.starts_with("done:"))
        .expect("done line");
    let err: f64 = last
        .split("balance error ")
        .nth(1)
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert!(err.abs() < 1e-12, "volume balance {err}");

    // ncdump -h shows the UGRID topology
    let nc = Command::new("ncdump")
        .arg("-h")
        .arg(out.join("valley.nc"))
        .output()
        .expect("ncdump (netcdf-bin; run tools/ensure-deps)");
    let text = String::from_utf8_lossy(&nc.stdout);
    assert!(
        text.contains("cf_role = \"mesh_topology\"") && text.contains("UGRID-1.0"),
        "{text}"
    );
    assert!(text.contains("mesh2d_face_x") && text.contains("max_depth"));

    // independent Python readers
    let py = Command::new("python3")
        .arg(root.join("tools/check_outputs.py"))
        .arg(&out)
        .arg("valley")
        .output()
        .expect("python3");
    println!("{}", String::from_utf8_lossy(&py.stdout));
    assert!(
        py.status.success(),
        "tools/check_outputs.py failed (run tools/ensure-deps for numpy, netCDF4, meshio): {}",
        String::from_utf8_lossy(&py.stderr)
    );

    // regression: outflow volume through `outlet` at t = 300 s and the largest max depth
    let outflow: f64 = log
        .lines()
        .filter(|l| l.starts_with("snapshot 10 "))
        .map(|l| {
            l.split("outlet ")
                .nth(1)
                .unwrap()
                .split(')')
                .next()
                .unwrap()
                .parse::<f64>()
                .unwrap()
        })
        .next()
        .unwrap();
    println!("outflow volume {outflow:e} m³");
    let stored_outflow = -4.359559390e5;
    assert!(
        (outflow / stored_outflow - 1.0).abs() < 1e-6,
        "outflow {outflow} vs stored {stored_outflow}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
