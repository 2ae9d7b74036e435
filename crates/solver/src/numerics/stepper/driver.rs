//! The driver: [`Stepper`] holds the double buffer, the stored D_q and the scratch, and runs
//! one step over the chunks in parallel.

use super::element::{scatter, Consts, Corners};
use super::isa::{dispatch, Isa, MainChunk, MainPass};
#[cfg(target_arch = "x86_64")]
use super::isa::{isa_avx, isa_avx2, isa_avx512};
use super::params::{StepParams, StepStats};
use super::quiet::Quiet;
use super::scratch::Scratch;
use super::{CHUNK, PAD};
use crate::lanes::{count_section, Mask, LANES, V};
use crate::model::discretisation::{Element, Grips};
use crate::model::material::Material;
use crate::numerics::grid::Grid;
use crate::numerics::state::{Fields, State};
use rayon::prelude::*;
#[cfg(not(target_arch = "x86_64"))]
use {
    super::isa::main_chunk,
    super::phi::{fill_chunk, sub_chunk},
};

/// The stepper: the double buffer, the stored D_q for sub-steps, and the scratch.
pub struct Stepper<M: Material> {
    pub mat: M,
    pub p: StepParams,
    pub(super) grid: Grid,
    pub(super) isa: Isa,
    pub(super) next: Fields,
    /// D_q per cell column: 4 arrays of ny + PAD (one per Gauss point), for the φ sub-steps.
    /// Only the band around damaged material is written.
    pub(super) dstore: Vec<f64>,
    /// Per node column, the rows [lo, hi) the φ sub-steps update.
    pub(super) active: Vec<(usize, usize)>,
    /// Per node column, rows with φ < `phi_active` at the end of the last step, and the
    /// (step, shift) of the state they describe.
    pub(super) raw: Vec<(usize, usize)>,
    pub(super) raw_key: Option<(u64, u64)>,
    pub(super) scratch: Vec<Scratch>,
    /// Lumped areas of an interior and an edge node column, and 1 on the top and bottom rows.
    pub(super) areas: (Vec<f64>, Vec<f64>, Vec<f64>),
    /// Damping rate of each node column's absorbing layer (empty: no sponge).
    pub sponge: Vec<f64>,
    /// Whether the next step takes the cell measurements (elastic and surface energy, min J,
    /// the non-finite and inverted-cell checks); without them those [`StepStats`] fields stay
    /// empty. The stiffening, kinetic energy, dissipation and drag are always measured.
    pub measure: bool,
    /// Whether the main pass skips the φ work of quiet blocks (`Quiet`); the results are the
    /// same bits either way (a test holds it), so this exists for that test and for profiling.
    pub skip_quiet: bool,
}

impl<M: Material> Stepper<M> {
    pub fn new(mat: M, p: StepParams, grid: Grid) -> Self {
        let nchunks = grid.nx.div_ceil(CHUNK);
        let ny = grid.ny;
        let scratch = (0..nchunks)
            .map(|_| Scratch {
                left: Corners::new(ny),
                right: Corners::new(ny),
                v2l: vec![0.0; ny + PAD],
                v2r: vec![0.0; ny + PAD],
                stats: StepStats::empty(),
                col_energy: vec![[0.0; 3]; CHUNK],
                raw: Vec::with_capacity(CHUNK),
                sub: (0.0, 0),
                quiet: Quiet::new(),
            })
            .collect();
        let col = |i: usize| {
            let mut v: Vec<f64> = (0..ny).map(|j| grid.area(i, j)).collect();
            v.resize(ny + PAD, 1.0);
            v
        };
        let mut edge_y = vec![0.0; ny + PAD];
        edge_y[0] = 1.0;
        edge_y[ny - 1] = 1.0;
        Stepper {
            mat,
            p,
            grid,
            isa: Isa::detect(),
            areas: (col(1), col(0), edge_y),
            next: Fields::zeros(grid.nodes()),
            // Zeroed pages that no band ever touches are never faulted in.
            dstore: vec![0.0; nchunks * CHUNK * 4 * (ny + PAD)],
            active: vec![(0, 0); grid.nx],
            raw: Vec::new(),
            raw_key: None,
            scratch,
            sponge: Vec::new(),
            measure: true,
            skip_quiet: true,
        }
    }

    /// The instruction set the loop runs with.
    pub fn isa(&self) -> Isa {
        self.isa
    }

    /// (quiet, all) node blocks of the last main pass, over the columns each chunk owns.
    pub fn quiet_blocks(&self) -> (usize, usize) {
        let nb = self.grid.ny.div_ceil(LANES);
        let (mut quiet, mut all) = (0, 0);
        for (kc, sc) in self.scratch.iter().enumerate() {
            let q = &sc.quiet;
            let i0 = kc * CHUNK;
            for i in i0..(i0 + CHUNK).min(self.grid.nx) {
                all += nb;
                if q.on {
                    quiet += (0..nb).filter(|&b| q.node(i, b)).count();
                }
            }
        }
        (quiet, all)
    }

    /// The energy the treadmill drops with the left column, from the last step: the elastic and
    /// surface energy of cell column 0, the kinetic energy of node column 0, and half of node
    /// column 1's (the half of its mass that sat in the dropped cells).
    pub fn left_column_energy(&self) -> f64 {
        let [e0, e1] = [self.scratch[0].col_energy[0], self.scratch[0].col_energy[1]];
        e0[0] + e0[1] + e0[2] + 0.5 * e1[2]
    }

    pub(super) fn consts(&self) -> Consts {
        let p1 = self.p.element == Element::P1Alternating;
        let n0 = if p1 {
            0.0
        } else {
            0.5 * (1.0 - 1.0 / 3.0f64.sqrt())
        };
        let w = 0.25 * self.grid.h * self.grid.h;
        let mut k = Consts {
            rows: self.grid.rows(),
            graded: self.grid.graded(),
            n0,
            n1: 1.0 - n0,
            ih: 1.0 / self.grid.h,
            w,
            p: self.p,
            p1,
            wq: [[V::splat(w); 4]; 2],
            on: [[Mask::splat(true); 4]; 2],
            m_intact: [[V::ZERO; 4]; 2],
        };
        if p1 {
            // Cell row r + l of a block that starts at a row of parity `par`: / (triangles at
            // corners 1 and 2) when even, \ (0 and 3) when odd.
            for par in 0..2 {
                for q in 0..4 {
                    let mut on = [0u64; LANES];
                    let mut wl = [0.0; LANES];
                    for l in 0..LANES {
                        let slash = (par + l) % 2 == 0;
                        if slash == (q == 1 || q == 2) {
                            on[l] = u64::MAX;
                            wl[l] = 2.0 * w;
                        }
                    }
                    k.on[par][q] = Mask::from_bits(on);
                    k.wq[par][q] = V::from_array(wl);
                }
            }
        }
        // The general path's mass for g = 1, so the intact fast path gives the same bits.
        for par in 0..2 {
            let wg = k.wq[par].map(|x| x * 1.0);
            k.m_intact[par] = if p1 {
                scatter::<true>(&k, &wg)
            } else {
                scatter::<false>(&k, &wg)
            };
        }
        k
    }

    /// The band of cell rows per cell column whose D_q the main pass stores: around the damaged
    /// rows of the state the step starts from (as the last step left them), wide enough for the
    /// active set of this step; the rest is filled in afterwards if needed.
    pub(super) fn drive_band(&mut self, s: &State) -> Vec<(usize, usize)> {
        let nx = self.grid.nx;
        let ncell = self.grid.ny - 1;
        let raw: Vec<(usize, usize)> = match self.raw_key {
            Some((step, shift)) if step == s.step && shift <= s.shift => {
                let k = (s.shift - shift) as usize;
                (0..nx)
                    .map(|i| self.raw.get(i + k).copied().unwrap_or((0, 0)))
                    .collect()
            }
            _ => vec![(0, 0); nx],
        };
        (0..nx)
            .map(|c| {
                let (mut lo, mut hi) = (usize::MAX, 0);
                for i in c.saturating_sub(2)..(c + 4).min(nx) {
                    let (l, h) = raw[i];
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
                if lo < hi {
                    (lo.saturating_sub(4), (hi + 3).min(ncell))
                } else {
                    (0, 0)
                }
            })
            .collect()
    }

    /// Advances the state by one Δt. Returns the step's measurements; a failure is in
    /// `stats.failure` and leaves the state at the new (bad) values for diagnosis.
    pub fn step(&mut self, s: &mut State) -> StepStats {
        let grid = s.grid;
        assert_eq!(grid, self.grid, "the stepper was built for another grid");
        let ny = grid.ny;
        let cw = CHUNK * ny;
        let cs = 4 * (ny + PAD);
        let k = self.consts();
        let p = self.p;
        let mat = self.mat;
        let isa = self.isa;
        let substeps = p.n_sub > 1 && !p.freeze_phi;
        let dband = if substeps {
            self.drive_band(s)
        } else {
            Vec::new()
        };
        {
            let cur = &s.f;
            let nx = &mut self.next;
            let mut chunks: Vec<MainChunk<'_>> = nx
                .ux
                .chunks_mut(cw)
                .zip(nx.uy.chunks_mut(cw))
                .zip(nx.px.chunks_mut(cw))
                .zip(nx.py.chunks_mut(cw))
                .zip(nx.phi.chunks_mut(cw))
                .zip(nx.mass.chunks_mut(cw))
                .zip(self.scratch.iter_mut())
                .zip(self.dstore.chunks_mut(CHUNK * cs))
                .map(|(((((((a, b), c), d), e), f), sc), dst)| MainChunk {
                    out: [a, b, c, d, e, f],
                    sc,
                    dst,
                })
                .collect();
            let pass = MainPass {
                mat: &mat,
                k: &k,
                cur,
                grid,
                dband: &dband,
                areas: &self.areas,
                sponge: &self.sponge,
                measure: self.measure,
                skip_quiet: self.skip_quiet,
            };
            chunks
                .par_iter_mut()
                .enumerate()
                .for_each(|(kc, ch)| dispatch!(isa, main_chunk::<M>(&pass, kc, ch)));
        }
        std::mem::swap(&mut s.f, &mut self.next);
        if p.mass_mix > 0.0 {
            mix_towards_consistent_mass(grid, &mut s.f, p.mass_mix, p.dt, p.grips);
        }
        let mut stats = StepStats::empty();
        for sc in &self.scratch {
            stats.merge(&sc.stats);
        }
        // The elastic and surface sums come from the columns each chunk owns.
        stats.elastic = 0.0;
        stats.surface = 0.0;
        for sc in &self.scratch {
            for e in &sc.col_energy {
                stats.elastic += e[0];
                stats.surface += e[1];
            }
        }
        self.raw.clear();
        for sc in &self.scratch {
            self.raw.extend_from_slice(&sc.raw);
        }
        if substeps {
            self.find_active(grid);
            let cell_rows = self.cell_rows(grid);
            count_section!(Fill);
            // D_q for active cells outside the stored band, from the old fields (now in `next`).
            {
                let old = &self.next;
                let (dband, cell_rows) = (&dband, &cell_rows);
                self.dstore
                    .par_chunks_mut(CHUNK * cs)
                    .enumerate()
                    .for_each(|(kc, dst)| {
                        dispatch!(
                            isa,
                            fill_chunk::<M>(&mat, &k, old, grid, kc, dst, dband, cell_rows)
                        )
                    });
            }
            sync_halo(grid, &cell_rows, &self.active, &s.f.phi, &mut self.next.phi);
            count_section!(Sub);
            for sub in 1..p.n_sub {
                let stage = p.phi_stage(sub + 1);
                let (src, dst) = if sub % 2 == 1 {
                    (&s.f.phi, &mut self.next.phi)
                } else {
                    (&self.next.phi, &mut s.f.phi)
                };
                let (dstore, active, cell_rows, areas) =
                    (&self.dstore, &self.active, &cell_rows, &self.areas);
                dst.par_chunks_mut(cw)
                    .zip(self.scratch.par_iter_mut())
                    .enumerate()
                    .for_each(|(kc, (ophi, sc))| {
                        dispatch!(
                            isa,
                            sub_chunk::<M>(
                                &k, grid, kc, src, ophi, sc, dstore, active, cell_rows, areas,
                                stage
                            )
                        )
                    });
                for sc in &self.scratch {
                    stats.dissipated += sc.sub.0;
                    stats.healed += sc.sub.1;
                }
            }
            count_section!(Rest);
            self.raw.clear();
            for sc in &self.scratch {
                self.raw.extend_from_slice(&sc.raw);
            }
            if (p.n_sub - 1) % 2 == 1 {
                // The last sub-step wrote the other buffer: bring its active rows home.
                for (i, &(lo, hi)) in self.active.iter().enumerate() {
                    if lo < hi && i + 1 < grid.nx {
                        let r = i * ny + lo..i * ny + hi;
                        s.f.phi[r.clone()].copy_from_slice(&self.next.phi[r]);
                    }
                }
            }
        }
        s.t += p.dt;
        s.step += 1;
        self.raw_key = Some((s.step, s.shift));
        self.p.dt_prev = p.dt;
        stats
    }

    /// The rows of each node column where φ can change in a sub-step: nodes with φ below
    /// `phi_active` = 1 − `phi_tail` (found by the main pass), dilated by one column and two rows.
    /// Elsewhere φ is 1 to within phi_tail and g to within 6·phi_tail², and φ takes only the
    /// main pass's update; the band grows by a column per step, faster than any tip moves
    /// (v Δt < h).
    pub(super) fn find_active(&mut self, grid: Grid) {
        let ny = grid.ny;
        let raw = &self.raw;
        self.active.clear();
        for i in 0..grid.nx {
            let (mut lo, mut hi) = (ny, 0);
            for k in [i.wrapping_sub(1), i, i + 1] {
                if let Some(&(l, h)) = raw.get(k) {
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
            }
            self.active.push(if lo < hi {
                (lo.saturating_sub(2), (hi + 2).min(ny))
            } else {
                (0, 0)
            });
        }
    }

    /// Cell rows of each cell column c that node columns c and c+1 need in a sub-step.
    pub(super) fn cell_rows(&self, grid: Grid) -> Vec<(usize, usize)> {
        let active = &self.active;
        let ncell = grid.ny - 1;
        (0..grid.nx)
            .map(|c| {
                if c + 1 >= grid.nx {
                    return (0, 0);
                }
                let (a, b) = (active[c], active[c + 1]);
                let (mut lo, mut hi) = (usize::MAX, 0);
                for (l, h) in [a, b] {
                    if l < h {
                        lo = lo.min(l);
                        hi = hi.max(h);
                    }
                }
                if lo < hi {
                    (lo.saturating_sub(1), hi.min(ncell))
                } else {
                    (0, 0)
                }
            })
            .collect()
    }
}

/// The `mass_mix` experiment: corrects u ← u + Δt α (p/m − S(p)/S(m)) on free components, with S
/// the consistent Q1 mass stencil [1 4 1]⊗[1 4 1]/36 (so that the u update used
/// (1 + α)p/m − α S(p)/S(m)). Serial: an experiment, not tuned.
pub(super) fn mix_towards_consistent_mass(
    grid: Grid,
    f: &mut Fields,
    alpha: f64,
    dt: f64,
    grips: Grips,
) {
    let (nx, ny) = (grid.nx, grid.ny);
    let w1 = [1.0, 4.0, 1.0];
    // The stencil reads p and m only, so u can take its correction in place.
    for i in 0..nx.saturating_sub(1) {
        for j in 0..ny {
            let (mut spx, mut spy, mut sm) = (0.0, 0.0, 0.0);
            for ii in i.saturating_sub(1)..=(i + 1).min(nx - 1) {
                for jj in j.saturating_sub(1)..=(j + 1).min(ny - 1) {
                    let b = grid.idx(ii, jj);
                    let w = w1[ii + 1 - i] * w1[jj + 1 - j];
                    spx += w * f.px[b];
                    spy += w * f.py[b];
                    sm += w * f.mass[b];
                }
            }
            let a = grid.idx(i, j);
            let m = f.mass[a];
            let interior = j > 0 && j + 1 < ny;
            if interior || grips == Grips::Sliding {
                f.ux[a] += dt * alpha * (f.px[a] / m - spx / sm);
            }
            if interior {
                f.uy[a] += dt * alpha * (f.py[a] / m - spy / sm);
            }
        }
    }
}

/// Copies into the spare φ buffer `dst` the rows the sub-steps read but do not write (the cells'
/// rows beyond each column's `active` rows), so that the two buffers agree there and the
/// sub-steps can alternate between them. The active rows keep the step's starting φ, which an
/// RKL stage reads as its Y₀.
pub(super) fn sync_halo(
    grid: Grid,
    cell_rows: &[(usize, usize)],
    active: &[(usize, usize)],
    src: &[f64],
    dst: &mut [f64],
) {
    let ny = grid.ny;
    dst.par_chunks_mut(ny).enumerate().for_each(|(i, col)| {
        let (mut lo, mut hi) = (usize::MAX, 0);
        for c in [i.wrapping_sub(1), i] {
            if let Some(&(l, h)) = cell_rows.get(c) {
                if l < h {
                    lo = lo.min(l);
                    hi = hi.max(h + 1);
                }
            }
        }
        if lo < hi {
            // The rows sub_chunk writes: column i's active rows, where a cell column right of it exists.
            let (alo, ahi) = match active.get(i) {
                Some(&(a, b)) if a < b && i + 1 < grid.nx => {
                    let alo = a.clamp(lo, hi);
                    (alo, b.clamp(alo, hi))
                }
                _ => (hi, hi),
            };
            let base = i * ny;
            col[lo..alo].copy_from_slice(&src[base + lo..base + alo]);
            col[ahi..hi].copy_from_slice(&src[base + ahi..base + hi]);
        }
    });
}
