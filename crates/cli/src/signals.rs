//! SIGINT and SIGTERM as a request to stop cleanly: `train` writes a resume checkpoint where it
//! stands and exits 130 (SIGINT) or 143 (SIGTERM); a sweep waits for its runs to do so.
//! A second Ctrl-C stops at once (the SIGINT handler is one-shot).

use std::sync::atomic::{AtomicI32, Ordering};

/// The signal received, 0 for none.
static RECEIVED: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    // Async-signal-safe: one atomic store.
    RECEIVED.store(sig, Ordering::SeqCst);
}

/// Installs the handlers. Call once, before the work starts.
pub fn install() {
    for (sig, flags) in [(libc::SIGINT, libc::SA_RESETHAND), (libc::SIGTERM, 0)] {
        // SAFETY: a zeroed `sigaction` with a handler that only stores an atomic; `sigaction`
        // is called with valid pointers.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as libc::sighandler_t;
            sa.sa_flags = flags | libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// The stop signal received so far, if any.
pub fn received() -> Option<i32> {
    match RECEIVED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s),
    }
}

/// The exit code of a run stopped by `sig`, as a shell reports a process killed by it.
pub fn exit_code(sig: i32) -> u8 {
    (128 + sig).clamp(0, 255) as u8
}

/// `SIGINT` or `SIGTERM`.
pub fn name(sig: i32) -> &'static str {
    if sig == libc::SIGTERM { "SIGTERM" } else { "SIGINT" }
}
