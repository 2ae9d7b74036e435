//! The lanes on x86_64: one `__m256d` per [`V`] and per [`Mask`], every operation one AVX
//! instruction (no fused multiply-add), so the kernel's lanes give the bits of the scalar
//! expressions; inlined into the stepping loop's `target_feature` modules, which all include AVX.
//!
//! Written with intrinsics because LLVM turned the portable arrays' per-lane loops partly into
//! scalar code (a lane or two done alone with `vmulsd`, bit-op selects), which is slower on the
//! cell kernel (docs/performance.md). Outside those modules each operation is a call: correct on
//! any CPU with AVX, and slow. That includes lane arithmetic in a closure LLVM leaves out of line
//! (SVK's stiffening, say): use `#[inline(always)]` fns there. `.ci/lane-calls.sh` fails CI on such calls.
//! The solver refuses a CPU without AVX ([`crate::numerics::stepper::Isa::detect`]).

use super::LANES;
use std::arch::x86_64::*;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// [`LANES`] f64 lanes in one ymm register.
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct V(__m256d);

/// [`LANES`] lane conditions as all-ones or all-zeros bit patterns (what vector compares give).
#[derive(Clone, Copy)]
#[repr(transparent)]
pub struct Mask(__m256d);

macro_rules! binop {
    ($tr:ident, $f:ident, $intr:ident) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                // SAFETY: x86_64 runs the solver only with AVX (module docs).
                V(unsafe { $intr(self.0, o.0) })
            }
        }
    };
}
binop!(Add, add, _mm256_add_pd);
binop!(Sub, sub, _mm256_sub_pd);
binop!(Mul, mul, _mm256_mul_pd);
binop!(Div, div, _mm256_div_pd);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        // The sign bit flipped, as scalar negation does.
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
    }
}

macro_rules! cmp {
    ($f:ident, $pred:ident) => {
        /// The ordered, quiet compare (a NaN in either lane gives false), as Rust's operator.
        #[inline(always)]
        pub fn $f(self, o: V) -> Mask {
            // SAFETY: x86_64 runs the solver only with AVX (module docs).
            Mask(unsafe { _mm256_cmp_pd::<$pred>(self.0, o.0) })
        }
    };
}

impl V {
    // SAFETY: __m256d and [f64; 4] have the same size, and every bit pattern is valid for both.
    pub const ZERO: V = V(unsafe { std::mem::transmute::<[f64; LANES], __m256d>([0.0; LANES]) });

    #[inline(always)]
    pub fn splat(x: f64) -> V {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_set1_pd(x) })
    }
    #[inline(always)]
    pub fn from_array(a: [f64; LANES]) -> V {
        // SAFETY: AVX as above (module docs); `a` holds exactly LANES f64.
        V(unsafe { _mm256_loadu_pd(a.as_ptr()) })
    }
    #[inline(always)]
    pub fn to_array(self) -> [f64; LANES] {
        let mut a = [0.0; LANES];
        // SAFETY: AVX as above (module docs); `a` holds exactly LANES f64.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
        a
    }
    /// Loads s[at..at + LANES].
    #[inline(always)]
    pub fn load(s: &[f64], at: usize) -> V {
        let s = &s[at..at + LANES];
        // SAFETY: AVX as above (module docs); `s` is a slice of exactly LANES f64 (bounds-checked just above).
        V(unsafe { _mm256_loadu_pd(s.as_ptr()) })
    }
    #[inline(always)]
    pub fn store(self, s: &mut [f64], at: usize) {
        let s = &mut s[at..at + LANES];
        // SAFETY: AVX as above (module docs); `s` is a slice of exactly LANES f64 (bounds-checked just above).
        unsafe { _mm256_storeu_pd(s.as_mut_ptr(), self.0) }
    }
    /// Lane-wise minimum as `if a < b { a } else { b }` (what `vminpd` computes).
    #[inline(always)]
    pub fn min(self, o: V) -> V {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_min_pd(self.0, o.0) })
    }
    /// `if a > b { a } else { b }` (`vmaxpd`).
    #[inline(always)]
    pub fn max(self, o: V) -> V {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_max_pd(self.0, o.0) })
    }
    /// max(0, x) with f64::max's result (a NaN gives 0, −0 gives +0).
    #[inline(always)]
    pub fn pos_part(self) -> V {
        self.max(V::ZERO)
    }
    /// x.clamp(0, 1) with f64::clamp's semantics (NaN and −0 stay).
    #[inline(always)]
    pub fn clamp01(self) -> V {
        V::splat(1.0).min(V::ZERO.max(self))
    }
    #[inline(always)]
    pub fn sqrt(self) -> V {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_sqrt_pd(self.0) })
    }
    /// Lanes that are finite: x − x is 0 exactly there and NaN for ±∞ and NaN.
    #[inline(always)]
    #[allow(clippy::eq_op)] // x − x is the test itself
    pub fn is_finite(self) -> Mask {
        (self - self).eq(V::ZERO)
    }
    cmp!(lt, _CMP_LT_OQ);
    cmp!(le, _CMP_LE_OQ);
    cmp!(gt, _CMP_GT_OQ);
    cmp!(ge, _CMP_GE_OQ);
    cmp!(eq, _CMP_EQ_OQ);
}

impl Mask {
    #[inline(always)]
    pub fn splat(b: bool) -> Mask {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        Mask(unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(if b { -1 } else { 0 })) })
    }
    #[inline(always)]
    pub fn from_bits(a: [u64; LANES]) -> Mask {
        Mask(V::from_array(a.map(f64::from_bits)).0)
    }
    #[inline(always)]
    pub fn to_bits(self) -> [u64; LANES] {
        V(self.0).to_array().map(f64::to_bits)
    }
    /// `if self { a } else { b }`, lane by lane.
    #[inline(always)]
    pub fn select(self, a: V, b: V) -> V {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        V(unsafe { _mm256_blendv_pd(b.0, a.0, self.0) })
    }
    #[inline(always)]
    pub fn and(self, o: Mask) -> Mask {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        Mask(unsafe { _mm256_and_pd(self.0, o.0) })
    }
    #[inline(always)]
    pub fn or(self, o: Mask) -> Mask {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        Mask(unsafe { _mm256_or_pd(self.0, o.0) })
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        unsafe { _mm256_movemask_pd(self.0) != 0 }
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        unsafe { _mm256_movemask_pd(self.0) == (1 << LANES) - 1 }
    }
}

impl std::ops::Not for Mask {
    type Output = Mask;
    #[inline(always)]
    fn not(self) -> Mask {
        // SAFETY: x86_64 runs the solver only with AVX (module docs).
        Mask(unsafe { _mm256_xor_pd(self.0, Mask::splat(true).0) })
    }
}
