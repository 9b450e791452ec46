//! Numerical fluxes for the shallow-water system, one per file, behind one signature.
//!
//! Every flux solves the **rotated 1D problem** across an edge with unit normal `n`
//! (pointing from the left state to the right state):
//!
//! ```text
//!   ∂t h  + ∂n (h u_n)              = 0
//!   ∂t hu_n + ∂n (h u_n² + g h²/2)  = 0
//!   ∂t hu_t + ∂n (h u_n u_t)        = 0      (u_t: passive tangential velocity)
//! ```
//!
//! State layout of [`Sw1d`]: depth `h ≥ 0` (m), normal and tangential velocities (m/s).
//! All fluxes accept dry states (`h = 0`, velocity ignored) on either side and return the
//! flux of mass and momentum per unit edge length plus the fastest signal speed, which the
//! solver uses for the time step. The signature is
//! `fn(left: &Sw1d, right: &Sw1d, g: f64) -> Flux1d`; [`NumericalFlux`] selects one.
//!
//! ```
//! use lahar::flux::{NumericalFlux, Sw1d};
//! let s = Sw1d { h: 1.0, un: 0.0, ut: 0.0 };
//! for f in [NumericalFlux::Hll, NumericalFlux::Rusanov, NumericalFlux::Hllc] {
//!     let fl = f.eval(&s, &s, 9.81);
//!     assert_eq!(fl.mass, 0.0);
//!     assert!((fl.mom_n - 9.81 * 0.5).abs() < 1e-14);
//! }
//! ```

pub mod hll;
pub mod hllc;
pub mod rusanov;

pub use hll::flux_hll;
pub use hllc::flux_hllc;
pub use rusanov::flux_rusanov;

use serde::Deserialize;

/// One side of an edge in the edge's normal frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sw1d {
    /// depth (m), ≥ 0
    pub h: f64,
    /// normal velocity (m/s)
    pub un: f64,
    /// tangential velocity (m/s)
    pub ut: f64,
}

/// Flux across an edge per unit length, in the edge's normal frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Flux1d {
    /// volume flux h u_n (m²/s)
    pub mass: f64,
    /// normal momentum flux h u_n² + g h²/2 (m³/s²)
    pub mom_n: f64,
    /// tangential momentum flux h u_n u_t (m³/s²)
    pub mom_t: f64,
    /// largest absolute signal speed (m/s), for the CFL condition
    pub speed: f64,
}

/// Which numerical flux to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum NumericalFlux {
    /// HLL with Einfeldt-type wave-speed bounds (default).
    #[default]
    Hll,
    /// Rusanov (local Lax–Friedrichs): the robust reference.
    Rusanov,
    /// HLLC: HLL with the contact (shear) wave restored — sharper on tangential velocity.
    Hllc,
}

impl NumericalFlux {
    /// Evaluate the chosen flux.
    #[inline(always)]
    pub fn eval(self, l: &Sw1d, r: &Sw1d, g: f64) -> Flux1d {
        match self {
            NumericalFlux::Hll => flux_hll(l, r, g),
            NumericalFlux::Rusanov => flux_rusanov(l, r, g),
            NumericalFlux::Hllc => flux_hllc(l, r, g),
        }
    }
    /// Name as written in scene files.
    pub fn name(self) -> &'static str {
        match self {
            NumericalFlux::Hll => "hll",
            NumericalFlux::Rusanov => "rusanov",
            NumericalFlux::Hllc => "hllc",
        }
    }
}

/// Physical flux of one state.
#[inline(always)]
pub(crate) fn physical(s: &Sw1d, g: f64) -> [f64; 3] {
    let q = s.h * s.un;
    [q, q * s.un + 0.5 * g * s.h * s.h, q * s.ut]
}

/// Wave-speed bounds (s_L, s_R) of Einfeldt/Toro type, valid with dry states:
/// wet–wet uses min/max of the outer characteristic speeds and the two-rarefaction
/// estimate of the star state; a dry side uses the dry-front speed u ± 2c of the wet side.
#[inline(always)]
pub(crate) fn wave_speeds(l: &Sw1d, r: &Sw1d, g: f64) -> (f64, f64) {
    let (cl, cr) = ((g * l.h).sqrt(), (g * r.h).sqrt());
    if l.h <= 0.0 {
        return (r.un - 2.0 * cr, r.un + cr);
    }
    if r.h <= 0.0 {
        return (l.un - cl, l.un + 2.0 * cl);
    }
    // two-rarefaction star state (Toro 2001, eq. 10.17)
    let cs = 0.5 * (cl + cr) + 0.25 * (l.un - r.un);
    let us = 0.5 * (l.un + r.un) + cl - cr;
    let cs = cs.max(0.0);
    ((l.un - cl).min(us - cs), (r.un + cr).max(us + cs))
}

#[cfg(test)]
mod tests {
    use super::*;
    const G: f64 = 9.81;
    const ALL: [NumericalFlux; 3] = [
        NumericalFlux::Hll,
        NumericalFlux::Rusanov,
        NumericalFlux::Hllc,
    ];

    #[test]
    fn consistency_equal_states_give_physical_flux() {
        for f in ALL {
            for s in [
                Sw1d {
                    h: 2.0,
                    un: 1.3,
                    ut: -0.4,
                },
                Sw1d {
                    h: 0.3,
                    un: -4.0,
                    ut: 2.0,
                },
            ] {
                let fl = f.eval(&s, &s, G);
                let p = physical(&s, G);
                assert!((fl.mass - p[0]).abs() < 1e-13 * (1.0 + p[0].abs()), "{f:?}");
                assert!(
                    (fl.mom_n - p[1]).abs() < 1e-13 * (1.0 + p[1].abs()),
                    "{f:?}"
                );
                assert!(
                    (fl.mom_t - p[2]).abs() < 1e-13 * (1.0 + p[2].abs()),
                    "{f:?}"
                );
            }
        }
    }

    #[test]
    fn dry_dry_is_zero_and_wall_mirror_has_no_mass_flux() {
        let dry = Sw1d {
            h: 0.0,
            un: 0.0,
            ut: 0.0,
        };
        for f in ALL {
            let fl = f.eval(&dry, &dry, G);
            assert_eq!((fl.mass, fl.mom_n, fl.mom_t), (0.0, 0.0, 0.0));
            let l = Sw1d {
                h: 1.7,
                un: 2.1,
                ut: 0.3,
            };
            let r = Sw1d {
                h: 1.7,
                un: -2.1,
                ut: 0.3,
            };
            assert_eq!(f.eval(&l, &r, G).mass, 0.0, "{f:?}");
        }
    }

    #[test]
    fn rotation_symmetry_mirror() {
        // F(l, r) = -mirror(F(mirror r, mirror l)) for mass and tangential momentum
        for f in ALL {
            let l = Sw1d {
                h: 1.0,
                un: 0.5,
                ut: 0.2,
            };
            let r = Sw1d {
                h: 0.2,
                un: -0.1,
                ut: -0.7,
            };
            let a = f.eval(&l, &r, G);
            let b = f.eval(&Sw1d { un: -r.un, ..r }, &Sw1d { un: -l.un, ..l }, G);
            assert!((a.mass + b.mass).abs() < 1e-14, "{f:?}");
            assert!((a.mom_n - b.mom_n).abs() < 1e-13, "{f:?}");
            assert!((a.mom_t + b.mom_t).abs() < 1e-14, "{f:?}");
        }
    }
}
