//! Ctrl-C and `kill`: SIGINT and SIGTERM ask a run to stop with a checkpoint of its last
//! whole step, instead of ending it wherever it is. The engine polls [`requested`] between
//! chunks of points and leaves a pass early when it is set, so a stop waits for one chunk,
//! not for a whole step (200 s at a billion points); the trainer then drops the step it was
//! in. The handler only records the signal (an
//! atomic store is all a signal handler may safely do) and restores the default action, so
//! a second Ctrl-C ends the process at once — which is safe too, since every file of a run
//! is written atomically.

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal received, or 0.
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn record(signal: libc::c_int) {
    RECEIVED.store(signal, Ordering::SeqCst);
    // SAFETY: `signal` is async-signal-safe (POSIX), and SIG_DFL is a valid disposition.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
    }
}

/// Routes SIGINT and SIGTERM to [`requested`] (the command line's `train` calls this; a
/// library user who does not keeps the default: the process ends).
pub fn install() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: `record` is an `extern "C" fn(c_int)` that only touches an atomic and
        // calls `signal`, both async-signal-safe.
        unsafe {
            libc::signal(signal, record as *const () as libc::sighandler_t);
        }
    }
}

/// The signal that asked the run to stop, if one did.
pub fn requested() -> Option<Signal> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(Signal(s)),
    }
}

/// A stop signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Signal(pub i32);

impl Signal {
    /// The exit status a shell reports for a process this signal ended: 128 + its number.
    pub fn exit_code(self) -> i32 {
        128 + self.0
    }
}

impl std::fmt::Display for Signal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            libc::SIGINT => write!(f, "SIGINT"),
            libc::SIGTERM => write!(f, "SIGTERM"),
            s => write!(f, "signal {s}"),
        }
    }
}
