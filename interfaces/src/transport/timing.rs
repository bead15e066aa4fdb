//! Where a thread's time on the bus goes: encoding, the transport (sending and taking a
//! message), waiting for a message that has not arrived, and decoding.
//!
//! Every backend adds to the counters of the thread that calls it, so a component that runs
//! its coupling loop on one thread can report its own split (with in-process peers on other
//! threads, their time is theirs). The counters only grow; take a [`snapshot`] before and after
//! and subtract ([`WireTimes::since`]).
//!
//! Definitions:
//! - **encode**: validating and encoding a message (for iceoryx2: written straight into the
//!   loaned shared memory);
//! - **send**: the transport's part of publishing (loan, copy, deliver, notify; zenoh's put);
//! - **receive**: the call that took an available message, without its decoding (for
//!   iceoryx2 taking a sample is zero-copy; zenoh copies the payload out);
//! - **wait**: everything else inside a receive: polling and blocking while no message is
//!   there (this is where a component waits for its peers to compute);
//! - **decode**: decoding and checking a received message.

use std::cell::Cell;
use std::time::Duration;

/// Accumulated time per part (see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WireTimes {
    /// Validating and encoding.
    pub encode: Duration,
    /// The transport's part of publishing.
    pub send: Duration,
    /// The transport's part of taking an available message.
    pub receive: Duration,
    /// Waiting while no message is there.
    pub wait: Duration,
    /// Decoding and checking.
    pub decode: Duration,
}

impl WireTimes {
    /// What was added since `earlier` (a snapshot of the same thread).
    pub fn since(&self, earlier: &WireTimes) -> WireTimes {
        WireTimes {
            encode: self.encode.saturating_sub(earlier.encode),
            send: self.send.saturating_sub(earlier.send),
            receive: self.receive.saturating_sub(earlier.receive),
            wait: self.wait.saturating_sub(earlier.wait),
            decode: self.decode.saturating_sub(earlier.decode),
        }
    }

    /// The transport both ways (send + receive).
    pub fn transport(&self) -> Duration {
        self.send + self.receive
    }

    /// Everything (encode + transport + wait + decode).
    pub fn total(&self) -> Duration {
        self.encode + self.send + self.receive + self.wait + self.decode
    }
}

thread_local! {
    static TIMES: Cell<WireTimes> = const { Cell::new(WireTimes {
        encode: Duration::ZERO,
        send: Duration::ZERO,
        receive: Duration::ZERO,
        wait: Duration::ZERO,
        decode: Duration::ZERO,
    }) };
    /// Decoding done inside the current successful take (subtracted from its receive time).
    static NESTED_DECODE: Cell<Duration> = const { Cell::new(Duration::ZERO) };
}

/// This thread's counters so far.
pub fn snapshot() -> WireTimes {
    TIMES.with(Cell::get)
}

fn add(f: impl FnOnce(&mut WireTimes)) {
    TIMES.with(|c| {
        let mut t = c.get();
        f(&mut t);
        c.set(t);
    });
}

pub(crate) fn add_encode(d: Duration) {
    add(|t| t.encode += d);
}

pub(crate) fn add_send(d: Duration) {
    add(|t| t.send += d);
}

pub(crate) fn add_wait(d: Duration) {
    add(|t| t.wait += d);
}

pub(crate) fn add_decode(d: Duration) {
    add(|t| t.decode += d);
    NESTED_DECODE.with(|c| c.set(c.get() + d));
}

/// Starts a take: forgets decoding counted before it.
pub(crate) fn begin_take() {
    NESTED_DECODE.with(|c| c.set(Duration::ZERO));
}

/// A take that handed a message over in `d`: its decoding is already counted as decode.
pub(crate) fn add_take(d: Duration) {
    let nested = NESTED_DECODE.with(|c| c.replace(Duration::ZERO));
    add(|t| t.receive += d.saturating_sub(nested));
}

/// Runs `f` and counts its time as encoding.
pub(crate) fn encoding<T>(f: impl FnOnce() -> T) -> T {
    let clock = std::time::Instant::now();
    let out = f();
    add_encode(clock.elapsed());
    out
}

/// Runs `f` and counts its time as sending.
pub(crate) fn sending<T>(f: impl FnOnce() -> T) -> T {
    let clock = std::time::Instant::now();
    let out = f();
    add_send(clock.elapsed());
    out
}

/// Runs `f` and counts its time as decoding.
pub(crate) fn decoding<T>(f: impl FnOnce() -> T) -> T {
    let clock = std::time::Instant::now();
    let out = f();
    add_decode(clock.elapsed());
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_take_does_not_count_its_decoding_twice() {
        let before = snapshot();
        begin_take();
        add_decode(Duration::from_millis(3));
        add_take(Duration::from_millis(5));
        add_wait(Duration::from_millis(7));
        let d = snapshot().since(&before);
        assert_eq!(d.decode, Duration::from_millis(3));
        assert_eq!(d.receive, Duration::from_millis(2));
        assert_eq!(d.wait, Duration::from_millis(7));
        assert_eq!(d.total(), Duration::from_millis(12));
    }
}
