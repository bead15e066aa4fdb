//! The presets of a coupled scene (`[model] preset`): each sets the values its table documents
//! (scene::preset, docs/speed-accuracy.md), a key the scene writes wins, a misspelt preset is a
//! named error, and the default scene uses the recommended one.

mod common;

use ice_component::scene::coupled::{CoupledScene, parse_coupled_scene};
use ice_component::scene::preset::{KEYS, NAMES, PRESETS};
use ice_component::sph::KernelChoice;

/// The Liaodong Bay scene without any preset key, with `extra` dotted keys set.
fn scene_with(extra: &[(&str, toml::Value)]) -> Result<CoupledScene, String> {
    let path = common::repo().join("scenes/liaodong-bay.toml");
    let mut t: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for k in KEYS.iter().chain(&["model.preset"]) {
        let (table, key) = k.split_once('.').unwrap();
        if let Some(toml::Value::Table(inner)) = t.get_mut(table) {
            inner.remove(key);
        }
    }
    for (k, v) in extra {
        let (table, key) = k.split_once('.').unwrap();
        let inner = t
            .entry(table.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        inner
            .as_table_mut()
            .unwrap()
            .insert(key.to_owned(), v.clone());
    }
    parse_coupled_scene(&toml::to_string(&t).unwrap(), &path).map_err(|e| e.to_string())
}

fn preset(name: &str) -> (&'static str, toml::Value) {
    ("model.preset", toml::Value::String(name.into()))
}

#[test]
fn each_preset_sets_the_values_it_documents() {
    assert_eq!(NAMES.len(), PRESETS.len());
    for p in PRESETS {
        let s = scene_with(&[preset(p.name)]).unwrap();
        assert_eq!(s.preset.map(|q| q.name), Some(p.name));
        assert_eq!(s.settings.spacing_m, p.spacing_m, "{}", p.name);
        assert_eq!(s.thermo.layers as i64, p.layers, "{}", p.name);
        // The scene's coupling interval is 3600 s: "every coupling step" is 3600 s.
        assert_eq!(
            s.settings.thermo_dt_s,
            p.thermo_dt_s.min(3600.0),
            "{}",
            p.name
        );
        assert_eq!(s.dyn_params.shear_modulus, p.moduli_pa, "{}", p.name);
        assert_eq!(s.dyn_params.bulk_modulus, p.moduli_pa, "{}", p.name);
        assert_eq!(
            s.dyn_params.kernel,
            KernelChoice::Gaussian {
                cutoff: p.kernel_cutoff
            },
            "{}",
            p.name
        );
        // The lattice follows the spacing: fewer particles the coarser it is.
        assert!(!s.particles.is_empty());
    }
    let n = |name: &str| scene_with(&[preset(name)]).unwrap().particles.len() as f64;
    // Particles over the same ice cover scale as 1/spacing²: fast (4 km) against accurate
    // (1 km) is 1/16, within the lattice's edge effects (±15 %).
    let ratio = n("accurate") / n("fast");
    assert!((16.0 * 0.85..=16.0 * 1.15).contains(&ratio), "{ratio}");
}

#[test]
fn keys_the_scene_sets_win_over_its_preset() {
    let s = scene_with(&[
        preset("fast"),
        ("thermodynamics.layers", toml::Value::Integer(10)),
        ("ice.spacing_m", toml::Value::Float(3000.0)),
        ("dynamics.kernel", toml::Value::String("wendland_c2".into())),
    ])
    .unwrap();
    assert_eq!(s.thermo.layers, 10);
    assert_eq!(s.settings.spacing_m, 3000.0);
    // The preset's Gaussian cutoff is not forced onto a Wendland kernel (which refuses one).
    assert_eq!(s.dyn_params.kernel, KernelChoice::WendlandC2);
    // Its other keys still apply.
    assert_eq!(s.dyn_params.shear_modulus, PRESETS[0].moduli_pa);
    // "Every coupling step" follows the scene's coupling interval.
    let s = scene_with(&[
        preset("fast"),
        ("coupling.interval_s", toml::Value::Float(1800.0)),
    ])
    .unwrap();
    assert_eq!(s.settings.thermo_dt_s, 1800.0);
}

#[test]
fn a_misspelt_preset_or_a_missing_spacing_is_a_named_error() {
    let e = scene_with(&[preset("quick")]).unwrap_err();
    assert!(
        e.contains("model.preset = \"quick\"")
            && e.contains("\"fast\", \"balanced\" or \"accurate\""),
        "{e}"
    );
    let e = scene_with(&[]).unwrap_err();
    assert!(
        e.contains("ice.spacing_m") && e.contains("unless [model] preset"),
        "{e}"
    );
}

#[test]
fn the_default_scene_uses_the_recommended_preset() {
    let path = common::repo().join("scenes/liaodong-bay.toml");
    let s = parse_coupled_scene(&std::fs::read_to_string(&path).unwrap(), &path).unwrap();
    assert_eq!(s.preset.map(|p| p.name), Some("balanced"));
    // It sets none of the preset's keys itself: the preset decides them all.
    let t: toml::Table = toml::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for k in KEYS {
        let (table, key) = k.split_once('.').unwrap();
        assert!(
            t.get(table).and_then(|v| v.get(key)).is_none(),
            "{k} is set in the scene"
        );
    }
}

#[test]
fn seaice_check_says_which_preset_and_what_it_sets() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_seaice"))
        .args(["check", "scenes/liaodong-bay.toml"])
        .current_dir(common::repo())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The balanced preset's values as its table gives them (scene::preset::PRESETS).
    assert!(
        text.contains(
            "preset \"balanced\": 2000 m particles, 5 layers, columns every 600 s, K = G = 5.00e5 Pa, Gaussian cut at 3 h"
        ),
        "{text}"
    );
}
