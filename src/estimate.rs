//! What a run will take, estimated from the scenario before anything is built: the memory of the
//! bed (refused beyond what the machine has free), the steps and an order of the time of each
//! phase that steps, and the size of the recording (refused beyond the free disk space of the
//! output folder). `check` prints them; `run` refuses the same way before it allocates.
//!
//! The figures are measured, not derived, and every line that uses one names it. They are orders:
//! a bed's memory depends on its contacts per particle, its speed on the machine.

use std::path::{Path, PathBuf};

use crate::scenario::{LoadedScenario, Phase, ScenarioError, ShapeSpec, ThermalMethod};

/// Resident memory per particle of a bed of spheres over a whole run [B]: the slope of peak
/// resident memory against bed size of a pour, 988–994 B (`benches/memory.sh out/bench_beds 1000 T
/// spheres pour`, docs/performance.md), the neighbour and contact lists included.
pub const SPHERE_BYTES: f64 = 1000.0;
/// The same for ellipsoids [B]: the settled ellipsoid bed takes about 1.9 KiB per particle
/// (docs/performance.md, `thermobed bench scenarios/bench_ellipsoids.ron`).
pub const ELLIPSOID_BYTES: f64 = 2000.0;
/// What a `Thermal` or `Coupled` phase adds per particle [B] (its heat links, the tessellation):
/// the peak resident memory of 2,000- and 8,000-sphere pours with and without a `Thermal` phase
/// differs by a slope of about 1,350 B per particle (`/usr/bin/time -f %M thermobed run`).
pub const HEAT_BYTES: f64 = 1500.0;
/// The process's own memory before any bed [B] (code, libraries, stacks; about 7 MB,
/// docs/performance.md).
pub const FIXED_BYTES: f64 = 10e6;

/// Mechanics of spheres on one thread [particle-steps/s]: 4.87 M on the settled 6,700-sphere bed
/// (`benches/peers.sh`, docs/performance.md).
pub const SPHERE_RATE: f64 = 5e6;
/// Mechanics of ellipsoids on one thread [particle-steps/s]: 1.43–1.52 M for α = 2 spheroids
/// (`benches/ellipsoids.sh`, docs/performance.md).
pub const ELLIPSOID_RATE: f64 = 1.5e6;
/// A `Coupled` step rebuilds the heat links every step: 16.5 ms per step for 5,000 spheres with
/// radiation (gas gap 11.2, radiation 4.2, contact 0.9, sum 0.2 ms; `cargo bench --bench heat`,
/// docs/performance.md), about 3.3 µs per particle-step on top of the mechanics.
pub const COUPLED_HEAT_SECONDS: f64 = 3.3e-6;
/// Explicit steps of a `Thermal(method: Transient)` phase [particle-steps/s]: 300 steps of the
/// 5,000-sphere bed take 0.113 s besides the link build (`cargo bench --bench heat`).
pub const TRANSIENT_RATE: f64 = 1.3e7;

/// Bytes of the recording per particle and frame: a 1,000-sphere pour of 8,000 steps recorded
/// every 100 steps writes about 18.3 B (printed by `cargo test --release --test recording -- --nocapture
/// the_recording`, which holds the recording within 30 % of this figure).
pub const RECORD_BYTES: f64 = 20.0;

/// Most particles one run builds (the insertion's own limit).
pub const MAX_PARTICLES: u64 = 100_000_000;

/// One phase that steps.
#[derive(Clone, Debug)]
pub struct PhaseEstimate {
    pub index: usize,
    pub name: &'static str,
    /// Steps (at most, for a pour that may settle earlier).
    pub steps: u64,
    /// Whether `steps` is an upper bound (a pour, a transient thermal phase with a tolerance).
    pub at_most: bool,
    /// Estimated wall time on one thread [s].
    pub seconds: f64,
    /// The particle-steps/s figure used, and what it is.
    pub rate: f64,
    pub basis: &'static str,
    /// Frames it records (`output.record_every`).
    pub frames: u64,
}

/// The estimates of a scenario.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// Particles of the bed (the sets' counts, or the data rows of the imported file).
    pub particles: u64,
    /// Where the count comes from.
    pub particles_from: String,
    /// The field the bed comes from (`particles`, `phases[0].Import.file`), for messages.
    pub bed_field: String,
    pub ellipsoids: bool,
    pub heat: bool,
    pub bytes_per_particle: f64,
    pub memory_bytes: f64,
    pub phases: Vec<PhaseEstimate>,
    /// Frames of the recording and its size [B].
    pub frames: u64,
    pub recording_bytes: f64,
}

/// The memory a run may use: the smaller of the system's available memory (`MemAvailable` of
/// `/proc/meminfo`) and what the process's cgroup still allows (`memory.max` less
/// `memory.current`, when limited), with where it comes from.
pub fn memory_limit() -> Option<(f64, String)> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb = |key: &str| -> Option<f64> {
        let l = info.lines().find(|l| l.starts_with(key))?;
        l.split_whitespace().nth(1)?.parse::<f64>().ok().map(|v| v * 1024.0)
    };
    let mut best = match kb("MemAvailable:") {
        Some(a) => (a, "MemAvailable in /proc/meminfo".to_string()),
        None => (kb("MemTotal:")?, "MemTotal in /proc/meminfo".to_string()),
    };
    let read = |p: &str| std::fs::read_to_string(p).ok().and_then(|t| t.trim().parse::<f64>().ok());
    if let (Some(max), Some(cur)) = (read("/sys/fs/cgroup/memory.max"), read("/sys/fs/cgroup/memory.current")) {
        if max - cur < best.0 {
            best = ((max - cur).max(0.0), "the cgroup's memory.max less memory.current".to_string());
        }
    }
    Some(best)
}

/// Free space [B] of the file system that `dir` (or its nearest existing ancestor) is on.
pub fn free_disk_bytes(dir: &Path) -> Option<(f64, PathBuf)> {
    let existing = dir.ancestors().find(|a| !a.as_os_str().is_empty() && a.exists()).unwrap_or(Path::new("."));
    let c = std::ffi::CString::new(existing.as_os_str().as_encoded_bytes()).ok()?;
    let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path and `st` a writable statvfs.
    if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
        return None;
    }
    Some((st.f_bavail as f64 * st.f_frsize as f64, existing.to_path_buf()))
}

/// [`count_packing_lines`], counted once per file and version: `thermobed run` estimates before it
/// touches the output folder and the run estimates again before it builds the bed (it is also the
/// library's entry point), and each count is a pass over the whole file. A file whose size or
/// modification time has changed is counted again.
fn packing_lines(path: &Path) -> Option<(u64, bool)> {
    type Counted = (PathBuf, u64, std::time::SystemTime, (u64, bool));
    static COUNTED: std::sync::Mutex<Vec<Counted>> = std::sync::Mutex::new(Vec::new());
    let meta = std::fs::metadata(path).ok()?;
    let (Ok(modified), Ok(full)) = (meta.modified(), std::fs::canonicalize(path)) else {
        return count_packing_lines(path);
    };
    let len = meta.len();
    let known = |c: &Counted| c.0 == full && c.1 == len && c.2 == modified;
    if let Some(c) = COUNTED.lock().ok().and_then(|v| v.iter().find(|c| known(c)).map(|c| c.3)) {
        return Some(c);
    }
    let counted = count_packing_lines(path)?;
    if let Ok(mut v) = COUNTED.lock() {
        v.retain(|c| c.0 != full);
        if v.len() >= 16 {
            v.remove(0);
        }
        v.push((full, len, modified, counted));
    }
    Some(counted)
}

/// Non-empty lines of a packing file that are not comments: at least its data rows. `None` if
/// it cannot be read (the run reports that). Also whether a row has more than five columns
/// (ellipsoids), from the first thousand rows.
fn count_packing_lines(path: &Path) -> Option<(u64, bool)> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).ok()?;
    let (mut n, mut wide) = (0u64, false);
    // Whole lines of a block of the file; the last, unfinished one is carried into the next block.
    let mut buf = vec![0u8; 1 << 20];
    let mut carry: Vec<u8> = Vec::new();
    let mut line = |l: &[u8]| {
        let t = match std::str::from_utf8(l) {
            Ok(t) => std::borrow::Cow::Borrowed(t),
            Err(_) => String::from_utf8_lossy(l),
        };
        let t = t.trim();
        if t.is_empty() || t.starts_with('#') {
            return;
        }
        n += 1;
        if n <= 1000 && t.split(|c: char| c.is_whitespace() || c == ',').filter(|w| !w.is_empty()).count() > 5 {
            wide = true;
        }
    };
    loop {
        let got = match f.read(&mut buf) {
            Ok(0) => break,
            Ok(k) => k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => return None,
        };
        let mut block = &buf[..got];
        if !carry.is_empty() {
            let Some(e) = block.iter().position(|&c| c == b'\n') else {
                carry.extend_from_slice(block);
                continue;
            };
            carry.extend_from_slice(&block[..e]);
            line(&carry);
            carry.clear();
            block = &block[e + 1..];
        }
        let mut lines = block.split(|&c| c == b'\n');
        let last = lines.next_back().unwrap_or(&[]);
        for l in lines {
            line(l);
        }
        carry.extend_from_slice(last);
    }
    if !carry.is_empty() {
        line(&carry);
    }
    Some((n, wide))
}

/// Estimate what the scenario's run takes.
pub fn estimate(ls: &LoadedScenario) -> Estimate {
    let s = &ls.scenario;
    let mut particles: u64 = s.particles.iter().fold(0u64, |a, p| a.saturating_add(p.count as u64));
    let mut particles_from = "the counts of `particles`".to_string();
    let mut bed_field = "particles".to_string();
    let mut ellipsoids = s.particles.iter().any(|p| p.count > 0 && !matches!(p.shape, ShapeSpec::Sphere { .. }));
    for (k, ph) in s.phases.iter().enumerate() {
        match ph {
            Phase::Pack { .. } => break,
            Phase::Import { file, .. } => {
                let path = ls.resolve(file);
                if let Some((n, wide)) = packing_lines(&path) {
                    particles = n;
                    ellipsoids = wide;
                    particles_from = format!("the {n} data lines of {}", path.display());
                }
                bed_field = format!("phases[{k}].Import.file");
                break;
            }
            _ => {}
        }
    }
    let heat = s.heat.is_some() && s.phases.iter().any(|p| matches!(p, Phase::Thermal { .. } | Phase::Coupled { .. }));
    let bytes_per_particle =
        if ellipsoids { ELLIPSOID_BYTES } else { SPHERE_BYTES } + if heat { HEAT_BYTES } else { 0.0 };
    let memory_bytes = FIXED_BYTES + particles as f64 * bytes_per_particle;
    let (mech_rate, mech_basis) = if ellipsoids {
        (ELLIPSOID_RATE, "ellipsoid mechanics, one thread")
    } else {
        (SPHERE_RATE, "sphere mechanics, one thread")
    };
    let every = s.output.record_every.max(1);
    let n = particles.max(1) as f64;
    let mut phases = Vec::new();
    for (k, ph) in s.phases.iter().enumerate() {
        let (steps, at_most, rate, basis, records) = match ph {
            Phase::Pack { settle, .. } => (settle.max_steps, true, mech_rate, mech_basis, true),
            Phase::Run { steps } => (*steps, false, mech_rate, mech_basis, true),
            Phase::Coupled { steps } => {
                let rate = 1.0 / (1.0 / mech_rate + COUPLED_HEAT_SECONDS);
                (*steps, false, rate, "mechanics with the heat links rebuilt every step, one thread", true)
            }
            Phase::Thermal { method: ThermalMethod::Transient { steps, tolerance, .. }, .. } => {
                (*steps, *tolerance > 0.0, TRANSIENT_RATE, "explicit thermal steps, one thread", false)
            }
            _ => continue,
        };
        phases.push(PhaseEstimate {
            index: k,
            name: crate::phases::of(ph).name(),
            steps,
            at_most,
            seconds: steps as f64 * n / rate,
            rate,
            basis,
            frames: if records { steps / every } else { 0 },
        });
    }
    // Besides the frames every `record_every` steps: one at the end of each phase and of the run.
    let frames = phases.iter().fold(0u64, |a, p| a.saturating_add(p.frames)).saturating_add(s.phases.len() as u64 + 1);
    let recording_bytes = frames as f64 * particles as f64 * RECORD_BYTES;
    Estimate {
        particles,
        particles_from,
        bed_field,
        ellipsoids,
        heat,
        bytes_per_particle,
        memory_bytes,
        phases,
        frames,
        recording_bytes,
    }
}

/// `1.2 GB`, `340 MB`, `5.3 TB`.
pub fn bytes(b: f64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else {
        format!("{v:.1} {}", units[u])
    }
}

/// An order of magnitude of a duration: `of order 10^3 s (tens of minutes)`.
pub fn order_of_time(seconds: f64) -> String {
    if !(seconds > 0.0) || !seconds.is_finite() {
        return "under a second".to_string();
    }
    let e = seconds.log10().round() as i64;
    let words = match seconds {
        t if t < 1.0 => "under a second".to_string(),
        t if t < 60.0 => "seconds".to_string(),
        t if t < 600.0 => "minutes".to_string(),
        t if t < 3600.0 => "tens of minutes".to_string(),
        t if t < 86400.0 => "hours".to_string(),
        t if t < 86400.0 * 365.0 => "days".to_string(),
        t => format!("about 10^{} years", (t / (86400.0 * 365.0)).log10().round() as i64),
    };
    format!("of order 10^{e} s ({words})")
}

impl Estimate {
    /// The lines `check` prints.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![format!(
            "estimate: memory about {} ({} particles from {} × about {:.0} B per particle{}, plus {}): from measured \
             beds (docs/scenarios.md, Estimates)",
            bytes(self.memory_bytes),
            self.particles,
            self.particles_from,
            self.bytes_per_particle,
            match (self.ellipsoids, self.heat) {
                (false, false) => " for spheres, neighbour and contact lists included",
                (true, false) => " for ellipsoids, neighbour and contact lists included",
                (false, true) => " for spheres with heat links",
                (true, true) => " for ellipsoids with heat links",
            },
            bytes(FIXED_BYTES)
        )];
        for p in &self.phases {
            out.push(format!(
                "estimate: phases[{}] {}: {}{} steps × {} particles: {} at about {:.1e} particle-steps/s ({})",
                p.index,
                p.name,
                if p.at_most { "at most " } else { "" },
                p.steps,
                self.particles,
                order_of_time(p.seconds),
                p.rate,
                p.basis
            ));
        }
        let up_to = self.phases.iter().any(|p| p.at_most && p.frames > 0);
        out.push(format!(
            "estimate: recording bed.rrd {}about {} ({} frames × {} particles × about {RECORD_BYTES:.0} B; `run --no-record` writes none)",
            if up_to { "up to " } else { "" },
            bytes(self.recording_bytes),
            self.frames,
            self.particles
        ));
        out
    }
}

/// Refuse a bed of more than [`MAX_PARTICLES`], or one whose memory estimate exceeds the memory
/// the machine has free ([`memory_limit`]).
pub fn check_memory(ls: &LoadedScenario, e: &Estimate) -> Result<(), ScenarioError> {
    if e.particles > MAX_PARTICLES {
        return Err(ls.error_at(
            &e.bed_field,
            format_args!(
                "{} particles (from {}) is more than one run builds (10^8; they would need about {} of memory); \
                 split the bed or use larger particles",
                e.particles,
                e.particles_from,
                bytes(e.memory_bytes)
            ),
        ));
    }
    if let Some((limit, from)) = memory_limit() {
        if e.memory_bytes > limit {
            return Err(ls.error_at(
                &e.bed_field,
                format_args!(
                    "the run needs about {} of memory ({} particles × about {:.0} B per particle, plus {}) and this machine \
                     has {} free ({from}); reduce the particle count or run on a larger machine",
                    bytes(e.memory_bytes),
                    e.particles,
                    e.bytes_per_particle,
                    bytes(FIXED_BYTES),
                    bytes(limit)
                ),
            ));
        }
    }
    Ok(())
}

/// Refuse a recording whose estimate exceeds the free space of the file system of `out_dir`.
pub fn check_recording(ls: &LoadedScenario, e: &Estimate, out_dir: &Path) -> Result<(), ScenarioError> {
    let Some((free, _)) = free_disk_bytes(out_dir) else { return Ok(()) };
    if e.recording_bytes > free {
        return Err(ls.error_at(
            "output.record_every",
            format_args!(
                "the recording bed.rrd would take about {} ({} frames × {} particles × about {RECORD_BYTES:.0} B) and the file \
                 system of {} has {} free; record less often (a larger `output.record_every`) or run with --no-record",
                bytes(e.recording_bytes),
                e.frames,
                e.particles,
                out_dir.display(),
                bytes(free)
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A packing counted once is counted again after it changes, and a second count of an
    /// unchanged file gives the same answer.
    #[test]
    fn a_changed_packing_file_is_counted_again() {
        let dir = std::env::temp_dir().join(format!("thermobed-estimate-lines-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("packing.txt");
        let rows = |n: usize, wide: bool| {
            let mut t = String::from("# id x y z radius\n");
            for k in 0..n {
                if wide {
                    t += &format!("{k} 0.1 0.2 0.3 0.002 0.001 0.001 1 0 0 0\n");
                } else {
                    t += &format!("{k} 0.1 0.2 0.3 0.001\n");
                }
            }
            t
        };
        std::fs::write(&file, rows(3, false)).unwrap();
        assert_eq!(packing_lines(&file), Some((3, false)));
        assert_eq!(packing_lines(&file), Some((3, false)));
        std::fs::write(&file, rows(5, true)).unwrap();
        assert_eq!(packing_lines(&file), Some((5, true)));
        assert_eq!(packing_lines(&file), count_packing_lines(&file));
        std::fs::remove_file(&file).unwrap();
        assert_eq!(packing_lines(&file), None);
        std::fs::remove_dir(&dir).ok();
    }
}
