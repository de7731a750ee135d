//! A recycling layer over the global allocator, so the haptic loop's tick makes no heap
//! call at all. SPEC §8.3 allows the tick no allocation but the publish's own; this
//! takes even that one off it.
//!
//! Our own tick allocates nothing (`daemon/tests/tick_alloc.rs`), but iceoryx2 0.10 does
//! on every publish: each loan wraps its chunk's bookkeeping in a new `Rc`
//! (`ChunkMutSharedState::new`, upstream issue eclipse-iceoryx/iceoryx2#101, "Introduce
//! `Rc` with custom allocator"), freed when the sample is sent. That is one `malloc` and
//! one `free` of the same size per tick, into the one arena every thread shares
//! ([`super::one_heap_arena`]). glibc's per-thread cache usually answers them without
//! the arena's lock, but nothing guarantees it (a tunable turns the cache off, and a
//! full cache bin goes to the arena).
//!
//! So a thread that turns recycling on ([`Recycle::on_this_thread`]) keeps up to
//! [`KEPT`] of the blocks it frees in a thread-local list, and takes a kept block of the
//! same size and alignment for its next allocation instead of asking the allocator
//! beneath: after the first tick the loop's loan and send only swap a pointer in and
//! out of that list. Every other thread, and a recycling thread's allocation of any
//! other layout, goes straight to the allocator beneath, with one thread-local read
//! added. The blocks a thread kept go back to that allocator when its [`Recycle`] guard
//! drops; a block freed on another thread than the one that allocated it is simply
//! kept, or freed, there (every block came from the allocator beneath, with the layout
//! it is kept under).
//!
//! The daemon's binary installs it over the system allocator; a test installs it over
//! [`crate::telemetry::heap_count::CountingAllocator`] to count what still reaches the
//! allocator beneath.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ptr;

/// How many freed blocks a recycling thread keeps. The loop needs one (a sample's `Rc`
/// is freed by the send before the next loan makes the next one); a few more cover a
/// port that holds two loans at once.
pub const KEPT: usize = 4;

/// One kept block: its address (null: none) and the layout it was allocated with.
#[derive(Clone, Copy)]
struct Kept {
    ptr: *mut u8,
    size: usize,
    align: usize,
}

const NONE: Kept = Kept {
    ptr: ptr::null_mut(),
    size: 0,
    align: 0,
};

thread_local! {
    // Const-initialised with no destructor: reading them never allocates, and they
    // still answer (through `try_with`) while the thread is torn down.
    static ON: Cell<bool> = const { Cell::new(false) };
    static BLOCKS: Cell<[Kept; KEPT]> = const { Cell::new([NONE; KEPT]) };
}

/// The allocator beneath, with recycling for the threads that turned it on.
#[derive(Debug, Clone, Copy, Default)]
pub struct Recycling<A = System>(pub A);

fn recycling() -> bool {
    ON.try_with(Cell::get).unwrap_or(false)
}

/// A kept block of `layout`, taken out of the list.
fn take(layout: Layout) -> Option<*mut u8> {
    BLOCKS
        .try_with(|b| {
            let mut blocks = b.get();
            let i = blocks.iter().position(|k| {
                !k.ptr.is_null() && k.size == layout.size() && k.align == layout.align()
            })?;
            let ptr = blocks[i].ptr;
            blocks[i] = NONE;
            b.set(blocks);
            Some(ptr)
        })
        .ok()
        .flatten()
}

/// Keeps `ptr` (allocated with `layout`) if the list has room; false if not.
fn keep(ptr: *mut u8, layout: Layout) -> bool {
    BLOCKS
        .try_with(|b| {
            let mut blocks = b.get();
            let Some(slot) = blocks.iter_mut().find(|k| k.ptr.is_null()) else {
                return false;
            };
            *slot = Kept {
                ptr,
                size: layout.size(),
                align: layout.align(),
            };
            b.set(blocks);
            true
        })
        .unwrap_or(false)
}

// SAFETY: every block handed out comes from the allocator beneath, for the very layout
// asked (a kept block is handed out only for its own size and alignment), and every
// block is freed there with the layout it was allocated with, once: a kept block is
// either handed out again (then it is the caller's) or freed when its thread stops
// recycling.
unsafe impl<A: GlobalAlloc> GlobalAlloc for Recycling<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if recycling()
            && let Some(ptr) = take(layout)
        {
            return ptr;
        }
        // SAFETY: same contract as the caller's.
        unsafe { self.0.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        // SAFETY: same contract as the caller's.
        unsafe { self.0.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        // SAFETY: same contract as the caller's; `ptr` came from the allocator beneath
        // with `layout`.
        unsafe { self.0.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if recycling() && keep(ptr, layout) {
            return;
        }
        // SAFETY: same contract as the caller's; `ptr` came from the allocator beneath
        // with `layout`.
        unsafe { self.0.dealloc(ptr, layout) }
    }
}

/// Recycling on the calling thread, for as long as the guard lives (see the module).
/// When it drops, the thread's kept blocks are freed. Without [`Recycling`] as the
/// global allocator it changes nothing.
#[derive(Debug)]
pub struct Recycle {
    /// Not `Send`: the guard belongs to the thread it turned recycling on for.
    _thread: std::marker::PhantomData<*const ()>,
}

impl Recycle {
    /// Turns recycling on for the calling thread.
    pub fn on_this_thread() -> Self {
        let _ = ON.try_with(|on| on.set(true));
        Self {
            _thread: std::marker::PhantomData,
        }
    }
}

impl Drop for Recycle {
    fn drop(&mut self) {
        let _ = ON.try_with(|on| on.set(false));
        let blocks = BLOCKS
            .try_with(|b| b.replace([NONE; KEPT]))
            .unwrap_or([NONE; KEPT]);
        for k in blocks.iter().filter(|k| !k.ptr.is_null()) {
            // SAFETY: the block was allocated with this size and alignment (a valid
            // layout, since it was one), and nothing else holds it; with recycling off,
            // the global allocator frees it beneath.
            unsafe {
                std::alloc::dealloc(k.ptr, Layout::from_size_align_unchecked(k.size, k.align))
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kept_block_is_handed_out_only_for_its_own_layout() {
        let a = Layout::from_size_align(48, 8).unwrap();
        let b = Layout::from_size_align(48, 16).unwrap();
        let c = Layout::from_size_align(64, 8).unwrap();
        let block = 0x1000 as *mut u8;
        assert!(keep(block, a));
        assert_eq!(take(b), None);
        assert_eq!(take(c), None);
        assert_eq!(take(a), Some(block));
        assert_eq!(take(a), None);
    }

    #[test]
    fn the_list_holds_at_most_kept_blocks() {
        let a = Layout::from_size_align(32, 8).unwrap();
        for i in 0..KEPT {
            assert!(keep((0x1000 + 64 * i) as *mut u8, a));
        }
        assert!(!keep(0x9000 as *mut u8, a));
        for _ in 0..KEPT {
            assert!(take(a).is_some());
        }
        assert_eq!(take(a), None);
    }
}
