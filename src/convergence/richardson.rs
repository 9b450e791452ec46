//! Observed order, Richardson extrapolation and the Grid Convergence Index (GCI) of Roache.
//!
//! Notation (Roache 1998; Celik et al., J. Fluids Eng. 130, 2008): meshes are numbered from
//! the finest, 1, 2, 3, with representative sizes h₁ < h₂ < h₃, ratios r₂₁ = h₂/h₁,
//! r₃₂ = h₃/h₂, values f₁, f₂, f₃, differences ε₂₁ = f₂ − f₁, ε₃₂ = f₃ − f₂ and the
//! convergence ratio R = ε₂₁/ε₃₂ (Stern et al., J. Fluids Eng. 123, 2001):
//!
//! * 0 < R < 1: **monotone convergence**. The observed order p solves
//!   ε₃₂/ε₂₁ = r₂₁ᵖ (r₃₂ᵖ − 1)/(r₂₁ᵖ − 1) (that is f = f* + C hᵖ through the three values;
//!   for r₂₁ = r₃₂ = r, p = ln(ε₃₂/ε₂₁)/ln r), found by bisection (the left side grows with p).
//!   Richardson extrapolate f* = f₁ + (f₁ − f₂)/(r₂₁ᵖ − 1); GCI_fine = F_s |ε₂₁|/(r₂₁ᵖ − 1)
//!   and GCI_coarse = F_s |ε₃₂|/(r₃₂ᵖ − 1) in the units of the quantity (divided by |f₁|,
//!   |f₂| for the relative GCIs), F_s = 1.25. Asymptotic-range check (Roache):
//!   GCI₂₃/(r₂₁ᵖ GCI₁₂) ≈ 1 with the relative GCIs. With p observed from the same three values
//!   this ratio equals |f₁/f₂| exactly, so it only flags a quantity that still changes by a
//!   large fraction; with four or more meshes the orders of successive triples are given too,
//!   and their agreement is the stronger check.
//! * −1 < R < 0: **oscillatory convergence**; R ≤ −1: oscillatory divergence; R ≥ 1:
//!   monotone divergence. No order and no extrapolate are given; the uncertainty is bounded by
//!   half the range of the three values, U = (max − min)/2 (Stern et al. 2001).
//! * ε₂₁ = 0 (to round-off: 10⁻¹⁰ of the largest |f| or of the natural scale of the quantity
//!   given by the caller, e.g. the domain size for a length): converged on the finest pair,
//!   GCI = 0.
//! * Two meshes: the order cannot be observed; the formal order of the scheme is assumed and
//!   F_s = 3 (Roache's two-mesh recommendation).
//!
//! For a field compared through L1 differences between successive meshes, d₁ = ‖f₁ − f₂‖,
//! d₂ = ‖f₂ − f₃‖, the same order equation holds with ε₂₁ → d₁, ε₃₂ → d₂ (norms are positive,
//! so only monotone convergence or divergence can be seen); the estimated L1 error of the
//! finest field is d₁/(r₂₁ᵖ − 1) and its GCI is F_s times that. The asymptotic ratio is
//! identically 1 there and is not reported.
//!
//! No value here is ever NaN: anything that cannot be computed is `None` with the reason in
//! [`Analysis::note`].

/// Safety factor for three or more meshes (Roache).
pub const FS_THREE: f64 = 1.25;
/// Safety factor for two meshes with an assumed order (Roache).
pub const FS_TWO: f64 = 3.0;
/// Differences below this fraction of the largest |value| are round-off (treated as zero).
pub const ROUND_OFF: f64 = 1e-10;
/// Largest observed order reported (beyond it the value is capped and said so).
pub const MAX_ORDER: f64 = 50.0;

/// How the values behave on the finest three meshes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behaviour {
    /// 0 < R < 1.
    MonotoneConvergence,
    /// −1 < R < 0.
    OscillatoryConvergence,
    /// R ≤ −1.
    OscillatoryDivergence,
    /// R ≥ 1 (or the two coarser meshes agree and the finest differs).
    MonotoneDivergence,
    /// The finest two values agree to round-off.
    Converged,
    /// Two meshes: order assumed, not observed.
    TwoMeshes,
    /// Fewer than two meshes with a value.
    TooFewMeshes,
}

impl Behaviour {
    /// Words for the report.
    pub fn describe(self) -> &'static str {
        match self {
            Behaviour::MonotoneConvergence => "monotone convergence",
            Behaviour::OscillatoryConvergence => "oscillatory convergence",
            Behaviour::OscillatoryDivergence => "oscillatory divergence",
            Behaviour::MonotoneDivergence => "monotone divergence",
            Behaviour::Converged => "converged (finest two agree to round-off)",
            Behaviour::TwoMeshes => "two meshes (order assumed)",
            Behaviour::TooFewMeshes => "fewer than two meshes with a value",
        }
    }
    /// Short machine-readable name (CSV).
    pub fn key(self) -> &'static str {
        match self {
            Behaviour::MonotoneConvergence => "monotone",
            Behaviour::OscillatoryConvergence => "oscillatory",
            Behaviour::OscillatoryDivergence => "oscillatory-divergence",
            Behaviour::MonotoneDivergence => "divergence",
            Behaviour::Converged => "converged",
            Behaviour::TwoMeshes => "two-meshes",
            Behaviour::TooFewMeshes => "too-few-meshes",
        }
    }
}

/// Result of the convergence analysis of one quantity.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Behaviour on the finest three meshes.
    pub behaviour: Behaviour,
    /// Observed order (or the assumed one for two meshes; see `order_assumed`).
    pub order: Option<f64>,
    /// The order is the formal order of the scheme, not observed.
    pub order_assumed: bool,
    /// Richardson extrapolate (scalars) — for fields, `None`.
    pub extrapolate: Option<f64>,
    /// Absolute GCI of the finest mesh (units of the quantity); for fields: F_s × the
    /// estimated L1 error of the finest field.
    pub gci_fine: Option<f64>,
    /// GCI of the finest mesh relative to |f₁| (a fraction; ×100 for percent).
    pub gci_fine_relative: Option<f64>,
    /// Absolute GCI of the middle mesh (from the coarser pair).
    pub gci_coarse: Option<f64>,
    /// GCI₂₃/(r₂₁ᵖ GCI₁₂) with relative GCIs (≈ 1 in the asymptotic range).
    pub asymptotic_ratio: Option<f64>,
    /// Half the range of the finest three values, for oscillatory behaviour.
    pub oscillation_band: Option<f64>,
    /// Safety factor used.
    pub safety_factor: f64,
    /// Observed order of every consecutive triple, finest triple first (monotone triples
    /// only; `None` for the others).
    pub triple_orders: Vec<Option<f64>>,
    /// What was done and why anything is missing.
    pub note: String,
}

impl Analysis {
    fn empty(behaviour: Behaviour, note: impl Into<String>) -> Self {
        Self {
            behaviour,
            order: None,
            order_assumed: false,
            extrapolate: None,
            gci_fine: None,
            gci_fine_relative: None,
            gci_coarse: None,
            asymptotic_ratio: None,
            oscillation_band: None,
            safety_factor: FS_THREE,
            triple_orders: Vec::new(),
            note: note.into(),
        }
    }
}

/// The order p > 0 solving `rho = r21^p (r32^p − 1)/(r21^p − 1)` (`rho` = ε₃₂/ε₂₁ > 0).
/// `Err` explains why there is none (`rho` too small for a positive order) or says the order
/// exceeds [`MAX_ORDER`] (then `Ok(MAX_ORDER)` would mislead, so it is an error too).
pub fn solve_order(rho: f64, r21: f64, r32: f64) -> Result<f64, String> {
    if !(rho > 0.0 && rho.is_finite() && r21 > 1.0 && r32 > 1.0) {
        return Err(format!(
            "no order: ratio {rho:e}, refinement ratios {r21}, {r32} (expected > 0 and > 1)"
        ));
    }
    if (r21 / r32 - 1.0).abs() < 1e-9 {
        let p = rho.ln() / r21.ln();
        return if p <= 0.0 {
            Err("the differences do not shrink: no positive order".into())
        } else if p > MAX_ORDER {
            Err(format!(
                "observed order above {MAX_ORDER} (the finest pair agrees far better than a power law predicts)"
            ))
        } else {
            Ok(p)
        };
    }
    let g = |p: f64| {
        let a = r21.powf(p);
        p * r21.ln() + (r32.powf(p) - 1.0).ln() - (a - 1.0).ln() - rho.ln()
    };
    let (mut lo, mut hi) = (1e-9, MAX_ORDER);
    if g(lo) > 0.0 {
        return Err("the differences do not shrink fast enough for a positive order at these refinement ratios".into());
    }
    if g(hi) < 0.0 {
        return Err(format!(
            "observed order above {MAX_ORDER} (the finest pair agrees far better than a power law predicts)"
        ));
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if g(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
        if hi - lo < 1e-13 {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// Analyse a scalar quantity: `h` and `f` ordered from the finest mesh, same length, sizes
/// strictly increasing. `formal_order` is assumed when only two meshes are given; `scale` is
/// the natural size of the quantity (differences below [`ROUND_OFF`] × max(scale, max |f|)
/// are round-off).
pub fn analyse_scalar(h: &[f64], f: &[f64], formal_order: f64, scale: f64) -> Analysis {
    assert_eq!(h.len(), f.len());
    let n = f.len();
    if n < 2 {
        return Analysis::empty(
            Behaviour::TooFewMeshes,
            "a value on fewer than two meshes: nothing to compare",
        );
    }
    let biggest = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tol = ROUND_OFF * biggest.max(scale.abs());
    let rel = |gci: f64, v: f64| (v.abs() > tol && v != 0.0).then(|| gci / v.abs());
    let e21 = f[1] - f[0];
    let r21 = h[1] / h[0];
    if n == 2 {
        if e21.abs() <= tol {
            let mut a = Analysis::empty(
                Behaviour::Converged,
                "the two values agree to round-off: GCI 0",
            );
            a.extrapolate = Some(f[0]);
            a.gci_fine = Some(0.0);
            a.gci_fine_relative = rel(0.0, f[0]).or(Some(0.0));
            a.safety_factor = FS_TWO;
            return a;
        }
        let p = formal_order;
        let d = r21.powf(p) - 1.0;
        let mut a = Analysis::empty(
            Behaviour::TwoMeshes,
            format!(
                "two meshes: order not observable, the formal order p = {p} of the scheme is assumed, F_s = {FS_TWO}"
            ),
        );
        a.order = Some(p);
        a.order_assumed = true;
        a.extrapolate = Some(f[0] - e21 / d);
        a.gci_fine = Some(FS_TWO * e21.abs() / d);
        a.gci_fine_relative = rel(FS_TWO * e21.abs() / d, f[0]);
        a.safety_factor = FS_TWO;
        return a;
    }
    let triple_orders: Vec<Option<f64>> = (0..n - 2)
        .map(|k| triple(&h[k..k + 3], &f[k..k + 3], tol).ok())
        .collect();
    let e32 = f[2] - f[1];
    let r32 = h[2] / h[1];
    let band = {
        let (lo, hi) = f[..3]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        0.5 * (hi - lo)
    };
    let mut a = if e21.abs() <= tol {
        let mut a = Analysis::empty(
            Behaviour::Converged,
            if e32.abs() <= tol {
                "the finest three values agree to round-off: GCI 0"
            } else {
                "the finest two values agree to round-off: GCI 0, no order observable"
            },
        );
        a.extrapolate = Some(f[0]);
        a.gci_fine = Some(0.0);
        a.gci_fine_relative = rel(0.0, f[0]).or(Some(0.0));
        a
    } else if e32.abs() <= tol {
        let mut a = Analysis::empty(
            Behaviour::MonotoneDivergence,
            "non-monotone: the two coarser meshes agree to round-off but the finest differs; no order",
        );
        a.oscillation_band = Some(band);
        a
    } else {
        let r = e21 / e32;
        if r < 0.0 {
            let b = if r > -1.0 {
                Behaviour::OscillatoryConvergence
            } else {
                Behaviour::OscillatoryDivergence
            };
            let mut a = Analysis::empty(
                b,
                format!(
                    "R = ε21/ε32 = {r:.3}: the values oscillate; no order, no extrapolate; uncertainty bounded by half the range of the finest three values, U = {band:.4e}"
                ),
            );
            a.oscillation_band = Some(band);
            a
        } else if r >= 1.0 {
            let mut a = Analysis::empty(
                Behaviour::MonotoneDivergence,
                format!("R = ε21/ε32 = {r:.3} ≥ 1: the differences grow with refinement; no order"),
            );
            a.oscillation_band = Some(band);
            a
        } else {
            match solve_order(e32 / e21, r21, r32) {
                Err(why) => {
                    let mut a = Analysis::empty(
                        Behaviour::MonotoneConvergence,
                        format!("R = ε21/ε32 = {r:.3}: {why}"),
                    );
                    a.oscillation_band = Some(band);
                    a
                }
                Ok(p) => {
                    let d21 = r21.powf(p) - 1.0;
                    let d32 = r32.powf(p) - 1.0;
                    let gf = FS_THREE * e21.abs() / d21;
                    let gc = FS_THREE * e32.abs() / d32;
                    let mut a = Analysis::empty(
                        Behaviour::MonotoneConvergence,
                        format!("R = ε21/ε32 = {r:.3}{}", far_from_formal(p, formal_order)),
                    );
                    a.order = Some(p);
                    a.extrapolate = Some(f[0] - e21 / d21);
                    a.gci_fine = Some(gf);
                    a.gci_fine_relative = rel(gf, f[0]);
                    a.gci_coarse = Some(gc);
                    a.asymptotic_ratio = match (rel(gf, f[0]), rel(gc, f[1])) {
                        (Some(a1), Some(a2)) if a1 > 0.0 => Some(a2 / (r21.powf(p) * a1)),
                        _ => Some(gc / (r21.powf(p) * gf)),
                    };
                    a
                }
            }
        }
    };
    a.triple_orders = triple_orders;
    a
}

/// A warning when the observed order is outside [0.5, 2 × the scheme's order]: the meshes are
/// then probably not in the asymptotic range (or a noise-driven difference dominates).
fn far_from_formal(p: f64, formal: f64) -> String {
    if p < 0.5 || p > 2.0 * formal {
        format!(
            "; the observed order {p:.2} is far from the scheme's order {formal}: the meshes are probably not in the asymptotic range, treat the extrapolate and the GCI with caution"
        )
    } else {
        String::new()
    }
}

/// Observed order of one monotone triple (finest first), or why there is none.
fn triple(h: &[f64], f: &[f64], tol: f64) -> Result<f64, String> {
    let (e21, e32) = (f[1] - f[0], f[2] - f[1]);
    if e21.abs() <= tol || e32.abs() <= tol {
        return Err("round-off differences".into());
    }
    let r = e21 / e32;
    if !(r > 0.0 && r < 1.0) {
        return Err("not monotone convergence".into());
    }
    solve_order(e32 / e21, h[1] / h[0], h[2] / h[1])
}

/// Analyse a field through its L1 differences between successive meshes:
/// `h` (finest first, n ≥ 2), `d[k]` = ‖f_k − f_{k+1}‖ (n − 1 values), `norm_fine` = ‖f₁‖
/// (for the relative GCI), `scale` the natural size of the field values (round-off
/// threshold as for scalars). The extrapolate stays `None`.
pub fn analyse_field(
    h: &[f64],
    d: &[f64],
    norm_fine: f64,
    formal_order: f64,
    scale: f64,
) -> Analysis {
    let n = h.len();
    assert_eq!(d.len() + 1, n);
    if n < 2 {
        return Analysis::empty(
            Behaviour::TooFewMeshes,
            "fewer than two meshes: nothing to compare",
        );
    }
    let tol = ROUND_OFF * norm_fine.abs().max(scale.abs());
    let rel = |g: f64| (norm_fine.abs() > 0.0).then(|| g / norm_fine.abs());
    let r21 = h[1] / h[0];
    if d[0] <= tol {
        let mut a = Analysis::empty(
            Behaviour::Converged,
            "the finest two fields agree to round-off: GCI 0",
        );
        a.gci_fine = Some(0.0);
        a.gci_fine_relative = Some(0.0);
        if n == 2 {
            a.safety_factor = FS_TWO;
        }
        return a;
    }
    if n == 2 {
        let p = formal_order;
        let g = FS_TWO * d[0] / (r21.powf(p) - 1.0);
        let mut a = Analysis::empty(
            Behaviour::TwoMeshes,
            format!("two meshes: the formal order p = {p} is assumed, F_s = {FS_TWO}"),
        );
        a.order = Some(p);
        a.order_assumed = true;
        a.gci_fine = Some(g);
        a.gci_fine_relative = rel(g);
        a.safety_factor = FS_TWO;
        return a;
    }
    let triple_orders: Vec<Option<f64>> = (0..n - 2)
        .map(|k| {
            if d[k] <= tol || d[k + 1] <= tol {
                None
            } else {
                solve_order(d[k + 1] / d[k], h[k + 1] / h[k], h[k + 2] / h[k + 1]).ok()
            }
        })
        .collect();
    let r32 = h[2] / h[1];
    let mut a = if d[1] <= d[0] {
        Analysis::empty(
            Behaviour::MonotoneDivergence,
            format!(
                "the L1 difference does not shrink with refinement ({:.4e} then {:.4e}); no order",
                d[1], d[0]
            ),
        )
    } else {
        match solve_order(d[1] / d[0], r21, r32) {
            Err(why) => Analysis::empty(Behaviour::MonotoneConvergence, why),
            Ok(p) => {
                let g = FS_THREE * d[0] / (r21.powf(p) - 1.0);
                let gc = FS_THREE * d[1] / (r32.powf(p) - 1.0);
                let mut a = Analysis::empty(
                    Behaviour::MonotoneConvergence,
                    format!(
                        "order from the L1 differences of successive meshes{}",
                        far_from_formal(p, formal_order)
                    ),
                );
                a.order = Some(p);
                a.gci_fine = Some(g);
                a.gci_fine_relative = rel(g);
                a.gci_coarse = Some(gc);
                // GCI₂₃/(r₂₁ᵖ GCI₁₂) is identically 1 for a norm with p observed from the same
                // three meshes: not reported (the triple orders are the check for four or more)
                a
            }
        }
    };
    a.triple_orders = triple_orders;
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_power_law_gives_its_order_and_limit() {
        // f = 3 + 0.7 h^1.6 on h = 1, 2, 4 (finest first)
        let h = [1.0, 2.0, 4.0];
        let f: Vec<f64> = h.iter().map(|h: &f64| 3.0 + 0.7 * h.powf(1.6)).collect();
        let a = analyse_scalar(&h, &f, 2.0, 0.0);
        assert_eq!(a.behaviour, Behaviour::MonotoneConvergence);
        assert!((a.order.unwrap() - 1.6).abs() < 1e-10);
        assert!((a.extrapolate.unwrap() - 3.0).abs() < 1e-10);
        // GCI_fine = 1.25 |f1 - f*| for an exact power law
        assert!((a.gci_fine.unwrap() - 1.25 * 0.7).abs() < 1e-10);
        // relative asymptotic ratio = |f1/f2|
        assert!((a.asymptotic_ratio.unwrap() - f[0] / f[1]).abs() < 1e-12);
    }

    #[test]
    fn non_uniform_ratios() {
        // h = 10, 13, 20 (ratios 1.3 and ≈1.54), f = -2 + 5 h^0.9
        let h = [10.0, 13.0, 20.0];
        let f: Vec<f64> = h.iter().map(|h: &f64| -2.0 + 5.0 * h.powf(0.9)).collect();
        let a = analyse_scalar(&h, &f, 1.0, 0.0);
        assert!((a.order.unwrap() - 0.9).abs() < 1e-9, "{a:?}");
        assert!((a.extrapolate.unwrap() + 2.0).abs() < 1e-7, "{a:?}");
        // decreasing towards the limit from below works the same
        let g: Vec<f64> = h.iter().map(|h: &f64| 1.0 - 0.1 * h.powf(2.0)).collect();
        let b = analyse_scalar(&h, &g, 1.0, 0.0);
        assert!((b.order.unwrap() - 2.0).abs() < 1e-9);
        assert!((b.extrapolate.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn oscillation_divergence_and_round_off_are_named_never_nan() {
        let h = [1.0, 2.0, 4.0];
        let osc = analyse_scalar(&h, &[1.0, 1.1, 0.8], 1.0, 0.0);
        assert_eq!(osc.behaviour, Behaviour::OscillatoryConvergence);
        assert!(osc.order.is_none() && osc.extrapolate.is_none());
        assert!((osc.oscillation_band.unwrap() - 0.15).abs() < 1e-12);
        let osd = analyse_scalar(&h, &[1.0, 1.3, 1.1], 1.0, 0.0);
        assert_eq!(osd.behaviour, Behaviour::OscillatoryDivergence);
        let div = analyse_scalar(&h, &[1.0, 1.5, 1.7], 1.0, 0.0);
        assert_eq!(div.behaviour, Behaviour::MonotoneDivergence);
        let same = analyse_scalar(&h, &[2.0, 2.0, 2.0], 1.0, 0.0);
        assert_eq!(same.behaviour, Behaviour::Converged);
        assert_eq!(same.gci_fine, Some(0.0));
        let zero = analyse_scalar(&h, &[0.0, 0.0, 0.0], 1.0, 0.0);
        // round-off noise around zero is converged at the quantity's scale
        let noise = analyse_scalar(&h, &[1e-16, -3e-16, 2e-17], 1.0, 3.0);
        assert_eq!(noise.behaviour, Behaviour::Converged);
        assert_eq!(zero.behaviour, Behaviour::Converged);
        assert_eq!(zero.gci_fine_relative, Some(0.0));
        let coarse_same = analyse_scalar(&h, &[1.0, 2.0, 2.0], 1.0, 0.0);
        assert_eq!(coarse_same.behaviour, Behaviour::MonotoneDivergence);
        for a in [&osc, &osd, &div, &same, &zero, &coarse_same] {
            for v in [
                a.order,
                a.extrapolate,
                a.gci_fine,
                a.gci_fine_relative,
                a.gci_coarse,
                a.asymptotic_ratio,
                a.oscillation_band,
            ]
            .into_iter()
            .flatten()
            {
                assert!(v.is_finite(), "{a:?}");
            }
        }
    }

    #[test]
    fn two_meshes_assume_the_formal_order() {
        let a = analyse_scalar(&[1.0, 2.0], &[1.0, 1.3], 1.0, 0.0);
        assert_eq!(a.behaviour, Behaviour::TwoMeshes);
        assert!(a.order_assumed);
        assert!((a.extrapolate.unwrap() - 0.7).abs() < 1e-12);
        assert!((a.gci_fine.unwrap() - 3.0 * 0.3).abs() < 1e-12);
    }

    #[test]
    fn four_meshes_give_triple_orders() {
        let h = [1.0, 2.0, 4.0, 8.0];
        let f: Vec<f64> = h.iter().map(|h: &f64| 1.0 + h + 0.01 * h * h).collect();
        let a = analyse_scalar(&h, &f, 1.0, 0.0);
        assert_eq!(a.triple_orders.len(), 2);
        let (p1, p2) = (a.triple_orders[0].unwrap(), a.triple_orders[1].unwrap());
        assert!(p1 > 1.0 && p2 > p1, "{p1} {p2}");
        assert_eq!(a.order, Some(p1));
    }

    #[test]
    fn field_differences() {
        // d_k = C h_k^p (r^p - 1) with p = 0.8
        let h = [0.5, 1.0, 2.0];
        let d: Vec<f64> = h[..2]
            .iter()
            .map(|h: &f64| 0.3 * h.powf(0.8) * (2f64.powf(0.8) - 1.0))
            .collect();
        let a = analyse_field(&h, &d, 1.0, 1.0, 0.0);
        assert!((a.order.unwrap() - 0.8).abs() < 1e-10);
        // estimated finest error = 0.3 * 0.5^0.8
        assert!((a.gci_fine.unwrap() / 1.25 - 0.3 * 0.5f64.powf(0.8)).abs() < 1e-12);
        let b = analyse_field(&h, &[0.2, 0.1], 1.0, 1.0, 0.0);
        assert_eq!(b.behaviour, Behaviour::MonotoneDivergence);
    }
}
