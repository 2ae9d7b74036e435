//! A measuring device, not part of pfrac (no crate builds it): what an f32 cell kernel could buy.
//!
//! It sweeps the intact-block NH cell kernel of `crates/solver/src/numerics/stepper/` (a 1001² node
//! field of smooth strain: edge differences, H at the four Gauss points, NH energy and stress,
//! the stiffening of the cell-mean H, the force scatter, twelve corner stores per block) over
//! every cell column, on three lane types: pfrac's `lanes::V` as written (four f64 in an array,
//! per-lane loops, masks as bit patterns), the same four f64 on AVX intrinsics (same bits:
//! asserted), and eight f32 on AVX intrinsics, whose edge differences are taken in f64 and then
//! rounded. It prints the Mcell/s of each (nine rounds of five sweeps, medians and per-round
//! ratios) and the f32 kernels' errors against f64, for the law in pfrac's form (in F = I + H)
//! and written in H (no O(1) terms that cancel). Stand-alone on purpose: the lane types are
//! what it swaps, so it cannot use the solver's. Its figures: docs/performance.md ("Tried, did not
//! help"). The column itself carries `target_feature`, as pfrac's kernel does, so the
//! file needs no `target-cpu` (the intrinsics inline only into a caller that has AVX; with
//! neither, each is a call and the f64x4 kernel ran at 1.6 Mcell/s). pfrac's `lanes::V` is
//! the intrinsics type on x86_64; `PV` keeps the arrays of the portable lanes.
//!
//! ```sh
//! rustc --edition 2021 -C opt-level=3 -C codegen-units=1 \
//!     docs/performance/f32_ceiling.rs -o /tmp/f32_ceiling && taskset -c 0 /tmp/f32_ceiling
//! ```
#![allow(clippy::all)]
use std::ops::{Add, Div, Mul, Neg, Sub};
use std::time::Instant;

pub trait Lane:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    const N: usize;
    fn splat(x: f64) -> Self;
    fn store(self, s: &mut [f64], at: usize);
    /// s[p..] − s[q..], subtracted in f64 and then rounded to the lane type.
    fn diff(s: &[f64], p: usize, q: usize) -> Self;
    fn ge_select(self, t: Self, a: Self, b: Self) -> Self;
    fn max(self, o: Self) -> Self;
}

use std::arch::x86_64::*;
#[derive(Clone, Copy)] pub struct F64x4(__m256d);
#[derive(Clone, Copy)] pub struct F32x8(__m256);
macro_rules! ops { ($n:ident, $add:ident, $sub:ident, $mul:ident, $div:ident, $xor:ident, $set1:ident) => {
  impl Add for $n { type Output=Self; #[inline(always)] fn add(self,o:Self)->Self{ unsafe{$n($add(self.0,o.0))} } }
  impl Sub for $n { type Output=Self; #[inline(always)] fn sub(self,o:Self)->Self{ unsafe{$n($sub(self.0,o.0))} } }
  impl Mul for $n { type Output=Self; #[inline(always)] fn mul(self,o:Self)->Self{ unsafe{$n($mul(self.0,o.0))} } }
  impl Div for $n { type Output=Self; #[inline(always)] fn div(self,o:Self)->Self{ unsafe{$n($div(self.0,o.0))} } }
  impl Neg for $n { type Output=Self; #[inline(always)] fn neg(self)->Self{ unsafe{$n($xor(self.0,$set1(-0.0)))} } }
}}
ops!(F64x4, _mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd, _mm256_div_pd, _mm256_xor_pd, _mm256_set1_pd);
ops!(F32x8, _mm256_add_ps, _mm256_sub_ps, _mm256_mul_ps, _mm256_div_ps, _mm256_xor_ps, _mm256_set1_ps);
impl Lane for F64x4 {
  const N: usize = 4;
  #[inline(always)] fn diff(s:&[f64],p:usize,q:usize)->Self{ unsafe{ assert!(p.max(q)+4<=s.len()); F64x4(_mm256_sub_pd(_mm256_loadu_pd(s.as_ptr().add(p)),_mm256_loadu_pd(s.as_ptr().add(q)))) } }
  #[inline(always)] fn splat(x:f64)->Self{ unsafe{F64x4(_mm256_set1_pd(x))} }
  #[inline(always)] fn store(self,s:&mut [f64],at:usize){ assert!(at+4<=s.len()); unsafe{_mm256_storeu_pd(s.as_mut_ptr().add(at),self.0)} }
  #[inline(always)] fn ge_select(self,t:Self,a:Self,b:Self)->Self{ unsafe{ let m=_mm256_cmp_pd::<_CMP_GE_OQ>(self.0,t.0); F64x4(_mm256_blendv_pd(b.0,a.0,m)) } }
  #[inline(always)] fn max(self,o:Self)->Self{ unsafe{F64x4(_mm256_max_pd(self.0,o.0))} }
}
impl Lane for F32x8 {
  const N: usize = 8;
  #[inline(always)] fn diff(s:&[f64],p:usize,q:usize)->Self{ assert!(p.max(q)+8<=s.len()); unsafe{ let (a,b)=(s.as_ptr().add(p),s.as_ptr().add(q));
      let lo=_mm256_cvtpd_ps(_mm256_sub_pd(_mm256_loadu_pd(a),_mm256_loadu_pd(b))); let hi=_mm256_cvtpd_ps(_mm256_sub_pd(_mm256_loadu_pd(a.add(4)),_mm256_loadu_pd(b.add(4)))); F32x8(_mm256_set_m128(hi,lo)) } }
  #[inline(always)] fn splat(x:f64)->Self{ unsafe{F32x8(_mm256_set1_ps(x as f32))} }
  #[inline(always)] fn store(self,s:&mut [f64],at:usize){ assert!(at+8<=s.len()); unsafe{ let p=s.as_mut_ptr().add(at); _mm256_storeu_pd(p,_mm256_cvtps_pd(_mm256_castps256_ps128(self.0))); _mm256_storeu_pd(p.add(4),_mm256_cvtps_pd(_mm256_extractf128_ps::<1>(self.0))); } }
  #[inline(always)] fn ge_select(self,t:Self,a:Self,b:Self)->Self{ unsafe{ let m=_mm256_cmp_ps::<_CMP_GE_OQ>(self.0,t.0); F32x8(_mm256_blendv_ps(b.0,a.0,m)) } }
  #[inline(always)] fn max(self,o:Self)->Self{ unsafe{F32x8(_mm256_max_ps(self.0,o.0))} }
}



// pfrac's lanes::V as written (arrays, per-lane loops, bit-op selects).
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub struct PV(pub [f64; 4]);
macro_rules! pbin { ($tr:ident, $f:ident, $op:tt) => {
  impl $tr for PV { type Output = PV; #[inline(always)] fn $f(self, o: PV) -> PV { let mut r = [0.0; 4]; for l in 0..4 { r[l] = self.0[l] $op o.0[l]; } PV(r) } }
}}
pbin!(Add, add, +); pbin!(Sub, sub, -); pbin!(Mul, mul, *); pbin!(Div, div, /);
impl Neg for PV { type Output = PV; #[inline(always)] fn neg(self) -> PV { let mut r = [0.0; 4]; for l in 0..4 { r[l] = -self.0[l]; } PV(r) } }
impl Lane for PV {
  const N: usize = 4;
  #[inline(always)] fn diff(s:&[f64],p:usize,q:usize)->Self{ let l = |at: usize| PV(s[at..at + 4].try_into().unwrap()); l(p) - l(q) }
  #[inline(always)] fn splat(x: f64) -> Self { PV([x; 4]) }
  #[inline(always)] fn store(self, s: &mut [f64], at: usize) { s[at..at + 4].copy_from_slice(&self.0); }
  #[inline(always)] fn ge_select(self, t: Self, a: Self, b: Self) -> Self {
    let mut m = [0u64; 4]; for l in 0..4 { m[l] = if self.0[l] >= t.0[l] { !0 } else { 0 }; }
    let mut r = [0.0; 4]; for l in 0..4 { r[l] = f64::from_bits((a.0[l].to_bits() & m[l]) | (b.0[l].to_bits() & !m[l])); } PV(r) }
  #[inline(always)] fn max(self, o: Self) -> Self { let mut r = [0.0; 4]; for l in 0..4 { r[l] = if self.0[l] > o.0[l] { self.0[l] } else { o.0[l] }; } PV(r) }
}

#[derive(Clone, Copy)]
struct M<L> { xx: L, xy: L, yx: L, yy: L }

#[inline(always)]
fn nh<L: Lane>(h: M<L>) -> (L, M<L>) {
    let one = L::splat(1.0);
    let f = M { xx: h.xx + one, xy: h.xy, yx: h.yx, yy: h.yy + one };
    let j = f.xx * f.yy - f.xy * f.yx;
    let ij = one / j;
    let r = ij * ij;
    let (a0, a1) = (r, L::splat(-2.0) * r * ij);
    let j0 = 0.5f64;
    let r0 = 1.0 / (j0 * j0);
    let f1 = -2.0 * r0 / j0;
    let b0 = L::splat(r0) + L::splat(f1) * (j - L::splat(j0));
    let fj = j.ge_select(L::splat(j0), a0, b0);
    let dfj = j.ge_select(L::splat(j0), a1, L::splat(f1));
    let dd = f.xx * f.xx + f.xy * f.xy + f.yx * f.yx + f.yy * f.yy;
    let e = L::splat(0.5) * (dd + fj - L::splat(3.0));
    let s = L::splat(0.5) * dfj;
    (e, M { xx: f.xx + f.yy * s, xy: f.xy + (-f.yx) * s, yx: f.yx + (-f.xy) * s, yy: f.yy + f.xx * s })
}

/// The same law written in H (F = I + H), with no O(1) terms that cancel: J = 1 + δ, δ = tr H +
/// det H; cof F = I + cof H; P = H − J⁻³ cof H + (1 − J⁻³) I, 1 − J⁻³ = δ(3 + 3δ + δ²) J⁻³, and
/// e = ½(|H|² + 2 tr H δ(2 + δ) r − 2 det H r − δ² r), r = J⁻² (above j_ext; the tangent-line
/// continuation below it is left out: it is never reached in this field).
#[inline(always)]
fn nh_h<L: Lane>(h: M<L>) -> (L, M<L>) {
    let one = L::splat(1.0);
    let two = L::splat(2.0);
    let tr = h.xx + h.yy;
    let det = h.xx * h.yy - h.xy * h.yx;
    let d = tr + det;
    let j = one + d;
    let ij = one / j;
    let r = ij * ij;
    let a = d * (two + d) * r; // 1 − J⁻²
    let s3 = r * ij; // J⁻³: P = F − J⁻³ cof F
    let b = d * (L::splat(3.0) + d * (L::splat(3.0) + d)) * s3; // 1 − J⁻³
    let hh = h.xx * h.xx + h.xy * h.xy + h.yx * h.yx + h.yy * h.yy;
    let e = L::splat(0.5) * (hh + two * tr * a - two * det * r - d * d * r);
    (e, M { xx: h.xx - s3 * h.yy + b, xy: h.xy + s3 * h.yx, yx: h.yx + s3 * h.xy, yy: h.yy - s3 * h.xx + b })
}

#[inline(always)]
fn stiff<L: Lane>(h: M<L>) -> L {
    let one = L::splat(1.0);
    let f = M { xx: h.xx + one, xy: h.xy, yx: h.yx, yy: h.yy + one };
    let j = f.xx * f.yy - f.xy * f.yx;
    let ij = one / j.max(L::splat(0.5));
    let r = ij * ij;
    let curv = j.ge_select(L::splat(0.5), L::splat(3.0) * r * r, L::splat(0.0));
    let dd = f.xx * f.xx + f.xy * f.xy + f.yx * f.yx + f.yy * f.yy;
    (one + curv * dd + r * ij) * L::splat(0.125)
}

struct K { n0: f64, n1: f64, ih: f64, w: f64 }

/// From the corner differences (bottom, top, left, right edges), taken in f64.
#[inline(always)]
fn grad_parts<L: Lane>(k: &K, e: [L; 4]) -> ([L; 2], [L; 2]) {
    let (n0, n1, ih) = (L::splat(k.n0), L::splat(k.n1), L::splat(k.ih));
    let [b, t, l, r] = e;
    ([(n1 * b + n0 * t) * ih, (n0 * b + n1 * t) * ih], [(n1 * l + n0 * r) * ih, (n0 * l + n1 * r) * ih])
}

#[inline(always)]
fn scatter_grad<L: Lane>(k: &K, xs: [L; 2], ys: [L; 2]) -> [L; 4] {
    let (n0, n1, ih) = (L::splat(k.n0), L::splat(k.n1), L::splat(k.ih));
    let a = [n1 * xs[0] + n0 * xs[1], n0 * xs[0] + n1 * xs[1]];
    let b = [n1 * ys[0] + n0 * ys[1], n0 * ys[0] + n1 * ys[1]];
    [(-a[0] - b[0]) * ih, (a[0] - b[1]) * ih, (b[0] - a[1]) * ih, (a[1] + b[1]) * ih]
}

/// The bottom, top, left and right edge differences of the cells with lower-left node a (b: its
/// right neighbour), in f64 and then rounded to the lane type.
#[inline(always)]
fn edges<L: Lane>(u: &[f64], a: usize, b: usize) -> [L; 4] {
    [L::diff(u, b, a), L::diff(u, b + 1, a + 1), L::diff(u, a + 1, a), L::diff(u, b + 1, b)]
}

/// One cell column c of an intact region; outputs 4 corner arrays for fx, fy, ms each.
#[inline(never)]
#[target_feature(enable = "avx2,fma")]
unsafe fn column<L: Lane, const HF: bool>(k: &K, ux: &[f64], uy: &[f64], ny: usize, c: usize, out: &mut [Vec<f64>; 12], stiffest: &mut L) -> f64 {
    let (a, b) = (c * ny, (c + 1) * ny);
    let wq = L::splat(k.w);
    let mut esum = L::splat(0.0);
    let mut r = 0;
    while r + L::N <= ny - 1 {
        let (xx, xy) = grad_parts(k, edges::<L>(ux, a + r, b + r));
        let (yx, yy) = grad_parts(k, edges::<L>(uy, a + r, b + r));
        let hq = [
            M { xx: xx[0], xy: xy[0], yx: yx[0], yy: yy[0] },
            M { xx: xx[0], xy: xy[1], yx: yx[0], yy: yy[1] },
            M { xx: xx[1], xy: xy[0], yx: yx[1], yy: yy[0] },
            M { xx: xx[1], xy: xy[1], yx: yx[1], yy: yy[1] },
        ];
        let (e0, p0) = if HF { nh_h(hq[0]) } else { nh(hq[0]) };
        let (e1, p1) = if HF { nh_h(hq[1]) } else { nh(hq[1]) };
        let (e2, p2) = if HF { nh_h(hq[2]) } else { nh(hq[2]) };
        let (e3, p3) = if HF { nh_h(hq[3]) } else { nh(hq[3]) };
        esum = esum + ((e0 + e1) + (e2 + e3));
        let sc = |p: M<L>| M { xx: p.xx * wq, xy: p.xy * wq, yx: p.yx * wq, yy: p.yy * wq };
        let (s0, s1, s2, s3) = (sc(p0), sc(p1), sc(p2), sc(p3));
        let fx = scatter_grad(k, [s0.xx + s1.xx, s2.xx + s3.xx], [s0.xy + s2.xy, s1.xy + s3.xy]);
        let fy = scatter_grad(k, [s0.yx + s1.yx, s2.yx + s3.yx], [s0.yy + s2.yy, s1.yy + s3.yy]);
        let half = L::splat(0.5);
        let hm = M { xx: half * (hq[0].xx + hq[2].xx), xy: half * (hq[0].xy + hq[1].xy), yx: half * (hq[0].yx + hq[2].yx), yy: half * (hq[0].yy + hq[1].yy) };
        let st = stiff(hm);
        *stiffest = stiffest.max(st);
        for q in 0..4 {
            (-fx[q]).store(&mut out[q], r);
            (-fy[q]).store(&mut out[4 + q], r);
            (st * L::splat(k.w)).store(&mut out[8 + q], r);
        }
        r += L::N;
    }
    let mut s = [0.0; 8];
    esum.store(&mut s, 0);
    s.iter().sum()
}

#[target_feature(enable = "avx2,fma")]
unsafe fn sweep<L: Lane, const HF: bool>(k: &K, ux: &[f64], uy: &[f64], nx: usize, ny: usize, out: &mut [Vec<f64>; 12]) -> f64 {
    let mut st = L::splat(0.0);
    let mut e = 0.0;
    for c in 0..nx - 1 {
        e += unsafe { column::<L, HF>(k, ux, uy, ny, c, out, &mut st) };
    }
    e
}

fn main() {
    let (nx, ny) = (1001usize, 1001usize);
    let h = 0.125;
    let mut ux = vec![0.0; nx * ny];
    let mut uy = vec![0.0; nx * ny];
    for i in 0..nx {
        for j in 0..ny {
            let (x, y) = (i as f64 * h, j as f64 * h);
            ux[i * ny + j] = 0.01 * x + 0.002 * (0.3 * y).sin();
            uy[i * ny + j] = 0.04 * y + 0.003 * (0.2 * x).cos();
        }
    }
    let n0 = (1.0 - 1.0 / 3f64.sqrt()) / 2.0;
    let k = K { n0, n1: 1.0 - n0, ih: 1.0 / h, w: h * h / 4.0 };
    let mut out: [Vec<f64>; 12] = std::array::from_fn(|_| vec![0.0; ny + 16]);
    let cells = ((nx - 1) * (ny - 1)) as f64;
    let mut t64 = Vec::new();
    let mut t32 = Vec::new();
    let mut tpv = Vec::new();
    let mut e64 = 0.0;
    for _ in 0..9 {
        let t = Instant::now();
        for _ in 0..5 { e64 = unsafe { sweep::<F64x4, false>(&k, &ux, &uy, nx, ny, &mut out) }; }
        t64.push(cells * 5.0 / t.elapsed().as_secs_f64() / 1e6);
        let t = Instant::now();
        for _ in 0..5 { unsafe { sweep::<F32x8, false>(&k, &ux, &uy, nx, ny, &mut out) }; }
        t32.push(cells * 5.0 / t.elapsed().as_secs_f64() / 1e6);
        let t = Instant::now();
        for _ in 0..5 { let ep = unsafe { sweep::<PV, false>(&k, &ux, &uy, nx, ny, &mut out) }; assert_eq!(ep.to_bits(), e64.to_bits()); }
        tpv.push(cells * 5.0 / t.elapsed().as_secs_f64() / 1e6);
    }
    // Accuracy: the energy summed over every cell, and the corner forces (fx, fy at the four
    // corners) of the last cell column (the corner arrays hold one column at a time); f64 in the
    // F form against f32 in both forms, and the f64 H form against the F form.
    let run = |f: &dyn Fn(&mut [Vec<f64>; 12]) -> f64| { let mut o: [Vec<f64>; 12] = std::array::from_fn(|_| vec![0.0; ny + 16]); let e = f(&mut o); (e, o) };
    let (ef, of) = run(&|o| unsafe { sweep::<F64x4, false>(&k, &ux, &uy, nx, ny, o) });
    for (name, (e, o)) in [
        ("f32 F form", run(&|o| unsafe { sweep::<F32x8, false>(&k, &ux, &uy, nx, ny, o) })),
        ("f32 H form", run(&|o| unsafe { sweep::<F32x8, true>(&k, &ux, &uy, nx, ny, o) })),
        ("f64 H form", run(&|o| unsafe { sweep::<F64x4, true>(&k, &ux, &uy, nx, ny, o) })),
    ] {
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for q in 0..8 { for r in 0..ny - 8 { num += (o[q][r] - of[q][r]).powi(2); den += of[q][r].powi(2); } }
        println!("{name}: energy rel {:.2e}, corner forces rms rel {:.2e}", (e - ef) / ef, (num / den).sqrt());
    }
    let t = Instant::now();
    for _ in 0..5 { unsafe { sweep::<F32x8, true>(&k, &ux, &uy, nx, ny, &mut out) }; }
    println!("f32x8 H form {:.1} Mcell/s (one round)", cells * 5.0 / t.elapsed().as_secs_f64() / 1e6);
    let med = |v: &mut Vec<f64>| { v.sort_by(|a, b| a.partial_cmp(b).unwrap()); v[v.len() / 2] };
    let ratios: Vec<f64> = t32.iter().zip(&t64).map(|(a, b)| a / b).collect();
    let rp: Vec<f64> = tpv.iter().zip(&t64).map(|(a, b)| (a / b * 100.0).round() / 100.0).collect();
    println!("pfrac-V f64x4 median {:.1} Mcell/s; its ratios to intrinsics f64x4 {:?}", med(&mut tpv.clone()), rp);
    println!("f64x4 Mcell/s median {:.1}, f32x8 {:.1}; per-round ratios {:?}", med(&mut t64.clone()), med(&mut t32.clone()), ratios.iter().map(|r| (r * 100.0).round() / 100.0).collect::<Vec<_>>());
}
