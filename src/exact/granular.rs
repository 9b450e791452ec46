//! Granular dam break on a uniform incline with Coulomb friction (Mangeney, Heinrich & Roche,
//! *Analytical solution for testing debris avalanche numerical models*, Pure Appl. Geophys.
//! 157, 2000).
//!
//! x is the coordinate along the slope (pointing downhill), h the thickness normal to it, θ the
//! slope angle and δ the bed friction angle. For a flow moving downhill (u > 0) the
//! Savage–Hutter equations with isotropic pressure read
//!
//! ```text
//!   h_t + (h u)_x = 0,
//!   (h u)_t + (h u² + g cosθ h²/2)_x = h m,      m = g sinθ − g cosθ tanδ,
//! ```
//!
//! with a constant acceleration m. At t = 0 the material is at rest with thickness h0 for
//! x < x0 (infinite reservoir) and absent for x > x0.
//!
//! Derivation. In the frame moving with the acceleration m, X = x − x0 − m t²/2, U = u − m t,
//! the source term disappears (u_t + u u_x = U_t + U U_X + m) and the problem is the classical
//! dam break on a dry bed with gravity g cosθ, whose Ritter solution is, with
//! c0 = √(g h0 cosθ), U = (2/3)(X/t + c0), √(g cosθ h) = (2c0 − X/t)/3 for −c0 t < X < 2c0 t.
//! Going back with X/t = ξ − m t/2, ξ = (x − x0)/t:
//!
//! ```text
//!   rear  x_r(t) = x0 + m t²/2 − c0 t,          front x_f(t) = x0 + m t²/2 + 2 c0 t,
//!   h = (2 c0 − ξ + m t/2)² / (9 g cosθ),       u = (2/3)(ξ + c0 + m t)     (x_r < x < x_f),
//!   h = h0, u = m t (x ≤ x_r),                  h = 0, u = 0 (x ≥ x_f).
//! ```
//!
//! In the fan ξ + c0 + m t ≥ 3mt/2, so u ≥ 0 everywhere when m ≥ 0 (δ ≤ θ) and the friction
//! term has the assumed sign: the solution is then exact. For δ > θ (m < 0) the formulas are
//! still returned but they are **not** a solution of the Coulomb problem (the material upslope
//! would be pushed uphill by friction); check [`GranularDamBreak::friction_consistent`].

/// Dam break of a granular mass on an incline with Coulomb friction (Mangeney et al. 2000).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GranularDamBreak {
    /// Initial thickness of the reservoir, normal to the slope (m).
    pub h0: f64,
    /// Slope angle θ (radians, positive downhill in +x).
    pub theta: f64,
    /// Bed friction angle δ (radians).
    pub delta: f64,
    /// Dam position along the slope (m).
    pub x0: f64,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
}

impl GranularDamBreak {
    /// Net acceleration along the slope m = g sinθ − g cosθ tanδ (m/s²).
    pub fn acceleration(&self) -> f64 {
        self.g * self.theta.sin() - self.g * self.theta.cos() * self.delta.tan()
    }

    /// Wave speed c0 = √(g h0 cosθ) of the reservoir (m/s).
    pub fn wave_speed(&self) -> f64 {
        (self.g * self.h0 * self.theta.cos()).sqrt()
    }

    /// Whether the solution is exact for Coulomb friction, i.e. m ≥ 0 (δ ≤ θ).
    pub fn friction_consistent(&self) -> bool {
        self.acceleration() >= 0.0
    }

    /// Front position x0 + m t²/2 + 2 c0 t (m).
    pub fn front(&self, t: f64) -> f64 {
        self.x0 + 0.5 * self.acceleration() * t * t + 2.0 * self.wave_speed() * t
    }

    /// Rear of the fan (head of the rarefaction) x0 + m t²/2 − c0 t (m).
    pub fn rear(&self, t: f64) -> f64 {
        self.x0 + 0.5 * self.acceleration() * t * t - self.wave_speed() * t
    }

    /// Thickness h(x, t) normal to the slope (m). For t ≤ 0 the initial condition.
    #[inline]
    pub fn depth(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).0
    }

    /// Velocity u(x, t) along the slope (m/s); 0 where the bed is bare.
    #[inline]
    pub fn velocity(&self, x: f64, t: f64) -> f64 {
        self.state(x, t).1
    }

    /// (thickness, velocity) at (x, t).
    #[inline]
    pub fn state(&self, x: f64, t: f64) -> (f64, f64) {
        if !(t > 0.0) {
            return if x <= self.x0 {
                (self.h0, 0.0)
            } else {
                (0.0, 0.0)
            };
        }
        let m = self.acceleration();
        let c0 = self.wave_speed();
        let g_normal = self.g * self.theta.cos();
        // Similarity variable in the accelerating frame.
        let s = (x - self.x0) / t - 0.5 * m * t;
        if s <= -c0 {
            (self.h0, m * t)
        } else if s < 2.0 * c0 {
            let c = (2.0 * c0 - s) / 3.0;
            (c * c / g_normal, 2.0 / 3.0 * (s + c0) + m * t)
        } else {
            (0.0, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::riemann::dam_break;
    use super::*;

    const G: f64 = 9.81;

    fn example() -> GranularDamBreak {
        GranularDamBreak {
            h0: 1.0,
            theta: 30f64.to_radians(),
            delta: 20f64.to_radians(),
            x0: 3.0,
            g: G,
        }
    }

    #[test]
    fn closed_form_matches_brief() {
        let d = example();
        let m = d.acceleration();
        let c0 = d.wave_speed();
        let gc = G * d.theta.cos();
        let t = 1.3;
        for i in 0..=1000 {
            let x = d.rear(t) - 1.0 + (d.front(t) - d.rear(t) + 2.0) * i as f64 / 1000.0;
            let xi = (x - d.x0) / t;
            let (h, u) = d.state(x, t);
            if x > d.rear(t) && x < d.front(t) {
                let he = (2.0 * c0 - xi + 0.5 * m * t).powi(2) / (9.0 * gc);
                let ue = 2.0 / 3.0 * (xi + c0 + m * t);
                assert!((h - he).abs() < 1e-12 && (u - ue).abs() < 1e-12);
                assert!(u >= 0.0);
            }
        }
        // Continuity at the rear (h0, m t) and at the front (0, front speed).
        let (hr, ur) = d.state(d.rear(t) + 1e-10, t);
        assert!((hr - d.h0).abs() < 1e-9 && (ur - m * t).abs() < 1e-9);
        let (hf, uf) = d.state(d.front(t) - 1e-10, t);
        assert!(hf < 1e-12 && (uf - (m * t + 2.0 * c0)).abs() < 1e-9);
        assert!(d.friction_consistent());
    }

    #[test]
    fn pde_residual_in_fan() {
        let d = example();
        let m = d.acceleration();
        let gc = G * d.theta.cos();
        // Conserved variables (h, h u) and fluxes (h u, h u² + g cosθ h²/2).
        let fields = |x: f64, t: f64| {
            let (h, u) = d.state(x, t);
            ([h, h * u], [h * u, h * u * u + 0.5 * gc * h * h])
        };
        let mut worst = [0.0_f64; 2];
        for it in 1..=5 {
            let t = 0.4 * it as f64;
            let (r, f) = (d.rear(t), d.front(t));
            for i in 1..100 {
                let x = r + (f - r) * i as f64 / 100.0;
                let res = |e: f64| {
                    let h = d.depth(x, t);
                    let (qa, _) = fields(x, t + e);
                    let (qb, _) = fields(x, t - e);
                    let (_, fa) = fields(x + e, t);
                    let (_, fb) = fields(x - e, t);
                    let mass = (qa[0] - qb[0] + fa[0] - fb[0]) / (2.0 * e);
                    let mom = (qa[1] - qb[1] + fa[1] - fb[1]) / (2.0 * e) - h * m;
                    [mass, mom]
                };
                let coarse = res(1e-2 * (f - r) / 100.0);
                let fine = res(1e-4 * (f - r) / 100.0);
                for k in 0..2 {
                    worst[k] = worst[k].max(fine[k].abs());
                    assert!(
                        fine[k].abs() < 1e-6,
                        "eq {k} at x={x}, t={t}: {:e}",
                        fine[k]
                    );
                    assert!(fine[k].abs() <= coarse[k].abs() + 1e-9);
                }
            }
        }
        eprintln!("granular: worst FD residuals in the fan {worst:?}");
    }

    #[test]
    fn reduces_to_ritter_without_slope_and_friction() {
        let d = GranularDamBreak {
            h0: 2.0,
            theta: 0.0,
            delta: 0.0,
            x0: -1.0,
            g: G,
        };
        assert_eq!(d.acceleration(), 0.0);
        for t in [0.0, 0.5, 2.0] {
            for i in 0..=500 {
                let x = -20.0 + 40.0 * i as f64 / 500.0;
                let (h, u) = d.state(x, t);
                let r = dam_break(2.0, 0.0, G, -1.0, x, t);
                assert!(
                    (h - r.h).abs() < 1e-12 && (u - r.u).abs() < 1e-12,
                    "x={x} t={t}"
                );
            }
        }
    }
}
