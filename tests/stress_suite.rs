//! The adversarial scene suite (src/stress.rs) for every shipped option of the
//! shallow-water member. Rules checked:
//! * every scene × option either runs to the end with depth ≥ 0, finite values and the volume
//!   balance closed to 1e-12, or stops with a message — never a panic or a NaN;
//! * with the default options every reference (rest, exact Riemann, mean acceleration) is met
//!   within its stated tolerance, except the scenes in `DEFAULT_FAILS`, where the test checks
//!   that the default really fails and that the named option survives (so the list stays true);
//! * CFL 1 runs, CFL 1.1 is refused.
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
    // time-step edges
    let sliver = scenes.iter().find(|s| s.name == "slivers").unwrap();
    let mut o = default;
    o.cfl = 1.0;
    assert!(run_scene(sliver, o, true).survived());
    o.cfl = 1.1;
    let r = run_scene(sliver, o, true);
    assert!(
        r.stopped.as_deref().unwrap_or("").contains("refused"),
        "{r:?}"
    );
}
