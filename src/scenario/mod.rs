//! Scenario files (RON). Units are SI throughout: m, kg, s, K, Pa, J. In layers:
//!
//! * this file: the schema (every type a scenario file is read into);
//! * [`locate`]: positions and field paths in RON text, and ron's errors rewritten in the schema's
//!   words (shared by loading and by the sweep);
//! * [`validate`]: every check a scenario must pass, with the field path of what fails;
//! * [`load`]: reading a file, parsing, scaling, validating, into a [`LoadedScenario`];
//! * [`error`]: [`ScenarioError`], one located error type for all of them.

mod error;
mod load;
mod locate;
mod validate;

pub use error::{ErrorKind, ScenarioError};
pub use load::*;
#[allow(unused_imports)]
use locate::*;
pub use locate::{locate, locate_exact, TextPos};
pub(crate) use validate::edit_distance;
#[allow(unused_imports)]
use validate::*;
pub use validate::{physics_warnings, validate, MAX_ASPECT, RUN_OUTPUTS};

use std::path::PathBuf;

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
    /// mean faces, `tubes: Auto` — the prism for beds of spheres, the cone for ellipsoids —, `Cone`
    /// or `Prism()`) or `Some(FluidLens())` (fields `shell_thickness: 0.4` in radii, `min_gap:
    /// 27.5e-9` [m]), or `None`. Both include the temperature jump of `gas_pressure`.
    #[serde(default = "default_gas_gap")]
    pub gas_gap: Option<thermobed_systems::thermal::GasGapModel>,
    /// Radiation: `Some((neighbourhood: 1.5))` (in equivalent diameters), or `None` (the default).
    #[serde(default)]
    pub radiation: Option<thermobed_systems::thermal::Radiation>,
    /// Relative accuracy at which a `Steady` thermal phase stops: the linear solve at
    /// ‖b − A T‖₂ ≤ tolerance ‖b‖₂, with radiation the Newton iteration at a heat imbalance of the
    /// free particles ≤ tolerance × the heat scale of the boundary; with temperature-dependent
    /// links the outer passes stop once the temperatures change by less than
    /// max(tolerance, 1e-9) × (hot − cold). In (0, 0.1]; default 1e-12.
    #[serde(default = "default_solver_tolerance")]
    pub solver_tolerance: f64,
    /// Further registered heat models by name, each with its own RON parameters, e.g.
    /// `{ "volumetric_heating": (power_density: 2e5) }` (see the README, Plug-in heat models).
    #[serde(default)]
    pub models: std::collections::BTreeMap<String, Box<ron::value::RawValue>>,
}

impl HeatSpec {
    /// The heat models the scene turns on, as (registered name, RON parameters): the built-in paths
    /// from their own fields (in [`BUILTIN_MODELS`] order), then `models` by name.
    pub fn enabled_models(&self) -> Result<Vec<(String, String)>, ron::Error> {
        let mut v = Vec::new();
        if let Some(c) = &self.contact_conduction {
            v.push((BUILTIN_MODELS[0].to_string(), ron::to_string(c)?));
        }
        if let Some(g) = &self.gas_gap {
            v.push((BUILTIN_MODELS[1].to_string(), ron::to_string(g)?));
        }
        if let Some(r) = &self.radiation {
            v.push((BUILTIN_MODELS[2].to_string(), ron::to_string(r)?));
        }
        v.extend(self.models.iter().map(|(n, raw)| (n.clone(), raw.get_ron().to_string())));
        Ok(v)
    }

    /// Turn the model `name` off: a built-in's field to `None`, a plug-in out of `models`.
    pub fn disable(&mut self, name: &str) {
        match name {
            "contact_conduction" => self.contact_conduction = None,
            "gas_gap" => self.gas_gap = None,
            "radiation" => self.radiation = None,
            other => {
                self.models.remove(other);
            }
        }
    }

    /// The scenario text that turns the model `name` off ([`HeatSpec::disable`]).
    pub fn disable_text(name: &str) -> String {
        if BUILTIN_MODELS.contains(&name) {
            format!("heat.{name}: None")
        } else {
            format!("heat.models: without \"{name}\"")
        }
    }
}

/// The heat models with a field of their own in `heat` (each is also registered under this name,
/// [`crate::models::ModelRegistry::builtin`]).
pub const BUILTIN_MODELS: [&str; 3] = ["contact_conduction", "gas_gap", "radiation"];

fn default_solver_tolerance() -> f64 {
    1e-12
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
    /// A superellipsoid |x/a|^p + |y/b|^p + |z/c|^p ≤ 1 with semi-axes (a, b, c) [m] along its
    /// body x, y, z axes and exponent p in [2, 4] [-]: 2 is the ellipsoid, larger p more box-like
    /// with rounded edges. Its pairs take the generic convex-shape narrowphase, and the gas-gap
    /// models their equivalent-sphere form.
    Superellipsoid { semi_axes: [f64; 3], exponent: f64 },
}

impl ShapeSpec {
    /// Semi-axes (a, b, c) [m].
    pub fn semi_axes(&self) -> [f64; 3] {
        match *self {
            ShapeSpec::Sphere { radius } => [radius; 3],
            ShapeSpec::Ellipsoid { semi_axes } | ShapeSpec::Superellipsoid { semi_axes, .. } => semi_axes,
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
            ShapeSpec::Superellipsoid { semi_axes, exponent } => Shape::Superellipsoid {
                semi_axes: thermobed_systems::glam::DVec3::from_array(semi_axes),
                exponent: exponent as f32,
            },
            _ => Shape::Ellipsoid { semi_axes: thermobed_systems::glam::DVec3::from_array(self.semi_axes()) },
        }
    }

    /// Radius of the bounding sphere [m].
    pub fn bounding_radius(&self) -> f64 {
        if let ShapeSpec::Superellipsoid { .. } = self {
            return self.shape().bounding_radius();
        }
        self.semi_axes().into_iter().fold(0.0, f64::max)
    }

    /// Volume [m³].
    pub fn volume(&self) -> f64 {
        if let ShapeSpec::Superellipsoid { .. } = self {
            return self.shape().volume();
        }
        let [a, b, c] = self.semi_axes();
        4.0 / 3.0 * std::f64::consts::PI * a * b * c
    }

    /// Diameter of the sphere of equal volume [m].
    pub fn equivalent_diameter(&self) -> f64 {
        if let ShapeSpec::Superellipsoid { .. } = self {
            return 2.0 * self.shape().equivalent_radius();
        }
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
