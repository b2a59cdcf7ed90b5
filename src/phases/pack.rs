//! `Pack`: insert the particle sets without overlap, then let them fall and settle.

use crate::results::{PackResult, PhaseResult};
use anyhow::Result;

use thermobed_systems::prelude::DVec3;

use super::{Context, PhaseRun};
use crate::packing::insert_random;
use crate::scenario::{LoadedScenario, Region, Settle};
use crate::sim::Simulation;

/// Insert the particle sets into a region without overlap, then let them fall and settle.
pub struct Pack<'a> {
    pub region: &'a Option<Region>,
    pub velocity: &'a [f64; 3],
    pub settle: &'a Settle,
}

impl PhaseRun for Pack<'_> {
    fn name(&self) -> &'static str {
        "Pack"
    }

    fn describe(&self, ls: &LoadedScenario) -> String {
        let n: usize = ls.scenario.particles.iter().map(|p| p.count).sum();
        format!("Pack: insert {n} particles, settle (at most {} steps)", self.settle.max_steps)
    }

    fn builds_bed(&self) -> bool {
        true
    }

    fn run(&self, sim: &mut Simulation, cx: &mut Context) -> Result<PhaseResult> {
        let (s, k, settle) = (&cx.ls.scenario, cx.index, self.settle);
        let region = self.region.clone().unwrap_or(Region { min: [0.0; 3], max: s.domain.size });
        let v0 = DVec3::from_array(*self.velocity);
        let n = insert_random(&mut sim.world, s, &s.particles, &region, v0, s.seed)
            .map_err(|e| anyhow::anyhow!("phases[{k}].{e:#}"))?;
        let g = DVec3::from_array(s.gravity).length();
        let v_ref = v0.length() + (2.0 * g * region.max[2]).sqrt();
        sim.set_time_step(s, v_ref)?;
        // Settled when the mean translational kinetic energy per particle is below
        // ratio · m̄ |g| d̄. Rotation is left out: the Hertz–Mindlin law has no twisting
        // resistance, so a sphere resting in a hole can spin about the vertical for ever
        // in a bed that is otherwise at rest.
        let (mut m_sum, mut d_sum) = (0.0, 0.0);
        {
            let mut q =
                sim.world.query::<(&thermobed_systems::components::MassProps, &thermobed_systems::components::Shape)>();
            for (m, sh) in q.iter(&sim.world) {
                m_sum += m.mass;
                d_sum += 2.0 * sh.equivalent_radius();
            }
        }
        let g_ref = if g > 0.0 { g } else { 9.81 };
        let threshold = settle.kinetic_energy_ratio * (m_sum / n as f64) * g_ref * (d_sum / n as f64);
        let mut settled = false;
        let mut last_ke = f64::NAN;
        let mut last_rot = f64::NAN;
        let min_steps = settle.min_steps;
        if min_steps > settle.max_steps {
            eprintln!(
                "warning: phases[{k}].Pack.settle: min_steps ({min_steps}) is above max_steps ({}); the pour runs max_steps and cannot count as settled",
                settle.max_steps
            );
        }
        // At rest is not settled: a bed that never fell (no gravity, a vanishing time step, an
        // absurd stiffness) is also at rest. A settled bed leans on something: at least one contact
        // (with a particle or a wall) per particle on average.
        let contacts_per_particle = |sim: &Simulation| {
            let b = sim.world.resource::<thermobed_systems::observe::BedStats>();
            (2 * b.touching_pairs + b.touching_walls) as f64 / n.max(1) as f64
        };
        let mut at_rest_unsupported = false;
        let steps_before = sim.steps;
        let done = sim.run("pack", settle.max_steps, settle.check_every, |sim| {
            let (ke, rot) = sim.mean_kinetic_energy();
            last_ke = ke;
            last_rot = rot;
            if sim.steps - steps_before >= min_steps && ke < threshold {
                if contacts_per_particle(sim) >= 1.0 {
                    settled = true;
                    return true;
                }
                at_rest_unsupported = true;
            }
            false
        })?;
        if !settled && done % settle.check_every.max(1) != 0 {
            // The last steps were not checked (max_steps is not a multiple of check_every).
            let (ke, rot) = sim.mean_kinetic_energy();
            last_ke = ke;
            last_rot = rot;
            settled = done >= min_steps && ke < threshold && contacts_per_particle(sim) >= 1.0;
        }
        if !settled && at_rest_unsupported {
            eprintln!(
                "warning: phases[{k}] Pack: the particles came to rest with {:.2} contacts each on average: the bed never \
                 fell (gravity, time step, stiffness?); not settled",
                contacts_per_particle(sim)
            );
        }
        if !settled {
            eprintln!(
                "warning: phases[{k}] Pack: not settled after {done} steps (mean translational kinetic energy {last_ke:.3e} J per particle, threshold {threshold:.3e} J); results describe the bed as it is"
            );
        }
        Ok(PhaseResult::Pack(PackResult {
            inserted: n,
            steps: done,
            settled,
            contacts_per_particle: contacts_per_particle(sim),
            mean_translational_kinetic_energy_j: last_ke,
            mean_rotational_kinetic_energy_j: last_rot,
            kinetic_energy_threshold_j: threshold,
        }))
    }
}
