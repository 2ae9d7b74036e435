//! What a step asks of the core: the lane operations by kind on each path a block can take
//! ([`NH_OPS`], counted by the counting lanes), a state's census of those paths
//! ([`Stepper::census`]), this core's throughput of each kind ([`throughput`]) and the bound the
//! two give a step ([`bound_seconds`]).

use super::driver::Stepper;
use super::isa::{dispatch, Isa};
#[cfg(target_arch = "x86_64")]
use super::isa::{isa_avx, isa_avx2, isa_avx512};
use super::CHUNK;
use crate::lanes::{LANES, V};
use crate::model::discretisation::{Element, Quadrature};
use crate::model::material::Material;
use crate::numerics::state::State;
use serde::Serialize;
use std::ops::{Add, Mul};
use std::time::Instant;

/// Lane operations by kind: each is one AVX instruction on `LANES` (four) cells or nodes. `other`:
/// min, max, compares, selects, mask logic and negation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Ops {
    pub add: f64,
    pub mul: f64,
    pub div: f64,
    pub sqrt: f64,
    pub other: f64,
    pub load: f64,
    pub store: f64,
}

impl Ops {
    /// The counts in the order of the lane counter's kinds (`lanes::count::Kind`).
    pub const fn of(c: [f64; 7]) -> Ops {
        Ops {
            add: c[0],
            mul: c[1],
            div: c[2],
            sqrt: c[3],
            other: c[4],
            load: c[5],
            store: c[6],
        }
    }
    pub fn to_array(self) -> [f64; 7] {
        [
            self.add, self.mul, self.div, self.sqrt, self.other, self.load, self.store,
        ]
    }
}

impl Add for Ops {
    type Output = Ops;
    fn add(self, o: Ops) -> Ops {
        let (a, b) = (self.to_array(), o.to_array());
        Ops::of(std::array::from_fn(|k| a[k] + b[k]))
    }
}

impl Mul<f64> for Ops {
    type Output = Ops;
    fn mul(self, s: f64) -> Ops {
        Ops::of(self.to_array().map(|x| x * s))
    }
}

/// The lane operations of one block of `LANES` (four) cells or nodes on each path of a plain
/// (not measuring) step of NH on Q1 with the default numerics (kinetic term, mass scaling,
/// drag, irreversibility).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct PathOps {
    /// A quiet cell block by the expanded quadrature (square rows).
    pub quiet_expanded: Ops,
    /// A quiet cell block by the expanded quadrature on stretched rows (graded, dy ≠ h).
    pub quiet_stretched: Ops,
    /// A quiet cell block at the Gauss points (`quadrature = "gauss"`, or the last partial block
    /// of a column).
    pub quiet_gauss: Ops,
    /// A cell block with φ = 1 at its corners that is not quiet (next to damage).
    pub intact: Ops,
    /// A cell block with φ < 1 somewhere: the crack's.
    pub crack: Ops,
    /// A quiet node block: the gather and the leapfrog update.
    pub node_quiet: Ops,
    /// A node block with φ work: the same and the first φ update.
    pub node_active: Ops,
    /// One φ sub-step of a node block: its cells' residuals (per node block of the band) and
    /// the update.
    pub sub: Ops,
}

/// [`PathOps`] as counted on a 32 × 1025 node patch (`tests::nh_op_counts_are_the_table`, run by
/// docs/performance/scripts/count.sh; the test fails when the kernel's counts move off these by
/// more than 1%, or 0.06 where that is more: the table keeps one decimal).
pub const NH_OPS: PathOps = PathOps {
    quiet_expanded: Ops::of([60.0, 67.0, 2.0, 0.0, 13.1, 9.0, 16.0]),
    quiet_stretched: Ops::of([70.0, 100.0, 2.0, 0.0, 15.1, 12.0, 16.0]),
    quiet_gauss: Ops::of([108.0, 151.0, 6.0, 0.0, 39.1, 9.0, 16.0]),
    intact: Ops::of([133.0, 198.1, 7.0, 0.0, 46.0, 19.1, 25.0]),
    crack: Ops::of([190.0, 321.1, 7.0, 0.0, 57.1, 20.1, 29.0]),
    node_quiet: Ops::of([20.9, 14.9, 2.0, 0.0, 9.9, 23.9, 6.0]),
    node_active: Ops::of([31.6, 17.8, 3.0, 0.0, 20.5, 31.7, 6.0]),
    sub: Ops::of([60.8, 110.0, 1.0, 0.0, 30.0, 17.4, 8.7]),
};

/// How many blocks of a step take each path of [`PathOps`], from the quiet map of the last main
/// pass and the state's φ; `sub_blocks` is node blocks per φ sub-step, `sub_steps` the sub-steps
/// after the first (which the node pass makes).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Census {
    pub quiet_expanded: f64,
    pub quiet_stretched: f64,
    pub quiet_gauss: f64,
    pub intact: f64,
    pub crack: f64,
    pub node_quiet: f64,
    pub node_active: f64,
    pub sub_blocks: f64,
    pub sub_steps: f64,
    /// Nodes the φ sub-steps update, and those of them within 10⁻⁶ of intact (φ > 1 − 10⁻⁶).
    pub sub_nodes: f64,
    pub sub_nodes_near_one: f64,
}

impl Census {
    /// The step's lane operations on `t`'s paths.
    pub fn ops(&self, t: &PathOps) -> Ops {
        t.quiet_expanded * self.quiet_expanded
            + t.quiet_stretched * self.quiet_stretched
            + t.quiet_gauss * self.quiet_gauss
            + t.intact * self.intact
            + t.crack * self.crack
            + t.node_quiet * self.node_quiet
            + t.node_active * self.node_active
            + t.sub * (self.sub_blocks * self.sub_steps)
    }
}

impl<M: Material> Stepper<M> {
    /// The census of the step that starts from `s` (blocks the halo columns compute again
    /// included), with the quiet map the last main pass left.
    pub fn census(&self, s: &State) -> Census {
        let grid = self.grid;
        let (nx, ny) = (grid.nx, grid.ny);
        let ncell = ny - 1;
        let rows = grid.rows();
        let expands = M::EXPANDED
            && self.p.element == Element::Q1
            && self.p.quadrature == Quadrature::Expanded
            && !self.p.freeze_phi;
        let phi = &s.f.phi;
        let mut c = Census::default();
        for (kc, sc) in self.scratch.iter().enumerate() {
            let q = &sc.quiet;
            let i0 = kc * CHUNK;
            let i1 = (i0 + CHUNK).min(nx);
            for col in i0.saturating_sub(1)..i1.min(nx - 1) {
                let mut r = 0;
                while r < ncell {
                    let square = !grid.graded()
                        || rows.dy[r..(r + LANES).min(ncell)]
                            .iter()
                            .all(|&d| d == grid.h);
                    let ones = || {
                        let top = (r + LANES + 1).min(ny);
                        [col, col + 1]
                            .iter()
                            .all(|&i| phi[i * ny + r..i * ny + top].iter().all(|&x| x == 1.0))
                    };
                    if q.on && q.cell(col, r / LANES) {
                        if expands && r + LANES <= ncell {
                            if square {
                                c.quiet_expanded += 1.0;
                            } else {
                                c.quiet_stretched += 1.0;
                            }
                        } else {
                            c.quiet_gauss += 1.0;
                        }
                    } else if ones() {
                        c.intact += 1.0;
                    } else {
                        c.crack += 1.0;
                    }
                    r += LANES;
                }
            }
            for i in i0..i1 {
                for b in 0..ny.div_ceil(LANES) {
                    if q.node(i, b) {
                        c.node_quiet += 1.0;
                    } else {
                        c.node_active += 1.0;
                    }
                }
            }
        }
        if self.p.n_sub > 1 && !self.p.freeze_phi {
            c.sub_steps = (self.p.n_sub - 1) as f64;
            for (i, &(lo, hi)) in self.active.iter().enumerate() {
                if lo < hi && i + 1 < nx {
                    c.sub_blocks += (hi - lo).div_ceil(LANES) as f64;
                    c.sub_nodes += (hi - lo) as f64;
                    let col = &phi[i * ny + lo..i * ny + hi];
                    c.sub_nodes_near_one += col.iter().filter(|&&x| x > 1.0 - 1e-6).count() as f64;
                }
            }
        }
        c
    }
}

/// Lane operations per second of one core, by kind, from [`throughput`].
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Throughput {
    /// Additions alone, multiplications alone, and the two interleaved one for one.
    pub add: f64,
    pub mul: f64,
    pub add_mul: f64,
    pub div: f64,
    pub sqrt: f64,
}

/// The kernels [`throughput`] times.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Probe {
    Add,
    Mul,
    AddMul,
    Div,
    Sqrt,
}

/// Times `n` rounds of twelve independent chains of one kind of lane operation on this thread
/// (the chains hide each operation's latency): lane operations per second.
#[inline(always)]
pub(super) fn probe(kind: Probe, n: u64) -> f64 {
    let x = V::splat(std::hint::black_box(1.0));
    let y = V::splat(std::hint::black_box(1.0));
    let mut a = [V::splat(std::hint::black_box(1.0)); 12];
    let t = Instant::now();
    for _ in 0..n {
        match kind {
            Probe::Add => {
                for v in &mut a {
                    *v = *v + x;
                }
            }
            Probe::Mul => {
                for v in &mut a {
                    *v = *v * y;
                }
            }
            Probe::AddMul => {
                for v in &mut a[..6] {
                    *v = *v + x;
                }
                for v in &mut a[6..] {
                    *v = *v * y;
                }
            }
            Probe::Div => {
                for v in &mut a {
                    *v = *v / y;
                }
            }
            Probe::Sqrt => {
                for v in &mut a {
                    *v = v.sqrt();
                }
            }
        }
    }
    let s = t.elapsed().as_secs_f64();
    std::hint::black_box(a);
    12.0 * n as f64 / s
}

/// This core's lane throughput of each kind, on the instruction set the loop runs: the best of
/// 50 bursts of `probe` of about a millisecond each (≈ 0.3 s in all), so that a burst the
/// scheduler left alone gives the figure on a shared machine.
pub fn throughput() -> Throughput {
    let isa = Isa::detect();
    let best = |kind: Probe, n: u64| {
        (0..50)
            .map(|_| dispatch!(isa, probe(kind, n)))
            .fold(0.0, f64::max)
    };
    Throughput {
        add: best(Probe::Add, 200_000),
        mul: best(Probe::Mul, 200_000),
        add_mul: best(Probe::AddMul, 200_000),
        div: best(Probe::Div, 20_000),
        sqrt: best(Probe::Sqrt, 10_000),
    }
}

/// The least time one core can take for `ops` at throughputs `t`: additions, multiplications
/// and the other operations share the floating-point pipes (each kind at most at its own rate,
/// all together at the interleaved rate); division and square root run on their own unit, in
/// parallel with them. Loads and stores are not in the bound.
pub fn bound_seconds(ops: &Ops, t: &Throughput) -> f64 {
    let fp = (ops.add / t.add)
        .max(ops.mul / t.mul)
        .max((ops.add + ops.mul + ops.other) / t.add_mul);
    let divider = ops.div / t.div + ops.sqrt / t.sqrt;
    fp.max(divider)
}
