//! The two-phase members run from scene files (`[model] kind`, `[material]`, releases),
//! end to end through the run driver:
//!
//! * the scene path reproduces a solver composed directly from the same parameters, bit for
//!   bit (the scene keys reach the solver as documented);
//! * the mass of each phase is conserved to 1e-12 in the log and the NetCDF balance series;
//!   0 ≤ φ ≤ 1, thicknesses ≥ 0, values finite in every output record;
//! * a granular dam break with Coulomb friction stops, the kinetic-energy criterion ends the
//!   run, the summary file holds the released volumes and a deposit that holds them;
//! * a run stopped by a stop request and resumed gives the uninterrupted result bit for bit;
//! * `kind = "auto"` picks the member the advisor names, and the log says why;
//! * bad two-phase input is refused with a message that names the key or the release.

use std::path::{Path, PathBuf};

use lahar::guard::StopFlag;
use lahar::run::{run_scene, RunOptions};

fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lahar_tpscene_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn channel() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("meshes/channel_1.msh")
}

/// A granular column released at the west end of the 100 m × 4 m channel (1 m cells).
fn granular_scene(dir: &Path, kind: &str, extra_model: &str, extra: &str) -> PathBuf {
    let text = format!(
        r#"name = "g"
[mesh]
file = "{mesh}"
[topography]
elevation = 0.0
[model]
kind = "{kind}"
{extra_model}
[material]
rho_s = 2500.0
rho_f = 1000.0
tan_delta = 0.3
[initial]
releases = [ {{ name = "column", points = [[0, 0], [20, 0], [20, 4], [0, 4]], volume = 160.0, phi = 0.6 }} ]
[boundary]
west = "wall"
east = "wall"
walls = "wall"
[time]
end = 60.0
stop_kinetic_fraction = 0.001
[output]
dir = "out"
interval = 5.0
deposit_threshold = 0.01
{extra}
"#,
        mesh = channel().display()
    );
    let p = dir.join("g.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn quiet() -> RunOptions {
    RunOptions {
        quiet: true,
        ..Default::default()
    }
}

fn read_nc(path: &Path) -> netcdf::File {
    netcdf::open(path).unwrap()
}

fn values(f: &netcdf::File, name: &str) -> Vec<f64> {
    f.variable(name)
        .unwrap_or_else(|| panic!("variable {name} missing"))
        .get_values::<f64, _>(..)
        .unwrap()
}

#[test]
fn granular_release_stops_conserves_mass_and_writes_its_summary() {
    let dir = tmpdir("stop");
    let scene = granular_scene(&dir, "dry-granular", "", "");
    let s = run_scene(&scene, &quiet()).unwrap();
    assert!(s.flow_stopped, "the flow did not stop before t = 60 s");
    assert!(s.time < 60.0, "{}", s.time);
    assert!(
        s.mass_error.abs() < 1e-12,
        "balance error {:e}",
        s.mass_error
    );
    let out = dir.join("out");
    let log = std::fs::read_to_string(out.join("g.log")).unwrap();
    assert!(log.contains("model: dry-granular"), "{log}");
    assert!(log.contains("the flow has stopped"), "{log}");
    assert!(log.contains("cost per cell-update"), "{log}");
    // every record: bounds and finiteness; the balance series
    let nc = read_nc(&out.join("g.nc"));
    let nrec = values(&nc, "time").len();
    assert!(nrec >= 2, "{nrec}");
    for name in ["h_m", "h_f", "depth"] {
        let v = values(&nc, name);
        assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "{name}");
    }
    let phi = values(&nc, "phi");
    assert!(
        phi.iter().all(|x| (0.0..=1.0).contains(x)),
        "φ out of [0, 1]"
    );
    for name in [
        "v_x",
        "u_x",
        "uf_x",
        "p_e_b",
        "p_s_b",
        "tan_delta_eff",
        "V_f",
        "exchange_limited",
        "hyperbolicity_lost",
    ] {
        assert!(values(&nc, name).iter().all(|x| x.is_finite()), "{name}");
    }
    // dry granular: the solid is the one conserved phase (the pores hold air)
    assert!(nc.variable("balance_error_fluid").is_none());
    for ph in ["solid"] {
        let e = values(&nc, &format!("balance_error_{ph}"));
        let worst = e.iter().fold(0.0f64, |a, b| a.max(b.abs()));
        assert!(worst < 1e-12, "{ph}: worst balance error {worst:e}");
    }
    // the summary: released volumes exact, the deposit holds (nearly) all of it
    let text = std::fs::read_to_string(out.join("g_summary.toml")).unwrap();
    let t: toml::Table = toml::from_str(&text).unwrap();
    let num = |k: &str| t[k].as_float().unwrap_or_else(|| panic!("{k}"));
    let released = 0.6 * 160.0; // φ × the release volume
    assert!((num("released_solid_volume") / released - 1.0).abs() < 1e-12);
    // dry granular: the pores hold air (ρ_f = 0), their volume is still booked
    assert!((num("released_pore_fluid_volume") / (0.4 * 160.0) - 1.0).abs() < 1e-12);
    assert!(t["flow_stopped"].as_bool().unwrap());
    let dep = num("deposit_solid_volume");
    assert!(
        dep <= released * (1.0 + 1e-12) && dep > 0.99 * released,
        "deposit solid {dep} of {released} m³"
    );
    // the column collapses beyond its 20 m: the front travels, the runout is longer
    assert!(num("runout_length") > 21.0, "{}", num("runout_length"));
    assert!(num("max_speed") > 0.5, "{}", num("max_speed"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scene_reaches_the_solver_as_documented() {
    use lahar::closures::{ClosureParams, PermeabilityLaw};
    use lahar::gmsh::load_mesh;
    use lahar::solver::two_phase::{
        Dilatancy, FluidFriction, Member, PorePressure, TwoPhaseOptions, TwoPhaseParams,
        TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics,
    };
    let dir = tmpdir("direct");
    let scene = granular_scene(
        &dir,
        "three-velocity",
        "dilatancy = \"A\"\nk_i = 2.0\nk_b = { quadratic = 0.01 }",
        "",
    );
    // a fixed end time: no stop criterion (it would stop the two runs at the same step anyway)
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("end = 60.0", "end = 4.0")
        .replace("stop_kinetic_fraction = 0.001\n", "");
    std::fs::write(&scene, text).unwrap();
    let opts = RunOptions {
        quiet: true,
        ..Default::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let s = pool.install(|| run_scene(&scene, &opts)).unwrap();
    // the same, composed by hand
    let (mesh, _) = load_mesh(&channel()).unwrap();
    let n = mesh.n_cells();
    let closures = ClosureParams {
        rho_s: 2500.0,
        rho_f: 1000.0,
        eta_f: 1e-3,
        permeability: PermeabilityLaw::KozenyCarman {
            grain_diameter: 1e-3,
        },
        phi_c_stat: 0.582,
        dilatancy_k: 4.09,
        k1: 90.5,
        k2: 25.0,
        tan_delta: 0.3,
        shear_rate_factor: 3.0,
    };
    let params = TwoPhaseParams {
        member: Member::ThreeVelocity,
        closures,
        dilatancy: Dilatancy::A,
        pore_pressure: PorePressure::CaseI,
        coulomb: true,
        viscous_friction: false,
        k_i: FluidFriction::Constant(2.0),
        k_b: FluidFriction::Quadratic(0.01),
        slope_angle: 0.0,
        g: 9.81,
        min_critical_fraction: 0.4,
    };
    let mut state = TwoPhaseState::zeros(n);
    let inside = |c: usize| mesh.centroid_world(c)[0] < 20.0;
    let area: f64 = (0..n)
        .filter(|&c| inside(c))
        .map(|c| mesh.cell_area[c])
        .sum();
    for c in (0..n).filter(|&c| inside(c)) {
        state.set(c, 0.6, 160.0 / area, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let statics = TwoPhaseStatics::uniform(&mesh, vec![0.0; n], 0.3);
    let mut solver = TwoPhaseSolver::new(
        &mesh,
        statics,
        params,
        TwoPhaseOptions {
            cfl: 0.9,
            dry_depth: 1e-6,
            parallel: false,
        },
        state,
    )
    .unwrap();
    // the driver steps to each 5 s snapshot time; end = 4 s: one stretch to 4 s
    while solver.time < 4.0 - 1e-12 {
        solver.step(4.0 - solver.time).unwrap();
    }
    assert_eq!(solver.steps, s.steps, "step counts differ");
    let direct: Vec<f64> = (0..n)
        .map(|c| solver.state.h_m(c) + solver.state.hf[c])
        .collect();
    let worst = direct
        .iter()
        .zip(&s.final_depth)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert_eq!(
        worst, 0.0,
        "scene run and direct solver differ by {worst:e} m"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stopped_and_resumed_two_phase_run_is_bitwise_the_uninterrupted_one() {
    let dir = tmpdir("resume");
    let extra = "[checkpoint]\nwall_minutes = 0\n";
    let scene = granular_scene(&dir, "two-velocity", "dilatancy = \"A\"", extra);
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace("end = 60.0", "end = 6.0")
        .replace("stop_kinetic_fraction = 0.001\n", "");
    std::fs::write(&scene, text).unwrap();
    let whole = run_scene(&scene, &quiet()).unwrap();
    let whole_nc = values(&read_nc(&dir.join("out/g.nc")), "h_m");
    // stop at once (the flag is already raised: one step, a checkpoint, exit), then resume
    let flag = StopFlag::new();
    flag.request(15);
    let stopped = run_scene(
        &scene,
        &RunOptions {
            quiet: true,
            stop: Some(flag),
            ..Default::default()
        },
    );
    assert!(stopped.is_err(), "the stop request was ignored");
    let resumed = run_scene(
        &scene,
        &RunOptions {
            quiet: true,
            resume: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(resumed.steps, whole.steps);
    assert_eq!(
        resumed.final_depth, whole.final_depth,
        "final state differs"
    );
    let resumed_nc = values(&read_nc(&dir.join("out/g.nc")), "h_m");
    assert_eq!(resumed_nc, whole_nc, "NetCDF records differ");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn auto_picks_the_advisors_member_and_says_why() {
    let dir = tmpdir("auto");
    // strong drag (fine permeability), no dilatancy: β → ∞, the submarine avalanche
    let scene = granular_scene(&dir, "auto", "", "");
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace(
            "tan_delta = 0.3",
            "tan_delta = 0.3\npermeability = { law = \"constant\", kappa = 1e-13 }",
        )
        .replace("end = 60.0", "end = 1.0");
    std::fs::write(&scene, text).unwrap();
    run_scene(&scene, &quiet()).unwrap();
    let log = std::fs::read_to_string(dir.join("out/g.log")).unwrap();
    assert!(
        log.contains("model: submarine-avalanche (chosen by the advisor"),
        "{log}"
    );
    let advice = lahar::run::advise_scene::advise_scene(&scene).unwrap();
    assert!(
        advice.contains("simplest valid member: submarine-avalanche"),
        "{advice}"
    );
    assert!(advice.contains("drag number"), "{advice}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_two_phase_input_is_refused_with_a_clear_message() {
    let dir = tmpdir("bad");
    let cases: [(&str, &str, &str); 5] = [
        (
            "points = [[0, 0], [20, 0], [20, 4], [0, 4]]",
            "points = [[500, 500], [520, 500], [520, 504], [500, 504]]",
            "releases[0] (column): no mesh cell",
        ),
        ("east = \"wall\"", "east = \"open\"", "walls only"),
        ("rho_f = 1000.0", "rho_f = 3000.0", "rho_f"),
        (
            "tan_delta = 0.3",
            "tan_delta = 0.3\nphi_c_stat = 1.5",
            "phi_c_stat",
        ),
        (
            "kind = \"three-velocity\"",
            "kind = \"three-velocity\"\ndilatancy = \"B\"",
            "critical_pressure",
        ),
    ];
    for (from, to, expect) in cases {
        let scene = granular_scene(&dir, "three-velocity", "", "");
        let text = std::fs::read_to_string(&scene)
            .unwrap()
            .replacen(from, to, 1);
        std::fs::write(&scene, text).unwrap();
        let e = format!("{:#}", run_scene(&scene, &quiet()).unwrap_err());
        assert!(e.contains(expect), "{to}: {e}");
        assert!(
            e.contains("g.toml"),
            "{to}: the message does not name the scene: {e}"
        );
        assert!(
            !dir.join("out/g.nc").exists(),
            "{to}: output written for bad input"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The top fluid on a bare bed with `[friction] manning` is the shallow-water member with
/// Manning friction: a Stoker dam break (1 m | 0.1 m, n = 0.03) run as `three-velocity` with no
/// mixture matches the first-order shallow-water scene to 1e-10 m after 6 s (same mesh, one
/// thread); without the friction key the two differ by more than 1e-3 m (the friction acts).
#[test]
fn top_fluid_manning_matches_the_shallow_water_member() {
    let dir = tmpdir("manning");
    let write = |kind: &str, friction: &str| {
        let text = format!(
            r#"name = "m"
[mesh]
file = "{mesh}"
[topography]
elevation = 0.0
[model]
kind = "{kind}"
[numerics]
order = 1
threads = 1
{friction}
[initial]
depth = {{ polygons = [ {{ points = [[0, -1], [50, -1], [50, 5], [0, 5]], value = 1.0 }} ], default = 0.1 }}
[boundary]
west = "wall"
east = "wall"
walls = "wall"
[time]
end = 6.0
[output]
dir = "out-{kind}"
interval = 6.0
vtk = false
"#,
            mesh = channel().display()
        );
        let p = dir.join(format!("{kind}.toml"));
        std::fs::write(&p, text).unwrap();
        p
    };
    let friction = "[friction]\nmanning = 0.03";
    let sw = run_scene(&write("shallow-water", friction), &quiet()).unwrap();
    let tp = run_scene(&write("three-velocity", friction), &quiet()).unwrap();
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let d = diff(&sw.final_depth, &tp.final_depth);
    assert!(d < 1e-10, "max |Δh| = {d:e} m");
    let free = run_scene(&write("two-velocity", ""), &quiet()).unwrap();
    let d_free = diff(&sw.final_depth, &free.final_depth);
    assert!(d_free > 1e-3, "friction has no effect: {d_free:e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Material parameters vary in space: a granular column (0–20 m) across a friction boundary
/// (`tan_delta` polygons: 2.0 for x < 10 m, 0.05 beyond) on a flat bed. After 3.5 s the
/// rarefaction (√(g h) ≈ 4.4 m/s back from the front at 20 m) has passed x ≈ 5 m: the
/// low-friction half slides (|v| > 0.1 m/s), the high-friction half between 6 and 9 m has
/// not moved at all (v = 0 exactly, set-valued Coulomb: its pressure gradient is far below
/// 2 g) — while with 0.05 everywhere that same stretch moves (|v| > 0.01 m/s).
#[test]
fn friction_varies_in_space() {
    let dir = tmpdir("field");
    let scene = granular_scene(&dir, "dry-granular", "", "");
    let text = std::fs::read_to_string(&scene)
        .unwrap()
        .replace(
            "tan_delta = 0.3",
            "tan_delta = { polygons = [ { points = [[-1, -1], [10, -1], [10, 5], [-1, 5]], value = 2.0 } ], default = 0.05 }",
        )
        .replace("end = 60.0", "end = 3.5")
        .replace("stop_kinetic_fraction = 0.001\n", "")
        .replace("interval = 5.0", "interval = 3.5");
    std::fs::write(&scene, &text).unwrap();
    let speeds = |scene: &Path| {
        run_scene(scene, &quiet()).unwrap();
        let nc = read_nc(&dir.join("out/g.nc"));
        let x = values(&nc, "mesh2d_face_x");
        let n = x.len();
        let vx = values(&nc, "v_x");
        let last = vx.len() / n - 1;
        let (mut held, mut sliding) = (0.0f64, 0.0f64);
        for c in 0..n {
            let v = vx[last * n + c].abs();
            if x[c] > 11.0 {
                sliding = sliding.max(v);
            } else if x[c] > 6.0 && x[c] < 9.0 {
                held = held.max(v);
            }
        }
        (held, sliding)
    };
    let (held, sliding) = speeds(&scene);
    assert_eq!(held, 0.0, "the high-friction part moves: {held:e} m/s");
    assert!(
        sliding > 0.1,
        "the low-friction part does not slide: {sliding} m/s"
    );
    let uniform = text.replace("value = 2.0 } ]", "value = 0.05 } ]");
    std::fs::write(&scene, uniform).unwrap();
    let (moved, _) = speeds(&scene);
    assert!(
        moved > 0.01,
        "control: the stretch 6–9 m does not move with tan δ = 0.05 everywhere: {moved}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
