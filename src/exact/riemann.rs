//! Exact Riemann solver of the one-dimensional shallow-water equations
//!
//! ```text
//!   h_t + (h u)_x = 0,      (h u)_t + (h u² + g h²/2)_x = 0,      (h v)_t + (h u v)_x = 0,
//! ```
//!
//! following E. F. Toro, *Shock-capturing methods for free-surface shallow flows* (Wiley 2001),
//! chapters 5 and 6. The initial data are a left state (h_L, u_L) for x < x0 and a right state
//! (h_R, u_R) for x > x0; the solution is self-similar in ξ = (x − x0)/t.
//!
//! **Wet–wet case** (both depths positive, no dry bed created). The star depth h* is the root of
//! the depth function (Toro eq. 5.4–5.6, with c_K = √(g h_K))
//!
//! ```text
//!   f(h) = f_L(h) + f_R(h) + u_R − u_L,
//!   f_K(h) = 2 (√(g h) − c_K)                          if h ≤ h_K (rarefaction),
//!   f_K(h) = (h − h_K) √(g (h + h_K) / (2 h h_K))       if h > h_K (shock),
//! ```
//!
//! and u* = (u_L + u_R)/2 + (f_R(h*) − f_L(h*))/2. f is increasing and concave, so Newton's
//! method started from the two-rarefaction depth h₀ = ((c_L + c_R)/2 − (u_R − u_L)/4)²/g (an
//! upper bound of h*, exact when both waves are rarefactions) converges monotonically after its
//! first step; every step is kept inside the bracket (0, h₀] and replaced by bisection whenever it
//! would leave it, so the iteration cannot fail.
//!
//! * Shock on the left: speed S_L = u_L − √(g h* (h* + h_L) / (2 h_L)); on the right
//!   S_R = u_R + √(g h* (h* + h_R) / (2 h_R)) (Toro eq. 5.20–5.23).
//! * Left rarefaction: head u_L − c_L, tail u* − c*; inside it (Toro eq. 5.30)
//!   u = (u_L + 2 c_L + 2 ξ)/3, c = (u_L + 2 c_L − ξ)/3, h = c²/g.
//! * Right rarefaction: head u_R + c_R, tail u* + c*; inside it
//!   u = (u_R − 2 c_R + 2 ξ)/3, c = (−u_R + 2 c_R + ξ)/3.
//!
//! **Dry cases** (Toro §6.3–6.4). Right bed dry: a single left rarefaction from u_L − c_L to the
//! wet/dry front u_L + 2 c_L (the Ritter solution when u_L = 0). Left bed dry: mirror image, front
//! at u_R − 2 c_R. Both wet but u_R − u_L ≥ 2 (c_L + c_R) (depth positivity condition violated):
//! two rarefactions pull apart and leave a dry region between the fronts u_L + 2 c_L and
//! u_R − 2 c_R.
//!
//! Conventions: depths h ≤ 0 (and NaN) are treated as dry; a dry region carries velocity 0. The
//! tangential velocity v is a passive scalar advected with the flow: it takes the left value left
//! of the contact ξ = u* and the right value right of it ([`RiemannSolution::sample_passive`]).
//!
//! Use [`RiemannSolution::new`] once, then [`RiemannSolution::sample`] at every cell: sampling
//! costs a few comparisons and at most one division.

/// A shallow-water state: depth `h` (m) and normal velocity `u` (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwState {
    /// Water depth (m).
    pub h: f64,
    /// Velocity (m/s).
    pub u: f64,
}

impl SwState {
    /// The dry state (h = 0, u = 0).
    pub const DRY: SwState = SwState { h: 0.0, u: 0.0 };

    /// A state from depth and velocity.
    pub fn new(h: f64, u: f64) -> Self {
        SwState { h, u }
    }

    /// The same state seen in the mirrored frame x → −x (velocity reversed).
    pub fn mirrored(self) -> Self {
        SwState {
            h: self.h,
            u: -self.u,
        }
    }

    /// Mass flux h u (m²/s).
    pub fn mass_flux(self) -> f64 {
        self.h * self.u
    }

    /// Momentum flux h u² + g h²/2 (m³/s²).
    pub fn momentum_flux(self, g: f64) -> f64 {
        self.h * self.u * self.u + 0.5 * g * self.h * self.h
    }
}

/// One of the two non-linear waves of the Riemann solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Wave {
    /// A shock moving at `speed` (m/s).
    Shock {
        /// Shock speed.
        speed: f64,
    },
    /// A rarefaction fan between `head` (the edge touching the initial state) and `tail` (the
    /// edge touching the star region, or the wet/dry front when the star region is dry).
    Rarefaction {
        /// Speed of the edge adjacent to the initial state.
        head: f64,
        /// Speed of the edge adjacent to the star region (or of the wet/dry front).
        tail: f64,
    },
    /// No wave on this side: the initial state on this side is dry and merges with the (dry)
    /// star region.
    Absent,
}

/// Which kind of solution the data produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiemannStructure {
    /// Both sides wet and the star region wet.
    Wet,
    /// Right side initially dry: a single left rarefaction ending at a wet/dry front.
    DryRight,
    /// Left side initially dry: a single right rarefaction ending at a wet/dry front.
    DryLeft,
    /// Both sides wet, but the rarefactions pull apart and a dry region opens in the middle.
    DryMiddle,
    /// Both sides dry: nothing happens.
    AllDry,
}

/// The solved Riemann problem: star state, wave structure and speeds, ready to be sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiemannSolution {
    /// Left initial state (depth clamped to ≥ 0).
    pub left: SwState,
    /// Right initial state (depth clamped to ≥ 0).
    pub right: SwState,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
    /// Depth in the star region (0 if the star region is dry).
    pub h_star: f64,
    /// Velocity in the star region (0 if the star region is dry).
    pub u_star: f64,
    /// The left wave.
    pub left_wave: Wave,
    /// The right wave.
    pub right_wave: Wave,
    /// Speed separating material coming from the left from material coming from the right
    /// (u* in the wet case, the wet/dry front otherwise, the middle of the dry region when a dry
    /// bed opens).
    pub contact_speed: f64,
    /// Kind of solution.
    pub structure: RiemannStructure,
    /// Newton/bisection iterations spent on h* (0 for the dry cases).
    pub iterations: u32,
    c_left: f64,
    c_right: f64,
}

/// Depth function f_K(h) of Toro eq. 5.5 and its derivative.
#[inline]
fn depth_function(h: f64, h_k: f64, c_k: f64, g: f64) -> (f64, f64) {
    if h <= h_k {
        let c = (g * h).sqrt();
        (2.0 * (c - c_k), g / c)
    } else {
        let s = (0.5 * g * (h + h_k) / (h * h_k)).sqrt();
        let f = (h - h_k) * s;
        let df = s - g * (h - h_k) / (4.0 * h * h * s);
        (f, df)
    }
}

impl RiemannSolution {
    /// Solves the Riemann problem between `left` and `right` with gravity `g` (> 0).
    ///
    /// Never panics; non-finite input gives non-finite output.
    pub fn new(left: SwState, right: SwState, g: f64) -> Self {
        let clamp = |s: SwState| SwState {
            h: if s.h > 0.0 { s.h } else { 0.0 },
            u: s.u,
        };
        let left = clamp(left);
        let right = clamp(right);
        let c_left = (g * left.h).sqrt();
        let c_right = (g * right.h).sqrt();
        let mut sol = RiemannSolution {
            left,
            right,
            g,
            h_star: 0.0,
            u_star: 0.0,
            left_wave: Wave::Absent,
            right_wave: Wave::Absent,
            contact_speed: 0.0,
            structure: RiemannStructure::AllDry,
            iterations: 0,
            c_left,
            c_right,
        };
        let left_wet = left.h > 0.0;
        let right_wet = right.h > 0.0;
        match (left_wet, right_wet) {
            (false, false) => {}
            (true, false) => {
                let front = left.u + 2.0 * c_left;
                sol.structure = RiemannStructure::DryRight;
                sol.left_wave = Wave::Rarefaction {
                    head: left.u - c_left,
                    tail: front,
                };
                sol.contact_speed = front;
            }
            (false, true) => {
                let front = right.u - 2.0 * c_right;
                sol.structure = RiemannStructure::DryLeft;
                sol.right_wave = Wave::Rarefaction {
                    head: right.u + c_right,
                    tail: front,
                };
                sol.contact_speed = front;
            }
            (true, true) => {
                let du = right.u - left.u;
                if du >= 2.0 * (c_left + c_right) {
                    let front_left = left.u + 2.0 * c_left;
                    let front_right = right.u - 2.0 * c_right;
                    sol.structure = RiemannStructure::DryMiddle;
                    sol.left_wave = Wave::Rarefaction {
                        head: left.u - c_left,
                        tail: front_left,
                    };
                    sol.right_wave = Wave::Rarefaction {
                        head: right.u + c_right,
                        tail: front_right,
                    };
                    sol.contact_speed = 0.5 * (front_left + front_right);
                } else {
                    sol.solve_wet(du);
                }
            }
        }
        sol
    }

    /// Wet star region: Newton iteration on the depth function, safeguarded by bisection.
    fn solve_wet(&mut self, du: f64) {
        let (l, r, g) = (self.left, self.right, self.g);
        let (cl, cr) = (self.c_left, self.c_right);
        let total = |h: f64| {
            let (fl, dfl) = depth_function(h, l.h, cl, g);
            let (fr, dfr) = depth_function(h, r.h, cr, g);
            (fl + fr + du, dfl + dfr, fl, fr)
        };
        // Two-rarefaction depth: an upper bound of h* (f(h0) >= 0), while f(0) < 0 here.
        let c0 = 0.5 * (cl + cr) - 0.25 * du;
        let mut hi = c0 * c0 / g;
        let mut lo = 0.0_f64;
        let mut h = hi;
        let mut iterations = 0;
        let (mut fl_star, mut fr_star);
        loop {
            iterations += 1;
            let (f, df, fl, fr) = total(h);
            fl_star = fl;
            fr_star = fr;
            if f == 0.0 || iterations >= 200 {
                break;
            }
            if f < 0.0 {
                lo = h;
            } else {
                hi = h;
            }
            let step = f / df;
            let converged = step.abs() <= 4.0 * f64::EPSILON * h;
            let mut next = h - step;
            if converged {
                next = next.max(lo).min(hi);
            } else if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            h = next;
            if converged || !(hi - lo > 2.0 * f64::EPSILON * hi) {
                let (_, _, fl, fr) = total(h);
                fl_star = fl;
                fr_star = fr;
                break;
            }
        }
        let u = 0.5 * (l.u + r.u) + 0.5 * (fr_star - fl_star);
        let c = (g * h).sqrt();
        self.h_star = h;
        self.u_star = u;
        self.contact_speed = u;
        self.iterations = iterations;
        self.structure = RiemannStructure::Wet;
        self.left_wave = if h > l.h {
            Wave::Shock {
                speed: l.u - (0.5 * g * h * (h + l.h) / l.h).sqrt(),
            }
        } else {
            Wave::Rarefaction {
                head: l.u - cl,
                tail: u - c,
            }
        };
        self.right_wave = if h > r.h {
            Wave::Shock {
                speed: r.u + (0.5 * g * h * (h + r.h) / r.h).sqrt(),
            }
        } else {
            Wave::Rarefaction {
                head: r.u + cr,
                tail: u + c,
            }
        };
    }

    /// The state at ξ = (x − x0)/t.
    #[inline]
    pub fn sample(&self, xi: f64) -> SwState {
        match self.left_wave {
            Wave::Shock { speed } => {
                if xi < speed {
                    return self.left;
                }
            }
            Wave::Rarefaction { head, tail } => {
                if xi < head {
                    return self.left;
                }
                if xi < tail {
                    let riemann = self.left.u + 2.0 * self.c_left;
                    let c = (riemann - xi) / 3.0;
                    return SwState {
                        h: c * c / self.g,
                        u: (riemann + 2.0 * xi) / 3.0,
                    };
                }
            }
            Wave::Absent => {}
        }
        match self.right_wave {
            Wave::Shock { speed } => {
                if xi > speed {
                    return self.right;
                }
            }
            Wave::Rarefaction { head, tail } => {
                if xi > head {
                    return self.right;
                }
                if xi > tail {
                    let riemann = self.right.u - 2.0 * self.c_right;
                    let c = (xi - riemann) / 3.0;
                    return SwState {
                        h: c * c / self.g,
                        u: (riemann + 2.0 * xi) / 3.0,
                    };
                }
            }
            Wave::Absent => {}
        }
        SwState {
            h: self.h_star,
            u: self.u_star,
        }
    }

    /// A passive scalar (e.g. the tangential velocity v) at ξ: `left_value` left of the
    /// contact, `right_value` right of it (the left value on the contact itself).
    #[inline]
    pub fn sample_passive(&self, xi: f64, left_value: f64, right_value: f64) -> f64 {
        if xi <= self.contact_speed {
            left_value
        } else {
            right_value
        }
    }

    /// All wave-edge speeds in increasing order (shock speeds, fan heads and tails, wet/dry
    /// fronts): the points where the sampled solution is not smooth.
    pub fn wave_speeds(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(4);
        match self.left_wave {
            Wave::Shock { speed } => v.push(speed),
            Wave::Rarefaction { head, tail } => {
                v.push(head);
                v.push(tail);
            }
            Wave::Absent => {}
        }
        match self.right_wave {
            Wave::Shock { speed } => v.push(speed),
            Wave::Rarefaction { head, tail } => {
                v.push(tail);
                v.push(head);
            }
            Wave::Absent => {}
        }
        v
    }
}

/// Samples the exact Riemann solution between `left` and `right` at ξ = (x − x0)/t.
///
/// Solves the problem at every call: to sample many points build a [`RiemannSolution`] once.
pub fn riemann_sample(left: SwState, right: SwState, g: f64, xi: f64) -> SwState {
    RiemannSolution::new(left, right, g).sample(xi)
}

/// Exact dam break: still water of depth `h_l` for x < `x0` and `h_r` for x > `x0` at t = 0,
/// state at (`x`, `t`). Ritter's solution when `h_r` = 0, Stoker's otherwise. For t ≤ 0 the
/// initial condition is returned (the left state at x = x0).
pub fn dam_break(h_l: f64, h_r: f64, g: f64, x0: f64, x: f64, t: f64) -> SwState {
    let left = SwState::new(h_l.max(0.0), 0.0);
    let right = SwState::new(h_r.max(0.0), 0.0);
    if !(t > 0.0) {
        return if x <= x0 { left } else { right };
    }
    riemann_sample(left, right, g, (x - x0) / t)
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: f64 = 9.81;

    /// Integral of h over [a, b] at time t for a problem centred at 0, split at the wave
    /// edges, with composite Simpson on each piece (exact for the quadratic fans).
    fn mass(sol: &RiemannSolution, a: f64, b: f64, t: f64) -> f64 {
        let mut cuts = vec![a];
        for s in sol.wave_speeds() {
            let x = s * t;
            if x > a && x < b {
                cuts.push(x);
            }
        }
        cuts.push(b);
        cuts.sort_by(f64::total_cmp);
        let mut total = 0.0;
        for w in cuts.windows(2) {
            let (x0, x1) = (w[0], w[1]);
            let n = 64;
            let dx = (x1 - x0) / n as f64;
            let f = |x: f64| sol.sample(x / t).h;
            // Interior points only at the ends (avoid sampling exactly on a jump).
            let e = 1e-12 * (x1 - x0).max(1e-300);
            let mut s = f(x0 + e) + f(x1 - e);
            for i in 1..n {
                let x = x0 + i as f64 * dx;
                s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(x);
            }
            total += s * dx / 3.0;
        }
        total
    }

    #[test]
    fn ritter_closed_form() {
        let (h0, x0, t) = (2.0, 5.0, 0.7);
        let c0 = (G * h0).sqrt();
        for i in 0..=2000 {
            let x = -10.0 + 30.0 * i as f64 / 2000.0;
            let xi = (x - x0) / t;
            let s = dam_break(h0, 0.0, G, x0, x, t);
            let (h, u) = if xi <= -c0 {
                (h0, 0.0)
            } else if xi < 2.0 * c0 {
                ((2.0 * c0 - xi).powi(2) / (9.0 * G), 2.0 / 3.0 * (xi + c0))
            } else {
                (0.0, 0.0)
            };
            assert!((s.h - h).abs() < 1e-12, "x={x}: h {} vs {h}", s.h);
            assert!((s.u - u).abs() < 1e-12, "x={x}: u {} vs {u}", s.u);
        }
        let sol = RiemannSolution::new(SwState::new(h0, 0.0), SwState::DRY, G);
        assert_eq!(sol.structure, RiemannStructure::DryRight);
        match sol.left_wave {
            Wave::Rarefaction { head, tail } => {
                assert!((head + c0).abs() < 1e-12);
                assert!((tail - 2.0 * c0).abs() < 1e-12);
            }
            w => panic!("expected a rarefaction, got {w:?}"),
        }
    }

    #[test]
    fn stoker_rankine_hugoniot_and_invariant() {
        let (hl, hr) = (1.0, 0.1);
        let sol = RiemannSolution::new(SwState::new(hl, 0.0), SwState::new(hr, 0.0), G);
        assert_eq!(sol.structure, RiemannStructure::Wet);
        let star = SwState::new(sol.h_star, sol.u_star);
        let right = sol.right;
        let s = match sol.right_wave {
            Wave::Shock { speed } => speed,
            w => panic!("expected a right shock, got {w:?}"),
        };
        eprintln!(
            "Stoker hl=1 hr=0.1: h*={:.15} u*={:.15} S={:.15} ({} iterations)",
            sol.h_star, sol.u_star, s, sol.iterations
        );
        // Rankine–Hugoniot: S [h] = [h u], S [h u] = [h u² + g h²/2].
        let mass = s * (star.h - right.h) - (star.mass_flux() - right.mass_flux());
        let mom = s * (star.mass_flux() - right.mass_flux())
            - (star.momentum_flux(G) - right.momentum_flux(G));
        assert!(mass.abs() < 1e-10, "mass RH residual {mass:e}");
        assert!(mom.abs() < 1e-10, "momentum RH residual {mom:e}");
        // Riemann invariant u + 2c through the left rarefaction.
        let inv_l = sol.left.u + 2.0 * (G * hl).sqrt();
        let inv_s = star.u + 2.0 * (G * star.h).sqrt();
        assert!((inv_l - inv_s).abs() < 1e-10, "{inv_l} vs {inv_s}");
        // Continuity at the fan tail and head.
        match sol.left_wave {
            Wave::Rarefaction { head, tail } => {
                let a = sol.sample(tail - 1e-12);
                assert!((a.h - star.h).abs() < 1e-10 && (a.u - star.u).abs() < 1e-10);
                let b = sol.sample(head + 1e-12);
                assert!((b.h - hl).abs() < 1e-10 && b.u.abs() < 1e-10);
            }
            w => panic!("expected a left rarefaction, got {w:?}"),
        }
    }

    #[test]
    fn two_shocks_satisfy_rankine_hugoniot() {
        let l = SwState::new(1.5, 2.0);
        let r = SwState::new(0.7, -1.0);
        let sol = RiemannSolution::new(l, r, G);
        let star = SwState::new(sol.h_star, sol.u_star);
        for (wave, side) in [(sol.left_wave, l), (sol.right_wave, r)] {
            let s = match wave {
                Wave::Shock { speed } => speed,
                w => panic!("expected a shock, got {w:?}"),
            };
            let mass = s * (star.h - side.h) - (star.mass_flux() - side.mass_flux());
            let mom = s * (star.mass_flux() - side.mass_flux())
                - (star.momentum_flux(G) - side.momentum_flux(G));
            assert!(mass.abs() < 1e-10 && mom.abs() < 1e-10, "{mass:e} {mom:e}");
        }
    }

    #[test]
    fn double_rarefaction_with_dry_centre() {
        let h = 1.0;
        let c = (G * h).sqrt();
        let u = 2.5 * c; // u_R - u_L = 5c > 4c: a dry bed opens
        let sol = RiemannSolution::new(SwState::new(h, -u), SwState::new(h, u), G);
        assert_eq!(sol.structure, RiemannStructure::DryMiddle);
        let front = -u + 2.0 * c;
        assert!(front < 0.0);
        for i in 0..=400 {
            let xi = -10.0 * c + 20.0 * c * i as f64 / 400.0;
            let s = sol.sample(xi);
            let m = sol.sample(-xi);
            assert!((s.h - m.h).abs() < 1e-12 && (s.u + m.u).abs() < 1e-12);
            if xi.abs() < front.abs() {
                assert_eq!(s, SwState::DRY, "xi={xi}");
            } else if xi > -front && xi < u + c {
                let hh = (xi - (u - 2.0 * c)).powi(2) / (9.0 * G);
                assert!((s.h - hh).abs() < 1e-12);
            }
        }
        // Threshold case u_R - u_L = 4c exactly: dry only at ξ = 0.
        let uc = 2.0 * c;
        let sol = RiemannSolution::new(SwState::new(h, -uc), SwState::new(h, uc), G);
        assert!(sol.sample(0.0).h.abs() < 1e-15);
        assert!(sol.sample(0.5 * c).h > 0.0);
        // Just below the threshold: wet star with a tiny depth.
        let ub = 1.999 * c;
        let sol = RiemannSolution::new(SwState::new(h, -ub), SwState::new(h, ub), G);
        assert_eq!(sol.structure, RiemannStructure::Wet);
        let expect = (c - 0.5 * ub).powi(2) / G;
        assert!(
            (sol.h_star - expect).abs() < 1e-14,
            "{} {expect}",
            sol.h_star
        );
        assert!(sol.u_star.abs() < 1e-14);
    }

    #[test]
    fn mass_conservation() {
        let cases = [
            (SwState::new(1.0, 0.0), SwState::new(0.1, 0.0)),
            (SwState::new(1.0, 0.0), SwState::DRY),
            (SwState::DRY, SwState::new(0.5, -0.3)),
            (SwState::new(1.0, -8.0), SwState::new(1.0, 8.0)),
            (SwState::new(1.5, 2.0), SwState::new(0.7, -1.0)),
            (SwState::new(0.3, -0.5), SwState::new(2.0, 1.0)),
            (SwState::new(1e-3, 0.0), SwState::new(3.0, 0.0)),
        ];
        let (a, b, t) = (-100.0, 100.0, 2.0);
        for (l, r) in cases {
            let sol = RiemannSolution::new(l, r, G);
            let m = mass(&sol, a, b, t);
            // Initial mass plus what entered through x = a and left through x = b.
            let expect = -a * l.h + b * r.h + t * (l.mass_flux() - r.mass_flux());
            let rel = (m - expect).abs() / expect;
            eprintln!("{l:?} {r:?}: mass {m:.12} vs {expect:.12}, rel err {rel:e}");
            assert!(rel < 1e-6, "relative mass error {rel:e}");
        }
    }

    #[test]
    fn mirror_symmetry() {
        let states = [
            SwState::new(1.0, 0.0),
            SwState::new(0.1, 0.3),
            SwState::DRY,
            SwState::new(2.0, -1.5),
            SwState::new(0.5, 4.0),
            SwState::new(3.0, -9.0),
        ];
        for &l in &states {
            for &r in &states {
                let sol = RiemannSolution::new(l, r, G);
                let mir = RiemannSolution::new(r.mirrored(), l.mirrored(), G);
                for i in 0..=200 {
                    let xi = -15.0 + 30.0 * i as f64 / 200.0 + 1e-7;
                    let a = sol.sample(xi);
                    let b = mir.sample(-xi).mirrored();
                    let tol = 1e-12 * (1.0 + a.h.abs() + a.u.abs());
                    assert!(
                        (a.h - b.h).abs() < tol && (a.u - b.u).abs() < tol,
                        "{l:?} {r:?} xi={xi}: {a:?} vs {b:?}"
                    );
                    let pa = sol.sample_passive(xi, 1.0, 2.0);
                    let pb = mir.sample_passive(-xi, 2.0, 1.0);
                    if a.h > 0.0 && (xi - sol.contact_speed).abs() > 1e-9 {
                        assert_eq!(pa, pb, "passive at xi={xi}");
                    }
                }
            }
        }
    }

    /// Wide random wet-wet data (depth ratios up to 10¹², Froude numbers up to ~10): every
    /// shock satisfies Rankine–Hugoniot and every rarefaction conserves its Riemann invariant,
    /// relative to the size of the fluxes.
    #[test]
    fn random_states_satisfy_jump_conditions() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut max_iterations = 0;
        for _ in 0..20000 {
            let hl = 10f64.powf(-6.0 + 9.0 * uniform());
            let hr = 10f64.powf(-6.0 + 9.0 * uniform());
            let scale = (G * hl.max(hr)).sqrt();
            let l = SwState::new(hl, scale * (20.0 * uniform() - 10.0));
            let r = SwState::new(hr, scale * (20.0 * uniform() - 10.0));
            let sol = RiemannSolution::new(l, r, G);
            if sol.structure != RiemannStructure::Wet {
                assert_eq!(sol.structure, RiemannStructure::DryMiddle);
                let c = (G * hl).sqrt() + (G * hr).sqrt();
                assert!(r.u - l.u >= 2.0 * c);
                continue;
            }
            max_iterations = max_iterations.max(sol.iterations);
            let star = SwState::new(sol.h_star, sol.u_star);
            assert!(star.h > 0.0);
            for (wave, side, sign) in [(sol.left_wave, l, 1.0), (sol.right_wave, r, -1.0)] {
                match wave {
                    Wave::Shock { speed } => {
                        let m_scale = star.mass_flux().abs()
                            + side.mass_flux().abs()
                            + speed.abs() * (star.h + side.h);
                        let p_scale = star.momentum_flux(G)
                            + side.momentum_flux(G)
                            + speed.abs() * (star.mass_flux().abs() + side.mass_flux().abs());
                        let mass =
                            speed * (star.h - side.h) - (star.mass_flux() - side.mass_flux());
                        let mom = speed * (star.mass_flux() - side.mass_flux())
                            - (star.momentum_flux(G) - side.momentum_flux(G));
                        assert!(mass.abs() < 1e-10 * m_scale, "{l:?} {r:?}: mass {mass:e}");
                        assert!(mom.abs() < 1e-10 * p_scale, "{l:?} {r:?}: momentum {mom:e}");
                    }
                    Wave::Rarefaction { .. } => {
                        let a = side.u + sign * 2.0 * (G * side.h).sqrt();
                        let b = star.u + sign * 2.0 * (G * star.h).sqrt();
                        assert!((a - b).abs() < 1e-10 * (a.abs() + scale), "{l:?} {r:?}");
                    }
                    Wave::Absent => panic!("wet solution without a wave"),
                }
            }
        }
        eprintln!("random wet-wet problems: at most {max_iterations} iterations");
        assert!(max_iterations <= 15, "{max_iterations} iterations");
    }

    #[test]
    fn bad_input_does_not_panic() {
        let s = riemann_sample(SwState::new(-1.0, 0.0), SwState::new(f64::NAN, 1.0), G, 0.3);
        assert_eq!(s, SwState::DRY);
        let s = riemann_sample(SwState::new(1.0, f64::NAN), SwState::new(1.0, 0.0), G, 0.3);
        assert!(s.h.is_nan() || s.h >= 0.0);
        let _ = riemann_sample(SwState::new(1.0, 0.0), SwState::new(2.0, 0.0), -1.0, 0.3);
        let _ = riemann_sample(
            SwState::new(f64::INFINITY, 0.0),
            SwState::new(1.0, 0.0),
            G,
            0.3,
        );
    }
}
