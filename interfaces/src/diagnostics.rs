//! The diagnostics stream: each component's scalars of each step, as one JSON object per
//! message on `seaice/<run>/<component>/diagnostics`, so that a recording can be plotted by any
//! MCAP tool (Foxglove Studio) without a plugin and a live run can be watched.
//!
//! A record is a JSON object (UTF-8, at most [`MAX_BYTES`]) with at least
//! - `component` (string): the producer, equal to the topic's;
//! - `step` (integer ≥ 0): the coupling step the record is about;
//! - `model_time_s` (number): the model time it refers to, s since 1970-01-01 UTC;
//!
//! and any number of further members, numbers in SI units named in the member name's suffix
//! (`_kg`, `_m`, `_m2`, `_s`, `_w_m2`, `_relative`). [`SCHEMA`] is its JSON Schema. Nobody needs
//! diagnostics to couple: they are not part of the coupling protocol.

use crate::topic::{Stream, Topic};

/// Largest diagnostics record, bytes.
pub const MAX_BYTES: usize = 64 * 1024;

/// The JSON Schema of a diagnostics record (draft 2020-12).
pub const SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "seaice diagnostics of one coupling step",
  "type": "object",
  "required": ["component", "step", "model_time_s"],
  "properties": {
    "component": {"type": "string", "description": "the producer"},
    "step": {"type": "integer", "minimum": 0, "description": "coupling step"},
    "model_time_s": {"type": "number", "description": "model time, s since 1970-01-01 UTC"},
    "particles": {"type": "integer", "description": "ice: SPH particles alive"},
    "mass_kg": {"type": "number", "description": "ice: total ice mass, kg"},
    "ice_area_m2": {"type": "number", "description": "ice: total ice area (mass / (density x thickness)), m2"},
    "mean_thickness_m": {"type": "number", "description": "ice: area-weighted mean thickness, m"},
    "max_thickness_m": {"type": "number", "description": "ice: thickest particle, m"},
    "mass_residual_relative": {"type": "number", "description": "ice: mass budget residual of the step, relative"},
    "max_energy_residual_w_m2": {"type": "number", "description": "ice: largest column energy residual of the step, W m-2"},
    "new_particles": {"type": "integer", "description": "ice: particles formed from frazil in the step"},
    "substeps": {"type": "integer", "description": "ice: dynamics sub-steps in the step"},
    "step_wall_s": {"type": "number", "description": "wall time of the step's computation, s"}
  },
  "additionalProperties": {"type": ["number", "string", "integer", "object"]}
}"#;

/// Why a diagnostics record may not be sent.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("diagnostics on {topic}: {why}")]
pub struct DiagnosticsError {
    /// The topic.
    pub topic: String,
    /// What is wrong.
    pub why: String,
}

/// Checks that `json` may go on `topic`: a diagnostics topic, a JSON object within
/// [`MAX_BYTES`] with the three required members, `component` equal to the topic's producer.
pub fn check(topic: &Topic, json: &str) -> Result<(), DiagnosticsError> {
    let fail = |why: String| DiagnosticsError {
        topic: topic.to_string(),
        why,
    };
    if topic.stream != Stream::Diagnostics {
        return Err(fail("not a diagnostics topic".into()));
    }
    if json.len() > MAX_BYTES {
        return Err(fail(format!("{} bytes; at most {MAX_BYTES}", json.len())));
    }
    let v: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(json).map_err(|e| fail(format!("not a JSON object: {e}")))?;
    match v.get("component").and_then(|c| c.as_str()) {
        Some(c) if c == topic.producer.as_str() => {}
        other => {
            return Err(fail(format!(
                "component is {other:?}; it must be {:?}",
                topic.producer.as_str()
            )));
        }
    }
    if v.get("step").and_then(serde_json::Value::as_u64).is_none() {
        return Err(fail("step must be an integer ≥ 0".into()));
    }
    if !v
        .get("model_time_s")
        .and_then(serde_json::Value::as_f64)
        .is_some_and(f64::is_finite)
    {
        return Err(fail("model_time_s must be a finite number".into()));
    }
    Ok(())
}

/// The `model_time_s` and `step` of a record (for a reader; `None` if it is not one).
pub fn time_and_step(json: &[u8]) -> Option<(f64, u64)> {
    let v: serde_json::Value = serde_json::from_slice(json).ok()?;
    Some((v.get("model_time_s")?.as_f64()?, v.get("step")?.as_u64()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::names::{ComponentName, RunId};

    #[test]
    fn records_are_checked_against_their_topic() {
        let run = RunId::new("r").unwrap();
        let t = Topic::new(&run, &ComponentName::ice(), Stream::Diagnostics);
        let ok = r#"{"component":"ice","step":3,"model_time_s":948674400.0,"mass_kg":1.0}"#;
        assert!(check(&t, ok).is_ok());
        assert_eq!(time_and_step(ok.as_bytes()), Some((948674400.0, 3)));
        for bad in [
            "[1,2]",
            "{",
            r#"{"component":"ocean","step":3,"model_time_s":1.0}"#,
            r#"{"component":"ice","step":-1,"model_time_s":1.0}"#,
            r#"{"component":"ice","step":1}"#,
        ] {
            assert!(check(&t, bad).is_err(), "{bad}");
        }
        let control = Topic::new(&run, &ComponentName::ice(), Stream::Control);
        assert!(check(&control, ok).is_err());
        let _: serde_json::Value = serde_json::from_str(SCHEMA).expect("the schema is JSON");
    }
}
