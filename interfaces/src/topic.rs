//! Topic names, built in one place: `seaice/<run>/<producer>/<stream>`.

use std::fmt;

use crate::names::{ComponentName, RunId};

/// Prefix of every topic.
pub const TOPIC_PREFIX: &str = "seaice";

/// What a stream carries. Its wire name is the last topic segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Stream {
    /// The producer's handshake (who it is, what it provides and needs).
    Handshake,
    /// Forcing for the ice: ocean→ice or atmosphere→ice fields.
    ToIce,
    /// Ice feedback for the ocean.
    ToOcean,
    /// Ice feedback for the atmosphere.
    ToAtmosphere,
    /// Control messages: step done, finish, abort.
    Control,
    /// The producer's diagnostics of each step: a JSON object (UTF-8), not a wire-format
    /// message (see [`crate::diagnostics`]). For monitoring and recordings; nobody needs it to
    /// couple.
    Diagnostics,
}

impl Stream {
    /// Every stream, in a fixed order.
    pub const ALL: [Stream; 6] = [
        Stream::Handshake,
        Stream::ToIce,
        Stream::ToOcean,
        Stream::ToAtmosphere,
        Stream::Control,
        Stream::Diagnostics,
    ];

    /// The topic segment of this stream.
    pub fn as_str(self) -> &'static str {
        match self {
            Stream::Handshake => "handshake",
            Stream::ToIce => "to-ice",
            Stream::ToOcean => "to-ocean",
            Stream::ToAtmosphere => "to-atmosphere",
            Stream::Control => "control",
            Stream::Diagnostics => "diagnostics",
        }
    }

    /// Parses a topic segment.
    pub fn parse(s: &str) -> Option<Stream> {
        Stream::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

/// A topic: run, producing component and stream.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Topic {
    /// The run the topic belongs to.
    pub run: RunId,
    /// The component that publishes on it.
    pub producer: ComponentName,
    /// What it carries.
    pub stream: Stream,
}

impl Topic {
    /// Builds a topic.
    pub fn new(run: &RunId, producer: &ComponentName, stream: Stream) -> Self {
        Self {
            run: run.clone(),
            producer: producer.clone(),
            stream,
        }
    }

    /// The key under which a component announces that it is alive:
    /// `seaice/<run>/<component>/alive`.
    pub fn liveliness_key(run: &RunId, component: &ComponentName) -> String {
        format!("{TOPIC_PREFIX}/{run}/{component}/alive")
    }

    /// Parses `seaice/<run>/<producer>/<stream>`.
    pub fn parse(s: &str) -> Option<Topic> {
        let mut it = s.split('/');
        if it.next()? != TOPIC_PREFIX {
            return None;
        }
        let run = RunId::new(it.next()?).ok()?;
        let producer = ComponentName::new(it.next()?).ok()?;
        let stream = Stream::parse(it.next()?)?;
        if it.next().is_some() {
            return None;
        }
        Some(Topic {
            run,
            producer,
            stream,
        })
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{TOPIC_PREFIX}/{}/{}/{}",
            self.run,
            self.producer,
            self.stream.as_str()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_round_trips_through_text() {
        let run = RunId::new("r1").unwrap();
        for s in Stream::ALL {
            let t = Topic::new(&run, &ComponentName::ocean(), s);
            let text = t.to_string();
            assert!(text.starts_with("seaice/r1/ocean/"));
            assert_eq!(Topic::parse(&text), Some(t));
        }
        assert_eq!(
            Topic::new(&run, &ComponentName::ice(), Stream::ToOcean).to_string(),
            "seaice/r1/ice/to-ocean"
        );
        assert!(Topic::parse("seaice/r1/ice").is_none());
        assert!(Topic::parse("other/r1/ice/control").is_none());
        assert!(Topic::parse("seaice/r1/ice/control/x").is_none());
    }
}
