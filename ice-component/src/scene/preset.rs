//! Presets of a coupled scene: `[model] preset = "fast" | "balanced" | "accurate"` sets the
//! numerical choices the speed/accuracy study (`seaice study speed-accuracy`,
//! docs/speed-accuracy.md) measured, each with its cost and error there. A key the scene
//! writes itself wins over its preset's value.
//!
//! | key | fast | balanced | accurate |
//! |---|---|---|---|
//! | `ice.spacing_m` | 4000 | 2000 | 1000 |
//! | `thermodynamics.layers` | 2 | 5 | 10 |
//! | `model.thermo_dt_s` | the coupling interval | 600 | 600 |
//! | `dynamics.shear_modulus`, `dynamics.bulk_modulus` (Pa) | 2.5e5 | 5e5 | 1e6 |
//! | `dynamics.kernel`, `dynamics.kernel_cutoff` | Gaussian, 2.5 h | Gaussian, 3 h | Gaussian, 3 h |

/// The presets' names.
pub const NAMES: &[&str] = &["fast", "balanced", "accurate"];

/// The keys a preset sets (dotted).
pub const KEYS: &[&str] = &[
    "ice.spacing_m",
    "thermodynamics.layers",
    "model.thermo_dt_s",
    "dynamics.shear_modulus",
    "dynamics.bulk_modulus",
    "dynamics.kernel",
    "dynamics.kernel_cutoff",
];

/// One preset's values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Preset {
    /// Its name.
    pub name: &'static str,
    /// Particle spacing, m.
    pub spacing_m: f64,
    /// Layers of each column (0: the zero-layer model).
    pub layers: i64,
    /// The column step, s (`f64::INFINITY`: every coupling step).
    pub thermo_dt_s: f64,
    /// The elastic moduli K_b = G, Pa.
    pub moduli_pa: f64,
    /// The Gaussian kernel's cutoff, smoothing lengths.
    pub kernel_cutoff: f64,
}

/// The presets.
pub const PRESETS: [Preset; 3] = [
    Preset {
        name: "fast",
        spacing_m: 4000.0,
        layers: 2,
        thermo_dt_s: f64::INFINITY,
        moduli_pa: 2.5e5,
        kernel_cutoff: 2.5,
    },
    Preset {
        name: "balanced",
        spacing_m: 2000.0,
        layers: 5,
        thermo_dt_s: 600.0,
        moduli_pa: 5.0e5,
        kernel_cutoff: 3.0,
    },
    Preset {
        name: "accurate",
        spacing_m: 1000.0,
        layers: 10,
        thermo_dt_s: 600.0,
        moduli_pa: 1.0e6,
        kernel_cutoff: 3.0,
    },
];

/// The preset of that name.
pub fn find(name: &str) -> Option<Preset> {
    PRESETS.iter().copied().find(|p| p.name == name)
}

fn get<'a>(t: &'a toml::Table, dotted: &str) -> Option<&'a toml::Value> {
    let mut parts = dotted.split('.');
    let first = t.get(parts.next()?)?;
    parts.try_fold(first, |v, p| v.get(p))
}

fn put(t: &mut toml::Table, dotted: &str, v: toml::Value) {
    let (table, key) = dotted.split_once('.').unwrap_or(("", dotted));
    let inner = t
        .entry(table.to_owned())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    if let toml::Value::Table(inner) = inner {
        inner.entry(key.to_owned()).or_insert(v);
    }
}

impl Preset {
    /// Sets the preset's keys the scene does not set itself. The column step is capped at the
    /// coupling interval (the scene's, or the default).
    pub fn apply(&self, t: &mut toml::Table) {
        let coupling = get(t, "coupling.interval_s")
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .unwrap_or(super::coupled::DEFAULT_COUPLING_S);
        put(t, "ice.spacing_m", toml::Value::Float(self.spacing_m));
        put(
            t,
            "thermodynamics.layers",
            toml::Value::Integer(self.layers),
        );
        put(
            t,
            "model.thermo_dt_s",
            toml::Value::Float(self.thermo_dt_s.min(coupling)),
        );
        put(
            t,
            "dynamics.shear_modulus",
            toml::Value::Float(self.moduli_pa),
        );
        put(
            t,
            "dynamics.bulk_modulus",
            toml::Value::Float(self.moduli_pa),
        );
        let gaussian = get(t, "dynamics.kernel").is_none_or(|k| k.as_str() == Some("gaussian"));
        if gaussian {
            put(
                t,
                "dynamics.kernel_cutoff",
                toml::Value::Float(self.kernel_cutoff),
            );
        }
    }

    /// One line naming what it set.
    pub fn describe(&self) -> String {
        format!(
            "preset \"{}\": {} m particles, {} layers, columns every {}, K = G = {:.2e} Pa, Gaussian cut at {} h (keys the scene sets win)",
            self.name,
            self.spacing_m,
            self.layers,
            if self.thermo_dt_s.is_finite() {
                format!("{} s", self.thermo_dt_s)
            } else {
                "coupling step".into()
            },
            self.moduli_pa,
            self.kernel_cutoff
        )
    }
}
