//! Manning friction and the inflow/stage boundary conditions.
//!
//! * Decay of a uniform flow under implicit Manning friction on a flat bed, far from the walls
//!   (no wave from the walls reaches 400 m < x < 600 m by t = 10 s): exact
//!   `u(t) = u0 / (1 + g n² u0 t / h^{4/3})`. The implicit step
//!   `u ← u / (1 + dt g n² |u| / h^{4/3})` is exact for this Riccati equation at any dt
//!   (1/u grows by exactly dt g n²/h^{4/3}), so the error must be at round-off (1e-12) for
//!   every dt; with a huge n the flow stops but never reverses.
//! * Normal depth: steady uniform flow down an inclined channel (slope S, discharge q, Manning n)
//!   reaches `h_n = (q n / √S)^{3/5}` within 1 % away from the ends.
//! * Inflow hydrograph from a CSV file into a closed basin: the volume booked through the
//!   boundary matches ∫Q dt of the hydrograph within 1 %, and the volume balance closes to 1e-12.
mod common;
use common::*;
use lahar::boundary::{BoundaryCondition, TimeSeries};
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::{Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState};

const G: f64 = 9.81;

fn decay_error(max_dt: f64, n_manning: f64) -> (f64, f64) {
    let (m, _) = Mesh::build(&MeshSource::rectangle(0.0, 0.0, 1000.0, 10.0, 200, 2, 0.2)).unwrap();
    let nc = m.n_cells();
    let (h0, u0, t_end) = (1.0, 1.0, 10.0);
    let mut st = SwState::zeros(nc);
    for c in 0..nc {
        st.h[c] = h0;
        st.hu[c] = h0 * u0;
    }
    let opts = SchemeOptions {
        order: Order::Second,
        ..Default::default()
    };
    let mut s = ShallowWaterSolver::new(
        &m,
        StaticFields {
            bed: vec![0.0; nc],
            friction: Friction::Manning(vec![n_manning; nc]),
        },
        walls(&m),
        opts,
        st,
    );
    while s.time < t_end {
        let dt = (t_end - s.time).min(max_dt);
        s.step(dt).unwrap();
    }
    let exact = u0 / (1.0 + G * n_manning * n_manning * u0 * t_end / h0.powf(4.0 / 3.0));
    let mut worst: f64 = 0.0;
    let mut umin = f64::INFINITY;
    for c in 0..nc {
        let x = m.centroid_world(c)[0];
        let u = s.state.velocity(c, 1e-6)[0];
        if (400.0..600.0).contains(&x) {
            umin = umin.min(u);
            worst = worst.max((u - exact).abs() / exact);
        }
    }
    (worst, umin)
}

#[test]
fn manning_decay_of_uniform_flow() {
    let (e1, _) = decay_error(f64::INFINITY, 0.03);
    let (e2, _) = decay_error(0.02, 0.03);
    let (e3, _) = decay_error(0.01, 0.03);
    println!("Manning decay, n = 0.03, t = 10 s: relative error {e1:.3e} (CFL dt), {e2:.3e} (dt ≤ 0.02), {e3:.3e} (dt ≤ 0.01)");
    for e in [e1, e2, e3] {
        assert!(e < 1e-12, "{e}");
    }
    let (_, umin) = decay_error(f64::INFINITY, 50.0);
    println!("n = 50: smallest velocity in 400 m < x < 600 m {umin:e} (must stay ≥ 0)");
    assert!(umin >= 0.0);
}

#[test]
fn normal_depth_on_an_incline() {
    let (slope, q, n_manning) = (0.001, 1.0, 0.03);
    let h_n = (q * n_manning / f64::sqrt(slope)).powf(0.6);
    let m = shipped_mesh("channel_1.msh"); // [0, 100] × [0, 4], tags west/east/walls
    let nc = m.n_cells();
    let bed: Vec<f64> = (0..nc).map(|c| -slope * m.centroid_world(c)[0]).collect();
    let mut st = SwState::zeros(nc);
    for c in 0..nc {
        st.h[c] = h_n;
        st.hu[c] = q;
    }
    let width = 4.0;
    let bcs: Vec<BoundaryCondition> = m
        .boundary_tags
        .iter()
        .map(|t| match t.as_str() {
            "west" => BoundaryCondition::Inflow(TimeSeries::constant(q * width)),
            "east" => BoundaryCondition::Stage(TimeSeries::constant(-slope * 100.0 + h_n)),
            _ => BoundaryCondition::Wall,
        })
        .collect();
    let mut st2 = st.clone();
    for c in 0..nc {
        st2.h[c] = 0.8 * h_n; // start away from the answer
        st2.hu[c] = 0.5 * q;
    }
    let opts = SchemeOptions::default();
    let mut s = ShallowWaterSolver::new(
        &m,
        StaticFields {
            bed,
            friction: Friction::Manning(vec![n_manning; nc]),
        },
        bcs,
        opts,
        st2,
    );
    run_to(&mut s, 600.0);
    let mut worst: f64 = 0.0;
    for c in 0..nc {
        let x = m.centroid_world(c)[0];
        if (20.0..80.0).contains(&x) {
            worst = worst.max((s.state.h[c] - h_n).abs() / h_n);
        }
    }
    println!("normal depth h_n = {h_n:.5} m: largest relative deviation in 20 m < x < 80 m after 600 s: {worst:.3e}");
    assert!(worst < 0.01);
}

#[test]
fn inflow_hydrograph_from_csv() {
    let dir = std::env::temp_dir().join(format!("lahar_hydro_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("q.csv");
    std::fs::write(&csv, "time,discharge\n0,0\n10,2\n20,0\n").unwrap();
    let series = TimeSeries::read_csv(&csv).unwrap();
    let m = shipped_mesh("channel_1.msh");
    let nc = m.n_cells();
    let mut st = SwState::zeros(nc);
    for c in 0..nc {
        st.h[c] = 0.5;
    }
    let bcs: Vec<BoundaryCondition> = m
        .boundary_tags
        .iter()
        .map(|t| {
            if t == "west" {
                BoundaryCondition::Inflow(series.clone())
            } else {
                BoundaryCondition::Wall
            }
        })
        .collect();
    let mut s = solver(&m, vec![0.0; nc], st, Order::Second, bcs);
    let v0 = s.volume();
    run_to(&mut s, 30.0);
    let booked: f64 = s.boundary_inflow.iter().sum();
    let bal = (s.volume() - v0 - booked - s.clipped_volume).abs() / v0;
    println!("hydrograph ∫Q dt = 20 m³, booked through `west` {booked:.6} m³, balance {bal:.1e}");
    assert!((booked - 20.0).abs() < 0.2, "booked {booked}");
    assert!(bal < 1e-12);
    let _ = std::fs::remove_dir_all(&dir);
}
