//! The spatially uniform immersed configuration of §5 (Pailha & Pouliquen 2009): a granular
//! layer of thickness h_m under a deep fluid at rest with a horizontal free surface, on a slope
//! of angle |θ|, everything independent of x. Three models of that scene:
//!
//! * [`Model::Proposed`] — the paper's model (5.1)–(5.9): solid mass φh_m conserved, two
//!   velocities v (solid) and u (fluid in the mixture) coupled by drag, mass transfer
//!   V_f = −h_mΦ to the upper fluid;
//! * [`Model::PailhaPouliquen`] — §5.2: h_m constant, φ replaced by φ_c^stat in the inertia and
//!   gravity terms, no transfer term, and the empirical factor 2K₄/3 on the excess pore
//!   pressure (K₄ = 3/2 is the paper's own model, K₄ = 1.8 Pailha & Pouliquen's fit, §5.5.3);
//! * [`Model::IversonGeorge`] — (5.10)–(5.14): one mixture velocity and a bed solid pressure
//!   relaxing with the mixture compressibility α over t_IG (5.18).
//!
//! All closures come from [`crate::closures`]. [`run_model`] integrates a model with the
//! adaptive L-stable Rosenbrock scheme of [`integrator`], at logarithmically spaced output
//! times; [`steady_state`] gives the exact large-time state (5.21)–(5.23) and
//! [`characteristic_times`] the time scales of §5.4 (Table 2). [`cli::run`] is the
//! `lahar uniform` subcommand (CSV per run, PNG chart per data set).
//!
//! Sign convention: the paper takes θ < 0; here `slope_deg` is |θ| and the flow goes towards
//! positive v.

pub mod cli;
pub mod integrator;
pub mod models;
pub mod output;

pub use cli::{run, UniformArgs};
pub use models::{
    characteristic_times, release_from_rest, run_model, steady_state, CharacteristicTimes,
    CriticalCrossing, Model, MotionEvent, OutputRow, RunOptions, RunResult, SteadyState,
    UniformError,
};

use crate::closures::{ClosureParams, PermeabilityLaw, SHEAR_RATE_FACTOR_UNIFORM};

/// Gravity used by the paper's tests (m s⁻²).
pub const GRAVITY: f64 = 9.81;

/// Parameters of a uniform immersed run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UniformParams {
    /// Material and closure constants (densities, viscosity, permeability, K, K₁, K₂, …).
    pub closure: ClosureParams,
    /// Gravity g (m s⁻²).
    pub gravity: f64,
    /// Slope angle |θ| in degrees (the paper's θ is negative).
    pub slope_deg: f64,
    /// Initial mixture thickness h_m⁰ (m), (5.19d).
    pub h_m0: f64,
    /// Initial solid volume fraction φ⁰, (5.19c).
    pub phi0: f64,
    /// Bottom fluid friction coefficient k_b (kg m⁻² s⁻¹); 0 in the paper.
    pub k_b: f64,
    /// Coefficient of the mass-transfer momentum term ρ_f V_f u/h_m of (5.3) and (5.11):
    /// ½ as written in the paper, 1 for exact total momentum conservation (remark after (5.5)).
    pub exchange_momentum_factor: f64,
}

impl UniformParams {
    /// g cos θ.
    pub fn g_cos(&self) -> f64 {
        self.gravity * self.slope_deg.to_radians().cos()
    }

    /// g sin|θ|.
    pub fn g_sin(&self) -> f64 {
        self.gravity * self.slope_deg.to_radians().sin()
    }

    /// Solid mass per unit area over ρ_s, φ⁰h_m⁰ (m): invariant of the proposed and
    /// Iverson–George models, (5.1a), (5.10a).
    pub fn solid_volume(&self) -> f64 {
        self.phi0 * self.h_m0
    }

    /// Sets one parameter by name (the `--set NAME=VALUE` of `lahar uniform`).
    ///
    /// Names: `rho_s`, `rho_f`, `eta_f`, `d` (grain diameter; selects Kozeny–Carman (5.6b)),
    /// `kappa0` (selects the Iverson–George exponential law of §3.3), `kappa` (a constant
    /// permeability), `phi_c_stat`, `tan_delta`, `delta_deg`, `K`, `K1`, `K2`,
    /// `shear_rate_factor`, `theta_deg` (|θ|), `g`, `h_m0`, `phi0`, `k_b`, `exchange_factor`.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), UniformError> {
        let c = &mut self.closure;
        match name {
            "rho_s" => c.rho_s = value,
            "rho_f" => c.rho_f = value,
            "eta_f" => c.eta_f = value,
            "d" => {
                c.permeability = PermeabilityLaw::KozenyCarman {
                    grain_diameter: value,
                }
            }
            "kappa0" => c.permeability = PermeabilityLaw::iverson_george(value),
            "kappa" => c.permeability = PermeabilityLaw::Constant { kappa: value },
            "phi_c_stat" => c.phi_c_stat = value,
            "tan_delta" => c.tan_delta = value,
            "delta_deg" => c.tan_delta = value.to_radians().tan(),
            "K" => c.dilatancy_k = value,
            "K1" => c.k1 = value,
            "K2" => c.k2 = value,
            "shear_rate_factor" => c.shear_rate_factor = value,
            "theta_deg" => self.slope_deg = value.abs(),
            "g" => self.gravity = value,
            "h_m0" => self.h_m0 = value,
            "phi0" => self.phi0 = value,
            "k_b" => self.k_b = value,
            "exchange_factor" => self.exchange_momentum_factor = value,
            _ => {
                return Err(UniformError::UnknownParameter {
                    name: name.to_string(),
                })
            }
        }
        Ok(())
    }

    /// Checks that every parameter lies in its physical range.
    pub fn validate(&self) -> Result<(), UniformError> {
        let c = &self.closure;
        let check = |name: &'static str, value: f64, ok: bool, expected: &'static str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(UniformError::InvalidParameter {
                    name,
                    value,
                    expected,
                })
            }
        };
        check("rho_s", c.rho_s, c.rho_s > 0.0, "a positive density")?;
        check(
            "rho_f",
            c.rho_f,
            c.rho_f > 0.0 && c.rho_f < c.rho_s,
            "a density in (0, rho_s)",
        )?;
        check("eta_f", c.eta_f, c.eta_f > 0.0, "a positive viscosity")?;
        match c.permeability {
            PermeabilityLaw::KozenyCarman { grain_diameter } => check(
                "d",
                grain_diameter,
                grain_diameter > 0.0,
                "a positive grain diameter",
            )?,
            PermeabilityLaw::IversonGeorge { kappa0, scale, .. } => {
                check("kappa0", kappa0, kappa0 > 0.0, "a positive permeability")?;
                check("scale", scale, scale > 0.0, "a positive scale")?;
            }
            PermeabilityLaw::Constant { kappa } => {
                check("kappa", kappa, kappa > 0.0, "a positive permeability")?
            }
        }
        check(
            "phi_c_stat",
            c.phi_c_stat,
            c.phi_c_stat > 0.0 && c.phi_c_stat < 1.0,
            "a volume fraction in (0, 1)",
        )?;
        check(
            "tan_delta",
            c.tan_delta,
            c.tan_delta >= 0.0,
            "a non-negative coefficient",
        )?;
        check(
            "K",
            c.dilatancy_k,
            c.dilatancy_k >= 0.0,
            "a non-negative constant",
        )?;
        check("K1", c.k1, c.k1 >= 0.0, "a non-negative constant")?;
        check("K2", c.k2, c.k2 >= 0.0, "a non-negative constant")?;
        check(
            "shear_rate_factor",
            c.shear_rate_factor,
            c.shear_rate_factor > 0.0,
            "a positive factor",
        )?;
        check(
            "theta_deg",
            self.slope_deg,
            self.slope_deg < 90.0,
            "an angle below 90 degrees",
        )?;
        check("g", self.gravity, self.gravity > 0.0, "a positive gravity")?;
        check("h_m0", self.h_m0, self.h_m0 > 0.0, "a positive thickness")?;
        check(
            "phi0",
            self.phi0,
            self.phi0 > 0.0 && self.phi0 < 1.0,
            "a volume fraction in (0, 1)",
        )?;
        check(
            "k_b",
            self.k_b,
            self.k_b >= 0.0,
            "a non-negative coefficient",
        )?;
        check(
            "exchange_factor",
            self.exchange_momentum_factor,
            true,
            "a finite number",
        )?;
        Ok(())
    }
}

/// The four data sets of §5.5: common data (5.20) with the low- or high-viscosity fluid and a
/// loose or dense initial packing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataSet {
    /// η_f = 9.8×10⁻³ Pa s, ρ_f = 1026 kg m⁻³, |θ| = 28°, h_m⁰ = 6.1 mm, φ⁰ = 0.576.
    LowViscosityLoose,
    /// As low-loose with φ⁰ = 0.592.
    LowViscosityDense,
    /// η_f = 96×10⁻³ Pa s, ρ_f = 1041 kg m⁻³, |θ| = 25°, h_m⁰ = 4.9 mm, φ⁰ = 0.562.
    HighViscosityLoose,
    /// As high-loose with φ⁰ = 0.588.
    HighViscosityDense,
}

impl DataSet {
    /// All four, in the paper's order.
    pub const ALL: [DataSet; 4] = [
        DataSet::LowViscosityLoose,
        DataSet::LowViscosityDense,
        DataSet::HighViscosityLoose,
        DataSet::HighViscosityDense,
    ];

    /// Short name used on the command line and in file names.
    pub fn name(self) -> &'static str {
        match self {
            DataSet::LowViscosityLoose => "low-loose",
            DataSet::LowViscosityDense => "low-dense",
            DataSet::HighViscosityLoose => "high-loose",
            DataSet::HighViscosityDense => "high-dense",
        }
    }

    /// Whether this is one of the low-viscosity sets.
    pub fn is_low_viscosity(self) -> bool {
        matches!(
            self,
            DataSet::LowViscosityLoose | DataSet::LowViscosityDense
        )
    }

    /// Default end time of a run (s): long enough for the solution to reach the steady state
    /// (5.21)–(5.23) to better than 1e-6 relative.
    pub fn default_t_end(self) -> f64 {
        if self.is_low_viscosity() {
            500.0
        } else {
            4000.0
        }
    }

    /// The parameters of this data set.
    pub fn params(self) -> UniformParams {
        let closure = ClosureParams {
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
        };
        let low = UniformParams {
            closure,
            gravity: GRAVITY,
            slope_deg: 28.0,
            h_m0: 6.1e-3,
            phi0: 0.576,
            k_b: 0.0,
            exchange_momentum_factor: 0.5,
        };
        let high = UniformParams {
            closure: ClosureParams {
                eta_f: 96e-3,
                rho_f: 1041.0,
                ..closure
            },
            slope_deg: 25.0,
            h_m0: 4.9e-3,
            phi0: 0.562,
            ..low
        };
        match self {
            DataSet::LowViscosityLoose => low,
            DataSet::LowViscosityDense => UniformParams { phi0: 0.592, ..low },
            DataSet::HighViscosityLoose => high,
            DataSet::HighViscosityDense => UniformParams {
                phi0: 0.588,
                ..high
            },
        }
    }

    /// Table 2 of the paper: (t_crit lower bound, t_visc, t_rel) in s, orders of magnitude.
    pub fn table2(self) -> (f64, f64, f64) {
        if self.is_low_viscosity() {
            (0.18, 3.7e-2, 5.4e-5)
        } else {
            (4.7, 2.3e-3, 5.5e-6)
        }
    }
}
