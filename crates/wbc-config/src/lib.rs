//! Configuration files of the wbc binaries: TOML read once, every error located.
//!
//! One set of rules for `config/controller.toml`, `config/plant.toml` and any file that
//! is read later:
//!
//! * Every table rejects unknown keys (`#[serde(deny_unknown_fields)]` on the schema) and a
//!   key given twice is an error; so is a key that was renamed ([`Renamed`]), with the
//!   new name.
//! * Every error carries the file, the 1-based line and column and the dotted key path
//!   (`control.gains.com_stiffness[1]`), found by parsing the text a second time with
//!   spans ([`toml::de::DeTable`]). A key the file does not have (a default that is wrong
//!   for this model) is named without a line.
//! * A path in a file (the model) is relative to the directory of that file
//!   ([`Source::resolve`]), never to the current directory or to the build tree.
//! * Every number has a plausible range declared beside its schema ([`Range`], checked by
//!   [`check_config`] on defaults and file alike; a number without one is refused), and
//!   [`walk_every_key`] lets each binary's tests try every key outside its range. Errors
//!   say what was expected and print the value as a person reads it ([`num`]).
//!
//! Each binary keeps its schema (the serde structs) and its own checks; this crate has
//! the machinery they share, and the tables several files have ([`ChannelsConfig`],
//! [`RealtimeConfig`]).

mod channels;
mod check;
mod locate;
mod ranges;
mod realtime;

use std::fmt;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use toml::de::DeTable;

pub use channels::ChannelsConfig;
pub use check::{at_most, each, finite, non_negative, num, positive, sole_interval, MIN_SOLE_WIDTH};
pub use locate::line_column;
pub use ranges::{
    check_config, check_ranges, numeric_leaves, out_of_range_cases, range_of, walk_every_key, with_value,
    Case, Leaf, Range, Table,
};
pub use realtime::RealtimeConfig;

/// A problem with one key: its dotted path (`push[1].link`) and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyError {
    pub key: String,
    pub message: String,
}

impl KeyError {
    pub fn new(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            message: message.into(),
        }
    }

    /// The same problem seen from the enclosing table: a key of `[control]` checked by the
    /// law's own crate (`gains.posture_damping`) becomes `control.gains.posture_damping`.
    pub fn within(mut self, table: &str) -> Self {
        self.key = if self.key.is_empty() {
            table.to_string()
        } else {
            format!("{table}.{}", self.key)
        };
        self
    }
}

impl fmt::Display for KeyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

impl std::error::Error for KeyError {}

/// How an error names its key, as each binary has always printed it: the controller
/// `file:3:1: key `loop.rate`: …` (and says when the key is not in the file), the plant
/// `file:3:1: contact.friction: …`. Scripts and tests match on both.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyStyle {
    /// ``key `a.b` ``, and ` (not in the file: its default)` for a key without a line.
    Quoted,
    /// `a.b`.
    Bare,
}

/// Why a configuration cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{}: cannot read the configuration: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Located in the file: `FILE:LINE:COLUMN: key: message`.
    #[error("{}", located(path, *line, *column, key, message, *style))]
    Invalid {
        path: PathBuf,
        /// 1-based; 0 when the key is not in the file (a default value is wrong for this
        /// model).
        line: usize,
        column: usize,
        /// Dotted key path; empty for a syntax error that is not about one key.
        key: String,
        message: String,
        style: KeyStyle,
    },
    /// A file the configuration names (the model) cannot be loaded.
    #[error("{}: cannot load the {what}: {source}", path.display())]
    Load {
        path: PathBuf,
        what: &'static str,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

fn located(path: &Path, line: usize, column: usize, key: &str, message: &str, style: KeyStyle) -> String {
    let mut s = path.display().to_string();
    if line > 0 {
        s.push_str(&format!(":{line}:{column}"));
    }
    if !key.is_empty() {
        match style {
            KeyStyle::Quoted => {
                s.push_str(&format!(": key `{key}`"));
                if line == 0 {
                    s.push_str(" (not in the file: its default)");
                }
            }
            KeyStyle::Bare => s.push_str(&format!(": {key}")),
        }
    }
    s.push_str(": ");
    s.push_str(message);
    s
}

/// A key that has a new name: the old one is refused with the new one in the message,
/// rather than as an unknown field. `old` and `new` are dotted paths; a table of an
/// array of tables (`[[push]]`) is named without an index (`push.start`).
#[derive(Debug, Clone, Copy)]
pub struct Renamed {
    pub old: &'static str,
    pub new: &'static str,
}

/// The text of a configuration and where it came from, to parse it and to locate the
/// keys of later errors in it.
#[derive(Debug, Clone)]
pub struct Source {
    pub path: PathBuf,
    pub text: String,
    pub style: KeyStyle,
}

impl Source {
    pub fn new(text: &str, path: impl AsRef<Path>, style: KeyStyle) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            text: text.to_string(),
            style,
        }
    }

    /// Reads `path`.
    pub fn read(path: impl AsRef<Path>, style: KeyStyle) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Self::new(&text, path, style))
    }

    /// Deserialises the text into the schema `T`; syntax, type, unknown-key,
    /// duplicate-key and renamed-key errors are located.
    pub fn parse<T: DeserializeOwned>(&self, renamed: &[Renamed]) -> Result<T, ConfigError> {
        if let Ok(doc) = DeTable::parse(&self.text) {
            for r in renamed {
                if let Some((key, _)) = locate::find_all(doc.get_ref(), r.old).first() {
                    let new = r.new.rsplit('.').next().unwrap_or(r.new);
                    return Err(self.error(&KeyError::new(
                        key.clone(),
                        format!("is now `{new}` ({}; keys in seconds end in `_s`)", r.new),
                    )));
                }
            }
        }
        toml::from_str(&self.text).map_err(|e| {
            let (line, column, key) = match e.span() {
                Some(span) => {
                    let (l, c) = line_column(&self.text, span.start);
                    let mut key = self.key_at(span.start);
                    if key.is_empty() {
                        // A duplicate key makes the document unparsable for `key_at`; its
                        // span covers the key itself.
                        key = self.text.get(span).unwrap_or_default().trim().to_string();
                    }
                    (l, c, key)
                }
                None => (0, 0, String::new()),
            };
            self.invalid(line, column, key, e.message().trim().to_string())
        })
    }

    fn invalid(&self, line: usize, column: usize, key: String, message: String) -> ConfigError {
        ConfigError::Invalid {
            path: self.path.clone(),
            line,
            column,
            key,
            message,
            style: self.style,
        }
    }

    /// Locates a key problem found after parsing (a bad value, a name the model lacks).
    pub fn error(&self, e: &KeyError) -> ConfigError {
        let (line, column) = self.locate(&e.key).unwrap_or((0, 0));
        self.invalid(line, column, e.key.clone(), e.message.clone())
    }

    /// 1-based line and column of `key` (of its deepest part in the file: a key missing
    /// from the file is reported where its table is).
    pub fn locate(&self, key: &str) -> Option<(usize, usize)> {
        let offset = locate::offset_of(&self.text, key)?;
        Some(line_column(&self.text, offset))
    }

    /// The key path at byte `offset` of the text (where the parser or serde complained).
    pub fn key_at(&self, offset: usize) -> String {
        locate::key_at(&self.text, offset)
    }

    /// The directory of the file: what relative paths in it are relative to.
    pub fn dir(&self) -> &Path {
        match self.path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        }
    }

    /// The file that `path`, the value of `key`, names: absolute as given, relative to the
    /// directory of this configuration file. It must exist; an empty path is an error too
    /// (a configuration names its model, no default could know where the file is put).
    pub fn resolve(&self, key: &str, path: &Path) -> Result<PathBuf, ConfigError> {
        if path.as_os_str().is_empty() {
            return Err(self.error(&KeyError::new(
                key,
                "names no file: give the URDF, relative to the directory of this file",
            )));
        }
        let file = if path.is_absolute() {
            path.to_path_buf()
        } else {
            self.dir().join(path)
        };
        if file.is_file() {
            Ok(file)
        } else {
            Err(self.error(&KeyError::new(
                key,
                format!(
                    "`{}` is not a file (looked for {}; a relative path is relative to the directory of this file)",
                    path.display(),
                    file.display()
                ),
            )))
        }
    }
}

#[cfg(test)]
mod tests;
