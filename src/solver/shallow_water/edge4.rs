//! The interior edge passes of the shallow-water solver with the HLL flux, four edges at a
//! time on AVX lanes ([`crate::solver::lanes`]):
//!
//! * [`hydrostatic_hll4`]: the hydrostatic reconstruction (Audusse et al. 2004) and the HLL
//!   flux of [`super::hydrostatic_flux`] with [`crate::flux::flux_hll`], for the normal
//!   states (h*, u·n, u·t) of the 1D problem
//!   ∂_t (h, h u_n, h u_t) + ∂_n (h u_n, h u_n² + g h²/2, h u_n u_t) = 0;
//! * [`rate4`]: the time-step rate `3 l_e s_e / |T|` of the rate pass of MUSCL–Hancock
//!   (the signal speed of [`super::signal_speed`] for HLL).
//!
//! State layout: each side value is `[h, b, u, v]` (depth at the edge midpoint, bed, velocity);
//! four records are transposed into four lanes of each field.
//!
//! Wet/dry cases, each a per-lane select of the scalar code's branch:
//!
//! | left h* | right h* | waves (s_L, s_R) | flux |
//! |:--|:--|:--|:--|
//! | 0 | 0 | – | 0 (speed 0) |
//! | 0 | > 0 | (u_R − 2c_R, u_R + c_R) | HLL |
//! | > 0 | 0 | (u_L − c_L, u_L + 2c_L) | HLL |
//! | > 0 | > 0 | Einfeldt / two-rarefaction | HLL |
//!
//! Every lane performs the IEEE operations of the scalar code in the scalar order, so the
//! results are bitwise those of the scalar pass (unit test
//! `four_lane_edge_passes_are_bitwise_the_scalar_ones`).

use crate::solver::lanes::{F4, M4};

/// The four records' `[mass, mom_first x, mom_first y, mom_second x, mom_second y, rate]`
/// of [`super::EdgeFlux`], as lanes.
pub(super) type Flux4 = [F4; 6];

/// [`crate::flux::physical`] per lane: `[h u_n, h u_n² + g h²/2, h u_n u_t]` with
/// `half_g = 0.5 g`.
#[inline(always)]
fn physical4(h: F4, un: F4, ut: F4, half_g: F4) -> [F4; 3] {
    let q = h * un;
    [q, q * un + half_g * h * h, q * ut]
}

/// The branch of `flux_hll` each lane takes, with its wave speeds. (No closures in the lane
/// code: a closure is compiled without the caller's AVX2 feature, and the intrinsics in it
/// then become calls.)
#[derive(Clone, Copy)]
struct HllPick {
    sl: F4,
    sr: F4,
    inv: F4,
    go_left: M4,
    go_right: M4,
    wet: M4,
}

impl HllPick {
    /// One component of the HLL flux from the physical fluxes and states of both sides:
    /// f_L (s_L ≥ 0), f_R (s_R ≤ 0), else (s_R f_L − s_L f_R + s_L s_R (q_R − q_L)) / (s_R − s_L);
    /// 0 where both sides are dry.
    #[inline(always)]
    fn component(&self, fl: F4, fr: F4, ql: F4, qr: F4) -> F4 {
        let (sl, sr) = (self.sl, self.sr);
        let mid = (sr * fl - sl * fr + sl * sr * (qr - ql)) * self.inv;
        let v = self.go_left.select(fl, self.go_right.select(fr, mid));
        self.wet.or_zero(v)
    }
}

/// The hydrostatic reconstruction of both sides per lane (Audusse et al. 2004):
/// b* = max(b_L, b_R), h*_L,R = max(h + b − b*, 0) (fmax(a, b) = a > b ? a : b), and the
/// normal velocities u·n; returns (h*_L, h*_R, u_n,L, u_n,R).
#[inline(always)]
fn hydrostatic4(n0: F4, n1: F4, l: [F4; 4], r: [F4; 4]) -> (F4, F4, F4, F4) {
    let ([lh, lb, lu, lv], [rh, rb, ru, rv]) = (l, r);
    let zero = F4::splat(0.0);
    let bstar = lb.gt_or(rb);
    let hl = (lh + lb - bstar).gt_or(zero);
    let hr = (rh + rb - bstar).gt_or(zero);
    (hl, hr, lu * n0 + lv * n1, ru * n0 + rv * n1)
}

/// [`super::hydrostatic_flux`] with the HLL flux, per lane: side values `l`, `r` as lanes
/// `[h, b, u, v]`, unit normal `(n0, n1)`, edge length `len`.
#[inline(always)]
pub(super) fn hydrostatic_hll4(g: f64, n0: F4, n1: F4, len: F4, l: [F4; 4], r: [F4; 4]) -> Flux4 {
    let ([lh, _, lu, lv], [rh, _, ru, rv]) = (l, r);
    let zero = F4::splat(0.0);
    let gs = F4::splat(g);
    let half_g = F4::splat(0.5 * g);
    let two = F4::splat(2.0);
    let half = F4::splat(0.5);
    let quarter = F4::splat(0.25);
    let (hl, hr, unl, unr) = hydrostatic4(n0, n1, l, r);
    let utl = lu.neg() * n1 + lv * n0;
    let utr = ru.neg() * n1 + rv * n0;
    // flux_hll: the wave speeds of `wave_speeds` for every wet/dry case
    let (cl, cr) = ((gs * hl).sqrt(), (gs * hr).sqrt());
    let left_dry = hl.le(zero);
    let right_dry = hr.le(zero);
    let cs = (half * (cl + cr) + quarter * (unl - unr)).max0();
    let us = half * (unl + unr) + cl - cr;
    let sl = left_dry.select(
        unr - two * cr,
        right_dry.select(unl - cl, (unl - cl).min_num(us - cs)),
    );
    let sr = left_dry.select(
        unr + cr,
        right_dry.select(unl + two * cl, (unr + cr).max_num(us + cs)),
    );
    let speed = sl.abs().max_num(sr.abs());
    let fl = physical4(hl, unl, utl, half_g);
    let fr = physical4(hr, unr, utr, half_g);
    let ql = [hl, hl * unl, hl * utl];
    let qr = [hr, hr * unr, hr * utr];
    let inv = F4::splat(1.0) / (sr - sl);
    let go_left = sl.ge(zero);
    let go_right = sr.le(zero);
    let wet: M4 = left_dry.and(right_dry).not();
    let pick = HllPick {
        sl,
        sr,
        inv,
        go_left,
        go_right,
        wet,
    };
    let mass = pick.component(fl[0], fr[0], ql[0], qr[0]);
    let mom_n = pick.component(fl[1], fr[1], ql[1], qr[1]);
    let mom_t = pick.component(fl[2], fr[2], ql[2], qr[2]);
    let speed = wet.or_zero(speed);
    // back to x, y and the hydrostatic corrections
    let mx = mom_n * n0 - mom_t * n1;
    let my = mom_n * n1 + mom_t * n0;
    let corr_l = half_g * (lh * lh - hl * hl);
    let corr_r = half_g * (rh * rh - hr * hr);
    [
        len * mass,
        len * (mx + corr_l * n0),
        len * (my + corr_l * n1),
        len * (mx + corr_r * n0),
        len * (my + corr_r * n1),
        len * speed,
    ]
}

/// The rate pass of [`super::RateConsts`] with the HLL signal speed, per lane:
/// `3 l s / a` with `a` the smaller cell area of the edge.
#[inline(always)]
pub(super) fn rate4(g: f64, n0: F4, n1: F4, len: F4, a: F4, l: [F4; 4], r: [F4; 4]) -> F4 {
    let zero = F4::splat(0.0);
    let gs = F4::splat(g);
    let two = F4::splat(2.0);
    let half = F4::splat(0.5);
    let quarter = F4::splat(0.25);
    let (hl, hr, unl, unr) = hydrostatic4(n0, n1, l, r);
    // signal_speed (fmin / fmax: a < b ? a : b, a > b ? a : b)
    let (cl, cr) = ((gs * hl).sqrt(), (gs * hr).sqrt());
    let left_dry = hl.le(zero);
    let right_dry = hr.le(zero);
    let cs = (half * (cl + cr) + quarter * (unl - unr)).gt_or(zero);
    let us = half * (unl + unr) + cl - cr;
    let sl = left_dry.select(
        unr - two * cr,
        right_dry.select(unl - cl, (unl - cl).lt_or(us - cs)),
    );
    let sr = left_dry.select(
        unr + cr,
        right_dry.select(unl + two * cl, (unr + cr).gt_or(us + cs)),
    );
    let speed = left_dry
        .and(right_dry)
        .not()
        .or_zero(sl.abs().gt_or(sr.abs()));
    F4::splat(3.0) * (len * speed) / a
}

/// [`super::reconstruct_cell`] with the four variables `[η, h, u, v]` of one cell as the
/// four lanes: the least-squares gradients, the limiter (Venkatakrishnan where the lane's K
/// is positive, else Barth–Jespersen), the three edge-midpoint values and the bed-slope
/// source. Each lane performs the scalar operations in the scalar order; the branches of the
/// limiter are per-lane selects (bitwise the scalar results: unit test
/// `four_lane_reconstruction_is_bitwise_the_scalar_one`). `VENKAT` false: every K is 0
/// (Barth–Jespersen on all four variables), the Venkatakrishnan branch is not computed.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn reconstruct_cell_lanes<const VENKAT: bool>(
    geom: &super::CellGeom,
    prim: &[super::Prim],
    c: usize,
    area: f64,
    dry: f64,
    g: f64,
    venkat_k: F4,
    side: &mut [super::SideValue; 3],
    src: &mut [f64; 2],
) -> ([f64; 4], [f64; 4]) {
    use super::{ETA, H};
    let pc = &prim[c];
    let (p0, p1, p2) = (
        &prim[geom.nb[0] as usize],
        &prim[geom.nb[1] as usize],
        &prim[geom.nb[2] as usize],
    );
    let wet = pc[H] > dry;
    let p = F4::new(*pc);
    let zero = F4::splat(0.0);
    let (gx, gy) = if wet && geom.lsq && p0[H] > dry && p1[H] > dry && p2[H] > dry {
        let (n0, n1, n2) = (F4::new(*p0), F4::new(*p1), F4::new(*p2));
        let (w, d) = (&geom.w, &geom.d);
        let dq = [n0 - p, n1 - p, n2 - p];
        let ux =
            F4::splat(w[0][0]) * dq[0] + F4::splat(w[1][0]) * dq[1] + F4::splat(w[2][0]) * dq[2];
        let uy =
            F4::splat(w[0][1]) * dq[0] + F4::splat(w[1][1]) * dq[1] + F4::splat(w[2][1]) * dq[2];
        let qmax = p.gt_or(n0).gt_or(n1.gt_or(n2));
        let qmin = p.lt_or(n0).lt_or(n1.lt_or(n2));
        let d20 = ux * F4::splat(d[0][0]) + uy * F4::splat(d[0][1]);
        let d21 = ux * F4::splat(d[1][0]) + uy * F4::splat(d[1][1]);
        let d22 = ux * F4::splat(d[2][0]) + uy * F4::splat(d[2][1]);
        let dpos = d20.gt_or(d21).gt_or(d22.gt_or(zero));
        let dneg = d20.lt_or(d21).lt_or(d22.lt_or(zero));
        let (d1p, d1n) = (qmax - p, qmin - p);
        let r = venkat_k * (qmax - qmin);
        let eps2 = r * r;
        let venkat = venkat_k.gt(zero);
        let two = F4::splat(2.0);
        let one = F4::splat(1.0);
        let lim_p = dpos.gt(F4::splat(1e-300)).and(d1p.lt(two * dpos));
        let lim_n = dneg
            .lt(F4::splat(-1e-300))
            .and(d1n.neg().lt(F4::splat(-2.0) * dneg));
        // the scalar code divides by 1 where the limiter does not act; the quotient is
        // used only where it acts, so the division need not wait for the condition
        // (lanes that do not act may hold any value, even ±∞ or NaN: the selects below
        // drop them)
        let (fp, fn_) = if VENKAT {
            (
                limiter_num(venkat, eps2, d1p, dpos) / limiter_den(venkat, eps2, d1p, dpos),
                limiter_num(venkat, eps2, d1n, dneg) / limiter_den(venkat, eps2, d1n, dneg),
            )
        } else {
            (d1p / dpos, d1n / dneg)
        };
        let phi = lim_p.select(one.lt_or(fp), one);
        let phi = lim_n.select(phi.lt_or(fn_), phi);
        let phi = phi.gt_or(zero);
        (phi * ux, phi * uy)
    } else {
        (zero, zero)
    };
    let dd = &geom.d;
    // a plain array, not `map` with a closure: a closure loses the AVX2 feature
    let e = [
        (p + (gx * F4::splat(dd[0][0]) + gy * F4::splat(dd[0][1]))).to_array(),
        (p + (gx * F4::splat(dd[1][0]) + gy * F4::splat(dd[1][1]))).to_array(),
        (p + (gx * F4::splat(dd[2][0]) + gy * F4::splat(dd[2][1]))).to_array(),
    ];
    let (gx, gy) = (gx.to_array(), gy.to_array());
    super::midpoint_sides_and_source(dd, &e, pc, [gx[ETA], gy[ETA]], area, g, wet, side, src);
    (gx, gy)
}

/// Numerator of the limiter function per lane: Venkatakrishnan d1² + ε² + 2 d1 d2, or
/// Barth–Jespersen d1.
#[inline(always)]
fn limiter_num(venkat: M4, eps2: F4, d1: F4, d2: F4) -> F4 {
    venkat.select(d1 * d1 + eps2 + F4::splat(2.0) * d1 * d2, d1)
}

/// Denominator of the limiter function per lane: Venkatakrishnan d1² + 2 d2² + d1 d2 + ε²,
/// or Barth–Jespersen d2.
#[inline(always)]
fn limiter_den(venkat: M4, eps2: F4, d1: F4, d2: F4) -> F4 {
    venkat.select(d1 * d1 + F4::splat(2.0) * d2 * d2 + d1 * d2 + eps2, d2)
}
