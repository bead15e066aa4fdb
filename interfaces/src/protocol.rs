//! Checks of the coupling protocol that every coupling loop applies to the field messages it
//! receives (the ice to forcing, the forcing processes to the ice's feedback): the step index is
//! the one expected, the model time is `start + step × interval`, and the fields lie on the grid
//! the producer announced in its handshake. A message that passes the codec's validation can
//! still break these; each failure is a [`ProtocolError`] naming what was expected and what
//! arrived, and the loop that gets one stops and sends `Abort` with it as the reason.

use thiserror::Error;

use crate::codec;
use crate::grid::Grid;
use crate::message::Message;

/// Largest accepted difference between a message's model time and `start + step × interval`, s.
/// Model times are absolute UTC seconds (≈ 1e9, resolved to ≈ 1e-7 s by an f64); a producer that
/// computes `start + step × interval` gets the same bits, one that accumulates `t += interval`
/// stays well inside this for any realistic run.
pub const MODEL_TIME_TOLERANCE_S: f64 = 1e-6;

/// A message that is valid on its own but not the one the protocol expects now.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ProtocolError {
    /// A later step than the expected one: the expected step's message never arrived (a
    /// publisher that drops messages under congestion; see `docs/protocol.md`).
    #[error(
        "{topic}: step {expected} was lost: received step {found} while waiting for it (publish with reliable delivery and congestion control Block; docs/protocol.md)"
    )]
    Lost {
        /// The topic.
        topic: String,
        /// The step waited for.
        expected: u64,
        /// The step that came.
        found: u64,
    },
    /// Another step than the expected one (for forcing: an earlier one, a repeat).
    #[error("{topic}: expected step {expected}, received step {found}")]
    Step {
        /// The topic.
        topic: String,
        /// Expected step.
        expected: u64,
        /// Step in the message.
        found: u64,
    },
    /// The model time is not the step's.
    #[error(
        "{topic}: step {step}: expected model time {expected} s (start + step × interval), received {found} s ({diff:+e} s off, tolerance {MODEL_TIME_TOLERANCE_S:e} s)"
    )]
    ModelTime {
        /// The topic.
        topic: String,
        /// The step.
        step: u64,
        /// Expected time, s since 1970-01-01 UTC.
        expected: f64,
        /// Time in the message.
        found: f64,
        /// found − expected, s.
        diff: f64,
    },
    /// The fields lie on another grid than the handshake announced.
    #[error(
        "{topic}: step {step}: expected fields on the handshake's grid {expected}, received {found}"
    )]
    Grid {
        /// The topic.
        topic: String,
        /// The step.
        step: u64,
        /// The handshake's grid, described.
        expected: String,
        /// The message's grid, described.
        found: String,
    },
    /// A field message was expected but something else came.
    #[error("{topic}: step {step}: expected a field message, received {found}")]
    NotFields {
        /// The topic.
        topic: String,
        /// The step.
        step: u64,
        /// What came.
        found: String,
    },
}

/// The model-time schedule of a run: step k is at `start_s + k × interval_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    /// Model time of step 0, s since 1970-01-01 UTC.
    pub start_s: f64,
    /// Coupling interval, s.
    pub interval_s: f64,
}

impl Schedule {
    /// Model time of step `k`.
    pub fn time_of(&self, k: u64) -> f64 {
        self.start_s + self.interval_s * k as f64
    }
}

/// A short description of a grid for error messages: kind, shape, origin, spacing and grid id.
pub fn describe_grid(g: &Grid) -> String {
    let (nx, ny) = g.shape();
    let kind = match g {
        Grid::LonLat {
            lon0_deg,
            lat0_deg,
            dlon_deg,
            dlat_deg,
            ..
        } => format!("lon/lat from ({lon0_deg}°, {lat0_deg}°) by ({dlon_deg}°, {dlat_deg}°)"),
        Grid::Cartesian {
            x0_m,
            y0_m,
            dx_m,
            dy_m,
            ..
        } => format!("Cartesian from ({x0_m} m, {y0_m} m) by ({dx_m} m, {dy_m} m)"),
    };
    format!("{nx}×{ny} {kind}, id {:#018x}", codec::grid_id(g))
}

/// Checks that the model time `found` of a message of step `step` on `topic` is `expected`,
/// within [`MODEL_TIME_TOLERANCE_S`].
pub fn check_model_time(
    topic: &str,
    step: u64,
    expected: f64,
    found: f64,
) -> Result<(), ProtocolError> {
    let diff = found - expected;
    if diff.is_nan() || diff.abs() > MODEL_TIME_TOLERANCE_S {
        return Err(ProtocolError::ModelTime {
            topic: topic.to_owned(),
            step,
            expected,
            found,
            diff,
        });
    }
    Ok(())
}

/// Checks that `msg`, received on `topic`, is the field message of step `step` at the model time
/// `schedule` gives for it, on `grid` (the producer's handshake grid).
pub fn check_step_message(
    msg: &Message,
    topic: &str,
    step: u64,
    schedule: &Schedule,
    grid: &Grid,
) -> Result<(), ProtocolError> {
    if msg.header.step > step {
        return Err(ProtocolError::Lost {
            topic: topic.to_owned(),
            expected: step,
            found: msg.header.step,
        });
    }
    if msg.header.step != step {
        return Err(ProtocolError::Step {
            topic: topic.to_owned(),
            expected: step,
            found: msg.header.step,
        });
    }
    check_model_time(topic, step, schedule.time_of(step), msg.header.model_time_s)?;
    let Some((_, set)) = msg.body.field_set() else {
        return Err(ProtocolError::NotFields {
            topic: topic.to_owned(),
            step,
            found: format!("a {} message", msg.body.stream().as_str()),
        });
    };
    if set.grid != *grid {
        return Err(ProtocolError::Grid {
            topic: topic.to_owned(),
            step,
            expected: describe_grid(grid),
            found: describe_grid(&set.grid),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::message::{Body, Direction, Field, FieldSet};
    use crate::names::{ComponentName, RunId};

    /// 2000-01-24T00:40:00Z.
    const START_S: f64 = 948_674_400.0;

    fn cartesian_grid(nx: u32, ny: u32) -> Grid {
        Grid::Cartesian {
            origin_lon_deg: 121.35,
            origin_lat_deg: 40.5,
            x0_m: 0.0,
            y0_m: 0.0,
            dx_m: 1000.0,
            dy_m: 1000.0,
            nx,
            ny,
        }
    }

    /// The ocean's message of `step`: one `ssh` field on `grid`.
    fn setup() -> (Message, Schedule, Grid) {
        let run = RunId::new("p").unwrap();
        let grid = cartesian_grid(4, 3);
        let schedule = Schedule {
            start_s: START_S,
            interval_s: 3600.0,
        };
        let set = FieldSet {
            grid: grid.clone(),
            fields: vec![Field {
                name: "ssh".into(),
                unit: "m".into(),
                data: vec![0.5; grid.len()],
            }],
        };
        let msg = Message::new(
            &run,
            &ComponentName::ocean(),
            5,
            schedule.time_of(5),
            Body::fields(Direction::OceanToIce, set),
        );
        (msg, schedule, grid)
    }

    #[test]
    fn the_expected_message_passes() {
        let (msg, s, g) = setup();
        check_step_message(&msg, "t", 5, &s, &g).unwrap();
    }

    #[test]
    fn a_later_step_is_named_as_the_expected_one_lost() {
        let (msg, s, g) = setup();
        let e = check_step_message(&msg, "t", 4, &s, &g).unwrap_err();
        assert!(matches!(
            e,
            ProtocolError::Lost {
                expected: 4,
                found: 5,
                ..
            }
        ));
        assert!(
            e.to_string()
                .contains("step 4 was lost: received step 5 while waiting for it"),
            "{e}"
        );
    }

    #[test]
    fn an_earlier_step_is_a_repeat_naming_both() {
        let (msg, s, g) = setup();
        let e = check_step_message(&msg, "t", 6, &s, &g).unwrap_err();
        assert!(matches!(
            e,
            ProtocolError::Step {
                expected: 6,
                found: 5,
                ..
            }
        ));
        assert!(
            e.to_string().contains("expected step 6, received step 5"),
            "{e}"
        );
    }

    #[test]
    fn a_model_time_one_second_off_is_rejected() {
        let (mut msg, s, g) = setup();
        msg.header.model_time_s += 1.0;
        let e = check_step_message(&msg, "t", 5, &s, &g).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, ProtocolError::ModelTime { .. }), "{text}");
        assert!(text.contains("expected model time 948692400 s"), "{text}");
        assert!(text.contains("received 948692401 s"), "{text}");
        // Within the tolerance is accepted.
        msg.header.model_time_s -= 1.0 - 2e-7;
        check_step_message(&msg, "t", 5, &s, &g).unwrap();
    }

    #[test]
    fn another_grid_is_rejected_naming_both() {
        let (msg, s, _) = setup();
        let other = cartesian_grid(4, 4);
        let e = check_step_message(&msg, "t", 5, &s, &other).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, ProtocolError::Grid { .. }), "{text}");
        assert!(
            text.contains("grid 4×4") && text.contains("received 4×3"),
            "{text}"
        );
    }
}
