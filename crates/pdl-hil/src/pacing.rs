//! Absolute deadlines on the monotonic clock (docs/hil.md, "Timing"): the plant sleeps until
//! `start + k T` with `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`, never for a relative
//! time, so a late wake-up does not push every later period back.

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

/// Nanoseconds on `CLOCK_MONOTONIC`.
pub fn now_ns() -> i128 {
    let t = clock_gettime(ClockId::CLOCK_MONOTONIC).expect("CLOCK_MONOTONIC is always there on Linux");
    i128::from(t.tv_sec()) * 1_000_000_000 + i128::from(t.tv_nsec())
}

/// Sleep until `deadline_ns` on `CLOCK_MONOTONIC` (at once if it has passed); a signal that
/// interrupts the sleep resumes it to the same deadline.
pub fn sleep_until_ns(deadline_ns: i128) {
    let secs = deadline_ns.div_euclid(1_000_000_000);
    let nanos = deadline_ns.rem_euclid(1_000_000_000);
    let ts = TimeSpec::new(secs as _, nanos as _);
    loop {
        match clock_nanosleep(ClockId::CLOCK_MONOTONIC, ClockNanosleepFlags::TIMER_ABSTIME, &ts) {
            Err(nix::errno::Errno::EINTR) => continue,
            _ => return,
        }
    }
}

/// How long before a deadline the plant stops sleeping and polls the clock (ns): 150 µs, past
/// the median wake-up lateness of `clock_nanosleep` on a virtual machine (50 µs measured here).
pub const SPIN_BEFORE_DEADLINE_NS: i128 = 150_000;

/// Sleep (absolute) until [`SPIN_BEFORE_DEADLINE_NS`] before `deadline_ns`, then poll the
/// monotonic clock to it: the deadline met to a microsecond unless the sleep itself overshoots.
pub fn wait_until_ns(deadline_ns: i128) {
    sleep_until_ns(deadline_ns - SPIN_BEFORE_DEADLINE_NS);
    while now_ns() < deadline_ns {
        std::hint::spin_loop();
    }
}

/// Ask the kernel to wake this thread on time: its timer slack (how late a timed wait may be
/// ended, to batch wake-ups; 50 µs by default) to 1 ns. `false` if refused.
pub fn tighten_timer_slack() -> bool {
    nix::sys::prctl::set_timerslack(1).is_ok()
}

/// Wait until `socket` has a datagram or `deadline_ns` passes (`ppoll`, nanosecond timeouts on
/// the high-resolution timer: a socket's own receive time-out counts in scheduler ticks, 4 ms
/// here, four ECU periods).
pub fn wait_readable(socket: &std::net::UdpSocket, deadline_ns: i128) {
    use nix::poll::{PollFd, PollFlags, ppoll};
    use std::os::fd::AsFd;
    let left = (deadline_ns - now_ns()).max(0);
    let ts = TimeSpec::new((left / 1_000_000_000) as _, (left % 1_000_000_000) as _);
    let mut fds = [PollFd::new(socket.as_fd(), PollFlags::POLLIN)];
    // An interrupted or failed poll returns early; the caller's loop looks at the clock again.
    let _ = ppoll(&mut fds, Some(ts), None);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sleep ends at or after its deadline, and a past deadline returns at once.
    #[test]
    fn sleeps_to_an_absolute_deadline() {
        let start = now_ns();
        sleep_until_ns(start + 2_000_000);
        let woke = now_ns();
        assert!(woke >= start + 2_000_000, "woke {} ns early", start + 2_000_000 - woke);
        sleep_until_ns(start);
        assert!(now_ns() - woke < 1_000_000_000);
    }
}
