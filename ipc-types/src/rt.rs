//! Real-time primitives of the loops on both sides of the shared memory (SPEC §8.3):
//! the daemon's 1 kHz haptic loop and a driver's, such as `hapticd-omega`, which links
//! this crate only. SCHED_FIFO, `mlockall`, CPU pinning, timer slack, the monotonic
//! clock and the absolute-deadline sleep, written once.
//!
//! Each request that the system refuses is reported back, so the caller logs one
//! warning and carries on without it.

use std::io;

/// Nanoseconds in a second.
pub const NS_PER_S: u64 = 1_000_000_000;

/// Now, on `CLOCK_MONOTONIC` (ns). A vDSO call: no system call on Linux x86-64.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

/// Puts the calling thread under SCHED_FIFO at `priority` (1–99).
pub fn set_fifo(priority: u8) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: plain FFI on the calling thread with a valid parameter block.
    let rc = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(rc))
    }
}

/// `MCL_ONFAULT` (Linux 4.4 and later, `asm-generic/mman-common.h`), which the libc
/// crate does not define for glibc targets.
const MCL_ONFAULT: libc::c_int = 4;

/// Locks the process's pages in memory: every page in use now, and every page as it
/// comes into use (`MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT`), so none is paged out
/// once touched. Pages that are mapped but never touched are not made resident: most
/// of the binary's text (zenoh and the ROS 2 bridge, off by default), and the unused
/// depth of each thread's stack. Locking those too took the daemon from 32.6 MB to
/// 55.2 MB resident (BENCHMARKS.md). The haptic loop touches what it needs before its
/// first tick (`prefault_stack` in the daemon, and its first ticks fault in its code once). A
/// kernel without `MCL_ONFAULT` (EINVAL) gets every mapped page locked instead.
pub fn lock_memory() -> io::Result<()> {
    let flags = libc::MCL_CURRENT | libc::MCL_FUTURE;
    // SAFETY: plain FFI, no pointers.
    if unsafe { libc::mlockall(flags | MCL_ONFAULT) } == 0 {
        return Ok(());
    }
    let first = io::Error::last_os_error();
    // SAFETY: as above.
    if first.raw_os_error() == Some(libc::EINVAL) && unsafe { libc::mlockall(flags) } == 0 {
        return Ok(());
    }
    Err(first)
}

/// Stack the haptic loop makes resident before its first tick: half its thread's
/// stack, above the 328 KiB that the deepest of the daemon's threads was measured to
/// use (`THREAD_STACK_BYTES` in the daemon's `rt`); a driver's loop calls it too.
pub const LOOP_STACK_PREFAULT_BYTES: usize = 512 << 10;

/// Writes [`LOOP_STACK_PREFAULT_BYTES`] of the calling thread's stack below its
/// current depth, so that under [`lock_memory`] those pages are resident and locked
/// before the loop runs and a deeper call on a tick does not fault.
#[inline(never)]
pub fn prefault_stack() {
    let mut pages = [0u8; LOOP_STACK_PREFAULT_BYTES];
    std::hint::black_box(&mut pages);
}

/// Pins the calling thread to one CPU.
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(io::Error::from_raw_os_error(libc::EINVAL));
    }
    // SAFETY: the set is zeroed before use and `cpu` is within CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
    }
}

/// Sets the calling thread's timer slack to 1 ns: without SCHED_FIFO the default
/// 50 µs slack would dominate the wake-up jitter.
pub fn minimal_timer_slack() -> io::Result<()> {
    // SAFETY: plain FFI, no pointers.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) };
    if rc == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Sleeps until `deadline_ns` on CLOCK_MONOTONIC with `clock_nanosleep(TIMER_ABSTIME)`,
/// never a relative sleep, so lateness does not accumulate. Returns at once when the
/// deadline has passed.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remainder is unused with TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc != libc::EINTR {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_never_goes_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
    }

    #[test]
    fn sleeping_to_a_deadline_does_not_return_early() {
        let deadline = monotonic_ns() + 2_000_000;
        sleep_until(deadline);
        assert!(monotonic_ns() >= deadline);
        // A deadline in the past returns at once (no assertion on how fast).
        sleep_until(1);
    }

    #[test]
    fn timer_slack_can_be_set() {
        minimal_timer_slack().unwrap();
    }

    #[test]
    fn a_cpu_beyond_the_set_is_refused() {
        let e = pin_to_cpu(libc::CPU_SETSIZE as usize).unwrap_err();
        assert_eq!(e.raw_os_error(), Some(libc::EINVAL));
    }
}
