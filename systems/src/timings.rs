//! Per-stage wall-clock timings of the step schedule (resource), printed with `--timings`.

use std::time::{Duration, Instant};

use bevy_ecs::prelude::*;

/// The stages of one step, in schedule order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    Broadphase,
    Narrowphase,
    ContactForce,
    Heat,
    Integrate,
    Observe,
    Record,
}

impl Stage {
    pub const ALL: [Stage; 7] = [
        Stage::Broadphase,
        Stage::Narrowphase,
        Stage::ContactForce,
        Stage::Heat,
        Stage::Integrate,
        Stage::Observe,
        Stage::Record,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Stage::Broadphase => "broadphase",
            Stage::Narrowphase => "narrowphase",
            Stage::ContactForce => "contact_force",
            Stage::Heat => "heat",
            Stage::Integrate => "integrate",
            Stage::Observe => "observe",
            Stage::Record => "record",
        }
    }
}

/// Accumulated wall time per stage. A marker system at the end of each stage stamps the clock; the
/// time since the previous stamp is charged to that stage.
#[derive(Resource, Debug, Clone)]
pub struct StageTimings {
    pub total: [Duration; 7],
    pub steps: u64,
    last: Option<Instant>,
}

impl Default for StageTimings {
    fn default() -> Self {
        StageTimings { total: [Duration::ZERO; 7], steps: 0, last: None }
    }
}

impl StageTimings {
    /// Stamp the end of `stage`.
    pub fn stamp(&mut self, stage: Stage) {
        let now = Instant::now();
        if let Some(last) = self.last {
            self.total[stage as usize] += now - last;
        }
        self.last = Some(now);
        if stage == Stage::Record {
            self.steps += 1;
        }
    }

    /// Mark the start of a step.
    pub fn begin(&mut self) {
        self.last = Some(Instant::now());
    }

    /// A table of the stages: total seconds, microseconds per step, share.
    pub fn report(&self) -> String {
        let sum: f64 = self.total.iter().map(|d| d.as_secs_f64()).sum();
        let mut s = format!("{:<14} {:>10} {:>12} {:>7}\n", "stage", "total_s", "us_per_step", "share");
        for st in Stage::ALL {
            let t = self.total[st as usize].as_secs_f64();
            s += &format!(
                "{:<14} {:>10.3} {:>12.2} {:>6.1}%\n",
                st.name(),
                t,
                1e6 * t / self.steps.max(1) as f64,
                if sum > 0.0 { 100.0 * t / sum } else { 0.0 }
            );
        }
        s
    }
}

/// System: stamp the start of the step.
pub fn begin_step(mut t: ResMut<StageTimings>) {
    t.bypass_change_detection().begin();
}

/// System factory: stamp the end of `stage`.
pub fn end_stage(stage: Stage) -> impl FnMut(ResMut<StageTimings>) {
    move |mut t: ResMut<StageTimings>| t.bypass_change_detection().stamp(stage)
}
