//! The coupling loop of a forcing process (ocean or atmosphere), lagged and sequential:
//!
//! 1. publish the handshake (name, schema, provided fields, grid, coupling interval) and read
//!    the ice's; stop with an error naming the field if the ice needs one this process does
//!    not provide;
//! 2. for every step k: publish the fields at t_k, then wait for the ice's feedback of step k
//!    (which this process would use for step k+1);
//! 3. publish `Finish` and wait for the ice's `Finish` in return.
//!
//! Every wait has a timeout; a timeout while the ice is gone is reported as such.

use std::time::Duration;

use interfaces::transport::receive_first;
use interfaces::{
    Body, ComponentName, Control, Direction, FieldSet, FieldSpec, Grid, Handshake, Message,
    PeerState, Stream, Topic, Transport, TransportError, catalogue,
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
    /// The ice stopped answering.
    #[error("the ice is gone (no feedback for step {step}): {source}")]
    IceGone {
        /// Step.
        step: u64,
        /// The timeout.
        source: Box<TransportError>,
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

/// Runs the loop: `fields(t)` gives the fields at model time `t`.
pub fn run_forcing(
    t: &mut dyn Transport,
    plan: &ForcingPlan,
    fields: &mut dyn FnMut(f64) -> FieldSet,
) -> Result<ForcingSummary, DriverError> {
    let run = t.run().clone();
    let me = t.component().clone();
    let ice = ComponentName::ice();
    let mut ice_handshake = t.subscriber(&Topic::new(&run, &ice, Stream::Handshake))?;
    let feedback_stream = plan.feedback.stream();
    let mut feedback = t.subscriber(&Topic::new(&run, &ice, feedback_stream))?;
    let mut ice_control = t.subscriber(&Topic::new(&run, &ice, Stream::Control))?;
    let mut hs_pub = t.publisher(&Topic::new(&run, &me, Stream::Handshake))?;
    let mut data_pub = t.publisher(&Topic::new(&run, &me, Stream::ToIce))?;
    let mut control_pub = t.publisher(&Topic::new(&run, &me, Stream::Control))?;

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
    for p in [&mut hs_pub, &mut data_pub, &mut control_pub] {
        p.wait_for_subscribers(1, plan.timeout)?;
    }
    hs_pub.publish(&hs)?;

    let theirs = ice_handshake.receive(plan.timeout)?;
    let Body::Handshake(theirs) = theirs.body else {
        unreachable!("decode_for checks the stream")
    };
    for need in theirs.needs.iter().filter(|n| n.direction == plan.provides) {
        if !provides.iter().any(|p| p.name == need.name) {
            let err = DriverError::MissingField {
                name: need.name.clone(),
                direction: need.direction,
                producer: me.clone(),
            };
            abort(&mut *control_pub, &run, &me, &err);
            return Err(err);
        }
    }
    if (theirs.coupling_interval_s - plan.interval_s).abs() > 1e-9 * plan.interval_s {
        let err = DriverError::Interval {
            ice: theirs.coupling_interval_s,
            ours: plan.interval_s,
            producer: me.clone(),
        };
        abort(&mut *control_pub, &run, &me, &err);
        return Err(err);
    }

    let mut fingerprint = 0.0;
    for step in 0..plan.steps {
        let t_k = plan.start_time_s + plan.interval_s * step as f64;
        let set = fields(t_k);
        data_pub.publish(&Message::new(
            &run,
            &me,
            step,
            t_k,
            Body::fields(plan.provides, set),
        ))?;
        let (which, reply) =
            match receive_first(&mut [&mut *feedback, &mut *ice_control], plan.timeout) {
                Ok(x) => x,
                Err(e @ TransportError::Timeout { .. })
                    if t.peer_state(&ice)? != PeerState::Alive =>
                {
                    return Err(DriverError::IceGone {
                        step,
                        source: Box::new(e),
                    });
                }
                Err(e) => return Err(e.into()),
            };
        if which == 1 {
            match reply.body {
                Body::Control(Control::Abort { reason }) => {
                    return Err(DriverError::Aborted(reason));
                }
                other => {
                    return Err(DriverError::Unexpected {
                        topic: ice_control.topic().to_string(),
                        what: format!("{other:?} while waiting for feedback of step {step}"),
                    });
                }
            }
        }
        if reply.header.step != step {
            return Err(DriverError::Unexpected {
                topic: feedback.topic().to_string(),
                what: format!(
                    "feedback for step {} while at step {step}",
                    reply.header.step
                ),
            });
        }
        if let Some((_, set)) = reply.body.field_set()
            && let Some(f) = set.fields.first()
        {
            fingerprint += f.data.iter().sum::<f64>() / f.data.len() as f64;
        }
    }
    control_pub.publish(&Message::new(
        &run,
        &me,
        plan.steps,
        plan.start_time_s + plan.interval_s * plan.steps as f64,
        Body::Control(Control::Finish),
    ))?;
    // Wait for the ice to acknowledge before leaving: a departing publisher may take messages
    // not yet taken by a subscriber with it.
    match ice_control.receive(plan.timeout)?.body {
        Body::Control(Control::Finish) => {}
        Body::Control(Control::Abort { reason }) => return Err(DriverError::Aborted(reason)),
        other => {
            return Err(DriverError::Unexpected {
                topic: ice_control.topic().to_string(),
                what: format!("{other:?} instead of the ice's Finish"),
            });
        }
    }
    Ok(ForcingSummary {
        steps: plan.steps,
        feedback_fingerprint: fingerprint,
    })
}

fn abort(
    p: &mut dyn interfaces::Publisher,
    run: &interfaces::RunId,
    me: &ComponentName,
    why: &DriverError,
) {
    let msg = Message::new(
        run,
        me,
        0,
        0.0,
        Body::Control(Control::Abort {
            reason: why.to_string(),
        }),
    );
    if let Err(e) = p.publish(&msg) {
        tracing::warn!("could not send abort: {e}");
    }
}
