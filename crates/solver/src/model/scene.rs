//! The scene: one serde struct that says everything a run needs (SPEC §1, §4), its defaults and
//! units, `--set key=value` overrides, validation with errors that name the key and the allowed
//! range, and the canonical form that campaigns hash.

use crate::model::discretisation::{Element, Grips, PhiScheme, Quadrature};
use crate::model::error::{range_error, SceneError};
use crate::model::material::MaterialKind;
use crate::model::observing::{ClassifyConfig, ObserveConfig};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The scene format version written into every `scene.toml`.
pub const SCENE_SCHEMA_VERSION: u32 = 1;

/// The defaults of the grading keys ([`Scene::fine_band`], [`Scene::grading`]; `h_far`'s is 0).
pub const DEFAULT_FINE_BAND: f64 = 20.0;
pub const DEFAULT_GRADING: f64 = 1.1;

fn is_default_fine_band(v: &f64) -> bool {
    *v == DEFAULT_FINE_BAND
}
fn is_default_h_far(v: &f64) -> bool {
    *v == 0.0
}
fn is_default_grading(v: &f64) -> bool {
    *v == DEFAULT_GRADING
}
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// The default of [`Scene::phi_tail`] (10⁻⁹ in the scenes stored before it was a key).
pub const DEFAULT_PHI_TAIL: f64 = 1e-6;

/// A user-given time step or the automatic one.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Dt {
    /// A fixed Δt in ξ/c_s; refused when above the stability limit.
    Fixed(f64),
    /// `"auto"`: `dt_factor` × the stability limit.
    Auto(AutoDt),
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AutoDt {
    Auto,
}

impl Default for Dt {
    fn default() -> Self {
        Dt::Auto(AutoDt::Auto)
    }
}

/// One run. Every field has a default and a unit (ξ for lengths, ξ/c_s for times, μ for energy
/// densities). Unknown keys are refused.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// Format version of this struct.
    pub schema_version: u32,
    /// Constitutive law: linear, neo-hookean, saint-venant-kirchhoff, truncated-neo-hookean.
    pub material: MaterialKind,
    /// Strain-energy threshold e_c/μ (sets Γ0/μξ = 2.86630 e_c). Range (0, 1].
    pub e_c: f64,
    /// Loading W/Γ0: elastic energy per unit crack advance stored far ahead, over Γ0. Range (0, 20].
    pub w_over_gamma0: f64,
    /// Phase-field kinetic coefficient β = τ c_s/ξ, τ = 1/(2χe_c). Range (0, 100].
    pub beta: f64,
    /// Box length L_x in ξ (≥ 8).
    pub lx: f64,
    /// Box height L_y in ξ (≥ 8).
    pub ly: f64,
    /// Grid spacing h in ξ. Range [0.02, 0.5].
    pub h: f64,
    /// Half-width (ξ) of the band |y| ≤ fine_band around the crack line whose rows keep the
    /// spacing h when the rows are graded (`h_far` > h); rounded to whole rows. Read only then;
    /// range: observe.band_margin + |seed_offset| < fine_band ≤ ly/2 − 4·h_far. Broken material
    /// within observe.band_margin of the band's edge ends the run. Left out of the canonical
    /// form at its default.
    #[serde(skip_serializing_if = "is_default_fine_band")]
    pub fine_band: f64,
    /// The largest row spacing (ξ), reached beyond the fine band and kept out to the grips:
    /// 0 (the default) or h gives the uniform grid; h < h_far ≤ ly/16 grades the rows. Columns
    /// stay at h. Left out of the canonical form at its default.
    #[serde(skip_serializing_if = "is_default_h_far")]
    pub h_far: f64,
    /// The largest ratio of neighbouring row spacings between the fine band and h_far. Range
    /// (1, 1.25]. Left out of the canonical form at its default.
    #[serde(skip_serializing_if = "is_default_grading")]
    pub grading: f64,
    /// End time in ξ/c_s. The default 200 gives a final window (`classify.window_fraction` of it)
    /// of 50, in which a crack faster than 0.52 c_s covers `classify.min_window_distance`, so the
    /// default scene (v ≈ 0.93) ends in a class.
    pub t_end: f64,
    /// Seed of the symmetry-breaking perturbation.
    pub seed: u64,
    /// Time step: "auto" or a fixed Δt in ξ/c_s (must not exceed the stability limit).
    pub dt: Dt,
    /// With dt = "auto": the fraction of the wave stability limit used. Range (0, 1].
    pub dt_factor: f64,
    /// Seed crack length as a fraction of L_x. Range (0, 0.9].
    pub seed_length: f64,
    /// Seed crack centre line y in ξ (0 is the box mid-line, which lies on a node row when
    /// L_y/h is even).
    pub seed_offset: f64,
    /// A finite perturbation of the path: the last `seed_kink_length` ξ of the seed turn by this
    /// angle (degrees, + towards +y), so the crack starts heading off the strip's axis and shows
    /// whether a deflected straight crack returns to straight or grows into oscillations. 0 = a
    /// straight seed. Range |angle| ≤ 60.
    pub seed_kink_angle: f64,
    /// Length (ξ) of the turned part of the seed. Range (0, seed_length·lx].
    pub seed_kink_length: f64,
    /// Amplitude of the seeded uniform noise added to φ near the crack line (dimensionless).
    pub noise: f64,
    /// Half-width in ξ of the band |y − seed_offset| where the noise is applied, ahead of the seed.
    pub noise_band: f64,
    /// Keep the −½ρ|v|² kinetic term of the φ equation (SPEC §2).
    pub kinetic_term: bool,
    /// Irreversibility: φ may not increase where φ < ½ (SPEC §2).
    pub irreversible: bool,
    /// The irreversibility's threshold: φ may not increase where φ < this. At the default ½ it
    /// also freezes the band's flanks, which the paper's model (no irreversibility) lets heal;
    /// lower values hold only the broken core. Range (0, 1].
    pub irreversible_below: f64,
    /// Floor of the lumped mass per area, m_a ≥ g_floor·A_a: the g → 0 regularisation. At the
    /// default 0.05 broken material keeps 5% of its inertia (and none of its stiffness), which
    /// alone kept the broken band stable down to h = 0.0875 (docs/convergence.md); the drag is
    /// then off, since no node is lighter than drag_g_thr. With NH's J⁻² continued by its
    /// tangent line a floor of 1e-4 without drag is stable too in every case tried
    /// (docs/validation.md).
    pub g_floor: f64,
    /// The φ profile's far tail **\[ours\]**: nodes with 1 − φ below this take only the step's
    /// first φ update (in the main pass), not its sub-steps, unless they neighbour a node that
    /// takes them. There g = 1 − 6(1 − φ)² + … is 1 to within 6·phi_tail², so the tail's slower
    /// relaxation moves nothing the crack feels: at 10⁻⁶ steady cracks keep v_steady, Γ and
    /// ℓ0.5 within 0.01%, 0.05% and 0.3% of 10⁻⁹ while the sub-steps cover a third fewer nodes
    /// (docs/validation.md). Range [10⁻¹², 10⁻³]; a stored scene without the key ran with 10⁻⁹.
    pub phi_tail: f64,
    /// The φ band's resting nodes **\[ours\]**: a node whose φ the step's first update moved by
    /// less than this takes no sub-steps either, unless it neighbours a node that takes them.
    /// It then advances at 1/n_sub of its rate until it moves by phi_still in one update, so a
    /// node can fall behind by at most (n_sub − 1)·phi_still per step. The wake behind the tip is
    /// most of the band, but waves crossing its flanks move φ by 10⁻⁹–10⁻⁸ per sub-step, so
    /// few nodes rest below 10⁻⁸ (docs/performance.md). 0 (the default) puts every node of the
    /// band in the sub-steps. Range [0, 10⁻⁶]. Left out of the canonical form at its default.
    #[serde(skip_serializing_if = "is_zero")]
    pub phi_still: f64,
    /// SVK's compression barrier: below J = det F = this, ½k(J_b − J)² (k = 4μ) is added to the
    /// law, since SVK's own compressive stress falls to zero at J = 0 and a crushed cell inverts
    /// at no cost (Table S1 1b diverges so without it). 0 = off, the bare law; range
    /// [0, 0.9]. Only SVK reads it, and only an SVK scene's identity holds it.
    pub svk_j_barrier: f64,
    /// How TNH reads an inverted cell (J = det F < 0, which broken cells reach): "signed" (the
    /// default: its smaller principal stretch is negative, the polynomial runs on smoothly
    /// through J = 0 and inverting costs ever more energy, as NH's continuation makes it) or
    /// "mirror" (the cell counts as its mirror image, |J|, and falls past J = 0 to the mirror of
    /// the rest state at no cost; what pfrac ≤ 0.5.0 ran). Only TNH reads it, and only a TNH
    /// scene's identity holds it; a stored TNH scene without it ran "mirror".
    pub tnh_inversion: crate::model::material::TnhInversion,
    /// Drag rate γ (c_s/ξ) on nearly massless nodes: force −γ r m v, r = max(0, 1 − (m/A)/g_thr)².
    /// Off by default (0); SPEC §9's cure was γ = 20 with g_floor = 1e-4.
    pub drag_gamma: f64,
    /// Mass-per-area threshold below which the drag acts, and below which cells (by mean g) are
    /// light: out of the adaptive Δt and mass-scaled instead.
    pub drag_g_thr: f64,
    /// Velocity damping of every node during the run, rate in c_s/ξ (0 = none, the paper's model).
    /// An experiment on the undamped ringing of the strip; its energy is booked with the drag, so
    /// Γ_measured counts it as consumed at the tip.
    pub damping: f64,
    /// Width (ξ) of an absorbing layer along the left edge: nodes there are damped at a rate that
    /// rises as ((w − x)/w)² to `sponge_rate` at the edge, so the ringing wake is absorbed before
    /// the treadmill drops it instead of reflecting off the free left edge. 0 = off (the paper's
    /// scene). Its energy counts as having left the box, never as consumed at the tip.
    pub sponge_left: f64,
    /// The same along the right (clamped) edge, where the waves the tip sends ahead reflect.
    pub sponge_right: f64,
    /// Damping rate (c_s/ξ) at the outer edge of the sponges.
    pub sponge_rate: f64,
    /// An experiment on grid dispersion (docs/validation.md): the velocity that moves u is
    /// (1 + α)·p/m − α·S(p)/S(m), S the 3 × 3 stencil [1 4 1]⊗[1 4 1]/36 of the consistent Q1 mass,
    /// i.e. a first-order step from the lumped towards the consistent mass matrix with α =
    /// `mass_mix`. Short waves get faster (α = 1: a consistent-mass-like dispersion), the stable
    /// Δt shrinks by √(1 + 8α/9) (applied automatically). 0 = off, the lumped scheme.
    pub mass_mix: f64,
    /// Mass-scale light nodes whose cells stiffen beyond what Δt allows (see the stepper docs).
    pub mass_scaling: bool,
    /// The finite element on the node grid: "q1" (bilinear cells, 2×2 Gauss points, the default)
    /// or "p1-alternating" (each cell cut into two linear triangles, one point each, the diagonal
    /// running / in even cell rows and \ in odd ones): the grid-orientation check of
    /// docs/validation.md. P1's lattice has edges at ±45° and a 5-point Laplacian where Q1 has a
    /// 9-point one, so a result that depends on the grid's anisotropy changes with it. Left out
    /// of the canonical form at its default, so stores made before the key existed still resume.
    #[serde(skip_serializing_if = "Element::is_q1")]
    pub element: Element,
    /// How a cell's energy is integrated: "expanded" (the default; acts for neo-Hookean on Q1,
    /// the other laws and P1 take the Gauss points) or "gauss" (2×2 Gauss points in every
    /// cell). Expanded: in the quiet cells, where φ = 1 and J varies across the cell by less
    /// than √τ = 10⁻³ (the far field), the same Gauss sum expanded about the cell's centre, one
    /// evaluation of the law per cell instead of four, the dropped terms ≲ 10⁻¹¹ of the energy
    /// per area (its speed: docs/performance.md). Only a neo-Hookean Q1 scene's canonical form
    /// holds the key, always; a stored one without it was written when "gauss" was the default,
    /// and means "gauss" ([`Scene::upgrade_canonical`]).
    pub quadrature: Quadrature,
    /// φ's time integrator **\[ours\]**: "euler" (the default: ⌈Δt/Δt_φ,max⌉ forward-Euler
    /// sub-steps a step) or "rkl1" (a Runge–Kutta–Legendre super-step of s stages,
    /// s(s + 1)/2 ≥ Δt/Δt_φ,max: 6 updates instead of 20 at h = 0.1), both first order in Δt
    /// ([`PhiScheme`]). rkl1 at the default Δt gives what Euler gives at half of it: the steady
    /// cracks' numbers, and Table S1 1b's split at x 424 where Euler at the default Δt
    /// oscillates (docs/validation.md, "The φ integrator"); the paper's campaigns take it. Left
    /// out of the canonical form at its default.
    #[serde(skip_serializing_if = "PhiScheme::is_euler")]
    pub phi_scheme: PhiScheme,
    /// The top and bottom edges: "clamped" (u_x = 0 there as well as u_y = ±ε₀L_y/2, fixed
    /// grips; the default) or "sliding" (zero shear traction, as SPEC §4 is written). With sliding
    /// grips and a traction-free left edge no cross-section can carry a net force along x, so the
    /// pre-strained state u = (0, ε₀y), whose σ_xx ≠ 0, is not in equilibrium: the intact strip
    /// contracts along x and holds only ≈ 3/4 of W (linear law, λ = 2μ), and the rest leaves each
    /// appended column as P waves. Clamped grips carry that force and keep W the energy per unit
    /// advance (docs/validation.md). Always written into the canonical form: a stored form
    /// without it was written when sliding was the default, and means "sliding"
    /// ([`Scene::upgrade_canonical`]).
    pub grips: Grips,
    /// Time (ξ/c_s) of damped relaxation with φ frozen before the clock starts; 0 to skip.
    pub relax_time: f64,
    /// Keep the tip in the box by dropping the left column and appending a pre-strained one.
    pub treadmill: bool,
    /// Freeze φ (elastodynamics only): for tests of the mechanical scheme.
    pub freeze_phi: bool,
    /// Growth of the total energy (elastic + kinetic + surface + consumed + dropped − injected),
    /// relative to the initial total, within [`crate::simulation::ENERGY_WINDOW`] = 50 ξ/c_s,
    /// that counts as a blow-up. (Measured from the start instead, a long run's slow drift — a
    /// few % of W per unit advance — read as a blow-up at t ≈ 1440 in the 1b SVK case.)
    pub energy_growth_tol: f64,
    /// Observers and their schedules.
    pub observe: ObserveConfig,
    /// Thresholds of the trace analysis and the classifier (SPEC §7).
    pub classify: ClassifyConfig,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            schema_version: SCENE_SCHEMA_VERSION,
            material: MaterialKind::NeoHookean,
            e_c: 0.1,
            w_over_gamma0: 2.0,
            beta: 0.3,
            lx: 80.0,
            ly: 40.0,
            h: 0.25,
            fine_band: DEFAULT_FINE_BAND,
            h_far: 0.0,
            grading: DEFAULT_GRADING,
            t_end: 200.0,
            seed: 1,
            dt: Dt::default(),
            dt_factor: 0.65,
            seed_length: 1.0 / 3.0,
            seed_offset: 0.0,
            noise: 1e-3,
            noise_band: 3.0,
            seed_kink_angle: 0.0,
            seed_kink_length: 5.0,
            kinetic_term: true,
            irreversible: true,
            irreversible_below: 0.5,
            g_floor: 0.05,
            phi_tail: DEFAULT_PHI_TAIL,
            phi_still: 0.0,
            svk_j_barrier: crate::model::material::SVK_J_BARRIER,
            tnh_inversion: crate::model::material::TnhInversion::Signed,
            drag_gamma: 0.0,
            drag_g_thr: 0.05,
            damping: 0.0,
            sponge_left: 0.0,
            sponge_right: 0.0,
            sponge_rate: 1.0,
            mass_mix: 0.0,
            mass_scaling: true,
            element: Element::Q1,
            quadrature: Quadrature::Expanded,
            phi_scheme: PhiScheme::Euler,
            grips: Grips::Clamped,
            relax_time: 0.0,
            treadmill: true,
            freeze_phi: false,
            energy_growth_tol: 0.2,
            observe: ObserveConfig::default(),
            classify: ClassifyConfig::default(),
        }
    }
}

/// One line from a toml/serde error. The caret drawing is dropped; an unknown field keeps its
/// name but not serde's list of every key (`--help` has them); an unknown variant keeps its list.
fn short_parse_error(e: impl fmt::Display) -> SceneError {
    let s = e.to_string();
    let mut parts: Vec<String> = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('|') && !l.starts_with("TOML parse error"))
        .filter(|l| !l.chars().next().is_some_and(|c| c.is_ascii_digit()))
        .map(str::to_string)
        .collect();
    for p in parts.iter_mut() {
        if p.starts_with("unknown field") {
            if let Some(k) = p.find(", expected") {
                p.truncate(k);
                p.push_str(" (see `pfrac run --help` for the keys)");
            }
        }
    }
    SceneError::Parse(parts.join(" "))
}

/// Parses `value` of a `--set key=value` as a TOML value; bare words become strings.
pub fn parse_set_value(value: &str) -> toml::Value {
    let doc = format!("v = {value}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").unwrap_or(toml::Value::String(value.into())),
        Err(_) => toml::Value::String(value.to_string()),
    }
}

/// Sets a possibly dotted key (`observe.tip_every`) in a TOML table.
pub fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), SceneError> {
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts
        .pop()
        .filter(|s| !s.is_empty())
        .ok_or_else(|| SceneError::BadSet(key.into()))?;
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        t = entry
            .as_table_mut()
            .ok_or_else(|| SceneError::Parse(format!("{key}: `{p}` is not a table")))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

impl Scene {
    /// Parses a scene from TOML text, applies `key=value` overrides, and validates it.
    pub fn from_toml_with_sets(text: &str, sets: &[String]) -> Result<Scene, SceneError> {
        let mut table: toml::Table = text.parse().map_err(short_parse_error)?;
        for s in sets {
            let (k, v) = s
                .split_once('=')
                .ok_or_else(|| SceneError::BadSet(s.clone()))?;
            set_key(&mut table, k.trim(), parse_set_value(v.trim()))?;
        }
        Scene::from_table(table)
    }

    /// Builds and validates a scene from a TOML table (the campaign path).
    pub fn from_table(table: toml::Table) -> Result<Scene, SceneError> {
        let scene: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(short_parse_error)?;
        scene.validate()?;
        Ok(scene)
    }

    /// The scene as TOML, every default filled in.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scene always serialises")
    }

    /// The canonical form hashed into a job's identity: JSON with sorted keys, every default filled,
    /// numbers as parsed (so `3e6` and `3000000` agree). A key that only some scenes read
    /// (`svk_j_barrier`: SVK; `tnh_inversion`: TNH; `quadrature`: neo-Hookean on Q1) is left out
    /// of the others, so
    /// their identities do not depend on it ([`crate::model::upgrade::Holders`]).
    pub fn canonical_json(&self) -> String {
        let mut v = serde_json::to_value(self).expect("a scene always serialises");
        if let Some(m) = v.as_object_mut() {
            crate::model::upgrade::drop_unheld(m);
        }
        serde_json::to_string(&v).expect("json")
    }

    /// Whether `quadrature = "expanded"` acts: NH on Q1 (the other laws have no expansion and
    /// take the Gauss points, as P1 does).
    pub fn expands(&self) -> bool {
        self.quadrature == Quadrature::Expanded
            && self.material == MaterialKind::NeoHookean
            && self.element == Element::Q1
    }

    /// Whether the rows are graded (`h_far` > h).
    pub fn graded(&self) -> bool {
        self.h_far > self.h
    }

    /// The node rows' y when graded ([`crate::model::grading::graded_rows`]); `None` for the
    /// uniform grid.
    pub fn graded_rows(&self) -> Option<Vec<f64>> {
        self.graded().then(|| {
            crate::model::grading::graded_rows(
                self.h,
                self.ly,
                self.fine_band,
                self.h_far,
                self.grading,
            )
        })
    }

    /// |y| of the fine band's edge (ξ): fine_band rounded to whole rows.
    pub fn band_edge(&self) -> f64 {
        (self.fine_band / self.h).round() * self.h
    }

    /// The constitutive law with its parameters, as the stepping loop evaluates it.
    pub fn law(&self) -> crate::model::material::Law {
        crate::model::material::Law {
            kind: self.material,
            svk_j_barrier: self.svk_j_barrier,
            tnh_inversion: self.tnh_inversion,
        }
    }

    /// A canonical form written by an earlier pfrac, brought to this one's: a key that the forms
    /// of before left out takes the value that reproduces what that pfrac ran (the table
    /// [`crate::model::upgrade::CHANGED_DEFAULTS`]: `grips` "sliding", `observe.stop_after_split`
    /// and `observe.stop_at_grip` 0, an SVK scene's `svk_j_barrier` 0, a neo-Hookean Q1 scene's
    /// `quadrature` "gauss", a TNH scene's `tnh_inversion` "mirror"). Forms that already hold every key come back unchanged; text that
    /// is not a JSON object comes back as it is.
    pub fn upgrade_canonical(json: &str) -> String {
        use serde_json::Value;
        let Ok(Value::Object(mut m)) = serde_json::from_str::<Value>(json) else {
            return json.to_string();
        };
        if crate::model::upgrade::upgrade_form(&mut m) {
            serde_json::to_string(&m).expect("json")
        } else {
            json.to_string()
        }
    }

    /// A scene from a stored canonical form (a store's job, a Slurm manifest), upgraded first.
    pub fn from_canonical_json(json: &str) -> Result<Scene, serde_json::Error> {
        serde_json::from_str(&Self::upgrade_canonical(json))
    }

    /// Γ0/μξ = 2.86630 e_c.
    pub fn gamma0(&self) -> f64 {
        crate::model::phasefield::gamma0(self.e_c)
    }

    /// Checks every key against its allowed range (the stability check of a fixed dt is in
    /// [`crate::model::setup::Setup::new`], which knows the limit).
    // The negated comparisons are deliberate: NaN fails every one of them, so it is refused.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn validate(&self) -> Result<(), SceneError> {
        let fin = |key: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(range_error(key, v, "a finite number"))
            }
        };
        if self.schema_version != SCENE_SCHEMA_VERSION {
            return Err(range_error(
                "schema_version",
                self.schema_version,
                format!("{SCENE_SCHEMA_VERSION}"),
            ));
        }
        for (k, v) in [
            ("e_c", self.e_c),
            ("w_over_gamma0", self.w_over_gamma0),
            ("beta", self.beta),
            ("lx", self.lx),
            ("ly", self.ly),
            ("h", self.h),
            ("t_end", self.t_end),
        ] {
            fin(k, v)?;
        }
        if !(self.e_c > 0.0 && self.e_c <= 1.0) {
            return Err(range_error("e_c", self.e_c, "0 < e_c ≤ 1 (in μ)"));
        }
        if !(self.w_over_gamma0 > 0.0 && self.w_over_gamma0 <= 20.0) {
            return Err(range_error(
                "w_over_gamma0",
                self.w_over_gamma0,
                "0 < w_over_gamma0 ≤ 20",
            ));
        }
        if !(self.beta > 0.0 && self.beta <= 100.0) {
            return Err(range_error("beta", self.beta, "0 < beta ≤ 100"));
        }
        if !(self.h >= 0.02 && self.h <= 0.5) {
            return Err(range_error(
                "h",
                self.h,
                "0.02 ≤ h ≤ 0.5 (in ξ; coarser grids do not resolve the dissipation length ξ)",
            ));
        }
        for (k, v) in [("lx", self.lx), ("ly", self.ly)] {
            if !(8.0..=10_000.0).contains(&v) {
                return Err(range_error(k, v, "8 ≤ box side ≤ 10000 (in ξ)"));
            }
            if v / self.h < 16.0 {
                return Err(range_error(
                    k,
                    v,
                    format!("at least 16 cells of h = {}", self.h),
                ));
            }
        }
        let cells = (self.lx / self.h) * (self.ly / self.h);
        if cells > 2.0e8 {
            return Err(range_error(
                "h",
                self.h,
                format!("a grid of at most 2e8 cells (this is {cells:.3e})"),
            ));
        }
        if !(self.t_end > 0.0 && self.t_end <= 1e6) {
            return Err(range_error(
                "t_end",
                self.t_end,
                "0 < t_end ≤ 1e6 (in ξ/c_s)",
            ));
        }
        if let Dt::Fixed(dt) = self.dt {
            if !(dt > 0.0 && dt.is_finite()) {
                return Err(range_error(
                    "dt",
                    dt,
                    "\"auto\" or a positive time step (in ξ/c_s)",
                ));
            }
        }
        if !(self.dt_factor > 0.0 && self.dt_factor <= 1.0) {
            return Err(range_error(
                "dt_factor",
                self.dt_factor,
                "0 < dt_factor ≤ 1",
            ));
        }
        if !(self.seed_length > 0.0 && self.seed_length <= 0.9) {
            return Err(range_error(
                "seed_length",
                self.seed_length,
                "0 < seed_length ≤ 0.9 (fraction of lx)",
            ));
        }
        if !(self.seed_offset.abs() < 0.25 * self.ly) {
            return Err(range_error(
                "seed_offset",
                self.seed_offset,
                format!("|seed_offset| < ly/4 = {}", 0.25 * self.ly),
            ));
        }
        if !(self.irreversible_below > 0.0 && self.irreversible_below <= 1.0) {
            return Err(range_error(
                "irreversible_below",
                self.irreversible_below,
                "0 < irreversible_below ≤ 1",
            ));
        }
        if !(self.seed_kink_angle.abs() <= 60.0) {
            return Err(range_error(
                "seed_kink_angle",
                self.seed_kink_angle,
                "|seed_kink_angle| ≤ 60 (degrees)",
            ));
        }
        // The kink's length matters only when there is a kink.
        if self.seed_kink_angle != 0.0
            && !(self.seed_kink_length > 0.0 && self.seed_kink_length <= self.seed_length * self.lx)
        {
            return Err(range_error(
                "seed_kink_length",
                self.seed_kink_length,
                format!(
                    "0 < seed_kink_length ≤ seed_length·lx = {} (ξ)",
                    self.seed_length * self.lx
                ),
            ));
        }
        if !(self.noise >= 0.0 && self.noise <= 0.5) {
            return Err(range_error("noise", self.noise, "0 ≤ noise ≤ 0.5"));
        }
        if !(self.noise_band >= 0.0 && self.noise_band.is_finite()) {
            return Err(range_error(
                "noise_band",
                self.noise_band,
                "noise_band ≥ 0 (in ξ)",
            ));
        }
        if !(self.g_floor > 0.0 && self.g_floor <= 0.1) {
            return Err(range_error("g_floor", self.g_floor, "0 < g_floor ≤ 0.1"));
        }
        if !(self.phi_tail >= 1e-12 && self.phi_tail <= 1e-3) {
            return Err(range_error(
                "phi_tail",
                self.phi_tail,
                "1e-12 ≤ phi_tail ≤ 1e-3",
            ));
        }
        if !(self.phi_still >= 0.0 && self.phi_still <= 1e-6) {
            return Err(range_error(
                "phi_still",
                self.phi_still,
                "0 ≤ phi_still ≤ 1e-6",
            ));
        }
        if !(0.0..=0.9).contains(&self.svk_j_barrier) {
            return Err(range_error(
                "svk_j_barrier",
                self.svk_j_barrier,
                "0 ≤ svk_j_barrier ≤ 0.9 (a J = det F; 0 = off)",
            ));
        }
        if !(self.drag_gamma >= 0.0 && self.drag_gamma <= 1e4) {
            return Err(range_error(
                "drag_gamma",
                self.drag_gamma,
                "0 ≤ drag_gamma ≤ 1e4 (in c_s/ξ)",
            ));
        }
        if !(self.drag_g_thr >= 0.0 && self.drag_g_thr < 1.0) {
            return Err(range_error(
                "drag_g_thr",
                self.drag_g_thr,
                "0 ≤ drag_g_thr < 1",
            ));
        }
        if !(self.damping >= 0.0 && self.damping <= 1.0) {
            return Err(range_error(
                "damping",
                self.damping,
                "0 ≤ damping ≤ 1 (in c_s/ξ)",
            ));
        }
        for (key, w) in [
            ("sponge_left", self.sponge_left),
            ("sponge_right", self.sponge_right),
        ] {
            if !(w >= 0.0 && w <= 0.25 * self.lx) {
                return Err(range_error(
                    key,
                    w,
                    "0 ≤ width ≤ lx/4 (ξ; the tip sits at lx/2)",
                ));
            }
        }
        if !(self.mass_mix >= 0.0 && self.mass_mix <= 2.0) {
            return Err(range_error("mass_mix", self.mass_mix, "0 ≤ mass_mix ≤ 2"));
        }
        if self.element != Element::Q1 && self.mass_mix != 0.0 {
            return Err(range_error(
                "mass_mix",
                self.mass_mix,
                "0 with element = \"p1-alternating\" (the mixing stencil is Q1's)",
            ));
        }
        if !(self.sponge_rate > 0.0 && self.sponge_rate <= 10.0) {
            return Err(range_error(
                "sponge_rate",
                self.sponge_rate,
                "0 < sponge_rate ≤ 10 (c_s/ξ)",
            ));
        }
        if !(self.relax_time >= 0.0 && self.relax_time <= 1e4) {
            return Err(range_error(
                "relax_time",
                self.relax_time,
                "0 ≤ relax_time ≤ 1e4 (in ξ/c_s)",
            ));
        }
        if !(self.energy_growth_tol > 0.0) {
            return Err(range_error(
                "energy_growth_tol",
                self.energy_growth_tol,
                "energy_growth_tol > 0",
            ));
        }
        self.validate_grading()?;
        self.observe.validate()?;
        self.classify.validate()?;
        Ok(())
    }

    /// The grading keys: ranges, and what a graded grid does not support.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    fn validate_grading(&self) -> Result<(), SceneError> {
        if !(self.grading > 1.0 && self.grading <= 1.25) {
            return Err(range_error("grading", self.grading, "1 < grading ≤ 1.25"));
        }
        if !(self.h_far == 0.0 || (self.h_far >= self.h && self.h_far <= self.ly / 16.0)) {
            return Err(range_error(
                "h_far",
                self.h_far,
                format!("0 (uniform) or h ≤ h_far ≤ ly/16 = {} (ξ)", self.ly / 16.0),
            ));
        }
        if !(self.fine_band >= 0.0 && self.fine_band.is_finite()) {
            return Err(range_error(
                "fine_band",
                self.fine_band,
                "fine_band ≥ 0 (ξ)",
            ));
        }
        if !self.graded() {
            return Ok(());
        }
        let lo = self.observe.band_margin + self.seed_offset.abs();
        let hi = 0.5 * self.ly - 4.0 * self.h_far;
        if !(self.fine_band > lo && self.fine_band <= hi) {
            return Err(range_error(
                "fine_band",
                self.fine_band,
                format!(
                    "observe.band_margin + |seed_offset| = {lo} < fine_band ≤ ly/2 − 4·h_far = {hi} \
                     (ξ) with graded rows"
                ),
            ));
        }
        if self.element != Element::Q1 {
            return Err(range_error(
                "element",
                "p1-alternating",
                "\"q1\" with graded rows (h_far > h)",
            ));
        }
        if self.mass_mix != 0.0 {
            return Err(range_error(
                "mass_mix",
                self.mass_mix,
                "0 with graded rows (h_far > h; the mixing stencil is the uniform grid's)",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
