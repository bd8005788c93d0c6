//! The [`Target`] trait: what a reproduction target provides to the harness.

use std::path::Path;

use rl_core::seed::Seed;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::{Mode, ReportSection};
use crate::Error;

/// What one cell computed: any JSON value (typically an object of series).
///
/// Targets convert their own typed outputs with [`to_json`] and
/// [`from_json`]. Non-finite floats cannot be represented; keep them out.
pub type CellOutput = serde_json::Value;

/// One cell of a target's grid: a configuration and a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSpec {
    /// Stable id, unique within the target; it names the cell's file and
    /// labels its seed, so it must never change meaning. Allowed
    /// characters: ASCII letters, digits and `. _ - = +`.
    pub id: String,
    /// The cell's configuration. A cached cell is reused only if its stored
    /// configuration equals this one.
    pub config: serde_json::Value,
}

impl CellSpec {
    /// A cell with the configuration `config`.
    pub fn new(id: impl Into<String>, config: &impl Serialize) -> Result<Self, Error> {
        let id = id.into();
        let config = to_json(&format!("configuration of cell {id}"), config)?;
        Ok(CellSpec { id, config })
    }

    /// The configuration, as the target's own type.
    pub fn config_as<T: DeserializeOwned>(&self) -> Result<T, Error> {
        from_json(&format!("configuration of cell {}", self.id), &self.config)
    }
}

/// A reproduction target: one of the thesis's figures or tables
/// (DESIGN.md, section 6).
///
/// The harness asks for the grid of cells, runs each cell on a worker
/// thread with its own seed, caches it, and finally hands all cells to
/// [`Target::report`]. Nothing a target computes may depend on anything but
/// the cell's configuration and seed.
pub trait Target: Sync {
    /// The id used in the report and on the command line, e.g. `"F5.2"`.
    fn id(&self) -> &'static str;

    /// A one-line title.
    fn title(&self) -> &'static str;

    /// The cells to run in `mode`, in report order. Should be cheap.
    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error>;

    /// Computes one cell. `seed` is
    /// `Seed::root(root).child(self.id()).child(&cell.id)`; derive every
    /// random stream from it.
    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error>;

    /// Whether the target's results are a function of the seed alone. A
    /// target that measures wall time is not: its reports differ from run
    /// to run (and between a sharded and a single run), so byte-for-byte
    /// comparisons leave it out (`reproduce --list --seeded`).
    fn seeded(&self) -> bool {
        true
    }

    /// The reading this target runs under (`None`: the target has one
    /// reading only; it runs under every `--reading`).
    fn reading(&self) -> Option<super::Reading> {
        None
    }

    /// Version of this target's cell output. Bump it when the shape or
    /// the meaning of what [`Target::run_cell`] returns changes without a
    /// change of the cells' configurations: cached cells of another version
    /// are then recomputed, never read as the new type. 0 (the default) is
    /// not written into cell files.
    fn output_version(&self) -> u32 {
        0
    }

    /// An estimate of the work of `cell`, in arbitrary units, used to
    /// balance shards (`reproduce --shard K/N`). Only ratios between cells
    /// matter. The default, [`estimated_cost`](super::shard::estimated_cost),
    /// counts the episodes times the value functions of every agent
    /// configuration in the cell.
    fn cost(&self, cell: &CellSpec) -> f64 {
        super::shard::estimated_cost(&cell.config)
    }

    /// Builds the report section from all cells of `mode` (in the order of
    /// [`Target::cells`]), writing series and figures into `out_dir`
    /// (`<out>/<id>/`, already created). Must be deterministic: the same
    /// cells give byte-identical files and section.
    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error>;
}

/// The [`Error::Cell`] for a failure of `cell` of target `target`, as a
/// closure for `map_err`.
pub fn cell_error<'a, E: std::fmt::Display>(
    target: &'a str,
    cell: &'a CellSpec,
) -> impl Fn(E) -> Error + 'a {
    move |e| Error::Cell {
        target: target.to_string(),
        cell: cell.id.clone(),
        message: e.to_string(),
    }
}

/// Serialises `value` to JSON; `what` names it in the error.
pub fn to_json(what: &str, value: &impl Serialize) -> Result<serde_json::Value, Error> {
    serde_json::to_value(value).map_err(|e| Error::json(what, e))
}

/// Deserialises `value`; `what` names it in the error.
pub fn from_json<T: DeserializeOwned>(what: &str, value: &serde_json::Value) -> Result<T, Error> {
    T::deserialize(value).map_err(|e| Error::json(what, e))
}

/// The seed of a cell: a function of the root seed, the target id and the
/// cell id only.
pub fn cell_seed(root: u64, target: &str, cell: &str) -> Seed {
    Seed::root(root).child(target).child(cell)
}

/// Checks that `id` is a valid cell id (see [`CellSpec::id`]).
pub fn validate_cell_id(id: &str) -> Result<(), &'static str> {
    if id.is_empty() {
        return Err("empty");
    }
    if id.len() > 100 {
        return Err("longer than 100 bytes");
    }
    if id.starts_with('.') {
        return Err("starts with '.'");
    }
    if !id
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"._-=+".contains(&b))
    {
        return Err("only ASCII letters, digits and . _ - = + are allowed");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_seed_is_the_documented_path() {
        assert_eq!(
            cell_seed(5, "F5.2", "gt=0.3"),
            Seed::root(5).child("F5.2").child("gt=0.3")
        );
        assert_ne!(
            cell_seed(5, "F5.2", "gt=0.3"),
            cell_seed(6, "F5.2", "gt=0.3")
        );
        assert_ne!(
            cell_seed(5, "F5.2", "gt=0.3"),
            cell_seed(5, "F5.3", "gt=0.3")
        );
        assert_ne!(
            cell_seed(5, "F5.2", "gt=0.3"),
            cell_seed(5, "F5.2", "gt=0.5")
        );
    }

    #[test]
    fn cell_ids_must_be_safe_file_names() {
        for ok in ["gt=0.3", "eps-0.1_run+3", "a"] {
            assert_eq!(validate_cell_id(ok), Ok(()), "{ok}");
        }
        for bad in [
            "",
            ".",
            "..",
            ".hidden",
            "a/b",
            "a\\b",
            "a b",
            "é",
            &"x".repeat(101),
        ] {
            assert!(validate_cell_id(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn spec_config_round_trips() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct C {
            gt: f64,
            n: u32,
        }
        let spec = CellSpec::new("c", &C { gt: 0.1, n: 3 }).ok();
        let back: Option<C> = spec.as_ref().and_then(|s| s.config_as().ok());
        assert_eq!(back, Some(C { gt: 0.1, n: 3 }));
        let wrong: Result<Vec<u8>, _> = spec.map_or(Ok(vec![]), |s| s.config_as());
        assert!(wrong.is_err());
    }
}
