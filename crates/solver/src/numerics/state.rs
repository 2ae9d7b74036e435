//! The state of a run: nodal displacement u, momentum p = m v, phase field φ and lumped mass m,
//! as structure-of-arrays over the grid; the initial condition of SPEC §4 (pre-strained strip, seed
//! crack, seeded perturbation) and the treadmill shift.

use crate::model::phasefield::BandProfile;
use crate::model::scene::Scene;
use crate::numerics::grid::Grid;

/// Nodal fields, column-major (see [`Grid::idx`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Fields {
    pub ux: Vec<f64>,
    pub uy: Vec<f64>,
    pub px: Vec<f64>,
    pub py: Vec<f64>,
    pub phi: Vec<f64>,
    /// Lumped mass m_a = max(Σ_q w_q g(φ_q) N_a, g_floor A_a), from the last force pass.
    pub mass: Vec<f64>,
}

impl Fields {
    pub fn zeros(n: usize) -> Self {
        Fields {
            ux: vec![0.0; n],
            uy: vec![0.0; n],
            px: vec![0.0; n],
            py: vec![0.0; n],
            phi: vec![1.0; n],
            mass: vec![1.0; n],
        }
    }
}

/// SplitMix64 of (seed, node): a reproducible uniform number in [0, 1) that does not depend on the
/// order nodes are visited in, so the perturbation is the same for any thread count.
pub fn hash_uniform(seed: u64, i: u64, j: u64) -> f64 {
    let mut z = seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(i.wrapping_mul(0xBF58_476D_1CE4_E5B9))
        .wrapping_add(j.wrapping_mul(0x94D0_49BB_1331_11EB))
        .wrapping_add(0x2545_F491_4F6C_DD1D);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// A simulation state: fields, clock, and the treadmill's cumulative shift (columns dropped).
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub grid: Grid,
    pub f: Fields,
    pub t: f64,
    pub step: u64,
    pub shift: u64,
    pub eps0: f64,
}

impl State {
    /// The initial condition: u = (0, ε₀y), v = 0, φ = 1 but for the seed band along
    /// y = seed_offset from x = 0 to seed_length·L_x (the static profile of a broken band, rounded
    /// at its tip), its last seed_kink_length turned by seed_kink_angle, and noise
    /// −noise·U[0,1) on φ within noise_band of the crack line.
    pub fn initial(scene: &Scene, grid: Grid, eps0: f64) -> State {
        let mut s = State::intact(grid, eps0);
        let profile = BandProfile::new();
        let x_seed = scene.seed_length * grid.lx();
        // The kink: the seed runs along the axis to x_k, then along (cos θ, sin θ) for the kink
        // length, so that its tip stays at x = x_seed.
        let (sin, cos) = scene.seed_kink_angle.to_radians().sin_cos();
        let x_k = x_seed - scene.seed_kink_length * cos;
        let kinked = scene.seed_kink_angle != 0.0;
        // The noise is drawn per node of the uniform grid: a graded row takes the number of the
        // uniform row at its y (the fine band's rows are k·h, as the uniform grid's are), so a
        // graded run and its uniform twin start from the same noise.
        let half = 0.5 * ((scene.ly / scene.h).round() as usize) as f64;
        let noise_row = |j: usize| {
            if grid.graded() {
                (grid.y(j) / scene.h + half).round() as u64
            } else {
                j as u64
            }
        };
        for i in 0..grid.nx {
            let x = grid.x(i);
            for j in 0..grid.ny {
                let dy = grid.y(j) - scene.seed_offset;
                let dist = if kinked {
                    let along = ((x - x_k) * cos + dy * sin).clamp(0.0, scene.seed_kink_length);
                    let (ex, ey) = (x - x_k - along * cos, dy - along * sin);
                    let kink = (ex * ex + ey * ey).sqrt();
                    let axis = if x <= x_k { dy.abs() } else { f64::INFINITY };
                    kink.min(axis)
                } else {
                    let dx = (x - x_seed).max(0.0);
                    (dx * dx + dy * dy).sqrt()
                };
                let mut phi = profile.at(dist);
                if scene.noise > 0.0 && dy.abs() <= scene.noise_band && i + 1 < grid.nx {
                    phi -= scene.noise * hash_uniform(scene.seed, i as u64, noise_row(j));
                }
                s.f.phi[grid.idx(i, j)] = phi.clamp(0.0, 1.0);
            }
        }
        s
    }

    /// An intact strip (φ = 1) under the uniform pre-strain u = (0, ε₀y), at rest: the starting
    /// point of tests and benchmarks that place their own perturbation.
    pub fn intact(grid: Grid, eps0: f64) -> State {
        let mut f = Fields::zeros(grid.nodes());
        for i in 0..grid.nx {
            for j in 0..grid.ny {
                let a = grid.idx(i, j);
                f.uy[a] = eps0 * grid.y(j);
                f.mass[a] = grid.area(i, j);
            }
        }
        State {
            grid,
            f,
            t: 0.0,
            step: 0,
            shift: 0,
            eps0,
        }
    }

    /// Lab-frame x of a grid-frame x.
    pub fn lab_x(&self, x_grid: f64) -> f64 {
        x_grid + self.shift as f64 * self.grid.h
    }

    /// Drops the leftmost column and appends a pre-strained intact one at the right (SPEC §4).
    pub fn shift_left(&mut self) {
        let ny = self.grid.ny;
        let n = self.grid.nodes();
        let f = &mut self.f;
        for v in [
            &mut f.ux,
            &mut f.uy,
            &mut f.px,
            &mut f.py,
            &mut f.phi,
            &mut f.mass,
        ] {
            v.copy_within(ny..n, 0);
        }
        // The new left edge lost the half of its lumped mass that sat in the dropped cells; keep its
        // velocity, not its momentum (the driver books the lost half of its kinetic energy).
        for j in 0..ny {
            f.px[j] *= 0.5;
            f.py[j] *= 0.5;
            f.mass[j] *= 0.5;
        }
        let i = self.grid.nx - 1;
        for j in 0..ny {
            let a = self.grid.idx(i, j);
            f.ux[a] = 0.0;
            f.uy[a] = self.eps0 * self.grid.y(j);
            f.px[a] = 0.0;
            f.py[a] = 0.0;
            f.phi[a] = 1.0;
            f.mass[a] = self.grid.area(i, j);
        }
        self.shift += 1;
    }
}
