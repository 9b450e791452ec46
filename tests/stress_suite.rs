//! The adversarial scene suite (src/stress.rs) for every shipped option of the
//! shallow-water member. Rules checked:
//! * every scene × option either runs to the end with depth ≥ 0, finite values and the volume
//!   balance closed to 1e-12, or stops with a message — never a panic or a NaN;
//! * with the default options every reference (rest, exact Riemann, mean acceleration) is met
//!   within its stated tolerance, except the scenes in `DEFAULT_FAILS`, where the test checks
//!   that the default really fails and that the named option survives (so the list stays true);
//! * CFL 1 and 1.8 run, CFL 2.1 is refused;
//! * local time stepping (`hll o1 lts4`) has the outcome of the global first-order step on
//!   every scene, its reference error at most 10 % larger; MUSCL–Hancock with local time
//!   stepping (`hll o2 hancock lts4`) has the outcome of the default global second order.
use lahar::stress::*;

/// Scenes where the default (HLL, order 2, Venkatakrishnan) misses the reference tolerance,
/// with an option that meets it. Reported by `lahar stress` and in docs/stress.md.
const DEFAULT_FAILS: &[(&str, &str)] = &[("sheet-incline-1cm", "hll o2 BJ")];

#[test]
fn stress_suite_every_option() {
    let colima = lahar::data::shared_data_dir().join("colima_dem/colimafinemini_5m_utm13n.tif");
    let dem = if colima.exists() {
        Some(lahar::raster::Raster::read(&colima).unwrap())
    } else {
        eprintln!(
            "SKIPPED: the Colima scene (shared data not found at {})",
            colima.display()
        );
        None
    };
    let scenes = shallow_water_scenes(dem.as_ref());
    let default = SchemeChoice::default_options();
    let mut records = Vec::new();
    for sc in &scenes {
        for opt in SchemeChoice::all() {
            let r = run_scene(sc, opt, true);
            match &r.stopped {
                None => {
                    assert!(r.finite, "{} {}: non-finite values", r.scene, r.option);
                    assert!(
                        r.min_depth >= 0.0,
                        "{} {}: negative depth {}",
                        r.scene,
                        r.option,
                        r.min_depth
                    );
                    assert!(
                        r.mass_error.abs() < 1e-12,
                        "{} {}: volume error {}",
                        r.scene,
                        r.option,
                        r.mass_error
                    );
                }
                Some(msg) => assert!(!msg.is_empty()),
            }
            if opt == default {
                let known = DEFAULT_FAILS.iter().find(|(s, _)| *s == sc.name);
                match known {
                    None => assert!(
                        r.survived(),
                        "{} with the default options: {:?}",
                        sc.name,
                        r
                    ),
                    Some((_, other)) => {
                        assert!(
                            !r.within_tolerance,
                            "{}: the default now meets the tolerance; update DEFAULT_FAILS",
                            sc.name
                        );
                        let alt = SchemeChoice::all()
                            .into_iter()
                            .find(|o| o.label() == *other)
                            .unwrap();
                        assert!(
                            run_scene(sc, alt, true).survived(),
                            "{}: {other} no longer survives",
                            sc.name
                        );
                    }
                }
            }
            records.push(r);
        }
    }
    println!("{}", table(&records));
    // local time stepping keeps the global first-order step's outcome on every scene, with
    // a reference error at most 10 % larger
    for sc in &scenes {
        let find = |label: &str| {
            records
                .iter()
                .find(|r| r.scene == sc.name && r.option == label)
                .unwrap()
        };
        let (g, l) = (find("hll o1"), find("hll o1 lts4"));
        assert_eq!(
            (g.survived(), g.within_tolerance, g.stopped.is_some()),
            (l.survived(), l.within_tolerance, l.stopped.is_some()),
            "{}: LTS {l:?} against the global step {g:?}",
            sc.name
        );
        // second order: MUSCL–Hancock with local time stepping keeps the outcome of the
        // default global second-order step
        let (g2, l2) = (find("hll o2 VK"), find("hll o2 hancock lts4"));
        assert_eq!(
            (g2.survived(), g2.within_tolerance, g2.stopped.is_some()),
            (l2.survived(), l2.within_tolerance, l2.stopped.is_some()),
            "{}: Hancock LTS {l2:?} against the global step {g2:?}",
            sc.name
        );
        if g.reference_error.is_finite() {
            assert!(
                l.reference_error <= 1.1 * g.reference_error,
                "{}: LTS reference error {} against {}",
                sc.name,
                l.reference_error,
                g.reference_error
            );
        }
    }
    // time-step edges
    let sliver = scenes.iter().find(|s| s.name == "slivers").unwrap();
    let mut o = default;
    o.cfl = 1.0;
    assert!(run_scene(sliver, o, true).survived());
    o.cfl = 1.8;
    assert!(run_scene(sliver, o, true).survived());
    o.cfl = 2.1;
    let r = run_scene(sliver, o, true);
    assert!(
        r.stopped.as_deref().unwrap_or("").contains("refused"),
        "{r:?}"
    );
}

/// cfl 1.8 (above the positivity bound 1, below the stability bound 2: positivity rests on
/// the step rejection) gives every scene × option the same outcome as the default cfl 0.9:
/// the same scenes survive, depth ≥ 0, finite, volume closed to 1e-12.
#[test]
fn stress_suite_at_cfl_1_8_matches_the_default_cfl() {
    let colima = lahar::data::shared_data_dir().join("colima_dem/colimafinemini_5m_utm13n.tif");
    let dem = if colima.exists() {
        Some(lahar::raster::Raster::read(&colima).unwrap())
    } else {
        eprintln!(
            "SKIPPED: the Colima scene (shared data not found at {})",
            colima.display()
        );
        None
    };
    let scenes = shallow_water_scenes(dem.as_ref());
    let mut rejected = 0;
    for sc in &scenes {
        for opt in SchemeChoice::all() {
            let base = run_scene(sc, opt, true);
            let mut fast = opt;
            fast.cfl = 1.8;
            let r = run_scene(sc, fast, true);
            assert!(
                r.stopped.is_none(),
                "{} {} cfl 1.8: {:?}",
                sc.name,
                opt.label(),
                r.stopped
            );
            assert!(
                r.finite && r.min_depth >= 0.0,
                "{} {} cfl 1.8: {r:?}",
                sc.name,
                opt.label()
            );
            assert!(
                r.mass_error.abs() < 1e-12,
                "{} {} cfl 1.8: volume error {}",
                sc.name,
                opt.label(),
                r.mass_error
            );
            assert_eq!(
                r.survived(),
                base.survived(),
                "{} {}: cfl 1.8 {r:?} against cfl 0.9 {base:?}",
                sc.name,
                opt.label()
            );
            rejected += r.rejected;
        }
    }
    println!("cfl 1.8: {rejected} rejected steps over the suite");
}

/// Every entry of DEFAULT_FAILS is said by the advisor (`lahar::advise::numerics_advice`) from
/// the scene's own thickness, bed slope and cell size, naming the surviving option; and the
/// advisor is silent for the other incline scene where the default survives.
#[test]
fn default_fails_are_advised() {
    use lahar::advise::{numerics_advice, NumericsScene};
    use lahar::solver::two_phase::Member;
    let scenes = shallow_water_scenes(None);
    let default = lahar::solver::SchemeOptions::default();
    let advice_for = |name: &str| {
        let sc = scenes.iter().find(|s| s.name == name).unwrap();
        let m = &sc.mesh;
        let thickness = sc.state.h.iter().cloned().fold(0.0, f64::max);
        let mut slope = 0.0f64;
        for e in 0..m.n_interior {
            let [a, b] = m.edge_cells[e];
            let (a, b) = (a as usize, b as usize);
            let (ca, cb) = (m.cell_centroid[a], m.cell_centroid[b]);
            slope = slope.max((sc.bed[a] - sc.bed[b]).abs() / (ca[0] - cb[0]).hypot(ca[1] - cb[1]));
        }
        let cell_size = (2.0 * m.total_area() / m.n_cells() as f64).sqrt();
        numerics_advice(&NumericsScene {
            thickness,
            bed_slope: slope,
            cell_size,
            member: Member::ShallowWater,
            order: default.order,
            limiter: default.limiter,
            reference_plane: false,
        })
    };
    for (scene, survivor) in DEFAULT_FAILS {
        let a = advice_for(scene);
        println!("{scene}: {a:?}");
        let key = if survivor.ends_with("BJ") {
            "barth-jespersen"
        } else {
            survivor
        };
        assert!(a.iter().any(|m| m.contains(key)), "{scene}: {a:?}");
    }
    let a = advice_for("sheet-incline-1m");
    assert!(a.is_empty(), "{a:?}");
}
