//! `lahar run` for the two-phase members (`[model] kind = "three-velocity"`, …): the scene's
//! `[material]`, `[initial]` mixture and releases turned into the static fields, parameters and
//! state of [`TwoPhaseSolver`], the member chosen (or checked) by the advisor, and the run
//! summary of a debris flow: released volume per phase, runout, deposit, maximum speed.
//!
//! # How the thin-layer model sits on a DEM
//!
//! The model of Bouchut et al. (2016) is written in coordinates attached to a reference plane of
//! inclination θ (§2, (4.10b)): thicknesses are measured normal to the plane, the bed b above
//! it, and the slope of b relative to the plane is assumed small (the shallow-flow scaling).
//! Two set-ups are offered:
//! * `[model] slope_angle = θ` (degrees) with a bed b given relative to that plane (a flume, a
//!   uniform incline; §5's immersed layer); gravity splits into g cosθ normal and g sinθ along;
//! * θ = 0 (the default) with the DEM as b: the reference plane is horizontal, thicknesses are
//!   **vertical** and the whole topographic slope enters through ∇b (the hydrostatic
//!   reconstruction). This is the usual choice on real topography (as in shallow-water codes),
//!   but on slopes steeper than ~20–30° it over-estimates the pressure gradient along the bed
//!   and the Coulomb normal stress p_s|b (no cos² factor) — the curvature and steep-slope
//!   corrections of Bouchut & Westdickenberg (2004) are not included (README: limits).
//!
//! # h_f = 0 on land (a saturated mixture with no top fluid)
//!
//! A subaerial debris flow starts with h_f = 0: the mixture is saturated, nothing above it. A
//! contracting mixture expels pore fluid into the top layer (h_f > 0 appears); a dilating one
//! would draw fluid from a top layer that is not there. The solver then limits the exchange
//! (the mixture cannot take more fluid than lies above it; volume exact), and flags the cell
//! (`exchange_limited`). Physically the mixture would become unsaturated and its pore pressure
//! negative, which the model of §4.1 (it holds only while h_f ≥ 0) does not describe.

use std::fmt::Write as _;
use std::time::Instant;

use anyhow::{bail, Context, Result};

use super::{ck, drive, sample_field, Base, RunEnd, RunModel, RunOptions, RunSummary, StepFailure};
use crate::advise::{advise, Advice, SceneScales};
use crate::checkpoint::Checkpoint;
use crate::closures::{ClosureParams, ExponentialCriticalPressure, PermeabilityLaw};
use crate::output::{FieldMeta, MaxMaps, PhaseBalance};
use crate::scene::{
    DilatancyKind, FieldSpec, FrictionCoefficient, ModelKind, PermeabilitySpec, Scene,
    ShearTreatmentKind,
};
use crate::solver::two_phase::{
    Dilatancy, FluidFriction, Member, PorePressure, ShearTreatment, TwoPhaseOptions,
    TwoPhaseParams, TwoPhaseSolver, TwoPhaseState, TwoPhaseStatics, PHASES,
};

/// Output fields of the two-phase members.
pub const TWO_PHASE_FIELDS: [FieldMeta; 18] = [
    FieldMeta {
        name: "depth",
        long_name: "total flow thickness h_m + h_f",
        units: "m",
        standard_name: None,
    },
    FieldMeta {
        name: "eta",
        long_name: "free-surface elevation b + h_m + h_f",
        units: "m",
        standard_name: None,
    },
    FieldMeta {
        name: "h_m",
        long_name: "mixture (grains and pore fluid) thickness",
        units: "m",
        standard_name: None,
    },
    FieldMeta {
        name: "h_f",
        long_name: "pure-fluid (top layer) thickness",
        units: "m",
        standard_name: None,
    },
    FieldMeta {
        name: "phi",
        long_name: "solid volume fraction of the mixture",
        units: "1",
        standard_name: None,
    },
    FieldMeta {
        name: "v_x",
        long_name: "solid velocity, x component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "v_y",
        long_name: "solid velocity, y component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "u_x",
        long_name: "pore-fluid velocity in the mixture, x component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "u_y",
        long_name: "pore-fluid velocity in the mixture, y component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "uf_x",
        long_name: "top-fluid velocity, x component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "uf_y",
        long_name: "top-fluid velocity, y component",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "speed",
        long_name: "flow speed (solid where there is mixture, else top fluid)",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "p_e_b",
        long_name: "basal excess pore-fluid pressure (4.15)",
        units: "Pa",
        standard_name: None,
    },
    FieldMeta {
        name: "p_s_b",
        long_name: "basal solid pressure",
        units: "Pa",
        standard_name: None,
    },
    FieldMeta {
        name: "tan_delta_eff",
        long_name: "effective friction coefficient (4.50)",
        units: "1",
        standard_name: None,
    },
    FieldMeta {
        name: "V_f",
        long_name: "fluid exchange from the mixture to the top layer (4.9)",
        units: "m s-1",
        standard_name: None,
    },
    FieldMeta {
        name: "exchange_limited",
        long_name:
            "1 where the exchange was limited in the last step because no top fluid was left",
        units: "1",
        standard_name: None,
    },
    FieldMeta {
        name: "hyperbolicity_lost",
        long_name: "1 where the two-layer shear exceeded the Kelvin-Helmholtz limit (F > 1) in the last step",
        units: "1",
        standard_name: None,
    },
];

/// Phase names of the two-phase mass balance.
pub const TWO_PHASE_PHASES: [&str; 2] = ["solid", "fluid"];

/// Member of the solver for a scene kind (None for `auto`).
fn member_of(kind: ModelKind) -> Option<Member> {
    Some(match kind {
        ModelKind::ShallowWater => Member::ShallowWater,
        ModelKind::TwoLayer => Member::TwoLayer,
        ModelKind::SubmarineAvalanche => Member::SubmarineAvalanche,
        ModelKind::DryGranular => Member::DryGranular,
        ModelKind::TwoVelocity => Member::TwoVelocity,
        ModelKind::ThreeVelocity => Member::ThreeVelocity,
        ModelKind::Auto => return None,
    })
}

/// One release as applied to the mesh.
#[derive(Debug, Clone)]
pub struct AppliedRelease {
    /// name
    pub name: String,
    /// cells whose centroid lies inside
    pub cells: usize,
    /// area of those cells (m²)
    pub area: f64,
    /// thickness (m)
    pub thickness: f64,
    /// solid volume fraction
    pub phi: f64,
}

/// The two-phase inputs of a scene, read and checked.
pub struct TwoPhaseSetup {
    /// the member (after `auto` is resolved)
    pub member: Member,
    /// the advisor's numbers and reasons for the scene
    pub advice: Advice,
    /// parameters
    pub params: TwoPhaseParams,
    /// numerical options
    pub opts: TwoPhaseOptions,
    /// static fields
    pub statics: TwoPhaseStatics,
    /// initial state
    pub state: TwoPhaseState,
    /// the releases
    pub releases: Vec<AppliedRelease>,
    /// where the mesh is too coarse for the released layer on its slope, and what to do
    pub resolution: Option<String>,
    /// log lines
    pub log: Vec<String>,
}

/// The first-order hydrostatic reconstruction under-drives a layer thinner than the bed step
/// between neighbouring cells (the interface thickness max(0, h + b − max(b_L, b_R)) vanishes
/// on the upper side): a thin sheet on a steep, coarse mesh hardly moves (docs/stress.md, thin
/// sheets on steep slopes). Checked on the released cells: the warning names how many are
/// affected and the cell size that would resolve them.
fn resolution_warning(base: &Base, sol: &[f64], mw: &[f64]) -> Option<String> {
    let m = &base.mesh;
    let b = &base.bed;
    let (mut cells, mut bad, mut worst_step, mut dx_needed) =
        (0usize, 0usize, 0.0f64, f64::INFINITY);
    let mut thin = f64::INFINITY;
    for c in 0..m.n_cells() {
        let h = sol[c] + mw[c];
        if h <= 0.0 {
            continue;
        }
        cells += 1;
        let mut step = 0.0f64;
        let mut need = f64::INFINITY;
        for &e in &m.cell_edges[c] {
            if let Some(nb) = m.neighbour(c, e as usize) {
                let db = (b[c] - b[nb]).abs();
                step = step.max(db);
                if db > h {
                    let d = {
                        let (p, q) = (m.cell_centroid[c], m.cell_centroid[nb]);
                        (p[0] - q[0]).hypot(p[1] - q[1])
                    };
                    need = need.min(d * h / db);
                }
            }
        }
        if step > h {
            bad += 1;
            worst_step = worst_step.max(step);
            dx_needed = dx_needed.min(need);
            thin = thin.min(h);
        }
    }
    (bad > 0).then(|| {
        format!(
            "in {bad} of {cells} released cells the bed step to a neighbour (up to {worst_step:.2} m) exceeds the mixture thickness (down to {thin:.2} m): the first-order hydrostatic reconstruction under-drives a layer thinner than the bed steps of its cells (a frictionless 1 m sheet on a 30° incline with steps of 1.4 m runs 45 % too slow, a 1 cm sheet not at all: docs/stress.md), so the flow is too slow there; refine the mesh at the release to about {dx_needed:.1} m between cell centres, or release a thicker layer"
        )
    })
}

/// Sample a field spec and check every value against `ok`.
fn positive_field(
    spec: &FieldSpec,
    base: &Base,
    what: &str,
    ok: fn(f64) -> bool,
    expected: &str,
) -> Result<Vec<f64>> {
    let v = sample_field(spec, &base.mesh, what)?;
    if let Some(c) = v.iter().position(|x| !ok(*x)) {
        let w = base.mesh.centroid_world(c);
        bail!(
            "{}: {what} is {} at cell {c} (element {}) centred at ({:.3}, {:.3}): expected {expected}",
            base.scene.path.display(),
            v[c],
            base.mesh.element_tag[c],
            w[0],
            w[1]
        );
    }
    Ok(v)
}

/// The closure constants of the scene, with the permeability law at its reference value and
/// the per-cell multiplier of κ.
fn closures_of(scene: &Scene, base: &Base) -> Result<(ClosureParams, Vec<f64>, String)> {
    let m = &scene.material;
    let (law, factor, text) = match &m.permeability {
        PermeabilitySpec::KozenyCarman { grain_diameter } => {
            let d = positive_field(
                grain_diameter,
                base,
                "[material] permeability grain_diameter",
                |x| x > 0.0 && x.is_finite(),
                "a diameter > 0 (m)",
            )?;
            let d_ref = d.iter().cloned().fold(0.0, f64::max);
            (
                PermeabilityLaw::KozenyCarman {
                    grain_diameter: d_ref,
                },
                d.iter().map(|x| (x / d_ref) * (x / d_ref)).collect(),
                format!("Kozeny–Carman (5.6b), grain diameter up to {d_ref:e} m"),
            )
        }
        PermeabilitySpec::IversonGeorge {
            kappa0,
            phi_ref,
            scale,
        } => {
            let k = positive_field(
                kappa0,
                base,
                "[material] permeability kappa0",
                |x| x > 0.0 && x.is_finite(),
                "a permeability > 0 (m²)",
            )?;
            let k_ref = k.iter().cloned().fold(0.0, f64::max);
            (
                PermeabilityLaw::IversonGeorge {
                    kappa0: k_ref,
                    phi_ref: *phi_ref,
                    scale: *scale,
                },
                k.iter().map(|x| x / k_ref).collect(),
                format!(
                    "Iverson–George (§3.3), κ₀ up to {k_ref:e} m², φ_ref {phi_ref}, scale {scale}"
                ),
            )
        }
        PermeabilitySpec::Constant { kappa } => {
            let k = positive_field(
                kappa,
                base,
                "[material] permeability kappa",
                |x| x > 0.0 && x.is_finite(),
                "a permeability > 0 (m²)",
            )?;
            let k_ref = k.iter().cloned().fold(0.0, f64::max);
            (
                PermeabilityLaw::Constant { kappa: k_ref },
                k.iter().map(|x| x / k_ref).collect(),
                format!("constant, up to {k_ref:e} m²"),
            )
        }
    };
    let tan_delta_ref = match m.tan_delta {
        FieldSpec::Constant(t) => t,
        _ => 0.0,
    };
    let c = ClosureParams {
        rho_s: m.rho_s,
        rho_f: m.rho_f,
        eta_f: m.eta_f,
        permeability: law,
        phi_c_stat: m.phi_c_stat,
        dilatancy_k: m.dilatancy_k,
        k1: m.k1,
        k2: m.k2,
        tan_delta: tan_delta_ref,
        shear_rate_factor: m.shear_rate_factor,
    };
    Ok((c, factor, text))
}

/// Read the two-phase part of a scene: material, member, initial mixture, releases.
pub fn setup_two_phase(base: &Base) -> Result<TwoPhaseSetup> {
    let scene = &base.scene;
    let mesh = &base.mesh;
    let n = mesh.n_cells();
    let mut log = Vec::new();
    let (closures, permeability_factor, perm_text) = closures_of(scene, base)?;
    let tan_delta = positive_field(
        &scene.material.tan_delta,
        base,
        "[material] tan_delta",
        |x| x >= 0.0 && x.is_finite(),
        "a friction coefficient ≥ 0",
    )?;

    // initial mixture: the h_m field, then the releases
    let default_phi = match scene.model.kind {
        ModelKind::TwoLayer => 1.0,
        _ => 0.6,
    };
    let phi_field = match &scene.initial.phi {
        Some(spec) => positive_field(
            spec,
            base,
            "[initial] phi",
            |x| (0.0..=1.0).contains(&x),
            "0 ≤ φ ≤ 1",
        )?,
        None => vec![default_phi; n],
    };
    let mut sol = vec![0.0; n];
    let mut mw = vec![0.0; n];
    if let Some(spec) = &scene.initial.h_m {
        let h = positive_field(
            spec,
            base,
            "[initial] h_m",
            |x| x >= 0.0 && x.is_finite(),
            "a thickness ≥ 0 (m)",
        )?;
        for c in 0..n {
            sol[c] = phi_field[c] * h[c];
            mw[c] = h[c] - sol[c];
        }
    }
    let mut releases = Vec::new();
    for (k, r) in scene.initial.releases.iter().enumerate() {
        use parry2d_f64::math::Vector2;
        let name = r.name.clone().unwrap_or(format!("release{k}"));
        let poly: Vec<Vector2> = r.points.iter().map(|q| Vector2::new(q[0], q[1])).collect();
        let inside: Vec<usize> = (0..n)
            .filter(|&c| {
                let p = mesh.centroid_world(c);
                parry2d_f64::utils::point_in_poly2d(Vector2::new(p[0], p[1]), &poly)
            })
            .collect();
        if inside.is_empty() {
            bail!(
                "{}: [initial] releases[{k}] ({name}): no mesh cell has its centroid inside the polygon (first point ({}, {})); is it in the mesh's coordinates?",
                scene.path.display(),
                r.points[0][0],
                r.points[0][1]
            );
        }
        let area: f64 = inside.iter().map(|&c| mesh.cell_area[c]).sum();
        let thickness = match (r.thickness, r.volume) {
            (Some(h), _) => h,
            (None, Some(v)) => v / area,
            _ => unreachable!("validated"),
        };
        let phi = r.phi.unwrap_or(default_phi);
        for &c in &inside {
            sol[c] += phi * thickness;
            mw[c] += (1.0 - phi) * thickness;
        }
        log.push(format!(
            "release `{name}`: {} cells, area {area:.6e} m², thickness {thickness:.6} m, φ {phi}, volume {:.6e} m³ (solid {:.6e} m³, pore fluid {:.6e} m³)",
            inside.len(),
            thickness * area,
            phi * thickness * area,
            (1.0 - phi) * thickness * area
        ));
        releases.push(AppliedRelease {
            name,
            cells: inside.len(),
            area,
            thickness,
            phi,
        });
    }
    // top fluid
    let hf: Vec<f64> = match (&scene.initial.eta, &scene.initial.depth) {
        (Some(eta), _) => {
            let e = sample_field(eta, mesh, "initial eta")?;
            (0..n)
                .map(|c| (e[c] - base.bed[c] - sol[c] - mw[c]).max(0.0))
                .collect()
        }
        (None, Some(d)) => positive_field(
            d,
            base,
            "[initial] depth (top-fluid thickness h_f)",
            |x| x >= 0.0 && x.is_finite(),
            "a thickness ≥ 0 (m)",
        )?,
        (None, None) => vec![0.0; n],
    };
    let mut vel = [vec![0.0; n], vec![0.0; n]];
    for (k, spec) in [&scene.initial.u, &scene.initial.v].into_iter().enumerate() {
        if let Some(spec) = spec {
            vel[k] = sample_field(spec, mesh, "initial velocity")?;
        }
    }
    let mut state = TwoPhaseState::zeros(n);
    for c in 0..n {
        state.sol[c] = sol[c];
        state.mw[c] = mw[c];
        state.hf[c] = hf[c];
        for k in 0..2 {
            state.sv[k][c] = sol[c] * vel[k][c];
            state.wu[k][c] = mw[c] * vel[k][c];
            state.fu[k][c] = hf[c] * vel[k][c];
        }
    }

    // the scene's scales, for the advisor
    let g = scene.model.gravity;
    let theta = scene.model.slope_angle.to_radians();
    let a = &mesh.cell_area;
    let v_sol: f64 = (0..n).map(|c| sol[c] * a[c]).sum();
    let v_mix: f64 = (0..n).map(|c| (sol[c] + mw[c]) * a[c]).sum();
    let mixture_cells: Vec<usize> = (0..n).filter(|&c| sol[c] + mw[c] > 0.0).collect();
    let h_mix = mixture_cells
        .iter()
        .map(|&c| sol[c] + mw[c])
        .fold(0.0, f64::max);
    let h_top = hf.iter().cloned().fold(0.0, f64::max);
    let length = {
        let mut bb = [f64::INFINITY, f64::INFINITY, -f64::INFINITY, -f64::INFINITY];
        for &c in &mixture_cells {
            let p = mesh.centroid_world(c);
            bb = [
                bb[0].min(p[0]),
                bb[1].min(p[1]),
                bb[2].max(p[0]),
                bb[3].max(p[1]),
            ];
        }
        if mixture_cells.is_empty() {
            1.0
        } else {
            (bb[2] - bb[0]).hypot(bb[3] - bb[1]).max(1e-3)
        }
    };
    let phi_mean = if v_mix > 0.0 { v_sol / v_mix } else { 0.0 };
    let scales = SceneScales {
        h: h_mix.max(1e-6),
        h_f: h_top,
        // the speed a flow of this thickness reaches: √(g h) (Froude number one)
        speed: (g * theta.cos() * h_mix.max(1e-6)).sqrt(),
        length,
        phi: phi_mean,
        g,
        dilatancy: scene.model.dilatancy != DilatancyKind::Off,
    };
    let advice = advise(&closures, &scales);
    let resolution = resolution_warning(base, &sol, &mw);
    if let Some(w) = &resolution {
        log.push(format!("warning: {w}"));
    }
    let member = match member_of(scene.model.kind) {
        Some(m) => m,
        None => advice.member,
    };
    log.push(format!(
        "material: ρ_s {} kg/m³, ρ_f {} kg/m³, η_f {} Pa s, permeability {perm_text}, φ_c^stat {}, K {}, K₁ {}, K₂ {}, tan δ {}, shear-rate factor {}",
        closures.rho_s,
        closures.rho_f,
        closures.eta_f,
        closures.phi_c_stat,
        closures.dilatancy_k,
        closures.k1,
        closures.k2,
        match scene.material.tan_delta {
            FieldSpec::Constant(t) => format!("{t}"),
            _ => format!(
                "{:.4}–{:.4} (field)",
                tan_delta.iter().cloned().fold(f64::INFINITY, f64::min),
                tan_delta.iter().cloned().fold(0.0, f64::max)
            ),
        },
        closures.shear_rate_factor
    ));
    log.push(format!(
        "advisor (scales: h {:.4} m, h_f {:.4} m, |v| ≈ √(g h) = {:.3} m/s, L {:.1} m, φ {:.3}): {}; simplest valid member: {}",
        scales.h,
        scales.h_f,
        scales.speed,
        scales.length,
        scales.phi,
        advice.reasons.join("; "),
        advice.member.name()
    ));
    for w in &advice.warnings {
        log.push(format!("warning: {w}"));
    }
    if scene.model.kind != ModelKind::Auto && advice.member != member {
        log.push(format!(
            "note: the scene asks for `{}`; the advisor finds `{}` valid (and cheaper or equal) for these scales",
            member.name(),
            advice.member.name()
        ));
    }

    let dilatancy = match scene.model.dilatancy {
        DilatancyKind::Off => Dilatancy::Off,
        DilatancyKind::A => Dilatancy::A,
        DilatancyKind::B | DilatancyKind::C => {
            let cp = scene.material.critical_pressure.expect("validated");
            let law = ExponentialCriticalPressure {
                p0: cp.p0,
                phi_min: cp.phi_min,
                a: cp.a,
            };
            if scene.model.dilatancy == DilatancyKind::B {
                Dilatancy::B(law)
            } else {
                Dilatancy::C {
                    law,
                    k_p: scene.material.k_p.expect("validated"),
                }
            }
        }
    };
    let friction = |f: FrictionCoefficient| match f {
        FrictionCoefficient::Constant(k) => FluidFriction::Constant(k),
        FrictionCoefficient::Quadratic { quadratic } => FluidFriction::Quadratic(quadratic),
    };
    let params = TwoPhaseParams {
        member,
        closures,
        dilatancy,
        pore_pressure: PorePressure::CaseI,
        coulomb: scene.model.coulomb,
        viscous_friction: scene.model.viscous_friction,
        k_i: friction(scene.model.k_i),
        k_b: friction(scene.model.k_b),
        slope_angle: theta,
        g,
        min_critical_fraction: scene.model.min_critical_fraction,
    };
    if scene.numerics.cfl > 1.0 {
        bail!(
            "{}: [numerics] cfl = {}: the two-phase members take cfl ≤ 1 (their positivity bound; \
             cfl up to {} is measured for the shallow-water member only)",
            scene.path.display(),
            scene.numerics.cfl,
            crate::solver::shallow_water::CFL_MAX
        );
    }
    let opts = TwoPhaseOptions {
        cfl: scene.numerics.cfl,
        dry_depth: scene.numerics.dry_depth,
        parallel: rayon::current_num_threads() > 1,
    };
    let manning = match &scene.friction.manning {
        None => vec![0.0; n],
        Some(spec) => {
            let v = positive_field(
                spec,
                base,
                "[friction] manning",
                |x| x >= 0.0 && x.is_finite(),
                "a Manning coefficient ≥ 0",
            )?;
            log.push(format!(
                "top fluid on the bed: Manning n {:.4}–{:.4} s m^-1/3 ([friction] manning)",
                v.iter().cloned().fold(f64::INFINITY, f64::min),
                v.iter().cloned().fold(0.0, f64::max)
            ));
            v
        }
    };
    let statics = TwoPhaseStatics {
        manning,
        bed: base.bed.clone(),
        tan_delta,
        permeability_factor,
        boundaries: vec![Default::default(); mesh.boundary_tags.len()],
    };
    Ok(TwoPhaseSetup {
        member,
        advice,
        params,
        opts,
        statics,
        state,
        releases,
        resolution,
        log,
    })
}

/// A two-phase member behind the run driver's interface.
struct TpModel<'m> {
    solver: TwoPhaseSolver<'m>,
    why: String,
    /// maximum mixture thickness per cell over the run
    max_h_m: Vec<f64>,
    /// cells where the exchange limit acted at least once
    limited_ever: Vec<bool>,
}

impl TpModel<'_> {
    fn dry(&self) -> f64 {
        self.solver.opts.dry_depth
    }
    fn dry_granular(&self) -> bool {
        self.solver.member() == Member::DryGranular
    }
}

impl RunModel for TpModel<'_> {
    fn member_line(&self, _scene: &Scene) -> String {
        format!(
            "model: {} ({}); first order in space and time, HLL per layer with hydrostatic reconstruction, implicit drag/friction/dilatancy; CFL {}, {} thread(s)",
            self.solver.member().name(),
            self.why,
            self.solver.opts.cfl,
            rayon::current_num_threads()
        )
    }
    fn fields(&self) -> &'static [FieldMeta] {
        &TWO_PHASE_FIELDS
    }
    fn fill(&self, bed: &[f64], f: &mut [Vec<f64>]) {
        let s = &self.solver;
        let vel = s.velocities();
        let pe = s.p_e_b();
        let ps = s.p_s_b();
        let td = s.tan_delta_eff();
        let vf = s.v_f();
        let lim = s.exchange_limited();
        let kh = s.hyperbolicity_lost();
        let dry = self.dry();
        for c in 0..bed.len() {
            let hm = s.state.h_m(c);
            let hf = s.state.hf[c];
            let [v, u, uf] = vel[c];
            f[0][c] = hm + hf;
            f[1][c] = bed[c] + hm + hf;
            f[2][c] = hm;
            f[3][c] = hf;
            f[4][c] = s.state.phi(c);
            f[5][c] = v[0];
            f[6][c] = v[1];
            f[7][c] = u[0];
            f[8][c] = u[1];
            f[9][c] = uf[0];
            f[10][c] = uf[1];
            f[11][c] = if hm > dry {
                v[0].hypot(v[1])
            } else {
                uf[0].hypot(uf[1])
            };
            f[12][c] = pe[c];
            f[13][c] = ps[c];
            f[14][c] = td[c];
            f[15][c] = vf[c];
            f[16][c] = lim[c];
            f[17][c] = kh[c];
        }
    }
    fn phases(&self) -> Vec<String> {
        // dry granular: the pores hold air, whose volume dilatancy changes (not conserved,
        // not a phase of the balance)
        let k = if self.dry_granular() { 1 } else { 2 };
        TWO_PHASE_PHASES[..k]
            .iter()
            .map(|s| s.to_string())
            .collect()
    }
    fn volumes(&self) -> Vec<f64> {
        if self.dry_granular() {
            vec![self.solver.solid_volume()]
        } else {
            vec![self.solver.solid_volume(), self.solver.fluid_volume()]
        }
    }
    fn balances(&self, v0: &[f64]) -> Vec<PhaseBalance> {
        let nt = self.solver.mesh().boundary_tags.len();
        let last = v0.len() - 1;
        self.volumes()
            .iter()
            .zip(v0)
            .enumerate()
            .map(|(k, (v, v0))| {
                // walls only: the volume of each phase is constant; the round-off clipping
                // (all phases together) is booked with the last phase
                let clipped = if k == last {
                    self.solver.clipped_volume
                } else {
                    0.0
                };
                let scale = v0.max(*v).max(f64::MIN_POSITIVE);
                PhaseBalance {
                    volume: *v,
                    boundary_inflow: vec![0.0; nt],
                    clipped_volume: clipped,
                    balance_error: if *v0 == 0.0 && *v == 0.0 {
                        0.0
                    } else {
                        (v - v0 - clipped) / scale
                    },
                }
            })
            .collect()
    }
    fn time(&self) -> f64 {
        self.solver.time
    }
    fn steps(&self) -> u64 {
        self.solver.steps
    }
    fn rejected(&self) -> u64 {
        self.solver.rejected_steps
    }
    fn step(&mut self, dt_max: f64) -> Result<(), StepFailure> {
        use crate::solver::two_phase::TwoPhaseStepError;
        let failed_cell = |e: &TwoPhaseStepError| match e {
            TwoPhaseStepError::Invalid { cell, .. } => Some(*cell),
            #[allow(unreachable_patterns)]
            _ => None,
        };
        self.solver
            .step(dt_max)
            .map(|_| ())
            .map_err(|e| StepFailure::new(&e, failed_cell(&e)))
    }
    fn after_step(&mut self) {
        let st = &self.solver.state;
        for c in 0..st.len() {
            let h = st.h_m(c);
            if h > self.max_h_m[c] {
                self.max_h_m[c] = h;
            }
        }
        for (c, l) in self.solver.exchange_limited().iter().enumerate() {
            if *l != 0.0 {
                self.limited_ever[c] = true;
            }
        }
    }
    fn depth_speed(&self, depth: &mut [f64], speed: &mut [f64]) {
        let st = &self.solver.state;
        let vel = self.solver.velocities();
        let dry = self.dry();
        for c in 0..st.len() {
            let hm = st.h_m(c);
            depth[c] = hm + st.hf[c];
            let [v, _, uf] = vel[c];
            speed[c] = if hm > dry {
                v[0].hypot(v[1])
            } else {
                uf[0].hypot(uf[1])
            };
        }
    }
    fn kinetic_energy(&self) -> f64 {
        let s = &self.solver;
        let c = &s.params.closures;
        let rho_f = if s.member() == Member::DryGranular {
            0.0
        } else {
            c.rho_f
        };
        let vel = s.velocities();
        let a = &s.mesh().cell_area;
        let sq = |w: [f64; 2]| w[0] * w[0] + w[1] * w[1];
        (0..a.len())
            .map(|i| {
                let [v, u, uf] = vel[i];
                0.5 * a[i]
                    * (c.rho_s * s.state.sol[i] * sq(v)
                        + rho_f * (s.state.mw[i] * sq(u) + s.state.hf[i] * sq(uf)))
            })
            .sum()
    }
    fn speed_scale(&self) -> f64 {
        let st = &self.solver.state;
        let g = self.solver.params.g;
        (0..st.len())
            .map(|c| (g * (st.h_m(c) + st.hf[c]).max(1.0)).sqrt())
            .fold(0.0, f64::max)
    }
    fn save(&self, c: &mut Checkpoint) {
        let s = &self.solver;
        c.put_scalar(ck::TIME, s.time);
        c.put_count(ck::STEPS, s.steps);
        c.put_count(ck::REJECTED, s.rejected_steps);
        c.put_scalar(ck::CLIPPED, s.clipped_volume);
        let st = &s.state;
        c.put_f64("state/sol", &st.sol);
        c.put_f64("state/mw", &st.mw);
        c.put_f64("state/hf", &st.hf);
        for k in 0..2 {
            c.put_f64(&format!("state/sv{k}"), &st.sv[k]);
            c.put_f64(&format!("state/wu{k}"), &st.wu[k]);
            c.put_f64(&format!("state/fu{k}"), &st.fu[k]);
        }
        c.put_f64("solver/diagnostics", &s.diagnostics_for_checkpoint());
        let cnt: Vec<u64> = s.exchange_limit_count.iter().map(|&x| x as u64).collect();
        c.put_u64("solver/exchange_limit_count", &cnt);
        let cnt: Vec<u64> = s
            .hyperbolicity_lost_count
            .iter()
            .map(|&x| x as u64)
            .collect();
        c.put_u64("solver/hyperbolicity_lost_count", &cnt);
        let cnt: Vec<u64> = s.shear_limit_count.iter().map(|&x| x as u64).collect();
        c.put_u64("solver/shear_limit_count", &cnt);
        c.put_f64("maps/max_h_m", &self.max_h_m);
        let ever: Vec<u64> = self.limited_ever.iter().map(|&b| b as u64).collect();
        c.put_u64("maps/exchange_limited_ever", &ever);
    }
    fn restore(&mut self, c: &Checkpoint) -> Result<()> {
        let n = self.solver.state.len();
        let s = &mut self.solver;
        s.time = c.scalar(ck::TIME)?;
        s.steps = c.count(ck::STEPS)?;
        s.rejected_steps = c.count(ck::REJECTED)?;
        s.clipped_volume = c.scalar(ck::CLIPPED)?;
        let st = &mut s.state;
        st.sol.copy_from_slice(c.f64s("state/sol", Some(n))?);
        st.mw.copy_from_slice(c.f64s("state/mw", Some(n))?);
        st.hf.copy_from_slice(c.f64s("state/hf", Some(n))?);
        for k in 0..2 {
            st.sv[k].copy_from_slice(c.f64s(&format!("state/sv{k}"), Some(n))?);
            st.wu[k].copy_from_slice(c.f64s(&format!("state/wu{k}"), Some(n))?);
            st.fu[k].copy_from_slice(c.f64s(&format!("state/fu{k}"), Some(n))?);
        }
        let d = c.f64s("solver/diagnostics", None)?;
        if !s.restore_diagnostics(d) {
            bail!(
                "{}: solver/diagnostics has {} values, expected {}",
                c.path.display(),
                d.len(),
                n * TwoPhaseSolver::DIAGNOSTICS_PER_CELL
            );
        }
        for (dst, src) in s
            .exchange_limit_count
            .iter_mut()
            .zip(c.u64s("solver/exchange_limit_count", Some(n))?)
        {
            *dst = *src as u32;
        }
        for (name, dst) in [
            (
                "solver/hyperbolicity_lost_count",
                &mut s.hyperbolicity_lost_count,
            ),
            ("solver/shear_limit_count", &mut s.shear_limit_count),
        ] {
            for (d, v) in dst.iter_mut().zip(c.u64s(name, Some(n))?) {
                *d = *v as u32;
            }
        }
        self.max_h_m
            .copy_from_slice(c.f64s("maps/max_h_m", Some(n))?);
        for (dst, src) in self
            .limited_ever
            .iter_mut()
            .zip(c.u64s("maps/exchange_limited_ever", Some(n))?)
        {
            *dst = *src != 0;
        }
        Ok(())
    }
    fn phase_times(&self) -> Vec<(&'static str, f64)> {
        PHASES
            .iter()
            .zip(&self.solver.timers.total)
            .map(|(p, d)| (p.name(), d.as_secs_f64()))
            .collect()
    }
}

/// The run summary of a debris flow (written to `<name>_summary.toml` and the log).
#[derive(Debug, Clone, serde::Serialize)]
pub struct FlowSummary {
    /// member solved
    pub member: String,
    /// end time (s)
    pub time: f64,
    /// whether the flow stopped (kinetic-energy criterion) before `[time] end`
    pub flow_stopped: bool,
    /// released solid volume (m³)
    pub released_solid_volume: f64,
    /// released pore volume (m³): pore fluid, or air for the dry-granular member
    pub released_pore_fluid_volume: f64,
    /// initial top-fluid volume (m³)
    pub initial_top_fluid_volume: f64,
    /// threshold thickness of "reached" and "deposit" (m)
    pub threshold: f64,
    /// horizontal distance from the highest released cells (the top of the source) to the
    /// farthest cell the mixture reached (max h_m above the threshold) (m): the runout length
    /// L of the landslide literature
    pub runout_length: f64,
    /// bed drop between those two cells (m)
    pub runout_drop: f64,
    /// runout_drop / runout_length (the Fahrböschung H/L)
    pub drop_over_length: f64,
    /// area the mixture reached (max h_m above the threshold) (m²)
    pub inundated_area: f64,
    /// area of the deposit (final h_m above the threshold) (m²)
    pub deposit_area: f64,
    /// bulk volume of the deposit (Σ h_m |T| over the deposit) (m³)
    pub deposit_volume: f64,
    /// solid volume in the deposit (m³)
    pub deposit_solid_volume: f64,
    /// maximum mixture thickness over the run (m)
    pub max_thickness: f64,
    /// maximum speed over the run (m/s)
    pub max_speed: f64,
    /// cells where the exchange limit acted at least once (no top fluid left)
    pub exchange_limited_cells: usize,
    /// cells where the two-layer shear passed the Kelvin–Helmholtz limit at least once
    pub hyperbolicity_lost_cells: usize,
    /// wall seconds per cell-update of this member (time in the solver's pipeline phases,
    /// outputs excluded)
    pub seconds_per_cell_update: f64,
    /// wall seconds per cell-update of the shallow-water member (order 1, same mesh, same
    /// total initial thickness, timed after the run)
    pub shallow_water_seconds_per_cell_update: f64,
}

/// Horizontal distance between two world points.
fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Time `steps` first-order shallow-water steps on the same mesh and total thickness:
/// seconds per cell-update, for the cost comparison the run log reports.
fn shallow_water_cost(mesh: &crate::mesh::Mesh, bed: &[f64], depth: &[f64], steps: u32) -> f64 {
    use crate::solver::{
        Friction, Order, SchemeOptions, ShallowWaterSolver, StaticFields, SwState,
    };
    let n = mesh.n_cells();
    let mut state = SwState::zeros(n);
    state.h.copy_from_slice(depth);
    let opts = SchemeOptions {
        order: Order::First,
        parallel: rayon::current_num_threads() > 1,
        ..Default::default()
    };
    let mut sw = ShallowWaterSolver::new(
        mesh,
        StaticFields {
            bed: bed.to_vec(),
            friction: Friction::None,
        },
        vec![crate::boundary::BoundaryCondition::Wall; mesh.boundary_tags.len()],
        opts,
        state,
    );
    let t0 = Instant::now();
    for _ in 0..steps {
        if sw.step(f64::INFINITY).is_err() {
            break;
        }
    }
    t0.elapsed().as_secs_f64() / (n as f64 * sw.steps.max(1) as f64)
}

/// Run a two-phase scene (after [`super::prepare_base`]).
pub(crate) fn run_two_phase(base: Base, opts: &RunOptions) -> Result<RunSummary> {
    let setup = setup_two_phase(&base)?;
    let TwoPhaseSetup {
        member: _,
        advice,
        params,
        opts: tp_opts,
        statics,
        state,
        releases: _,
        resolution: _,
        log,
    } = setup;
    let mut base = base;
    base.log.extend(log);
    let why = if base.scene.model.kind == ModelKind::Auto {
        format!("chosen by the advisor: {}", advice.reasons.join("; "))
    } else {
        format!(
            "as the scene asks; the advisor's simplest valid member is {}",
            advice.member.name()
        )
    };
    let n = base.mesh.n_cells();
    let initial_depth: Vec<f64> = (0..n).map(|c| state.h_m(c) + state.hf[c]).collect();
    let release_cells: Vec<usize> = (0..n).filter(|&c| state.h_m(c) > 0.0).collect();
    let released = [
        (0..n)
            .map(|c| state.sol[c] * base.mesh.cell_area[c])
            .sum::<f64>(),
        (0..n)
            .map(|c| state.mw[c] * base.mesh.cell_area[c])
            .sum::<f64>(),
        (0..n)
            .map(|c| state.hf[c] * base.mesh.cell_area[c])
            .sum::<f64>(),
    ];
    let mut solver = TwoPhaseSolver::new(&base.mesh, statics, params, tp_opts, state)
        .with_context(|| format!("{}: the initial two-phase state", base.scene.path.display()))?;
    solver.shear_treatment = match base.scene.model.shear_treatment {
        ShearTreatmentKind::Detect => ShearTreatment::Detect,
        ShearTreatmentKind::InterfaceFriction => ShearTreatment::InterfaceFriction,
    };
    let model = TpModel {
        solver,
        why,
        max_h_m: vec![0.0; n],
        limited_ever: vec![false; n],
    };
    let threshold = base.scene.output.deposit_threshold;
    let out_dir = opts
        .out_dir
        .clone()
        .unwrap_or_else(|| base.scene.output.dir.clone());
    let summary_path = out_dir.join(format!("{}_summary.toml", base.scene.name));
    let base_ref = &base;
    let epilogue = |m: &TpModel,
                    maps: &MaxMaps,
                    end: &RunEnd,
                    log: &mut dyn FnMut(&str)|
     -> Result<()> {
        let mesh = &base_ref.mesh;
        let bed = &base_ref.bed;
        let a = &mesh.cell_area;
        let st = &m.solver.state;
        let cen = |c: usize| mesh.centroid_world(c);
        // the top of the source: the highest released cells (all of them on a flat bed)
        let z_top = release_cells
            .iter()
            .map(|&c| bed[c])
            .fold(f64::NEG_INFINITY, f64::max);
        let top: Vec<usize> = release_cells
            .iter()
            .copied()
            .filter(|&c| bed[c] >= z_top - 1e-9 * (1.0 + z_top.abs()))
            .collect();
        let reached: Vec<usize> = (0..n).filter(|&c| m.max_h_m[c] > threshold).collect();
        let (mut runout, mut drop) = (0.0, 0.0);
        for &t in &top {
            for &c in &reached {
                let d = dist(cen(t), cen(c));
                if d > runout {
                    runout = d;
                    drop = bed[t] - bed[c];
                }
            }
        }
        let deposit: Vec<usize> = (0..n).filter(|&c| st.h_m(c) > threshold).collect();
        // solver time only (the pipeline phases), as for the shallow-water timing below
        let solver_seconds: f64 = m.phase_times().iter().map(|p| p.1).sum();
        let tp_cost = if end.steps_run > 0 {
            solver_seconds / (n as f64 * end.steps_run as f64)
        } else {
            1.0 / end.cell_updates_per_second.max(1e-300)
        };
        let sw_cost = shallow_water_cost(mesh, bed, &initial_depth, 20);
        let s = FlowSummary {
            member: m.solver.member().name().to_string(),
            time: m.solver.time,
            flow_stopped: end.flow_stopped,
            released_solid_volume: released[0],
            released_pore_fluid_volume: released[1],
            initial_top_fluid_volume: released[2],
            threshold,
            runout_length: runout,
            runout_drop: drop,
            drop_over_length: if runout > 0.0 { drop / runout } else { 0.0 },
            inundated_area: reached.iter().map(|&c| a[c]).sum(),
            deposit_area: deposit.iter().map(|&c| a[c]).sum(),
            deposit_volume: deposit.iter().map(|&c| st.h_m(c) * a[c]).sum(),
            deposit_solid_volume: deposit.iter().map(|&c| st.sol[c] * a[c]).sum(),
            max_thickness: m.max_h_m.iter().cloned().fold(0.0, f64::max),
            max_speed: maps.max_speed.iter().cloned().fold(0.0, f64::max),
            exchange_limited_cells: m.limited_ever.iter().filter(|&&b| b).count(),
            hyperbolicity_lost_cells: m
                .solver
                .hyperbolicity_lost_count
                .iter()
                .filter(|&&k| k > 0)
                .count(),
            seconds_per_cell_update: tp_cost,
            shallow_water_seconds_per_cell_update: sw_cost,
        };
        let mut line = String::from("summary:");
        let _ = write!(
            line,
            " released solid {:.6e} m³, pore fluid {:.6e} m³, top fluid {:.6e} m³; runout {:.1} m (from the highest released cell, drop {:.1} m, H/L {:.3}); reached area {:.6e} m²; deposit (h_m > {threshold} m) area {:.6e} m², volume {:.6e} m³ (solid {:.6e} m³); max thickness {:.3} m, max speed {:.3} m/s; exchange limited in {} cells; shear past the Kelvin–Helmholtz limit in {} cells",
            s.released_solid_volume,
            s.released_pore_fluid_volume,
            s.initial_top_fluid_volume,
            s.runout_length,
            s.runout_drop,
            s.drop_over_length,
            s.inundated_area,
            s.deposit_area,
            s.deposit_volume,
            s.deposit_solid_volume,
            s.max_thickness,
            s.max_speed,
            s.exchange_limited_cells,
            s.hyperbolicity_lost_cells
        );
        log(&line);
        log(&format!(
            "cost per cell-update: {:.3e} s ({}) against {:.3e} s for the shallow-water member (order 1, same mesh and initial thickness, 20 steps timed after the run): ratio {:.2}",
            s.seconds_per_cell_update,
            s.member,
            s.shallow_water_seconds_per_cell_update,
            s.seconds_per_cell_update / s.shallow_water_seconds_per_cell_update.max(1e-300)
        ));
        let text = toml::to_string(&s).context("summary")?;
        crate::output::write_text_atomic(&summary_path, &text)?;
        log(&format!("summary written to {}", summary_path.display()));
        Ok(())
    };
    drive(&base, model, opts, Some(&epilogue))
}
