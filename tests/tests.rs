//! Integration tests, one binary (linking polars once).

mod it;

/// Counts heap allocations made by the current thread while counting is switched on, so
/// that a test can assert that the simulation hot path does not allocate.
pub mod alloc_counter {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    thread_local! {
        static COUNTING: Cell<bool> = const { Cell::new(false) };
        static COUNT: Cell<usize> = const { Cell::new(0) };
    }

    pub struct Counting;

    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            // try_with: the thread-locals may be gone while a thread is being torn down.
            let _ = COUNTING.try_with(|c| {
                if c.get() {
                    let _ = COUNT.try_with(|n| n.set(n.get() + 1));
                }
            });
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    /// Run `f` and return its result with the number of allocations it made on this thread.
    pub fn count<T>(f: impl FnOnce() -> T) -> (T, usize) {
        COUNT.with(|n| n.set(0));
        COUNTING.with(|c| c.set(true));
        let out = f();
        COUNTING.with(|c| c.set(false));
        (out, COUNT.with(|n| n.get()))
    }
}
