//! The stepper's tests: the kernels against scalar references, and whole runs against each
//! other.

use super::driver::Stepper;
use super::element::{v2_rows, Corners, RowGeom};
use super::expanded::{centre_of, expanded_forces, least_j, spread_of, EXPANSION_TAU};
use super::params::StepParams;
use super::phi::phi_cell_column;
use super::quiet::Quiet;
use super::{PAD, POS, RES};
use crate::lanes::{LANES, V};
use crate::model::discretisation::{Element, Grips, PhiScheme, Quadrature};
use crate::model::material::{Linear, Material};
use crate::model::phasefield::d2g;
use crate::numerics::grid::Grid;

/// The word-level [`v2_rows`] against a walk over the blocks with [`Quiet::cell`], on φ fields
/// with scattered and banded damage, columns of every length modulo the lanes and the words.
#[test]
fn v2_rows_agrees_with_the_block_walk() {
    let walk = |q: &Quiet, c: usize, ncell: usize, band: (usize, usize)| {
        let (mut lo, mut hi) = (usize::MAX, 0);
        for r in (0..ncell).step_by(LANES) {
            if !q.cell(c, r / LANES) || (r < band.1 && r + LANES > band.0) {
                lo = lo.min(r);
                hi = r + LANES + 1;
            }
        }
        if lo < hi {
            (lo, hi)
        } else {
            (0, 0)
        }
    };
    let mut seed = 7u64;
    let mut rnd = move |n: usize| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as usize % n
    };
    let mut checked = 0;
    for ny in [5, 9, 64, 254, 256, 257, 258, 259, 260, 512, 513, 1001] {
        let grid = Grid::new(12, ny, 0.25);
        for trial in 0..12 {
            let mut phi = vec![1.0; grid.nodes()];
            for _ in 0..trial * 3 {
                phi[rnd(grid.nodes())] = 0.5;
            }
            if trial % 3 == 1 {
                let (a, b) = (rnd(ny), rnd(ny));
                for i in 0..grid.nx {
                    for j in a.min(b)..a.max(b) {
                        phi[i * ny + j] = 0.0;
                    }
                }
            }
            for on in [true, false] {
                let mut q = Quiet::new();
                q.fill(&phi, grid, 4, 8, on);
                let ncell = ny - 1;
                for c in 3..8 {
                    for band in [
                        (0, 0),
                        (rnd(ny), ny),
                        (0, rnd(ny) + 1),
                        (rnd(ny), rnd(ny) + 2),
                    ] {
                        assert_eq!(
                            v2_rows(&q, c, ncell, band),
                            walk(&q, c, ncell, band),
                            "ny {ny}, trial {trial}, on {on}, c {c}, band {band:?}"
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    assert_eq!(checked, 12 * 12 * 2 * 5 * 4);
}

/// The semi-implicit increment Δφ_a = −Δt_φ χ R_a / (A_a + Δt_φ χ Σ_q w_q max(0, g″D_q) N_a).
fn phi_increment(res: f64, pos: f64, area: f64, dtp: f64, chi: f64) -> f64 {
    -dtp * chi * res / (area + dtp * chi * pos)
}

/// The Q1 shape gradients of a cell h × dy at (x, y) from its centre (corners as in
/// [`corner_loads`]).
fn shape_grads(h: f64, dy: f64, x: f64, y: f64) -> [[f64; 2]; 4] {
    let (xi, eta) = (0.5 + x / h, 0.5 + y / dy);
    [
        [-(1.0 - eta) / h, -(1.0 - xi) / dy],
        [(1.0 - eta) / h, -xi / dy],
        [-eta / h, (1.0 - xi) / dy],
        [eta / h, xi / dy],
    ]
}

fn h_at(u: &[[f64; 2]; 4], grad: &[[f64; 2]; 4]) -> crate::tensor::Mat2 {
    let d = |i: usize, j: usize| (0..4).map(|c| u[c][i] * grad[c][j]).sum::<f64>();
    crate::tensor::Mat2::new(d(0, 0), d(0, 1), d(1, 0), d(1, 1))
}

/// The 2×2 Gauss points of a cell h × dy, about its centre.
fn gauss_points(h: f64, dy: f64) -> [(f64, f64); 4] {
    let (a, b) = (h / (2.0 * 3f64.sqrt()), dy / (2.0 * 3f64.sqrt()));
    [(-a, -b), (a, -b), (-a, b), (a, b)]
}

/// J = det(I + H) at the Gauss points.
fn gauss_j(u: &[[f64; 2]; 4], h: f64, dy: f64) -> [f64; 4] {
    gauss_points(h, dy).map(|(x, y)| {
        let hq = h_at(u, &shape_grads(h, dy, x, y));
        (1.0 + hq.xx) * (1.0 + hq.yy) - hq.xy * hq.yx
    })
}

/// The corner forces of one NH cell h × dy (h = 0.25) with corner displacements `u` (corners
/// 0–3 as in [`corner_loads`]), from the four Gauss points with the scalar law (`expanded`
/// false) or by [`Quadrature::Expanded`]'s kernel on lanes, the square's expressions where
/// dy = h and the rectangle's otherwise; and whether the expansion held. The expanded call also
/// checks [`least_j`] against the points' J.
fn cell_forces(u: [[f64; 2]; 4], dy: f64, expanded: bool) -> ([[f64; 2]; 4], bool) {
    use crate::model::material::NeoHookean;
    let h = 0.25;
    if expanded {
        let st = Stepper::new(NeoHookean, params(0.01), Grid::new(9, 9, h));
        let k = st.consts();
        let geo = RowGeom {
            iy: V::splat(1.0 / dy),
            ry: V::splat(h / dy),
            w: V::splat(0.25 * h * dy),
        };
        let ux = u.map(|c| V::splat(c[0]));
        let uy = u.map(|c| V::splat(c[1]));
        let ((x, f), lj) = if dy == h {
            let centre = centre_of::<true>(&k, &geo, &ux, &uy);
            let a = spread_of::<true>(&k, &geo);
            let x = NeoHookean.expanded_lanes::<true>(&centre, a, EXPANSION_TAU);
            let f = expanded_forces::<true>(&k, &geo, &x.p, x.qx, x.qy);
            ((x, f), least_j::<true>(&centre, &a))
        } else {
            let centre = centre_of::<false>(&k, &geo, &ux, &uy);
            let a = spread_of::<false>(&k, &geo);
            let x = NeoHookean.expanded_lanes::<false>(&centre, a, EXPANSION_TAU);
            let f = expanded_forces::<false>(&k, &geo, &x.p, x.qx, x.qy);
            ((x, f), least_j::<false>(&centre, &a))
        };
        // The least J of the points, as the measuring steps take it, against the points'.
        let jq = gauss_j(&u, h, dy);
        let least = jq.iter().fold(f64::INFINITY, |m, &j| m.min(j));
        assert!(
            (lj.lane(0) - least).abs() < 1e-14,
            "least J {} against {least} ({jq:?})",
            lj.lane(0)
        );
        let [fx, fy] = f;
        return (
            std::array::from_fn(|a| [fx[a].lane(0), fy[a].lane(0)]),
            x.ok.all(),
        );
    }
    let mut f = [[0.0; 2]; 4];
    for (x, y) in gauss_points(h, dy) {
        let grad = shape_grads(h, dy, x, y);
        let pk = NeoHookean.stress(h_at(&u, &grad));
        for (c, g) in grad.iter().enumerate() {
            f[c][0] -= 0.25 * h * dy * (pk.xx * g[0] + pk.xy * g[1]);
            f[c][1] -= 0.25 * h * dy * (pk.yx * g[0] + pk.yy * g[1]);
        }
    }
    (f, true)
}

/// [`Quadrature::Expanded`] against the Gauss points on single NH cells, square and stretched
/// as graded rows stretch them (dy = h, 2h, 5h, and 0.8h): equal to rounding under a uniform
/// strain (the expansion's terms vanish), off by the dropped fourth-order energy terms
/// otherwise, so the force error grows as the cube of the bilinear mode, and refused where J
/// varies across the cell by more than √τ.
#[test]
fn expanded_quadrature_is_the_gauss_sum_to_fourth_order() {
    let h = 0.25;
    for dy in [h, 2.0 * h, 5.0 * h, 0.8 * h] {
        let corners = [(0.0, 0.0), (h, 0.0), (0.0, dy), (h, dy)];
        for (h0, mode) in [
            ([0.07, 0.16, 0.07, -0.26], [0.6, -0.8]),
            ([-0.11, 0.12, 0.07, 0.06], [-0.3, 0.9]),
            ([0.25, -0.05, 0.02, 0.18], [1.0, 0.2]),
        ] {
            // The bilinear mode's corner values ±hg·h (its curvature hg·h/(h·dy)).
            let u = |hg: f64| -> [[f64; 2]; 4] {
                std::array::from_fn(|c| {
                    let (x, y) = (corners[c].0 - 0.5 * h, corners[c].1 - 0.5 * dy);
                    let s = [1.0, -1.0, -1.0, 1.0][c] * hg * h;
                    [
                        h0[0] * x + h0[1] * y + s * mode[0],
                        h0[2] * x + h0[3] * y + s * mode[1],
                    ]
                })
            };
            let err = |hg: f64| {
                let (g, _) = cell_forces(u(hg), dy, false);
                let (e, ok) = cell_forces(u(hg), dy, true);
                let scale = g.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
                let d = (0..4)
                    .flat_map(|c| (0..2).map(move |i| (c, i)))
                    .fold(0.0f64, |m, (c, i)| m.max((g[c][i] - e[c][i]).abs()));
                (d / scale, ok)
            };
            let (e0, ok0) = err(0.0);
            assert!(ok0 && e0 < 1e-13, "dy {dy}, uniform strain {h0:?}: {e0:e}");
            let (e1, ok1) = err(2e-4);
            let (e2, ok2) = err(4e-4);
            assert!(
                ok1 && ok2,
                "dy {dy}, {h0:?}: the expansion holds at these modes"
            );
            assert!(e2 < 1e-8, "dy {dy}, {h0:?}: {e2:e}");
            let order = (e2 / e1).log2();
            assert!(
                (2.6..3.4).contains(&order),
                "dy {dy}, {h0:?}: error ∝ mode^{order} ({e1:e}, {e2:e})"
            );
            let (_, ok_far) = err(0.05);
            assert!(
                !ok_far,
                "dy {dy}, {h0:?}: a mode this strong is left to the Gauss points"
            );
        }
    }
}

/// Two identical NH runs (W/Γ0 3, a 24 × `ly` ξ² box, the Gauss points), to step side by side.
fn two_nh_runs(
    ly: f64,
) -> (
    crate::simulation::Simulation<crate::model::material::NeoHookean>,
    crate::simulation::Simulation<crate::model::material::NeoHookean>,
) {
    nh_runs(ly, &[], &[])
}

/// Two NH runs as [`two_nh_runs`], each with its own extra settings.
fn nh_runs(
    ly: f64,
    a: &[&str],
    b: &[&str],
) -> (
    crate::simulation::Simulation<crate::model::material::NeoHookean>,
    crate::simulation::Simulation<crate::model::material::NeoHookean>,
) {
    use crate::model::material::NeoHookean;
    use crate::simulation::Simulation;
    use crate::{Scene, Setup};
    let sets = [
        "w_over_gamma0=3.0",
        "lx=24.0",
        "t_end=1000.0",
        "quadrature=\"gauss\"",
    ]
    .map(String::from)
    .into_iter()
    .chain([format!("ly={ly}")])
    .collect::<Vec<_>>();
    let sim = |extra: &[&str]| {
        let sets: Vec<String> = sets
            .iter()
            .cloned()
            .chain(extra.iter().map(|s| s.to_string()))
            .collect();
        let scene = Scene::from_toml_with_sets("", &sets).unwrap();
        let setup = Setup::new(&scene).unwrap();
        Simulation::new(NeoHookean, scene, setup, Vec::new())
    };
    (sim(a), sim(b))
}

/// Runs the running crack of the sub-step band tests (t 30, the tip past x 40) with settings `a`
/// and `b`: the sub-step nodes of every step summed, each, and how far apart φ and u end.
fn sub_step_pair(a: &[&str], b: &[&str]) -> ((f64, f64), (f64, f64)) {
    let (mut a, mut b) = nh_runs(40.0, a, b);
    let (mut na, mut nb) = (0.0, 0.0);
    while a.state.t < 30.0 {
        a.step();
        b.step();
        na += a.stepper.census(&a.state).sub_nodes;
        nb += b.stepper.census(&b.state).sub_nodes;
    }
    let max_diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(u, v)| (u - v).abs())
            .fold(0.0, f64::max)
    };
    let (fa, fb) = (&a.state.f, &b.state.f);
    assert_eq!(a.state.shift, b.state.shift);
    assert!(a.state.shift > 0, "the crack ran into the treadmill");
    let dphi = max_diff(&fa.phi, &fb.phi);
    let du = max_diff(&fa.uy, &fb.uy).max(max_diff(&fa.ux, &fb.ux));
    ((na, nb), (dphi, du))
}

/// `phi_tail`: the sub-steps leave out the nodes within it of 1, and the run moves by no more
/// than the tail's size: 10⁻⁹ against 10⁻⁴.
#[test]
fn the_phi_tail_leaves_the_sub_steps_and_moves_the_run_by_its_size() {
    let ((na, nb), (dphi, du)) = sub_step_pair(&["phi_tail=1e-9"], &["phi_tail=1e-4"]);
    // Measured: 0.38 of the nodes, φ 1.6·10⁻⁵ apart, u 5·10⁻⁷.
    assert!(nb < 0.5 * na, "sub-step nodes {nb} against {na}");
    assert!(dphi > 0.0 && dphi < 1e-4, "φ differs by {dphi:e}");
    assert!(du < 1e-5, "u differs by {du:e}");
}

/// `phi_still`: the sub-steps leave out the nodes that the first φ update barely moved, and the
/// run moves by no more than their lag allows: 0 against 10⁻⁷.
#[test]
fn phi_still_leaves_resting_nodes_out_of_the_sub_steps() {
    let ((na, nb), (dphi, du)) = sub_step_pair(&[], &["phi_still=1e-7"]);
    // Measured: 0.78 of the nodes, φ 2.7·10⁻⁷ apart, u 10⁻⁹.
    assert!(nb < 0.85 * na, "sub-step nodes {nb} against {na}");
    assert!(dphi > 0.0 && dphi < 1e-5, "φ differs by {dphi:e}");
    assert!(du < 1e-7, "u differs by {du:e}");
}

/// The stepper takes [`Quadrature::Expanded`] in the quiet blocks, square and (on graded rows,
/// h 0.25 to 1 beyond ±6 ξ) stretched, and one step from the same state moves the momenta off
/// the Gauss step's by no more than the dropped terms, in the stretched rows as in the rest.
#[test]
fn expanded_quadrature_steps_the_quiet_blocks_as_the_gauss_points_do() {
    for graded in [false, true] {
        let rows: &[&str] = if graded {
            &["h_far=1.0", "fine_band=6.0", "grading=1.1"]
        } else {
            &[]
        };
        expanded_step_against_gauss(rows);
    }
}

/// [`expanded_quadrature_steps_the_quiet_blocks_as_the_gauss_points_do`] on one grid.
fn expanded_step_against_gauss(rows: &[&str]) {
    let (mut a, mut b) = nh_runs(40.0, rows, rows);
    while a.state.t < 10.0 {
        a.step();
        b.step();
    }
    b.stepper.p.quadrature = Quadrature::Expanded;
    a.step();
    b.step();
    let (q, n) = a.stepper.quiet_blocks();
    assert!(q > 0, "{rows:?}: some blocks are quiet: {q} of {n}");
    let grid = a.stepper.grid;
    // The node rows whose cells are all stretched (dy > h), or all rows on a uniform grid.
    let far = |j: usize| {
        !grid.graded()
            || (j > 0
                && j + 1 < grid.ny
                && grid.y(j) - grid.y(j - 1) > 1.01 * grid.h
                && grid.y(j + 1) - grid.y(j) > 1.01 * grid.h)
    };
    let big = a
        .state
        .f
        .px
        .iter()
        .chain(&a.state.f.py)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let diff = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .enumerate()
            .filter(|(k, _)| far(k % grid.ny))
            .fold(0.0f64, |m, (_, (u, v))| m.max((u - v).abs()))
    };
    let d = diff(&a.state.f.px, &b.state.f.px).max(diff(&a.state.f.py, &b.state.f.py));
    assert!(d > 0.0, "{rows:?}: the expanded path was taken");
    assert!(d < 1e-7 * big, "{rows:?}: {d:e} of {big:e}");
    assert_eq!(
        a.state.f.phi, b.state.f.phi,
        "{rows:?}: φ is untouched: quiet cells give it nothing"
    );
    // The measuring steps measure the expanded cells' energy and least J as the Gauss
    // points do (the states themselves now differ by the step above).
    let n = a.tips.len();
    while a.tips.len() < n + 2 {
        a.step();
        b.step();
    }
    let (ta, tb) = (a.tips.last().unwrap(), b.tips.last().unwrap());
    // (Δt follows the stiffening, which the expansion takes at F₀ in its own rounding.)
    assert!((ta.t - tb.t).abs() < 1e-9 * ta.t, "{rows:?}: {ta:?} {tb:?}");
    assert!(
        (ta.elastic - tb.elastic).abs() < 1e-9 * ta.elastic,
        "{rows:?}: {ta:?} {tb:?}"
    );
    assert!(
        (ta.min_j - tb.min_j).abs() < 1e-9,
        "{rows:?}: {ta:?} {tb:?}"
    );
    assert!(
        (ta.total - tb.total).abs() < 1e-9 * ta.total,
        "{rows:?}: {ta:?} {tb:?}"
    );
}

/// The step parameters of the small unit-test patches, Δt = s.
pub(crate) fn params(s: f64) -> StepParams {
    StepParams {
        e_c: 0.1,
        kappa: 0.2,
        chi: 1.0,
        dt: s,
        dt_prev: s,
        n_sub: 1,
        phi_scheme: PhiScheme::Euler,
        dt_phi_max: s,
        kinetic_term: true,
        irreversible_below: 0.0,
        freeze_phi: false,
        g_floor: 1e-4,
        phi_active: 1.0 - 1e-9,
        phi_still: 0.0,
        drag_gamma: 20.0,
        drag_g_thr: 0.05,
        mass_scaling: true,
        s_allow: 1.0,
        eps0: 0.0,
        damping: 0.0,
        mass_mix: 0.0,
        element: Element::Q1,
        grips: Grips::Sliding,
        quadrature: Quadrature::Gauss,
    }
}

/// One unclamped φ sub-step at the centre node of a uniform patch with φ = φ0 and a wide-open D;
/// `diag` replaces the row-sum weight by the diagonal Σ_q w g″D N_a² (4/9 of it here).
fn centre_update(phi0: f64, d: f64, s: f64, diag: bool) -> f64 {
    let grid = Grid::new(9, 9, 0.25);
    let st = Stepper::new(Linear, params(s), grid);
    let k = st.consts();
    let ny = grid.ny;
    let phi = vec![phi0; grid.nodes()];
    let ds = vec![d; 4 * (ny + PAD)];
    let mut lo = Corners::new(ny);
    let mut hi = Corners::new(ny);
    phi_cell_column(&k, &phi, ny, 3, (0, ny - 1), &ds, &mut lo);
    phi_cell_column(&k, &phi, ny, 4, (0, ny - 1), &ds, &mut hi);
    let j = 4;
    let sum =
        |q: usize| (lo.at(q, 1)[j + 1] + lo.at(q, 3)[j]) + (hi.at(q, 0)[j + 1] + hi.at(q, 2)[j]);
    let res = sum(RES);
    let mut pos = sum(POS);
    if diag {
        pos *= 4.0 / 9.0;
    }
    phi0 + phi_increment(res, pos, grid.area(4, 4), s, st.p.chi)
}

#[test]
fn skipping_the_quiet_blocks_changes_no_bit() {
    let (mut a, mut b) = two_nh_runs(80.0);
    b.stepper.skip_quiet = false;
    let (mut quiet, mut all) = (0, 0);
    while a.state.t < 40.0 {
        a.step();
        b.step();
        let (q, n) = a.stepper.quiet_blocks();
        assert!(q < n, "some blocks hold the crack");
        assert_eq!(b.stepper.quiet_blocks().0, 0);
        (quiet, all) = (quiet + q, all + n);
    }
    // Far from the crack line φ is exactly 1 (its tail is snapped to 1 below 1 − 10⁻¹²).
    assert!(
        4 * quiet > all,
        "the test must skip a good part: {quiet} of {all}"
    );
    let (fa, fb) = (&a.state.f, &b.state.f);
    for (x, y) in [
        (&fa.ux, &fb.ux),
        (&fa.uy, &fb.uy),
        (&fa.px, &fb.px),
        (&fa.py, &fb.py),
        (&fa.phi, &fb.phi),
        (&fa.mass, &fb.mass),
    ] {
        assert!(x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits()));
    }
    assert!(a.state.shift > 0, "the crack ran into the treadmill");
}

#[test]
fn row_sum_weight_keeps_the_wide_open_phi_update_stable() {
    // Linear growth factor of a smooth φ perturbation where Δt χ g″(φ) D = 40 (the mouth of
    // a wide-open crack), at φ = ⅓ where g‴ = 0: the row sum gives 1/(1 + 40), the diagonal
    // 1 − 40/(1 + 160/9) = −1.13, a period-2 blow-up (SPEC §9, item 1).
    let (phi0, d) = (1.0 / 3.0, 1.0);
    let s = 40.0 / d2g(phi0);
    let factor = |diag| {
        let e = 1e-7;
        (centre_update(phi0 + e, d, s, diag) - centre_update(phi0 - e, d, s, diag)) / (2.0 * e)
    };
    let (row, diag) = (factor(false), factor(true));
    assert!((row - 1.0 / 41.0).abs() < 0.01, "row-sum factor {row}");
    assert!(diag < -1.0, "diagonal factor {diag}");
}

/// The lane operations per block of each path of a plain NH step ([`super::ops::NH_OPS`]),
/// counted by the counting lanes (docs/performance/scripts/count.sh runs this with
/// `--cfg pfrac_count_lanes`): the second step of a 32 × 1025 node patch (one chunk, no halo),
/// intact (every block quiet) on square and on stretched rows (dy = 2h), intact with the quiet map
/// off, and damaged everywhere.
#[cfg(pfrac_count_lanes)]
#[test]
fn nh_op_counts_are_the_table() {
    use super::ops::{Ops, NH_OPS};
    use crate::lanes::count::{self, Section};
    use crate::model::material::NeoHookean;
    use crate::numerics::state::State;
    use crate::{Scene, Setup};
    let scene = Scene::default();
    let setup = Setup::new(&scene).unwrap();
    let p0 = crate::simulation::step_params(&scene, &setup);
    let uniform = Grid::new(32, 1025, scene.h);
    // Every cell row stretched, dy = 2h.
    let stretched = Grid::with_rows(
        32,
        scene.h,
        (0..1025).map(|j| 2.0 * scene.h * j as f64).collect(),
    );
    let cell_blocks = (31 * 1024 / LANES) as f64;
    let node_blocks = (32 * 1025usize.div_ceil(LANES)) as f64;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let per = |c: [u64; 7], n: f64| Ops::of(c.map(|x| x as f64 / n));
    // (cells, nodes, sub-step per node block) of the second step from φ = `phi` everywhere.
    let run_on = |grid: Grid, quad: Quadrature, phi: f64, skip_quiet: bool| {
        let mut p = p0;
        p.quadrature = quad;
        let mut st = Stepper::new(NeoHookean, p, grid);
        st.measure = false;
        st.skip_quiet = skip_quiet;
        let mut s = State::intact(grid, p.eps0);
        s.f.phi.fill(phi);
        pool.install(|| {
            st.step(&mut s);
            count::reset();
            st.step(&mut s);
        });
        let blocks: f64 = st
            .active
            .iter()
            .map(|&(lo, hi)| hi.saturating_sub(lo).div_ceil(LANES) as f64)
            .sum();
        let subs = (st.p.n_sub - 1) as f64 * blocks;
        (
            per(count::read(Section::Cells), cell_blocks),
            per(count::read(Section::Nodes), node_blocks),
            per(count::read(Section::Sub), subs.max(1.0)),
        )
    };
    let run = |quad, phi, skip_quiet| run_on(uniform, quad, phi, skip_quiet);
    let (quiet_expanded, node_quiet, _) = run(Quadrature::Expanded, 1.0, true);
    let (quiet_stretched, _, _) = run_on(stretched, Quadrature::Expanded, 1.0, true);
    let (quiet_gauss, _, _) = run(Quadrature::Gauss, 1.0, true);
    let (intact, node_active, _) = run(Quadrature::Expanded, 1.0, false);
    let (crack, _, sub) = run(Quadrature::Expanded, 0.7, true);
    let counted = [
        ("quiet_expanded", quiet_expanded, NH_OPS.quiet_expanded),
        ("quiet_stretched", quiet_stretched, NH_OPS.quiet_stretched),
        ("quiet_gauss", quiet_gauss, NH_OPS.quiet_gauss),
        ("intact", intact, NH_OPS.intact),
        ("crack", crack, NH_OPS.crack),
        ("node_quiet", node_quiet, NH_OPS.node_quiet),
        ("node_active", node_active, NH_OPS.node_active),
        ("sub", sub, NH_OPS.sub),
    ];
    let mut off = Vec::new();
    for (name, c, table) in counted {
        let c = c.to_array();
        eprintln!("{name}: {}", c.map(|x| format!("{x:.1}")).join(", "));
        for (x, y) in c.iter().zip(table.to_array()) {
            if (x - y).abs() > (0.01 * y).max(0.06) {
                off.push(name);
            }
        }
    }
    assert!(off.is_empty(), "NH_OPS is off the counts at {off:?}");
}

/// `phi_scheme = "rkl1"`: the running crack of the sub-step band tests (h 0.25, W/Γ0 3, t 30)
/// in at most half the φ updates a step, and no further from the same crack at a quarter of the
/// Δt (Euler) than Euler's sub-steps are: in the tip's position and in the energy budget's drift.
#[test]
fn rkl1_stages_run_the_crack_as_close_to_small_steps_as_euler_sub_steps_do() {
    use crate::simulation::Simulation;
    let rkl = ["phi_scheme=\"rkl1\""];
    let (mut euler, mut rkl1) = nh_runs(40.0, &[], &rkl);
    let (mut fine, _) = nh_runs(40.0, &["dt_factor=0.1625"], &[]);
    let (ne, nr) = (euler.stepper.p.n_sub, rkl1.stepper.p.n_sub);
    assert!(
        ne >= 2 * nr && nr >= 2,
        "φ updates a step: Euler {ne}, RKL {nr}"
    );
    let run = |s: &mut Simulation<crate::model::material::NeoHookean>| {
        while s.state.t < 30.0 {
            s.step();
        }
        let (first, last) = (s.tips.first().unwrap(), s.tips.last().unwrap());
        (last.x_tip, last.total - first.total)
    };
    let ((xe, de), (xr, dr), (xf, df)) = (run(&mut euler), run(&mut rkl1), run(&mut fine));
    assert!(
        xf > 20.0 && fine.state.shift > 0,
        "the crack runs: tip at {xf}"
    );
    // Measured: n_sub 9 against 4; tips 0.98 (Euler) and 0.50 (RKL) ξ short of the fine run's;
    // drifts of the total −0.203, −0.168 and −0.168 (fine) μξ².
    let (ee, er) = ((xe - xf).abs(), (xr - xf).abs());
    assert!(
        er <= ee,
        "tip error: RKL {er}, Euler {ee} (fine tip at {xf})"
    );
    let (ede, edr) = ((de - df).abs(), (dr - df).abs());
    assert!(
        edr <= ede,
        "energy drift: RKL {dr:e}, Euler {de:e}, fine {df:e}"
    );
}
