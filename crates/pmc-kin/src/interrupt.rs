//! Interrupting long computations. The long loops (schedule searches, the closed-loop
//! simulation, the sweep, the frequency searches, a study's points) poll [`requested`] at least
//! every few milliseconds and stop with their crate's `Interrupted` error. Two kinds of stop
//! request reach them:
//!
//! - the process-wide request, [`request`]: Ctrl-C or SIGTERM, turned into it by the command
//!   line's handler or by the Python bindings' while a call runs. It stops every computation
//!   running when it comes;
//! - a call's own [`Token`], which its caller owns: [`Token::request`] stops only the
//!   computations run under that token, on the threads that carry it ([`Token::scope`] for the
//!   calling thread, [`carry`] into a rayon pool's closure, [`set_current`] for a pool's worker
//!   threads).
//!
//! On a thread that carries a token, [`requested`] is whether that token was stopped or a
//! process-wide request came after the token was made; a token is never reset, so that no other
//! call, starting or ending, can erase its stop. On a thread without a token (the command line,
//! rayon's global pool), it is whether a process-wide request came since the last [`clear`].
//!
//! The process-wide requests are counted ([`request`] adds one: a lock-free atomic add,
//! async-signal-safe) rather than flagged, so that a token compares the count with the one it
//! saw when made, and [`clear`] only moves the mark that threads without a token compare with.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// Process-wide stop requests so far.
static REQUESTS: AtomicUsize = AtomicUsize::new(0);
/// [`REQUESTS`] at the last [`clear`].
static CLEARED: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static CURRENT: RefCell<Option<Token>> = const { RefCell::new(None) };
}

/// A stop request that a caller owns: the computations run under it stop when it is requested,
/// or when a process-wide request comes after it was made. Clones share the request.
#[derive(Clone, Debug)]
pub struct Token {
    stop: Arc<AtomicBool>,
    since: usize,
}

impl Default for Token {
    fn default() -> Self {
        Token::new()
    }
}

impl Token {
    /// A token not yet requested; process-wide requests from now on stop it too.
    pub fn new() -> Token {
        Token {
            stop: Arc::new(AtomicBool::new(false)),
            since: REQUESTS.load(Ordering::SeqCst),
        }
    }

    /// Ask the computations run under this token (and its clones) to stop.
    pub fn request(&self) {
        self.stop.store(true, Ordering::SeqCst);
    }

    /// Whether this token was requested, or a process-wide request came after it was made.
    pub fn requested(&self) -> bool {
        self.stop.load(Ordering::Relaxed) || REQUESTS.load(Ordering::Relaxed) > self.since
    }

    /// Run `f` with this token as the current thread's (the one [`requested`] reads), the
    /// thread's previous token restored afterwards (also if `f` panics).
    pub fn scope<R>(&self, f: impl FnOnce() -> R) -> R {
        struct Restore(Option<Token>);
        impl Drop for Restore {
            fn drop(&mut self) {
                set_current(self.0.take());
            }
        }
        let _restore = Restore(set_current(Some(self.clone())));
        f()
    }
}

/// The current thread's token, if it carries one.
pub fn current() -> Option<Token> {
    CURRENT.try_with(|c| c.borrow().clone()).ok().flatten()
}

/// Set the current thread's token (`None`: none), returning the one it had: for the start
/// handler of a rayon pool whose workers all run under one call's token.
pub fn set_current(token: Option<Token>) -> Option<Token> {
    CURRENT
        .try_with(|c| std::mem::replace(&mut *c.borrow_mut(), token))
        .ok()
        .flatten()
}

/// `f` carrying the current thread's token, if any, to the thread that runs it (a closure
/// given to `ThreadPool::install` runs on one of the pool's workers).
pub fn carry<R>(f: impl FnOnce() -> R) -> impl FnOnce() -> R {
    let token = current();
    move || match token {
        Some(t) => t.scope(f),
        None => f(),
    }
}

/// Ask every running computation to stop (async-signal-safe: one atomic add).
pub fn request() {
    REQUESTS.fetch_add(1, Ordering::SeqCst);
}

/// Whether the computation on this thread is asked to stop: its token's request (see the
/// module documentation), or, on a thread without a token, a process-wide request since the
/// last [`clear`].
pub fn requested() -> bool {
    CURRENT
        .try_with(|c| c.borrow().as_ref().map(Token::requested))
        .ok()
        .flatten()
        .unwrap_or_else(|| REQUESTS.load(Ordering::Relaxed) > CLEARED.load(Ordering::Relaxed))
}

/// Forget the process-wide requests so far, for threads without a token (before a new
/// computation); tokens are not affected.
pub fn clear() {
    CLEARED.store(REQUESTS.load(Ordering::SeqCst), Ordering::SeqCst);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_stops_its_own_threads_only_and_a_process_wide_request_stops_all() {
        let (a, b) = (Token::new(), Token::new());
        a.request();
        assert!(a.scope(requested));
        assert!(!b.scope(requested));
        // A clone shares the request; another call's token, made or dropped, does not reset it.
        let a2 = a.clone();
        drop(Token::new());
        b.scope(|| assert!(!requested()));
        assert!(a2.requested() && a2.scope(requested));
        // The scope ends: the thread has no token again, and nested scopes restore theirs.
        assert!(current().is_none());
        b.scope(|| {
            a.scope(|| assert!(requested()));
            assert!(!requested());
        });
        // carry: the token goes with the closure to another thread.
        let carried = a.scope(|| carry(requested));
        assert!(std::thread::spawn(carried).join().unwrap());
        assert!(!std::thread::spawn(requested).join().unwrap());

        // A process-wide request stops the tokens made before it (one test: it is seen by every
        // thread of the process).
        let before = Token::new();
        request();
        let after = Token::new();
        assert!(before.requested());
        assert!(!after.requested());
        // Threads without a token see it until cleared; clearing does not reset a token.
        assert!(requested());
        clear();
        assert!(!requested());
        assert!(before.requested());
    }
}
