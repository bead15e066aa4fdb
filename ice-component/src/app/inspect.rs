//! `seaice inspect RUN.mcap [--verify]`: what a recording holds and where it breaks.

use std::path::Path;

use anyhow::{Context, Result, bail};
use recorder::file::read_recording;
use recorder::inspect::{decode_recorded, inspect, verify};
use recorder::record::RUN_METADATA;

use crate::scene::time::format_utc;

/// Prints the channels of a recording (messages, bytes, model-time range, steps, gaps and
/// repeats), its run description, and where it breaks; with `check`, decodes every message.
/// Fails if the file breaks, a message does not decode, or a field stream has gaps or repeats.
pub fn run_inspect(file: &Path, check: bool, export: Option<(&str, &Path)>) -> Result<()> {
    let bytes =
        std::fs::read(file).with_context(|| format!("reading the recording {}", file.display()))?;
    let rec = read_recording(&bytes, file)?;
    if let Some((stream, out)) = export {
        return export_stream(file, &rec, stream, out);
    }
    let ins = inspect(&rec);
    println!(
        "{}: {:.3} MB, {} complete messages on {} channels; {}",
        file.display(),
        ins.bytes as f64 / 1e6,
        ins.messages,
        ins.channels.len(),
        match &ins.broken {
            None => "whole (summary and index present)".to_owned(),
            Some(b) => format!("BREAKS at byte {}: {}", b.offset, b.reason),
        }
    );
    if let Some(m) = rec.metadata(RUN_METADATA) {
        let get = |k: &str| m.get(k).map_or("?", String::as_str);
        println!(
            "run {} recorded by seaice {} over {}; scene {}{}",
            get("run_id"),
            get("version"),
            get("transport"),
            get("scene"),
            m.get("steps")
                .map(|s| format!(", --steps {s}"))
                .unwrap_or_default()
        );
    }
    let w = ins
        .channels
        .iter()
        .map(|c| c.topic.len())
        .max()
        .unwrap_or(7);
    println!(
        "{:<w$} {:>8} {:>10}  {:<20} {:<20}  steps",
        "channel", "messages", "bytes", "model time from", "to"
    );
    let mut faults = Vec::new();
    for c in &ins.channels {
        let steps = c
            .step_runs
            .iter()
            .map(|(a, b)| {
                if a == b {
                    a.to_string()
                } else {
                    format!("{a}-{b}")
                }
            })
            .collect::<Vec<_>>()
            .join(", ");
        let kinds = c
            .kinds
            .iter()
            .map(|(k, n)| format!("{n} {k}"))
            .collect::<Vec<_>>()
            .join(", ");
        println!(
            "{:<w$} {:>8} {:>10}  {:<20} {:<20}  {}",
            c.topic,
            c.messages,
            c.bytes,
            format_utc(c.time_range_s.0),
            format_utc(c.time_range_s.1),
            if steps.is_empty() { kinds } else { steps }
        );
        if c.missing > 0 {
            faults.push(format!(
                "{}: {} steps missing: {:?}{}",
                c.topic,
                c.missing,
                c.gaps,
                if c.missing > c.gaps.len() as u64 {
                    " …"
                } else {
                    ""
                }
            ));
        }
        if !c.repeats.is_empty() {
            faults.push(format!("{}: steps repeated: {:?}", c.topic, c.repeats));
        }
    }
    for (i, topic, why) in &ins.undecodable {
        faults.push(format!("message {i} ({topic}) does not decode: {why}"));
    }
    if check {
        match verify(&rec) {
            Ok(n) => println!("verify: all {n} messages decode with the codec (schema version 1)"),
            Err((i, topic, seq, why)) => faults.push(format!(
                "verify: message {i} of the file ({topic}, sequence {seq}) is the first that does not decode: {why}"
            )),
        }
    }
    if let Some(b) = &ins.broken {
        faults.push(format!(
            "the file breaks at byte {} ({}); the last field message before it is of step {}",
            b.offset,
            b.reason,
            ins.last_step
                .map_or_else(|| "none".into(), |s| s.to_string())
        ));
    }
    if faults.is_empty() {
        println!("no gaps, no repeated steps");
        Ok(())
    } else {
        for f in &faults {
            println!("fault: {f}");
        }
        bail!("{}: {}", file.display(), faults.join("; "))
    }
}

/// `--export STREAM --out FILE.nc`: the field messages of the channel whose topic ends with
/// `/STREAM` (e.g. `ocean/to-ice`, `ice/to-ocean`) as CF NetCDF.
fn export_stream(
    file: &Path,
    rec: &recorder::file::Recording,
    stream: &str,
    out: &Path,
) -> Result<()> {
    let suffix = format!("/{}", stream.trim_start_matches('/'));
    let mut topics: Vec<&str> = rec
        .messages
        .iter()
        .map(|m| m.topic.as_str())
        .filter(|t| t.ends_with(&suffix))
        .collect();
    topics.sort_unstable();
    topics.dedup();
    if topics.iter().any(|t| t.ends_with("/diagnostics")) {
        bail!(
            "{}: {suffix:?} is a diagnostics channel (JSON records); --export writes the fields of a field stream (ocean/to-ice, atmosphere/to-ice, ice/to-ocean, ice/to-atmosphere)",
            file.display()
        );
    }
    let topic = match topics.as_slice() {
        [one] => one.to_string(),
        [] => {
            let mut all: Vec<&str> = rec.messages.iter().map(|m| m.topic.as_str()).collect();
            all.sort_unstable();
            all.dedup();
            bail!(
                "{}: no channel ends with {suffix:?}; the field streams are {}",
                file.display(),
                all.iter()
                    .filter(|t| t.contains("/to-"))
                    .map(|t| t.splitn(3, '/').nth(2).unwrap_or(t))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
        many => bail!(
            "{}: {suffix:?} matches {many:?}; give more of the topic",
            file.display()
        ),
    };
    let mut msgs = Vec::new();
    for (i, m) in rec.messages.iter().enumerate() {
        if m.topic == topic {
            msgs.push(decode_recorded(rec, i).map_err(|why| {
                anyhow::anyhow!(
                    "{}: message {i} ({topic}) does not decode: {why}",
                    file.display()
                )
            })?);
        }
    }
    crate::output::stream_netcdf::write_stream(out, &topic, &msgs)?;
    println!(
        "{}: {} steps of {topic} written to {}",
        file.display(),
        msgs.len(),
        out.display()
    );
    if let Some(b) = &rec.broken {
        eprintln!(
            "{}: note: the file breaks at byte {} ({}); the steps before it were exported",
            file.display(),
            b.offset,
            b.reason
        );
    }
    Ok(())
}
