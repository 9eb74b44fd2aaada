//! Ctrl-C and SIGTERM while a run computes: a guard that, while it lives, turns either signal into
//! a stop request ([`pmc_kin::interrupt::request`]) that the long loops poll, so that the run
//! ends with an `Interrupted` error within milliseconds and leaves no file behind. Any handler
//! installed before (the Python interpreter's) still runs: `signal-hook` chains it.

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::SigId;

/// While alive, SIGINT and SIGTERM request a stop. Dropping it removes the actions again.
pub struct InterruptGuard {
    ids: Vec<SigId>,
}

impl InterruptGuard {
    /// Clear any earlier request and start turning SIGINT and SIGTERM into stop requests. If a
    /// handler cannot be installed (an unusual platform), the computation simply cannot be
    /// interrupted this way.
    pub fn install() -> Self {
        pmc_kin::interrupt::clear();
        let ids = [SIGINT, SIGTERM]
            .into_iter()
            .filter_map(|signal| {
                // SAFETY: the action is a single atomic store, which is async-signal-safe.
                unsafe { signal_hook::low_level::register(signal, pmc_kin::interrupt::request) }
                    .ok()
            })
            .collect();
        InterruptGuard { ids }
    }
}

impl Drop for InterruptGuard {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}
