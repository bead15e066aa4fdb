//! The coupling loop of a forcing process (ocean or atmosphere), lagged and sequential:
//!
//! 1. publish the handshake (name, schema, provided fields, grid, coupling interval) and read
//!    the ice's; stop with an error naming the field if the ice needs one this process does
//!    not provide (the ice may need a subset of what it provides). `provides` is the process's
//!    own list (e.g. `Atmosphere::provides()`: radiation only when configured), `needs` the
//!    non-optional fields of its feedback direction;
//! 2. for every step k: publish the fields at t_k — computed from the ice's feedback of step
//!    k−1 (none at step 0) — then wait for the ice's feedback of step k and add it to the
//!    [`FeedbackBudget`];
//! 3. publish `Finish` and wait for the ice's `Finish` in return.
//!
//! Every wait has a timeout and watches the ice's liveness between slices of at most
//! [`interfaces::transport::LIVENESS_SLICE`], so a dead ice is reported within a fraction of a
//! second. The ice's feedback is checked like the ice checks the forcing: step index, model
//! time `start + k × interval`, and **this process's own grid** (`plan.grid`): the ice
//! projects its feedback onto each peer's grid. Whatever error stops the loop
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
    /// The ice starts at another step than this process.
    #[error(
        "the ice's handshake starts at step {ice}; {producer} starts at step {ours} (a restarted ice continues from its checkpoint's step: start this process at that step)"
    )]
    FirstStep {
        /// The ice's first step.
        ice: u64,
        /// Ours.
        ours: u64,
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
    /// The process claims to provide a field that its direction's catalogue does not list.
    #[error("{producer} cannot provide {name:?}: not a {direction:?} field of the catalogue")]
    NotInCatalogue {
        /// Field.
        name: String,
        /// Direction.
        direction: Direction,
        /// This process.
        producer: ComponentName,
    },
    /// The land mask does not match the grid.
    #[error("the land mask has {mask} nodes, the grid of {producer} {grid}")]
    LandMask {
        /// Nodes of the mask.
        mask: usize,
        /// Nodes of the grid.
        grid: usize,
        /// This process.
        producer: ComponentName,
    },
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
    /// Number of coupling steps of the run (the last is `steps - 1`).
    pub steps: u64,
    /// The first step this process exchanges: 0, or the step a restarted ice continues from
    /// (its checkpoint's). Steps keep their numbers and model times; every handshake's header
    /// carries its sender's first step.
    pub first_step: u64,
    /// Longest wait for any single message.
    pub timeout: Duration,
    /// A recorder subscribes to the run: wait for it on every stream before the first message,
    /// and stay until it has left.
    pub recorded: bool,
}

/// Summary of a completed forcing run.
#[derive(Clone, Debug, PartialEq)]
pub struct ForcingSummary {
    /// Steps exchanged.
    pub steps: u64,
    /// Bytes-free check: sum over steps of the plain (unweighted) mean of the first feedback
    /// field (a fingerprint of what the ice sent, for comparing runs bit for bit).
    pub feedback_fingerprint: f64,
    /// What the ice sent, integrated over the run.
    pub budget: FeedbackBudget,
}

/// The budget of one feedback field.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldBudget {
    /// Wire name.
    pub name: String,
    /// Unit of the field.
    pub unit: String,
    /// Sum over steps of the area-weighted mean over sea nodes, `Σ_k Σ_i a_i f_ik / Σ_i a_i`
    /// (in `unit`; divide by the steps for the run mean).
    pub mean_sum: f64,
    /// For fluxes (`W m-2`, `kg m-2 s-1`): the time- and area-integrated total over sea nodes,
    /// `Σ_k Σ_i f_ik a_i Δt` with Δt the coupling interval (the feedback of step k holds over
    /// t_k → t_k+1), in [`Self::integral_unit`]; `None` for other fields.
    pub integral: Option<f64>,
    /// `J` or `kg` for fluxes, else `None`.
    pub integral_unit: Option<&'static str>,
}

/// What the ice sent over a run: per field, the sum of its area-weighted means and, for fluxes,
/// its total. Cell areas come from [`crate::grids::row_cell_areas_m2`] (lon/lat cells on the
/// sphere of radius [`interfaces::grid::EARTH_RADIUS_M`]); land nodes are left out. Sums run
/// sequentially in node order, so equal feedback gives equal bits.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FeedbackBudget {
    /// Steps added.
    pub steps: u64,
    /// Sea area of the grid, m².
    pub sea_area_m2: f64,
    /// Per field, in the order of the first feedback message.
    pub fields: Vec<FieldBudget>,
}

impl FeedbackBudget {
    /// The budget of the field called `name`.
    pub fn get(&self, name: &str) -> Option<&FieldBudget> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// Adds the feedback of one step, held for `interval_s`; `land[i]` true where node `i` of
    /// the set's grid is land (`None`: all sea).
    pub fn add(&mut self, set: &FieldSet, land: Option<&[bool]>, interval_s: f64) {
        let (nx, _) = set.grid.shape();
        let rows = crate::grids::row_cell_areas_m2(&set.grid);
        let sea = |i: usize| land.is_none_or(|l| !l.get(i).copied().unwrap_or(false));
        let area = |i: usize| rows[i / nx as usize];
        let mut sea_area = 0.0;
        for i in 0..set.grid.len() {
            if sea(i) {
                sea_area += area(i);
            }
        }
        self.sea_area_m2 = sea_area;
        for f in &set.fields {
            let mut total = 0.0;
            for (i, &x) in f.data.iter().enumerate() {
                if sea(i) {
                    total += x * area(i);
                }
            }
            let integral_unit = match f.unit.as_str() {
                "W m-2" => Some("J"),
                "kg m-2 s-1" => Some("kg"),
                _ => None,
            };
            let k = match self.fields.iter().position(|b| b.name == f.name) {
                Some(k) => k,
                None => {
                    self.fields.push(FieldBudget {
                        name: f.name.clone(),
                        unit: f.unit.clone(),
                        mean_sum: 0.0,
                        integral: integral_unit.map(|_| 0.0),
                        integral_unit,
                    });
                    self.fields.len() - 1
                }
            };
            let b = &mut self.fields[k];
            if sea_area > 0.0 {
                b.mean_sum += total / sea_area;
            }
            if let Some(i) = &mut b.integral {
                *i += total * interval_s;
            }
        }
        self.steps += 1;
    }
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
    diagnostics: Box<dyn Publisher>,
}

/// Runs the loop of a forcing process. `provides` names the fields it publishes (its handshake;
/// catalogue names of `plan.provides`, e.g. `Atmosphere::provides()`); `land` marks the land
/// nodes of `plan.grid` for the budget (`None`: all sea); `fields(t_k, feedback)` gives the
/// fields at model time `t_k` from the ice's feedback of the previous step (`None` at the first
/// step: step 0, or `first_step` of a restarted run, whose process restores any state of its
/// own).
/// Any error is sent to the ice as an `Abort` first.
pub fn run_forcing_process(
    t: &mut dyn Transport,
    plan: &ForcingPlan,
    provides: &[&str],
    land: Option<&[bool]>,
    fields: &mut dyn FnMut(f64, Option<&FieldSet>) -> FieldSet,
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
        diagnostics: t.publisher(&Topic::new(&run, &me, Stream::Diagnostics))?,
    };
    let mut at = (
        plan.first_step,
        plan.start_time_s + plan.first_step as f64 * plan.interval_s,
    );
    let result = forcing_loop(t, &mut ports, plan, provides, land, fields, &mut at);
    if let Err(e) = &result
        && e.tells_ice()
        && publish_abort(&mut *ports.control, at.0, at.1, &e.to_string())
    {
        wait_until_gone(t, &ComponentName::ice(), ABORT_LINGER);
    }
    if plan.recorded {
        // The recorder takes this process's last messages before it leaves.
        let bound = if result.is_ok() {
            plan.timeout
        } else {
            ABORT_LINGER
        };
        wait_until_gone(t, &ComponentName::recorder(), bound);
    }
    result
}

/// The loop itself; `at` follows the step and model time reached (for the `Abort` header).
fn forcing_loop(
    t: &mut dyn Transport,
    ports: &mut Ports,
    plan: &ForcingPlan,
    provides: &[&str],
    land: Option<&[bool]>,
    fields: &mut dyn FnMut(f64, Option<&FieldSet>) -> FieldSet,
    at: &mut (u64, f64),
) -> Result<ForcingSummary, DriverError> {
    let run = t.run().clone();
    let me = t.component().clone();
    let ice = ComponentName::ice();
    let provides: Vec<FieldSpec> = provides
        .iter()
        .map(|&name| {
            catalogue::lookup(plan.provides, name)
                .map(FieldSpec::of)
                .ok_or_else(|| DriverError::NotInCatalogue {
                    name: name.to_owned(),
                    direction: plan.provides,
                    producer: me.clone(),
                })
        })
        .collect::<Result<_, _>>()?;
    if let Some(l) = land
        && l.len() != plan.grid.len()
    {
        return Err(DriverError::LandMask {
            mask: l.len(),
            grid: plan.grid.len(),
            producer: me.clone(),
        });
    }
    let needs: Vec<FieldSpec> = catalogue::fields_of(plan.feedback)
        .filter(|q| !q.optional)
        .map(FieldSpec::of)
        .collect();
    let schedule = Schedule {
        start_s: plan.start_time_s,
        interval_s: plan.interval_s,
    };
    let hs = Message::new(
        &run,
        &me,
        plan.first_step,
        schedule.time_of(plan.first_step),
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
        if plan.recorded {
            wait_for_subscribers_of(t, &ComponentName::recorder(), &mut **p, 2, plan.timeout)
                .map_err(DriverError::Transport)?;
        }
    }
    if plan.recorded {
        wait_for_subscribers_of(
            t,
            &ComponentName::recorder(),
            &mut *ports.diagnostics,
            1,
            plan.timeout,
        )
        .map_err(DriverError::Transport)?;
    }
    ports.handshake.publish(&hs)?;

    let what = || "the ice's handshake".to_owned();
    let theirs = receive_from(t, &ice, &what, &mut *ports.ice_handshake, plan.timeout)
        .map_err(|e| DriverError::waiting(e, &me, what()))?;
    if theirs.header.step != plan.first_step {
        return Err(DriverError::FirstStep {
            ice: theirs.header.step,
            ours: plan.first_step,
            producer: me.clone(),
        });
    }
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
    // The ice projects its feedback onto this process's own grid.
    let feedback_grid: &Grid = &plan.grid;
    let feedback_topic = ports.feedback.topic().to_string();

    let mut fingerprint = 0.0;
    let mut budget = FeedbackBudget::default();
    let mut previous: Option<FieldSet> = None;
    for step in plan.first_step..plan.steps {
        let t_k = schedule.time_of(step);
        *at = (step, t_k);
        let clock = std::time::Instant::now();
        let set = fields(t_k, previous.as_ref());
        let wall = clock.elapsed();
        let means: serde_json::Map<String, serde_json::Value> = set
            .fields
            .iter()
            .map(|f| {
                let mean = f.data.iter().sum::<f64>() / f.data.len().max(1) as f64;
                (f.name.clone(), serde_json::json!(mean))
            })
            .collect();
        let diagnostics = serde_json::json!({
            "component": me.as_str(),
            "step": step,
            "model_time_s": t_k,
            "step_wall_s": wall.as_secs_f64(),
            "field_means": means,
        });
        ports.data.publish(&Message::new(
            &run,
            &me,
            step,
            t_k,
            Body::fields(plan.provides, set),
        ))?;
        // Best effort: diagnostics never stop the run.
        if let Err(e) = ports
            .diagnostics
            .publish_diagnostics(&diagnostics.to_string())
        {
            tracing::warn!("{me}: diagnostics of step {step} not sent: {e}");
        }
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
        check_step_message(&reply, &feedback_topic, step, &schedule, feedback_grid).map_err(
            |source| DriverError::Protocol {
                producer: me.clone(),
                source,
            },
        )?;
        let (Body::IceToOcean(set) | Body::IceToAtmosphere(set)) = reply.body else {
            return Err(DriverError::Unexpected {
                topic: feedback_topic,
                what: format!("a {} message", reply.body.stream().as_str()),
            });
        };
        if let Some(f) = set.fields.first() {
            fingerprint += f.data.iter().sum::<f64>() / f.data.len() as f64;
        }
        budget.add(&set, land, plan.interval_s);
        previous = Some(set);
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
        steps: plan.steps.saturating_sub(plan.first_step),
        feedback_fingerprint: fingerprint,
        budget,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grids::covering_grid;
    use interfaces::Field;
    use interfaces::grid::EARTH_RADIUS_M;

    fn set(grid: &Grid, values: &[(&str, &str, f64)]) -> FieldSet {
        FieldSet {
            grid: grid.clone(),
            fields: values
                .iter()
                .map(|&(name, unit, v)| Field {
                    name: name.into(),
                    unit: unit.into(),
                    data: vec![v; grid.len()],
                })
                .collect(),
        }
    }

    /// Area of the lon/lat box [w, e] × [s, n] (degrees) on the sphere.
    fn box_area(w: f64, e: f64, s: f64, n: f64) -> f64 {
        EARTH_RADIUS_M.powi(2)
            * (e - w).to_radians()
            * (n.to_radians().sin() - s.to_radians().sin())
    }

    #[test]
    fn budget_integrates_a_constant_flux_over_the_analytic_area() {
        // Nodes 121..122 × 40..41 at 0.25°: the cells tile 120.875..122.125 × 39.875..41.125.
        let g = covering_grid(121.0, 122.0, 40.0, 41.0, 0.25).unwrap();
        let fb = set(
            &g,
            &[
                ("ice_concentration", "1", 0.5),
                ("q_ice_ocean", "W m-2", 10.0),
                ("fw_flux", "kg m-2 s-1", -1e-4),
                ("tau_x_ice_ocean", "Pa", 0.1),
            ],
        );
        let mut b = FeedbackBudget::default();
        for _ in 0..3 {
            b.add(&fb, None, 3600.0);
        }
        let area = box_area(120.875, 122.125, 39.875, 41.125);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
        assert_eq!(b.steps, 3);
        assert!(rel(b.sea_area_m2, area) < 1e-12);
        let q = b.get("q_ice_ocean").unwrap();
        assert_eq!(q.integral_unit, Some("J"));
        assert!(rel(q.integral.unwrap(), 10.0 * area * 3.0 * 3600.0) < 1e-12);
        assert!(rel(q.mean_sum, 30.0) < 1e-12);
        let fw = b.get("fw_flux").unwrap();
        assert_eq!(fw.integral_unit, Some("kg"));
        assert!(rel(fw.integral.unwrap(), -1e-4 * area * 3.0 * 3600.0) < 1e-12);
        let n = b.get("ice_concentration").unwrap();
        assert_eq!((n.integral, n.integral_unit), (None, None));
        assert!(rel(n.mean_sum, 1.5) < 1e-12);
        assert_eq!(b.get("tau_x_ice_ocean").unwrap().integral, None);

        // Land on the southern row: it leaves the budget, even where the ice sends values.
        let (nx, _) = g.shape();
        let land: Vec<bool> = (0..g.len()).map(|i| i < nx as usize).collect();
        let mut b = FeedbackBudget::default();
        b.add(&fb, Some(&land), 600.0);
        let sea = box_area(120.875, 122.125, 40.125, 41.125);
        assert!(rel(b.sea_area_m2, sea) < 1e-12);
        assert!(
            rel(
                b.get("q_ice_ocean").unwrap().integral.unwrap(),
                10.0 * sea * 600.0
            ) < 1e-12
        );
        // The mean is area-weighted: a value only on the (smaller) northern row counts less
        // than a row of nodes would.
        let mut north = fb.clone();
        north.fields[0].data = (0..g.len())
            .map(|i| if i >= g.len() - nx as usize { 1.0 } else { 0.0 })
            .collect();
        let mut b = FeedbackBudget::default();
        b.add(&north, None, 600.0);
        let north_row = box_area(120.875, 122.125, 40.875, 41.125);
        assert!(rel(b.fields[0].mean_sum, north_row / area) < 1e-12);
        assert!(b.fields[0].mean_sum < 0.2);
    }

    #[test]
    fn budgets_of_equal_feedback_are_equal_bits() {
        let g = seaice_tests::testkit::bohai_grid();
        let fb = seaice_tests::testkit::field_set(Direction::IceToOcean, &g, 5, 7);
        let run = || {
            let mut b = FeedbackBudget::default();
            b.add(&fb, None, 3600.0);
            b.add(&fb, None, 3600.0);
            b
        };
        assert_eq!(run(), run());
    }
}
