//! Real-time primitives for the haptic loop (SPEC §8.3): SCHED_FIFO, `mlockall`, CPU
//! pinning, timer slack, and the absolute-deadline sleep. The primitives a driver needs
//! as well live in [`ipc_types::rt`] and are re-exported here; the daemon's own thread
//! set-up, stack and heap handling stay here.
//!
//! Each request that the system refuses is reported back, so the caller logs one
//! warning and carries on without it.

pub mod heap;

pub use ipc_types::rt::{
    LOOP_STACK_PREFAULT_BYTES, lock_memory, minimal_timer_slack, pin_to_cpu, prefault_stack,
    set_fifo, sleep_until,
};

/// What the real-time setup got.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RtGrant {
    /// SCHED_FIFO at the asked priority.
    pub fifo: bool,
    /// All memory locked.
    pub memory_locked: bool,
    /// Pinned to the asked CPU.
    pub pinned: bool,
}

/// Puts the calling input thread (ingest, simulator, twist, perception) under
/// SCHED_FIFO at `priority` with minimal timer slack, so a frame does not wait behind
/// the machine's other processes; 0 leaves it under the normal scheduler. A refusal is
/// logged once per process, and the thread runs on.
pub fn input_thread(priority: u8, cpu: Option<usize>) {
    static WARNED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    static PIN_WARNED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if let Some(cpu) = cpu
        && let Err(e) = pin_to_cpu(cpu)
        && !PIN_WARNED.swap(true, std::sync::atomic::Ordering::Relaxed)
    {
        tracing::warn!("pinning the input threads to CPU {cpu} refused ({e}); running unpinned");
    }
    if priority == 0 {
        return;
    }
    match set_fifo(priority) {
        Ok(()) => {
            let _ = minimal_timer_slack();
        }
        Err(e) => {
            if !WARNED.swap(true, std::sync::atomic::Ordering::Relaxed) {
                tracing::warn!(
                    "SCHED_FIFO priority {priority} for the input threads refused ({e}); \
                     they run under the normal scheduler (rt.input_priority)"
                );
            }
        }
    }
}

/// Keeps the calling thread off `cpu`, the haptic loop's `rt.cpu`: it may run on every
/// other CPU it was allowed, so that its work (parsing a reloaded configuration,
/// formatting a report) never queues behind, or preempts, the loop on its CPU. Left as
/// it is, with an error, when `cpu` is the only CPU it may use.
pub fn keep_off_cpu(cpu: usize) -> std::io::Result<()> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(std::io::Error::from_raw_os_error(libc::EINVAL));
    }
    let size = std::mem::size_of::<libc::cpu_set_t>();
    // SAFETY: the set is zeroed, then filled by the kernel; `cpu` is within
    // CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, size, &mut set) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        if !libc::CPU_ISSET(cpu, &set) {
            return Ok(());
        }
        libc::CPU_CLR(cpu, &mut set);
        if libc::CPU_COUNT(&set) == 0 {
            return Err(std::io::Error::other(format!(
                "CPU {cpu} is the only one this thread may use"
            )));
        }
        if libc::sched_setaffinity(0, size, &set) == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
}

/// [`keep_off_cpu`] for the daemon's housekeeping threads (the configuration watcher,
/// the reporter) when `rt.cpu` pins the loop; a refusal is logged, and the thread runs
/// on where it was.
pub fn housekeeping_thread(loop_cpu: Option<usize>, name: &str) {
    if let Some(cpu) = loop_cpu
        && let Err(e) = keep_off_cpu(cpu)
    {
        tracing::warn!("keeping the {name} thread off the loop's CPU {cpu} refused ({e})");
    }
}

/// Stack of each of the daemon's own threads (bytes). When `rt.lock_memory` locked
/// every mapped page (before [`lock_memory`] took `MCL_ONFAULT`), every page of a stack
/// was resident, and Rust's default of 2 MiB per thread was a third of the daemon's
/// memory (SPEC §14: under 30 MB). Measured with `lock_memory = false` (the
/// pages a thread has touched stay resident), the deepest of them used 328 KiB in a
/// release build and 356 KiB in a debug build, on the shipped configuration; 1 MiB
/// leaves three times that.
pub const THREAD_STACK_BYTES: usize = 1 << 20;

/// Keeps the whole daemon on one malloc arena (`mallopt(M_ARENA_MAX, 1)`); call it
/// before any thread is spawned. glibc gives each thread that allocates an arena of its
/// own, and under [`lock_memory`] every page an arena has touched stays resident, freed
/// or not: with six threads' arenas the daemon measured 34.3–35.1 MB resident on the
/// shipped configuration (`hapticd-bench cost --quick`, and `VmRSS` of `hapticd run`
/// after 6 s), against 23.2 MB with one arena (`MALLOC_ARENA_MAX=1`, the same run), and
/// the arenas' share moved from day to day with what each thread happened to allocate.
/// Once the haptic loop runs, its ticks never reach the allocator: our code
/// allocates nothing there, and the one allocation iceoryx2 makes per publish is
/// recycled on the loop's thread ([`heap`]; `daemon/tests/tick_alloc.rs` counts both),
/// so the loop never waits for the one arena's lock; the other threads allocate rarely.
pub fn one_heap_arena() {
    #[cfg(target_env = "gnu")]
    // SAFETY: plain FFI, no pointers; called while the process has one thread.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1);
    }
}

/// Returns the heap's free memory to the system (`malloc_trim(0)`). Start-up frees
/// most of what it allocated (each of six threads' arenas held about 2.6 MB resident,
/// most of it freed, before [`one_heap_arena`]); under [`lock_memory`] free pages would
/// stay resident for the daemon's life. Called once, when every thread is set up, before the first tick.
pub fn release_free_heap() {
    #[cfg(target_env = "gnu")]
    // SAFETY: plain FFI, no pointers.
    unsafe {
        libc::malloc_trim(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The CPUs the calling thread may use.
    fn allowed() -> Vec<usize> {
        let size = std::mem::size_of::<libc::cpu_set_t>();
        // SAFETY: the set is zeroed, then filled by the kernel.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            assert_eq!(libc::sched_getaffinity(0, size, &mut set), 0);
            (0..libc::CPU_SETSIZE as usize)
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect()
        }
    }

    #[test]
    fn a_housekeeping_thread_leaves_the_loops_cpu_and_keeps_the_others() {
        // In a thread of its own, so the test runner's threads keep their CPUs.
        std::thread::spawn(|| {
            let before = allowed();
            let cpu = before[0];
            if before.len() == 1 {
                // The only CPU: refused, and nothing changes.
                assert!(keep_off_cpu(cpu).is_err());
                assert_eq!(allowed(), before);
                return;
            }
            keep_off_cpu(cpu).unwrap();
            let after = allowed();
            assert_eq!(after, before[1..], "{before:?} -> {after:?}");
            // Again: already off it, nothing changes.
            keep_off_cpu(cpu).unwrap();
            assert_eq!(allowed(), after);
            assert!(keep_off_cpu(libc::CPU_SETSIZE as usize).is_err());
        })
        .join()
        .unwrap();
    }
}
