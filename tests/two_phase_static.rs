//! Exactly preserved states of the two-phase solver (issue 5 (a)–(d)), each over 1000 steps:
//! all velocities ≤ 1e-10 m/s and every thickness unchanged to round-off
//! (max |Δ| ≤ 1e-12 × (1 + max thickness)), solid and fluid volume to 1e-12 relative.
//!
//! (a) lake at rest with both layers (a mixture lake under a fluid lake) with wet and dry
//!     cells, on an analytic bumpy bed and on the Colima 5 m DEM;
//! (b) flat interface b + h_m and flat free surface with φ constant over a bumpy bed;
//! (c) fluid at rest above a conical granular pile held by Coulomb friction (pile slope 0.1,
//!     tan δ = 0.6), with the pile's margins dry of mixture;
//! (d) a dry pile (ρ_f = 0) on a slope below its friction angle: bed slope 0.2 and, separately,
//!     a tilted reference plane (tan θ = 0.3), tan δ = 0.6.
mod common;
use lahar::mesh::{Mesh, MeshSource};
use lahar::solver::two_phase::*;

fn square(n: usize, size: f64, origin: [f64; 2]) -> Mesh {
    Mesh::build(&MeshSource::rectangle(
        origin[0], origin[1], size, size, n, n, 0.25,
    ))
    .unwrap()
    .0
}

struct Case<'m> {
    s: TwoPhaseSolver<'m>,
}

fn check(mut case: Case, label: &str) {
    let s = &mut case.s;
    let st0 = s.state.clone();
    let (sv0, fv0) = (s.solid_volume(), s.fluid_volume());
    let scale = 1.0
        + (0..st0.len())
            .map(|i| st0.sol[i] + st0.mw[i] + st0.hf[i])
            .fold(0.0, f64::max);
    for _ in 0..1000 {
        s.step(1.0).unwrap_or_else(|e| panic!("{label}: {e}"));
    }
    let mut dthick = 0.0f64;
    let mut vmax = 0.0f64;
    for i in 0..st0.len() {
        for (a, b) in [
            (s.state.sol[i], st0.sol[i]),
            (s.state.mw[i], st0.mw[i]),
            (s.state.hf[i], st0.hf[i]),
        ] {
            dthick = dthick.max((a - b).abs());
        }
    }
    for w in s.velocities() {
        for v in w {
            vmax = vmax.max(v[0].abs()).max(v[1].abs());
        }
    }
    let ds = if sv0 > 0.0 {
        (s.solid_volume() - sv0).abs() / sv0
    } else {
        0.0
    };
    let df = if fv0 > 0.0 {
        (s.fluid_volume() - fv0).abs() / fv0
    } else {
        0.0
    };
    println!(
        "{label}: {} cells, t = {:.3} s after 1000 steps, max|Δthickness| = {dthick:.2e} m, max|velocity| = {vmax:.2e} m/s, solid/fluid volume drift {ds:.1e}/{df:.1e}",
        st0.len(),
        s.time
    );
    assert!(vmax <= 1e-10, "{label}: velocity {vmax:e}");
    assert!(
        dthick <= 1e-12 * scale,
        "{label}: thickness change {dthick:e}"
    );
    assert!(
        ds <= 1e-12 && df <= 1e-12,
        "{label}: volume drift {ds:e} {df:e}"
    );
}

fn params(member: Member) -> TwoPhaseParams {
    TwoPhaseParams {
        member,
        dilatancy: Dilatancy::A,
        viscous_friction: true,
        k_i: FluidFriction::Quadratic(0.01),
        ..Default::default()
    }
}

/// Mixture lake up to z1 under a fluid lake up to z2 (z1 < z2), φ = 0.55.
fn two_lakes<'m>(m: &'m Mesh, bed: Vec<f64>, z1: f64, z2: f64, member: Member) -> Case<'m> {
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    let mut wet = [0usize; 3];
    for c in 0..n {
        let hm = (z1 - bed[c]).max(0.0);
        let hf = (z2 - bed[c].max(z1)).max(0.0);
        st.set(c, 0.55, hm, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
        wet[0] += (hm > 0.0) as usize;
        wet[1] += (hf > 0.0) as usize;
        wet[2] += (hm + hf == 0.0) as usize;
    }
    println!(
        "cells with mixture {}, with top fluid {}, dry {}",
        wet[0], wet[1], wet[2]
    );
    assert!(wet[0] > 0 && wet[2] > 0 && wet[1] > wet[0]);
    let statics = TwoPhaseStatics::uniform(m, bed, 0.4);
    let s =
        TwoPhaseSolver::new(m, statics, params(member), TwoPhaseOptions::default(), st).unwrap();
    Case { s }
}

fn bumpy(m: &Mesh) -> Vec<f64> {
    (0..m.n_cells())
        .map(|c| {
            let [x, y] = m.centroid_world(c);
            0.5 * (0.3 * x).sin() * (0.2 * y).cos() + 0.05 * x
        })
        .collect()
}

#[test]
fn a_lake_at_rest_both_layers_bumpy_bed() {
    let m = square(30, 30.0, [0.0, 0.0]);
    for member in [
        Member::ThreeVelocity,
        Member::TwoVelocity,
        Member::SubmarineAvalanche,
    ] {
        let bed = bumpy(&m);
        check(
            two_lakes(&m, bed, 0.4, 1.2, member),
            &format!("(a) bumpy bed, {}", member.name()),
        );
    }
}

#[test]
#[cfg_attr(not(shared_data), ignore = "needs ../shared/data (set LAHAR_DATA)")]
fn a_lake_at_rest_both_layers_colima_dem() {
    let path = lahar::data::shared_data("colima_dem/colimafinemini_5m_utm13n.tif");
    let r = lahar::raster::Raster::read(&path).unwrap();
    // a 600 m square of the 5 m tile, 40 × 40 quads (15 m)
    let m = square(40, 600.0, [643000.0, 2156000.0]);
    let bed: Vec<f64> = (0..m.n_cells())
        .map(|c| m.cell_nodes(c))
        .map(|t| {
            let w = t.map(|p| m.to_world(p));
            r.triangle_average(w).unwrap()
        })
        .collect();
    let mut sorted = bed.clone();
    sorted.sort_by(f64::total_cmp);
    let q = |f: f64| sorted[(f * (sorted.len() - 1) as f64) as usize];
    let (z1, z2) = (q(0.25), q(0.6));
    println!(
        "Colima patch: bed {:.1}..{:.1} m, mixture level {z1:.1} m, fluid level {z2:.1} m",
        sorted[0],
        sorted[sorted.len() - 1]
    );
    check(
        two_lakes(&m, bed, z1, z2, Member::ThreeVelocity),
        "(a) Colima 5 m DEM",
    );
}

#[test]
fn b_flat_interface_and_surface_constant_phi() {
    let m = square(30, 30.0, [0.0, 0.0]);
    let bed: Vec<f64> = bumpy(&m).iter().map(|b| b * 0.2).collect();
    let lo = bed.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = bed.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert!(hi < 1.0);
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        st.set(c, 0.6, 1.0 - bed[c], 0.7, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    println!("(b) bed {lo:.3}..{hi:.3} m, interface at 1 m, surface at 1.7 m");
    // no Coulomb friction: the balance must come from the scheme alone
    let p = TwoPhaseParams {
        coulomb: false,
        ..params(Member::ThreeVelocity)
    };
    let statics = TwoPhaseStatics::uniform(&m, bed, 0.0);
    let s = TwoPhaseSolver::new(&m, statics, p, TwoPhaseOptions::default(), st).unwrap();
    check(Case { s }, "(b) flat interface, constant φ, frictionless");
}

/// A cone h_m = max(0, 1 − 0.1 r) centred in the square, on `bed`.
fn cone(m: &Mesh, c: usize, centre: [f64; 2]) -> f64 {
    let [x, y] = m.centroid_world(c);
    let r = ((x - centre[0]).powi(2) + (y - centre[1]).powi(2)).sqrt();
    (1.0 - 0.1 * r).max(0.0)
}

#[test]
fn c_fluid_at_rest_above_a_pile_held_by_friction() {
    let m = square(30, 30.0, [0.0, 0.0]);
    let n = m.n_cells();
    let bed = vec![0.0; n];
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let hm = cone(&m, c, [15.0, 15.0]);
        st.set(c, 0.58, hm, 2.0 - hm, [0.0; 2], [0.0; 2], [0.0; 2]);
    }
    let statics = TwoPhaseStatics::uniform(&m, bed, 0.6);
    for member in [
        Member::ThreeVelocity,
        Member::TwoVelocity,
        Member::SubmarineAvalanche,
        Member::TwoLayer,
    ] {
        let mut st = st.clone();
        if member == Member::TwoLayer {
            for c in 0..n {
                let hm = st.sol[c] + st.mw[c];
                st.set(c, 1.0, hm, st.hf[c], [0.0; 2], [0.0; 2], [0.0; 2]);
            }
        }
        let s = TwoPhaseSolver::new(
            &m,
            statics.clone(),
            params(member),
            TwoPhaseOptions::default(),
            st,
        )
        .unwrap();
        check(
            Case { s },
            &format!("(c) fluid over a held pile, {}", member.name()),
        );
    }
}

#[test]
fn d_dry_pile_on_a_slope_below_friction_angle() {
    let m = square(30, 30.0, [0.0, 0.0]);
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        st.set(
            c,
            0.6,
            cone(&m, c, [15.0, 15.0]),
            0.0,
            [0.0; 2],
            [0.0; 2],
            [0.0; 2],
        );
    }
    // inclined bed b = −0.2 x
    let bed: Vec<f64> = (0..n).map(|c| -0.2 * m.centroid_world(c)[0]).collect();
    let statics = TwoPhaseStatics::uniform(&m, bed, 0.6);
    let s = TwoPhaseSolver::new(
        &m,
        statics,
        params(Member::DryGranular),
        TwoPhaseOptions::default(),
        st.clone(),
    )
    .unwrap();
    check(Case { s }, "(d) dry pile, bed slope 0.2");
    // flat bed on a reference plane tilted by atan 0.3
    let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.6);
    let p = TwoPhaseParams {
        slope_angle: 0.3f64.atan(),
        ..params(Member::DryGranular)
    };
    let s = TwoPhaseSolver::new(&m, statics, p, TwoPhaseOptions::default(), st).unwrap();
    check(Case { s }, "(d) dry pile, reference plane tan θ = 0.3");
}

/// Control: the same dry pile on a reference plane steeper than its friction angle
/// (tan θ = 0.8 > tan δ = 0.6) must slide, so the tests above can fail.
#[test]
fn d_control_pile_above_friction_angle_slides() {
    let m = square(30, 30.0, [0.0, 0.0]);
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        st.set(
            c,
            0.6,
            cone(&m, c, [15.0, 15.0]),
            0.0,
            [0.0; 2],
            [0.0; 2],
            [0.0; 2],
        );
    }
    let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.6);
    let p = TwoPhaseParams {
        slope_angle: -(0.8f64.atan()),
        ..params(Member::DryGranular)
    };
    let mut s = TwoPhaseSolver::new(&m, statics, p, TwoPhaseOptions::default(), st).unwrap();
    for _ in 0..50 {
        s.step(1.0).unwrap();
    }
    let vmax = s.velocities().iter().map(|w| w[0][0]).fold(0.0, f64::max);
    // expected acceleration g cosθ (tanθ − tanδ) ≈ 1.53 m/s² for the bulk
    let expect = 9.81 * (0.8f64.atan()).cos() * (0.8 - 0.6) * s.time;
    println!(
        "control: after {:.3} s max downslope v = {vmax:.3} m/s (bulk estimate {expect:.3} m/s)",
        s.time
    );
    assert!(vmax > 0.5 * expect);
}
