//! Closure laws of the two-phase two-layer model with dilatancy (Bouchut, Fernández-Nieto,
//! Mangeney & Narbona-Reina, J. Fluid Mech. 2016), as pure functions on scalars.
//!
//! This is the one closures module of lahar: the uniform immersed models of §5
//! ([`crate::uniform`]) and the 2D two-phase solver evaluate the same functions. Every function
//! takes depth-averaged values (the paper's overbars are dropped: `phi` is φ̄, `h_m` the mixture
//! thickness, `gamma_dot` the averaged shear rate γ̄̇) in SI units and returns SI values.
//!
//! | quantity | function | equation |
//! |---|---|---|
//! | permeability κ(φ) | [`kozeny_carman_permeability`], [`iverson_george_permeability`], [`PermeabilityLaw`] | (5.6b), §3.3 |
//! | drag β = (1−φ)²η_f/κ | [`drag_coefficient`] | (3.38), (5.6a) |
//! | shear rate γ̇ = c·\|v\|/h_m | [`shear_rate`] | (5.9a) with c = 3, §4.6 with c = 1 |
//! | tan ψ = K(φ − φ_c^eq) | [`tan_dilatancy_angle`] | (2.17), (5.8a) |
//! | Φ = Kγ̇(φ − φ_c^eq) | [`dilatancy_rate`] | (2.19), (3.32), (4.51) |
//! | tan δ_eff = tan δ + K(φ − φ_c^eq) | [`effective_friction`] | (2.20), (4.50) |
//! | φ_c^eq, closure (A) | [`critical_fraction_inertial`], [`critical_fraction_iverson_george`] | (4.52), (5.8b), (4.53) |
//! | φ_c^eq, closure (B) | [`critical_fraction_closure_b`] with [`ExponentialCriticalPressure`] | (4.54), §2.4 |
//! | Φ, closure (C) | [`dilatancy_rate_closure_c`] | (4.55)–(4.56) |
//! | excess pore pressure, case (I) | [`bed_excess_pore_pressure_case1`], [`mean_excess_pore_pressure_case1`] | (3.57), (4.15), (5.5b) |
//! | excess pore pressure, case (II) | [`bed_excess_pore_pressure_case2`], [`mean_excess_pore_pressure_case2`] | (3.58)–(3.59), (4.16) |
//! | p_s\|b with closure (A), case (I) | [`closure_a_bed_state`] (the quadratic noted after (5.9)) | (3.50), (5.5), (5.7)–(5.8) |
//!
//! Conventions: Φ > 0 is dilation (the mixture swells, fluid is sucked in, the excess pore
//! pressure is negative and the friction grows); Φ < 0 is contraction (fluid expelled, excess
//! pore pressure positive, friction reduced) — §2.3 items (i)–(ii) and the end of §3.5.

/// Shear-rate factor of the uniform immersed tests of §5: γ̇ = 3|v|/h_m, (5.9a) and (4.18b).
pub const SHEAR_RATE_FACTOR_UNIFORM: f64 = 3.0;

/// Shear-rate factor of the thin-layer discussion of §4.6: γ̇ = |v|/h_m.
pub const SHEAR_RATE_FACTOR_THIN_LAYER: f64 = 1.0;

/// Kozeny–Carman constant of (5.6b) (the 150 of Pailha & Pouliquen 2009).
pub const KOZENY_CARMAN_CONSTANT: f64 = 150.0;

/// Kozeny–Carman permeability (5.6b): κ = (1−φ)³ d² / (150 φ²), in m².
///
/// `phi` is the solid volume fraction in (0, 1) and `grain_diameter` the grain diameter d (m).
/// Decreasing in φ, infinite at φ = 0 and zero at φ = 1.
pub fn kozeny_carman_permeability(phi: f64, grain_diameter: f64) -> f64 {
    let fluid = 1.0 - phi;
    fluid * fluid * fluid * grain_diameter * grain_diameter / (KOZENY_CARMAN_CONSTANT * phi * phi)
}

/// Iverson & George (2014) permeability quoted in §3.3: κ = κ₀ exp((φ_ref − φ)/s), in m².
///
/// The paper uses κ₀ ≈ 10⁻¹¹ m² (10⁻⁷ m² for highly mobile flows), φ_ref = 0.6 and s = 0.04
/// ([`PermeabilityLaw::iverson_george`] gives those defaults).
pub fn iverson_george_permeability(phi: f64, kappa0: f64, phi_ref: f64, scale: f64) -> f64 {
    kappa0 * ((phi_ref - phi) / scale).exp()
}

/// A permeability law κ(φ) (m²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PermeabilityLaw {
    /// Kozeny–Carman (5.6b), as in Pailha & Pouliquen (2009) and §5.
    KozenyCarman {
        /// Grain diameter d (m).
        grain_diameter: f64,
    },
    /// Iverson & George (2014), §3.3: κ = κ₀ exp((φ_ref − φ)/scale).
    IversonGeorge {
        /// κ₀ (m²).
        kappa0: f64,
        /// Reference volume fraction (0.6 in the paper).
        phi_ref: f64,
        /// e-folding scale of the exponential (0.04 in the paper).
        scale: f64,
    },
    /// A constant permeability (m²).
    Constant {
        /// κ (m²).
        kappa: f64,
    },
}

impl PermeabilityLaw {
    /// The Iverson–George law with the constants of §3.3 (φ_ref = 0.6, scale = 0.04).
    pub fn iverson_george(kappa0: f64) -> Self {
        PermeabilityLaw::IversonGeorge {
            kappa0,
            phi_ref: 0.6,
            scale: 0.04,
        }
    }

    /// κ(φ) in m².
    pub fn permeability(&self, phi: f64) -> f64 {
        match *self {
            PermeabilityLaw::KozenyCarman { grain_diameter } => {
                kozeny_carman_permeability(phi, grain_diameter)
            }
            PermeabilityLaw::IversonGeorge {
                kappa0,
                phi_ref,
                scale,
            } => iverson_george_permeability(phi, kappa0, phi_ref, scale),
            PermeabilityLaw::Constant { kappa } => kappa,
        }
    }
}

/// Drag coefficient (3.38), (5.6a): β = (1−φ)² η_f / κ, in Pa s m⁻² (kg m⁻³ s⁻¹).
///
/// The drag force per unit volume on the solid is β(u − v).
pub fn drag_coefficient(phi: f64, eta_f: f64, permeability: f64) -> f64 {
    let fluid = 1.0 - phi;
    fluid * fluid * eta_f / permeability
}

/// Depth-averaged shear rate γ̇ = factor·|v|/h_m (s⁻¹).
///
/// `factor` is [`SHEAR_RATE_FACTOR_UNIFORM`] (= 3, (5.9a), the linear velocity profile of
/// Pailha & Pouliquen 2009, (4.18b)) or [`SHEAR_RATE_FACTOR_THIN_LAYER`] (= 1, §4.6).
pub fn shear_rate(speed: f64, h_m: f64, factor: f64) -> f64 {
    factor * speed.abs() / h_m
}

/// Linearised dilatancy angle (2.17), (5.8a): tan ψ = K(φ − φ_c^eq).
///
/// Positive for a dense packing (φ > φ_c^eq, dilation), negative for a loose one.
pub fn tan_dilatancy_angle(dilatancy_k: f64, phi: f64, phi_ceq: f64) -> f64 {
    dilatancy_k * (phi - phi_ceq)
}

/// Dilatancy closure (2.19), (3.32), (4.51): Φ = ∇·v = K γ̇ (φ − φ_c^eq) (s⁻¹).
///
/// With (4.6), ∂_t φ + v·∇φ = −φΦ: φ_c^eq attracts φ at the rate Kγ̇φ.
pub fn dilatancy_rate(dilatancy_k: f64, gamma_dot: f64, phi: f64, phi_ceq: f64) -> f64 {
    gamma_dot * tan_dilatancy_angle(dilatancy_k, phi, phi_ceq)
}

/// Effective bottom friction coefficient (2.20), (4.50): tan δ_eff = tan δ + K(φ − φ_c^eq).
///
/// Returned as the paper writes it (not clipped): it is negative only for a packing so loose
/// that K(φ_c^eq − φ) > tan δ, and callers that use it as a Coulomb coefficient should take the
/// positive part.
pub fn effective_friction(tan_delta: f64, dilatancy_k: f64, phi: f64, phi_ceq: f64) -> f64 {
    tan_delta + tan_dilatancy_angle(dilatancy_k, phi, phi_ceq)
}

/// Critical volume fraction from the viscous inertial number, closure (A) in the form (4.52),
/// (5.8b) of Pailha & Pouliquen (2009): φ_c^eq = φ_c^stat − K₂ η_f γ̇ / p_s|b.
///
/// `p_s_b` must be positive (the function returns −∞ for `p_s_b = 0` and `gamma_dot > 0`, and
/// φ_c^stat when `gamma_dot = 0`). Decreasing in γ̇, increasing in p_s|b.
pub fn critical_fraction_inertial(
    phi_c_stat: f64,
    k2: f64,
    eta_f: f64,
    gamma_dot: f64,
    p_s_b: f64,
) -> f64 {
    if gamma_dot == 0.0 {
        phi_c_stat
    } else {
        phi_c_stat - k2 * eta_f * gamma_dot / p_s_b
    }
}

/// Critical volume fraction of Iverson & George (2014), closure (A) in the form (4.53):
/// φ_c^eq = φ_c^stat / (1 + √N), N = η_f γ̇ / (ρ_s γ̇² δ² + p_s|b).
///
/// `collision_length` is δ of (4.53b), a length associated with grain collisions (m).
pub fn critical_fraction_iverson_george(
    phi_c_stat: f64,
    eta_f: f64,
    gamma_dot: f64,
    rho_s: f64,
    collision_length: f64,
    p_s_b: f64,
) -> f64 {
    let denominator = rho_s * gamma_dot * gamma_dot * collision_length * collision_length + p_s_b;
    if gamma_dot == 0.0 {
        return phi_c_stat;
    }
    let n = eta_f * gamma_dot / denominator;
    phi_c_stat / (1.0 + n.sqrt())
}

/// Bed value of the hydrostatic solid pressure, the first term of (3.50):
/// φ(ρ_s − ρ_f) g cos θ h_m (Pa). `g_cos_theta` is g cos θ (m s⁻²).
pub fn bed_hydrostatic_solid_pressure(
    phi: f64,
    rho_s: f64,
    rho_f: f64,
    g_cos_theta: f64,
    h_m: f64,
) -> f64 {
    phi * (rho_s - rho_f) * g_cos_theta * h_m
}

/// Depth-averaged hydrostatic solid pressure (4.54b): ½(ρ_s − ρ_f) φ g cos θ h_m (Pa).
pub fn mean_hydrostatic_solid_pressure(
    phi: f64,
    rho_s: f64,
    rho_f: f64,
    g_cos_theta: f64,
    h_m: f64,
) -> f64 {
    0.5 * bed_hydrostatic_solid_pressure(phi, rho_s, rho_f, g_cos_theta, h_m)
}

/// Critical pressure law of Iverson & George (2014) quoted in §2.4:
/// p_c^eq(φ)/p₀ = exp((φ − φ_min)/a) − 1, with 0.01 ≤ a ≤ 0.05 and 10 Pa ≤ p₀ ≤ 1000 Pa.
///
/// It is increasing in φ, so its inverse φ_c^eq(p) is the pressure-only critical volume
/// fraction of §2.4 used by closures (B) and (C).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExponentialCriticalPressure {
    /// p₀ (Pa).
    pub p0: f64,
    /// φ_min, the volume fraction where p_c^eq vanishes.
    pub phi_min: f64,
    /// a, the e-folding scale in φ.
    pub a: f64,
}

impl ExponentialCriticalPressure {
    /// p_c^eq(φ) (Pa).
    pub fn pressure(&self, phi: f64) -> f64 {
        self.p0 * (((phi - self.phi_min) / self.a).exp() - 1.0)
    }

    /// dp_c^eq/dφ (Pa), the stiffness entering the diffusion coefficient (2.27).
    pub fn pressure_derivative(&self, phi: f64) -> f64 {
        self.p0 / self.a * ((phi - self.phi_min) / self.a).exp()
    }

    /// φ_c^eq(p), the inverse of [`Self::pressure`]: φ_min + a ln(1 + p/p₀). Valid for p > −p₀.
    pub fn critical_fraction(&self, pressure: f64) -> f64 {
        self.phi_min + self.a * (pressure / self.p0).ln_1p()
    }
}

/// Closure (B), (4.54): φ_c^eq = φ_c^eq(p̄_s^hydro) with p̄_s^hydro = ½(ρ_s − ρ_f) φ g cos θ h_m.
pub fn critical_fraction_closure_b(
    law: &ExponentialCriticalPressure,
    phi: f64,
    rho_s: f64,
    rho_f: f64,
    g_cos_theta: f64,
    h_m: f64,
) -> f64 {
    law.critical_fraction(mean_hydrostatic_solid_pressure(
        phi,
        rho_s,
        rho_f,
        g_cos_theta,
        h_m,
    ))
}

/// Closure (C), (4.55)–(4.56): the dilatancy rate Φ = K_p γ̇ (p_c^eq(φ) − p̄_s) with p̄_s from
/// (4.48) and the mean excess pore pressure of case (I) or (II), solved for Φ:
///
/// (1 + β K_p γ̇ h_m² / (3(1−φ)²)) Φ = K_p γ̇ (p_c^eq(φ) − ½(ρ_s−ρ_f)φ g cos θ h_m − S_II),
///
/// S_II = β/(1−φ) (h_m²/(3(1−φ)) ∇·((1−φ)(u−v)) − (h_m/2)(u−v)·∇b).
///
/// `critical_pressure` is p_c^eq(φ) (Pa), `mean_hydrostatic` the value of
/// [`mean_hydrostatic_solid_pressure`], `div_relative_flux` = ∇·((1−φ)(u−v)) (s⁻¹) and
/// `relative_velocity_dot_grad_b` = (u−v)·∇b (m s⁻¹); pass zeros for both for case (I).
#[allow(clippy::too_many_arguments)]
pub fn dilatancy_rate_closure_c(
    k_p: f64,
    gamma_dot: f64,
    critical_pressure: f64,
    mean_hydrostatic: f64,
    beta: f64,
    phi: f64,
    h_m: f64,
    div_relative_flux: f64,
    relative_velocity_dot_grad_b: f64,
) -> f64 {
    let fluid = 1.0 - phi;
    let source_ii = beta / fluid
        * (h_m * h_m / (3.0 * fluid) * div_relative_flux
            - 0.5 * h_m * relative_velocity_dot_grad_b);
    let lhs = 1.0 + beta * k_p * gamma_dot * h_m * h_m / (3.0 * fluid * fluid);
    k_p * gamma_dot * (critical_pressure - mean_hydrostatic - source_ii) / lhs
}

/// The factor c = β h_m² / (2(1−φ)²) (Pa s) with (p_fm^e)|b = −c Φ in case (I), (4.15a), (5.5b).
///
/// α times it is the relaxation time t_IG of (5.18).
pub fn bed_excess_pressure_factor(beta: f64, phi: f64, h_m: f64) -> f64 {
    let fluid = 1.0 - phi;
    beta * h_m * h_m / (2.0 * fluid * fluid)
}

/// Bed excess pore pressure, case (I), (3.57a), (4.15a), (5.5b):
/// (p_fm^e)|b = −β/(1−φ)² · h_m²/2 · Φ (Pa). Opposite in sign to Φ.
pub fn bed_excess_pore_pressure_case1(beta: f64, phi: f64, h_m: f64, dilatancy: f64) -> f64 {
    -bed_excess_pressure_factor(beta, phi, h_m) * dilatancy
}

/// Depth-averaged excess pore pressure, case (I), (3.57b), (4.15b):
/// p̄_fm^e = −β/(1−φ)² · h_m²/3 · Φ (Pa), i.e. 2/3 of the bed value.
pub fn mean_excess_pore_pressure_case1(beta: f64, phi: f64, h_m: f64, dilatancy: f64) -> f64 {
    let fluid = 1.0 - phi;
    -beta / (fluid * fluid) * h_m * h_m / 3.0 * dilatancy
}

/// Bed excess pore pressure, case (II), (3.58), (4.16):
/// (p_fm^e)|b = −β/(1−φ) ((h_m²/2)(Φ + ∇·((1−φ)(u−v)))/(1−φ) − h_m (u−v)·∇b) (Pa).
pub fn bed_excess_pore_pressure_case2(
    beta: f64,
    phi: f64,
    h_m: f64,
    dilatancy: f64,
    div_relative_flux: f64,
    relative_velocity_dot_grad_b: f64,
) -> f64 {
    let fluid = 1.0 - phi;
    -beta / fluid
        * (0.5 * h_m * h_m * (dilatancy + div_relative_flux) / fluid
            - h_m * relative_velocity_dot_grad_b)
}

/// Depth-averaged excess pore pressure, case (II), (3.59), (4.16):
/// p̄_fm^e = −β/(1−φ) ((h_m²/3)(Φ + ∇·((1−φ)(u−v)))/(1−φ) − (h_m/2)(u−v)·∇b) (Pa).
pub fn mean_excess_pore_pressure_case2(
    beta: f64,
    phi: f64,
    h_m: f64,
    dilatancy: f64,
    div_relative_flux: f64,
    relative_velocity_dot_grad_b: f64,
) -> f64 {
    let fluid = 1.0 - phi;
    -beta / fluid
        * (h_m * h_m / 3.0 * (dilatancy + div_relative_flux) / fluid
            - 0.5 * h_m * relative_velocity_dot_grad_b)
}

/// The bed state given by closure (A) with the excess pore pressure of case (I).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BedState {
    /// Bed solid pressure p_s|b (Pa), (3.50), (5.5a). Positive whenever γ̇ > 0.
    pub p_s_b: f64,
    /// Bed excess pore pressure (p_fm^e)|b = p^hydro − p_s|b (Pa), (5.5b).
    pub p_e_b: f64,
    /// Critical volume fraction φ_c^eq, (5.8b).
    pub phi_ceq: f64,
    /// tan ψ = K(φ − φ_c^eq), (5.8a).
    pub tan_psi: f64,
    /// Φ = γ̇ tan ψ (s⁻¹), (5.7).
    pub dilatancy: f64,
    /// tan δ_eff = tan δ + tan ψ, (5.9b) (not clipped).
    pub tan_delta_eff: f64,
}

/// Solves the coupled closure (A) + case (I) system for the bed solid pressure — the quadratic
/// noted after (5.9) — and returns the whole bed state.
///
/// The unknown P = p_s|b satisfies (3.50)/(5.5) with (5.7)–(5.8):
///
/// P = P_h − p_e, p_e = −c Φ, Φ = K γ̇ (φ − φ_c^stat + K₂ η_f γ̇ / P),
///
/// with P_h = `p_hydro` the bed hydrostatic value and c = `excess_factor` (c = β h_m²/(2(1−φ)²)
/// from [`bed_excess_pressure_factor`], times 2K₄/3 for the Pailha–Pouliquen variant of §5.5.3).
/// Multiplying by P gives P² − a P − b = 0 with a = P_h + c K γ̇ (φ − φ_c^stat) and
/// b = c K K₂ η_f γ̇² ≥ 0. The product of the roots is −b ≤ 0: there is exactly one positive and
/// one negative root. The physical one is the positive root P = (a + √(a² + 4b))/2:
/// it is the only one with p_s|b > 0 (no tension in the grain skeleton, the positive part in
/// (4.10b) never needs to act), the only one with φ_c^eq < φ_c^stat as (5.8b) intends
/// (η_f γ̇ / P is a positive inertial number), and the one that tends continuously to the
/// hydrostatic P_h as γ̇ → 0. It is evaluated without cancellation (2b/(√(a²+4b) − a) when
/// a < 0). With γ̇ = 0 the state is hydrostatic: P = P_h, φ_c^eq = φ_c^stat, Φ = 0.
#[allow(clippy::too_many_arguments)]
pub fn closure_a_bed_state(
    p_hydro: f64,
    excess_factor: f64,
    dilatancy_k: f64,
    gamma_dot: f64,
    phi: f64,
    phi_c_stat: f64,
    k2: f64,
    eta_f: f64,
    tan_delta: f64,
) -> BedState {
    if gamma_dot == 0.0 {
        let tan_psi = tan_dilatancy_angle(dilatancy_k, phi, phi_c_stat);
        return BedState {
            p_s_b: p_hydro,
            p_e_b: 0.0,
            phi_ceq: phi_c_stat,
            tan_psi,
            dilatancy: 0.0,
            tan_delta_eff: tan_delta + tan_psi,
        };
    }
    let ck = excess_factor * dilatancy_k * gamma_dot;
    let a = p_hydro + ck * (phi - phi_c_stat);
    let b = ck * k2 * eta_f * gamma_dot;
    let root = (a * a + 4.0 * b).sqrt();
    let p_s_b = if a >= 0.0 {
        0.5 * (a + root)
    } else {
        2.0 * b / (root - a)
    };
    let phi_ceq = critical_fraction_inertial(phi_c_stat, k2, eta_f, gamma_dot, p_s_b);
    let tan_psi = tan_dilatancy_angle(dilatancy_k, phi, phi_ceq);
    BedState {
        p_s_b,
        p_e_b: p_hydro - p_s_b,
        phi_ceq,
        tan_psi,
        dilatancy: gamma_dot * tan_psi,
        tan_delta_eff: tan_delta + tan_psi,
    }
}

/// The material and closure constants shared by the uniform models and the 2D solver.
///
/// Defaults are the common data (5.20) of the paper with the low-viscosity fluid of §5.5 (i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosureParams {
    /// Grain density ρ_s (kg m⁻³).
    pub rho_s: f64,
    /// Fluid density ρ_f (kg m⁻³).
    pub rho_f: f64,
    /// Fluid dynamic viscosity η_f (Pa s).
    pub eta_f: f64,
    /// Permeability law κ(φ).
    pub permeability: PermeabilityLaw,
    /// Static critical volume fraction φ_c^stat of (4.52).
    pub phi_c_stat: f64,
    /// Dilatancy constant K of (2.17), (4.51).
    pub dilatancy_k: f64,
    /// Viscous bottom-friction constant K₁ of (5.4b).
    pub k1: f64,
    /// Inertial-number constant K₂ of (4.52).
    pub k2: f64,
    /// Static Coulomb friction coefficient tan δ.
    pub tan_delta: f64,
    /// Shear-rate factor c in γ̇ = c|v|/h_m ([`SHEAR_RATE_FACTOR_UNIFORM`] = 3 in §5).
    pub shear_rate_factor: f64,
}

impl Default for ClosureParams {
    fn default() -> Self {
        ClosureParams {
            rho_s: 2500.0,
            rho_f: 1026.0,
            eta_f: 9.8e-3,
            permeability: PermeabilityLaw::KozenyCarman {
                grain_diameter: 160e-6,
            },
            phi_c_stat: 0.582,
            dilatancy_k: 4.09,
            k1: 90.5,
            k2: 25.0,
            tan_delta: 0.415,
            shear_rate_factor: SHEAR_RATE_FACTOR_UNIFORM,
        }
    }
}

impl ClosureParams {
    /// κ(φ) (m²).
    pub fn permeability(&self, phi: f64) -> f64 {
        self.permeability.permeability(phi)
    }

    /// β(φ) = (1−φ)² η_f / κ(φ), (3.38).
    pub fn drag(&self, phi: f64) -> f64 {
        drag_coefficient(phi, self.eta_f, self.permeability(phi))
    }

    /// γ̇ = c|v|/h_m.
    pub fn shear_rate(&self, speed: f64, h_m: f64) -> f64 {
        shear_rate(speed, h_m, self.shear_rate_factor)
    }

    /// Bed hydrostatic solid pressure φ(ρ_s−ρ_f) g cos θ h_m, (3.50).
    pub fn bed_hydrostatic(&self, phi: f64, g_cos_theta: f64, h_m: f64) -> f64 {
        bed_hydrostatic_solid_pressure(phi, self.rho_s, self.rho_f, g_cos_theta, h_m)
    }

    /// φ_c^eq of closure (A), (4.52).
    pub fn critical_fraction(&self, gamma_dot: f64, p_s_b: f64) -> f64 {
        critical_fraction_inertial(self.phi_c_stat, self.k2, self.eta_f, gamma_dot, p_s_b)
    }

    /// [`closure_a_bed_state`] with these constants, for a given hydrostatic bed pressure and
    /// excess-pressure factor c.
    pub fn bed_state(
        &self,
        p_hydro: f64,
        excess_factor: f64,
        gamma_dot: f64,
        phi: f64,
    ) -> BedState {
        closure_a_bed_state(
            p_hydro,
            excess_factor,
            self.dilatancy_k,
            gamma_dot,
            phi,
            self.phi_c_stat,
            self.k2,
            self.eta_f,
            self.tan_delta,
        )
    }

    /// Bed shear stress τ_b = (tan δ_eff)₊ (p_s|b)₊ + K₁ η_f γ̇ of (5.4b) (Pa); the Coulomb part
    /// takes positive parts so that friction never drives the flow, (4.10b).
    pub fn bed_shear_stress(&self, tan_delta_eff: f64, p_s_b: f64, gamma_dot: f64) -> f64 {
        tan_delta_eff.max(0.0) * p_s_b.max(0.0) + self.k1 * self.eta_f * gamma_dot
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kozeny_carman_is_decreasing_and_matches_formula() {
        let d = 160e-6;
        // exact value at φ = 0.5: 0.125 d² / (150·0.25)
        let k = kozeny_carman_permeability(0.5, d);
        assert!((k - 0.125 * d * d / 37.5).abs() <= 1e-15 * k);
        let mut previous = f64::INFINITY;
        for i in 1..100 {
            let phi = i as f64 / 100.0;
            let k = kozeny_carman_permeability(phi, d);
            assert!(k < previous, "κ must decrease with φ");
            previous = k;
        }
        assert_eq!(kozeny_carman_permeability(1.0, d), 0.0);
    }

    #[test]
    fn iverson_george_permeability_reference_and_efolding() {
        let law = PermeabilityLaw::iverson_george(1e-11);
        assert!((law.permeability(0.6) - 1e-11).abs() < 1e-25);
        let ratio = law.permeability(0.56) / law.permeability(0.6);
        assert!((ratio - 1f64.exp()).abs() < 1e-12);
    }

    #[test]
    fn drag_relaxation_time_matches_table_2_order() {
        // β at φ = 0.582 with the high-viscosity fluid: t_rel = ρ_s/β ≈ 5.5e-6 s (Table 2).
        let params = ClosureParams {
            eta_f: 96e-3,
            ..ClosureParams::default()
        };
        let t_rel = params.rho_s / params.drag(0.582);
        assert!((t_rel / 5.5e-6 - 1.0).abs() < 0.02, "t_rel = {t_rel}");
        // Kozeny–Carman drag is 150 η φ²/((1−φ) d²)
        let beta = params.drag(0.5);
        let exact = 150.0 * 96e-3 * 0.25 / (0.5 * 160e-6 * 160e-6);
        assert!((beta / exact - 1.0).abs() < 1e-14);
    }

    #[test]
    fn shear_rate_factor_and_sign() {
        assert!(
            (shear_rate(-0.3, 0.1, 3.0) - 9.0).abs() < 1e-14,
            "γ̇ uses |v|"
        );
        assert!((shear_rate(0.3, 0.1, 1.0) - 3.0).abs() < 1e-15);
    }

    #[test]
    fn dilatancy_signs() {
        let k = 4.09;
        // dense: dilation, friction increased
        assert!(dilatancy_rate(k, 2.0, 0.59, 0.58) > 0.0);
        assert!(effective_friction(0.415, k, 0.59, 0.58) > 0.415);
        // loose: contraction, friction reduced
        assert!(dilatancy_rate(k, 2.0, 0.57, 0.58) < 0.0);
        assert!(effective_friction(0.415, k, 0.57, 0.58) < 0.415);
        // at rest no dilatancy whatever the packing
        assert_eq!(dilatancy_rate(k, 0.0, 0.5, 0.58), 0.0);
        // exact value
        assert!((dilatancy_rate(k, 2.0, 0.59, 0.58) - 2.0 * k * 0.01).abs() < 1e-15);
    }

    #[test]
    fn critical_fraction_limits_and_monotonicity() {
        let (phi_stat, k2, eta) = (0.582, 25.0, 1e-2);
        assert_eq!(
            critical_fraction_inertial(phi_stat, k2, eta, 0.0, 10.0),
            phi_stat
        );
        let mut previous = phi_stat;
        for i in 1..20 {
            let gd = i as f64;
            let phi = critical_fraction_inertial(phi_stat, k2, eta, gd, 50.0);
            assert!(phi < previous, "φ_c^eq decreases with γ̇");
            previous = phi;
        }
        // increases with pressure toward φ_stat
        let low = critical_fraction_inertial(phi_stat, k2, eta, 1.0, 10.0);
        let high = critical_fraction_inertial(phi_stat, k2, eta, 1.0, 1e6);
        assert!(low < high && high < phi_stat && phi_stat - high < 1e-6);
        // Iverson–George form: φ_stat at rest, decreasing in γ̇
        let ig0 = critical_fraction_iverson_george(phi_stat, eta, 0.0, 2500.0, 1e-3, 50.0);
        let ig1 = critical_fraction_iverson_george(phi_stat, eta, 1.0, 2500.0, 1e-3, 50.0);
        let ig2 = critical_fraction_iverson_george(phi_stat, eta, 10.0, 2500.0, 1e-3, 50.0);
        assert_eq!(ig0, phi_stat);
        assert!(ig2 < ig1 && ig1 < phi_stat);
    }

    #[test]
    fn exponential_critical_pressure_inverse() {
        let law = ExponentialCriticalPressure {
            p0: 100.0,
            phi_min: 0.5,
            a: 0.03,
        };
        assert_eq!(law.pressure(0.5), 0.0);
        for &phi in &[0.52, 0.55, 0.6, 0.62] {
            let p = law.pressure(phi);
            assert!((law.critical_fraction(p) - phi).abs() < 1e-13);
            // derivative against central difference
            let h = 1e-6;
            let fd = (law.pressure(phi + h) - law.pressure(phi - h)) / (2.0 * h);
            assert!((fd / law.pressure_derivative(phi) - 1.0).abs() < 1e-7);
        }
        // closure (B): increasing in thickness (pressure)
        let b1 = critical_fraction_closure_b(&law, 0.58, 2500.0, 1000.0, 9.0, 0.01);
        let b2 = critical_fraction_closure_b(&law, 0.58, 2500.0, 1000.0, 9.0, 0.02);
        assert!(b2 > b1);
    }

    #[test]
    fn closure_c_reduces_to_linear_law_without_drag() {
        // β = 0: Φ = K_p γ̇ (p_c − p̄_hydro)
        let phi = dilatancy_rate_closure_c(1e-3, 2.0, 30.0, 20.0, 0.0, 0.55, 0.01, 0.0, 0.0);
        assert!((phi - 1e-3 * 2.0 * 10.0).abs() < 1e-15);
        // with drag it is reduced in magnitude but keeps its sign, and the residual of
        // Φ = K_p γ̇ (p_c − p̄_s) with p̄_s = p̄_hydro − p̄_e (case I) vanishes
        let (kp, gd, pc, ph, beta, ph_, h) = (1e-3, 2.0, 30.0, 20.0, 1e7, 0.55, 0.01);
        let rate = dilatancy_rate_closure_c(kp, gd, pc, ph, beta, ph_, h, 0.0, 0.0);
        assert!(rate > 0.0 && rate < 1e-3 * 2.0 * 10.0);
        let mean_pe = mean_excess_pore_pressure_case1(beta, ph_, h, rate);
        let residual = rate - kp * gd * (pc - (ph - mean_pe));
        assert!(residual.abs() < 1e-12 * rate.abs());
    }

    #[test]
    fn excess_pore_pressure_case1_signs_and_ratio() {
        let (beta, phi, h) = (4e8, 0.58, 5e-3);
        let bed = bed_excess_pore_pressure_case1(beta, phi, h, 1e-3);
        let mean = mean_excess_pore_pressure_case1(beta, phi, h, 1e-3);
        assert!(bed < 0.0, "dilation gives a negative excess pore pressure");
        assert!((mean / bed - 2.0 / 3.0).abs() < 1e-14);
        assert!(bed_excess_pore_pressure_case1(beta, phi, h, -1e-3) > 0.0);
        // case (II) reduces to case (I) without relative velocity
        let bed2 = bed_excess_pore_pressure_case2(beta, phi, h, 1e-3, 0.0, 0.0);
        let mean2 = mean_excess_pore_pressure_case2(beta, phi, h, 1e-3, 0.0, 0.0);
        assert!((bed2 / bed - 1.0).abs() < 1e-14);
        assert!((mean2 / mean - 1.0).abs() < 1e-14);
    }

    #[test]
    fn quadratic_root_satisfies_the_coupled_system() {
        let params = ClosureParams::default();
        let (phi, h) = (0.576, 6.1e-3);
        let g_cos = 9.81 * 28f64.to_radians().cos();
        let p_h = params.bed_hydrostatic(phi, g_cos, h);
        let c = bed_excess_pressure_factor(params.drag(phi), phi, h);
        for &gd in &[1e-6, 1e-3, 0.1, 1.0, 10.0, 100.0, 1e4] {
            for &phi_try in &[0.50, 0.56, 0.576, 0.582, 0.592, 0.62] {
                let s = params.bed_state(p_h, c, gd, phi_try);
                assert!(s.p_s_b > 0.0, "positive root");
                // residual of P = P_h + c Φ with Φ from (5.7)-(5.8)
                let phi_ceq = params.critical_fraction(gd, s.p_s_b);
                let rate = dilatancy_rate(params.dilatancy_k, gd, phi_try, phi_ceq);
                let residual = s.p_s_b - (p_h + c * rate);
                let scale = p_h + (c * rate).abs();
                assert!(
                    residual.abs() <= 1e-11 * scale,
                    "residual {residual} at γ̇={gd}"
                );
                assert!(s.phi_ceq < params.phi_c_stat);
                assert!((s.p_e_b + c * s.dilatancy).abs() <= 1e-11 * scale);
            }
        }
        // γ̇ → 0 is continuous with the hydrostatic state
        let rest = params.bed_state(p_h, c, 0.0, phi);
        let tiny = params.bed_state(p_h, c, 1e-12, phi);
        assert_eq!(rest.p_s_b, p_h);
        assert!((tiny.p_s_b / p_h - 1.0).abs() < 1e-6);
    }

    #[test]
    fn loose_packing_is_fluidised_when_pore_pressure_exceeds_weight() {
        // very loose, slowly sheared: the excess pore pressure carries almost the whole weight,
        // p_s|b stays positive but ≪ hydrostatic (§4.6, "totally fluidized"); a hand solution
        // of the quadratic gives p_s|b ≈ 1.95 Pa against p_hydro ≈ 34.8 Pa
        let params = ClosureParams::default();
        let (phi, h) = (0.45, 6.1e-3);
        let p_h = params.bed_hydrostatic(phi, 8.6, h);
        let c = bed_excess_pressure_factor(params.drag(phi), phi, h);
        let s = params.bed_state(p_h, c, 1.0, phi);
        assert!(s.p_s_b > 0.0 && s.p_s_b < 0.1 * p_h, "p_s|b = {}", s.p_s_b);
        assert!((s.p_s_b - 1.95).abs() < 0.01, "p_s|b = {}", s.p_s_b);
        assert!(s.p_e_b > 0.9 * p_h && s.dilatancy < 0.0);
        // sheared fast, the same packing is denser than its critical fraction: the inertial
        // number lowers φ_c^eq below φ, Φ > 0 and p_s|b exceeds the hydrostatic value
        let fast = params.bed_state(p_h, c, 50.0, phi);
        assert!(fast.phi_ceq < phi && fast.dilatancy > 0.0 && fast.p_s_b > p_h);
    }
}
