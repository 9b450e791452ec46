//! Thacker's planar oscillation in a paraboloid (W. C. Thacker, J. Fluid Mech. 107, 1981), in the
//! form of SWASHES §4.2.2 (Delestre et al., *SWASHES: a compilation of shallow water analytic
//! solutions for hydraulic and environmental studies*, 2013).
//!
//! Domain [0, L]², centre (L/2, L/2); write X = x − L/2, Y = y − L/2, r² = X² + Y². The bed is
//! the paraboloid
//!
//! ```text
//!   b(x, y) = −h0 (1 − r²/a²)          (b = −h0 at the centre, b = 0 on the circle r = a,
//!                                        positive outside it; valid on the whole plane)
//! ```
//!
//! and, with ω = √(2 g h0)/a, the exact frictionless solution is
//!
//! ```text
//!   h(x, y, t) = max(0, η h0/a² (2 X cos ωt + 2 Y sin ωt − η) − b(x, y)),
//!   u = −η ω sin ωt,   v = η ω cos ωt        (in the wet region; 0 where h = 0).
//! ```
//!
//! Derivation / check. Expanding, h = (h0/a²) (a² − (X − η cos ωt)² − (Y − η sin ωt)²): the wet
//! region is a disc of radius a whose centre turns on the circle of radius η around the
//! basin centre, the free surface b + h = η h0/a² (2 X cos ωt + 2 Y sin ωt − η) is a plane, and
//! the volume is always π a² h0 / 2.
//! * Mass: u and v do not depend on x, y, so h_t + (h u)_x + (h v)_y = h_t + u h_x + v h_y, and
//!   with h_x = 2h0 (η cos ωt − X)/a², h_y = 2h0 (η sin ωt − Y)/a²,
//!   h_t = 2 η h0 ω (−X sin ωt + Y cos ωt)/a², the sum vanishes identically.
//! * Momentum (non-conservative form u_t + u u_x + v u_y + g (h + b)_x = 0):
//!   u_t = −η ω² cos ωt and g (h + b)_x = 2 g η h0 cos ωt / a², which cancel exactly when
//!   ω² = 2 g h0/a²; likewise for v.
//!
//! The unit tests check these identities numerically (finite-difference residuals of the
//! conservative equations), the constancy of the volume and the period 2π/ω.

use std::f64::consts::PI;

/// Thacker's planar-surface oscillation in a paraboloid of revolution (SWASHES §4.2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThackerPlanar {
    /// Radius of the circle where the bed crosses 0, i.e. of the wet disc (m).
    pub a: f64,
    /// Depth of the bed below 0 at the basin centre (m).
    pub h0: f64,
    /// Radius of the circle travelled by the centre of the wet disc (m).
    pub eta: f64,
    /// Side of the square domain [0, L]²; the basin centre is (L/2, L/2) (m).
    pub l: f64,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
}

impl Default for ThackerPlanar {
    /// The SWASHES values: a = 1 m, h0 = 0.1 m, η = 0.5 m, L = 4 m, g = 9.81 m/s².
    fn default() -> Self {
        ThackerPlanar {
            a: 1.0,
            h0: 0.1,
            eta: 0.5,
            l: 4.0,
            g: 9.81,
        }
    }
}

impl ThackerPlanar {
    /// Angular frequency ω = √(2 g h0)/a (rad/s).
    pub fn omega(&self) -> f64 {
        (2.0 * self.g * self.h0).sqrt() / self.a
    }

    /// Period 2π/ω (s).
    pub fn period(&self) -> f64 {
        2.0 * PI / self.omega()
    }

    /// Bed elevation b(x, y) = −h0 (1 − r²/a²) (m), r measured from (L/2, L/2).
    #[inline]
    pub fn bed(&self, x: f64, y: f64) -> f64 {
        let dx = x - 0.5 * self.l;
        let dy = y - 0.5 * self.l;
        -self.h0 * (1.0 - (dx * dx + dy * dy) / (self.a * self.a))
    }

    /// Centre of the wet disc at time t: (L/2 + η cos ωt, L/2 + η sin ωt).
    pub fn wet_centre(&self, t: f64) -> [f64; 2] {
        let (s, c) = (self.omega() * t).sin_cos();
        [0.5 * self.l + self.eta * c, 0.5 * self.l + self.eta * s]
    }

    /// Water depth h(x, y, t) (m), 0 outside the wet disc.
    #[inline]
    pub fn depth(&self, x: f64, y: f64, t: f64) -> f64 {
        let (s, c) = (self.omega() * t).sin_cos();
        let dx = x - 0.5 * self.l;
        let dy = y - 0.5 * self.l;
        let surface =
            self.eta * self.h0 / (self.a * self.a) * (2.0 * dx * c + 2.0 * dy * s - self.eta);
        let h = surface - self.bed(x, y);
        if h > 0.0 {
            h
        } else {
            0.0
        }
    }

    /// Free-surface elevation b + h (m); equals the bed outside the wet disc.
    pub fn free_surface(&self, x: f64, y: f64, t: f64) -> f64 {
        self.bed(x, y) + self.depth(x, y, t)
    }

    /// Velocity [u, v] = η ω [−sin ωt, cos ωt] in the wet disc, [0, 0] outside (m/s).
    #[inline]
    pub fn velocity(&self, x: f64, y: f64, t: f64) -> [f64; 2] {
        if self.depth(x, y, t) > 0.0 {
            let w = self.omega();
            let (s, c) = (w * t).sin_cos();
            [-self.eta * w * s, self.eta * w * c]
        } else {
            [0.0, 0.0]
        }
    }

    /// Water volume π a² h0 / 2 (m³), constant in time.
    pub fn volume(&self) -> f64 {
        0.5 * PI * self.a * self.a * self.h0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Conservative residuals (mass, x-momentum, y-momentum) at (x, y, t) with central
    /// differences of step d in x, y and t.
    fn residuals(th: &ThackerPlanar, x: f64, y: f64, t: f64, d: f64) -> [f64; 3] {
        let g = th.g;
        let q = |x: f64, y: f64, t: f64| {
            let h = th.depth(x, y, t);
            let [u, v] = th.velocity(x, y, t);
            (h, h * u, h * v)
        };
        let fx = |x: f64, y: f64, t: f64| {
            let h = th.depth(x, y, t);
            let [u, v] = th.velocity(x, y, t);
            (h * u, h * u * u + 0.5 * g * h * h, h * u * v)
        };
        let fy = |x: f64, y: f64, t: f64| {
            let h = th.depth(x, y, t);
            let [u, v] = th.velocity(x, y, t);
            (h * v, h * u * v, h * v * v + 0.5 * g * h * h)
        };
        let dt = |a: (f64, f64, f64), b: (f64, f64, f64)| {
            [
                (a.0 - b.0) / (2.0 * d),
                (a.1 - b.1) / (2.0 * d),
                (a.2 - b.2) / (2.0 * d),
            ]
        };
        let qt = dt(q(x, y, t + d), q(x, y, t - d));
        let fxx = dt(fx(x + d, y, t), fx(x - d, y, t));
        let fyy = dt(fy(x, y + d, t), fy(x, y - d, t));
        let h = th.depth(x, y, t);
        let bx = (th.bed(x + d, y) - th.bed(x - d, y)) / (2.0 * d);
        let by = (th.bed(x, y + d) - th.bed(x, y - d)) / (2.0 * d);
        [
            qt[0] + fxx[0] + fyy[0],
            qt[1] + fxx[1] + fyy[1] + g * h * bx,
            qt[2] + fxx[2] + fyy[2] + g * h * by,
        ]
    }

    #[test]
    fn satisfies_shallow_water_equations() {
        let th = ThackerPlanar::default();
        let period = th.period();
        let mut worst = [0.0_f64; 3];
        let mut checked = 0;
        for it in 0..7 {
            let t = period * (0.05 + 0.13 * it as f64);
            for i in 0..40 {
                for j in 0..40 {
                    let x = 0.5 + 3.0 * i as f64 / 39.0;
                    let y = 0.5 + 3.0 * j as f64 / 39.0;
                    // Stay off the shoreline (where max(0, ·) has a kink) by more than the
                    // stencil, in space and time.
                    let c = th.wet_centre(t);
                    let r = ((x - c[0]).powi(2) + (y - c[1]).powi(2)).sqrt();
                    if r > 0.95 * th.a {
                        continue;
                    }
                    checked += 1;
                    let coarse = residuals(&th, x, y, t, 1e-2);
                    let fine = residuals(&th, x, y, t, 1e-4);
                    for k in 0..3 {
                        worst[k] = worst[k].max(fine[k].abs());
                        // Tends to 0 with the step (O(d²) truncation in t), below 1e-6.
                        assert!(
                            fine[k].abs() < 1e-6,
                            "eq {k} at ({x},{y},{t}): {:e}",
                            fine[k]
                        );
                        assert!(
                            fine[k].abs() <= coarse[k].abs() + 1e-10,
                            "eq {k}: residual did not shrink ({:e} -> {:e})",
                            coarse[k],
                            fine[k]
                        );
                    }
                }
            }
        }
        eprintln!("Thacker: {checked} wet points, worst FD residuals (d=1e-4) {worst:?}");
        assert!(checked > 1000);
    }

    #[test]
    fn volume_is_constant() {
        let th = ThackerPlanar::default();
        let n = 2000;
        let dx = th.l / n as f64;
        let exact = th.volume();
        for k in 0..6 {
            let t = th.period() * k as f64 / 5.3;
            let mut v = 0.0;
            for i in 0..n {
                let x = (i as f64 + 0.5) * dx;
                for j in 0..n {
                    let y = (j as f64 + 0.5) * dx;
                    v += th.depth(x, y, t);
                }
            }
            v *= dx * dx;
            let rel = (v - exact).abs() / exact;
            eprintln!("Thacker volume at t={t:.4}: {v:.12} (exact {exact:.12}), rel {rel:e}");
            assert!(rel < 1e-6, "relative volume error {rel:e}");
        }
    }

    #[test]
    fn periodic_in_time() {
        let th = ThackerPlanar::default();
        let p = th.period();
        assert!((p - 2.0 * PI / (2.0_f64 * 9.81 * 0.1).sqrt()).abs() < 1e-14);
        for i in 0..50 {
            let x = 0.8 + 2.4 * (i as f64 / 49.0);
            let y = 3.2 - 2.4 * ((i * 7 % 50) as f64 / 49.0);
            let t = 0.37 * i as f64;
            let (h1, h2) = (th.depth(x, y, t), th.depth(x, y, t + p));
            assert!((h1 - h2).abs() < 1e-12);
            let (v1, v2) = (th.velocity(x, y, t), th.velocity(x, y, t + 3.0 * p));
            if h1 > 1e-9 {
                assert!((v1[0] - v2[0]).abs() < 1e-12 && (v1[1] - v2[1]).abs() < 1e-12);
            }
        }
        // At t = 0 the wet disc is centred at (L/2 + η, L/2).
        assert!((th.depth(2.5, 2.0, 0.0) - th.h0).abs() < 1e-15);
        assert_eq!(th.depth(2.5 + 1.0001, 2.0, 0.0), 0.0);
        assert!(th.depth(2.5 + 0.9999, 2.0, 0.0) > 0.0);
    }
}
