//! Right-hand sides of the three uniform models of §5, their exact steady states (5.21)–(5.23),
//! the time scales of §5.4 and the driver that integrates them to logarithmically spaced times.
//!
//! Unknowns, chosen so that the invariants hold exactly:
//!
//! * proposed (5.1)–(5.9): y = (φ, v, w = u − v), with h_m = φ⁰h_m⁰/φ. The solid mass φh_m is
//!   then conserved to rounding (one multiplication and one division), whatever the integrator
//!   does; carrying w instead of u keeps the tiny relative velocity accurate (it relaxes on
//!   t_rel ≈ 5×10⁻⁶ s, Table 2).
//! * Pailha–Pouliquen (§5.2): y = (φ, v, w), h_m = h_m⁰ fixed.
//! * Iverson–George (5.10)–(5.15): y = (φ, v, p_s|b), h_m = φ⁰h_m⁰/φ.
//!
//! For the proposed and Pailha–Pouliquen models p_s|b is algebraic: the coupled (5.5), (5.7),
//! (5.8) is the quadratic solved by [`crate::closures::closure_a_bed_state`] (positive root).
//!
//! Coulomb friction at v = 0 is set-valued: the bed friction can take any value up to the
//! static capacity (tan δ_eff)₊ p_s|b/h_m (γ̇ = 0 there). The driver keeps a motion mode: while
//! moving with sign s the friction is −s τ_b/h_m (a smooth right-hand side); a step that would
//! change the sign of v is shortened by regula falsi until v reaches 0, and there the layer
//! sticks (v ≡ 0, γ̇ = 0) if the other forces do not exceed the capacity, or restarts in the
//! direction of the net force. A stuck layer is released when the net force exceeds the capacity.

use nalgebra::DVector;
use thiserror::Error;

use super::integrator::{IntegratorStats, Rosenbrock, RosenbrockMethod, StiffSystem, Tolerances};
use super::UniformParams;
use crate::closures::{self, BedState};

/// Errors of the uniform runs.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum UniformError {
    /// A parameter lies outside its range.
    #[error("parameter `{name}` = {value} is invalid: expected {expected}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// `--set` named a parameter that does not exist.
    #[error(
        "unknown parameter `{name}` (known: rho_s, rho_f, eta_f, d, kappa0, kappa, phi_c_stat, \
         tan_delta, delta_deg, K, K1, K2, shear_rate_factor, theta_deg, g, h_m0, phi0, k_b, \
         exchange_factor)"
    )]
    UnknownParameter {
        /// The name given.
        name: String,
    },
    /// The step size fell below the resolution of t.
    #[error("{model}: step size underflow at t = {t:e} s (h = {h:e} s)")]
    StepSizeUnderflow {
        /// Model label.
        model: String,
        /// Time reached.
        t: f64,
        /// Last step size tried.
        h: f64,
    },
    /// More steps than allowed.
    #[error("{model}: more than {max_steps} steps before t = {t:e} s")]
    TooManySteps {
        /// Model label.
        model: String,
        /// Time reached.
        t: f64,
        /// Limit.
        max_steps: usize,
    },
}

/// One of the three uniform models of §5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Model {
    /// The proposed simplified model (5.1)–(5.9).
    Proposed,
    /// The Pailha–Pouliquen model of §5.2; K₄ = 3/2 coincides with the paper's closure, 1.8 is
    /// the empirical value (factor 2K₄/3 on (p_fm^e)|b, §5.5.3).
    PailhaPouliquen {
        /// K₄ of (4.18a).
        k4: f64,
    },
    /// The Iverson–George type model (5.10)–(5.14) with mixture compressibility α (Pa⁻¹).
    IversonGeorge {
        /// α (Pa⁻¹); 5×10⁻¹⁰ (water) or 5×10⁻⁵ (sediment–water mixture) in §5.5.2.
        alpha: f64,
    },
}

impl Model {
    /// Label for charts and messages.
    pub fn label(&self) -> String {
        match self {
            Model::Proposed => "proposed".to_string(),
            Model::PailhaPouliquen { k4 } => format!("PP K4={k4}"),
            Model::IversonGeorge { alpha } => format!("IG alpha={alpha:e}"),
        }
    }

    /// File-name stem.
    pub fn file_stem(&self) -> String {
        match self {
            Model::Proposed => "proposed".to_string(),
            Model::PailhaPouliquen { k4 } => format!("pp_k4_{k4}"),
            Model::IversonGeorge { alpha } => format!("ig_alpha_{alpha:e}"),
        }
    }

    /// Whether the model has a separate fluid velocity u.
    pub fn has_fluid_velocity(&self) -> bool {
        !matches!(self, Model::IversonGeorge { .. })
    }

    fn validate(&self) -> Result<(), UniformError> {
        match *self {
            Model::Proposed => Ok(()),
            Model::PailhaPouliquen { k4 } if k4 > 0.0 && k4.is_finite() => Ok(()),
            Model::PailhaPouliquen { k4 } => Err(UniformError::InvalidParameter {
                name: "k4",
                value: k4,
                expected: "a positive constant",
            }),
            Model::IversonGeorge { alpha } if alpha > 0.0 && alpha.is_finite() => Ok(()),
            Model::IversonGeorge { alpha } => Err(UniformError::InvalidParameter {
                name: "alpha",
                value: alpha,
                expected: "a positive compressibility (alpha -> 0 is the proposed closure)",
            }),
        }
    }
}

/// The diagnostics of one state: the CSV columns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputRow {
    /// Time (s).
    pub t: f64,
    /// Solid volume fraction φ.
    pub phi: f64,
    /// Solid velocity v (m s⁻¹).
    pub v: f64,
    /// Fluid velocity in the mixture u (m s⁻¹); `None` for Iverson–George (single velocity).
    pub u: Option<f64>,
    /// Mixture thickness h_m (m).
    pub h_m: f64,
    /// Bed solid pressure p_s|b (Pa).
    pub p_s_b: f64,
    /// Bed excess pore pressure (p_fm^e)|b (Pa).
    pub p_e_b: f64,
    /// Critical volume fraction φ_c^eq (5.8b).
    pub phi_ceq: f64,
    /// Mass transfer V_f = −h_mΦ (m s⁻¹), (5.4a); for Pailha–Pouliquen the transfer implied by
    /// its dilatancy (it does not enter that model's equations).
    pub v_f: f64,
    /// Shear rate γ̇ (s⁻¹).
    pub gamma_dot: f64,
    /// tan ψ.
    pub tan_psi: f64,
    /// tan δ_eff (5.9b).
    pub tan_delta_eff: f64,
    /// Dilatancy rate Φ (s⁻¹).
    pub dilatancy: f64,
    /// Solid volume per unit area φh_m (m).
    pub solid_volume: f64,
}

/// Everything computed from one state.
#[derive(Debug, Clone, Copy)]
struct Evaluation {
    phi: f64,
    h_m: f64,
    v: f64,
    u: Option<f64>,
    gamma_dot: f64,
    bed: BedState,
    v_f: f64,
    /// Forces per unit volume on the solid (or mixture) other than the bed friction.
    drive: f64,
    /// Magnitude of the bed friction per unit volume τ_b/h_m.
    friction: f64,
    derivative: [f64; 3],
}

/// The motion mode of the layer.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    /// Moving with velocity of sign `s` (v = 0 allowed at a start).
    Moving(f64),
    /// Stuck at v = 0 by static friction.
    Stuck,
}

impl Motion {
    fn sign(self) -> f64 {
        match self {
            Motion::Moving(s) => s,
            Motion::Stuck => 0.0,
        }
    }
}

/// A uniform model as a stiff system in a given motion mode.
struct UniformSystem<'a> {
    params: &'a UniformParams,
    model: Model,
    motion: Motion,
}

impl UniformSystem<'_> {
    fn evaluate(&self, y: &[f64]) -> Option<Evaluation> {
        let p = self.params;
        let c = &p.closure;
        let phi = y[0];
        if !(phi > 0.0 && phi < 1.0) {
            return None;
        }
        let sign = self.motion.sign();
        let v = if sign == 0.0 { 0.0 } else { y[1] };
        let h_m = match self.model {
            Model::PailhaPouliquen { .. } => p.h_m0,
            _ => p.solid_volume() / phi,
        };
        // γ̇ = c s v / h_m: equals c|v|/h_m while the mode is right, and is smooth in v
        let gamma_dot = c.shear_rate_factor * sign * v / h_m;
        let beta = c.drag(phi);
        let delta_rho = c.rho_s - c.rho_f;
        match self.model {
            Model::Proposed | Model::PailhaPouliquen { .. } => {
                let w = y[2];
                let u = v + w;
                let (phi_frozen, excess_scale, exchange) = match self.model {
                    Model::PailhaPouliquen { k4 } => (c.phi_c_stat, 2.0 * k4 / 3.0, 0.0),
                    _ => (phi, 1.0, p.exchange_momentum_factor),
                };
                let p_hydro = c.bed_hydrostatic(phi_frozen, p.g_cos(), h_m);
                let excess = closures::bed_excess_pressure_factor(beta, phi, h_m) * excess_scale;
                let bed = c.bed_state(p_hydro, excess, gamma_dot, phi);
                let tau = c.bed_shear_stress(bed.tan_delta_eff, bed.p_s_b, gamma_dot);
                let v_f = -h_m * bed.dilatancy;
                let drive = beta * w + phi_frozen * delta_rho * p.g_sin();
                let friction = tau / h_m;
                let dv = if sign == 0.0 {
                    0.0
                } else {
                    (drive - sign * friction) / (c.rho_s * phi_frozen)
                };
                let du = ((exchange * c.rho_f * v_f - p.k_b) * u / h_m - beta * w)
                    / (c.rho_f * (1.0 - phi_frozen));
                Some(Evaluation {
                    phi,
                    h_m,
                    v,
                    u: Some(u),
                    gamma_dot,
                    bed,
                    v_f,
                    drive,
                    friction,
                    derivative: [-phi * bed.dilatancy, dv, du - dv],
                })
            }
            Model::IversonGeorge { alpha } => {
                let p_s_b = y[2];
                if !(p_s_b > 0.0) {
                    return None;
                }
                let p_hydro = c.bed_hydrostatic(phi, p.g_cos(), h_m);
                let excess = closures::bed_excess_pressure_factor(beta, phi, h_m);
                let phi_ceq = c.critical_fraction(gamma_dot, p_s_b);
                let tan_psi = closures::tan_dilatancy_angle(c.dilatancy_k, phi, phi_ceq);
                // (5.15): Φ from the excess pore pressure, relaxing to γ̇ tan ψ over t_IG
                let dilatancy = (p_s_b - p_hydro) / excess;
                let bed = BedState {
                    p_s_b,
                    p_e_b: p_hydro - p_s_b,
                    phi_ceq,
                    tan_psi,
                    dilatancy,
                    tan_delta_eff: c.tan_delta + tan_psi,
                };
                let tau = c.bed_shear_stress(bed.tan_delta_eff, p_s_b, gamma_dot);
                let v_f = -h_m * dilatancy;
                let rho_mix = c.rho_s * phi + c.rho_f * (1.0 - phi);
                let drive = phi * delta_rho * p.g_sin()
                    + (p.exchange_momentum_factor * c.rho_f * v_f - p.k_b) * v / h_m;
                let friction = tau / h_m;
                let dv = if sign == 0.0 {
                    0.0
                } else {
                    (drive - sign * friction) / rho_mix
                };
                let dp = (gamma_dot * tan_psi - dilatancy) / alpha;
                Some(Evaluation {
                    phi,
                    h_m,
                    v,
                    u: None,
                    gamma_dot,
                    bed,
                    v_f,
                    drive,
                    friction,
                    derivative: [-phi * dilatancy, dv, dp],
                })
            }
        }
    }

    fn row(&self, t: f64, y: &[f64]) -> Option<OutputRow> {
        let e = self.evaluate(y)?;
        Some(OutputRow {
            t,
            phi: e.phi,
            v: e.v,
            u: e.u,
            h_m: e.h_m,
            p_s_b: e.bed.p_s_b,
            p_e_b: e.bed.p_e_b,
            phi_ceq: e.bed.phi_ceq,
            v_f: e.v_f,
            gamma_dot: e.gamma_dot.abs(),
            tan_psi: e.bed.tan_psi,
            tan_delta_eff: e.bed.tan_delta_eff,
            dilatancy: e.bed.dilatancy,
            solid_volume: e.phi * e.h_m,
        })
    }
}

impl StiffSystem for UniformSystem<'_> {
    fn dimension(&self) -> usize {
        3
    }

    fn rhs(&self, y: &DVector<f64>) -> Option<DVector<f64>> {
        let e = self.evaluate(y.as_slice())?;
        let d = DVector::from_row_slice(&e.derivative);
        if d.iter().all(|x| x.is_finite()) {
            Some(d)
        } else {
            None
        }
    }
}

/// Decides the motion of a layer at v = 0 from the balance of forces (set-valued Coulomb law).
fn motion_at_rest(params: &UniformParams, model: Model, y: &[f64]) -> Option<Motion> {
    let at_rest = UniformSystem {
        params,
        model,
        motion: Motion::Stuck,
    };
    let e = at_rest.evaluate(y)?;
    if e.drive.abs() > e.friction {
        Some(Motion::Moving(e.drive.signum()))
    } else {
        Some(Motion::Stuck)
    }
}

/// Whether the layer leaves its initial rest state (driving force above the static friction
/// capacity (tan δ + K(φ⁰ − φ_c^stat))₊ p^hydro / h_m at t = 0).
pub fn release_from_rest(params: &UniformParams, model: Model) -> bool {
    let y = initial_state(params, model);
    matches!(motion_at_rest(params, model, &y), Some(Motion::Moving(_)))
}

fn initial_state(params: &UniformParams, model: Model) -> [f64; 3] {
    match model {
        Model::IversonGeorge { .. } => [
            params.phi0,
            0.0,
            params
                .closure
                .bed_hydrostatic(params.phi0, params.g_cos(), params.h_m0),
        ],
        _ => [params.phi0, 0.0, 0.0],
    }
}

/// The exact large-time state (5.21)–(5.23).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState {
    /// φ∞ = φ_c^stat − (K₂/K₁)(|tan θ| − tan δ), (5.21).
    pub phi: f64,
    /// Viscous inertial number η_f γ̇∞ / p_s|b∞ = (|tan θ| − tan δ)/K₁, (5.21).
    pub inertial_number: f64,
    /// h_m∞: h_m⁰ (PP, (5.22)) or φ⁰h_m⁰/φ∞ (proposed and IG, (5.23)).
    pub h_m: f64,
    /// p_s|b∞: φ_c^stat h_m∞ (ρ_s−ρ_f) g cos θ (PP) or φ∞ h_m∞ (ρ_s−ρ_f) g cos θ.
    pub p_s_b: f64,
    /// γ̇∞ = (inertial number) p_s|b∞ / η_f.
    pub gamma_dot: f64,
    /// v∞ = u∞ = h_m∞ γ̇∞ / 3 (the 3 is the shear-rate factor of (5.9a)).
    pub v: f64,
}

/// The exact steady state (5.21)–(5.23) of `model`, or `None` when the closed form does not
/// apply: |θ| ≤ δ (no steady flow), k_b ≠ 0 (the formulas assume k_b = 0), or the layer does
/// not leave its initial rest.
pub fn steady_state(params: &UniformParams, model: Model) -> Option<SteadyState> {
    let c = &params.closure;
    let excess = params.slope_deg.to_radians().tan() - c.tan_delta;
    if excess <= 0.0 || params.k_b != 0.0 || !release_from_rest(params, model) {
        return None;
    }
    let inertial_number = excess / c.k1;
    let phi = c.phi_c_stat - c.k2 * inertial_number;
    let (h_m, p_s_b) = match model {
        Model::PailhaPouliquen { .. } => (
            params.h_m0,
            c.bed_hydrostatic(c.phi_c_stat, params.g_cos(), params.h_m0),
        ),
        _ => {
            let h_m = params.solid_volume() / phi;
            (h_m, c.bed_hydrostatic(phi, params.g_cos(), h_m))
        }
    };
    let gamma_dot = inertial_number * p_s_b / c.eta_f;
    Some(SteadyState {
        phi,
        inertial_number,
        h_m,
        p_s_b,
        gamma_dot,
        v: h_m * gamma_dot / c.shear_rate_factor,
    })
}

/// The time scales of §5.4 at a given state (φ, h_m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CharacteristicTimes {
    /// t_visc = ρ_s h_m² / (3K₁η_f), (5.16b) (the 3 is the shear-rate factor).
    pub t_visc: f64,
    /// t_rel = ρ_s/β(φ), (5.17).
    pub t_rel: f64,
    /// t_IG = α β h_m² / (2(1−φ)²), (5.18), when α is given.
    pub t_ig: Option<f64>,
}

/// (5.16b), (5.17), (5.18) evaluated at (φ, h_m). t_crit = 1/γ̇ (5.16a) ranges from 1/γ̇∞
/// ([`SteadyState::gamma_dot`]) to ∞ (rest).
pub fn characteristic_times(
    params: &UniformParams,
    phi: f64,
    h_m: f64,
    alpha: Option<f64>,
) -> CharacteristicTimes {
    let c = &params.closure;
    let beta = c.drag(phi);
    CharacteristicTimes {
        t_visc: c.rho_s * h_m * h_m / (c.shear_rate_factor * c.k1 * c.eta_f),
        t_rel: c.rho_s / beta,
        t_ig: alpha.map(|a| a * closures::bed_excess_pressure_factor(beta, phi, h_m)),
    }
}

/// Options of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// End time (s).
    pub t_end: f64,
    /// First output time after t = 0 (s); outputs are logarithmically spaced from it to t_end.
    pub t_first_output: f64,
    /// Output times per decade.
    pub outputs_per_decade: usize,
    /// Relative tolerance of the error control.
    pub rtol: f64,
    /// Rosenbrock scheme.
    pub method: RosenbrockMethod,
    /// First step size (s).
    pub initial_step: f64,
    /// Largest number of attempted steps.
    pub max_steps: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            t_end: 400.0,
            t_first_output: 1e-6,
            outputs_per_decade: 20,
            rtol: 1e-8,
            method: RosenbrockMethod::Rodas3,
            initial_step: 1e-9,
            max_steps: 2_000_000,
        }
    }
}

impl RunOptions {
    /// The output times: 0, then t_first·10^(k/n) up to t_end (included).
    pub fn output_times(&self) -> Vec<f64> {
        let mut times = vec![0.0];
        if self.t_first_output >= self.t_end {
            times.push(self.t_end);
            return times;
        }
        let n = self.outputs_per_decade.max(1) as f64;
        let mut k = 0;
        loop {
            let t = self.t_first_output * 10f64.powf(k as f64 / n);
            if t >= self.t_end * (1.0 - 1e-12) {
                break;
            }
            times.push(t);
            k += 1;
        }
        times.push(self.t_end);
        times
    }

    fn validate(&self) -> Result<(), UniformError> {
        let bad = |name, value, expected| {
            Err(UniformError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if !(self.t_end > 0.0 && self.t_end.is_finite()) {
            return bad("t_end", self.t_end, "a positive time");
        }
        if !(self.t_first_output > 0.0) {
            return bad("t_first", self.t_first_output, "a positive time");
        }
        if !(self.rtol > 1e-14 && self.rtol < 1.0) {
            return bad("rtol", self.rtol, "a tolerance in (1e-14, 1)");
        }
        if !(self.initial_step > 0.0) {
            return bad("initial_step", self.initial_step, "a positive step");
        }
        Ok(())
    }
}

/// A time where φ − φ_c^eq changes sign (linear interpolation between accepted steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalCrossing {
    /// Time (s).
    pub t: f64,
    /// True when φ rises above φ_c^eq (contraction turns into dilation).
    pub to_dilation: bool,
}

/// A change of the motion mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionEvent {
    /// The layer starts moving with velocity of the given sign.
    Started {
        /// Time (s).
        t: f64,
        /// ±1.
        sign: f64,
    },
    /// The velocity reached 0 and static friction holds the layer.
    Stopped {
        /// Time (s).
        t: f64,
    },
}

/// The result of one run.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The model run.
    pub model: Model,
    /// Diagnostics at the output times.
    pub rows: Vec<OutputRow>,
    /// Step counters.
    pub stats: IntegratorStats,
    /// Sign changes of φ − φ_c^eq.
    pub crossings: Vec<CriticalCrossing>,
    /// Starts and stops of the layer.
    pub motion_events: Vec<MotionEvent>,
    /// φh_m at t = 0 (m).
    pub initial_solid_volume: f64,
}

impl RunResult {
    /// The last output row (at t_end).
    pub fn last(&self) -> &OutputRow {
        self.rows
            .last()
            .expect("a run has at least the initial row")
    }

    /// Largest relative deviation of φh_m from its initial value over the outputs.
    pub fn max_solid_volume_drift(&self) -> f64 {
        self.rows
            .iter()
            .map(|r| (r.solid_volume - self.initial_solid_volume).abs() / self.initial_solid_volume)
            .fold(0.0, f64::max)
    }
}

/// Value of the switching function of the current motion mode; the mode must change where
/// it becomes negative. Moving with sign s: s·v. Stuck: static capacity minus |net force|.
fn switching_value(system: &UniformSystem, y: &DVector<f64>) -> Option<f64> {
    match system.motion {
        Motion::Moving(sign) => Some(sign * y[1]),
        Motion::Stuck => {
            let e = system.evaluate(y.as_slice())?;
            Some(e.friction - e.drive.abs())
        }
    }
}

/// Locates, by regula falsi (Illinois variant) on the step length, the end of a step from `y`
/// where the switching function reaches 0. `step` is an accepted step whose end has a
/// negative value. Returns (step length, state): for a moving layer the last state with
/// s·v ≥ 0 (the caller sets v = 0), for a stuck one the first state past the release.
#[allow(clippy::too_many_arguments)]
fn locate_switch(
    integrator: &mut Rosenbrock,
    system: &UniformSystem,
    y: &DVector<f64>,
    value_start: f64,
    step: f64,
    y_end: DVector<f64>,
    value_end: f64,
    tolerance: f64,
) -> (f64, DVector<f64>) {
    let (mut lo, mut value_lo, mut y_lo) = (0.0, value_start, y.clone());
    let (mut hi, mut value_hi, mut y_hi) = (step, value_end, y_end);
    let mut side = 0;
    for _ in 0..80 {
        if hi - lo <= 1e-13 * step || (value_lo <= tolerance && lo > 0.0) {
            break;
        }
        let raw = if value_lo - value_hi > 0.0 {
            lo + (hi - lo) * value_lo / (value_lo - value_hi)
        } else {
            0.5 * (lo + hi)
        };
        let trial = raw.clamp(lo + 1e-4 * (hi - lo), hi - 1e-4 * (hi - lo));
        let attempt = integrator.attempt(system, y, trial);
        let value = if attempt.accepted {
            switching_value(system, &attempt.y)
        } else {
            None
        };
        match value {
            Some(value) if value < 0.0 => {
                if system.motion == Motion::Stuck && value >= -tolerance {
                    return (trial, attempt.y);
                }
                hi = trial;
                value_hi = value;
                y_hi = attempt.y;
                if side == -1 {
                    value_lo *= 0.5;
                }
                side = -1;
            }
            Some(value) => {
                lo = trial;
                value_lo = value;
                y_lo = attempt.y;
                if side == 1 {
                    value_hi *= 0.5;
                }
                side = 1;
            }
            None => {
                // the shorter step failed (should not happen): shrink the bracket
                hi = trial;
            }
        }
    }
    match system.motion {
        Motion::Moving(_) if lo > 0.0 => (lo, y_lo),
        Motion::Moving(_) => (hi, y_hi),
        Motion::Stuck => (hi, y_hi),
    }
}

/// Integrates `model` from the rest state (5.19) to `options.t_end`.
pub fn run_model(
    params: &UniformParams,
    model: Model,
    options: &RunOptions,
) -> Result<RunResult, UniformError> {
    params.validate()?;
    model.validate()?;
    options.validate()?;
    let label = model.label();
    let y0 = initial_state(params, model);
    let atol = DVector::from_vec(match model {
        Model::IversonGeorge { .. } => vec![1e-12, 1e-14, 1e-10],
        _ => vec![1e-12, 1e-14, 1e-14],
    });
    let mut integrator = Rosenbrock::new(
        options.method,
        Tolerances {
            rtol: options.rtol,
            atol,
        },
    );
    let mut y = DVector::from_row_slice(&y0);
    let mut motion = motion_at_rest(params, model, &y0).ok_or(UniformError::InvalidParameter {
        name: "phi0",
        value: params.phi0,
        expected: "an initial state where the model is defined",
    })?;
    let mut motion_events = Vec::new();
    if let Motion::Moving(sign) = motion {
        motion_events.push(MotionEvent::Started { t: 0.0, sign });
    }
    let times = options.output_times();
    let system_for = |motion| UniformSystem {
        params,
        model,
        motion,
    };
    let initial_row = system_for(motion)
        .row(0.0, y.as_slice())
        .expect("initial state evaluated above");
    let mut rows = vec![initial_row];
    let mut crossings = Vec::new();
    let mut previous_gap = initial_row.phi - initial_row.phi_ceq;
    let mut t = 0.0;
    let mut h = options.initial_step;
    let mut next_output = 1;
    let mut attempts = 0usize;
    while next_output < times.len() {
        let target = times[next_output];
        let remaining = target - t;
        let clipped = h >= remaining * 0.999;
        let step = if clipped { remaining } else { h };
        attempts += 1;
        if attempts > options.max_steps {
            return Err(UniformError::TooManySteps {
                model: label,
                t,
                max_steps: options.max_steps,
            });
        }
        let system = system_for(motion);
        let attempt = integrator.attempt(&system, &y, step);
        if !attempt.accepted {
            h = attempt.next_h;
            if h <= 1e-15 * t.max(1e-9) {
                return Err(UniformError::StepSizeUnderflow { model: label, t, h });
            }
            continue;
        }
        let mut y_new = attempt.y;
        let mut step_taken = step;
        let mut next_h = if clipped {
            attempt.next_h.max(h)
        } else {
            attempt.next_h
        };
        let mut switched = false;
        let value_end = switching_value(&system, &y_new).unwrap_or(0.0);
        if value_end < 0.0 {
            let value_start = switching_value(&system, &y).unwrap_or(0.0);
            let tolerance = match motion {
                Motion::Moving(_) => 1e-13,
                Motion::Stuck => {
                    1e-10
                        * system
                            .evaluate(y.as_slice())
                            .map_or(1.0, |e| e.friction.abs())
                }
            };
            let (length, state) = locate_switch(
                &mut integrator,
                &system,
                &y,
                value_start,
                step,
                y_new,
                value_end,
                tolerance,
            );
            step_taken = length;
            y_new = state;
            next_h = step;
            switched = true;
        }
        t = if step_taken == remaining {
            target
        } else {
            t + step_taken
        };
        y = y_new;
        if switched {
            match motion {
                Motion::Moving(_) => {
                    y[1] = 0.0;
                    motion = motion_at_rest(params, model, y.as_slice()).unwrap_or(Motion::Stuck);
                    match motion {
                        Motion::Stuck => motion_events.push(MotionEvent::Stopped { t }),
                        Motion::Moving(sign) => {
                            motion_events.push(MotionEvent::Started { t, sign })
                        }
                    }
                }
                Motion::Stuck => {
                    let drive = system.evaluate(y.as_slice()).map_or(1.0, |e| e.drive);
                    let sign = if drive < 0.0 { -1.0 } else { 1.0 };
                    motion = Motion::Moving(sign);
                    motion_events.push(MotionEvent::Started { t, sign });
                }
            }
        }
        let system = system_for(motion);
        if let Some(row) = system.row(t, y.as_slice()) {
            let gap = row.phi - row.phi_ceq;
            if gap != 0.0 && previous_gap != 0.0 && gap.signum() != previous_gap.signum() {
                let fraction = previous_gap / (previous_gap - gap);
                crossings.push(CriticalCrossing {
                    t: t - step_taken + fraction * step_taken,
                    to_dilation: gap > 0.0,
                });
            }
            if gap != 0.0 {
                previous_gap = gap;
            }
            if t == target {
                rows.push(row);
                next_output += 1;
            }
        }
        h = next_h;
    }
    Ok(RunResult {
        model,
        rows,
        stats: integrator.stats,
        crossings,
        motion_events,
        initial_solid_volume: initial_row.solid_volume,
    })
}
