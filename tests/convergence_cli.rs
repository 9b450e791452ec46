//! The `lahar convergence` command line: usage errors, the missing-gmsh error, a small study
//! end to end (Stoker, two nested meshes: 1 006 and 4 024 cells) with its files, the cache on a
//! second call, and a corrupted cache file (reported, the run redone).
use std::path::PathBuf;
use std::process::Command;

fn lahar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lahar"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar_conv_cli_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn usage_errors_are_clear() {
    let scene = root().join("scenes/stoker/stoker.toml");
    let out = tmp("usage");
    let run = |extra: &[&str]| {
        let o = lahar()
            .arg("convergence")
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        assert!(!o.status.success(), "{extra:?} should fail");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = run(&[]);
    assert!(e.contains("give exactly one of --refine"), "{e}");
    let e = run(&["--refine", "2", "--meshes", "a.msh,b.msh"]);
    assert!(e.contains("give exactly one of --refine"), "{e}");
    let e = run(&["--refine", "1"]);
    assert!(e.contains("at least 2 meshes"), "{e}");
    let e = run(&["--meshes", "meshes/channel_1.msh,meshes/nope.msh"]);
    assert!(e.contains("nope.msh"), "{e}");
    let same = root().join("meshes/channel_1.msh");
    let same = same.to_str().unwrap();
    let e = run(&["--meshes", &format!("{same},{same}")]);
    assert!(e.contains("same representative size"), "{e}");
    // no gmsh at all: an empty PATH hides both the program and python3
    let o = lahar()
        .env("PATH", "")
        .arg("convergence")
        .arg(&scene)
        .args(["--geo", "domain.geo", "--sizes", "2,1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        e.contains("domain.geo") && e.contains("pip install gmsh"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn small_study_writes_its_report_and_reuses_the_cache() {
    let out = tmp("small");
    let run = || {
        lahar()
            .arg("convergence")
            .arg(root().join("scenes/stoker/stoker.toml"))
            .args([
                "--refine",
                "2",
                "--direction",
                "0",
                "--threads",
                "1",
                "--out",
            ])
            .arg(&out)
            .output()
            .unwrap()
    };
    let o = run();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stdout.contains("runout distance") && stdout.contains("two meshes"),
        "{stdout}"
    );
    for f in [
        "convergence.md",
        "convergence.csv",
        "convergence_meshes.csv",
        "charts/runout.png",
        "charts/max_depth_map.png",
        "runs/L0/gauges.csv",
        "runs/L1/stoker.log",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // no VTK/NetCDF snapshots without --keep-outputs
    assert!(!out.join("runs/L1/stoker.pvd").exists());
    let md = std::fs::read_to_string(out.join("convergence.md")).unwrap();
    assert!(
        md.contains("F_s = 3") && md.contains("assumed"),
        "two meshes: Roache's F_s = 3"
    );
    // second call: both from the cache
    let o = run();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(stderr.matches("from the cache").count(), 2, "{stderr}");
    let meshes = std::fs::read_to_string(out.join("convergence_meshes.csv")).unwrap();
    assert_eq!(meshes.matches(",true,").count(), 2, "{meshes}");
    // corrupt one cache file: reported, rerun, and the study still completes
    let cache: Vec<PathBuf> = std::fs::read_dir(out.join("cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "run"))
        .collect();
    assert_eq!(cache.len(), 2);
    std::fs::write(&cache[0], b"LAHARCV1 broken").unwrap();
    let o = run();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains(&cache[0].display().to_string())
            && stderr.contains("not a valid run cache file"),
        "{stderr}"
    );
    assert_eq!(stderr.matches("from the cache").count(), 1, "{stderr}");
    std::fs::remove_dir_all(&out).unwrap();
}
