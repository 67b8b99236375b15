//! TOML-level diagnostics: every syntax error, unknown key and wrongly typed value of a file,
//! each named by line, column and dotted key, collected in one pass instead of stopping at the
//! first (the schema's rules come after, in [`crate::validate`]).

use serde::Deserialize;

use crate::raw::RawConfig;

/// How many unknown or mistyped keys one file may report before the rest are left unchecked.
const MAX_PARSE_PROBLEMS: usize = 32;

/// `line L, column C` of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> String {
    let before = text.get(..offset.min(text.len())).unwrap_or("");
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {column}")
}

/// The dotted key whose name or value is at `span` (an array element counts as its array; a
/// table of an array of tables is named by its index, `fence.plane[0].normal`).
fn key_at(table: &toml::de::DeTable<'_>, span: &std::ops::Range<usize>) -> Option<Vec<String>> {
    for (k, v) in table.iter() {
        let name = k.get_ref().to_string();
        let hit = k.span() == *span
            || v.span() == *span
            || v.get_ref().as_array().is_some_and(|a| a.iter().any(|e| e.span() == *span));
        if hit {
            return Some(vec![name]);
        }
        if let Some(sub) = v.get_ref().as_table() {
            if let Some(mut path) = key_at(sub, span) {
                path.insert(0, name);
                return Some(path);
            }
        }
        let tables = v.get_ref().as_array().into_iter().flatten().filter_map(|e| e.get_ref().as_table());
        for (i, sub) in tables.enumerate() {
            if let Some(mut path) = key_at(sub, span) {
                path.insert(0, format!("{name}[{i}]"));
                return Some(path);
            }
        }
    }
    None
}

/// Removes the entry at `path` (as [`key_at`] names it) from `table`.
fn remove_key(table: &mut toml::de::DeTable<'_>, path: &[String]) {
    match path {
        [] => {}
        [last] => {
            table.remove(last.as_str());
        }
        [first, rest @ ..] => {
            let (name, index) = match first.strip_suffix(']').and_then(|f| f.split_once('[')) {
                Some((name, i)) => (name, i.parse::<usize>().ok()),
                None => (first.as_str(), None),
            };
            for (k, v) in table.iter_mut() {
                if k.get_ref().as_ref() != name {
                    continue;
                }
                let sub = match (v.get_mut(), index) {
                    (toml::de::DeValue::Table(sub), None) => Some(sub),
                    (toml::de::DeValue::Array(tables), Some(i)) => {
                        tables.get_mut(i).and_then(|e| match e.get_mut() {
                            toml::de::DeValue::Table(sub) => Some(sub),
                            _ => None,
                        })
                    }
                    _ => None,
                };
                if let Some(sub) = sub {
                    remove_key(sub, rest);
                }
            }
        }
    }
}

/// Parses `text` into a [`RawConfig`], collecting every parse-level problem instead of stopping
/// at the first: all syntax errors; then, deserialising again after each one is found and its
/// key removed, every unknown key and every value of the wrong type (a wrongly typed required
/// key stops the collection, as the rest cannot be read without it). Returns the
/// configuration when the remaining keys could be read, and the problems (`line L, column C:
/// key: message`).
pub(crate) fn parse_collecting(text: &str) -> (Option<RawConfig>, Vec<String>) {
    let (root, errors) = toml::de::DeTable::parse_recoverable(text);
    if !errors.is_empty() {
        let problems = errors
            .iter()
            .map(|e| match e.span() {
                Some(span) => format!("{}: {}", line_col(text, span.start), e.message().trim_end()),
                None => e.message().trim_end().to_owned(),
            })
            .collect();
        return (None, problems);
    }
    let mut root = root;
    let mut problems = Vec::new();
    let mut removed: Vec<String> = Vec::new();
    while problems.len() < MAX_PARSE_PROBLEMS {
        let de = toml::de::Deserializer::from(root.clone());
        let e = match RawConfig::deserialize(de) {
            Ok(raw) => return (Some(raw), problems),
            Err(e) => e,
        };
        let message = e.message().trim_end().to_owned();
        // A required key whose value was removed above because of its type is now missing:
        // said once (as its type); the rest cannot be read without it.
        let was_removed = removed.iter().any(|k| {
            let field = k.rsplit('.').next().unwrap_or(k);
            message.contains(&format!("missing field `{field}`"))
        });
        if was_removed {
            return (None, problems);
        }
        let path = e.span().and_then(|span| key_at(root.get_ref(), &span).map(|p| (span, p)));
        match path {
            Some((span, path)) => {
                let key = path.join(".");
                problems.push(format!("{}: {key}: {message}", line_col(text, span.start)));
                remove_key(root.get_mut(), &path);
                removed.push(key);
            }
            None => {
                // A missing required key: the rest cannot be read without it.
                let at = e.span().map(|s| format!("{}: ", line_col(text, s.start))).unwrap_or_default();
                problems.push(format!("{at}{message}"));
                return (None, problems);
            }
        }
    }
    problems.push(format!("(stopped after {MAX_PARSE_PROBLEMS} problems)"));
    (None, problems)
}
