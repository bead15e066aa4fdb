//! The study's table (`results.csv`, `results.md`) and its plot (`pareto.png`: the error in
//! N h against the wall time, every run, with the Pareto front drawn through the runs no other
//! run beats on both).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;

use super::Row;

/// Errors below this are drawn at it on the plot's log axis (a run identical to the reference
/// has error 0), m.
pub const PLOT_FLOOR_M: f64 = 1e-6;

/// What the table says of how it was made.
#[derive(Clone, Debug)]
pub struct Header {
    /// The base scene.
    pub scene: String,
    /// The reduced matrix.
    pub quick: bool,
    /// Model hours of each run (`None`: the whole scene).
    pub hours: Option<u64>,
    /// The machine.
    pub machine: String,
    /// When.
    pub date_utc: String,
}

/// The CPU, its count and the memory, from `/proc`.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism().map_or(0, std::num::NonZero::get);
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or_else(|| "?".into(), |kb| format!("{:.0}", kb / 1024.0 / 1024.0));
    format!("{cpu}, {n} CPUs, {mem} GiB")
}

/// The columns of the CSV, with their units.
pub const CSV_COLUMNS: [&str; 22] = [
    "name",
    "axis",
    "value",
    "transport",
    "status",
    "wall_s",
    "peak_rss_mb",
    "substeps",
    "particles",
    "nh_l2_m",
    "nh_max_m",
    "ice_area_rel",
    "ice_edge_km",
    "station_h_m",
    "station_ts_k",
    "mass_residual_rel",
    "energy_residual_w_m2",
    "error",
    "nh_l2_vs_base_m",
    "ice_area_rel_vs_base",
    "station_h_vs_base_m",
    "station_ts_vs_base_k",
];

fn num(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x:.6e}")
    }
}

/// A CSV cell, quoted when it holds a comma, a quote or a line break.
pub(crate) fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_owned()
    }
}

/// The CSV cells of the errors `pick` takes from `e` (empty cells without errors).
fn error_cells<const N: usize>(
    e: Option<&super::Errors>,
    pick: [fn(&super::Errors) -> f64; N],
) -> [String; N] {
    pick.map(|f| e.map_or(String::new(), |e| num(f(e))))
}

/// The CSV text.
pub fn csv(rows: &[Row]) -> String {
    let mut s = CSV_COLUMNS.join(",") + "\n";
    for r in rows {
        let v = &r.variant;
        let mut cells = vec![
            v.name.clone(),
            v.axis.into(),
            v.label.clone(),
            v.transport.as_str().into(),
            if r.result.is_ok() { "ok" } else { "stopped" }.into(),
            format!("{:.3}", r.wall_s),
            format!("{:.1}", r.peak_mb),
        ];
        match &r.result {
            Ok(o) => {
                cells.push(o.substeps.to_string());
                cells.push(o.particles.to_string());
                cells.extend(error_cells(
                    r.errors.as_ref(),
                    [
                        |e| e.nh_l2,
                        |e| e.nh_max,
                        |e| e.area_rel,
                        |e| e.edge_km,
                        |e| e.station_h,
                        |e| e.station_ts,
                    ],
                ));
                cells.extend([num(o.mass_residual), num(o.energy_residual), String::new()]);
                cells.extend(error_cells(
                    r.errors_base.as_ref(),
                    [
                        |e| e.nh_l2,
                        |e| e.area_rel,
                        |e| e.station_h,
                        |e| e.station_ts,
                    ],
                ));
            }
            Err(e) => {
                cells.extend(std::iter::repeat_n(String::new(), 10));
                cells.push(e.clone());
                cells.extend(std::iter::repeat_n(String::new(), 4));
            }
        }
        s += &cells
            .iter()
            .map(|c| csv_cell(c))
            .collect::<Vec<_>>()
            .join(",");
        s.push('\n');
    }
    s
}

/// A run's value on its axis as the tables show it (the transport's name for a transport run).
fn shown_value(v: &super::Variant) -> String {
    if v.axis == "transport" {
        v.transport.as_str().to_owned()
    } else {
        v.label.clone()
    }
}

/// The Markdown table.
pub fn markdown(h: &Header, rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Speed/accuracy study of `{}`{}, {} ({}).\n",
        h.scene,
        match (h.quick, h.hours) {
            (true, Some(n)) => format!(" (quick matrix, first {n} h)"),
            (false, Some(n)) => format!(" (first {n} h)"),
            (_, None) => String::new(),
        },
        h.date_utc,
        h.machine
    );
    s += "Errors against the run named `reference`, at the last output time: N h (ice volume \
          per unit area) L2 and max over the sea nodes of the 0.02° grid, ice area (relative), ice \
          edge (c ≥ 0.15, mean |Δ| km), the station's thickness and surface temperature. \
          Residuals: mass (relative) and the largest column energy residual.\n\n";
    s += "| run | axis | value | wall s | peak MB | sub-steps | N h L2 m | N h max m | area | edge km | station h m | station Ts K | mass res. | energy res. W/m² |\n";
    s += "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        let v = &r.variant;
        let label = shown_value(v);
        match &r.result {
            Ok(o) => {
                let e = r.errors;
                let g = |f: fn(&super::Errors) -> f64, p: &str| {
                    e.as_ref().map_or("–".into(), |e| match p {
                        "%" => format!("{:+.2} %", 100.0 * f(e)),
                        "k" => format!("{:.2}", f(e)),
                        _ => format!("{:.2e}", f(e)),
                    })
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.1} | {:.0} | {} | {} | {} | {} | {} | {} | {} | {:.1e} | {:.1e} |",
                    v.name,
                    v.axis,
                    label,
                    r.wall_s,
                    r.peak_mb,
                    o.substeps,
                    g(|e| e.nh_l2, "e"),
                    g(|e| e.nh_max, "e"),
                    g(|e| e.area_rel, "%"),
                    g(|e| e.edge_km, "k"),
                    g(|e| e.station_h, "e"),
                    g(|e| e.station_ts, "e"),
                    o.mass_residual,
                    o.energy_residual
                );
            }
            Err(e) => {
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.1} | {:.0} | stopped: {} |||||||||",
                    v.name,
                    v.axis,
                    label,
                    r.wall_s,
                    r.peak_mb,
                    e.replace('|', "/")
                );
            }
        }
    }
    if rows.iter().any(|r| r.errors_base.is_some()) {
        s += "\nEach axis's own effect: the same errors against the run named `base` (the scene \
              as it is), so a change is not hidden behind the base's own distance from the \
              reference:\n\n";
        s += "| run | axis | value | N h L2 m | area | station h m | station Ts K |\n";
        s += "|---|---|---|---:|---:|---:|---:|\n";
        for r in rows {
            let Some(e) = &r.errors_base else { continue };
            let v = &r.variant;
            let label = shown_value(v);
            let _ = writeln!(
                s,
                "| {} | {} | {label} | {:.2e} | {:+.2} % | {:.2e} | {:.2e} |",
                v.name,
                v.axis,
                e.nh_l2,
                100.0 * e.area_rel,
                e.station_h,
                e.station_ts
            );
        }
    }
    let front = pareto(rows);
    if !front.is_empty() {
        s += "\nPareto front (no other run is both faster and closer to the reference in N h L2): ";
        s += &front
            .iter()
            .map(|&k| format!("`{}`", rows[k].variant.name))
            .collect::<Vec<_>>()
            .join(", ");
        s += ".\n";
    }
    s
}

/// The rows on the Pareto front of (wall time, N h L2), fastest first (the reference itself,
/// error 0 by definition, is not a candidate).
pub fn pareto(rows: &[Row]) -> Vec<usize> {
    let pts: Vec<(usize, f64, f64)> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.variant.axis != "reference")
        .filter_map(|(k, r)| Some((k, r.wall_s, r.errors?.nh_l2)))
        .filter(|(_, w, e)| w.is_finite() && e.is_finite())
        .collect();
    let mut front: Vec<(usize, f64, f64)> = pts
        .iter()
        .copied()
        .filter(|&(k, w, e)| {
            !pts.iter()
                .any(|&(j, w2, e2)| j != k && w2 <= w && e2 <= e && (w2 < w || e2 < e))
        })
        .collect();
    front.sort_by(|a, b| a.1.total_cmp(&b.1));
    front.into_iter().map(|p| p.0).collect()
}

/// Writes `results.csv`, `results.md` and `pareto.png` into `dir`.
pub fn write_all(dir: &Path, h: &Header, rows: &[Row]) -> Result<()> {
    let p = dir.join("results.csv");
    std::fs::write(&p, csv(rows)).with_context(|| format!("writing {}", p.display()))?;
    let p = dir.join("results.md");
    std::fs::write(&p, markdown(h, rows)).with_context(|| format!("writing {}", p.display()))?;
    let p = dir.join("pareto.png");
    plot(&p, rows).map_err(|e| anyhow::anyhow!("{}: cannot draw the plot: {e}", p.display()))?;
    eprintln!(
        "study: wrote results.csv, results.md and pareto.png in {}",
        dir.display()
    );
    Ok(())
}

fn plot(path: &Path, rows: &[Row]) -> Result<(), String> {
    crate::output::figures::register_font();
    let reference_s = rows
        .iter()
        .find(|r| r.variant.axis == "reference")
        .map_or(f64::NAN, |r| r.wall_s);
    let pts: Vec<(usize, f64, f64)> = rows
        .iter()
        .enumerate()
        .filter(|(_, r)| r.variant.axis != "reference")
        .filter_map(|(k, r)| Some((k, r.wall_s, r.errors?.nh_l2.max(PLOT_FLOOR_M))))
        .filter(|(_, w, e)| w.is_finite() && *w > 0.0 && e.is_finite())
        .collect();
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let root = BitMapBackend::new(path, (1100, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    if pts.is_empty() {
        root.draw(&Text::new(
            "no run could be compared with the reference",
            (40, 40),
            ("sans-serif", 24),
        ))
        .map_err(|x| e(&x))?;
        return root.present().map_err(|x| e(&x));
    }
    let (w0, w1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (e0, e1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.2), b.max(p.2)));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Error against cost: N h L2 vs the reference ({reference_s:.0} s), wall time per run"),
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(
            ((w0 / 1.5)..(w1 * 1.5)).log_scale(),
            ((e0 / 2.0)..(e1 * 2.0)).log_scale(),
        )
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("wall time of the run, s")
        .x_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.1}")
            }
        })
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .y_desc(format!("N h L2 error, m (0 drawn at {PLOT_FLOOR_M:.0e})"))
        .draw()
        .map_err(|x| e(&x))?;
    let mut axes: Vec<&str> = Vec::new();
    for (k, _, _) in &pts {
        if !axes.contains(&rows[*k].variant.axis) {
            axes.push(rows[*k].variant.axis);
        }
    }
    for (n, axis) in axes.iter().enumerate() {
        let c = crate::output::figures::COLORS[n % crate::output::figures::COLORS.len()];
        let mine: Vec<(f64, f64)> = pts
            .iter()
            .filter(|(k, _, _)| rows[*k].variant.axis == *axis)
            .map(|p| (p.1, p.2))
            .collect();
        chart
            .draw_series(mine.iter().map(|&p| Circle::new(p, 6, c.filled())))
            .map_err(|x| e(&x))?
            .label(*axis)
            .legend(move |(x, y)| Circle::new((x, y), 5, c.filled()));
    }
    for (k, w, err) in &pts {
        chart
            .draw_series(std::iter::once(Text::new(
                rows[*k].variant.name.clone(),
                (*w, *err),
                ("sans-serif", 13),
            )))
            .map_err(|x| e(&x))?;
    }
    let front: Vec<(f64, f64)> = pareto(rows)
        .iter()
        .filter_map(|&k| pts.iter().find(|p| p.0 == k).map(|p| (p.1, p.2)))
        .collect();
    chart
        .draw_series(LineSeries::new(front, BLACK.stroke_width(2)))
        .map_err(|x| e(&x))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerLeft)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}
