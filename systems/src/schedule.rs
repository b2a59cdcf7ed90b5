//! The step schedule, assembled in one place: named system sets run in a fixed chain, each stage's
//! systems inside its set. Reading [`build_step_schedule`] tells the whole algorithm of one step.
//!
//! ```text
//! Broadphase   snapshot_bodies → broadphase            (Verlet list from a cell grid)
//! Narrowphase  narrowphase                             (ContactList, WallContactList)
//! ContactForce contact_force → warm_workers → gather_forces   (Accumulators: force, torque;
//!              warm_workers keeps the other rayon workers awake until the next step's loops)
//! Heat         Paths: contact_conduction, gas_gap_conduction, radiation_exchange, plug-ins
//!              Sum:   heat_rates                       (only the scene's paths: each heat model adds its own system)
//! Integrate    integrate_motion → advance_clock, integrate_temperature
//! Observe      observe_bed                             (BedStats every k steps)
//! Record       (recorders, e.g. rerun; added by the application)
//! ```
//!
//! The executor is single-threaded; systems parallelise inside with rayon, so there is one thread
//! pool. Extra systems join a stage with `.in_set(StepSet::Heat)` (or any set).

use bevy_ecs::prelude::*;
use bevy_ecs::schedule::{ScheduleLabel, SingleThreadedExecutor};

use crate::bodies::snapshot_bodies;
use crate::broadphase::broadphase;
use crate::contact_force::{contact_force, gather_forces};
use crate::integrate::integrate_motion;
use crate::narrowphase::narrowphase;
use crate::observe::observe_bed;
use crate::timestep::advance_clock;
use crate::timings::{begin_step, end_stage, Stage};
use crate::warm::warm_workers;

/// The stages of one step, chained in this order.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSet {
    Broadphase,
    Narrowphase,
    ContactForce,
    Heat,
    Integrate,
    Observe,
    Record,
}

/// Inside [`StepSet::Heat`]: the path systems (each writes its links into
/// [`crate::thermal::HeatLinks`]; plug-ins join `HeatStage::Paths`), then the per-particle sum.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum HeatStage {
    Paths,
    Sum,
}

/// The part of heat transfer every heated scene has: the `HeatStage` sets, `heat_rates` and
/// `integrate_temperature`. The path systems are added by the models.
pub fn add_heat_core(s: &mut Schedule) {
    use crate::thermal::*;
    s.configure_sets((HeatStage::Paths, HeatStage::Sum).chain().in_set(StepSet::Heat));
    s.add_systems(heat_rates.in_set(HeatStage::Sum));
    s.add_systems(integrate_temperature.in_set(StepSet::Integrate));
}

/// Timing stamps between the stages (only populated with `StepOptions::timings`).
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Stamp {
    Begin,
    End(u8),
}

/// Label of the step schedule.
#[derive(ScheduleLabel, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Step;

/// What the step schedule contains.
#[derive(Clone, Copy, Debug)]
pub struct StepOptions {
    /// Contact mechanics and motion. False for a frozen bed: nothing moves and the contact list is
    /// not updated, so fill it once before (e.g. `thermobed::run::refresh_contacts`).
    pub mechanics: bool,
    /// Per-stage timings into `StageTimings`.
    pub timings: bool,
}

impl Default for StepOptions {
    fn default() -> Self {
        StepOptions { mechanics: true, timings: false }
    }
}

/// Build the step schedule. The world needs the resources `Bodies`, `Domain`, `NeighborList`,
/// `ContactList`, `WallContactList`, `MaterialTable`, `SimClock`, `BedStats` (and `StageTimings`
/// with timings on).
pub fn build_step_schedule(opts: StepOptions) -> Schedule {
    let mut s = Schedule::new(Step);
    s.set_executor(SingleThreadedExecutor::new());
    s.configure_sets(
        (
            Stamp::Begin,
            StepSet::Broadphase,
            Stamp::End(0),
            StepSet::Narrowphase,
            Stamp::End(1),
            StepSet::ContactForce,
            Stamp::End(2),
            StepSet::Heat,
            Stamp::End(3),
            StepSet::Integrate,
            Stamp::End(4),
            StepSet::Observe,
            Stamp::End(5),
            StepSet::Record,
            Stamp::End(6),
        )
            .chain(),
    );
    s.add_systems(snapshot_bodies.in_set(StepSet::Broadphase));
    if opts.mechanics {
        s.add_systems(broadphase.after(snapshot_bodies).in_set(StepSet::Broadphase));
        s.add_systems(narrowphase.in_set(StepSet::Narrowphase));
        s.add_systems((contact_force, warm_workers, gather_forces).chain().in_set(StepSet::ContactForce));
        s.add_systems(integrate_motion.in_set(StepSet::Integrate));
        s.add_systems(advance_clock.after(integrate_motion).in_set(StepSet::Integrate));
    } else {
        s.add_systems(advance_clock.in_set(StepSet::Integrate));
    }
    s.add_systems(observe_bed.in_set(StepSet::Observe));
    if opts.timings {
        s.add_systems(begin_step.in_set(Stamp::Begin));
        for (k, st) in Stage::ALL.into_iter().enumerate() {
            s.add_systems(end_stage(st).in_set(Stamp::End(k as u8)));
        }
    }
    s
}
