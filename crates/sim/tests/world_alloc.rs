//! `World::step` must not allocate (counting global allocator).

use crest_sim::traffic::TrafficMode;
use crest_sim::world::{World, WorldConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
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
            let before = ALLOCS.load(Ordering::Relaxed);
            for k in 0..500 {
                let s = ((k % 13) as f64 - 6.0) / 20.0;
                std::hint::black_box(w.step([s, 0.6]));
            }
            assert_eq!(ALLOCS.load(Ordering::Relaxed), before, "{mode:?} seed {seed} (seed-exact {seed_exact})");
        }
    }
}
