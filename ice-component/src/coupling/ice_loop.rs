//! The ice side of the lagged coupling loop.
//!
//! 1. Read the ocean's handshake, check it provides every field the ice needs (an error names
//!    the missing one), announce the ice's own handshake.
//! 2. For every step k: receive the ocean fields of t_k, check they are those of step k (step
//!    index, model time `start + k × interval`, the handshake's grid), compute the feedback,
//!    publish it.
//! 3. Stop on the ocean's `Finish` (acknowledged with the ice's own `Finish`), or with an error
//!    on `Abort`, a timeout, a rejected message, or a dead peer (noticed within a fraction of a
//!    second: waits check the ocean's liveness between slices).
//! 4. Whatever error stops the loop is first sent to the ocean as `Abort { reason }` (unless the
//!    ocean itself aborted or is gone), so the ocean stops at once with the ice's reason.
//!
//! This is the ocean-only diagnostic loop of `seaice ice` without a scene (the bus-fault tests
//! drive it): its feedback is that of motionless, full ice cover (concentration 1, the
//! quadratic water stress of a current on ice at rest, the ocean heat flux taken up by the
//! ice). The model's coupled loop is [`super::coupled_loop`].

use std::time::{Duration, Instant};

use interfaces::protocol::{ProtocolError, Schedule, check_step_message};
use interfaces::transport::{receive_first_from, receive_from, wait_for_subscribers_of};
use interfaces::{
    Body, ComponentName, Control, Direction, Field, FieldSet, FieldSpec, Grid, Handshake, Message,
    PeerState, Publisher, Stream, Subscriber, Topic, Transport, TransportError, catalogue,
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
    /// The ocean's handshake announces no grid for its fields.
    #[error("the ocean's handshake announces no grid for its fields")]
    NoGrid,
    /// The ocean aborted.
    #[error("the ocean aborted the run: {0}")]
    Aborted(String),
    /// The ocean died.
    #[error("the ocean process is gone (waiting for {waiting_for})")]
    OceanGone {
        /// What the ice was waiting for, e.g. "the forcing of step 3".
        waiting_for: String,
    },
    /// A message from the ocean could not be decoded or is invalid (NaN, wrong size, version…).
    #[error("the ice rejected the ocean's message (waiting for {waiting_for}): {source}")]
    Rejected {
        /// What the ice was waiting for.
        waiting_for: String,
        /// Why.
        source: Box<TransportError>,
    },
    /// A valid message that is not the one expected now (step, model time, grid).
    #[error("the ice rejected the ocean's forcing: {0}")]
    Protocol(#[from] ProtocolError),
    /// A field that must be present is absent from a message.
    #[error("step {step}: ocean message lacks {name:?}")]
    FieldAbsent {
        /// Step.
        step: u64,
        /// Field.
        name: &'static str,
    },
}

impl IceLoopError {
    /// Whether the ocean should be told with an `Abort`: not when it aborted itself or is gone.
    pub fn tells_ocean(&self) -> bool {
        !matches!(
            self,
            IceLoopError::Aborted(_) | IceLoopError::OceanGone { .. }
        )
    }

    /// Wraps a transport error met while waiting for `waiting_for` from the ocean.
    fn waiting(e: TransportError, waiting_for: String) -> Self {
        match e {
            TransportError::PeerGone { .. } => IceLoopError::OceanGone { waiting_for },
            e @ TransportError::Decode { .. } => IceLoopError::Rejected {
                waiting_for,
                source: Box::new(e),
            },
            e => IceLoopError::Transport(e),
        }
    }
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

/// The ports of the ice's side of the ocean coupling.
pub struct IcePorts {
    /// The ocean's handshake.
    pub ocean_handshake: Box<dyn Subscriber>,
    /// The ocean's forcing.
    pub forcing: Box<dyn Subscriber>,
    /// The ocean's control stream.
    pub ocean_control: Box<dyn Subscriber>,
    /// The ice's handshake.
    pub handshake: Box<dyn Publisher>,
    /// The ice's feedback for the ocean.
    pub feedback: Box<dyn Publisher>,
    /// The ice's control stream.
    pub control: Box<dyn Publisher>,
}

impl std::fmt::Debug for IcePorts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IcePorts")
            .field("forcing", self.forcing.topic())
            .field("feedback", self.feedback.topic())
            .finish()
    }
}

impl IcePorts {
    /// Creates every subscriber and publisher of the ice's ocean coupling.
    pub fn open(t: &mut dyn Transport) -> Result<Self, TransportError> {
        let run = t.run().clone();
        let ice = t.component().clone();
        let ocean = ComponentName::ocean();
        Ok(Self {
            ocean_handshake: t.subscriber(&Topic::new(&run, &ocean, Stream::Handshake))?,
            forcing: t.subscriber(&Topic::new(&run, &ocean, Stream::ToIce))?,
            ocean_control: t.subscriber(&Topic::new(&run, &ocean, Stream::Control))?,
            handshake: t.publisher(&Topic::new(&run, &ice, Stream::Handshake))?,
            feedback: t.publisher(&Topic::new(&run, &ice, Stream::ToOcean))?,
            control: t.publisher(&Topic::new(&run, &ice, Stream::Control))?,
        })
    }
}

/// What the ocean sent while the ice waited for forcing.
#[derive(Clone, Debug, PartialEq)]
pub enum FromOcean {
    /// The forcing of the expected step, checked.
    Forcing(Message),
    /// The ocean finished the run (the `Finish` message).
    Finish(Message),
}

/// The schedule and grid the ocean's handshake fixes for the run.
#[derive(Clone, Debug, PartialEq)]
pub struct OceanTerms {
    /// The handshake itself.
    pub handshake: Handshake,
    /// Model time of each step.
    pub schedule: Schedule,
    /// Grid of the ocean's fields.
    pub grid: Grid,
}

/// Waits for the ocean's handshake (failing fast if the ocean was seen and has gone) and checks
/// it: every field of `needs` provided, a grid announced.
pub fn receive_ocean_handshake(
    t: &mut dyn Transport,
    sub: &mut dyn Subscriber,
    needs: &[&str],
    timeout: Duration,
) -> Result<OceanTerms, IceLoopError> {
    let what = || "the ocean's handshake".to_owned();
    let msg = receive_from(t, &ComponentName::ocean(), &what, sub, timeout)
        .map_err(|e| IceLoopError::waiting(e, what()))?;
    let Body::Handshake(hs) = msg.body else {
        unreachable!("decode_for checks the stream")
    };
    for need in needs {
        if !hs.provides.iter().any(|p| p.name == *need) {
            return Err(IceLoopError::MissingField((*need).to_owned()));
        }
    }
    let grid = hs.grid.clone().ok_or(IceLoopError::NoGrid)?;
    Ok(OceanTerms {
        schedule: Schedule {
            start_s: hs.start_time_s,
            interval_s: hs.coupling_interval_s,
        },
        grid,
        handshake: hs,
    })
}

/// Waits for the ocean's forcing of `step` (or its `Finish`), watching the ocean's liveness, and
/// checks the forcing is that of `step`: step index, model time, the handshake's grid.
pub fn receive_forcing(
    t: &mut dyn Transport,
    ports: &mut IcePorts,
    step: u64,
    terms: &OceanTerms,
    timeout: Duration,
) -> Result<FromOcean, IceLoopError> {
    let ocean = ComponentName::ocean();
    let what = || format!("the forcing of step {step}");
    loop {
        let (which, msg) = receive_first_from(
            t,
            &ocean,
            &what,
            &mut [&mut *ports.forcing, &mut *ports.ocean_control],
            timeout,
        )
        .map_err(|e| IceLoopError::waiting(e, what()))?;
        if which == 1 {
            match msg.body {
                Body::Control(Control::Finish) => return Ok(FromOcean::Finish(msg)),
                Body::Control(Control::Abort { reason }) => {
                    return Err(IceLoopError::Aborted(reason));
                }
                _ => continue,
            }
        }
        let topic = ports.forcing.topic().to_string();
        check_step_message(&msg, &topic, step, &terms.schedule, &terms.grid)?;
        return Ok(FromOcean::Forcing(msg));
    }
}

/// Tells the ocean why the ice stops (`Abort` with the error as reason), unless the ocean
/// aborted itself or is gone, and stays until the ocean has left (at most
/// [`ABORT_LINGER`](interfaces::transport::ABORT_LINGER)) so the message reaches it. Best
/// effort: a failure to send is logged.
pub fn tell_ocean(
    t: &mut dyn Transport,
    control: &mut dyn Publisher,
    step: u64,
    model_time_s: f64,
    why: &IceLoopError,
) {
    use interfaces::transport::{ABORT_LINGER, publish_abort, wait_until_gone};
    if why.tells_ocean() && publish_abort(control, step, model_time_s, &why.to_string()) {
        wait_until_gone(t, &ComponentName::ocean(), ABORT_LINGER);
    }
}

/// Runs the ice side against the ocean until it finishes. Any error is sent to the ocean as an
/// `Abort` first (see [`tell_ocean`]).
pub fn run_ice_loop(
    t: &mut dyn Transport,
    timeout: Duration,
) -> Result<IceLoopSummary, IceLoopError> {
    let mut ports = IcePorts::open(t)?;
    let mut at = (0, 0.0);
    let result = ice_at_rest_loop(t, &mut ports, timeout, &mut at);
    if let Err(e) = &result {
        tell_ocean(t, &mut *ports.control, at.0, at.1, e);
    }
    result
}

/// The loop itself; `at` follows the step and model time reached (for the `Abort` header).
fn ice_at_rest_loop(
    t: &mut dyn Transport,
    ports: &mut IcePorts,
    timeout: Duration,
    at: &mut (u64, f64),
) -> Result<IceLoopSummary, IceLoopError> {
    let ocean = ComponentName::ocean();
    tracing::info!(run = %t.run(), "ice: waiting for the ocean's handshake");
    let terms = receive_ocean_handshake(t, &mut *ports.ocean_handshake, &NEEDS, timeout)?;
    let hs = &terms.handshake;
    *at = (0, hs.start_time_s);
    let needs = catalogue::fields_of(Direction::OceanToIce)
        .filter(|q| NEEDS.contains(&q.name))
        .map(FieldSpec::of)
        .collect();
    let provides = catalogue::fields_of(Direction::IceToOcean)
        .map(FieldSpec::of)
        .collect();
    for p in [
        &mut ports.handshake,
        &mut ports.feedback,
        &mut ports.control,
    ] {
        wait_for_subscribers_of(t, &ocean, &mut **p, 1, timeout)
            .map_err(|e| IceLoopError::waiting(e, "the ocean's subscribers".into()))?;
    }
    let (run, ice) = (t.run().clone(), t.component().clone());
    ports.handshake.publish(&Message::new(
        &run,
        &ice,
        0,
        hs.start_time_s,
        Body::Handshake(Handshake {
            provides,
            needs,
            grid: Some(terms.grid.clone()),
            coupling_interval_s: hs.coupling_interval_s,
            start_time_s: hs.start_time_s,
            end_time_s: hs.end_time_s,
        }),
    ))?;

    let mut summary = IceLoopSummary::default();
    let mut busy = 0.0;
    loop {
        let step = summary.steps;
        *at = (step, terms.schedule.time_of(step));
        let msg = match receive_forcing(t, ports, step, &terms, timeout)? {
            FromOcean::Forcing(msg) => msg,
            FromOcean::Finish(msg) => {
                // Acknowledge, so the ocean knows the run closed cleanly before it exits
                // (a publisher that leaves may take undelivered messages with it).
                ports.control.publish(&Message::new(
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
        };
        let t0 = Instant::now();
        let Some((_, set)) = msg.body.field_set() else {
            unreachable!("check_step_message checks for fields")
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
        ports.feedback.publish(&Message::new(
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
