//! Rusanov (local Lax–Friedrichs) flux for the rotated shallow-water problem — the most
//! diffusive and most robust choice, kept as the reference.
//!
//! PDE: `∂t (h, hu_n, hu_t) + ∂n (hu_n, hu_n² + g h²/2, hu_n u_t) = 0`.
//! State layout: [`Sw1d`] `{h, un, ut}` each side.
//! Flux: `F = (F_L + F_R)/2 − s (q_R − q_L)/2`, `s = max(|u_L| + c_L, |u_R| + c_R)`.
//!
//! | left | right | handling |
//! |------|-------|----------|
//! | dry  | dry   | zero flux |
//! | wet  | dry   | `s = |u_L| + 2 c_L` (dry-front speed) |
//! | dry  | wet   | `s = |u_R| + 2 c_R` |
//! | wet  | wet   | `s = max(|u_L| + c_L, |u_R| + c_R)` |

use super::{physical, Flux1d, Sw1d};

/// Rusanov flux across an edge.
#[inline(always)]
pub fn flux_rusanov(l: &Sw1d, r: &Sw1d, g: f64) -> Flux1d {
    if l.h <= 0.0 && r.h <= 0.0 {
        return Flux1d::default();
    }
    let (cl, cr) = ((g * l.h).sqrt(), (g * r.h).sqrt());
    let s = if l.h <= 0.0 {
        r.un.abs() + 2.0 * cr
    } else if r.h <= 0.0 {
        l.un.abs() + 2.0 * cl
    } else {
        (l.un.abs() + cl).max(r.un.abs() + cr)
    };
    let fl = physical(l, g);
    let fr = physical(r, g);
    let ql = [l.h, l.h * l.un, l.h * l.ut];
    let qr = [r.h, r.h * r.un, r.h * r.ut];
    let f = |k: usize| 0.5 * (fl[k] + fr[k]) - 0.5 * s * (qr[k] - ql[k]);
    Flux1d {
        mass: f(0),
        mom_n: f(1),
        mom_t: f(2),
        speed: s,
    }
}
