//! Steady one-dimensional flow over a bump (SWASHES §3.1.1–3.1.3, Delestre et al. 2013, after
//! Goutal & Maurel 1997).
//!
//! Channel [0, 25] m with bed b(x) = 0.2 − 0.05 (x − 10)² for 8 < x < 12, 0 elsewhere, a
//! discharge q imposed upstream and a depth h_out imposed at the outlet (used only where the
//! outflow is subcritical). A steady frictionless flow has constant discharge q = h u and
//! constant Bernoulli head along every smooth stretch:
//!
//! ```text
//!   q² / (2 g h²) + h + b(x) = C.
//! ```
//!
//! For given C − b this is the cubic h³ − (C − b) h² + q²/(2g) = 0. With the critical depth
//! h_c = (q²/g)^{1/3}, the specific energy E(h) = q²/(2gh²) + h has its minimum E_c = 3h_c/2 at
//! h_c; the cubic has one root above h_c (subcritical branch, Froude < 1), one below
//! (supercritical branch) and a negative one. Writing e = (C − b)/h_c ≥ 3/2 and
//! cos φ = 1 − 27/(4e³), the two positive roots are (trigonometric form of Cardano's formula)
//!
//! ```text
//!   h_sub = h_c (e/3) (1 + 2 cos(φ/3)),     h_super = h_c (e/3) (1 + 2 cos((φ − 2π)/3)),
//! ```
//!
//! each polished by Newton steps on E(h) = C − b kept on its branch.
//!
//! Regimes (decided from q, h_out and g, as a solver would see them):
//! * **subcritical** if E(h_out) − max b ≥ E_c: C = E(h_out), subcritical branch everywhere;
//! * otherwise the flow is **critical at the bump top** x = 10: C = E_c + 0.2, subcritical
//!   upstream, supercritical downstream;
//! * **with a hydraulic jump** when the outlet is subcritical and can hold the jump: the
//!   downstream subcritical branch has C_out = E(h_out), and the jump sits at the x_s where the
//!   depth conjugate to the supercritical depth h₁ (Rankine–Hugoniot for a steady jump, with q
//!   continuous), h₂ = h₁/2 (√(1 + 8 Fr₁²) − 1), Fr₁² = q²/(g h₁³), equals the downstream
//!   subcritical depth. If the conjugate depth at the end of the bump exceeds h_out the jump is
//!   swept out of the channel and the flow stays supercritical to the outlet (the SWASHES
//!   "transcritical without shock" case).
//!
//! SWASHES cases ([`BumpCase`]): subcritical q = 4.42, h_out = 2; transcritical without shock
//! q = 1.53, h_out = 0.66 (outflow supercritical, h_out unused); transcritical with shock
//! q = 0.18, h_out = 0.33.

use std::f64::consts::PI;
use thiserror::Error;

/// Start of the bump (m).
const BUMP_START: f64 = 8.0;
/// End of the bump (m).
const BUMP_END: f64 = 12.0;
/// Position of the bump top (m).
const BUMP_TOP: f64 = 10.0;
/// Height of the bump top (m).
const BUMP_HEIGHT: f64 = 0.2;

/// The three SWASHES flows over the bump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BumpCase {
    /// SWASHES §3.1.1: q = 4.42 m²/s, h_out = 2 m.
    Subcritical,
    /// SWASHES §3.1.2: q = 1.53 m²/s, h_out = 0.66 m (downstream supercritical).
    Transcritical,
    /// SWASHES §3.1.3: q = 0.18 m²/s, h_out = 0.33 m, with a hydraulic jump.
    TranscriticalShock,
}

impl BumpCase {
    /// Discharge per unit width q (m²/s).
    pub fn discharge(self) -> f64 {
        match self {
            BumpCase::Subcritical => 4.42,
            BumpCase::Transcritical => 1.53,
            BumpCase::TranscriticalShock => 0.18,
        }
    }

    /// Depth imposed at the outlet (m).
    pub fn outlet_depth(self) -> f64 {
        match self {
            BumpCase::Subcritical => 2.0,
            BumpCase::Transcritical => 0.66,
            BumpCase::TranscriticalShock => 0.33,
        }
    }
}

/// The flow regime actually found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FlowRegime {
    /// Subcritical everywhere, Bernoulli head `head`.
    Subcritical {
        /// Bernoulli head C (m).
        head: f64,
    },
    /// Critical at the top, subcritical upstream and supercritical downstream.
    Transcritical {
        /// Bernoulli head C = 3h_c/2 + 0.2 (m).
        head: f64,
    },
    /// Critical at the top, supercritical from the top to the jump, subcritical after it.
    TranscriticalShock {
        /// Bernoulli head upstream of the jump (m).
        head_upstream: f64,
        /// Bernoulli head downstream of the jump, set by the outlet depth (m).
        head_downstream: f64,
        /// Jump position x_s (m).
        shock: f64,
    },
}

/// Invalid parameters for [`BumpSolution::from_flow`].
#[derive(Debug, Clone, PartialEq, Error)]
pub enum BumpError {
    /// A parameter is not a positive finite number.
    #[error("flow over a bump: {name} must be a positive finite number, got {value}")]
    NotPositive {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
    },
}

/// Exact steady flow over the SWASHES bump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BumpSolution {
    q: f64,
    g: f64,
    h_out: f64,
    h_critical: f64,
    regime: FlowRegime,
}

/// Which root of the Bernoulli cubic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Branch {
    Subcritical,
    Supercritical,
}

impl BumpSolution {
    /// The SWASHES case `case` with gravity `g`. A non-positive or non-finite `g` gives NaN
    /// depths (use [`BumpSolution::from_flow`] to get an error instead).
    pub fn new(case: BumpCase, g: f64) -> Self {
        Self::build(case.discharge(), case.outlet_depth(), g)
    }

    /// Flow of discharge `q` (m²/s) with outlet depth `h_out` (m) and gravity `g` (m/s²).
    pub fn from_flow(q: f64, h_out: f64, g: f64) -> Result<Self, BumpError> {
        for (name, value) in [
            ("discharge q", q),
            ("outlet depth", h_out),
            ("gravity g", g),
        ] {
            if !(value > 0.0 && value.is_finite()) {
                return Err(BumpError::NotPositive { name, value });
            }
        }
        Ok(Self::build(q, h_out, g))
    }

    fn build(q: f64, h_out: f64, g: f64) -> Self {
        let h_critical = (q * q / g).cbrt();
        let mut sol = BumpSolution {
            q,
            g,
            h_out,
            h_critical,
            regime: FlowRegime::Subcritical { head: f64::NAN },
        };
        let e_critical = 1.5 * h_critical;
        let head_out = sol.energy(h_out);
        if head_out - BUMP_HEIGHT >= e_critical && h_out >= h_critical {
            sol.regime = FlowRegime::Subcritical { head: head_out };
            return sol;
        }
        let head = e_critical + BUMP_HEIGHT;
        sol.regime = FlowRegime::Transcritical { head };
        if !(h_out > h_critical) {
            return sol;
        }
        // Downstream subcritical branch exists where head_out − b ≥ E_c, i.e. beyond x_min.
        let b_min = head_out - e_critical; // in (0, 0.2) here
        let x_min = BUMP_TOP + ((BUMP_HEIGHT - b_min) / 0.05).sqrt();
        let jump = |x: f64| {
            let b = Self::bed(x);
            let h1 = sol.branch_depth(head - b, Branch::Supercritical);
            let h2 = sol.branch_depth(head_out - b, Branch::Subcritical);
            sol.conjugate_depth(h1) - h2
        };
        if !(jump(BUMP_END) < 0.0) {
            return sol; // the jump is swept out of the bump: supercritical outflow
        }
        let (mut lo, mut hi) = (x_min, BUMP_END); // jump(lo) > 0 > jump(hi)
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if !(mid > lo && mid < hi) {
                break;
            }
            if jump(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        sol.regime = FlowRegime::TranscriticalShock {
            head_upstream: head,
            head_downstream: head_out,
            shock: 0.5 * (lo + hi),
        };
        sol
    }

    /// Bed elevation b(x) = 0.2 − 0.05 (x − 10)² on 8 < x < 12, 0 elsewhere (m).
    #[inline]
    pub fn bed(x: f64) -> f64 {
        if x > BUMP_START && x < BUMP_END {
            BUMP_HEIGHT - 0.05 * (x - BUMP_TOP) * (x - BUMP_TOP)
        } else {
            0.0
        }
    }

    /// Specific energy q²/(2 g h²) + h (m).
    #[inline]
    fn energy(&self, h: f64) -> f64 {
        self.q * self.q / (2.0 * self.g * h * h) + h
    }

    /// Depth conjugate to h₁ across a steady hydraulic jump.
    fn conjugate_depth(&self, h1: f64) -> f64 {
        let froude2 = self.q * self.q / (self.g * h1 * h1 * h1);
        0.5 * h1 * ((1.0 + 8.0 * froude2).sqrt() - 1.0)
    }

    /// Root of E(h) = `energy` on `branch` (energy below E_c is treated as E_c).
    #[inline]
    fn branch_depth(&self, energy: f64, branch: Branch) -> f64 {
        let hc = self.h_critical;
        let e = energy / hc;
        let cos_phi = (1.0 - 27.0 / (4.0 * e * e * e)).clamp(-1.0, 1.0);
        let phi = cos_phi.acos();
        let mut h = match branch {
            Branch::Subcritical => hc * e / 3.0 * (1.0 + 2.0 * (phi / 3.0).cos()),
            Branch::Supercritical => hc * e / 3.0 * (1.0 + 2.0 * ((phi - 2.0 * PI) / 3.0).cos()),
        };
        // Newton polish on E(h) − energy, rejected if it leaves the branch or does not help.
        for _ in 0..3 {
            let residual = self.energy(h) - energy;
            let slope = 1.0 - (hc / h).powi(3);
            let next = h - residual / slope;
            let on_branch = match branch {
                Branch::Subcritical => next >= hc,
                Branch::Supercritical => next > 0.0 && next <= hc,
            };
            if !on_branch || !((self.energy(next) - energy).abs() < residual.abs()) {
                break;
            }
            h = next;
        }
        h
    }

    /// Water depth h(x) (m). Outside [0, 25] the flat-bed values extend the solution.
    #[inline]
    pub fn depth(&self, x: f64) -> f64 {
        let b = Self::bed(x);
        match self.regime {
            FlowRegime::Subcritical { head } => self.branch_depth(head - b, Branch::Subcritical),
            FlowRegime::Transcritical { head } => {
                let branch = if x <= BUMP_TOP {
                    Branch::Subcritical
                } else {
                    Branch::Supercritical
                };
                self.branch_depth(head - b, branch)
            }
            FlowRegime::TranscriticalShock {
                head_upstream,
                head_downstream,
                shock,
            } => {
                if x <= BUMP_TOP {
                    self.branch_depth(head_upstream - b, Branch::Subcritical)
                } else if x < shock {
                    self.branch_depth(head_upstream - b, Branch::Supercritical)
                } else {
                    self.branch_depth(head_downstream - b, Branch::Subcritical)
                }
            }
        }
    }

    /// Velocity q/h(x) (m/s).
    #[inline]
    pub fn velocity(&self, x: f64) -> f64 {
        self.q / self.depth(x)
    }

    /// Free-surface elevation b(x) + h(x) (m).
    pub fn free_surface(&self, x: f64) -> f64 {
        Self::bed(x) + self.depth(x)
    }

    /// Hydraulic-jump position x_s, if there is one.
    pub fn shock_position(&self) -> Option<f64> {
        match self.regime {
            FlowRegime::TranscriticalShock { shock, .. } => Some(shock),
            _ => None,
        }
    }

    /// Depths just upstream (supercritical) and just downstream (subcritical) of the jump.
    pub fn shock_depths(&self) -> Option<(f64, f64)> {
        match self.regime {
            FlowRegime::TranscriticalShock {
                head_upstream,
                head_downstream,
                shock,
            } => {
                let b = Self::bed(shock);
                Some((
                    self.branch_depth(head_upstream - b, Branch::Supercritical),
                    self.branch_depth(head_downstream - b, Branch::Subcritical),
                ))
            }
            _ => None,
        }
    }

    /// Regime found, with its Bernoulli heads.
    pub fn regime(&self) -> FlowRegime {
        self.regime
    }

    /// Discharge per unit width q (m²/s).
    pub fn discharge(&self) -> f64 {
        self.q
    }

    /// Outlet depth given at construction (m); the exact outlet depth is `depth(25.0)`.
    pub fn outlet_depth(&self) -> f64 {
        self.h_out
    }

    /// Critical depth h_c = (q²/g)^{1/3} (m).
    pub fn critical_depth(&self) -> f64 {
        self.h_critical
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    fn head(sol: &BumpSolution, x: f64) -> f64 {
        let h = sol.depth(x);
        sol.q * sol.q / (2.0 * G * h * h) + h + BumpSolution::bed(x)
    }

    fn froude(sol: &BumpSolution, x: f64) -> f64 {
        let h = sol.depth(x);
        sol.q / (h * (G * h).sqrt())
    }

    fn xs(n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| 25.0 * i as f64 / n as f64)
    }

    #[test]
    fn subcritical_bernoulli() {
        let sol = BumpSolution::new(BumpCase::Subcritical, G);
        let c = match sol.regime() {
            FlowRegime::Subcritical { head } => head,
            r => panic!("expected subcritical, got {r:?}"),
        };
        assert!((sol.depth(25.0) - 2.0).abs() < 1e-12);
        for x in xs(2500) {
            assert!((head(&sol, x) - c).abs() < 1e-10, "x={x}");
            assert!(froude(&sol, x) < 1.0);
        }
        eprintln!(
            "subcritical: C={c:.12}, h(10)={:.12}, h(0)={:.12}",
            sol.depth(10.0),
            sol.depth(0.0)
        );
    }

    #[test]
    fn transcritical_bernoulli() {
        let sol = BumpSolution::new(BumpCase::Transcritical, G);
        let c = match sol.regime() {
            FlowRegime::Transcritical { head } => head,
            r => panic!("expected transcritical, got {r:?}"),
        };
        assert!(sol.shock_position().is_none());
        let hc = sol.critical_depth();
        assert!((c - (1.5 * hc + 0.2)).abs() < 1e-15);
        // At the top the two branches meet at h_c (double root: accuracy ~ √ε).
        assert!(
            (sol.depth(10.0) - hc).abs() < 1e-7,
            "{} {hc}",
            sol.depth(10.0)
        );
        for x in xs(2500) {
            assert!((head(&sol, x) - c).abs() < 1e-10, "x={x}");
            let fr = froude(&sol, x);
            if x < 9.99 {
                assert!(fr < 1.0, "x={x} Fr={fr}");
            } else if x > 10.01 {
                assert!(fr > 1.0, "x={x} Fr={fr}");
            }
        }
        // Depth is continuous through the critical point.
        let (a, b) = (sol.depth(10.0 - 1e-9), sol.depth(10.0 + 1e-9));
        assert!((a - b).abs() < 1e-6, "{a} {b}");
        eprintln!(
            "transcritical: hc={hc:.12}, C={c:.12}, h(0)={:.12}, h(25)={:.12}",
            sol.depth(0.0),
            sol.depth(25.0)
        );
    }

    #[test]
    fn transcritical_shock() {
        let sol = BumpSolution::new(BumpCase::TranscriticalShock, G);
        let (c_up, c_down, x_s) = match sol.regime() {
            FlowRegime::TranscriticalShock {
                head_upstream,
                head_downstream,
                shock,
            } => (head_upstream, head_downstream, shock),
            r => panic!("expected a jump, got {r:?}"),
        };
        assert_eq!(sol.shock_position(), Some(x_s));
        for x in xs(2500) {
            let c = if x < x_s { c_up } else { c_down };
            assert!((head(&sol, x) - c).abs() < 1e-10, "x={x}");
        }
        assert!((sol.depth(25.0) - 0.33).abs() < 1e-12);
        let (h1, h2) = sol.shock_depths().unwrap();
        let (q, g) = (sol.q, G);
        // Mass flux h u is q on both sides by construction; check via the sampled velocities.
        let (u1, u2) = (q / h1, q / h2);
        assert!((h1 * u1 - h2 * u2).abs() < 1e-10);
        // Momentum flux h u² + g h²/2 continuous across the jump.
        let m1 = h1 * u1 * u1 + 0.5 * g * h1 * h1;
        let m2 = h2 * u2 * u2 + 0.5 * g * h2 * h2;
        assert!((m1 - m2).abs() < 1e-10, "momentum fluxes {m1} vs {m2}");
        assert!(h1 < sol.critical_depth() && h2 > sol.critical_depth());
        // The sampled profile agrees with the jump depths on either side.
        assert!((sol.depth(x_s - 1e-9) - h1).abs() < 1e-7);
        assert!((sol.depth(x_s + 1e-9) - h2).abs() < 1e-7);
        eprintln!(
            "shock: x_s={x_s:.12}, h1={h1:.12}, h2={h2:.12}, C_up={c_up:.12}, C_down={c_down:.12}, hc={:.12}",
            sol.critical_depth()
        );
        // SWASHES quotes x_s ≈ 11.665 m.
        assert!((x_s - 11.665).abs() < 5e-3, "x_s = {x_s}");
    }

    #[test]
    fn invalid_parameters() {
        assert!(BumpSolution::from_flow(-1.0, 1.0, G).is_err());
        assert!(BumpSolution::from_flow(1.0, 0.0, G).is_err());
        assert!(BumpSolution::from_flow(1.0, 1.0, f64::NAN).is_err());
        let s = BumpSolution::new(BumpCase::TranscriticalShock, -9.81);
        assert!(!s.depth(11.0).is_finite() || s.depth(11.0) >= 0.0);
        // A supercritical outlet depth gives a transcritical flow without a jump.
        let s = BumpSolution::from_flow(1.53, 0.1, G).unwrap();
        assert!(matches!(s.regime(), FlowRegime::Transcritical { .. }));
    }
}
