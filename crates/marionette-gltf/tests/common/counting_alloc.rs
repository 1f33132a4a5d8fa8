//! A counting global allocator for the no-allocation tests: `mod counting_alloc;` (with
//! `#[path = "common/counting_alloc.rs"]`) installs it in that test binary.
//!
//! Single-threaded paths count the calling thread's allocations ([`mine`]): idle worker
//! threads of rayon's global pool (the importer uses it) may allocate at any moment. Work
//! spread over a pool counts every thread's ([`all`]).

#![allow(dead_code)] // each test binary uses part of it

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
/// Allocations of every thread.
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    /// Allocations of this thread (const-initialized, no destructor: usable in the allocator).
    static MINE: Cell<usize> = const { Cell::new(0) };
}

fn note_allocation() {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    let _ = MINE.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made so far by the calling thread.
pub fn mine() -> usize {
    MINE.with(Cell::get)
}

/// Allocations made so far by every thread.
pub fn all() -> usize {
    ALLOCATIONS.load(Ordering::Relaxed)
}
