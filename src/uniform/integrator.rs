//! Adaptive, L-stable Rosenbrock integrator for small stiff autonomous systems y' = f(y).
//!
//! The uniform models of §5 couple time scales from t_rel = ρ_s/β ≈ 5×10⁻⁶ s (drag) and
//! t_IG = αβh_m²/(2(1−φ)²) (compressibility) to t_crit = 1/γ̇ of seconds (Table 2): explicit
//! schemes are unusable. A Rosenbrock method needs one LU factorisation of G = I/(hγ) − J per
//! step and no Newton iteration; with an L-stable method the stiff modes are damped whatever the
//! step, and an embedded lower-order solution gives the local error used for step control.
//!
//! Two methods, written in the "transformed" form of Hairer & Wanner (1996, §IV.7),
//!
//! G K_i = f(y_n + Σ_{j<i} a_ij K_j) + Σ_{j<i} (c_ij/h) K_j,  y_{n+1} = y_n + Σ m_i K_i,
//! err = Σ e_i K_i:
//!
//! * [`RosenbrockMethod::Rodas3`] (default): 4 stages, order 3, stiffly accurate and L-stable,
//!   embedded order 2 (Sandu, Verwer, Blom, Spee, Carmichael & Potra 1997, Atmos. Environ. 31).
//! * [`RosenbrockMethod::Ros2`]: 2 stages, order 2, L-stable, embedded order 1, γ = 1 + 1/√2
//!   (Verwer, Spee, Blom & Hundsdorfer 1999, SIAM J. Sci. Comput. 20).
//!
//! The Jacobian is evaluated by central differences (2n evaluations of f), accurate to about
//! ε^(2/3) relative, which keeps the order of both methods in practice.

use nalgebra::{DMatrix, DVector};

/// A stiff autonomous system y' = f(y).
pub trait StiffSystem {
    /// Number of unknowns.
    fn dimension(&self) -> usize;

    /// f(y), or `None` when y lies outside the domain where f is defined (the step that produced
    /// it is then rejected and retried with a smaller step).
    fn rhs(&self, y: &DVector<f64>) -> Option<DVector<f64>>;

    /// ∂f/∂y at y. The default uses central differences with increments √ε-scaled to |y_i|
    /// and to the absolute tolerance `scale_i`.
    fn jacobian(&self, y: &DVector<f64>, scale: &DVector<f64>) -> Option<DMatrix<f64>> {
        central_difference_jacobian(self, y, scale)
    }
}

/// Central-difference Jacobian of `system` at `y`; `scale` gives a floor for the increments.
pub fn central_difference_jacobian<S: StiffSystem + ?Sized>(
    system: &S,
    y: &DVector<f64>,
    scale: &DVector<f64>,
) -> Option<DMatrix<f64>> {
    let n = y.len();
    let mut jac = DMatrix::zeros(n, n);
    let step_fraction = f64::EPSILON.cbrt();
    let mut yp = y.clone();
    for j in 0..n {
        let delta = step_fraction * y[j].abs().max(scale[j]).max(f64::MIN_POSITIVE);
        let original = y[j];
        yp[j] = original + delta;
        let fp = system.rhs(&yp)?;
        yp[j] = original - delta;
        let fm = system.rhs(&yp)?;
        yp[j] = original;
        let inv = 0.5 / delta;
        for i in 0..n {
            jac[(i, j)] = (fp[i] - fm[i]) * inv;
        }
    }
    Some(jac)
}

/// The Rosenbrock schemes available.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RosenbrockMethod {
    /// ROS2: 2 stages, order 2(1), L-stable.
    Ros2,
    /// RODAS3: 4 stages, order 3(2), stiffly accurate, L-stable.
    #[default]
    Rodas3,
}

/// Coefficients of a Rosenbrock method in transformed form.
#[derive(Debug, Clone)]
struct Tableau {
    stages: usize,
    gamma: f64,
    a: [[f64; 4]; 4],
    c: [[f64; 4]; 4],
    m: [f64; 4],
    e: [f64; 4],
    /// Whether stage i needs a new f evaluation (otherwise it reuses stage i−1's).
    new_f: [bool; 4],
    /// Order of the error estimate plus one is not needed: the exponent is 1/`error_order`.
    error_order: f64,
}

impl RosenbrockMethod {
    fn tableau(self) -> Tableau {
        match self {
            RosenbrockMethod::Ros2 => {
                let g = 1.0 + 1.0 / 2f64.sqrt();
                let mut a = [[0.0; 4]; 4];
                let mut c = [[0.0; 4]; 4];
                a[1][0] = 1.0 / g;
                c[1][0] = -2.0 / g;
                Tableau {
                    stages: 2,
                    gamma: g,
                    a,
                    c,
                    m: [1.5 / g, 0.5 / g, 0.0, 0.0],
                    e: [0.5 / g, 0.5 / g, 0.0, 0.0],
                    new_f: [true, true, false, false],
                    error_order: 2.0,
                }
            }
            RosenbrockMethod::Rodas3 => {
                let mut a = [[0.0; 4]; 4];
                let mut c = [[0.0; 4]; 4];
                a[2][0] = 2.0;
                a[3][0] = 2.0;
                a[3][2] = 1.0;
                c[1][0] = 4.0;
                c[2][0] = 1.0;
                c[2][1] = -1.0;
                c[3][0] = 1.0;
                c[3][1] = -1.0;
                c[3][2] = -8.0 / 3.0;
                Tableau {
                    stages: 4,
                    gamma: 0.5,
                    a,
                    c,
                    m: [2.0, 0.0, 1.0, 1.0],
                    e: [0.0, 0.0, 0.0, 1.0],
                    new_f: [true, false, true, true],
                    error_order: 3.0,
                }
            }
        }
    }

    /// Classical order of the method.
    pub fn order(self) -> u32 {
        match self {
            RosenbrockMethod::Ros2 => 2,
            RosenbrockMethod::Rodas3 => 3,
        }
    }
}

/// Counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IntegratorStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps (error too large, or the step left the domain of f).
    pub rejected: usize,
    /// Evaluations of f, including those of the difference Jacobians.
    pub rhs_evaluations: usize,
    /// Jacobian evaluations (one per attempted step).
    pub jacobian_evaluations: usize,
}

impl std::ops::AddAssign for IntegratorStats {
    fn add_assign(&mut self, other: Self) {
        self.accepted += other.accepted;
        self.rejected += other.rejected;
        self.rhs_evaluations += other.rhs_evaluations;
        self.jacobian_evaluations += other.jacobian_evaluations;
    }
}

/// Error tolerances: the weighted error of component i is err_i / (atol_i + rtol·|y_i|).
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance per component.
    pub atol: DVector<f64>,
}

/// Result of one attempted step.
#[derive(Debug, Clone)]
pub struct StepAttempt {
    /// The proposed new state (meaningful only when `accepted`).
    pub y: DVector<f64>,
    /// Weighted RMS norm of the local error estimate (∞ if the step failed).
    pub error: f64,
    /// Whether the error is within tolerance.
    pub accepted: bool,
    /// Step size suggested for the next attempt.
    pub next_h: f64,
}

/// An adaptive Rosenbrock integrator for a [`StiffSystem`].
#[derive(Debug, Clone)]
pub struct Rosenbrock {
    tableau: Tableau,
    /// Tolerances of the error control.
    pub tolerances: Tolerances,
    /// Safety factor on the predicted step (0.9).
    pub safety: f64,
    /// Smallest step ratio h_new/h (0.2).
    pub min_factor: f64,
    /// Largest step ratio h_new/h (6).
    pub max_factor: f64,
    /// Largest step size.
    pub max_step: f64,
    /// Counters.
    pub stats: IntegratorStats,
}

impl Rosenbrock {
    /// A new integrator with the given method and tolerances.
    pub fn new(method: RosenbrockMethod, tolerances: Tolerances) -> Self {
        Rosenbrock {
            tableau: method.tableau(),
            tolerances,
            safety: 0.9,
            min_factor: 0.2,
            max_factor: 6.0,
            max_step: f64::INFINITY,
            stats: IntegratorStats::default(),
        }
    }

    /// Attempts one step of size `h` from `y`. Updates the counters; the caller decides what to
    /// do with the attempt (advance if `accepted`, retry with `next_h` otherwise).
    pub fn attempt<S: StiffSystem + ?Sized>(
        &mut self,
        system: &S,
        y: &DVector<f64>,
        h: f64,
    ) -> StepAttempt {
        let outcome = self.stages(system, y, h);
        let tab = &self.tableau;
        match outcome {
            Some((y_new, err_vec)) => {
                let n = y.len();
                let mut sum = 0.0;
                for i in 0..n {
                    let weight = self.tolerances.atol[i]
                        + self.tolerances.rtol * y[i].abs().max(y_new[i].abs());
                    let r = err_vec[i] / weight;
                    sum += r * r;
                }
                let error = (sum / n as f64).sqrt();
                if !error.is_finite() || y_new.iter().any(|v| !v.is_finite()) {
                    self.stats.rejected += 1;
                    return StepAttempt {
                        y: y_new,
                        error: f64::INFINITY,
                        accepted: false,
                        next_h: h * 0.25,
                    };
                }
                let factor = if error == 0.0 {
                    self.max_factor
                } else {
                    (self.safety * error.powf(-1.0 / tab.error_order))
                        .clamp(self.min_factor, self.max_factor)
                };
                let accepted = error <= 1.0;
                if accepted {
                    self.stats.accepted += 1;
                } else {
                    self.stats.rejected += 1;
                }
                let next_h = if accepted {
                    (h * factor).min(self.max_step)
                } else {
                    h * factor.min(1.0)
                };
                StepAttempt {
                    y: y_new,
                    error,
                    accepted,
                    next_h,
                }
            }
            None => {
                self.stats.rejected += 1;
                StepAttempt {
                    y: y.clone(),
                    error: f64::INFINITY,
                    accepted: false,
                    next_h: h * 0.25,
                }
            }
        }
    }

    /// Computes the stages; returns (y_new, error vector) or `None` if f or the solve failed.
    fn stages<S: StiffSystem + ?Sized>(
        &mut self,
        system: &S,
        y: &DVector<f64>,
        h: f64,
    ) -> Option<(DVector<f64>, DVector<f64>)> {
        let tab = &self.tableau;
        let n = y.len();
        let f0 = system.rhs(y);
        self.stats.rhs_evaluations += 1;
        let f0 = f0?;
        self.stats.jacobian_evaluations += 1;
        self.stats.rhs_evaluations += 2 * n;
        let jac = system.jacobian(y, &self.tolerances.atol)?;
        let mut g = -jac;
        let diagonal = 1.0 / (h * tab.gamma);
        for i in 0..n {
            g[(i, i)] += diagonal;
        }
        let lu = g.lu();
        let mut k: Vec<DVector<f64>> = Vec::with_capacity(tab.stages);
        let mut f_stage = f0;
        for i in 0..tab.stages {
            if i > 0 && tab.new_f[i] {
                let mut yi = y.clone();
                for (j, kj) in k.iter().enumerate() {
                    if tab.a[i][j] != 0.0 {
                        yi.axpy(tab.a[i][j], kj, 1.0);
                    }
                }
                self.stats.rhs_evaluations += 1;
                f_stage = system.rhs(&yi)?;
            }
            let mut rhs = f_stage.clone();
            for (j, kj) in k.iter().enumerate() {
                if tab.c[i][j] != 0.0 {
                    rhs.axpy(tab.c[i][j] / h, kj, 1.0);
                }
            }
            let ki = lu.solve(&rhs)?;
            k.push(ki);
        }
        let mut y_new = y.clone();
        let mut err = DVector::zeros(n);
        for (i, ki) in k.iter().enumerate() {
            if tab.m[i] != 0.0 {
                y_new.axpy(tab.m[i], ki, 1.0);
            }
            if tab.e[i] != 0.0 {
                err.axpy(tab.e[i], ki, 1.0);
            }
        }
        Some((y_new, err))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Prothero–Robinson-type linear stiff test: y1' = -λ(y1 - cos t)-sin t written
    /// autonomously with y2 = t. Exact y1 = cos t.
    struct ProtheroRobinson {
        lambda: f64,
    }

    impl StiffSystem for ProtheroRobinson {
        fn dimension(&self) -> usize {
            2
        }
        fn rhs(&self, y: &DVector<f64>) -> Option<DVector<f64>> {
            let t = y[1];
            Some(DVector::from_vec(vec![
                -self.lambda * (y[0] - t.cos()) - t.sin(),
                1.0,
            ]))
        }
    }

    /// Non-stiff rotation: y1' = y2, y2' = -y1. Exact y = (cos t, -sin t).
    struct Rotation;

    impl StiffSystem for Rotation {
        fn dimension(&self) -> usize {
            2
        }
        fn rhs(&self, y: &DVector<f64>) -> Option<DVector<f64>> {
            Some(DVector::from_vec(vec![y[1], -y[0]]))
        }
    }

    fn fixed_step_error(method: RosenbrockMethod, steps: usize) -> f64 {
        let tol = Tolerances {
            rtol: 1.0,
            atol: DVector::from_element(2, 1.0),
        };
        let mut integrator = Rosenbrock::new(method, tol);
        let mut y = DVector::from_vec(vec![1.0, 0.0]);
        let h = 1.0 / steps as f64;
        for _ in 0..steps {
            y = integrator.attempt(&Rotation, &y, h).y;
        }
        ((y[0] - 1f64.cos()).powi(2) + (y[1] + 1f64.sin()).powi(2)).sqrt()
    }

    #[test]
    fn convergence_orders() {
        // Halving the step must divide the error by 2^p (tolerance: observed order within 0.15).
        for method in [RosenbrockMethod::Ros2, RosenbrockMethod::Rodas3] {
            let e1 = fixed_step_error(method, 40);
            let e2 = fixed_step_error(method, 80);
            let observed = (e1 / e2).log2();
            let p = method.order() as f64;
            assert!(
                (observed - p).abs() < 0.15,
                "{method:?}: observed order {observed}, expected {p}"
            );
        }
    }

    #[test]
    fn l_stable_on_very_stiff_problem() {
        // λ = 1e10, step 0.1: an L-stable method returns to the smooth solution cos t at once.
        for method in [RosenbrockMethod::Ros2, RosenbrockMethod::Rodas3] {
            let tol = Tolerances {
                rtol: 1.0,
                atol: DVector::from_element(2, 1.0),
            };
            let mut integrator = Rosenbrock::new(method, tol);
            let system = ProtheroRobinson { lambda: 1e10 };
            let mut y = DVector::from_vec(vec![2.0, 0.0]); // off the smooth solution by 1
            for _ in 0..10 {
                y = integrator.attempt(&system, &y, 0.1).y;
            }
            // error after 10 steps: stiff transient gone, smooth error O(h^p)
            assert!((y[0] - 1f64.cos()).abs() < 1e-2, "{method:?}: y = {}", y[0]);
        }
    }

    #[test]
    fn adaptive_control_meets_tolerance() {
        let tol = Tolerances {
            rtol: 1e-8,
            atol: DVector::from_element(2, 1e-10),
        };
        let system = ProtheroRobinson { lambda: 1e6 };
        let mut integrator = Rosenbrock::new(RosenbrockMethod::Rodas3, tol);
        let mut y = DVector::from_vec(vec![1.0, 0.0]);
        let mut t = 0.0;
        let mut h: f64 = 1e-6;
        let t_end: f64 = 5.0;
        while t < t_end {
            let step = h.min(t_end - t);
            let attempt = integrator.attempt(&system, &y, step);
            if attempt.accepted {
                t += step;
                y = attempt.y;
            }
            h = attempt.next_h;
        }
        // global error within a few hundred times the tolerance (tolerance 1e-6 absolute)
        assert!(
            (y[0] - t_end.cos()).abs() < 1e-6,
            "error {}",
            y[0] - t_end.cos()
        );
        assert!(integrator.stats.accepted < 2000, "{:?}", integrator.stats);
    }
}
