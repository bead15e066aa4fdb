//! SIGINT/SIGTERM handling shared by every backend and binary.
//!
//! iceoryx2's POSIX signal handler records the signal; its query resets the record, so this
//! module keeps a sticky flag: once a termination request was seen, [`termination_requested`]
//! stays true. Every blocking wait of the transports checks it at least every 100 ms and returns
//! [`crate::transport::TransportError::Interrupted`], so a process shuts down cleanly.

use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2_bb_posix::signal::SignalHandler;

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Installs the handler for SIGINT and SIGTERM (idempotent). After this, those signals no longer
/// kill the process; it must poll [`termination_requested`].
pub fn install() {
    let _ = termination_requested();
}

/// True once SIGINT or SIGTERM has been received.
pub fn termination_requested() -> bool {
    if REQUESTED.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        REQUESTED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}
