//! The quiet map: which blocks of rows can skip the main pass's φ work without changing a bit.

use crate::lanes::{LANES, V};
use crate::numerics::grid::Grid;

/// Which blocks of [`LANES`] rows can skip the φ work of the main pass without changing a bit.
/// A node block is quiet when φ is exactly 1 within one block and one column of it: every cell
/// it touches is intact, so its φ residual is exactly zero and its φ stays 1. A cell block is
/// quiet when every node block that reads it is quiet, so nobody reads its residual or implicit
/// weight. Built per chunk from the φ the step starts from (one compare per node), as bit sets
/// of blocks per column.
pub(super) struct Quiet {
    /// Per column `c0 + k` (at k·nw), bit b: φ = 1 at every node of block b (and of its two
    /// neighbour blocks, after the erosion). Columns and blocks off the grid count as 1.
    pub(super) ones: Vec<u64>,
    /// Quiet node blocks of column `c0 + 1 + k`.
    pub(super) node: Vec<u64>,
    pub(super) c0: isize,
    pub(super) nw: usize,
    pub(super) on: bool,
}

impl Quiet {
    pub(super) fn new() -> Self {
        Quiet {
            ones: Vec::new(),
            node: Vec::new(),
            c0: 0,
            nw: 0,
            on: false,
        }
    }

    /// Flags for the node columns i0..i1 of a chunk and the cell columns i0 − 1..i1 it computes.
    /// Inlined, so that it runs on the main pass's instruction set.
    #[inline(always)]
    pub(super) fn fill(&mut self, phi: &[f64], grid: Grid, i0: usize, i1: usize, on: bool) {
        self.on = on;
        if !on {
            return;
        }
        let ny = grid.ny;
        let nw = ny.div_ceil(LANES).div_ceil(64);
        let (c0, width) = (i0 as isize - 2, i1 - i0 + 4);
        self.c0 = c0;
        self.nw = nw;
        self.ones.clear();
        self.ones.resize(width * nw, !0);
        for k in 0..width {
            let c = c0 + k as isize;
            if c < 0 || c as usize >= grid.nx {
                continue;
            }
            let col = &phi[c as usize * ny..(c as usize + 1) * ny];
            let words = &mut self.ones[k * nw..(k + 1) * nw];
            for (b, rows) in col.chunks(LANES).enumerate() {
                let ones = if rows.len() == LANES {
                    V::load(rows, 0).eq(V::splat(1.0)).all()
                } else {
                    rows.iter().all(|&x| x == 1.0)
                };
                if !ones {
                    words[b / 64] &= !(1u64 << (b % 64));
                }
            }
            // Erode along the column: block b needs blocks b − 1 and b + 1 too.
            let mut carry = 1u64;
            for w in 0..nw {
                let x = words[w];
                let next = if w + 1 < nw { words[w + 1] & 1 } else { 1 };
                words[w] = x & ((x << 1) | carry) & ((x >> 1) | (next << 63));
                carry = x >> 63;
            }
        }
        self.node.clear();
        for k in 0..width - 2 {
            for w in 0..nw {
                let o = |kk: usize| self.ones[kk * nw + w];
                self.node.push(o(k) & o(k + 1) & o(k + 2));
            }
        }
    }

    /// Node block b of node column i (i0 − 1 ≤ i ≤ i1).
    #[inline(always)]
    pub(super) fn node(&self, i: usize, b: usize) -> bool {
        self.on
            && (self.node[(i as isize - self.c0 - 1) as usize * self.nw + b / 64] >> (b % 64)) & 1
                == 1
    }

    /// Cell block b of cell column c: read by node blocks b and b + 1 of node columns c and c + 1
    /// (a block past the top has no nodes and counts as quiet).
    #[inline(always)]
    pub(super) fn cell(&self, c: usize, b: usize) -> bool {
        let top = |i: usize| b + 1 >= self.nw * 64 || self.node(i, b + 1);
        self.node(c, b) && self.node(c + 1, b) && top(c) && top(c + 1)
    }

    /// [`Quiet::cell`] of cell blocks 64w..64w + 64 of cell column c, one per bit: the same rule
    /// on words, for scans. (The cell kernel keeps [`Quiet::cell`]: `cell` through this word ran
    /// slower in paired runs. The v2_rows test pins the two to each other.)
    pub(super) fn cell_word(&self, c: usize, w: usize) -> u64 {
        if !self.on {
            return 0;
        }
        let at = |i: usize, w: usize| self.node[(i as isize - self.c0 - 1) as usize * self.nw + w];
        let both = |w: usize| at(c, w) & at(c + 1, w);
        let x = both(w);
        // Block b also needs node block b + 1: bit 0 of the next word, or quiet past the top.
        let next = if w + 1 < self.nw { both(w + 1) & 1 } else { 1 };
        x & ((x >> 1) | (next << 63))
    }
}
