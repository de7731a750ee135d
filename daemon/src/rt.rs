//! Real-time primitives for the haptic loop (SPEC §8.3): SCHED_FIFO, `mlockall`, CPU
//! pinning, timer slack, and the absolute-deadline sleep. The primitives a driver needs
//! as well live in [`ipc_types::rt`] and are re-exported here; the daemon's own thread
//! set-up, stack and heap handling stay here.
//!
//! Each request that the system refuses is reported back, so the caller logs one
//! warning and carries on without it.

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
/// The haptic loop allocates nothing once it runs (a counting allocator proves it), so
/// it never waits for the one arena's lock; the other threads allocate rarely.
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
