//! Lane-operation counters for `--cfg pfrac_count_lanes` (docs/performance/scripts/count.sh):
//! every operation of the portable lanes adds one to its kind in the current section, so a test
//! can count what a step asks of the hardware, kind by kind and pass by pass. Each counted
//! operation is one AVX instruction of the x86_64 lanes; splats of constants are not counted
//! (they are hoisted out of the loops). Global atomics: the test steps on a one-thread pool.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering::Relaxed};

/// What an operation costs the core: add and subtract, multiply, divide, square root, the rest
/// (min, max, compares, selects, mask logic, negation), loads and stores.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Add,
    Mul,
    Div,
    Sqrt,
    Other,
    Load,
    Store,
}

pub const KINDS: usize = 7;

/// The step's passes the counts are split by: the cell kernel, the node pass (with the first φ
/// update), the D_q filled in for the sub-steps, the φ sub-steps, and everything else.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    Cells,
    Nodes,
    Fill,
    Sub,
    Rest,
}

pub const SECTIONS: usize = 5;

#[allow(clippy::declare_interior_mutable_const)]
const ZERO: AtomicU64 = AtomicU64::new(0);
static COUNTS: [AtomicU64; SECTIONS * KINDS] = [ZERO; SECTIONS * KINDS];
static SECTION: AtomicUsize = AtomicUsize::new(Section::Rest as usize);

/// Counts one operation of kind `k`.
#[inline(always)]
pub fn tick(k: Kind) {
    COUNTS[SECTION.load(Relaxed) * KINDS + k as usize].fetch_add(1, Relaxed);
}

/// The section the next operations are counted in.
pub fn enter(s: Section) {
    SECTION.store(s as usize, Relaxed);
}

/// Every count back to zero, and the section to [`Section::Rest`].
pub fn reset() {
    for c in &COUNTS {
        c.store(0, Relaxed);
    }
    enter(Section::Rest);
}

/// The counts of section `s`, by [`Kind`].
pub fn read(s: Section) -> [u64; KINDS] {
    std::array::from_fn(|k| COUNTS[s as usize * KINDS + k].load(Relaxed))
}
