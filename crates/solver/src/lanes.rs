//! Lanes: [`LANES`] f64 values processed together, for the stepping loop that runs along a column
//! of cells (y is contiguous). On x86_64 each [`V`] is one AVX register and each operation one
//! instruction ([`avx`]); elsewhere plain arrays that LLVM vectorises ([`portable`]). No operation
//! is fused or reassociated, so every lane gives exactly the bits the scalar code of the same
//! expression gives, whatever the instruction set. What does not depend on the representation
//! (scalar operands, per-lane helpers, [`M2`]) is here.
//!
//! Crate-private: on x86_64 the lanes' safe methods run AVX instructions, which is sound only
//! because a CPU without AVX never gets this far. The lanes are used by the stepper's kernels and
//! the laws' lane forms those kernels call, and a [`crate::numerics::stepper::Stepper`] exists only after
//! `Stepper::new` has asked [`crate::numerics::stepper::Isa::detect`], which refuses such a CPU.

use crate::tensor::Mat2;
use std::ops::{Add, Div, Mul, Sub};

/// Counts one lane operation of kind `$k` ([`count::Kind`]) under `--cfg pfrac_count_lanes`;
/// nothing otherwise.
macro_rules! tick {
    ($k:ident) => {
        #[cfg(pfrac_count_lanes)]
        crate::lanes::count::tick(crate::lanes::count::Kind::$k);
    };
}

/// Counts the lane operations that follow in section `$s` ([`count::Section`]) under
/// `--cfg pfrac_count_lanes`; nothing otherwise.
macro_rules! count_section {
    ($s:ident) => {
        #[cfg(pfrac_count_lanes)]
        crate::lanes::count::enter(crate::lanes::count::Section::$s);
    };
}
pub(crate) use count_section;

// `--cfg pfrac_portable_lanes` builds the portable lanes on x86_64 too, so that CI compiles and
// tests the path other architectures take (.ci/portable-lanes.sh); the ISA modules then run them.
// `--cfg pfrac_count_lanes` builds them with operation counters ([`count`]).
#[cfg(all(
    target_arch = "x86_64",
    not(pfrac_portable_lanes),
    not(pfrac_count_lanes)
))]
mod avx;
#[cfg(all(
    target_arch = "x86_64",
    not(pfrac_portable_lanes),
    not(pfrac_count_lanes)
))]
pub use avx::{Mask, V};
#[cfg(pfrac_count_lanes)]
pub mod count;
#[cfg(any(not(target_arch = "x86_64"), pfrac_portable_lanes, pfrac_count_lanes))]
mod portable;
#[cfg(any(not(target_arch = "x86_64"), pfrac_portable_lanes, pfrac_count_lanes))]
pub use portable::{Mask, V};

/// Lanes per vector: four, one ymm register. With eight (a zmm, or two ymm), the cell kernel on
/// an AVX2 host (16 ymm registers) spills so much that a measuring step costs far more than with
/// four, at the same plain-step speed (docs/performance.md). The width changes no field: every lane is computed alone, and only the lane
/// sums of the energies are grouped differently (≤ 1.3·10⁻¹⁵ relative in the runs compared).
pub const LANES: usize = 4;

macro_rules! scalar_operand {
    ($tr:ident, $f:ident) => {
        impl $tr<f64> for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: f64) -> V {
                self.$f(V::splat(o))
            }
        }
        impl $tr<V> for f64 {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                V::splat(self).$f(o)
            }
        }
    };
}
scalar_operand!(Add, add);
scalar_operand!(Sub, sub);
scalar_operand!(Mul, mul);
scalar_operand!(Div, div);

impl V {
    /// Lane l.
    #[inline(always)]
    pub fn lane(self, l: usize) -> f64 {
        self.to_array()[l]
    }
    /// `f` on every lane, through memory (for set-up and tests, not the loop).
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> V {
        V::from_array(self.to_array().map(f))
    }
    /// Lanes 0, 1, … as values (row offsets).
    #[inline(always)]
    pub fn iota() -> V {
        V::from_array(std::array::from_fn(|l| l as f64))
    }
    /// Loads the first `n` of s[at..], the rest of the lanes set to `pad`.
    #[inline(always)]
    pub fn load_partial(s: &[f64], at: usize, n: usize, pad: f64) -> V {
        tick!(Load);
        let mut r = [pad; LANES];
        r[..n].copy_from_slice(&s[at..at + n]);
        V::from_array(r)
    }
    #[inline(always)]
    pub fn store_partial(self, s: &mut [f64], at: usize, n: usize) {
        tick!(Store);
        s[at..at + n].copy_from_slice(&self.to_array()[..n]);
    }
    /// Sum of the lanes in lane order (fixed, so reductions are reproducible).
    #[inline(always)]
    pub fn hsum(self) -> f64 {
        self.to_array().iter().fold(0.0, |s, &x| s + x)
    }
    /// Smallest lane (lanes that are NaN are skipped), +∞ if none.
    #[inline(always)]
    pub fn hmin(self) -> f64 {
        let a = self.to_array();
        a.iter()
            .fold(f64::INFINITY, |s, &x| if x < s { x } else { s })
    }
    #[inline(always)]
    pub fn hmax(self) -> f64 {
        let a = self.to_array();
        a.iter()
            .fold(f64::NEG_INFINITY, |s, &x| if x > s { x } else { s })
    }
}

impl std::fmt::Debug for V {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "V({:?})", self.to_array())
    }
}

impl PartialEq for V {
    fn eq(&self, o: &V) -> bool {
        self.to_array() == o.to_array()
    }
}

impl Mask {
    /// Lanes l < n.
    #[inline(always)]
    pub fn first(n: usize) -> Mask {
        Mask::from_bits(std::array::from_fn(|l| if l < n { !0 } else { 0 }))
    }
    /// Lane l's condition.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> bool {
        self.to_bits()[l] != 0
    }
}

impl std::fmt::Debug for Mask {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Mask({:?})", self.to_bits().map(|b| b != 0))
    }
}

/// A 2×2 tensor in lanes, laid out like [`Mat2`].
#[derive(Clone, Copy, Debug)]
pub struct M2 {
    pub xx: V,
    pub xy: V,
    pub yx: V,
    pub yy: V,
}

impl M2 {
    #[inline(always)]
    pub fn new(xx: V, xy: V, yx: V, yy: V) -> M2 {
        M2 { xx, xy, yx, yy }
    }
    #[inline(always)]
    pub fn splat(m: Mat2) -> M2 {
        M2::new(
            V::splat(m.xx),
            V::splat(m.xy),
            V::splat(m.yx),
            V::splat(m.yy),
        )
    }
    /// Lane l as a [`Mat2`].
    #[inline(always)]
    pub fn lane(&self, l: usize) -> Mat2 {
        Mat2::new(
            self.xx.lane(l),
            self.xy.lane(l),
            self.yx.lane(l),
            self.yy.lane(l),
        )
    }
    /// Builds lanes from a function of each lane's [`Mat2`] (the scalar fallback of a law).
    #[inline(always)]
    pub fn from_lanes(f: impl FnMut(usize) -> Mat2) -> M2 {
        let m: [Mat2; LANES] = std::array::from_fn(f);
        M2::new(
            V::from_array(m.map(|m| m.xx)),
            V::from_array(m.map(|m| m.xy)),
            V::from_array(m.map(|m| m.yx)),
            V::from_array(m.map(|m| m.yy)),
        )
    }
    #[inline(always)]
    pub fn trace(self) -> V {
        self.xx + self.yy
    }
    #[inline(always)]
    pub fn det(self) -> V {
        self.xx * self.yy - self.xy * self.yx
    }
    #[inline(always)]
    pub fn transpose(self) -> M2 {
        M2::new(self.xx, self.yx, self.xy, self.yy)
    }
    #[inline(always)]
    pub fn ddot(self, o: M2) -> V {
        self.xx * o.xx + self.xy * o.xy + self.yx * o.yx + self.yy * o.yy
    }
    #[inline(always)]
    pub fn norm(self) -> V {
        self.ddot(self).sqrt()
    }
    #[inline(always)]
    pub fn matmul(self, o: M2) -> M2 {
        M2::new(
            self.xx * o.xx + self.xy * o.yx,
            self.xx * o.xy + self.xy * o.yy,
            self.yx * o.xx + self.yy * o.yx,
            self.yx * o.xy + self.yy * o.yy,
        )
    }
    #[inline(always)]
    pub fn cofactor(self) -> M2 {
        M2::new(self.yy, -self.yx, -self.xy, self.xx)
    }
    #[inline(always)]
    pub fn symmetric_part(self) -> M2 {
        let s = 0.5 * (self.xy + self.yx);
        M2::new(self.xx, s, s, self.yy)
    }
    #[inline(always)]
    pub fn scale(self, s: V) -> M2 {
        M2::new(self.xx * s, self.xy * s, self.yx * s, self.yy * s)
    }
    #[inline(always)]
    pub fn plus_identity(self) -> M2 {
        M2::new(self.xx + 1.0, self.xy, self.yx, self.yy + 1.0)
    }
    /// `if m { a } else { b }`, lane by lane.
    #[inline(always)]
    pub fn select(m: Mask, a: M2, b: M2) -> M2 {
        M2::new(
            m.select(a.xx, b.xx),
            m.select(a.xy, b.xy),
            m.select(a.yx, b.yx),
            m.select(a.yy, b.yy),
        )
    }
}

impl Add for M2 {
    type Output = M2;
    #[inline(always)]
    fn add(self, o: M2) -> M2 {
        M2::new(
            self.xx + o.xx,
            self.xy + o.xy,
            self.yx + o.yx,
            self.yy + o.yy,
        )
    }
}

impl Sub for M2 {
    type Output = M2;
    #[inline(always)]
    fn sub(self, o: M2) -> M2 {
        M2::new(
            self.xx - o.xx,
            self.xy - o.xy,
            self.yx - o.yx,
            self.yy - o.yy,
        )
    }
}

/// e_le in lanes (the same expression as [`crate::model::material::linear_energy`]).
#[inline(always)]
pub fn linear_energy(h: M2) -> V {
    let e = h.symmetric_part();
    let t = e.trace();
    e.ddot(e) + t * t
}

/// P_le in lanes (the same expression as [`crate::model::material::linear_stress`]).
#[inline(always)]
pub fn linear_stress(h: M2) -> M2 {
    let e = h.symmetric_part();
    let t = e.trace();
    M2::new(2.0 * (e.xx + t), 2.0 * e.xy, 2.0 * e.yx, 2.0 * (e.yy + t))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every lane operation against the scalar expression it stands for, on the values where
    /// instructions and Rust's operators could part: ±0, ±∞, NaN, a subnormal.
    #[test]
    #[allow(clippy::neg_cmp_op_on_partial_ord)] // !(a < b) is the NaN-aware complement
    fn lane_operations_give_the_bits_of_the_scalar_expressions() {
        let specials = [
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE / 4.0,
            -2.5,
            0.75,
            1.5,
            1.0,
        ];
        let bits = |a: [f64; LANES]| a.map(f64::to_bits);
        for (i, &x0) in specials.iter().enumerate() {
            for (k, &y0) in specials.iter().enumerate() {
                // Lanes hold rotations of the list, so every pair meets in some lane.
                let xs: [f64; LANES] = std::array::from_fn(|l| specials[(i + l) % specials.len()]);
                let ys: [f64; LANES] =
                    std::array::from_fn(|l| specials[(k + 3 * l) % specials.len()]);
                assert_eq!(xs[0].to_bits(), x0.to_bits());
                assert_eq!(ys[0].to_bits(), y0.to_bits());
                let (x, y) = (V::from_array(xs), V::from_array(ys));
                let each = |f: &dyn Fn(f64, f64) -> f64| -> [f64; LANES] {
                    std::array::from_fn(|l| f(xs[l], ys[l]))
                };
                assert_eq!(bits((x + y).to_array()), bits(each(&|a, b| a + b)));
                assert_eq!(bits((x - y).to_array()), bits(each(&|a, b| a - b)));
                assert_eq!(bits((x * y).to_array()), bits(each(&|a, b| a * b)));
                assert_eq!(bits((x / y).to_array()), bits(each(&|a, b| a / b)));
                assert_eq!(bits((-x).to_array()), bits(each(&|a, _| -a)));
                assert_eq!(bits(x.sqrt().to_array()), bits(each(&|a, _| a.sqrt())));
                let min = each(&|a, b| if a < b { a } else { b });
                let max = each(&|a, b| if a > b { a } else { b });
                assert_eq!(bits(x.min(y).to_array()), bits(min));
                assert_eq!(bits(x.max(y).to_array()), bits(max));
                assert_eq!(
                    bits(x.pos_part().to_array()),
                    bits(each(&|a, _| a.max(0.0)))
                );
                let clamp = each(&|a, _| a.clamp(0.0, 1.0));
                assert_eq!(bits(x.clamp01().to_array()), bits(clamp));
                let flag = flag_of;
                let test = |f: &dyn Fn(f64, f64) -> bool| -> [bool; LANES] {
                    std::array::from_fn(|l| f(xs[l], ys[l]))
                };
                assert_eq!(flag(x.lt(y)), test(&|a, b| a < b));
                assert_eq!(flag(x.le(y)), test(&|a, b| a <= b));
                assert_eq!(flag(x.gt(y)), test(&|a, b| a > b));
                assert_eq!(flag(x.ge(y)), test(&|a, b| a >= b));
                assert_eq!(flag(x.eq(y)), test(&|a, b| a == b));
                assert_eq!(flag(x.is_finite()), test(&|a, _| a.is_finite()));
                let m = x.lt(y);
                let pick = each(&|a, b| if a < b { a } else { b * 2.0 });
                assert_eq!(bits(m.select(x, y * 2.0).to_array()), bits(pick));
                assert_eq!(flag(!m), test(&|a, b| !(a < b)));
                assert_eq!(flag(m.and(x.gt(V::ZERO))), test(&|a, b| a < b && a > 0.0));
                assert_eq!(flag(m.or(x.gt(V::ZERO))), test(&|a, b| a < b || a > 0.0));
                assert_eq!(m.any(), test(&|a, b| a < b).iter().any(|&t| t));
                assert_eq!(m.all(), test(&|a, b| a < b).iter().all(|&t| t));
                assert_eq!(
                    x.hsum().to_bits(),
                    xs.iter().fold(0.0, |s, &a| s + a).to_bits()
                );
            }
        }
        assert!(Mask::splat(true).all() && !Mask::splat(false).any());
        assert_eq!(flag_of(Mask::first(2)), std::array::from_fn(|l| l < 2));
        assert_eq!(bits(V::ZERO.to_array()), [0; LANES]);
    }

    fn flag_of(m: Mask) -> [bool; LANES] {
        std::array::from_fn(|l| m.lane(l))
    }
}
