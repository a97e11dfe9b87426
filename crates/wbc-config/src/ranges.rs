//! Every number of a configuration file has a declared plausible range.
//!
//! A schema (the serde structs of one file) declares one [`Range`] per numeric key, in a
//! table beside the structs: `[Range::new("loop.rate", 1.0, 1e4, "Hz").above_min(), …]`.
//! [`check_ranges`] checks a parsed configuration against its table by walking the
//! configuration *as serialised* (`toml::Value::try_from(&config)`), so defaults are
//! checked as well as what the file says, and a number the table does not declare is an
//! error too: a key added to a schema without a range is refused the first time any test
//! loads a file, and [`out_of_range_cases`] lets a crate's test walk every key and check
//! that a value outside its range, or absurd (±1e300, NaN, ±inf), is refused by the real
//! loader, naming the key.
//!
//! Ranges are what no iCub (or any humanoid of its size) would use, so that a typo of a
//! few orders of magnitude is caught when the file is read, with its line, instead of
//! surfacing as a diverging law or simulation, or a start-up that hangs. Rules between
//! keys (a floor below its ceiling, a plan's durations) stay in each schema's check.

use crate::check::num;
use crate::KeyError;

/// The plausible values of one numeric key (or of every element of an array key).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Dotted path; `[]` stands for any index of an array (`gains.com_stiffness[]`,
    /// `push[].force[]`) and `*` for any key of a table whose keys are names
    /// (`torque_limits.*`).
    pub key: &'static str,
    pub min: f64,
    pub max: f64,
    /// `min` itself is refused (`> min`).
    pub min_open: bool,
    /// Printed after the numbers (`N·m`, `s`); empty for a pure number.
    pub unit: &'static str,
}

impl Range {
    /// `min ≤ v ≤ max`.
    pub const fn new(key: &'static str, min: f64, max: f64, unit: &'static str) -> Self {
        Self {
            key,
            min,
            max,
            min_open: false,
            unit,
        }
    }

    /// `min < v ≤ max`: a time constant, a rate, a mass.
    pub const fn above_min(mut self) -> Self {
        self.min_open = true;
        self
    }

    /// Whether `v` is in the range (never NaN).
    pub fn contains(&self, v: f64) -> bool {
        let low = if self.min_open {
            v > self.min
        } else {
            v >= self.min
        };
        low && v <= self.max
    }

    fn describe(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let open = if self.min_open { "<" } else { "≤" };
        format!("{} {open} value ≤ {}{unit}", num(self.min), num(self.max))
    }

    /// Whether this range is the one of `path` (`gains.com_stiffness[1]`).
    pub fn matches(&self, path: &str) -> bool {
        matches_pattern(self.key, path)
    }
}

/// The ranges of one table of a file (`prefix` `control`: the law's keys, declared by the
/// law's crate relative to its table) or of the whole file (`prefix` empty).
#[derive(Debug, Clone, Copy)]
pub struct Table {
    pub prefix: &'static str,
    pub ranges: &'static [Range],
}

impl Table {
    pub const fn new(prefix: &'static str, ranges: &'static [Range]) -> Self {
        Self { prefix, ranges }
    }
}

/// The range of `path`: looked up in the table of the longest prefix that holds it.
pub fn range_of<'a>(tables: &'a [Table], path: &str) -> Option<&'a Range> {
    let mut best: Option<(&Table, &str)> = None;
    for t in tables {
        let rest = if t.prefix.is_empty() {
            Some(path)
        } else {
            path.strip_prefix(t.prefix).and_then(|r| r.strip_prefix('.'))
        };
        if let Some(rest) = rest {
            if best.is_none_or(|(b, _)| t.prefix.len() > b.prefix.len()) {
                best = Some((t, rest));
            }
        }
    }
    let (table, rest) = best?;
    table.ranges.iter().find(|r| r.matches(rest))
}

/// `[3]` → `[]`, then segment by segment, `*` matching any one segment.
fn matches_pattern(pattern: &str, path: &str) -> bool {
    let normal = strip_indices(path);
    let mut p = pattern.split('.');
    let mut k = normal.split('.');
    loop {
        match (p.next(), k.next()) {
            (None, None) => return true,
            (Some(a), Some(b)) => {
                let ok = a == b || a == "*" || (a == "*[]" && b.ends_with("[]"));
                if !ok {
                    return false;
                }
            }
            _ => return false,
        }
    }
}

fn strip_indices(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    let mut in_index = false;
    for c in path.chars() {
        match c {
            '[' => {
                in_index = true;
                out.push('[');
            }
            ']' => {
                in_index = false;
                out.push(']');
            }
            _ if in_index => {}
            _ => out.push(c),
        }
    }
    out
}

/// One number of a configuration: its path (`push[1].force[2]`) and value.
#[derive(Debug, Clone, PartialEq)]
pub struct Leaf {
    pub path: String,
    pub value: f64,
    /// Written as a TOML integer (a count, a rate in Hz given as an integer type).
    pub integer: bool,
}

/// Every number in `value`, depth first, with its dotted path.
pub fn numeric_leaves(value: &toml::Value) -> Vec<Leaf> {
    let mut out = Vec::new();
    walk(value, String::new(), &mut out);
    out
}

fn walk(value: &toml::Value, path: String, out: &mut Vec<Leaf>) {
    match value {
        toml::Value::Integer(i) => out.push(Leaf {
            path,
            value: *i as f64,
            integer: true,
        }),
        toml::Value::Float(f) => out.push(Leaf {
            path,
            value: *f,
            integer: false,
        }),
        toml::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                walk(item, format!("{path}[{i}]"), out);
            }
        }
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                walk(v, p, out);
            }
        }
        toml::Value::String(_) | toml::Value::Boolean(_) | toml::Value::Datetime(_) => {}
    }
}

/// Every number of `value` lies in its declared range; a number no range declares is an
/// error as well (the schema's table lacks it). Paths are relative to `value`.
pub fn check_ranges(value: &toml::Value, tables: &[Table]) -> Result<(), KeyError> {
    for leaf in numeric_leaves(value) {
        let Some(r) = range_of(tables, &leaf.path) else {
            return Err(KeyError::new(
                leaf.path,
                "has no declared plausible range (a defect of wbc: the schema's range table lacks this key)",
            ));
        };
        if !r.contains(leaf.value) {
            let unit = if r.unit.is_empty() {
                String::new()
            } else {
                format!(" {}", r.unit)
            };
            return Err(KeyError::new(
                leaf.path,
                format!(
                    "{}{unit} is outside the plausible range {}",
                    num(leaf.value),
                    r.describe()
                ),
            ));
        }
    }
    Ok(())
}

/// [`check_ranges`] on a serialisable configuration (a schema struct).
pub fn check_config<T: serde::Serialize>(config: &T, tables: &[Table]) -> Result<(), KeyError> {
    let value = toml::Value::try_from(config)
        .map_err(|e| KeyError::new("", format!("cannot serialise the configuration to check it: {e}")))?;
    check_ranges(&value, tables)
}

/// A value for the table-driven test: `path` set to `value` in an otherwise valid file.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub path: String,
    pub value: toml::Value,
}

/// For every number of `value` (a valid configuration as a TOML value): the values just
/// outside its range and the absurd ones (±1e300, ±inf, NaN; for an integer key the
/// integers outside). Errors name a number that no range declares.
pub fn out_of_range_cases(value: &toml::Value, tables: &[Table]) -> Result<Vec<Case>, String> {
    let mut cases = Vec::new();
    for leaf in numeric_leaves(value) {
        let Some(r) = range_of(tables, &leaf.path) else {
            return Err(format!("{}: no declared range", leaf.path));
        };
        if !(r.min.is_finite() && r.max.is_finite() && r.min <= r.max) {
            return Err(format!("{}: the range of `{}` is not finite", leaf.path, r.key));
        }
        let mut values = Vec::new();
        if leaf.integer {
            let below = if r.min_open { r.min } else { r.min - 1.0 };
            for v in [below.ceil(), r.max.floor() + 1.0, i64::MIN as f64] {
                if !r.contains(v) && v.abs() < 9.2e18 {
                    values.push(toml::Value::Integer(v as i64));
                }
            }
            if !r.contains(i64::MAX as f64) {
                values.push(toml::Value::Integer(i64::MAX));
            }
            values.push(toml::Value::Float(1e300));
        } else {
            let span = (r.max - r.min).abs().max(r.max.abs()).max(1e-9);
            let below = if r.min_open { r.min } else { r.min - 1e-3 * span };
            let above = r.max + 1e-3 * span;
            for v in [
                below,
                above,
                1e300,
                -1e300,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
            ] {
                if !r.contains(v) {
                    values.push(toml::Value::Float(v));
                }
            }
        }
        for v in values {
            cases.push(Case {
                path: leaf.path.clone(),
                value: v,
            });
        }
    }
    Ok(cases)
}

/// `value` with the number at `path` replaced.
pub fn with_value(value: &toml::Value, path: &str, new: toml::Value) -> toml::Value {
    let mut out = value.clone();
    if let Some(slot) = slot(&mut out, path) {
        *slot = new;
    }
    out
}

fn slot<'a>(value: &'a mut toml::Value, path: &str) -> Option<&'a mut toml::Value> {
    let mut here = value;
    for part in path.split('.') {
        let (name, indices) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        here = here.as_table_mut()?.get_mut(name)?;
        for idx in indices.split(']').filter(|s| !s.is_empty()) {
            let i: usize = idx.trim_start_matches('[').parse().ok()?;
            here = here.as_array_mut()?.get_mut(i)?;
        }
    }
    Some(here)
}

/// Walks every key of `valid` (a configuration the loader accepts, as TOML text), sets it
/// outside its range and checks that `load` refuses the text naming that key; returns
/// the number of cases tried, or every case that was accepted or blamed another key.
pub fn walk_every_key(
    valid: &str,
    tables: &[Table],
    load: impl Fn(&str) -> Result<(), crate::ConfigError>,
) -> Result<usize, Vec<String>> {
    let value: toml::Value =
        toml::from_str(valid).map_err(|e| vec![format!("the valid file does not parse: {e}")])?;
    if let Err(e) = load(valid) {
        return Err(vec![format!("the valid file is refused: {e}")]);
    }
    let cases = out_of_range_cases(&value, tables).map_err(|e| vec![e])?;
    let mut faults = Vec::new();
    for case in &cases {
        let text = toml::to_string(&with_value(&value, &case.path, case.value.clone()))
            .map_err(|e| vec![format!("cannot write the case {}: {e}", case.path)])?;
        match load(&text) {
            Ok(()) => faults.push(format!("{} = {} was accepted", case.path, case.value)),
            Err(crate::ConfigError::Invalid { key, message, .. }) => {
                if key != case.path {
                    faults.push(format!(
                        "{} = {}: refused under `{key}` instead: {message}",
                        case.path, case.value
                    ));
                }
            }
            Err(e) => faults.push(format!(
                "{} = {}: not a located error: {e}",
                case.path, case.value
            )),
        }
    }
    if faults.is_empty() {
        Ok(cases.len())
    } else {
        Err(faults)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RANGES_: &[Range] = &[
        Range::new("gains.k[]", 0.0, 100.0, "N/m"),
        Range::new("rate", 1.0, 1e4, "Hz").above_min(),
        Range::new("limits.*", 0.0, 60.0, "N·m"),
        Range::new("push[].force[]", -500.0, 500.0, "N"),
    ];

    const RANGES: &[Table] = &[Table::new("", RANGES_), Table::new("control", CONTROL)];
    const CONTROL: &[Range] = &[Range::new("k", 0.0, 1.0, "")];

    fn value(text: &str) -> toml::Value {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn patterns_match_indices_and_names() {
        assert!(RANGES_[0].matches("gains.k[2]"));
        assert!(!RANGES_[0].matches("gains.k"));
        assert!(!RANGES_[0].matches("gains.kd[0]"));
        assert!(RANGES_[2].matches("limits.l_knee"));
        assert!(!RANGES_[2].matches("limits.l_knee.x"));
        assert!(RANGES_[3].matches("push[11].force[0]"));
        assert_eq!(range_of(RANGES, "control.k"), Some(&CONTROL[0]));
        assert_eq!(range_of(RANGES, "rate"), Some(&RANGES_[1]));
        assert_eq!(range_of(RANGES, "control.rate"), None);
    }

    #[test]
    fn values_inside_pass_and_outside_fail_naming_the_key() {
        let ok =
            value("rate = 1000\ngains.k = [1.0, 100.0]\nlimits.a = 0.0\n[[push]]\nforce = [0.0, 1, -500]\n");
        check_ranges(&ok, RANGES).unwrap();
        let e = check_ranges(&value("rate = 1"), RANGES).unwrap_err();
        assert_eq!(e.key, "rate");
        assert!(e.message.contains("1 < value ≤ 10000 Hz"), "{e}");
        let e = check_ranges(&value("gains.k = [1.0, 1e300]"), RANGES).unwrap_err();
        assert_eq!(e.key, "gains.k[1]");
        assert!(e.message.starts_with("1e300 N/m is outside"), "{e}");
        let e = check_ranges(&value("limits.b = nan"), RANGES).unwrap_err();
        assert_eq!(e.key, "limits.b");
    }

    #[test]
    fn a_number_without_a_range_is_refused() {
        let e = check_ranges(&value("gains.kp = 3.0"), RANGES).unwrap_err();
        assert_eq!(e.key, "gains.kp");
        assert!(e.message.contains("no declared plausible range"), "{e}");
        assert!(out_of_range_cases(&value("other = 1"), RANGES).is_err());
    }

    #[test]
    fn cases_lie_outside_and_replace_the_one_key() {
        let v = value("rate = 100\ngains.k = [1.0, 2.0]\n");
        let cases = out_of_range_cases(&v, RANGES).unwrap();
        assert!(cases
            .iter()
            .any(|c| c.path == "rate" && c.value == toml::Value::Integer(1)));
        assert!(cases.iter().any(|c| c.path == "gains.k[1]"));
        for c in &cases {
            let changed = with_value(&v, &c.path, c.value.clone());
            let e = check_ranges(&changed, RANGES).unwrap_err();
            assert_eq!(e.key, c.path, "{c:?}");
            // Only that key changed.
            let before = numeric_leaves(&v);
            let after = numeric_leaves(&changed);
            for (b, a) in before.iter().zip(&after) {
                assert!(b.path == c.path || b == a, "{c:?}");
            }
        }
    }

    #[test]
    fn the_walk_finds_a_loader_that_accepts_too_much() {
        let valid = "rate = 100\n";
        let strict = |text: &str| {
            let v: toml::Value = toml::from_str(text).unwrap();
            check_ranges(&v, RANGES)
                .map_err(|e| crate::Source::new(text, "f.toml", crate::KeyStyle::Bare).error(&e))
        };
        assert!(walk_every_key(valid, RANGES, strict).unwrap() >= 4);
        let lax = |_: &str| Ok(());
        let faults = walk_every_key(valid, RANGES, lax).unwrap_err();
        assert!(faults.iter().all(|f| f.contains("was accepted")), "{faults:?}");
    }
}
