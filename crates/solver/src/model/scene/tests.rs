//! The scene's tests: parsing, defaults, ranges, the canonical form and its upgrades.

use super::*;

#[test]
fn defaults_round_trip_through_toml() {
    let s = Scene::default();
    let back = Scene::from_toml_with_sets(&s.to_toml(), &[]).unwrap();
    assert_eq!(s, back);
}

#[test]
fn a_neo_hookean_q1_form_always_holds_its_quadrature_and_the_others_never() {
    let exp = Scene::from_toml_with_sets("", &[]).unwrap();
    assert_eq!(exp.quadrature, Quadrature::Expanded);
    assert!(exp.expands());
    assert!(exp.canonical_json().contains("\"quadrature\":\"expanded\""));
    let gauss = Scene::from_toml_with_sets("quadrature = \"gauss\"\n", &[]).unwrap();
    assert!(!gauss.expands());
    assert!(gauss.canonical_json().contains("\"quadrature\":\"gauss\""));
    // Where it does not act, the scene is the Gauss one, identity and all.
    for other in ["linear", "saint-venant-kirchhoff", "truncated-neo-hookean"] {
        let law = format!("material=\"{other}\"");
        let e = Scene::from_toml_with_sets("", std::slice::from_ref(&law)).unwrap();
        let sets = [law, "quadrature=\"gauss\"".into()];
        let g = Scene::from_toml_with_sets("", &sets).unwrap();
        assert!(!e.expands());
        assert!(!e.canonical_json().contains("quadrature"), "{other}");
        assert_eq!(e.canonical_json(), g.canonical_json(), "{other}");
    }
    let p1 = "element = \"p1-alternating\"\n";
    let e = Scene::from_toml_with_sets(p1, &[]).unwrap();
    let g = Scene::from_toml_with_sets(&format!("{p1}quadrature = \"gauss\"\n"), &[]).unwrap();
    assert!(!e.expands());
    assert_eq!(e.canonical_json(), g.canonical_json());
}

#[test]
fn old_neo_hookean_q1_forms_without_quadrature_took_the_gauss_points() {
    // A stored NH Q1 form without the key was written when "gauss" was the default: it reads
    // as "gauss", never as the default. Forms of the other laws and of P1 never hold the key
    // and pass unchanged.
    let gauss = Scene::from_toml_with_sets("quadrature = \"gauss\"\n", &[]).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&gauss.canonical_json()).unwrap();
    assert!(old.as_object_mut().unwrap().remove("quadrature").is_some());
    let old = serde_json::to_string(&old).unwrap();
    assert_eq!(Scene::upgrade_canonical(&old), gauss.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), gauss);
    assert_ne!(
        Scene::upgrade_canonical(&old),
        Scene::default().canonical_json()
    );
    for sets in [
        vec!["material=\"saint-venant-kirchhoff\"".to_string()],
        vec!["material=\"linear\"".to_string()],
        vec!["element=\"p1-alternating\"".to_string()],
    ] {
        let json = Scene::from_toml_with_sets("", &sets)
            .unwrap()
            .canonical_json();
        assert_eq!(Scene::upgrade_canonical(&json), json, "{sets:?}");
    }
}

#[test]
fn the_default_element_stays_out_of_the_canonical_form() {
    // Stores made before `element` existed hash scenes without it; a Q1 scene must still
    // match them, and a P1 one must not.
    let q1 = Scene::default();
    assert!(!q1.canonical_json().contains("element"));
    let p1 = Scene::from_toml_with_sets("element = \"p1-alternating\"\n", &[]).unwrap();
    assert!(p1
        .canonical_json()
        .contains("\"element\":\"p1-alternating\""));
    assert_eq!(Scene::from_toml_with_sets(&p1.to_toml(), &[]).unwrap(), p1);
    let mixed = Scene::from_toml_with_sets("element = \"p1-alternating\"\nmass_mix = 0.5\n", &[]);
    assert!(mixed.unwrap_err().to_string().contains("mass_mix"));
}

#[test]
fn grips_are_always_in_the_canonical_form_and_old_forms_mean_sliding() {
    // A form without `grips` was written when it was left out at its then default, sliding;
    // the default is clamped, so such a form must read as sliding, never as the default.
    let clamped = Scene::default();
    assert_eq!(clamped.grips, Grips::Clamped);
    assert!(clamped.canonical_json().contains("\"grips\":\"clamped\""));
    let sliding = Scene::from_toml_with_sets("grips = \"sliding\"\n", &[]).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&sliding.canonical_json()).unwrap();
    old.as_object_mut().unwrap().remove("grips");
    let old = serde_json::to_string(&old).unwrap();
    assert!(!old.contains("grips"));
    assert_eq!(Scene::upgrade_canonical(&old), sliding.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), sliding);
    // Current forms pass through unchanged.
    for s in [&clamped, &sliding] {
        assert_eq!(
            Scene::upgrade_canonical(&s.canonical_json()),
            s.canonical_json()
        );
        assert_eq!(&Scene::from_canonical_json(&s.canonical_json()).unwrap(), s);
    }
}

#[test]
fn old_forms_without_stop_after_split_ran_on_after_a_split() {
    // A stored form without the key ran on to t_end after a split: it must read as 0 (run
    // on), never as the default.
    let now = Scene::default();
    assert_eq!(now.observe.stop_after_split, 20.0);
    let ran_on = Scene::from_toml_with_sets("[observe]\nstop_after_split = 0\n", &[]).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&ran_on.canonical_json()).unwrap();
    let o = old.get_mut("observe").unwrap().as_object_mut().unwrap();
    assert!(o.remove("stop_after_split").is_some());
    let old = serde_json::to_string(&old).unwrap();
    assert!(!old.contains("stop_after_split"));
    assert_eq!(Scene::upgrade_canonical(&old), ran_on.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), ran_on);
    assert_ne!(Scene::upgrade_canonical(&old), now.canonical_json());
    // A form older still (no grips either) gets both.
    let mut older: serde_json::Value = serde_json::from_str(&old).unwrap();
    older.as_object_mut().unwrap().remove("grips");
    let older = Scene::from_canonical_json(&serde_json::to_string(&older).unwrap()).unwrap();
    assert_eq!(
        (older.grips, older.observe.stop_after_split),
        (Grips::Sliding, 0.0)
    );
    let e = Scene::from_toml_with_sets("[observe]\nstop_after_split = -1\n", &[]).unwrap_err();
    assert!(e.to_string().contains("observe.stop_after_split"), "{e}");
}

#[test]
fn old_forms_without_stop_at_grip_ran_on_past_a_crack_at_a_grip() {
    // A stored form without the key ran on after its crack reached a grip: it reads as 0,
    // never as the default (1 ξ).
    assert_eq!(Scene::default().observe.stop_at_grip, 1.0);
    let ran_on = Scene::from_toml_with_sets("[observe]\nstop_at_grip = 0\n", &[]).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&ran_on.canonical_json()).unwrap();
    let o = old.get_mut("observe").unwrap().as_object_mut().unwrap();
    assert!(o.remove("stop_at_grip").is_some());
    let old = serde_json::to_string(&old).unwrap();
    assert_eq!(Scene::upgrade_canonical(&old), ran_on.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), ran_on);
    let e = Scene::from_toml_with_sets("[observe]\nstop_at_grip = -2\n", &[]).unwrap_err();
    assert!(e.to_string().contains("observe.stop_at_grip"), "{e}");
}

#[test]
fn old_svk_forms_ran_the_bare_law_and_other_laws_never_hold_the_barrier() {
    // A stored SVK form without the key ran the bare law: it reads as 0, never as the default
    // J_b = 0.6. The other laws ignore the key, so their identities leave it out.
    let svk = ["material=\"saint-venant-kirchhoff\"".to_string()];
    assert_eq!(
        Scene::from_toml_with_sets("", &svk).unwrap().svk_j_barrier,
        0.6
    );
    let bare = Scene::from_toml_with_sets("svk_j_barrier = 0\n", &svk).unwrap();
    let mut old: serde_json::Value = serde_json::from_str(&bare.canonical_json()).unwrap();
    assert!(old
        .as_object_mut()
        .unwrap()
        .remove("svk_j_barrier")
        .is_some());
    let old = serde_json::to_string(&old).unwrap();
    assert_eq!(Scene::upgrade_canonical(&old), bare.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), bare);
    for kind in MaterialKind::ALL {
        let mut s = Scene {
            material: kind,
            ..Scene::default()
        };
        let json = s.canonical_json();
        let svk = kind == MaterialKind::SaintVenantKirchhoff;
        assert_eq!(
            json.contains("\"svk_j_barrier\":0.6"),
            svk,
            "{kind}: {json}"
        );
        assert_eq!(Scene::upgrade_canonical(&json), json, "{kind}");
        s.svk_j_barrier = 0.3;
        assert_eq!(s.canonical_json() == json, !svk, "{kind}");
    }
    let e = Scene::from_toml_with_sets("svk_j_barrier = 1.2\n", &svk).unwrap_err();
    assert!(e.to_string().contains("svk_j_barrier"), "{e}");
}

#[test]
fn old_tnh_forms_ran_the_mirror_and_other_laws_never_hold_the_inversion() {
    // A stored TNH form without the key counted inverted cells as their mirror images: it
    // reads as "mirror", never as the default "signed". Only TNH's identity holds the key.
    use crate::model::material::TnhInversion;
    let tnh = ["material=\"tnh\"".to_string()];
    let now = Scene::from_toml_with_sets("", &tnh).unwrap();
    assert_eq!(now.tnh_inversion, TnhInversion::Signed);
    let mirror = Scene::from_toml_with_sets("tnh_inversion = \"mirror\"\n", &tnh).unwrap();
    assert_ne!(mirror.canonical_json(), now.canonical_json());
    let mut old: serde_json::Value = serde_json::from_str(&mirror.canonical_json()).unwrap();
    assert_eq!(
        old.as_object_mut().unwrap().remove("tnh_inversion"),
        Some(serde_json::json!("mirror"))
    );
    let old = serde_json::to_string(&old).unwrap();
    assert_eq!(Scene::upgrade_canonical(&old), mirror.canonical_json());
    assert_eq!(Scene::from_canonical_json(&old).unwrap(), mirror);
    for kind in MaterialKind::ALL {
        let s = Scene {
            material: kind,
            tnh_inversion: TnhInversion::Mirror,
            ..Scene::default()
        };
        let holds = kind == MaterialKind::TruncatedNeoHookean;
        assert_eq!(
            s.canonical_json().contains("tnh_inversion"),
            holds,
            "{kind}"
        );
        let default = Scene {
            material: kind,
            ..Scene::default()
        };
        assert_eq!(
            s.canonical_json() == default.canonical_json(),
            !holds,
            "{kind}"
        );
    }
    let e = Scene::from_toml_with_sets("tnh_inversion = \"abs\"\n", &tnh).unwrap_err();
    assert!(e.to_string().contains("tnh_inversion"), "{e}");
}

#[test]
fn the_kink_length_is_checked_only_when_there_is_a_kink() {
    // A 1 ξ seed cannot hold the default 5 ξ kink; without a kink that is no error.
    let short = ["lx=30".to_string(), "seed_length=0.0333".to_string()];
    assert!(Scene::from_toml_with_sets("", &short).is_ok());
    let kinked: Vec<String> = short
        .iter()
        .cloned()
        .chain(["seed_kink_angle=20".into()])
        .collect();
    let e = Scene::from_toml_with_sets("", &kinked).unwrap_err();
    assert!(e.to_string().contains("seed_kink_length"), "{e}");
}

#[test]
fn unknown_key_is_refused_by_name() {
    let e = Scene::from_toml_with_sets("lxx = 3\n", &[]).unwrap_err();
    assert!(e.to_string().contains("lxx"), "{e}");
}

#[test]
fn sets_override_and_number_spellings_agree() {
    let a = Scene::from_toml_with_sets("", &["material=svk".into()]).unwrap();
    assert!(a
        .to_toml()
        .contains("material = \"saint-venant-kirchhoff\""));
    let a = Scene::from_toml_with_sets("", &["t_end=3e2".into()]).unwrap();
    let b = Scene::from_toml_with_sets("t_end = 300\n", &[]).unwrap();
    assert_eq!(a.canonical_json(), b.canonical_json());
    let c = Scene::from_toml_with_sets("", &["dt=0.05".into()]).unwrap();
    assert_eq!(c.dt, Dt::Fixed(0.05));
    let d = Scene::from_toml_with_sets("dt = \"auto\"", &[]).unwrap();
    assert_eq!(d.dt, Dt::default());
}

#[test]
fn out_of_range_names_key_and_range() {
    for (set, key) in [
        ("e_c=0", "e_c"),
        ("w_over_gamma0=-1", "w_over_gamma0"),
        ("lx=2", "lx"),
        ("h=1.0", "h"),
        ("beta=0", "beta"),
    ] {
        let e = Scene::from_toml_with_sets("", &[set.into()]).unwrap_err();
        match &e {
            SceneError::OutOfRange { key: k, .. } => assert_eq!(*k, key),
            other => panic!("{set}: {other}"),
        }
    }
    let e = Scene::from_toml_with_sets("material = \"rubber\"", &[]).unwrap_err();
    assert!(e.to_string().contains("rubber"), "{e}");
}

#[test]
fn grading_keys_stay_out_of_the_canonical_form_at_their_defaults_and_are_range_checked() {
    let c = Scene::default().canonical_json();
    for k in ["fine_band", "h_far", "grading", "band_margin"] {
        assert!(!c.contains(k), "{k} in {c}");
    }
    let sets = |extra: &[&str]| -> Result<Scene, SceneError> {
        let v: Vec<String> = ["ly=40", "h_far=1", "fine_band=8"]
            .iter()
            .chain(extra)
            .map(|s| s.to_string())
            .collect();
        Scene::from_toml_with_sets("", &v)
    };
    let graded = sets(&[]).unwrap();
    assert!(graded.graded());
    let c = graded.canonical_json();
    assert!(
        c.contains("\"h_far\":1.0") && c.contains("\"fine_band\":8.0"),
        "{c}"
    );
    assert!(!c.contains("grading"), "{c}");
    let rows = graded.graded_rows().unwrap();
    assert_eq!(
        crate::model::setup::Setup::new(&graded).unwrap().ny,
        rows.len()
    );
    for (extra, key) in [
        (&["grading=1.3"][..], "grading ="),
        (&["grading=1"][..], "grading ="),
        (&["h_far=0.1"][..], "h_far ="),
        (&["h_far=3"][..], "h_far ="),
        (&["fine_band=2"][..], "fine_band ="),
        (&["fine_band=17"][..], "fine_band ="),
        (&["element=\"p1-alternating\""][..], "element ="),
        (&["mass_mix=0.5"][..], "mass_mix ="),
        (&["observe.band_margin=0"][..], "observe.band_margin ="),
    ] {
        let e = sets(extra).unwrap_err().to_string();
        assert!(e.starts_with(key), "{extra:?}: {e}");
    }
}
