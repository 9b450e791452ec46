//! `lahar advise SCENE` end to end: the binary reads a scene and says where the default
//! numerics fail (from the stress suite's measurements) and which member is the simplest valid
//! one.
//!
//! * a 1 cm water sheet on a 30° DEM incline (1 m cells: h / bed step ≈ 0.017 < 0.1): the
//!   advice names `barth-jespersen` (the stress scene `sheet-incline-1cm`);
//! * the same scene with a 2 m layer: no numerics warning.
//!
//! (The two-phase side — drag number, simplest member — is tested in tests/two_phase_scene.rs.)

use std::path::{Path, PathBuf};
use std::process::Command;

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar_advise_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An ESRI grid b = 100 − x tan 30° over the channel (0–100 m × 0–4 m), 0.5 m cells.
fn incline_dem(dir: &Path) -> PathBuf {
    let (nx, ny, d) = (206, 14, 0.5);
    let mut s = format!(
        "ncols {nx}\nnrows {ny}\nxllcorner -1.5\nyllcorner -1.5\ncellsize {d}\nNODATA_value -9999\n"
    );
    let tan = 30f64.to_radians().tan();
    for _ in 0..ny {
        let row: Vec<String> = (0..nx)
            .map(|i| format!("{:.6}", 100.0 - (-1.5 + d * (i as f64 + 0.5)) * tan))
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    let p = dir.join("incline.asc");
    std::fs::write(&p, s).unwrap();
    p
}

fn scene(dir: &Path, depth: f64) -> PathBuf {
    let mesh = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("meshes/channel_1.msh");
    let text = format!(
        r#"name = "sheet"
[mesh]
file = "{}"
[topography]
file = "{}"
[initial]
depth = {{ polygons = [ {{ points = [[20, -1], [40, -1], [40, 5], [20, 5]], value = {depth} }} ], default = 0.0 }}
[time]
end = 1.0
"#,
        mesh.display(),
        incline_dem(dir).display()
    );
    let p = dir.join(format!("sheet_{depth}.toml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn advise(scene: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_lahar"))
        .arg("advise")
        .arg(scene)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn thin_sheet_on_a_steep_incline_is_told_to_use_barth_jespersen() {
    let dir = tmpdir("sheet");
    let thin = advise(&scene(&dir, 0.01));
    assert!(thin.contains("barth-jespersen"), "{thin}");
    let thick = advise(&scene(&dir, 2.0));
    assert!(thick.contains("the default options hold"), "{thick}");
    assert!(!thick.contains("barth-jespersen"), "{thick}");
    let _ = std::fs::remove_dir_all(&dir);
}
