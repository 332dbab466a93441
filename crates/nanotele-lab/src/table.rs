//! Reading numeric columns from a CSV file with a header row, with one-line errors that name
//! the file, the row and the column. Shared by every input that is a table (a force curve, a
//! recorded input/output pair).

use std::path::Path;

/// Errors reading a table.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// The file could not be read or parsed as CSV.
    #[error("cannot read {path}: {detail}")]
    Read {
        /// Path.
        path: String,
        /// What failed.
        detail: String,
    },
    /// A column is missing.
    #[error("{path}: no column `{column}` (columns: {available})")]
    MissingColumn {
        /// Path.
        path: String,
        /// Missing column.
        column: String,
        /// Columns present.
        available: String,
    },
    /// A value is not a finite number of magnitude at most [`MAX_MAGNITUDE`].
    #[error(
        "{path}, data row {row}, column `{column}`: `{value}` is not a finite number of magnitude at most 1e100"
    )]
    NotFinite {
        /// Path.
        path: String,
        /// 1-based data row.
        row: usize,
        /// Column.
        column: String,
        /// Text found.
        value: String,
    },
}

/// Largest magnitude of a value in a table or a dataset. Larger finite values (a column
/// alternating +-1e308) make differences, squares and plot axes leave the floating-point range;
/// no recorded quantity of this model comes near it.
pub const MAX_MAGNITUDE: f64 = 1e100;

/// Whether `v` is finite and of magnitude at most [`MAX_MAGNITUDE`].
pub fn within_magnitude(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_MAGNITUDE
}

/// File text as shown in a one-line error: control characters escaped (a header cell may
/// hold a line break), at most 120 characters.
pub fn shown(text: &str) -> String {
    let escaped: String = text
        .chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect();
    if escaped.chars().count() > 120 {
        escaped.chars().take(117).collect::<String>() + "..."
    } else {
        escaped
    }
}

/// Read the named columns of `path` as finite numbers, one vector per name, in the order given.
pub fn read_columns(path: &Path, names: &[&str]) -> Result<Vec<Vec<f64>>, TableError> {
    let p = path.display().to_string();
    let read = |detail: String| TableError::Read {
        path: p.clone(),
        detail,
    };
    let mut r = csv::Reader::from_path(path).map_err(|e| read(e.to_string()))?;
    let headers = r.headers().map_err(|e| read(e.to_string()))?.clone();
    let index: Vec<usize> = names
        .iter()
        .map(|name| {
            headers
                .iter()
                .position(|h| h.trim() == *name)
                .ok_or_else(|| TableError::MissingColumn {
                    path: p.clone(),
                    column: (*name).into(),
                    available: shown(&headers.iter().collect::<Vec<_>>().join(", ")),
                })
        })
        .collect::<Result<_, _>>()?;
    let mut cols = vec![Vec::new(); names.len()];
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| read(e.to_string()))?;
        for (c, &j) in index.iter().enumerate() {
            let s = rec.get(j).unwrap_or("").trim();
            match s.parse::<f64>() {
                Ok(v) if within_magnitude(v) => cols[c].push(v),
                _ => {
                    return Err(TableError::NotFinite {
                        path: p.clone(),
                        row: i + 1,
                        column: names[c].into(),
                        value: shown(s),
                    });
                }
            }
        }
    }
    Ok(cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Regression found by `tests/fuzz_tables.rs`: a header with a carriage return and a
    /// quoted cell spanning lines made a many-line "no column" error.
    #[test]
    fn errors_stay_on_one_line_whatever_the_file_holds() {
        let dir = tempfile::tempdir().unwrap();
        for text in [
            "\rL?C&\"\u{6741d},\n1,2\n",
            "position_m,force_n\n1,\"a\nb\"\n",
            "position_m,force_n\n1,1e308\n",
        ] {
            let path = dir.path().join("t.csv");
            std::fs::write(&path, text).unwrap();
            let e = read_columns(&path, &["position_m", "force_n"]).unwrap_err();
            let m = e.to_string();
            assert!(!m.contains('\n') && !m.contains('\r'), "{m:?}");
            assert!(m.len() < 400, "{m:?}");
        }
    }
}
