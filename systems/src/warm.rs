//! Keeping the rayon workers awake across the step's sequential stretch.
//!
//! A step has two parallel loops (the narrowphase pairs, the contact forces) and between them and
//! the next step's loops a sequential stretch (gather, integration, observation, snapshot, Verlet
//! check, wall scan) of some 100–300 µs on a 6,700-particle bed. An idle rayon worker goes to
//! sleep after a few tens of microseconds, and waking it costs 0.07–0.5 ms on the 2-core test VM
//! (`cargo bench --bench kernels`): about as long as the whole parallel part of a step. So at the
//! end of the force loop [`warm_workers`] hands each other worker a spinner job that stays awake
//! (pause instructions, no system call) and keeps taking pool work (`rayon::yield_now`), so the
//! next parallel loops, and any plug-in's, find the worker running. It ends when the next step
//! hands out a new one, or on its own after [`SPIN_LIMIT`], so a run that stops leaves nothing
//! spinning for long. One thread: nothing is spawned. A spinner does no work of its own and touches
//! no simulation state, so results are unchanged; it only keeps busy a core that the sequential
//! stretch leaves idle.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;

thread_local! {
    static SPINNING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The longest a spinner lives [s] without a new step replacing it.
pub const SPIN_LIMIT: Duration = Duration::from_millis(25);

/// Whether the workers are kept awake (resource; absent or `enabled = false`: never).
#[derive(Resource, Clone, Debug, Default)]
pub struct WarmWorkers {
    pub enabled: bool,
    epoch: Arc<AtomicU64>,
}

impl WarmWorkers {
    pub fn new(enabled: bool) -> Self {
        WarmWorkers { enabled, epoch: Arc::new(AtomicU64::new(0)) }
    }

    /// End the spinners handed out so far (they return to rayon within a microsecond or so).
    pub fn release(&self) {
        self.epoch.fetch_add(1, Ordering::AcqRel);
    }
}

/// Replace the spinners of the last step by new ones, one per other worker of the current pool.
pub fn warm_workers(warm: Option<Res<WarmWorkers>>) {
    let Some(warm) = warm else { return };
    let n = rayon::current_num_threads();
    if !warm.enabled || n < 2 || rayon::current_thread_index().is_none() {
        return;
    }
    let epoch = warm.epoch.fetch_add(1, Ordering::AcqRel) + 1;
    for _ in 1..n {
        let flag = Arc::clone(&warm.epoch);
        rayon::spawn(move || {
            // A spinner that took the next step's spinner as pool work runs it nested: that one
            // returns at once (the outer one sees the new epoch and ends), so spinners never stack.
            if SPINNING.with(|s| s.replace(true)) {
                return;
            }
            let start = Instant::now();
            let mut k: u32 = 0;
            while flag.load(Ordering::Acquire) == epoch {
                std::hint::spin_loop();
                k = k.wrapping_add(1);
                if k % 64 == 0 {
                    // Take pool work if there is any (a parallel loop has started).
                    rayon::yield_now();
                    if start.elapsed() > SPIN_LIMIT {
                        break;
                    }
                }
            }
            SPINNING.with(|s| s.set(false));
        });
    }
}
