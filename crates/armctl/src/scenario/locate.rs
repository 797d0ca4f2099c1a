//! Reading a file's TOML with messages that name the key.
//!
//! serde loses the path of an error inside an internally tagged enum (a
//! table chosen by `kind` or `model`): it buffers the table and reads it
//! again without the path, so toml points at the table's header and names
//! no key (`[controller] ... invalid type: string "20", expected f64`).
//! [`from_doc`] reads the file; on a data error it finds the key in the
//! file's tree: it follows serde's path as far as it goes, then, inside a
//! table or an array, takes out one entry at a time and sees which one the
//! error goes with (taking out any other leaves the same error; it tries at
//! most [`MAX_CHILDREN`] entries per level). The message names the dotted
//! key, the value as written (shortened), its line, what is wrong and, for a
//! mode table, the kinds allowed. Syntax errors quote at most one line of
//! the file, shortened around the column.

use crate::input::echo;
use serde::de::DeserializeOwned;

/// Most entries of one table or array the search takes out one by one.
pub const MAX_CHILDREN: usize = 64;

/// Longest excerpt of a line of the file around a syntax error, in
/// characters (values and names are echoed by [`echo`]).
const ECHO: usize = crate::input::ECHO_CHARS;

#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn dotted(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// `a.b[2].c` as segments.
fn parse_dotted(key: &str) -> Vec<Seg> {
    let mut path = Vec::new();
    for part in key.split('.') {
        let mut pieces = part.split('[');
        if let Some(name) = pieces.next().filter(|n| !n.is_empty()) {
            path.push(Seg::Key(name.to_string()));
        }
        for index in pieces {
            match index.trim_end_matches(']').parse() {
                Ok(i) => path.push(Seg::Index(i)),
                Err(_) => return path,
            }
        }
    }
    path
}

/// Deserialises `T` from the tree; on error, its path and message.
fn attempt<T: DeserializeOwned>(tree: &toml::Table) -> Option<(Vec<Seg>, String)> {
    let value = toml::Value::Table(tree.clone());
    match serde_path_to_error::deserialize::<_, T>(value) {
        Ok(_) => None,
        Err(e) => {
            let mut path = Vec::new();
            for seg in e.path().iter() {
                match seg {
                    serde_path_to_error::Segment::Map { key } => path.push(Seg::Key(key.clone())),
                    serde_path_to_error::Segment::Seq { index } => path.push(Seg::Index(*index)),
                    _ => break,
                }
            }
            let message = e.into_inner().message().trim_end().to_string();
            // A section's own reader (the FAFTPC overlay, per-joint
            // friction) may have put its key in front; the search below
            // finds the key itself.
            match message.strip_prefix('`').and_then(|m| m.split_once("`: ")) {
                Some((key, rest)) => {
                    let inner = parse_dotted(key);
                    if inner.len() > path.len() && inner.starts_with(&path) {
                        path = inner;
                    }
                    Some((path, rest.to_string()))
                }
                None => Some((path, message)),
            }
        }
    }
}

fn get<'a>(tree: &'a toml::Table, path: &[Seg]) -> Option<&'a toml::Value> {
    let (first, rest) = path.split_first()?;
    let Seg::Key(k) = first else { return None };
    let mut v = tree.get(k)?;
    for seg in rest {
        v = match (seg, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get(k)?,
            (Seg::Index(i), toml::Value::Array(a)) => a.get(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn get_mut<'a>(tree: &'a mut toml::Table, path: &[Seg]) -> Option<&'a mut toml::Value> {
    let (first, rest) = path.split_first()?;
    let Seg::Key(k) = first else { return None };
    let mut v = tree.get_mut(k)?;
    for seg in rest {
        v = match (seg, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), toml::Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

/// The tree without the entry `child` of the container at `path`.
fn without(tree: &toml::Table, path: &[Seg], child: &Seg) -> toml::Table {
    let mut t = tree.clone();
    let container = if path.is_empty() {
        None
    } else {
        get_mut(&mut t, path)
    };
    match (container, child) {
        (None, Seg::Key(k)) => {
            t.remove(k);
        }
        (Some(toml::Value::Table(c)), Seg::Key(k)) => {
            c.remove(k);
        }
        (Some(toml::Value::Array(a)), Seg::Index(i)) => {
            a.remove(*i);
        }
        _ => {}
    }
    t
}

/// Where in `tree` reading `T` fails: the path and the message.
fn locate<T: DeserializeOwned>(tree: &toml::Table) -> Option<(Vec<Seg>, String)> {
    let (given, message) = attempt::<T>(tree)?;
    // The longest prefix of serde's path that is in the tree.
    let mut path = Vec::new();
    for seg in given {
        path.push(seg);
        if get(tree, &path).is_none() {
            path.pop();
            break;
        }
    }
    let same = |t: &toml::Table| attempt::<T>(t).is_some_and(|(_, m)| m == message);
    // A missing key is in a table: only a table or an array can hold it
    // (taking out a number only adds a second missing key).
    let missing = message.starts_with("missing field");
    loop {
        let children: Vec<Seg> = match if path.is_empty() {
            None
        } else {
            get(tree, &path)
        } {
            // The top level is a table of sections; serde names those.
            None => break,
            Some(toml::Value::Table(t)) => t
                .iter()
                // A mode's tag: taking it out is always another error (the
                // tag's own errors name it already).
                .filter(|(k, v)| !(matches!(k.as_str(), "kind" | "model") && v.is_str()))
                .filter(|(_, v)| !missing || v.is_table() || v.is_array())
                .map(|(k, _)| Seg::Key(k.clone()))
                .collect(),
            Some(toml::Value::Array(a)) => (0..a.len())
                .filter(|&i| !missing || a[i].is_table() || a[i].is_array())
                .map(Seg::Index)
                .collect(),
            Some(_) => break,
        };
        if children.is_empty() || children.len() > MAX_CHILDREN {
            break;
        }
        let mut culprits = children
            .into_iter()
            .filter(|c| !same(&without(tree, &path, c)));
        match (culprits.next(), culprits.next()) {
            (Some(c), None) => path.push(c),
            _ => break,
        }
    }
    // An unknown kind of a section chosen by its tag: the tag is the key.
    if let Some(toml::Value::Table(t)) = get(tree, &path) {
        for tag in ["kind", "model"] {
            if let Some(toml::Value::String(v)) = t.get(tag) {
                if message.starts_with(&format!("unknown variant `{v}`")) {
                    path.push(Seg::Key(tag.into()));
                    break;
                }
            }
        }
    }
    Some((path, message))
}

/// The line (1-based) of the key or element at `path` in `text`.
fn line_of(text: &str, path: &[Seg]) -> Option<usize> {
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut table = doc.get_ref();
    let mut span = None;
    let mut value: Option<&toml::Spanned<toml::de::DeValue>> = None;
    for seg in path {
        match seg {
            Seg::Key(k) => {
                if let Some(v) = value {
                    table = v.get_ref().as_table()?;
                }
                let (key, v) = table.iter().find(|(key, _)| key.get_ref() == k)?;
                span = Some(key.span());
                value = Some(v);
            }
            Seg::Index(i) => {
                let v = value?.get_ref().as_array()?.get(*i)?;
                span = Some(v.span());
                value = Some(v);
            }
        }
    }
    let start = span?.start.min(text.len());
    Some(text[..start].matches('\n').count() + 1)
}

/// serde's words for types, in the words of the file format.
/// A value of the file as a message echoes it: a float as
/// [`crate::input::number`] writes it (1e-300, not 302 characters), an
/// array element by element, the rest shortened ([`echo`]).
fn shown_value(v: &toml::Value) -> String {
    match v {
        // As written where that is short (`1.0`), else 1e300, not 301 digits.
        toml::Value::Float(x) => short_or_number(&v.to_string(), *x),
        toml::Value::Array(a) => echo(&format!(
            "[{}]",
            a.iter().map(shown_value).collect::<Vec<_>>().join(", ")
        )),
        v => echo(&v.to_string()),
    }
}

/// `written` (a float as toml or serde writes it) where it is at most 24
/// characters, else `x` as [`crate::input::number`] writes it.
fn short_or_number(written: &str, x: f64) -> String {
    if written.len() <= 24 {
        written.to_string()
    } else {
        crate::input::number(x)
    }
}

/// serde's "floating point `X`" with X as [`crate::input::number`] writes
/// it (serde writes every digit: 1e300 in 301).
fn short_floats(message: &str) -> String {
    const AT: &str = "floating point `";
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find(AT) {
        let start = at + AT.len();
        out.push_str(&rest[..start]);
        rest = &rest[start..];
        let end = rest.find('`').unwrap_or(rest.len());
        match rest[..end].parse::<f64>() {
            Ok(x) => out.push_str(&short_or_number(&rest[..end], x)),
            Err(_) => out.push_str(&rest[..end]),
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    out
}

fn plain(message: &str) -> String {
    // toml reads an integer past i64 as i128 and says so.
    let mut m = short_floats(&message.replace("` as i128, expected", "`, expected"));
    for (from, to) in [
        ("expected f64", "expected a number"),
        (
            "expected u64",
            "expected a whole number >= 0 (at most 18446744073709551615 = 2^64 - 1)",
        ),
        (
            "expected u32",
            "expected a whole number >= 0 (at most 4294967295)",
        ),
        ("expected usize", "expected a whole number >= 0"),
        ("expected i64", "expected a whole number"),
        ("expected a sequence", "expected an array"),
        ("expected a map", "expected a table"),
    ] {
        if let Some(rest) = m.strip_suffix(from) {
            m = format!("{rest}{to}");
        }
    }
    if let Some(at) = m.find("expected internally tagged enum") {
        m.truncate(at);
        m.push_str("expected a table with `kind` (or the kind's name as a string)");
    }
    if let Some(at) = m.find("expected struct ") {
        m.truncate(at);
        m.push_str("expected a table");
    }
    // A string value serde quotes (`invalid type: string "yyy…", expected
    // a number`) is shortened like any value.
    if let Some(open) = m.find("string \"") {
        let body = open + "string \"".len();
        if let Some(close) = m[body..]
            .rfind("\", expected")
            .or_else(|| m[body..].rfind('"'))
        {
            let quoted = echo(&m[body..body + close]);
            m = format!("{}{quoted}{}", &m[..body], &m[body + close..]);
        }
    }
    // A name quoted from the file (an unknown key of any length) is
    // shortened like a value: the message never echoes the input whole.
    m.split('`')
        .enumerate()
        .map(|(i, part)| {
            if i % 2 == 1 {
                echo(part)
            } else {
                part.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("`")
}

/// The kinds a mode table at `path` allows, asked of serde by giving it
/// one that does not exist.
fn kinds<T: DeserializeOwned>(tree: &toml::Table, path: &[Seg], tag: &str) -> Option<String> {
    let mut t = tree.clone();
    let slot = get_mut(&mut t, path)?;
    let mut probe = toml::Table::new();
    probe.insert(tag.into(), toml::Value::String("\u{1}".into()));
    *slot = toml::Value::Table(probe);
    let (_, m) = attempt::<T>(&t)?;
    let at = m.find("unknown variant")?;
    let expected = m[at..].find("expected ")? + "expected ".len();
    Some(m[at + expected..].to_string())
}

/// The dotted key and the text of the integer literal whose span holds
/// byte `at` of `text`, where the text parses into toml's tree (which keeps
/// an integer as written, so one past 2^63 - 1 is there).
fn integer_at(text: &str, at: usize) -> Option<(Vec<Seg>, &str)> {
    fn walk(
        v: &toml::Spanned<toml::de::DeValue<'_>>,
        at: usize,
        path: &mut Vec<Seg>,
    ) -> Option<std::ops::Range<usize>> {
        match v.get_ref() {
            toml::de::DeValue::Table(t) => t.iter().find_map(|(k, v)| {
                path.push(Seg::Key(k.get_ref().to_string()));
                let found = walk(v, at, path);
                if found.is_none() {
                    path.pop();
                }
                found
            }),
            toml::de::DeValue::Array(a) => a.iter().enumerate().find_map(|(i, v)| {
                path.push(Seg::Index(i));
                let found = walk(v, at, path);
                if found.is_none() {
                    path.pop();
                }
                found
            }),
            toml::de::DeValue::Integer(_) if v.span().contains(&at) => Some(v.span()),
            _ => None,
        }
    }
    let doc = toml::de::DeTable::parse(text).ok()?;
    let mut path = Vec::new();
    let root = toml::Spanned::new(0..text.len(), toml::de::DeValue::Table(doc.into_inner()));
    let span = walk(&root, at, &mut path)?;
    Some((path, text.get(span)?))
}

/// An integer literal the TOML reader cannot hold (past 2^63 - 1, toml's
/// i64), named by its dotted key: toml reports it at its line and column
/// only (`u64 value was too large`, `expected any valid TOML value`).
fn too_large_integer(text: &str, at: usize, message: &str, line: usize) -> Option<String> {
    let (path, written) = integer_at(text, at)?;
    let key = echo(&dotted(&path));
    // A tuning case's `set` value is a 64-bit float (docs/SWEEPS.md),
    // whatever key it sets: `seed`'s 2^64 - 1 is a scenario file's.
    let in_case_set = matches!(
        path.as_slice(),
        [Seg::Key(t), Seg::Index(_), Seg::Key(s), ..] if (t == "train" || t == "test") && s == "set"
    );
    let allowed = if in_case_set {
        let as_float = match written.replace('_', "").parse::<f64>() {
            Ok(x) if x.is_finite() => format!(
                "; for a float key, write it as a float ({})",
                crate::input::number(x)
            ),
            _ => String::new(),
        };
        format!(
            "a tuning case's `set` takes 64-bit floats: an integer key (`seed`, `sensor.counts_per_rev`) takes whole values from -{max:.0} to {max:.0} (2^53 - 1) there, every whole number exact up to there (docs/SWEEPS.md; a larger seed, up to 2^64 - 1, goes in the scenario file itself){as_float}",
            max = super::sweep::MAX_EXACT_INTEGER
        )
    } else if message.contains("expected a whole number") {
        // A whole-number key (`seed`): its own range.
        message.to_string()
    } else {
        let as_float = match written.replace('_', "").parse::<f64>() {
            Ok(x) if x.is_finite() => format!(" ({})", crate::input::number(x)),
            Ok(_) => ", though this one is past the largest float too (1.7976931348623157e308)"
                .to_string(),
            Err(_) => String::new(),
        };
        format!(
            "an integer literal past 9223372036854775807 (2^63 - 1) is taken only by a whole-number key that allows it (`seed`, up to 2^64 - 1); for a number, write it as a float{as_float}"
        )
    };
    Some(format!(
        "`{key}` = {} (line {line}): {allowed}",
        echo(written)
    ))
}

/// A syntax (or other unlocated) error: its message, line and column, and
/// the line of the file, shortened around the column.
fn syntax(text: &str, e: &toml::de::Error) -> String {
    let message = plain(e.message().trim_end());
    let message = message.as_str();
    let Some(span) = e.span() else {
        return message.to_string();
    };
    let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
    if let Some(m) = too_large_integer(text, span.start, message, line) {
        return m;
    }
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map(|i| i + 1).unwrap_or(0);
    let line_no = text[..start].matches('\n').count() + 1;
    let line = text[line_start..].lines().next().unwrap_or("");
    let column = text[line_start..start].chars().count();
    let chars: Vec<char> = line.chars().collect();
    let from = column.saturating_sub(ECHO / 2);
    let to = (from + ECHO).min(chars.len());
    let mut excerpt: String = chars[from.min(to)..to].iter().collect();
    if from > 0 {
        excerpt.insert_str(0, "...");
    }
    if to < chars.len() {
        excerpt.push_str("...");
    }
    format!(
        "TOML error at line {line_no}, column {}: {message}\n  | {excerpt}",
        column + 1
    )
}

/// Reads `T` from TOML `text`, parsed into `doc` by its caller (toml's
/// `from_str` is that parse, then this read, so the file is parsed once
/// where it reads without error; the search for an error's key parses it
/// again). An error names the dotted key, the value as written, its line,
/// what is wrong and (for a mode) what is allowed; a syntax error quotes
/// one shortened line.
pub(crate) fn from_doc<'a, T: DeserializeOwned>(
    text: &'a str,
    doc: Result<toml::Spanned<toml::de::DeTable<'a>>, toml::de::Error>,
) -> Result<T, String> {
    let first = match doc.and_then(|d| T::deserialize(toml::de::Deserializer::from(d))) {
        Ok(v) => return Ok(v),
        Err(e) => e,
    };
    let Ok(tree) = text.parse::<toml::Table>() else {
        return Err(syntax(text, &first));
    };
    let Some((path, message)) = locate::<T>(&tree) else {
        return Err(syntax(text, &first));
    };
    let mut message = plain(&message);
    let mut path = path;
    if let Some(field) = message
        .strip_prefix("missing field `")
        .and_then(|m| m.strip_suffix('`'))
    {
        path.push(Seg::Key(field.to_string()));
        return Err(format!(
            "`{}` is missing (it has no default here)",
            echo(&dotted(&path))
        ));
    }
    if path.is_empty() {
        return Err(message);
    }
    let value = get(&tree, &path);
    if value.is_some_and(|v| !v.is_table()) && message.contains("a table with `kind`") {
        if let Some(k) = kinds::<T>(&tree, &path, "kind") {
            message.push_str(&format!("; kinds: {k}"));
        }
    }
    let key = echo(&dotted(&path));
    let value = match value {
        Some(toml::Value::Table(_)) => "a table".to_string(),
        Some(toml::Value::Array(a)) if a.len() > 8 => format!("an array of {} values", a.len()),
        Some(v) => shown_value(v),
        None => "missing".to_string(),
    };
    let line = line_of(text, &path)
        .map(|l| format!(" (line {l})"))
        .unwrap_or_default();
    Err(format!("`{key}` = {value}{line}: {message}"))
}

#[cfg(test)]
mod tests {
    use crate::scenario::Scenario;

    #[test]
    fn floats_are_echoed_in_short_form_in_type_and_key_errors() {
        // Was: 0.000...(302 characters) for 1e-300, 1000...(303) for 1e300,
        // in the echoed value and in serde's "floating point `...`".
        for (text, needles) in [
            (
                "duration = 0.01\n[controller]\nkind = \"pd\"\nfoo = 1e-300\n",
                vec!["`controller.foo` = 1e-300 (line 4): unknown field `foo`"],
            ),
            (
                "duration = 0.01\n[sensor]\ncounts_per_rev = 1e-300\n",
                vec![
                    "`sensor.counts_per_rev` = 1e-300 (line 3)",
                    "floating point `1e-300`",
                ],
            ),
            (
                "duration = 0.01\n[sensor]\ndelay_samples = 1e300\n",
                vec![
                    "`sensor.delay_samples` = 1e300 (line 3)",
                    "floating point `1e300`",
                ],
            ),
            (
                "duration = 0.01\n[sensor]\ndelay_samples = [1e300, 2.5]\n",
                vec!["`sensor.delay_samples` = [1e300, 2.5] (line 3)"],
            ),
        ] {
            let e = Scenario::from_toml_str(text, "t.toml")
                .unwrap_err()
                .to_string();
            for n in needles {
                assert!(e.contains(n), "{n:?} not in {e}");
            }
            assert!(!e.contains("00000000"), "{e}");
        }
    }

    #[test]
    fn an_integer_past_i64_names_its_key_value_and_what_is_allowed() {
        let pd = "duration = 0.1\n[controller]\nkind = \"faftpc\"\nk1 = ";
        for (text, key, value, allowed) in [
            (
                format!("{pd}18446744073709551615\n"),
                "controller.k1",
                "18446744073709551615",
                "write it as a float (1.8446744073709552e19)",
            ),
            (
                format!("{pd}18446744073709551616\n"),
                "controller.k1",
                "18446744073709551616",
                "write it as a float (1.8446744073709552e19)",
            ),
            (
                format!("{pd}{}\n", "9".repeat(400)),
                "controller.k1",
                "9999",
                "past the largest float too",
            ),
            (
                "seed = 18446744073709551616\nduration = 0.1\n".to_string(),
                "seed",
                "18446744073709551616",
                "at most 18446744073709551615 = 2^64 - 1",
            ),
        ] {
            let e = Scenario::from_toml_str(&text, "t.toml")
                .unwrap_err()
                .to_string();
            // Was "TOML error at line 4, column 6: u64 value was too large".
            assert!(e.starts_with(&format!("t.toml: `{key}` = ")), "{e}");
            assert!(e.contains(value) && e.contains(allowed), "{e}");
            assert!(e.contains("(line "), "{e}");
            assert!(e.len() < 500, "{e}");
        }
    }
}
