//! `seaice replay RUN.mcap`: the ice of the recorded run's scene started again, fed by the
//! recording in place of the ocean and the atmosphere (over the same transport API, paced by
//! the ice's feedback), and its new feedback compared with the recorded one
//! (`recorder::replay`). With the same scene and build, the outputs are bit-identical to the
//! live run's; with a changed ice, the first differing step, field and node is reported.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use interfaces::{Backend, RunId};
use recorder::file::read_recording;
use recorder::record::RUN_METADATA;
use recorder::replay::{ReplayPlan, ReplaySummary, replay};

use super::coupled::BusChoice;
use super::record::scene_hash;
use super::scene_run::OutChoice;
use super::supervise::{Supervised, watch};

/// What `seaice replay` is asked.
#[derive(Clone, Debug)]
pub struct ReplayChoice {
    /// The recording.
    pub file: PathBuf,
    /// Another scene for the ice (e.g. a changed parameter); default the recorded one.
    pub scene: Option<PathBuf>,
    /// Compare the new feedback with the recorded one.
    pub compare: bool,
    /// Fail (exit 1) if the feedback differs.
    pub strict: bool,
    /// Start the ice from this checkpoint of the recorded run and replay from its step.
    pub restart: Option<PathBuf>,
}

/// Where a recording breaks, with the last complete step, in words.
fn break_text(plan: &ReplayPlan) -> Option<String> {
    plan.broken.as_ref().map(|b| {
        format!(
            "the recording breaks at byte {}: {} (its last complete step is {})",
            b.offset,
            b.reason,
            if plan.steps == 0 {
                "none".to_owned()
            } else {
                (plan.steps - 1).to_string()
            }
        )
    })
}

/// The scene the ice replays with: `--scene`, or the recorded one if its text is unchanged.
fn scene_of(choice: &ReplayChoice, rec: &recorder::file::Recording) -> Result<PathBuf> {
    if let Some(s) = &choice.scene {
        return Ok(s.clone());
    }
    let meta = rec.metadata(RUN_METADATA);
    let Some(path) = meta.and_then(|m| m.get("scene")) else {
        bail!(
            "{}: the recording names no scene (recorded by hand without --scene?); give --scene",
            choice.file.display()
        );
    };
    let path = PathBuf::from(path);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: the recorded scene {} cannot be read; give --scene",
            choice.file.display(),
            path.display()
        )
    })?;
    let recorded = meta
        .and_then(|m| m.get("scene_fnv1a64"))
        .cloned()
        .unwrap_or_default();
    let now = scene_hash(&text);
    if recorded != now {
        bail!(
            "{}: the scene {} has changed since the recording (FNV-1a {now}, recorded {recorded}); give --scene {} to replay against it as it is now",
            choice.file.display(),
            path.display(),
            path.display()
        );
    }
    Ok(path)
}

/// `seaice replay`.
pub fn run_replay(choice: &ReplayChoice, bus: &BusChoice, out: &OutChoice) -> Result<()> {
    let bytes = std::fs::read(&choice.file)
        .with_context(|| format!("reading the recording {}", choice.file.display()))?;
    let rec = read_recording(&bytes, &choice.file)?;
    let mut plan =
        ReplayPlan::from_recording(&rec).with_context(|| format!("{}", choice.file.display()))?;
    if plan.steps == 0 {
        bail!(
            "{}: no complete coupling step to replay{}",
            choice.file.display(),
            break_text(&plan)
                .map(|b| format!(" ({b})"))
                .unwrap_or_default()
        );
    }
    let scene = scene_of(choice, &rec)?;
    let scene = std::fs::canonicalize(&scene)
        .with_context(|| format!("locating the scene {}", scene.display()))?;
    if plan.first_step > 0 && choice.restart.is_none() {
        bail!(
            "{}: the recording starts at step {} (a restarted run): give --restart with a checkpoint of step {} or later of the run",
            choice.file.display(),
            plan.first_step,
            plan.first_step
        );
    }
    if let Some(r) = &choice.restart {
        let cs = super::coupled_run::load(&scene, Some(plan.scheduled_steps))?;
        let step =
            super::coupled_run::read_restart(r, &cs, &super::record::scene_file_hash(&scene)?)?
                .step;
        plan.start_at(step).with_context(|| {
            format!(
                "{} cannot replay from {}",
                choice.file.display(),
                r.display()
            )
        })?;
    }
    let run: RunId = bus.run.clone();
    plan.rename_run(&run)?;
    let out_dir = out.dir.clone().unwrap_or_else(|| {
        // out/<the recorded run's folder>-replay-<UTC>
        let stem = std::fs::canonicalize(&choice.file)
            .ok()
            .and_then(|p| {
                p.parent()
                    .and_then(Path::file_name)
                    .map(|n| n.to_string_lossy().into_owned())
            })
            .unwrap_or_else(|| "run".into());
        super::coupled_run::fresh_out_named(&format!("{stem}-replay"))
    });
    eprintln!(
        "seaice replay: {} — {} of {} coupling steps recorded, peers {}; the ice of {} on run {run} over {}; outputs in {}",
        choice.file.display(),
        plan.steps,
        plan.scheduled_steps,
        plan.peers
            .iter()
            .map(|p| p.name.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        scene.display(),
        bus.transport.as_str(),
        out_dir.display()
    );
    if bus.transport == Backend::InProcess {
        bail!(
            "--transport inproc cannot replay: the ice runs as its own process; use iceoryx2 or zenoh"
        );
    }
    let exe = std::env::current_exe().context("locating the seaice executable")?;
    let mut args: Vec<OsString> = [
        "ice",
        "--scene",
        &scene.to_string_lossy(),
        "--out",
        &out_dir.to_string_lossy(),
        "--transport",
        bus.transport.as_str(),
        "--run-id",
        run.as_str(),
        "--timeout",
        &bus.timeout.as_secs_f64().to_string(),
        // The recorded schedule (the recorded handshakes hold it); a recording cut before its
        // end is played to its last complete step, then the ice is told why it stops.
        "--steps",
        &plan.scheduled_steps.to_string(),
    ]
    .iter()
    .map(OsString::from)
    .collect();
    if out.force {
        args.push("--force".into());
    }
    if let Some(r) = &choice.restart {
        args.extend(["--restart".into(), r.as_os_str().to_owned()]);
    }
    let mut peer_bus = bus.clone();
    if bus.transport == Backend::Zenoh {
        let hub = bus.zenoh_hub()?;
        args.extend(["--listen".into(), OsString::from(&hub)]);
        args.extend(bus.security.flags());
        peer_bus.listen = Vec::new();
        peer_bus.connect = vec![hub];
    }
    let t0 = Instant::now();
    let mut procs = vec![Supervised::spawn("ice", &exe, &args)?];
    // The replay speaks to the ice from a thread while this one watches the ice process: an
    // ice that fails (e.g. at start) ends the replay at once with its own account.
    let (plan, timeout) = (std::sync::Arc::new(plan), bus.timeout);
    let driver = {
        let plan = plan.clone();
        std::thread::Builder::new()
            .name("replay".into())
            .spawn(move || -> Result<ReplaySummary> {
                let transports = plan
                    .peers
                    .iter()
                    .map(|p| peer_bus.open(p.name.clone()))
                    .collect::<Result<Vec<_>>>()?;
                Ok(replay(&plan, transports, timeout)?)
            })
            .context("starting the replay thread")?
    };
    let ice = watch(
        &mut procs,
        timeout * 2 + timeout.saturating_mul(plan.steps.min(u32::MAX as u64) as u32),
    );
    if let Err(e) = ice {
        // The replay sees the ice gone within a liveness slice; give it that long to say why.
        let deadline = Instant::now() + std::time::Duration::from_secs(3);
        while !driver.is_finished() && Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        if !driver.is_finished() {
            return Err(e.context("the replay stopped: the ice failed"));
        }
        let played = driver
            .join()
            .map_err(|_| anyhow::anyhow!("the replay thread panicked"))?;
        return Err(match played {
            Err(r) => e.context(format!("the replay: {r}")),
            Ok(_) => e,
        });
    }
    let played = driver
        .join()
        .map_err(|_| anyhow::anyhow!("the replay thread panicked"))?;
    let summary = played.context("the replay")?;
    eprintln!(
        "seaice replay: {} steps played in {:.2} s; the ice's outputs are in {}",
        summary.steps,
        t0.elapsed().as_secs_f64(),
        out_dir.display()
    );
    let mut failure = None;
    if choice.compare {
        match &summary.first_difference {
            None => println!(
                "replay: the ice's feedback is identical to the recording: {} messages, {} values compared bit for bit",
                summary.compared, summary.values
            ),
            Some(d) => {
                println!(
                    "replay: the ice's feedback differs from the recording, first at {d} ({} of {} feedback messages differ)",
                    summary.differing, summary.compared
                );
                if choice.strict {
                    failure = Some(format!(
                        "the feedback differs from the recording, first at {d}"
                    ));
                }
            }
        }
    }
    if let Some(why) = &plan.aborted {
        println!("replay: note: the recorded run was aborted by {why}");
    }
    if let Some(b) = break_text(&plan) {
        bail!(
            "{}: {b}; the {} complete steps before it were replayed",
            choice.file.display(),
            plan.steps
        );
    }
    if let Some(f) = failure {
        bail!("{f} (--strict)");
    }
    Ok(())
}
