//! Checkpoint/restart and stop requests, end to end through the `lahar` binary on the shipped
//! channel mesh (1006 cells) with an inflow hydrograph and an open outflow.
//!
//! * SIGKILL part-way, `--resume`, compare with an uninterrupted run: every NetCDF variable,
//!   the gauge files and every `.vtu` must be **bitwise identical** (tolerance 0: the solver
//!   is deterministic, serial == parallel, and a checkpoint stores every evolving value bit
//!   for bit); the time records must be strictly increasing and complete.
//! * SIGTERM: the run finishes its step, writes one checkpoint, flushes the outputs up to it,
//!   exits with 128 + 15 and says how to resume.

mod robust_common;

use std::os::unix::process::ExitStatusExt;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use lahar::checkpoint::{Checkpoint, CheckpointSet};
use robust_common::*;

const T_END: f64 = 10.0;
const INTERVAL: f64 = 0.5;
const MAX_DT: f64 = 0.002;

fn nc_records(path: &Path) -> usize {
    netcdf::open(path)
        .ok()
        .and_then(|f| f.dimension("time").map(|d| d.len()))
        .unwrap_or(0)
}

fn assert_complete_times(nc: &Path) {
    let v = nc_numbers(nc);
    let t = &v["time"];
    let n = (T_END / INTERVAL).round() as usize + 1;
    assert_eq!(t.len(), n, "time records {t:?}");
    for (k, x) in t.iter().enumerate() {
        // the driver reaches each output time to round-off of the accumulated dt
        let want = (k as f64 * INTERVAL).min(T_END);
        assert!((x - want).abs() < 1e-9 * T_END, "record {k}: {t:?}");
    }
    assert!(t.windows(2).all(|w| w[1] > w[0]), "not increasing: {t:?}");
}

fn assert_same_outputs(a: &Path, b: &Path) {
    let (na, nb) = (nc_numbers(&a.join("ch.nc")), nc_numbers(&b.join("ch.nc")));
    assert_eq!(
        na.keys().collect::<Vec<_>>(),
        nb.keys().collect::<Vec<_>>(),
        "variables differ"
    );
    for (k, x) in &na {
        let y = &nb[k];
        assert_eq!(x.len(), y.len(), "{k}: lengths differ");
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            assert_eq!(p.to_bits(), q.to_bits(), "{k}[{i}]: {p} vs {q}");
        }
    }
    let (ga, gb) = (
        nc_numbers(&a.join("ch_gauges.nc")),
        nc_numbers(&b.join("ch_gauges.nc")),
    );
    assert_eq!(ga, gb, "gauge NetCDF differs");
    for f in files(a) {
        if f.ends_with(".vtu") || f.ends_with(".pvd") || f == "gauges.csv" {
            let (x, y) = (
                std::fs::read(a.join(&f)).unwrap(),
                std::fs::read(b.join(&f)),
            );
            assert!(y.is_ok(), "{f} missing after the resumed run");
            assert!(x == y.unwrap(), "{f} differs");
        }
    }
    let vtu = |d: &Path| files(d).into_iter().filter(|f| f.ends_with(".vtu")).count();
    assert_eq!(vtu(a), vtu(b), "numbers of .vtu files differ");
}

#[test]
fn sigkill_part_way_then_resume_is_bitwise_identical() {
    let extra = "[checkpoint]\ninterval = 2.5\nwall_minutes = 0\n";
    // uninterrupted reference
    let ref_dir = tmpdir("kill_ref");
    let scene = channel_scene(&ref_dir, T_END, INTERVAL, MAX_DT, extra);
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // killed run: SIGKILL once a checkpoint exists and a record was written after it
    let dir = tmpdir("kill");
    let scene = channel_scene(&dir, T_END, INTERVAL, MAX_DT, extra);
    let out_dir = dir.join("out");
    let nc = out_dir.join("ch.nc");
    let mut child = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let ckpts = CheckpointSet::new(&out_dir, "ch");
    let t0 = Instant::now();
    // The file grows while a record is being written, before the record count in its header
    // is synced, so growth alone is not a record: poll the record count the header declares
    // (the classic format has no lock, so it can be read during the run) and compare it with
    // what the newest checkpoint holds.
    loop {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("the run ended ({st}) before it could be killed; make it longer");
        }
        let kept = ckpts
            .newest_valid()
            .0
            .and_then(|c| c.count("records/netcdf").ok());
        if kept.is_some_and(|k| nc_records(&nc) as u64 > k) {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no checkpoint after 300 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    let st = child.wait().unwrap();
    assert_eq!(st.signal(), Some(libc::SIGKILL), "{st}");
    let (ck, _) = ckpts.newest_valid();
    let ck = ck.expect("a valid checkpoint survives SIGKILL");
    let kept = ck.count("records/netcdf").unwrap() as usize;
    let on_disk = nc_records(&nc);
    eprintln!(
        "killed at {} NetCDF records; newest checkpoint {} (t = {} s) holds {kept}",
        on_disk,
        ck.path.display(),
        ck.scalar("solver/time").unwrap()
    );
    assert!(
        on_disk > kept,
        "records written after the checkpoint: {on_disk} vs {kept}"
    );
    assert!(kept < (T_END / INTERVAL) as usize, "killed too late");

    // resume
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = std::fs::read_to_string(out_dir.join("ch.log")).unwrap();
    assert!(log.contains("resumed from"), "{log}");
    assert_complete_times(&nc);
    assert_same_outputs(&ref_dir.join("out"), &out_dir);
    assert!(ckpts.list().0.len() <= 2, "more than two checkpoints kept");
    let _ = std::fs::remove_dir_all(&ref_dir);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sigterm_checkpoints_flushes_and_says_how_to_resume() {
    let dir = tmpdir("term");
    // no scheduled checkpoints: the only one is the one the signal asks for
    let scene = channel_scene(
        &dir,
        T_END,
        INTERVAL,
        MAX_DT,
        "[checkpoint]\nwall_minutes = 0\n",
    );
    let out_dir = dir.join("out");
    let child = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !out_dir.join("ch_0003.vtu").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(300),
            "no snapshot after 300 s"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
    // SAFETY: sending a signal to our own child process.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(128 + libc::SIGTERM), "{stderr}");
    for want in [
        "interrupted by SIGTERM",
        "checkpoint written to",
        "Resume with: lahar run",
        "--resume",
    ] {
        assert!(stderr.contains(want), "`{want}` missing from: {stderr}");
    }
    let ckpts = CheckpointSet::new(&out_dir, "ch");
    let (found, tmps) = ckpts.list();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(tmps.is_empty());
    let ck = Checkpoint::read(&found[0].1).unwrap();
    assert!(
        stderr.contains(&found[0].1.display().to_string()),
        "{stderr}"
    );
    // outputs flushed exactly up to the checkpoint
    let kept = ck.count("records/netcdf").unwrap() as usize;
    assert!(kept >= 4, "{kept}");
    assert_eq!(nc_records(&out_dir.join("ch.nc")), kept);
    let g = ck.count("records/gauges").unwrap() as usize;
    assert_eq!(nc_records(&out_dir.join("ch_gauges.nc")), g);
    let csv = std::fs::read_to_string(out_dir.join("gauges.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        g + 1,
        "one row per record (one gauge) + header"
    );
    let t = ck.scalar("solver/time").unwrap();
    assert!(t > 1.5 && t < T_END, "{t}");
    // the log says it too
    let log = std::fs::read_to_string(out_dir.join("ch.log")).unwrap();
    assert!(log.contains("stopped: interrupted by SIGTERM"), "{log}");
    // and the run can be resumed to the end
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .arg("--resume")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_complete_times(&out_dir.join("ch.nc"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn resume_without_checkpoint_is_a_clear_error() {
    let dir = tmpdir("nockpt");
    let scene = channel_scene(&dir, T_END, INTERVAL, MAX_DT, "");
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .arg("--resume")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("no valid checkpoint") && stderr.contains("without --resume"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn wall_clock_checkpoints_keep_the_last_two() {
    let dir = tmpdir("wall");
    // every 6 ms of wall time: the 1000-step run takes ~0.3 s, so a dozen or more
    let scene = channel_scene(
        &dir,
        2.0,
        0.5,
        MAX_DT,
        "[checkpoint]\nwall_minutes = 0.0001\n",
    );
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out_dir = dir.join("out");
    let log = std::fs::read_to_string(out_dir.join("ch.log")).unwrap();
    let written = log
        .lines()
        .filter(|l| l.starts_with("checkpoint t = "))
        .count();
    let (found, tmps) = CheckpointSet::new(&out_dir, "ch").list();
    eprintln!(
        "{written} wall-clock checkpoints written, {} kept",
        found.len()
    );
    assert!(written >= 3, "{log}");
    assert_eq!(found.len(), 2);
    assert!(tmps.is_empty());
    assert!(found[0].0 > found[1].0);
    for (_, p) in &found {
        Checkpoint::read(p).unwrap();
    }
    // a fresh run (here without checkpoints) removes the checkpoints of the previous one
    let scene = channel_scene(&dir, 2.0, 0.5, MAX_DT, "[checkpoint]\nwall_minutes = 0\n");
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(CheckpointSet::new(&out_dir, "ch").list().0.is_empty());
    let _ = std::fs::remove_dir_all(&dir);
}
