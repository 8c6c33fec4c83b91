//! Seeded use of libtorch's process-wide random generator.
//!
//! `tch::manual_seed` reseeds one generator shared by every thread, so two threads that each seed
//! and then draw can interleave and get each other's numbers (the test harness runs tests on
//! parallel threads; an actor may build networks while another thread samples). Seeded network
//! initialisation therefore goes through [`with_seed`], which holds one lock from the reseed to the
//! last draw (unlocked draws elsewhere can still interleave, so only these sections are
//! reproducible under threads). Sampling on the rollout path does not use the global generator at
//! all (see `gaussian::sample_with_noise`).
use std::sync::Mutex;

static GLOBAL_GENERATOR: Mutex<()> = Mutex::new(());

/// Runs `draw` with libtorch's global generator seeded with `seed`, with no other seeded section
/// running at the same time.
pub fn with_seed<T>(seed: i64, draw: impl FnOnce() -> T) -> T {
    // A panic inside another section poisons the lock but leaves nothing half-done that matters
    // here: the generator is reseeded on entry anyway.
    let _guard = GLOBAL_GENERATOR.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    tch::manual_seed(seed);
    draw()
}
