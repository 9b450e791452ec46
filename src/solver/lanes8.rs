//! Eight f64 lanes (an AVX-512 register) and the lane interface shared with the four-lane
//! type of [`super::lanes`], so that one generic kernel source compiles to both widths.
//!
//! Every operation reproduces the corresponding four-lane operation of [`super::lanes`]
//! lane by lane (the same instruction semantics at twice the width: `vmaxpd`/`vminpd` with
//! the same operand order, ordered-quiet compares, correctly rounded division and square
//! root, sign-bit abs/negation, and masks that select exactly where the four-lane masks
//! select), so a generic kernel gives bitwise the same results at either width.
//!
//! Only built on x86-64, and only called from functions compiled with
//! `#[target_feature(enable = "avx2,avx512f,avx512vl")]` that are entered where the CPU was
//! detected to support them ([`super::detect_avx512`]).

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Sub};

use super::lanes::{F4, M4};

/// The operations the generic lane kernels use, for [`F4`] and [`F8`].
pub(crate) trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The lane conditions of this width.
    type M: LaneMask<Self>;
    /// lanes per value
    const LANES: usize;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// `x.max(0.0)` per lane.
    fn max0(self) -> Self;
    /// `self.max(o)` per lane.
    fn max_num(self, o: Self) -> Self;
    /// `self.min(o)` per lane.
    fn min_num(self, o: Self) -> Self;
    /// √x per lane.
    fn sqrt(self) -> Self;
    /// |x| per lane.
    fn abs(self) -> Self;
    /// −x per lane.
    fn neg(self) -> Self;
    /// self > o per lane
    fn gt(self, o: Self) -> Self::M;
    /// self ≥ o per lane
    fn ge(self, o: Self) -> Self::M;
    /// self < o per lane
    fn lt(self, o: Self) -> Self::M;
    /// self ≤ o per lane
    fn le(self, o: Self) -> Self::M;
    /// self = o per lane
    fn eq(self, o: Self) -> Self::M;
    /// self ≠ o per lane (true where either is NaN, as the scalar `!=`)
    fn ne(self, o: Self) -> Self::M;
    /// the lane is finite (x − x is 0 exactly for finite x, NaN for ±∞ and NaN)
    #[inline(always)]
    fn is_finite(self) -> Self::M {
        (self - self).eq(Self::splat(0.0))
    }
}

/// Lane conditions of a [`Lane`] type.
pub(crate) trait LaneMask<L>: Copy {
    /// every lane `b`
    fn splat(b: bool) -> Self;
    /// both conditions per lane
    fn and(self, o: Self) -> Self;
    /// either condition per lane
    fn or(self, o: Self) -> Self;
    /// the negated condition per lane
    fn not(self) -> Self;
    /// per lane: `a` where the condition holds, else `b`
    fn select(self, a: L, b: L) -> L;
    /// per lane: the value where the condition holds, else +0
    fn or_zero(self, a: L) -> L;
    /// bit j: the condition holds in lane j
    fn bits(self) -> u8;
    /// the condition holds in some lane
    #[inline(always)]
    fn any(self) -> bool {
        self.bits() != 0
    }
    /// the condition holds in every lane
    fn all(self) -> bool;
}

impl Lane for F4 {
    type M = M4;
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(x: f64) -> F4 {
        F4::splat(x)
    }
    #[inline(always)]
    fn max0(self) -> F4 {
        F4::max0(self)
    }
    #[inline(always)]
    fn max_num(self, o: F4) -> F4 {
        F4::max_num(self, o)
    }
    #[inline(always)]
    fn min_num(self, o: F4) -> F4 {
        F4::min_num(self, o)
    }
    #[inline(always)]
    fn sqrt(self) -> F4 {
        F4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> F4 {
        F4::abs(self)
    }
    #[inline(always)]
    fn neg(self) -> F4 {
        F4::neg(self)
    }
    #[inline(always)]
    fn gt(self, o: F4) -> M4 {
        F4::gt(self, o)
    }
    #[inline(always)]
    fn ge(self, o: F4) -> M4 {
        F4::ge(self, o)
    }
    #[inline(always)]
    fn lt(self, o: F4) -> M4 {
        F4::lt(self, o)
    }
    #[inline(always)]
    fn le(self, o: F4) -> M4 {
        F4::le(self, o)
    }
    #[inline(always)]
    fn eq(self, o: F4) -> M4 {
        F4::eq(self, o)
    }
    #[inline(always)]
    fn ne(self, o: F4) -> M4 {
        F4::ne(self, o)
    }
    #[inline(always)]
    fn is_finite(self) -> M4 {
        F4::is_finite(self)
    }
}

impl LaneMask<F4> for M4 {
    #[inline(always)]
    fn splat(b: bool) -> M4 {
        M4::splat(b)
    }
    #[inline(always)]
    fn and(self, o: M4) -> M4 {
        M4::and(self, o)
    }
    #[inline(always)]
    fn or(self, o: M4) -> M4 {
        M4::or(self, o)
    }
    #[inline(always)]
    fn not(self) -> M4 {
        M4::not(self)
    }
    #[inline(always)]
    fn select(self, a: F4, b: F4) -> F4 {
        M4::select(self, a, b)
    }
    #[inline(always)]
    fn or_zero(self, a: F4) -> F4 {
        M4::or_zero(self, a)
    }
    #[inline(always)]
    fn bits(self) -> u8 {
        M4::bits(self)
    }
    #[inline(always)]
    fn all(self) -> bool {
        M4::bits(self) == 0xf
    }
}

/// Eight f64 lanes (an AVX-512 register).
#[derive(Debug, Clone, Copy)]
pub(crate) struct F8(pub(crate) __m512d);

/// Eight lane conditions (an AVX-512 mask register: bit j for lane j).
#[derive(Debug, Clone, Copy)]
pub(crate) struct M8(pub(crate) __mmask8);

// SAFETY (every `unsafe` block below): the intrinsics run only inside kernels compiled with
// AVX-512F/VL, entered only where the CPU was detected to support them; the loads and
// stores go through references to eight or four f64.

macro_rules! lane8_op {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F8 {
            type Output = F8;
            #[inline(always)]
            fn $f(self, o: F8) -> F8 {
                F8(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
lane8_op!(Add, add, _mm512_add_pd);
lane8_op!(Sub, sub, _mm512_sub_pd);
lane8_op!(Mul, mul, _mm512_mul_pd);
lane8_op!(Div, div, _mm512_div_pd);

impl F8 {
    /// The lanes `x[0..8]`.
    #[inline(always)]
    pub(crate) fn new(x: [f64; 8]) -> F8 {
        F8(unsafe { _mm512_loadu_pd(x.as_ptr()) })
    }
    /// Lanes 0–3 and 4–7.
    #[inline(always)]
    pub(crate) fn halves(self) -> (F4, F4) {
        unsafe {
            (
                F4(_mm512_castpd512_pd256(self.0)),
                F4(_mm512_extractf64x4_pd::<1>(self.0)),
            )
        }
    }
    /// The lanes as an array.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f64; 8] {
        let mut a = [0.0; 8];
        unsafe { _mm512_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
}

impl Lane for F8 {
    type M = M8;
    const LANES: usize = 8;
    #[inline(always)]
    fn splat(x: f64) -> F8 {
        F8(unsafe { _mm512_set1_pd(x) })
    }
    /// `vmaxpd x, +0`: x > 0 ? x : +0 (as [`F4::max0`])
    #[inline(always)]
    fn max0(self) -> F8 {
        F8(unsafe { _mm512_max_pd(self.0, _mm512_setzero_pd()) })
    }
    /// o > self ? o : self (as [`F4::max_num`])
    #[inline(always)]
    fn max_num(self, o: F8) -> F8 {
        F8(unsafe { _mm512_max_pd(o.0, self.0) })
    }
    /// o < self ? o : self (as [`F4::min_num`])
    #[inline(always)]
    fn min_num(self, o: F8) -> F8 {
        F8(unsafe { _mm512_min_pd(o.0, self.0) })
    }
    #[inline(always)]
    fn sqrt(self) -> F8 {
        F8(unsafe { _mm512_sqrt_pd(self.0) })
    }
    /// the sign bit cleared
    #[inline(always)]
    fn abs(self) -> F8 {
        F8(unsafe { _mm512_abs_pd(self.0) })
    }
    /// the sign bit flipped
    #[inline(always)]
    fn neg(self) -> F8 {
        F8(unsafe {
            _mm512_castsi512_pd(_mm512_xor_si512(
                _mm512_castpd_si512(self.0),
                _mm512_set1_epi64(i64::MIN),
            ))
        })
    }
    #[inline(always)]
    fn gt(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_GT_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn ge(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_GE_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn lt(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn le(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.0, o.0) })
    }
    #[inline(always)]
    fn eq(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_EQ_OQ>(self.0, o.0) })
    }
    /// unordered not-equal (as [`F4::ne`])
    #[inline(always)]
    fn ne(self, o: F8) -> M8 {
        M8(unsafe { _mm512_cmp_pd_mask::<_CMP_NEQ_UQ>(self.0, o.0) })
    }
}

impl M8 {
    /// The lane conditions `b[0..8]`.
    #[inline(always)]
    pub(crate) fn from_bools(b: [bool; 8]) -> M8 {
        let mut m = 0u8;
        for (j, &x) in b.iter().enumerate() {
            m |= (x as u8) << j;
        }
        M8(m)
    }
}

impl LaneMask<F8> for M8 {
    #[inline(always)]
    fn splat(b: bool) -> M8 {
        M8(if b { 0xff } else { 0 })
    }
    #[inline(always)]
    fn and(self, o: M8) -> M8 {
        M8(self.0 & o.0)
    }
    #[inline(always)]
    fn or(self, o: M8) -> M8 {
        M8(self.0 | o.0)
    }
    #[inline(always)]
    fn not(self) -> M8 {
        M8(!self.0)
    }
    /// `vblendmpd`: `a` where the bit is set, else `b`
    #[inline(always)]
    fn select(self, a: F8, b: F8) -> F8 {
        F8(unsafe { _mm512_mask_blend_pd(self.0, b.0, a.0) })
    }
    /// `vmovapd` with a zero mask: `a` where the bit is set, else +0
    #[inline(always)]
    fn or_zero(self, a: F8) -> F8 {
        F8(unsafe { _mm512_maskz_mov_pd(self.0, a.0) })
    }
    #[inline(always)]
    fn bits(self) -> u8 {
        self.0
    }
    #[inline(always)]
    fn all(self) -> bool {
        self.0 == 0xff
    }
}
