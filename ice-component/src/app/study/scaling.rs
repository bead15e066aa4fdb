//! `seaice study scaling`: the coupled run's cost from 10³ to 10⁶ particles (issue 14, item 5).
//!
//! A synthetic large domain: the whole mask of the scene (for the default scene the Bohai Sea,
//! 117.5-122.5°E, 37-41°N, 98 700 km² of sea) to 0.1° from its edges, covered with uniform ice
//! (0.3 m, N = 0.9) on a
//! lattice from 10 km (≈ 10³ particles) to 315 m (≈ 10⁶), everything else as the scene has it
//! (its preset, forcing, coupling and output intervals). Each run is one coupling interval (an
//! hour for the default scene) as its own `seaice run` process (in-process peers, so the ice's
//! threads have the cores), once with the ice on one worker thread and once on two
//! (`RAYON_NUM_THREADS`; the 10⁶ lattice on two only). The ice's closing time breakdown gives each stage's share; wall time
//! per model hour is the stepping (every stage, snapshots included) over the model time run;
//! the start-up and the files written at the end are listed on their own.
//!
//! The particle count grows as the spacing squared falls, and the sub-step the elastic limit
//! allows shrinks with the spacing, so on a fixed domain the cost per model hour grows as
//! N^1.5 even where the cost per particle-sub-step is flat: the table gives both, and the
//! local exponents between neighbouring sizes.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result, bail};
use plotters::prelude::*;

use super::matrix::{Variant, f, variant};
use super::{Row, StudyOptions};
use crate::app::coupled_run::{breakdown_rebuilds, breakdown_seconds, line};

/// Particle spacings of the full study, m (≈ 10³, 4×10³, 1.1×10⁴, 2.5×10⁴, 10⁵, 4×10⁵, 10⁶
/// particles over the Bohai).
pub const SPACINGS: [f64; 7] = [10_000.0, 5_000.0, 3_000.0, 2_000.0, 1_000.0, 500.0, 315.0];
/// `--quick`: the two coarsest.
pub const QUICK_SPACINGS: [f64; 2] = [10_000.0, 5_000.0];
/// Worker threads of the ice.
pub const THREADS: [usize; 2] = [1, 2];
/// Spacings below this run on two threads only, m.
pub const TWO_THREADS_ONLY_BELOW_M: f64 = 400.0;

/// The domain's margin inside the mask, degrees.
const INSET_DEG: f64 = 0.1;

/// The stages of the ice's closing breakdown (its line names), in its order; "coupling" sums
/// the coupling's five lines.
pub const STAGES: [&str; 6] = [
    line::DYNAMICS,
    line::THERMODYNAMICS,
    line::NEW_ICE,
    line::REGRIDDING,
    "coupling",
    line::SNAPSHOTS,
];

/// One measured size and thread count.
#[derive(Clone, Debug)]
pub struct Scale {
    /// Particle spacing, m.
    pub spacing_m: f64,
    /// Ice worker threads.
    pub threads: usize,
    /// Particles at the end of the run.
    pub particles: u64,
    /// SPH sub-steps run.
    pub substeps: u64,
    /// Model time run, s.
    pub model_s: f64,
    /// Wall time of the whole command, s.
    pub wall_s: f64,
    /// Peak resident memory, MB.
    pub peak_mb: f64,
    /// Seconds of each of [`STAGES`].
    pub stages: [f64; STAGES.len()],
    /// Start-up and handshakes, s.
    pub startup_s: f64,
    /// The files written at the end (NetCDF, figures), s.
    pub files_s: f64,
    /// Seconds of each SPH stage ([`crate::pipeline::STAGE_NAMES`]).
    pub sph: [f64; crate::pipeline::STAGE_NAMES.len()],
    /// Neighbour-list rebuilds (`None`: the run's breakdown does not say).
    pub rebuilds: Option<u64>,
}

impl Scale {
    /// Every stage, start-up excluded, s.
    pub fn stepping_s(&self) -> f64 {
        self.stages.iter().sum()
    }
    /// Stepping wall time per model hour, s.
    pub fn per_model_hour_s(&self) -> f64 {
        self.stepping_s() * 3600.0 / self.model_s
    }
    /// The dynamics' ns per particle-sub-step.
    pub fn ns_per_particle_substep(&self) -> f64 {
        1e9 * self.stages[0] / (self.substeps as f64 * self.particles as f64)
    }
}

/// The seconds of the breakdown line `name`, or which line is missing.
fn seconds(text: &str, name: &str) -> Result<f64, String> {
    breakdown_seconds(text, name)
        .ok_or_else(|| format!("no \"{name}\" line in the run's breakdown"))
}

/// The stage seconds, the start-up and the files at the end of a finished run's standard
/// output.
pub fn breakdown(text: &str) -> Result<([f64; STAGES.len()], f64, f64), String> {
    let mut s = [0.0; STAGES.len()];
    for (k, name) in STAGES.iter().enumerate() {
        s[k] = if *name == "coupling" {
            line::COUPLING
                .iter()
                .map(|l| seconds(text, l))
                .sum::<Result<f64, String>>()?
        } else {
            seconds(text, name)?
        };
    }
    Ok((s, seconds(text, line::OTHER)?, seconds(text, line::FILES)?))
}

/// The SPH stages' seconds (the breakdown's `dynamics: …` lines) and the neighbour-list
/// rebuilds its neighbours line names, if it does.
pub fn sph_breakdown(
    text: &str,
) -> Result<([f64; crate::pipeline::STAGE_NAMES.len()], Option<u64>), String> {
    let mut s = [0.0; crate::pipeline::STAGE_NAMES.len()];
    for (k, name) in crate::pipeline::STAGE_NAMES.iter().enumerate() {
        s[k] = seconds(text, &line::stage(name))?;
    }
    Ok((s, breakdown_rebuilds(text)))
}

fn run_name(spacing: f64, threads: usize) -> String {
    format!("n-{spacing}-t{threads}")
}

/// The run of one size and thread count.
fn size(spacing: f64, threads: usize, model_s: f64, lattice: [f64; 4]) -> Variant {
    let mut v = variant(
        "scaling",
        run_name(spacing, threads),
        format!("{} km, {threads} thread(s)", spacing / 1000.0),
        vec![
            // The box 0.1° inside the mask: the forcing grids' nodes are cell centres, so
            // a box on the mask's very edge would leave its outer half-cells unforced.
            ("domain.lon_min", f(lattice[0] + INSET_DEG)),
            ("domain.lon_max", f(lattice[1] - INSET_DEG)),
            ("domain.lat_min", f(lattice[2] + INSET_DEG)),
            ("domain.lat_max", f(lattice[3] - INSET_DEG)),
            ("ice.initial", Some(toml::Value::String("uniform".into()))),
            ("ice.thickness_m", f(0.3)),
            ("ice.concentration", f(0.9)),
            ("ice.spacing_m", f(spacing)),
            ("scene.duration_h", f(model_s / 3600.0)),
        ],
    );
    v.threads = Some(threads);
    // A large lattice may take longer than the default minute per coupling step.
    v.timeout_s = Some(3600.0);
    v
}

/// The mask's extent (the centres of its edge cells), degrees: the synthetic domain.
fn mask_extent(g: &crate::scene::grid_file::LonLatGrid) -> [f64; 4] {
    [
        g.lon0,
        g.lon0 + g.dlon * (g.nx - 1) as f64,
        g.lat0,
        g.lat0 + g.dlat * (g.ny - 1) as f64,
    ]
}

/// Runs the scaling study; writes `scaling.md`, `scaling.csv` and `scaling.png` into `out`.
pub fn run_scaling(o: &StudyOptions) -> Result<Vec<Scale>> {
    let p = super::prepare(o, 0)?;
    let model_s = o
        .hours
        .map_or(p.scene.coupling_interval_s, |h| h as f64 * 3600.0);
    let lattice = mask_extent(&p.scene.mask);
    let spacings: &[f64] = if o.quick { &QUICK_SPACINGS } else { &SPACINGS };
    // 10⁶ particles on one thread would take half an hour per model hour: that size runs on
    // two only (the 1-against-2 comparison is every smaller size's).
    let plan: Vec<(f64, usize)> = spacings
        .iter()
        .flat_map(|&sp| THREADS.map(|t| (sp, t)))
        .filter(|&(sp, t)| t != 1 || sp >= TWO_THREADS_ONLY_BELOW_M)
        .collect();
    let variants = plan
        .iter()
        .map(|&(sp, t)| size(sp, t, model_s, lattice))
        .collect();
    // Each variant sets its own duration, over whatever hours `prepare` chose.
    let rows = super::run_variants(o, &p, variants)?;
    let mut scales = Vec::new();
    for (r, &(spacing_m, threads)) in rows.iter().zip(&plan) {
        scales.push(
            scale(o, r, spacing_m, threads, model_s)
                .with_context(|| format!("run {}", r.variant.name))?,
        );
    }
    let md = markdown(&p.scene_path, lattice, p.scene.coupling_interval_s, &scales);
    let path = o.out.join("scaling.md");
    std::fs::write(&path, md).with_context(|| format!("writing {}", path.display()))?;
    let path = o.out.join("scaling.csv");
    std::fs::write(&path, csv(&scales)).with_context(|| format!("writing {}", path.display()))?;
    let path = o.out.join("scaling.png");
    plot(&path, &scales).map_err(|e| anyhow::anyhow!("drawing {}: {e}", path.display()))?;
    eprintln!(
        "study: wrote scaling.md, scaling.csv and scaling.png in {}",
        o.out.display()
    );
    Ok(scales)
}

/// The measured size of a finished run (a run that stopped is an error: every size must run).
fn scale(o: &StudyOptions, r: &Row, spacing_m: f64, threads: usize, model_s: f64) -> Result<Scale> {
    let out = match &r.result {
        Ok(out) => out,
        Err(e) => bail!("stopped: {e}"),
    };
    let file = super::run_dir(&o.out, &r.variant.name).join("run.out");
    let text =
        std::fs::read_to_string(&file).with_context(|| format!("reading {}", file.display()))?;
    let (stages, startup_s, files_s) =
        breakdown(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    let (sph, rebuilds) =
        sph_breakdown(&text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
    Ok(Scale {
        spacing_m,
        threads,
        particles: out.particles,
        substeps: out.substeps,
        model_s,
        wall_s: r.wall_s,
        peak_mb: r.peak_mb,
        stages,
        startup_s,
        files_s,
        sph,
        rebuilds,
    })
}

/// The CSV columns.
pub const CSV_COLUMNS: [&str; 25] = [
    "spacing_m",
    "threads",
    "particles",
    "substeps",
    "model_s",
    "wall_s",
    "peak_mb",
    "dynamics_s",
    "thermodynamics_s",
    "new_ice_s",
    "regridding_s",
    "coupling_s",
    "output_s",
    "startup_s",
    "files_at_end_s",
    "stepping_per_model_hour_s",
    "dynamics_ns_per_particle_substep",
    "sph_neighbours_s",
    "sph_coast_s",
    "sph_density_s",
    "sph_limits_s",
    "sph_velocity_gradient_stress_s",
    "sph_force_s",
    "sph_integrate_s",
    "rebuilds",
];

fn csv(s: &[Scale]) -> String {
    let mut out = CSV_COLUMNS.join(",") + "\n";
    for r in s {
        let mut cells = vec![
            format!("{}", r.spacing_m),
            r.threads.to_string(),
            r.particles.to_string(),
            r.substeps.to_string(),
            format!("{}", r.model_s),
            format!("{:.3}", r.wall_s),
            format!("{:.1}", r.peak_mb),
        ];
        cells.extend(r.stages.iter().map(|v| format!("{v:.4}")));
        cells.push(format!("{:.4}", r.startup_s));
        cells.push(format!("{:.4}", r.files_s));
        cells.push(format!("{:.4}", r.per_model_hour_s()));
        cells.push(format!("{:.1}", r.ns_per_particle_substep()));
        cells.extend(r.sph.iter().map(|v| format!("{v:.4}")));
        cells.push(r.rebuilds.map_or(String::new(), |n| n.to_string()));
        out += &cells.join(",");
        out.push('\n');
    }
    out
}

/// The local exponent d ln y / d ln x between two points.
pub fn exponent(x0: f64, y0: f64, x1: f64, y1: f64) -> f64 {
    (y1 / y0).ln() / (x1 / x0).ln()
}

fn markdown(scene: &Path, lattice: [f64; 4], interval_s: f64, s: &[Scale]) -> String {
    let mut m = String::new();
    let _ = writeln!(
        m,
        "Scaling study of `{}` on its whole mask to {INSET_DEG}° from its edges ({:.2}-{:.2}°E, \
         {:.2}-{:.2}°N) under uniform ice (0.3 m, N = 0.9), {} s of model time per run (coupling every {interval_s} s), \
         in-process peers, {} ({}).\n",
        scene.display(),
        lattice[0] + INSET_DEG,
        lattice[1] - INSET_DEG,
        lattice[2] + INSET_DEG,
        lattice[3] - INSET_DEG,
        s.first().map_or(0.0, |r| r.model_s),
        super::now_utc(),
        super::report::machine()
    );
    m += "| spacing | threads | particles | sub-steps | stepping per model hour (s) | \
          speed-up on 2 threads | dynamics ns per particle-sub-step | start-up (s) | files at the end (s) | peak RSS (MB) |";
    for st in STAGES {
        let _ = write!(m, " {st} |");
    }
    m += "\n|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|";
    m += &"---:|".repeat(STAGES.len());
    m.push('\n');
    for r in s {
        let one = s
            .iter()
            .find(|q| q.spacing_m == r.spacing_m && q.threads == 1);
        let speed = match one {
            Some(q) if r.threads != 1 => {
                format!("{:.2}×", q.per_model_hour_s() / r.per_model_hour_s())
            }
            _ => "–".into(),
        };
        let _ = write!(
            m,
            "| {} km | {} | {} | {} | {:.1} | {speed} | {:.0} | {:.1} | {:.1} | {:.0} |",
            r.spacing_m / 1000.0,
            r.threads,
            r.particles,
            r.substeps,
            r.per_model_hour_s(),
            r.ns_per_particle_substep(),
            r.startup_s,
            r.files_s,
            r.peak_mb
        );
        let total = r.stepping_s();
        for v in r.stages {
            let _ = write!(m, " {:.1} % |", 100.0 * v / total);
        }
        m.push('\n');
    }
    m += "\nThe SPH's own stages (share of the dynamics' time; ns per particle-sub-step in \
          brackets) and the neighbour-list rebuilds:\n\n| spacing | threads | particles |";
    for st in crate::pipeline::STAGE_NAMES {
        let _ = write!(m, " {st} |");
    }
    m += " rebuilds per 100 sub-steps |\n|---:|---:|---:|";
    m += &"---:|".repeat(crate::pipeline::STAGE_NAMES.len() + 1);
    m.push('\n');
    for r in s {
        let _ = write!(
            m,
            "| {} km | {} | {} |",
            r.spacing_m / 1000.0,
            r.threads,
            r.particles
        );
        let total: f64 = r.sph.iter().sum();
        let per = 1e9 / (r.substeps as f64 * r.particles as f64);
        for v in r.sph {
            let _ = write!(m, " {:.1} % ({:.0}) |", 100.0 * v / total, v * per);
        }
        let _ = writeln!(
            m,
            " {} |",
            r.rebuilds.map_or("–".into(), |n| format!(
                "{:.1}",
                100.0 * n as f64 / r.substeps as f64
            ))
        );
    }
    m += "\nLocal exponents between neighbouring sizes (d ln y / d ln N): the stepping cost per \
          model hour, the sub-steps per model hour and the dynamics' cost per particle-sub-step \
          (1.5, 0.5 and 0 for a fixed domain refined at a flat per-particle cost):\n\n";
    m += "| threads | from | to | cost per model hour | sub-steps per model hour | ns per particle-sub-step |\n";
    m += "|---:|---:|---:|---:|---:|---:|\n";
    for t in THREADS {
        let mine: Vec<&Scale> = s.iter().filter(|r| r.threads == t).collect();
        for w in mine.windows(2) {
            let (a, b) = (w[0], w[1]);
            let (na, nb) = (a.particles as f64, b.particles as f64);
            let _ = writeln!(
                m,
                "| {t} | {} | {} | {:.2} | {:.2} | {:+.2} |",
                a.particles,
                b.particles,
                exponent(na, a.per_model_hour_s(), nb, b.per_model_hour_s()),
                exponent(
                    na,
                    a.substeps as f64 / a.model_s,
                    nb,
                    b.substeps as f64 / b.model_s
                ),
                exponent(
                    na,
                    a.ns_per_particle_substep(),
                    nb,
                    b.ns_per_particle_substep()
                ),
            );
        }
    }
    m
}

fn plot(path: &Path, s: &[Scale]) -> Result<(), String> {
    crate::output::figures::register_font();
    let e = |x: &dyn std::fmt::Display| x.to_string();
    let root = BitMapBackend::new(path, (1100, 720)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let pts: Vec<(usize, f64, f64)> = s
        .iter()
        .map(|r| (r.threads, r.particles as f64, r.per_model_hour_s()))
        .filter(|p| p.1 > 0.0 && p.2 > 0.0 && p.2.is_finite())
        .collect();
    if pts.is_empty() {
        return Err("no run to draw".into());
    }
    let (n0, n1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (c0, c1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.2), b.max(p.2)));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Coupled run: stepping wall time per model hour against particles",
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(
            ((n0 / 1.5)..(n1 * 1.5)).log_scale(),
            ((c0 / 2.0)..(c1 * 2.0)).log_scale(),
        )
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("particles")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_desc("wall s per model hour")
        .y_label_formatter(&|v| {
            if *v >= 10.0 {
                format!("{v:.0}")
            } else {
                format!("{v:.2}")
            }
        })
        .draw()
        .map_err(|x| e(&x))?;
    for (k, t) in THREADS.iter().enumerate() {
        let c = crate::output::figures::COLORS[k % crate::output::figures::COLORS.len()];
        let mine: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.0 == *t)
            .map(|p| (p.1, p.2))
            .collect();
        chart
            .draw_series(LineSeries::new(mine.clone(), c.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(format!("{t} thread(s)"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x - 10, y), (x + 10, y)], c.stroke_width(2))
            });
        chart
            .draw_series(mine.iter().map(|&p| Circle::new(p, 5, c.filled())))
            .map_err(|x| e(&x))?;
    }
    // Guides through the 2-thread point nearest 10⁵ particles (or the point nearest it):
    // slopes 1 and 1.5.
    let near = |p: &&(usize, f64, f64)| (p.1.ln() - 1e5f64.ln()).abs();
    let anchor = pts
        .iter()
        .filter(|p| p.0 == 2)
        .min_by(|a, b| near(a).total_cmp(&near(b)))
        .or_else(|| pts.iter().min_by(|a, b| near(a).total_cmp(&near(b))))
        .copied()
        .unwrap_or(pts[0]);
    for (slope, label, style) in [
        (1.0, "∝ N", BLACK.mix(0.5).stroke_width(1)),
        (1.5, "∝ N^1.5", BLACK.stroke_width(1)),
    ] {
        let line: Vec<(f64, f64)> = [n0, n1]
            .iter()
            .map(|&n| (n, anchor.2 * (n / anchor.1).powf(slope)))
            .collect();
        chart
            .draw_series(LineSeries::new(line, style))
            .map_err(|x| e(&x))?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], style));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUT: &str = "ice: 1 coupling steps with ocean and atmosphere in 2.50 s wall\n\
        time breakdown:\n\
        \x20 dynamics (SPH)                                    1.2500 s   50.0 %\n\
        \x20   dynamics: neighbours (refresh or rebuild)       0.1000 s    4.0 %  (3 rebuilds)\n\
        \x20   dynamics: coast (land under each kernel)        0.2000 s    8.0 %\n\
        \x20   dynamics: density                               0.1500 s    6.0 %\n\
        \x20   dynamics: limits                                0.0100 s    0.4 %\n\
        \x20   dynamics: velocity gradient + stress            0.3000 s   12.0 %\n\
        \x20   dynamics: force                                 0.2500 s   10.0 %\n\
        \x20   dynamics: integrate (forcing, drag, coasts)     0.2400 s    9.6 %\n\
        \x20 thermodynamics (columns)                          0.2500 s   10.0 %\n\
        \x20 new ice                                           0.1250 s    5.0 %\n\
        \x20 regridding                                        0.0250 s    1.0 %\n\
        \x20 coupling: encode                                  0.0010 s    0.0 %\n\
        \x20 coupling: transport (send + take)                 0.0020 s    0.1 %\n\
        \x20 coupling: wait for the peers                      0.0030 s    0.1 %\n\
        \x20 coupling: decode                                  0.0040 s    0.2 %\n\
        \x20 coupling: peer liveness and message checks        0.0050 s    0.2 %\n\
        \x20 output: snapshots during the run                  0.5000 s   20.0 %\n\
        \x20 output: files at the end (NetCDF, figures)        0.2000 s    8.0 %\n\
        \x20 other (start-up, handshakes)                      0.3350 s   13.4 %\n";

    #[test]
    fn the_breakdown_is_read_line_by_line_and_the_coupling_summed() {
        let (s, other, files) = breakdown(OUT).unwrap();
        assert_eq!(s, [1.25, 0.25, 0.125, 0.025, 0.015, 0.5]);
        assert_eq!(other, 0.335);
        assert_eq!(files, 0.2);
        let (sph, rebuilds) = sph_breakdown(OUT).unwrap();
        assert_eq!(sph, [0.1, 0.2, 0.15, 0.01, 0.3, 0.25, 0.24]);
        assert_eq!(rebuilds, Some(3));
        // A breakdown without the count (an older binary's) still gives the stages.
        let older = OUT.replace("  (3 rebuilds)", "");
        assert_eq!(sph_breakdown(&older).unwrap().1, None);
        let missing = OUT.replace("  new ice", "  fresh ice");
        assert!(breakdown(&missing).unwrap_err().contains("\"new ice\""));
    }

    #[test]
    fn the_derived_figures_follow_from_the_measured_ones() {
        let r = Scale {
            spacing_m: 1000.0,
            threads: 2,
            particles: 1000,
            substeps: 50,
            model_s: 600.0,
            wall_s: 3.0,
            peak_mb: 100.0,
            stages: [1.25, 0.25, 0.125, 0.025, 0.015, 0.5],
            startup_s: 0.335,
            files_s: 0.2,
            sph: [0.0; 7],
            rebuilds: None,
        };
        // 2.165 s of stepping for 600 s of model time: × 6 per model hour.
        assert!((r.per_model_hour_s() - 12.99).abs() < 1e-12);
        // 1.25 s over 50 sub-steps of 1000 particles: 25 µs per particle-sub-step.
        assert!((r.ns_per_particle_substep() - 25_000.0).abs() < 1e-9);
        // A cost ∝ N^1.5 has exponent 1.5 whatever the points.
        assert!((exponent(1e3, 2.0, 1e5, 2.0 * 100f64.powf(1.5)) - 1.5).abs() < 1e-12);
    }
}
