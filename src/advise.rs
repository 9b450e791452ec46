//! `lahar advise`: the dimensionless numbers of a scene and the simplest member of the model
//! hierarchy that is valid for it (Bouchut et al. 2016, §3.3, §4.3–4.6, §5.4).
//!
//! * drag number βτ/(ρ_sφ) (3.42), τ = √(L/g), β = (1−φ)²η_f/κ(φ) (3.38): ≫ 1 is assumption (i)
//!   (3.39), where case (I) of the pore pressure (4.15) is relevant and u − v = O(ε) (3.40);
//!   O(1) is assumption (ii) (3.41), where case (I) is not relevant (Table 1: use case (II));
//! * t_rel = ρ_s/β (5.17), t_crit = 1/γ̇ with γ̇ = c|v|/h (§4.6, (5.9)), t_visc = ρ_s h²/(cK₁η_f)
//!   (5.16b), c the shear-rate factor.
//!
//! Decision (first rule that applies): no solid → `shallow-water`; ρ_f = 0 → `dry-granular`;
//! no pore fluid (φ = 1) → `two-layer`; drag number ≥ 10³ and t_crit ≫ t_rel → u ≈ v, and with
//! no dilatancy wanted `submarine-avalanche`, else `two-velocity` (k_i → ∞ is a modelling choice
//! the advice cannot make: it is proposed when the top fluid is thin, h_f ≤ h); otherwise
//! `three-velocity`, with the case-(I) relevance warning when the drag number is below 10³.
//!
//! [`numerics_advice`]: where the stress suite (`lahar stress`, docs/stress.md) measured that
//! the default scheme options fail and which option survives (thin layers on steep slopes).
use crate::closures::ClosureParams;
use crate::solver::two_phase::Member;
use crate::solver::{Limiter, Order};

/// Scales of a scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneScales {
    /// mixture thickness h (m)
    pub h: f64,
    /// top-fluid thickness h_f (m)
    pub h_f: f64,
    /// flow speed |v| (m/s)
    pub speed: f64,
    /// horizontal length L (m), for τ = √(L/g)
    pub length: f64,
    /// solid volume fraction φ (0: no solid, 1: no pore fluid)
    pub phi: f64,
    /// gravity (m s⁻²)
    pub g: f64,
    /// whether dilatancy is wanted
    pub dilatancy: bool,
}

/// The numbers and the advice.
#[derive(Debug, Clone, PartialEq)]
pub struct Advice {
    /// βτ/(ρ_sφ) (3.42) (∞ without pore fluid permeability, 0 without solid or fluid)
    pub drag_number: f64,
    /// t_rel = ρ_s/β (s) (5.17)
    pub t_rel: f64,
    /// t_crit = 1/γ̇ (s) (5.16a)
    pub t_crit: f64,
    /// t_visc = ρ_s h²/(cK₁η_f) (s) (5.16b)
    pub t_visc: f64,
    /// the simplest valid member
    pub member: Member,
    /// why
    pub reasons: Vec<String>,
    /// caveats (e.g. case (I) not relevant)
    pub warnings: Vec<String>,
}

/// Drag number below which assumption (i) (β ~ 1/ε) does not hold (Table 1: moderate drag).
pub const STRONG_DRAG: f64 = 1e3;

/// The dimensionless numbers of the scene and the simplest member valid for it.
pub fn advise(c: &ClosureParams, s: &SceneScales) -> Advice {
    let tau = (s.length / s.g).sqrt();
    let pore = s.phi > 0.0 && s.phi < 1.0 && c.rho_f > 0.0;
    let beta = if pore { c.drag(s.phi) } else { 0.0 };
    let drag_number = if pore {
        beta * tau / (c.rho_s * s.phi)
    } else {
        0.0
    };
    let t_rel = if beta > 0.0 {
        c.rho_s / beta
    } else {
        f64::INFINITY
    };
    let gd = c.shear_rate(s.speed, s.h);
    let t_crit = if gd > 0.0 { 1.0 / gd } else { f64::INFINITY };
    let t_visc = c.rho_s * s.h * s.h / (c.shear_rate_factor * c.k1 * c.eta_f);
    let mut reasons = vec![format!(
        "drag number βτ/(ρ_sφ) = {drag_number:.3e} (τ = √(L/g) = {tau:.3} s), t_rel = {t_rel:.3e} s, t_crit = {t_crit:.3e} s, t_visc = {t_visc:.3e} s"
    )];
    let mut warnings = vec![];
    let member = if s.phi <= 0.0 {
        reasons.push("no solid (φ = 0): the mixture is pure fluid (§4.6)".into());
        Member::ShallowWater
    } else if c.rho_f <= 0.0 {
        reasons.push("ρ_f = 0: no fluid, dry granular flow with dilatancy".into());
        Member::DryGranular
    } else if s.phi >= 1.0 {
        reasons.push("φ = 1: no pore fluid, the usual two-layer shallow water".into());
        Member::TwoLayer
    } else if drag_number >= STRONG_DRAG && t_crit >= 100.0 * t_rel {
        reasons.push(format!(
            "strong drag (≥ {STRONG_DRAG:e}, assumption (i) (3.39)) and t_crit ≫ t_rel: u − v relaxes within t_rel, u ≈ v (3.40)"
        ));
        if !s.dilatancy {
            reasons.push("no dilatancy wanted: β → ∞, Φ = 0 (submarine avalanche)".into());
            Member::SubmarineAvalanche
        } else if s.h_f <= s.h {
            reasons.push(
                "thin top fluid (h_f ≤ h): its velocity can be taken as the pore fluid's (k_i → ∞, §4.3)"
                    .into(),
            );
            Member::TwoVelocity
        } else {
            reasons.push("deep top fluid: keep its own velocity".into());
            Member::ThreeVelocity
        }
    } else {
        reasons.push("moderate drag or fast shear: u and v differ, full model".into());
        Member::ThreeVelocity
    };
    if pore && drag_number < STRONG_DRAG {
        warnings.push(format!(
            "drag number {drag_number:.3e} < {STRONG_DRAG:e}: moderate drag (assumption (ii) (3.41)); case (I) of the excess pore pressure (4.15) is not relevant here (Table 1), case (II) (4.16) is (not implemented)"
        ));
    }
    Advice {
        drag_number,
        t_rel,
        t_crit,
        t_visc,
        member,
        reasons,
        warnings,
    }
}

/// What [`numerics_advice`] needs to know about a scene and its scheme options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumericsScene {
    /// thickness of the thinnest layer that matters (m), e.g. the release thickness
    pub thickness: f64,
    /// steepest bed slope |∇b| of the terrain under the flow (tan of the angle)
    pub bed_slope: f64,
    /// typical cell size (m)
    pub cell_size: f64,
    /// member solved (the two-phase members are first order)
    pub member: Member,
    /// order of the shallow-water member
    pub order: Order,
    /// limiter of the shallow-water member at order 2
    pub limiter: Limiter,
    /// whether a two-phase run uses an inclined reference plane (`slope_angle` ≠ 0) close to
    /// the terrain's mean slope
    pub reference_plane: bool,
}

/// h / (bed step between neighbours) below which the stress suite measured the default
/// limiter (Venkatakrishnan) to fail: it fails at 0.007 (`sheet-incline-1cm`, 6.2 % error on the
/// acceleration, tolerance 2 %) and passes at 0.69 (`sheet-incline-1m`, 0.4 %); 0.1 is a
/// conservative point of that bracket (not measured in between).
pub const THIN_SHEET_RATIO: f64 = 0.1;

/// Where the default numerics fail for this scene and what survives, from the stress suite
/// (docs/stress.md). Each message names the failing option, the measured figure and the option
/// that survives. Empty: the defaults are fine for what the suite measured.
///
/// Rules (bed step s = cell size × bed slope, the jump of b between neighbours):
/// * shallow water, order 1, h < s: the hydrostatic reconstruction truncates the slope force
///   of a layer thinner than the bed step (`sheet-incline-1m`: −45 % acceleration at h/s = 0.69;
///   `sheet-incline-1cm`: −99 %): use order 2;
/// * shallow water, order 2 with Venkatakrishnan, h < [`THIN_SHEET_RATIO`]·s: the default
///   fails (6.2 % at h/s = 0.007), Barth–Jespersen survives (1.7 %): use
///   `limiter = "barth-jespersen"` or refine;
/// * a two-phase member (first order, same hydrostatic reconstruction) with h < s on a DEM
///   bed: under-driven like the shallow-water order 1; put the slope into an inclined reference
///   plane (`slope_angle`, the solid's slope gravity is then an explicit source: exact) or
///   refine to cells smaller than h/slope.
pub fn numerics_advice(s: &NumericsScene) -> Vec<String> {
    let step = s.cell_size * s.bed_slope;
    let ratio = if step > 0.0 {
        s.thickness / step
    } else {
        f64::INFINITY
    };
    let mut out = vec![];
    let cells_needed = |r: f64| s.thickness / (r * s.bed_slope.max(1e-300));
    if s.member == Member::ShallowWater {
        match s.order {
            Order::First if ratio < 1.0 => out.push(format!(
                "order 1 fails here: the layer ({:.3e} m) is thinner than the bed step between neighbours ({step:.3e} m, h/step = {ratio:.2e}); the hydrostatic reconstruction truncates the slope force (stress scene sheet-incline-1m: acceleration 45 % too small at h/step = 0.69). Use order = 2 (survives: 0.2–0.4 %)",
                s.thickness
            )),
            Order::Second
                if ratio < THIN_SHEET_RATIO && s.limiter == Limiter::Venkatakrishnan =>
            {
                out.push(format!(
                    "the default limiter (venkatakrishnan) fails here: h/step = {ratio:.2e} < {THIN_SHEET_RATIO} (stress scene sheet-incline-1cm, a 1 cm sheet on a 30° incline: acceleration 6.2 % off, tolerance 2 %); limiter = \"barth-jespersen\" survives (1.7 %), or refine to cells ≤ {:.3e} m",
                    cells_needed(THIN_SHEET_RATIO)
                ));
            }
            _ => {}
        }
    } else if ratio < 1.0 && !s.reference_plane {
        out.push(format!(
            "the two-phase solver is first order: a layer of {:.3e} m is thinner than the bed step ({step:.3e} m) and is under-driven by the hydrostatic reconstruction (as the shallow-water order 1 in stress scene sheet-incline-1m). Put the mean slope into an inclined reference plane (slope_angle: the solid's slope gravity is then explicit, exact on a uniform incline — stress scenes coulomb-above-*) or refine to cells ≤ {:.3e} m",
            s.thickness,
            cells_needed(1.0)
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closures::PermeabilityLaw;

    fn scales(phi: f64, length: f64) -> SceneScales {
        SceneScales {
            h: 0.01,
            h_f: 0.1,
            speed: 0.01,
            length,
            phi,
            g: 9.81,
            dilatancy: true,
        }
    }

    /// §3.3 lab values: d = 5e-4 m, L = 0.2 m, φ = 0.5, water: drag number ≈ 34 (the paper's
    /// rounded value; tolerance 5%). Moderate: case (I) warning.
    #[test]
    fn lab_drag_number() {
        let c = ClosureParams {
            eta_f: 1e-3,
            rho_f: 1000.0,
            permeability: PermeabilityLaw::KozenyCarman {
                grain_diameter: 5e-4,
            },
            ..Default::default()
        };
        let a = advise(&c, &scales(0.5, 0.2));
        assert!(
            (a.drag_number / 34.0 - 1.0).abs() < 0.05,
            "{}",
            a.drag_number
        );
        assert_eq!(a.member, Member::ThreeVelocity);
        assert_eq!(a.warnings.len(), 1);
    }

    /// §3.3 field values: κ₀ = 1e-11 m², L = 20 m, η_f = 1e-2 Pa s, φ = 0.5: ≈ 2×10⁴ (the
    /// formula gives 2.3×10⁴; tolerance 20% on the paper's rounded value). Strong drag.
    #[test]
    fn field_drag_number() {
        let c = ClosureParams {
            eta_f: 1e-2,
            rho_f: 1100.0,
            permeability: PermeabilityLaw::iverson_george(1e-11),
            ..Default::default()
        };
        let mut s = scales(0.5, 20.0);
        s.h = 1.0;
        s.h_f = 0.1;
        s.speed = 1.0;
        let a = advise(&c, &s);
        assert!((a.drag_number / 2e4 - 1.0).abs() < 0.2, "{}", a.drag_number);
        assert!(a.warnings.is_empty());
        assert_eq!(a.member, Member::TwoVelocity);
        s.dilatancy = false;
        assert_eq!(advise(&c, &s).member, Member::SubmarineAvalanche);
    }

    /// Table 2, high viscosity: t_visc = 2.3e-3 s and t_rel = 5.5e-6 s, evaluated (as the
    /// uniform-model tests do) at φ = φ_c^stat = 0.582, h_m = 4.9 mm (tolerance 10%).
    #[test]
    fn table2_high_viscosity_times() {
        let p = crate::uniform::DataSet::HighViscosityLoose.params();
        let mut s = scales(p.closure.phi_c_stat, 0.2);
        s.h = p.h_m0;
        let a = advise(&p.closure, &s);
        assert!((a.t_visc / 2.3e-3 - 1.0).abs() < 0.1, "{}", a.t_visc);
        assert!((a.t_rel / 5.5e-6 - 1.0).abs() < 0.1, "{}", a.t_rel);
    }

    fn sheet(thickness: f64, order: Order, limiter: Limiter, member: Member) -> NumericsScene {
        // the stress scenes sheet-incline-*: 30° incline, 2.5 m cells
        NumericsScene {
            thickness,
            bed_slope: 30f64.to_radians().tan(),
            cell_size: 2.5,
            member,
            order,
            limiter,
            reference_plane: false,
        }
    }

    /// The stress suite's DEFAULT_FAILS (tests/stress_suite.rs): 1 cm sheet, default order 2 +
    /// Venkatakrishnan fails, Barth–Jespersen survives; the 1 m sheet is fine at order 2 and
    /// fails at order 1; the two-phase members are told to use a reference plane.
    #[test]
    fn numerics_advice_matches_the_stress_suite() {
        let sw = Member::ShallowWater;
        let a = numerics_advice(&sheet(0.01, Order::Second, Limiter::Venkatakrishnan, sw));
        assert_eq!(a.len(), 1, "{a:?}");
        assert!(a[0].contains("barth-jespersen"), "{a:?}");
        assert!(
            numerics_advice(&sheet(0.01, Order::Second, Limiter::BarthJespersen, sw)).is_empty()
        );
        assert!(
            numerics_advice(&sheet(1.0, Order::Second, Limiter::Venkatakrishnan, sw)).is_empty()
        );
        let a = numerics_advice(&sheet(1.0, Order::First, Limiter::Venkatakrishnan, sw));
        assert!(a.len() == 1 && a[0].contains("order = 2"), "{a:?}");
        let mut tp = sheet(0.5, Order::First, Limiter::default(), Member::ThreeVelocity);
        let a = numerics_advice(&tp);
        assert!(a.len() == 1 && a[0].contains("reference plane"), "{a:?}");
        tp.reference_plane = true;
        assert!(numerics_advice(&tp).is_empty());
        // flat ground: nothing to say
        let mut flat = sheet(0.01, Order::Second, Limiter::Venkatakrishnan, sw);
        flat.bed_slope = 0.0;
        assert!(numerics_advice(&flat).is_empty());
    }

    #[test]
    fn limits() {
        let c = ClosureParams::default();
        assert_eq!(advise(&c, &scales(0.0, 1.0)).member, Member::ShallowWater);
        assert_eq!(advise(&c, &scales(1.0, 1.0)).member, Member::TwoLayer);
        let dry = ClosureParams { rho_f: 0.0, ..c };
        assert_eq!(advise(&dry, &scales(0.6, 1.0)).member, Member::DryGranular);
    }
}
