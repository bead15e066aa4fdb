//! Validated names: run ids and component names. Both end up in topic strings, iceoryx2
//! service names and zenoh key expressions, so they are restricted to characters that are
//! valid in all three.

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

use crate::error::NameError;
use crate::limits::{MAX_NAME_LEN, MAX_REASON_LEN};

struct BoundedStr(usize);

impl<'de> serde::de::Visitor<'de> for BoundedStr {
    type Value = String;
    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a UTF-8 string of at most {} bytes", self.0)
    }
    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<String, E> {
        if v.len() > self.0 {
            return Err(E::custom(format_args!(
                "string of {} bytes exceeds the limit of {} bytes",
                v.len(),
                self.0
            )));
        }
        Ok(v.to_owned())
    }
}

/// Deserializes a name (field name, unit, run id, component) of at most [`MAX_NAME_LEN`] bytes,
/// borrowed from the input first so nothing longer is copied.
pub fn de_name<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    d.deserialize_str(BoundedStr(MAX_NAME_LEN))
}

/// Deserializes a human-readable reason of at most [`MAX_REASON_LEN`] bytes.
pub fn de_reason<'de, D: Deserializer<'de>>(d: D) -> Result<String, D::Error> {
    d.deserialize_str(BoundedStr(MAX_REASON_LEN))
}

/// Longest run id accepted, in bytes.
pub const MAX_RUN_ID_LEN: usize = 48;
/// Longest component name accepted, in bytes.
pub const MAX_COMPONENT_LEN: usize = 32;

fn check(kind: &'static str, s: &str, max: usize) -> Result<(), NameError> {
    if s.is_empty() || s.len() > max {
        return Err(NameError::Length {
            kind,
            value: s.to_owned(),
            max,
        });
    }
    if let Some(c) = s
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '-' || *c == '_'))
    {
        return Err(NameError::Character {
            kind,
            value: s.to_owned(),
            character: c,
        });
    }
    Ok(())
}

/// Identifier of one coupled run: `[A-Za-z0-9_-]{1,48}`. Every topic of a run contains it, so
/// two runs on one host or network never see each other's messages.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RunId(String);

impl RunId {
    /// Validates `s` as a run id.
    pub fn new(s: impl Into<String>) -> Result<Self, NameError> {
        let s = s.into();
        check("run id", &s, MAX_RUN_ID_LEN)?;
        Ok(Self(s))
    }
    /// The run id as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for RunId {
    type Error = NameError;
    fn try_from(s: String) -> Result<Self, NameError> {
        Self::new(s)
    }
}
impl Serialize for RunId {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}
impl<'de> Deserialize<'de> for RunId {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = de_name(d)?;
        Self::new(s).map_err(serde::de::Error::custom)
    }
}
impl From<RunId> for String {
    fn from(r: RunId) -> String {
        r.0
    }
}
impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::str::FromStr for RunId {
    type Err = NameError;
    fn from_str(s: &str) -> Result<Self, NameError> {
        Self::new(s)
    }
}

/// Name of a component (a process role): `[A-Za-z0-9_-]{1,32}`. The four roles of the design
/// have constants; external models may use any other valid name for extra streams.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ComponentName(String);

impl ComponentName {
    /// Validates `s` as a component name.
    pub fn new(s: impl Into<String>) -> Result<Self, NameError> {
        let s = s.into();
        check("component name", &s, MAX_COMPONENT_LEN)?;
        Ok(Self(s))
    }
    /// The ocean model (or its mock).
    pub fn ocean() -> Self {
        Self("ocean".into())
    }
    /// The atmosphere model (or its mock).
    pub fn atmosphere() -> Self {
        Self("atmosphere".into())
    }
    /// The sea-ice component.
    pub fn ice() -> Self {
        Self("ice".into())
    }
    /// The passive recorder.
    pub fn recorder() -> Self {
        Self("recorder".into())
    }
    /// The name as text.
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl TryFrom<String> for ComponentName {
    type Error = NameError;
    fn try_from(s: String) -> Result<Self, NameError> {
        Self::new(s)
    }
}
impl Serialize for ComponentName {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0)
    }
}
impl<'de> Deserialize<'de> for ComponentName {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = de_name(d)?;
        Self::new(s).map_err(serde::de::Error::custom)
    }
}
impl From<ComponentName> for String {
    fn from(r: ComponentName) -> String {
        r.0
    }
}
impl fmt::Display for ComponentName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::str::FromStr for ComponentName {
    type Err = NameError;
    fn from_str(s: &str) -> Result<Self, NameError> {
        Self::new(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valid_and_invalid_names() {
        assert!(RunId::new("run-42_a").is_ok());
        assert!(matches!(RunId::new(""), Err(NameError::Length { .. })));
        assert!(matches!(
            RunId::new("a/b"),
            Err(NameError::Character { character: '/', .. })
        ));
        assert!(matches!(
            ComponentName::new("x".repeat(33)),
            Err(NameError::Length { max: 32, .. })
        ));
        assert_eq!(ComponentName::ice().as_str(), "ice");
    }
}
