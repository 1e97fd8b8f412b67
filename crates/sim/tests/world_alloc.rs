//! `World::step` must not allocate (counting global allocator).

use crest_sim::traffic::TrafficMode;
use crest_sim::world::{World, WorldConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the test harness's own threads allocate while a test
    /// runs (printing, collecting results), so a process-wide count would flake under load.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: a thread being torn down has no counter any more; its allocations are not ours.
    let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
}

fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

#[test]
fn world_step_does_not_allocate() {
    // Both sources of draws: seed-exact respawns seed a new MetaDrive stream mid-step.
    for (mode, seed_exact) in
        [TrafficMode::Trigger, TrafficMode::Respawn, TrafficMode::Hybrid].into_iter().flat_map(|m| [(m, false), (m, true)])
    {
        let mut cfg = WorldConfig::tut_hard();
        cfg.traffic.mode = mode;
        cfg.map.seed_exact = seed_exact;
        for seed in [1000u64, 1003, 1017] {
            let mut w = World::new(seed, &cfg).unwrap();
            let before = allocs();
            for k in 0..500 {
                let s = ((k % 13) as f64 - 6.0) / 20.0;
                std::hint::black_box(w.step([s, 0.6]));
            }
            assert_eq!(allocs(), before, "{mode:?} seed {seed} (seed-exact {seed_exact})");
        }
    }
}
