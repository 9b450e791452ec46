//! HLL flux (Harten, Lax & van Leer 1983) for the rotated shallow-water problem.
//!
//! PDE: `∂t (h, hu_n, hu_t) + ∂n (hu_n, hu_n² + g h²/2, hu_n u_t) = 0`.
//! State layout: [`Sw1d`] `{h, un, ut}` each side. Flux:
//! `F = (s_R F_L − s_L F_R + s_L s_R (q_R − q_L)) / (s_R − s_L)` when `s_L < 0 < s_R`,
//! `F_L` if `s_L ≥ 0`, `F_R` if `s_R ≤ 0`; wave speeds from `wave_speeds` (Einfeldt/Toro).
//!
//! | left | right | handling |
//! |------|-------|----------|
//! | dry  | dry   | zero flux |
//! | wet  | dry   | `s_L = u_L − c_L`, `s_R = u_L + 2c_L` (dry front) |
//! | dry  | wet   | `s_L = u_R − 2c_R`, `s_R = u_R + c_R` |
//! | wet  | wet   | two-rarefaction star estimate bounds the outer waves |
//!
//! The tangential momentum is smeared by the HLL average (use HLLC to keep shear sharp).

use super::{physical, wave_speeds, Flux1d, Sw1d};

/// HLL flux across an edge.
#[inline(always)]
pub fn flux_hll(l: &Sw1d, r: &Sw1d, g: f64) -> Flux1d {
    if l.h <= 0.0 && r.h <= 0.0 {
        return Flux1d::default();
    }
    let (sl, sr) = wave_speeds(l, r, g);
    let speed = sl.abs().max(sr.abs());
    let fl = physical(l, g);
    let fr = physical(r, g);
    if sl >= 0.0 {
        return Flux1d {
            mass: fl[0],
            mom_n: fl[1],
            mom_t: fl[2],
            speed,
        };
    }
    if sr <= 0.0 {
        return Flux1d {
            mass: fr[0],
            mom_n: fr[1],
            mom_t: fr[2],
            speed,
        };
    }
    let ql = [l.h, l.h * l.un, l.h * l.ut];
    let qr = [r.h, r.h * r.un, r.h * r.ut];
    let inv = 1.0 / (sr - sl);
    let f = |k: usize| (sr * fl[k] - sl * fr[k] + sl * sr * (qr[k] - ql[k])) * inv;
    Flux1d {
        mass: f(0),
        mom_n: f(1),
        mom_t: f(2),
        speed,
    }
}
