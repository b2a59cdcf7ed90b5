//! Scenario files (RON): the schema, loading with file:line:column errors, and validation with field
//! paths. Units are SI throughout: m, kg, s, K, Pa, J.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use thermobed_systems::material::{Damping, VanDerWaals};

/// A scenario: the bed, its materials, and the phases to run in order.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, used for the default output folder `out/<name>/`.
    pub name: String,
    /// Seed of every random choice (insertion positions, orientations).
    #[serde(default)]
    pub seed: u64,
    pub domain: DomainSpec,
    /// Gravity [m/s²].
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    pub materials: Vec<MaterialSpec>,
    /// Material of the walls; default: the first material.
    #[serde(default)]
    pub wall_material: Option<String>,
    pub contact: ContactSpec,
    #[serde(default)]
    pub time_step: TimeStepSpec,
    #[serde(default)]
    pub neighbor: NeighborSpec,
    /// The particle sets the `Pack` phase inserts.
    #[serde(default)]
    pub particles: Vec<ParticleSet>,
    pub phases: Vec<Phase>,
    /// Heat transfer: the gas and the enabled paths. Needed by a `Thermal` phase. Default none.
    #[serde(default)]
    pub heat: Option<HeatSpec>,
    /// Multiply every length of the scenario (box, particle sizes, regions, recorded gap) by this
    /// factor [-]: a geometrically similar scenario, e.g. to sweep the particle size at a fixed bed
    /// shape. Default 1.
    #[serde(default = "one")]
    pub length_scale: f64,
    /// Parameter sweep: every combination of the listed values is run as its own case.
    #[serde(default)]
    pub sweep: Option<SweepSpec>,
    #[serde(default)]
    pub output: OutputSpec,
    /// Data this bed is compared with by `thermobed validate` (measurements or a correlation);
    /// `run` ignores it.
    #[serde(default)]
    pub reference: Option<ReferenceSpec>,
}

/// Reference data for a scenario: each row a condition of the same bed and the value to compare
/// the bed's ETC with (`thermobed validate`, `scenarios/validation/`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// Where the data come from (authors, journal, table).
    pub source: String,
    pub rows: Vec<ReferenceRow>,
}

/// What kind of value a reference row holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReferenceKind {
    /// A measured value, as published.
    Measurement,
    /// A correlation fitted by its authors to their own measurements, evaluated at the row.
    FittedToMeasurements,
    /// A model's value (not a measurement): shown, but not counted in the validation score.
    Model,
}

/// The reference value of a row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Measured {
    /// Effective conductivity k_e [W/(m K)].
    Conductivity(f64),
    /// k_e/k_f, the effective conductivity over the gas's (as the source gives it).
    RatioToGas(f64),
    /// The Zehner–Bauer–Schlünder correlation (radiation, Knudsen term, φ = 0.0077) at the row's
    /// conditions, as `thermobed validate` evaluates it (a model reference, kind `Model`).
    Zbs,
}

/// One reference point: the conditions of the thermal phase on the scenario's bed (fields left out
/// are the scenario's) and the reference value.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceRow {
    pub label: String,
    pub kind: ReferenceKind,
    pub measured: Measured,
    /// Mean bed temperature [K] (the thermal phase holds T ± 5 K).
    pub temperature: f64,
    /// Porosity of the measured bed [-] (for the table and the ZBS correlation).
    pub porosity: f64,
    /// Gas, by library name. Default: the scenario's `heat.gas`.
    #[serde(default)]
    pub gas: Option<String>,
    /// Gas pressure [Pa]. Default: the scenario's.
    #[serde(default)]
    pub gas_pressure: Option<f64>,
    /// Solid conductivity [W/(m K)] (constant). Default: the scenario's material.
    #[serde(default)]
    pub conductivity: Option<f64>,
    /// What the source leaves unknown or the model lacks for this row.
    #[serde(default)]
    pub note: String,
}

/// Heat transfer settings (PHYSICS.md §3).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeatSpec {
    /// Interstitial gas, by library name: "air", "nitrogen" or "helium". Default "air".
    #[serde(default = "default_gas")]
    pub gas: String,
    /// Override of the gas conductivity law [W/(m K)]: `Constant(0.026)`,
    /// `PowerLaw(k0: 0.0261, t0: 300, exponent: 0.8)` or `Table([(300, 0.0263), (600, 0.0469)])`.
    #[serde(default)]
    pub gas_conductivity: Option<thermobed_systems::heat::library::GasConductivity>,
    /// Gas pressure p [Pa] (default 101325). With the mean free path Λ(p, T) it sets the
    /// temperature jump at the particles' surfaces, which both gas-gap models add to every gap
    /// (k_f h/(h + 2g) per unit area; PHYSICS.md §3): beds in rarefied gas or vacuum.
    #[serde(default = "default_gas_pressure")]
    pub gas_pressure: f64,
    /// Thermal accommodation coefficient α of the gas on the particles, in (0, 1]. Default: the
    /// library gas's (air and nitrogen 0.9, helium 0.4).
    #[serde(default)]
    pub accommodation: Option<f64>,
    /// Molecular data of the gas for the temperature jump, `Some((kinetic_diameter: 3.7e-10,
    /// heat_capacity_ratio: 1.4, prandtl: 0.71, accommodation: 0.9))`. Default: the library gas's;
    /// a gas outside the library without it is taken as a continuum (no jump).
    #[serde(default)]
    pub gas_molecule: Option<thermobed_systems::heat::library::GasMolecule>,
    /// Contact conduction (Batchelor–O'Brien): `Some((stiffness_correction: Static))` (the default:
    /// the contact radius of a softened E is scaled back to the real E as (E/E_real)^(1/3);
    /// `Impact` uses the exponent 1/5, `None` keeps the softened radius and is warned about), or
    /// `None` to turn the path off.
    #[serde(default = "default_contact_conduction")]
    pub contact_conduction: Option<thermobed_systems::thermal::ContactConduction>,
    /// Gas-gap conduction: `Some(VoronoiCone())` (the default; fields `faces: Auto` — the
    /// radical tessellation of the bed for spheres, the mean-face formula for ellipsoids —,
    /// `porosity: Some(0.4)` to fix the mean face's porosity, `cutoff_gap: 1.0` in mean radii for
    /// mean faces, `tubes: Cone` or `Prism()` for beds of spheres) or `Some(FluidLens())` (fields `shell_thickness: 0.4` in radii, `min_gap:
    /// 27.5e-9` [m]), or `None`. Both include the temperature jump of `gas_pressure`.
    #[serde(default = "default_gas_gap")]
    pub gas_gap: Option<thermobed_systems::thermal::GasGapModel>,
    /// Radiation: `Some((neighbourhood: 1.5))` (in equivalent diameters), or `None` (the default).
    #[serde(default)]
    pub radiation: Option<thermobed_systems::thermal::Radiation>,
    /// Further registered heat models by name, each with its own RON parameters, e.g.
    /// `{ "volumetric_heating": (power_density: 2e5) }` (see the README, Plug-in heat models).
    #[serde(default)]
    pub models: std::collections::BTreeMap<String, Box<ron::value::RawValue>>,
}

fn default_gas_pressure() -> f64 {
    101325.0
}

fn default_gas() -> String {
    "air".to_string()
}

fn default_contact_conduction() -> Option<thermobed_systems::thermal::ContactConduction> {
    Some(Default::default())
}

fn default_gas_gap() -> Option<thermobed_systems::thermal::GasGapModel> {
    Some(Default::default())
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}

/// The box [0, Lx] × [0, Ly] × [0, Lz].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Box size (Lx, Ly, Lz) [m].
    pub size: [f64; 3],
    /// Periodic along (x, y); a non-periodic axis is closed by two walls. Default (true, true).
    #[serde(default = "default_periodic")]
    pub periodic: (bool, bool),
    /// A top wall at z = Lz (the floor at z = 0 is always there). Default false.
    #[serde(default)]
    pub lid: bool,
}

fn default_periodic() -> (bool, bool) {
    (true, true)
}

/// A material.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub name: String,
    /// Density [kg/m³].
    pub density: f64,
    /// Young's modulus E [Pa] used in the contact law.
    pub youngs_modulus: f64,
    /// Poisson's ratio ν [-], in [0, 0.5).
    pub poisson_ratio: f64,
    /// Thermal conductivity k_s [W/(m K)], constant in T. Default: the law k_s(T) of the library
    /// solid named by `library` (or by `name`, if it is one: glass, alumina, steel, aluminium).
    #[serde(default)]
    pub conductivity: Option<f64>,
    /// Thermal conductivity against temperature [W/(m K)], instead of `conductivity`:
    /// `Constant(1.2)`, `PowerLaw(k0: 36.0, t0: 300, exponent: -1.0)` or
    /// `Table([(300, 36.0), (600, 15.8), (1000, 7.85)])` (T [K] increasing; linear between the
    /// rows, held beyond the ends). Every path takes each particle's k_s at its own temperature.
    #[serde(default)]
    pub conductivity_law: Option<thermobed_systems::heat::library::Conductivity>,
    /// Specific heat capacity c_p [J/(kg K)]. Default: from the library.
    #[serde(default)]
    pub heat_capacity: Option<f64>,
    /// Emissivity [-] (radiation). Default: from the library.
    #[serde(default)]
    pub emissivity: Option<f64>,
    /// The real Young's modulus [Pa] when `youngs_modulus` is softened: the heat paths correct the
    /// contact radius to it (`heat.contact_conduction.stiffness_correction`, `Static` by default).
    /// Default: the library solid's value (glass 70 GPa, alumina 370 GPa, steel 193 GPa,
    /// aluminium 70 GPa); for a material outside the library, `youngs_modulus` (no correction).
    #[serde(default)]
    pub real_youngs_modulus: Option<f64>,
    /// Library solid to take the thermal properties from. Default: `name`.
    #[serde(default)]
    pub library: Option<String>,
}

impl MaterialSpec {
    /// The library solid this material refers to, if any.
    pub fn library_solid(&self) -> Option<thermobed_systems::heat::library::Solid> {
        thermobed_systems::heat::library::solid(self.library.as_deref().unwrap_or(&self.name))
    }

    /// The material's real Young's modulus [Pa] and where it comes from: `real_youngs_modulus`,
    /// else the library solid's value; None if neither is known.
    pub fn real_modulus(&self) -> Option<(f64, String)> {
        if let Some(e) = self.real_youngs_modulus {
            return Some((e, "real_youngs_modulus".to_string()));
        }
        self.library_solid().map(|l| (l.youngs_modulus, format!("library solid \"{}\"", l.name)))
    }
}

/// Warnings about physics a scenario leaves to defaults that may not be what it means (printed by
/// `check` and `run`; the run goes on): the contact path of a softened bed without the stiffness
/// correction, or a softened material whose real modulus is unknown.
pub fn physics_warnings(s: &Scenario) -> Vec<String> {
    use thermobed_systems::heat::conduction::StiffnessCorrection;
    let mut out = Vec::new();
    let Some(h) = &s.heat else { return out };
    let Some(cc) = &h.contact_conduction else { return out };
    for (k, m) in s.materials.iter().enumerate() {
        match m.real_modulus() {
            Some((e_real, from))
                if m.youngs_modulus < e_real && cc.stiffness_correction == StiffnessCorrection::None =>
            {
                out.push(format!(
                    "materials[{k}] \"{}\": heat.contact_conduction.stiffness_correction is None, so the contact path follows the softened stiffness (E = {:.3e} Pa, real {:.3e} Pa from {from}): contact radii about {:.2}x too wide; the default `Static` corrects them",
                    m.name,
                    m.youngs_modulus,
                    e_real,
                    (e_real / m.youngs_modulus).powf(1.0 / 3.0)
                ));
            }
            None if m.youngs_modulus < 1e9 && cc.stiffness_correction != StiffnessCorrection::None => {
                out.push(format!(
                    "materials[{k}] \"{}\": E = {:.3e} Pa looks softened, but its real Young's modulus is unknown (not a library solid, no `real_youngs_modulus`): the contact path follows the simulated E",
                    m.name, m.youngs_modulus
                ));
            }
            _ => {}
        }
    }
    out
}

/// The contact law, shared by all particle–particle and particle–wall contacts.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// `Restitution(e)` with e in (0, 1] (c_n is solved so a Hertz collision gives exactly e), or
    /// `Coefficient(c_n)`: the damping coefficient of PHYSICS.md §1 directly.
    pub damping: Damping,
    /// c_t / c_n. Default 1.
    #[serde(default = "one")]
    pub tangential_damping_ratio: f64,
    /// Sliding friction coefficient μ_s [-].
    pub friction: f64,
    /// Rolling friction coefficient μ_r [-] (torque μ_r R* |f_n|). Default 0.
    #[serde(default)]
    pub rolling_friction: f64,
    /// Van der Waals attraction for fine particles: `Some((hamaker: 1e-19, cutoff: 1e-7))`. Default None.
    #[serde(default)]
    pub van_der_waals: Option<VanDerWaals>,
    /// Cap of the curvature-based effective radius of ellipsoid contacts, as a multiple of the
    /// pair's equivalent-sphere value R_eq,i R_eq,j/(R_eq,i + R_eq,j) (nearly flat faces otherwise
    /// give unbounded radii). Default 10. Spheres never reach it.
    #[serde(default = "default_r_eff_cap")]
    pub r_eff_cap: f64,
    /// Accuracy of the common normal of ellipsoid contacts [rad] (the Newton solve stops where its
    /// next step would turn the normal by at most this much; 0: only at the round-off criterion).
    /// Default 1e-6, at most 1e-4: the gap error (R_i + R_j) ε² is then 6e-11 m on the α = 2 bench
    /// bed, below 1e-4 of its overlaps, and a looser ε gains no speed there.
    #[serde(default = "default_normal_tolerance")]
    pub normal_tolerance: f64,
}

fn default_normal_tolerance() -> f64 {
    thermobed_systems::narrowphase::DEFAULT_NORMAL_TOLERANCE
}

fn default_r_eff_cap() -> f64 {
    10.0
}

fn one() -> f64 {
    1.0
}

/// The mechanical time step.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum TimeStepSpec {
    /// A fraction of the Rayleigh time of the smallest particle (default 0.2), and never more than
    /// half the stability bound.
    Auto {
        #[serde(default = "default_fraction")]
        fraction: f64,
    },
    /// A given step [s]; an error if above the stability bound.
    Fixed(f64),
}

fn default_fraction() -> f64 {
    0.2
}

impl Default for TimeStepSpec {
    fn default() -> Self {
        TimeStepSpec::Auto { fraction: default_fraction() }
    }
}

/// Neighbour list settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeighborSpec {
    /// Verlet skin as a fraction of the smallest particle diameter: the largest the list uses
    /// (while the bed moves fast, e.g. pouring). Default 0.25.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Smallest skin, same units: the list adapts its skin to the motion (aiming at a rebuild
    /// every ~100 steps), so a settled bed tests fewer candidate pairs. Equal to `skin`: a fixed
    /// skin. Default 0.02 (or `skin` if that is smaller).
    #[serde(default = "default_min_skin")]
    pub min_skin: f64,
    /// Near (non-touching) pairs out to this surface gap [m] are recorded in the contact list for
    /// paths that act across gaps. Default 0 (touching pairs only, plus the van der Waals range).
    #[serde(default)]
    pub record_gap: f64,
}

fn default_skin() -> f64 {
    0.25
}

fn default_min_skin() -> f64 {
    0.02
}

impl Default for NeighborSpec {
    fn default() -> Self {
        NeighborSpec { skin: default_skin(), min_skin: default_min_skin(), record_gap: 0.0 }
    }
}

/// Particle shape as given in a scenario.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// A sphere of radius [m].
    Sphere { radius: f64 },
    /// An ellipsoid with semi-axes (a, b, c) [m] along its body x, y, z axes.
    Ellipsoid { semi_axes: [f64; 3] },
    /// A spheroid given by its equivalent-volume diameter [m] and aspect ratio α = a/b (b = c;
    /// α > 1 prolate, α < 1 oblate, α = 1 a sphere): a = α b, b = (d/2) α^(−1/3). The symmetry axis
    /// is the body x axis.
    Spheroid { diameter: f64, aspect_ratio: f64 },
}

impl ShapeSpec {
    /// Semi-axes (a, b, c) [m].
    pub fn semi_axes(&self) -> [f64; 3] {
        match *self {
            ShapeSpec::Sphere { radius } => [radius; 3],
            ShapeSpec::Ellipsoid { semi_axes } => semi_axes,
            ShapeSpec::Spheroid { diameter, aspect_ratio } => {
                let b = 0.5 * diameter * aspect_ratio.powf(-1.0 / 3.0);
                [aspect_ratio * b, b, b]
            }
        }
    }

    /// The engine's shape (an ellipsoid even when its axes are equal, so the sphere limit of the
    /// ellipsoid path can be tested; `Sphere` is the sphere path).
    pub fn shape(&self) -> thermobed_systems::shape::Shape {
        use thermobed_systems::shape::Shape;
        match *self {
            ShapeSpec::Sphere { radius } => Shape::Sphere { radius },
            _ => Shape::Ellipsoid { semi_axes: thermobed_systems::glam::DVec3::from_array(self.semi_axes()) },
        }
    }

    /// Radius of the bounding sphere [m].
    pub fn bounding_radius(&self) -> f64 {
        self.semi_axes().into_iter().fold(0.0, f64::max)
    }

    /// Volume [m³].
    pub fn volume(&self) -> f64 {
        let [a, b, c] = self.semi_axes();
        4.0 / 3.0 * std::f64::consts::PI * a * b * c
    }

    /// Diameter of the sphere of equal volume [m].
    pub fn equivalent_diameter(&self) -> f64 {
        let [a, b, c] = self.semi_axes();
        2.0 * (a * b * c).cbrt()
    }
}

/// Orientation of the particles of a set when they are inserted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub enum OrientationSpec {
    /// Uniformly random rotations (from the scenario's seed).
    #[default]
    Random,
    /// Every particle with this unit quaternion (w, x, y, z) from body to world frame; e.g.
    /// (1, 0, 0, 0) leaves the body axes along the world axes.
    Quaternion([f64; 4]),
}

/// A set of identical particles for the `Pack` phase.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSet {
    pub material: String,
    pub shape: ShapeSpec,
    /// Number of particles (or 0 with `target_height`).
    #[serde(default)]
    pub count: usize,
    /// Instead of a count: the settled bed height this set should fill [m] (the count is
    /// 0.6 × box area × height / mean particle volume, a random-packing estimate). Default None.
    #[serde(default)]
    pub target_height: Option<f64>,
    /// Initial temperature [K]. Default 300.
    #[serde(default = "default_temperature")]
    pub temperature: f64,
    /// Orientation at insertion (non-spherical shapes). Default `Random`.
    #[serde(default)]
    pub orientation: OrientationSpec,
    /// Size distribution: each particle's shape is `shape` scaled by a factor drawn from it.
    /// Default `Mono` (all equal).
    #[serde(default)]
    pub size: SizeDistribution,
}

/// Distribution of the size factor that scales a set's shape (all lengths) per particle.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum SizeDistribution {
    /// Every particle exactly `shape`.
    #[default]
    Mono,
    /// Given factors with weights (number fractions, normalised): `Discrete([(0.5, 1.0), (1.0, 2.0)])`.
    Discrete(Vec<(f64, f64)>),
    /// Normal factor of mean 1 and relative standard deviation `std`, truncated at ±3 std.
    Normal { std: f64 },
    /// Log-normal factor of median 1 and log standard deviation `sigma`, truncated at ±3 sigma.
    LogNormal { sigma: f64 },
}

impl SizeDistribution {
    /// Largest factor it can draw.
    pub fn max_factor(&self) -> f64 {
        match self {
            SizeDistribution::Mono => 1.0,
            SizeDistribution::Discrete(v) => v.iter().filter(|x| x.1 > 0.0).map(|x| x.0).fold(0.0, f64::max),
            SizeDistribution::Normal { std } => 1.0 + 3.0 * std,
            SizeDistribution::LogNormal { sigma } => (3.0 * sigma).exp(),
        }
    }
    /// Smallest factor it can draw.
    pub fn min_factor(&self) -> f64 {
        match self {
            SizeDistribution::Mono => 1.0,
            SizeDistribution::Discrete(v) => v.iter().filter(|x| x.1 > 0.0).map(|x| x.0).fold(f64::INFINITY, f64::min),
            SizeDistribution::Normal { std } => 1.0 - 3.0 * std,
            SizeDistribution::LogNormal { sigma } => (-3.0 * sigma).exp(),
        }
    }
    /// Mean of the cubed factor (volume), for the fill checks.
    pub fn mean_volume_factor(&self) -> f64 {
        match self {
            SizeDistribution::Mono => 1.0,
            SizeDistribution::Discrete(v) => {
                let w: f64 = v.iter().map(|x| x.1.max(0.0)).sum();
                v.iter().map(|x| x.1.max(0.0) * x.0.powi(3)).sum::<f64>() / w.max(1e-300)
            }
            SizeDistribution::Normal { std } => 1.0 + 3.0 * std * std,
            SizeDistribution::LogNormal { sigma } => (4.5 * sigma * sigma).exp(),
        }
    }
    /// Draw a factor from uniform random numbers `u1`, `u2` in [0, 1).
    pub fn draw(&self, u1: f64, u2: f64) -> f64 {
        // Box–Muller, truncated by rejection-free clamping of the normal deviate to ±3.
        let z = || ((-2.0 * (1.0 - u1).ln()).sqrt() * (std::f64::consts::TAU * u2).cos()).clamp(-3.0, 3.0);
        match self {
            SizeDistribution::Mono => 1.0,
            SizeDistribution::Discrete(v) => {
                let w: f64 = v.iter().map(|x| x.1.max(0.0)).sum();
                let mut acc = 0.0;
                for x in v {
                    acc += x.1.max(0.0) / w;
                    if u1 < acc {
                        return x.0;
                    }
                }
                v.last().map(|x| x.0).unwrap_or(1.0)
            }
            SizeDistribution::Normal { std } => 1.0 + std * z(),
            SizeDistribution::LogNormal { sigma } => (sigma * z()).exp(),
        }
    }
}

fn default_temperature() -> f64 {
    300.0
}

/// An axis-aligned box [m].
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

/// When a pour has settled.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settle {
    /// Stop when the mean kinetic energy per particle is below this fraction of m̄ |g| d̄ (the work to
    /// lift a mean particle by one mean diameter; |g| = 9.81 m/s² if gravity is zero). Default 1e-6.
    #[serde(default = "default_ke_ratio")]
    pub kinetic_energy_ratio: f64,
    /// Never stop before this many steps. Default 1000.
    #[serde(default = "default_min_steps")]
    pub min_steps: u64,
    /// Stop after this many steps even if not settled (reported as `settled: false`).
    pub max_steps: u64,
    /// Check every this many steps. Default 100.
    #[serde(default = "default_check_every")]
    pub check_every: u64,
}

fn default_ke_ratio() -> f64 {
    1e-6
}
fn default_min_steps() -> u64 {
    1000
}
fn default_check_every() -> u64 {
    100
}

/// The phases of a scenario, run in order.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum Phase {
    /// Insert the particle sets at random without overlap in `region` (default: the whole box),
    /// then pour under gravity and settle.
    Pack {
        #[serde(default)]
        region: Option<Region>,
        /// Initial velocity of every inserted particle [m/s]. Default 0.
        #[serde(default)]
        velocity: [f64; 3],
        settle: Settle,
    },
    /// Read a sphere packing from a table `id x y z radius` (whitespace or CSV; lines without five
    /// numbers are skipped, so LIGGGHTS dumps work as they are). Relative paths are relative to the
    /// scenario file.
    Import {
        file: PathBuf,
        material: String,
        #[serde(default = "default_temperature")]
        temperature: f64,
    },
    /// Run the current bed for a number of steps (e.g. after an import).
    Run { steps: u64 },
    /// Write the packing into the output folder: `id x y z radius` for spheres, else
    /// `id x y z a b c qw qx qy qz`.
    Export { file: PathBuf },
    /// Stop the bed: every velocity set to zero (the following phases start from rest). A `Thermal`
    /// phase freezes the bed by itself (no mechanics systems are scheduled); `Freeze` is for a
    /// `Run` or `Coupled` phase that should start at rest.
    Freeze,
    /// Mechanics and heat transfer together, for beds that move: `steps` mechanical steps with the
    /// enabled heat paths rebuilt from the moving contacts every step and the temperatures advanced
    /// with the mechanical step (which must be below the thermal stability bound). No layers are
    /// held. Needs `heat`.
    Coupled { steps: u64 },
    /// Heat transfer through the frozen bed: the bottom layer held at `hot`, the top layer at `cold`
    /// [K] (each `layers` equivalent diameters thick, measured from the lowest particle bottom and
    /// the highest particle top), lateral boundaries periodic; measures the effective thermal
    /// conductivity and each path's share. Needs `heat`.
    Thermal {
        #[serde(default = "default_hot")]
        hot: f64,
        #[serde(default = "default_cold")]
        cold: f64,
        #[serde(default = "default_layers")]
        layers: f64,
        /// Mean bed temperature [K]: when given, hot = T + ΔT/2 and cold = T − ΔT/2 with
        /// ΔT = `hot` − `cold` (so `Thermal(temperature: Some(700.0))` holds 705 K and 695 K).
        #[serde(default)]
        temperature: Option<f64>,
        /// `Steady` (solve the conductance network; the default) or
        /// `Transient(steps: 100000, fraction: 0.9, tolerance: 1e-4)` (explicit integration).
        #[serde(default)]
        method: ThermalMethod,
        /// A variant of the scenario's heat settings for this phase alone, e.g. to see what a model
        /// choice changes on the same bed: `heat: Some((gas: "air", gas_gap: Some(FluidLens())))`
        /// with `label: Some("lens")`. Its results go to `variants.<label>_*` in `results.json`
        /// (and `sweep.csv`); the scenario's own results stay those of its own settings.
        #[serde(default)]
        heat: Option<HeatSpec>,
        /// Name of the variant ([A-Za-z0-9_]); needed with `heat`.
        #[serde(default)]
        label: Option<String>,
    },
}

fn default_hot() -> f64 {
    310.0
}
fn default_cold() -> f64 {
    300.0
}
fn default_layers() -> f64 {
    2.0
}

/// How a `Thermal` phase reaches its state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ThermalMethod {
    /// Solve the steady state of the conductance network directly (PCG; Newton with radiation).
    #[default]
    Steady,
    /// Integrate in time with the explicit thermal step, from the free particles at `cold`.
    Transient {
        /// At most this many thermal steps.
        steps: u64,
        /// Fraction of the stability bound min C_i/ΣG_ij used as the step. Default 0.9.
        #[serde(default = "default_thermal_fraction")]
        fraction: f64,
        /// Stop when the mid-plane ETC changes by less than this (relative) over 1,000 steps; 0 runs
        /// all `steps`. Default 0.
        #[serde(default)]
        tolerance: f64,
    },
}

fn default_thermal_fraction() -> f64 {
    0.9
}

/// Output settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Bed statistics every this many steps. Default 100.
    #[serde(default = "default_check_every")]
    pub observe_every: u64,
    /// A frame of the particles in the recording (`bed.rrd`) every this many steps. Default 200.
    #[serde(default = "default_record_every")]
    pub record_every: u64,
}

fn default_record_every() -> u64 {
    200
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { observe_every: default_check_every(), record_every: default_record_every() }
    }
}

/// A scenario error: one paragraph, `file:line:column: field.path: what is wrong and what is
/// allowed` (the position or the path is left out when unknown).
#[derive(Debug)]
pub struct ScenarioError(pub String);

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ScenarioError {}

/// A loaded, validated scenario and the folder relative paths are resolved against.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    pub scenario: Scenario,
    pub path: PathBuf,
    pub base_dir: PathBuf,
}

impl LoadedScenario {
    /// Resolve a path given in the scenario.
    pub fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The scenario file's text, for positions in messages.
    fn text(&self) -> String {
        let t = std::fs::read_to_string(&self.path).unwrap_or_default();
        t.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(t)
    }

    /// An error about `field` (a path such as `phases[0].Import.file`), placed at the field's
    /// line:column in the scenario file when it is written there.
    pub fn error_at(&self, field: &str, msg: impl std::fmt::Display) -> ScenarioError {
        let text = self.text();
        ScenarioError(located(&self.path.display().to_string(), &text, field, &msg.to_string()))
    }

    /// Put a run-time error into the scenario's context: `file[:line:column]: message`. A message
    /// that starts with a field path (`time_step.Fixed: ...`) gets the position of that field.
    pub fn annotate(&self, msg: &str) -> ScenarioError {
        let file = self.path.display().to_string();
        if let Some((head, rest)) = msg.split_once(": ") {
            let is_path = !head.is_empty()
                && head.chars().all(|c| c.is_alphanumeric() || "_.[]".contains(c))
                && head.chars().next().is_some_and(|c| c.is_alphabetic());
            if is_path {
                let text = self.text();
                if let Some(p) = locate(&text, head) {
                    return ScenarioError(format!("{file}:{}:{}: {head}: {rest}", p.line, p.col));
                }
            }
        }
        ScenarioError(format!("{file}: {msg}"))
    }
}

/// Parse RON text; errors read `file:line:column: field.path: what is wrong; what is allowed`.
pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    ron::Options::default().from_str::<Scenario>(text).map_err(|e| ScenarioError(describe_ron_error(text, file, &e)))
}

/// Parse and validate scenario text (as `load` does, without the file): parse, apply
/// `length_scale` and `Thermal.temperature`, validate. `file` names the source in messages.
pub fn from_text(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    let mut scenario = parse(text, file)?;
    positive(scenario.length_scale, "length_scale")
        .map_err(|e| ScenarioError(located(file, text, &e.field, &e.msg)))?;
    apply_length_scale(&mut scenario);
    check_counts(&scenario).map_err(|e| ScenarioError(located(file, text, &e.field, &e.msg)))?;
    resolve_counts(&mut scenario);
    resolve_thermal_temperatures(&mut scenario);
    validate_fields(&scenario).map_err(|e| ScenarioError(located(file, text, &e.field, &e.msg)))?;
    Ok(scenario)
}

/// Read, parse and validate a scenario file.
pub fn load(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let file = path.display().to_string();
    let bytes =
        std::fs::read(path).map_err(|e| ScenarioError(format!("{file}: cannot read the scenario file: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let valid = std::str::from_utf8(&e.as_bytes()[..e.utf8_error().valid_up_to()]).unwrap_or("");
        let p = Text::new(valid).end_pos();
        ScenarioError(format!(
            "{file}:{}:{}: the file is not UTF-8 text (byte 0x{:02x} here); save it as UTF-8",
            p.line,
            p.col,
            e.as_bytes()[e.utf8_error().valid_up_to()]
        ))
    })?;
    // A byte-order mark (some Windows editors write one) is not part of the text.
    let text = match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    };
    let scenario = from_text(&text, &file)?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok(LoadedScenario { scenario, path: path.to_path_buf(), base_dir })
}

/// Scale every length by `length_scale` (then 1).
pub fn apply_length_scale(s: &mut Scenario) {
    let f = s.length_scale;
    if f == 1.0 {
        return;
    }
    s.length_scale = 1.0;
    for v in &mut s.domain.size {
        *v *= f;
    }
    s.neighbor.record_gap *= f;
    for p in &mut s.particles {
        if let Some(h) = &mut p.target_height {
            *h *= f;
        }
        match &mut p.shape {
            ShapeSpec::Sphere { radius } => *radius *= f,
            ShapeSpec::Ellipsoid { semi_axes } => semi_axes.iter_mut().for_each(|v| *v *= f),
            ShapeSpec::Spheroid { diameter, .. } => *diameter *= f,
        }
    }
    for ph in &mut s.phases {
        if let Phase::Pack { region: Some(r), .. } = ph {
            r.min.iter_mut().chain(r.max.iter_mut()).for_each(|v| *v *= f);
        }
    }
}

/// A set gives `count` or `target_height`, not both.
fn check_counts(s: &Scenario) -> Checked {
    for (k, p) in s.particles.iter().enumerate() {
        if let Some(h) = p.target_height {
            check(
                p.count == 0,
                &format!("particles[{k}].target_height"),
                "give either `count` or `target_height`, not both",
            )?;
            positive(h, &format!("particles[{k}].target_height"))?;
        }
    }
    Ok(())
}

/// Sets given by `target_height` get their count (0.6 × box area × height / mean volume).
pub fn resolve_counts(s: &mut Scenario) {
    let area = s.domain.size[0] * s.domain.size[1];
    for p in &mut s.particles {
        if let Some(h) = p.target_height {
            if p.count == 0 && h.is_finite() && h > 0.0 {
                let v = p.shape.volume() * p.size.mean_volume_factor();
                p.count = (0.6 * area * h / v).round().max(1.0) as usize;
            }
        }
    }
}

/// `Thermal(temperature: Some(T))`: hot and cold centred on T.
pub fn resolve_thermal_temperatures(s: &mut Scenario) {
    for ph in &mut s.phases {
        if let Phase::Thermal { hot, cold, temperature: Some(t), .. } = ph {
            let d = *hot - *cold;
            *hot = *t + 0.5 * d;
            *cold = *t - 0.5 * d;
        }
    }
}

/// Check what a run needs from outside the scenario file, before anything runs: every `Import`
/// file can be opened.
pub fn preflight(ls: &LoadedScenario) -> Result<(), ScenarioError> {
    for (k, ph) in ls.scenario.phases.iter().enumerate() {
        if let Phase::Import { file, .. } = ph {
            let path = ls.resolve(file);
            let problem = match std::fs::metadata(&path) {
                Ok(m) if m.is_dir() => Some("it is a folder".to_string()),
                Ok(_) => std::fs::File::open(&path).err().map(|e| e.to_string()),
                Err(e) => Some(e.to_string()),
            };
            if let Some(p) = problem {
                return Err(ls.error_at(
                    &format!("phases[{k}].Import.file"),
                    format_args!(
                        "cannot read the packing file {}: {p}{}",
                        path.display(),
                        if file.is_relative() {
                            "; a relative path is relative to the scenario file's folder"
                        } else {
                            ""
                        }
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// `file:line:column: field: msg`, the position of `field` (or of its nearest enclosing field that
/// is written in the file) found in `text`.
fn located(file: &str, text: &str, field: &str, msg: &str) -> String {
    match locate(text, field) {
        Some(p) => format!("{file}:{}:{}: {field}: {msg}", p.line, p.col),
        None => format!("{file}: {field}: {msg}"),
    }
}

// ---------------------------------------------------------------------------------------------
// Validation.

/// A failed check: the field path and what is wrong.
struct Invalid {
    field: String,
    msg: String,
}

type Checked = Result<(), Invalid>;

fn check(ok: bool, field: &str, msg: impl std::fmt::Display) -> Checked {
    if ok {
        Ok(())
    } else {
        Err(Invalid { field: field.to_string(), msg: msg.to_string() })
    }
}

fn positive(v: f64, field: &str) -> Checked {
    check(v.is_finite() && v > 0.0, field, format_args!("must be a positive number, got {v}"))
}

fn non_negative(v: f64, field: &str) -> Checked {
    check(v.is_finite() && v >= 0.0, field, format_args!("must be zero or positive, got {v}"))
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Densest packing of equal spheres, π/√18: no region holds spheres of a larger total volume.
/// Largest ratio of the longest to the shortest semi-axis accepted.
pub const MAX_ASPECT: f64 = 10.0;

const DENSEST_PACKING: f64 = 0.740_48;

/// Check values that the RON types cannot: ranges, names, consistency. Errors read
/// `field.path: what is wrong`.
pub fn validate(s: &Scenario) -> Result<(), String> {
    validate_fields(s).map_err(|e| format!("{}: {}", e.field, e.msg))
}

fn validate_fields(s: &Scenario) -> Checked {
    check(!s.name.trim().is_empty(), "name", "must not be empty (it names the output folder)")?;
    check(
        !s.name.contains(['/', '\\']) && s.name != "." && s.name != "..",
        "name",
        format_args!(
            "{:?} cannot name the output folder: it must not contain path separators or be `.` or `..`",
            s.name
        ),
    )?;
    for (k, v) in s.domain.size.iter().enumerate() {
        positive(*v, &format!("domain.size[{k}]"))?;
    }
    for (k, g) in s.gravity.iter().enumerate() {
        check(g.is_finite(), &format!("gravity[{k}]"), format_args!("must be a finite number, got {g}"))?;
    }
    check(!s.materials.is_empty(), "materials", "at least one material is needed")?;
    for (k, m) in s.materials.iter().enumerate() {
        let f = format!("materials[{k}]");
        check(!m.name.is_empty(), &format!("{f}.name"), "must not be empty")?;
        check(
            !s.materials[..k].iter().any(|o| o.name == m.name),
            &format!("{f}.name"),
            format_args!("material {:?} is defined twice; material names must be unique", m.name),
        )?;
        positive(m.density, &format!("{f}.density"))?;
        positive(m.youngs_modulus, &format!("{f}.youngs_modulus"))?;
        check(
            m.poisson_ratio.is_finite() && (0.0..0.5).contains(&m.poisson_ratio),
            &format!("{f}.poisson_ratio"),
            format_args!("must be in [0, 0.5), got {}", m.poisson_ratio),
        )?;
    }
    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    let known = |name: &str, field: &str| -> Checked {
        let defined = names.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ");
        check(
            names.contains(&name),
            field,
            format_args!(
                "unknown material {name:?}; the materials defined in `materials` are {defined}{}",
                did_you_mean(name, &names)
            ),
        )
    };
    if let Some(w) = &s.wall_material {
        known(w, "wall_material")?;
    }
    match s.contact.damping {
        Damping::Restitution(e) => check(
            e.is_finite() && e > 0.0 && e <= 1.0,
            "contact.damping.Restitution",
            format_args!(
                "the coefficient of restitution must be in (0, 1] (1 is a perfectly elastic contact), got {e}"
            ),
        )?,
        Damping::Coefficient(c) => non_negative(c, "contact.damping.Coefficient")?,
    }
    non_negative(s.contact.tangential_damping_ratio, "contact.tangential_damping_ratio")?;
    non_negative(s.contact.friction, "contact.friction")?;
    non_negative(s.contact.rolling_friction, "contact.rolling_friction")?;
    if let Some(v) = &s.contact.van_der_waals {
        positive(v.hamaker, "contact.van_der_waals.hamaker")?;
        positive(v.min_gap, "contact.van_der_waals.min_gap")?;
        check(
            v.cutoff.is_finite() && v.cutoff > v.min_gap,
            "contact.van_der_waals.cutoff",
            format_args!("must be larger than min_gap ({}), got {}", v.min_gap, v.cutoff),
        )?;
    }
    match s.time_step {
        TimeStepSpec::Auto { fraction } => check(
            fraction.is_finite() && fraction > 0.0 && fraction <= 1.0,
            "time_step.Auto.fraction",
            format_args!("the fraction of the Rayleigh time must be in (0, 1], got {fraction}"),
        )?,
        TimeStepSpec::Fixed(dt) => positive(dt, "time_step.Fixed")?,
    }
    check(
        s.contact.r_eff_cap.is_finite() && s.contact.r_eff_cap >= 1.0,
        "contact.r_eff_cap",
        format_args!("must be at least 1 (a multiple of the equivalent-sphere radius), got {}", s.contact.r_eff_cap),
    )?;
    check(
        (0.0..=1e-4).contains(&s.contact.normal_tolerance),
        "contact.normal_tolerance",
        format_args!("must be in [0, 1e-4] rad, got {}", s.contact.normal_tolerance),
    )?;
    positive(s.neighbor.skin, "neighbor.skin")?;
    positive(s.neighbor.min_skin, "neighbor.min_skin")?;
    non_negative(s.neighbor.record_gap, "neighbor.record_gap")?;
    for (k, p) in s.particles.iter().enumerate() {
        let f = format!("particles[{k}]");
        known(&p.material, &format!("{f}.material"))?;
        match p.shape {
            ShapeSpec::Sphere { radius } => positive(radius, &format!("{f}.shape.Sphere.radius"))?,
            ShapeSpec::Ellipsoid { semi_axes } => {
                for (a, v) in semi_axes.iter().enumerate() {
                    positive(*v, &format!("{f}.shape.Ellipsoid.semi_axes[{a}]"))?;
                }
                let (lo, hi) = (
                    semi_axes.iter().copied().fold(f64::INFINITY, f64::min),
                    semi_axes.iter().copied().fold(0.0, f64::max),
                );
                check(
                    hi / lo <= MAX_ASPECT,
                    &format!("{f}.shape.Ellipsoid.semi_axes"),
                    format_args!(
                        "the longest semi-axis is {:.3}× the shortest; at most {MAX_ASPECT} is supported",
                        hi / lo
                    ),
                )?;
            }
            ShapeSpec::Spheroid { diameter, aspect_ratio } => {
                positive(diameter, &format!("{f}.shape.Spheroid.diameter"))?;
                positive(aspect_ratio, &format!("{f}.shape.Spheroid.aspect_ratio"))?;
                check(
                    (1.0 / MAX_ASPECT..=MAX_ASPECT).contains(&aspect_ratio),
                    &format!("{f}.shape.Spheroid.aspect_ratio"),
                    format_args!("must be between {} and {MAX_ASPECT}, got {aspect_ratio}", 1.0 / MAX_ASPECT),
                )?;
            }
        }
        match &p.size {
            SizeDistribution::Mono => {}
            SizeDistribution::Discrete(v) => check(
                !v.is_empty()
                    && v.iter().all(|x| x.0.is_finite() && x.0 > 0.0 && x.1.is_finite() && x.1 >= 0.0)
                    && v.iter().any(|x| x.1 > 0.0),
                &format!("{f}.size.Discrete"),
                "needs (factor, weight) pairs with factors > 0, weights ≥ 0 and at least one weight > 0",
            )?,
            SizeDistribution::Normal { std } => check(
                std.is_finite() && (0.0..=0.3).contains(std),
                &format!("{f}.size.Normal.std"),
                format_args!("the relative standard deviation must be in [0, 0.3], got {std}"),
            )?,
            SizeDistribution::LogNormal { sigma } => check(
                sigma.is_finite() && (0.0..=0.5).contains(sigma),
                &format!("{f}.size.LogNormal.sigma"),
                format_args!("sigma must be in [0, 0.5], got {sigma}"),
            )?,
        }
        if let OrientationSpec::Quaternion(q) = p.orientation {
            let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            check(
                q.iter().all(|v| v.is_finite()) && (norm - 1.0).abs() < 1e-6,
                &format!("{f}.orientation.Quaternion"),
                format_args!("must be a unit quaternion (w, x, y, z), got one of norm {norm}"),
            )?;
        }
        positive(p.temperature, &format!("{f}.temperature"))?;
    }
    check(!s.phases.is_empty(), "phases", "at least one phase is needed, e.g. `[Pack(settle: (max_steps: 50000))]`")?;
    let mut has_bed = false;
    for (k, ph) in s.phases.iter().enumerate() {
        let f = format!("phases[{k}]");
        match ph {
            Phase::Pack { region, velocity, settle } => {
                check(!has_bed, &f, "Pack: the bed already exists (only one Pack or Import per scenario)")?;
                let total: usize = s.particles.iter().fold(0usize, |a, p| a.saturating_add(p.count));
                check(
                    total > 0,
                    &format!("{f}.Pack"),
                    format_args!(
                        "there are no particles to insert: `particles` is empty or every count is 0; \
                         add a particle set such as `(material: \"{}\", shape: Sphere(radius: 0.001), count: 100)`",
                        names[0]
                    ),
                )?;
                let whole = Region { min: [0.0; 3], max: s.domain.size };
                if let Some(r) = region {
                    let rf = format!("{f}.Pack.region");
                    for a in 0..3 {
                        check(
                            r.min[a].is_finite() && r.max[a].is_finite() && r.min[a] < r.max[a],
                            &format!("{rf}.min[{a}]"),
                            format_args!("min[{a}] ({}) must be below max[{a}] ({})", r.min[a], r.max[a]),
                        )?;
                    }
                    for a in 0..3 {
                        let above_ok = a == 2 && !s.domain.lid;
                        let inside = |v: f64| v >= 0.0 && (v <= s.domain.size[a] || above_ok);
                        let span = if above_ok {
                            "from 0 up (there is no lid)".to_string()
                        } else {
                            format!("from 0 to {} m (domain.size[{a}])", s.domain.size[a])
                        };
                        for (end, v) in [("min", r.min[a]), ("max", r.max[a])] {
                            check(
                                inside(v),
                                &format!("{rf}.{end}[{a}]"),
                                format_args!(
                                    "{v} m is outside the box, which spans {span} along {}; the region must lie inside the box \
                                     (along z it may reach above the box only when there is no lid)",
                                    AXES[a]
                                ),
                            )?;
                        }
                    }
                }
                match region {
                    Some(r) => check_region_fits(s, r, &format!("{f}.Pack.region"), "region")?,
                    None => check_region_fits(s, &whole, "domain.size", "box")?,
                }
                check_periodic_range(s)?;
                for (a, v) in velocity.iter().enumerate() {
                    check(
                        v.is_finite(),
                        &format!("{f}.Pack.velocity[{a}]"),
                        format_args!("must be a finite number, got {v}"),
                    )?;
                }
                check(settle.max_steps > 0, &format!("{f}.Pack.settle.max_steps"), "must be at least 1")?;
                check(settle.check_every > 0, &format!("{f}.Pack.settle.check_every"), "must be at least 1")?;
                positive(settle.kinetic_energy_ratio, &format!("{f}.Pack.settle.kinetic_energy_ratio"))?;
                has_bed = true;
            }
            Phase::Import { file, material, temperature } => {
                check(!has_bed, &f, "Import: the bed already exists (only one Pack or Import per scenario)")?;
                check(!file.as_os_str().is_empty(), &format!("{f}.Import.file"), "must name a packing file")?;
                known(material, &format!("{f}.Import.material"))?;
                positive(*temperature, &format!("{f}.Import.temperature"))?;
                has_bed = true;
            }
            Phase::Run { .. } => {
                check(has_bed, &f, "Run needs a bed: put a Pack or Import phase before it")?;
            }
            Phase::Freeze => check(has_bed, &f, "Freeze needs a bed: put a Pack or Import phase before it")?,
            Phase::Coupled { steps } => {
                check(has_bed, &f, "Coupled needs a bed: put a Pack or Import phase before it")?;
                check(
                    s.heat.is_some(),
                    &f,
                    "Coupled needs heat-transfer settings: add `heat: Some((gas: \"air\"))` to the scenario",
                )?;
                check(*steps > 0, &format!("{f}.Coupled.steps"), "must be at least 1")?;
            }
            Phase::Thermal { hot, cold, layers, method, heat, label, .. } => {
                check(has_bed, &f, "Thermal needs a bed: put a Pack or Import phase before it")?;
                if let Some(h) = heat {
                    let name_ok = label
                        .as_deref()
                        .is_some_and(|l| !l.is_empty() && l.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'));
                    check(
                        name_ok,
                        &format!("{f}.Thermal.label"),
                        "a Thermal phase with its own `heat` needs a `label` of letters, digits and _ (its results are `variants.<label>_*`)",
                    )?;
                    let others = s.phases[..k]
                        .iter()
                        .filter(|p| matches!(p, Phase::Thermal { label: l, heat: Some(_), .. } if l == label));
                    check(
                        others.count() == 0,
                        &format!("{f}.Thermal.label"),
                        format_args!(
                            "the label {:?} is used by an earlier Thermal phase",
                            label.as_deref().unwrap_or("")
                        ),
                    )?;
                    let mut v = s.clone();
                    v.heat = Some(h.clone());
                    validate_heat(&v, h).map_err(|e| Invalid {
                        field: e.field.replacen("heat", &format!("{f}.Thermal.heat"), 1),
                        msg: e.msg,
                    })?;
                } else {
                    check(
                        label.is_none(),
                        &format!("{f}.Thermal.label"),
                        "a label names a variant: give `heat` with it",
                    )?;
                }
                check(
                    s.heat.is_some(),
                    &f,
                    "Thermal needs heat-transfer settings: add `heat: Some((gas: \"air\"))` to the scenario",
                )?;
                positive(*hot, &format!("{f}.Thermal.hot"))?;
                positive(*cold, &format!("{f}.Thermal.cold"))?;
                check(
                    hot > cold,
                    &format!("{f}.Thermal.hot"),
                    format_args!("the hot layer ({hot} K) must be hotter than the cold one ({cold} K)"),
                )?;
                check(
                    layers.is_finite() && *layers > 0.0 && *layers <= 20.0,
                    &format!("{f}.Thermal.layers"),
                    format_args!("layer thickness in equivalent diameters must be in (0, 20], got {layers}"),
                )?;
                if let ThermalMethod::Transient { steps, fraction, tolerance } = method {
                    check(*steps > 0, &format!("{f}.Thermal.method.Transient.steps"), "must be at least 1")?;
                    check(
                        fraction.is_finite() && *fraction > 0.0 && *fraction <= 1.0,
                        &format!("{f}.Thermal.method.Transient.fraction"),
                        format_args!("the fraction of the stability bound must be in (0, 1], got {fraction}"),
                    )?;
                    check(
                        tolerance.is_finite() && *tolerance >= 0.0,
                        &format!("{f}.Thermal.method.Transient.tolerance"),
                        format_args!("must be ≥ 0, got {tolerance}"),
                    )?;
                }
            }
            Phase::Export { file } => {
                check(has_bed, &f, "Export needs a bed: put a Pack or Import phase before it")?;
                check(
                    file.file_name().is_some() && !file.as_os_str().to_string_lossy().ends_with(['/', '\\']),
                    &format!("{f}.Export.file"),
                    format_args!("must name a file, got {:?}", file.display().to_string()),
                )?;
            }
        }
    }
    if let Some(r) = &s.reference {
        validate_reference(s, r)?;
    }
    check(s.output.observe_every > 0, "output.observe_every", "must be at least 1")?;
    check(s.output.record_every > 0, "output.record_every", "must be at least 1")?;
    if let Some(h) = &s.heat {
        validate_heat(s, h)?;
    }
    Ok(())
}

fn validate_reference(s: &Scenario, r: &ReferenceSpec) -> Checked {
    use thermobed_systems::heat::library;
    check(s.heat.is_some(), "reference", "reference data need `heat` settings")?;
    check(
        s.phases.iter().any(|p| matches!(p, Phase::Pack { .. } | Phase::Import { .. })),
        "reference",
        "reference data need a bed: a Pack or Import phase",
    )?;
    check(!r.rows.is_empty(), "reference.rows", "give at least one row")?;
    for (k, row) in r.rows.iter().enumerate() {
        let f = format!("reference.rows[{k}]");
        match row.measured {
            Measured::Conductivity(v) | Measured::RatioToGas(v) => positive(v, &format!("{f}.measured"))?,
            Measured::Zbs => check(
                row.kind == ReferenceKind::Model,
                &format!("{f}.kind"),
                "a row whose reference is the ZBS correlation is of kind `Model`",
            )?,
        }
        positive(row.temperature, &format!("{f}.temperature"))?;
        check(
            row.porosity > 0.0 && row.porosity < 1.0,
            &format!("{f}.porosity"),
            format_args!("must be in (0, 1), got {}", row.porosity),
        )?;
        if let Some(g) = &row.gas {
            check(
                library::gas(g).is_some(),
                &format!("{f}.gas"),
                format_args!("unknown gas \"{g}\"; the library has {}", alternatives(library::gas_names())),
            )?;
        }
        if let Some(p) = row.gas_pressure {
            positive(p, &format!("{f}.gas_pressure"))?;
        }
        if let Some(c) = row.conductivity {
            positive(c, &format!("{f}.conductivity"))?;
        }
    }
    Ok(())
}

/// A conductivity law [W/(m K)] against T [K]: positive values, a table by increasing T.
fn check_conductivity_law(k: &thermobed_systems::heat::library::Conductivity, field: &str) -> Checked {
    use thermobed_systems::heat::library::Conductivity as C;
    match k {
        C::Constant(v) => positive(*v, &format!("{field}.Constant")),
        C::PowerLaw { k0, t0, exponent } => {
            positive(*k0, &format!("{field}.PowerLaw.k0"))?;
            positive(*t0, &format!("{field}.PowerLaw.t0"))?;
            check(
                exponent.is_finite(),
                &format!("{field}.PowerLaw.exponent"),
                format_args!("must be finite, got {exponent}"),
            )
        }
        C::Table(t) => {
            check(!t.is_empty(), &format!("{field}.Table"), "needs at least one (T [K], k [W/(m K)]) row")?;
            for (r, (a, b)) in t.iter().enumerate() {
                check(
                    a.is_finite() && *a > 0.0 && b.is_finite() && *b > 0.0,
                    &format!("{field}.Table[{r}]"),
                    format_args!("temperature and conductivity must be positive, got ({a}, {b})"),
                )?;
            }
            for (r, w) in t.windows(2).enumerate() {
                check(
                    w[0].0 < w[1].0,
                    &format!("{field}.Table[{}]", r + 1),
                    format_args!("the table must be increasing in temperature: {} K follows {} K", w[1].0, w[0].0),
                )?;
            }
            Ok(())
        }
    }
}

fn validate_heat(s: &Scenario, h: &HeatSpec) -> Checked {
    use thermobed_systems::heat::library;
    use thermobed_systems::thermal::GasGapModel;
    let gases = library::gas_names();
    check(
        h.gas_conductivity.is_some() || library::gas(&h.gas).is_some(),
        "heat.gas",
        format_args!(
            "unknown gas \"{}\"{}; the library has {} (or give `gas_conductivity`)",
            h.gas,
            did_you_mean(&h.gas, gases),
            alternatives(gases)
        ),
    )?;
    if let Some(k) = &h.gas_conductivity {
        check_conductivity_law(k, "heat.gas_conductivity")?;
    }
    check(
        h.gas_pressure.is_finite() && h.gas_pressure > 0.0,
        "heat.gas_pressure",
        format_args!("the gas pressure [Pa] must be positive (1e-3 Pa is a good vacuum), got {}", h.gas_pressure),
    )?;
    if let Some(a) = h.accommodation {
        check(
            a.is_finite() && a > 0.0 && a <= 1.0,
            "heat.accommodation",
            format_args!("the accommodation coefficient must be in (0, 1], got {a}"),
        )?;
    }
    if let Some(m) = &h.gas_molecule {
        positive(m.kinetic_diameter, "heat.gas_molecule.kinetic_diameter")?;
        check(
            m.kinetic_diameter < 1e-8,
            "heat.gas_molecule.kinetic_diameter",
            format_args!("a molecular diameter is of order 1e-10 m, got {} m", m.kinetic_diameter),
        )?;
        check(
            m.heat_capacity_ratio.is_finite()
                && m.heat_capacity_ratio > 1.0
                && m.heat_capacity_ratio <= 5.0 / 3.0 + 1e-9,
            "heat.gas_molecule.heat_capacity_ratio",
            format_args!("γ = c_p/c_v must be in (1, 5/3], got {}", m.heat_capacity_ratio),
        )?;
        positive(m.prandtl, "heat.gas_molecule.prandtl")?;
        check(
            m.accommodation.is_finite() && m.accommodation > 0.0 && m.accommodation <= 1.0,
            "heat.gas_molecule.accommodation",
            format_args!("the accommodation coefficient must be in (0, 1], got {}", m.accommodation),
        )?;
    }
    match &h.gas_gap {
        Some(GasGapModel::VoronoiCone { porosity, cutoff_gap, faces, tubes, .. }) => {
            if let thermobed_systems::thermal::Tubes::Prism { spreading } = tubes {
                let ellipsoids = s.particles.iter().any(|p| !matches!(p.shape, ShapeSpec::Sphere { .. }));
                check(
                    !ellipsoids,
                    "heat.gas_gap.VoronoiCone.tubes",
                    "`Prism` is the sphere-pair form; this bed has ellipsoids: use `Cone`",
                )?;
                if let Some(c) = *spreading {
                    check(
                        c.is_finite() && c > 0.0,
                        "heat.gas_gap.VoronoiCone.tubes.Prism.spreading",
                        format_args!("the spreading constant must be positive (or None for plain tubes), got {c}"),
                    )?;
                }
            }
            if *faces == thermobed_systems::thermal::VoronoiFaces::Tessellation {
                let ellipsoids = s.particles.iter().any(|p| !matches!(p.shape, ShapeSpec::Sphere { .. }));
                check(
                    !ellipsoids,
                    "heat.gas_gap.VoronoiCone.faces",
                    "`Tessellation` takes the radical tessellation of spheres; this bed has ellipsoids: use `Mean`",
                )?;
            }
            if let Some(e) = *porosity {
                check(
                    e > 0.0 && e < 1.0,
                    "heat.gas_gap.VoronoiCone.porosity",
                    format_args!("must be in (0, 1), got {e}"),
                )?;
            }
            check(
                cutoff_gap.is_finite() && *cutoff_gap >= 0.0 && *cutoff_gap <= 2.0,
                "heat.gas_gap.VoronoiCone.cutoff_gap",
                format_args!("the cut-off gap in mean radii must be in [0, 2], got {cutoff_gap}"),
            )?;
        }
        Some(GasGapModel::FluidLens { shell_thickness, min_gap, .. }) => {
            check(
                shell_thickness.is_finite() && *shell_thickness > 0.0 && *shell_thickness <= 2.0,
                "heat.gas_gap.FluidLens.shell_thickness",
                format_args!("the shell thickness in radii must be in (0, 2], got {shell_thickness}"),
            )?;
            positive(*min_gap, "heat.gas_gap.FluidLens.min_gap")?;
        }
        None => {}
    }
    if let Some(r) = &h.radiation {
        check(
            r.neighbourhood.is_finite() && r.neighbourhood >= 1.0 && r.neighbourhood <= 5.0,
            "heat.radiation.neighbourhood",
            format_args!("the neighbourhood radius in diameters must be in [1, 5], got {}", r.neighbourhood),
        )?;
    }
    for (k, m) in s.materials.iter().enumerate() {
        let f = format!("materials[{k}]");
        let lib = m.library_solid();
        if let Some(l) = &m.library {
            check(
                lib.is_some(),
                &format!("{f}.library"),
                format_args!(
                    "unknown library solid \"{l}\"{}; the library has {}",
                    did_you_mean(l, library::solid_names()),
                    alternatives(library::solid_names())
                ),
            )?;
        }
        let need = |v: Option<f64>, field: &str, what: &str| -> Checked {
            check(
                v.is_some() || lib.is_some(),
                &format!("{f}.{field}"),
                format_args!(
                    "heat transfer needs the {what} of material \"{}\": give `{field}` or name a library solid with `library` ({})",
                    m.name,
                    alternatives(library::solid_names())
                ),
            )
        };
        check(
            !(m.conductivity.is_some() && m.conductivity_law.is_some()),
            &format!("{f}.conductivity_law"),
            "give either `conductivity` (constant) or `conductivity_law`, not both",
        )?;
        if let Some(law) = &m.conductivity_law {
            check_conductivity_law(law, &format!("{f}.conductivity_law"))?;
        }
        need(m.conductivity.or(m.conductivity_law.as_ref().map(|_| 1.0)), "conductivity", "conductivity [W/(m K)]")?;
        need(m.heat_capacity, "heat_capacity", "heat capacity [J/(kg K)]")?;
        if h.radiation.is_some() {
            need(m.emissivity, "emissivity", "emissivity")?;
        }
        for (v, field) in [
            (m.conductivity, "conductivity"),
            (m.heat_capacity, "heat_capacity"),
            (m.real_youngs_modulus, "real_youngs_modulus"),
        ] {
            if let Some(v) = v {
                positive(v, &format!("{f}.{field}"))?;
            }
        }
        if let Some(e) = m.emissivity {
            check(e > 0.0 && e <= 1.0, &format!("{f}.emissivity"), format_args!("must be in (0, 1], got {e}"))?;
        }
    }
    Ok(())
}

/// The Pack region must hold every particle (`packing::insert_random` insets the region by the
/// radius except along a periodic axis the region spans completely) and cannot hold more solid
/// volume than the densest packing.
fn check_region_fits(s: &Scenario, r: &Region, field: &str, noun: &str) -> Checked {
    let full = |a: usize| {
        let periodic = [s.domain.periodic.0, s.domain.periodic.1];
        a < 2 && periodic[a] && r.max[a] - r.min[a] >= s.domain.size[a] * (1.0 - 1e-12)
    };
    let mut solid = 0.0;
    for (k, p) in s.particles.iter().enumerate().filter(|(_, p)| p.count > 0) {
        let radius = p.shape.bounding_radius() * p.size.max_factor();
        for a in 0..3 {
            let inset = if full(a) { 0.0 } else { radius };
            check(
                !(r.min[a] + inset > r.max[a] - inset),
                field,
                format_args!(
                    "the particles of particles[{k}] (diameter {} m) do not fit: the {noun} is {} m long along {}",
                    num(2.0 * radius),
                    num(r.max[a] - r.min[a]),
                    AXES[a]
                ),
            )?;
        }
        solid += p.count as f64 * p.shape.volume() * p.size.mean_volume_factor();
    }
    let volume = (r.max[0] - r.min[0]) * (r.max[1] - r.min[1]) * (r.max[2] - r.min[2]);
    // Mixtures of sizes can pack denser than equal spheres; for them only the volume itself bounds.
    let mut radii = s.particles.iter().filter(|p| p.count > 0).map(|p| (p.shape.semi_axes(), p.size.clone()));
    let first = radii.next();
    let equal =
        first.as_ref().is_some_and(|f| f.1 == SizeDistribution::Mono) && radii.all(|r| Some(&r) == first.as_ref());
    let spheres = s.particles.iter().all(|p| matches!(p.shape, ShapeSpec::Sphere { .. }));
    let (bound, limit) = if equal && spheres {
        (DENSEST_PACKING, "no packing of equal spheres fills more than 74%")
    } else if equal {
        (0.7707, "no packing of equal ellipsoids is known to fill more than 77% (Donev et al. 2004)")
    } else {
        (1.0, "that is more than all of it")
    };
    check(
        solid <= bound * volume,
        field,
        format_args!(
            "the particles cannot fit: their total volume {} m³ is {:.0}% of the {noun}'s {} m³, \
             and {limit} (random insertion stops near 35%); enlarge the {noun} or reduce the counts",
            num(solid),
            100.0 * solid / volume,
            num(volume)
        ),
    )
}

/// Along a periodic axis the box must be at least twice the pair range (minimum image); the same
/// bound `Simulation::set_time_step` applies once the particles exist.
fn check_periodic_range(s: &Scenario) -> Checked {
    let sets = || {
        s.particles.iter().filter(|p| p.count > 0).map(|p| {
            (p.shape.bounding_radius() * p.size.max_factor(), p.shape.equivalent_diameter() * p.size.min_factor())
        })
    };
    let rmax = sets().map(|r| r.0).fold(0.0, f64::max);
    let dmin = sets().map(|r| r.1).fold(f64::INFINITY, f64::min);
    if !dmin.is_finite() {
        return Ok(());
    }
    let near_gap = s.neighbor.record_gap.max(s.contact.van_der_waals.map(|v| v.cutoff).unwrap_or(0.0));
    let skin = s.neighbor.skin * dmin;
    let range = 2.0 * rmax + near_gap + skin;
    for (a, periodic) in [s.domain.periodic.0, s.domain.periodic.1].into_iter().enumerate() {
        check(
            !(periodic && s.domain.size[a] < 2.0 * range),
            &format!("domain.size[{a}]"),
            format_args!(
                "the box is periodic along {x}, so its length must be at least twice the pair range: \
                 2 × ({} m largest diameter + {} m near gap + {} m neighbour skin) = {} m, \
                 got {} m; enlarge the box or make {x} non-periodic (`periodic` in `domain`)",
                num(2.0 * rmax),
                num(near_gap),
                num(skin),
                num(2.0 * range),
                s.domain.size[a],
                x = AXES[a],
            ),
        )?;
    }
    Ok(())
}

/// A computed number for a message: 4 significant digits, plain between 1e-3 and 1e6.
fn num(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let r: f64 = format!("{v:.3e}").parse().unwrap_or(v);
    if (1e-3..1e6).contains(&r.abs()) {
        format!("{r}")
    } else {
        format!("{r:e}")
    }
}

/// ` (did you mean "x"?)` for the closest of `options` to `word`, if close.
fn did_you_mean(word: &str, options: &[&str]) -> String {
    if options.len() < 2 {
        return String::new();
    }
    let best = options.iter().map(|o| (edit_distance(word, o), *o)).min();
    match best {
        Some((d, o)) if d > 0 && d <= (word.chars().count() / 3).max(1) => format!(" (did you mean {o:?}?)"),
        _ => String::new(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for j in 0..b.len() {
            let cur = row[j + 1];
            row[j + 1] = (prev + (ca != b[j]) as usize).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

// ---------------------------------------------------------------------------------------------
// Positions and field paths in RON text, for messages.

/// A position in a scenario file: line and column from 1, columns in characters (as ron counts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextPos {
    pub line: usize,
    pub col: usize,
}

struct Text {
    c: Vec<char>,
    line_starts: Vec<usize>,
}

impl Text {
    fn new(s: &str) -> Self {
        let c: Vec<char> = s.chars().collect();
        let mut line_starts = vec![0];
        line_starts.extend(c.iter().enumerate().filter(|(_, &ch)| ch == '\n').map(|(i, _)| i + 1));
        Text { c, line_starts }
    }

    fn pos(&self, i: usize) -> TextPos {
        let line = self.line_starts.partition_point(|&s| s <= i);
        TextPos { line, col: i - self.line_starts[line - 1] + 1 }
    }

    fn index(&self, p: TextPos) -> usize {
        let start = self.line_starts.get(p.line.max(1) - 1).copied().unwrap_or(self.c.len());
        (start + p.col.max(1) - 1).min(self.c.len())
    }

    fn end_pos(&self) -> TextPos {
        self.pos(self.c.len())
    }

    fn slice(&self, a: usize, b: usize) -> String {
        self.c[a.min(self.c.len())..b.min(self.c.len())].iter().collect()
    }
}

#[derive(Clone, Debug, PartialEq)]
enum TokKind {
    Ident(String),
    Str { multiline: bool },
    Num,
    Open(char),
    Close(char),
    Comma,
    Colon,
    Other(char),
}

#[derive(Clone, Debug)]
struct Tok {
    kind: TokKind,
    start: usize,
    end: usize,
}

fn skip_trivia(c: &[char], mut i: usize) -> usize {
    loop {
        while i < c.len() && c[i].is_whitespace() {
            i += 1;
        }
        if c.get(i) == Some(&'/') && c.get(i + 1) == Some(&'/') {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if c.get(i) == Some(&'/') && c.get(i + 1) == Some(&'*') {
            let mut depth = 1;
            i += 2;
            while i < c.len() && depth > 0 {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                } else {
                    i += 1;
                }
            }
        } else {
            return i;
        }
    }
}

fn is_ident_start(ch: char) -> bool {
    ch.is_alphabetic() || ch == '_'
}

fn is_ident_char(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// The token at or after `from` (after whitespace and comments).
fn lex(c: &[char], from: usize) -> Option<Tok> {
    let i = skip_trivia(c, from);
    let ch = *c.get(i)?;
    let at = |k: usize| c.get(k).copied();
    let tok = |kind, end| Some(Tok { kind, start: i, end });
    // Strings: "..", b"..", r"..", r#".."#, br"..".
    let mut p = i;
    if ch == 'b' && (at(i + 1) == Some('"') || (at(i + 1) == Some('r') && matches!(at(i + 2), Some('"') | Some('#')))) {
        p += 1;
    }
    if at(p) == Some('r') && matches!(at(p + 1), Some('"') | Some('#')) {
        let mut q = p + 1;
        while at(q) == Some('#') {
            q += 1;
        }
        if at(q) == Some('"') {
            let hashes = q - p - 1;
            let mut k = q + 1;
            while k < c.len() && !(c[k] == '"' && (1..=hashes).all(|h| at(k + h) == Some('#'))) {
                k += 1;
            }
            let multiline = c[q..k.min(c.len())].contains(&'\n');
            return tok(TokKind::Str { multiline }, (k + 1 + hashes).min(c.len()));
        }
        if hashes_then_ident(c, p) {
            let mut k = p + 2;
            while k < c.len() && is_ident_char(c[k]) {
                k += 1;
            }
            return tok(TokKind::Ident(c[p + 2..k].iter().collect()), k);
        }
    }
    if at(p) == Some('"') {
        let mut k = p + 1;
        while k < c.len() && c[k] != '"' {
            k += if c[k] == '\\' { 2 } else { 1 };
        }
        let multiline = c[p..k.min(c.len())].contains(&'\n');
        return tok(TokKind::Str { multiline }, (k + 1).min(c.len()));
    }
    if is_ident_start(ch) {
        let mut k = i;
        while k < c.len() && is_ident_char(c[k]) {
            k += 1;
        }
        return tok(TokKind::Ident(c[i..k].iter().collect()), k);
    }
    let next = at(i + 1);
    let signed = matches!(ch, '+' | '-') && next.is_some_and(|n| n.is_alphanumeric() || n == '.');
    if ch.is_ascii_digit() || signed || (ch == '.' && next.is_some_and(|n| n.is_ascii_digit())) {
        let mut k = i + 1;
        while k < c.len()
            && (c[k].is_alphanumeric()
                || c[k] == '_'
                || c[k] == '.'
                || (matches!(c[k], '+' | '-') && matches!(c[k - 1], 'e' | 'E')))
        {
            k += 1;
        }
        return tok(TokKind::Num, k);
    }
    let kind = match ch {
        '(' | '[' | '{' => TokKind::Open(ch),
        ')' | ']' | '}' => TokKind::Close(ch),
        ',' => TokKind::Comma,
        ':' => TokKind::Colon,
        _ => TokKind::Other(ch),
    };
    tok(kind, i + 1)
}

fn hashes_then_ident(c: &[char], p: usize) -> bool {
    c.get(p + 1) == Some(&'#') && c.get(p + 2).is_some_and(|&ch| is_ident_start(ch))
}

fn closer(open: char) -> char {
    match open {
        '(' => ')',
        '[' => ']',
        _ => '}',
    }
}

/// An open bracket while walking the text.
#[derive(Clone, Debug)]
struct Frame {
    open: char,
    /// Where it starts: the struct or variant name if there is one, else the bracket.
    at: usize,
    name: Option<String>,
    /// Field path of this value, e.g. `particles[0].shape.Sphere`.
    path: String,
    /// The field whose value comes next or is being read.
    key: Option<String>,
    /// Index of the current element (commas seen).
    index: usize,
    /// Whether a `name:` was seen: a struct, whose elements are fields, not indices.
    keyed: bool,
}

impl Frame {
    fn opener(&self) -> String {
        format!("{}{}", self.name.as_deref().unwrap_or(""), self.open)
    }
}

#[derive(Default)]
struct Walk {
    stack: Vec<Frame>,
    /// Field path → where its value starts.
    values: std::collections::HashMap<String, usize>,
    /// The last token before the stop.
    last: Option<Tok>,
    /// Where the outermost value closed.
    root_closed: Option<usize>,
    /// Whether any token was seen.
    any: bool,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

impl Walk {
    /// Path of the value that starts at the current point.
    fn value_path(&self) -> String {
        let Some(f) = self.stack.last() else { return String::new() };
        if let Some(k) = &f.key {
            return join(&f.path, k);
        }
        if f.keyed {
            return f.path.clone();
        }
        if f.open == '(' && f.name.is_some() && f.index == 0 {
            // Content of a newtype variant such as `Restitution(0.3)` or `Some(..)`.
            return f.path.clone();
        }
        if self.stack.len() == 1 {
            // Between the scenario's fields.
            return String::new();
        }
        format!("{}[{}]", f.path, f.index)
    }

    /// Path of the innermost open value.
    fn container(&self) -> String {
        self.stack.last().map(|f| f.path.clone()).unwrap_or_default()
    }

    fn record(&mut self, path: String, at: usize) {
        if !path.is_empty() {
            self.values.insert(path, at);
        }
    }
}

/// Walk the tokens before `stop`, tracking the open brackets and the field path of each value.
fn walk(c: &[char], stop: usize) -> Walk {
    let mut w = Walk::default();
    let mut i = 0;
    let mut pending: Option<(String, String, usize)> = None;
    while let Some(t) = lex(c, i) {
        if t.start >= stop {
            break;
        }
        w.any = true;
        i = t.end;
        match &t.kind {
            TokKind::Other('#') if w.stack.is_empty() => {
                // `#![enable(...)]`: skip to its `]`.
                while i < c.len() && c[i] != ']' {
                    i += 1;
                }
                i = (i + 1).min(c.len());
            }
            TokKind::Ident(name) => {
                let j = skip_trivia(c, t.end);
                if c.get(j) == Some(&':') && !w.stack.is_empty() {
                    let f = w.stack.last_mut().unwrap();
                    f.key = Some(name.clone());
                    f.keyed = true;
                } else {
                    let vp = w.value_path();
                    w.record(vp.clone(), t.start);
                    if c.get(j) == Some(&'(') {
                        pending = Some((vp, name.clone(), t.start));
                    }
                }
            }
            TokKind::Open(o) => {
                let (vp, name, at) = match pending.take() {
                    Some((vp, name, at)) => (vp, Some(name), at),
                    None => {
                        let vp = w.value_path();
                        w.record(vp.clone(), t.start);
                        (vp, None, t.start)
                    }
                };
                let path = match &name {
                    _ if w.stack.is_empty() => String::new(),
                    Some(n) if n != "Some" => join(&vp, n),
                    _ => vp,
                };
                w.record(path.clone(), at);
                w.stack.push(Frame { open: *o, at, name, path, key: None, index: 0, keyed: false });
            }
            TokKind::Close(_) => {
                if w.stack.pop().is_some() && w.stack.is_empty() {
                    w.root_closed = Some(t.start);
                }
            }
            TokKind::Comma => {
                if let Some(f) = w.stack.last_mut() {
                    f.index += 1;
                    f.key = None;
                }
            }
            TokKind::Str { .. } | TokKind::Num => {
                let vp = w.value_path();
                w.record(vp, t.start);
            }
            TokKind::Colon | TokKind::Other(_) => {}
        }
        w.last = Some(t);
    }
    w
}

/// Where the value of `field` (or of its nearest enclosing field written in the text) starts.
pub fn locate(text: &str, field: &str) -> Option<TextPos> {
    let t = Text::new(text);
    let w = walk(&t.c, t.c.len());
    let mut f = field.to_string();
    loop {
        if let Some(&i) = w.values.get(&f) {
            return Some(t.pos(i));
        }
        let cut = f.rfind(['.', '['])?;
        f.truncate(cut);
    }
}

/// Byte offset in `text` where the value of exactly `field` (a path such as
/// `materials[0].conductivity` or `phases[2].Thermal.hot`) starts, if that field is written there.
pub fn locate_exact(text: &str, field: &str) -> Option<usize> {
    let t = Text::new(text);
    let w = walk(&t.c, t.c.len());
    let &i = w.values.get(field)?;
    Some(t.c[..i].iter().map(|ch| ch.len_utf8()).sum())
}

/// `a`, `a` or `b`, one of `a`, `b` or `c`.
fn alternatives(alts: &[&str]) -> String {
    let q: Vec<String> = alts.iter().map(|a| format!("`{a}`")).collect();
    match q.len() {
        0 => "nothing".into(),
        1 => q[0].clone(),
        2 => format!("{} or {}", q[0], q[1]),
        n => format!("one of {} or {}", q[..n - 1].join(", "), q[n - 1]),
    }
}

/// What the user calls a type of the schema.
fn type_noun(rust_name: &str) -> &str {
    match rust_name {
        "Scenario" => "the scenario",
        "DomainSpec" => "the domain",
        "MaterialSpec" => "a material",
        "ContactSpec" => "the contact law",
        "NeighborSpec" => "the neighbour settings",
        "ParticleSet" => "a particle set",
        "Region" => "a region",
        "Settle" => "the settle settings",
        "OutputSpec" => "the output settings",
        "VanDerWaals" => "the van der Waals settings",
        "Phase" => "phase",
        "ShapeSpec" => "shape",
        "Damping" => "damping law",
        "TimeStepSpec" => "time step rule",
        _ => rust_name,
    }
}

/// The message of a ron error: `file:line:column: field.path: what is wrong; what is allowed`.
fn describe_ron_error(text: &str, file: &str, e: &ron::error::SpannedError) -> String {
    use ron::error::Error as E;
    let t = Text::new(text);
    let c = &t.c;
    let start = t.index(TextPos { line: e.span.start.line, col: e.span.start.col });
    // The offending token: ron's span may start before whitespace, or in the middle of a number.
    let mut tok = skip_trivia(c, start);
    if tok < c.len() && (c[tok].is_alphanumeric() || c[tok] == '.' || c[tok] == '_') {
        while tok > 0 && (c[tok - 1].is_alphanumeric() || matches!(c[tok - 1], '.' | '_' | '+' | '-')) {
            tok -= 1;
        }
    }
    let w = walk(c, tok);
    let found_tok = lex(c, tok).filter(|x| x.start == tok);
    let found = match &found_tok {
        None => "the end of the file".to_string(),
        Some(x) => {
            let s = t.slice(x.start, x.end);
            let s = s.lines().next().unwrap_or("");
            let s: String =
                if s.chars().count() > 40 { s.chars().take(40).collect::<String>() + "…" } else { s.to_string() };
            format!("`{s}`")
        }
    };
    let top = w.stack.last();
    let open_desc = |f: &Frame| {
        let p = t.pos(f.at);
        let what = if f.path.is_empty() { String::new() } else { format!(" (`{}`)", f.path) };
        format!("the `{}` opened at {}:{}{what}", f.opener(), p.line, p.col)
    };
    let prefix = |path: &str| if path.is_empty() { String::new() } else { format!("{path}: ") };
    let vp = prefix(&w.value_path());
    let cp = prefix(&w.container());
    // A closing bracket that does not match the innermost open one.
    let mismatch = match (&found_tok, top) {
        (Some(Tok { kind: TokKind::Close(ch), .. }), Some(f)) if *ch != closer(f.open) => Some(format!(
            "{cp}found `{ch}`, which does not match the `{}` opened at {}: a `{}` is missing before it, or the `{ch}` is one too many",
            f.opener(),
            {
                let p = t.pos(f.at);
                format!("{}:{}", p.line, p.col)
            },
            closer(f.open)
        )),
        _ => None,
    };
    let close = top.map(|f| closer(f.open)).unwrap_or(')');
    let last_ident = match &w.last {
        Some(Tok { kind: TokKind::Ident(n), .. }) => Some(n.clone()),
        _ => None,
    };
    let mut at = tok;
    let msg = match &e.code {
        E::NoSuchStructField { expected, found, .. } => {
            let names: Vec<&str> = expected.to_vec();
            format!("{cp}unknown field `{found}`; expected {}{}", alternatives(&names), did_you_mean(found, &names))
        }
        E::MissingStructField { field, .. } => {
            if let Some(f) = top {
                at = f.at;
            }
            if cp.is_empty() {
                format!("the scenario has no `{field}`, which is required")
            } else {
                format!("{cp}missing field `{field}`, which is required here")
            }
        }
        E::DuplicateStructField { field, .. } => format!("{cp}field `{field}` is given twice"),
        E::NoSuchEnumVariant { expected, found, outer } => {
            let noun = outer.as_deref().map(type_noun).unwrap_or("variant");
            let names: Vec<&str> = expected.to_vec();
            format!("{vp}unknown {noun} `{found}`; expected {}{}", alternatives(&names), did_you_mean(found, &names))
        }
        E::ExpectedComma
            if tok < start
                && start < c.len()
                && matches!(c[start], '.' | 'e' | 'E')
                && c[start - 1].is_ascii_digit() =>
        {
            format!("{vp}expected a whole number, found {found}")
        }
        E::ExpectedComma => mismatch.clone().unwrap_or_else(|| {
            let after = match (top.and_then(|f| f.key.as_ref()), top) {
                (Some(k), _) => format!("`{k}: ...`"),
                (None, Some(f)) if f.open != '(' || f.name.is_none() => format!("element {}", f.index),
                _ => "the value".to_string(),
            };
            let line = match &w.last {
                Some(l) if t.pos(l.start).line != t.pos(tok).line => format!(" (line {})", t.pos(l.start).line),
                _ => String::new(),
            };
            let starts_item = matches!(
                found_tok.as_ref().map(|x| &x.kind),
                Some(TokKind::Ident(_) | TokKind::Str { .. } | TokKind::Num | TokKind::Open(_))
            );
            format!(
                "{cp}expected `,` or `{close}` after {after}{line}, found {found}{}",
                if starts_item { "; is a comma missing?" } else { "" }
            )
        }),
        E::ExpectedIdentifier => {
            mismatch.clone().unwrap_or_else(|| format!("{cp}expected a field name, found {found}"))
        }
        E::SuggestRawIdentifier(_) | E::InvalidIdentifier(_) => {
            format!("{cp}expected a field name, found {found}; fields are written `name: value`")
        }
        E::ExpectedStructLikeEnd | E::ExpectedOptionEnd => {
            mismatch.clone().unwrap_or_else(|| format!("{cp}expected `)`, found {found}"))
        }
        E::ExpectedArrayEnd => mismatch.clone().unwrap_or_else(|| format!("{cp}expected `]`, found {found}")),
        E::ExpectedMapEnd => mismatch.clone().unwrap_or_else(|| format!("{cp}expected `}}`, found {found}")),
        E::ExpectedMapColon => match &last_ident {
            Some(n) => format!("{cp}expected `:` after the field name `{n}`, found {found}"),
            None => format!("{cp}expected `:`, found {found}"),
        },
        E::ExpectedStructLike | E::ExpectedNamedStructLike(_) if !w.any && found_tok.is_none() => {
            "the file is empty; a scenario is written `Scenario(name: ..., domain: ..., ...)`".to_string()
        }
        E::ExpectedStructLike | E::ExpectedNamedStructLike(_) => {
            let what = match &e.code {
                E::ExpectedNamedStructLike(n) if !n.is_empty() => format!(" to start {}", type_noun(n)),
                _ => String::new(),
            };
            let hint = match (&found_tok, &last_ident) {
                (Some(Tok { kind: TokKind::Open('['), .. }), _) => {
                    "; fixed-size lists such as vectors are written in parentheses, e.g. `(0.0, 0.0, -9.81)`"
                        .to_string()
                }
                (_, Some(n)) => format!("; `{n}` takes its values in parentheses: `{n}(...)`"),
                _ => String::new(),
            };
            mismatch.clone().unwrap_or_else(|| format!("{vp}expected `(`{what}, found {found}{hint}"))
        }
        E::ExpectedArray => format!("{vp}expected a list in `[...]`, found {found}"),
        E::ExpectedOption => {
            format!("{vp}expected `None` or `Some(...)`, found {found}; an optional value is written `Some(value)`")
        }
        E::ExpectedFloat => format!("{vp}expected a number, found {found}"),
        E::ExpectedInteger => format!("{vp}expected a whole number, found {found}"),
        E::IntegerOutOfBounds if c.get(tok) == Some(&'-') => format!("{vp}expected a whole number ≥ 0, found {found}"),
        E::IntegerOutOfBounds => format!("{vp}{found} is too large: at most {}", u64::MAX),
        E::ExpectedBoolean => format!("{vp}expected `true` or `false`, found {found}"),
        E::ExpectedString => match &found_tok {
            Some(Tok { kind: TokKind::Ident(n), .. }) => {
                format!("{vp}expected a string in double quotes, found {found}; write `\"{n}\"`")
            }
            _ => format!("{vp}expected a string in double quotes, found {found}"),
        },
        E::ExpectedStringEnd => format!("{vp}the string is never closed: a `\"` is missing"),
        E::ExpectedDifferentLength { expected, found: n } => {
            if let Some(f) = top {
                at = f.at;
            }
            let want: String = expected.chars().filter(|ch| ch.is_ascii_digit()).collect();
            let got = match n {
                0 => "none".to_string(),
                1 => "one".to_string(),
                n => n.to_string(),
            };
            format!("{cp}expected {want} values, found {got}")
        }
        E::ExpectedDifferentStructName { .. } if w.stack.is_empty() => {
            format!("expected `Scenario(` (or just `(`) to start the scenario, found {found}; is a line of text missing its `//`?")
        }
        E::ExpectedDifferentStructName { expected, .. } => {
            format!("{vp}expected `(` to start {}, found {found}", type_noun(expected))
        }
        E::ExpectedStructName(n) => format!("{vp}expected `{n}(`, found {found}"),
        E::TrailingCharacters => match w.root_closed {
            Some(r) => {
                let p = t.pos(r);
                format!(
                    "found {found} after the end of the scenario, whose closing `)` is at {}:{}; remove it",
                    p.line, p.col
                )
            }
            None => format!("found {found} after the end of the scenario; remove it"),
        },
        E::Eof => {
            at = start;
            match top {
                Some(f) => {
                    format!("the file ends before {} is closed: a `{}` is missing", open_desc(f), closer(f.open))
                }
                None => "unexpected end of the file".to_string(),
            }
        }
        E::UnclosedBlockComment => {
            if start >= 2 && c[start - 2] == '/' && c[start - 1] == '*' {
                at = start - 2;
            } else {
                at = start;
            }
            "this block comment `/*` is never closed with `*/`".to_string()
        }
        E::UnexpectedChar(_) if c.get(tok) == Some(&'/') => {
            format!("{vp}unexpected `/`: a comment starts with `//` (to the end of the line) or `/*` (to `*/`)")
        }
        E::UnexpectedChar(ch) => {
            mismatch.clone().unwrap_or_else(|| format!("{vp}unexpected character `{}`", ch.escape_debug()))
        }
        E::InvalidValueForType { expected, found } => format!("{vp}expected {expected}, found {found}"),
        E::Message(m) => format!("{vp}{m}"),
        other => format!("{vp}{other}"),
    };
    let hint = match &w.last {
        Some(Tok { kind: TokKind::Str { multiline: true }, start, .. }) => {
            let p = t.pos(*start);
            format!(
                " (the string that starts at {}:{} runs over several lines: is its closing `\"` missing?)",
                p.line, p.col
            )
        }
        _ => String::new(),
    };
    let p = t.pos(at);
    format!("{file}:{}:{}: {msg}{hint}", p.line, p.col)
}

/// A sweep: the cartesian product of the values of each parameter.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    pub parameters: Vec<SweepParameter>,
}

/// One swept field: its path in the scenario (as written in the file) and the values (RON).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepParameter {
    pub path: String,
    pub values: Vec<Box<ron::value::RawValue>>,
}
