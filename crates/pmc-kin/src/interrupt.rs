//! Interrupting long computations (Ctrl-C). A process-wide flag, set by the command line's
//! SIGINT/SIGTERM handler or by the Python bindings' while a call runs; the long loops
//! (schedule searches, the closed-loop simulation, the sweep, the frequency searches) poll it at
//! least every few milliseconds and stop with their crate's `Interrupted` error.

use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);

/// Ask every running computation to stop (async-signal-safe: one atomic store).
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Whether a stop has been asked for since the last [`clear`].
pub fn requested() -> bool {
    REQUESTED.load(Ordering::Relaxed)
}

/// Forget a stop request (before a new computation).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
}

/// The flag itself, for signal handlers that register an `AtomicBool` (e.g. `signal-hook`).
pub fn flag() -> &'static AtomicBool {
    &REQUESTED
}
