//! # recorder — records every coupling exchange and replays it
//!
//! The recorder is a passive subscriber of every stream of a run ([`recorded_topics`]); it
//! writes the recording file ([`file`]: MCAP, one channel per topic, the wire bytes as they
//! crossed the bus) with [`record::record`]. [`replay`] reads a recording back: the forcing
//! it plays in place of the ocean and the atmosphere, the feedback it compares.

pub mod file;
pub mod inspect;
pub mod record;
pub mod replay;

use interfaces::{ComponentName, RunId, Stream, Topic};

/// Every topic of a run that a recorder subscribes to: each stream of the ocean, atmosphere and
/// ice, in a fixed order (so channel ids in a recording are stable).
pub fn recorded_topics(run: &RunId) -> Vec<Topic> {
    let producers = [
        ComponentName::ocean(),
        ComponentName::atmosphere(),
        ComponentName::ice(),
    ];
    let mut out = Vec::new();
    for p in &producers {
        for s in Stream::ALL {
            let produced = match s {
                Stream::Handshake | Stream::Control | Stream::Diagnostics => true,
                Stream::ToIce => *p != ComponentName::ice(),
                Stream::ToOcean | Stream::ToAtmosphere => *p == ComponentName::ice(),
            };
            if produced {
                out.push(Topic::new(run, p, s));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stream_of_a_run_is_recorded_once() {
        let run = RunId::new("r").unwrap();
        let t: Vec<String> = recorded_topics(&run)
            .iter()
            .map(ToString::to_string)
            .collect();
        assert_eq!(
            t,
            [
                "seaice/r/ocean/handshake",
                "seaice/r/ocean/to-ice",
                "seaice/r/ocean/control",
                "seaice/r/ocean/diagnostics",
                "seaice/r/atmosphere/handshake",
                "seaice/r/atmosphere/to-ice",
                "seaice/r/atmosphere/control",
                "seaice/r/atmosphere/diagnostics",
                "seaice/r/ice/handshake",
                "seaice/r/ice/to-ocean",
                "seaice/r/ice/to-atmosphere",
                "seaice/r/ice/control",
                "seaice/r/ice/diagnostics",
            ]
        );
    }
}
