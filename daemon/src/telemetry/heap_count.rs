//! A counting global allocator, to prove that a piece of code allocates nothing
//! (SPEC §8.3, §14: the haptic loop allocates nothing in steady state).
//!
//! A binary or test installs it with
//! `#[global_allocator] static GLOBAL: CountingAllocator = CountingAllocator;` and asks
//! [`heap_ops_in`] or [`heap_ops`]. Each thread counts only its own heap operations,
//! so the test harness, other threads and other tests never disturb a count. The
//! daemon itself runs on the system allocator; nothing here is used unless installed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting every call of this thread: alloc, alloc_zeroed,
/// realloc and dealloc (freeing may take the allocator's lock too).
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAllocator;

thread_local! {
    // Const-initialised with no destructor: using it never allocates, and it still
    // answers (through `try_with`) while the thread is torn down.
    static HEAP_OPS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    let _ = HEAP_OPS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: every call is forwarded to the system allocator unchanged.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Heap operations of this thread so far (0 unless [`CountingAllocator`] is the
/// global allocator).
pub fn heap_ops() -> u64 {
    HEAP_OPS.try_with(Cell::get).unwrap_or(0)
}

/// Heap operations that `f` made on this thread.
pub fn heap_ops_in(f: impl FnOnce()) -> u64 {
    let before = heap_ops();
    f();
    heap_ops() - before
}
