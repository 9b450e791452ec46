//! The cell update of [`super::UpdateCtx::finished_generic`] for four or eight cells at
//! once, as straight-line code over lanes (every branch of the scalar update is a per-lane
//! select), so that the cells' chains of divisions and square roots (φ, κ(φ), β, the (4.15)
//! factor, p_s|b of closure (A), the Coulomb step, u, u_f, the shear number) run side by side
//! in the vector units instead of one after the other. One generic source
//! ([`cells_lanes`]) for both widths ([`CellLanes`]: [`F4`], AVX2; [`F8`], AVX-512).
//!
//! Each lane performs exactly the IEEE operations of the scalar general path of
//! [`super::UpdateCtx::cell`], [`super::finish_cell`] and [`super::shear_of`], in the same
//! order, and selects the value that the scalar code would have kept: the new values, the
//! diagnostics and the shear number are bitwise those of the scalar code.
//!
//! Only the common case runs on lanes: a fluid, finite drag, dilatancy off or closure (A),
//! and, per cell, mixture before or after the step, solid present, no clipping, finite
//! values. The Coulomb step is the scalar one lane by lane: held with a margin, `hypot` for
//! the others (near-ties included), and for a moving solid whose friction depends on its
//! speed the scalar Illinois regula falsi, each lane frozen where its scalar loop stops
//! ([`regula_falsi`]). [`cells_lanes`] returns a mask of the lanes that left the lane case (the
//! shallow-water branch of a cell whose mixture vanished, no solid, an infinite drag, a
//! clipped or non-finite state, a shear rate at rest that is not zero): the caller replaces
//! those lanes by the scalar update of their cells. Checked against the scalar update on many
//! random cell states by the unit test `lane_cell_update_is_bitwise_the_scalar_one`.
//!
//! The lanes are AVX registers: this code runs only inside the AVX2 (four lanes) and
//! AVX-512 (eight lanes, then four) copies of the cell pass ([`super::UpdateCtx::run_cells`],
//! on CPUs detected to have them).

use super::edge4::{gather4, transpose8x4, EdgeLanes, Side};
use super::{at, Dilatancy, EdgeRec, FluidFriction, Prim, UpdateCtx, FLUX_HF};
use crate::closures::PermeabilityLaw;
use crate::solver::lanes::F4;
use crate::solver::lanes8::{Lane, LaneMask, F8};

/// A lane width of the cell update ([`F4`]: four cells per group, AVX2; [`F8`]: eight,
/// AVX-512): what [`cells_lanes`] reads and writes.
/// Slices have [`Lane::LANES`] values.
pub(super) trait CellLanes: Lane {
    /// `x[c..c + LANES]` as lanes: unaligned vector loads.
    ///
    /// # Safety
    /// `c + LANES <= x.len()`; the CPU has the lanes' instruction set.
    unsafe fn load(x: &[f64], c: usize) -> Self;
    /// the lanes `x[0..LANES]`
    fn from_slice(x: &[f64]) -> Self;
    /// the records of `LANES` cells as lanes
    fn side(p: &[&Prim]) -> Side<Self>;
    /// The sixteen fields of `LANES` edge records as lanes (field k of [`EdgeRec::rows`] order
    /// in element k).
    fn records(r: &[&EdgeRec]) -> [Self; 16];
    /// The lanes as the first `LANES` values of an array (the rest +0).
    fn to_lanes(self) -> [f64; 8];
    /// The mask whose lane j is bit j of `bits`.
    fn mask_bits(bits: u8) -> Self::M;
}

impl CellLanes for F4 {
    #[inline(always)]
    unsafe fn load(x: &[f64], c: usize) -> F4 {
        debug_assert!(c + 4 <= x.len());
        // SAFETY: the caller's contract
        unsafe { F4(std::arch::x86_64::_mm256_loadu_pd(x.as_ptr().add(c))) }
    }
    #[inline(always)]
    fn from_slice(x: &[f64]) -> F4 {
        <F4 as EdgeLanes>::from_slice(x)
    }
    #[inline(always)]
    fn side(p: &[&Prim]) -> Side<F4> {
        <F4 as EdgeLanes>::side(p)
    }
    #[inline(always)]
    fn records(r: &[&EdgeRec]) -> [F4; 16] {
        gather4([r[0], r[1], r[2], r[3]])
    }
    #[inline(always)]
    fn to_lanes(self) -> [f64; 8] {
        let [a, b, c, d] = self.to_array();
        [a, b, c, d, 0.0, 0.0, 0.0, 0.0]
    }
    #[inline(always)]
    fn mask_bits(bits: u8) -> Self::M {
        <F4 as EdgeLanes>::mask_bits(bits)
    }
}

impl CellLanes for F8 {
    #[inline(always)]
    unsafe fn load(x: &[f64], c: usize) -> F8 {
        debug_assert!(c + 8 <= x.len());
        // SAFETY: the caller's contract
        unsafe { F8(std::arch::x86_64::_mm512_loadu_pd(x.as_ptr().add(c))) }
    }
    #[inline(always)]
    fn from_slice(x: &[f64]) -> F8 {
        <F8 as EdgeLanes>::from_slice(x)
    }
    #[inline(always)]
    fn side(p: &[&Prim]) -> Side<F8> {
        <F8 as EdgeLanes>::side(p)
    }
    /// four 8 × 4 transposes ([`transpose8x4`])
    #[inline(always)]
    fn records(r: &[&EdgeRec]) -> [F8; 16] {
        let rows = [
            r[0].rows(),
            r[1].rows(),
            r[2].rows(),
            r[3].rows(),
            r[4].rows(),
            r[5].rows(),
            r[6].rows(),
            r[7].rows(),
        ];
        let mut f = [F8::splat(0.0); 16];
        for g in 0..4 {
            let t = transpose8x4([
                &rows[0][g],
                &rows[1][g],
                &rows[2][g],
                &rows[3][g],
                &rows[4][g],
                &rows[5][g],
                &rows[6][g],
                &rows[7][g],
            ]);
            f[4 * g..4 * g + 4].copy_from_slice(&t);
        }
        f
    }
    #[inline(always)]
    fn to_lanes(self) -> [f64; 8] {
        self.to_array()
    }
    #[inline(always)]
    fn mask_bits(bits: u8) -> Self::M {
        <F8 as EdgeLanes>::mask_bits(bits)
    }
}

/// `f(i + j)` in lane j, j < `L::LANES` (a scalar closure: no lane operation inside it).
#[inline(always)]
fn lanes_of<L: CellLanes>(i: usize, f: impl Fn(usize) -> f64) -> L {
    let mut v = [0.0; 8];
    for (j, x) in v.iter_mut().enumerate().take(L::LANES) {
        *x = f(i + j);
    }
    L::from_slice(&v[..L::LANES])
}

/// The results of [`cells_lanes`] for `W` consecutive cells, lane j for cell c + j (values
/// past `W` unused).
pub(super) struct Cells {
    /// the new conserved values (sol, mw, h_f, sv, wu, fu) after the dry-layer cleanup:
    /// `o[i][j]` is value i of lane j
    pub(super) o: [[f64; 8]; 9],
    /// the diagnostics [`CellDiag::p_e_b`], [`CellDiag::p_s_b`], [`CellDiag::tan_delta_eff`],
    /// [`CellDiag::v_f`], [`CellDiag::dilatancy`], [`CellDiag::hm_phi`] per lane
    pub(super) diag: [[f64; 8]; 6],
    /// bit j: [`CellDiag::limited`] of lane j
    pub(super) limited: u8,
    /// the shear number F of the new values
    pub(super) shear: [f64; 8],
    /// bit j: lane j left the lane case; its results are not valid (take the scalar update)
    pub(super) fallback: u8,
}

impl Cells {
    /// The diagnostics of lane `j` (the unit tests compare them with the scalar ones).
    #[cfg(test)]
    pub(super) fn diag(&self, j: usize) -> super::CellDiag {
        let d = &self.diag;
        super::CellDiag {
            p_e_b: d[0][j],
            p_e_mean: 2.0 / 3.0 * d[0][j],
            p_s_b: d[1][j],
            tan_delta_eff: d[2][j],
            v_f: d[3][j],
            dilatancy: d[4][j],
            hm_phi: d[5][j],
            limited: self.limited & (1 << j) != 0,
        }
    }
}

/// Whether the physics of `ctx` is the lane case of [`cells_lanes`] (the per-cell conditions are
/// checked inside).
#[inline(always)]
pub(super) fn lanes_apply(ctx: &UpdateCtx<'_>) -> bool {
    let ph = &ctx.ph;
    ph.fast_paths
        && ph.has_fluid
        && !ph.infinite_drag
        && matches!(ph.dilatancy, Dilatancy::Off | Dilatancy::A)
}

/// [`super::FluidFriction::coefficient`] per lane.
#[inline(always)]
fn coefficient4<L: Lane>(f: FluidFriction, rho_f: f64, slip: L) -> L {
    match f {
        FluidFriction::Constant(k) => L::splat(k),
        FluidFriction::Quadratic(c) => L::splat(c * rho_f) * slip,
    }
}

/// The scalar update of cells `c..c + W` ([`super::UpdateCtx::finished_generic`]) for the
/// lanes that stay in the lane case; the others are flagged in [`Cells::fallback`].
///
/// # Safety
/// `c + W` cells exist and every per-cell and per-edge array of `ctx` has one value per cell
/// or edge ([`super::TwoPhaseSolver::check_lengths`]); the CPU has the lanes' instruction set
/// (AVX2 for [`F4`], AVX-512F/VL for [`F8`]).
#[inline(always)]
pub(super) unsafe fn cells_lanes<L: CellLanes>(ctx: &UpdateCtx<'_>, c: usize) -> Cells {
    // SAFETY: the caller's contract
    let g = unsafe { gather_lanes::<L>(ctx, c) };
    unsafe { cells_after_gather(ctx, c, g) }
}

/// The sums of the gather of the edge fluxes of `W` cells: the first part of
/// [`cells_lanes`].
pub(super) struct Gathered<L: Lane> {
    /// Σ s_k F_k of the nine conserved values (the top-fluid one with the limited R)
    d: [L; 9],
    /// Σ s_k P_col n_k and Σ s_k P_sol n_k (the side pressures of the records)
    f_col: [L; 2],
    f_sol: [L; 2],
    /// −Σ s_k R_k (limited)
    div_rel: L,
    /// −Σ s_k p̄_e,k n_k
    grad_pe: [L; 2],
    /// the exchange was limited (α of the cell < 1)
    limited: L::M,
}

/// The gather of the edge fluxes of cells `c..c + W` (the first part of [`cells_lanes`]).
///
/// # Safety
/// As [`cells_lanes`].
#[inline(always)]
pub(super) unsafe fn gather_lanes<L: CellLanes>(ctx: &UpdateCtx<'_>, c: usize) -> Gathered<L> {
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let half = L::splat(0.5);
    // SAFETY (every `at` and `load` below): the caller's contract; the links index the
    // solver's own per-edge and per-cell arrays
    let ll = ctx.lane_links;
    let alpha_c = unsafe { L::load(ctx.alpha, c) };
    let w = L::LANES;
    // --- gather of the edge fluxes (as in the scalar code, edge by edge)
    let mut d = [zero; 9];
    let mut f_col = [zero; 2];
    let mut f_sol = [zero; 2];
    let mut div_rel = zero;
    let mut grad_pe = [zero; 2];
    let limited = alpha_c.lt(one);
    let pe_c = unsafe { L::load(ctx.pe_hm, c) };
    for k in 0..3 {
        let (edge, nb) = (&ll.edge[k], &ll.nb[k]);
        let mut r = [&ctx.edge[0]; 8];
        for (j, r) in r.iter_mut().enumerate().take(w) {
            *r = unsafe { at(ctx.edge, *at(edge, c + j) as usize) };
        }
        let f = L::records(&r[..w]);
        let s = unsafe { L::load(&ll.s[k], c) };
        // side 0 of the record where the cell is the first of the edge (s = −l < 0)
        let first = s.lt(zero);
        let nb = |i: usize| unsafe { *at(nb, i) as usize };
        let alpha_nb = lanes_of::<L>(c, |i| unsafe { *at(ctx.alpha, nb(i)) });
        let pe_nb = lanes_of::<L>(c, |i| unsafe { *at(ctx.pe_hm, nb(i)) });
        // the edge normal from the record ([`EdgeRec::n`]); a boundary edge has the cell
        // itself across it ([`super::CellLink::nb`])
        let n = [f[14], f[15]];
        let mut bits = 0;
        for j in 0..w {
            bits |= ((nb(c + j) == c + j) as u8) << j;
        }
        let boundary = L::mask_bits(bits);
        let r_rel = f[9];
        // relative flux, limited by its donor (the first cell of the edge if R > 0)
        let positive = r_rel.gt(zero);
        let donor_c = positive.and(first).or(positive.not().and(first.not()));
        let a = donor_c.select(alpha_c, boundary.select(one, alpha_nb));
        let rel = r_rel.ne(zero).select(a * r_rel, zero);
        for (j, dj) in d.iter_mut().enumerate() {
            let mut fj = f[j];
            if j == FLUX_HF {
                fj = fj + rel;
            }
            *dj = *dj + s * fj;
        }
        div_rel = div_rel - s * rel;
        let pc = first.select(f[10], f[11]);
        let ps = first.select(f[12], f[13]);
        f_col[0] = f_col[0] + s * pc * n[0];
        f_col[1] = f_col[1] + s * pc * n[1];
        f_sol[0] = f_sol[0] + s * ps * n[0];
        f_sol[1] = f_sol[1] + s * ps * n[1];
        let pe_e = half * (pe_c + pe_nb);
        grad_pe[0] = grad_pe[0] - s * pe_e * n[0];
        grad_pe[1] = grad_pe[1] - s * pe_e * n[1];
    }
    Gathered {
        d,
        f_col,
        f_sol,
        div_rel,
        grad_pe,
        limited,
    }
}

/// The rest of [`cells_lanes`] after [`gather_lanes`].
///
/// # Safety
/// As [`cells_lanes`].
#[inline(always)]
pub(super) unsafe fn cells_after_gather<L: CellLanes>(
    ctx: &UpdateCtx<'_>,
    c: usize,
    g: Gathered<L>,
) -> Cells {
    let w = L::LANES;
    let ph = &ctx.ph;
    let cl = &ctx.params.closures;
    let dry = L::splat(ctx.dry);
    let dt = L::splat(ctx.dt);
    let zero = L::splat(0.0);
    let one = L::splat(1.0);
    let half = L::splat(0.5);
    let Gathered {
        d,
        f_col,
        f_sol,
        div_rel,
        grad_pe,
        mut limited,
    } = g;
    // SAFETY (every `at` and `load` below): the caller's contract
    let mut p0 = [&ctx.prim[c]; 8];
    for (j, p) in p0.iter_mut().enumerate().take(w) {
        *p = unsafe { at(ctx.prim, c + j) };
    }
    let p0 = &p0[..w];
    // the cell's own values, loaded after the gather (shorter live ranges)
    let q0 = ctx.q0;
    let q: [L; 9] = [
        unsafe { L::load(&q0.sol, c) },
        unsafe { L::load(&q0.mw, c) },
        unsafe { L::load(&q0.hf, c) },
        unsafe { L::load(&q0.sv[0], c) },
        unsafe { L::load(&q0.sv[1], c) },
        unsafe { L::load(&q0.wu[0], c) },
        unsafe { L::load(&q0.wu[1], c) },
        unsafe { L::load(&q0.fu[0], c) },
        unsafe { L::load(&q0.fu[1], c) },
    ];
    let tan_delta = unsafe { L::load(&ctx.statics.tan_delta, c) };
    let perm = unsafe { L::load(&ctx.statics.permeability_factor, c) };
    let gb = [
        lanes_of::<L>(c, |i| unsafe { at(ctx.grad_b, i)[0] }),
        lanes_of::<L>(c, |i| unsafe { at(ctx.grad_b, i)[1] }),
    ];
    let Side {
        hm: p0_hm,
        phi: p0_phi,
        v: p0_v,
        u: p0_u,
        uf: p0_uf,
        ..
    } = L::side(p0);
    let od_p_e_b = unsafe { L::load(ctx.pe_bed, c) };

    // 1/|T| (precomputed: the same value as the scalar 1.0 / area)
    let inv = unsafe { L::load(ctx.inv_area, c) };
    let sol = q[0] + dt * (d[0] * inv);
    let mut mw = q[1] + dt * (d[1] * inv);
    let mut hf = q[2] + dt * (d[2] * inv);
    let div_rel = div_rel * inv;
    let (s0, w0, h0) = (q[0], q[1], q[2]);
    let col0 = s0 + w0 + h0;
    let col0_pos = col0.gt(zero);
    let a_s = col0_pos.or_zero(L::splat(ph.rho_ratio) * s0 / col0);
    let a_w = col0_pos.or_zero(w0 / col0);
    let a_f = col0_pos.or_zero(h0 / col0);
    let mut sv = [zero; 2];
    let mut wu = [zero; 2];
    let mut fu = [zero; 2];
    for k in 0..2 {
        let fc = f_col[k] * inv;
        sv[k] = q[3 + k] + dt * (d[3 + k] * inv + a_s * fc + f_sol[k] * inv);
        wu[k] = q[5 + k] + dt * (d[5 + k] * inv + a_w * fc);
        fu[k] = q[7 + k] + dt * (d[7 + k] * inv + a_f * fc);
    }
    let hm0 = p0_hm;
    let hm_new = sol + mw;
    // the scalar shallow-water branch (no mixture before or after): not a lane case
    let mut fallback = hm_new.gt(dry).or(hm0.gt(dry)).not();

    // --- explicit sources
    sv[0] = sv[0] - dt * L::splat(ph.reduced) * L::splat(ph.g_t) * sol;
    {
        let fluid = one - p0_phi;
        let (rho_s, rho_f) = (L::splat(ph.rho_s), L::splat(ph.rho_f));
        for k in 0..2 {
            let force = fluid * (grad_pe[k] * inv + od_p_e_b * gb[k]);
            let impulse = dt * force;
            if impulse.eq(zero).all() {
                // no excess pore pressure around (a cell at rest): ±0/ρ is the same ±0
                sv[k] = sv[k] + impulse;
                wu[k] = wu[k] - impulse;
            } else {
                sv[k] = sv[k] + impulse / rho_s;
                wu[k] = wu[k] - impulse / rho_f;
            }
        }
    }

    // --- dilatancy (implicit in φ) and the exchange with the top layer
    let speed0 = (p0_v[0] * p0_v[0] + p0_v[1] * p0_v[1]).sqrt();
    let factor = L::splat(cl.shear_rate_factor);
    let drho_g = L::splat(ph.rho_s - ph.rho_f);
    let g_n = L::splat(ph.g_n);
    let tiny = L::splat(1e-12);
    // β and the (4.15) factor of the mixture ([`material4`])
    let hm = sol + mw;
    let gd = if ctx.dry >= 0.0 && speed0.eq(zero).all() {
        // no lane moved at the start of the step: (+0)/h_m with h_m > dry ≥ 0 is +0
        zero
    } else {
        hm.gt(dry).or_zero(factor * speed0.abs() / hm)
    };
    let (phi, p_hydro, beta, excess) = material4(ctx, sol, mw, perm);
    let mut phi_new = phi;
    let mut rate = zero;
    let mut p_e_b = zero;
    let mut tan_eff = tan_delta;
    let kd = L::splat(cl.dilatancy_k);
    let phi_c_stat = L::splat(cl.phi_c_stat);
    let moving = gd.gt(zero).and(sol.gt(zero));
    // (the divisions of this block, of the exchange below and of the Coulomb step are the
    // bottleneck of the lanes: skipped where no lane needs them)
    if ph.dilatancy == Dilatancy::A && moving.any() {
        // closure (A) at γ̇ ≠ 0
        let (p_s_b, phi_ceq) = closure_a4(cl, excess, gd, p_hydro, phi);
        let tan_psi = kd * (phi - phi_ceq);
        // φ_c^eq.max(min): min where NaN, as `f64::max`
        let phi_c = L::splat(ctx.params.min_critical_fraction).max_num(phi_ceq);
        // [`super::implicit_fraction`]
        let w = dt * (kd * gd) * phi;
        let phi_c = phi_c.lt(zero).select(zero, phi_c);
        let phi_c = phi_c.gt(one).select(one, phi_c);
        let implicit = (phi + w * phi_c) / (one + w);
        phi_new = moving.select(implicit, phi_new);
        p_e_b = moving.select(p_hydro - p_s_b, p_e_b);
        tan_eff = moving.select(tan_delta + tan_psi, tan_eff);
        rate = moving.select(gd * tan_psi, rate);
    }
    let change = phi_new.ne(phi).and(phi_new.gt(zero));
    let (phi_after, dil_rate, hm_phi, v_f);
    if change.any() || !(ctx.dt > 0.0 && ctx.dt.is_finite()) {
        let target = sol / phi_new - sol;
        let dm = target - mw;
        let cap = dm.gt(hf);
        let dm = cap.select(hf, dm);
        limited = limited.or(change.and(cap));
        let dmw = change.or_zero(dm);
        mw = change.select(mw + dm, mw);
        hf = change.select(hf - dm, hf);
        let hm = sol + mw;
        phi_after = hm.gt(zero).or_zero(sol / hm);
        dil_rate = hm0.gt(zero).or_zero(dmw / (dt * hm0));
        hm_phi = dmw / dt;
        // −dmw/dt of the scalar code: the same bits as −(dmw/dt)
        v_f = hm_phi.neg() - div_rel;
    } else {
        // no exchange in any lane: dmw = +0, mw and φ unchanged, +0/(dt h_m0) = +0 where
        // dt h_m0 > 0 (other lanes to the scalar code), +0/dt = +0
        phi_after = phi;
        fallback = fallback.or(hm0.gt(zero).and((dt * hm0).gt(zero).not()));
        dil_rate = zero;
        hm_phi = zero;
        v_f = L::splat(-0.0) - div_rel;
    }
    let (hm, phi) = (sol + mw, phi_after);
    // --- interface momentum transfer −ρ_f V_f (u+u_f)/2, V_f = −h_mΦ − ∇·R
    {
        let top0 = h0.gt(dry);
        for k in 0..2 {
            let uf_ref = top0.select(p0_uf[k], p0_u[k]);
            let t = dt * v_f * half * (p0_u[k] + uf_ref);
            wu[k] = wu[k] - t;
            fu[k] = fu[k] + t;
        }
    }
    // --- implicit drag, fluid frictions, viscous and Coulomb friction
    let has_solid = sol.gt(zero);
    // no solid: the scalar "pore fluid alone" branch, not a lane case
    fallback = fallback.or(has_solid.not());
    fallback = fallback.or((L::splat(ph.rho_s) * sol).gt(zero).not());
    let (mut bed_p_e_b, mut bed_tan, mut bed_p_s_b, tau);
    if ph.coulomb {
        // the friction's material is that of the volumes after the dilatancy step (the
        // scalar code reuses the material before it where mw is bitwise unchanged: the same
        // values); at rest only its φ and hydrostatic pressure enter
        let m_phi = phi;
        let m_hydro = phi * drho_g * g_n * hm;
        // the bed at rest ([`super::UpdateCtx::bed_closure`] at γ̇ = shear_rate(0, h_m))
        let gd0 = if ctx.dry >= 0.0 {
            // (+0)/h_m with h_m > dry ≥ 0 is +0
            zero
        } else {
            hm.gt(dry).and(has_solid).or_zero(factor * zero / hm)
        };
        // a non-zero γ̇ at rest (h_m not finite) is not a lane case
        fallback = fallback.or(gd0.ne(zero));
        let (pe, te) = match ph.dilatancy {
            Dilatancy::A => (zero, tan_delta + kd * (m_phi - phi_c_stat)),
            _ => (zero, tan_delta),
        };
        bed_p_e_b = pe;
        bed_tan = te;
        bed_p_s_b = m_hydro - pe;
        tau = bed_tan.max0() * bed_p_s_b.max0();
    } else {
        bed_p_e_b = p_e_b;
        bed_tan = tan_eff;
        bed_p_s_b = phi * drho_g * g_n * hm - p_e_b;
        tau = zero;
    }
    let velocity_dependent = ph.coulomb && ph.dilatancy != Dilatancy::Off;
    let (rho_s, rho_f) = (L::splat(ph.rho_s), L::splat(ph.rho_f));
    let (ms, mwm, mf) = (rho_s * sol, rho_f * mw, rho_f * hf);
    let a = dt * beta * hm;
    let slip_i = {
        let du = [p0_uf[0] - p0_u[0], p0_uf[1] - p0_u[1]];
        (du[0] * du[0] + du[1] * du[1]).sqrt()
    };
    let speed_u = (p0_u[0] * p0_u[0] + p0_u[1] * p0_u[1]).sqrt();
    let ki = hf
        .gt(dry)
        .or_zero(dt * coefficient4(ctx.params.k_i, ph.rho_f, slip_i));
    let kb = dt * coefficient4(ctx.params.k_b, ph.rho_f, speed_u);
    let cv = if ph.viscous {
        hm.gt(dry).or_zero(
            dt * L::splat(cl.k1) * L::splat(cl.eta_f) * L::splat(cl.shear_rate_factor) / hm,
        )
    } else {
        zero
    };
    let ps_star = [rho_s * sv[0], rho_s * sv[1]];
    let pw_star = [rho_f * wu[0], rho_f * wu[1]];
    let pf_star = [rho_f * fu[0], rho_f * fu[1]];
    let kappa = if ph.infinite_ki {
        mf
    } else {
        (mf + ki).gt(zero).or_zero(ki * mf / (mf + ki))
    };
    let mf_pos = mf.gt(zero);
    let uf_star = [
        mf_pos.or_zero(pf_star[0] / mf),
        mf_pos.or_zero(pf_star[1] / mf),
    ];
    // u = v by an infinite a (the scalar mixture branch): not a lane case
    fallback = fallback.or(ms
        .gt(zero)
        .and(mwm.gt(zero))
        .and(a.abs().eq(L::splat(f64::INFINITY))));
    let dd = mwm + a + kappa + kb;
    let dd_pos = dd.gt(zero);
    let gain = dd_pos.or_zero(a * (mwm + kappa + kb) / dd);
    let pw = [
        dd_pos.or_zero(a * (pw_star[0] + kappa * uf_star[0]) / dd),
        dd_pos.or_zero(a * (pw_star[1] + kappa * uf_star[1]) / dd),
    ];
    let mm = ms + gain + cv;
    let p = [ps_star[0] + pw[0], ps_star[1] + pw[1]];
    let impulse = dt * tau;
    let mm_pos = mm.gt(zero);
    let v: [L; 2];
    // the solid stopped in every lane (v = +0 exactly)
    let stopped_all;
    if velocity_dependent {
        // [`super::below_threshold`]: held with a margin
        let both0 = p[0].eq(zero).and(p[1].eq(zero));
        let n2 = p[0] * p[0] + p[1] * p[1];
        let margin = n2
            .gt(L::splat(1e-290))
            .and(n2.lt(L::splat(1e290)))
            .and((n2.sqrt() * L::splat(1.0 + 1e-12)).lt(impulse));
        let below = both0.and(zero.le(impulse)).or(both0.not().and(margin));
        let held = mm_pos.not().or(below);
        let mut vv = [zero, zero];
        if held.all() == false {
            // |p| by `hypot` in the other lanes (as the scalar code), then the near-ties
            let (pa, pb, hb) = (p[0].to_lanes(), p[1].to_lanes(), held.bits());
            let pn = lanes_of::<L>(0, |j| {
                if hb & (1 << j) != 0 {
                    1.0
                } else {
                    pa[j].hypot(pb[j])
                }
            });
            let moving = held.not().and(pn.le(impulse).not());
            if moving.any() {
                let (m_phi, m_hydro, _, m_excess) = material4(ctx, sol, mw, perm);
                let (bf, s_new) = regula_falsi(&Friction {
                    ctx,
                    sheared: hm.gt(dry).and(has_solid),
                    hm,
                    phi: m_phi,
                    p_hydro: m_hydro,
                    excess: m_excess,
                    tan_delta,
                    mm,
                    pn,
                    impulse,
                    moving,
                });
                bed_p_e_b = moving.select(bf[0], bed_p_e_b);
                bed_tan = moving.select(bf[1], bed_tan);
                bed_p_s_b = moving.select(bf[2], bed_p_s_b);
                vv = [
                    moving.or_zero(p[0] / pn * s_new),
                    moving.or_zero(p[1] / pn * s_new),
                ];
            }
        }
        stopped_all = held.all();
        v = vv;
    } else {
        // [`super::coulomb`]
        let norm = (p[0] * p[0] + p[1] * p[1]).sqrt();
        let stop = mm_pos.not().or(norm.le(impulse));
        let f = (one - impulse / norm) / mm;
        v = [stop.select(zero, p[0] * f), stop.select(zero, p[1] * f)];
        stopped_all = stop.all();
    }
    let mut u = [zero; 2];
    for k in 0..2 {
        u[k] = dd_pos.select((pw_star[k] + kappa * uf_star[k] + a * v[k]) / dd, v[k]);
    }
    let mut uf = [zero; 2];
    for k in 0..2 {
        uf[k] = mf_pos.or_zero(if ph.infinite_ki {
            u[k]
        } else {
            (pf_star[k] + ki * u[k]) / (mf + ki)
        });
    }
    let keep_fu = if ph.infinite_ki {
        <L::M as LaneMask<L>>::splat(false)
    } else {
        ki.eq(zero)
    };
    for k in 0..2 {
        wu[k] = mw * u[k];
        fu[k] = keep_fu.select(fu[k], hf * uf[k]);
    }
    sv = [sol * v[0], sol * v[1]];
    let dil = rate.ne(zero).select(rate, dil_rate);

    // --- [`super::finish_cell`]: non-finite or negative thicknesses are not a lane case
    let mut o = [sol, mw, hf, sv[0], sv[1], wu[0], wu[1], fu[0], fu[1]];
    for x in &o {
        fallback = fallback.or(x.is_finite().not());
    }
    for x in &o[..3] {
        fallback = fallback.or(x.lt(zero));
    }
    let dry_m = (o[0] + o[1]).le(dry);
    for x in &mut o[3..7] {
        *x = dry_m.select(zero, *x);
    }
    let dry_f = o[2].le(dry);
    for x in &mut o[7..9] {
        *x = dry_f.select(zero, *x);
    }
    // --- [`super::shear_of`] of the new values
    let shear = {
        let (sol, mw, hf) = (o[0], o[1], o[2]);
        let hm = sol + mw;
        let absent = hm.le(dry).or(hf.le(dry));
        let tiny = tiny * hm;
        let (has_s, has_w) = (sol.gt(tiny), mw.gt(tiny));
        let mut vv = [zero; 2];
        let mut uu = [zero; 2];
        for k in 0..2 {
            // the solid momentum is sol·(+0) = +0 (or cleaned to +0) where the solid
            // stopped, and +0/sol = +0 for sol > 0
            let v0 = if stopped_all {
                zero
            } else {
                has_s.or_zero(o[3 + k] / sol)
            };
            let u0 = has_w.or_zero(o[5 + k] / mw);
            vv[k] = has_s.select(v0, u0);
            uu[k] = has_w.select(u0, vv[k]);
        }
        let uf = [o[7] / hf, o[8] / hf];
        let (ms, mf) = (rho_s * sol, rho_f * mw);
        let m1 = ms + mf;
        let um = [
            (ms * vv[0] + mf * uu[0]) / m1,
            (ms * vv[1] + mf * uu[1]) / m1,
        ];
        let dv = [um[0] - uf[0], um[1] - uf[1]];
        let d2 = dv[0] * dv[0] + dv[1] * dv[1];
        let r = rho_f * hm / m1;
        let denom = g_n * (one - r) * (hm + hf);
        let f = denom.gt(zero).select(d2 / denom, L::splat(f64::INFINITY));
        absent.or(d2.eq(zero)).select(zero, f)
    };

    let mut out = Cells {
        o: [[0.0; 8]; 9],
        diag: [[0.0; 8]; 6],
        limited: limited.bits(),
        shear: shear.to_lanes(),
        fallback: fallback.bits(),
    };
    for (a, x) in out.o.iter_mut().zip(&o) {
        *a = x.to_lanes();
    }
    let diag = [bed_p_e_b, bed_p_s_b, bed_tan, v_f, dil, hm_phi];
    for (a, x) in out.diag.iter_mut().zip(&diag) {
        *a = x.to_lanes();
    }
    out
}

/// The moving lanes of the Coulomb step with a speed-dependent friction (closure (A)):
/// the data of [`regula_falsi`].
struct Friction<'c, 'a, L: Lane> {
    ctx: &'c UpdateCtx<'a>,
    /// γ̇ = shear_rate(s, h_m) applies (h_m > dry and solid present), h_m after the dilatancy step
    sheared: L::M,
    hm: L,
    /// the friction's material ([`super::UpdateCtx::bed_material`]): φ, p_hydro, the (4.15)
    /// factor, tan δ
    phi: L,
    p_hydro: L,
    excess: L,
    tan_delta: L,
    /// the mass and the momentum norm |P| (`hypot`) of the solid's implicit step
    mm: L,
    pn: L,
    /// dt τ(0), the friction impulse at rest
    impulse: L,
    /// the lanes that move (the others' results are not used)
    moving: L::M,
}

/// [`crate::closures::closure_a_bed_state`] per lane: the solid pressure at the bed p_s|b and
/// the critical fraction φ_c^eq of closure (A) at shear rate `gd`, for the (4.15) factor
/// `excess`, hydrostatic solid pressure `p_hydro` and fraction `phi` (a function, not a
/// closure: inlined into the AVX2 kernel).
#[inline(always)]
fn closure_a4<L: Lane>(
    cl: &crate::closures::ClosureParams,
    excess: L,
    gd: L,
    p_hydro: L,
    phi: L,
) -> (L, L) {
    let (zero, half) = (L::splat(0.0), L::splat(0.5));
    let (kd, phi_c_stat) = (L::splat(cl.dilatancy_k), L::splat(cl.phi_c_stat));
    let k2_eta = L::splat(cl.k2) * L::splat(cl.eta_f);
    let ck = excess * kd * gd;
    let a = p_hydro + ck * (phi - phi_c_stat);
    // ((ck k2) η_f) γ̇ and ((k2 η_f) γ̇)/p_s|b: the association of the scalar code
    let b = ck * L::splat(cl.k2) * L::splat(cl.eta_f) * gd;
    let root = (a * a + L::splat(4.0) * b).sqrt();
    let p_s_b = a
        .ge(zero)
        .select(half * (a + root), L::splat(2.0) * b / (root - a));
    (p_s_b, phi_c_stat - k2_eta * gd / p_s_b)
}

impl<L: Lane> Friction<'_, '_, L> {
    /// [`super::UpdateCtx::bed_closure`] (closure (A)) at speed s: (p_e|b, tan δ_eff, p_s|b).
    #[inline(always)]
    fn bed_at(&self, s: L) -> [L; 3] {
        let cl = &self.ctx.params.closures;
        let zero = L::splat(0.0);
        let gd = self
            .sheared
            .or_zero(L::splat(cl.shear_rate_factor) * s.abs() / self.hm);
        let kd = L::splat(cl.dilatancy_k);
        let phi_c_stat = L::splat(cl.phi_c_stat);
        let (phi, p_hydro) = (self.phi, self.p_hydro);
        let (p_s_b, phi_ceq) = closure_a4(cl, self.excess, gd, p_hydro, phi);
        let at_rest = gd.eq(zero);
        let tan_psi = kd * (phi - at_rest.select(phi_c_stat, phi_ceq));
        let p_e_b = at_rest.select(zero, p_hydro - p_s_b);
        [p_e_b, self.tan_delta + tan_psi, p_hydro - p_e_b]
    }

    /// The function of the root search: M s + dt τ(s) − |P|, and the closure at s.
    #[inline(always)]
    fn f(&self, s: L) -> (L, [L; 3]) {
        let b = self.bed_at(s);
        let dt = L::splat(self.ctx.dt);
        (self.mm * s + dt * (b[1].max0() * b[2].max0()) - self.pn, b)
    }
}

/// The end-of-step speed s of the moving lanes, root of M s + dt τ(s) − |P| by the Illinois
/// regula falsi of the scalar `solve_v` in [`super::UpdateCtx::cell`] (each lane the scalar
/// iterations, frozen where the scalar loop breaks), and the bed closure (p_e|b, tan δ_eff,
/// p_s|b) at that speed.
#[inline(always)]
fn regula_falsi<L: Lane>(fr: &Friction<'_, '_, L>) -> ([L; 3], L) {
    let (zero, half) = (L::splat(0.0), L::splat(0.5));
    let pn = fr.pn;
    let (mut lo, mut hi) = (zero, pn / fr.mm);
    let (mut f_lo, mut f_hi) = (fr.impulse - pn, fr.f(hi).0);
    let mut s_new = hi;
    let mut active = fr.moving.and(f_hi.gt(zero));
    // the scalar `side`: −1 and +1
    let (mut side_lo, mut side_hi) = (
        <L::M as LaneMask<L>>::splat(false),
        <L::M as LaneMask<L>>::splat(false),
    );
    let tol_f = L::splat(1e-13) * pn;
    let mut iterations = 0;
    while active.any() && iterations < 100 {
        iterations += 1;
        let s_try = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        s_new = active.select(s_try, s_new);
        let fs = fr.f(s_try).0;
        let done = fs.abs().le(tol_f).or((hi - lo).le(L::splat(1e-14) * hi));
        let go = active.and(done.not());
        let neg = fs.lt(zero);
        let (go_lo, go_hi) = (go.and(neg), go.and(neg.not()));
        lo = go_lo.select(s_try, lo);
        f_lo = go_lo.select(fs, f_lo);
        f_hi = go_lo.and(side_lo).select(f_hi * half, f_hi);
        hi = go_hi.select(s_try, hi);
        f_hi = go_hi.select(fs, f_hi);
        f_lo = go_hi.and(side_hi).select(f_lo * half, f_lo);
        side_lo = go_lo.or(side_lo.and(go_hi.not()));
        side_hi = go_hi.or(side_hi.and(go_lo.not()));
        active = go;
    }
    (fr.f(s_new).1, s_new)
}

/// [`super::UpdateCtx::bed_material`] per lane for the volumes (sol, mw) and the permeability
/// factors `perm`: (φ, p_hydro, β, the (4.15) factor). A function, not a closure, so that it
/// is inlined into the AVX2 kernel wherever it is used.
#[inline(always)]
fn material4<L: CellLanes>(ctx: &UpdateCtx<'_>, sol: L, mw: L, perm: L) -> (L, L, L, L) {
    let ph = &ctx.ph;
    let cl = &ctx.params.closures;
    let (zero, one) = (L::splat(0.0), L::splat(1.0));
    let tiny = L::splat(1e-12);
    let hm = sol + mw;
    let phi = hm.gt(zero).or_zero(sol / hm);
    let fluid = one - phi;
    let pore = mw.gt(tiny * hm).and(sol.gt(tiny * hm));
    let beta = if ph.drag {
        let kappa = perm
            * match cl.permeability {
                PermeabilityLaw::KozenyCarman { grain_diameter } => {
                    let dd = L::splat(grain_diameter);
                    fluid * fluid * fluid * dd * dd
                        / (L::splat(crate::closures::KOZENY_CARMAN_CONSTANT) * phi * phi)
                }
                law => {
                    let p = phi.to_lanes();
                    lanes_of::<L>(0, |j| law.permeability(p[j]))
                }
            };
        // (…).min(f64::MAX): MAX where NaN, as `f64::min`
        pore.or_zero(L::splat(f64::MAX).min_num(fluid * fluid * L::splat(cl.eta_f) / kappa))
    } else {
        zero
    };
    let p_hydro = phi * L::splat(ph.rho_s - ph.rho_f) * L::splat(ph.g_n) * hm;
    let two = L::splat(2.0);
    let excess = beta
        .gt(zero)
        .or_zero(beta * hm * hm / (two * (one - phi) * (one - phi)));
    (phi, p_hydro, beta, excess)
}
