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
    #[serde(default)]
    pub output: OutputSpec,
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
}

fn one() -> f64 {
    1.0
}

/// The mechanical time step.
#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// Verlet skin as a fraction of the smallest particle diameter. Default 0.25.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// Near (non-touching) pairs out to this surface gap [m] are recorded in the contact list for
    /// paths that act across gaps. Default 0 (touching pairs only, plus the van der Waals range).
    #[serde(default)]
    pub record_gap: f64,
}

fn default_skin() -> f64 {
    0.25
}

impl Default for NeighborSpec {
    fn default() -> Self {
        NeighborSpec { skin: default_skin(), record_gap: 0.0 }
    }
}

/// Particle shape as given in a scenario.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// A sphere of radius [m].
    Sphere { radius: f64 },
}

/// A set of identical particles for the `Pack` phase.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSet {
    pub material: String,
    pub shape: ShapeSpec,
    /// Number of particles.
    pub count: usize,
    /// Initial temperature [K]. Default 300.
    #[serde(default = "default_temperature")]
    pub temperature: f64,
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
    /// Write the packing as `id x y z radius` into the output folder.
    Export { file: PathBuf },
}

/// Output settings.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Bed statistics every this many steps. Default 100.
    #[serde(default = "default_check_every")]
    pub observe_every: u64,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec { observe_every: default_check_every() }
    }
}

/// A scenario error, with where it is.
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
}

/// Parse RON text; errors carry `file:line:column`.
pub fn parse(text: &str, file: &str) -> Result<Scenario, ScenarioError> {
    ron::Options::default().from_str::<Scenario>(text).map_err(|e| {
        ScenarioError(format!("{file}:{}:{}: {}", e.span.start.line, e.span.start.col, e.code))
    })
}

/// Read, parse and validate a scenario file.
pub fn load(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| ScenarioError(format!("{}: cannot read scenario file: {e}", path.display())))?;
    let file = path.display().to_string();
    let scenario = parse(&text, &file)?;
    validate(&scenario).map_err(|e| ScenarioError(format!("{file}: {e}")))?;
    let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    Ok(LoadedScenario { scenario, path: path.to_path_buf(), base_dir })
}

fn check(ok: bool, field: &str, msg: impl std::fmt::Display) -> Result<(), String> {
    if ok {
        Ok(())
    } else {
        Err(format!("{field}: {msg}"))
    }
}

fn positive(v: f64, field: &str) -> Result<(), String> {
    check(v.is_finite() && v > 0.0, field, format_args!("must be a positive number, got {v}"))
}

fn non_negative(v: f64, field: &str) -> Result<(), String> {
    check(v.is_finite() && v >= 0.0, field, format_args!("must be zero or positive, got {v}"))
}

/// Check values that the RON types cannot: ranges, names, consistency. Errors name the field path.
pub fn validate(s: &Scenario) -> Result<(), String> {
    check(!s.name.trim().is_empty(), "name", "must not be empty")?;
    check(
        !s.name.contains(['/', '\\']) && s.name != "." && s.name != "..",
        "name",
        "must not contain path separators (it names the output folder)",
    )?;
    for (k, v) in s.domain.size.iter().enumerate() {
        positive(*v, &format!("domain.size[{k}]"))?;
    }
    for (k, g) in s.gravity.iter().enumerate() {
        check(g.is_finite(), &format!("gravity[{k}]"), "must be finite")?;
    }
    check(!s.materials.is_empty(), "materials", "at least one material is needed")?;
    for (k, m) in s.materials.iter().enumerate() {
        let f = format!("materials[{k}]");
        check(!m.name.is_empty(), &format!("{f}.name"), "must not be empty")?;
        check(
            !s.materials[..k].iter().any(|o| o.name == m.name),
            &format!("{f}.name"),
            format_args!("material \"{}\" is defined twice", m.name),
        )?;
        positive(m.density, &format!("{f}.density"))?;
        positive(m.youngs_modulus, &format!("{f}.youngs_modulus"))?;
        check(
            m.poisson_ratio.is_finite() && (0.0..0.5).contains(&m.poisson_ratio),
            &format!("{f}.poisson_ratio"),
            format_args!("must be in [0, 0.5), got {}", m.poisson_ratio),
        )?;
    }
    let known = |name: &str, field: &str| -> Result<(), String> {
        let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
        check(names.contains(&name), field, format_args!("unknown material \"{name}\" (defined: {})", names.join(", ")))
    };
    if let Some(w) = &s.wall_material {
        known(w, "wall_material")?;
    }
    match s.contact.damping {
        Damping::Restitution(e) => check(
            e.is_finite() && e > 0.0 && e <= 1.0,
            "contact.damping.Restitution",
            format_args!("must be in (0, 1], got {e}"),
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
            format_args!("must be in (0, 1], got {fraction}"),
        )?,
        TimeStepSpec::Fixed(dt) => positive(dt, "time_step.Fixed")?,
    }
    positive(s.neighbor.skin, "neighbor.skin")?;
    non_negative(s.neighbor.record_gap, "neighbor.record_gap")?;
    for (k, p) in s.particles.iter().enumerate() {
        let f = format!("particles[{k}]");
        known(&p.material, &format!("{f}.material"))?;
        match p.shape {
            ShapeSpec::Sphere { radius } => positive(radius, &format!("{f}.shape.Sphere.radius"))?,
        }
        positive(p.temperature, &format!("{f}.temperature"))?;
    }
    check(!s.phases.is_empty(), "phases", "at least one phase is needed")?;
    let mut has_bed = false;
    for (k, ph) in s.phases.iter().enumerate() {
        let f = format!("phases[{k}]");
        match ph {
            Phase::Pack { region, velocity, settle } => {
                check(!has_bed, &f, "Pack: the bed already exists (only one Pack or Import per scenario)")?;
                let total: usize = s.particles.iter().map(|p| p.count).sum();
                check(total > 0, &format!("{f}.Pack"), "there are zero particles to insert (particles: [...] is empty or all counts are 0)")?;
                if let Some(r) = region {
                    for a in 0..3 {
                        check(
                            r.min[a].is_finite() && r.max[a].is_finite() && r.min[a] < r.max[a],
                            &format!("{f}.Pack.region"),
                            format_args!("min[{a}] must be below max[{a}]"),
                        )?;
                        check(
                            r.min[a] >= 0.0 && (r.max[a] <= s.domain.size[a] || (a == 2 && !s.domain.lid)),
                            &format!("{f}.Pack.region"),
                            "must lie inside the box (above the lid is allowed only without a lid)",
                        )?;
                    }
                }
                for (a, v) in velocity.iter().enumerate() {
                    check(v.is_finite(), &format!("{f}.Pack.velocity[{a}]"), "must be finite")?;
                }
                check(settle.max_steps > 0, &format!("{f}.Pack.settle.max_steps"), "must be at least 1")?;
                check(settle.check_every > 0, &format!("{f}.Pack.settle.check_every"), "must be at least 1")?;
                positive(settle.kinetic_energy_ratio, &format!("{f}.Pack.settle.kinetic_energy_ratio"))?;
                has_bed = true;
            }
            Phase::Import { material, temperature, .. } => {
                check(!has_bed, &f, "Import: the bed already exists (only one Pack or Import per scenario)")?;
                known(material, &format!("{f}.Import.material"))?;
                positive(*temperature, &format!("{f}.Import.temperature"))?;
                has_bed = true;
            }
            Phase::Run { .. } | Phase::Export { .. } => {
                check(has_bed, &f, "needs a bed: put a Pack or Import phase before it")?;
            }
        }
    }
    check(s.output.observe_every > 0, "output.observe_every", "must be at least 1")?;
    Ok(())
}
