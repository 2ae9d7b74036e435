//! Lanes: [`LANES`] f64 values processed together, for the stepping loop that runs along a column
//! of cells (y is contiguous). Plain arrays with `#[inline(always)]` element-wise operations: LLVM
//! turns them into vector instructions (one ymm under AVX2 and AVX-512VL, two xmm on the
//! baseline), and since no operation is fused or reassociated, every lane gives exactly the bits
//! the scalar code of the same expression gives, whatever the instruction set.

use crate::material::Mat2;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Lanes per vector: four, one ymm register. With eight (a zmm, or two ymm), the cell kernel on
/// this project's AVX2 host (16 ymm registers) spilled so much that a measuring step cost 1.70
/// plain ones against 1.18 with four, at the same plain-step speed (docs/performance.md,
/// "Session 12"). The width changes no field: every lane is computed alone, and only the lane
/// sums of the energies are grouped differently (≤ 1.3·10⁻¹⁵ relative in the runs compared).
pub const LANES: usize = 4;

/// [`LANES`] f64 lanes, aligned to their own size (one ymm) so that arrays of them and spill
/// slots take no padding.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct V(pub [f64; LANES]);

/// [`LANES`] lane conditions, as all-ones or all-zeros bit patterns (what vector compares give, so
/// selects are bit operations and never go through bytes).
#[derive(Clone, Copy, Debug)]
pub struct Mask(pub [u64; LANES]);

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for V {
            type Output = V;
            #[inline(always)]
            fn $f(self, o: V) -> V {
                let mut r = [0.0; LANES];
                for l in 0..LANES {
                    r[l] = self.0[l] $op o.0[l];
                }
                V(r)
            }
        }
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
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for V {
    type Output = V;
    #[inline(always)]
    fn neg(self) -> V {
        self.map(|x| -x)
    }
}

macro_rules! cmp {
    ($f:ident, $op:tt) => {
        #[inline(always)]
        pub fn $f(self, o: V) -> Mask {
            let mut r = [0u64; LANES];
            for l in 0..LANES {
                r[l] = if self.0[l] $op o.0[l] { !0 } else { 0 };
            }
            Mask(r)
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
    pub fn map(self, f: impl Fn(f64) -> f64) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f(self.0[l]);
        }
        V(r)
    }
    /// Lanes 0, 1, … as values (row offsets).
    #[inline(always)]
    pub fn iota() -> V {
        let mut r = [0.0; LANES];
        for (l, x) in r.iter_mut().enumerate() {
            *x = l as f64;
        }
        V(r)
    }
    /// Loads s[at..at + 8].
    #[inline(always)]
    pub fn load(s: &[f64], at: usize) -> V {
        V(s[at..at + LANES].try_into().unwrap())
    }
    /// Loads the first `n` of s[at..], the rest of the lanes set to `pad`.
    #[inline(always)]
    pub fn load_partial(s: &[f64], at: usize, n: usize, pad: f64) -> V {
        let mut r = [pad; LANES];
        r[..n].copy_from_slice(&s[at..at + n]);
        V(r)
    }
    #[inline(always)]
    pub fn store(self, s: &mut [f64], at: usize) {
        s[at..at + LANES].copy_from_slice(&self.0);
    }
    #[inline(always)]
    pub fn store_partial(self, s: &mut [f64], at: usize, n: usize) {
        s[at..at + n].copy_from_slice(&self.0[..n]);
    }
    /// Lane-wise minimum as `if a < b { a } else { b }` (a NaN in `o` is kept out, one in `self`
    /// is passed on only if `o` is NaN too).
    #[inline(always)]
    pub fn min(self, o: V) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = if self.0[l] < o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            };
        }
        V(r)
    }
    #[inline(always)]
    pub fn max(self, o: V) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = if self.0[l] > o.0[l] {
                self.0[l]
            } else {
                o.0[l]
            };
        }
        V(r)
    }
    /// max(0, x) with f64::max's semantics (a NaN gives 0).
    #[inline(always)]
    pub fn pos_part(self) -> V {
        self.map(|x| x.max(0.0))
    }
    /// x.clamp(0, 1) with f64::clamp's semantics (NaN stays NaN).
    #[inline(always)]
    pub fn clamp01(self) -> V {
        self.map(|x| x.clamp(0.0, 1.0))
    }
    #[inline(always)]
    pub fn sqrt(self) -> V {
        self.map(f64::sqrt)
    }
    /// Sum of the lanes in lane order (fixed, so reductions are reproducible).
    #[inline(always)]
    pub fn hsum(self) -> f64 {
        let mut s = 0.0;
        for l in 0..LANES {
            s += self.0[l];
        }
        s
    }
    /// Smallest lane (lanes that are NaN are skipped), +∞ if none.
    #[inline(always)]
    pub fn hmin(self) -> f64 {
        let mut s = f64::INFINITY;
        for l in 0..LANES {
            if self.0[l] < s {
                s = self.0[l];
            }
        }
        s
    }
    #[inline(always)]
    pub fn hmax(self) -> f64 {
        let mut s = f64::NEG_INFINITY;
        for l in 0..LANES {
            if self.0[l] > s {
                s = self.0[l];
            }
        }
        s
    }
    /// Lanes that are finite.
    #[inline(always)]
    pub fn is_finite(self) -> Mask {
        let mut r = [0u64; LANES];
        for l in 0..LANES {
            // Finite ⟺ the exponent bits are not all ones.
            r[l] = if self.0[l].to_bits() & 0x7ff0_0000_0000_0000 != 0x7ff0_0000_0000_0000 {
                !0
            } else {
                0
            };
        }
        Mask(r)
    }
    cmp!(lt, <);
    cmp!(le, <=);
    cmp!(gt, >);
    cmp!(ge, >=);
    cmp!(eq, ==);
}

impl Mask {
    /// Lanes l < n.
    #[inline(always)]
    pub fn first(n: usize) -> Mask {
        let mut r = [0u64; LANES];
        for (l, x) in r.iter_mut().enumerate() {
            *x = if l < n { !0 } else { 0 };
        }
        Mask(r)
    }
    #[inline(always)]
    pub fn splat(b: bool) -> Mask {
        Mask([if b { !0 } else { 0 }; LANES])
    }
    /// Lane l's condition.
    #[inline(always)]
    pub fn lane(&self, l: usize) -> bool {
        self.0[l] != 0
    }
    /// `if self { a } else { b }`, lane by lane.
    #[inline(always)]
    pub fn select(self, a: V, b: V) -> V {
        let mut r = [0.0; LANES];
        for l in 0..LANES {
            r[l] = f64::from_bits((a.0[l].to_bits() & self.0[l]) | (b.0[l].to_bits() & !self.0[l]));
        }
        V(r)
    }
    #[inline(always)]
    pub fn and(self, o: Mask) -> Mask {
        let mut r = [0u64; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] & o.0[l];
        }
        Mask(r)
    }
    #[inline(always)]
    pub fn or(self, o: Mask) -> Mask {
        let mut r = [0u64; LANES];
        for l in 0..LANES {
            r[l] = self.0[l] | o.0[l];
        }
        Mask(r)
    }
    #[inline(always)]
    pub fn not(self) -> Mask {
        let mut r = [0u64; LANES];
        for l in 0..LANES {
            r[l] = !self.0[l];
        }
        Mask(r)
    }
    #[inline(always)]
    pub fn any(self) -> bool {
        let mut a = 0;
        for l in 0..LANES {
            a |= self.0[l];
        }
        a != 0
    }
    #[inline(always)]
    pub fn all(self) -> bool {
        let mut a = !0;
        for l in 0..LANES {
            a &= self.0[l];
        }
        a != 0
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
        Mat2::new(self.xx.0[l], self.xy.0[l], self.yx.0[l], self.yy.0[l])
    }
    /// Builds lanes from a function of each lane's [`Mat2`] (the scalar fallback of a law).
    #[inline(always)]
    pub fn from_lanes(mut f: impl FnMut(usize) -> Mat2) -> M2 {
        let mut r = M2::new(V::ZERO, V::ZERO, V::ZERO, V::ZERO);
        for l in 0..LANES {
            let m = f(l);
            r.xx.0[l] = m.xx;
            r.xy.0[l] = m.xy;
            r.yx.0[l] = m.yx;
            r.yy.0[l] = m.yy;
        }
        r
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
    pub fn add(self, o: M2) -> M2 {
        M2::new(
            self.xx + o.xx,
            self.xy + o.xy,
            self.yx + o.yx,
            self.yy + o.yy,
        )
    }
    #[inline(always)]
    pub fn sub(self, o: M2) -> M2 {
        M2::new(
            self.xx - o.xx,
            self.xy - o.xy,
            self.yx - o.yx,
            self.yy - o.yy,
        )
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

/// e_le in lanes (the same expression as [`crate::material::linear_energy`]).
#[inline(always)]
pub fn linear_energy(h: M2) -> V {
    let e = h.symmetric_part();
    let t = e.trace();
    e.ddot(e) + t * t
}

/// P_le in lanes (the same expression as [`crate::material::linear_stress`]).
#[inline(always)]
pub fn linear_stress(h: M2) -> M2 {
    let e = h.symmetric_part();
    let t = e.trace();
    M2::new(2.0 * (e.xx + t), 2.0 * e.xy, 2.0 * e.yx, 2.0 * (e.yy + t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::{
        Linear, Material, NeoHookean, SaintVenantKirchhoff, TruncatedNeoHookean,
    };

    fn check<M: Material>(m: M) {
        let mut hs = [Mat2::ZERO; LANES];
        for (l, h) in hs.iter_mut().enumerate() {
            let t = l as f64 * 0.37 - 1.2;
            *h = Mat2::new(0.3 * t.sin(), -0.2 * t, 0.25 * t.cos(), 0.4 * t - 0.3);
        }
        // A collapsing cell (J < j_ext) in one lane, an inverted one in another.
        hs[1] = Mat2::new(-0.7, 0.0, 0.0, -0.2);
        hs[LANES - 1] = Mat2::new(-1.3, 0.1, 0.0, 0.1);
        let h = M2::from_lanes(|l| hs[l]);
        let (e, p) = m.energy_stress_lanes(h);
        let s = m.stiffening_lanes(h);
        for l in 0..LANES {
            let (es, ps) = m.energy_stress(hs[l]);
            assert_eq!(e.0[l].to_bits(), es.to_bits(), "{} e lane {l}", M::NAME);
            assert_eq!(p.lane(l), ps, "{} P lane {l}", M::NAME);
            assert_eq!(
                s.0[l],
                m.stiffening(hs[l]),
                "{} stiffening lane {l}",
                M::NAME
            );
        }
    }

    #[test]
    fn lane_laws_give_the_bits_of_the_scalar_laws() {
        check(Linear);
        check(NeoHookean::default());
        check(SaintVenantKirchhoff::default());
        check(SaintVenantKirchhoff::with_barrier(0.0));
        check(TruncatedNeoHookean);
    }
}
