//! The non-finite guard and the mass balance, end to end.
//!
//! * NaN injection: an impossible hydrograph (1e200 m³/s from t = 2 s) drives the state to
//!   NaN; the run must stop with exit status 3 and an error naming the cell (index and
//!   coordinates), the time, the step and the variables, write the last good state, and no
//!   output file may hold a non-finite number.
//! * Mass balance with an inflow hydrograph and an open outflow: the relative balance error
//!   (V − V0 − Σ boundary inflow − clipping) / max(V0, V, Σ|boundary inflow|) stays below
//!   1e-12 at every output time, recomputed independently from the NetCDF file.

mod robust_common;

use std::path::Path;

use robust_common::*;

fn assert_vtu_finite(path: &Path) -> Vec<(String, Vec<f64>)> {
    use vtkio::model::{Attribute, DataSet, IOBuffer, Piece, Vtk};
    let vtk = Vtk::import(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        panic!("not an UnstructuredGrid")
    };
    let Piece::Inline(piece) = &pieces[0] else {
        panic!("piece not inline")
    };
    let mut out = Vec::new();
    for a in piece.data.cell.iter().chain(&piece.data.point) {
        if let Attribute::DataArray(d) = a {
            let IOBuffer::F64(v) = &d.data else {
                panic!("{}: {} is not Float64", path.display(), d.name)
            };
            assert!(
                v.iter().all(|x| x.is_finite()),
                "{}: non-finite value in {}",
                path.display(),
                d.name
            );
            out.push((d.name.clone(), v.clone()));
        }
    }
    out
}

#[test]
fn injected_nan_stops_naming_cell_and_time_and_writes_no_nan() {
    let dir = tmpdir("nan");
    let scene = channel_scene(&dir, 10.0, 0.5, 0.002, "[checkpoint]\nwall_minutes = 0\n");
    // an impossible hydrograph: 1e200 m³/s from t = 2.001 s
    std::fs::write(dir.join("q.csv"), "time,q\n0,0.5\n2,0.5\n2.001,1e200\n").unwrap();
    let out = lahar()
        .arg("run")
        .arg(&scene)
        .arg("--quiet")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    // the message names cell (index, coordinates), time, step and variables
    let re_ok = stderr.contains("the state became invalid: cell ")
        && stderr.contains(" at (")
        && stderr.contains("non-finite h")
        && stderr.contains("at t = 2")
        && stderr.contains(", step ")
        && stderr.contains("last good state");
    assert!(re_ok, "{stderr}");
    let out_dir = dir.join("out");
    let names = files(&out_dir);
    let diag: Vec<&String> = names
        .iter()
        .filter(|f| f.contains("_last_good_step"))
        .collect();
    assert_eq!(diag.len(), 1, "{names:?}");
    assert!(stderr.contains(diag[0].as_str()), "{stderr}");
    // no non-finite number in any output file
    let mut checked = 0;
    for f in &names {
        let p = out_dir.join(f);
        if f.ends_with(".nc") {
            for (k, v) in nc_numbers(&p) {
                assert!(v.iter().all(|x| x.is_finite()), "{f}: non-finite in {k}");
            }
            checked += 1;
        } else if f.ends_with(".vtu") {
            let fields = assert_vtu_finite(&p);
            if f.contains("_last_good_") {
                let flag = &fields.iter().find(|(n, _)| n == "failed_cell").unwrap().1;
                assert_eq!(flag.iter().filter(|x| **x == 1.0).count(), 1);
                let cell = flag.iter().position(|x| *x == 1.0).unwrap();
                assert!(stderr.contains(&format!("cell {cell} at (")), "{stderr}");
            }
            checked += 1;
        } else if f.ends_with(".csv") {
            let text = std::fs::read_to_string(&p).unwrap();
            for line in text.lines().skip(1) {
                for col in line.split(',') {
                    if let Ok(x) = col.parse::<f64>() {
                        assert!(x.is_finite(), "{f}: {line}");
                    }
                    assert!(
                        !col.eq_ignore_ascii_case("nan") && !col.contains("inf"),
                        "{f}: {line}"
                    );
                }
            }
            checked += 1;
        }
    }
    // the NetCDF, gauge NetCDF, gauges.csv, 5 snapshots before t = 2 s, the diagnostic
    assert!(checked >= 8, "{names:?}");
    let nc = nc_numbers(&out_dir.join("ch.nc"));
    assert_eq!(nc["time"].len(), 5, "snapshots 0, 0.5, 1, 1.5, 2 s");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mass_balance_closes_with_inflow_hydrograph_and_open_outflow() {
    let dir = tmpdir("mass");
    let scene = channel_scene(&dir, 20.0, 1.0, 1e9, "[checkpoint]\nwall_minutes = 0\n");
    let s = lahar::run::run_scene(
        &scene,
        &lahar::run::RunOptions {
            quiet: true,
            ..Default::default()
        },
    )
    .unwrap();
    eprintln!(
        "final balance error {:.3e} after {} steps",
        s.mass_error, s.steps
    );
    assert!(s.mass_error.abs() < 1e-12, "{}", s.mass_error);
    let nc = nc_numbers(&dir.join("out").join("ch.nc"));
    let (area, depth) = (&nc["mesh2d_face_area"], &nc["depth"]);
    let n = area.len();
    let tags = 3; // walls, east, west (the mesh's boundary tags, in order)
    let (vol, inflow, clipped, err) = (
        &nc["volume_water"],
        &nc["boundary_inflow_water"],
        &nc["clipped_volume_water"],
        &nc["balance_error_water"],
    );
    let nrec = nc["time"].len();
    assert_eq!(nrec, 21);
    let v0: f64 = (0..n).map(|c| depth[c] * area[c]).sum();
    let mut worst: f64 = 0.0;
    for r in 0..nrec {
        let v: f64 = (0..n).map(|c| depth[r * n + c] * area[c]).sum();
        assert!(
            (v - vol[r]).abs() <= 1e-14 * v,
            "record {r}: {v} vs {}",
            vol[r]
        );
        let flows = &inflow[r * tags..(r + 1) * tags];
        let net: f64 = flows.iter().sum();
        let scale = v0.max(v).max(flows.iter().map(|x| x.abs()).sum());
        let e = (v - v0 - net - clipped[r]) / scale;
        assert!(e.abs() < 1e-12, "record {r}: recomputed error {e:e}");
        assert!(
            err[r].abs() < 1e-12,
            "record {r}: stored error {:e}",
            err[r]
        );
        worst = worst.max(e.abs());
    }
    let last = &inflow[(nrec - 1) * tags..];
    let (walls, east, west) = (last[0], last[1], last[2]);
    eprintln!(
        "worst recomputed balance error {worst:.3e}; walls {walls:e}, east {east:.6} m³, west {west:.6} m³"
    );
    assert_eq!(walls, 0.0, "walls pass no volume");
    assert!(east < -5.0, "the open end let water out: {east}");
    // the hydrograph's volume: ∫Q dt = 6.25 + 7.5 + 10 = 23.75 m³; the ghost-state inflow
    // delivers it through a Riemann flux, so it is met to within a fraction of a percent
    assert!((west - 23.75).abs() < 0.01 * 23.75, "{west}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_write_that_fails_is_a_clean_error_leaving_nothing_corrupt() {
    // a 200 KiB file-size limit (ulimit -f) makes the NetCDF file hit EFBIG at its third
    // record, as a full disk would; lahar ignores SIGXFSZ so the write returns an error
    let dir = tmpdir("full");
    let scene = channel_scene(&dir, 5.0, 1.0, 0.002, "[checkpoint]\nwall_minutes = 0\n");
    let out = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -f 200; exec '{}' run '{}' --quiet",
            env!("CARGO_BIN_EXE_lahar"),
            scene.display()
        ))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("ch.nc") && stderr.contains("File too large"),
        "{stderr}"
    );
    let out_dir = dir.join("out");
    let names = files(&out_dir);
    assert!(!names.iter().any(|f| f.ends_with(".tmp")), "{names:?}");
    // the NetCDF holds complete, finite records only and stays readable
    let nc = nc_numbers(&out_dir.join("ch.nc"));
    let nrec = nc["time"].len();
    assert!((1..6).contains(&nrec), "{nrec}");
    assert_eq!(nc["depth"].len(), nrec * nc["mesh2d_face_area"].len());
    assert!(nc["depth"].iter().all(|x| x.is_finite()));
    // the gauge records gathered so far were flushed, and the log says what failed
    let g = nc_numbers(&out_dir.join("ch_gauges.nc"));
    assert!(g["time"].len() >= 10, "{}", g["time"].len());
    let log = std::fs::read_to_string(out_dir.join("ch.log")).unwrap();
    assert!(
        log.contains("error: ") && log.contains("File too large"),
        "{log}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
