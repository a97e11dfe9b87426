//! Reading a recording written by `wbc-probe record` (or any CSV with the same header
//! names, e.g. a synthetic one in a test).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::record::{meta_path, RecordingMeta};
use crate::ProbeError;

/// A recording in memory, column by column. Empty cells are NaN.
#[derive(Debug, Clone)]
pub struct Recording {
    path: PathBuf,
    names: Vec<String>,
    index: HashMap<String, usize>,
    columns: Vec<Vec<f64>>,
    /// The sidecar, when it exists next to the CSV.
    pub meta: Option<RecordingMeta>,
}

impl Recording {
    /// Reads `path` (and `NAME.meta.json` beside it, if present). Every cell must be empty
    /// or a number; errors name the file, line and column.
    pub fn load(path: &Path) -> Result<Self, ProbeError> {
        let text =
            std::fs::read_to_string(path).map_err(|e| ProbeError::file(path, format!("cannot read: {e}")))?;
        let mut rec = Self::parse(&text, path)?;
        let mp = meta_path(path);
        if mp.exists() {
            let meta_text = std::fs::read_to_string(&mp)
                .map_err(|e| ProbeError::file(&mp, format!("cannot read: {e}")))?;
            let meta: RecordingMeta = serde_json::from_str(&meta_text).map_err(|e| ProbeError::Parse {
                path: mp.clone(),
                line: e.line(),
                message: e.to_string(),
            })?;
            rec.meta = Some(meta);
        }
        Ok(rec)
    }

    /// Parses CSV text; `path` is only used in error messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ProbeError> {
        let err = |line: usize, message: String| ProbeError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text.lines();
        let header = lines
            .next()
            .ok_or_else(|| err(1, "empty file: no header".into()))?;
        let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut index = HashMap::new();
        for (i, n) in names.iter().enumerate() {
            if n.is_empty() {
                return Err(err(1, format!("column {} has no name", i + 1)));
            }
            if index.insert(n.clone(), i).is_some() {
                return Err(err(1, format!("column `{n}` appears twice")));
            }
        }
        let mut columns = vec![Vec::new(); names.len()];
        for (k, line) in lines.enumerate() {
            let lineno = k + 2;
            if line.trim().is_empty() {
                continue;
            }
            let mut count = 0;
            for (i, cell) in line.split(',').enumerate() {
                count += 1;
                if i >= names.len() {
                    continue;
                }
                let cell = cell.trim();
                let v = if cell.is_empty() {
                    f64::NAN
                } else {
                    cell.parse::<f64>().map_err(|_| {
                        err(lineno, format!("column `{}`: `{cell}` is not a number", names[i]))
                    })?
                };
                columns[i].push(v);
            }
            if count != names.len() {
                return Err(err(lineno, format!("{count} cells for {} columns", names.len())));
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            names,
            index,
            columns,
            meta: None,
        })
    }

    /// The first `rows` rows only.
    pub fn truncated(&self, rows: usize) -> Self {
        let mut r = self.clone();
        for c in &mut r.columns {
            c.truncate(rows);
        }
        r
    }

    /// The file read.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// True without rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Column names in file order.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// A column, if present.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.index.get(name).map(|&i| self.columns[i].as_slice())
    }

    /// A column that must be present; the error names the file and the column.
    pub fn column(&self, name: &str) -> Result<&[f64], ProbeError> {
        self.get(name).ok_or_else(|| ProbeError::Parse {
            path: self.path.clone(),
            line: 1,
            message: format!("no column `{name}` (not a wbc-probe recording?)"),
        })
    }

    /// Name of the joint of column `tau_i`: from the sidecar, else `joint i`.
    pub fn joint_name(&self, i: usize) -> String {
        self.meta
            .as_ref()
            .and_then(|m| m.joint_names.get(i).cloned())
            .unwrap_or_else(|| format!("joint {i}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_line_and_column() {
        let p = Path::new("x.csv");
        let e = Recording::parse("a,b\n1,2\n3,oops\n", p).unwrap_err().to_string();
        assert!(e.contains("x.csv:3") && e.contains("`b`"), "{e}");
        let e = Recording::parse("a,b\n1\n", p).unwrap_err().to_string();
        assert!(e.contains("x.csv:2") && e.contains("1 cells for 2"), "{e}");
        let r = Recording::parse("a,b\n1,\n", p).unwrap();
        assert!(r.get("b").unwrap()[0].is_nan());
    }
}
