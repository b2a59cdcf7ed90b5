//! Expanding a sweep into its cases: the swept fields located in the scenario's text, each
//! case's text, and whether the cases can share one bed.

use super::*;

// ---------------------------------------------------------------------------------------------
// Expansion.

/// The scenario file's text (without a byte-order mark).
pub(super) fn file_text(ls: &LoadedScenario) -> Result<String, ScenarioError> {
    let t = std::fs::read_to_string(&ls.path).map_err(|e| {
        ScenarioError::new(
            scenario::ErrorKind::Read,
            ls.path.display().to_string(),
            format!("cannot read the scenario file: {e}"),
        )
    })?;
    Ok(t.strip_prefix('\u{feff}').map(str::to_string).unwrap_or(t))
}

/// Expand and check the sweep of a loaded scenario (reading its file for the text).
pub fn plan(ls: &LoadedScenario) -> Result<SweepPlan, ScenarioError> {
    let text = file_text(ls)?;
    plan_text(ls, &text)
}

/// Expand and check the sweep of `ls`, whose file text is `text`: every case is parsed and
/// validated; errors are placed at the sweep's parameter (`sweep.parameters[k].path`,
/// `.values`, `.values[j]`) in the scenario file.
pub fn plan_text(ls: &LoadedScenario, text: &str) -> Result<SweepPlan, ScenarioError> {
    let Some(spec) = &ls.scenario.sweep else {
        return Err(ls.error_at("sweep", "the scenario has no sweep"));
    };
    if spec.parameters.is_empty() {
        return Err(ls.error_at(
            "sweep.parameters",
            "no parameters to sweep; give at least one, e.g. `(path: \"materials[0].conductivity\", values: [10.0, 38.0])`",
        ));
    }
    struct Param {
        path: String,
        values: Vec<String>,
        start: usize,
        end: usize,
    }
    let mut params: Vec<Param> = Vec::new();
    for (k, p) in spec.parameters.iter().enumerate() {
        let path = p.path.trim().to_string();
        let f = format!("sweep.parameters[{k}]");
        if path.is_empty() {
            return Err(ls.error_at(&format!("{f}.path"), "must name a field, e.g. \"materials[0].conductivity\""));
        }
        if path == "sweep" || path.starts_with("sweep.") || path.starts_with("sweep[") {
            return Err(ls.error_at(&format!("{f}.path"), format_args!("`{path}`: the sweep itself cannot be swept")));
        }
        if let Some(j) = params.iter().position(|q| q.path == path) {
            return Err(ls.error_at(
                &format!("{f}.path"),
                format_args!("the field `{path}` is already swept by sweep.parameters[{j}]; give each field once, with all its values"),
            ));
        }
        if p.values.is_empty() {
            return Err(ls.error_at(
                &format!("{f}.values"),
                format_args!("no values to sweep `{path}` over; give at least one, e.g. `values: [1.0, 2.0]`"),
            ));
        }
        let Some(start) = scenario::locate_exact(text, &path) else {
            return Err(ls.error_at(
                &format!("{f}.path"),
                format_args!(
                    "the field `{path}` is not written in the scenario; write it there with a value to sweep it \
                     (a field left at its default cannot be swept)"
                ),
            ));
        };
        let end = value_end(text, start);
        if let Some((j, q)) = params.iter().enumerate().find(|(_, q)| start < q.end && q.start < end) {
            return Err(ls.error_at(
                &format!("{f}.path"),
                format_args!(
                    "the field `{path}` overlaps `{}` (sweep.parameters[{j}]): one lies inside the other; sweep only one of them",
                    q.path
                ),
            ));
        }
        let values = p.values.iter().map(|v| v.trim().get_ron().to_string()).collect();
        params.push(Param { path, values, start, end });
    }
    let n: usize = params.iter().try_fold(1usize, |a, p| a.checked_mul(p.values.len())).unwrap_or(usize::MAX);
    if n > MAX_CASES {
        return Err(ls.error_at("sweep.parameters", format_args!("{n} cases are too many: at most {MAX_CASES}")));
    }
    // `sweep: Some(..)` becomes `sweep: None` in every case.
    let sweep_edit = scenario::locate_exact(text, "sweep").map(|s| {
        let s = some_start(text, s).unwrap_or(s);
        (s, value_end(text, s), "None".to_string())
    });
    let paths: Vec<String> = params.iter().map(|p| p.path.clone()).collect();
    let mut cases = Vec::with_capacity(n);
    for index in 0..n {
        let mut choice = vec![0; params.len()];
        let mut rest = index;
        for (k, p) in params.iter().enumerate().rev() {
            choice[k] = rest % p.values.len();
            rest /= p.values.len();
        }
        let values: Vec<String> = params.iter().zip(&choice).map(|(p, &j)| p.values[j].clone()).collect();
        // (start, end, replacement, parameter)
        let mut edits: Vec<(usize, usize, String, Option<usize>)> = Vec::new();
        for (k, p) in params.iter().enumerate() {
            let v = &values[k];
            let (mut s, mut e, mut new) = (p.start, p.end, v.clone());
            if is_option_literal(v) {
                if let Some(w) = some_start(text, p.start) {
                    s = w;
                    e = value_end(text, w);
                }
            } else if text[p.start..p.end].trim() == "None" {
                new = format!("Some({v})");
            }
            edits.push((s, e, new, Some(k)));
        }
        if let Some((s, e, new)) = &sweep_edit {
            edits.push((*s, *e, new.clone(), None));
        }
        edits.sort_by_key(|x| x.0);
        let mut case_text = String::with_capacity(text.len());
        let mut regions: Vec<(usize, usize, usize)> = Vec::new();
        let mut at = 0;
        for (s, e, new, k) in &edits {
            case_text.push_str(&text[at..*s]);
            let a = case_text.len();
            case_text.push_str(new);
            if let Some(k) = k {
                regions.push((a, case_text.len(), *k));
            }
            at = *e;
        }
        case_text.push_str(&text[at..]);
        let describe =
            || paths.iter().zip(&values).map(|(p, v)| format!("{p} = {}", one_line(v))).collect::<Vec<_>>().join(", ");
        let place = |k: Option<usize>| match k {
            Some(k) => format!("sweep.parameters[{k}].values[{}]", choice[k]),
            None => "sweep.parameters".to_string(),
        };
        const MARK: &str = "\u{1}case";
        let mut s = match scenario::parse(&case_text, MARK) {
            Ok(s) => s,
            Err(e) => {
                let msg = e.what();
                let k = e.position.and_then(|p| {
                    let off = byte_offset(&case_text, p.line, p.col);
                    regions.iter().find(|r| off >= r.0 && off <= r.1).map(|r| r.2)
                });
                return Err(ls.error_at(
                    &place(k),
                    format_args!("case {index} ({}) is not a valid scenario: {msg}", describe()),
                ));
            }
        };
        // As `scenario::from_text`: geometric scale and Thermal.temperature before validation.
        scenario::apply_length_scale(&mut s);
        scenario::resolve_counts(&mut s);
        scenario::resolve_thermal_temperatures(&mut s);
        if let Err(msg) = scenario::validate(&s) {
            let field = msg.split_once(": ").map(|x| x.0).unwrap_or("");
            let related = |a: &str, b: &str| {
                a == b || (a.starts_with(b) && matches!(a.as_bytes().get(b.len()), Some(b'.') | Some(b'[')))
            };
            let k = (0..paths.len())
                .filter(|&k| related(field, &paths[k]) || related(&paths[k], field))
                .max_by_key(|&k| paths[k].len());
            return Err(
                ls.error_at(&place(k), format_args!("case {index} ({}) is not a valid scenario: {msg}", describe()))
            );
        }
        s.sweep = None;
        let scenario = LoadedScenario { scenario: s, path: ls.path.clone(), base_dir: ls.base_dir.clone() };
        cases.push(SweepCase { index, choice, values, text: case_text, scenario });
    }
    let (bed, note) = bed_reuse(&ls.scenario, &paths, &cases);
    Ok(SweepPlan { paths, cases, bed, note })
}

/// Byte offset of a 1-based line and (character) column.
pub(super) fn byte_offset(text: &str, line: usize, col: usize) -> usize {
    let mut start = 0;
    for _ in 1..line {
        match text[start..].find('\n') {
            Some(i) => start += i + 1,
            None => return text.len(),
        }
    }
    text[start..].char_indices().nth(col.saturating_sub(1)).map(|(i, _)| start + i).unwrap_or(text.len())
}

/// A value that replaces a whole option: `None` or `Some(..)`.
pub(super) fn is_option_literal(v: &str) -> bool {
    v == "None" || v.strip_prefix("Some").is_some_and(|r| !r.starts_with(|c: char| c.is_alphanumeric() || c == '_'))
}

pub(super) fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// If the value at `start` is the content of a `Some(` (only whitespace between), where `Some` starts.
pub(super) fn some_start(text: &str, start: usize) -> Option<usize> {
    let b = text.as_bytes();
    let mut i = start;
    while i > 0 && b[i - 1].is_ascii_whitespace() {
        i -= 1;
    }
    if i == 0 || b[i - 1] != b'(' {
        return None;
    }
    i -= 1;
    while i > 0 && b[i - 1].is_ascii_whitespace() {
        i -= 1;
    }
    let s = i.checked_sub(4)?;
    (&text[s..i] == "Some" && (s == 0 || !is_ident_byte(b[s - 1]))).then_some(s)
}

/// Byte offset just after the RON value that starts at `start`: the value ends at the `,` or the
/// closing bracket that ends it at its own nesting level; brackets, strings (plain, raw, byte),
/// character literals and `//` and `/* */` comments are skipped over, and trailing whitespace and
/// comments are not part of it.
pub fn value_end(text: &str, start: usize) -> usize {
    let b = text.as_bytes();
    let mut i = start;
    let mut end = start;
    let mut depth = 0usize;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == b'/' && next == Some(b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
            continue;
        }
        if c == b'/' && next == Some(b'*') {
            let mut d = 1;
            i += 2;
            while i < b.len() && d > 0 {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    d += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    d -= 1;
                    i += 2;
                } else {
                    i += 1;
                }
            }
            continue;
        }
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        match c {
            b'(' | b'[' | b'{' => {
                depth += 1;
                i += 1;
            }
            b')' | b']' | b'}' => {
                if depth == 0 {
                    break;
                }
                depth -= 1;
                i += 1;
            }
            b',' if depth == 0 => break,
            b'"' => i = string_end(b, i + 1),
            b'\'' => {
                i += 1;
                while i < b.len() && b[i] != b'\'' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i = (i + 1).min(b.len());
            }
            b'r' if (i == start
                || !is_ident_byte(b[i - 1])
                || (b[i - 1] == b'b' && (i < 2 || !is_ident_byte(b[i - 2]))))
                && raw_string_hashes(b, i + 1).is_some() =>
            {
                let h = raw_string_hashes(b, i + 1).unwrap_or(0);
                let mut k = i + 2 + h;
                while k < b.len() && !(b[k] == b'"' && (1..=h).all(|x| b.get(k + x) == Some(&b'#'))) {
                    k += 1;
                }
                i = (k + 1 + h).min(b.len());
            }
            _ => i += 1,
        }
        end = i;
    }
    end.max(start)
}

/// After the opening `"` at `i`: the offset just after the closing one.
pub(super) fn string_end(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && b[i] != b'"' {
        i += if b[i] == b'\\' { 2 } else { 1 };
    }
    (i + 1).min(b.len())
}

/// At `i` (after an `r`): the number of `#` before a `"`, if a raw string starts here.
pub(super) fn raw_string_hashes(b: &[u8], i: usize) -> Option<usize> {
    let mut h = 0;
    while b.get(i + h) == Some(&b'#') {
        h += 1;
    }
    (b.get(i + h) == Some(&b'"')).then_some(h)
}

/// A value on one line (newlines and the indentation after them become one space).
pub(super) fn one_line(v: &str) -> String {
    if !v.contains('\n') {
        return v.to_string();
    }
    v.split('\n').map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

// ---------------------------------------------------------------------------------------------
// Sharing the bed.

/// Whether changing the field at `path` leaves the bed (the mechanics) unchanged.
pub fn is_thermal_only(path: &str) -> bool {
    if path == "heat" || path.starts_with("heat.") {
        return true;
    }
    let indexed = |prefix: &str| -> Option<&str> {
        let rest = path.strip_prefix(prefix)?;
        let (idx, tail) = rest.split_once(']')?;
        idx.parse::<usize>().ok()?;
        Some(tail)
    };
    if let Some(tail) = indexed("materials[") {
        let field = tail.strip_prefix('.').unwrap_or("");
        let name = field.split(['.', '[']).next().unwrap_or("");
        return matches!(name, "conductivity" | "heat_capacity" | "emissivity" | "real_youngs_modulus" | "library");
    }
    if let Some(tail) = indexed("particles[") {
        return tail == ".temperature";
    }
    if let Some(tail) = indexed("phases[") {
        return tail == ".Thermal" || tail.starts_with(".Thermal.") || tail == ".Import.temperature";
    }
    false
}

/// The temperature the bed's particles start at, if they all start at one.
pub(super) fn bed_temperature(s: &Scenario, bed_phases: usize) -> Option<f64> {
    for ph in &s.phases[..bed_phases] {
        match ph {
            Phase::Import { temperature, .. } => return Some(*temperature),
            Phase::Pack { .. } => {
                let mut t = s.particles.iter().filter(|p| p.count > 0).map(|p| p.temperature);
                let first = t.next()?;
                return t.all(|x| x == first).then_some(first);
            }
            _ => {}
        }
    }
    None
}

/// The bed's material, if it has a single one.
pub(super) fn bed_material(s: &Scenario, bed_phases: usize) -> Option<String> {
    for ph in &s.phases[..bed_phases] {
        match ph {
            Phase::Import { material, .. } => return Some(material.clone()),
            Phase::Pack { .. } => {
                let mut m = s.particles.iter().filter(|p| p.count > 0).map(|p| &p.material);
                let first = m.next()?;
                return m.all(|x| x == first).then(|| first.clone());
            }
            _ => {}
        }
    }
    None
}

pub(super) fn bed_reuse(s: &Scenario, paths: &[String], cases: &[SweepCase]) -> (Option<BedReuse>, Option<String>) {
    if !paths.iter().all(|p| is_thermal_only(p)) {
        return (None, None);
    }
    let Some(f) = s.phases.iter().position(|p| matches!(p, Phase::Thermal { .. })) else {
        return (None, None);
    };
    // Nothing to gain when the bed is only an import.
    if !s.phases[..f].iter().any(|p| matches!(p, Phase::Pack { .. } | Phase::Run { .. })) {
        return (None, None);
    }
    let fall_back =
        |why: &str| (None, Some(format!("the bed is not shared between cases: {why}; every case runs all its phases")));
    if let Some(k) =
        s.phases[f..].iter().position(|p| matches!(p, Phase::Pack { .. } | Phase::Import { .. } | Phase::Run { .. }))
    {
        return fall_back(&format!(
            "phases[{}] moves the bed after the first Thermal phase (an imported bed starts at rest)",
            f + k
        ));
    }
    let Some(material) = bed_material(s, f) else {
        return fall_back("its particles are of several materials (a packing imports as one material)");
    };
    if cases.iter().any(|c| bed_temperature(&c.scenario.scenario, f).is_none()) {
        return fall_back("its particle sets start at different temperatures (a packing imports at one temperature)");
    }
    (Some(BedReuse { phases: f, material }), None)
}
