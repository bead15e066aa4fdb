//! `seaice study stability`: the coupled run at its extremes (issue 14, item 4).
//!
//! 1. **The largest stable step per resolution.** For each particle spacing, the dynamics step
//!    is raised in a ladder from the elastic limit the model computes at t = 0 (cfl included)
//!    to 8 times it, and on over divisors of the hour up to the coupling interval while every
//!    step ends finite, without sub-cycling and with the limits not enforced
//!    (`dynamics.enforce_limits = false`), each run until it ends or stops with a named error
//!    (a non-finite particle value). The ladder stops at the first step that fails.
//! 2. **Scenarios**: a storm (30 m/s northerly for 6 h from the first hour), a cold snap
//!    (−30 °C throughout), a warm spell (+10 °C, 10 m/s, humid and overcast: thin ice melts
//!    out), a tide of 2 m/s (M2 amplitude) and a coupling interval of 6 h. Each must end with
//!    finite outputs and closed budgets, or stop with a named error.
//!
//! The weather of the first three is the station series of `scenes/jz20-2-weather.csv` with
//! the change applied, uniform over the grid (the atmosphere's `station` mode).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::matrix::{Variant, f, variant};
use super::{Row, StudyOptions};

/// The station series the scenarios change (the JZ20-2 column scene's synthetic weather).
const STATION_WEATHER: &str = include_str!("../../../../scenes/jz20-2-weather.csv");

/// The step ladder's factors on the computed limit.
const LADDER: [f64; 7] = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0];

/// Steps the ladder goes on to when 8 × the limit still ends finite, up to the hourly coupling
/// interval (from 900 s on the column step follows the dynamics step: it must be a multiple
/// of it).
const BEYOND: [f64; 5] = [600.0, 900.0, 1200.0, 1800.0, 3600.0];

/// Steps a ladder may take: the divisors of the column step (600 s) and so of the hourly
/// coupling.
const DIVISORS_OF_600: [f64; 24] = [
    1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 24.0, 25.0, 30.0, 40.0, 50.0, 60.0,
    75.0, 100.0, 120.0, 150.0, 200.0, 300.0, 600.0,
];

/// Bars a finished run's budgets must meet: the model's own (mass to round-off, each column's
/// energy to 1e-3 W/m²).
pub const MASS_BAR: f64 = 1e-10;
/// See [`MASS_BAR`], W m⁻².
pub const ENERGY_BAR: f64 = 1e-3;

/// The steps of the ladder for a computed limit `limit_s`: for each factor, the largest
/// divisor of 600 s not above factor × limit (each once).
pub fn ladder(limit_s: f64) -> Vec<f64> {
    let mut v: Vec<f64> = LADDER
        .iter()
        .filter_map(|k| {
            DIVISORS_OF_600
                .iter()
                .copied()
                .rfind(|d| *d <= k * limit_s * (1.0 + 1e-9))
        })
        .collect();
    v.dedup();
    v
}

/// The steps after `last` that the ladder takes when every step up to it ended finite: the
/// next of [`BEYOND`] at least 1.5 × `last`, then each further one (at least 1.5 × the one
/// before).
pub fn beyond(last: f64) -> Vec<f64> {
    let mut v = Vec::new();
    let mut prev = last;
    for d in BEYOND {
        if d >= 1.5 * prev * (1.0 - 1e-9) {
            v.push(d);
            prev = d;
        }
    }
    v
}

/// The weather of a scenario: the station series with `change` applied to each row
/// (hours since the scene's start, wind m/s, t_air K, q kg/kg, cloud).
fn weather(station_csv: &str, start_s: f64, change: &dyn Fn(f64, &mut [f64; 4])) -> Result<String> {
    let mut out = String::from(
        "# Written by seaice study stability from scenes/jz20-2-weather.csv (SYNTHETIC).\n",
    );
    let mut header_seen = false;
    for line in station_csv.lines() {
        if line.starts_with('#') || line.trim().is_empty() {
            continue;
        }
        if !header_seen {
            header_seen = true;
            anyhow::ensure!(
                line.trim() == "time,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction",
                "the station weather's columns changed: {line}"
            );
            out += line;
            out.push('\n');
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        anyhow::ensure!(cells.len() == 5, "a station weather row: {line}");
        let t = crate::scene::time::parse_utc(cells[0]).map_err(anyhow::Error::msg)?;
        let mut v = [0.0; 4];
        for (k, c) in cells[1..].iter().enumerate() {
            v[k] = c
                .trim()
                .parse()
                .with_context(|| format!("a station weather row: {line}"))?;
        }
        change((t - start_s) / 3600.0, &mut v);
        let _ = writeln!(
            out,
            "{},{:.3},{:.3},{:.6},{:.3}",
            cells[0], v[0], v[1], v[2], v[3]
        );
    }
    Ok(out)
}

/// The scenarios, their weather files written into `dir`.
fn scenarios(dir: &Path, start_s: f64) -> Result<Vec<Variant>> {
    let station = STATION_WEATHER;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut v = vec![variant(
        "scenario",
        "base".into(),
        "the scene as it is".into(),
        vec![],
    )];
    type Change = Box<dyn Fn(f64, &mut [f64; 4])>;
    let changes: [(&str, &str, Change); 3] = [
        (
            "storm",
            "30 m/s northerly from hour 1 to hour 7",
            Box::new(|h, w| {
                if (1.0..=7.0).contains(&h) {
                    w[0] = 30.0;
                }
            }),
        ),
        (
            "cold-snap",
            "t_air = 243.15 K (−30 °C) throughout; q = 2.5e-4",
            Box::new(|_, w| {
                w[1] = 243.15;
                w[2] = 2.5e-4;
            }),
        ),
        (
            "warm-spell",
            "t_air = 283.15 K (+10 °C); 10 m/s; q = 6.5e-3; cloud 0.8",
            Box::new(|_, w| {
                *w = [10.0, 283.15, 6.5e-3, 0.8];
            }),
        ),
    ];
    for (name, label, change) in changes {
        let file = dir.join(format!("{name}.csv"));
        std::fs::write(&file, weather(station, start_s, &*change)?)
            .with_context(|| format!("writing {}", file.display()))?;
        let path = file.canonicalize().unwrap_or(file);
        v.push(variant(
            "scenario",
            name.into(),
            label.into(),
            vec![
                ("atmosphere", Some(toml::Value::Table(toml::Table::new()))),
                (
                    "atmosphere.mode",
                    Some(toml::Value::String("station".into())),
                ),
                (
                    "atmosphere.file",
                    Some(toml::Value::String(path.display().to_string())),
                ),
                ("atmosphere.grid_spacing_deg", f(0.25)),
            ],
        ));
    }
    v.push(variant(
        "scenario",
        "tide-2ms".into(),
        "M2 tide of 2 m/s".into(),
        vec![("ocean.tide_m2_amplitude_ms", f(2.0))],
    ));
    v.push(variant(
        "scenario",
        "coupling-6h".into(),
        "coupling every 6 h".into(),
        vec![
            ("coupling.interval_s", f(21_600.0)),
            ("scene.output_interval_s", f(21_600.0)),
        ],
    ));
    Ok(v)
}

/// One ladder run.
fn rung(spacing: f64, dt: f64) -> Variant {
    variant(
        "step ladder",
        format!("dt-{spacing}-{dt}"),
        format!("{} km; dt {dt} s", spacing / 1000.0),
        vec![
            ("ice.spacing_m", f(spacing)),
            ("scene.dt_s", f(dt)),
            ("model.thermo_dt_s", f(dt.max(600.0))),
            ("dynamics.subcycle", Some(toml::Value::Boolean(false))),
            ("dynamics.enforce_limits", Some(toml::Value::Boolean(false))),
        ],
    )
}

/// The limit the model computes at t = 0 for the base scene at `spacing`: its name and value.
fn computed_limit(base: &toml::Table, spacing: f64, path: &Path) -> Result<(&'static str, f64)> {
    let mut t = base.clone();
    super::matrix::set_key(&mut t, "ice.spacing_m", f(spacing));
    let text = toml::to_string(&t).context("a ladder scene")?;
    let s = crate::scene::coupled::parse_coupled_scene(&text, path)?;
    let lim = crate::dynamics::timestep::limits(
        &s.dyn_params,
        &s.particles,
        s.domain.mask.as_ref().map(|m| m.cell()),
    );
    Ok(lim.governing())
}

/// The verdict of a row: finished with finite outputs and closed budgets, or why not.
pub fn verdict(r: &Row) -> String {
    match &r.result {
        Ok(o) if o.mass_residual.abs() < MASS_BAR && o.energy_residual < ENERGY_BAR => {
            "finite, budgets closed".into()
        }
        Ok(o) => format!(
            "BUDGET NOT CLOSED: mass {:.1e}, energy {:.1e} W/m²",
            o.mass_residual, o.energy_residual
        ),
        Err(e) => format!("stopped: {e}"),
    }
}

/// Runs the stability study; writes `stability.md` and `stability.csv` into `out`.
pub fn run_stability(o: &StudyOptions) -> Result<Vec<Row>> {
    let p = super::prepare(o, 12)?;
    let mut rows = Vec::new();
    let mut ladder_rows: Vec<(f64, &'static str, f64, Vec<usize>)> = Vec::new();
    let spacings: &[f64] = if o.quick {
        &[4000.0]
    } else {
        &[4000.0, 2000.0, 1000.0]
    };
    for &sp in spacings {
        let (name, limit) = computed_limit(&p.base, sp, &p.scene_path)?;
        let mut mine = Vec::new();
        let mut steps = ladder(limit);
        if o.quick {
            steps.truncate(3);
        } else if let Some(&last) = steps.last() {
            // Past 8 × the limit up to the coupling interval; the ladder stops at the first
            // step that fails, so these run only if every factor up to 8 ended finite.
            steps.extend(beyond(last));
        }
        for dt in steps {
            let r = super::run_variants(o, &p, vec![rung(sp, dt)])?;
            let failed = r[0].result.is_err();
            mine.push(rows.len());
            rows.extend(r);
            if failed {
                break;
            }
        }
        ladder_rows.push((sp, name, limit, mine));
    }
    let scen = scenarios(&o.out.join("forcing"), p.scene.start_s)?;
    let first = rows.len();
    rows.extend(super::run_variants(o, &p, scen)?);
    let initial = p.scene.particles.len();
    let md = markdown(o, &p, &rows, &ladder_rows, first, initial);
    let path = o.out.join("stability.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    let path = o.out.join("stability.csv");
    std::fs::write(&path, csv(&rows)).with_context(|| format!("writing {}", path.display()))?;
    eprintln!(
        "study: wrote stability.md and stability.csv in {}",
        o.out.display()
    );
    Ok(rows)
}

/// The CSV columns.
pub const CSV_COLUMNS: [&str; 9] = [
    "name",
    "axis",
    "value",
    "verdict",
    "wall_s",
    "substeps",
    "particles",
    "mass_residual_rel",
    "energy_residual_w_m2",
];

fn csv(rows: &[Row]) -> String {
    let mut s = CSV_COLUMNS.join(",") + "\n";
    for r in rows {
        let v = &r.variant;
        let (sub, n, m, e) = match &r.result {
            Ok(o) => (
                o.substeps.to_string(),
                o.particles.to_string(),
                format!("{:.3e}", o.mass_residual),
                format!("{:.3e}", o.energy_residual),
            ),
            Err(_) => Default::default(),
        };
        let cells = [
            v.name.clone(),
            v.axis.into(),
            v.label.clone(),
            verdict(r),
            format!("{:.3}", r.wall_s),
            sub,
            n,
            m,
            e,
        ];
        s += &cells
            .iter()
            .map(|c| super::report::csv_cell(c))
            .collect::<Vec<_>>()
            .join(",");
        s.push('\n');
    }
    s
}

fn markdown(
    o: &StudyOptions,
    p: &super::Prepared,
    rows: &[Row],
    ladder_rows: &[(f64, &'static str, f64, Vec<usize>)],
    first_scenario: usize,
    initial: usize,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Stability study of `{}`{}, {} ({}).\n",
        p.scene_path.display(),
        match (o.quick, p.hours) {
            (true, Some(h)) => format!(" (quick, {h} h runs)"),
            (false, Some(h)) => format!(" ({h} h runs)"),
            (_, None) => String::new(),
        },
        super::now_utc(),
        super::report::machine()
    );
    s += "**Largest stable step per resolution** (no sub-cycling, limits not enforced; each run \
          until it ends or stops):\n\n";
    s += "| spacing | computed limit at t = 0 | steps run | largest that ended finite | ratio to the limit | first failure |\n";
    s += "|---|---|---|---:|---:|---|\n";
    for (sp, name, limit, idx) in ladder_rows {
        let ok: Vec<f64> = idx
            .iter()
            .filter(|&&k| rows[k].result.is_ok())
            .filter_map(|&k| step_of(&rows[k]))
            .collect();
        let fail = idx.iter().find(|&&k| rows[k].result.is_err());
        let largest = ok.iter().copied().fold(f64::NAN, f64::max);
        let _ = writeln!(
            s,
            "| {} km | {name} {limit:.1} s | {} | {} | {} | {} |",
            sp / 1000.0,
            idx.iter()
                .filter_map(|&k| step_of(&rows[k]).map(|d| format!("{d}")))
                .collect::<Vec<_>>()
                .join(", "),
            if largest.is_nan() {
                "none".into()
            } else {
                format!("{largest} s")
            },
            if largest.is_nan() {
                "–".into()
            } else {
                format!("{:.2}", largest / limit)
            },
            fail.map_or_else(
                || "none in the ladder".into(),
                |&k| format!(
                    "dt {} s: {}",
                    step_of(&rows[k]).unwrap_or(f64::NAN),
                    verdict(&rows[k]).replace('|', "/")
                )
            )
        );
    }
    s += "\n**Scenarios** (the scene as it is, one change each):\n\n";
    s += "| scenario | change | verdict | particles (start → end) | sub-steps | wall s | mass res. | energy res. W/m² |\n";
    s += "|---|---|---|---|---:|---:|---:|---:|\n";
    for r in &rows[first_scenario..] {
        let (n, sub, m, e) = match &r.result {
            Ok(o) => (
                format!("{initial} → {}", o.particles),
                o.substeps.to_string(),
                format!("{:.1e}", o.mass_residual),
                format!("{:.1e}", o.energy_residual),
            ),
            Err(_) => ("–".into(), "–".into(), "–".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {n} | {sub} | {:.1} | {m} | {e} |",
            r.variant.name,
            r.variant.label,
            verdict(r).replace('|', "/"),
            r.wall_s
        );
    }
    s
}

/// The dynamics step of a ladder row, s.
fn step_of(r: &Row) -> Option<f64> {
    r.variant
        .sets
        .iter()
        .find(|(k, _)| *k == "scene.dt_s")
        .and_then(|(_, v)| v.as_ref()?.as_float())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ladder_takes_divisors_of_600_up_to_eight_limits() {
        assert_eq!(
            ladder(30.3),
            vec![30.0, 40.0, 60.0, 75.0, 120.0, 150.0, 200.0]
        );
        assert_eq!(
            ladder(15.1),
            vec![15.0, 20.0, 30.0, 40.0, 60.0, 75.0, 120.0]
        );
        // A limit of exactly 60 s starts at 60 s.
        assert_eq!(ladder(60.0)[0], 60.0);
        // Beyond 8 limits: divisors of the hour, each at least 1.5 × the one before.
        assert_eq!(beyond(200.0), vec![600.0, 900.0, 1800.0, 3600.0]);
        assert_eq!(beyond(300.0), vec![600.0, 900.0, 1800.0, 3600.0]);
        assert_eq!(beyond(600.0), vec![900.0, 1800.0, 3600.0]);
        assert!(beyond(3600.0).is_empty());
    }

    #[test]
    fn a_scenario_changes_only_the_rows_it_names() {
        let csv = "# x\ntime,wind_m_s,t_air_k,q_air_kg_kg,cloud_fraction\n\
                   2000-01-24T00:00:00Z,4.0,260.0,0.001,0.3\n\
                   2000-01-24T02:00:00Z,5.0,261.0,0.001,0.3\n";
        let start = crate::scene::time::parse_utc("2000-01-24T00:00:00Z").unwrap();
        let w = weather(csv, start, &|h, w| {
            if h > 1.0 {
                w[0] = 30.0;
            }
        })
        .unwrap();
        assert!(w.contains("2000-01-24T00:00:00Z,4.000,260.000"), "{w}");
        assert!(w.contains("2000-01-24T02:00:00Z,30.000,261.000"), "{w}");
    }
}
