//! The scene keys written once: name, range and unit, meaning and default of every key a scene
//! file takes, rendered as `pfrac run --help` and as `docs/scene.md`.
//!
//! The solver's `Scene` owns the values (its defaults, its validation); this table owns the words
//! a user reads. The tests hold the two together: every key the solver serialises is here, every
//! default here parses to the solver's default, and docs/scene.md is this table as rendered.

/// One row: one key, or keys that go together (`lx`, `ly`), with a default each.
pub struct Key {
    /// The names as written in a scene file (inside their table for [`OBSERVE`] and [`CLASSIFY`]).
    pub names: &'static [&'static str],
    /// The defaults, one per name, as TOML values.
    pub defaults: &'static [&'static str],
    /// Allowed values and unit.
    pub range: &'static str,
    /// What the key does.
    pub meaning: &'static str,
}

const fn key(
    names: &'static [&'static str],
    defaults: &'static [&'static str],
    range: &'static str,
    meaning: &'static str,
) -> Key {
    Key {
        names,
        defaults,
        range,
        meaning,
    }
}

/// The keys at the top level of a scene.
pub const TOP: &[Key] = &[
    key(
        &["material"],
        &["\"neo-hookean\""],
        "`neo-hookean`, `saint-venant-kirchhoff`, `truncated-neo-hookean`, `linear` (or `nh`, `svk`, `tnh`)",
        "the constitutive law",
    ),
    key(
        &["e_c"],
        &["0.1"],
        "(0, 1], μ",
        "strain-energy threshold e_c/μ; Γ0/μξ = 2.86630 e_c",
    ),
    key(
        &["w_over_gamma0"],
        &["2.0"],
        "(0, 20]",
        "loading W/Γ0: W = L_y e(H₀), the elastic energy per unit advance stored far ahead, with \
         ε₀ solved from the law's own energy",
    ),
    key(
        &["beta"],
        &["0.3"],
        "(0, 100]",
        "φ kinetic coefficient β = τc_s/ξ, τ = 1/(2χe_c)",
    ),
    key(&["lx", "ly"], &["80.0", "40.0"], "[8, 10000], ξ", "the box"),
    key(
        &["h"],
        &["0.25"],
        "[0.02, 0.5], ξ",
        "grid spacing (docs/convergence.md says what it costs in accuracy)",
    ),
    key(
        &["h_far"],
        &["0.0"],
        "0, or [h, ly/16], ξ",
        "graded rows: the largest row spacing, reached beyond the fine band and kept out to the \
         grips (columns stay at h); 0 or h = the uniform grid. Not with p1-alternating or mass_mix",
    ),
    key(
        &["fine_band"],
        &["20.0"],
        "(band_margin + |seed_offset|, ly/2 − 4·h_far], ξ",
        "graded rows: the half-width of the band |y| ≤ fine_band around the crack line whose rows \
         keep the spacing h; broken material within observe.band_margin of its edge ends the run",
    ),
    key(
        &["grading"],
        &["1.1"],
        "(1, 1.25]",
        "graded rows: the largest ratio of neighbouring row spacings between the band and h_far; \
         1.03 keeps the kicked 150² NH crack's oscillations and split where uniform rows have \
         them, 1.1 splits it 70–155 ξ early (docs/validation.md), so the campaign files take 1.03",
    ),
    key(&["t_end"], &["200.0"], "(0, 1e6], ξ/c_s", "end time"),
    key(
        &["seed"],
        &["1"],
        "integer",
        "seed of the symmetry-breaking noise",
    ),
    key(
        &["dt"],
        &["\"auto\""],
        "`\"auto\"` or a time step, ξ/c_s",
        "the time step; a fixed one above the stability limit is refused",
    ),
    key(
        &["dt_factor"],
        &["0.65"],
        "(0, 1]",
        "with `dt = \"auto\"`: the fraction of the stability limit used (below h = 0.1 use ≤ 0.4)",
    ),
    key(
        &["seed_length"],
        &["1/3"],
        "(0, 0.9], fraction of lx",
        "length of the seed crack",
    ),
    key(
        &["seed_offset"],
        &["0.0"],
        "|·| < ly/4, ξ",
        "y of the seed crack's line (0 is the box mid-line)",
    ),
    key(
        &["seed_kink_angle", "seed_kink_length"],
        &["0.0", "5.0"],
        "|angle| ≤ 60 degrees; length (0, seed_length·lx], ξ",
        "turn the seed's last part by this angle (+ towards +y) over this length: a finite kick \
         of the path; 0 = a straight seed",
    ),
    key(
        &["noise", "noise_band"],
        &["1e-3", "3.0"],
        "[0, 0.5]; band ≥ 0, ξ",
        "amplitude of the uniform noise subtracted from φ ahead of the seed, and the half-width \
         of its band around the crack line",
    ),
    key(
        &["kinetic_term"],
        &["true"],
        "bool",
        "keep −½ρ|v|² in the φ equation (SPEC §2)",
    ),
    key(
        &["irreversible", "irreversible_below"],
        &["true", "0.5"],
        "bool; (0, 1]",
        "φ may not increase where φ < irreversible_below. The paper's model has none; below ½ \
         the band's flanks may heal, which needs dt_factor ≈ 0.3",
    ),
    key(
        &["g_floor"],
        &["0.05"],
        "(0, 0.1]",
        "lumped mass floor m ≥ g_floor·A: broken material keeps this fraction of its inertia and \
         none of its stiffness (SPEC §9's g → 0 regularisation)",
    ),
    key(
        &["phi_tail"],
        &["1e-6"],
        "[1e-12, 1e-3]",
        "the φ profile's far tail: nodes with 1 − φ below this take only the step's first φ \
         update, not its sub-steps (unless next to a node that takes them); g is 1 there to \
         within 6·phi_tail², and 10⁻⁶ moves steady cracks by < 0.05% against 10⁻⁹ with a third \
         fewer nodes in the sub-steps (docs/validation.md). Stored scenes without it ran 1e-9",
    ),
    key(
        &["phi_still"],
        &["0"],
        "[0, 1e-6]",
        "the φ band's resting nodes: a node that the step's first φ update moved by less than \
         this takes no sub-steps either (unless next to a node that takes them), and lags by at \
         most (n_sub − 1)·phi_still a step; the wake's flanks move by 10⁻⁹–10⁻⁸ per sub-step, so \
         the gain starts near 1e-7. 0 = every node of the band takes them",
    ),
    key(
        &["svk_j_barrier"],
        &["0.6"],
        "[0, 0.9], a J = det F",
        "SVK only: below J = J_b a barrier ½·4μ(J_b − J)² resists crushing, since SVK's own \
         compressive stress falls to 0 at J = 0; 0 = the bare law. Only an SVK scene's identity \
         holds it",
    ),
    key(
        &["tnh_inversion"],
        &["\"signed\""],
        "`\"signed\"`, `\"mirror\"`",
        "TNH only: how an inverted cell (J < 0, broken cells) is read. signed: its smaller \
         principal stretch is negative, so the polynomial runs on through J = 0 and inverting \
         costs ever more energy; mirror: it counts as its mirror image (|J|) and falls to the \
         mirror of the rest state at no cost (pfrac ≤ 0.5.0; at W/Γ0 4.0 in the demo strip it \
         diverged, docs/validation.md \"TNH\"). Only a TNH scene's identity holds it",
    ),
    key(
        &["drag_gamma", "drag_g_thr"],
        &["0.0", "0.05"],
        "[0, 1e4] c_s/ξ; [0, 1)",
        "drag −γ r m v on nodes with m/A < g_thr, r = (1 − (m/A)/g_thr)²; 0 = off (SPEC §9's \
         cure: 20 with g_floor 1e-4). g_thr also splits loaded from light cells for the adaptive Δt",
    ),
    key(
        &["damping"],
        &["0.0"],
        "[0, 1], c_s/ξ",
        "velocity damping of every node (an experiment on the strip's ringing, not the paper's \
         model; booked with the drag)",
    ),
    key(
        &["sponge_left", "sponge_right"],
        &["0.0", "0.0"],
        "[0, lx/4], ξ",
        "widths of absorbing layers at the left and right edges, damping rising as ((w − d)/w)² \
         to sponge_rate; their energy counts as leaving the box, never as consumed at the tip \
         (not the paper's scene; for long runs)",
    ),
    key(
        &["sponge_rate"],
        &["1.0"],
        "(0, 10], c_s/ξ",
        "damping rate at the outer edge of the sponges",
    ),
    key(
        &["mass_mix"],
        &["0.0"],
        "[0, 2]; 0 with p1-alternating",
        "α of a step from the lumped towards the consistent mass (faster short waves, Δt × \
         1/√(1 + 8α/9)); an experiment on the tip's radiation",
    ),
    key(
        &["element"],
        &["\"q1\""],
        "`\"q1\"`, `\"p1-alternating\"`",
        "bilinear cells with 2×2 Gauss points, or two linear triangles per cell with the \
         diagonal alternating by row (the grid-orientation check; about Q1's cost per step, \
         Δt × 0.95)",
    ),
    key(
        &["quadrature"],
        &["\"expanded\""],
        "`\"expanded\"`, `\"gauss\"`",
        "for NH on q1, the 2×2 Gauss sum expanded about the centre of each quiet cell (φ = 1, \
         J varying across it by < 10⁻³): one law evaluation per cell instead of four (the \
         speed: docs/performance.md), results within the run's own sensitivity \
         (docs/convergence.md); other laws and p1 keep the Gauss points and their identity. \
         Or 2×2 Gauss points in every cell",
    ),
    key(
        &["phi_scheme"],
        &["\"euler\""],
        "`\"euler\"`, `\"rkl1\"`",
        "how φ is integrated over a step: ⌈Δt/Δt_φ,max⌉ forward-Euler sub-steps (Δt_φ,max ∝ h², \
         so 20 a step at h 0.1), or a first-order Runge–Kutta–Legendre super-step of s stages, \
         s(s + 1)/2 ≥ Δt/Δt_φ,max (6 at h 0.1); both first order. rkl1 at the default Δt gives \
         what euler gives at half of it (steady cracks; Table S1 1b's split at x 424, where \
         euler at the default Δt oscillates), so the paper's campaigns take rkl1 \
         (docs/validation.md, \"The φ integrator\")",
    ),
    key(
        &["grips"],
        &["\"clamped\""],
        "`\"clamped\"`, `\"sliding\"`",
        "the top and bottom edges: u_x = 0 there as well as u_y = ±ε₀L_y/2, so the strip holds \
         all of W and cracks run from W/Γ0 = 1; or zero shear traction (SPEC §4 as written), \
         where the strip contracts along x from its free left edge and holds ≈ 0.77 W \
         (docs/validation.md)",
    ),
    key(
        &["mass_scaling"],
        &["true"],
        "bool",
        "give light nodes of stiffening broken cells the mass their Δt needs",
    ),
    key(
        &["relax_time"],
        &["0.0"],
        "[0, 1e4], ξ/c_s",
        "damped relaxation with φ frozen before t = 0",
    ),
    key(
        &["treadmill"],
        &["true"],
        "bool",
        "keep the tip at the box centre by dropping and appending columns",
    ),
    key(
        &["freeze_phi"],
        &["false"],
        "bool",
        "elastodynamics only (tests of the mechanical scheme)",
    ),
    key(
        &["energy_growth_tol"],
        &["0.2"],
        "> 0",
        "growth of the total energy within 50 ξ/c_s, relative to the initial total, that counts \
         as a blow-up",
    ),
];

/// The keys of the `[observe]` table: what is measured, how often, and when a run ends early.
pub const OBSERVE: &[Key] = &[
    key(
        &["tip_every"],
        &["10"],
        "[1, 100000], steps",
        "steps between tip measurements (also the treadmill's cadence)",
    ),
    key(
        &["v_window"],
        &["2.0"],
        "(0, 1000], ξ/c_s",
        "window of the backward difference that smooths v = dx_tip/dt",
    ),
    key(
        &["split_every"],
        &["5.0"],
        "[0, 1e6], ξ/c_s",
        "time between looks for tip splitting in the φ field; 0 = at the end only",
    ),
    key(
        &["stop_after_split"],
        &["20.0"],
        "[0, 1e6], ξ/c_s",
        "the run ends this long after the split check first sees a tip-split: its class and \
         measurements come from the crack before the split; 0 = run on to t_end",
    ),
    key(
        &["stop_at_grip"],
        &["1.0"],
        "[0, 1e6], ξ",
        "the run ends when broken material (φ < ½) comes this close to the top or bottom edge: \
         the crack has cut the strip, and left to run on it follows the grip and fails; 0 = run on",
    ),
    key(
        &["band_margin"],
        &["3.0"],
        "(0, 100], ξ",
        "graded rows: the run ends when broken material (φ < ½) comes this close to the fine \
         band's edge, with a reason naming the band (the cells beyond are coarser than h)",
    ),
    key(
        &["ell_every"],
        &["2.0"],
        "[0, 1e6], ξ/c_s",
        "time between samples of ℓ over the final window; 0 = no ℓ",
    ),
    key(
        &["ell_radius", "ell_seed_radius"],
        &["50.0", "2.0"],
        "(0, 1e4]; (0, ell_radius], ξ",
        "half-side of the square around the tip where ℓ's nonlinear region is sought, and the \
         radius within which it must start",
    ),
    key(
        &["ell_phi_min"],
        &["0.5"],
        "[0.5, 1)",
        "least φ counted as intact for ℓ",
    ),
];

/// The keys of the `[classify]` table: the trace analysis's and the classifier's thresholds,
/// each stored with the result.
pub const CLASSIFY: &[Key] = &[
    key(
        &["window_fraction"],
        &["0.25"],
        "(0, 1]",
        "the final window as a fraction of the run's time: v_steady, Γ, ℓ and the amplitude \
         that tells straight from inconclusive are taken over it; an oscillation counts wherever \
         it ran after the start-up transient",
    ),
    key(
        &["v_arrest"],
        &["0.05"],
        "[0, 1), c_s",
        "mean speed over the final window below which a crack is `arrested`",
    ),
    key(
        &["min_window_distance"],
        &["26.0"],
        "≥ 0, ξ",
        "least advance over the final window to tell straight from oscillatory (twice the \
         paper's smallest wavelength); less is `inconclusive`",
    ),
    key(
        &["amp_threshold"],
        &["0.5"],
        "> 0, ξ",
        "amplitude (half peak to peak of the detrended y_tip) above which a crack is not straight",
    ),
    key(
        &["hysteresis_fraction"],
        &["0.5"],
        "(0, 1]",
        "half-width of the band a crossing of the mean path must clear, as a fraction of \
         amp_threshold",
    ),
    key(
        &["min_periods", "min_periods_wavelength"],
        &["2.0", "1.0"],
        "[0.5, 1000]",
        "least periods of y_tip(x_tip) for `oscillatory`, and for a wavelength to be reported",
    ),
    key(
        &["gap_factor"],
        &["1.6"],
        "(1, 10]",
        "the chain of crossings that makes an oscillation breaks where a half-period differs from \
         the median by more than this factor; the onset is the chain's start",
    ),
    key(
        &["min_branch_length"],
        &["5.0"],
        "≥ 0, ξ",
        "least length of each branch of a split, along x from the split point",
    ),
    key(
        &["asymmetric_min_periods"],
        &["2.0"],
        "[0, 1000]",
        "least periods before a split for it to count as `asymmetric` (after oscillations), as \
         many as `oscillatory` needs; a single swing of a drifting path is a wander. Stored \
         scenes of before 0.4.0 hold 1",
    ),
];

/// The tables in order, with the header a scene file gives each (`None` for the top level).
const TABLES: [(Option<&str>, &[Key]); 3] = [
    (None, TOP),
    (Some("observe"), OBSERVE),
    (Some("classify"), CLASSIFY),
];

const UNITS: &str = "Units: lengths in ξ, times in ξ/c_s, energy densities in μ, speeds in c_s \
                     (μ = ρ = ξ = c_s = 1). Unknown keys are refused.";

/// `key = default` for every name of a row, as it is written in a scene file.
fn assignments(k: &Key) -> String {
    k.names
        .iter()
        .zip(k.defaults)
        .map(|(n, d)| format!("{n} = {d}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Greedy word wrap of `text` to `width` columns, each line prefixed by `indent`.
fn wrap(text: &str, indent: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty()
            && indent.chars().count() + line.chars().count() + 1 + word.chars().count() > width
        {
            out.push_str(indent);
            out.push_str(&line);
            out.push('\n');
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        out.push_str(indent);
        out.push_str(&line);
        out.push('\n');
    }
    out
}

/// The key table as plain text for `pfrac run --help`: each key with its default as a scene
/// file writes it, then its meaning and range, indented.
pub fn help_text() -> String {
    let mut s = wrap(&format!("Scene keys (TOML). {UNITS}"), "", 96);
    for (table, keys) in TABLES {
        s.push('\n');
        if let Some(t) = table {
            s.push_str(&format!("[{t}]\n"));
        }
        for k in keys {
            s.push_str(&format!("  {}\n", assignments(k)));
            let meaning = k.meaning.replace('`', "");
            let mut chars = meaning.chars();
            // Greek symbols keep their case (φ, not Φ).
            let first = chars.next().map(|c| c.to_ascii_uppercase().to_string());
            let text = format!(
                "{}{}. Allowed: {}.",
                first.unwrap_or_default(),
                chars.as_str(),
                k.range.replace('`', "")
            );
            s.push_str(&wrap(&text, "      ", 96));
        }
    }
    s
}

/// docs/scene.md, whole (written by the test that checks it).
#[cfg(test)]
pub fn markdown() -> String {
    let mut s = String::from(
        "# Scene keys\n\n\
         <!-- Generated from crates/cli/src/scene_keys.rs, the source of `pfrac run --help`; \
         edit that file and regenerate with\n\
         \x20    PFRAC_WRITE_DOCS=1 cargo test --release --workspace -- scene_keys -->\n\n\
         A scene is a TOML file; every key has a default, so an empty file is a scene. \
         `pfrac run SCENE --out DIR` writes the scene as run, every default filled in, to \
         `DIR/scene.toml`; `--set key=value` overrides a key (`--set observe.tip_every=5`). \
         Changed defaults and the upgrades that carry old stores are in CHANGELOG.md.\n\n",
    );
    s.push_str(UNITS);
    s.push('\n');
    for (table, keys) in TABLES {
        s.push('\n');
        match table {
            None => s.push_str("## Top level\n\n"),
            Some(t) => s.push_str(&format!("## `[{t}]`\n\n")),
        }
        s.push_str("| key | default | range, unit | meaning |\n|---|---|---|---|\n");
        for k in keys {
            let names = k
                .names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let defaults = k
                .defaults
                .iter()
                .map(|d| format!("`{d}`"))
                .collect::<Vec<_>>()
                .join(", ");
            let cell = |t: &str| t.replace('|', "\\|");
            s.push_str(&format!(
                "| {names} | {defaults} | {} | {} |\n",
                cell(k.range),
                cell(k.meaning)
            ));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use pfrac_solver::Scene;

    /// A default as a TOML value; `a/b` is a fraction.
    fn value(d: &str) -> toml::Value {
        if let Some((a, b)) = d.split_once('/') {
            let (a, b): (f64, f64) = (a.parse().unwrap(), b.parse().unwrap());
            return toml::Value::Float(a / b);
        }
        let t: toml::Table = format!("v = {d}")
            .parse()
            .expect("a default is a TOML value");
        t["v"].clone()
    }

    #[test]
    fn every_default_here_is_the_solvers() {
        for (table, keys) in TABLES {
            for k in keys {
                assert_eq!(k.names.len(), k.defaults.len(), "{:?}", k.names);
                for (n, d) in k.names.iter().zip(k.defaults) {
                    let mut t = toml::Table::new();
                    let dotted = table.map_or(n.to_string(), |t| format!("{t}.{n}"));
                    match table {
                        None => t.insert(n.to_string(), value(d)),
                        Some(sub) => {
                            let mut inner = toml::Table::new();
                            inner.insert(n.to_string(), value(d));
                            t.insert(sub.to_string(), toml::Value::Table(inner))
                        }
                    };
                    let scene =
                        Scene::from_table(t).unwrap_or_else(|e| panic!("{dotted} = {d}: {e}"));
                    assert!(
                        scene == Scene::default(),
                        "{dotted}: the table's default {d} is not the solver's"
                    );
                }
            }
        }
    }

    #[test]
    fn every_key_the_solver_writes_is_here() {
        let written: toml::Table = Scene::default().to_toml().parse().unwrap();
        let names = |keys: &[Key]| -> Vec<&str> {
            keys.iter().flat_map(|k| k.names.iter().copied()).collect()
        };
        for (key, v) in &written {
            match (key.as_str(), v) {
                ("schema_version", _) => {}
                (t @ ("observe" | "classify"), toml::Value::Table(sub)) => {
                    let here = if t == "observe" {
                        names(OBSERVE)
                    } else {
                        names(CLASSIFY)
                    };
                    for k in sub.keys() {
                        assert!(
                            here.contains(&k.as_str()),
                            "{t}.{k} is missing from the table"
                        );
                    }
                }
                (k, _) => assert!(names(TOP).contains(&k), "{k} is missing from the table"),
            }
        }
    }

    #[test]
    fn scene_keys_doc_is_generated_from_this_table() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/scene.md");
        let want = markdown();
        if std::env::var_os("PFRAC_WRITE_DOCS").is_some() {
            std::fs::write(&path, &want).unwrap();
        }
        let have = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            have == want,
            "docs/scene.md differs from crates/cli/src/scene_keys.rs; regenerate it with \
             `PFRAC_WRITE_DOCS=1 cargo test --release --workspace -- scene_keys`"
        );
    }

    #[test]
    fn help_lines_fit_a_terminal() {
        for line in help_text().lines() {
            assert!(line.chars().count() <= 100, "too long for --help: {line}");
        }
    }
}
