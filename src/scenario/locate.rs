//! Positions and field paths in RON text, and ron's errors rewritten in the schema's words.

use super::*;

// ---------------------------------------------------------------------------------------------
// Positions and field paths in RON text, for messages.

/// A position in a scenario file: line and column from 1, columns in characters (as ron counts).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TextPos {
    pub line: usize,
    pub col: usize,
}

pub(super) struct Text {
    c: Vec<char>,
    line_starts: Vec<usize>,
}

impl Text {
    pub(super) fn new(s: &str) -> Self {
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

    pub(super) fn end_pos(&self) -> TextPos {
        self.pos(self.c.len())
    }

    fn slice(&self, a: usize, b: usize) -> String {
        self.c[a.min(self.c.len())..b.min(self.c.len())].iter().collect()
    }
}

#[derive(Clone, Debug, PartialEq)]
pub(super) enum TokKind {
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
pub(super) struct Tok {
    kind: TokKind,
    start: usize,
    end: usize,
}

pub(super) fn skip_trivia(c: &[char], mut i: usize) -> usize {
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

pub(super) fn is_ident_start(ch: char) -> bool {
    ch.is_alphabetic() || ch == '_'
}

pub(super) fn is_ident_char(ch: char) -> bool {
    ch.is_alphanumeric() || ch == '_'
}

/// The token at or after `from` (after whitespace and comments).
pub(super) fn lex(c: &[char], from: usize) -> Option<Tok> {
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

pub(super) fn hashes_then_ident(c: &[char], p: usize) -> bool {
    c.get(p + 1) == Some(&'#') && c.get(p + 2).is_some_and(|&ch| is_ident_start(ch))
}

pub(super) fn closer(open: char) -> char {
    match open {
        '(' => ')',
        '[' => ']',
        _ => '}',
    }
}

/// An open bracket while walking the text.
#[derive(Clone, Debug)]
pub(super) struct Frame {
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
pub(super) struct Walk {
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

pub(super) fn join(path: &str, key: &str) -> String {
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
pub(super) fn walk(c: &[char], stop: usize) -> Walk {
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
pub(super) fn alternatives(alts: &[&str]) -> String {
    let q: Vec<String> = alts.iter().map(|a| format!("`{a}`")).collect();
    match q.len() {
        0 => "nothing".into(),
        1 => q[0].clone(),
        2 => format!("{} or {}", q[0], q[1]),
        n => format!("one of {} or {}", q[..n - 1].join(", "), q[n - 1]),
    }
}

/// What the user calls a type of the schema.
pub(super) fn type_noun(rust_name: &str) -> &str {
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
pub(super) fn describe_ron_error(text: &str, file: &str, e: &ron::error::SpannedError) -> ScenarioError {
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
    ScenarioError::new(ErrorKind::Syntax, file, format!("{msg}{hint}")).with_position(p).with_field_from_message()
}
