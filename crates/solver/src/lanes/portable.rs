//! The lanes elsewhere than x86_64: plain arrays with `#[inline(always)]` per-lane loops, which
//! LLVM vectorises as it can; no operation is fused or reassociated, so every lane gives the bits
//! of the scalar expression.

use super::LANES;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// [`LANES`] f64 lanes, aligned to their own size.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub struct V([f64; LANES]);

/// [`LANES`] lane conditions, as all-ones or all-zeros bit patterns.
#[derive(Clone, Copy)]
pub struct Mask([u64; LANES]);

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt, $kind:ident) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                tick!($kind);
                V(std::array::from_fn(|l| self.0[l] $op o.0[l]))
            }
        }
    };
}
binop!(Add, add, +, Add);
binop!(Sub, sub, -, Add);
binop!(Mul, mul, *, Mul);
binop!(Div, div, /, Div);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        tick!(Other);
        V(self.0.map(|x| -x))
    }
}

macro_rules! cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        pub fn $f(self, o: V) -> Mask {
            tick!(Other);
            Mask(std::array::from_fn(|l| if self.0[l] $op o.0[l] { !0 } else { 0 }))
        }
    };
}

impl V {
    pub const ZERO: V = V([0.0; LANES]);

    #[inline(always)]
    pub fn splat(x: f64) -> V {
        V([x; LANES])
    }
    #[inline(always)]
    pub fn from_array(a: [f64; LANES]) -> V {
        V(a)
    }
    #[inline(always)]
    pub fn to_array(self) -> [f64; LANES] {
        self.0
    }
    /// Loads s[at..at + LANES].
    #[inline(always)]
    pub fn load(s: &[f64], at: usize) -> V {
        tick!(Load);
        V(s[at..at + LANES].try_into().unwrap())
    }
    #[inline(always)]
    pub fn store(self, s: &mut [f64], at: usize) {
        tick!(Store);
        s[at..at + LANES].copy_from_slice(&self.0);
    }
    /// Lane-wise minimum as `if a < b { a } else { b }`.
    #[inline(always)]
    pub fn min(self, o: V) -> V {
        tick!(Other);
        V(std::array::from_fn(|l| {
            if self.0[l] < o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            }
        }))
    }
    /// `if a > b { a } else { b }`.
    #[inline(always)]
    pub fn max(self, o: V) -> V {
        tick!(Other);
        V(std::array::from_fn(|l| {
            if self.0[l] > o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            }
        }))
    }
    /// max(0, x) with f64::max's result (a NaN gives 0, −0 gives +0).
    #[inline(always)]
    pub fn pos_part(self) -> V {
        self.max(V::ZERO)
    }
    /// x.clamp(0, 1) with f64::clamp's semantics (NaN and −0 stay).
    #[inline(always)]
    pub fn clamp01(self) -> V {
        tick!(Other);
        tick!(Other);
        V(self.0.map(|x| x.clamp(0.0, 1.0)))
    }
    #[inline(always)]
    pub fn sqrt(self) -> V {
        tick!(Sqrt);
        V(self.0.map(f64::sqrt))
    }
    /// Lanes that are finite.
    #[inline(always)]
    pub fn is_finite(self) -> Mask {
        // x − x == 0 on AVX: a subtraction and a compare.
        tick!(Add);
        tick!(Other);
        Mask(self.0.map(|x| if x.is_finite() { !0 } else { 0 }))
    }
    cmp!(lt, <);
    cmp!(le, <=);
    cmp!(gt, >);
    cmp!(ge, >=);
    cmp!(eq, ==);
}

impl Mask {
    #[inline(always)]
    pub fn splat(b: bool) -> Mask {
        Mask([if b { !0 } else { 0 }; LANES])
    }
    #[inline(always)]
    pub fn from_bits(a: [u64; LANES]) -> Mask {
        Mask(a)
    }
    #[inline(always)]
    pub fn to_bits(self) -> [u64; LANES] {
        self.0
    }
    /// `if self { a } else { b }`, lane by lane.
    #[inline(always)]
    pub fn select(self, a: V, b: V) -> V {
        tick!(Other);
        V(std::array::from_fn(|l| {
            f64::from_bits((a.0[l].to_bits() & self.0[l]) | (b.0[l].to_bits() & !self.0[l]))
        }))
    }
    #[inline(always)]
    pub fn and(self, o: Mask) -> Mask {
        tick!(Other);
        Mask(std::array::from_fn(|l| self.0[l] & o.0[l]))
    }
    #[inline(always)]
    pub fn or(self, o: Mask) -> Mask {
        tick!(Other);
        Mask(std::array::from_fn(|l| self.0[l] | o.0[l]))
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        tick!(Other);
        self.0.iter().any(|&x| x != 0)
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        tick!(Other);
        self.0.iter().all(|&x| x != 0)
    }
}

impl std::ops::Not for Mask {
    type Output = Mask;
    #[inline(always)]
    fn not(self) -> Mask {
        tick!(Other);
        Mask(self.0.map(|x| !x))
    }
}
