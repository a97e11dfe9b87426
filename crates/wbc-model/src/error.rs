//! The tool's failures and the exit code each maps to.

use wbc_dynamics::ModelError;

/// Exit code of a run that failed because of what the user gave it (also clap's code for
/// usage errors).
pub const EXIT_INPUT: u8 = 2;
/// Exit code of any other failure (e.g. the output cannot be written).
pub const EXIT_OTHER: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// The model could not be loaded or reduced; the message names file and line.
    #[error("{0}")]
    Model(#[from] ModelError),
    #[error("{path}: cannot read the states: {source}")]
    ReadStates {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Malformed or mistyped JSON; `line` and `column` come from serde_json (1-based).
    #[error("{path}:{line}:{column}: {message}")]
    Json {
        path: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// Input that parses but does not fit the model (unknown joints, bad quaternion, …).
    #[error("{0}")]
    Input(String),
    #[error("cannot write the output: {0}")]
    Output(#[source] std::io::Error),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Model(_) | CliError::ReadStates { .. } | CliError::Json { .. } | CliError::Input(_) => {
                EXIT_INPUT
            }
            CliError::Output(_) => EXIT_OTHER,
        }
    }

    /// Turns a serde_json error into one that starts with `file:line:column`, the form
    /// editors and terminals turn into a link.
    pub fn json(path: &str, e: serde_json::Error) -> Self {
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
        CliError::Json {
            path: path.to_string(),
            line: e.line(),
            column: e.column(),
            message,
        }
    }
}

/// The names among `candidates` closest to `name` (edit distance at most a third of its
/// length, at least 2), for "did you mean" hints.
pub fn suggest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let budget = (name.chars().count() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| (edit_distance(name, c), c))
        .filter(|(d, _)| *d <= budget)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// `name`, or `name (did you mean X?)` when some candidate is close.
pub fn with_hint<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> String {
    match suggest(name, candidates) {
        Some(s) => format!("`{name}` (did you mean `{s}`?)"),
        None => format!("`{name}`"),
    }
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitute = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = substitute.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// `a, b, c` with each name in backticks.
pub fn list(names: &[impl AsRef<str>]) -> String {
    names
        .iter()
        .map(|n| format!("`{}`", n.as_ref()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_insertions_deletions_substitutions() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("knee", ""), 4);
        assert_eq!(edit_distance("l_kne", "l_knee"), 1);
        assert_eq!(edit_distance("l_knee", "r_knee"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
    }

    #[test]
    fn suggestion_is_the_closest_name_within_budget() {
        let joints = ["l_knee", "r_knee", "torso_pitch"];
        assert_eq!(suggest("l_kne", joints), Some("l_knee"));
        assert_eq!(suggest("torso_ptch", joints), Some("torso_pitch"));
        assert_eq!(suggest("neck_yaw", joints), None);
    }

    #[test]
    fn json_errors_start_with_file_line_column() {
        let e = serde_json::from_str::<Vec<f64>>("[1,\n  true]").unwrap_err();
        let msg = CliError::json("s.json", e).to_string();
        assert!(msg.starts_with("s.json:2:"), "{msg}");
        assert!(!msg.contains("at line"), "{msg}");
    }
}
