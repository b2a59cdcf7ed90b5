//! Materials and the contact law, and the table of per-pair contact parameters built from them.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

use crate::kernels::hertz_mindlin::{PairParams, VdwParams};
use crate::kernels::restitution::damping_for_restitution;

/// Bulk properties of a particle (or wall) material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    pub name: String,
    /// Density [kg/m³].
    pub density: f64,
    /// Young's modulus E [Pa] (the value used in the simulation, possibly softened).
    pub youngs_modulus: f64,
    /// Poisson's ratio ν [-].
    pub poisson_ratio: f64,
}

impl Material {
    /// Shear modulus G = E / (2(1+ν)) [Pa].
    pub fn shear_modulus(&self) -> f64 {
        self.youngs_modulus / (2.0 * (1.0 + self.poisson_ratio))
    }
}

/// How normal (and tangential) damping is set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Damping {
    /// Coefficient of restitution e in (0, 1]: c_n is solved so the Hertz collision gives exactly e.
    Restitution(f64),
    /// The damping coefficient c_n of PHYSICS.md §1 directly (≥ 0).
    Coefficient(f64),
}

impl Damping {
    pub fn coefficient(&self) -> f64 {
        match *self {
            Damping::Restitution(e) => damping_for_restitution(e),
            Damping::Coefficient(c) => c,
        }
    }
}

/// Van der Waals settings (fine particles).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VanDerWaals {
    /// Hamaker constant [J].
    pub hamaker: f64,
    /// Minimum separation (contact) [m]; default 0.4 nm.
    #[serde(default = "default_vdw_min_gap")]
    pub min_gap: f64,
    /// Outer cut-off separation [m].
    pub cutoff: f64,
}

fn default_vdw_min_gap() -> f64 {
    4e-10
}

/// Contact law shared by all pairs (particle–particle and particle–wall).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactLaw {
    pub damping: Damping,
    /// Tangential damping relative to normal: c_t = tangential_damping_ratio · c_n.
    pub tangential_damping_ratio: f64,
    pub friction: f64,
    pub rolling_friction: f64,
    pub van_der_waals: Option<VanDerWaals>,
}

/// Materials and the precomputed contact parameters of every pair of them (resource).
#[derive(Resource, Clone, Debug)]
pub struct MaterialTable {
    pub materials: Vec<Material>,
    /// Material of the walls (index into `materials`).
    pub wall_material: u16,
    pub law: ContactLaw,
    /// c_n resolved from the damping setting.
    pub c_n: f64,
    pair: Vec<PairParams>,
    wall: Vec<PairParams>,
}

impl MaterialTable {
    pub fn new(materials: Vec<Material>, wall_material: u16, law: ContactLaw) -> Self {
        let c_n = law.damping.coefficient();
        let n = materials.len();
        let vdw = law.van_der_waals.map(|v| VdwParams { hamaker: v.hamaker, min_gap: v.min_gap, cutoff: v.cutoff });
        let make = |a: &Material, b: &Material| {
            let inv_e =
                (1.0 - a.poisson_ratio.powi(2)) / a.youngs_modulus + (1.0 - b.poisson_ratio.powi(2)) / b.youngs_modulus;
            let nu = 0.5 * (a.poisson_ratio + b.poisson_ratio);
            let slip_factor = (2.0 - nu) / (2.0 * (1.0 - nu));
            PairParams {
                e_star: 1.0 / inv_e,
                c_n,
                c_t: c_n * law.tangential_damping_ratio,
                friction: law.friction,
                rolling_friction: law.rolling_friction,
                slip_factor,
                sqrt_slip_factor: slip_factor.sqrt(),
                vdw,
            }
        };
        let mut pair = Vec::with_capacity(n * n);
        for a in &materials {
            for b in &materials {
                pair.push(make(a, b));
            }
        }
        let w = &materials[wall_material as usize];
        let wall = materials.iter().map(|a| make(a, w)).collect();
        MaterialTable { materials, wall_material, law, c_n, pair, wall }
    }

    #[inline]
    pub fn pair(&self, a: u16, b: u16) -> &PairParams {
        &self.pair[a as usize * self.materials.len() + b as usize]
    }

    #[inline]
    pub fn wall(&self, a: u16) -> &PairParams {
        &self.wall[a as usize]
    }

    /// Largest separation at which any force acts (van der Waals cut-off), or 0.
    pub fn force_range(&self) -> f64 {
        self.law.van_der_waals.map(|v| v.cutoff).unwrap_or(0.0)
    }
}
