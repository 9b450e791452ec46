//! HLLC flux (Toro, Spruce & Speares 1994; for shallow water Toro 2001 §10.4): HLL for the
//! depth and normal momentum, with the contact wave `s_*` restored so that the tangential
//! velocity (shear) is upwinded instead of averaged.
//!
//! PDE: `∂t (h, hu_n, hu_t) + ∂n (hu_n, hu_n² + g h²/2, hu_n u_t) = 0`.
//! State layout: [`Sw1d`] `{h, un, ut}` each side.
//! `s_* = (s_L h_R (u_R − s_R) − s_R h_L (u_L − s_L)) / (h_R (u_R − s_R) − h_L (u_L − s_L))`;
//! mass and normal momentum fluxes are the HLL ones; the tangential flux is
//! `F_mass · u_t,L` if `s_* ≥ 0`, else `F_mass · u_t,R`.
//!
//! | left | right | handling |
//! |------|-------|----------|
//! | dry  | dry   | zero flux |
//! | wet  | dry   | as HLL; `s_* = s_R` (dry front), tangential upwinded from the left |
//! | dry  | wet   | as HLL; `s_* = s_L`, tangential from the right |
//! | wet  | wet   | contact speed from the formula above |

use super::{flux_hll, wave_speeds, Flux1d, Sw1d};

/// HLLC flux across an edge.
#[inline(always)]
pub fn flux_hllc(l: &Sw1d, r: &Sw1d, g: f64) -> Flux1d {
    let mut f = flux_hll(l, r, g);
    if l.h <= 0.0 && r.h <= 0.0 {
        return f;
    }
    let (sl, sr) = wave_speeds(l, r, g);
    let s_star = if l.h <= 0.0 {
        sl
    } else if r.h <= 0.0 {
        sr
    } else {
        let den = r.h * (r.un - sr) - l.h * (l.un - sl);
        if den.abs() > 0.0 {
            (sl * r.h * (r.un - sr) - sr * l.h * (l.un - sl)) / den
        } else {
            0.5 * (l.un + r.un)
        }
    };
    f.mom_t = f.mass * if s_star >= 0.0 { l.ut } else { r.ut };
    f
}
