//! The ice side of the lagged coupling loop.
//!
//! 1. Read the ocean's handshake, check it provides every field the ice needs (an error names
//!    the missing one), announce the ice's own handshake.
//! 2. For every step: receive the ocean fields of t_k, compute the feedback, publish it.
//! 3. Stop on the ocean's `Finish` (acknowledged with the ice's own `Finish`), or with an error
//!    on `Abort`, a timeout, or a dead peer.
//!
//! The feedback computed here is the ice-at-rest feedback (concentration 1, the quadratic
//! water stress of a current on motionless ice, the ocean heat flux taken up by the ice): the
//! stand-in until the SPH dynamics and column thermodynamics of the later issues are wired in.

use std::time::{Duration, Instant};

use interfaces::transport::receive_first;
use interfaces::{
    Body, ComponentName, Control, Direction, Field, FieldSet, FieldSpec, Handshake, Message,
    PeerState, Stream, Topic, Transport, TransportError, catalogue,
};
use thiserror::Error;

/// Water density ρ_w, kg/m³ (Table 1).
pub const RHO_WATER: f64 = 1006.0;
/// Ice-water drag coefficient c_w (Table 1).
pub const C_WATER: f64 = 0.0025;

/// Why the ice loop stopped early.
#[derive(Debug, Error)]
pub enum IceLoopError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The ocean does not provide a field the ice needs.
    #[error("the ocean's handshake does not provide {0:?}, which the ice needs")]
    MissingField(String),
    /// The ocean aborted.
    #[error("the ocean aborted the run: {0}")]
    Aborted(String),
    /// The ocean died.
    #[error("the ocean process is gone (waiting for step {step})")]
    OceanGone {
        /// Step waited for.
        step: u64,
    },
    /// A field that must be present is absent from a message.
    #[error("step {step}: ocean message lacks {name:?}")]
    FieldAbsent {
        /// Step.
        step: u64,
        /// Field.
        name: &'static str,
    },
}

/// What the ice loop did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IceLoopSummary {
    /// Steps completed.
    pub steps: u64,
    /// Bytes of forcing values received.
    pub forcing_bytes: u64,
    /// Mean wall time from receiving forcing to publishing feedback, s.
    pub mean_step_s: f64,
}

/// Fields the ice needs from the ocean in the demo loop.
pub const NEEDS: [&str; 3] = ["u_ocean", "v_ocean", "q_ocean"];

/// Feedback of motionless, full ice cover: τ = ρ_w c_w |V_w| V_w (the stress the current
/// exerts on the ice, exerted back on the ocean with opposite sign), heat flux Q_w into the ice.
pub fn ice_at_rest_feedback(
    u: &[f64],
    v: &[f64],
    q_w: &[f64],
    grid: &interfaces::Grid,
) -> FieldSet {
    let n = u.len();
    let mut tau_x = Vec::with_capacity(n);
    let mut tau_y = Vec::with_capacity(n);
    for (&uu, &vv) in u.iter().zip(v) {
        let s = uu.hypot(vv);
        tau_x.push(-RHO_WATER * C_WATER * s * uu);
        tau_y.push(-RHO_WATER * C_WATER * s * vv);
    }
    let values = |name: &str| -> Vec<f64> {
        match name {
            "ice_concentration" => vec![1.0; n],
            "tau_x_ice_ocean" => tau_x.clone(),
            "tau_y_ice_ocean" => tau_y.clone(),
            "q_ice_ocean" => q_w.iter().map(|q| -q).collect(),
            _ => vec![0.0; n],
        }
    };
    FieldSet {
        grid: grid.clone(),
        fields: catalogue::fields_of(Direction::IceToOcean)
            .map(|q| Field {
                name: q.name.into(),
                unit: q.unit.into(),
                data: values(q.name),
            })
            .collect(),
    }
}

/// Runs the ice side against the ocean until it finishes.
pub fn run_ice_loop(
    t: &mut dyn Transport,
    timeout: Duration,
) -> Result<IceLoopSummary, IceLoopError> {
    let run = t.run().clone();
    let ice = t.component().clone();
    let ocean = ComponentName::ocean();
    let mut ocean_hs = t.subscriber(&Topic::new(&run, &ocean, Stream::Handshake))?;
    let mut forcing = t.subscriber(&Topic::new(&run, &ocean, Stream::ToIce))?;
    let mut ocean_control = t.subscriber(&Topic::new(&run, &ocean, Stream::Control))?;
    let mut hs_pub = t.publisher(&Topic::new(&run, &ice, Stream::Handshake))?;
    let mut feedback = t.publisher(&Topic::new(&run, &ice, Stream::ToOcean))?;
    let mut control_pub = t.publisher(&Topic::new(&run, &ice, Stream::Control))?;

    let theirs = ocean_hs.receive(timeout)?;
    let start = theirs.header.model_time_s;
    let Body::Handshake(hs) = theirs.body else {
        unreachable!("decode_for checks the stream")
    };
    for need in NEEDS {
        if !hs.provides.iter().any(|p| p.name == need) {
            let why = IceLoopError::MissingField(need.to_owned());
            let _ = control_pub.publish(&Message::new(
                &run,
                &ice,
                0,
                start,
                Body::Control(Control::Abort {
                    reason: why.to_string(),
                }),
            ));
            return Err(why);
        }
    }
    let needs = catalogue::fields_of(Direction::OceanToIce)
        .filter(|q| NEEDS.contains(&q.name))
        .map(FieldSpec::of)
        .collect();
    let provides = catalogue::fields_of(Direction::IceToOcean)
        .map(FieldSpec::of)
        .collect();
    for p in [&mut hs_pub, &mut feedback, &mut control_pub] {
        p.wait_for_subscribers(1, timeout)?;
    }
    hs_pub.publish(&Message::new(
        &run,
        &ice,
        0,
        start,
        Body::Handshake(Handshake {
            provides,
            needs,
            grid: hs.grid.clone(),
            coupling_interval_s: hs.coupling_interval_s,
            start_time_s: hs.start_time_s,
            end_time_s: hs.end_time_s,
        }),
    ))?;

    let mut summary = IceLoopSummary::default();
    let mut busy = 0.0;
    loop {
        let (which, msg) = match receive_first(&mut [&mut *forcing, &mut *ocean_control], timeout) {
            Ok(x) => x,
            Err(TransportError::Timeout { .. }) if t.peer_state(&ocean)? != PeerState::Alive => {
                return Err(IceLoopError::OceanGone {
                    step: summary.steps,
                });
            }
            Err(e) => return Err(e.into()),
        };
        if which == 1 {
            match msg.body {
                Body::Control(Control::Finish) => {
                    // Acknowledge, so the ocean knows the run closed cleanly before it exits
                    // (a publisher that leaves may take undelivered messages with it).
                    control_pub.publish(&Message::new(
                        &run,
                        &ice,
                        msg.header.step,
                        msg.header.model_time_s,
                        Body::Control(Control::Finish),
                    ))?;
                    // Stay until the ocean has taken it and left: a message is delivered only
                    // while its publisher exists.
                    let deadline = Instant::now() + timeout;
                    while t.peer_state(&ocean)? == PeerState::Alive && Instant::now() < deadline {
                        std::thread::sleep(Duration::from_millis(5));
                    }
                    break;
                }
                Body::Control(Control::Abort { reason }) => {
                    return Err(IceLoopError::Aborted(reason));
                }
                _ => continue,
            }
        }
        let t0 = Instant::now();
        let step = msg.header.step;
        let Some((_, set)) = msg.body.field_set() else {
            unreachable!("decode_for checks the stream")
        };
        let get = |name: &'static str| {
            set.get(name)
                .map(|f| f.data.as_slice())
                .ok_or(IceLoopError::FieldAbsent { step, name })
        };
        let fb = ice_at_rest_feedback(get("u_ocean")?, get("v_ocean")?, get("q_ocean")?, &set.grid);
        summary.forcing_bytes += set
            .fields
            .iter()
            .map(|f| 8 * f.data.len() as u64)
            .sum::<u64>();
        feedback.publish(&Message::new(
            &run,
            &ice,
            step,
            msg.header.model_time_s,
            Body::IceToOcean(fb),
        ))?;
        busy += t0.elapsed().as_secs_f64();
        summary.steps += 1;
        tracing::debug!(step, "ice step done");
    }
    summary.mean_step_s = if summary.steps > 0 {
        busy / summary.steps as f64
    } else {
        0.0
    };
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stress_is_quadratic_and_opposes_the_current_on_the_ocean() {
        let g = interfaces::testkit::cartesian_grid(2, 1);
        let fb = ice_at_rest_feedback(&[0.5, 0.0], &[0.0, -1.0], &[2.0, 2.0], &g);
        let tx = &fb.get("tau_x_ice_ocean").unwrap().data;
        let ty = &fb.get("tau_y_ice_ocean").unwrap().data;
        assert!((tx[0] + 1006.0 * 0.0025 * 0.25).abs() < 1e-12);
        assert!((ty[1] - 1006.0 * 0.0025 * 1.0).abs() < 1e-12);
        assert_eq!(fb.get("q_ice_ocean").unwrap().data, vec![-2.0, -2.0]);
    }
}
