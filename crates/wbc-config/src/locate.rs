//! Key paths and their places in the text.

use toml::de::{DeTable, DeValue};

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let start = before.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    let column = String::from_utf8_lossy(&before[start..]).chars().count() + 1;
    (line, column)
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Segment {
    Key(String),
    Index(usize),
}

/// Parses `a.b[2].c` (keys must not contain `.` or `[`; joint and frame names do not).
pub(crate) fn parse_key_path(path: &str) -> Vec<Segment> {
    let mut out = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = part.find('[').map_or((part, ""), |i| (&part[..i], &part[i..]));
        if !name.is_empty() {
            out.push(Segment::Key(name.to_string()));
        }
        while let (Some(open), Some(close)) = (rest.find('['), rest.find(']')) {
            if let Ok(i) = rest[open + 1..close].parse() {
                out.push(Segment::Index(i));
            }
            rest = &rest[close + 1..];
        }
    }
    out
}

pub(crate) fn render_key_path(path: &[Segment]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Segment::Key(k) if s.is_empty() => s.push_str(k),
            Segment::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Segment::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Byte offset of the deepest part of `key` present in `text`.
pub(crate) fn offset_of(text: &str, key: &str) -> Option<usize> {
    let doc = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut value: Option<&DeValue> = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    for seg in parse_key_path(key) {
        let hit = match seg {
            Segment::Key(name) => table
                .and_then(|t| t.iter().find(|(k, _)| k.get_ref() == &name))
                .map(|(k, v)| (k.span().start, v.get_ref())),
            Segment::Index(i) => value
                .and_then(|v| v.as_array())
                .and_then(|items| items.get(i))
                .map(|item| (item.span().start, item.get_ref())),
        };
        let Some((start, v)) = hit else { break };
        best = Some(start);
        value = Some(v);
        table = v.as_table();
    }
    best
}

/// Every place a dotted path without indices (`push.start`) is written, looking into
/// every table of an array of tables on the way: the rendered path with indices
/// (`push[1].start`) and the byte offset of the key.
pub(crate) fn find_all(doc: &DeTable, key: &str) -> Vec<(String, usize)> {
    let names: Vec<&str> = key.split('.').collect();
    let mut out = Vec::new();
    find_in(doc, &names, &mut Vec::new(), &mut out);
    out
}

fn find_in(table: &DeTable, names: &[&str], path: &mut Vec<Segment>, out: &mut Vec<(String, usize)>) {
    let Some((first, rest)) = names.split_first() else {
        return;
    };
    let Some((k, v)) = table.iter().find(|(k, _)| k.get_ref() == first) else {
        return;
    };
    path.push(Segment::Key(first.to_string()));
    if rest.is_empty() {
        out.push((render_key_path(path), k.span().start));
    } else {
        match v.get_ref() {
            DeValue::Table(t) => find_in(t, rest, path, out),
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    if let DeValue::Table(t) = item.get_ref() {
                        path.push(Segment::Index(i));
                        find_in(t, rest, path, out);
                        path.pop();
                    }
                }
            }
            _ => {}
        }
    }
    path.pop();
}

/// The key path at byte `offset` of `text`.
pub(crate) fn key_at(text: &str, offset: usize) -> String {
    let Ok(doc) = DeTable::parse(text) else {
        return String::new();
    };
    let mut path = Vec::new();
    find_offset_in_table(doc.get_ref(), offset, &mut path);
    render_key_path(&path)
}

fn find_offset_in_table(table: &DeTable, offset: usize, path: &mut Vec<Segment>) -> bool {
    for (k, v) in table.iter() {
        path.push(Segment::Key(k.get_ref().to_string()));
        if k.span().contains(&offset)
            || find_offset_in_value(v.get_ref(), offset, path)
            || v.span().contains(&offset)
        {
            return true;
        }
        path.pop();
    }
    false
}

// A `[table]` header's span does not cover the keys below it, so tables and arrays are
// searched whatever their own span says.
fn find_offset_in_value(value: &DeValue, offset: usize, path: &mut Vec<Segment>) -> bool {
    match value {
        DeValue::Table(t) => find_offset_in_table(t, offset, path),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                path.push(Segment::Index(i));
                if find_offset_in_value(item.get_ref(), offset, path) || item.span().contains(&offset) {
                    return true;
                }
                path.pop();
            }
            false
        }
        _ => false,
    }
}
