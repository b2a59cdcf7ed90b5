//! Shared helpers of the physics integration tests: scenario text, analytic Hertz values computed
//! here from first principles (never from the crate), and read-outs of the ECS state.
#![allow(dead_code)]

use std::path::PathBuf;

use thermobed::scenario::{self, LoadedScenario, Scenario};
use thermobed::systems::bevy_ecs::world::World;
use thermobed::systems::components::{ParticleIndex, Pose, Shape, Velocity};
use thermobed::systems::prelude::{DQuat, DVec3};

/// A material of the tests.
#[derive(Clone, Copy, Debug)]
pub struct Mat {
    pub density: f64,
    pub youngs: f64,
    pub poisson: f64,
}

/// Softened glass of the quickstart scenario.
pub const SOFT_GLASS: Mat = Mat { density: 2500.0, youngs: 5e7, poisson: 0.3 };
/// Real glass.
pub const STIFF_GLASS: Mat = Mat { density: 2500.0, youngs: 7e10, poisson: 0.25 };

/// Options of a generated scenario.
#[derive(Clone, Debug)]
pub struct ScenarioOpts {
    pub name: String,
    pub seed: u64,
    pub size: [f64; 3],
    pub lid: bool,
    pub gravity: [f64; 3],
    pub mat: Mat,
    /// RON text of the damping, e.g. `Restitution(0.3)` or `Coefficient(0.0)`.
    pub damping: String,
    pub friction: f64,
    pub rolling_friction: f64,
    pub record_gap: f64,
    /// (radius, count) of each particle set.
    pub sets: Vec<(f64, usize)>,
    /// RON text of the phases.
    pub phases: String,
    /// RON text of the time step.
    pub time_step: String,
}

impl Default for ScenarioOpts {
    fn default() -> Self {
        ScenarioOpts {
            name: "test".into(),
            seed: 1,
            size: [0.05, 0.05, 0.05],
            lid: false,
            gravity: [0.0, 0.0, -9.81],
            mat: SOFT_GLASS,
            damping: "Restitution(0.3)".into(),
            friction: 0.5,
            rolling_friction: 0.0,
            record_gap: 0.0,
            sets: vec![],
            phases: "[]".into(),
            time_step: "Auto(fraction: 0.2)".into(),
        }
    }
}

/// RON text of a scenario.
pub fn scenario_text(o: &ScenarioOpts) -> String {
    let sets: Vec<String> = o
        .sets
        .iter()
        .map(|(r, n)| format!("(material: \"m\", shape: Sphere(radius: {r:?}), count: {n}, temperature: 300.0)"))
        .collect();
    format!(
        "Scenario(
    name: \"{name}\",
    seed: {seed},
    domain: (size: ({:?}, {:?}, {:?}), periodic: (true, true), lid: {lid}),
    gravity: ({:?}, {:?}, {:?}),
    materials: [(name: \"m\", density: {:?}, youngs_modulus: {:?}, poisson_ratio: {:?})],
    contact: (damping: {damping}, friction: {:?}, rolling_friction: {:?}),
    time_step: {ts},
    neighbor: (skin: 0.25, record_gap: {:?}),
    particles: [{sets}],
    phases: {phases},
)
",
        o.size[0],
        o.size[1],
        o.size[2],
        o.gravity[0],
        o.gravity[1],
        o.gravity[2],
        o.mat.density,
        o.mat.youngs,
        o.mat.poisson,
        o.friction,
        o.rolling_friction,
        o.record_gap,
        name = o.name,
        seed = o.seed,
        lid = o.lid,
        damping = o.damping,
        ts = o.time_step,
        sets = sets.join(", "),
        phases = o.phases,
    )
}

/// Parse (no validation: hand-built worlds have no phases).
pub fn parse(o: &ScenarioOpts) -> Scenario {
    scenario::parse(&scenario_text(o), &o.name)
        .unwrap_or_else(|e| panic!("scenario does not parse: {e}\n{}", scenario_text(o)))
}

/// Write the scenario into a fresh temporary folder and load (parse + validate) it.
pub fn load(o: &ScenarioOpts) -> LoadedScenario {
    let dir = temp_dir(&o.name);
    let path = dir.join(format!("{}.ron", o.name));
    std::fs::write(&path, scenario_text(o)).unwrap();
    let ls = scenario::load(&path).unwrap_or_else(|e| panic!("scenario does not load: {e}"));
    // Loaded into memory; the tests' scenarios reference no other files.
    let _ = std::fs::remove_dir_all(&dir);
    ls
}

/// A fresh folder under the system temporary folder.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("thermobed-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

// ---------------------------------------------------------------------------------------------
// Analytic values, derived here.

/// Mass of a sphere [kg].
pub fn sphere_mass(r: f64, rho: f64) -> f64 {
    rho * 4.0 / 3.0 * std::f64::consts::PI * r * r * r
}

/// Effective modulus of two bodies of the same material: E* = E / (2(1−ν²)).
pub fn e_star_same(m: &Mat) -> f64 {
    m.youngs / (2.0 * (1.0 - m.poisson * m.poisson))
}

/// Composite Simpson rule on [a, b] with `n` (even) intervals.
pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let n = n + n % 2;
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for k in 1..n {
        s += f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// The Hertz contact-time constant 2 ∫₀¹ (1 − x^{5/2})^{-1/2} dx, by quadrature after x = 1 − u²
/// (which removes the inverse-square-root singularity at x = 1).
pub fn hertz_time_constant() -> f64 {
    let f = |u: f64| {
        if u == 0.0 {
            // 1 − (1 − u²)^{5/2} ≈ (5/2) u²
            2.0 / 2.5f64.sqrt()
        } else {
            let x = 1.0 - u * u;
            2.0 * u / (1.0 - x.powf(2.5)).sqrt()
        }
    };
    2.0 * simpson(f, 0.0, 1.0, 20_000)
}

/// Hertz maximum overlap of an undamped collision at approach speed `v`:
/// δ_max = (15 m* v² / (16 E* √R*))^{2/5} (energy balance ½ m* v² = (8/15) E* √R* δ^{5/2}).
pub fn hertz_delta_max(m_eff: f64, r_eff: f64, e_star: f64, v: f64) -> f64 {
    (15.0 * m_eff * v * v / (16.0 * e_star * r_eff.sqrt())).powf(0.4)
}

/// Hertz static overlap under a load F: F = (4/3) E* √R δ^{3/2}.
pub fn hertz_static_overlap(force: f64, r_eff: f64, e_star: f64) -> f64 {
    (3.0 * force / (4.0 * e_star * r_eff.sqrt())).powf(2.0 / 3.0)
}

// ---------------------------------------------------------------------------------------------
// Read-outs.

/// State of one particle.
#[derive(Clone, Copy, Debug)]
pub struct P {
    pub index: u32,
    pub position: DVec3,
    pub orientation: DQuat,
    pub linear: DVec3,
    pub angular: DVec3,
    pub radius: f64,
}

/// All particles, sorted by dense index.
pub fn particles(world: &mut World) -> Vec<P> {
    let mut v: Vec<P> = world
        .query::<(&ParticleIndex, &Pose, &Velocity, &Shape)>()
        .iter(world)
        .map(|(i, p, v, s)| P {
            index: i.0,
            position: p.position,
            orientation: p.orientation,
            linear: v.linear,
            angular: v.angular,
            radius: s.bounding_radius(),
        })
        .collect();
    v.sort_by_key(|p| p.index);
    v
}

/// Minimum image along x and y of a periodic box.
pub fn min_image(mut d: DVec3, size: [f64; 3]) -> DVec3 {
    d.x -= size[0] * (d.x / size[0]).round();
    d.y -= size[1] * (d.y / size[1]).round();
    d
}

/// Touching pairs of spheres (from positions, brute force over minimum images): (i, j, overlap).
pub fn touching_pairs(ps: &[P], size: [f64; 3]) -> Vec<(usize, usize, f64)> {
    // Cell grid on x, y (periodic) and z so that this stays O(N) for the larger beds.
    let rmax = ps.iter().map(|p| p.radius).fold(0.0, f64::max);
    let cell = 2.0 * rmax;
    let nx = ((size[0] / cell).floor() as usize).max(1);
    let ny = ((size[1] / cell).floor() as usize).max(1);
    let zmin = ps.iter().map(|p| p.position.z).fold(f64::INFINITY, f64::min);
    let zmax = ps.iter().map(|p| p.position.z).fold(f64::NEG_INFINITY, f64::max);
    let nz = (((zmax - zmin) / cell).floor() as usize + 1).max(1);
    let cx = |x: f64| (((x / size[0]) * nx as f64).floor() as i64).rem_euclid(nx as i64) as usize;
    let cy = |y: f64| (((y / size[1]) * ny as f64).floor() as i64).rem_euclid(ny as i64) as usize;
    let cz = |z: f64| (((z - zmin) / cell).floor() as usize).min(nz - 1);
    let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * ny * nz];
    for (k, p) in ps.iter().enumerate() {
        grid[(cz(p.position.z) * ny + cy(p.position.y)) * nx + cx(p.position.x)].push(k);
    }
    let mut out = Vec::new();
    for (a, p) in ps.iter().enumerate() {
        let (x0, y0, z0) = (cx(p.position.x) as i64, cy(p.position.y) as i64, cz(p.position.z) as i64);
        let mut seen: Vec<usize> = Vec::new();
        for dz in -1i64..=1 {
            let z = z0 + dz;
            if z < 0 || z >= nz as i64 {
                continue;
            }
            for dy in -1i64..=1 {
                let y = (y0 + dy).rem_euclid(ny as i64);
                for dx in -1i64..=1 {
                    let x = (x0 + dx).rem_euclid(nx as i64);
                    let c = (z as usize * ny + y as usize) * nx + x as usize;
                    if seen.contains(&c) {
                        continue;
                    }
                    seen.push(c);
                    for &b in &grid[c] {
                        if b <= a {
                            continue;
                        }
                        let d = min_image(ps[b].position - p.position, size).length();
                        let ov = p.radius + ps[b].radius - d;
                        if ov > 0.0 {
                            out.push((a, b, ov));
                        }
                    }
                }
            }
        }
    }
    out
}

/// Spawn one particle of material 0 at 300 K with density `density` [kg/m³] (the tests' material
/// `m`), pose (x, q) and velocity (v, ω).
#[allow(dead_code)]
pub fn spawn_body(
    sim: &mut thermobed::sim::Simulation,
    shape: Shape,
    density: f64,
    x: DVec3,
    q: DQuat,
    v: DVec3,
    w: DVec3,
) -> thermobed::systems::bevy_ecs::entity::Entity {
    thermobed::systems::bodies::spawn_particle(
        &mut sim.world,
        shape,
        Pose { position: x, orientation: q },
        Velocity { linear: v, angular: w },
        0,
        density,
        300.0,
    )
}

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
pub struct Rng(pub u64);
impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [−1, 1).
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// Start `cmd` with its output captured and return it once `ready` exists (at most 60 s) and two
/// more seconds have passed: a run under way, for the tests that interrupt one.
pub fn start_when_ready(cmd: &mut std::process::Command, ready: &std::path::Path) -> std::process::Child {
    let child = cmd.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped()).spawn().unwrap();
    let start = std::time::Instant::now();
    while !ready.exists() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    std::thread::sleep(std::time::Duration::from_secs(2));
    child
}

/// A CSV file (`sweep.csv`) as its header and rows of fields; quoted fields may hold commas and
/// doubled quotes, no field spans lines.
pub fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().map(split_csv);
    let header = lines.next().unwrap();
    (header, lines.collect())
}

/// One CSV line as fields.
pub fn split_csv(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                out.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(String::new()),
            _ => out.last_mut().unwrap().push(c),
        }
    }
    out
}

/// Run `f` in a rayon pool of `threads` workers.
pub fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

/// Write the text into a fresh folder and load it (parse + validate); the folder is returned too.
pub fn load_text(name: &str, text: &str) -> (LoadedScenario, PathBuf) {
    let dir = temp_dir(name);
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    let ls = thermobed::scenario::load(&path).unwrap_or_else(|e| panic!("scenario does not load: {e}\n{text}"));
    (ls, dir)
}

/// State of every particle, sorted by index.
pub fn bed(sim: &mut thermobed::sim::Simulation) -> Vec<(u32, Pose, Velocity, Shape)> {
    let mut v: Vec<_> = sim
        .world
        .query::<(&ParticleIndex, &Pose, &Velocity, &Shape)>()
        .iter(&sim.world)
        .map(|(i, p, v, s)| (i.0, *p, *v, *s))
        .collect();
    v.sort_by_key(|r| r.0);
    v
}
