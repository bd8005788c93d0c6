//! Numeric tables (named columns of numbers) written as CSV and JSON.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use super::write_file;
use crate::Error;

/// A table of numbers: one name per column, rows of equal length.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Table {
    /// Column names (CSV header).
    pub columns: Vec<String>,
    /// The rows.
    pub rows: Vec<Vec<f64>>,
}

impl Table {
    /// A table from columns of equal length, given as `(name, values)`.
    ///
    /// Fails if the columns differ in length.
    pub fn from_columns(columns: &[(&str, &[f64])]) -> Result<Self, String> {
        let len = columns.first().map_or(0, |(_, v)| v.len());
        if let Some((name, v)) = columns.iter().find(|(_, v)| v.len() != len) {
            return Err(format!(
                "column {name} has {} values, expected {len}",
                v.len()
            ));
        }
        Ok(Table {
            columns: columns.iter().map(|(n, _)| n.to_string()).collect(),
            rows: (0..len)
                .map(|i| columns.iter().map(|(_, v)| v[i]).collect())
                .collect(),
        })
    }

    /// A table from columns with owned names, as a target collects them
    /// (see [`Table::from_columns`]).
    pub fn from_named_columns(columns: &[(String, Vec<f64>)]) -> Result<Self, String> {
        let columns: Vec<(&str, &[f64])> = columns
            .iter()
            .map(|(name, values)| (name.as_str(), values.as_slice()))
            .collect();
        Self::from_columns(&columns)
    }

    /// A table from rows as long as `columns`.
    ///
    /// Fails if a row has another length.
    pub fn from_rows(
        columns: &[&str],
        rows: impl IntoIterator<Item = Vec<f64>>,
    ) -> Result<Self, String> {
        let rows: Vec<Vec<f64>> = rows.into_iter().collect();
        if let Some((i, row)) = rows
            .iter()
            .enumerate()
            .find(|(_, row)| row.len() != columns.len())
        {
            return Err(format!(
                "row {i} has {} values, expected {}",
                row.len(),
                columns.len()
            ));
        }
        Ok(Table {
            columns: columns.iter().map(|n| n.to_string()).collect(),
            rows,
        })
    }

    /// The table as CSV: a header line, then one line per row. Numbers use
    /// Rust's shortest round-trip formatting.
    pub fn to_csv(&self) -> String {
        let mut csv = self.columns.join(",");
        csv.push('\n');
        for row in &self.rows {
            for (i, x) in row.iter().enumerate() {
                if i > 0 {
                    csv.push(',');
                }
                let _ = write!(csv, "{x:?}");
            }
            csv.push('\n');
        }
        csv
    }

    /// The table as JSON: `{"columns": [...], "rows": [[...], ...]}`.
    pub fn to_json(&self) -> Result<Vec<u8>, Error> {
        serde_json::to_vec(self).map_err(|e| Error::json("table", e))
    }

    /// Writes `<dir>/<name>.csv` and `<dir>/<name>.json` and returns their
    /// file names.
    pub fn write(&self, dir: &Path, name: &str) -> Result<[String; 2], Error> {
        let csv = format!("{name}.csv");
        let json = format!("{name}.json");
        write_file(&dir.join(&csv), self.to_csv().as_bytes())?;
        write_file(&dir.join(&json), &self.to_json()?)?;
        Ok([csv, json])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_json() {
        let t = Table::from_columns(&[("n", &[1.0, 2.0]), ("e", &[0.1, 1e-20])]).expect("table");
        assert_eq!(t.to_csv(), "n,e\n1.0,0.1\n2.0,1e-20\n");
        let json: serde_json::Value =
            serde_json::from_slice(&t.to_json().expect("json")).expect("parse");
        assert_eq!(json["columns"][1], "e");
        assert_eq!(json["rows"][1][1], 1e-20);
    }

    #[test]
    fn ragged_columns_are_rejected() {
        assert!(Table::from_columns(&[("a", &[1.0]), ("b", &[])]).is_err());
        assert!(Table::from_rows(&["a", "b"], [vec![1.0, 2.0], vec![3.0]]).is_err());
    }

    #[test]
    fn rows_and_named_columns_give_the_same_table() {
        let by_columns = Table::from_columns(&[("n", &[1.0, 2.0]), ("e", &[0.1, 0.2])]);
        let by_rows = Table::from_rows(&["n", "e"], [vec![1.0, 0.1], vec![2.0, 0.2]]);
        let named = Table::from_named_columns(&[
            ("n".to_string(), vec![1.0, 2.0]),
            ("e".to_string(), vec![0.1, 0.2]),
        ]);
        assert_eq!(by_columns, by_rows);
        assert_eq!(by_columns, named);
    }
}
