//! The two-phase two-layer model with dilatancy (Bouchut, Fernández-Nieto, Mangeney &
//! Narbona-Reina, JFM 2016, §4.1, (4.10)–(4.15), case (I)) on triangles, and the hierarchy of
//! its limits (§4.3, §4.6) as options of the same code ([`Member`]).
//!
//! # Unknowns and conserved variables
//!
//! Per cell: φ, h_m (mixture thickness), h_f (pure-fluid thickness), v (solid), u (pore fluid),
//! u_f (top fluid). The conserved variables are **volumes** and **volume momenta** (each
//! phase's momentum divided by its own density, so ρ_f = 0 is not singular):
//!
//! ```text
//!   sol = φ h_m,  mw = (1−φ) h_m,  hf = h_f,     sv = sol v,  wu = mw u,  fu = hf u_f
//!   ∂t sol + ∇·(sol v)                  = 0                         (4.1)
//!   ∂t mw  + ∇·(mw v)                   = + h_m Φ                   (4.7) − (4.1)
//!   ∂t hf  + ∇·(hf u_f + mw (u − v))    = − h_m Φ                   (4.8)
//! ```
//!
//! The mixture layer (solid and its pore fluid) is carried by the solid velocity v — the
//! interface is a material surface for the solid (3.16) — and the relative pore-fluid flux
//! `R = mw (u − v)` is booked at every edge into the top layer, so that the discrete exchange is
//! `V_f = −h_m Φ − ∇·R` (4.9) with exactly the edge fluxes that moved the volumes. Solid volume
//! and total fluid volume are therefore exact under the fluxes (sums of edge fluxes that cancel
//! pairwise). Where no solid is present the interface is carried by the pore fluid (v := u) and
//! where no pore fluid is present u := v, so R vanishes identically in both limits.
//!
//! # Pressure terms (path-conservative, well-balanced)
//!
//! The momentum equations (4.10b), (4.11b), (4.12b) times the thickness, divided by the phase
//! density, have the pressure/bed parts (g' = g cosθ, ρ̃ = ρ_f/ρ_s, r' = 1 − ρ̃, η = b+h_m+h_f,
//! H = h_m + h_f):
//!
//! ```text
//!   solid : −ρ̃ g' sol ∇η  − r' g' [∇(sol h_m/2) + sol ∇b]       (regrouped form, numerics §1)
//!   pore  : −g' mw ∇η
//!   top   : −g' hf ∇η
//! ```
//!
//! The three `−g' X ∇η` products, with the slope gravity −g sinθ X = −g' X ∇b̃ of each share
//! (b̃ = x tanθ, (4.40)), sum to the column term `−g' H ∇(η + b̃) = −g'[∇(H²/2) + H∇(b + b̃)]`.
//! It is discretised **once per cell** by the hydrostatic reconstruction of Audusse et al.
//! (2004) on the column over the tilted bed b + b̃ (interface value H* = max(0, η + b̃ −
//! max(b_L + b̃_L, b_R + b̃_R)), pressure g'H*²/2 and the side correction g'(H² − H*²)/2), so
//! that a level free surface on the inclined plane (the §5 immersed configuration, a lake at
//! rest on the plane) is exactly at rest; the top fluid's mass flux is reconstructed over
//! b + b̃ + h_m for the same reason (the mixture's over b). Limitation: where a fluid column is
//! thinner than the bed step dx·tanθ of the plane, the hydrostatic reconstruction under-drives
//! it (as for any steep DEM). The resulting cell force is shared among the three
//! phases in proportion to their volumes X/H. The reduced solid pressure r'g'φh_m²/2 over b is
//! reconstructed the same way on h_m (h_m* = max(0, h_m + b − b*)). Consequences:
//! * on a flat bed both pressure parts are conservative, so total momentum (4.17) is conserved
//!   to round-off (the shares sum to the conservative column force);
//! * η flat ⇒ the column force is Σ_e l_e g'H²/2 n_e = 0 (round-off) in every cell, whatever
//!   the layers' shapes (lake at rest, fluid above a pile);
//! * b + h_m flat and φ constant ⇒ the reduced solid force vanishes too (two-layer rest (b));
//! * the ∇φ force −r'g'(h_m²/2)∇φ is contained in ∇(sol h_m/2) (a genuine force, not balanced).
//!
//! # Fluxes
//!
//! Each edge gets one pair of wave-speed bounds (s_L, s_R) shared by all layers: for every
//! layer present, the Einfeldt/Toro bounds of [`crate::flux`] of a shallow-water column of
//! depth H* (the whole column, gravity g') moving with that layer's normal velocity; the
//! extreme values are kept. This bounds the external waves of the coupled system at any
//! density ratio (for equal layer velocities the external speed is ū ± c_ext with
//! c_ext² ≤ g'(h_1 + h_2) for every ratio r ∈ [0, 1]; internal waves are slower), and needs no
//! internal-wave formula that degenerates at r = 1. The choice is HLL per layer with these
//! common bounds (a Rusanov/HLL-type viscosity on the coupled system; the Bouchut–Morales de
//! Luna idea of treating each layer as shallow water over an effective bed, for its mass and
//! advective momentum): mixture layer h_m* over b moving with v (solid) and with u (pore
//! fluid), top layer h_f* over b + h_m moving with u_f. The solid/pore-fluid fractions of the
//! mixture flux are upwinded (φ of the donor cell), so a constant φ stays constant and φ stays
//! in [0, 1] under the CFL condition. The pressures are the HLL averages
//! (s_R P_L − s_L P_R)/(s_R − s_L) of the reconstructed side pressures. With no mixture layer
//! anywhere every operation reduces to the shallow-water member's first-order HLL with
//! hydrostatic reconstruction ([`crate::solver::shallow_water`]), to round-off.
//!
//! **Granular rest** (numerics §2.3–2.4): an upwind viscosity moves mass inside a pile at rest
//! on a slope even when friction holds it. At an edge where Coulomb friction is active and the
//! solid is exactly at rest on both sides (v = 0 is produced exactly by the set-valued
//! friction step), the mixture-layer fluxes drop their viscosity (centred fluxes, which carry no
//! mass at zero velocity) — the wave cancellation of D-Claw's Riemann solver. As soon as the
//! friction step lets the solid move the usual fluxes apply again.
//!
//! # Positivity and the exchange limit
//!
//! Thicknesses stay ≥ 0 under the CFL condition `dt = CFL·min |T|/(3 max l_e s_e)` for the
//! HLL+HR parts. The relative flux R can empty the top layer where h_f → 0: the outgoing part of
//! R of a cell is scaled down so that the cell's top layer cannot go negative (volume exact),
//! and the dilatancy source cannot take more top fluid than is there (§4.1 holds only while
//! h_f ≥ 0). Every cell where either limit acted in the last step is flagged
//! ([`TwoPhaseSolver::exchange_limited`]). A thickness negative beyond round-off rejects the
//! step, which is retried with half the dt.
//!
//! # Sources (per cell, after the flux update)
//!
//! 1. explicit: the reduced slope gravity −(1−ρ_f/ρ_s) g sinθ (1,0) on the solid (the rest of
//!    the slope gravity, −g sinθ on every phase's buoyant share, is the b̃ = x tanθ part (4.40)
//!    of the column pressure term, see below), on the solid volume **after** the flux update —
//!    the volume the implicit Coulomb friction acts on (with the start-of-step volume a cell
//!    filling at a dry front is driven by its old mass and braked by its new one: a front cell
//!    gaining half its mass in a step lost ~70 % of its net acceleration g(sinθ − cosθ tanδ), a
//!    lag that CFL-scaled refinement did not reduce); the excess-pore-pressure force
//!    ±(1−φ)(∇(h_m p̄_e) + p_e|b ∇b) (4.14) from the previous step's p_e, added to the solid and
//!    removed from the pore fluid (exact cancellation of momentum); the interface momentum
//!    transfer ∓ρ_f V_f (u + u_f)/2 (numerics §1) with the discrete V_f of this step.
//! 2. dilatancy (4.6), implicit: φ_new = (φ + dt Kγ̇φ φ_c)/(1 + dt Kγ̇φ) — a convex combination
//!    of φ and φ_c^eq, never overshooting; solid volume is kept, h_m = sol/φ_new, and the pore
//!    volume change is taken from / given to the top layer (limited as above). Closures (A)
//!    (4.52, the quadratic of [`crate::closures::closure_a_bed_state`]), (B) (4.54) and (C)
//!    (4.55–4.56, case (I)).
//! 3. implicit drag β, interface friction k_i, bed fluid friction k_b, viscous bed friction
//!    K₁η_f γ̇ (5.4b) and Coulomb friction with (tan δ_eff)₊(p_s|b)₊ (4.10b), (4.50): one
//!    backward-Euler solve per cell (numerics §4), set-valued Coulomb (v = 0 exactly when the
//!    driving impulse is below the threshold). No time-step restriction from β, k or K₁.
//!    The threshold τ depends on the new speed through γ̇ (dilatancy closure and p_e|b (4.15)):
//!    a stiff feedback, solved at the end-of-step speed (scalar Illinois root in |v|).
//!
//! Excess pore pressure: case (I) (4.15) only; case (II) (4.16) needs an implicit elliptic
//! solve and is not implemented (it would replace [`PorePressure`]).
//!
//! # Loss of hyperbolicity (Kelvin–Helmholtz)
//!
//! With a shear between the mixture and the top fluid above the classical two-layer limit
//! F = |U_m − u_f|²/(g'(1−r)(h_m+h_f)) > 1 the internal eigenvalues are complex ([`ShearTreatment`]).
//! The fluxes need no eigenvalues (the bounds are the external ones), so the scheme runs on;
//! after every step each such cell is flagged ([`TwoPhaseSolver::hyperbolicity_lost`], counts in
//! `hyperbolicity_lost_count`). [`ShearTreatment::InterfaceFriction`] adds a
//! momentum-conserving interface friction just large enough to restore F = 1 there, recorded in
//! [`TwoPhaseSolver::shear_limited`] / `shear_limit_count`.
//!
//! # Scope
//!
//! First order in space and time (forward Euler + implicit sources). Boundary conditions:
//! walls and open (transmissive) edges. Parallelism: per-edge records, then per-cell gathers in
//! a fixed order ⇒ serial and rayon runs are bitwise identical. Where the CPU has AVX2 the
//! kernels run as AVX2 copies of the same source and the interior edge fluxes four edges at a
//! time on AVX lanes (`two_phase/edge4.rs`); the results are bitwise those of the scalar code.

use std::time::Instant;

use rayon::prelude::*;

use super::{detect_avx2, detect_avx512, PhaseTimers};

use crate::closures::{
    bed_excess_pressure_factor, critical_fraction_closure_b, dilatancy_rate_closure_c,
    ClosureParams, ExponentialCriticalPressure,
};
use crate::flux::{wave_speeds, Sw1d};
use crate::mesh::Mesh;

#[cfg(target_arch = "x86_64")]
mod cell4;
#[cfg(target_arch = "x86_64")]
mod edge4;

/// The member of the model hierarchy that is solved (`[model] kind = …`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Member {
    /// φ ≡ 0: shallow water for h_m + h_f (§4.6). The mixture layer must be pure fluid; it is
    /// merged into the top layer at construction.
    ShallowWater,
    /// φ ≡ 1: the usual two-layer shallow water (lower layer: grains of density ρ_s without
    /// pore fluid, Coulomb friction optional; upper layer: fluid). Φ ≡ 0, no drag.
    TwoLayer,
    /// β → ∞, Φ = 0 (Fernández-Nieto et al. 2008): the pore fluid moves with the grains; a
    /// mixture of density ρ_sφ + ρ_f(1−φ) under a fluid layer.
    SubmarineAvalanche,
    /// ρ_f = 0: dry granular flow with dilatancy (φ, h_m, v); no fluid anywhere.
    DryGranular,
    /// k_i → ∞: u_f = u, two velocities (§4.3, (4.33)–(4.34)).
    TwoVelocity,
    /// The full three-velocity model (§4.1, (4.10)–(4.14)).
    #[default]
    ThreeVelocity,
}

impl Member {
    /// Name as written in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Member::ShallowWater => "shallow-water",
            Member::TwoLayer => "two-layer",
            Member::SubmarineAvalanche => "submarine-avalanche",
            Member::DryGranular => "dry-granular",
            Member::TwoVelocity => "two-velocity",
            Member::ThreeVelocity => "three-velocity",
        }
    }
}

/// Dilatancy closure Φ (§4.6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dilatancy {
    /// Φ = 0 (φ is only advected).
    Off,
    /// Closure (A): φ_c^eq = φ_c^stat − K₂η_fγ̇/p_s|b (4.52), coupled to p_s|b through case (I):
    /// the quadratic of [`crate::closures::closure_a_bed_state`].
    A,
    /// Closure (B): φ_c^eq = φ_c^eq(p̄_s^hydro) (4.54) with the given critical-pressure law.
    B(ExponentialCriticalPressure),
    /// Closure (C), case (I): Φ = K_pγ̇(p_c^eq(φ) − p̄_s) solved as (4.56) without its second line.
    C {
        /// critical-pressure law p_c^eq(φ)
        law: ExponentialCriticalPressure,
        /// K_p of (2.25) (Pa⁻¹)
        k_p: f64,
    },
}

/// Excess pore pressure expansion (§3.5, Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PorePressure {
    /// Case (I), (4.15): p_e|b = −β h_m² Φ/(2(1−φ)²), p̄_e = (2/3) p_e|b. Relevant for strong drag
    /// (assumption (i), β ~ 1/ε); not for moderate drag (use case (II), not implemented).
    #[default]
    CaseI,
}

/// A friction coefficient between fluid layers (k_i) or at the bed (k_b), §2.5.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FluidFriction {
    /// A constant coefficient (kg m⁻² s⁻¹).
    Constant(f64),
    /// k = c ρ_f |Δu| (c dimensionless), the Manning-like choice suggested in §2.5.
    Quadratic(f64),
}

impl FluidFriction {
    fn coefficient(self, rho_f: f64, slip: f64) -> f64 {
        match self {
            FluidFriction::Constant(k) => k,
            FluidFriction::Quadratic(c) => c * rho_f * slip,
        }
    }
}

/// Physical parameters of the two-phase model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoPhaseParams {
    /// member of the hierarchy
    pub member: Member,
    /// material and closure constants (ρ_s, ρ_f, η_f, κ(φ), φ_c^stat, K, K₁, K₂, tan δ,
    /// shear-rate factor 1 (§4.6) or 3 (5.9)); tan δ is overridden per cell by
    /// [`TwoPhaseStatics::tan_delta`]
    pub closures: ClosureParams,
    /// dilatancy closure
    pub dilatancy: Dilatancy,
    /// excess pore pressure expansion
    pub pore_pressure: PorePressure,
    /// Coulomb bed friction on the solid (4.10b)
    pub coulomb: bool,
    /// viscous bed friction K₁η_fγ̇ of (5.4b)
    pub viscous_friction: bool,
    /// interface friction k_i (2.40)
    pub k_i: FluidFriction,
    /// bed friction of the pore fluid k_b (2.33)
    pub k_b: FluidFriction,
    /// inclination θ of the reference plane (rad); the slope-aligned gravity is −g sinθ (1,0)
    /// as in (4.10b), so θ < 0 drives the flow towards +x
    pub slope_angle: f64,
    /// gravity (m s⁻²)
    pub g: f64,
    /// lower bound of φ_c^eq: (4.52) gives φ_c^eq → −∞ as p_s|b → 0 in thin fast fronts, and
    /// the implicit dilatancy step would then swell the mixture without bound; a packing looser
    /// than this is not granular (numerical safeguard, default 0.4)
    pub min_critical_fraction: f64,
}

impl Default for TwoPhaseParams {
    fn default() -> Self {
        Self {
            member: Member::ThreeVelocity,
            closures: ClosureParams::default(),
            dilatancy: Dilatancy::Off,
            pore_pressure: PorePressure::CaseI,
            coulomb: true,
            viscous_friction: false,
            k_i: FluidFriction::Constant(0.0),
            k_b: FluidFriction::Constant(0.0),
            slope_angle: 0.0,
            g: 9.81,
            min_critical_fraction: 0.4,
        }
    }
}

/// Numerical options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoPhaseOptions {
    /// CFL number (0, 1]
    pub cfl: f64,
    /// thickness below which a layer has no velocity (m)
    pub dry_depth: f64,
    /// use rayon for the loops (results are bitwise identical either way)
    pub parallel: bool,
}

impl Default for TwoPhaseOptions {
    fn default() -> Self {
        Self {
            cfl: 0.9,
            dry_depth: 1e-6,
            parallel: true,
        }
    }
}

/// Boundary condition of one boundary tag.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TwoPhaseBoundary {
    /// Reflecting wall (all normal velocities mirrored).
    #[default]
    Wall,
    /// Transmissive: the ghost state equals the inside state.
    Open,
    /// Laterally uniform flow on the inclined reference plane (the immersed configuration of
    /// §5): the ghost is the inside state translated to the mirror point of the centroid, with
    /// the top-fluid thickness changed so that the free surface b + b̃ + h_m + h_f (b̃ = x tanθ,
    /// (4.40)) stays level. For a state independent of x this is the periodic condition with the
    /// linear h_f trend imposed.
    LaterallyUniform,
}

/// What the solver does where the two-layer system loses hyperbolicity (Kelvin–Helmholtz).
///
/// Criterion, per cell with both layers present (thickness > dry depth): the classical
/// first-order estimate of the internal eigenvalues of two-layer shallow water,
/// λ = U_c ± √(g'(1−r) h_m h_f/(h_m+h_f) (1 − F)), F = |U_m − u_f|²/(g'(1−r)(h_m+h_f))
/// (Schijf & Schönfeld 1953; Castro-Díaz, Fernández-Nieto, González-Vida & Parés-Madroñal,
/// J. Sci. Comput. 48, 2011, 16–40): F > 1 ⇒ complex internal eigenvalues, the system is not
/// hyperbolic there. U_m = (ρ_sφv + ρ_f(1−φ)u)/ρ_m is the mixture's mass-averaged velocity,
/// ρ_m = ρ_sφ + ρ_f(1−φ), r = ρ_f/ρ_m, g' = g cosθ; at r = 1 (pure-fluid mixture) any shear
/// gives F = ∞. The estimate assumes r near 1 and a moderate shear (it is the leading term of
/// the quartic's discriminant), which is the regime where the instability matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ShearTreatment {
    /// Detect and flag only ([`TwoPhaseSolver::hyperbolicity_lost`]); the HLL fluxes with the
    /// external-wave bounds keep the scheme bounded (its viscosity damps the grid-scale modes).
    #[default]
    Detect,
    /// Detect, and where F > 1 apply a momentum-conserving interface friction just strong
    /// enough to bring F back to 1 (the remedy of Castro-Díaz et al. 2011): the shear
    /// U_m − u_f is scaled by 1/√F about the column's centre-of-mass velocity (the mixture's v
    /// and u shifted alike); kinetic energy can only decrease. Where it acted is
    /// [`TwoPhaseSolver::shear_limited`].
    InterfaceFriction,
}

/// Static fields: bed and spatially varying material parameters, per cell.
#[derive(Debug, Clone)]
pub struct TwoPhaseStatics {
    /// bed elevation b (m), measured normal to the reference plane
    pub bed: Vec<f64>,
    /// static friction coefficient tan δ per cell
    pub tan_delta: Vec<f64>,
    /// multiplier of the permeability law κ(φ) per cell (e.g. (d/d_ref)² for Kozeny–Carman)
    pub permeability_factor: Vec<f64>,
    /// boundary condition per boundary tag (indexed like `mesh.boundary_tags`)
    pub boundaries: Vec<TwoPhaseBoundary>,
    /// Manning coefficient n (s m^-1/3) of the top fluid where it lies on the bed (no mixture
    /// below it): water running ahead of or off a debris flow is slowed as in the
    /// shallow-water member; 0 = frictionless
    pub manning: Vec<f64>,
}

impl TwoPhaseStatics {
    /// Uniform material (tan δ, permeability factor 1), walls everywhere.
    pub fn uniform(mesh: &Mesh, bed: Vec<f64>, tan_delta: f64) -> Self {
        let n = mesh.n_cells();
        Self {
            bed,
            tan_delta: vec![tan_delta; n],
            permeability_factor: vec![1.0; n],
            boundaries: vec![TwoPhaseBoundary::Wall; mesh.boundary_tags.len()],
            manning: vec![0.0; n],
        }
    }
}

/// Conserved state, structure of arrays (volumes per unit area in m, volume momenta in m²/s).
#[derive(Debug, Clone, PartialEq)]
pub struct TwoPhaseState {
    /// solid volume φ h_m
    pub sol: Vec<f64>,
    /// pore-fluid volume (1−φ) h_m
    pub mw: Vec<f64>,
    /// top-fluid thickness h_f
    pub hf: Vec<f64>,
    /// solid momentum / ρ_s: φ h_m v (x, y)
    pub sv: [Vec<f64>; 2],
    /// pore-fluid momentum / ρ_f: (1−φ) h_m u (x, y)
    pub wu: [Vec<f64>; 2],
    /// top-fluid momentum / ρ_f: h_f u_f (x, y)
    pub fu: [Vec<f64>; 2],
}

impl TwoPhaseState {
    /// All-zero state for `n` cells.
    pub fn zeros(n: usize) -> Self {
        let z = || vec![0.0; n];
        Self {
            sol: z(),
            mw: z(),
            hf: z(),
            sv: [z(), z()],
            wu: [z(), z()],
            fu: [z(), z()],
        }
    }
    /// Number of cells.
    pub fn len(&self) -> usize {
        self.sol.len()
    }
    /// Whether there are no cells.
    pub fn is_empty(&self) -> bool {
        self.sol.is_empty()
    }
    /// The nine conserved fields in state order: sol, mw, h_f, sv (x, y), wu (x, y), fu
    /// (x, y).
    pub fn fields(&self) -> [&[f64]; 9] {
        [
            &self.sol,
            &self.mw,
            &self.hf,
            &self.sv[0],
            &self.sv[1],
            &self.wu[0],
            &self.wu[1],
            &self.fu[0],
            &self.fu[1],
        ]
    }
    /// Set cell `i` from primitive values φ, h_m, h_f, v, u, u_f.
    #[allow(clippy::too_many_arguments)]
    pub fn set(
        &mut self,
        i: usize,
        phi: f64,
        h_m: f64,
        h_f: f64,
        v: [f64; 2],
        u: [f64; 2],
        u_f: [f64; 2],
    ) {
        self.sol[i] = phi * h_m;
        self.mw[i] = h_m - phi * h_m;
        self.hf[i] = h_f;
        for k in 0..2 {
            self.sv[k][i] = self.sol[i] * v[k];
            self.wu[k][i] = self.mw[i] * u[k];
            self.fu[k][i] = h_f * u_f[k];
        }
    }
    /// Mixture thickness h_m of cell `i`.
    #[inline]
    pub fn h_m(&self, i: usize) -> f64 {
        self.sol[i] + self.mw[i]
    }
    /// Solid volume fraction φ of cell `i` (0 where there is no mixture).
    #[inline]
    pub fn phi(&self, i: usize) -> f64 {
        let h = self.h_m(i);
        if h > 0.0 {
            self.sol[i] / h
        } else {
            0.0
        }
    }
}

/// Why the solver could not be built.
#[derive(Debug, thiserror::Error)]
pub enum TwoPhaseError {
    /// A field does not have one value per cell (or per boundary tag).
    #[error("{what} has {got} values, the mesh {mesh} needs {expected}")]
    Length {
        /// field name
        what: &'static str,
        /// values given
        got: usize,
        /// values needed
        expected: usize,
        /// mesh source name
        mesh: String,
    },
    /// The initial state is not valid for the member (or not physical).
    #[error("cell {cell}: {what} (member {member})")]
    State {
        /// cell index
        cell: usize,
        /// description
        what: String,
        /// member name
        member: &'static str,
    },
}

/// Why a step failed.
#[derive(Debug, thiserror::Error)]
pub enum TwoPhaseStepError {
    /// Negative thickness or non-finite value that halving the dt did not cure.
    #[error("cell {cell} at ({x:.3}, {y:.3}): {what} at t = {time} s, step {step}")]
    Invalid {
        /// cell
        cell: usize,
        /// world x
        x: f64,
        /// world y
        y: f64,
        /// description
        what: String,
        /// time
        time: f64,
        /// step
        step: u64,
    },
}

/// The named phases of one step, timed separately.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// primitive variables and closures of the start-of-step state
    Primitives,
    /// interior edge fluxes
    EdgeFluxes,
    /// boundary edge fluxes
    Boundaries,
    /// limiter of the relative (exchange) flux
    ExchangeLimit,
    /// cell gather, explicit and implicit sources, positivity check, dry-layer cleanup and
    /// the shear number of the new state (one parallel pass)
    Sources,
    /// booking of clipped round-off volumes; replay of a rejected attempt
    Positivity,
}

/// All phases in pipeline order.
pub const PHASES: [Phase; 6] = [
    Phase::Primitives,
    Phase::EdgeFluxes,
    Phase::Boundaries,
    Phase::ExchangeLimit,
    Phase::Sources,
    Phase::Positivity,
];

impl Phase {
    /// Name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Primitives => "primitives",
            Phase::EdgeFluxes => "edge fluxes",
            Phase::Boundaries => "boundaries",
            Phase::ExchangeLimit => "exchange limit",
            Phase::Sources => "sources",
            Phase::Positivity => "positivity",
        }
    }
}

impl From<Phase> for usize {
    fn from(p: Phase) -> usize {
        p as usize
    }
}

/// Primitive values of a cell at the start of a step, with the cell's static bed fields
/// beside them (copied by the primitives pass) so that the edge pass reads one record per
/// side. Twelve f64 on a 32-byte boundary: the lane kernels read four cells' records as
/// three 4 × 4 transposes ([`Prim::rows`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Prim {
    hm: f64,
    phi: f64,
    hf: f64,
    v: [f64; 2],
    u: [f64; 2],
    uf: [f64; 2],
    /// b ([`TwoPhaseStatics::bed`])
    bed: f64,
    /// b̃ = x tanθ ([`TwoPhaseSolver::tilt`])
    tilt: f64,
    /// tan δ ([`TwoPhaseStatics::tan_delta`])
    tan_delta: f64,
}

impl Prim {
    /// The record as three rows of four values (fields in declaration order).
    #[inline(always)]
    fn rows(&self) -> &[[f64; 4]; 3] {
        // SAFETY: `repr(C)`, twelve f64 without padding between them
        unsafe { &*(self as *const Prim as *const [[f64; 4]; 3]) }
    }

    /// [`Self::rows`], writable.
    #[inline(always)]
    fn rows_mut(&mut self) -> &mut [[f64; 4]; 3] {
        // SAFETY: as in [`Self::rows`]
        unsafe { &mut *(self as *mut Prim as *mut [[f64; 4]; 3]) }
    }

    /// No material at all in the cell (every layer exactly empty).
    #[inline]
    fn is_empty(&self) -> bool {
        self.hm == 0.0 && self.hf == 0.0
    }
}

/// Occupancy bit of a cell: some material in it ([`Prim::is_empty`] is false).
const OCC_MATERIAL: u8 = 1;
/// Occupancy bit of a cell: mixture in it (h_m > 0).
const OCC_MIXTURE: u8 = 2;

/// Occupancy bits of a cell's primitives.
#[inline]
fn occupancy(p: &Prim) -> u8 {
    (!p.is_empty() as u8) * OCC_MATERIAL | ((p.hm != 0.0) as u8) * OCC_MIXTURE
}

/// Static connectivity of one cell for the gathers (built once from the mesh).
#[derive(Debug, Clone, Copy, Default)]
struct CellLink {
    /// the three edges
    edges: [u32; 3],
    /// the cell across each edge (the cell itself at a boundary edge)
    nb: [u32; 3],
    /// bit k: the cell is `edge_cells[edges[k]][0]` (the normal points out of it)
    first: u8,
    /// bit k: edge k is a boundary edge
    boundary: u8,
    /// signed length of edge k for "into the cell": −l if the cell is first, else +l
    s: [f64; 3],
    /// unit normal of edge k (from the first cell of the edge to the second)
    n: [[f64; 2]; 3],
}

impl CellLink {
    fn of(m: &Mesh, c: usize) -> Self {
        let mut l = CellLink::default();
        for (k, &e) in m.cell_edges[c].iter().enumerate() {
            let e = e as usize;
            l.edges[k] = e as u32;
            l.nb[k] = m.neighbour(c, e).unwrap_or(c) as u32;
            if m.edge_cells[e][0] as usize == c {
                l.first |= 1 << k;
            }
            if e >= m.n_interior {
                l.boundary |= 1 << k;
            }
            let len = m.edge_length[e];
            l.s[k] = if l.is_first(k) { -len } else { len };
            l.n[k] = m.edge_normal[e];
        }
        l
    }
    /// Whether the cell is the first cell of its edge `k`.
    #[inline(always)]
    fn is_first(&self, k: usize) -> bool {
        self.first & (1 << k) != 0
    }
}

/// The per-cell connectivity of [`CellLink`] slot by slot (slot k of every cell contiguous),
/// for the lane cell update and the exchange limiter: one vector load per value and group of
/// cells. The side of an edge is the sign of `s` (every edge has a positive length: the mesh
/// rejects degenerate triangles); a boundary edge is one with the cell itself across it
/// (`nb`); the edge normal is read from the edge record ([`EdgeRec::n`]). Fewer streams: the
/// cell update of a mesh beyond the cache reads 72 bytes per cell less than with the normals
/// and boundary flags slot by slot here.
#[derive(Debug, Clone, Default)]
struct LaneLinks {
    /// [`CellLink::edges`]
    edge: [Vec<u32>; 3],
    /// [`CellLink::nb`]
    nb: [Vec<u32>; 3],
    /// [`CellLink::s`]
    s: [Vec<f64>; 3],
}

impl LaneLinks {
    fn of(m: &Mesh) -> Self {
        let mut l = LaneLinks::default();
        for c in 0..m.n_cells() {
            let cl = CellLink::of(m, c);
            for k in 0..3 {
                l.edge[k].push(cl.edges[k]);
                l.nb[k].push(cl.nb[k]);
                l.s[k].push(cl.s[k]);
            }
        }
        l
    }
}

/// The parts of an edge flux as the scalar flux functions build them: the pressures of the
/// edge and the correction each side adds to them. Stored as an [`EdgeRec`].
#[derive(Debug, Clone, Copy, Default)]
struct EdgeParts {
    /// [`EdgeRec::rel`]
    rel: f64,
    /// [`EdgeRec::q`]
    q: [f64; 9],
    /// column pressure g'H*²/2 and side corrections
    p_col: f64,
    corr_col: [f64; 2],
    /// reduced solid pressure r'g'φh_m*²/2 and side corrections
    p_sol: f64,
    corr_sol: [f64; 2],
    /// the fastest wave of the edge (the time-step rate; not stored in the record)
    speed: f64,
    /// [`EdgeRec::n`]
    n: [f64; 2],
}

/// Per-edge record (each flux computed once). Scalars along the edge normal; momentum
/// fluxes in world axes; the edge normal itself (which the cell update reads from here rather
/// than from a per-cell copy). Sixteen f64 on one 128-byte boundary (two cache lines), so
/// that the lane kernels move four records as four 4 × 4 transposes ([`EdgeRec::rows`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
struct EdgeRec {
    /// the fluxes of the nine conserved values, in the order of the state (and of the
    /// gather, which adds them as one vector): solid volume, pore-fluid volume carried with
    /// the solid velocity, top-fluid volume, then the advective momentum fluxes of the solid,
    /// the pore fluid and the top fluid (x, y each)
    q: [f64; 9],
    /// relative pore-fluid flux R (to the top layer), before limiting
    rel: f64,
    /// column pressure g'H*²/2 plus the correction of side 0 (first cell) and side 1
    p_col_side: [f64; 2],
    /// reduced solid pressure r'g'φh_m*²/2 plus the correction of side 0 and side 1
    p_sol_side: [f64; 2],
    /// the unit normal of the edge (`Mesh::edge_normal`, from its first cell to its second),
    /// also in an empty record
    n: [f64; 2],
}

impl From<EdgeParts> for EdgeRec {
    #[inline(always)]
    fn from(p: EdgeParts) -> EdgeRec {
        EdgeRec {
            q: p.q,
            rel: p.rel,
            p_col_side: [p.p_col + p.corr_col[0], p.p_col + p.corr_col[1]],
            p_sol_side: [p.p_sol + p.corr_sol[0], p.p_sol + p.corr_sol[1]],
            n: p.n,
        }
    }
}

/// Index of the top-fluid volume flux in [`EdgeRec::q`].
const FLUX_HF: usize = 2;

impl EdgeRec {
    /// The record of an edge with no material on either side: every flux +0.
    #[inline(always)]
    fn empty(n: [f64; 2]) -> EdgeRec {
        EdgeRec {
            n,
            ..EdgeRec::default()
        }
    }

    /// The record as four rows of four values (fields in declaration order).
    #[inline(always)]
    fn rows(&self) -> &[[f64; 4]; 4] {
        // SAFETY: `repr(C)`, sixteen f64 without padding between them
        unsafe { &*(self as *const EdgeRec as *const [[f64; 4]; 4]) }
    }

    /// [`Self::rows`], writable.
    #[inline(always)]
    fn rows_mut(&mut self) -> &mut [[f64; 4]; 4] {
        // SAFETY: as in [`Self::rows`]
        unsafe { &mut *(self as *mut EdgeRec as *mut [[f64; 4]; 4]) }
    }

    /// The two values [`TwoPhaseSolver::exchange_limiter`] reads: the top-fluid volume flux
    /// and the relative flux R.
    #[inline(always)]
    fn limiter_operands(&self) -> [f64; 2] {
        [self.q[FLUX_HF], self.rel]
    }
}

/// Cell diagnostics of the last step.
#[derive(Debug, Clone, Copy, Default)]
struct CellDiag {
    p_e_b: f64,
    p_e_mean: f64,
    p_s_b: f64,
    tan_delta_eff: f64,
    v_f: f64,
    dilatancy: f64,
    /// h_m Φ as applied by the implicit dilatancy step (pore volume change / dt, m/s)
    hm_phi: f64,
    limited: bool,
}

/// The per-cell diagnostics of a step field by field: the values of [`CellDiag`] other than
/// p_e|b ([`TwoPhaseSolver::pe_bed`]), p̄_e (= 2/3 p_e|b) and the limited flag (a bit of
/// [`TwoPhaseSolver::finish_flag`]).
#[derive(Debug, Clone, Default)]
struct DiagFields {
    p_s_b: Vec<f64>,
    tan_delta_eff: Vec<f64>,
    v_f: Vec<f64>,
    dilatancy: Vec<f64>,
    hm_phi: Vec<f64>,
}

impl DiagFields {
    fn zeros(n: usize) -> Self {
        let z = || vec![0.0; n];
        DiagFields {
            p_s_b: z(),
            tan_delta_eff: z(),
            v_f: z(),
            dilatancy: z(),
            hm_phi: z(),
        }
    }

    /// The stored values of `d`, in field order.
    #[inline(always)]
    fn values(d: &CellDiag) -> [f64; 5] {
        [d.p_s_b, d.tan_delta_eff, d.v_f, d.dilatancy, d.hm_phi]
    }
}

/// Effective physics switches derived from the member and the parameters.
#[derive(Debug, Clone, Copy)]
struct Physics {
    g_n: f64,
    g_t: f64,
    /// tanθ of the reference plane (b̃ = x tanθ, (4.40))
    tan_theta: f64,
    rho_s: f64,
    rho_f: f64,
    /// ρ_f/ρ_s
    rho_ratio: f64,
    /// 1 − ρ_f/ρ_s
    reduced: f64,
    has_fluid: bool,
    infinite_drag: bool,
    infinite_ki: bool,
    drag: bool,
    dilatancy: Dilatancy,
    coulomb: bool,
    viscous: bool,
    /// take the single-layer edge/cell paths and the empty-neighbourhood shortcuts (bitwise
    /// the results of the general path; off only in the test that checks exactly that)
    fast_paths: bool,
}

/// The two-phase two-layer solver. Owns its work arrays (no allocation inside a step).
pub struct TwoPhaseSolver<'m> {
    mesh: &'m Mesh,
    /// static fields
    pub statics: TwoPhaseStatics,
    /// physical parameters (as given; the member's limits are applied internally)
    pub params: TwoPhaseParams,
    /// numerical options
    pub opts: TwoPhaseOptions,
    /// the state
    pub state: TwoPhaseState,
    /// simulated time (s)
    pub time: f64,
    /// steps taken
    pub steps: u64,
    /// time per phase
    pub timers: PhaseTimers,
    /// step attempts rejected and retried with half the dt
    pub rejected_steps: u64,
    /// volume removed by clipping round-off negative thicknesses (m³)
    pub clipped_volume: f64,
    /// number of steps in which each cell had its exchange limited (h_f → 0)
    pub exchange_limit_count: Vec<u32>,
    /// treatment of the loss of hyperbolicity (default: detect only)
    pub shear_treatment: ShearTreatment,
    /// number of steps at the end of which each cell had F > 1 (Kelvin–Helmholtz)
    pub hyperbolicity_lost_count: Vec<u32>,
    /// number of steps in which the interface friction of
    /// [`ShearTreatment::InterfaceFriction`] acted in each cell
    pub shear_limit_count: Vec<u32>,
    /// F of [`ShearTreatment`] per cell at the end of the last step (before any intervention)
    shear_number: Vec<f64>,
    /// 1 where the interface friction acted in the last step
    shear_acted: Vec<bool>,
    phys: Physics,
    prim: Vec<Prim>,
    edge: Vec<EdgeRec>,
    /// per edge: the top-fluid volume flux and the relative flux of its record
    /// ([`EdgeRec::q`]`[FLUX_HF]`, [`EdgeRec::rel`]), the compact operands of
    /// [`Self::exchange_limiter`]
    edge_lim: Vec<[f64; 2]>,
    alpha: Vec<f64>,
    /// the last step's diagnostics ([`CellDiag`] without p_e|b, p̄_e and the limited flag)
    diag: DiagFields,
    /// `diag` of the attempt in progress
    new_diag: DiagFields,
    /// p_e|b of the last step per cell ([`CellDiag::p_e_b`]; p̄_e = 2/3 p_e|b): the (4.14) force
    /// of the next step's cell update and h_m p̄_e of its primitives pass
    pe_bed: Vec<f64>,
    /// `pe_bed` of the attempt in progress (swapped with it as `new_diag` with `diag`)
    new_pe_bed: Vec<f64>,
    /// F of the attempt in progress (becomes `shear_number` when the step is accepted)
    new_shear: Vec<f64>,
    /// per cell: [`FINISH_CLIPPED`] / [`FINISH_BAD`] / [`FINISH_LIMITED`] of the attempt in
    /// progress
    finish_flag: Vec<u8>,
    /// per cell: the values (sol, mw, h_f) before clipping, written where the flag is set
    unclipped: Vec<[f64; 3]>,
    q0: TwoPhaseState,
    grad_b: Vec<[f64; 2]>,
    /// b̃ = x tanθ per cell (mesh-local x)
    tilt: Vec<f64>,
    /// static per-edge smaller area of the cells of the edge (the time-step rate)
    edge_min_area: Vec<f64>,
    /// static per-cell connectivity of the gathers
    links: Vec<CellLink>,
    /// `links` slot by slot, for the lane cell update
    lane_links: LaneLinks,
    /// static per-cell 1/|T|
    inv_area: Vec<f64>,
    /// static per-cell cells across the three edges (`links[c].nb`, compact for the
    /// neighbourhood-occupancy pass)
    neighbours: Vec<[u32; 3]>,
    /// static per-edge distance of the granular-rest test ([`EdgeFriction::dist`])
    edge_dist: Vec<f64>,
    /// occupancy bits ([`OCC_MATERIAL`], [`OCC_MIXTURE`]) of each cell at the start of the step
    occ: Vec<u8>,
    /// occupancy bits of each cell or any of its neighbours
    near: Vec<u8>,
    /// h_m p̄_e per cell at the start of the step (p̄_e of the last step's diagnostics), the
    /// compact operand of the cell update's Green–Gauss gradient of h_m p̄_e
    pe_hm: Vec<f64>,
    /// run the AVX2 copies of the kernels ([`crate::solver::detect_avx2`])
    avx2: bool,
    /// run the AVX-512 copies of the lane kernels: the same AVX2 source compiled with
    /// AVX-512F/VL enabled (32 vector registers, mask registers), bitwise the same results
    /// ([`crate::solver::detect_avx512`]; only where `avx2` is set)
    avx512: bool,
    /// Software prefetching in the primitives, edge and cell passes (the lines of the groups
    /// a few ahead, for reading and for writing), and the edge records of the eight-lane edge
    /// pass written with non-temporal stores (no read for ownership). Set at construction
    /// where the solver's arrays ([`TWO_PHASE_BYTES_PER_CELL`] per cell) exceed half the
    /// last-level cache ([`crate::solver::last_level_cache_bytes`]): there the passes read
    /// and write more streams than the hardware prefetchers follow, and the records are read
    /// back from memory either way; in cache it costs 3–5 ns per cell (docs/performance.md
    /// §7). Results are bitwise the same either way.
    pub prefetch: bool,
}

/// The bytes of the two-phase solver's arrays per cell: the resident-set growth of a
/// 200k-cell three-velocity solver after its first step (786 B on a Zen 5 with glibc; 869 B
/// measured the same way before the edge normals moved from per-cell copies into the edge
/// records).
pub const TWO_PHASE_BYTES_PER_CELL: usize = 786;

impl<'m> TwoPhaseSolver<'m> {
    /// Compose a solver. The member's limits are applied to the state (e.g. the shallow-water
    /// member merges a pure-fluid mixture layer into the top layer); states that the member
    /// cannot represent are rejected with the offending cell.
    pub fn new(
        mesh: &'m Mesh,
        statics: TwoPhaseStatics,
        params: TwoPhaseParams,
        opts: TwoPhaseOptions,
        mut state: TwoPhaseState,
    ) -> Result<Self, TwoPhaseError> {
        let n = mesh.n_cells();
        let check = |what: &'static str, got: usize, expected: usize| {
            if got != expected {
                Err(TwoPhaseError::Length {
                    what,
                    got,
                    expected,
                    mesh: mesh.source_name.clone(),
                })
            } else {
                Ok(())
            }
        };
        check("state", state.len(), n)?;
        check("bed", statics.bed.len(), n)?;
        check("tan_delta", statics.tan_delta.len(), n)?;
        check("permeability_factor", statics.permeability_factor.len(), n)?;
        check("manning", statics.manning.len(), n)?;
        check(
            "boundary conditions",
            statics.boundaries.len(),
            mesh.boundary_tags.len(),
        )?;
        // the kernels index per-cell arrays through the connectivity without bounds checks
        assert!(
            mesh.edge_cells.len() == mesh.n_edges()
                && mesh.cell_edges.len() == n
                && mesh.cell_area.len() == n
                && mesh.edge_cells[..mesh.n_interior]
                    .iter()
                    .all(|c| (c[0] as usize) < n && (c[1] as usize) < n)
                && mesh.edge_cells[mesh.n_interior..]
                    .iter()
                    .all(|c| (c[0] as usize) < n)
                && mesh
                    .cell_edges
                    .iter()
                    .all(|es| es.iter().all(|&e| (e as usize) < mesh.n_edges())),
            "mesh {}: inconsistent connectivity",
            mesh.source_name
        );
        let member = params.member;
        let bad = |cell: usize, what: String| TwoPhaseError::State {
            cell,
            what,
            member: member.name(),
        };
        for i in 0..n {
            let vals = [state.sol[i], state.mw[i], state.hf[i]];
            if vals.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(bad(i, format!("negative or non-finite volumes {vals:?}")));
            }
        }
        let c = &params.closures;
        match member {
            Member::ShallowWater => {
                for i in 0..n {
                    if state.sol[i] != 0.0 {
                        return Err(bad(i, "solid present (the member needs φ ≡ 0)".into()));
                    }
                    state.hf[i] += state.mw[i];
                    state.mw[i] = 0.0;
                    for k in 0..2 {
                        state.fu[k][i] += state.wu[k][i];
                        state.wu[k][i] = 0.0;
                    }
                }
            }
            Member::TwoLayer => {
                for i in 0..n {
                    if state.mw[i] != 0.0 {
                        return Err(bad(i, "pore fluid present (the member needs φ ≡ 1)".into()));
                    }
                }
            }
            Member::DryGranular => {
                for i in 0..n {
                    if state.hf[i] != 0.0 {
                        return Err(bad(i, "top fluid present (the member has ρ_f = 0)".into()));
                    }
                }
            }
            _ => {}
        }
        let theta = params.slope_angle;
        let rho_f = if member == Member::DryGranular {
            0.0
        } else {
            c.rho_f
        };
        let phys = Physics {
            g_n: params.g * theta.cos(),
            g_t: params.g * theta.sin(),
            tan_theta: theta.tan(),
            rho_s: c.rho_s,
            rho_f,
            rho_ratio: rho_f / c.rho_s,
            reduced: 1.0 - rho_f / c.rho_s,
            has_fluid: rho_f > 0.0,
            infinite_drag: member == Member::SubmarineAvalanche,
            infinite_ki: member == Member::TwoVelocity,
            drag: matches!(member, Member::ThreeVelocity | Member::TwoVelocity),
            dilatancy: match member {
                Member::ThreeVelocity | Member::TwoVelocity | Member::DryGranular => {
                    params.dilatancy
                }
                _ => Dilatancy::Off,
            },
            coulomb: params.coulomb && member != Member::ShallowWater,
            viscous: params.viscous_friction && rho_f > 0.0,
            fast_paths: true,
        };
        // Green–Gauss bed gradient (for the p_e|b ∇b term of (4.14))
        let grad_b = (0..n)
            .map(|cc| {
                let mut g = [0.0; 2];
                for &e in &mesh.cell_edges[cc] {
                    let e = e as usize;
                    let nb = mesh.neighbour(cc, e).unwrap_or(cc);
                    let s = mesh.normal_sign(cc, e)
                        * mesh.edge_length[e]
                        * 0.5
                        * (statics.bed[cc] + statics.bed[nb]);
                    g[0] += s * mesh.edge_normal[e][0];
                    g[1] += s * mesh.edge_normal[e][1];
                }
                [g[0] / mesh.cell_area[cc], g[1] / mesh.cell_area[cc]]
            })
            .collect();
        Ok(Self {
            mesh,
            statics,
            params,
            opts,
            q0: state.clone(),
            state,
            time: 0.0,
            steps: 0,
            timers: PhaseTimers::default(),
            rejected_steps: 0,
            clipped_volume: 0.0,
            exchange_limit_count: vec![0; n],
            shear_treatment: ShearTreatment::Detect,
            hyperbolicity_lost_count: vec![0; n],
            shear_limit_count: vec![0; n],
            shear_number: vec![0.0; n],
            shear_acted: vec![false; n],
            phys,
            prim: vec![Prim::default(); n],
            edge: vec![EdgeRec::default(); mesh.n_edges()],
            edge_lim: vec![[0.0; 2]; mesh.n_edges()],
            alpha: vec![1.0; n],
            diag: DiagFields::zeros(n),
            new_diag: DiagFields::zeros(n),
            pe_bed: vec![0.0; n],
            new_pe_bed: vec![0.0; n],
            new_shear: vec![0.0; n],
            finish_flag: vec![0; n],
            unclipped: vec![[0.0; 3]; n],
            grad_b,
            tilt: (0..n)
                .map(|c| phys.tan_theta * mesh.cell_centroid[c][0])
                .collect(),
            edge_min_area: (0..mesh.n_edges())
                .map(|e| {
                    let [a, b] = mesh.edge_cells[e];
                    let area_a = mesh.cell_area[a as usize];
                    if e < mesh.n_interior {
                        area_a.min(mesh.cell_area[b as usize])
                    } else {
                        area_a
                    }
                })
                .collect(),
            links: (0..n).map(|c| CellLink::of(mesh, c)).collect(),
            lane_links: LaneLinks::of(mesh),
            neighbours: (0..n).map(|c| CellLink::of(mesh, c).nb).collect(),
            inv_area: mesh.cell_area.iter().map(|&a| 1.0 / a).collect(),
            edge_dist: (0..mesh.n_edges())
                .map(|e| {
                    let a = mesh.edge_cells[e][0] as usize;
                    let ca = mesh.cell_centroid[a];
                    if e < mesh.n_interior {
                        let cb = mesh.cell_centroid[mesh.edge_cells[e][1] as usize];
                        (ca[0] - cb[0]).hypot(ca[1] - cb[1])
                    } else {
                        let mid = mesh.edge_midpoint[e];
                        2.0 * (ca[0] - mid[0]).hypot(ca[1] - mid[1])
                    }
                })
                .collect(),
            occ: vec![0; n],
            near: vec![0; n],
            pe_hm: vec![0.0; n],
            avx2: detect_avx2(),
            avx512: detect_avx2() && detect_avx512(),
            prefetch: n * TWO_PHASE_BYTES_PER_CELL > crate::solver::last_level_cache_bytes() / 2,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &'m Mesh {
        self.mesh
    }

    /// The member solved.
    pub fn member(&self) -> Member {
        self.params.member
    }

    /// Total solid volume Σ φ h_m |T| (m³).
    pub fn solid_volume(&self) -> f64 {
        dot_area(&self.state.sol, &self.mesh.cell_area)
    }

    /// Total fluid volume Σ ((1−φ) h_m + h_f) |T| (m³) (pore volume for the dry member).
    pub fn fluid_volume(&self) -> f64 {
        dot_area(&self.state.mw, &self.mesh.cell_area)
            + dot_area(&self.state.hf, &self.mesh.cell_area)
    }

    /// Solid mass ρ_s × solid volume (kg).
    pub fn solid_mass(&self) -> f64 {
        self.phys.rho_s * self.solid_volume()
    }

    /// Fluid mass ρ_f × fluid volume (kg); 0 for the dry member.
    pub fn fluid_mass(&self) -> f64 {
        self.phys.rho_f * self.fluid_volume()
    }

    /// Total momentum (4.17) Σ (ρ_s φh_m v + ρ_f (1−φ)h_m u + ρ_f h_f u_f) |T| (kg m/s).
    pub fn momentum(&self) -> [f64; 2] {
        let a = &self.mesh.cell_area;
        let st = &self.state;
        let mut p = [0.0; 2];
        for k in 0..2 {
            p[k] = self.phys.rho_s * dot_area(&st.sv[k], a)
                + self.phys.rho_f * (dot_area(&st.wu[k], a) + dot_area(&st.fu[k], a));
        }
        p
    }

    /// Domain-integrated energy of (4.41) without the e_c^eq term (J): kinetic energy of the
    /// three phases plus the potential energy g cosθ[(ρ_sφh_m + ρ_f((1−φ)h_m + h_f))(b + b̃) +
    /// (ρ_s−ρ_f)φh_m²/2 + ρ_f(h_m+h_f)²/2], b̃ = x tanθ (4.40).
    pub fn energy(&self) -> f64 {
        let m = self.mesh;
        let ph = &self.phys;
        let st = &self.state;
        let tan_t = self.params.slope_angle.tan();
        (0..m.n_cells())
            .map(|i| {
                let (sol, mw, hf) = (st.sol[i], st.mw[i], st.hf[i]);
                let ke = |q: &[Vec<f64>; 2], h: f64| {
                    if h > 0.0 {
                        0.5 * (q[0][i] * q[0][i] + q[1][i] * q[1][i]) / h
                    } else {
                        0.0
                    }
                };
                let kin = ph.rho_s * ke(&st.sv, sol) + ph.rho_f * (ke(&st.wu, mw) + ke(&st.fu, hf));
                let hm = sol + mw;
                let x = m.cell_centroid[i][0] + m.origin[0];
                let btot = self.statics.bed[i] + x * tan_t;
                let pot = ph.g_n
                    * ((ph.rho_s * sol + ph.rho_f * (mw + hf)) * btot
                        + 0.5 * (ph.rho_s - ph.rho_f) * sol * hm
                        + 0.5 * ph.rho_f * (hm + hf) * (hm + hf));
                (kin + pot) * m.cell_area[i]
            })
            .sum()
    }

    /// Mixture thickness h_m per cell (m).
    pub fn h_m(&self) -> Vec<f64> {
        (0..self.state.len()).map(|i| self.state.h_m(i)).collect()
    }
    /// Top-fluid thickness h_f per cell (m).
    pub fn h_f(&self) -> Vec<f64> {
        self.state.hf.clone()
    }
    /// Solid volume fraction φ per cell (0 where no mixture).
    pub fn phi(&self) -> Vec<f64> {
        (0..self.state.len()).map(|i| self.state.phi(i)).collect()
    }
    /// Velocities (v, u, u_f) per cell (m/s), zero in dry layers (u := v without pore fluid,
    /// v := u without solid).
    pub fn velocities(&self) -> Vec<[[f64; 2]; 3]> {
        (0..self.state.len())
            .map(|i| {
                let p = primitive(&self.state, i, self.opts.dry_depth);
                [p.v, p.u, p.uf]
            })
            .collect()
    }
    /// The diagnostics of cell `c` of the last step.
    fn diag_of(&self, c: usize) -> CellDiag {
        let (d, p_e_b) = (&self.diag, self.pe_bed[c]);
        CellDiag {
            p_e_b,
            p_e_mean: 2.0 / 3.0 * p_e_b,
            p_s_b: d.p_s_b[c],
            tan_delta_eff: d.tan_delta_eff[c],
            v_f: d.v_f[c],
            dilatancy: d.dilatancy[c],
            hm_phi: d.hm_phi[c],
            limited: self.finish_flag[c] & FINISH_LIMITED != 0,
        }
    }

    /// Basal excess pore pressure (p_fm^e)|b of the last step (Pa).
    pub fn p_e_b(&self) -> Vec<f64> {
        self.pe_bed.clone()
    }
    /// Basal solid pressure p_s|b of the last step (Pa).
    pub fn p_s_b(&self) -> Vec<f64> {
        self.diag.p_s_b.clone()
    }
    /// tan δ_eff (4.50) of the last step.
    pub fn tan_delta_eff(&self) -> Vec<f64> {
        self.diag.tan_delta_eff.clone()
    }
    /// Fluid exchange V_f (4.9) of the last step (m/s; > 0: from the mixture to the top layer).
    pub fn v_f(&self) -> Vec<f64> {
        self.diag.v_f.clone()
    }
    /// Dilatancy rate Φ of the last step (s⁻¹).
    pub fn dilatancy_rate(&self) -> Vec<f64> {
        self.diag.dilatancy.clone()
    }
    /// Domain integral of the right-hand side R of the energy balance (4.41), written without
    /// e_c^eq (the energy of [`Self::energy`]; (4.41) minus (C 7)), from the current state and
    /// the closures of the last step (W):
    ///
    /// R = ½(ρ_s−ρ_f)φ g cosθ h_m² Φ + R_e − β h_m |u−v|² − |v| (tan δ_eff)₊ (p_s|b)₊
    ///     − k_i |u_f−u|² − k_b |u|² − K₁η_f γ̇ |v|,
    /// R_e = h_m p̄_e ∇·((1−φ)(u−v)) − (1−φ) p_e|b (u−v)·∇b  (4.42),
    ///
    /// with h_mΦ as applied by the implicit dilatancy step, the divergence by Green–Gauss with
    /// edge averages (walls: zero normal relative velocity). Returned per term, in the order
    /// [dilatancy, R_e, drag, Coulomb, k_i, k_b, viscous]; the sum is R.
    pub fn energy_rate_terms(&self) -> [f64; 7] {
        let m = self.mesh;
        let ph = &self.phys;
        let cl = &self.params.closures;
        let dry = self.opts.dry_depth;
        let n = m.n_cells();
        let prim: Vec<Prim> = (0..n).map(|i| primitive(&self.state, i, dry)).collect();
        let rel = |p: &Prim| -> [f64; 2] {
            let w = 1.0 - p.phi;
            [w * (p.u[0] - p.v[0]), w * (p.u[1] - p.v[1])]
        };
        let mut r = [0.0; 7];
        for c in 0..n {
            let p = &prim[c];
            let d = self.diag_of(c);
            let a = m.cell_area[c];
            if p.hm <= dry {
                continue;
            }
            let sq = |w: [f64; 2]| w[0] * w[0] + w[1] * w[1];
            let speed = sq(p.v).sqrt();
            r[0] += 0.5 * ph.reduced * ph.rho_s * p.phi * ph.g_n * p.hm * d.hm_phi * a;
            let rc = rel(p);
            if ph.has_fluid && (rc[0] != 0.0 || rc[1] != 0.0 || d.p_e_b != 0.0) {
                let mut div = 0.0;
                for &e in &m.cell_edges[c] {
                    let e = e as usize;
                    let nrm = m.edge_normal[e];
                    let re = match m.neighbour(c, e) {
                        Some(nb) => {
                            let rn = rel(&prim[nb]);
                            [0.5 * (rc[0] + rn[0]), 0.5 * (rc[1] + rn[1])]
                        }
                        None => [0.0, 0.0],
                    };
                    div +=
                        m.normal_sign(c, e) * m.edge_length[e] * (re[0] * nrm[0] + re[1] * nrm[1]);
                }
                div /= a;
                let gb = self.grad_b[c];
                r[1] += (p.hm * d.p_e_mean * div - d.p_e_b * (rc[0] * gb[0] + rc[1] * gb[1])) * a;
            }
            let sol = self.state.sol[c];
            let mw = self.state.mw[c];
            if ph.drag && ph.has_fluid && mw > 1e-12 * p.hm && sol > 1e-12 * p.hm {
                let kappa = self.statics.permeability_factor[c] * cl.permeability(p.phi);
                let beta = (1.0 - p.phi) * (1.0 - p.phi) * cl.eta_f / kappa;
                let du = [p.u[0] - p.v[0], p.u[1] - p.v[1]];
                r[2] -= beta * p.hm * sq(du) * a;
            }
            if ph.coulomb && sol > 0.0 {
                r[3] -= speed * d.tan_delta_eff.max(0.0) * d.p_s_b.max(0.0) * a;
            }
            if ph.has_fluid {
                let slip = [p.uf[0] - p.u[0], p.uf[1] - p.u[1]];
                if p.hf > dry {
                    let ki = self.params.k_i.coefficient(ph.rho_f, sq(slip).sqrt());
                    r[4] -= ki * sq(slip) * a;
                }
                let kb = self.params.k_b.coefficient(ph.rho_f, sq(p.u).sqrt());
                r[5] -= kb * sq(p.u) * a;
            }
            if ph.viscous && sol > 0.0 {
                r[6] -= cl.k1 * cl.eta_f * cl.shear_rate(speed, p.hm) * speed * a;
            }
        }
        r
    }

    /// Sum of [`Self::energy_rate_terms`]: R of (4.41) integrated over the domain (W).
    pub fn energy_rate(&self) -> f64 {
        self.energy_rate_terms().iter().sum()
    }

    /// 1 where the exchange was limited in the last step because the top layer ran dry, else 0.
    pub fn exchange_limited(&self) -> Vec<f64> {
        self.finish_flag
            .iter()
            .map(|&f| (f & FINISH_LIMITED != 0) as u8 as f64)
            .collect()
    }

    /// F = |U_m − u_f|²/(g'(1−r)(h_m+h_f)) per cell at the end of the last step, before any
    /// intervention (see [`ShearTreatment`]); 0 where a layer is absent (∞ at r = 1 with shear).
    pub fn shear_number(&self) -> Vec<f64> {
        self.shear_number.clone()
    }

    /// 1 where the two-layer system was not hyperbolic (F > 1, Kelvin–Helmholtz) at the end of
    /// the last step, else 0.
    pub fn hyperbolicity_lost(&self) -> Vec<f64> {
        self.shear_number
            .iter()
            .map(|&f| (f > 1.0) as u8 as f64)
            .collect()
    }

    /// 1 where the interface friction of [`ShearTreatment::InterfaceFriction`] acted in the last
    /// step, else 0.
    pub fn shear_limited(&self) -> Vec<f64> {
        self.shear_acted.iter().map(|&a| a as u8 as f64).collect()
    }

    /// The shear criterion of [`ShearTreatment`] on the new state, and the interface friction
    /// where it is selected and F > 1 (momentum conserving: ρ_m h_m ΔU_m + ρ_f h_f Δu_f = 0).
    fn shear_pass(&mut self) {
        let ph = self.phys;
        let dry = self.opts.dry_depth;
        let fix = self.shear_treatment == ShearTreatment::InterfaceFriction;
        self.shear_acted.iter_mut().for_each(|a| *a = false);
        // F per cell was computed by the cell update of the accepted attempt (`new_shear`);
        // the few cells with F > 1 serially
        std::mem::swap(&mut self.shear_number, &mut self.new_shear);
        if !ph.has_fluid {
            return;
        }
        for i in 0..self.state.len() {
            if !(self.shear_number[i] > 1.0) {
                continue;
            }
            self.hyperbolicity_lost_count[i] += 1;
            if !fix {
                continue;
            }
            let st = &mut self.state;
            let (f, p, um, m1) = shear_state(st, i, &ph, dry);
            let (sol, mw, hf) = (st.sol[i], st.mw[i], st.hf[i]);
            let m2 = ph.rho_f * hf;
            let scale = if f.is_finite() { (1.0 / f).sqrt() } else { 0.0 };
            let total = m1 + m2;
            for k in 0..2 {
                let d = um[k] - p.uf[k];
                let uc = (m1 * um[k] + m2 * p.uf[k]) / total;
                let dn = d * scale;
                let shift = uc + m2 / total * dn - um[k];
                st.sv[k][i] = sol * (p.v[k] + shift);
                st.wu[k][i] = mw * (p.u[k] + shift);
                st.fu[k][i] = hf * (uc - m1 / total * dn);
            }
            self.shear_acted[i] = true;
            self.shear_limit_count[i] += 1;
        }
    }

    /// The public per-cell fields still have one value per cell (the kernels index them
    /// without bounds checks through the mesh connectivity); a field resized between steps
    /// is a programming error, reported like an out-of-bounds index.
    fn check_lengths(&self) {
        let n = self.mesh.n_cells();
        let st = &self.state;
        let sx = &self.statics;
        let lens = [
            st.sol.len(),
            st.mw.len(),
            st.hf.len(),
            st.sv[0].len(),
            st.sv[1].len(),
            st.wu[0].len(),
            st.wu[1].len(),
            st.fu[0].len(),
            st.fu[1].len(),
            sx.bed.len(),
            sx.tan_delta.len(),
            sx.permeability_factor.len(),
            sx.manning.len(),
        ];
        assert!(
            lens.iter().all(|&l| l == n),
            "two-phase solver: a state or static field was resized ({lens:?}, mesh {n} cells)"
        );
    }

    /// Advance one step of at most `dt_max` (s). Returns the dt taken.
    pub fn step(&mut self, dt_max: f64) -> Result<f64, TwoPhaseStepError> {
        self.check_lengths();
        // q0 := the start-of-step state; every attempt rewrites all of `state` from q0
        std::mem::swap(&mut self.q0, &mut self.state);
        let t = Instant::now();
        self.primitives();
        let t = self.timers.add(Phase::Primitives, t);
        let rate_interior = self.edge_fluxes();
        let t = self.timers.add(Phase::EdgeFluxes, t);
        let rate = self.boundary_fluxes().max(rate_interior);
        self.timers.add(Phase::Boundaries, t);
        let mut dt = if rate > 0.0 {
            (self.opts.cfl / rate).min(dt_max)
        } else {
            dt_max
        };
        let mut rejections = 0;
        loop {
            match self.try_step(dt) {
                Ok(()) => break,
                Err((cell, what)) => {
                    rejections += 1;
                    self.rejected_steps += 1;
                    if rejections > 30 || dt < 1e-14 {
                        let p = self.mesh.centroid_world(cell);
                        return Err(TwoPhaseStepError::Invalid {
                            cell,
                            x: p[0],
                            y: p[1],
                            what,
                            time: self.time,
                            step: self.steps,
                        });
                    }
                    dt *= 0.5;
                }
            }
        }
        std::mem::swap(&mut self.diag, &mut self.new_diag);
        std::mem::swap(&mut self.pe_bed, &mut self.new_pe_bed);
        // the accepted attempt's cell update flagged the limited cells ([`CellDiag::limited`])
        for (c, f) in self.exchange_limit_count.iter_mut().zip(&self.finish_flag) {
            *c += (f & FINISH_LIMITED != 0) as u32;
        }
        self.shear_pass();
        self.time += dt;
        self.steps += 1;
        Ok(dt)
    }

    fn try_step(&mut self, dt: f64) -> Result<(), (usize, String)> {
        let t = Instant::now();
        self.exchange_limiter(dt);
        let t = self.timers.add(Phase::ExchangeLimit, t);
        let flags = self.update_cells(dt);
        let t = self.timers.add(Phase::Sources, t);
        let r = self.finish_positivity(flags, dt);
        self.timers.add(Phase::Positivity, t);
        r
    }

    /// After [`Self::update_cells`]: book the clipped volume (cell order, as the serial
    /// [`Self::check_and_clean`] would) or, where a cell failed, redo the attempt with the
    /// plain update and the serial check, so that the rejected cell, its message and the state
    /// left behind are exactly those of that check.
    fn finish_positivity(&mut self, flags: u8, dt: f64) -> Result<(), (usize, String)> {
        if flags & FINISH_BAD != 0 {
            self.update_cells_raw(dt);
            let r = self.check_and_clean();
            return r;
        }
        if flags & FINISH_CLIPPED != 0 {
            let a = &self.mesh.cell_area;
            let mut clipped = 0.0;
            for (i, (&f, raw)) in self.finish_flag.iter().zip(&self.unclipped).enumerate() {
                if f & FINISH_CLIPPED != 0 {
                    for &x in raw {
                        if x < 0.0 {
                            clipped -= x * a[i];
                        }
                    }
                }
            }
            self.clipped_volume += clipped;
        }
        Ok(())
    }

    fn update_ctx(&self, dt: f64) -> UpdateCtx<'_> {
        UpdateCtx {
            m: self.mesh,
            inv_area: &self.inv_area,
            links: &self.links,
            lane_links: &self.lane_links,
            near: &self.near,
            edge: &self.edge,
            alpha: &self.alpha,
            prim: &self.prim,
            q0: &self.q0,
            pe_bed: &self.pe_bed,
            pe_hm: &self.pe_hm,
            statics: &self.statics,
            grad_b: &self.grad_b,
            ph: self.phys,
            params: &self.params,
            dry: self.opts.dry_depth,
            dt,
            avx2: self.avx2,
            avx512: self.avx512,
            prefetch: self.prefetch,
        }
    }

    /// The cell update without the positivity pass (serial; only to reproduce a failing
    /// attempt for [`Self::check_and_clean`]).
    fn update_cells_raw(&mut self, dt: f64) {
        let n = self.state.len();
        for c in 0..n {
            let (o, _) = self.update_ctx(dt).cell(c);
            let st = &mut self.state;
            st.sol[c] = o[0];
            st.mw[c] = o[1];
            st.hf[c] = o[2];
            st.sv[0][c] = o[3];
            st.sv[1][c] = o[4];
            st.wu[0][c] = o[5];
            st.wu[1][c] = o[6];
            st.fu[0][c] = o[7];
            st.fu[1][c] = o[8];
        }
    }

    /// Primitives, occupancy bits and h_m p̄_e of every cell, then the occupancy of each
    /// neighbourhood.
    fn primitives(&mut self) {
        let st = &self.q0;
        let beds = PrimFields {
            bed: &self.statics.bed,
            tilt: &self.tilt,
            tan_delta: &self.statics.tan_delta,
            p_e_b: &self.pe_bed,
            prefetch: self.prefetch,
        };
        let dry = self.opts.dry_depth;
        let (avx2, avx512) = (self.avx2, self.avx512);
        let f = |base: usize, out: (&mut [Prim], &mut [u8], &mut [f64])| {
            #[cfg(target_arch = "x86_64")]
            if avx512 {
                // SAFETY: `avx512` is set only where the CPU was detected to support
                // AVX2, AVX-512F and AVX-512VL.
                unsafe { primitives_avx512(st, beds, base, out, dry) };
                return;
            }
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
                unsafe { primitives_avx2(st, beds, base, out, dry) };
                return;
            }
            primitives_generic(st, beds, base, out, dry);
        };
        if self.opts.parallel {
            self.prim
                .par_chunks_mut(CELL_CHUNK)
                .zip(self.occ.par_chunks_mut(CELL_CHUNK))
                .zip(self.pe_hm.par_chunks_mut(CELL_CHUNK))
                .enumerate()
                .for_each(|(k, ((p, o), pe))| f(k * CELL_CHUNK, (p, o, pe)));
        } else {
            f(0, (&mut self.prim, &mut self.occ, &mut self.pe_hm));
        }
        let (occ, neighbours) = (&self.occ, &self.neighbours);
        let g = |(c, x): (usize, &mut u8)| {
            let nb = neighbours[c];
            // SAFETY: the links index cells of the mesh; `occ` has one value per cell
            *x = occ[c]
                | unsafe {
                    at(occ, nb[0] as usize) | at(occ, nb[1] as usize) | at(occ, nb[2] as usize)
                };
        };
        if self.opts.parallel {
            self.near.par_iter_mut().enumerate().for_each(g);
        } else {
            self.near.iter_mut().enumerate().for_each(g);
        }
    }

    /// Interior edge records; returns the largest time-step rate 3 l_e s_e/|T| of these
    /// edges over both of their cells (the CFL condition of the module doc).
    fn edge_fluxes(&mut self) -> f64 {
        let ctx = EdgeCtx {
            m: self.mesh,
            min_area: &self.edge_min_area,
            prim: &self.prim,
            bed: &self.statics.bed,
            tan_d: &self.statics.tan_delta,
            tilt: &self.tilt,
            occ: &self.occ,
            dist: &self.edge_dist,
            ph: self.phys,
            avx2: self.avx2,
            avx512: self.avx512,
            prefetch: self.prefetch,
        };
        let ni = self.mesh.n_interior;
        if self.opts.parallel {
            self.edge[..ni]
                .par_chunks_mut(EDGE_CHUNK)
                .zip(self.edge_lim[..ni].par_chunks_mut(EDGE_CHUNK))
                .enumerate()
                .map(|(k, (out, lim))| ctx.run(k * EDGE_CHUNK, out, lim))
                .reduce(|| 0.0, f64::max)
        } else {
            ctx.run(0, &mut self.edge[..ni], &mut self.edge_lim[..ni])
        }
    }

    /// Boundary edge records; returns their largest time-step rate (as [`Self::edge_fluxes`]).
    fn boundary_fluxes(&mut self) -> f64 {
        let ctx = BoundaryCtx {
            m: self.mesh,
            prim: &self.prim,
            tilt: &self.tilt,
            tan_d: &self.statics.tan_delta,
            boundaries: &self.statics.boundaries,
            dist: &self.edge_dist,
            min_area: &self.edge_min_area,
            ph: self.phys,
            avx2: self.avx2,
            avx512: self.avx512,
        };
        let ni = self.mesh.n_interior;
        ctx.run(&mut self.edge[ni..], &mut self.edge_lim[ni..])
    }

    /// Scale factor α ≤ 1 of each cell's outgoing relative flux so that its top layer stays
    /// non-negative: hf A/dt ≥ out(F_hf) + α out(R) ([`LimiterCtx`]).
    fn exchange_limiter(&mut self, dt: f64) {
        if !self.phys.has_fluid {
            self.alpha.fill(1.0);
            return;
        }
        let ctx = LimiterCtx {
            edge_lim: &self.edge_lim,
            hf: &self.q0.hf,
            area: &self.mesh.cell_area,
            near: &self.near,
            links: &self.lane_links,
            // no mixture in the cell or next to it: no relative flux through its edges
            // (without the fast paths: only an empty neighbourhood is skipped)
            skip: if self.phys.fast_paths {
                OCC_MIXTURE
            } else {
                OCC_MATERIAL
            },
            dt,
            avx2: self.avx2,
            avx512: self.avx512,
            prefetch: self.prefetch,
        };
        if self.opts.parallel {
            self.alpha
                .par_chunks_mut(CELL_CHUNK)
                .enumerate()
                .for_each(|(k, a)| ctx.run(k * CELL_CHUNK, a));
        } else {
            ctx.run(0, &mut self.alpha);
        }
    }

    /// Gather of the edge fluxes, explicit sources, dilatancy, implicit friction: new
    /// conserved values of every cell into `out`, diagnostics into `new_diag`.
    fn update_cells(&mut self, dt: f64) -> u8 {
        let ctx = UpdateCtx {
            m: self.mesh,
            inv_area: &self.inv_area,
            links: &self.links,
            lane_links: &self.lane_links,
            near: &self.near,
            edge: &self.edge,
            alpha: &self.alpha,
            prim: &self.prim,
            q0: &self.q0,
            pe_bed: &self.pe_bed,
            pe_hm: &self.pe_hm,
            statics: &self.statics,
            grad_b: &self.grad_b,
            ph: self.phys,
            params: &self.params,
            dry: self.opts.dry_depth,
            dt,
            avx2: self.avx2,
            avx512: self.avx512,
            prefetch: self.prefetch,
        };
        // new values, positivity and dry-layer cleanup (as [`Self::check_and_clean`]) and the
        // shear number F of the cleaned values, written straight into the state: chunks of
        // cells, each one kernel loop (its AVX2 copy where the CPU has AVX2)
        let st = &mut self.state;
        let nd = &mut self.new_diag;
        let [sv0, sv1] = &mut st.sv;
        let [wu0, wu1] = &mut st.wu;
        let [fu0, fu1] = &mut st.fu;
        if self.opts.parallel {
            fn ch(v: &mut [f64]) -> rayon::slice::ChunksMut<'_, f64> {
                v.par_chunks_mut(CELL_CHUNK)
            }
            (
                (
                    ch(&mut st.sol),
                    ch(&mut st.mw),
                    ch(&mut st.hf),
                    ch(sv0),
                    ch(sv1),
                    ch(wu0),
                    ch(wu1),
                    ch(fu0),
                    ch(fu1),
                ),
                (
                    ch(&mut nd.p_s_b),
                    ch(&mut nd.tan_delta_eff),
                    ch(&mut nd.v_f),
                    ch(&mut nd.dilatancy),
                    ch(&mut nd.hm_phi),
                ),
                ch(&mut self.new_pe_bed),
                self.new_shear.par_chunks_mut(CELL_CHUNK),
                self.finish_flag.par_chunks_mut(CELL_CHUNK),
                self.unclipped.par_chunks_mut(CELL_CHUNK),
            )
                .into_par_iter()
                .enumerate()
                .map(|(k, (x, (d0, d1, d2, d3, d4), pe_bed, shear, flag, raw))| {
                    let (a0, a1, a2, a3, a4, a5, a6, a7, a8) = x;
                    ctx.run_cells(CellsOut {
                        base: k * CELL_CHUNK,
                        x: [a0, a1, a2, a3, a4, a5, a6, a7, a8],
                        diag: [d0, d1, d2, d3, d4],
                        pe_bed,
                        shear,
                        flag,
                        raw,
                    })
                })
                .reduce(|| 0, |a, b| a | b)
        } else {
            ctx.run_cells(CellsOut {
                base: 0,
                x: [
                    &mut st.sol,
                    &mut st.mw,
                    &mut st.hf,
                    sv0,
                    sv1,
                    wu0,
                    wu1,
                    fu0,
                    fu1,
                ],
                diag: [
                    &mut nd.p_s_b,
                    &mut nd.tan_delta_eff,
                    &mut nd.v_f,
                    &mut nd.dilatancy,
                    &mut nd.hm_phi,
                ],
                pe_bed: &mut self.new_pe_bed,
                shear: &mut self.new_shear,
                flag: &mut self.finish_flag,
                raw: &mut self.unclipped,
            })
        }
    }

    /// Thicknesses negative beyond round-off reject the step; round-off negatives are set to
    /// zero (booked in `clipped_volume`); dry layers lose their momentum.
    fn check_and_clean(&mut self) -> Result<(), (usize, String)> {
        let dry = self.opts.dry_depth;
        let a = &self.mesh.cell_area;
        let st = &mut self.state;
        let q0 = &self.q0;
        let mut clipped = 0.0;
        for i in 0..st.len() {
            let vals = [
                st.sol[i],
                st.mw[i],
                st.hf[i],
                st.sv[0][i],
                st.sv[1][i],
                st.wu[0][i],
                st.wu[1][i],
                st.fu[0][i],
                st.fu[1][i],
            ];
            if vals.iter().any(|x| !x.is_finite()) {
                return Err((i, format!("non-finite state {vals:?}")));
            }
            let scale = (q0.sol[i] + q0.mw[i] + q0.hf[i]).max(1e-3);
            for (x, name) in [
                (&mut st.sol[i], "solid volume"),
                (&mut st.mw[i], "pore-fluid volume"),
                (&mut st.hf[i], "top-fluid thickness"),
            ] {
                if *x < 0.0 {
                    if *x < -1e-10 * scale {
                        return Err((i, format!("negative {name} {:e}", *x)));
                    }
                    clipped -= *x * a[i];
                    *x = 0.0;
                }
            }
            if st.sol[i] + st.mw[i] <= dry {
                st.sv[0][i] = 0.0;
                st.sv[1][i] = 0.0;
                st.wu[0][i] = 0.0;
                st.wu[1][i] = 0.0;
            }
            if st.hf[i] <= dry {
                st.fu[0][i] = 0.0;
                st.fu[1][i] = 0.0;
            }
        }
        self.clipped_volume += clipped;
        Ok(())
    }
}

/// `x[i]` without the bounds check.
///
/// # Safety
/// `i < x.len()`: the callers index per-cell and per-edge arrays with the mesh's own
/// connectivity, and [`TwoPhaseSolver::check_lengths`] holds.
#[inline(always)]
unsafe fn at<T>(x: &[T], i: usize) -> &T {
    debug_assert!(i < x.len());
    // SAFETY: the caller's contract
    unsafe { x.get_unchecked(i) }
}

/// The nine conserved values of cell `i` (sol, mw, h_f, sv, wu, fu) without bounds checks.
///
/// # Safety
/// `i` is below the length of every array of `st`.
#[inline(always)]
unsafe fn conserved(st: &TwoPhaseState, i: usize) -> [f64; 9] {
    // SAFETY: the caller's contract
    unsafe {
        [
            *at(&st.sol, i),
            *at(&st.mw, i),
            *at(&st.hf, i),
            *at(&st.sv[0], i),
            *at(&st.sv[1], i),
            *at(&st.wu[0], i),
            *at(&st.wu[1], i),
            *at(&st.fu[0], i),
            *at(&st.fu[1], i),
        ]
    }
}

/// `a.max(b)` for operands that are not NaN, as one `maxsd`: the x86-64 lowering of
/// `f64::max` of two unknown operands is `b > a ? b : a` followed by a NaN select; this is
/// the same value (signed zeros included) without the select. NaN operands only arise from
/// states that the positivity check rejects.
#[inline(always)]
fn max_num(a: f64, b: f64) -> f64 {
    if b > a {
        b
    } else {
        a
    }
}

/// `a.min(b)` for operands that are not NaN, as one `minsd` (see [`max_num`]).
#[inline(always)]
fn min_num(a: f64, b: f64) -> f64 {
    if b < a {
        b
    } else {
        a
    }
}

/// Time-step rate 3 l s/|T| of an edge of length `l` and wave speed `s` for its smaller cell
/// (|T| = `min_area`). The largest over all edges is the largest over all cells of
/// 3 max_e(l_e s_e)/|T| (rounding is monotone), so dt = CFL/rate is that of the per-cell form.
#[inline(always)]
fn edge_rate(l: f64, speed: f64, min_area: f64) -> f64 {
    3.0 * (l * speed) / min_area
}

/// [`finish_cell`]: a round-off negative thickness was set to zero.
const FINISH_CLIPPED: u8 = 1;
/// [`finish_cell`]: a non-finite value or a thickness negative beyond round-off.
const FINISH_BAD: u8 = 2;
/// Per-cell flag of the cell update (not of [`finish_cell`]): the exchange was limited
/// ([`CellDiag::limited`]), for the step's count.
const FINISH_LIMITED: u8 = 4;

/// The per-cell part of [`TwoPhaseSolver::check_and_clean`] on the new values `o` of a cell
/// whose start-of-step column was `col0`: round-off negative thicknesses set to zero (their
/// values kept in `raw`), momentum of dry layers removed; returns [`FINISH_CLIPPED`] /
/// [`FINISH_BAD`].
#[inline(always)]
fn finish_cell(o: &mut [f64; 9], col0: f64, dry: f64, raw: &mut [f64; 3]) -> u8 {
    if o.iter().any(|x| !x.is_finite()) {
        return FINISH_BAD;
    }
    let scale = col0.max(1e-3);
    let mut flag = 0;
    if o[0] < 0.0 || o[1] < 0.0 || o[2] < 0.0 {
        *raw = [o[0], o[1], o[2]];
        for x in &mut o[..3] {
            if *x < 0.0 {
                if *x < -1e-10 * scale {
                    return FINISH_BAD;
                }
                *x = 0.0;
                flag = FINISH_CLIPPED;
            }
        }
    }
    if o[0] + o[1] <= dry {
        o[3] = 0.0;
        o[4] = 0.0;
        o[5] = 0.0;
        o[6] = 0.0;
    }
    if o[2] <= dry {
        o[7] = 0.0;
        o[8] = 0.0;
    }
    flag
}

fn dot_area(x: &[f64], a: &[f64]) -> f64 {
    x.iter().zip(a).map(|(x, a)| x * a).sum()
}

/// Primitive values of cell `i`: velocities zero in dry layers; u := v without pore fluid,
/// v := u without solid (the interface is then carried by the fluid).
#[inline(always)]
fn primitive(st: &TwoPhaseState, i: usize, dry: f64) -> Prim {
    primitive_with(
        (st.sol[i], st.mw[i], st.hf[i]),
        || [st.sv[0][i], st.sv[1][i]],
        || [st.wu[0][i], st.wu[1][i]],
        || [st.fu[0][i], st.fu[1][i]],
        dry,
    )
}

/// [`primitive`] of the conserved values of one cell (sol, mw, h_f, sv, wu, fu).
#[inline(always)]
fn primitive_of(o: &[f64; 9], dry: f64) -> Prim {
    primitive_with(
        (o[0], o[1], o[2]),
        || [o[3], o[4]],
        || [o[5], o[6]],
        || [o[7], o[8]],
        dry,
    )
}

/// [`primitive`] with the momenta fetched only where they are needed.
#[inline(always)]
fn primitive_with(
    (sol, mw, hf): (f64, f64, f64),
    sv: impl Fn() -> [f64; 2],
    wu: impl Fn() -> [f64; 2],
    fu: impl Fn() -> [f64; 2],
    dry: f64,
) -> Prim {
    let hm = sol + mw;
    let mut p = Prim {
        hm,
        phi: if hm > 0.0 { sol / hm } else { 0.0 },
        hf,
        ..Default::default()
    };
    if hm > dry {
        let tiny = 1e-12 * hm;
        let has_s = sol > tiny;
        let has_w = mw > tiny;
        if has_s {
            let q = sv();
            p.v = [q[0] / sol, q[1] / sol];
        }
        if has_w {
            let q = wu();
            p.u = [q[0] / mw, q[1] / mw];
        }
        if !has_s {
            p.v = p.u;
        }
        if !has_w {
            p.u = p.v;
        }
    }
    if hf > dry {
        let q = fu();
        p.uf = [q[0] / hf, q[1] / hf];
    }
    p
}

/// The shear criterion of [`ShearTreatment`] in cell `i`: (F, primitives, mixture velocity
/// U_m, mixture mass ρ_m h_m). F = 0 where a layer is absent or there is no shear.
#[inline]
fn shear_state(st: &TwoPhaseState, i: usize, ph: &Physics, dry: f64) -> (f64, Prim, [f64; 2], f64) {
    shear_core(primitive(st, i, dry), st.sol[i], st.mw[i], ph, dry)
}

/// [`shear_state`] of the conserved values of one cell; F only.
#[inline(always)]
fn shear_of(o: &[f64; 9], ph: &Physics, dry: f64) -> f64 {
    if o[0] + o[1] <= dry || o[2] <= dry {
        return 0.0;
    }
    shear_core(primitive_of(o, dry), o[0], o[1], ph, dry).0
}

#[inline(always)]
fn shear_core(p: Prim, sol: f64, mw: f64, ph: &Physics, dry: f64) -> (f64, Prim, [f64; 2], f64) {
    if p.hm <= dry || p.hf <= dry {
        return (0.0, p, [0.0; 2], 0.0);
    }
    let (ms, mf) = (ph.rho_s * sol, ph.rho_f * mw);
    let m1 = ms + mf;
    let um = [
        (ms * p.v[0] + mf * p.u[0]) / m1,
        (ms * p.v[1] + mf * p.u[1]) / m1,
    ];
    let d = [um[0] - p.uf[0], um[1] - p.uf[1]];
    let d2 = d[0] * d[0] + d[1] * d[1];
    if d2 == 0.0 {
        return (0.0, p, um, m1);
    }
    let r = ph.rho_f * p.hm / m1;
    let denom = ph.g_n * (1.0 - r) * (p.hm + p.hf);
    let f = if denom > 0.0 {
        d2 / denom
    } else {
        f64::INFINITY
    };
    (f, p, um, m1)
}

/// HLL flux of one component with bounds (sl, sr).
#[inline(always)]
fn hll(sl: f64, sr: f64, inv: f64, ql: f64, qr: f64, fl: f64, fr: f64) -> f64 {
    if sl >= 0.0 {
        fl
    } else if sr <= 0.0 {
        fr
    } else {
        (sr * fl - sl * fr + sl * sr * (qr - ql)) * inv
    }
}

/// One layer's mass and advective momentum HLL fluxes in the normal frame:
/// (mass, mom_n, mom_t). `centred` drops the viscosity.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn layer_flux(
    sl: f64,
    sr: f64,
    inv: f64,
    hl: f64,
    hr: f64,
    (unl, utl): (f64, f64),
    (unr, utr): (f64, f64),
    centred: bool,
) -> [f64; 3] {
    let (ql, qr) = (hl * unl, hr * unr);
    let fl = [ql, ql * unl, ql * utl];
    let fr = [qr, qr * unr, qr * utr];
    let cl = [hl, ql, hl * utl];
    let cr = [hr, qr, hr * utr];
    // [`hll`] per component, with its branch taken once for the three
    if centred {
        [
            0.5 * (fl[0] + fr[0]),
            0.5 * (fl[1] + fr[1]),
            0.5 * (fl[2] + fr[2]),
        ]
    } else if sl >= 0.0 {
        fl
    } else if sr <= 0.0 {
        fr
    } else {
        let mix = |k: usize| (sr * fl[k] - sl * fr[k] + sl * sr * (cr[k] - cl[k])) * inv;
        [mix(0), mix(1), mix(2)]
    }
}

/// The edge record between a left and a right state (normal `n` from left to right).
/// Coulomb data of an edge for the granular-rest test: `tan_delta` (smaller of the two
/// cells) and `dist` (distance between the two centroids, twice the centroid–edge distance at
/// the boundary). `tan_delta = 0` disables the test.
#[derive(Debug, Clone, Copy)]
struct EdgeFriction {
    tan_delta: f64,
    dist: f64,
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn edge_flux(
    ph: &Physics,
    n: [f64; 2],
    l: &Prim,
    (bl, tl): (f64, f64),
    r: &Prim,
    (br, tr): (f64, f64),
    fr_edge: EdgeFriction,
) -> EdgeParts {
    if ph.fast_paths && l.hm == 0.0 && r.hm == 0.0 {
        return edge_flux_top(ph, n, l, (bl, tl), r, (br, tr));
    }
    let friction = fr_edge.tan_delta > 0.0;
    let g = ph.g_n;
    let bstar = max_num(bl, br);
    // column over b (wave speeds) and over b + b̃ (pressure, well-balanced on the plane)
    let (col_l, col_r) = (l.hm + l.hf, r.hm + r.hf);
    let hcl0 = (col_l + bl - bstar).max(0.0);
    let hcr0 = (col_r + br - bstar).max(0.0);
    let (btl, btr) = (bl + tl, br + tr);
    let btstar = max_num(btl, btr);
    let hcl = (col_l + btl - btstar).max(0.0);
    let hcr = (col_r + btr - btstar).max(0.0);
    // mixture over b
    let hml = (l.hm + bl - bstar).max(0.0);
    let hmr = (r.hm + br - bstar).max(0.0);
    // top fluid over b + b̃ + h_m
    let (bfl, bfr) = (btl + l.hm, btr + r.hm);
    let bfs = max_num(bfl, bfr);
    let hfl = (l.hf + bfl - bfs).max(0.0);
    let hfr = (r.hf + bfr - bfs).max(0.0);
    let rot = |w: [f64; 2]| (w[0] * n[0] + w[1] * n[1], -w[0] * n[1] + w[1] * n[0]);
    let (vl, vr) = (rot(l.v), rot(r.v));
    let (ul, ur) = (rot(l.u), rot(r.u));
    let (fl, fr) = (rot(l.uf), rot(r.uf));
    let mut rec = EdgeParts {
        corr_col: [
            0.5 * g * (col_l * col_l - hcl * hcl),
            0.5 * g * (col_r * col_r - hcr * hcr),
        ],
        corr_sol: [
            ph.reduced * 0.5 * g * l.phi * (l.hm * l.hm - hml * hml),
            ph.reduced * 0.5 * g * r.phi * (r.hm * r.hm - hmr * hmr),
        ],
        n,
        ..Default::default()
    };
    if hcl0 <= 0.0 && hcr0 <= 0.0 {
        return rec;
    }
    let mixture = l.hm > 0.0 || r.hm > 0.0;
    let top = l.hf > 0.0 || r.hf > 0.0;
    let (mut sl, mut sr) = (f64::INFINITY, f64::NEG_INFINITY);
    // the celerities of the column, once for the (up to three) layer velocities
    let (cel_l, cel_r) = ((g * hcl0).sqrt(), (g * hcr0).sqrt());
    let mut bound = |a: f64, b: f64| {
        let (x, y) = column_wave_speeds(hcl0, hcr0, cel_l, cel_r, a, b);
        sl = min_num(sl, x);
        sr = max_num(sr, y);
    };
    if top {
        bound(fl.0, fr.0);
    }
    if mixture {
        bound(vl.0, vr.0);
        if ph.has_fluid {
            bound(ul.0, ur.0);
        }
    }
    if !(sl < sr) {
        return rec;
    }
    let inv = 1.0 / (sr - sl);
    rec.speed = max_num(sl.abs(), sr.abs());
    let to_world = |mn: f64, mt: f64| [mn * n[0] - mt * n[1], mn * n[1] + mt * n[0]];
    let pressure = |pl: f64, pr: f64, centred: bool| {
        if centred {
            0.5 * (pl + pr)
        } else {
            hll(sl, sr, inv, 0.0, 0.0, pl, pr)
        }
    };
    rec.p_col = pressure(0.5 * g * hcl * hcl, 0.5 * g * hcr * hcr, false);
    if top {
        let f = layer_flux(sl, sr, inv, hfl, hfr, fl, fr, false);
        rec.q[FLUX_HF] = f[0];
        [rec.q[7], rec.q[8]] = to_world(f[1], f[2]);
    }
    if mixture {
        // solid at rest on both sides and held by friction: no viscosity (granular rest)
        let held = friction && l.v == [0.0, 0.0] && r.v == [0.0, 0.0];
        let fv = layer_flux(sl, sr, inv, hml, hmr, vl, vr, held);
        let phi_v = if fv[0] >= 0.0 { l.phi } else { r.phi };
        rec.q[0] = phi_v * fv[0];
        rec.q[1] = (1.0 - phi_v) * fv[0];
        [rec.q[3], rec.q[4]] = to_world(phi_v * fv[1], phi_v * fv[2]);
        let (psl, psr) = (
            ph.reduced * 0.5 * g * l.phi * hml * hml,
            ph.reduced * 0.5 * g * r.phi * hmr * hmr,
        );
        rec.p_sol = pressure(psl, psr, held);
        // Granular rest (D-Claw's test): a static edge whose reconstructed solid-pressure
        // jump is below the Coulomb resistance of the strip between the two centroids,
        // tan δ · r'g φ̄ h̄ · dist, exerts no net force on either cell: each side receives its
        // own hydrostatic value r'g φ h²/2 (Σ over a cell's edges of l n times it is zero). The
        // momentum not transmitted is taken by the bed friction.
        if held {
            let hbar = 0.5 * (l.hm + r.hm);
            let phibar = 0.5 * (l.phi + r.phi);
            let capacity = fr_edge.tan_delta * ph.reduced * g * phibar * hbar * fr_edge.dist;
            if (psr - psl).abs() <= capacity {
                let rest_l = ph.reduced * 0.5 * g * l.phi * l.hm * l.hm;
                let rest_r = ph.reduced * 0.5 * g * r.phi * r.hm * r.hm;
                rec.corr_sol = [rest_l - rec.p_sol, rest_r - rec.p_sol];
            }
        }
        if ph.has_fluid {
            let fu = layer_flux(sl, sr, inv, hml, hmr, ul, ur, held);
            let phi_u = if fu[0] >= 0.0 { l.phi } else { r.phi };
            let w = 1.0 - phi_u;
            rec.rel = w * fu[0] - rec.q[1];
            [rec.q[5], rec.q[6]] = to_world(w * fu[1], w * fu[2]);
        }
    }
    rec
}

/// [`crate::flux::wave_speeds`] of columns of depths `hl`, `hr` with celerities
/// `cl` = √(g hl), `cr` = √(g hr) given (the same arithmetic) and normal velocities
/// `ul`, `ur`.
#[inline(always)]
fn column_wave_speeds(hl: f64, hr: f64, cl: f64, cr: f64, ul: f64, ur: f64) -> (f64, f64) {
    if hl <= 0.0 {
        return (ur - 2.0 * cr, ur + cr);
    }
    if hr <= 0.0 {
        return (ul - cl, ul + 2.0 * cl);
    }
    let cs = 0.5 * (cl + cr) + 0.25 * (ul - ur);
    let us = 0.5 * (ul + ur) + cl - cr;
    let cs = cs.max(0.0);
    (min_num(ul - cl, us - cs), max_num(ur + cr, us + cs))
}

/// The edge record of [`edge_flux`] where neither side has mixture (h_m = 0 on both): the
/// top layer alone, shallow water with hydrostatic reconstruction over b + b̃. The same
/// arithmetic as the general path with the mixture terms (exactly zero there) left out, so
/// the record is bitwise the one of the general path.
#[inline(always)]
fn edge_flux_top(
    ph: &Physics,
    n: [f64; 2],
    l: &Prim,
    (bl, tl): (f64, f64),
    r: &Prim,
    (br, tr): (f64, f64),
) -> EdgeParts {
    let g = ph.g_n;
    let bstar = bl.max(br);
    let (col_l, col_r) = (l.hm + l.hf, r.hm + r.hf);
    let hcl0 = (col_l + bl - bstar).max(0.0);
    let hcr0 = (col_r + br - bstar).max(0.0);
    let (btl, btr) = (bl + tl, br + tr);
    let btstar = btl.max(btr);
    let hcl = (col_l + btl - btstar).max(0.0);
    let hcr = (col_r + btr - btstar).max(0.0);
    let (bfl, bfr) = (btl + l.hm, btr + r.hm);
    let bfs = bfl.max(bfr);
    let hfl = (l.hf + bfl - bfs).max(0.0);
    let hfr = (r.hf + bfr - bfs).max(0.0);
    let rot = |w: [f64; 2]| (w[0] * n[0] + w[1] * n[1], -w[0] * n[1] + w[1] * n[0]);
    let mut rec = EdgeParts {
        corr_col: [
            0.5 * g * (col_l * col_l - hcl * hcl),
            0.5 * g * (col_r * col_r - hcr * hcr),
        ],
        n,
        ..Default::default()
    };
    if hcl0 <= 0.0 && hcr0 <= 0.0 || !(l.hf > 0.0 || r.hf > 0.0) {
        return rec;
    }
    let (fl, fr) = (rot(l.uf), rot(r.uf));
    let (x, y) = wave_speeds(
        &Sw1d {
            h: hcl0,
            un: fl.0,
            ut: 0.0,
        },
        &Sw1d {
            h: hcr0,
            un: fr.0,
            ut: 0.0,
        },
        g,
    );
    let (sl, sr) = (f64::INFINITY.min(x), f64::NEG_INFINITY.max(y));
    if !(sl < sr) {
        return rec;
    }
    let inv = 1.0 / (sr - sl);
    rec.speed = sl.abs().max(sr.abs());
    rec.p_col = hll(
        sl,
        sr,
        inv,
        0.0,
        0.0,
        0.5 * g * hcl * hcl,
        0.5 * g * hcr * hcr,
    );
    let f = layer_flux(sl, sr, inv, hfl, hfr, fl, fr, false);
    rec.q[FLUX_HF] = f[0];
    rec.q[7] = f[1] * n[0] - f[2] * n[1];
    rec.q[8] = f[1] * n[1] + f[2] * n[0];
    rec
}

/// Cells per work unit of the primitives pass (the split does not change any value).
const CELL_CHUNK: usize = 1024;

/// Primitives and occupancy bits of the cells `base..base + p.len()` of `st`.
#[inline(always)]
fn primitives_generic(
    st: &TwoPhaseState,
    beds: PrimFields<'_>,
    base: usize,
    (p, o, pe): (&mut [Prim], &mut [u8], &mut [f64]),
    dry: f64,
) {
    let r = base..base + p.len();
    let fields = beds.bed[r.clone()]
        .iter()
        .zip(&beds.tilt[r.clone()])
        .zip(&beds.tan_delta[r.clone()])
        .zip(&beds.p_e_b[r]);
    for (i, (((p, o), pe), (((&bed, &tilt), &tan_delta), &p_e_b))) in p
        .iter_mut()
        .zip(o.iter_mut())
        .zip(pe.iter_mut())
        .zip(fields)
        .enumerate()
    {
        *p = Prim {
            bed,
            tilt,
            tan_delta,
            ..primitive(st, base + i, dry)
        };
        *o = occupancy(p);
        // p̄_e = 2/3 p_e|b (the value of [`CellDiag::p_e_mean`]) times h_m
        *pe = 2.0 / 3.0 * p_e_b * p.hm;
    }
}

/// What the primitives pass reads besides the state: the static per-cell fields it copies
/// into [`Prim`], and the last step's p_e|b (for [`TwoPhaseSolver::pe_hm`]).
#[derive(Clone, Copy)]
struct PrimFields<'a> {
    bed: &'a [f64],
    tilt: &'a [f64],
    tan_delta: &'a [f64],
    /// [`TwoPhaseSolver::pe_bed`]
    p_e_b: &'a [f64],
    /// [`TwoPhaseSolver::prefetch`]
    prefetch: bool,
}

/// [`primitives_generic`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn primitives_avx2(
    st: &TwoPhaseState,
    beds: PrimFields<'_>,
    base: usize,
    out: (&mut [Prim], &mut [u8], &mut [f64]),
    dry: f64,
) {
    primitives_lanes(st, beds, base, out, dry)
}

/// [`primitives_lanes`] compiled with AVX-512F/VL enabled ([`TwoPhaseSolver::avx512`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,avx512f,avx512vl")]
unsafe fn primitives_avx512(
    st: &TwoPhaseState,
    beds: PrimFields<'_>,
    base: usize,
    out: (&mut [Prim], &mut [u8], &mut [f64]),
    dry: f64,
) {
    primitives_lanes(st, beds, base, out, dry)
}

/// The primitives of cells `base..base + p.len()` four at a time ([`edge4::primitives4`]),
/// the rest scalar.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn primitives_lanes(
    st: &TwoPhaseState,
    beds: PrimFields<'_>,
    base: usize,
    (p, o, pe): (&mut [Prim], &mut [u8], &mut [f64]),
    dry: f64,
) {
    let n = p.len();
    let mut i = 0;
    while i + 4 <= n {
        // every eight cells: one line of each of the thirteen input streams 64 cells ahead,
        // the output records (twelve lines) and h_m p̄_e 32 ahead for writing (as in
        // [`UpdateCtx::prefetch_cells`]; Zen 5, 50k cells: 5.5-8.3 -> 4.4-5.8 ns per cell)
        if beds.prefetch && i % 8 == 0 {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0, _MM_HINT_T0};
            let c = base + i + 64;
            let statics = [beds.bed, beds.tilt, beds.tan_delta, beds.p_e_b];
            for x in st.fields().into_iter().chain(statics) {
                let x = x.as_ptr().wrapping_add(c) as *const i8;
                // SAFETY: a prefetch does not access memory (nor fault)
                unsafe { _mm_prefetch::<_MM_HINT_T0>(x) };
            }
            let j = i + 32;
            let r = p.as_ptr().wrapping_add(j) as *const i8;
            for l in 0..12 {
                // SAFETY: as above
                unsafe { _mm_prefetch::<_MM_HINT_ET0>(r.wrapping_add(64 * l)) };
            }
            // SAFETY: as above
            unsafe { _mm_prefetch::<_MM_HINT_ET0>(pe.as_ptr().wrapping_add(j) as *const i8) };
        }
        let rec: &mut [Prim; 4] = (&mut p[i..i + 4]).try_into().expect("four records");
        let occ: &mut [u8; 4] = (&mut o[i..i + 4]).try_into().expect("four cells");
        let pe: &mut [f64; 4] = (&mut pe[i..i + 4]).try_into().expect("four cells");
        edge4::primitives4(st, beds, base + i, dry, (rec, occ, pe));
        i += 4;
    }
    primitives_generic(
        st,
        beds,
        base + i,
        (&mut p[i..], &mut o[i..], &mut pe[i..]),
        dry,
    )
}

/// Interior edges per work unit of the edge pass (the split does not change any value).
const EDGE_CHUNK: usize = 1024;

/// The per-edge fields of a range of interior edges, as the edge kernels read them.
struct EdgeSlices<'a> {
    edges: &'a [[u32; 2]],
    normals: &'a [[f64; 2]],
    lengths: &'a [f64],
    min_area: &'a [f64],
    dist: &'a [f64],
}

/// Everything the interior edge pass reads.
#[derive(Clone, Copy)]
struct EdgeCtx<'a> {
    m: &'a Mesh,
    min_area: &'a [f64],
    prim: &'a [Prim],
    bed: &'a [f64],
    tan_d: &'a [f64],
    tilt: &'a [f64],
    occ: &'a [u8],
    dist: &'a [f64],
    ph: Physics,
    avx2: bool,
    /// [`TwoPhaseSolver::avx512`]
    avx512: bool,
    /// [`TwoPhaseSolver::prefetch`]
    prefetch: bool,
}

impl<'a> EdgeCtx<'a> {
    /// The records of the interior edges `base..base + out.len()`; returns their largest
    /// time-step rate.
    fn run(&self, base: usize, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            return unsafe { self.run_avx512(base, out, lim) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            return unsafe { self.run_avx2(base, out, lim) };
        }
        self.run_generic(base, out, lim, 0)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, base: usize, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        use crate::solver::lanes::F4;
        let (start, rate) = self.run_lanes::<F4>(base, out, lim, 0);
        rate.max(self.run_generic(base, out, lim, start))
    }

    /// [`Self::run_avx2`] with eight-edge AVX-512 lanes first ([`TwoPhaseSolver::avx512`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512(&self, base: usize, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        use crate::solver::lanes::F4;
        use crate::solver::lanes8::F8;
        let (start8, rate8) = self.run_lanes::<F8>(base, out, lim, 0);
        let (start, rate4) = self.run_lanes::<F4>(base, out, lim, start8);
        rate8
            .max(rate4)
            .max(self.run_generic(base, out, lim, start))
    }

    /// The per-edge fields of interior edges `base..base + len`.
    #[inline(always)]
    fn slices(&self, base: usize, len: usize) -> EdgeSlices<'a> {
        let r = base..base + len;
        EdgeSlices {
            edges: &self.m.edge_cells[r.clone()],
            normals: &self.m.edge_normal[r.clone()],
            lengths: &self.m.edge_length[r.clone()],
            min_area: &self.min_area[r.clone()],
            dist: &self.dist[r],
        }
    }

    /// [`Self::run_generic`] from edge `from` on, `L::W` edges at a time with the lanes of
    /// [`edge4::EdgeLanes`] (bitwise the scalar records) while whole groups remain; returns
    /// the first edge not done and the largest time-step rate of those done. Without the fast
    /// paths (unit test) no edge is done here: every edge takes the scalar general path.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes<L: edge4::EdgeLanes>(
        &self,
        base: usize,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        from: usize,
    ) -> (usize, f64) {
        use crate::solver::lanes8::LaneMask;

        let w = L::W;
        let ph = self.ph;
        let (prim, occ) = (self.prim, self.occ);
        let EdgeSlices {
            edges,
            normals,
            lengths,
            min_area,
            dist,
        } = self.slices(base, out.len());
        let mut rate_lanes = L::splat(0.0);
        let mut start = from;
        if ph.fast_paths {
            while start + w <= out.len() {
                let i = start;
                start += w;
                // the per-edge streams eight groups ahead (more streams than the hardware
                // prefetchers follow; measured on a Zen 5 at 50k cells: lengths and areas
                // missed), one line each per eight edges; twice the distance of the cell
                // prefetch below, which reads the cells of the edges fetched here
                if self.prefetch && i + 8 * w + 8 <= edges.len() {
                    let j = i + 8 * w;
                    let read = |p: *const f64| {
                        // SAFETY: a prefetch does not access memory (nor fault)
                        unsafe {
                            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
                            _mm_prefetch::<_MM_HINT_T0>(p as *const i8);
                        }
                    };
                    read(edges[j..].as_ptr() as *const f64);
                    read(normals[j..].as_ptr() as *const f64);
                    read(normals[j + 4..].as_ptr() as *const f64);
                    read(lengths[j..].as_ptr());
                    read(min_area[j..].as_ptr());
                    read(dist[j..].as_ptr());
                }
                // the output records (where they are not streamed) and limiter operands four
                // groups ahead, for writing (Zen 5, 50k cells: without it the record stores
                // filled the store buffer; edge pass 24-28 -> 16-17 ns per cell at the
                // quietest step)
                if self.prefetch && i + 5 * w <= out.len() {
                    let j = i + 4 * w;
                    let (o, q) = (
                        out[j..].as_ptr() as *const i8,
                        lim[j..].as_ptr() as *const i8,
                    );
                    // SAFETY: a prefetch does not access memory (nor fault)
                    unsafe {
                        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0};
                        if !L::STREAMS_RECORDS {
                            for l in 0..2 * w {
                                _mm_prefetch::<_MM_HINT_ET0>(o.wrapping_add(64 * l));
                            }
                        }
                        for l in 0..w.div_ceil(4) {
                            _mm_prefetch::<_MM_HINT_ET0>(q.wrapping_add(64 * l));
                        }
                    }
                }
                // the cells four groups ahead into the cache (both lines of each record);
                // two groups ahead where the rest of the prefetching is off (cache-resident)
                let g = if self.prefetch { 4 } else { 2 };
                if let Some(ahead) = edges.get(i + g * w..i + (g + 1) * w) {
                    for &[a, b] in ahead {
                        for c in [a, b] {
                            let p = prim.as_ptr().wrapping_add(c as usize) as *const i8;
                            // SAFETY: a prefetch does not access memory (nor fault)
                            unsafe {
                                use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
                                _mm_prefetch::<_MM_HINT_T0>(p);
                                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(95));
                            }
                        }
                    }
                }
                let mut ab = [[0usize; 2]; 8];
                // bit j: edge i + j has no material on either side
                let mut empty = 0u8;
                for j in 0..w {
                    let [a, b] = edges[i + j];
                    ab[j] = [a as usize, b as usize];
                    // SAFETY: interior edges join two cells of the mesh, and every per-cell
                    // array has one value per cell ([`TwoPhaseSolver::check_lengths`])
                    let occupied = unsafe { at(occ, ab[j][0]) | at(occ, ab[j][1]) };
                    empty |= ((occupied == 0) as u8) << j;
                }
                if u32::from(empty) == (1 << w) - 1 {
                    for (rec, &n) in out[i..i + w].iter_mut().zip(&normals[i..i + w]) {
                        *rec = EdgeRec::empty(n);
                    }
                    for l in &mut lim[i..i + w] {
                        *l = [0.0; 2];
                    }
                    continue;
                }
                let (mut pa, mut pb) = ([&prim[0]; 8], [&prim[0]; 8]);
                for j in 0..w {
                    // SAFETY: as above
                    (pa[j], pb[j]) = unsafe { (at(prim, ab[j][0]), at(prim, ab[j][1])) };
                }
                let (sa, sb) = (L::side(&pa[..w]), L::side(&pb[..w]));
                // the smaller tan δ of the two cells, ≥ +0 (as the scalar
                // `min_num(da, db).max(0.0)`)
                let tan_delta = if ph.coulomb {
                    sa.tan_delta.min_num(sb.tan_delta).max0()
                } else {
                    L::splat(0.0)
                };
                let normal = L::normals(&normals[i..i + w]);
                let speed = L::flux(
                    &ph,
                    normal,
                    (&sa, (sa.bed, sa.tilt)),
                    (&sb, (sb.bed, sb.tilt)),
                    (tan_delta, edge4::lanes_of::<L>(i, |e| dist[e])),
                    empty,
                    &mut out[i..i + w],
                    &mut lim[i..i + w],
                    self.prefetch,
                );
                // [`edge_rate`] per lane; the running maximum per lane (max is exact and the
                // rates are ≥ +0 or NaN, so the maximum over the lanes at the end is that of
                // the scalar loop)
                let x = L::splat(3.0) * (edge4::lanes_of::<L>(i, |e| lengths[e]) * speed)
                    / edge4::lanes_of::<L>(i, |e| min_area[e]);
                let counted = L::mask_bits(empty).not().and(x.eq(x));
                rate_lanes = counted.select(rate_lanes.max_num(x), rate_lanes);
            }
            if self.prefetch && L::STREAMS_RECORDS {
                // the streamed records reach memory before any other pass (or thread) reads
                // them
                // SAFETY: a store fence has no operands
                unsafe { std::arch::x86_64::_mm_sfence() };
            }
        }
        (start, rate_lanes.max_lanes())
    }

    #[inline(always)]
    fn run_generic(
        &self,
        base: usize,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        start: usize,
    ) -> f64 {
        let ph = self.ph;
        let (prim, bed, tilt, occ) = (self.prim, self.bed, self.tilt, self.occ);
        let EdgeSlices {
            edges,
            normals,
            lengths,
            min_area,
            dist,
        } = self.slices(base, out.len());
        let mut rate: f64 = 0.0;
        for (i, (rec, l)) in out.iter_mut().zip(lim.iter_mut()).enumerate().skip(start) {
            let [a, b] = edges[i];
            let (a, b) = (a as usize, b as usize);
            // SAFETY: interior edges join two cells of the mesh, and every per-cell array has
            // one value per cell ([`TwoPhaseSolver::check_lengths`])
            if unsafe { at(occ, a) | at(occ, b) } == 0 {
                *rec = EdgeRec::empty(normals[i]);
                *l = [0.0; 2];
                continue;
            }
            let (pa, pb, ba, bb, ta, tb, da, db) = unsafe {
                (
                    at(prim, a),
                    at(prim, b),
                    *at(bed, a),
                    *at(bed, b),
                    *at(tilt, a),
                    *at(tilt, b),
                    *at(self.tan_d, a),
                    *at(self.tan_d, b),
                )
            };
            let fr = EdgeFriction {
                tan_delta: if ph.coulomb {
                    min_num(da, db).max(0.0)
                } else {
                    0.0
                },
                dist: dist[i],
            };
            let parts = edge_flux(&ph, normals[i], pa, (ba, ta), pb, (bb, tb), fr);
            *rec = parts.into();
            *l = rec.limiter_operands();
            rate = rate.max(edge_rate(lengths[i], parts.speed, min_area[i]));
        }
        rate
    }
}

/// Everything the boundary edge pass reads ([`TwoPhaseSolver::boundary_fluxes`]).
#[derive(Clone, Copy)]
struct BoundaryCtx<'a> {
    m: &'a Mesh,
    prim: &'a [Prim],
    tilt: &'a [f64],
    tan_d: &'a [f64],
    boundaries: &'a [TwoPhaseBoundary],
    dist: &'a [f64],
    min_area: &'a [f64],
    ph: Physics,
    avx2: bool,
    /// [`TwoPhaseSolver::avx512`]
    avx512: bool,
}

impl BoundaryCtx<'_> {
    /// The records of all boundary edges (`out[k]`: edge `n_interior + k`); returns their
    /// largest time-step rate.
    fn run(&self, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            return unsafe { self.run_avx512(out, lim) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            return unsafe { self.run_avx2(out, lim) };
        }
        self.run_generic(out, lim, 0)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        use crate::solver::lanes::F4;
        let (start, rate) = self.run_lanes::<F4>(out, lim, 0);
        rate.max(self.run_generic(out, lim, start))
    }

    /// [`Self::run_avx2`] with eight-edge AVX-512 lanes first.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512(&self, out: &mut [EdgeRec], lim: &mut [[f64; 2]]) -> f64 {
        use crate::solver::lanes::F4;
        use crate::solver::lanes8::F8;
        let (start8, rate8) = self.run_lanes::<F8>(out, lim, 0);
        let (start, rate4) = self.run_lanes::<F4>(out, lim, start8);
        rate8.max(rate4).max(self.run_generic(out, lim, start))
    }

    /// The cell of boundary edge `e` and its primitives.
    #[inline(always)]
    fn inside(&self, e: usize) -> (usize, &Prim) {
        let c = self.m.edge_cells[e][0] as usize;
        // SAFETY: a boundary edge's first cell is a cell of the mesh; `prim` has one
        // record per cell
        (c, unsafe { at(self.prim, c) })
    }

    /// The ghost state of boundary edge `e` of cell `c` (inside state `inside`), with its
    /// tilt b̃ in [`Prim::tilt`] (the ghost's bed is the inside bed).
    #[inline(always)]
    fn ghost(&self, e: usize, c: usize, inside: &Prim) -> Prim {
        let m = self.m;
        let n = m.edge_normal[e];
        let (cc, mid) = (m.cell_centroid[c], m.edge_midpoint[e]);
        let tilt_c = self.tilt[c];
        match self.boundaries[m.boundary_tag_of(e)] {
            TwoPhaseBoundary::Open => Prim {
                tilt: tilt_c,
                ..*inside
            },
            TwoPhaseBoundary::LaterallyUniform => {
                // the inside state at the mirror point of the centroid, on the plane, with
                // the free surface b + b̃ + h_m + h_f kept level
                let tilt_g = self.ph.tan_theta * (2.0 * mid[0] - cc[0]);
                Prim {
                    hf: (inside.hf + tilt_c - tilt_g).max(0.0),
                    tilt: tilt_g,
                    ..*inside
                }
            }
            TwoPhaseBoundary::Wall => {
                let mirror = |w: [f64; 2]| {
                    let un = w[0] * n[0] + w[1] * n[1];
                    [w[0] - 2.0 * un * n[0], w[1] - 2.0 * un * n[1]]
                };
                Prim {
                    v: mirror(inside.v),
                    u: mirror(inside.u),
                    uf: mirror(inside.uf),
                    tilt: tilt_c,
                    ..*inside
                }
            }
        }
    }

    /// The Coulomb data of boundary edge `e` of cell `c`.
    #[inline(always)]
    fn friction(&self, e: usize, c: usize) -> EdgeFriction {
        EdgeFriction {
            tan_delta: if self.ph.coulomb {
                self.tan_d[c].max(0.0)
            } else {
                0.0
            },
            dist: self.dist[e],
        }
    }

    /// The scalar records of boundary edges from `out[start]` on; returns their largest
    /// time-step rate.
    #[inline(always)]
    fn run_generic(&self, out: &mut [EdgeRec], lim: &mut [[f64; 2]], start: usize) -> f64 {
        let m = self.m;
        let ni = m.n_interior;
        let mut rate: f64 = 0.0;
        for (k, (rec, l)) in out.iter_mut().zip(lim.iter_mut()).enumerate().skip(start) {
            let e = ni + k;
            let (c, inside) = self.inside(e);
            if inside.is_empty() {
                *rec = EdgeRec::empty(m.edge_normal[e]);
                *l = [0.0; 2];
                continue;
            }
            let ghost = self.ghost(e, c, inside);
            let parts = edge_flux(
                &self.ph,
                m.edge_normal[e],
                inside,
                (inside.bed, inside.tilt),
                &ghost,
                (ghost.bed, ghost.tilt),
                self.friction(e, c),
            );
            *rec = parts.into();
            *l = rec.limiter_operands();
            rate = rate.max(edge_rate(m.edge_length[e], parts.speed, self.min_area[e]));
        }
        rate
    }

    /// [`Self::run_generic`] from `out[from]` on, `L::W` edges at a time: the ghosts built
    /// by the scalar [`Self::ghost`] into a local array, the records by the lane edge flux
    /// (bitwise [`edge_flux`]) while whole groups remain; returns the first edge not done and
    /// the largest rate of those done. Without the fast paths (unit test) no edge is done
    /// here (as in [`EdgeCtx::run_lanes`]).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes<L: edge4::EdgeLanes>(
        &self,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        from: usize,
    ) -> (usize, f64) {
        use crate::solver::lanes8::LaneMask;

        let w = L::W;
        let ph = self.ph;
        let m = self.m;
        let ni = m.n_interior;
        let mut rate_lanes = L::splat(0.0);
        let mut start = from;
        if !ph.fast_paths {
            return (start, 0.0);
        }
        while start + w <= out.len() {
            let i = start;
            start += w;
            let mut cells = [0usize; 8];
            let mut inside = [&self.prim[0]; 8];
            // bit j: boundary edge i + j has no material inside
            let mut empty = 0u8;
            for j in 0..w {
                (cells[j], inside[j]) = self.inside(ni + i + j);
                empty |= (inside[j].is_empty() as u8) << j;
            }
            if u32::from(empty) == (1 << w) - 1 {
                for (j, rec) in out[i..i + w].iter_mut().enumerate() {
                    *rec = EdgeRec::empty(m.edge_normal[ni + i + j]);
                }
                lim[i..i + w].fill([0.0; 2]);
                continue;
            }
            let mut ghosts = [Prim::default(); 8];
            for j in 0..w {
                ghosts[j] = self.ghost(ni + i + j, cells[j], inside[j]);
            }
            let ghost_refs: [&Prim; 8] = std::array::from_fn(|j| &ghosts[j]);
            let (sa, sb) = (L::side(&inside[..w]), L::side(&ghost_refs[..w]));
            let e0 = ni + i;
            let normal = [
                edge4::lanes_of::<L>(e0, |e| m.edge_normal[e][0]),
                edge4::lanes_of::<L>(e0, |e| m.edge_normal[e][1]),
            ];
            let tan_delta = edge4::lanes_of::<L>(0, |j| self.friction(e0 + j, cells[j]).tan_delta);
            let speed = L::flux(
                &ph,
                normal,
                (&sa, (sa.bed, sa.tilt)),
                (&sb, (sb.bed, sb.tilt)),
                (tan_delta, edge4::lanes_of::<L>(e0, |e| self.dist[e])),
                empty,
                &mut out[i..i + w],
                &mut lim[i..i + w],
                false,
            );
            // [`edge_rate`] per lane, the running maximum per lane (as in
            // [`EdgeCtx::run_lanes`])
            let x = L::splat(3.0) * (edge4::lanes_of::<L>(e0, |e| m.edge_length[e]) * speed)
                / edge4::lanes_of::<L>(e0, |e| self.min_area[e]);
            let counted = L::mask_bits(empty).not().and(x.eq(x));
            rate_lanes = counted.select(rate_lanes.max_num(x), rate_lanes);
        }
        (start, rate_lanes.max_lanes())
    }
}

/// Everything the exchange limiter reads ([`TwoPhaseSolver::exchange_limiter`]).
#[derive(Clone, Copy)]
struct LimiterCtx<'a> {
    edge_lim: &'a [[f64; 2]],
    /// h_f at the start of the step
    hf: &'a [f64],
    area: &'a [f64],
    near: &'a [u8],
    /// the edges and the signed lengths ([`LaneLinks::edge`], [`LaneLinks::s`]; outward: −s)
    links: &'a LaneLinks,
    /// cells whose `near` bits do not meet these keep α = 1
    skip: u8,
    dt: f64,
    avx2: bool,
    /// [`TwoPhaseSolver::avx512`]
    avx512: bool,
    /// [`TwoPhaseSolver::prefetch`]
    prefetch: bool,
}

impl LimiterCtx<'_> {
    /// α of the cells `base..base + alpha.len()`.
    fn run(&self, base: usize, alpha: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            unsafe { self.run_avx512(base, alpha) };
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            unsafe { self.run_avx2(base, alpha) };
            return;
        }
        self.run_generic(base, alpha, 0);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_avx2(&self, base: usize, alpha: &mut [f64]) {
        use crate::solver::lanes::F4;
        let start = self.run_lanes::<F4>(base, alpha, 0);
        self.run_generic(base, alpha, start);
    }

    /// [`Self::run_avx2`] with eight-cell AVX-512 lanes first.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_avx512(&self, base: usize, alpha: &mut [f64]) {
        use crate::solver::lanes::F4;
        use crate::solver::lanes8::F8;
        let start8 = self.run_lanes::<F8>(base, alpha, 0);
        let start = self.run_lanes::<F4>(base, alpha, start8);
        self.run_generic(base, alpha, start);
    }

    /// α of cell `c`: outgoing top-fluid flux out(F_hf) and relative flux out(R) over the
    /// three edges, α = max(avail, 0)/out(R) where out(R) > avail = h_f A/dt − out(F_hf)
    /// (`max(avail, 0)` as `avail > 0 ? avail : +0`, the semantics of the lanes), else 1.
    #[inline(always)]
    fn alpha(&self, c: usize) -> f64 {
        if self.near[c] & self.skip == 0 {
            return 1.0;
        }
        let (mut out_f, mut out_r) = (0.0, 0.0);
        let ll = self.links;
        for k in 0..3 {
            // outward: +l where the cell is the first cell of the edge (−s, exact)
            let (e, s) = (ll.edge[k][c], -ll.s[k][c]);
            // SAFETY: the links index edges of the mesh; `edge_lim` has one value per edge
            let [q_hf, rel] = unsafe { *at(self.edge_lim, e as usize) };
            out_f += (s * q_hf).max(0.0);
            out_r += (s * rel).max(0.0);
        }
        if out_r > 0.0 {
            let avail = self.hf[c] * self.area[c] / self.dt - out_f;
            if out_r > avail {
                let avail = if avail > 0.0 { avail } else { 0.0 };
                return avail / out_r;
            }
        }
        1.0
    }

    #[inline(always)]
    fn run_generic(&self, base: usize, alpha: &mut [f64], start: usize) {
        for (i, a) in alpha.iter_mut().enumerate().skip(start) {
            *a = self.alpha(base + i);
        }
    }

    /// [`Self::run_generic`] from cell `from` on, `L::W` cells at a time (every branch of
    /// [`Self::alpha`] a per-lane select, the same IEEE operations in the same order: bitwise
    /// the scalar α) while whole groups remain; returns the first cell not done.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn run_lanes<L: edge4::EdgeLanes>(&self, base: usize, alpha: &mut [f64], from: usize) -> usize {
        let w = L::W;
        let mut start = from;
        while start + w <= alpha.len() {
            let i = start;
            start += w;
            let c = base + i;
            if self.prefetch {
                self.prefetch_cells(c, alpha, i);
            }
            let mut near = [false; 8];
            for (j, x) in near.iter_mut().enumerate().take(w) {
                *x = self.near[c + j] & self.skip != 0;
            }
            let out = &mut alpha[i..i + w];
            if !near.iter().any(|&x| x) {
                out.fill(1.0);
                continue;
            }
            edge4::exchange_alpha::<L>(self, c, &near[..w], out);
        }
        start
    }

    /// Prefetch for the lanes of the cells from `c` (`alpha[i]`) on, as in
    /// [`UpdateCtx::prefetch_cells`]: the limiter operands of the edges of the cells 48 ahead,
    /// the links, h_f and the areas 96 ahead, the output α 48 ahead for writing (Zen 5, 50k
    /// cells: 3.1–3.5 → 2.8–3.2 ns per cell at the quietest step, 4 alternated rounds).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn prefetch_cells(&self, c: usize, alpha: &[f64], i: usize) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0, _MM_HINT_T0};
        let read = |p: *const f64| {
            // SAFETY: a prefetch does not access memory (nor fault); wrapping arithmetic only
            unsafe { _mm_prefetch::<_MM_HINT_T0>(p as *const i8) }
        };
        let ll = self.links;
        if i + PREFETCH_RECORDS + 8 <= alpha.len() {
            let d = c + PREFETCH_RECORDS;
            for k in 0..3 {
                for &e in &ll.edge[k][d..d + 8] {
                    read(self.edge_lim.as_ptr().wrapping_add(e as usize) as *const f64);
                }
            }
            let o = alpha.as_ptr().wrapping_add(i + PREFETCH_RECORDS) as *const i8;
            // SAFETY: as `read`
            unsafe { _mm_prefetch::<_MM_HINT_ET0>(o) };
        }
        let d = c + PREFETCH_STREAMS;
        for k in 0..3 {
            read(ll.edge[k].as_ptr().wrapping_add(d) as *const f64);
            read(ll.s[k].as_ptr().wrapping_add(d));
        }
        read(self.hf.as_ptr().wrapping_add(d));
        read(self.area.as_ptr().wrapping_add(d));
    }
}

/// Where the cell update of the cells `base..base + diag.len()` writes: the nine conserved
/// arrays of the state (in the order of [`conserved`]), the diagnostics, shear numbers,
/// [`finish_cell`] flags and unclipped values of those cells (all of the same length).
struct CellsOut<'s> {
    base: usize,
    x: [&'s mut [f64]; 9],
    /// the fields of [`DiagFields`] in its order
    diag: [&'s mut [f64]; 5],
    /// [`TwoPhaseSolver::new_pe_bed`]
    pe_bed: &'s mut [f64],
    shear: &'s mut [f64],
    flag: &'s mut [u8],
    raw: &'s mut [[f64; 3]],
}

/// How far ahead of the cell update [`UpdateCtx::prefetch_cells`] fetches the edge records
/// (cells: six groups of eight; Zen 5, 50k cells, against four: 40–44 vs 41–61 ns per cell
/// at the quietest step).
const PREFETCH_RECORDS: usize = 48;
/// How far ahead [`UpdateCtx::prefetch_cells`] fetches the input streams (twice the record
/// distance: the record prefetch reads the edge indices fetched here).
const PREFETCH_STREAMS: usize = 96;
/// How far ahead [`UpdateCtx::prefetch_cells`] fetches the output lines for writing.
const PREFETCH_OUTPUTS: usize = 48;

/// Read-only context of the per-cell update.
struct UpdateCtx<'a> {
    m: &'a Mesh,
    /// 1/|T| per cell
    inv_area: &'a [f64],
    links: &'a [CellLink],
    /// [`TwoPhaseSolver::lane_links`]
    lane_links: &'a LaneLinks,
    near: &'a [u8],
    edge: &'a [EdgeRec],
    alpha: &'a [f64],
    prim: &'a [Prim],
    q0: &'a TwoPhaseState,
    /// [`TwoPhaseSolver::pe_bed`] (the last step's)
    pe_bed: &'a [f64],
    /// [`TwoPhaseSolver::pe_hm`]
    pe_hm: &'a [f64],
    statics: &'a TwoPhaseStatics,
    grad_b: &'a [[f64; 2]],
    ph: Physics,
    params: &'a TwoPhaseParams,
    dry: f64,
    dt: f64,
    /// run the AVX2 copy of [`Self::run_cells`]
    avx2: bool,
    /// run the AVX-512 copy ([`TwoPhaseSolver::avx512`])
    avx512: bool,
    /// [`TwoPhaseSolver::prefetch`]
    prefetch: bool,
}

/// The material state of a mixture column entering its basal closure: h_m, φ, tan δ, the
/// hydrostatic solid pressure, the drag β and the excess-pressure factor of (4.15).
#[derive(Debug, Clone, Copy)]
struct BedMaterial {
    hm: f64,
    phi: f64,
    tan_delta: f64,
    p_hydro: f64,
    beta: f64,
    excess: f64,
}

/// Basal state of the mixture for the friction: (p_fm^e)|b, tan δ_eff, p_s|b.
#[derive(Debug, Clone, Copy)]
struct BedClosure {
    p_e_b: f64,
    tan_eff: f64,
    p_s_b: f64,
}

impl UpdateCtx<'_> {
    /// The shear-rate independent part of the basal closure of cell `c` with volumes
    /// (sol, mw).
    #[inline(always)]
    fn bed_material(&self, c: usize, sol: f64, mw: f64) -> BedMaterial {
        let ph = &self.ph;
        let cl = &self.params.closures;
        let hm = sol + mw;
        let phi = if hm > 0.0 { sol / hm } else { 0.0 };
        let tan_delta = self.statics.tan_delta[c];
        let p_hydro = phi * (ph.rho_s - ph.rho_f) * ph.g_n * hm;
        let pore = ph.has_fluid && mw > 1e-12 * hm && sol > 1e-12 * hm;
        let beta = if ph.drag && pore {
            let kappa = self.statics.permeability_factor[c] * cl.permeability(phi);
            ((1.0 - phi) * (1.0 - phi) * cl.eta_f / kappa).min(f64::MAX)
        } else {
            0.0
        };
        let excess = if beta > 0.0 {
            bed_excess_pressure_factor(beta, phi, hm)
        } else {
            0.0
        };
        BedMaterial {
            hm,
            phi,
            tan_delta,
            p_hydro,
            beta,
            excess,
        }
    }

    /// The basal closure of a mixture ([`Self::bed_material`]) at shear rate γ̇ (case (I)).
    #[inline(always)]
    fn bed_closure(&self, b: &BedMaterial, gd: f64) -> BedClosure {
        let ph = &self.ph;
        let cl = &self.params.closures;
        let BedMaterial {
            hm,
            phi,
            tan_delta,
            p_hydro,
            beta,
            excess,
        } = *b;
        let k = cl.dilatancy_k;
        let (p_e_b, tan_eff) = match ph.dilatancy {
            Dilatancy::Off => (0.0, tan_delta),
            Dilatancy::A => {
                let st = closure_a(cl, p_hydro, excess, gd, phi, tan_delta);
                (st.p_e_b, st.tan_delta_eff)
            }
            Dilatancy::B(law) => {
                let phi_c = critical_fraction_closure_b(&law, phi, ph.rho_s, ph.rho_f, ph.g_n, hm)
                    .max(self.params.min_critical_fraction);
                let rate = k * gd * (phi - phi_c);
                (-excess * rate, tan_delta + k * (phi - phi_c))
            }
            Dilatancy::C { law, k_p } => {
                if gd > 0.0 {
                    let rate = dilatancy_rate_closure_c(
                        k_p,
                        gd,
                        law.pressure(phi),
                        0.5 * p_hydro,
                        beta,
                        phi,
                        hm,
                        0.0,
                        0.0,
                    );
                    (-excess * rate, tan_delta + rate / gd)
                } else {
                    (0.0, tan_delta)
                }
            }
        };
        BedClosure {
            p_e_b,
            tan_eff,
            p_s_b: p_hydro - p_e_b,
        }
    }

    /// The cell update ([`Self::finished_generic`]) of the cells of `out`; returns the OR of their
    /// [`finish_cell`] flags.
    fn run_cells(&self, out: CellsOut<'_>) -> u8 {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is set only where the CPU was detected to support AVX2,
            // AVX-512F and AVX-512VL.
            return unsafe { self.run_cells_avx512(out) };
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU was detected to support AVX2.
            return unsafe { self.run_cells_avx2(out) };
        }
        self.run_cells_body::<0>(out)
    }

    /// [`Self::run_cells_body`] on four lanes, compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn run_cells_avx2(&self, out: CellsOut<'_>) -> u8 {
        self.run_cells_body::<4>(out)
    }

    /// [`Self::run_cells_body`] on eight lanes (then four), compiled with AVX-512F/VL enabled
    /// ([`TwoPhaseSolver::avx512`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,avx512f,avx512vl")]
    unsafe fn run_cells_avx512(&self, out: CellsOut<'_>) -> u8 {
        self.run_cells_body::<8>(out)
    }

    /// The cell loop. With `W` = 4 (the AVX2 copy) or 8 (the AVX-512 copy), groups of `W`
    /// mixture cells take the lane update of [`cell4::cells_lanes`] (bitwise the scalar one;
    /// lanes that leave its case are redone by the scalar update): eight-cell groups first
    /// where `W` = 8, four-cell groups where an eight-cell group has a cell without mixture or
    /// fewer than eight cells remain; the rest (and every cell with `W` = 0) scalar.
    #[inline(always)]
    fn run_cells_body<const W: usize>(&self, mut out: CellsOut<'_>) -> u8 {
        let n = out.shear.len();
        let mut flags = 0;
        let mut start = 0;
        #[cfg(target_arch = "x86_64")]
        if W >= 4 && cell4::lanes_apply(self) {
            let base = out.base;
            let near = &self.near[base..base + n];
            let mixture = |i: usize, w: usize| near[i..i + w].iter().all(|&x| x & OCC_MIXTURE != 0);
            while start + 4 <= n {
                let i = start;
                if self.prefetch {
                    self.prefetch_cells(&out, i);
                }
                if W == 8 && i + 8 <= n && mixture(i, 8) {
                    start += 8;
                    // SAFETY: cells base + i .. base + i + 8 exist (i + 8 <= n), the arrays
                    // have one value per cell or edge ([`TwoPhaseSolver::check_lengths`]), and
                    // `W` = 8 only in the AVX-512 copy of the loop
                    let r =
                        unsafe { cell4::cells_lanes::<crate::solver::lanes8::F8>(self, base + i) };
                    flags |= self.put_lanes(&mut out, i, 8, &r);
                    continue;
                }
                start += 4;
                if !mixture(i, 4) {
                    for j in i..i + 4 {
                        flags |= self.put_scalar(&mut out, j);
                    }
                    continue;
                }
                // SAFETY: as above (i + 4 <= n), AVX2 in both lane copies
                let r = unsafe { cell4::cells_lanes::<crate::solver::lanes::F4>(self, base + i) };
                flags |= self.put_lanes(&mut out, i, 4, &r);
            }
        }
        for i in start..n {
            flags |= self.put_scalar(&mut out, i);
        }
        flags
    }

    /// Prefetch for the lane update of the cells from `out.base + i` on: the three edge
    /// records of each of eight cells [`PREFETCH_RECORDS`] ahead (two lines each), one line of
    /// each input stream [`PREFETCH_STREAMS`] ahead (the links slot by slot, among them the
    /// edge indices that the record prefetch reads later, the start-of-step state, the
    /// per-cell operands; eight values per line) with the cells' primitive records and bed
    /// gradients, and, for writing, one line of each output stream [`PREFETCH_OUTPUTS`] ahead.
    /// The cell update reads about thirty streams and writes seventeen, more than the hardware
    /// prefetchers follow: on meshes larger than the last-level cache every group waited for
    /// its lines, and the stores of the outputs filled the store buffer (Zen 5, one thread, 50k
    /// cells: 110 → about 40–50 ns per cell at the quietest step; docs/performance.md §7).
    /// No-op past the end.
    #[inline(always)]
    fn prefetch_cells(&self, out: &CellsOut<'_>, i: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_ET0, _MM_HINT_T0};
            // SAFETY: a prefetch does not access memory (nor fault); the addresses are
            // computed with wrapping arithmetic only
            let read = |p: *const f64| unsafe { _mm_prefetch::<_MM_HINT_T0>(p as *const i8) };
            let ll = &self.lane_links;
            if i + PREFETCH_RECORDS + 8 <= out.shear.len() {
                let c = out.base + i + PREFETCH_RECORDS;
                for k in 0..3 {
                    for &e in &ll.edge[k][c..c + 8] {
                        let p = self.edge.as_ptr().wrapping_add(e as usize) as *const f64;
                        read(p);
                        read(p.wrapping_add(8));
                    }
                }
            }
            if i + PREFETCH_STREAMS + 8 > out.shear.len() {
                return;
            }
            let c = out.base + i + PREFETCH_STREAMS;
            for k in 0..3 {
                read(ll.edge[k].as_ptr().wrapping_add(c) as *const f64);
                read(ll.nb[k].as_ptr().wrapping_add(c) as *const f64);
                read(ll.s[k].as_ptr().wrapping_add(c));
            }
            let operands = [
                self.alpha,
                self.pe_hm,
                self.pe_bed,
                self.inv_area,
                &self.statics.tan_delta,
                &self.statics.permeability_factor,
            ];
            for x in self.q0.fields().into_iter().chain(operands) {
                read(x.as_ptr().wrapping_add(c));
            }
            // twelve lines of primitive records, two of bed gradients
            let p = self.prim.as_ptr().wrapping_add(c) as *const f64;
            for l in 0..12 {
                read(p.wrapping_add(8 * l));
            }
            let g = self.grad_b.as_ptr().wrapping_add(c) as *const f64;
            read(g);
            read(g.wrapping_add(8));
            let j = i + PREFETCH_OUTPUTS;
            let write = |p: *const f64| {
                // SAFETY: as `read`
                unsafe { _mm_prefetch::<_MM_HINT_ET0>(p as *const i8) }
            };
            for x in out
                .x
                .iter()
                .chain(&out.diag)
                .chain([&out.pe_bed, &out.shear])
            {
                write(x.as_ptr().wrapping_add(j));
            }
        }
    }

    /// The scalar update of cell `out.base + i` ([`Self::finished_generic`]) into `out`;
    /// returns its [`finish_cell`] flags.
    #[inline(always)]
    fn put_scalar(&self, out: &mut CellsOut<'_>, i: usize) -> u8 {
        let (o, d, sh, fl) = self.finished_generic(out.base + i, &mut out.raw[i]);
        for (x, v) in out.x.iter_mut().zip(o) {
            x[i] = v;
        }
        out.pe_bed[i] = d.p_e_b;
        for (x, v) in out.diag.iter_mut().zip(DiagFields::values(&d)) {
            x[i] = v;
        }
        out.shear[i] = sh;
        out.flag[i] = fl;
        fl
    }

    /// The lane results `r` of the `w` cells from `out.base + i` into `out`, then the scalar
    /// update of the lanes that left the lane case; returns the OR of those cells' flags.
    #[inline(always)]
    fn put_lanes(&self, out: &mut CellsOut<'_>, i: usize, w: usize, r: &cell4::Cells) -> u8 {
        for (x, v) in out.x.iter_mut().zip(&r.o) {
            x[i..i + w].copy_from_slice(&v[..w]);
        }
        out.shear[i..i + w].copy_from_slice(&r.shear[..w]);
        out.pe_bed[i..i + w].copy_from_slice(&r.diag[0][..w]);
        for (x, v) in out.diag.iter_mut().zip(&r.diag[1..]) {
            x[i..i + w].copy_from_slice(&v[..w]);
        }
        for j in 0..w {
            out.flag[i + j] = (r.limited >> j & 1) * FINISH_LIMITED;
        }
        let mut flags = 0;
        let mut back = r.fallback;
        while back != 0 {
            let j = back.trailing_zeros() as usize;
            back &= back - 1;
            flags |= self.put_scalar(out, i + j);
        }
        flags
    }

    /// The new values of cell `c` after the positivity check and the dry-layer cleanup
    /// ([`finish_cell`], the values before clipping into `raw`), its diagnostics, the shear
    /// number F of the new values and the [`finish_cell`] flags.
    #[inline(always)]
    fn finished_generic(&self, c: usize, raw: &mut [f64; 3]) -> ([f64; 9], CellDiag, f64, u8) {
        let ph = &self.ph;
        let dry = self.dry;
        if ph.fast_paths && self.near[c] & OCC_MATERIAL == 0 && dry >= 0.0 {
            // empty cell with empty neighbours: the empty state, nothing to check
            return ([0.0; 9], CellDiag::default(), 0.0, 0);
        }
        let (mut o, diag) = self.cell(c);
        let q0 = self.q0;
        let flag = finish_cell(&mut o, q0.sol[c] + q0.mw[c] + q0.hf[c], dry, raw)
            | diag.limited as u8 * FINISH_LIMITED;
        let shear = if ph.has_fluid {
            shear_of(&o, ph, dry)
        } else {
            0.0
        };
        (o, diag, shear, flag)
    }

    /// [`Self::cell`] for a cell with no mixture in it or next to it: every mixture flux and
    /// R through its edges is zero, h_m stays 0, and the update is the shallow-water path of
    /// the general code for the top layer (the same arithmetic, with the zero mixture terms
    /// kept where they could change a signed zero, so bitwise the same result).
    #[inline(always)]
    fn cell_top(&self, c: usize) -> ([f64; 9], CellDiag) {
        let m = self.m;
        let ph = &self.ph;
        let dt = self.dt;
        let q0 = self.q0;
        let lk = &self.links[c];
        let mut d_hf = 0.0f64;
        let mut d_fu = [0.0f64; 2];
        let mut f_col = [0.0f64; 2];
        for k in 0..3 {
            let e = lk.edges[k] as usize;
            // SAFETY: as in [`Self::cell`]
            let r = unsafe { at(self.edge, e) };
            let n = lk.n[k];
            let first = lk.is_first(k);
            let s = lk.s[k]; // sign for "into the cell"
            let side = if first { 0 } else { 1 };
            d_hf += s * r.q[FLUX_HF];
            d_fu[0] += s * r.q[7];
            d_fu[1] += s * r.q[8];
            let pc = r.p_col_side[side];
            f_col[0] += s * pc * n[0];
            f_col[1] += s * pc * n[1];
        }
        let inv = 1.0 / m.cell_area[c];
        // the gathered mixture fluxes (exactly +0) as the general path scales them
        let zero = 0.0 * inv;
        let sol = q0.sol[c] + dt * zero;
        let mw = q0.mw[c] + dt * zero;
        let hf = q0.hf[c] + dt * (d_hf * inv);
        let (s0, w0, h0) = (q0.sol[c], q0.mw[c], q0.hf[c]);
        let col0 = s0 + w0 + h0;
        let (a_s, a_w, a_f) = if col0 > 0.0 {
            (ph.rho_ratio * s0 / col0, w0 / col0, h0 / col0)
        } else {
            (0.0, 0.0, 0.0)
        };
        let mut sv = [0.0; 2];
        let mut wu = [0.0; 2];
        let mut fu = [0.0; 2];
        for k in 0..2 {
            let fc = f_col[k] * inv;
            sv[k] = q0.sv[k][c] + dt * (zero + a_s * fc + zero);
            wu[k] = q0.wu[k][c] + dt * (zero + a_w * fc);
            fu[k] = q0.fu[k][c] + dt * (d_fu[k] * inv + a_f * fc);
        }
        sv[0] -= dt * ph.reduced * ph.g_t * sol;
        let n_m = self.statics.manning[c];
        if n_m > 0.0 && hf > self.dry {
            let speed = (fu[0] * fu[0] + fu[1] * fu[1]).sqrt() / hf;
            let k = 1.0 / (1.0 + dt * self.params.g * n_m * n_m * speed / hf.powf(4.0 / 3.0));
            fu[0] *= k;
            fu[1] *= k;
        }
        let diag = CellDiag {
            v_f: -zero,
            limited: self.alpha[c] < 1.0,
            ..Default::default()
        };
        (
            [sol, mw, hf, sv[0], sv[1], wu[0], wu[1], fu[0], fu[1]],
            diag,
        )
    }

    /// New conserved values of cell `c` and its diagnostics.
    #[inline(always)]
    fn cell(&self, c: usize) -> ([f64; 9], CellDiag) {
        let m = self.m;
        // the cell and all its neighbours are empty: every flux through its edges is zero
        // and its update is the empty state ("a dry cell costs next to nothing")
        if self.near[c] & OCC_MATERIAL == 0 {
            return ([0.0; 9], CellDiag::default());
        }
        if self.ph.fast_paths && self.near[c] & OCC_MIXTURE == 0 && !(0.0 > self.dry) {
            return self.cell_top(c);
        }
        let ph = &self.ph;
        let dt = self.dt;
        // SAFETY: `c` is a cell of the mesh and every per-cell array has one value per cell
        // ([`TwoPhaseSolver::check_lengths`])
        let (area, p0, alpha_c, pe_bed_c, lk, q, gb, tan_delta, perm, n_m) = unsafe {
            (
                *at(&m.cell_area, c),
                at(self.prim, c),
                *at(self.alpha, c),
                *at(self.pe_bed, c),
                at(self.links, c),
                conserved(self.q0, c),
                *at(self.grad_b, c),
                *at(&self.statics.tan_delta, c),
                *at(&self.statics.permeability_factor, c),
                *at(&self.statics.manning, c),
            )
        };
        // --- gather of the edge fluxes
        let mut d = [0.0f64; 9];
        let mut f_col = [0.0f64; 2];
        let mut f_sol = [0.0f64; 2];
        let mut div_rel = 0.0;
        let mut grad_pe = [0.0f64; 2];
        let mut limited = alpha_c < 1.0;
        // SAFETY: as above
        let pe_c = unsafe { *at(self.pe_hm, c) };
        for k in 0..3 {
            let e = lk.edges[k] as usize;
            let nb = lk.nb[k] as usize;
            // SAFETY: the links index the solver's own per-edge and per-cell arrays
            // ([`TwoPhaseSolver::check_lengths`])
            let (r, alpha_nb, pe_nb) =
                unsafe { (at(self.edge, e), *at(self.alpha, nb), *at(self.pe_hm, nb)) };
            let n = lk.n[k];
            let first = lk.is_first(k);
            let s = lk.s[k]; // sign for "into the cell"
            let side = if first { 0 } else { 1 };
            // relative flux, limited by its donor (the first cell of the edge if R > 0)
            let rel = if r.rel != 0.0 {
                let a = if (r.rel > 0.0) == first {
                    alpha_c
                } else if lk.boundary & (1 << k) != 0 {
                    1.0
                } else {
                    alpha_nb
                };
                a * r.rel
            } else {
                0.0
            };
            // the top layer also receives the limited relative flux
            let mut fx = r.q;
            fx[FLUX_HF] += rel;
            for (dj, fj) in d.iter_mut().zip(fx) {
                *dj += s * fj;
            }
            div_rel -= s * rel;
            let pc = r.p_col_side[side];
            let ps = r.p_sol_side[side];
            f_col[0] += s * pc * n[0];
            f_col[1] += s * pc * n[1];
            f_sol[0] += s * ps * n[0];
            f_sol[1] += s * ps * n[1];
            // Green–Gauss gradient of h_m p̄_e (previous step), outward normal
            let pe_e = 0.5 * (pe_c + pe_nb);
            grad_pe[0] -= s * pe_e * n[0];
            grad_pe[1] -= s * pe_e * n[1];
        }
        let inv = 1.0 / area;
        let sol = q[0] + dt * (d[0] * inv);
        let mut mw = q[1] + dt * (d[1] * inv);
        let mut hf = q[2] + dt * (d[2] * inv);
        let div_rel = div_rel * inv;
        let (s0, w0, h0) = (q[0], q[1], q[2]);
        let col0 = s0 + w0 + h0;
        let mut sv = [0.0; 2];
        let mut wu = [0.0; 2];
        let mut fu = [0.0; 2];
        for k in 0..2 {
            let fc = f_col[k] * inv;
            let (a_s, a_w, a_f) = if col0 > 0.0 {
                (ph.rho_ratio * s0 / col0, w0 / col0, h0 / col0)
            } else {
                (0.0, 0.0, 0.0)
            };
            sv[k] = q[3 + k] + dt * (d[3 + k] * inv + a_s * fc + f_sol[k] * inv);
            wu[k] = q[5 + k] + dt * (d[5 + k] * inv + a_w * fc);
            fu[k] = q[7 + k] + dt * (d[7 + k] * inv + a_f * fc);
        }
        let mut diag = CellDiag::default();
        let hm0 = p0.hm;
        let hm_new = sol + mw;
        let has_mixture = hm_new > self.dry || hm0 > self.dry;
        if !has_mixture {
            // shallow-water path (no closure, no friction on the top layer)
            // the slope gravity of the column is in the pressure (bed b + b̃); the solid's
            // reduced part −(1−ρ_f/ρ_s) g sinθ stays explicit (on the post-flux volume)
            sv[0] -= dt * ph.reduced * ph.g_t * sol;
            // Manning friction of the top fluid on the bed, implicit:
            // (h u)_new = (h u)* / (1 + dt g n² |u| / h^{4/3})
            if n_m > 0.0 && hf > self.dry {
                let speed = (fu[0] * fu[0] + fu[1] * fu[1]).sqrt() / hf;
                let k = 1.0 / (1.0 + dt * self.params.g * n_m * n_m * speed / hf.powf(4.0 / 3.0));
                fu[0] *= k;
                fu[1] *= k;
            }
            diag.v_f = -div_rel;
            diag.limited = limited;
            return (
                [sol, mw, hf, sv[0], sv[1], wu[0], wu[1], fu[0], fu[1]],
                diag,
            );
        }
        // --- explicit sources: slope gravity (on the post-flux solid volume, the volume the
        // implicit friction acts on) and the excess-pore-pressure force (4.14)
        sv[0] -= dt * ph.reduced * ph.g_t * sol;
        if ph.has_fluid {
            let fluid = 1.0 - p0.phi;
            for k in 0..2 {
                // h_m (1−φ) ∇̄p_e = (1−φ)(∇(h_m p̄_e) + p_e|b ∇b), per unit area (N/m²·m)
                let force = fluid * (grad_pe[k] * inv + pe_bed_c * gb[k]);
                sv[k] += dt * force / ph.rho_s;
                wu[k] -= dt * force / ph.rho_f;
            }
        }
        // --- dilatancy (implicit in φ) and the exchange with the top layer
        let speed0 = (p0.v[0] * p0.v[0] + p0.v[1] * p0.v[1]).sqrt();
        let cl = &self.params.closures;
        let hm = sol + mw;
        let phi = if hm > 0.0 { sol / hm } else { 0.0 };
        let gd = if hm > self.dry {
            cl.shear_rate(speed0, hm)
        } else {
            0.0
        };
        let fluid = 1.0 - phi;
        let pore = ph.has_fluid && mw > 1e-12 * hm && sol > 1e-12 * hm;
        let beta = if ph.drag && pore {
            let kappa = perm * cl.permeability(phi);
            (fluid * fluid * cl.eta_f / kappa).min(f64::MAX)
        } else {
            0.0
        };
        let p_hydro = phi * (ph.rho_s - ph.rho_f) * ph.g_n * hm;
        let excess = if pore && beta > 0.0 {
            bed_excess_pressure_factor(beta, phi, hm)
        } else {
            0.0
        };
        // the material before the dilatancy step (reused by the friction if mw is unchanged)
        let material0 = BedMaterial {
            hm,
            phi,
            tan_delta,
            p_hydro,
            beta,
            excess,
        };
        let mw0 = mw;
        let mut phi_new = phi;
        let mut rate = 0.0; // Φ
        let mut p_e_b = 0.0;
        let mut tan_eff = tan_delta;
        if gd > 0.0 && sol > 0.0 {
            let k = cl.dilatancy_k;
            match ph.dilatancy {
                Dilatancy::Off => {}
                Dilatancy::A => {
                    let st = closure_a(cl, p_hydro, excess, gd, phi, tan_delta);
                    let phi_c = st.phi_ceq.max(self.params.min_critical_fraction);
                    phi_new = implicit_fraction(phi, k * gd, phi_c, dt);
                    p_e_b = st.p_e_b;
                    tan_eff = st.tan_delta_eff;
                    rate = st.dilatancy;
                }
                Dilatancy::B(law) => {
                    let phi_c =
                        critical_fraction_closure_b(&law, phi, ph.rho_s, ph.rho_f, ph.g_n, hm);
                    let phi_c = phi_c.max(self.params.min_critical_fraction);
                    phi_new = implicit_fraction(phi, k * gd, phi_c, dt);
                    rate = k * gd * (phi - phi_c);
                    p_e_b = -excess * rate;
                    tan_eff = tan_delta + k * (phi - phi_c);
                }
                Dilatancy::C { law, k_p } => {
                    let mean_h = 0.5 * p_hydro;
                    let f = |x: f64| {
                        dilatancy_rate_closure_c(
                            k_p,
                            gd,
                            law.pressure(x),
                            0.5 * x * (ph.rho_s - ph.rho_f) * ph.g_n * hm,
                            beta,
                            x,
                            hm,
                            0.0,
                            0.0,
                        )
                    };
                    rate = dilatancy_rate_closure_c(
                        k_p,
                        gd,
                        law.pressure(phi),
                        mean_h,
                        beta,
                        phi,
                        hm,
                        0.0,
                        0.0,
                    );
                    // one linearised backward-Euler step of ∂tφ = −φΦ(φ)
                    let eps = 1e-7;
                    let dphi_rate = (f(phi + eps) - f(phi - eps)) / (2.0 * eps);
                    let jac = 1.0 + dt * (rate + phi * dphi_rate);
                    phi_new = if jac > 0.0 {
                        (phi - dt * phi * rate / jac).clamp(0.0, 1.0)
                    } else {
                        phi / (1.0 + dt * rate.max(0.0))
                    };
                    p_e_b = -excess * rate;
                    // tan ψ = Φ/γ̇ (2.19)
                    tan_eff = tan_delta + rate / gd;
                }
            }
        }
        let mut dmw = 0.0;
        if phi_new != phi && phi_new > 0.0 {
            let target = sol / phi_new - sol; // pore volume after the change
            dmw = target - mw;
            if ph.has_fluid && dmw > hf {
                dmw = hf;
                limited = true;
            }
            mw += dmw;
            hf -= dmw;
            if !ph.has_fluid {
                hf = 0.0;
            }
        }
        let hm = sol + mw;
        let phi = if hm > 0.0 { sol / hm } else { 0.0 };
        let dil_rate = if hm0 > 0.0 { dmw / (dt * hm0) } else { 0.0 };
        // --- interface momentum transfer −ρ_f V_f (u+u_f)/2, V_f = −h_mΦ − ∇·R
        let v_f = -dmw / dt - div_rel;
        if ph.has_fluid {
            let uf_ref = if h0 > self.dry { p0.uf } else { p0.u };
            for k in 0..2 {
                let t = dt * v_f * 0.5 * (p0.u[k] + uf_ref[k]);
                wu[k] -= t;
                fu[k] += t;
            }
        }
        // --- implicit drag, fluid frictions, viscous and Coulomb friction. The Coulomb
        // threshold τ(|v|) = (tan δ_eff)₊ (p_s|b)₊ depends on the new solid speed through γ̇ in
        // the dilatancy closure and the excess pore pressure (4.15): that feedback is stiff
        // (its rate ~ tanδ K γ̇' βh_m/(ρ_sφ(1−φ)²) reaches 10⁴ s⁻¹ in the §5 data), so it is
        // evaluated at the end-of-step speed (backward Euler, scalar root in |v|).
        // the friction's material: the same as before unless the dilatancy changed mw
        let material = if ph.coulomb && sol > 0.0 {
            if mw.to_bits() == mw0.to_bits() {
                material0
            } else {
                self.bed_material(c, sol, mw)
            }
        } else {
            material0 // not used
        };
        let bed_at = |speed: f64| {
            let gd = if hm > self.dry && sol > 0.0 {
                cl.shear_rate(speed, hm)
            } else {
                0.0
            };
            self.bed_closure(&material, gd)
        };
        let friction_of = |b: &BedClosure| {
            if ph.coulomb {
                b.tan_eff.max(0.0) * b.p_s_b.max(0.0)
            } else {
                0.0
            }
        };
        let mut bed = if ph.coulomb && sol > 0.0 {
            bed_at(0.0)
        } else {
            BedClosure {
                p_e_b,
                tan_eff,
                p_s_b: phi * (ph.rho_s - ph.rho_f) * ph.g_n * hm - p_e_b,
            }
        };
        let velocity_dependent = ph.coulomb && sol > 0.0 && ph.dilatancy != Dilatancy::Off;
        let tau = friction_of(&bed);
        // the solid velocity of momentum p, mass mm, with the friction impulse at the new speed
        let mut solve_v = |p: [f64; 2], mm: f64| -> [f64; 2] {
            if !velocity_dependent {
                return coulomb(p, mm, dt * tau);
            }
            if !(mm > 0.0) || below_threshold(p, dt * tau) {
                return [0.0, 0.0];
            }
            let pn = p[0].hypot(p[1]);
            if pn <= dt * tau {
                return [0.0, 0.0];
            }
            let f = |s: f64| {
                let b = bed_at(s);
                (mm * s + dt * friction_of(&b) - pn, b)
            };
            let (mut lo, mut hi) = (0.0, pn / mm);
            let (mut f_lo, mut f_hi) = (dt * tau - pn, f(hi).0);
            let mut s_new = hi;
            if f_hi > 0.0 {
                // Illinois regula falsi on the bracket [lo, hi]
                let mut side = 0;
                for _ in 0..100 {
                    s_new = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
                    let fs = f(s_new).0;
                    if fs.abs() <= 1e-13 * pn || hi - lo <= 1e-14 * hi {
                        break;
                    }
                    if fs < 0.0 {
                        lo = s_new;
                        f_lo = fs;
                        if side == -1 {
                            f_hi *= 0.5;
                        }
                        side = -1;
                    } else {
                        hi = s_new;
                        f_hi = fs;
                        if side == 1 {
                            f_lo *= 0.5;
                        }
                        side = 1;
                    }
                }
            }
            bed = f(s_new).1;
            [p[0] / pn * s_new, p[1] / pn * s_new]
        };
        let (ms, mwm, mf) = (ph.rho_s * sol, ph.rho_f * mw, ph.rho_f * hf);
        let a = dt * beta * hm;
        let slip_i = {
            let du = [p0.uf[0] - p0.u[0], p0.uf[1] - p0.u[1]];
            (du[0] * du[0] + du[1] * du[1]).sqrt()
        };
        let speed_u = (p0.u[0] * p0.u[0] + p0.u[1] * p0.u[1]).sqrt();
        let ki = if ph.has_fluid && hf > self.dry {
            dt * self.params.k_i.coefficient(ph.rho_f, slip_i)
        } else {
            0.0
        };
        let kb = if ph.has_fluid {
            dt * self.params.k_b.coefficient(ph.rho_f, speed_u)
        } else {
            0.0
        };
        let cv = if ph.viscous && hm > self.dry {
            dt * cl.k1 * cl.eta_f * cl.shear_rate_factor / hm
        } else {
            0.0
        };
        // momenta (kg m⁻¹ s⁻¹) before the implicit step
        let ps_star = [ph.rho_s * sv[0], ph.rho_s * sv[1]];
        let pw_star = [ph.rho_f * wu[0], ph.rho_f * wu[1]];
        let pf_star = [ph.rho_f * fu[0], ph.rho_f * fu[1]];
        // top fluid coupled to the pore fluid by k_i: effective coefficient κ and the part of
        // the top momentum that enters the pore-fluid equation
        let kappa = if ph.infinite_ki {
            mf
        } else if mf + ki > 0.0 {
            ki * mf / (mf + ki)
        } else {
            0.0
        };
        let uf_star = |k: usize| if mf > 0.0 { pf_star[k] / mf } else { 0.0 };
        let v: [f64; 2];
        let mut u = [0.0; 2];
        let mut uf = [0.0; 2];
        if ph.infinite_drag || (ms > 0.0 && mwm > 0.0 && a.is_infinite()) {
            // u = v: one momentum balance for the mixture
            let mm = ms + mwm + kappa + kb + cv;
            let p = [
                ps_star[0] + pw_star[0] + kappa * uf_star(0),
                ps_star[1] + pw_star[1] + kappa * uf_star(1),
            ];
            v = solve_v(p, mm);
            u = v;
        } else if ms > 0.0 {
            let dd = mwm + a + kappa + kb;
            let (gain, pw) = if dd > 0.0 {
                (
                    a * (mwm + kappa + kb) / dd,
                    [
                        a * (pw_star[0] + kappa * uf_star(0)) / dd,
                        a * (pw_star[1] + kappa * uf_star(1)) / dd,
                    ],
                )
            } else {
                (0.0, [0.0, 0.0])
            };
            let mm = ms + gain + cv;
            v = solve_v([ps_star[0] + pw[0], ps_star[1] + pw[1]], mm);
            if dd > 0.0 {
                for k in 0..2 {
                    u[k] = (pw_star[k] + kappa * uf_star(k) + a * v[k]) / dd;
                }
            } else {
                u = v;
            }
        } else {
            // no solid: the pore fluid alone (v := u)
            let dd = mwm + kappa + kb;
            if dd > 0.0 {
                for k in 0..2 {
                    u[k] = (pw_star[k] + kappa * uf_star(k)) / dd;
                }
            }
            v = u;
        }
        if mf > 0.0 {
            if ph.infinite_ki {
                uf = u;
            } else {
                for k in 0..2 {
                    uf[k] = (pf_star[k] + ki * u[k]) / (mf + ki);
                }
            }
        }
        if ph.has_fluid {
            for k in 0..2 {
                wu[k] = mw * u[k];
                fu[k] = if ki == 0.0 && !ph.infinite_ki {
                    fu[k]
                } else {
                    hf * uf[k]
                };
            }
        } else {
            wu = [mw * v[0], mw * v[1]];
            fu = [0.0, 0.0];
        }
        if ms > 0.0 {
            sv = [sol * v[0], sol * v[1]];
        }
        diag = CellDiag {
            p_e_b: bed.p_e_b,
            p_e_mean: 2.0 / 3.0 * bed.p_e_b,
            p_s_b: bed.p_s_b,
            tan_delta_eff: bed.tan_eff,
            v_f,
            dilatancy: if rate != 0.0 { rate } else { dil_rate },
            hm_phi: dmw / dt,
            limited,
        };
        (
            [sol, mw, hf, sv[0], sv[1], wu[0], wu[1], fu[0], fu[1]],
            diag,
        )
    }
}

/// Closure (A) (4.52) coupled to case (I) at the bed: the basal state of a mixture of fraction
/// φ with hydrostatic solid pressure `p_hydro`, excess-pressure factor `excess` (4.15) and shear
/// rate γ̇ (the quadratic of [`crate::closures::closure_a_bed_state`] with this scene's K,
/// φ_c^stat, K₂, η_f).
#[inline]
fn closure_a(
    cl: &ClosureParams,
    p_hydro: f64,
    excess: f64,
    gamma_dot: f64,
    phi: f64,
    tan_delta: f64,
) -> crate::closures::BedState {
    crate::closures::closure_a_bed_state(
        p_hydro,
        excess,
        cl.dilatancy_k,
        gamma_dot,
        phi,
        cl.phi_c_stat,
        cl.k2,
        cl.eta_f,
        tan_delta,
    )
}

/// Backward-Euler step of ∂tφ = −φ·r(φ − φ_c) linearised as φ' − φ = −dt r φ (φ' − φ_c):
/// a convex combination of φ and φ_c (no overshoot, φ stays in [min, max] of both).
#[inline]
fn implicit_fraction(phi: f64, r: f64, phi_c: f64, dt: f64) -> f64 {
    let w = dt * r * phi;
    let phi_c = phi_c.clamp(0.0, 1.0);
    (phi + w * phi_c) / (1.0 + w)
}

/// Whether |p| = `p[0].hypot(p[1])` ≤ `threshold` is certain without the `hypot` call:
/// √(p₀² + p₁²) is within a few ulp of `hypot` where p₀² + p₁² is a normal number, so a
/// margin of 10⁻¹² decides every case but the near-ties (those return false and are decided by
/// `hypot`, so the result is exactly that of the `hypot` test).
#[inline(always)]
fn below_threshold(p: [f64; 2], threshold: f64) -> bool {
    if p[0] == 0.0 && p[1] == 0.0 {
        return 0.0 <= threshold;
    }
    let n2 = p[0] * p[0] + p[1] * p[1];
    n2 > 1e-290 && n2 < 1e290 && n2.sqrt() * (1.0 + 1e-12) < threshold
}

/// Set-valued Coulomb step: v = max(0, 1 − J/|P|) P/M, with J = dt τ the friction impulse.
#[inline]
fn coulomb(p: [f64; 2], mass: f64, impulse: f64) -> [f64; 2] {
    if !(mass > 0.0) {
        return [0.0, 0.0];
    }
    let norm = (p[0] * p[0] + p[1] * p[1]).sqrt();
    if norm <= impulse {
        return [0.0, 0.0];
    }
    let f = (1.0 - impulse / norm) / mass;
    [p[0] * f, p[1] * f]
}

/// Checkpoint support: the per-cell diagnostics of the last step (p_e|b and p̄_e enter the
/// next step's (4.14) force explicitly, so an exact resume needs them).
impl TwoPhaseSolver<'_> {
    /// Number of values per cell in [`Self::diagnostics_for_checkpoint`].
    pub const DIAGNOSTICS_PER_CELL: usize = 8;

    /// The last step's diagnostics, flattened cell by cell: p_e|b, p̄_e, p_s|b, tan δ_eff, V_f,
    /// Φ, h_mΦ, exchange-limited (0/1).
    pub fn diagnostics_for_checkpoint(&self) -> Vec<f64> {
        let n = self.pe_bed.len();
        let mut v = Vec::with_capacity(n * Self::DIAGNOSTICS_PER_CELL);
        for c in 0..n {
            let d = self.diag_of(c);
            v.extend_from_slice(&[
                d.p_e_b,
                d.p_e_mean,
                d.p_s_b,
                d.tan_delta_eff,
                d.v_f,
                d.dilatancy,
                d.hm_phi,
                d.limited as u8 as f64,
            ]);
        }
        v
    }

    /// Restore what [`Self::diagnostics_for_checkpoint`] gave; `false` (nothing changed) when
    /// the length does not match the mesh.
    pub fn restore_diagnostics(&mut self, v: &[f64]) -> bool {
        if v.len() != self.pe_bed.len() * Self::DIAGNOSTICS_PER_CELL {
            return false;
        }
        // (p̄_e, c[1], is 2/3 p_e|b by construction: not stored apart)
        for (i, c) in v.chunks_exact(Self::DIAGNOSTICS_PER_CELL).enumerate() {
            self.pe_bed[i] = c[0];
            let d = &mut self.diag;
            (d.p_s_b[i], d.tan_delta_eff[i], d.v_f[i]) = (c[2], c[3], c[4]);
            (d.dilatancy[i], d.hm_phi[i]) = (c[5], c[6]);
            let f = &mut self.finish_flag[i];
            *f = *f & !FINISH_LIMITED | (c[7] != 0.0) as u8 * FINISH_LIMITED;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    //! The fast paths (single-layer edge flux and cell update where no mixture is on either
    //! side, the empty-neighbourhood shortcuts) against the general path: bitwise equal.
    use super::*;
    use crate::bench::{dam_break_mesh, two_phase_dam_break, TwoPhaseLayers};

    /// A xorshift64 generator of uniform numbers in [0, 1) (the random states of the lane
    /// tests; the same seed, the same sequence).
    fn uniform(seed: u64) -> impl Fn() -> f64 {
        let state = std::cell::Cell::new(seed);
        move || {
            let mut x = state.get();
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            state.set(x);
            (x >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A random value of one of four kinds for the lane tests: +0 below `p[0]`, −0 below
    /// `p[1]`, a value below 10⁻⁷ below `p[2]`, else `scale` times U(0, 1); negated with
    /// probability ½ where `neg`.
    fn pick_kind(rnd: &impl Fn() -> f64, p: [f64; 3], scale: f64, neg: bool) -> f64 {
        let k = rnd();
        let x = if k < p[0] {
            0.0
        } else if k < p[1] {
            -0.0
        } else if k < p[2] {
            1e-7 * rnd()
        } else {
            scale * rnd()
        };
        if neg && rnd() < 0.5 {
            -x
        } else {
            x
        }
    }

    /// Every conserved value, diagnostic and counter of a solver, as bits.
    fn bits(s: &TwoPhaseSolver) -> Vec<u64> {
        let st = &s.state;
        let mut v: Vec<u64> = [
            &st.sol, &st.mw, &st.hf, &st.sv[0], &st.sv[1], &st.wu[0], &st.wu[1], &st.fu[0],
            &st.fu[1],
        ]
        .iter()
        .flat_map(|x| x.iter().map(|y| y.to_bits()))
        .collect();
        v.extend(s.diagnostics_for_checkpoint().iter().map(|x| x.to_bits()));
        v.extend(s.shear_number().iter().map(|x| x.to_bits()));
        v.extend(s.exchange_limit_count.iter().map(|&x| x as u64));
        v.extend(s.hyperbolicity_lost_count.iter().map(|&x| x as u64));
        v.push(s.clipped_volume.to_bits());
        v.push(s.time.to_bits());
        v.push(s.rejected_steps);
        v
    }

    /// FNV-1a hash of [`bits`].
    fn hash_bits(v: &[u64]) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for x in v {
            for b in x.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x0100_0000_01b3);
            }
        }
        h
    }

    /// Prints one hash of [`bits`] per scene (every member × layer set, serial and parallel,
    /// and variants of the physics on the tilted bumpy bed): run before and after a
    /// performance change to check that results are bitwise unchanged
    /// (`cargo test --release --lib state_hashes -- --ignored --nocapture`).
    #[test]
    #[ignore = "prints hashes to compare by hand"]
    fn state_hashes() {
        let mesh = dam_break_mesh(1500);
        let n = mesh.n_cells();
        let law = ExponentialCriticalPressure {
            p0: 1000.0,
            phi_min: 0.5,
            a: 0.05,
        };
        let mut all = Vec::new();
        for layers in [
            TwoPhaseLayers::Mixture,
            TwoPhaseLayers::PureWater,
            TwoPhaseLayers::Dry,
            TwoPhaseLayers::HalfDry,
        ] {
            for member in [
                Member::ThreeVelocity,
                Member::TwoVelocity,
                Member::TwoLayer,
                Member::SubmarineAvalanche,
                Member::DryGranular,
                Member::ShallowWater,
            ] {
                for variant in 0..7 {
                    if variant > 0
                        && !matches!(layers, TwoPhaseLayers::Mixture | TwoPhaseLayers::HalfDry)
                    {
                        continue;
                    }
                    let parallel = variant % 2 == 1;
                    let Ok(base) = two_phase_dam_break(&mesh, member, layers, parallel) else {
                        continue;
                    };
                    let mut statics = base.statics.clone();
                    let mut params = base.params;
                    let mut state = base.state.clone();
                    let mut shear = ShearTreatment::Detect;
                    if variant >= 2 {
                        params.slope_angle = -0.1;
                        for c in 0..n {
                            let x = mesh.cell_centroid[c];
                            statics.bed[c] = 0.05 * (0.3 * x[0]).sin() + 0.02 * (0.7 * x[1]).cos();
                            statics.manning[c] = if x[1] > 10.0 { 0.03 } else { 0.0 };
                            statics.tan_delta[c] = 0.2 + 0.1 * (0.1 * x[1]).sin();
                            if member != Member::DryGranular
                                && x[0] > 60.0
                                && x[0] < 70.0
                                && state.hf[c] == 0.0
                            {
                                state.hf[c] = 0.02;
                                state.fu[0][c] = 0.01;
                            }
                        }
                        for (i, b) in statics.boundaries.iter_mut().enumerate() {
                            *b = match i % 3 {
                                0 => TwoPhaseBoundary::Open,
                                1 => TwoPhaseBoundary::LaterallyUniform,
                                _ => TwoPhaseBoundary::Wall,
                            };
                        }
                    }
                    match variant {
                        3 => params.dilatancy = Dilatancy::B(law),
                        4 => params.dilatancy = Dilatancy::C { law, k_p: 1e-3 },
                        5 => {
                            params.dilatancy = Dilatancy::Off;
                            params.k_i = FluidFriction::Constant(5.0);
                            params.k_b = FluidFriction::Quadratic(0.01);
                            params.viscous_friction = false;
                            shear = ShearTreatment::InterfaceFriction;
                        }
                        6 => {
                            params.coulomb = false;
                            params.k_b = FluidFriction::Constant(2.0);
                        }
                        _ => {}
                    }
                    let opts = base.opts;
                    let Ok(mut s) = TwoPhaseSolver::new(&mesh, statics, params, opts, state) else {
                        continue;
                    };
                    s.shear_treatment = shear;
                    let mut ok = true;
                    for _ in 0..40 {
                        if s.step(1.0).is_err() {
                            ok = false;
                            break;
                        }
                    }
                    let h = hash_bits(&bits(&s));
                    println!(
                        "HASH {} {} v{variant} ok={ok} {h:016x}",
                        member.name(),
                        layers.name()
                    );
                    all.push(h);
                }
            }
        }
        println!("HASH total {:016x} ({} scenes)", hash_bits(&all), all.len());
    }

    /// The software prefetching of the primitives, edge and cell passes
    /// ([`TwoPhaseSolver::prefetch`], on by default only on meshes larger than the cache)
    /// forced on and off: bitwise the same run, serial and in parallel chunks (whose ends the
    /// prefetch distances cross), and no out-of-range access at the ends.
    #[test]
    fn prefetching_leaves_the_run_bitwise_unchanged() {
        let mesh = dam_break_mesh(3000);
        for layers in [TwoPhaseLayers::Mixture, TwoPhaseLayers::HalfDry] {
            for parallel in [false, true] {
                let run = |prefetch: bool| {
                    let mut s = two_phase_dam_break(&mesh, Member::ThreeVelocity, layers, parallel)
                        .unwrap();
                    s.prefetch = prefetch;
                    for _ in 0..40 {
                        s.step(1.0).unwrap();
                    }
                    bits(&s)
                };
                assert!(
                    run(true) == run(false),
                    "{}, parallel {parallel}: prefetching changed the run",
                    layers.name()
                );
            }
        }
    }

    /// The AVX2 kernels and their AVX-512 copies (where the CPU has them) against the
    /// baseline copies of the same source, as a CPU without AVX2 runs them: bitwise the same
    /// run.
    #[test]
    fn avx2_kernels_are_bitwise_the_baseline_ones() {
        let mesh = dam_break_mesh(1500);
        for layers in [TwoPhaseLayers::Mixture, TwoPhaseLayers::HalfDry] {
            for member in [Member::ThreeVelocity, Member::TwoLayer] {
                let run = |avx2: bool, avx512: bool| {
                    let mut s = two_phase_dam_break(&mesh, member, layers, false).unwrap();
                    s.avx2 = avx2 && detect_avx2();
                    s.avx512 = avx512 && s.avx2 && detect_avx512();
                    for _ in 0..40 {
                        s.step(1.0).unwrap();
                    }
                    bits(&s)
                };
                let baseline = run(false, false);
                assert!(
                    run(true, false) == baseline,
                    "{} {}: the AVX2 kernels differ from the baseline ones",
                    member.name(),
                    layers.name()
                );
                assert!(
                    run(true, true) == baseline,
                    "{} {}: the AVX-512 copies differ from the baseline ones",
                    member.name(),
                    layers.name()
                );
            }
        }
    }

    /// The four-lane primitives pass ([`edge4::primitives4`]) against the scalar
    /// [`primitive`] + [`occupancy`], every bit of every field, on states mixing exact zeros,
    /// −0, volumes at the 1e-12 relative threshold of a phase, thicknesses at the dry depth,
    /// negative round-off, NaN and ±∞, for several dry depths.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lane_primitives_are_bitwise_the_scalar_ones() {
        if !detect_avx2() {
            return;
        }
        let rnd = uniform(0x0bad_5eed_1234_9876_u64);
        let n = 4096;
        let mut compared = 0;
        for dry in [0.0f64, 1e-6, 1e-3, -1.0] {
            // a thickness of one of a few kinds, relative to the dry depth and to `other`
            let pick = |other: f64| -> f64 {
                let k = rnd();
                if k < 0.15 {
                    0.0
                } else if k < 0.2 {
                    -0.0
                } else if k < 0.3 {
                    other * 1e-12 * [0.5, 1.0, 2.0][(rnd() * 3.0) as usize]
                } else if k < 0.4 {
                    dry.max(0.0) * [0.5, 1.0, 2.0][(rnd() * 3.0) as usize]
                } else if k < 0.45 {
                    -1e-15 * rnd()
                } else if k < 0.47 {
                    [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(rnd() * 3.0) as usize]
                } else {
                    rnd()
                }
            };
            let mut st = TwoPhaseState::zeros(n);
            for c in 0..n {
                st.sol[c] = pick(1.0);
                st.mw[c] = pick(st.sol[c].abs());
                st.hf[c] = pick(1.0);
                for k in 0..2 {
                    st.sv[k][c] = if rnd() < 0.2 { 0.0 } else { rnd() - 0.5 };
                    st.wu[k][c] = if rnd() < 0.2 { -0.0 } else { rnd() - 0.5 };
                    st.fu[k][c] = if rnd() < 0.2 { 0.0 } else { rnd() - 0.5 };
                }
            }
            let (bed, tilt, tan_d): (Vec<f64>, Vec<f64>, Vec<f64>) =
                (0..n).map(|_| (rnd(), rnd() - 0.5, rnd())).fold(
                    (Vec::new(), Vec::new(), Vec::new()),
                    |(mut a, mut b, mut c), (x, y, z)| {
                        a.push(x);
                        b.push(y);
                        c.push(z);
                        (a, b, c)
                    },
                );
            let p_e_b: Vec<f64> = (0..n)
                .map(|_| {
                    if rnd() < 0.2 {
                        0.0
                    } else {
                        450.0 * (rnd() - 0.5)
                    }
                })
                .collect();
            let beds = PrimFields {
                bed: &bed,
                tilt: &tilt,
                tan_delta: &tan_d,
                p_e_b: &p_e_b,
                prefetch: false,
            };
            for c in (0..n).step_by(4) {
                let mut recs = [Prim {
                    hm: f64::NAN,
                    phi: f64::NAN,
                    hf: f64::NAN,
                    v: [f64::NAN; 2],
                    u: [f64::NAN; 2],
                    uf: [f64::NAN; 2],
                    bed: f64::NAN,
                    tilt: f64::NAN,
                    tan_delta: f64::NAN,
                }; 4];
                let mut occ = [0xff; 4];
                let mut pe = [f64::NAN; 4];
                edge4::primitives4(&st, beds, c, dry, (&mut recs, &mut occ, &mut pe));
                for j in 0..4 {
                    let want = Prim {
                        bed: bed[c + j],
                        tilt: tilt[c + j],
                        tan_delta: tan_d[c + j],
                        ..primitive(&st, c + j, dry)
                    };
                    let bits = |p: &Prim| p.rows().map(|r| r.map(f64::to_bits));
                    assert_eq!(
                        bits(&recs[j]),
                        bits(&want),
                        "cell {}, dry {dry}: lanes {:?} vs scalar {:?}",
                        c + j,
                        recs[j],
                        want
                    );
                    assert_eq!(occ[j], occupancy(&want), "cell {}, dry {dry}", c + j);
                    let pe_want = 2.0 / 3.0 * p_e_b[c + j] * want.hm;
                    assert_eq!(pe[j].to_bits(), pe_want.to_bits(), "cell {}", c + j);
                    compared += 1;
                }
            }
        }
        assert_eq!(compared, 4 * 4096);
    }

    /// The four-lane edge kernel ([`edge4`]) against the scalar [`edge_flux`] on random edge
    /// states (dry and wet sides, empty layers, solids at rest and held by friction, beds
    /// steps, signed zeros): every field of every record bitwise equal.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn four_lane_edge_flux_is_bitwise_the_scalar_one() {
        use crate::solver::lanes::F4;
        use edge4::{edge_flux4, Side4};
        if !detect_avx2() {
            return;
        }
        let rnd = uniform(0x1234_5678_9abc_def1_u64);
        // a value of one of a few kinds: exact zero, −0, small, order one
        let pick = |scale: f64, neg: bool| pick_kind(&rnd, [0.2, 0.25, 0.4], scale, neg);
        let fields = |r: &EdgeRec| -> Vec<u64> {
            let mut v: Vec<u64> = r.q.iter().map(|x| x.to_bits()).collect();
            v.extend(
                [
                    r.rel,
                    r.p_col_side[0],
                    r.p_col_side[1],
                    r.p_sol_side[0],
                    r.p_sol_side[1],
                    r.n[0],
                    r.n[1],
                ]
                .iter()
                .map(|x| x.to_bits()),
            );
            v
        };
        let mut compared = 0;
        let mut compared8 = 0;
        type Group = (
            [Prim; 4],
            [Prim; 4],
            [f64; 4],
            [f64; 4],
            [f64; 4],
            [f64; 4],
            [[f64; 2]; 4],
            [EdgeFriction; 4],
            [bool; 4],
            [EdgeRec; 4],
        );
        for has_fluid in [true, false] {
            for coulomb in [true, false] {
                // the previous group of four edges (of this physics)
                let mut prev: Option<Group> = None;
                let ph = Physics {
                    g_n: 9.7,
                    g_t: 0.3,
                    tan_theta: 0.03,
                    rho_s: 2500.0,
                    rho_f: if has_fluid { 1100.0 } else { 0.0 },
                    rho_ratio: if has_fluid { 0.44 } else { 0.0 },
                    reduced: if has_fluid { 0.56 } else { 1.0 },
                    has_fluid,
                    infinite_drag: false,
                    infinite_ki: false,
                    drag: true,
                    dilatancy: Dilatancy::Off,
                    coulomb,
                    viscous: false,
                    fast_paths: true,
                };
                for _ in 0..4000 {
                    let prim = |at_rest: bool| {
                        let mut p = Prim {
                            hm: pick(1.0, false),
                            hf: if has_fluid { pick(1.0, false) } else { 0.0 },
                            ..Default::default()
                        };
                        p.phi = if p.hm > 0.0 { 0.3 + 0.4 * rnd() } else { 0.0 };
                        for k in 0..2 {
                            p.v[k] = if at_rest { 0.0 } else { pick(2.0, true) };
                            p.u[k] = pick(2.0, true);
                            p.uf[k] = pick(2.0, true);
                        }
                        p
                    };
                    let rest = rnd() < 0.3;
                    let l: [Prim; 4] = std::array::from_fn(|_| prim(rest));
                    let r: [Prim; 4] = std::array::from_fn(|_| prim(rest));
                    let bed = |x: f64| if x < 0.5 { 0.0 } else { 0.2 * (x - 0.75) };
                    let bl: [f64; 4] = std::array::from_fn(|_| bed(rnd()));
                    let br: [f64; 4] = std::array::from_fn(|_| bed(rnd()));
                    let tl: [f64; 4] = std::array::from_fn(|_| 0.01 * rnd());
                    let tr: [f64; 4] = std::array::from_fn(|_| 0.01 * rnd());
                    let nrm: [[f64; 2]; 4] = std::array::from_fn(|_| {
                        let a = 6.283 * rnd();
                        [a.cos(), a.sin()]
                    });
                    let fr: [EdgeFriction; 4] = std::array::from_fn(|_| EdgeFriction {
                        tan_delta: if coulomb && rnd() < 0.8 {
                            0.3 * rnd()
                        } else {
                            0.0
                        },
                        dist: 0.5 + rnd(),
                    });
                    let empty: [bool; 4] =
                        std::array::from_fn(|j| l[j].is_empty() && r[j].is_empty());
                    let lanes = F4::new;
                    // every field of every lane must be written: start from NaN records
                    let mut recs = [EdgeRec {
                        q: [f64::NAN; 9],
                        rel: f64::NAN,
                        p_col_side: [f64::NAN; 2],
                        p_sol_side: [f64::NAN; 2],
                        n: [f64::NAN; 2],
                    }; 4];
                    edge_flux4(
                        &ph,
                        [
                            lanes(std::array::from_fn(|j| nrm[j][0])),
                            lanes(std::array::from_fn(|j| nrm[j][1])),
                        ],
                        &Side4::of([&l[0], &l[1], &l[2], &l[3]]),
                        (lanes(bl), lanes(tl)),
                        &Side4::of([&r[0], &r[1], &r[2], &r[3]]),
                        (lanes(br), lanes(tr)),
                        (
                            lanes(std::array::from_fn(|j| fr[j].tan_delta)),
                            lanes(std::array::from_fn(|j| fr[j].dist)),
                        ),
                        empty,
                        &mut recs,
                    );
                    for j in 0..4 {
                        let want = if empty[j] {
                            EdgeRec::empty(nrm[j])
                        } else {
                            edge_flux(
                                &ph,
                                nrm[j],
                                &l[j],
                                (bl[j], tl[j]),
                                &r[j],
                                (br[j], tr[j]),
                                fr[j],
                            )
                            .into()
                        };
                        assert_eq!(
                            fields(&recs[j]),
                            fields(&want),
                            "lane {j}: {:?} | {:?} beds {} {} → {:?} vs {:?}",
                            l[j],
                            r[j],
                            bl[j],
                            br[j],
                            recs[j],
                            want
                        );
                        compared += 1;
                    }
                    // the eight-lane copy ([`edge4::edge_flux8`], AVX-512) on this group and
                    // the previous one: bitwise the four-lane records just checked
                    if let Some((pl, pr, pbl, pbr, ptl, ptr, pn, pf, pe, prec)) = prev.take() {
                        if detect_avx512() {
                            use crate::solver::lanes8::F8;
                            let cat = |a: [f64; 4], b: [f64; 4]| {
                                F8::new(std::array::from_fn(
                                    |j| if j < 4 { a[j] } else { b[j - 4] },
                                ))
                            };
                            let col = |x: &dyn Fn(usize) -> f64, y: &dyn Fn(usize) -> f64| {
                                cat(std::array::from_fn(x), std::array::from_fn(y))
                            };
                            let side = |a: &[Prim; 4], b: &[Prim; 4]| {
                                edge4::Side::of8(std::array::from_fn(|j| {
                                    if j < 4 {
                                        &a[j]
                                    } else {
                                        &b[j - 4]
                                    }
                                }))
                            };
                            let empty8: [bool; 8] =
                                std::array::from_fn(|j| if j < 4 { pe[j] } else { empty[j - 4] });
                            // plain and streaming (non-temporal) record stores
                            for stream in [false, true] {
                                let mut recs8 = [recs[0]; 8];
                                for x in recs8.iter_mut() {
                                    x.q = [f64::NAN; 9];
                                    x.n = [f64::NAN; 2];
                                }
                                let mut lim8 = [[f64::NAN; 2]; 8];
                                edge4::edge_flux8(
                                    &ph,
                                    [
                                        col(&|j| pn[j][0], &|j| nrm[j][0]),
                                        col(&|j| pn[j][1], &|j| nrm[j][1]),
                                    ],
                                    &side(&pl, &l),
                                    (cat(pbl, bl), cat(ptl, tl)),
                                    &side(&pr, &r),
                                    (cat(pbr, br), cat(ptr, tr)),
                                    (
                                        col(&|j| pf[j].tan_delta, &|j| fr[j].tan_delta),
                                        col(&|j| pf[j].dist, &|j| fr[j].dist),
                                    ),
                                    crate::solver::lanes8::M8::from_bools(empty8).0,
                                    (&mut recs8, &mut lim8),
                                    stream,
                                );
                                for j in 0..8 {
                                    let four = if j < 4 { &prec[j] } else { &recs[j - 4] };
                                    assert_eq!(
                                        fields(&recs8[j]),
                                        fields(four),
                                        "eight lanes (streamed: {stream}), lane {j}"
                                    );
                                    assert_eq!(
                                        lim8[j].map(f64::to_bits),
                                        four.limiter_operands().map(f64::to_bits),
                                        "eight lanes, limiter operands of lane {j}"
                                    );
                                    compared8 += 1;
                                }
                            }
                        }
                    } else {
                        prev = Some((l, r, bl, br, tl, tr, nrm, fr, empty, recs));
                    }
                }
            }
        }
        assert_eq!(compared, 4 * 4 * 4000);
        if detect_avx512() {
            assert_eq!(compared8, 2 * 4 * 4 * 4000);
        } else {
            eprintln!("no AVX-512 on this CPU: the eight-lane edge kernel was not compared");
        }
    }

    /// The lane cell update ([`cell4`], four lanes and, where the CPU has AVX-512, eight)
    /// against the scalar [`UpdateCtx::finished_generic`]
    /// on random cell states (random start-of-step volumes, momenta, edge records, limiter
    /// factors and previous diagnostics on a real mesh), under six sets of physics (closure (A)
    /// with Coulomb friction, no dilatancy, no Coulomb friction, the two-velocity member's
    /// infinite k_i, constant k_i with a quadratic k_b, no viscous friction and the
    /// Iverson–George permeability, the two-layer member without drag): every lane that
    /// [`cell4::cells_lanes`] does not hand back to the scalar code has bitwise the scalar new
    /// values, diagnostics, shear number and no positivity flag. The lanes cover a solid held
    /// by Coulomb friction, a moving solid (with the speed-dependent friction of closure (A):
    /// the lane regula falsi), the dry-layer cleanup of either layer, the exchange limit of
    /// the dilatancy step; the handed-back lanes include clipped states and cells whose
    /// mixture vanished or that hold no solid.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn lane_cell_update_is_bitwise_the_scalar_one() {
        if !detect_avx2() {
            return;
        }
        let rnd = uniform(0x0bad_5eed_1234_5679_u64);
        // a value of one of a few kinds: exact zero, −0, below the dry depth, order `scale`
        let pick = |scale: f64, neg: bool| pick_kind(&rnd, [0.1, 0.12, 0.2], scale, neg);
        let mesh = dam_break_mesh(1500);
        let n = mesh.n_cells();
        let diag_bits = |d: &CellDiag| -> Vec<u64> {
            let mut v: Vec<u64> = [
                d.p_e_b,
                d.p_e_mean,
                d.p_s_b,
                d.tan_delta_eff,
                d.v_f,
                d.dilatancy,
                d.hm_phi,
            ]
            .iter()
            .map(|x| x.to_bits())
            .collect();
            v.push(d.limited as u64);
            v
        };
        // [lanes compared, handed back, held, moving, dry mixture, dry top, limited, moving
        // with the speed-dependent friction of closure (A), chunks of four held lanes]
        let mut count = [0usize; 9];
        for variant in 0..6 {
            let member = match variant {
                3 => Member::TwoVelocity,
                5 => Member::TwoLayer,
                _ => Member::ThreeVelocity,
            };
            let base = two_phase_dam_break(&mesh, member, TwoPhaseLayers::Mixture, false).unwrap();
            let mut params = base.params;
            match variant {
                1 => params.dilatancy = Dilatancy::Off,
                2 => params.coulomb = false,
                4 => {
                    params.k_i = FluidFriction::Constant(3.0);
                    params.k_b = FluidFriction::Quadratic(0.01);
                    params.viscous_friction = false;
                    params.closures.permeability =
                        crate::closures::PermeabilityLaw::iverson_george(1e-9);
                }
                _ => {}
            }
            let mut s = TwoPhaseSolver::new(
                &mesh,
                base.statics.clone(),
                params,
                base.opts,
                base.state.clone(),
            )
            .unwrap();
            assert!(cell4::lanes_apply(&s.update_ctx(0.01)));
            let dry = s.opts.dry_depth;
            for round in 0..24 {
                let dt = [0.002, 0.02, 0.1][round % 3];
                for c in 0..n {
                    let q = &mut s.q0;
                    let two_layer = member == Member::TwoLayer;
                    q.sol[c] = pick(0.6, false);
                    // at-rest rounds: a dense packing (φ ≈ 0.6) without excess pressure, held
                    let at_rest = round % 4 == 3;
                    q.mw[c] = if two_layer {
                        0.0
                    } else if at_rest {
                        0.66 * q.sol[c]
                    } else {
                        pick(0.4, false)
                    };
                    q.hf[c] = pick(0.5, false);
                    for k in 0..2 {
                        // every fourth round: solids at rest in every cell (whole chunks
                        // without closure (A) and exchange, which the lanes skip)
                        let speed = if at_rest || rnd() < 0.4 { 0.0 } else { 2.0 };
                        let fluid = if at_rest { 0.0 } else { 2.0 };
                        q.sv[k][c] = q.sol[c] * pick(speed, true);
                        q.wu[k][c] = q.mw[c] * pick(fluid, true);
                        q.fu[k][c] = q.hf[c] * pick(fluid, true);
                    }
                    s.prim[c] = primitive(&s.q0, c, dry);
                    if rnd() < 0.05 {
                        // mixture at the start of the step that all but leaves the cell
                        s.q0.sol[c] = 2e-7 * rnd();
                        s.q0.mw[c] = 2e-7 * rnd();
                        s.prim[c].hm = 0.01;
                    }
                    s.alpha[c] = if rnd() < 0.7 { 1.0 } else { rnd() };
                    // the last step's p_e|b, and a p̄_e for h_m p̄_e (independent here)
                    let (p_e_b, p_e_mean) = if at_rest {
                        (0.0, 0.0)
                    } else {
                        (pick(500.0, true), pick(300.0, true))
                    };
                    s.pe_bed[c] = p_e_b;
                    s.statics.tan_delta[c] = if rnd() < 0.9 { 0.3 } else { pick(0.3, true) };
                    s.statics.permeability_factor[c] = if rnd() < 0.8 { 1.0 } else { rnd() };
                    s.near[c] = OCC_MATERIAL | OCC_MIXTURE;
                    // as the primitives pass sets it
                    s.pe_hm[c] = p_e_mean * s.prim[c].hm;
                }
                let scale = [0.002, 0.02, 0.2][(round / 3) % 3];
                let rest_factor = if round % 4 == 3 { 0.0 } else { 1.0 };
                let m = s.mesh;
                for (e, r) in s.edge.iter_mut().enumerate() {
                    if rnd() < 0.3 {
                        *r = EdgeRec::empty(m.edge_normal[e]);
                        continue;
                    }
                    let q: [f64; 9] = std::array::from_fn(|i| {
                        // at-rest rounds: no momentum flux (the solid stays held)
                        if round % 4 == 3 && i >= 3 {
                            0.0
                        } else {
                            pick(scale, true)
                        }
                    });
                    *r = EdgeParts {
                        q,
                        rel: pick(scale, true),
                        p_col: pick(10.0 * scale, true) * rest_factor,
                        corr_col: [pick(scale, true), pick(scale, true)].map(|x| x * rest_factor),
                        p_sol: pick(5.0 * scale, true) * rest_factor,
                        corr_sol: [pick(scale, true), pick(scale, true)].map(|x| x * rest_factor),
                        speed: 1.0,
                        n: m.edge_normal[e],
                    }
                    .into();
                }
                let ctx = s.update_ctx(dt);
                let widths: &[usize] = if detect_avx512() { &[4, 8] } else { &[4] };
                for (&w, c) in widths
                    .iter()
                    .flat_map(|w| std::iter::repeat(w).zip((0..n + 1 - w).step_by(*w)))
                {
                    // SAFETY: cells c..c + w exist; the CPU has AVX2 (checked above) and, for
                    // eight lanes, AVX-512F/VL
                    let r = unsafe {
                        if w == 4 {
                            cell4::cells_lanes::<crate::solver::lanes::F4>(&ctx, c)
                        } else {
                            cell4::cells_lanes::<crate::solver::lanes8::F8>(&ctx, c)
                        }
                    };
                    if r.fallback == 0
                        && (0..w).all(|j| r.o[3][j] == 0.0 && r.o[4][j] == 0.0 && r.o[0][j] > dry)
                    {
                        count[8] += 1;
                    }
                    for j in 0..w {
                        let mut raw = [0.0; 3];
                        let (o, d, sh, fl) = ctx.finished_generic(c + j, &mut raw);
                        if r.fallback & (1 << j) != 0 {
                            count[1] += 1;
                            continue;
                        }
                        let ob: Vec<u64> = o.iter().map(|x| x.to_bits()).collect();
                        let lo: [f64; 9] = std::array::from_fn(|i| r.o[i][j]);
                        let lb: Vec<u64> = lo.iter().map(|x| x.to_bits()).collect();
                        assert!(
                            ob == lb
                                && diag_bits(&d) == diag_bits(&r.diag(j))
                                && sh.to_bits() == r.shear[j].to_bits()
                                && fl == d.limited as u8 * FINISH_LIMITED,
                            "variant {variant}, cell {}: lanes {:?} {:?} {} vs scalar {:?} {:?} {} flag {fl}",
                            c + j,
                            lo,
                            r.diag(j),
                            r.shear[j],
                            o,
                            d,
                            sh
                        );
                        count[0] += 1;
                        if o[3] == 0.0 && o[4] == 0.0 && o[0] > dry {
                            count[2] += 1;
                        } else if o[3] != 0.0 {
                            count[3] += 1;
                            if s.phys.coulomb && s.phys.dilatancy == Dilatancy::A {
                                count[7] += 1;
                            }
                        }
                        if o[0] + o[1] <= dry {
                            count[4] += 1;
                        }
                        if o[2] <= dry {
                            count[5] += 1;
                        }
                        if d.limited && ctx.alpha[c + j] == 1.0 {
                            count[6] += 1;
                        }
                    }
                }
            }
        }
        println!(
            "lane cell update: [compared, handed back, held, moving, dry mixture, \
             dry top, limited, moving with closure (A), held chunks] = {count:?}"
        );
        assert!(count[0] >= 64_000, "{count:?}");
        for (k, &x) in count.iter().enumerate().skip(1) {
            assert!(x >= 100, "case {k} not covered: {count:?}");
        }
    }

    /// The half-dry and pure-water dam breaks (fronts running into dry cells, cells with and
    /// without mixture next to each other), on a tilted bumpy bed with open and wall
    /// boundaries and Manning friction on the top fluid, with the fast paths on and off (the
    /// fast paths include the four-lane AVX edge kernel where the CPU has AVX2; the general
    /// path is the scalar one).
    #[test]
    fn fast_paths_are_bitwise_the_general_path() {
        let mesh = dam_break_mesh(1500);
        let n = mesh.n_cells();
        let mut fast_cells = 0;
        for layers in [
            TwoPhaseLayers::HalfDry,
            TwoPhaseLayers::PureWater,
            TwoPhaseLayers::Mixture,
        ] {
            for member in [
                Member::ThreeVelocity,
                Member::TwoVelocity,
                Member::ShallowWater,
            ] {
                for parallel in [false, true] {
                    let run = |fast: bool| {
                        let base = two_phase_dam_break(&mesh, member, layers, parallel).unwrap();
                        let mut statics = base.statics.clone();
                        let mut params = base.params;
                        params.slope_angle = -0.1;
                        let mut state = base.state.clone();
                        for c in 0..n {
                            let x = mesh.cell_centroid[c];
                            statics.bed[c] = 0.05 * (0.3 * x[0]).sin() + 0.02 * (0.7 * x[1]).cos();
                            statics.manning[c] = if x[1] > 10.0 { 0.03 } else { 0.0 };
                            // a thin pure-water sheet ahead of the mixture
                            if x[0] > 60.0 && x[0] < 70.0 && state.hf[c] == 0.0 {
                                state.hf[c] = 0.02;
                                state.fu[0][c] = 0.01;
                            }
                        }
                        for (i, b) in statics.boundaries.iter_mut().enumerate() {
                            if i % 2 == 0 {
                                *b = TwoPhaseBoundary::Open;
                            }
                        }
                        let opts = base.opts;
                        let mut s =
                            TwoPhaseSolver::new(&mesh, statics, params, opts, state).unwrap();
                        s.phys.fast_paths = fast;
                        let mut cells = 0;
                        for _ in 0..60 {
                            s.step(1.0).unwrap();
                            cells += s.near.iter().filter(|&&o| o & OCC_MIXTURE == 0).count();
                        }
                        (bits(&s), cells, s.time)
                    };
                    let (general, _, t) = run(false);
                    let (fast, cells, _) = run(true);
                    assert!(t > 0.0);
                    assert!(
                        general == fast,
                        "{} {} parallel={parallel}: fast paths differ from the general path",
                        member.name(),
                        layers.name()
                    );
                    fast_cells += cells;
                }
            }
        }
        // the scenes do exercise the fast paths
        assert!(
            fast_cells > 100_000,
            "only {fast_cells} cell-steps took a fast path"
        );
    }

    /// The lane exchange limiter ([`edge4::exchange_alpha`], four lanes and, where the CPU has
    /// AVX-512, eight) against the scalar [`LimiterCtx::alpha`] on random operands: outgoing
    /// and incoming fluxes of both signs, exact zeros, −0, NaN and ±∞ among the edge operands,
    /// top layers empty (+0 and −0), thin and thick (so that α is 1, 0 from a negative or −0
    /// margin, and in between), skipped and limited cells: every α bitwise equal.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn lane_exchange_limiter_is_bitwise_the_scalar_one() {
        use crate::solver::lanes::F4;
        use crate::solver::lanes8::F8;
        if !detect_avx2() {
            return;
        }
        let rnd = uniform(0x5eed_0e4c_4a16_e001_u64);
        let (n, n_edges) = (4096, 6000);
        let pick = |scale: f64| -> f64 {
            let k = rnd();
            if k < 0.15 {
                0.0
            } else if k < 0.2 {
                -0.0
            } else if k < 0.22 {
                [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][(rnd() * 3.0) as usize]
            } else {
                scale * (rnd() - 0.5)
            }
        };
        let edge_lim: Vec<[f64; 2]> = (0..n_edges).map(|_| [pick(2.0), pick(2.0)]).collect();
        // only the edges and the signed lengths enter the limiter
        let mut links = LaneLinks::default();
        for _ in 0..n {
            for k in 0..3 {
                links.edge[k].push((rnd() * n_edges as f64) as u32);
                let l = 0.5 + rnd();
                links.s[k].push(if rnd() < 0.5 { -l } else { l });
            }
        }
        let hf: Vec<f64> = (0..n)
            .map(|_| {
                let k = rnd();
                if k < 0.15 {
                    0.0
                } else if k < 0.3 {
                    -0.0
                } else if k < 0.6 {
                    1e-3 * rnd()
                } else {
                    rnd()
                }
            })
            .collect();
        let area: Vec<f64> = (0..n).map(|_| 0.5 + rnd()).collect();
        let near: Vec<u8> = (0..n).map(|_| (rnd() * 4.0) as u8).collect();
        let (mut compared, mut limited, mut zero) = (0, 0, 0);
        for skip in [OCC_MIXTURE, OCC_MATERIAL] {
            let ctx = LimiterCtx {
                edge_lim: &edge_lim,
                hf: &hf,
                area: &area,
                near: &near,
                links: &links,
                skip,
                dt: 0.01,
                avx2: true,
                avx512: detect_avx512(),
                prefetch: false,
            };
            let want: Vec<f64> = (0..n).map(|c| ctx.alpha(c)).collect();
            let check = |got: &[f64], c: usize, lanes: &str| {
                for (j, (g, w)) in got.iter().zip(&want[c..]).enumerate() {
                    assert_eq!(
                        g.to_bits(),
                        w.to_bits(),
                        "{lanes}, cell {}: lanes {g:e} vs scalar {w:e}",
                        c + j
                    );
                }
            };
            for c in (0..n).step_by(4) {
                let mut got = [f64::NAN; 4];
                let nr: [bool; 4] = std::array::from_fn(|j| near[c + j] & skip != 0);
                edge4::exchange_alpha::<F4>(&ctx, c, &nr, &mut got);
                check(&got, c, "four lanes");
                compared += 4;
            }
            if ctx.avx512 {
                for c in (0..n).step_by(8) {
                    let mut got = [f64::NAN; 8];
                    let nr: [bool; 8] = std::array::from_fn(|j| near[c + j] & skip != 0);
                    edge4::exchange_alpha::<F8>(&ctx, c, &nr, &mut got);
                    check(&got, c, "eight lanes");
                }
            }
            limited += want.iter().filter(|&&a| a < 1.0).count();
            zero += want.iter().filter(|&&a| a == 0.0).count();
        }
        assert_eq!(compared, 2 * n);
        // the operands reach every branch: limited cells, α = 0 among them
        assert!(
            limited > 500 && zero > 100,
            "{limited} limited, {zero} zero"
        );
        if !detect_avx512() {
            eprintln!("no AVX-512 on this CPU: the eight-lane limiter was not compared");
        }
    }

    /// The lane boundary pass ([`BoundaryCtx::run_lanes`], four lanes and, where the CPU has
    /// AVX-512, eight) against the scalar [`BoundaryCtx::run_generic`] on random inside states
    /// of a real mesh (empty cells, empty layers, solids at rest, signed zeros, tan δ of both
    /// signs), for walls, open and laterally uniform boundaries (one kind per tag, and all
    /// three at once), with and without pore fluid and Coulomb friction: every field of every
    /// record, the limiter operands and the largest rate bitwise equal.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn lane_boundary_fluxes_are_bitwise_the_scalar_ones() {
        use crate::solver::lanes::F4;
        use crate::solver::lanes8::F8;
        if !detect_avx2() {
            return;
        }
        let mesh = dam_break_mesh(1500);
        let (n, ni) = (mesh.n_cells(), mesh.n_interior);
        let nb = mesh.n_edges() - ni;
        let tags = mesh.boundary_tags.len();
        let rnd = uniform(0x0b0d_a4e5_11fe_0003_u64);
        let pick = |scale: f64, neg: bool| pick_kind(&rnd, [0.2, 0.25, 0.4], scale, neg);
        let tilt: Vec<f64> = (0..n).map(|_| 0.05 * (rnd() - 0.5)).collect();
        let tan_d: Vec<f64> = (0..n).map(|_| pick(0.4, true)).collect();
        let min_area: Vec<f64> = (0..mesh.n_edges()).map(|_| 0.5 + rnd()).collect();
        let dist: Vec<f64> = (0..mesh.n_edges()).map(|_| 0.5 + rnd()).collect();
        let records = |out: &[EdgeRec]| -> Vec<u64> {
            out.iter()
                .flat_map(|r| r.rows().concat())
                .map(f64::to_bits)
                .collect()
        };
        let kinds = [
            TwoPhaseBoundary::Wall,
            TwoPhaseBoundary::Open,
            TwoPhaseBoundary::LaterallyUniform,
        ];
        let mut compared = 0;
        for has_fluid in [true, false] {
            for coulomb in [true, false] {
                let ph = Physics {
                    g_n: 9.7,
                    g_t: 0.3,
                    tan_theta: 0.03,
                    rho_s: 2500.0,
                    rho_f: if has_fluid { 1100.0 } else { 0.0 },
                    rho_ratio: if has_fluid { 0.44 } else { 0.0 },
                    reduced: if has_fluid { 0.56 } else { 1.0 },
                    has_fluid,
                    infinite_drag: false,
                    infinite_ki: false,
                    drag: true,
                    dilatancy: Dilatancy::Off,
                    coulomb,
                    viscous: false,
                    fast_paths: true,
                };
                for set in 0..4 {
                    let boundaries: Vec<TwoPhaseBoundary> = (0..tags)
                        .map(|t| kinds[if set < 3 { set } else { t % 3 }])
                        .collect();
                    let prim: Vec<Prim> = (0..n)
                        .map(|c| {
                            let rest = rnd() < 0.3;
                            let mut p = Prim {
                                hm: pick(1.0, false),
                                hf: if has_fluid { pick(1.0, false) } else { 0.0 },
                                bed: if rnd() < 0.5 { 0.0 } else { 0.2 * rnd() },
                                tilt: tilt[c],
                                tan_delta: tan_d[c],
                                ..Default::default()
                            };
                            p.phi = if p.hm > 0.0 { 0.3 + 0.4 * rnd() } else { 0.0 };
                            for k in 0..2 {
                                p.v[k] = if rest { 0.0 } else { pick(2.0, true) };
                                p.u[k] = pick(2.0, true);
                                p.uf[k] = pick(2.0, true);
                            }
                            p
                        })
                        .collect();
                    let ctx = BoundaryCtx {
                        m: &mesh,
                        prim: &prim,
                        tilt: &tilt,
                        tan_d: &tan_d,
                        boundaries: &boundaries,
                        dist: &dist,
                        min_area: &min_area,
                        ph,
                        avx2: true,
                        avx512: detect_avx512(),
                    };
                    let nan_rec = EdgeRec {
                        q: [f64::NAN; 9],
                        rel: f64::NAN,
                        p_col_side: [f64::NAN; 2],
                        p_sol_side: [f64::NAN; 2],
                        n: [f64::NAN; 2],
                    };
                    let mut want = vec![nan_rec; nb];
                    let mut want_lim = vec![[f64::NAN; 2]; nb];
                    let want_rate = ctx.run_generic(&mut want, &mut want_lim, 0);
                    let lim_bits = |l: &[[f64; 2]]| -> Vec<u64> {
                        l.iter().flatten().map(|x| x.to_bits()).collect()
                    };
                    let mut check = |eight: bool| {
                        let mut got = vec![nan_rec; nb];
                        let mut got_lim = vec![[f64::NAN; 2]; nb];
                        let (done, rate) = if eight {
                            ctx.run_lanes::<F8>(&mut got, &mut got_lim, 0)
                        } else {
                            ctx.run_lanes::<F4>(&mut got, &mut got_lim, 0)
                        };
                        let rate = rate.max(ctx.run_generic(&mut got, &mut got_lim, done));
                        assert!(done + 8 > nb, "lanes stopped at {done} of {nb}");
                        for (k, (g, w)) in got.iter().zip(&want).enumerate() {
                            assert_eq!(
                                records(&[*g]),
                                records(&[*w]),
                                "eight {eight}, fluid {has_fluid}, coulomb {coulomb}, set {set}, \
                                 boundary edge {k}: {g:?} vs {w:?}"
                            );
                        }
                        assert_eq!(lim_bits(&got_lim), lim_bits(&want_lim));
                        assert_eq!(rate.to_bits(), want_rate.to_bits(), "{rate} {want_rate}");
                        compared += nb;
                    };
                    check(false);
                    if detect_avx512() {
                        check(true);
                    }
                    assert!(want_rate > 0.0);
                }
            }
        }
        assert!(compared >= 16 * nb, "{compared}");
        if !detect_avx512() {
            eprintln!("no AVX-512 on this CPU: the eight-lane boundary pass was not compared");
        }
    }
}
