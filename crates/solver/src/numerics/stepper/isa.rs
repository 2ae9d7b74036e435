//! The ISA dispatch: the main pass compiled once per instruction set under `target_feature`,
//! chosen at run time by [`Isa::detect`].

use super::cell::{cell_column, CellAcc, CellCol, ColumnJob};
use super::element::{speed2_column, union, v2_rows, Consts};
use super::node::{fastest_node, node_column};
use super::ops::{probe, Probe};
use super::params::StepStats;
use super::phi::{fill_chunk, sub_chunk};
use super::scratch::Scratch;
use super::{CHUNK, PAD};
use crate::lanes::{count_section, V};
use crate::model::material::Material;
use crate::numerics::grid::Grid;
use crate::numerics::state::Fields;

/// [`cell_column`] compiled for one instruction set and kept out of line: the main pass calls it
/// once per column of ny − 1 cells instead of carrying its own copies of the kernel (with them
/// inlined, LLVM's time on the crate grew faster than the code). Each ISA's module implements
/// it under its `target_feature` list ([`isa_module`]); [`Plain`] is the baseline's.
pub(super) trait Columns {
    /// # Safety
    /// The CPU has the implementation's instruction set.
    unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>);
}

/// The baseline's [`Columns`] where there are no ISA modules (not x86_64).
#[cfg(not(target_arch = "x86_64"))]
pub(super) struct Plain;

#[cfg(not(target_arch = "x86_64"))]
impl Columns for Plain {
    #[inline(never)]
    unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
        cell_column::<M, MEASURE>(job)
    }
}

/// Which vector instructions the loop is compiled for (chosen once, at run time).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Baseline,
}

impl Isa {
    /// The best the CPU has; `PFRAC_ISA=avx512|avx2|baseline` forces one (for benchmarks). On
    /// x86_64 the baseline is AVX (without AVX2 or FMA): the lanes are AVX registers, so a CPU
    /// without AVX (some Pentium, Celeron and Atom parts) is refused here, before any lane is used.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        assert!(
            is_x86_feature_detected!("avx"),
            "pfrac's stepping loop needs a CPU with AVX on x86_64"
        );
        let best = Isa::best();
        match std::env::var("PFRAC_ISA").as_deref() {
            Ok("baseline") => Isa::Baseline,
            Ok("avx2") if best != Isa::Baseline => Isa::Avx2,
            _ => best,
        }
    }
    pub(super) fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Isa::Avx512;
            }
            if is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }
}

/// Calls `$f::<M>($args)` compiled for the chosen instruction set. Results are the same bits
/// on every path: nothing is fused or reordered.
macro_rules! dispatch {
    ($isa:expr, $f:ident :: <$m:ty> ($($a:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: `$isa` comes from `Isa::detect`, which returns only an instruction set the
            // CPU has (PFRAC_ISA cannot force one above the best detected).
            match $isa {
                Isa::Avx512 => unsafe { isa_avx512::$f::<$m>($($a),*) },
                Isa::Avx2 => unsafe { isa_avx2::$f::<$m>($($a),*) },
                Isa::Baseline => unsafe { isa_avx::$f::<$m>($($a),*) },
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $isa;
            $f::<$m>($($a),*)
        }
    }};
    ($isa:expr, $f:ident ($($a:expr),* $(,)?)) => {{
        #[cfg(target_arch = "x86_64")]
        {
            // SAFETY: as above.
            match $isa {
                Isa::Avx512 => unsafe { isa_avx512::$f($($a),*) },
                Isa::Avx2 => unsafe { isa_avx2::$f($($a),*) },
                Isa::Baseline => unsafe { isa_avx::$f($($a),*) },
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = $isa;
            $f($($a),*)
        }
    }};
}
pub(super) use dispatch;

/// Everything a chunk of node columns writes in the main pass.
pub(super) struct MainChunk<'a> {
    pub(super) out: [&'a mut [f64]; 6],
    pub(super) sc: &'a mut Scratch,
    pub(super) dst: &'a mut [f64],
}

/// The main pass over chunk k: cells, gathers, node updates.
#[inline(always)]
pub(super) fn main_chunk_with<M: Material, C: Columns>(
    pass: &MainPass<'_, M>,
    kc: usize,
    ch: &mut MainChunk<'_>,
) {
    let MainPass {
        mat,
        k,
        cur,
        grid,
        dband,
        areas,
        sponge,
        measure,
        skip_quiet,
    } = *pass;
    count_section!(Cells);
    let p = &k.p;
    let ny = grid.ny;
    let i0 = kc * CHUNK;
    let i1 = (i0 + CHUNK).min(grid.nx);
    let dstride = ny + PAD;
    let need_v2 = p.kinetic_term && !p.freeze_phi;
    let sc = &mut *ch.sc;
    sc.col_energy.fill([0.0; 3]);
    sc.raw.clear();
    sc.quiet
        .fill(&cur.phi, grid, i0, i1, !p.freeze_phi && skip_quiet);
    let mut st = StepStats::empty();
    let substeps = p.n_sub > 1 && !p.freeze_phi;
    let ncell = ny - 1;
    // The rows of |v|² that cell column c reads (the main pass's columns i0 − 1..i1 − 1).
    let rows = |c: usize| {
        if need_v2 && c + 1 < grid.nx && c + 1 >= i0 && c < i1 {
            let band = if substeps && c >= i0 {
                dband[c]
            } else {
                (0, 0)
            };
            v2_rows(&sc.quiet, c, ncell, band)
        } else {
            (0, 0)
        }
    };
    let rows_prev = if i0 > 0 { rows(i0 - 1) } else { (0, 0) };
    let mut rows_cur = rows(i0);
    if need_v2 {
        speed2_column(cur, ny, i0, &mut sc.v2r, union(rows_prev, rows_cur));
    }
    if i0 > 0 {
        if need_v2 {
            speed2_column(cur, ny, i0 - 1, &mut sc.v2l, rows_prev);
        }
        // The chunk to the left owns this column's measurements.
        let mut halo_stiffening = V::ZERO;
        let job = ColumnJob {
            cols: CellCol {
                mat,
                k,
                f: cur,
                ny,
                c: i0 - 1,
                v2l: &sc.v2l,
                v2r: &sc.v2r,
                quiet: &sc.quiet,
            },
            out: &mut sc.left,
            dst: None,
            stiffest: &mut halo_stiffening,
            meas: None,
        };
        // SAFETY: `C` is the instruction set this pass was dispatched for.
        unsafe { C::cell_column::<M, false>(job) };
    } else {
        sc.left.clear();
    }
    // The chunk's largest |v|² and the first column that has it.
    let mut fastest = (0.0, i0);
    for i in i0..i1 {
        if i + 1 < grid.nx {
            // v2r holds column i; make it v2l and compute column i + 1.
            std::mem::swap(&mut sc.v2l, &mut sc.v2r);
            let rows_next = rows(i + 1);
            if need_v2 {
                speed2_column(cur, ny, i + 1, &mut sc.v2r, union(rows_cur, rows_next));
            }
            rows_cur = rows_next;
            let d = if substeps {
                let o = (i - i0) * 4 * dstride;
                Some((&mut ch.dst[o..o + 4 * dstride], dband[i]))
            } else {
                None
            };
            let mut stiffest = V::ZERO;
            let mut acc = CellAcc::new();
            let job = ColumnJob {
                cols: CellCol {
                    mat,
                    k,
                    f: cur,
                    ny,
                    c: i,
                    v2l: &sc.v2l,
                    v2r: &sc.v2r,
                    quiet: &sc.quiet,
                },
                out: &mut sc.right,
                dst: d,
                stiffest: &mut stiffest,
                meas: measure.then_some((&mut acc, &mut st)),
            };
            // SAFETY: as for the halo column.
            unsafe {
                if measure {
                    C::cell_column::<M, true>(job)
                } else {
                    C::cell_column::<M, false>(job)
                }
            };
            if measure {
                let mut e = [0.0; 2];
                acc.finish(i, &mut st, &mut e);
                sc.col_energy[i - i0] = [e[0], e[1], 0.0];
            }
            st.stiffening = st.stiffening.max(stiffest.hmax());
        } else {
            sc.right.clear();
        }
        let area = if i == 0 || i + 1 == grid.nx {
            &areas.1
        } else {
            &areas.0
        };
        count_section!(Nodes);
        let [a, b, c, d, f, g] = &mut ch.out;
        let (ke_col, raw, vmax2) = node_column(
            k,
            cur,
            grid,
            i,
            &sc.left,
            &sc.right,
            area,
            &areas.2,
            [a, b, c, d, f, g],
            (i - i0) * ny,
            sponge.get(i).copied().unwrap_or(0.0),
            &sc.quiet,
            &mut st,
        );
        if vmax2 > fastest.0 {
            fastest = (vmax2, i);
        }
        sc.raw.push(raw);
        sc.col_energy[i - i0][2] = ke_col;
        std::mem::swap(&mut sc.left, &mut sc.right);
        count_section!(Cells);
    }
    count_section!(Rest);
    if fastest.0 > 0.0 {
        let (best, i) = fastest;
        let area = if i == 0 || i + 1 == grid.nx {
            &areas.1
        } else {
            &areas.0
        };
        fastest_node(cur, ny, i, (i - i0) * ny, &ch.out, area, best, &mut st);
    }
    sc.stats = st;
}

/// What every chunk of the main pass reads: the law, the constants, the fields the step starts
/// from, the stored-D_q band, the node areas, the sponge and the step's switches.
#[derive(Clone, Copy)]
pub(super) struct MainPass<'a, M> {
    pub(super) mat: &'a M,
    pub(super) k: &'a Consts,
    pub(super) cur: &'a Fields,
    pub(super) grid: Grid,
    pub(super) dband: &'a [(usize, usize)],
    pub(super) areas: &'a (Vec<f64>, Vec<f64>, Vec<f64>),
    pub(super) sponge: &'a [f64],
    pub(super) measure: bool,
    pub(super) skip_quiet: bool,
}

/// [`main_chunk_with`] on the baseline instruction set (not x86_64).
#[cfg(not(target_arch = "x86_64"))]
pub(super) fn main_chunk<M: Material>(pass: &MainPass<'_, M>, kc: usize, ch: &mut MainChunk<'_>) {
    main_chunk_with::<M, Plain>(pass, kc, ch)
}

/// The same entry points (the main pass, the sub-steps, the D_q fill, the throughput probe),
/// and the [`Columns`] they call, compiled for one instruction set:
/// `$features` is the `target_feature` list, so each ISA gets its own machine code of the one
/// generic body.
macro_rules! isa_module {
    ($name:ident, $features:literal) => {
        #[cfg(target_arch = "x86_64")]
        pub(super) mod $name {
            use super::*;
            #[target_feature(enable = $features)]
            pub unsafe fn main_chunk<M: Material>(
                pass: &MainPass<'_, M>,
                kc: usize,
                ch: &mut MainChunk<'_>,
            ) {
                super::main_chunk_with::<M, Cols>(pass, kc, ch)
            }
            /// This instruction set's [`Columns`].
            pub struct Cols;
            impl Columns for Cols {
                #[target_feature(enable = $features)]
                #[inline(never)]
                unsafe fn cell_column<M: Material, const MEASURE: bool>(job: ColumnJob<'_, M>) {
                    super::cell_column::<M, MEASURE>(job)
                }
            }
            #[target_feature(enable = $features)]
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn sub_chunk<M: Material>(
                k: &Consts,
                grid: Grid,
                kc: usize,
                phi: &[f64],
                ophi: &mut [f64],
                sc: &mut Scratch,
                dstore: &[f64],
                active: &[(usize, usize)],
                cell_rows: &[(usize, usize)],
                areas: &(Vec<f64>, Vec<f64>, Vec<f64>),
                stage: (f64, f64),
            ) {
                super::sub_chunk::<M>(
                    k, grid, kc, phi, ophi, sc, dstore, active, cell_rows, areas, stage,
                )
            }
            #[target_feature(enable = $features)]
            pub unsafe fn probe(kind: Probe, n: u64) -> f64 {
                super::probe(kind, n)
            }
            #[target_feature(enable = $features)]
            #[allow(clippy::too_many_arguments)]
            pub unsafe fn fill_chunk<M: Material>(
                mat: &M,
                k: &Consts,
                old: &Fields,
                grid: Grid,
                kc: usize,
                dst: &mut [f64],
                dband: &[(usize, usize)],
                cell_rows: &[(usize, usize)],
            ) {
                super::fill_chunk::<M>(mat, k, old, grid, kc, dst, dband, cell_rows)
            }
        }
    };
}

isa_module!(isa_avx512, "avx512f,avx512dq,avx512vl,avx2,fma");
isa_module!(isa_avx2, "avx2,fma");
// The x86_64 baseline: the lanes are AVX registers ([`crate::lanes`]), so it needs AVX.
isa_module!(isa_avx, "avx");
