//! The `lahar uniform` subcommand: runs the uniform immersed models of §5 on the paper's data
//! sets, prints the time scales of §5.4 and the steady state (5.21)–(5.23), and writes a CSV per
//! run and a PNG chart per data set.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Context};

use super::integrator::RosenbrockMethod;
use super::models::{
    characteristic_times, run_model, steady_state, Model, MotionEvent, RunOptions, RunResult,
    SteadyState,
};
use super::output::{write_chart, write_csv};
use super::{DataSet, UniformParams};

/// Which data set(s) to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum CaseChoice {
    /// Low viscosity, loose (φ⁰ = 0.576).
    LowLoose,
    /// Low viscosity, dense (φ⁰ = 0.592).
    LowDense,
    /// High viscosity, loose (φ⁰ = 0.562).
    HighLoose,
    /// High viscosity, dense (φ⁰ = 0.588).
    HighDense,
    /// The four.
    All,
}

impl CaseChoice {
    fn data_sets(self) -> Vec<DataSet> {
        match self {
            CaseChoice::LowLoose => vec![DataSet::LowViscosityLoose],
            CaseChoice::LowDense => vec![DataSet::LowViscosityDense],
            CaseChoice::HighLoose => vec![DataSet::HighViscosityLoose],
            CaseChoice::HighDense => vec![DataSet::HighViscosityDense],
            CaseChoice::All => DataSet::ALL.to_vec(),
        }
    }
}

/// Which model(s) to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelChoice {
    /// The proposed model (5.1)–(5.9).
    Proposed,
    /// Pailha–Pouliquen (§5.2), once per `--k4` value.
    Pp,
    /// Iverson–George type (5.10)–(5.14), once per `--alpha` value.
    Ig,
    /// All three.
    All,
}

/// Rosenbrock scheme choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MethodChoice {
    /// RODAS3, order 3(2), L-stable.
    Rodas3,
    /// ROS2, order 2(1), L-stable.
    Ros2,
}

/// Arguments of `lahar uniform`.
#[derive(Debug, Clone, clap::Args)]
pub struct UniformArgs {
    /// Data set (§5.5: low/high viscosity × loose/dense).
    #[arg(long, value_enum, default_value = "all")]
    pub case: CaseChoice,
    /// Model(s) to run.
    #[arg(long, value_enum, default_value = "all")]
    pub model: ModelChoice,
    /// Mixture compressibility α of the Iverson–George model (Pa⁻¹); a comma-separated list
    /// runs it once per value.
    #[arg(long, value_delimiter = ',', default_values_t = vec![5e-10])]
    pub alpha: Vec<f64>,
    /// K₄ of the Pailha–Pouliquen model (3/2: the paper's closure; 1.8: the empirical fit);
    /// a comma-separated list runs it once per value.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1.5])]
    pub k4: Vec<f64>,
    /// End time (s); default 500 s (low viscosity) or 4000 s (high viscosity), enough to reach
    /// the steady state.
    #[arg(long)]
    pub t_end: Option<f64>,
    /// First output time after 0 (s); outputs are logarithmically spaced up to t_end.
    #[arg(long, default_value_t = 1e-6)]
    pub t_first: f64,
    /// Output times per decade.
    #[arg(long, default_value_t = 20)]
    pub outputs_per_decade: usize,
    /// Relative tolerance of the adaptive integrator.
    #[arg(long, default_value_t = 1e-8)]
    pub rtol: f64,
    /// Rosenbrock scheme.
    #[arg(long, value_enum, default_value = "rodas3")]
    pub method: MethodChoice,
    /// Override a parameter, NAME=VALUE (SI units, angles in degrees); repeatable. Names:
    /// rho_s, rho_f, eta_f, d, kappa0, kappa, phi_c_stat, tan_delta, delta_deg, K, K1, K2,
    /// shear_rate_factor, theta_deg, g, h_m0, phi0, k_b, exchange_factor.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Output folder (created if missing).
    #[arg(long, default_value = "uniform_out")]
    pub out: PathBuf,
    /// Skip the PNG charts.
    #[arg(long)]
    pub no_chart: bool,
}

impl UniformArgs {
    /// The models selected by `--model`, `--k4` and `--alpha`.
    pub fn models(&self) -> Vec<Model> {
        let mut models = Vec::new();
        let all = self.model == ModelChoice::All;
        if all || self.model == ModelChoice::Proposed {
            models.push(Model::Proposed);
        }
        if all || self.model == ModelChoice::Pp {
            models.extend(self.k4.iter().map(|&k4| Model::PailhaPouliquen { k4 }));
        }
        if all || self.model == ModelChoice::Ig {
            models.extend(
                self.alpha
                    .iter()
                    .map(|&alpha| Model::IversonGeorge { alpha }),
            );
        }
        models
    }

    /// The parameters of `data_set` with the `--set` overrides applied.
    pub fn params(&self, data_set: DataSet) -> anyhow::Result<UniformParams> {
        let mut params = data_set.params();
        for assignment in &self.set {
            let Some((name, value)) = assignment.split_once('=') else {
                bail!("--set expects NAME=VALUE, got `{assignment}`");
            };
            let value: f64 = value
                .trim()
                .parse()
                .with_context(|| format!("--set {assignment}: `{value}` is not a number"))?;
            params.set(name.trim(), value)?;
        }
        params.validate()?;
        Ok(params)
    }
}

fn format_times(label: &str, params: &UniformParams, phi: f64, h_m: f64, alphas: &[f64]) -> String {
    let mut line = format!("  {label:<34}");
    let base = characteristic_times(params, phi, h_m, None);
    let _ = write!(
        line,
        " t_visc = {:.3e} s   t_rel = {:.3e} s",
        base.t_visc, base.t_rel
    );
    for &alpha in alphas {
        let t_ig = characteristic_times(params, phi, h_m, Some(alpha))
            .t_ig
            .unwrap_or(f64::NAN);
        let _ = write!(line, "   t_IG(α={alpha:e}) = {t_ig:.3e} s");
    }
    line
}

/// Prints the §5.4 time scales and the steady states of one data set.
pub fn describe(data_set: DataSet, params: &UniformParams, models: &[Model]) -> String {
    let c = &params.closure;
    let mut text = String::new();
    let _ = writeln!(
        text,
        "== {}: η_f = {:e} Pa s, ρ_f = {} kg/m³, |θ| = {}°, h_m0 = {:e} m, φ0 = {} ==",
        data_set.name(),
        c.eta_f,
        c.rho_f,
        params.slope_deg,
        params.h_m0,
        params.phi0
    );
    let alphas: Vec<f64> = models
        .iter()
        .filter_map(|m| match m {
            Model::IversonGeorge { alpha } => Some(*alpha),
            _ => None,
        })
        .collect();
    let (table_crit, table_visc, table_rel) = data_set.table2();
    let _ = writeln!(
        text,
        "characteristic times (5.16)–(5.18); Table 2: t_crit {table_crit} s to ∞, \
         t_visc {table_visc:e} s, t_rel {table_rel:e} s"
    );
    text.push_str(&format_times(
        "initial state (φ0, h_m0):",
        params,
        params.phi0,
        params.h_m0,
        &alphas,
    ));
    text.push('\n');
    text.push_str(&format_times(
        "Table 2 reference (φ_c^stat, h_m0):",
        params,
        c.phi_c_stat,
        params.h_m0,
        &alphas,
    ));
    text.push('\n');
    let proposed_steady = steady_state(params, Model::Proposed);
    if let Some(s) = proposed_steady {
        text.push_str(&format_times(
            "steady state (φ∞, h_m∞):",
            params,
            s.phi,
            s.h_m,
            &alphas,
        ));
        text.push('\n');
    }
    let mut crit = Vec::new();
    for model in models {
        if let Some(s) = steady_state(params, *model) {
            crit.push(format!("{}: {:.3e} s", model.label(), 1.0 / s.gamma_dot));
        }
    }
    if crit.is_empty() {
        let _ = writeln!(text, "  t_crit = 1/γ̇ = ∞ (no steady flow)");
    } else {
        let _ = writeln!(
            text,
            "  t_crit = 1/γ̇ from 1/γ̇∞ ({}) to ∞ at rest",
            crit.join(", ")
        );
    }
    match proposed_steady {
        None => {
            let _ = writeln!(
                text,
                "steady state: no closed form (|θ| ≤ δ, k_b ≠ 0 or the layer stays at rest)"
            );
        }
        Some(s) => {
            let _ = writeln!(
                text,
                "steady state (5.21): φ∞ = {:.10}, η_f γ̇∞ / p_s|b∞ = {:.6e}",
                s.phi, s.inertial_number
            );
            let mut seen_pp = false;
            let mut seen_other = false;
            for model in models {
                let is_pp = matches!(model, Model::PailhaPouliquen { .. });
                if (is_pp && seen_pp) || (!is_pp && seen_other) {
                    continue;
                }
                if let Some(s) = steady_state(params, *model) {
                    let label = if is_pp {
                        "(5.22) Pailha–Pouliquen:"
                    } else {
                        "(5.23) proposed and IG:"
                    };
                    let _ = writeln!(
                        text,
                        "  {label:<26} h_m∞ = {:.6e} m, p_s|b∞ = {:.6e} Pa, v∞ = u∞ = {:.6e} m/s, \
                         γ̇∞ = {:.6e} 1/s",
                        s.h_m, s.p_s_b, s.v, s.gamma_dot
                    );
                }
                seen_pp |= is_pp;
                seen_other |= !is_pp;
            }
        }
    }
    text
}

/// A one-paragraph summary of a run: steps, final state against the steady state, events.
pub fn summarize(result: &RunResult, steady: Option<&SteadyState>) -> String {
    let mut text = String::new();
    let last = result.last();
    let mass_note = match result.model {
        Model::PailhaPouliquen { .. } => "change of φh_m (PP conserves h_m instead)",
        _ => "solid-mass drift",
    };
    let _ = write!(
        text,
        "  {:<18} steps accepted {:>6}, rejected {:>5}, f evaluations {:>7}; {mass_note} {:.1e}",
        result.model.label(),
        result.stats.accepted,
        result.stats.rejected,
        result.stats.rhs_evaluations,
        result.max_solid_volume_drift()
    );
    if let Some(s) = steady {
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        let _ = write!(
            text,
            "\n  {:<18} at t = {:e} s: relative deviation from steady state φ {:.1e}, v {:.1e}, \
             h_m {:.1e}, p_s|b {:.1e}",
            "",
            last.t,
            rel(last.phi, s.phi),
            rel(last.v, s.v),
            rel(last.h_m, s.h_m),
            rel(last.p_s_b, s.p_s_b)
        );
    }
    if !result.crossings.is_empty() {
        let list: Vec<String> = result
            .crossings
            .iter()
            .map(|c| {
                format!(
                    "{:.4e} s ({})",
                    c.t,
                    if c.to_dilation {
                        "contraction → dilation"
                    } else {
                        "dilation → contraction"
                    }
                )
            })
            .collect();
        let _ = write!(text, "\n  {:<18} φ = φ_c^eq at {}", "", list.join(", "));
    }
    for event in &result.motion_events {
        match event {
            MotionEvent::Started { t, sign } if *t > 0.0 || *sign < 0.0 => {
                let _ = write!(text, "\n  {:<18} starts moving at t = {t:e} s", "");
            }
            MotionEvent::Stopped { t } => {
                let _ = write!(text, "\n  {:<18} stops at t = {t:e} s", "");
            }
            _ => {}
        }
    }
    if result.motion_events.is_empty() {
        let _ = write!(
            text,
            "\n  {:<18} static friction holds the layer at rest",
            ""
        );
    }
    text
}

/// Runs `lahar uniform`.
pub fn run(args: &UniformArgs) -> anyhow::Result<()> {
    let models = args.models();
    if models.is_empty() {
        bail!("no model selected");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output folder {}", args.out.display()))?;
    for data_set in args.case.data_sets() {
        let params = args.params(data_set)?;
        println!("{}", describe(data_set, &params, &models));
        let options = RunOptions {
            t_end: args.t_end.unwrap_or(data_set.default_t_end()),
            t_first_output: args.t_first,
            outputs_per_decade: args.outputs_per_decade,
            rtol: args.rtol,
            method: match args.method {
                MethodChoice::Rodas3 => RosenbrockMethod::Rodas3,
                MethodChoice::Ros2 => RosenbrockMethod::Ros2,
            },
            ..RunOptions::default()
        };
        let mut results = Vec::new();
        for model in &models {
            let result = run_model(&params, *model, &options)
                .with_context(|| format!("{} {}", data_set.name(), model.label()))?;
            let steady = steady_state(&params, *model);
            println!("{}", summarize(&result, steady.as_ref()));
            let path = args
                .out
                .join(format!("{}_{}.csv", data_set.name(), model.file_stem()));
            write_csv(&path, &result)?;
            println!("  {:<18} wrote {}", "", path.display());
            results.push((result, steady));
        }
        if !args.no_chart {
            let path = args.out.join(format!("{}.png", data_set.name()));
            let runs: Vec<_> = results.iter().map(|(r, s)| (r, *s)).collect();
            let title = format!(
                "uniform immersed flow, {} (η_f = {:e} Pa s, φ0 = {})",
                data_set.name(),
                params.closure.eta_f,
                params.phi0
            );
            write_chart(&path, &title, &runs)?;
            println!("  wrote {}", path.display());
        }
        println!();
    }
    Ok(())
}
