//! `seaice inspect RUN.mcap [--verify]`: what a recording holds and where it breaks.

use std::path::Path;

use anyhow::{Context, Result, bail};
use recorder::file::read_recording;
use recorder::inspect::{inspect, verify};
use recorder::record::RUN_METADATA;

use crate::scene::time::format_utc;

/// Prints the channels of a recording (messages, bytes, model-time range, steps, gaps and
/// repeats), its run description, and where it breaks; with `check`, decodes every message.
/// Fails if the file breaks, a message does not decode, or a field stream has gaps or repeats.
pub fn run_inspect(file: &Path, check: bool) -> Result<()> {
    let bytes =
        std::fs::read(file).with_context(|| format!("reading the recording {}", file.display()))?;
    let rec = read_recording(&bytes, file)?;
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
        if !c.gaps.is_empty() {
            faults.push(format!("{}: steps missing: {:?}", c.topic, c.gaps));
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
            "the file breaks at byte {} ({}); the last complete step before it is {}",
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
