//! The interior edge flux of [`super::edge_flux`] for four edges at once, as straight-line
//! code over lanes of four values (every branch of the scalar flux is a per-lane select), so
//! that the compiler maps each operation to one vector instruction.
//!
//! Each lane performs exactly the IEEE operations of the scalar general path, in the same
//! order, and selects the value that the scalar code would have returned: the records are
//! bitwise those of [`super::edge_flux`] (the single-layer fast path of the scalar code is
//! bitwise its general path, see the unit test `fast_paths_are_bitwise_the_general_path`).
//! Checked against the scalar flux on many edge states by the unit test
//! `four_lane_edge_flux_is_bitwise_the_scalar_one`.

//!
//! The lanes are AVX registers ([`crate::solver::lanes`]): this code runs only inside the AVX2
//! copy of the edge pass ([`super::EdgeCtx`], on CPUs detected to have AVX2).

use super::{
    at, EdgeRec, LimiterCtx, Physics, Prim, PrimFields, TwoPhaseState, FLUX_HF, OCC_MATERIAL,
    OCC_MIXTURE,
};
use crate::solver::lanes::{transpose4, F4, M4};
use crate::solver::lanes8::{Lane, LaneMask, F8, M8};

/// One side of a set of edges: the values of [`Prim`] as lanes ([`Side4`]: four edges,
/// `Side<F8>`: eight).
#[derive(Clone, Copy)]
pub(super) struct Side<L> {
    pub(super) hm: L,
    pub(super) phi: L,
    pub(super) hf: L,
    pub(super) v: [L; 2],
    pub(super) u: [L; 2],
    pub(super) uf: [L; 2],
    /// [`Prim::bed`]
    pub(super) bed: L,
    /// [`Prim::tilt`]
    pub(super) tilt: L,
    /// [`Prim::tan_delta`]
    pub(super) tan_delta: L,
}

/// One side of four edges.
pub(super) type Side4 = Side<F4>;

impl Side<F4> {
    /// The lanes of four cells' records: three 4 × 4 transposes.
    #[inline(always)]
    pub(super) fn of(p: [&Prim; 4]) -> Side4 {
        let [a, b, c, d] = [p[0].rows(), p[1].rows(), p[2].rows(), p[3].rows()];
        let g0 = transpose4([&a[0], &b[0], &c[0], &d[0]]);
        let g1 = transpose4([&a[1], &b[1], &c[1], &d[1]]);
        let g2 = transpose4([&a[2], &b[2], &c[2], &d[2]]);
        Side::from_fields([g0, g1, g2])
    }
}

impl<L: Copy> Side<L> {
    /// The side from the lanes of the twelve fields of [`Prim`] in declaration order (three
    /// groups of four, as [`Prim::rows`]).
    #[inline(always)]
    fn from_fields([g0, g1, g2]: [[L; 4]; 3]) -> Side<L> {
        Side {
            hm: g0[0],
            phi: g0[1],
            hf: g0[2],
            v: [g0[3], g1[0]],
            u: [g1[1], g1[2]],
            uf: [g1[3], g2[0]],
            bed: g2[1],
            tilt: g2[2],
            tan_delta: g2[3],
        }
    }
}

impl Side<F8> {
    /// The lanes of eight cells' records: three 8 × 4 transposes ([`transpose8x4`]).
    #[inline(always)]
    pub(super) fn of8(p: [&Prim; 8]) -> Side<F8> {
        let rows = p.map(Prim::rows);
        // the transposes called here, not in a closure (see `stream_records8`)
        let field = |k: usize| rows.map(|r| &r[k]);
        Side::from_fields([
            transpose8x4(field(0)),
            transpose8x4(field(1)),
            transpose8x4(field(2)),
        ])
    }
}

/// Rows `lo` and `hi` (four f64 each) as the low and the high half of one AVX-512 register
/// (one load and one `vinsertf64x4` from memory).
#[inline(always)]
fn rows_pair(lo: &[f64; 4], hi: &[f64; 4]) -> std::arch::x86_64::__m512d {
    use std::arch::x86_64::*;
    // SAFETY: AVX-512 code entered only where the CPU has AVX-512F (module doc); the loads
    // go through references to four f64
    unsafe {
        _mm512_insertf64x4::<1>(
            _mm512_castpd256_pd512(_mm256_loadu_pd(lo.as_ptr())),
            _mm256_loadu_pd(hi.as_ptr()),
        )
    }
}

/// The 8 × 4 transpose in AVX-512 registers: eight rows of four f64 → four lanes of eight
/// (lane j of field k: `r[j][k]`). Rows 0 and 2, 1 and 3, 4 and 6, 5 and 7 share a register,
/// so that the in-lane unpacks put (a_k, b_k) and (c_k, d_k) in the 128-bit blocks that one
/// `vshuff64x2` per field joins in order: eight shuffles for thirty-two values (two 4 × 4
/// transposes and the join take twenty).
#[inline(always)]
pub(super) fn transpose8x4(r: [&[f64; 4]; 8]) -> [F8; 4] {
    use std::arch::x86_64::*;
    let (ac, bd) = (rows_pair(r[0], r[2]), rows_pair(r[1], r[3]));
    let (eg, fh) = (rows_pair(r[4], r[6]), rows_pair(r[5], r[7]));
    // SAFETY: as in [`rows_pair`]
    unsafe {
        let t0 = _mm512_unpacklo_pd(ac, bd); // a0 b0 a2 b2 | c0 d0 c2 d2
        let t1 = _mm512_unpackhi_pd(ac, bd); // a1 b1 a3 b3 | c1 d1 c3 d3
        let t2 = _mm512_unpacklo_pd(eg, fh); // e0 f0 e2 f2 | g0 h0 g2 h2
        let t3 = _mm512_unpackhi_pd(eg, fh); // e1 f1 e3 f3 | g1 h1 g3 h3
                                             // blocks 0 and 2 of the first operand, then of the second (0x88); 1 and 3 (0xdd)
        [
            F8(_mm512_shuffle_f64x2::<0x88>(t0, t2)),
            F8(_mm512_shuffle_f64x2::<0x88>(t1, t3)),
            F8(_mm512_shuffle_f64x2::<0xdd>(t0, t2)),
            F8(_mm512_shuffle_f64x2::<0xdd>(t1, t3)),
        ]
    }
}

/// [`super::hll`] per lane.
#[inline(always)]
fn hll4<L: Lane>(sl: L, sr: L, inv: L, ql: L, qr: L, fl: L, fr: L) -> L {
    let mid = (sr * fl - sl * fr + sl * sr * (qr - ql)) * inv;
    let zero = L::splat(0.0);
    sl.ge(zero).select(fl, sr.le(zero).select(fr, mid))
}

/// [`super::layer_flux`] per lane (`centred` per lane).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn layer_flux4<L: Lane>(
    sl: L,
    sr: L,
    inv: L,
    hl: L,
    hr: L,
    (unl, utl): (L, L),
    (unr, utr): (L, L),
    centred: L::M,
) -> [L; 3] {
    let (ql, qr) = (hl * unl, hr * unr);
    let fl = [ql, ql * unl, ql * utl];
    let fr = [qr, qr * unr, qr * utr];
    let cl = [hl, ql, hl * utl];
    let cr = [hr, qr, hr * utr];
    let half = L::splat(0.5);
    [
        centred.select(
            half * (fl[0] + fr[0]),
            hll4(sl, sr, inv, cl[0], cr[0], fl[0], fr[0]),
        ),
        centred.select(
            half * (fl[1] + fr[1]),
            hll4(sl, sr, inv, cl[1], cr[1], fl[1], fr[1]),
        ),
        centred.select(
            half * (fl[2] + fr[2]),
            hll4(sl, sr, inv, cl[2], cr[2], fl[2], fr[2]),
        ),
    ]
}

/// [`super::column_wave_speeds`] per lane.
#[inline(always)]
fn column_wave_speeds4<L: Lane>(hl: L, hr: L, cl: L, cr: L, ul: L, ur: L) -> (L, L) {
    let (half, quarter, two) = (L::splat(0.5), L::splat(0.25), L::splat(2.0));
    let zero = L::splat(0.0);
    let cs = half * (cl + cr) + quarter * (ul - ur);
    let us = half * (ul + ur) + cl - cr;
    let cs = cs.max0();
    let wet = ((ul - cl).min_num(us - cs), (ur + cr).max_num(us + cs));
    let left_dry = (ur - two * cr, ur + cr);
    let right_dry = (ul - cl, ul + two * cl);
    let (hl_dry, hr_dry) = (hl.le(zero), hr.le(zero));
    (
        hl_dry.select(left_dry.0, hr_dry.select(right_dry.0, wet.0)),
        hl_dry.select(left_dry.1, hr_dry.select(right_dry.1, wet.1)),
    )
}

/// A velocity in world axes → (normal, tangential) components for the edge normal `n`
/// (a function, not a closure: closures over lanes are called out of line).
#[inline(always)]
fn rot<L: Lane>(w: [L; 2], n: [L; 2]) -> (L, L) {
    (w[0] * n[0] + w[1] * n[1], w[0].neg() * n[1] + w[1] * n[0])
}

/// (normal, tangential) components for the edge normal `n` → world axes.
#[inline(always)]
fn to_world<L: Lane>(mn: L, mt: L, n: [L; 2]) -> [L; 2] {
    [mn * n[0] - mt * n[1], mn * n[1] + mt * n[0]]
}

/// The sixteen record fields ([`EdgeRec::rows`] order) of [`super::edge_flux`] (general
/// path) per lane, for edges with normals `n`, sides `l`, `r`, beds `b*` and tilts `t*`,
/// Coulomb data `tan_delta`, `dist`, and the wave speeds of the records. Generic over the lane
/// width ([`Lane`]): every lane performs exactly the scalar operations. `FLUID`:
/// [`Physics::has_fluid`] (a constant, so that each copy is straight-line code: the callers
/// branch once, outside the kernel).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn edge_fields<L: Lane, const FLUID: bool>(
    ph: &Physics,
    n: [L; 2],
    l: &Side<L>,
    (bl, tl): (L, L),
    r: &Side<L>,
    (br, tr): (L, L),
    (tan_delta, dist): (L, L),
) -> ([L; 16], L) {
    let zero = L::splat(0.0);
    let half = L::splat(0.5);
    let one = L::splat(1.0);
    let friction = tan_delta.gt(zero);
    let g = L::splat(ph.g_n);
    let reduced = L::splat(ph.reduced);
    let bstar = bl.max_num(br);
    let (col_l, col_r) = (l.hm + l.hf, r.hm + r.hf);
    let hcl0 = (col_l + bl - bstar).max0();
    let hcr0 = (col_r + br - bstar).max0();
    let (btl, btr) = (bl + tl, br + tr);
    let btstar = btl.max_num(btr);
    let hcl = (col_l + btl - btstar).max0();
    let hcr = (col_r + btr - btstar).max0();
    let hml = (l.hm + bl - bstar).max0();
    let hmr = (r.hm + br - bstar).max0();
    let (bfl, bfr) = (btl + l.hm, btr + r.hm);
    let bfs = bfl.max_num(bfr);
    let hfl = (l.hf + bfl - bfs).max0();
    let hfr = (r.hf + bfr - bfs).max0();
    let (vl, vr) = (rot(l.v, n), rot(r.v, n));
    let (ul, ur) = (rot(l.u, n), rot(r.u, n));
    let (fl, fr) = (rot(l.uf, n), rot(r.uf, n));
    let corr_col = [
        half * g * (col_l * col_l - hcl * hcl),
        half * g * (col_r * col_r - hcr * hcr),
    ];
    let mut corr_sol = [
        reduced * half * g * l.phi * (l.hm * l.hm - hml * hml),
        reduced * half * g * r.phi * (r.hm * r.hm - hmr * hmr),
    ];
    // lanes past the first early return of the scalar flux
    let live = hcl0.le(zero).and(hcr0.le(zero)).not();
    let mixture = l.hm.gt(zero).or(r.hm.gt(zero));
    let top = l.hf.gt(zero).or(r.hf.gt(zero));
    let (mut sl, mut sr) = (L::splat(f64::INFINITY), L::splat(f64::NEG_INFINITY));
    let (cel_l, cel_r) = ((g * hcl0).sqrt(), (g * hcr0).sqrt());
    let (x, y) = column_wave_speeds4(hcl0, hcr0, cel_l, cel_r, fl.0, fr.0);
    sl = top.select(sl.min_num(x), sl);
    sr = top.select(sr.max_num(y), sr);
    let (x, y) = column_wave_speeds4(hcl0, hcr0, cel_l, cel_r, vl.0, vr.0);
    sl = mixture.select(sl.min_num(x), sl);
    sr = mixture.select(sr.max_num(y), sr);
    if FLUID {
        let (x, y) = column_wave_speeds4(hcl0, hcr0, cel_l, cel_r, ul.0, ur.0);
        sl = mixture.select(sl.min_num(x), sl);
        sr = mixture.select(sr.max_num(y), sr);
    }
    // lanes past the second early return
    let ok = live.and(sl.lt(sr));
    let inv = one / (sr - sl);
    let speed = ok.or_zero(sl.abs().max_num(sr.abs()));
    let p_col = ok.or_zero(hll4(
        sl,
        sr,
        inv,
        zero,
        zero,
        half * g * hcl * hcl,
        half * g * hcr * hcr,
    ));
    let mut q = [zero; 9];
    let top_ok = ok.and(top);
    {
        let f = layer_flux4(sl, sr, inv, hfl, hfr, fl, fr, L::M::splat(false));
        let w = to_world(f[1], f[2], n);
        q[2] = top_ok.or_zero(f[0]);
        q[7] = top_ok.or_zero(w[0]);
        q[8] = top_ok.or_zero(w[1]);
    }
    let mx = ok.and(mixture);
    let p_sol;
    let mut rel = zero;
    {
        let at_rest = l.v[0]
            .eq(zero)
            .and(l.v[1].eq(zero))
            .and(r.v[0].eq(zero))
            .and(r.v[1].eq(zero));
        let held = friction.and(at_rest);
        let fv = layer_flux4(sl, sr, inv, hml, hmr, vl, vr, held);
        let phi_v = fv[0].ge(zero).select(l.phi, r.phi);
        let w = to_world(phi_v * fv[1], phi_v * fv[2], n);
        q[0] = mx.or_zero(phi_v * fv[0]);
        q[1] = mx.or_zero((one - phi_v) * fv[0]);
        q[3] = mx.or_zero(w[0]);
        q[4] = mx.or_zero(w[1]);
        let (psl, psr) = (
            reduced * half * g * l.phi * hml * hml,
            reduced * half * g * r.phi * hmr * hmr,
        );
        let ps = held.select(half * (psl + psr), hll4(sl, sr, inv, zero, zero, psl, psr));
        p_sol = mx.or_zero(ps);
        let hbar = half * (l.hm + r.hm);
        let phibar = half * (l.phi + r.phi);
        let capacity = tan_delta * reduced * g * phibar * hbar * dist;
        let rest = mx.and(held).and((psr - psl).abs().le(capacity));
        let rest_l = reduced * half * g * l.phi * l.hm * l.hm;
        let rest_r = reduced * half * g * r.phi * r.hm * r.hm;
        corr_sol = [
            rest.select(rest_l - ps, corr_sol[0]),
            rest.select(rest_r - ps, corr_sol[1]),
        ];
        if FLUID {
            let fu = layer_flux4(sl, sr, inv, hml, hmr, ul, ur, held);
            let phi_u = fu[0].ge(zero).select(l.phi, r.phi);
            let w = one - phi_u;
            let m = to_world(w * fu[1], w * fu[2], n);
            rel = mx.or_zero(w * fu[0] - (one - phi_v) * fv[0]);
            q[5] = mx.or_zero(m[0]);
            q[6] = mx.or_zero(m[1]);
        }
    }
    (
        [
            q[0],
            q[1],
            q[2],
            q[3],
            q[4],
            q[5],
            q[6],
            q[7],
            q[8],
            rel,
            p_col + corr_col[0],
            p_col + corr_col[1],
            p_sol + corr_sol[0],
            p_sol + corr_sol[1],
            n[0],
            n[1],
        ],
        speed,
    )
}

/// The four records of [`super::edge_flux`] (general path) of the edges with normals `n`,
/// sides `l`, `r`, beds `b*` and tilts `t*`, Coulomb data `tan_delta`, `dist`; `empty`
/// lanes (no material on either side) get the empty record, all written to `out` (four
/// 4 × 4 transposes); returns the wave speeds of the records as lanes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn edge_flux4(
    ph: &Physics,
    n: [F4; 2],
    l: &Side4,
    b_l: (F4, F4),
    r: &Side4,
    b_r: (F4, F4),
    friction: (F4, F4),
    empty: [bool; 4],
    out: &mut [EdgeRec; 4],
) -> F4 {
    let (mut f, speed) = if ph.has_fluid {
        edge_fields::<_, true>(ph, n, l, b_l, r, b_r, friction)
    } else {
        edge_fields::<_, false>(ph, n, l, b_l, r, b_r, friction)
    };
    // empty lanes are +0 in every flux, as [`EdgeRec::empty`] (the normal stays)
    let filled = M4::from_bools(empty).not();
    for x in f[..14].iter_mut() {
        *x = filled.or_zero(*x);
    }
    store_records4(&f, out);
    speed
}

/// [`edge_flux4`] for eight edges (AVX-512 lanes; bit j of `empty`: edge j is empty), the
/// records written by 8 × 4 transposes ([`store_transposed8`]) and their limiter operands
/// ([`EdgeRec::limiter_operands`]) to `lim` from the lanes.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn edge_flux8(
    ph: &Physics,
    n: [F8; 2],
    l: &Side<F8>,
    b_l: (F8, F8),
    r: &Side<F8>,
    b_r: (F8, F8),
    friction: (F8, F8),
    empty: u8,
    (out, lim): (&mut [EdgeRec; 8], &mut [[f64; 2]; 8]),
    stream: bool,
) -> F8 {
    let (mut f, speed) = if ph.has_fluid {
        edge_fields::<_, true>(ph, n, l, b_l, r, b_r, friction)
    } else {
        edge_fields::<_, false>(ph, n, l, b_l, r, b_r, friction)
    };
    let filled = LaneMask::not(M8(empty));
    for x in f[..14].iter_mut() {
        *x = filled.or_zero(*x);
    }
    if stream {
        stream_records8(&f, out);
    } else {
        let [r0, r1, r2, r3, r4, r5, r6, r7] = out;
        let mut rows = [r0, r1, r2, r3, r4, r5, r6, r7].map(EdgeRec::rows_mut);
        for g in 0..4 {
            store_transposed8(
                [f[4 * g], f[4 * g + 1], f[4 * g + 2], f[4 * g + 3]],
                &mut rows,
                g,
            );
        }
    }
    store_pairs8(f[FLUX_HF], f[9], lim);
    speed
}

/// The sixteen fields of eight records as lanes → the records, written with non-temporal
/// stores of whole cache lines (`vmovntpd`, one per line: each 128-byte record is two
/// 64-byte-aligned lines). No read for ownership of the lines: on meshes beyond the cache the
/// edge pass writes its records without reading them from memory first, and the cell update
/// reads them back from memory either way (docs/performance.md §7). The caller issues the
/// store fence before any other pass reads the records.
#[inline(always)]
fn stream_records8(f: &[F8; 16], out: &mut [EdgeRec; 8]) {
    use std::arch::x86_64::*;
    // no closure here (as `std::array::from_fn` would take): a closure is a function of its
    // own without the caller's AVX-512 target features, and one not inlined left every
    // intrinsic of `transposed8` an out-of-line call (two-phase step 2× slower at 50k cells)
    let w: [[__m512d; 4]; 4] = [
        transposed8([f[0], f[1], f[2], f[3]]),
        transposed8([f[4], f[5], f[6], f[7]]),
        transposed8([f[8], f[9], f[10], f[11]]),
        transposed8([f[12], f[13], f[14], f[15]]),
    ];
    // SAFETY: AVX-512 code entered only where the CPU has AVX-512F (module doc); every store
    // writes one whole 64-byte-aligned line of a record of `out` (`EdgeRec` is 128 bytes with
    // 64-byte alignment)
    unsafe {
        for j in 0..4 {
            for (line, (a, b)) in [(w[0][j], w[1][j]), (w[2][j], w[3][j])]
                .into_iter()
                .enumerate()
            {
                // rows 2·line and 2·line + 1 of record j (low halves) and of record j + 4
                // (high halves)
                let lo = _mm512_shuffle_f64x2::<0x44>(a, b);
                let hi = _mm512_shuffle_f64x2::<0xEE>(a, b);
                _mm512_stream_pd(
                    (out[j].rows_mut() as *mut [[f64; 4]; 4] as *mut f64).add(8 * line),
                    lo,
                );
                _mm512_stream_pd(
                    (out[j + 4].rows_mut() as *mut [[f64; 4]; 4] as *mut f64).add(8 * line),
                    hi,
                );
            }
        }
    }
}

/// Lane j of `x` and of `y` → `out[j]` (the limiter operands of eight records).
#[inline(always)]
fn store_pairs8(x: F8, y: F8, out: &mut [[f64; 2]; 8]) {
    use std::arch::x86_64::*;
    // SAFETY: AVX-512 code entered only where the CPU has AVX-512F (module doc); the stores
    // go through a reference to sixteen f64
    unsafe {
        let lo = _mm512_unpacklo_pd(x.0, y.0); // x0 y0 x2 y2 | x4 y4 x6 y6
        let hi = _mm512_unpackhi_pd(x.0, y.0); // x1 y1 x3 y3 | x5 y5 x7 y7
        let first = _mm512_set_epi64(11, 10, 3, 2, 9, 8, 1, 0);
        let second = _mm512_set_epi64(15, 14, 7, 6, 13, 12, 5, 4);
        let p = out.as_mut_ptr() as *mut f64;
        _mm512_storeu_pd(p, _mm512_permutex2var_pd(lo, first, hi));
        _mm512_storeu_pd(p.add(8), _mm512_permutex2var_pd(lo, second, hi));
    }
}

/// The inverse of [`transpose8x4`]: lanes of four fields (lane j: record j) → row `g` (those
/// four fields) of eight records; the records j and j + 4 leave one register as its halves.
#[inline(always)]
fn store_transposed8(cols: [F8; 4], rows: &mut [&mut [[f64; 4]; 4]; 8], g: usize) {
    use std::arch::x86_64::*;
    // SAFETY: as in [`store_pairs8`]; the stores go through references to four f64
    unsafe {
        for (j, w) in transposed8(cols).into_iter().enumerate() {
            let (lo, hi) = F8(w).halves();
            _mm256_storeu_pd(rows[j][g].as_mut_ptr(), lo.0);
            _mm256_storeu_pd(rows[j + 4][g].as_mut_ptr(), hi.0);
        }
    }
}

/// Lanes of four fields (lane j: record j) → element j: those four fields of record j (low
/// half) and of record j + 4 (high half).
#[inline(always)]
fn transposed8(cols: [F8; 4]) -> [std::arch::x86_64::__m512d; 4] {
    use std::arch::x86_64::*;
    // SAFETY: as in [`store_pairs8`] (register operations only)
    unsafe {
        let [F8(a), F8(b), F8(c), F8(d)] = cols;
        let t0 = _mm512_unpacklo_pd(a, b); // a0 b0 a2 b2 | a4 b4 a6 b6
        let t1 = _mm512_unpackhi_pd(a, b); // a1 b1 a3 b3 | a5 b5 a7 b7
        let t2 = _mm512_unpacklo_pd(c, d); // c0 d0 c2 d2 | c4 d4 c6 d6
        let t3 = _mm512_unpackhi_pd(c, d); // c1 d1 c3 d3 | c5 d5 c7 d7
                                           // blocks 0, 0', 2, 2' (records 0 | 4 from t0, t2) and 1, 1', 3, 3' (2 | 6)
        let even = _mm512_set_epi64(13, 12, 5, 4, 9, 8, 1, 0);
        let odd = _mm512_set_epi64(15, 14, 7, 6, 11, 10, 3, 2);
        [
            _mm512_permutex2var_pd(t0, even, t2), // records 0 | 4
            _mm512_permutex2var_pd(t1, even, t3), // 1 | 5
            _mm512_permutex2var_pd(t0, odd, t2),  // 2 | 6
            _mm512_permutex2var_pd(t1, odd, t3),  // 3 | 7
        ]
    }
}

/// A lane width of the interior edge pass ([`F4`]: four edges per group, [`F8`]: eight,
/// AVX-512), for the one generic loop [`super::EdgeCtx::run_lanes`]. Slices have `W` values.
pub(super) trait EdgeLanes: Lane {
    /// [`Self::flux`] writes the records with non-temporal stores where asked to
    /// ([`edge_flux8`]); the four-lane copy ignores the request (plain stores)
    const STREAMS_RECORDS: bool;
    /// edges per group
    const W: usize;
    /// the lanes `x[0..W]`
    fn from_slice(x: &[f64]) -> Self;
    /// the lane conditions `b[0..W]`
    fn mask(b: &[bool]) -> Self::M;
    /// the lane conditions of bits 0..W (bit j: lane j)
    fn mask_bits(bits: u8) -> Self::M;
    /// the lanes of the normals `n[0..W]` (x, then y)
    fn normals(n: &[[f64; 2]]) -> [Self; 2];
    /// the records of `W` cells as lanes
    fn side(p: &[&Prim]) -> Side<Self>;
    /// [`edge_flux4`] / [`edge_flux8`]: the records of `W` edges (bit j of `empty`: edge j is
    /// empty) written to `out` and their limiter operands to `lim`, their wave speeds
    /// returned
    #[allow(clippy::too_many_arguments)]
    fn flux(
        ph: &Physics,
        n: [Self; 2],
        l: (&Side<Self>, (Self, Self)),
        r: (&Side<Self>, (Self, Self)),
        friction: (Self, Self),
        empty: u8,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        stream: bool,
    ) -> Self;
    /// the largest lane by `f64::max` from +0, lane by lane (as the scalar loop)
    fn max_lanes(self) -> f64;
    /// the lanes to `out[0..W]`
    fn store(self, out: &mut [f64]);
}

impl EdgeLanes for F4 {
    const W: usize = 4;
    const STREAMS_RECORDS: bool = false;
    #[inline(always)]
    fn from_slice(x: &[f64]) -> F4 {
        F4::new(x.try_into().expect("four values"))
    }
    #[inline(always)]
    fn mask(b: &[bool]) -> M4 {
        M4::from_bools(b.try_into().expect("four conditions"))
    }
    #[inline(always)]
    fn mask_bits(bits: u8) -> M4 {
        M4::from_bools(std::array::from_fn(|j| bits >> j & 1 != 0))
    }
    #[inline(always)]
    fn normals(n: &[[f64; 2]]) -> [F4; 2] {
        let n: &[[f64; 2]; 4] = n.try_into().expect("four normals");
        [
            F4::new([n[0][0], n[1][0], n[2][0], n[3][0]]),
            F4::new([n[0][1], n[1][1], n[2][1], n[3][1]]),
        ]
    }
    #[inline(always)]
    fn side(p: &[&Prim]) -> Side4 {
        Side4::of([p[0], p[1], p[2], p[3]])
    }
    #[inline(always)]
    fn flux(
        ph: &Physics,
        n: [F4; 2],
        l: (&Side4, (F4, F4)),
        r: (&Side4, (F4, F4)),
        friction: (F4, F4),
        empty: u8,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        _stream: bool,
    ) -> F4 {
        let speed = edge_flux4(
            ph,
            n,
            l.0,
            l.1,
            r.0,
            r.1,
            friction,
            std::array::from_fn(|j| empty >> j & 1 != 0),
            out.try_into().expect("four records"),
        );
        for (l, r) in lim.iter_mut().zip(out.iter()) {
            *l = r.limiter_operands();
        }
        speed
    }
    #[inline(always)]
    fn max_lanes(self) -> f64 {
        self.to_array().into_iter().fold(0.0, f64::max)
    }
    #[inline(always)]
    fn store(self, out: &mut [f64]) {
        let out: &mut [f64; 4] = out.try_into().expect("four values");
        *out = self.to_array();
    }
}

impl EdgeLanes for F8 {
    const W: usize = 8;
    const STREAMS_RECORDS: bool = true;
    #[inline(always)]
    fn from_slice(x: &[f64]) -> F8 {
        F8::new(x.try_into().expect("eight values"))
    }
    #[inline(always)]
    fn mask(b: &[bool]) -> M8 {
        M8::from_bools(b.try_into().expect("eight conditions"))
    }
    #[inline(always)]
    fn mask_bits(bits: u8) -> M8 {
        M8(bits)
    }
    /// Two loads of eight interleaved (x, y) pairs and two `vpermt2pd`.
    #[inline(always)]
    fn normals(n: &[[f64; 2]]) -> [F8; 2] {
        use std::arch::x86_64::*;
        let n: &[[f64; 2]; 8] = n.try_into().expect("eight normals");
        // SAFETY: AVX-512 code entered only where the CPU has AVX-512F (module doc); the
        // loads read the sixteen f64 of `n`
        unsafe {
            let p = n.as_ptr() as *const f64;
            let (lo, hi) = (_mm512_loadu_pd(p), _mm512_loadu_pd(p.add(8)));
            [
                F8(_mm512_permutex2var_pd(
                    lo,
                    _mm512_set_epi64(14, 12, 10, 8, 6, 4, 2, 0),
                    hi,
                )),
                F8(_mm512_permutex2var_pd(
                    lo,
                    _mm512_set_epi64(15, 13, 11, 9, 7, 5, 3, 1),
                    hi,
                )),
            ]
        }
    }
    #[inline(always)]
    fn side(p: &[&Prim]) -> Side<F8> {
        Side::of8([p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]])
    }
    #[inline(always)]
    fn flux(
        ph: &Physics,
        n: [F8; 2],
        l: (&Side<F8>, (F8, F8)),
        r: (&Side<F8>, (F8, F8)),
        friction: (F8, F8),
        empty: u8,
        out: &mut [EdgeRec],
        lim: &mut [[f64; 2]],
        stream: bool,
    ) -> F8 {
        edge_flux8(
            ph,
            n,
            l.0,
            l.1,
            r.0,
            r.1,
            friction,
            empty,
            (
                out.try_into().expect("eight records"),
                lim.try_into().expect("eight limiter operands"),
            ),
            stream,
        )
    }
    #[inline(always)]
    fn max_lanes(self) -> f64 {
        self.to_array().into_iter().fold(0.0, f64::max)
    }
    #[inline(always)]
    fn store(self, out: &mut [f64]) {
        let out: &mut [f64; 8] = out.try_into().expect("eight values");
        *out = self.to_array();
    }
}

/// `f(i + j)` in lane j, j < `L::W` (a scalar closure: no lane operation inside it).
#[inline(always)]
pub(super) fn lanes_of<L: EdgeLanes>(i: usize, f: impl Fn(usize) -> f64) -> L {
    let mut v = [0.0; 8];
    for (j, x) in v.iter_mut().enumerate().take(L::W) {
        *x = f(i + j);
    }
    L::from_slice(&v[..L::W])
}

/// [`super::LimiterCtx::alpha`] of the cells `c..c + L::W` as lanes (every branch a per-lane
/// select, the same IEEE operations in the same order: bitwise the scalar α), written to
/// `out`; `near[j]`: cell `c + j` is not skipped.
///
/// # Panics
/// If `c + L::W` exceeds the cells (never: the limiter runs over the solver's cells).
#[inline(always)]
pub(super) fn exchange_alpha<L: EdgeLanes>(
    ctx: &LimiterCtx<'_>,
    c: usize,
    near: &[bool],
    out: &mut [f64],
) {
    let w = L::W;
    let zero = L::splat(0.0);
    let (mut out_f, mut out_r) = (zero, zero);
    let ll = ctx.links;
    for k in 0..3 {
        // outward signed lengths −s (exact)
        let s = L::from_slice(&ll.s[k][c..c + w]).neg();
        let edges = &ll.edge[k][c..c + w];
        // SAFETY: the links index edges of the mesh; `edge_lim` has one value per edge
        let op = |j: usize| unsafe { *at(ctx.edge_lim, edges[j] as usize) };
        let q_hf = lanes_of::<L>(0, |j| op(j)[0]);
        let rel = lanes_of::<L>(0, |j| op(j)[1]);
        // `x.max(0.0)`: NaN → +0 either way, a −0 term does not change a sum from +0
        out_f = out_f + (s * q_hf).max0();
        out_r = out_r + (s * rel).max0();
    }
    let hf = L::from_slice(&ctx.hf[c..c + w]);
    let area = L::from_slice(&ctx.area[c..c + w]);
    let avail = hf * area / L::splat(ctx.dt) - out_f;
    let limited = L::mask(near).and(out_r.gt(zero)).and(out_r.gt(avail));
    limited
        .select(avail.max0() / out_r, L::splat(1.0))
        .store(out);
}

/// The sixteen fields of four records as lanes → the records (four 4 × 4 transposes).
#[inline(always)]
fn store_records4(f: &[F4; 16], out: &mut [EdgeRec; 4]) {
    let [r0, r1, r2, r3] = out;
    let mut rows = [r0.rows_mut(), r1.rows_mut(), r2.rows_mut(), r3.rows_mut()];
    store_transposed([f[0], f[1], f[2], f[3]], &mut rows, 0);
    store_transposed([f[4], f[5], f[6], f[7]], &mut rows, 1);
    store_transposed([f[8], f[9], f[10], f[11]], &mut rows, 2);
    store_transposed([f[12], f[13], f[14], f[15]], &mut rows, 3);
}

/// The inverse of [`crate::solver::lanes::transpose4`]: lanes of four fields (columns) →
/// row `g` (those four fields) of four records.
#[inline(always)]
fn store_transposed<const N: usize>(cols: [F4; 4], rows: &mut [&mut [[f64; 4]; N]; 4], g: usize) {
    use std::arch::x86_64::*;
    // SAFETY: AVX code entered only where the CPU has AVX2 (module doc); the stores go
    // through references to four f64
    unsafe {
        let [a, b, c, d] = [cols[0].0, cols[1].0, cols[2].0, cols[3].0];
        let t0 = _mm256_unpacklo_pd(a, b); // a0 b0 a2 b2
        let t1 = _mm256_unpackhi_pd(a, b); // a1 b1 a3 b3
        let t2 = _mm256_unpacklo_pd(c, d); // c0 d0 c2 d2
        let t3 = _mm256_unpackhi_pd(c, d); // c1 d1 c3 d3
        let [r0, r1, r2, r3] = rows;
        _mm256_storeu_pd(r0[g].as_mut_ptr(), _mm256_permute2f128_pd::<0x20>(t0, t2));
        _mm256_storeu_pd(r1[g].as_mut_ptr(), _mm256_permute2f128_pd::<0x20>(t1, t3));
        _mm256_storeu_pd(r2[g].as_mut_ptr(), _mm256_permute2f128_pd::<0x31>(t0, t2));
        _mm256_storeu_pd(r3[g].as_mut_ptr(), _mm256_permute2f128_pd::<0x31>(t1, t3));
    }
}

/// The sixteen record fields of four edges as lanes (field k of [`EdgeRec::rows`] order in
/// element k): four 4 × 4 transposes.
#[inline(always)]
pub(super) fn gather4(r: [&EdgeRec; 4]) -> [F4; 16] {
    let [a, b, c, d] = [r[0].rows(), r[1].rows(), r[2].rows(), r[3].rows()];
    let g0 = transpose4([&a[0], &b[0], &c[0], &d[0]]);
    let g1 = transpose4([&a[1], &b[1], &c[1], &d[1]]);
    let g2 = transpose4([&a[2], &b[2], &c[2], &d[2]]);
    let g3 = transpose4([&a[3], &b[3], &c[3], &d[3]]);
    [
        g0[0], g0[1], g0[2], g0[3], g1[0], g1[1], g1[2], g1[3], g2[0], g2[1], g2[2], g2[3], g3[0],
        g3[1], g3[2], g3[3],
    ]
}

/// [`super::primitive`] and [`super::occupancy`] of the cells `c..c + 4` as lanes (every
/// branch a per-lane select, the same IEEE operations: bitwise the scalar primitives), with
/// the bed fields beside them, written to `out` (three 4 × 4 transposes); the occupancy bits
/// to `occ` and h_m p̄_e to `pe`.
///
/// # Panics
/// If `c + 4` exceeds the state or the bed fields (never: the primitives pass runs over the
/// solver's cells).
#[inline(always)]
pub(super) fn primitives4(
    st: &TwoPhaseState,
    beds: PrimFields<'_>,
    c: usize,
    dry: f64,
    (out, occ, pe): (&mut [Prim; 4], &mut [u8; 4], &mut [f64; 4]),
) {
    let load = |x: &[f64]| -> [f64; 4] { x[c..c + 4].try_into().expect("four cells") };
    let (sol, mw, hf) = (
        F4::new(load(&st.sol)),
        F4::new(load(&st.mw)),
        F4::new(load(&st.hf)),
    );
    let sv = [F4::new(load(&st.sv[0])), F4::new(load(&st.sv[1]))];
    let wu = [F4::new(load(&st.wu[0])), F4::new(load(&st.wu[1]))];
    let fu = [F4::new(load(&st.fu[0])), F4::new(load(&st.fu[1]))];
    let (bed, tilt, tan_delta) = (
        F4::new(load(beds.bed)),
        F4::new(load(beds.tilt)),
        F4::new(load(beds.tan_delta)),
    );
    let zero = F4::splat(0.0);
    let dry = F4::splat(dry);
    let hm = sol + mw;
    let phi = hm.gt(zero).or_zero(sol / hm);
    // the mixture velocities where h_m > dry: v from the solid, u from the pore fluid, each
    // the other's where its phase is absent (`primitive_with`)
    let wet = hm.gt(dry);
    let tiny = F4::splat(1e-12) * hm;
    let (has_s, has_w) = (sol.gt(tiny), mw.gt(tiny));
    let top = hf.gt(dry);
    let mut v = [zero; 2];
    let mut u = [zero; 2];
    let mut uf = [zero; 2];
    for k in 0..2 {
        let v_raw = has_s.or_zero(sv[k] / sol);
        let u_raw = has_w.or_zero(wu[k] / mw);
        let v_all = has_s.select(v_raw, u_raw);
        let u_all = has_w.select(u_raw, v_all);
        v[k] = wet.or_zero(v_all);
        u[k] = wet.or_zero(u_all);
        uf[k] = top.or_zero(fu[k] / hf);
    }
    let [r0, r1, r2, r3] = out;
    let mut rows = [r0.rows_mut(), r1.rows_mut(), r2.rows_mut(), r3.rows_mut()];
    store_transposed([hm, phi, hf, v[0]], &mut rows, 0);
    store_transposed([v[1], u[0], u[1], uf[0]], &mut rows, 1);
    store_transposed([uf[1], bed, tilt, tan_delta], &mut rows, 2);
    // [`super::occupancy`]: material unless h_m = 0 and h_f = 0; mixture where h_m ≠ 0
    let material = hm.eq(zero).and(hf.eq(zero)).not().bits();
    let mixture = hm.ne(zero).bits();
    for (j, o) in occ.iter_mut().enumerate() {
        *o = (material >> j & 1) * OCC_MATERIAL | (mixture >> j & 1) * OCC_MIXTURE;
    }
    // [`super::TwoPhaseSolver::pe_hm`]: p̄_e of the last step times h_m
    let p_e_mean = F4::splat(2.0 / 3.0) * F4::new(load(beds.p_e_b));
    *pe = (p_e_mean * hm).to_array();
}
