//! The coupling loop of a forcing process (ocean or atmosphere), lagged and sequential:
//!
//! 1. publish the handshake (name, schema, provided fields, grid, coupling interval) and read
//!    the ice's; stop with an error naming the field if the ice needs one this process does
//!    not provide;
//! 2. for every step k: publish the fields at t_k, then wait for the ice's feedback of step k
//!    (which this process would use for step k+1);
//! 3. publish `Finish` and wait for the ice's `Finish` in return.
//!
//! Every wait has a timeout and watches the ice's liveness between slices of at most
//! [`interfaces::transport::LIVENESS_SLICE`], so a dead ice is reported within a fraction of a
//! second. The ice's feedback is checked like the ice checks the forcing: step index, model
//! time `start + k × interval`, the grid of the ice's handshake. Whatever error stops the loop
//! is first sent to the ice as `Abort { reason }` (unless the ice aborted itself or is gone).

use std::time::Duration;

use interfaces::protocol::{ProtocolError, Schedule, check_step_message};
use interfaces::transport::{
    ABORT_LINGER, publish_abort, receive_first_from, receive_from, wait_for_subscribers_of,
    wait_until_gone,
};
use interfaces::{
    Body, ComponentName, Control, Direction, FieldSet, FieldSpec, Grid, Handshake, Message,
    Publisher, Stream, Subscriber, Topic, Transport, TransportError, catalogue,
};
use thiserror::Error;

/// Why a forcing run stopped early.
#[derive(Debug, Error)]
pub enum DriverError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The ice needs a field this process does not provide.
    #[error("the ice needs {name:?} ({direction:?}), which {producer} does not provide")]
    MissingField {
        /// Field.
        name: String,
        /// Direction.
        direction: Direction,
        /// This process.
        producer: ComponentName,
    },
    /// The ice's coupling interval differs.
    #[error("coupling interval mismatch: ice {ice} s, {producer} {ours} s")]
    Interval {
        /// Ice's.
        ice: f64,
        /// Ours.
        ours: f64,
        /// This process.
        producer: ComponentName,
    },
    /// The ice died.
    #[error("the ice process is gone (waiting for {waiting_for})")]
    IceGone {
        /// What this process was waiting for, e.g. "the feedback of step 3".
        waiting_for: String,
    },
    /// A message from the ice could not be decoded or is invalid.
    #[error("{producer} rejected the ice's message (waiting for {waiting_for}): {source}")]
    Rejected {
        /// This process.
        producer: ComponentName,
        /// What it was waiting for.
        waiting_for: String,
        /// Why.
        source: Box<TransportError>,
    },
    /// A valid message of the ice that is not the one expected now (step, model time, grid).
    #[error("{producer} rejected the ice's feedback: {source}")]
    Protocol {
        /// This process.
        producer: ComponentName,
        /// What is wrong.
        source: ProtocolError,
    },
    /// The ice aborted the run.
    #[error("the ice aborted the run: {0}")]
    Aborted(String),
    /// A message of the wrong kind arrived.
    #[error("unexpected message on {topic}: {what}")]
    Unexpected {
        /// Topic.
        topic: String,
        /// What came.
        what: String,
    },
}

/// What a forcing process publishes and when.
#[derive(Clone, Debug)]
pub struct ForcingPlan {
    /// The stream direction this process provides.
    pub provides: Direction,
    /// The feedback direction it consumes from the ice.
    pub feedback: Direction,
    /// Grid of the published fields.
    pub grid: Grid,
    /// Start of the run, s since 1970-01-01 UTC.
    pub start_time_s: f64,
    /// Coupling interval, s.
    pub interval_s: f64,
    /// Number of coupling steps.
    pub steps: u64,
    /// Longest wait for any single message.
    pub timeout: Duration,
}

/// Summary of a completed forcing run.
#[derive(Clone, Debug, PartialEq)]
pub struct ForcingSummary {
    /// Steps exchanged.
    pub steps: u64,
    /// Bytes-free check: sum over steps of the mean of the first feedback field (a fingerprint
    /// of what the ice sent, for comparing runs).
    pub feedback_fingerprint: f64,
}

impl DriverError {
    /// Whether the ice should be told with an `Abort`: not when it aborted itself or is gone.
    pub fn tells_ice(&self) -> bool {
        !matches!(self, DriverError::Aborted(_) | DriverError::IceGone { .. })
    }

    fn waiting(e: TransportError, producer: &ComponentName, waiting_for: String) -> Self {
        match e {
            TransportError::PeerGone { .. } => DriverError::IceGone { waiting_for },
            e @ TransportError::Decode { .. } => DriverError::Rejected {
                producer: producer.clone(),
                waiting_for,
                source: Box::new(e),
            },
            e => DriverError::Transport(e),
        }
    }
}

/// The ports of a forcing process's coupling with the ice.
struct Ports {
    ice_handshake: Box<dyn Subscriber>,
    feedback: Box<dyn Subscriber>,
    ice_control: Box<dyn Subscriber>,
    handshake: Box<dyn Publisher>,
    data: Box<dyn Publisher>,
    control: Box<dyn Publisher>,
}

/// Runs the loop: `fields(t)` gives the fields at model time `t`. Any error is sent to the ice
/// as an `Abort` first.
pub fn run_forcing(
    t: &mut dyn Transport,
    plan: &ForcingPlan,
    fields: &mut dyn FnMut(f64) -> FieldSet,
) -> Result<ForcingSummary, DriverError> {
    let run = t.run().clone();
    let me = t.component().clone();
    let ice = ComponentName::ice();
    let mut ports = Ports {
        ice_handshake: t.subscriber(&Topic::new(&run, &ice, Stream::Handshake))?,
        feedback: t.subscriber(&Topic::new(&run, &ice, plan.feedback.stream()))?,
        ice_control: t.subscriber(&Topic::new(&run, &ice, Stream::Control))?,
        handshake: t.publisher(&Topic::new(&run, &me, Stream::Handshake))?,
        data: t.publisher(&Topic::new(&run, &me, Stream::ToIce))?,
        control: t.publisher(&Topic::new(&run, &me, Stream::Control))?,
    };
    let mut at = (0, plan.start_time_s);
    let result = forcing_loop(t, &mut ports, plan, fields, &mut at);
    if let Err(e) = &result
        && e.tells_ice()
        && publish_abort(&mut *ports.control, at.0, at.1, &e.to_string())
    {
        wait_until_gone(t, &ComponentName::ice(), ABORT_LINGER);
    }
    result
}

/// The loop itself; `at` follows the step and model time reached (for the `Abort` header).
fn forcing_loop(
    t: &mut dyn Transport,
    ports: &mut Ports,
    plan: &ForcingPlan,
    fields: &mut dyn FnMut(f64) -> FieldSet,
    at: &mut (u64, f64),
) -> Result<ForcingSummary, DriverError> {
    let run = t.run().clone();
    let me = t.component().clone();
    let ice = ComponentName::ice();
    let provides: Vec<FieldSpec> = catalogue::fields_of(plan.provides)
        .map(FieldSpec::of)
        .collect();
    let needs: Vec<FieldSpec> = catalogue::fields_of(plan.feedback)
        .filter(|q| !q.optional)
        .map(FieldSpec::of)
        .collect();
    let hs = Message::new(
        &run,
        &me,
        0,
        plan.start_time_s,
        Body::Handshake(Handshake {
            provides: provides.clone(),
            needs,
            grid: Some(plan.grid.clone()),
            coupling_interval_s: plan.interval_s,
            start_time_s: plan.start_time_s,
            end_time_s: plan.start_time_s + plan.interval_s * plan.steps as f64,
        }),
    );
    for p in [&mut ports.handshake, &mut ports.data, &mut ports.control] {
        wait_for_subscribers_of(t, &ice, &mut **p, 1, plan.timeout)
            .map_err(|e| DriverError::waiting(e, &me, "the ice's subscribers".into()))?;
    }
    ports.handshake.publish(&hs)?;

    let what = || "the ice's handshake".to_owned();
    let theirs = receive_from(t, &ice, &what, &mut *ports.ice_handshake, plan.timeout)
        .map_err(|e| DriverError::waiting(e, &me, what()))?;
    let Body::Handshake(theirs) = theirs.body else {
        unreachable!("decode_for checks the stream")
    };
    for need in theirs.needs.iter().filter(|n| n.direction == plan.provides) {
        if !provides.iter().any(|p| p.name == need.name) {
            return Err(DriverError::MissingField {
                name: need.name.clone(),
                direction: need.direction,
                producer: me.clone(),
            });
        }
    }
    if (theirs.coupling_interval_s - plan.interval_s).abs() > 1e-9 * plan.interval_s {
        return Err(DriverError::Interval {
            ice: theirs.coupling_interval_s,
            ours: plan.interval_s,
            producer: me.clone(),
        });
    }
    let schedule = Schedule {
        start_s: plan.start_time_s,
        interval_s: plan.interval_s,
    };
    let ice_grid: Grid = theirs.grid.clone().unwrap_or_else(|| plan.grid.clone());
    let feedback_topic = ports.feedback.topic().to_string();

    let mut fingerprint = 0.0;
    for step in 0..plan.steps {
        let t_k = schedule.time_of(step);
        *at = (step, t_k);
        let set = fields(t_k);
        ports.data.publish(&Message::new(
            &run,
            &me,
            step,
            t_k,
            Body::fields(plan.provides, set),
        ))?;
        let what = || format!("the feedback of step {step}");
        let (which, reply) = receive_first_from(
            t,
            &ice,
            &what,
            &mut [&mut *ports.feedback, &mut *ports.ice_control],
            plan.timeout,
        )
        .map_err(|e| DriverError::waiting(e, &me, what()))?;
        if which == 1 {
            match reply.body {
                Body::Control(Control::Abort { reason }) => {
                    return Err(DriverError::Aborted(reason));
                }
                other => {
                    return Err(DriverError::Unexpected {
                        topic: ports.ice_control.topic().to_string(),
                        what: format!("{other:?} while waiting for feedback of step {step}"),
                    });
                }
            }
        }
        check_step_message(&reply, &feedback_topic, step, &schedule, &ice_grid).map_err(
            |source| DriverError::Protocol {
                producer: me.clone(),
                source,
            },
        )?;
        if let Some((_, set)) = reply.body.field_set()
            && let Some(f) = set.fields.first()
        {
            fingerprint += f.data.iter().sum::<f64>() / f.data.len() as f64;
        }
    }
    *at = (plan.steps, schedule.time_of(plan.steps));
    ports.control.publish(&Message::new(
        &run,
        &me,
        plan.steps,
        schedule.time_of(plan.steps),
        Body::Control(Control::Finish),
    ))?;
    // Wait for the ice to acknowledge before leaving: a departing publisher may take messages
    // not yet taken by a subscriber with it.
    let what = || "the ice's Finish".to_owned();
    let ack = receive_from(t, &ice, &what, &mut *ports.ice_control, plan.timeout)
        .map_err(|e| DriverError::waiting(e, &me, what()))?;
    match ack.body {
        Body::Control(Control::Finish) => {}
        Body::Control(Control::Abort { reason }) => return Err(DriverError::Aborted(reason)),
        other => {
            return Err(DriverError::Unexpected {
                topic: ports.ice_control.topic().to_string(),
                what: format!("{other:?} instead of the ice's Finish"),
            });
        }
    }
    Ok(ForcingSummary {
        steps: plan.steps,
        feedback_fingerprint: fingerprint,
    })
}
