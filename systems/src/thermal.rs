//! Heat-transfer systems (PHYSICS.md §3): each path is its own system in [`StepSet::Heat`], reads
//! the shared contact list and writes its conductance links into [`HeatLinks`]; [`heat_rates`] turns
//! the links into per-particle heat flows and [`integrate_temperature`] advances the temperatures
//! with the thermal step. The steady-state solve of a frozen bed reads the same links
//! ([`crate::heat::network`]).
//!
//! Link conventions: a linear link (i, j, G) carries G (T_j − T_i) [W] into i; a radiation link
//! (i, j, w) carries w (T_j⁴ − T_i⁴). Sums are sequential in link order, so results do not depend on
//! the thread count.
//!
//! [`StepSet::Heat`]: crate::schedule::StepSet::Heat

use bevy_ecs::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::bodies::{Bodies, Poses};
use crate::components::{MaterialId, ParticleIndex, Temperature};
use crate::contacts::{Contact, ContactList};
use crate::heat::conduction::{
    contact_conductance, contact_conductance_ellipse, hertz_contact_ellipse, StiffnessCorrection,
};
use crate::heat::gas_gap::{
    fluid_lens_ellipsoid, voronoi_cone_ellipsoid, FluidLens, GapGas, LocalPair, SpherePair, VoronoiCone,
};
use crate::heat::library::{Conductivity, GasConductivity, Rarefaction};
use crate::heat::network::LinkSet;
use crate::heat::radiation::{pair_weight, STEFAN_BOLTZMANN};
use crate::heat::tessellation::{radical_faces, Faces};
use crate::narrowphase::as_ellipsoid;
use crate::shape::Shape;
use crate::walls::Domain;
use glam::{DQuat, DVec3};

/// Thermal properties of the materials and of the gas (resource).
#[derive(Resource, Clone, Debug)]
pub struct ThermalTable {
    /// Solid conductivity k_s(T) per material [W/(m K)]; every path takes each particle's at its
    /// own temperature.
    pub conductivity: Vec<Conductivity>,
    /// Specific heat capacity c_p per material [J/(kg K)].
    pub heat_capacity: Vec<f64>,
    /// Total hemispherical emissivity per material [-].
    pub emissivity: Vec<f64>,
    /// Effective contact modulus E* of each material pair as simulated and as real [Pa], row-major
    /// n × n (for the softened-stiffness correction of the contact radius).
    pub e_star_sim: Vec<f64>,
    pub e_star_real: Vec<f64>,
    /// Interstitial gas conductivity k_f(T).
    pub gas: GasConductivity,
    /// Gas pressure and molecule for the temperature jump at the walls of a gap; None: a continuum
    /// gas (no jump).
    pub rarefaction: Option<Rarefaction>,
}

impl ThermalTable {
    fn nmat(&self) -> usize {
        self.conductivity.len()
    }
    /// (E*_sim, E*_real) of materials a and b [Pa].
    pub fn e_star(&self, a: u16, b: u16) -> (f64, f64) {
        let k = a as usize * self.nmat() + b as usize;
        (self.e_star_sim[k], self.e_star_real[k])
    }
    /// Gas conductivity [W/(m K)] at the mean temperature of a pair.
    #[inline]
    pub fn gas_conductivity(&self, t_i: f64, t_j: f64) -> f64 {
        self.gas.at(0.5 * (t_i + t_j))
    }
    /// The gas of a gap between particles at `t_i`, `t_j` [K]: k_f and the temperature-jump
    /// distance at the pair's mean temperature.
    #[inline]
    pub fn gap_gas(&self, t_i: f64, t_j: f64) -> GapGas {
        let t = 0.5 * (t_i + t_j);
        let k = self.gas.at(t);
        match &self.rarefaction {
            Some(r) => r.gap_gas(k, t),
            None => GapGas { k, jump: 0.0 },
        }
    }
    /// Solid conductivity [W/(m K)] of material `m` at temperature `t` [K].
    #[inline]
    pub fn solid_conductivity(&self, m: u16, t: f64) -> f64 {
        self.conductivity[m as usize].at(t)
    }
    /// Whether a path's links depend on the temperatures (k_s(T) or k_f(T) not constant).
    pub fn temperature_dependent(&self) -> bool {
        !self.gas.is_constant() || self.conductivity.iter().any(|c| !c.is_constant())
    }
}

/// Contact conduction (Batchelor–O'Brien; the exact elliptical-contact form for ellipsoids).
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContactConduction {
    /// Correction of the contact radius for a softened Young's modulus: `Static`
    /// ((E_sim/E_real)^(1/3), the default), `Impact` ((E_sim/E_real)^(1/5)) or `None` (the contact
    /// radius of the softened stiffness). A factor of exactly 1 where E_sim = E_real.
    pub stiffness_correction: StiffnessCorrection,
}

/// How a gas-gap model treats a pair with an ellipsoid (spheres always take the sphere forms).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum EllipsoidGasGap {
    /// The model's integral over the true surfaces at a fixed low order (8 directions; within 5 % of
    /// the adaptive reference on every tested pair, ≈ 6–35 µs per pair). The default.
    #[default]
    Surface,
    /// Two equivalent spheres from the local curvatures at the contact (≈ 0.5 µs per pair; exact near
    /// the contact, off by up to 40–90 % where the model's region reaches far from it, e.g. the flat
    /// faces of α ≈ 0.3 oblates). For moving beds where the links are rebuilt every step.
    EquivalentSpheres,
}

/// Where the Voronoi cone takes each pair's face from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum VoronoiFaces {
    /// `Tessellation` for a bed of spheres, `Mean` for a bed with ellipsoids. The default.
    #[default]
    Auto,
    /// The mean-face formula r_ij = 0.56 R̄ (1 − ε)^(−1/3) for every pair within `cutoff_gap`
    /// (Yang, Zou & Yu 2002).
    Mean,
    /// The radical (Laguerre) tessellation of the packing itself ([`crate::heat::tessellation`]):
    /// every pair whose cells share a face conducts through it, with r_ij = √(A_ij/π); no
    /// cut-off. Beds of spheres only. A moving bed (a `Coupled` phase) is tessellated again at
    /// every step.
    Tessellation,
}

/// How the Voronoi model's heat tubes run between a pair of spheres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum Tubes {
    /// The default: `Prism()` for a bed of spheres, `Cone` for a bed with ellipsoids (the prism is
    /// the sphere-pair form), as [`GasGapModel::resolved`] decides when the model is installed; a
    /// model left unresolved takes `Cone` (as `faces: Auto` takes `Mean`).
    #[default]
    Auto,
    /// From the surface of the double cone on the face (Cheng, Yu & Zulli 1999).
    Cone,
    /// Through the cylinder on the face, between the two centre planes, with the solid-side
    /// spreading limit c·r ([`crate::heat::prism`]): exact for a uniform medium (k_s = k_f gives
    /// k_e = k_f on any bed, where the cone gives ≈ 1.3 k_f); with `shared` (default), each
    /// particle's solid counted once to first order in k_s − k_f, so that k_e is also exact to
    /// first order in the contrast; with `spreading` c = 2.2, within 1.3 % of the exact
    /// simple-cubic cell with point contacts at k_s/k_f = 10–1000. `spreading: None`: plain tubes.
    Prism {
        #[serde(default = "default_spreading")]
        spreading: Option<f64>,
        /// Scale each particle's solid excess k_s − k_f in its tubes by λ_i = 3 V_i / Σ_j S_ij
        /// (at most 1), S_ij its solid inside the half-cylinder of pair j
        /// ([`crate::heat::prism::solid_in_half_cylinder`]).
        #[serde(default = "default_shared")]
        shared: bool,
    },
}

impl Tubes {
    /// The prism with its defaults (`Prism()`).
    pub fn prism() -> Self {
        Tubes::Prism { spreading: default_spreading(), shared: true }
    }

    /// `Auto` resolved for a bed whose particles are all spheres (`spheres`) or not.
    pub fn resolved(self, spheres: bool) -> Self {
        match self {
            Tubes::Auto if spheres => Tubes::prism(),
            Tubes::Auto => Tubes::Cone,
            t => t,
        }
    }
}

fn default_shared() -> bool {
    true
}

fn default_spreading() -> Option<f64> {
    Some(crate::heat::prism::DEFAULT_SPREADING)
}

impl GasGapModel {
    /// The model with `faces: Auto` resolved for a bed whose shapes are `shapes`.
    /// A bed with a shape that is not a quadric (no surface form) takes `EquivalentSpheres` for
    /// its non-spherical pairs.
    pub fn resolved(self, shapes: &[Shape]) -> Self {
        let spheres = shapes.iter().all(|s| matches!(s, Shape::Sphere { .. }));
        let quadrics = shapes.iter().all(Shape::is_quadric);
        let surface = |e: EllipsoidGasGap| if quadrics { e } else { EllipsoidGasGap::EquivalentSpheres };
        match self {
            GasGapModel::VoronoiCone { porosity, cutoff_gap, ellipsoids, faces, tubes } => GasGapModel::VoronoiCone {
                porosity,
                cutoff_gap,
                ellipsoids: surface(ellipsoids),
                tubes: tubes.resolved(spheres),
                faces: match faces {
                    VoronoiFaces::Auto if spheres => VoronoiFaces::Tessellation,
                    VoronoiFaces::Auto => VoronoiFaces::Mean,
                    f => f,
                },
            },
            GasGapModel::FluidLens { shell_thickness, min_gap, ellipsoids } => {
                GasGapModel::FluidLens { shell_thickness, min_gap, ellipsoids: surface(ellipsoids) }
            }
        }
    }
}

/// Gas-gap (particle–fluid–particle) conduction model. In RON: `VoronoiCone()` or
/// `VoronoiCone(porosity: Some(0.4), cutoff_gap: 0.4, ellipsoids: Surface)`; `FluidLens()` or
/// `FluidLens(shell_thickness: 0.4, min_gap: 27.5e-9, ellipsoids: EquivalentSpheres)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum GasGapModel {
    /// Voronoi double cone, solid and gas in series (Cheng, Yu, Zulli 1999; the default).
    VoronoiCone {
        /// Porosity ε [-] of the Voronoi face radius 0.56 R̄ (1 − ε)^(−1/3); `None` (default): the
        /// measured porosity of the bed.
        #[serde(default)]
        porosity: Option<f64>,
        /// Largest surface gap, in mean radii of the pair [-] (`faces: Mean` only). Default 1.0:
        /// on poured sphere beds the mean faces out to it give the ETC of the bed's own
        /// tessellation within 3 % at k_s/k_f = 10–1000 (0.4 drops Voronoi neighbours: −10 to −18 %).
        #[serde(default = "default_cutoff_gap")]
        cutoff_gap: f64,
        /// Pairs with an ellipsoid: `Surface` (default) or `EquivalentSpheres`.
        #[serde(default)]
        ellipsoids: EllipsoidGasGap,
        /// Each pair's face: `Auto` (default), `Mean` (the formula) or `Tessellation` (the bed's own).
        #[serde(default)]
        faces: VoronoiFaces,
        /// The heat tubes of a sphere pair: `Auto` (default: `Prism()` for a bed of spheres, else
        /// `Cone`), `Cone` or `Prism()` (beds of spheres).
        #[serde(default)]
        tubes: Tubes,
    },
    /// Fluid lens between isothermal particles (Rong & Horio 1999; Zhou, Yu, Zulli 2009).
    FluidLens {
        /// Fluid shell around the larger particle, in its (equivalent) radii [-]. Default 0.4.
        #[serde(default = "default_shell")]
        shell_thickness: f64,
        /// Minimum gap l [m]. Default 27.5e-9.
        #[serde(default = "default_min_gap")]
        min_gap: f64,
        /// Pairs with an ellipsoid: `Surface` (default) or `EquivalentSpheres`.
        #[serde(default)]
        ellipsoids: EllipsoidGasGap,
    },
}

fn default_cutoff_gap() -> f64 {
    VoronoiCone::default().cutoff_gap
}
fn default_shell() -> f64 {
    FluidLens::default().shell_thickness
}
fn default_min_gap() -> f64 {
    FluidLens::default().min_gap
}

impl Default for GasGapModel {
    fn default() -> Self {
        GasGapModel::VoronoiCone {
            porosity: None,
            cutoff_gap: default_cutoff_gap(),
            ellipsoids: EllipsoidGasGap::Surface,
            faces: VoronoiFaces::Auto,
            tubes: Tubes::Auto,
        }
    }
}

impl GasGapModel {
    /// Name of the model in scenarios and results.
    pub fn name(&self) -> &'static str {
        match self {
            GasGapModel::VoronoiCone { .. } => "VoronoiCone",
            GasGapModel::FluidLens { .. } => "FluidLens",
        }
    }
}

/// Gas-gap conduction settings (resource).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct GasGap {
    pub model: GasGapModel,
    /// Measured bed porosity ε [-] (the Voronoi face radius uses it unless the model gives one).
    pub bed_porosity: f64,
}

impl GasGap {
    /// Largest surface gap [m] the model conducts across, for a pair of mean equivalent radius
    /// `r_mean` (the fluid lens: up to where the shell meets the other particle).
    pub fn cutoff(&self, r_mean: f64) -> f64 {
        match self.model {
            // The tessellation's pairs do not come from the contact list (`Auto` may be `Mean`).
            GasGapModel::VoronoiCone { faces: VoronoiFaces::Tessellation, .. } => 0.0,
            GasGapModel::VoronoiCone { cutoff_gap, .. } => cutoff_gap * r_mean,
            GasGapModel::FluidLens { shell_thickness, .. } => shell_thickness * r_mean,
        }
    }
}

/// Radiation: the local-environment model of Zhou et al. (2009) as a pairwise exchange (resource).
#[derive(Resource, Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Radiation {
    /// Radius of the neighbourhood that sets T_local, as a multiple of the particle's
    /// equivalent-volume diameter (centre distance). Default 1.5.
    pub neighbourhood: f64,
    /// Put the particles' conduction resistance in series with the linearised radiative exchange
    /// 4 w T³ (default true): each of a particle's n exchanges enters through about 1/n of its
    /// surface, a patch of radius 2R/√n with spreading resistance √n/(8 k_s R_eq). Without it particles are isothermal, which fails
    /// when the radiation Biot number 4σεT³d/k_s approaches 1 (10 mm glass at 1100 K: 2.7); ZBS has
    /// the same series term.
    pub solid_resistance: bool,
}

impl Default for Radiation {
    fn default() -> Self {
        Radiation { neighbourhood: 1.5, solid_resistance: true }
    }
}

/// Names of the built-in link sets.
pub const CONTACT: &str = "contact";
pub const GAS_GAP: &str = "gas_gap";
pub const RADIATION: &str = "radiation";

/// The conductance links of every heat path (resource). Each path system owns one named set.
#[derive(Resource, Clone, Debug, Default)]
pub struct HeatLinks {
    /// Linear paths, in the order their systems run.
    pub sets: Vec<LinkSet>,
    /// Radiation links (w [W/K⁴]).
    pub radiation: Option<LinkSet>,
    /// Named heat sources [W] per particle (plug-ins), each indexed by particle.
    pub sources: Vec<SourceSet>,
    /// The bed is frozen: links, once built, stay valid (set by the thermal phase).
    pub frozen: bool,
}

impl HeatLinks {
    /// The linear set `name`, created empty if absent. Returns `None` if the bed is frozen and the
    /// set was already built (the caller then has nothing to do).
    pub fn rebuild(&mut self, name: &str) -> Option<&mut LinkSet> {
        let k = match self.sets.iter().position(|s| s.name == name) {
            Some(k) if self.frozen => {
                let _ = k;
                return None;
            }
            Some(k) => k,
            None => {
                self.sets.push(LinkSet::new(name));
                self.sets.len() - 1
            }
        };
        let s = &mut self.sets[k];
        s.i.clear();
        s.j.clear();
        s.g.clear();
        Some(s)
    }

    /// The linear set `name`, if built.
    pub fn set(&self, name: &str) -> Option<&LinkSet> {
        self.sets.iter().find(|s| s.name == name)
    }
}

/// A named set of heat sources, one value per particle [W].
#[derive(Clone, Debug, Default)]
pub struct SourceSet {
    pub name: String,
    pub q: Vec<f64>,
}

impl HeatLinks {
    /// The source set `name`, created (zero, `n` long) if absent; `None` if the bed is frozen and
    /// the set exists.
    pub fn rebuild_source(&mut self, name: &str, n: usize) -> Option<&mut Vec<f64>> {
        let k = match self.sources.iter().position(|s| s.name == name) {
            Some(_) if self.frozen => return None,
            Some(k) => k,
            None => {
                self.sources.push(SourceSet { name: name.to_string(), q: Vec::new() });
                self.sources.len() - 1
            }
        };
        let q = &mut self.sources[k].q;
        q.clear();
        q.resize(n, 0.0);
        Some(q)
    }

    /// Sum of all sources per particle [W] (`n` long; zeros if none).
    pub fn total_source(&self, n: usize) -> Vec<f64> {
        let mut t = vec![0.0; n];
        for s in &self.sources {
            for (a, b) in t.iter_mut().zip(&s.q) {
                *a += b;
            }
        }
        t
    }
}

/// Per-particle heat flow of the current temperatures (resource), filled by [`heat_rates`].
#[derive(Resource, Clone, Debug, Default)]
pub struct HeatRates {
    /// Net heat flow into each particle [W].
    pub rate: Vec<f64>,
}

/// Temperatures held fixed (hot and cold layers), by particle index (resource). Empty: none.
#[derive(Resource, Clone, Debug, Default)]
pub struct FixedTemperatures {
    pub value: Vec<Option<f64>>,
}

/// The thermal time step [s] (resource).
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct ThermalClock {
    pub dt: f64,
    pub steps: u64,
}

/// Contact radius [m] of a touching contact from the mechanics: √(R* δ) for a circular contact,
/// else √(a_c b_c) of the Hertz ellipse; `factor` the stiffness correction.
#[inline]
fn contact_ellipse(c: &Contact, factor: f64) -> (f64, f64) {
    let delta = c.overlap();
    let [k1, k2] = c.relative_curvature();
    if k1 == k2 {
        let r = (c.r_eff * delta).sqrt() * factor;
        (r, r)
    } else {
        // The narrowphase may have capped R_eff: scale the curvatures to match it. (The record's
        // curvatures are single precision: below 1 + 1e-6 the ratio is their rounding, not a cap.)
        let g = (k1 * k2).sqrt();
        let s = 1.0 / (c.r_eff * g);
        let s = if s > 1.0 + 1e-6 { s } else { 1.0 };
        let (a, b) = hertz_contact_ellipse(delta, [k1 * s, k2 * s]);
        (a * factor, b * factor)
    }
}

/// Contact conductance [W/K] of one contact (0 if not touching).
#[inline]
pub fn contact_link(c: &Contact, k_i: f64, k_j: f64, factor: f64) -> f64 {
    if !c.touching() {
        return 0.0;
    }
    let (a, b) = contact_ellipse(c, factor);
    if a == b {
        contact_conductance(a, k_i, k_j)
    } else {
        contact_conductance_ellipse(a.max(b), a.min(b), k_i, k_j)
    }
}

/// Contact conduction system: one link per touching pair.
pub fn contact_conduction(
    bodies: Res<Bodies>,
    contacts: Res<ContactList>,
    table: Res<ThermalTable>,
    params: Res<ContactConduction>,
    mut links: ResMut<HeatLinks>,
) {
    let Some(set) = links.bypass_change_detection().rebuild(CONTACT) else { return };
    // At most one link per recorded pair: sized once, not regrown by doubling.
    set.reserve(contacts.chunks.iter().map(|c| c.len()).sum());
    for c in contacts.iter().filter(|c| c.touching()) {
        let (mi, mj) = (bodies.material[c.i as usize], bodies.material[c.j as usize]);
        let (e_sim, e_real) = table.e_star(mi, mj);
        let factor = params.stiffness_correction.radius_factor(e_sim, e_real);
        let (ki, kj) = (
            table.solid_conductivity(mi, bodies.temperature[c.i as usize]),
            table.solid_conductivity(mj, bodies.temperature[c.j as usize]),
        );
        let g = contact_link(c, ki, kj, factor);
        if g > 0.0 {
            set.push(c.i as usize, c.j as usize, g);
        }
    }
}

/// The two spheres a contact stands for in the gas-gap models: the spheres themselves, or the
/// equivalent spheres of the local geometry (ellipsoids; they set the Voronoi cone's construction).
/// `branch` is the centre-to-centre vector ([`Contact::branch`]).
#[inline]
pub fn gas_gap_pair(c: &Contact, branch: DVec3, si: &Shape, sj: &Shape, contact_radius: f64) -> SpherePair {
    match (si, sj) {
        (Shape::Sphere { radius: ri }, Shape::Sphere { radius: rj }) => {
            SpherePair::new(*ri, *rj, branch.length(), contact_radius)
        }
        _ => gas_gap_local(c, contact_radius).equivalent_spheres(),
    }
}

/// Largest radius of a gas-gap equivalent sphere for a pair with a shape that is not a quadric, in
/// equivalent radii of its particle [-] (the default Hertz cap `contact.r_eff_cap`). A flat face
/// centre (a superellipsoid's) has no curvature: its local sphere would be arbitrarily large, and
/// the Voronoi cone's face with it; the cap bounds both.
pub const EQUIVALENT_SPHERE_CAP: f64 = 10.0;

/// `local` with the surface curvatures floored at 1/(cap R_eq) of each particle and the relative
/// curvatures at the sum of the two floors, so that [`LocalPair::equivalent_spheres`] gives radii
/// of about `EQUIVALENT_SPHERE_CAP` R_eq at most (two flat faces: exactly that).
fn capped_local(mut local: LocalPair, r_eq_i: f64, r_eq_j: f64) -> LocalPair {
    let (fi, fj) = (1.0 / (EQUIVALENT_SPHERE_CAP * r_eq_i), 1.0 / (EQUIVALENT_SPHERE_CAP * r_eq_j));
    local.curvature_i = local.curvature_i.map(|k| k.max(fi));
    local.curvature_j = local.curvature_j.map(|k| k.max(fj));
    local.relative_curvature = local.relative_curvature.map(|k| k.max(fi + fj));
    local
}

/// The local geometry of a contact record for the gas-gap models.
#[inline]
fn gas_gap_local(c: &Contact, contact_radius: f64) -> LocalPair {
    let [gi, gj] = c.surface_curvature();
    LocalPair {
        gap: c.gap,
        contact_radius,
        relative_curvature: c.relative_curvature(),
        curvature_i: [gi, gi],
        curvature_j: [gj, gj],
    }
}

/// Gas-gap conductance [W/K] of one contact record. Sphere pairs: the sphere formulas. Other
/// pairs: the fast forms over the true surfaces ([`fluid_lens_ellipsoid`],
/// [`voronoi_cone_ellipsoid`]), with body i at the origin, j at `branch` (the contact's
/// centre-to-centre vector, minimum image: [`Contact::branch`]), orientations `qi`, `qj`, and the surface point of i at lever_i − ½ gap · n
/// (equal-axis ellipsoids reduce to the sphere formulas exactly).
/// `factor` is the contact conduction's stiffness correction of the contact radius (1 if none), so
/// the two paths meet at the same radius.
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn gas_gap_link(
    c: &Contact,
    branch: DVec3,
    si: &Shape,
    sj: &Shape,
    qi: DQuat,
    qj: DQuat,
    k_i: f64,
    k_j: f64,
    k_f: impl Into<GapGas>,
    model: &GasGap,
    factor: f64,
) -> f64 {
    let k_f: GapGas = k_f.into();
    let r_mean = 0.5 * (si.equivalent_radius() + sj.equivalent_radius());
    if c.gap > model.cutoff(r_mean) {
        return 0.0;
    }
    let r_c = if c.touching() { contact_ellipse(c, factor) } else { (0.0, 0.0) };
    let rc = (r_c.0 * r_c.1).sqrt();
    let spheres = matches!((si, sj), (Shape::Sphere { .. }, Shape::Sphere { .. }));
    // Shell around the larger particle (by equivalent radius), thickness in its units.
    let larger_i = si.equivalent_radius() >= sj.equivalent_radius();
    let r_large = si.equivalent_radius().max(sj.equivalent_radius());
    if spheres {
        let pair = gas_gap_pair(c, branch, si, sj, rc);
        return match model.model {
            GasGapModel::VoronoiCone { porosity, cutoff_gap, tubes: Tubes::Cone | Tubes::Auto, .. } => {
                VoronoiCone { porosity, cutoff_gap }.conductance(&pair, k_i, k_j, k_f, model.bed_porosity)
            }
            GasGapModel::VoronoiCone { porosity, tubes: Tubes::Prism { spreading, .. }, .. } => {
                // The cut-off was applied above (`GasGap::cutoff`).
                let face = crate::heat::gas_gap::voronoi_face_radius(
                    0.5 * (pair.r1 + pair.r2),
                    porosity.unwrap_or(model.bed_porosity),
                );
                crate::heat::prism::voronoi_prism(&pair, k_i, k_j, k_f, face, spreading)
            }
            GasGapModel::FluidLens { shell_thickness, min_gap, .. } => {
                let l = FluidLens { shell_thickness, min_gap };
                crate::heat::gas_gap::fluid_lens_shell(&pair, k_f, l.shell(r_large), l.min_gap, larger_i)
            }
        };
    }
    let mut local = gas_gap_local(c, rc);
    // The surface forms are the ellipsoids'; a pair with another shape takes the equivalent spheres
    // of its local curvatures (`GasGapModel::resolved` says so for the bed), with radii of at most
    // `EQUIVALENT_SPHERE_CAP` equivalent radii.
    let quadrics = as_ellipsoid(si, DVec3::ZERO, qi).zip(as_ellipsoid(sj, branch, qj));
    if quadrics.is_none() {
        local = capped_local(local, si.equivalent_radius(), sj.equivalent_radius());
    }
    let point_i = c.lever_i - 0.5 * c.gap * c.normal;
    match model.model {
        GasGapModel::VoronoiCone { porosity, cutoff_gap, ellipsoids, .. } => {
            let eq = local.equivalent_spheres();
            if eq.gap() > cutoff_gap * 0.5 * (eq.r1 + eq.r2) {
                return 0.0;
            }
            let eps = porosity.unwrap_or(model.bed_porosity);
            match (ellipsoids, quadrics) {
                (EllipsoidGasGap::Surface, Some((ei, ej))) => {
                    voronoi_cone_ellipsoid(&ei, &ej, point_i, c.normal, &local, k_i, k_j, k_f, eps)
                }
                _ => crate::heat::gas_gap::voronoi_cone_local(&local, k_i, k_j, k_f, eps),
            }
        }
        GasGapModel::FluidLens { shell_thickness, min_gap, ellipsoids } => {
            let l = FluidLens { shell_thickness, min_gap };
            match (ellipsoids, quadrics) {
                (EllipsoidGasGap::Surface, Some((ei, ej))) => fluid_lens_ellipsoid(
                    &ei,
                    &ej,
                    point_i,
                    c.normal,
                    &local,
                    k_f,
                    l.shell(r_large),
                    l.min_gap,
                    larger_i,
                ),
                _ => crate::heat::gas_gap::fluid_lens_local(&local, k_f, l.shell(r_large), l.min_gap, larger_i),
            }
        }
    }
}

/// Gas-gap conduction system: one link per recorded pair within the model's cut-off.
pub fn gas_gap_conduction(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    contacts: Res<ContactList>,
    table: Res<ThermalTable>,
    params: Res<GasGap>,
    contact: Option<Res<ContactConduction>>,
    mut links: ResMut<HeatLinks>,
    mut tessellation: Local<TessellationCache>,
) {
    let Some(set) = links.bypass_change_detection().rebuild(GAS_GAP) else { return };
    let correction = contact.map(|c| c.stiffness_correction).unwrap_or_default();
    if let GasGapModel::VoronoiCone { faces: VoronoiFaces::Tessellation, .. } = params.model {
        let poses = poses.get();
        let tess = tessellation.get_or_build(&bodies, poses, &domain);
        let tubes = match params.model {
            GasGapModel::VoronoiCone { tubes, .. } => tubes,
            _ => Tubes::Cone,
        };
        for (i, j, g) in tessellation_links(&bodies, poses, &domain, &table, correction, tess, tubes) {
            set.push(i as usize, j as usize, g);
        }
        return;
    }
    // Each pair costs a quadrature (~0.5 µs for spheres, a few µs for ellipsoids): parallel over the contact-list chunks, then appended
    // in chunk order (deterministic).
    let b = &*bodies;
    let poses = poses.get();
    let lambda = match params.model {
        GasGapModel::VoronoiCone { porosity, tubes: Tubes::Prism { shared: true, .. }, .. } => {
            // The shared prism's factors over the same pairs and faces as the links below.
            let radius: Vec<f64> = b.shape.iter().map(|s| s.equivalent_radius()).collect();
            let sphere = |i: usize| matches!(b.shape[i], Shape::Sphere { .. });
            let eps = porosity.unwrap_or(params.bed_porosity);
            crate::heat::prism::prism_sharing(
                &radius,
                contacts.chunks.iter().flatten().filter_map(|c| {
                    let (i, j) = (c.i as usize, c.j as usize);
                    let r_mean = 0.5 * (radius[i] + radius[j]);
                    (sphere(i) && sphere(j) && c.gap <= params.cutoff(r_mean)).then(|| {
                        let d = c.branch(poses, &domain).length();
                        (i, j, d, crate::heat::gas_gap::voronoi_face_radius(r_mean, eps))
                    })
                }),
            )
        }
        _ => Vec::new(),
    };
    let per_chunk: Vec<Vec<(u32, u32, f64)>> = contacts
        .chunks
        .par_iter()
        .map(|chunk| {
            chunk
                .iter()
                .filter_map(|c| {
                    let (i, j) = (c.i as usize, c.j as usize);
                    let (mi, mj) = (b.material[i], b.material[j]);
                    let kf = table.gap_gas(b.temperature[i], b.temperature[j]);
                    let (e_sim, e_real) = table.e_star(b.material[i], b.material[j]);
                    let factor = correction.radius_factor(e_sim, e_real);
                    let (mut ki, mut kj) = (
                        table.solid_conductivity(mi, b.temperature[i]),
                        table.solid_conductivity(mj, b.temperature[j]),
                    );
                    if !lambda.is_empty() {
                        ki = crate::heat::prism::shared_conductivity(ki, kf.k, lambda[i]);
                        kj = crate::heat::prism::shared_conductivity(kj, kf.k, lambda[j]);
                    }
                    let g = gas_gap_link(
                        c,
                        c.branch(poses, &domain),
                        &b.shape[i],
                        &b.shape[j],
                        poses[i].orientation,
                        poses[j].orientation,
                        ki,
                        kj,
                        kf,
                        &params,
                        factor,
                    );
                    (g > 0.0).then_some((c.i, c.j, g))
                })
                .collect()
        })
        .collect();
    for (i, j, g) in per_chunk.into_iter().flatten() {
        set.push(i as usize, j as usize, g);
    }
}

/// The radical tessellation of the bed at the poses it was last built for.
#[derive(Default)]
pub struct TessellationCache {
    positions: Vec<DVec3>,
    faces: Faces,
}

impl TessellationCache {
    /// The faces for the bed at `poses`: rebuilt when a particle has moved (a frozen bed builds
    /// once for all the passes of the steady solve).
    fn get_or_build(&mut self, bodies: &Bodies, poses: &[crate::components::Pose], domain: &Domain) -> &Faces {
        let moved =
            self.positions.len() != poses.len() || self.positions.iter().zip(poses).any(|(a, p)| *a != p.position);
        if moved {
            self.positions = poses.iter().map(|p| p.position).collect();
            let radii: Vec<f64> = bodies.shape.iter().map(|s| s.equivalent_radius()).collect();
            self.faces = radical_faces(&self.positions, &radii, domain);
        }
        &self.faces
    }
}

/// Voronoi-cone links on the faces of the bed's radical tessellation (spheres): every pair with a
/// face, its cone on the face's equal-area circle, the contact radius (touching pairs) √(R*δ)
/// times the stiffness correction, as the contact path.
pub fn tessellation_links(
    bodies: &Bodies,
    poses: &[crate::components::Pose],
    domain: &Domain,
    table: &ThermalTable,
    correction: StiffnessCorrection,
    faces: &Faces,
    tubes: Tubes,
) -> Vec<(u32, u32, f64)> {
    let pairs = faces.pairs();
    let radius: Vec<f64> = bodies.shape.iter().map(|s| s.equivalent_radius()).collect();
    let distance = |i: usize, j: usize| domain.min_image(poses[j].position - poses[i].position).length();
    let lambda = match tubes {
        Tubes::Prism { shared: true, .. } => crate::heat::prism::prism_sharing(
            &radius,
            pairs.iter().map(|&((i, j), area)| {
                let (i, j) = (i as usize, j as usize);
                (i, j, distance(i, j), (area / std::f64::consts::PI).sqrt())
            }),
        ),
        _ => Vec::new(),
    };
    pairs
        .par_iter()
        .filter_map(|&((i, j), area)| {
            let (iu, ju) = (i as usize, j as usize);
            let (ri, rj) = (bodies.shape[iu].equivalent_radius(), bodies.shape[ju].equivalent_radius());
            let d = domain.min_image(poses[ju].position - poses[iu].position).length();
            let overlap = ri + rj - d;
            let (mi, mj) = (bodies.material[iu], bodies.material[ju]);
            let rc = if overlap > 0.0 {
                let (e_sim, e_real) = table.e_star(mi, mj);
                (ri * rj / (ri + rj) * overlap).sqrt() * correction.radius_factor(e_sim, e_real)
            } else {
                0.0
            };
            let (ti, tj) = (bodies.temperature[iu], bodies.temperature[ju]);
            let (pair, mut ki, mut kj) =
                (SpherePair::new(ri, rj, d, rc), table.solid_conductivity(mi, ti), table.solid_conductivity(mj, tj));
            if !lambda.is_empty() {
                let kf = table.gap_gas(ti, tj).k;
                ki = crate::heat::prism::shared_conductivity(ki, kf, lambda[iu]);
                kj = crate::heat::prism::shared_conductivity(kj, kf, lambda[ju]);
            }
            let face = (area / std::f64::consts::PI).sqrt();
            let g = match tubes {
                Tubes::Cone | Tubes::Auto => {
                    crate::heat::gas_gap::voronoi_cone_face(&pair, ki, kj, table.gap_gas(ti, tj), face)
                }
                Tubes::Prism { spreading, .. } => {
                    crate::heat::prism::voronoi_prism(&pair, ki, kj, table.gap_gas(ti, tj), face, spreading)
                }
            };
            (g > 0.0).then_some((i, j, g))
        })
        .collect()
}

/// Radiation system: pairs within the neighbourhood of either particle exchange
/// w_ij (T_j⁴ − T_i⁴), w_ij = σ ½(ε_i A_i/n_i + ε_j A_j/n_j), n_i the number of neighbours of i —
/// the local-environment model Q_i = σ ε_i A_i (T_local⁴ − T_i⁴) made pairwise, so energy is
/// conserved exactly.
pub fn radiation_exchange(
    bodies: Res<Bodies>,
    poses: Poses,
    domain: Res<Domain>,
    contacts: Res<ContactList>,
    table: Res<ThermalTable>,
    params: Res<Radiation>,
    mut links: ResMut<HeatLinks>,
) {
    let links = links.bypass_change_detection();
    if links.frozen && links.radiation.is_some() {
        return;
    }
    let n = bodies.len();
    let poses = poses.get();
    let within = |c: &Contact| -> bool {
        let (i, j) = (c.i as usize, c.j as usize);
        let d = bodies.shape[i].equivalent_radius() + bodies.shape[j].equivalent_radius();
        c.branch(poses, &domain).length_squared() <= (params.neighbourhood * d).powi(2)
    };
    let mut count = vec![0usize; n];
    for c in contacts.iter().filter(|c| within(c)) {
        count[c.i as usize] += 1;
        count[c.j as usize] += 1;
    }
    // Each body's area once (a quadrature for shapes without a closed form).
    let area: Vec<f64> = bodies.shape.iter().map(|s| s.surface_area()).collect();
    let mut set = LinkSet::new(RADIATION);
    for c in contacts.iter().filter(|c| within(c)) {
        let (i, j) = (c.i as usize, c.j as usize);
        let (mi, mj) = (bodies.material[i] as usize, bodies.material[j] as usize);
        let mut w = pair_weight(table.emissivity[mi], area[i], count[i], table.emissivity[mj], area[j], count[j]);
        if params.solid_resistance {
            // Series with the solids at the pair's current mean temperature (rebuilt with the
            // temperatures by the steady solve's outer iteration).
            // The exchange with one of n neighbours enters through about 1/n of the surface: a
            // patch of radius a = 2R/√n, whose spreading resistance into the particle is
            // 1/(4 k a) = √n/(8 k R).
            let r_solid = |k: f64, sh: &Shape, n: usize| (n as f64).sqrt() / (8.0 * k * sh.equivalent_radius());
            let tm = 0.5 * (bodies.temperature[i] + bodies.temperature[j]);
            let g_rad = 4.0 * w * tm.powi(3);
            w /= 1.0
                + g_rad
                    * (r_solid(table.conductivity[mi].at(bodies.temperature[i]), &bodies.shape[i], count[i])
                        + r_solid(table.conductivity[mj].at(bodies.temperature[j]), &bodies.shape[j], count[j]));
        }
        debug_assert!(w.is_finite() && STEFAN_BOLTZMANN > 0.0);
        if w > 0.0 {
            set.push(i, j, w);
        }
    }
    links.radiation = Some(set);
}

/// Net heat flow into every particle from all links and sources at the current temperatures.
pub fn heat_rates(bodies: Res<Bodies>, links: Res<HeatLinks>, mut rates: ResMut<HeatRates>) {
    let rates = rates.bypass_change_detection();
    let t = &bodies.temperature;
    rates.rate.clear();
    rates.rate.resize(bodies.len(), 0.0);
    let r = &mut rates.rate;
    for s in &links.sets {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            let q = s.g[k] * (t[j] - t[i]);
            r[i] += q;
            r[j] -= q;
        }
    }
    if let Some(s) = &links.radiation {
        for k in 0..s.len() {
            let (i, j) = (s.i[k] as usize, s.j[k] as usize);
            let q = s.g[k] * (t[j].powi(4) - t[i].powi(4));
            r[i] += q;
            r[j] -= q;
        }
    }
    for src in &links.sources {
        for (ri, q) in r.iter_mut().zip(src.q.iter()) {
            *ri += q;
        }
    }
}

/// Explicit (forward Euler) temperature step: T_i += Δt_th Q_i / (m_i c_p,i), except for particles
/// whose temperature is held fixed.
pub fn integrate_temperature(
    clock: Res<ThermalClock>,
    bodies: Res<Bodies>,
    table: Res<ThermalTable>,
    rates: Res<HeatRates>,
    fixed: Res<FixedTemperatures>,
    mut q: Query<(&ParticleIndex, &MaterialId, &mut Temperature)>,
) {
    let dt = clock.dt;
    for (idx, mat, mut t) in q.iter_mut() {
        let i = idx.0 as usize;
        if let Some(Some(v)) = fixed.value.get(i) {
            t.bypass_change_detection().0 = *v;
            continue;
        }
        let c = bodies.mass[i] * table.heat_capacity[mat.0 as usize];
        t.bypass_change_detection().0 += dt * rates.rate.get(i).copied().unwrap_or(0.0) / c;
    }
}

/// Stability bound of the explicit thermal step [s]: min_i C_i / Σ_j G_ij over free particles, with
/// radiation linearised as 4 w T_max³ (PHYSICS.md §3).
pub fn thermal_step_bound(bodies: &Bodies, table: &ThermalTable, links: &HeatLinks, fixed: &FixedTemperatures) -> f64 {
    let n = bodies.len();
    let mut sum = vec![0.0; n];
    for s in &links.sets {
        for k in 0..s.len() {
            sum[s.i[k] as usize] += s.g[k];
            sum[s.j[k] as usize] += s.g[k];
        }
    }
    if let Some(s) = &links.radiation {
        let tmax = bodies.temperature.iter().copied().fold(0.0, f64::max);
        for k in 0..s.len() {
            let g = 4.0 * s.g[k] * tmax.powi(3);
            sum[s.i[k] as usize] += g;
            sum[s.j[k] as usize] += g;
        }
    }
    let mut bound = f64::INFINITY;
    for i in 0..n {
        if matches!(fixed.value.get(i), Some(Some(_))) || sum[i] <= 0.0 {
            continue;
        }
        let c = bodies.mass[i] * table.heat_capacity[bodies.material[i] as usize];
        bound = bound.min(c / sum[i]);
    }
    bound
}
