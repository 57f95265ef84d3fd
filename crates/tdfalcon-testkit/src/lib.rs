//! Test support of the workspace (not published): a counting global allocator, for tests
//! that hold a loop to zero heap allocations (the agent loop once warm, an environment's
//! step), and the agent configurations those tests cover ([`configurations`]). A test binary
//! installs the allocator with
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: tdfalcon_testkit::CountingAllocator = tdfalcon_testkit::CountingAllocator;
//! ```
//!
//! and measures with [`allocations`]. Counts are per thread, so other tests running at the
//! same time do not disturb them; without the allocator installed every count is 0, so a
//! test should first check that [`allocations`] sees a known allocation.

mod configurations;

pub use configurations::{Configuration, configurations};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The system allocator, counting the allocations (and reallocations) of a thread while
/// [`allocations`] measures on it.
pub struct CountingAllocator;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // `try_with`: the thread-locals may be gone while a thread shuts down.
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

// SAFETY: every call is passed on to the system allocator unchanged; the counters are
// const-initialised cells, which allocate nothing.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: the caller's contract for `realloc` is passed on unchanged.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract for `dealloc` is passed on unchanged.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Run `f`, counting the allocations it makes on this thread: its result and the count
/// (what [`take_count`] did not take).
pub fn allocations<T>(f: impl FnOnce() -> T) -> (T, u64) {
    ALLOCATIONS.with(|n| n.set(0));
    COUNTING.with(|on| on.set(true));
    let out = f();
    COUNTING.with(|on| on.set(false));
    (out, ALLOCATIONS.with(Cell::get))
}

/// Inside [`allocations`]: the count so far, set back to 0 (to count part by part, e.g. per
/// trial of a run).
pub fn take_count() -> u64 {
    ALLOCATIONS.with(|n| n.replace(0))
}
