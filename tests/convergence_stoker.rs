//! Acceptance of `lahar convergence` on Stoker's dam break (scenes/stoker/stoker.toml: h_l = 1 m,
//! h_r = 0.1 m, dam at x = 50 m, t = 6 s, first order), against the exact Riemann solution.
//!
//! The bore is the front: the exact runout is its position 50 + S t (the release area starts at
//! x = 0, so runout = front x), the exact arrival time at the gauge x60 is 10/S.
//!
//! Tolerances:
//! * the observed order of the three-mesh procedure agrees with the order of the error against
//!   the exact value on the finest pair within 0.15 (runout, arrival) — first-order fronts, the
//!   expected order is 1, and 0.15 is well below the 1 → 2 step it must tell apart;
//! * the Richardson extrapolate is closer to the exact value than a quarter of the finest mesh's
//!   error (the extrapolation removes at least three quarters of the error) and lies within the
//!   GCI band of the finest mesh;
//! * for the final-depth map, the order of the successive L1 differences agrees within 0.2
//!   with the order of the L1 error against the exact depth (norms of a discontinuous solution
//!   converge less regularly than a front position).
//!
//! The first test also checks the cache: a study on two meshes, then on three with the same
//! output folder, runs only the new (finest) mesh.
use std::path::PathBuf;

use lahar::convergence::{study, ConvergenceArgs, QuantityValues, Study};
use lahar::exact::riemann::{dam_break, RiemannSolution, SwState, Wave};

const G: f64 = 9.81;
const T: f64 = 6.0;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bore_speed() -> f64 {
    let s = RiemannSolution::new(SwState::new(1.0, 0.0), SwState::new(0.1, 0.0), G);
    match s.right_wave {
        Wave::Shock { speed } => speed,
        w => panic!("Stoker's right wave is a shock, got {w:?}"),
    }
}

fn scalar(st: &Study, key: &str) -> Vec<f64> {
    match &st
        .quantity(key)
        .unwrap_or_else(|| panic!("no {key}"))
        .values
    {
        QuantityValues::Scalar(v) => v
            .iter()
            .map(|x| *x.as_ref().unwrap_or_else(|e| panic!("{key}: {e}")))
            .collect(),
        _ => panic!("{key} is not a scalar"),
    }
}

/// Checks a scalar against its exact value; returns (observed, exact-error order).
fn check_against_exact(st: &Study, key: &str, exact: f64) -> (f64, f64) {
    let q = st.quantity(key).unwrap();
    let a = &q.analysis;
    let f = scalar(st, key);
    let h: Vec<f64> = st.meshes.iter().map(|m| m.h).collect();
    let e: Vec<f64> = f.iter().map(|v| (v - exact).abs()).collect();
    // errors finest first: e[0] (finest), e[1], e[2]
    let p_exact_fine = (e[1] / e[0]).ln() / (h[1] / h[0]).ln();
    let p_exact_coarse = (e[2] / e[1]).ln() / (h[2] / h[1]).ln();
    let p = a
        .order
        .unwrap_or_else(|| panic!("{key}: no order: {}", a.note));
    let x = a.extrapolate.unwrap();
    let gci = a.gci_fine.unwrap();
    println!(
        "{key}: values {f:.6?}, exact {exact:.6}, errors {e:?}; exact-error orders {p_exact_coarse:.3} (coarse pair), {p_exact_fine:.3} (fine pair); three-mesh observed order {p:.3}; extrapolate {x:.6} (error {:.3e}, finest error {:.3e}); GCI_fine {gci:.4e}; asymptotic ratio {:.4}",
        (x - exact).abs(),
        e[0],
        a.asymptotic_ratio.unwrap()
    );
    assert_eq!(
        a.behaviour,
        lahar::convergence::richardson::Behaviour::MonotoneConvergence,
        "{key}"
    );
    assert!(
        (p - p_exact_fine).abs() < 0.15,
        "{key}: observed order {p} vs exact-error order {p_exact_fine}"
    );
    assert!(
        (x - exact).abs() < 0.25 * e[0],
        "{key}: extrapolate {x} not closer to {exact} than a quarter of the finest error {}",
        e[0]
    );
    assert!(
        (x - exact).abs() <= gci,
        "{key}: exact value outside the GCI band"
    );
    (p, p_exact_fine)
}

fn final_depth_orders(st: &Study) -> (f64, f64) {
    let x_dam = 50.0;
    let errs: Vec<f64> = st
        .meshes
        .iter()
        .zip(&st.records)
        .map(|(m, r)| {
            let mesh = &m.mesh;
            (0..mesh.n_cells())
                .map(|c| {
                    let x = mesh.centroid_world(c)[0];
                    mesh.cell_area[c]
                        * (r.final_depth[c] - dam_break(1.0, 0.1, G, x_dam, x, T).h).abs()
                })
                .sum::<f64>()
                / mesh.total_area()
        })
        .collect();
    let h: Vec<f64> = st.meshes.iter().map(|m| m.h).collect();
    let p_exact = (errs[1] / errs[0]).ln() / (h[1] / h[0]).ln();
    let q = st.quantity("final_depth_map").unwrap();
    let p = q.analysis.order.unwrap();
    println!(
        "final depth: L1 errors against the exact solution {errs:?} (orders {:.3}, {p_exact:.3}); order of the successive L1 differences on the coarsest mesh {p:.3}",
        (errs[2] / errs[1]).ln() / (h[2] / h[1]).ln()
    );
    (p, p_exact)
}

fn args(out: &std::path::Path) -> ConvergenceArgs {
    ConvergenceArgs {
        scene: root().join("scenes/stoker/stoker.toml"),
        direction: Some(0.0),
        out: Some(out.to_path_buf()),
        threads: Some(2),
        quiet: true,
        ..Default::default()
    }
}

#[test]
fn stoker_refined_three_times_matches_the_exact_front_and_order() {
    let out = std::env::temp_dir().join(format!("lahar_conv_stoker_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    // two meshes first, then a third: only the new one runs
    let two = study(&ConvergenceArgs {
        refine: Some(2),
        ..args(&out)
    })
    .unwrap();
    assert_eq!(two.from_cache, vec![false, false]);
    let st = study(&ConvergenceArgs {
        refine: Some(3),
        ..args(&out)
    })
    .unwrap();
    assert_eq!(
        st.from_cache,
        vec![false, true, true],
        "the two coarser meshes must come from the cache"
    );
    assert_eq!(
        st.meshes
            .iter()
            .map(|m| m.mesh.n_cells())
            .collect::<Vec<_>>(),
        vec![16096, 4024, 1006]
    );
    // ratio exactly 2
    for w in st.meshes.windows(2) {
        assert!((w[1].h / w[0].h - 2.0).abs() < 1e-12);
    }
    let s = bore_speed();
    check_against_exact(&st, "runout", 50.0 + s * T);
    check_against_exact(&st, "gauge_x60_arrival", 10.0 / s);
    let (p, p_exact) = final_depth_orders(&st);
    assert!(
        (p - p_exact).abs() < 0.2,
        "final-depth map order {p} vs exact {p_exact}"
    );
    // the report exists and has no NaN
    for f in [&st.report_md, &st.report_csv] {
        let text = std::fs::read_to_string(f).unwrap();
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "{}",
            f.display()
        );
    }
    let md = std::fs::read_to_string(&st.report_md).unwrap();
    assert!(md.contains("charts/runout.png"));
    assert!(out.join("charts/runout.png").exists());
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn stoker_on_the_three_gmsh_channel_meshes() {
    // The independent (non-nested) gmsh meshes of tests/sw_dam_break.rs via --meshes, given
    // coarse to fine. Their initial states differ by more than a power law of h (the dam falls
    // differently across cells: initial volumes 219.61, 219.95, 219.89 m³), so the three-mesh
    // order is not expected to match the exact-error order here; what must hold is the purpose
    // of the GCI: the exact value lies within the GCI band of the finest mesh.
    let out = std::env::temp_dir().join(format!("lahar_conv_stoker_m_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let st = study(&ConvergenceArgs {
        meshes: ["channel_1.msh", "channel_0.5.msh", "channel_0.25.msh"]
            .iter()
            .map(|m| root().join("meshes").join(m))
            .collect(),
        ..args(&out)
    })
    .unwrap();
    let labels: Vec<&str> = st.meshes.iter().map(|m| m.label.as_str()).collect();
    assert_eq!(labels, ["channel_0.25", "channel_0.5", "channel_1"]);
    let h: Vec<f64> = st.meshes.iter().map(|m| m.h).collect();
    println!("h = {h:.5?}, ratios {:.4} {:.4}", h[1] / h[0], h[2] / h[1]);
    let s = bore_speed();
    for (key, exact) in [("runout", 50.0 + s * T), ("gauge_x60_arrival", 10.0 / s)] {
        let a = &st.quantity(key).unwrap().analysis;
        let f = scalar(&st, key);
        let e: Vec<f64> = f.iter().map(|v| (v - exact).abs()).collect();
        println!(
            "{key}: values {f:.6?}, exact {exact:.6}, exact-error orders {:.3} {:.3}; observed order {:?}, extrapolate {:?}, GCI_fine {:?}",
            (e[2] / e[1]).ln() / (h[2] / h[1]).ln(),
            (e[1] / e[0]).ln() / (h[1] / h[0]).ln(),
            a.order,
            a.extrapolate,
            a.gci_fine
        );
        let gci = a.gci_fine.unwrap_or_else(|| panic!("{key}: {}", a.note));
        assert!(
            (f[0] - exact).abs() <= gci,
            "{key}: exact {exact} outside the GCI band {} ± {gci}",
            f[0]
        );
    }
    final_depth_orders(&st);
    std::fs::remove_dir_all(&out).unwrap();
}
