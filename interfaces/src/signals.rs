//! SIGINT/SIGTERM handling shared by every backend and binary.
//!
//! iceoryx2's POSIX signal handler records the signal; its query resets the record, so this
//! module keeps a sticky flag: once a termination request was seen, [`termination_requested`]
//! stays true. Every blocking wait of the transports checks it at least every 100 ms and returns
//! [`crate::transport::TransportError::Interrupted`], so a process shuts down cleanly.

use std::sync::atomic::{AtomicBool, Ordering};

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
    if handler::termination_requested() {
        REQUESTED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// With iceoryx2: its handler (iceoryx2 installs it for its own waits; a second handler would
/// replace it).
#[cfg(feature = "iceoryx2")]
mod handler {
    pub fn termination_requested() -> bool {
        iceoryx2_bb_posix::signal::SignalHandler::termination_requested()
    }
}

/// Without iceoryx2: a minimal `sigaction` handler that sets a flag.
#[cfg(not(feature = "iceoryx2"))]
mod handler {
    use std::sync::Once;
    use std::sync::atomic::{AtomicBool, Ordering};

    static SEEN: AtomicBool = AtomicBool::new(false);
    static INSTALL: Once = Once::new();

    extern "C" fn on_signal(_: libc::c_int) {
        SEEN.store(true, Ordering::Relaxed);
    }

    pub fn termination_requested() -> bool {
        INSTALL.call_once(|| {
            for sig in [libc::SIGINT, libc::SIGTERM] {
                // SAFETY: a zeroed sigaction with a handler that only stores to an atomic is a
                // valid, async-signal-safe disposition.
                unsafe {
                    let mut sa: libc::sigaction = std::mem::zeroed();
                    sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                    libc::sigemptyset(&mut sa.sa_mask);
                    libc::sigaction(sig, &sa, std::ptr::null_mut());
                }
            }
        });
        SEEN.load(Ordering::Relaxed)
    }
}
