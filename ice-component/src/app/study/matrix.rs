//! The study's matrix: each run is the base scene with a few keys set (one axis varied at a
//! time from the base, plus the presets and the reference), written as its own scene file.

use std::path::{Path, PathBuf};

use interfaces::Backend;

/// One key of a scene file set (`Some`) or removed (`None`), dotted: `ice.spacing_m`.
pub type Set = (&'static str, Option<toml::Value>);

/// One run of the study.
#[derive(Clone, Debug)]
pub struct Variant {
    /// Short unique name, used for its folder: `spacing-1000`.
    pub name: String,
    /// The axis it varies (`reference`, `base`, `preset`, `spacing`, ...).
    pub axis: &'static str,
    /// The value on that axis as the table shows it: `1 km`.
    pub label: String,
    /// The keys set on the base scene.
    pub sets: Vec<Set>,
    /// The transport of the run.
    pub transport: Backend,
    /// The ice's worker threads (`RAYON_NUM_THREADS`; `None`: one per core).
    pub threads: Option<usize>,
    /// The run's longest wait for a message, s (`seaice run --timeout`; `None`: its default).
    pub timeout_s: Option<f64>,
}

/// A float value to set.
pub(crate) fn f(v: f64) -> Option<toml::Value> {
    Some(toml::Value::Float(v))
}
fn i(v: i64) -> Option<toml::Value> {
    Some(toml::Value::Integer(v))
}
fn s(v: &str) -> Option<toml::Value> {
    Some(toml::Value::String(v.to_owned()))
}
fn b(v: bool) -> Option<toml::Value> {
    Some(toml::Value::Boolean(v))
}

/// A run over the in-process transport.
pub(crate) fn variant(axis: &'static str, name: String, label: String, sets: Vec<Set>) -> Variant {
    Variant {
        name,
        axis,
        label,
        sets,
        transport: Backend::InProcess,
        threads: None,
        timeout_s: None,
    }
}

/// The reference: the finest affordable run (named in the table): 1 km particles (`quick`:
/// 2 km), 20 layers, the columns stepped every dynamics step, coupling every 10 min, the stiff
/// moduli and the Gaussian cut at 3 h.
pub fn reference(quick: bool, dt_s: f64) -> Variant {
    variant(
        "reference",
        "reference".into(),
        if quick {
            "2 km; 20 layers; thermo every step; coupling 10 min; K = G = 1 MPa"
        } else {
            "1 km; 20 layers; thermo every step; coupling 10 min; K = G = 1 MPa"
        }
        .into(),
        vec![
            ("model.preset", None),
            ("ice.spacing_m", f(if quick { 2000.0 } else { 1000.0 })),
            ("thermodynamics.layers", i(20)),
            ("model.thermo_dt_s", f(dt_s)),
            ("coupling.interval_s", f(600.0)),
            ("dynamics.shear_modulus", f(1.0e6)),
            ("dynamics.bulk_modulus", f(1.0e6)),
            ("dynamics.kernel", s("gaussian")),
            ("dynamics.kernel_cutoff", f(3.0)),
        ],
    )
}

/// The matrix: the reference, the base scene as it is, the three presets, then one axis at a
/// time from the base. `quick` is the reduced matrix CI runs (a few hours of model time on a
/// coarser lattice; see [`super::StudyOptions`]).
pub fn matrix(quick: bool, dt_s: f64) -> Vec<Variant> {
    let mut v = vec![reference(quick, dt_s)];
    v.push(variant(
        "base",
        "base".into(),
        "the scene as it is".into(),
        vec![],
    ));
    for p in crate::scene::preset::NAMES {
        v.push(variant(
            "preset",
            format!("preset-{p}"),
            (*p).into(),
            vec![("model.preset", s(p))]
                .into_iter()
                .chain(preset_clears())
                .collect(),
        ));
    }
    let spacings: &[f64] = if quick {
        &[8000.0, 4000.0]
    } else {
        &[4000.0, 1000.0]
    };
    for &sp in spacings {
        v.push(variant(
            "spacing",
            format!("spacing-{sp}"),
            format!("{} km", sp / 1000.0),
            vec![("ice.spacing_m", f(sp))],
        ));
    }
    let layers: &[i64] = if quick { &[0, 2] } else { &[0, 1, 2, 5, 20] };
    for &n in layers {
        v.push(variant(
            "layers",
            format!("layers-{n}"),
            if n == 0 {
                "zero-layer".into()
            } else {
                format!("{n} layers")
            },
            vec![("thermodynamics.layers", i(n))],
        ));
    }
    if quick {
        v.push(transport(Backend::Iceoryx2));
        return v;
    }
    // The dynamics step, sub-cycled (the step the columns and the forcing see; the SPH takes
    // sub-steps inside it as its limits need), and without sub-cycling.
    for dt in [10.0, 20.0, 120.0, 600.0] {
        v.push(variant(
            "dt (sub-cycled)",
            format!("dt-{dt}"),
            format!("{dt} s"),
            vec![("scene.dt_s", f(dt))],
        ));
    }
    for dt in [10.0, 20.0, 40.0] {
        v.push(variant(
            "dt (no sub-cycling)",
            format!("dt-{dt}-single"),
            format!("{dt} s"),
            vec![("scene.dt_s", f(dt)), ("dynamics.subcycle", b(false))],
        ));
    }
    for (t, label) in [
        (40.0, "every step (40 s)"),
        (3600.0, "every coupling step (1 h)"),
    ] {
        v.push(variant(
            "thermo step",
            format!("thermo-{t}"),
            label.into(),
            vec![("model.thermo_dt_s", f(t))],
        ));
    }
    for c in [2.0, 2.5] {
        v.push(variant(
            "kernel",
            format!("gaussian-{c}"),
            format!("Gaussian cut at {c} h"),
            vec![
                ("dynamics.kernel", s("gaussian")),
                ("dynamics.kernel_cutoff", f(c)),
            ],
        ));
    }
    v.push(variant(
        "kernel",
        "wendland".into(),
        "Wendland C2 (support 2 h)".into(),
        vec![
            ("dynamics.kernel", s("wendland_c2")),
            ("dynamics.kernel_cutoff", None),
        ],
    ));
    for c in [600.0, 1800.0, 10800.0] {
        let mut sets = vec![("coupling.interval_s", f(c))];
        if c > 3600.0 {
            sets.push(("scene.output_interval_s", f(c)));
        }
        v.push(variant(
            "coupling interval",
            format!("coupling-{c}"),
            format!("{} min", c / 60.0),
            sets,
        ));
    }
    for m in [2.5e5, 5.0e5] {
        v.push(variant(
            "moduli",
            format!("moduli-{m}"),
            format!("K = G = {} MPa", m / 1e6),
            vec![
                ("dynamics.shear_modulus", f(m)),
                ("dynamics.bulk_modulus", f(m)),
            ],
        ));
    }
    v.push(transport(Backend::Iceoryx2));
    v.push(transport(Backend::Zenoh));
    v
}

/// A preset run takes the keys a preset sets out of the base scene, so the preset decides them.
fn preset_clears() -> Vec<Set> {
    crate::scene::preset::KEYS
        .iter()
        .map(|k| (*k, None))
        .collect()
}

fn transport(t: Backend) -> Variant {
    Variant {
        transport: t,
        ..variant(
            "transport",
            format!("transport-{}", t.as_str()),
            t.as_str().into(),
            vec![],
        )
    }
}

/// Sets (or removes) a dotted key in a TOML table, creating the tables on its way.
pub fn set_key(table: &mut toml::Table, dotted: &str, value: Option<toml::Value>) {
    let mut parts: Vec<&str> = dotted.split('.').collect();
    let Some(last) = parts.pop() else {
        return;
    };
    let mut t = table;
    for p in parts {
        let entry = t
            .entry(p.to_owned())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        let toml::Value::Table(inner) = entry else {
            return;
        };
        t = inner;
    }
    match value {
        Some(v) => {
            t.insert(last.to_owned(), v);
        }
        None => {
            t.remove(last);
        }
    }
}

/// Makes every string of the table that names an existing file relative to `base` absolute,
/// so the scene can be written elsewhere and still find its mask, coast and forcing files.
pub fn absolutise(value: &mut toml::Value, base: &Path) {
    match value {
        toml::Value::String(s) => {
            let p = PathBuf::from(s.as_str());
            if p.is_relative() && !s.is_empty() {
                let joined = base.join(&p);
                if joined.is_file()
                    && let Ok(abs) = joined.canonicalize()
                {
                    *s = abs.display().to_string();
                }
            }
        }
        toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| absolutise(v, base)),
        toml::Value::Array(a) => a.iter_mut().for_each(|v| absolutise(v, base)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_key_sets_creates_and_removes() {
        let mut t: toml::Table = toml::from_str("[ice]\nspacing_m = 2000.0\n").unwrap();
        set_key(&mut t, "ice.spacing_m", f(1000.0));
        set_key(&mut t, "coupling.interval_s", f(600.0));
        assert_eq!(t["ice"]["spacing_m"].as_float(), Some(1000.0));
        assert_eq!(t["coupling"]["interval_s"].as_float(), Some(600.0));
        set_key(&mut t, "ice.spacing_m", None);
        assert!(t["ice"].get("spacing_m").is_none());
    }

    #[test]
    fn names_are_unique_and_every_axis_differs_from_the_base() {
        for quick in [true, false] {
            let m = matrix(quick, 40.0);
            let mut names: Vec<&str> = m.iter().map(|v| v.name.as_str()).collect();
            names.sort_unstable();
            let n = names.len();
            names.dedup();
            assert_eq!(names.len(), n, "duplicate run names");
            for v in &m {
                // The CSV's cells before the error column stay unquoted.
                assert!(
                    !v.label.contains(',') && !v.name.contains(','),
                    "{}",
                    v.label
                );
                if v.axis != "base" {
                    assert!(
                        !v.sets.is_empty() || v.transport != Backend::InProcess,
                        "{} changes nothing",
                        v.name
                    );
                }
            }
        }
    }
}
