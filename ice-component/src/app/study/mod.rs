//! `seaice study speed-accuracy`: the coupled scene (default: the Liaodong Bay case) run over a
//! matrix of numerical choices, each run as a user runs it (`seaice run SCENE --out DIR`, its
//! own process), its wall time and peak memory measured, its outputs compared with a
//! reference run's; a table (Markdown and CSV) and the error-against-cost plot with its Pareto
//! front.
//!
//! The matrix varies one axis at a time from the base scene ([`matrix`]); the reference is the
//! finest affordable run, named in the table. `--quick` is the reduced matrix CI runs: the
//! first hours of the run, coarser lattices, a handful of runs.

pub mod matrix;
pub mod metrics;
pub mod report;
pub mod scaling;
pub mod stability;

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use matrix::Variant;
use metrics::{Errors, Outcome};

/// What to study and where.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The coupled scene.
    pub scene: PathBuf,
    /// The output folder (created; must be absent or empty).
    pub out: PathBuf,
    /// The reduced matrix.
    pub quick: bool,
    /// Model hours of each run (`None`: the whole scene; `--quick`: 3). Every run covers the
    /// same hours whatever its coupling interval.
    pub hours: Option<u64>,
    /// Only the runs whose names contain one of these (and always the reference).
    pub only: Vec<String>,
    /// Continue a study in `out`: a run that finished there with the same scene is taken as
    /// it is (its measured wall time and memory kept), the others run.
    pub resume: bool,
}

/// One row of the table.
#[derive(Clone, Debug)]
pub struct Row {
    /// The run.
    pub variant: Variant,
    /// Wall time, s.
    pub wall_s: f64,
    /// Peak resident memory of the largest process of the run, MB.
    pub peak_mb: f64,
    /// What it gave, or why it stopped (the error it printed).
    pub result: Result<Outcome, String>,
    /// Its errors against the reference (when both ran).
    pub errors: Option<Errors>,
    /// Its errors against the base run, the scene as it is (when both ran; none for the base
    /// and the reference themselves).
    pub errors_base: Option<Errors>,
}

/// A validated base scene and the folder the study writes.
pub(crate) struct Prepared {
    /// The scene file, canonical.
    pub(crate) scene_path: PathBuf,
    /// The scene, validated.
    pub(crate) scene: crate::scene::coupled::CoupledScene,
    /// Its TOML, with every file it names made absolute.
    pub(crate) base: toml::Table,
    /// Model hours of each run (`None`: the scene's).
    pub(crate) hours: Option<u64>,
}

/// Validates the base scene (a broken scene is one error, not one per run) and the output
/// folder (absent or empty, unless resuming), then creates the folder.
pub(crate) fn prepare(o: &StudyOptions, quick_hours: u64) -> Result<Prepared> {
    let scene_path = o.scene.canonicalize().unwrap_or_else(|_| o.scene.clone());
    let base_text = std::fs::read_to_string(&o.scene)
        .with_context(|| format!("reading {}", o.scene.display()))?;
    let scene = crate::scene::coupled::parse_coupled_scene(&base_text, &o.scene)?;
    let base: toml::Table =
        toml::from_str(&base_text).with_context(|| format!("parsing {}", o.scene.display()))?;
    if !o.resume
        && o.out.exists()
        && std::fs::read_dir(&o.out)
            .with_context(|| format!("reading {}", o.out.display()))?
            .next()
            .is_some()
    {
        bail!(
            "{}: the study's output folder must be absent or empty (--resume continues a study there)",
            o.out.display()
        );
    }
    std::fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let base_dir = o
        .scene
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let mut table = toml::Value::Table(base);
    matrix::absolutise(&mut table, &base_dir);
    let toml::Value::Table(base) = table else {
        unreachable!("a table stays a table")
    };
    Ok(Prepared {
        scene_path,
        scene,
        base,
        hours: o.hours.or(o.quick.then_some(quick_hours)),
    })
}

/// The folder of the run named `name` in the study folder `out`: its scene, outputs, `run.log`
/// and `run.out`.
pub(crate) fn run_dir(out: &Path, name: &str) -> PathBuf {
    out.join("runs").join(name)
}

/// Runs each variant (or takes it from an earlier run with `--resume`), one after the other.
pub(crate) fn run_variants(
    o: &StudyOptions,
    p: &Prepared,
    variants: Vec<Variant>,
) -> Result<Vec<Row>> {
    let exe = std::env::current_exe().context("finding the seaice binary")?;
    let total = variants.len();
    let mut rows: Vec<Row> = Vec::new();
    for (k, v) in variants.into_iter().enumerate() {
        eprintln!(
            "study: run {}/{total}: {} ({}: {})",
            k + 1,
            v.name,
            v.axis,
            v.label
        );
        let dir = run_dir(&o.out, &v.name);
        let scene_file = dir.join("scene.toml");
        let mut table = p.base.clone();
        // No checkpoints: they are not what is studied and would cost disk.
        matrix::set_key(&mut table, "coupling.checkpoint_every", None);
        if let Some(h) = p.hours {
            matrix::set_key(
                &mut table,
                "scene.duration_h",
                Some(toml::Value::Float(h as f64)),
            );
        }
        for (key, value) in &v.sets {
            matrix::set_key(&mut table, key, value.clone());
        }
        let text = toml::to_string(&table).context("writing a variant scene")?;
        let row = match o.resume.then(|| resumed(&v, &dir, &text)).flatten() {
            Some(row) => {
                eprintln!("study:   taken from the earlier run in {}", dir.display());
                row
            }
            None => {
                if dir.exists() {
                    std::fs::remove_dir_all(&dir)
                        .with_context(|| format!("removing {}", dir.display()))?;
                }
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("creating {}", dir.display()))?;
                std::fs::write(&scene_file, &text)
                    .with_context(|| format!("writing {}", scene_file.display()))?;
                let row = run_one(&exe, &v, &scene_file, &dir.join("out"))?;
                let m = serde_json::json!({
                    "wall_s": row.wall_s,
                    "peak_mb": row.peak_mb,
                    "error": row.result.as_ref().err(),
                });
                let path = dir.join("measured.json");
                std::fs::write(&path, m.to_string())
                    .with_context(|| format!("writing {}", path.display()))?;
                row
            }
        };
        match &row.result {
            Ok(_) => eprintln!(
                "study:   {:.1} s wall, {:.0} MB peak",
                row.wall_s, row.peak_mb
            ),
            Err(e) => eprintln!("study:   stopped: {e}"),
        }
        rows.push(row);
    }
    Ok(rows)
}

/// Today, for the table's header.
pub(crate) fn now_utc() -> String {
    crate::scene::time::format_utc(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64().floor()),
    )
}

/// `seaice study speed-accuracy`: runs the matrix; returns the rows (also written to `out`).
pub fn run_study(o: &StudyOptions) -> Result<Vec<Row>> {
    let p = prepare(o, 3)?;
    let mut variants = matrix::matrix(o.quick, p.scene.settings.dt_s);
    if !o.only.is_empty() {
        variants.retain(|v| v.axis == "reference" || o.only.iter().any(|s| v.name.contains(s)));
    }
    let mut rows = run_variants(o, &p, variants)?;
    let reference = outcome_of(&rows, "reference");
    if let Some(reference) = &reference {
        for r in &mut rows {
            if let Ok(out) = &r.result {
                match metrics::compare(out, reference) {
                    Ok(e) => r.errors = Some(e),
                    Err(e) => r.result = Err(format!("not comparable: {e}")),
                }
            }
        }
    }
    let base = outcome_of(&rows, "base");
    if let Some(base) = &base {
        for r in &mut rows {
            if matches!(r.variant.axis, "base" | "reference") {
                continue;
            }
            if let Ok(out) = &r.result {
                // Comparable with the reference means comparable with the base (same grid).
                r.errors_base = metrics::compare(out, base).ok();
            }
        }
    }
    let header = report::Header {
        scene: p.scene_path.display().to_string(),
        quick: o.quick,
        hours: p.hours,
        machine: report::machine(),
        date_utc: now_utc(),
    };
    report::write_all(&o.out, &header, &rows)?;
    if reference.is_none() {
        bail!(
            "the reference run failed (see {}); no errors could be computed",
            run_dir(&o.out, "reference").join("run.log").display()
        );
    }
    Ok(rows)
}

/// What the run on `axis` gave, if it ran and finished.
fn outcome_of(rows: &[Row], axis: &str) -> Option<Outcome> {
    rows.iter()
        .find(|r| r.variant.axis == axis)
        .and_then(|r| r.result.as_ref().ok())
        .cloned()
}

/// The row of a run an earlier study made in `dir` from the same scene text, if it finished.
fn resumed(v: &Variant, dir: &Path, text: &str) -> Option<Row> {
    if std::fs::read_to_string(dir.join("scene.toml")).ok()? != text {
        return None;
    }
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("measured.json")).ok()?).ok()?;
    let result = match m.get("error").and_then(serde_json::Value::as_str) {
        Some(e) => Err(e.to_owned()),
        None => collect(&dir.join("out")),
    };
    Some(Row {
        variant: v.clone(),
        wall_s: m.get("wall_s")?.as_f64()?,
        peak_mb: m.get("peak_mb")?.as_f64()?,
        result,
        errors: None,
        errors_base: None,
    })
}

/// Runs one variant as its own `seaice run` process; its stderr goes to `run.log`, its
/// stdout (the closing time breakdown and budgets) to `run.out`.
fn run_one(exe: &Path, v: &Variant, scene: &Path, out: &Path) -> Result<Row> {
    let log = out.with_file_name("run.log");
    let log_file =
        std::fs::File::create(&log).with_context(|| format!("creating {}", log.display()))?;
    let stdout = out.with_file_name("run.out");
    let stdout_file =
        std::fs::File::create(&stdout).with_context(|| format!("creating {}", stdout.display()))?;
    let mut cmd = std::process::Command::new(exe);
    cmd.arg("run")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .arg("--no-record")
        .arg("--transport")
        .arg(v.transport.as_str());
    if let Some(t) = v.timeout_s {
        cmd.arg("--timeout").arg(t.to_string());
    }
    if let Some(n) = v.threads {
        cmd.env("RAYON_NUM_THREADS", n.to_string());
    }
    cmd.stdin(std::process::Stdio::null())
        .stdout(stdout_file)
        .stderr(log_file);
    let t0 = Instant::now();
    let child = cmd
        .spawn()
        .with_context(|| format!("starting {}", exe.display()))?;
    let (ok, peak_kb) = wait_with_rusage(child)?;
    let wall_s = t0.elapsed().as_secs_f64();
    let result = if ok {
        collect(out)
    } else {
        Err(last_error(&log))
    };
    Ok(Row {
        variant: v.clone(),
        wall_s,
        peak_mb: peak_kb / 1024.0,
        result,
        errors: None,
        errors_base: None,
    })
}

/// Waits for the child; returns whether it succeeded and the peak resident set of it (or of
/// its largest descendant), kB.
fn wait_with_rusage(child: std::process::Child) -> Result<(bool, f64)> {
    let pid = child.id() as libc::pid_t;
    let mut status: libc::c_int = 0;
    // SAFETY: an all-zero rusage is a valid value; wait4 fills it for our own child, which
    // nothing else waits for (the Child handle is dropped without waiting).
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &raw mut status, 0, &raw mut usage) };
    drop(child);
    if r != pid {
        bail!(
            "waiting for the run (pid {pid}): {}",
            std::io::Error::last_os_error()
        );
    }
    // Linux: the child's peak, or that of the largest descendant it reaped (the peers of a
    // multi-process run), whichever is larger.
    let ok = libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0;
    Ok((ok, usage.ru_maxrss as f64))
}

/// The last line of a failed run's log that says why (its `Error:` line), or its last line.
fn last_error(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    // Up to a backtrace (printed when RUST_BACKTRACE is set): the message is what counts.
    let lines: Vec<&str> = text
        .lines()
        .take_while(|l| !l.trim_start().starts_with("Stack backtrace"))
        .filter(|l| !l.trim().is_empty())
        .collect();
    lines
        .iter()
        .position(|l| l.starts_with("Error"))
        .map(|k| lines[k..].join(" ").trim().to_owned())
        .or_else(|| lines.last().map(|l| (*l).to_owned()))
        .unwrap_or_else(|| format!("failed; nothing in {}", log.display()))
}

/// Reads what a finished run wrote.
fn collect(out: &Path) -> Result<Outcome, String> {
    let fields = metrics::read_fields(&out.join("ice.nc"))?;
    let station = std::fs::read_dir(out)
        .map_err(|e| format!("{}: {e}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("station-") && n.ends_with(".csv"))
        });
    let (station_h, station_ts) = match station {
        Some(p) => {
            let (h, t) = metrics::read_station(&p)?;
            (Some(h), Some(t))
        }
        None => (None, None),
    };
    let path = out.join("budget.json");
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let b: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let num = |k: &str| {
        b.get(k)
            .and_then(serde_json::Value::as_f64)
            .ok_or_else(|| format!("{}: no number {k:?}", path.display()))
    };
    Ok(Outcome {
        fields,
        station_h,
        station_ts,
        mass_residual: num("mass_residual_relative")?,
        energy_residual: num("largest_column_energy_residual_w_m2")?,
        substeps: num("dynamics_substeps")? as u64,
        particles: num("particles")? as u64,
    })
}
