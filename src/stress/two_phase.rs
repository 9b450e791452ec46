//! The two-phase scenes of the stress suite (issue 9, items 3–6), for the two-phase solver
//! ([`crate::solver::two_phase`]) and each member / option that applies to the scene:
//!
//! 3. **stiff drag**: a submerged mixture dam break with the drag number βτ/(ρ_sφ) (3.42) swept
//!    from 1 to 10⁷ (constant permeability, down to 1.5×10⁻¹³ m²), dilatancy off; the time step
//!    must not depend on the drag, u − v → 0, and the three-velocity solution must approach the
//!    β → ∞ member (`submarine-avalanche`); the advisor must warn that case (I) is not relevant
//!    below the drag number 10³;
//! 4. **φ at its bounds**: a dilute mixture (φ = 10⁻⁴ and 10⁻¹²), a dense one (φ = 0.99 and
//!    exactly 1 in the three-velocity code, dilating), dilation with no top fluid (the exchange
//!    limit must act), contraction expelling fluid into a dry area;
//! 5. **Coulomb at the threshold**: uniform layers on planes with tanθ = tanδ ± 10⁻⁶ (rest
//!    exactly / the predicted acceleration), a layer that must stop and stay stopped, a pile just
//!    below δ against a wall with the water rising around it;
//! 6. **Kelvin–Helmholtz**: shear between the mixture and the top fluid past the two-layer
//!    hyperbolicity limit F = |U_m − u_f|²/(g'(1−r)(h_m+h_f)) > 1 ([`ShearTreatment`]), with and
//!    without the interface-friction intervention; the scheme must stay bounded (energy of the
//!    closed basin non-increasing).
//!
//! Every run records: ran to the end or stopped with a message; the smallest volume per area of
//! any phase; the range of φ; the relative mass error of the solid and of the fluid (the volume a
//! rising lake adds is booked); the largest velocity where the exact answer is rest; the
//! largest |u − v|; the reference error; the cell-steps where the exchange limit acted, where
//! hyperbolicity was lost and where the interface friction acted; the time-step range; wall time.

use std::fmt::Write as _;
use std::time::Instant;

use crate::advise::{advise, SceneScales};
use crate::closures::{ClosureParams, PermeabilityLaw};
use crate::mesh::{Mesh, MeshSource};
use crate::solver::two_phase::*;

/// A scheme option of the two-phase solver: the member solved (its physics variant: the
/// scheme itself has one flux and one order), the CFL number and the shear treatment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoPhaseChoice {
    /// member of the hierarchy
    pub member: Member,
    /// CFL number
    pub cfl: f64,
    /// treatment of the loss of hyperbolicity
    pub shear: ShearTreatment,
}

impl TwoPhaseChoice {
    /// The member with the default numerical options.
    pub fn new(member: Member) -> Self {
        Self {
            member,
            cfl: TwoPhaseOptions::default().cfl,
            shear: ShearTreatment::default(),
        }
    }
    /// The member with the interface friction against the loss of hyperbolicity.
    pub fn with_interface_friction(member: Member) -> Self {
        Self {
            shear: ShearTreatment::InterfaceFriction,
            ..Self::new(member)
        }
    }
    /// Short label.
    pub fn label(&self) -> String {
        let mut s = self.member.name().to_string();
        if self.shear == ShearTreatment::InterfaceFriction {
            s.push_str(" +KH friction");
        }
        if self.cfl != TwoPhaseOptions::default().cfl {
            let _ = write!(s, " cfl {}", self.cfl);
        }
        s
    }
}

/// What a two-phase scene expects of a good answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TwoPhaseReference {
    /// Rest: every velocity (v, u, u_f) ≤ the tolerance (m/s).
    Rest(f64),
    /// Uniform layer: the solid-volume-weighted mean x velocity of the solid equals
    /// max(0, v0 + a t) at the end; error |V − V_exact| / max(v0, |a| t) ≤ `tol`. Where the
    /// exact answer is 0 the largest |v| is the spurious velocity.
    SolidVelocity {
        /// initial velocity (m/s)
        v0: f64,
        /// predicted acceleration (m/s²)
        a: f64,
        /// relative tolerance
        tol: f64,
    },
    /// The limit member: the same scene solved with `member` (compared for the three-velocity
    /// option only: the β → ∞ limit of two-velocity, k_i = ∞, is not a member); error = the larger of the
    /// relative L1 distances of h_m (Σ|Δh_m||T| / Σ h_m|T|) and of the solid momentum
    /// (Σ|Δ(h_m v)||T| / Σ|h_m v||T|); ≤ `tol`.
    Limit {
        /// the limit member
        member: Member,
        /// tolerance
        tol: f64,
    },
    /// The energy of the closed basin (flat bed, no inflow) must not grow:
    /// E(t_end) ≤ E(0)(1 + 1e-12) (boundedness where the model is not hyperbolic).
    EnergyBound,
    /// Survival only.
    None,
}

/// One adversarial two-phase scene.
pub struct TwoPhaseScene {
    /// name
    pub name: String,
    /// what breaks here
    pub what: &'static str,
    /// mesh
    pub mesh: Mesh,
    /// static fields (bed, tan δ, boundary conditions)
    pub statics: TwoPhaseStatics,
    /// physical parameters (the member is replaced by the option's)
    pub params: TwoPhaseParams,
    /// initial state
    pub state: TwoPhaseState,
    /// end time (s)
    pub t_end: f64,
    /// reference
    pub reference: TwoPhaseReference,
    /// rate (m/s) at which the level of a lake covering every cell rises: h_f += rate·dt in
    /// every cell after each step (the added volume is booked in the fluid balance); 0: none
    pub rising_water: f64,
    /// the options that apply; the first one is the default
    pub options: Vec<TwoPhaseChoice>,
    /// the scene's scales for the advisor (drag scenes), if any
    pub scales: Option<SceneScales>,
}

/// The figures of one two-phase scene × option.
#[derive(Debug, Clone)]
pub struct TwoPhaseRecord {
    /// scene name
    pub scene: String,
    /// option label
    pub option: String,
    /// `None` if it ran to the end, else the message it stopped with
    pub stopped: Option<String>,
    /// steps taken
    pub steps: u64,
    /// step attempts rejected and retried
    pub rejected: u64,
    /// smallest and largest dt taken (s), the last (end-clipped) step excluded
    pub dt_range: (f64, f64),
    /// smallest value of any volume per area (φh_m, (1−φ)h_m, h_f) at the end (m)
    pub min_thickness: f64,
    /// range of φ over the cells with mixture at the end
    pub phi_range: (f64, f64),
    /// all values finite at the end
    pub finite: bool,
    /// relative solid volume error
    pub solid_error: f64,
    /// relative fluid volume error (volume added by a rising lake booked)
    pub fluid_error: f64,
    /// largest velocity (m/s) where the reference is rest, else NaN
    pub spurious_velocity: f64,
    /// largest |u − v| over the cells with both phases (m/s)
    pub max_slip: f64,
    /// error against the reference, NaN without one
    pub reference_error: f64,
    /// the tolerance the reference error was held to (NaN without one)
    pub tolerance: f64,
    /// the reference tolerance was met (true without a reference)
    pub within_tolerance: bool,
    /// cell-steps in which the exchange limit (h_f → 0) acted
    pub exchange_limited: u64,
    /// cell-steps that ended with F > 1 (hyperbolicity lost)
    pub hyperbolicity_lost: u64,
    /// cell-steps in which the interface friction acted
    pub shear_limited: u64,
    /// E(t_end)/E(0) (closed basins)
    pub energy_ratio: f64,
    /// top-fluid volume over the cells without mixture at the end (m³): fluid expelled into
    /// a dry area, or a lake
    pub free_fluid_beyond_mixture: f64,
    /// final state (for comparisons between options)
    pub state: Option<TwoPhaseState>,
    /// the advisor's warning for the scene, if any
    pub advisor: Option<String>,
    /// wall time (s)
    pub seconds: f64,
}

impl TwoPhaseRecord {
    /// Survived: ran to the end with every volume ≥ 0, 0 ≤ φ ≤ 1, finite values, both masses to
    /// 1e-12 and the reference tolerance met.
    pub fn survived(&self) -> bool {
        self.stopped.is_none()
            && self.finite
            && self.min_thickness >= 0.0
            && self.phi_range.0 >= 0.0
            && self.phi_range.1 <= 1.0
            && self.solid_error.abs() < 1e-12
            && self.fluid_error.abs() < 1e-12
            && self.within_tolerance
    }
}

fn strip(lx: f64, ly: f64, nx: usize, ny: usize) -> Mesh {
    Mesh::build(&MeshSource::rectangle(0.0, 0.0, lx, ly, nx, ny, 0.0))
        .expect("rectangle mesh")
        .0
}

/// Drag numbers of the sweep (item 3).
pub const DRAG_NUMBERS: [f64; 8] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7];

/// Length of the drag scenes (m): τ = √(L/g) of (3.42).
const DRAG_LENGTH: f64 = 20.0;

/// Constant permeability giving drag number `n` = βτ/(ρ_sφ), β = (1−φ)²η_f/κ (3.38).
pub fn permeability_for_drag_number(c: &ClosureParams, phi: f64, n: f64, g: f64) -> f64 {
    let tau = (DRAG_LENGTH / g).sqrt();
    (1.0 - phi) * (1.0 - phi) * c.eta_f * tau / (n * c.rho_s * phi)
}

/// Smallest drag number at which the β → ∞ reference is asserted. At 10³ the distance
/// (2.6×10⁻², against 5.2×10⁻⁵ at 10⁴) is not yet in the O(1/β) regime: the two runs stop
/// different cells exactly by Coulomb friction at different steps (a threshold effect; the
/// frictionless sweep is O(1/β) from 10³ on, see tests/two_phase_stress.rs).
pub const DRAG_LIMIT_FROM: f64 = 1e4;

/// Relative tolerance of the β → ∞ limit at drag number `n` ≥ [`DRAG_LIMIT_FROM`]: 2/n (the
/// measured distance is 0.52/n, first order in 1/β).
pub fn drag_limit_tolerance(n: f64) -> f64 {
    2.0 / n
}

/// A submerged mixture dam break in a closed channel [0, 20] × [0, 1] m (40 × 2 cells, flat
/// bed): mixture h_m = 1 m for x < 10 m and `hm_right` beyond, under a fluid lake up to
/// z = `level` (h_f = max(0, level − h_m)).
fn submerged_dam_break(phi: f64, hm_right: f64, level: f64) -> (Mesh, TwoPhaseState) {
    let m = strip(DRAG_LENGTH, 1.0, 40, 2);
    let n = m.n_cells();
    let mut st = TwoPhaseState::zeros(n);
    for c in 0..n {
        let hm = if m.centroid_world(c)[0] < 10.0 {
            1.0
        } else {
            hm_right
        };
        st.set(
            c,
            phi,
            hm,
            (level - hm).max(0.0),
            [0.0; 2],
            [0.0; 2],
            [0.0; 2],
        );
    }
    (m, st)
}

/// The two-phase scenes of the suite.
pub fn two_phase_scenes() -> Vec<TwoPhaseScene> {
    let mut v = Vec::new();
    let g = 9.81;
    use Member::*;
    let all_mixture = vec![
        TwoPhaseChoice::new(ThreeVelocity),
        TwoPhaseChoice::new(TwoVelocity),
        TwoPhaseChoice::new(SubmarineAvalanche),
    ];
    // 3. stiff drag
    for n in DRAG_NUMBERS {
        let phi = 0.6;
        let mut closures = ClosureParams::default();
        closures.permeability = PermeabilityLaw::Constant {
            kappa: permeability_for_drag_number(&closures, phi, n, g),
        };
        let (m, state) = submerged_dam_break(phi, 0.0, 1.5);
        let params = TwoPhaseParams {
            closures,
            coulomb: true,
            ..Default::default()
        };
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; m.n_cells()], 0.2);
        v.push(TwoPhaseScene {
            name: format!("stiff-drag-{n:.0e}"),
            what: "submerged mixture dam break, drag number βτ/(ρ_sφ) swept 1 … 1e7, dilatancy off",
            mesh: m,
            statics,
            params,
            state,
            t_end: 2.0,
            // the distance is recorded at every drag number, held to a tolerance from 1e4 on
            reference: TwoPhaseReference::Limit {
                member: SubmarineAvalanche,
                tol: if n >= DRAG_LIMIT_FROM {
                    drag_limit_tolerance(n)
                } else {
                    f64::INFINITY
                },
            },
            rising_water: 0.0,
            options: vec![
                TwoPhaseChoice::new(ThreeVelocity),
                TwoPhaseChoice::new(TwoVelocity),
            ],
            scales: Some(SceneScales {
                h: 1.0,
                h_f: 0.5,
                speed: 1.0,
                length: DRAG_LENGTH,
                phi,
                g,
                dilatancy: false,
            }),
        });
    }
    // 4. φ at its bounds
    for (name, phi, what) in [
        (
            "dilute-1e-4",
            1e-4,
            "nearly pure fluid mixture (φ = 1e-4) under water, closure (A)",
        ),
        (
            "dilute-1e-12",
            1e-12,
            "φ = 1e-12: the solid at round-off level of the mixture, closure (A)",
        ),
        (
            "dense-0.99",
            0.99,
            "φ = 0.99 (β ∝ 1/(1−φ)), dilating under closure (A)",
        ),
        (
            "dense-1",
            1.0,
            "φ = 1 exactly in the pore-fluid code (no pore fluid), dilating under closure (A)",
        ),
    ] {
        let (m, state) = submerged_dam_break(phi, 0.2, 1.5);
        let params = TwoPhaseParams {
            dilatancy: Dilatancy::A,
            viscous_friction: true,
            ..Default::default()
        };
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; m.n_cells()], 0.4);
        v.push(TwoPhaseScene {
            name: name.into(),
            what,
            mesh: m,
            statics,
            params,
            state,
            t_end: 2.0,
            reference: TwoPhaseReference::None,
            rising_water: 0.0,
            options: all_mixture.clone(),
            scales: None,
        });
    }
    {
        // dense mixture sliding on a 25° plane with no top fluid: it dilates, and there is no
        // fluid to suck (h_f = 0 everywhere)
        let m = strip(20.0, 1.0, 40, 2);
        let n = m.n_cells();
        let mut state = TwoPhaseState::zeros(n);
        for c in 0..n {
            let x = m.centroid_world(c)[0];
            if x < 8.0 {
                state.set(c, 0.65, 0.5, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
            }
        }
        let params = TwoPhaseParams {
            dilatancy: Dilatancy::A,
            viscous_friction: true,
            slope_angle: -(25f64.to_radians()),
            ..Default::default()
        };
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.3);
        v.push(TwoPhaseScene {
            name: "dilation-no-top-fluid".into(),
            what: "dense mixture (φ = 0.65 > φ_c) sliding on a 25° plane with h_f = 0: dilation with no fluid to suck (exchange limit)",
            mesh: m,
            statics,
            params,
            state,
            t_end: 2.0,
            reference: TwoPhaseReference::None,
            rising_water: 0.0,
            options: vec![
                TwoPhaseChoice::new(ThreeVelocity),
                TwoPhaseChoice::new(TwoVelocity),
            ],
            scales: None,
        });
        // loose mixture collapsing on a flat bed into a dry area: contraction expels fluid
        let m = strip(20.0, 1.0, 40, 2);
        let mut state = TwoPhaseState::zeros(n);
        for c in 0..n {
            if m.centroid_world(c)[0] < 6.0 {
                state.set(c, 0.42, 1.0, 0.0, [0.0; 2], [0.0; 2], [0.0; 2]);
            }
        }
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.4);
        v.push(TwoPhaseScene {
            name: "contraction-into-dry".into(),
            what: "loose mixture (φ = 0.42 < φ_c^eq) collapsing onto a dry bed: contraction expels fluid into the dry area",
            mesh: m,
            statics,
            params: TwoPhaseParams {
                dilatancy: Dilatancy::A,
                viscous_friction: true,
                ..Default::default()
            },
            state,
            t_end: 3.0,
            reference: TwoPhaseReference::None,
            rising_water: 0.0,
            options: vec![
                TwoPhaseChoice::new(ThreeVelocity),
                TwoPhaseChoice::new(TwoVelocity),
            ],
            scales: None,
        });
    }
    // 5. Coulomb at the threshold: uniform layers on a plane (laterally uniform ends)
    let tan_delta: f64 = 0.5;
    let uniform_layer = |tan_theta: f64, v0: f64, member: Member| {
        let m = strip(10.0, 1.0, 10, 1);
        let n = m.n_cells();
        let theta = tan_theta.atan();
        let mut state = TwoPhaseState::zeros(n);
        for c in 0..n {
            if member == DryGranular {
                state.set(c, 0.6, 0.5, 0.0, [v0, 0.0], [v0, 0.0], [0.0; 2]);
            } else {
                // level lake over the plane: h_f = z − b̃ − h_m, b̃ = −x tanθ
                let x = m.cell_centroid[c][0];
                let hf = 1.0 + x * tan_theta;
                state.set(c, 0.6, 0.5, hf, [v0, 0.0], [v0, 0.0], [0.0; 2]);
            }
        }
        let mut statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], tan_delta);
        for tag in ["west", "east"] {
            if let Some(i) = m.tag_index(tag) {
                statics.boundaries[i] = TwoPhaseBoundary::LaterallyUniform;
            }
        }
        let params = TwoPhaseParams {
            member,
            slope_angle: -theta,
            ..Default::default()
        };
        (m, statics, params, state, theta)
    };
    for (name, member, tol, what) in [
        (
            "coulomb-below-dry",
            DryGranular,
            0.0,
            "dry layer on a plane with tanθ = tanδ − 1e-6: must stay at rest exactly",
        ),
        (
            "coulomb-below-immersed",
            SubmarineAvalanche,
            1e-12,
            "immersed layer (level lake), tanθ = tanδ − 1e-6: the solid must stay at rest exactly (the lake to round-off)",
        ),
    ] {
        let (mesh, statics, params, state, _) = uniform_layer(tan_delta - 1e-6, 0.0, member);
        v.push(TwoPhaseScene {
            name: name.into(),
            what,
            mesh,
            statics,
            params,
            state,
            t_end: 5.0,
            reference: TwoPhaseReference::Rest(tol),
            rising_water: 0.0,
            options: vec![TwoPhaseChoice::new(member)],
            scales: None,
        });
    }
    let c = ClosureParams::default();
    let reduced_immersed =
        |phi: f64| phi * (c.rho_s - c.rho_f) / (c.rho_s * phi + c.rho_f * (1.0 - phi));
    for (name, member, factor, what) in [
        (
            "coulomb-above-dry",
            DryGranular,
            1.0,
            "dry layer, tanθ = tanδ + 1e-6: a = g(sinθ − cosθ tanδ)",
        ),
        (
            "coulomb-above-immersed",
            SubmarineAvalanche,
            reduced_immersed(0.6),
            "immersed layer, tanθ = tanδ + 1e-6: a = φ(ρ_s−ρ_f)/ρ_m · g(sinθ − cosθ tanδ)",
        ),
    ] {
        let (mesh, statics, params, state, theta) = uniform_layer(tan_delta + 1e-6, 0.0, member);
        // g cosθ (tanθ − tanδ), with tanθ − tanδ = 1e-6 as constructed
        let a = factor * g * theta.cos() * 1e-6;
        v.push(TwoPhaseScene {
            name: name.into(),
            what,
            mesh,
            statics,
            params,
            state,
            t_end: 5.0,
            reference: TwoPhaseReference::SolidVelocity {
                v0: 0.0,
                a,
                tol: 1e-9,
            },
            rising_water: 0.0,
            options: vec![TwoPhaseChoice::new(member)],
            scales: None,
        });
    }
    {
        let (mesh, statics, params, state, theta) = uniform_layer(0.3, 1.0, DryGranular);
        let a = g * (theta.sin() - theta.cos() * tan_delta);
        v.push(TwoPhaseScene {
            name: "coulomb-stop".into(),
            what: "dry layer launched at 1 m/s on a plane with tanθ = 0.3 < tanδ = 0.5: stops at v0/|a| = 0.53 s and stays stopped",
            mesh,
            statics,
            params,
            state,
            t_end: 3.0,
            reference: TwoPhaseReference::SolidVelocity {
                v0: 1.0,
                a,
                tol: 1e-12,
            },
            rising_water: 0.0,
            options: vec![TwoPhaseChoice::new(DryGranular)],
            scales: None,
        });
    }
    {
        // a saturated wedge resting against the downslope wall of a plane just below δ
        // (thickness 0.3 (x − 10) m for x > 10 m: the only shape that can rest there, the
        // downslope face of a pile must be flatter than tanθ − tanδ), under a level lake that
        // rises 2 m in 20 s
        let m = strip(20.0, 2.0, 40, 4);
        let n = m.n_cells();
        let tan_theta = tan_delta - 1e-3;
        let mut state = TwoPhaseState::zeros(n);
        for c in 0..n {
            let x = m.cell_centroid[c][0];
            let hm = (0.3 * (x - 10.0)).max(0.0);
            // level lake η + b̃ = 0.5 m, b̃ = −x tanθ
            let hf = 0.5 + x * tan_theta - hm;
            state.set(c, 0.6, hm, hf, [0.0; 2], [0.0; 2], [0.0; 2]);
        }
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], tan_delta);
        v.push(TwoPhaseScene {
            name: "pile-rising-water".into(),
            what: "saturated wedge against a wall on a plane with tanθ = tanδ − 1e-3, lake level rising 2 m: stays put",
            mesh: m,
            statics,
            params: TwoPhaseParams {
                slope_angle: -tan_theta.atan(),
                ..Default::default()
            },
            state,
            t_end: 20.0,
            reference: TwoPhaseReference::Rest(1e-10),
            rising_water: 0.1,
            options: all_mixture.clone(),
            scales: None,
        });
    }
    // 6. Kelvin–Helmholtz
    for (name, phi, rho_s, what) in [
        (
            "kh-two-layer",
            1.0,
            1140.0,
            "two-layer (r = 0.9), shear ±1 m/s over 20 m: F = 4.1 > 1",
        ),
        (
            "kh-mixture",
            0.6,
            1200.0,
            "mixture (ρ_m = 1130, r = 0.91) under fluid, shear ±1 m/s: F ≈ 4.3",
        ),
        (
            "kh-equal-density",
            0.0,
            2500.0,
            "pure-fluid mixture under fluid (r = 1), shear ±0.2 m/s: F = ∞",
        ),
    ] {
        let m = strip(40.0, 1.0, 160, 1);
        let n = m.n_cells();
        let du = if phi == 0.0 { 0.2 } else { 1.0 };
        let mut state = TwoPhaseState::zeros(n);
        for c in 0..n {
            let x = m.cell_centroid[c][0];
            let hm = 0.5 + 0.01 * (2.0 * std::f64::consts::PI * x).sin();
            let (v1, v2) = if (10.0..30.0).contains(&x) {
                (du, -du)
            } else {
                (0.0, 0.0)
            };
            state.set(c, phi, hm, 1.0 - hm, [v1, 0.0], [v1, 0.0], [v2, 0.0]);
        }
        let closures = ClosureParams {
            rho_s,
            ..Default::default()
        };
        let statics = TwoPhaseStatics::uniform(&m, vec![0.0; n], 0.0);
        let options = if phi == 1.0 {
            vec![
                TwoPhaseChoice::new(TwoLayer),
                TwoPhaseChoice::with_interface_friction(TwoLayer),
            ]
        } else {
            vec![
                TwoPhaseChoice::new(ThreeVelocity),
                TwoPhaseChoice::with_interface_friction(ThreeVelocity),
                TwoPhaseChoice::new(SubmarineAvalanche),
                TwoPhaseChoice::with_interface_friction(SubmarineAvalanche),
            ]
        };
        v.push(TwoPhaseScene {
            name: name.into(),
            what,
            mesh: m,
            statics,
            params: TwoPhaseParams {
                closures,
                coulomb: false,
                ..Default::default()
            },
            state,
            t_end: 10.0,
            reference: TwoPhaseReference::EnergyBound,
            rising_water: 0.0,
            options,
            scales: None,
        });
    }
    v
}

fn relative_l1(m: &Mesh, a: &TwoPhaseState, b: &TwoPhaseState) -> f64 {
    let (mut dh, mut h, mut dq, mut q) = (0.0, 0.0, 0.0, 0.0);
    for c in 0..m.n_cells() {
        let ar = m.cell_area[c];
        dh += ar * (a.h_m(c) - b.h_m(c)).abs();
        h += ar * b.h_m(c);
        // h_m v = sv/φ
        let qa = if a.sol[c] > 0.0 {
            a.sv[0][c] / a.phi(c)
        } else {
            0.0
        };
        let qb = if b.sol[c] > 0.0 {
            b.sv[0][c] / b.phi(c)
        } else {
            0.0
        };
        dq += ar * (qa - qb).abs();
        q += ar * qb.abs();
    }
    (dh / h).max(if q > 0.0 { dq / q } else { 0.0 })
}

/// Run one two-phase scene with one option.
pub fn run_two_phase_scene(
    scene: &TwoPhaseScene,
    opt: TwoPhaseChoice,
    parallel: bool,
) -> TwoPhaseRecord {
    let m = &scene.mesh;
    let mut rec = TwoPhaseRecord {
        scene: scene.name.clone(),
        option: opt.label(),
        stopped: None,
        steps: 0,
        rejected: 0,
        dt_range: (f64::NAN, f64::NAN),
        min_thickness: f64::NAN,
        phi_range: (f64::NAN, f64::NAN),
        finite: true,
        solid_error: f64::NAN,
        fluid_error: f64::NAN,
        spurious_velocity: f64::NAN,
        max_slip: f64::NAN,
        reference_error: f64::NAN,
        tolerance: f64::NAN,
        within_tolerance: true,
        exchange_limited: 0,
        hyperbolicity_lost: 0,
        shear_limited: 0,
        energy_ratio: f64::NAN,
        free_fluid_beyond_mixture: 0.0,
        state: None,
        advisor: None,
        seconds: 0.0,
    };
    if let Some(s) = &scene.scales {
        rec.advisor = advise(&scene.params.closures, s).warnings.first().cloned();
    }
    if !(opt.cfl > 0.0 && opt.cfl <= 1.0) {
        rec.stopped = Some(format!(
            "refused: cfl = {} is outside (0, 1] (positivity bound 1)",
            opt.cfl
        ));
        return rec;
    }
    let params = TwoPhaseParams {
        member: opt.member,
        ..scene.params
    };
    let opts = TwoPhaseOptions {
        cfl: opt.cfl,
        parallel,
        ..Default::default()
    };
    let t0 = Instant::now();
    let mut s =
        match TwoPhaseSolver::new(m, scene.statics.clone(), params, opts, scene.state.clone()) {
            Ok(s) => s,
            Err(e) => {
                rec.stopped = Some(format!("refused: {e}"));
                return rec;
            }
        };
    s.shear_treatment = opt.shear;
    let (s0, f0, e0) = (s.solid_volume(), s.fluid_volume(), s.energy());
    let area = m.total_area();
    let mut added = 0.0;
    let (mut dt_min, mut dt_max) = (f64::INFINITY, 0.0f64);
    while s.time < scene.t_end * (1.0 - 1e-12) {
        match s.step(scene.t_end - s.time) {
            Ok(dt) => {
                if s.time < scene.t_end * (1.0 - 1e-12) {
                    dt_min = dt_min.min(dt);
                    dt_max = dt_max.max(dt);
                }
                if scene.rising_water > 0.0 {
                    for h in s.state.hf.iter_mut() {
                        *h += scene.rising_water * dt;
                    }
                    added += scene.rising_water * dt * area;
                }
            }
            Err(e) => {
                rec.stopped = Some(e.to_string());
                break;
            }
        }
        if s.steps > 200_000 {
            rec.stopped = Some("more than 200 000 steps".into());
            break;
        }
    }
    rec.seconds = t0.elapsed().as_secs_f64();
    rec.steps = s.steps;
    rec.rejected = s.rejected_steps;
    rec.dt_range = (dt_min, dt_max);
    let st = &s.state;
    rec.finite = [&st.sol, &st.mw, &st.hf]
        .into_iter()
        .chain(st.sv.iter())
        .chain(st.wu.iter())
        .chain(st.fu.iter())
        .all(|x| x.iter().all(|v| v.is_finite()));
    rec.min_thickness = st
        .sol
        .iter()
        .chain(&st.mw)
        .chain(&st.hf)
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let phis: Vec<f64> = (0..st.len())
        .filter(|&c| st.h_m(c) > 0.0)
        .map(|c| st.phi(c))
        .collect();
    rec.phi_range = if phis.is_empty() {
        (0.0, 0.0)
    } else {
        (
            phis.iter().cloned().fold(f64::INFINITY, f64::min),
            phis.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        )
    };
    rec.solid_error = if s0 > 0.0 {
        (s.solid_volume() - s0) / s0
    } else {
        s.solid_volume()
    };
    rec.fluid_error = if f0 + added > 0.0 {
        (s.fluid_volume() - f0 - added) / (f0 + added)
    } else {
        s.fluid_volume()
    };
    let vel = s.velocities();
    rec.max_slip = (0..st.len())
        .filter(|&c| st.sol[c] > 1e-12 * st.h_m(c) && st.mw[c] > 1e-12 * st.h_m(c))
        .map(|c| (vel[c][1][0] - vel[c][0][0]).hypot(vel[c][1][1] - vel[c][0][1]))
        .fold(0.0, f64::max);
    rec.exchange_limited = s.exchange_limit_count.iter().map(|&x| x as u64).sum();
    rec.hyperbolicity_lost = s.hyperbolicity_lost_count.iter().map(|&x| x as u64).sum();
    rec.shear_limited = s.shear_limit_count.iter().map(|&x| x as u64).sum();
    rec.free_fluid_beyond_mixture = (0..st.len())
        .filter(|&c| st.h_m(c) <= s.opts.dry_depth)
        .map(|c| st.hf[c] * m.cell_area[c])
        .sum::<f64>()
        + 0.0;
    rec.energy_ratio = if e0 != 0.0 { s.energy() / e0 } else { f64::NAN };
    if rec.stopped.is_none() {
        match scene.reference {
            TwoPhaseReference::Rest(tol) => {
                let u = vel
                    .iter()
                    .flat_map(|w| w.iter())
                    .map(|v| v[0].hypot(v[1]))
                    .fold(0.0, f64::max);
                rec.spurious_velocity = u;
                rec.tolerance = tol;
                rec.within_tolerance = u <= tol;
            }
            TwoPhaseReference::SolidVelocity { v0, a, tol } => {
                let (mut q, mut vol) = (0.0, 0.0);
                for c in 0..st.len() {
                    q += m.cell_area[c] * st.sv[0][c];
                    vol += m.cell_area[c] * st.sol[c];
                }
                let exact = (v0 + a * s.time).max(0.0);
                let e = (q / vol - exact).abs() / v0.max(a.abs() * s.time);
                if exact == 0.0 {
                    rec.spurious_velocity = vel
                        .iter()
                        .map(|w| w[0][0].hypot(w[0][1]))
                        .fold(0.0, f64::max);
                }
                rec.reference_error = e;
                rec.tolerance = tol;
                rec.within_tolerance = e <= tol;
            }
            TwoPhaseReference::Limit { .. } if opt.member != Member::ThreeVelocity => {
                // the β → ∞ limit of two-velocity (k_i = ∞) is not a member
            }
            TwoPhaseReference::Limit { member, tol } => {
                let r = run_two_phase_scene(
                    &TwoPhaseScene {
                        name: scene.name.clone(),
                        what: scene.what,
                        mesh: scene.mesh.clone(),
                        statics: scene.statics.clone(),
                        params: scene.params,
                        state: scene.state.clone(),
                        t_end: scene.t_end,
                        reference: TwoPhaseReference::None,
                        rising_water: scene.rising_water,
                        options: vec![],
                        scales: None,
                    },
                    TwoPhaseChoice { member, ..opt },
                    parallel,
                );
                match (&r.stopped, &r.state) {
                    (None, Some(limit)) => {
                        let e = relative_l1(m, st, limit);
                        rec.reference_error = e;
                        rec.tolerance = tol;
                        rec.within_tolerance = e <= tol;
                    }
                    _ => {
                        rec.within_tolerance = false;
                        rec.stopped = Some(format!(
                            "the limit member {} did not run: {:?}",
                            member.name(),
                            r.stopped
                        ));
                    }
                }
            }
            TwoPhaseReference::EnergyBound => {
                rec.within_tolerance = rec.energy_ratio <= 1.0 + 1e-12;
                rec.reference_error = rec.energy_ratio - 1.0;
                rec.tolerance = 1e-12;
            }
            TwoPhaseReference::None => {}
        }
    }
    rec.state = Some(s.state.clone());
    rec
}

/// The Markdown table of two-phase records.
pub fn two_phase_table(records: &[TwoPhaseRecord]) -> String {
    let mut t = String::from(
        "| scene | option | result | steps (rejected) | dt min–max (s) | min volume (m) | φ range | solid / fluid mass error | spurious velocity (m/s) | max \\|u−v\\| (m/s) | reference error (tol) | exchange-limited / KH-lost / KH-friction cell-steps | free fluid beyond mixture (m³) | wall (s) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let f = super::sci;
    let fphi = |x: f64| {
        if x == 0.0 || x == 1.0 || (1e-3..1.0).contains(&x) {
            format!("{x:.3}")
        } else {
            format!("{x:.1e}")
        }
    };
    for r in records {
        let res = match &r.stopped {
            None if r.survived() => "ok".to_string(),
            None => "ran, out of tolerance".to_string(),
            Some(m) => format!("stopped: {}", m.replace('|', "/")),
        };
        let reference = if r.reference_error.is_nan() {
            "–".to_string()
        } else {
            format!("{} ({})", f(r.reference_error), f(r.tolerance))
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} ({}) | {}–{} | {} | {}–{} | {} / {} | {} | {} | {} | {} / {} / {} | {} | {:.2} |",
            r.scene,
            r.option,
            res,
            r.steps,
            r.rejected,
            f(r.dt_range.0),
            f(r.dt_range.1),
            f(r.min_thickness),
            fphi(r.phi_range.0),
            fphi(r.phi_range.1),
            f(r.solid_error),
            f(r.fluid_error),
            f(r.spurious_velocity),
            f(r.max_slip),
            reference,
            r.exchange_limited,
            r.hyperbolicity_lost,
            r.shear_limited,
            f(r.free_fluid_beyond_mixture),
            r.seconds
        );
    }
    t
}

/// Slope of log y against log x by least squares (the measured rate).
pub fn log_slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let num: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let den: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    num / den
}

/// The stiff-drag summary: per drag number, the three-velocity run's steps, |u − v| and
/// distance to the β → ∞ member, and the measured rates (Markdown).
pub fn drag_summary(records: &[TwoPhaseRecord]) -> String {
    let mut t = String::from(
        "| drag number | κ (m²) | steps three-velocity / two-velocity | max \\|u−v\\| (m/s) | distance to submarine-avalanche | advisor |\n|---|---|---|---|---|---|\n",
    );
    let c = ClosureParams::default();
    let (mut ns, mut slips, mut dists) = (vec![], vec![], vec![]);
    for n in DRAG_NUMBERS {
        let name = format!("stiff-drag-{n:.0e}");
        let find = |m: Member| {
            records
                .iter()
                .find(|r| r.scene == name && r.option == TwoPhaseChoice::new(m).label())
        };
        let (Some(a), Some(b)) = (find(Member::ThreeVelocity), find(Member::TwoVelocity)) else {
            continue;
        };
        let _ = writeln!(
            t,
            "| {n:.0e} | {:.2e} | {} / {} | {:.2e} | {} | {} |",
            permeability_for_drag_number(&c, 0.6, n, 9.81),
            a.steps,
            b.steps,
            a.max_slip,
            if a.reference_error.is_nan() {
                "–".into()
            } else {
                format!("{:.2e}", a.reference_error)
            },
            a.advisor
                .as_deref()
                .map(|_| "case (I) not relevant")
                .unwrap_or("–")
        );
        if n >= 1e2 && a.max_slip > 0.0 {
            ns.push(n);
            slips.push(a.max_slip);
        }
        if n >= DRAG_LIMIT_FROM && a.reference_error > 0.0 {
            dists.push((n, a.reference_error));
        }
    }
    let (dn, dd): (Vec<f64>, Vec<f64>) = dists.into_iter().unzip();
    if ns.len() >= 2 && dn.len() >= 2 {
        let _ = writeln!(
            t,
            "\nMeasured rates (least squares over N ≥ 1e2 resp. N ≥ 1e4): max|u − v| ∝ N^{:.3}, distance to the β → ∞ member ∝ N^{:.3}.",
            log_slope(&ns, &slips),
            log_slope(&dn, &dd)
        );
    }
    t
}

/// Run every two-phase scene with every option (or the default only) and return the records.
pub fn run_all(defaults_only: bool, parallel: bool) -> Vec<TwoPhaseRecord> {
    let mut records = Vec::new();
    for sc in two_phase_scenes() {
        let opts: Vec<TwoPhaseChoice> = if defaults_only {
            sc.options.iter().take(1).cloned().collect()
        } else {
            sc.options.clone()
        };
        for o in opts {
            let mut r = run_two_phase_scene(&sc, o, parallel);
            r.state = None;
            records.push(r);
        }
    }
    records
}
