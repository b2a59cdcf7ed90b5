//! Mutants of every shipped scenario (`scenarios/**/*.ron`) and of the good input files
//! (`tests/inputs/good/*.ron`) through the in-process `check` (`thermobed::cli::check`, what
//! `thermobed check` runs): token deletions, duplications and swaps, numbers replaced by extreme
//! ones (1e308, -0, NaN, inf, 0, huge counts), words replaced by others of the file, truncations.
//! A fixed seed (xorshift64*), so every run makes the same mutants.
//!
//! Passes when no mutant panics (caught with `catch_unwind`) or aborts the process, and every
//! error is located: a `ScenarioError` that names the file and gives a line:column or a field
//! path. Prints the counts: mutants, accepted, rejected by kind. Memory is guarded by `check`
//! itself (a bed beyond the machine's memory is refused before anything is allocated), which a
//! mutant of a huge count exercises.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use thermobed::models::ModelRegistry;
use thermobed::scenario::ErrorKind;

/// Mutants per run, and the seed (`THERMOBED_FUZZ_MUTANTS` and `THERMOBED_FUZZ_SEED` override them
/// to explore further by hand).
const MUTANTS: usize = 20_000;
const SEED: u64 = 0x7e57_f00d_2545_f491;

fn setting(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// xorshift64* (Vigna 2016).
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed.max(1))
    }
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// A token of RON text: a word (identifier or number), a string, one punctuation character, or a
/// run of white space and comments.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Word,
    Number,
    Str,
    Punct,
    Space,
}

fn tokens(text: &str) -> Vec<(Kind, &str)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let start = i;
        let c = b[i];
        let kind = if c.is_ascii_whitespace() || text[i..].starts_with("//") {
            while i < b.len() {
                if b[i].is_ascii_whitespace() {
                    i += 1;
                } else if text[i..].starts_with("//") {
                    while i < b.len() && b[i] != b'\n' {
                        i += 1;
                    }
                } else {
                    break;
                }
            }
            Kind::Space
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i = (i + 1).min(b.len());
            Kind::Str
        } else if c.is_ascii_digit() || ((c == b'-' || c == b'+') && b.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            i += 1;
            while i < b.len()
                && (b[i].is_ascii_alphanumeric() || b[i] == b'.' || b[i] == b'_' || {
                    (b[i] == b'-' || b[i] == b'+') && matches!(b[i - 1], b'e' | b'E')
                })
            {
                i += 1;
            }
            Kind::Number
        } else if c.is_ascii_alphabetic() || c == b'_' {
            while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                i += 1;
            }
            Kind::Word
        } else {
            i += text[i..].chars().next().map_or(1, char::len_utf8);
            Kind::Punct
        };
        out.push((kind, &text[start..i]));
    }
    out
}

/// Replacements of an integer.
const INTEGERS: &[&str] = &[
    "0",
    "-1",
    "1",
    "-0",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "4294967296",
    "99999999999",
    "100000000",
    "100000001",
    "1000000000",
    "1000000000000",
    "0x10",
    "1_000",
    "1e3",
];

/// Replacements of a number, whatever its type.
const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-308",
    "1e400",
    "-0",
    "-0.0",
    "0",
    "0.0",
    "NaN",
    "inf",
    "-inf",
    "-1",
    "1",
    "18446744073709551615",
    "18446744073709551616",
    "4294967296",
    "99999999999",
    "100000000",
    "1000000000",
    "1e20",
    "5e-324",
    "0x10",
    "1_000",
    "1.",
    ".5",
];

const WORDS: &[&str] = &["Some", "None", "true", "false", "Auto", "Fixed", "Sphere", "Pack", "Thermal", "Coupled", "x"];

/// One mutant of `text`: one or two mutations, a third of them numbers made extreme.
fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut t: Vec<String> = tokens(text).into_iter().map(|(_, s)| s.to_string()).collect();
    let kinds: Vec<Kind> = tokens(text).into_iter().map(|(k, _)| k).collect();
    let mut kinds = kinds;
    let solid: Vec<usize> = (0..t.len()).filter(|&i| kinds[i] != Kind::Space).collect();
    if solid.is_empty() {
        return String::new();
    }
    let words: Vec<String> = t.iter().zip(&kinds).filter(|(_, k)| **k == Kind::Word).map(|(s, _)| s.clone()).collect();
    let mut truncate = None;
    for _ in 0..1 + rng.below(2) {
        let i = solid[rng.below(solid.len())];
        match rng.below(20) {
            0 | 1 => t[i].clear(),
            2 | 3 => {
                let d = t[i].clone();
                t[i] += &d;
            }
            4 | 5 => {
                let j = solid[rng.below(solid.len())];
                t.swap(i, j);
                kinds.swap(i, j);
            }
            6..=12 => {
                // A number, or the number nearest after i, becomes an extreme (mostly one of its
                // own type, so that the mutant gets past the parser).
                if let Some(j) = (i..t.len()).chain(0..i).find(|&j| kinds[j] == Kind::Number) {
                    let integer = !t[j].contains(['.', 'e', 'E']);
                    t[j] = if integer && rng.below(4) != 0 {
                        INTEGERS[rng.below(INTEGERS.len())].to_string()
                    } else {
                        EXTREMES[rng.below(EXTREMES.len())].to_string()
                    };
                }
            }
            13 | 14 => {
                if let Some(j) = (i..t.len()).chain(0..i).find(|&j| kinds[j] == Kind::Word) {
                    t[j] = if rng.below(2) == 0 && !words.is_empty() {
                        words[rng.below(words.len())].clone()
                    } else {
                        WORDS[rng.below(WORDS.len())].to_string()
                    };
                }
            }
            15 => {
                let p = ["(", ")", "[", "]", ",", ":", "\"", "{", "}", "//", "/*", "r#\"", "\u{0}", "é"];
                t[i] = format!("{}{}", p[rng.below(p.len())], t[i]);
            }
            16 | 17 => {
                // A whole field or element repeated: the tokens from i to the next comma.
                if let Some(j) = (i..t.len()).find(|&j| t[j] == ",") {
                    let run: String = t[i..=j].concat();
                    t[j] += &run;
                }
            }
            _ => truncate = Some(rng.below(text.len() + 1)),
        }
    }
    let mut out = t.concat();
    if let Some(n) = truncate {
        let mut n = n.min(out.len());
        while !out.is_char_boundary(n) {
            n -= 1;
        }
        out.truncate(n);
    }
    out
}

/// The file of the scenario's `Import`, if it names one.
fn imported_file(text: &str) -> Option<String> {
    let at = text.find("Import(file: \"")? + "Import(file: \"".len();
    let end = text[at..].find('"')?;
    Some(text[at..at + end].to_string())
}

fn sources(root: &Path) -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "ron") {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root.join("scenarios"), &mut out);
    walk(&root.join("tests/inputs/good"), &mut out);
    out
}

#[test]
fn mutants_of_the_scenarios_are_checked_without_a_panic_and_every_error_is_located() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let files = sources(&root);
    assert!(files.len() >= 20, "only {} scenario files found", files.len());
    let tmp = std::env::temp_dir().join(format!("thermobed-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    // Each source gets a folder with the other files of its own folder (packings it imports).
    let mut folders = Vec::new();
    for (k, f) in files.iter().enumerate() {
        let d = tmp.join(format!("src{k:02}"));
        std::fs::create_dir_all(&d).unwrap();
        for e in std::fs::read_dir(f.parent().unwrap()).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() && p.extension().is_none_or(|x| x != "ron") {
                std::fs::copy(&p, d.join(p.file_name().unwrap())).unwrap();
            }
        }
        folders.push(d);
    }
    let texts: Vec<String> = files.iter().map(|f| std::fs::read_to_string(f).unwrap()).collect();
    let registry = ModelRegistry::builtin();
    let panics: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let hook_panics = std::sync::Arc::new(Mutex::new(Vec::<String>::new()));
    {
        let h = hook_panics.clone();
        std::panic::set_hook(Box::new(move |info| {
            h.lock().unwrap().push(format!("{info}"));
        }));
    }
    let unlocated: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let counts = [(); 5].map(|_| AtomicUsize::new(0)); // accepted, Read, Syntax, Invalid, Run
    let next = AtomicUsize::new(0);
    let (mutants, seed) =
        (setting("THERMOBED_FUZZ_MUTANTS", MUTANTS as u64) as usize, setting("THERMOBED_FUZZ_SEED", SEED));
    let start = std::time::Instant::now();
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get()).min(4);
    std::thread::scope(|sc| {
        for w in 0..threads {
            let (files, folders, texts, registry) = (&files, &folders, &texts, &registry);
            let (panics, unlocated, counts, next) = (&panics, &unlocated, &counts, &next);
            sc.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= mutants {
                    break;
                }
                let src = i % files.len();
                let mut rng = Rng::new(seed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
                // A scenario that imports a packing of its folder imports this worker's copy; every
                // other mutant of it mutates the copy instead of the scenario.
                let packing = imported_file(&texts[src]).filter(|f| folders[src].join(f).is_file());
                let mutant = match &packing {
                    Some(f) => {
                        let own = format!("{f}.{w}");
                        let original = std::fs::read_to_string(folders[src].join(f)).unwrap();
                        let (scenario, table) = if i % 2 == 0 {
                            (texts[src].clone(), mutate(&original, &mut rng))
                        } else {
                            (mutate(&texts[src], &mut rng), original)
                        };
                        std::fs::write(folders[src].join(&own), &table).unwrap();
                        scenario.replace(&format!("\"{f}\""), &format!("\"{own}\""))
                            + &format!("\n// packing:\n{table}")
                    }
                    None => mutate(&texts[src], &mut rng),
                };
                let path = folders[src].join(format!("mutant_{w}.ron"));
                let text = mutant.split("\n// packing:\n").next().unwrap_or("");
                std::fs::write(&path, text).unwrap();
                let out = folders[src].join(format!("out_{w}"));
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    thermobed::cli::check(&path, Some(&out), registry)
                }));
                let what = || format!("mutant {i} of {}:\n{mutant}\n", files[src].display());
                match r {
                    Err(_) => panics.lock().unwrap().push(what()),
                    Ok(Ok(_)) => {
                        counts[0].fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(Err(e)) => {
                        let k = match e.kind {
                            ErrorKind::Read => 1,
                            ErrorKind::Syntax => 2,
                            ErrorKind::Invalid => 3,
                            ErrorKind::Run => 4,
                        };
                        counts[k].fetch_add(1, Ordering::Relaxed);
                        let named = e.file == path.display().to_string();
                        if !named || (e.position.is_none() && e.field.is_none()) {
                            unlocated.lock().unwrap().push(format!("{}error: {e}\n", what()));
                        }
                    }
                }
            });
        }
    });
    let _ = std::panic::take_hook();
    let secs = start.elapsed().as_secs_f64();
    let c: Vec<usize> = counts.iter().map(|c| c.load(Ordering::Relaxed)).collect();
    println!(
        "fuzz: {mutants} mutants (seed {seed}) of {} files in {secs:.1} s on {threads} threads: {} accepted, rejected {} read, \
         {} syntax, {} invalid, {} run; {} panics, {} unlocated errors",
        files.len(),
        c[0],
        c[1],
        c[2],
        c[3],
        c[4],
        panics.lock().unwrap().len(),
        unlocated.lock().unwrap().len()
    );
    let panics = panics.into_inner().unwrap();
    let unlocated = unlocated.into_inner().unwrap();
    let messages = hook_panics.lock().unwrap().clone();
    let _ = std::fs::remove_dir_all(&tmp);
    assert!(
        panics.is_empty() && unlocated.is_empty(),
        "{} panics ({}), {} unlocated errors; the first:\n{}",
        panics.len(),
        messages.iter().take(3).cloned().collect::<Vec<_>>().join("; "),
        unlocated.len(),
        panics.iter().chain(&unlocated).take(4).cloned().collect::<Vec<_>>().join("\n----\n")
    );
    assert_eq!(c.iter().sum::<usize>(), mutants);
    assert!(c[0] > 0 && c[2] > 0 && c[3] > 0, "the mutants should include accepted, syntax and invalid ones: {c:?}");
}
