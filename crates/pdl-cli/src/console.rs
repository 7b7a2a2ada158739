//! Printing that survives a closed pipe: `pdl valve | head -1` must not panic when `head`
//! exits. `println!` panics on a write error; these macros ignore a closed stdout or stderr
//! (the reader is gone; the command still finishes every result file and exits as it would),
//! and remember it so nothing more is formatted for it.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};

static STDOUT_CLOSED: AtomicBool = AtomicBool::new(false);
static STDERR_CLOSED: AtomicBool = AtomicBool::new(false);

/// Write formatted text to stdout; a failed write (EPIPE) closes it for the rest of the run.
pub fn stdout(args: std::fmt::Arguments<'_>) {
    if STDOUT_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    let mut out = std::io::stdout().lock();
    if out.write_fmt(args).and_then(|()| out.flush()).is_err() {
        STDOUT_CLOSED.store(true, Ordering::Relaxed);
    }
}

/// Write formatted text to stderr, likewise.
pub fn stderr(args: std::fmt::Arguments<'_>) {
    if STDERR_CLOSED.load(Ordering::Relaxed) {
        return;
    }
    if std::io::stderr().lock().write_fmt(args).is_err() {
        STDERR_CLOSED.store(true, Ordering::Relaxed);
    }
}

/// `println!` to a stdout that may be closed.
macro_rules! outln {
    () => { $crate::console::stdout(format_args!("\n")) };
    ($($arg:tt)*) => { $crate::console::stdout(format_args!("{}\n", format_args!($($arg)*))) };
}

/// `print!` to a stdout that may be closed.
macro_rules! out {
    ($($arg:tt)*) => { $crate::console::stdout(format_args!($($arg)*)) };
}

/// `eprintln!` to a stderr that may be closed.
macro_rules! errln {
    ($($arg:tt)*) => { $crate::console::stderr(format_args!("{}\n", format_args!($($arg)*))) };
}
