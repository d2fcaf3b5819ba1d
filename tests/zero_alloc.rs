//! The kernel allocates nothing: building and stepping a simulation of every
//! kind, saving and restoring it, is watched by a counting global allocator.
//!
//! The counter is per thread, so the test harness's own threads cannot
//! disturb it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use stopgo_kernel::{Config, Sim, VehicleKind};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded unchanged to the system allocator; the
// only addition is a thread-local counter that itself never allocates.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller upholds GlobalAlloc::alloc's contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr came from System.alloc with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: the caller upholds GlobalAlloc::realloc's contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

#[test]
fn stepping_allocates_nothing() {
    let mut buf = [0u8; 16 * 1024];
    for kind in VehicleKind::ALL {
        for ring in [false, true] {
            let mut config = if ring {
                Config::ring(2500.0, 100)
            } else {
                Config::open_road(100)
            };
            config.fleet.kind = kind;
            config.fleet.mpr = 0.1;
            config.warmup_steps = 10;
            let before = allocations();
            let mut sim = Sim::<128>::new(&config, 1, 0).unwrap();
            sim.run(300);
            let spread = sim.speed_spread();
            let len = sim.encode(&mut buf).unwrap();
            let mut restored = Sim::<128>::decode(&buf[..len]).unwrap();
            restored.step();
            let after = allocations();
            assert_eq!(
                after - before,
                0,
                "{kind:?} ring={ring}: {} allocations",
                after - before
            );
            assert!(spread > 0.0 && restored.steps() == 301);
        }
    }
    // The counter works: a Vec allocates.
    let before = allocations();
    let v = std::hint::black_box(vec![1u8; 10]);
    assert!(allocations() > before && v.len() == 10);
}
