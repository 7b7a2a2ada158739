//! SIGINT, SIGTERM and SIGHUP stop a run or a study cleanly: the handler only raises a flag,
//! which a single run reads after every step and a study between runs; the command then
//! removes its temporary files, says what it kept, and exits 128 + the signal (130, 143, 129).
//! A second signal of the same kind while the first is being handled ends the process at once
//! (the default action), for a run that does not stop.
//!
//! The handlers are installed whatever the disposition inherited (`nohup`, `&` in a script
//! leave SIGHUP or SIGINT ignored): a scheduler that sends a signal means it.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

struct Flags {
    stop: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
}

static FLAGS: OnceLock<Flags> = OnceLock::new();

fn flags() -> &'static Flags {
    FLAGS.get_or_init(|| {
        let flags = Flags {
            stop: Arc::new(AtomicBool::new(false)),
            signal: Arc::new(AtomicUsize::new(0)),
        };
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            // Order matters: the conditional default is armed first, so it fires only on a
            // signal that arrives after the flag was already raised.
            let _ = signal_hook::flag::register_conditional_default(sig, Arc::clone(&flags.stop));
            let _ = signal_hook::flag::register_usize(sig, Arc::clone(&flags.signal), sig as usize);
            let _ = signal_hook::flag::register(sig, Arc::clone(&flags.stop));
        }
        flags
    })
}

/// Install the handlers (idempotent) and return the stop flag they raise.
pub fn stop_flag() -> &'static AtomicBool {
    &flags().stop
}

/// The signal that stopped the command, if one did.
pub fn received() -> Option<i32> {
    match flags().signal.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}

/// The exit status for a command stopped by `signal`: 128 + its number, as shells report it.
pub fn exit_code(signal: i32) -> u8 {
    u8::try_from(128 + signal).unwrap_or(130)
}

/// The signal's name for messages (`SIGINT (Ctrl-C)`).
pub fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT (Ctrl-C)",
        SIGTERM => "SIGTERM",
        SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
