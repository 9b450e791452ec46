//! Four f64 lanes (an AVX register) for the solvers' four-at-a-time kernels.
//!
//! A lane kernel is straight-line code in which every branch of the scalar code is a
//! per-lane select; each lane performs exactly the IEEE operations of the scalar code in the
//! same order (no FMA, no reassociation), so its results are bitwise those of the scalar
//! code. The helpers below say which scalar expression each one reproduces, including the
//! x86-64 lowering of `f64::max` / `f64::min` on ties of signed zeros.
//!
//! Only built on x86-64, and only called from functions compiled with
//! `#[target_feature(enable = "avx2")]` that are entered where the CPU was detected to
//! support AVX2 ([`super::detect_avx2`]).

use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Sub};

/// Four f64 lanes (an AVX register).
#[derive(Debug, Clone, Copy)]
pub(crate) struct F4(pub(crate) __m256d);

/// Four lane conditions, as all-ones / all-zero bit masks (AVX compare results).
#[derive(Debug, Clone, Copy)]
pub(crate) struct M4(pub(crate) __m256d);

// SAFETY (every `unsafe` block of this module): the AVX intrinsics run only inside kernels
// compiled for AVX2, entered only where the CPU was detected to support AVX2; the loads and
// stores go through references to four f64.

macro_rules! lane_op {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for F4 {
            type Output = F4;
            #[inline(always)]
            fn $f(self, o: F4) -> F4 {
                F4(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
lane_op!(Add, add, _mm256_add_pd);
lane_op!(Sub, sub, _mm256_sub_pd);
lane_op!(Mul, mul, _mm256_mul_pd);
lane_op!(Div, div, _mm256_div_pd);

impl F4 {
    /// The lanes `x[0..4]`.
    #[inline(always)]
    pub(crate) fn new(x: [f64; 4]) -> F4 {
        F4(unsafe { _mm256_loadu_pd(x.as_ptr()) })
    }
    /// Every lane `x`.
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> F4 {
        F4(unsafe { _mm256_set1_pd(x) })
    }
    /// The lanes as an array.
    #[inline(always)]
    pub(crate) fn to_array(self) -> [f64; 4] {
        let mut a = [0.0; 4];
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    /// `x.max(0.0)` per lane: x > 0 ? x : +0 (the x86-64 lowering of the scalar call)
    #[inline(always)]
    pub(crate) fn max0(self) -> F4 {
        F4(unsafe { _mm256_max_pd(self.0, _mm256_setzero_pd()) })
    }
    /// `self.max(o)` (`f64::max`) per lane: o > self ? o : self
    #[inline(always)]
    pub(crate) fn max_num(self, o: F4) -> F4 {
        F4(unsafe { _mm256_max_pd(o.0, self.0) })
    }
    /// `self.min(o)` (`f64::min`) per lane: o < self ? o : self
    #[inline(always)]
    pub(crate) fn min_num(self, o: F4) -> F4 {
        F4(unsafe { _mm256_min_pd(o.0, self.0) })
    }
    /// `if self > o { self } else { o }` per lane, in one `vmaxpd` (it returns its first
    /// operand where that is greater than the second, else the second: also on ties of
    /// signed zeros and on NaN, so bit for bit the compare-and-select)
    #[inline(always)]
    pub(crate) fn gt_or(self, o: F4) -> F4 {
        F4(unsafe { _mm256_max_pd(self.0, o.0) })
    }
    /// `if self < o { self } else { o }` per lane, in one `vminpd` (first operand where it is
    /// less than the second, else the second: bit for bit the compare-and-select)
    #[inline(always)]
    pub(crate) fn lt_or(self, o: F4) -> F4 {
        F4(unsafe { _mm256_min_pd(self.0, o.0) })
    }
    /// √x per lane (correctly rounded, as `f64::sqrt`)
    #[inline(always)]
    pub(crate) fn sqrt(self) -> F4 {
        F4(unsafe { _mm256_sqrt_pd(self.0) })
    }
    /// |x| (sign bit cleared, as `f64::abs`)
    #[inline(always)]
    pub(crate) fn abs(self) -> F4 {
        F4(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    /// −x (sign bit flipped, as the scalar negation)
    #[inline(always)]
    pub(crate) fn neg(self) -> F4 {
        F4(unsafe { _mm256_xor_pd(_mm256_set1_pd(-0.0), self.0) })
    }
    /// self > o per lane
    #[inline(always)]
    pub(crate) fn gt(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
    }
    /// self ≥ o per lane
    #[inline(always)]
    pub(crate) fn ge(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0) })
    }
    /// self < o per lane
    #[inline(always)]
    pub(crate) fn lt(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
    }
    /// self ≤ o per lane
    #[inline(always)]
    pub(crate) fn le(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) })
    }
    /// self = o per lane
    #[inline(always)]
    pub(crate) fn eq(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_EQ_OQ>(self.0, o.0) })
    }
    /// `self != o` per lane (true where either is NaN, as the scalar `!=`)
    #[inline(always)]
    pub(crate) fn ne(self, o: F4) -> M4 {
        M4(unsafe { _mm256_cmp_pd::<_CMP_NEQ_UQ>(self.0, o.0) })
    }
    /// the lane is finite (x − x is 0 exactly for finite x, NaN for ±∞ and NaN)
    #[inline(always)]
    pub(crate) fn is_finite(self) -> M4 {
        (self - self).eq(F4::splat(0.0))
    }
    /// The largest lane by repeated `fmax(a, b) = if a > b { a } else { b }`, for lanes that
    /// are not NaN and have no −0 (then the order of the reduction does not matter).
    #[inline(always)]
    pub(crate) fn max_lane(self) -> f64 {
        let [a, b, c, d] = self.to_array();
        let ab = if a > b { a } else { b };
        let cd = if c > d { c } else { d };
        if ab > cd {
            ab
        } else {
            cd
        }
    }
}

impl M4 {
    /// The lane conditions `b[0..4]`.
    #[inline(always)]
    pub(crate) fn from_bools(b: [bool; 4]) -> M4 {
        let m = |x: bool| -(x as i64);
        M4(unsafe { _mm256_castsi256_pd(_mm256_set_epi64x(m(b[3]), m(b[2]), m(b[1]), m(b[0]))) })
    }
    /// bit j: the condition holds in lane j
    #[inline(always)]
    pub(crate) fn bits(self) -> u8 {
        unsafe { _mm256_movemask_pd(self.0) as u8 }
    }
    /// both conditions per lane
    #[inline(always)]
    pub(crate) fn and(self, o: M4) -> M4 {
        M4(unsafe { _mm256_and_pd(self.0, o.0) })
    }
    /// either condition per lane
    #[inline(always)]
    pub(crate) fn or(self, o: M4) -> M4 {
        M4(unsafe { _mm256_or_pd(self.0, o.0) })
    }
    /// the negated condition per lane
    #[inline(always)]
    pub(crate) fn not(self) -> M4 {
        M4(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
    }
    /// every lane `b`
    #[inline(always)]
    pub(crate) fn splat(b: bool) -> M4 {
        M4(unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(-(b as i64))) })
    }
    /// per lane: `a` where the condition holds, else `b`
    #[inline(always)]
    pub(crate) fn select(self, a: F4, b: F4) -> F4 {
        F4(unsafe { _mm256_blendv_pd(b.0, a.0, self.0) })
    }
    /// per lane: the value where the condition holds, else +0
    #[inline(always)]
    pub(crate) fn or_zero(self, a: F4) -> F4 {
        F4(unsafe { _mm256_and_pd(self.0, a.0) })
    }
}

/// The 4 × 4 transpose: four records of four f64 (rows) → four lanes of field k (columns).
#[inline(always)]
pub(crate) fn transpose4(r: [&[f64; 4]; 4]) -> [F4; 4] {
    unsafe {
        let a = _mm256_loadu_pd(r[0].as_ptr());
        let b = _mm256_loadu_pd(r[1].as_ptr());
        let c = _mm256_loadu_pd(r[2].as_ptr());
        let d = _mm256_loadu_pd(r[3].as_ptr());
        let t0 = _mm256_unpacklo_pd(a, b); // a0 b0 a2 b2
        let t1 = _mm256_unpackhi_pd(a, b); // a1 b1 a3 b3
        let t2 = _mm256_unpacklo_pd(c, d); // c0 d0 c2 d2
        let t3 = _mm256_unpackhi_pd(c, d); // c1 d1 c3 d3
        [
            F4(_mm256_permute2f128_pd::<0x20>(t0, t2)),
            F4(_mm256_permute2f128_pd::<0x20>(t1, t3)),
            F4(_mm256_permute2f128_pd::<0x31>(t0, t2)),
            F4(_mm256_permute2f128_pd::<0x31>(t1, t3)),
        ]
    }
}
