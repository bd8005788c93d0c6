//! What every target shares: the typed form of a target ([`Experiment`]:
//! grid -> configurations -> runs -> report section), the cell of one run at
//! one grid point ([`RunCell`]), and the writing of series files.

use std::fmt::Display;
use std::path::Path;

use rl_core::seed::Seed;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::Error;
use crate::reproduce::report::report_error;
use crate::reproduce::table::Table;
use crate::reproduce::target::{cell_error, from_json, to_json};
use crate::reproduce::{CellOutput, CellSpec, Mode, Reading, ReportSection, Target};

/// A reproduction target with typed cells: a grid of configurations, a run
/// per configuration and a report section built from the finished runs.
///
/// Every `Experiment` is a [`Target`]: the conversions to and from the
/// harness's JSON cells, and the errors of failed runs, are done once, here.
pub trait Experiment: Sync {
    /// A cell's configuration: everything its run needs.
    type Cell: Serialize + DeserializeOwned;
    /// What a run keeps.
    type Output: Serialize + DeserializeOwned;
    /// Why a run can fail.
    type RunError: Display;

    /// See [`Target::id`].
    fn id(&self) -> &'static str;

    /// See [`Target::title`].
    fn title(&self) -> &'static str;

    /// See [`Target::seeded`]: false for a target that measures wall time.
    fn seeded(&self) -> bool {
        true
    }

    /// See [`Target::reading`].
    fn reading(&self) -> Option<Reading> {
        None
    }

    /// See [`Target::output_version`]: bump it when [`Experiment::Output`]
    /// changes shape or meaning while the cells stay the same.
    fn output_version(&self) -> u32 {
        0
    }

    /// The cells of `mode` with their ids, in report order (see
    /// [`CellSpec::id`] for the ids).
    fn grid(&self, mode: Mode) -> Vec<(String, Self::Cell)>;

    /// Computes one cell from `seed` (see [`Target::run_cell`]).
    fn run(&self, cell: &Self::Cell, seed: Seed) -> Result<Self::Output, Self::RunError>;

    /// The report section from the finished cells of `mode`, in grid order,
    /// writing series and figures into `dir` (see [`Target::report`]).
    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error>;
}

/// A finished cell of an [`Experiment`]: its configuration and its output.
pub type Done<E> = (<E as Experiment>::Cell, <E as Experiment>::Output);

impl<E: Experiment> Target for E {
    fn id(&self) -> &'static str {
        Experiment::id(self)
    }

    fn title(&self) -> &'static str {
        Experiment::title(self)
    }

    fn seeded(&self) -> bool {
        Experiment::seeded(self)
    }

    fn reading(&self) -> Option<Reading> {
        Experiment::reading(self)
    }

    fn output_version(&self) -> u32 {
        Experiment::output_version(self)
    }

    fn cells(&self, mode: Mode) -> Result<Vec<CellSpec>, Error> {
        self.grid(mode)
            .into_iter()
            .map(|(id, cell)| CellSpec::new(id, &cell))
            .collect()
    }

    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let config: E::Cell = cell.config_as()?;
        let id = Experiment::id(self);
        let output = self.run(&config, seed).map_err(cell_error(id, cell))?;
        to_json(&format!("{id} output"), &output)
    }

    fn report(
        &self,
        mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let done = cells
            .iter()
            .map(|(spec, output)| {
                let output = from_json(&format!("output of {}", spec.id), output)?;
                Ok((spec.config_as()?, output))
            })
            .collect::<Result<Vec<_>, Error>>()?;
        self.section(mode, &done, out_dir)
    }
}

/// One run at one point of a target's grid.
///
/// `point` holds the coordinates of the grid point that the report groups
/// by; it is flattened into the cell's configuration, so a cell file has the
/// keys `run`, `config` and those of the point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunCell<C, P = ()> {
    /// The grid point.
    #[serde(flatten)]
    pub point: P,
    /// Run index.
    pub run: u32,
    /// The run: every hyperparameter.
    pub config: C,
}

/// `runs` runs at one grid point, as cells with the ids `<prefix>_run=<r>`
/// (`run=<r>` for an empty prefix); `config` makes the configuration of
/// run `r`.
pub fn runs_at<C, P: Clone>(
    prefix: impl Into<String>,
    runs: u32,
    point: P,
    config: impl Fn(u32) -> C,
) -> impl Iterator<Item = (String, RunCell<C, P>)> {
    let prefix = prefix.into();
    (0..runs).map(move |run| {
        let cell = RunCell {
            point: point.clone(),
            run,
            config: config(run),
        };
        (run_id(&prefix, run), cell)
    })
}

/// The id of run `run` at the grid point named `prefix` (see [`runs_at`]).
pub fn run_id(prefix: &str, run: u32) -> String {
    if prefix.is_empty() {
        format!("run={run}")
    } else {
        format!("{prefix}_run={run}")
    }
}

/// `quick` in quick mode, `full` in full mode.
pub fn by_mode<T>(mode: Mode, quick: T, full: T) -> T {
    match mode {
        Mode::Quick => quick,
        Mode::Full => full,
    }
}

/// Writes `table` (or reports why it could not be built) as the series
/// files `<dir>/<name>.csv` and `.json` of target `target`, and returns
/// their names.
pub fn write_series(
    target: &str,
    dir: &Path,
    name: &str,
    table: Result<Table, String>,
) -> Result<Vec<String>, Error> {
    let files = table.map_err(report_error(target))?.write(dir, name)?;
    Ok(files.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Point {
        x: f64,
        cut: bool,
    }

    #[test]
    fn a_run_cell_keeps_the_point_keys_beside_run_and_config() {
        let cells: Vec<_> = runs_at("x=0.5", 2, Point { x: 0.5, cut: true }, |r| r * 10).collect();
        assert_eq!(cells[1].0, "x=0.5_run=1");
        let json = to_json("cell", &cells[1].1).expect("json");
        assert_eq!(
            json,
            serde_json::json!({ "x": 0.5, "cut": true, "run": 1, "config": 10 })
        );
        let back: RunCell<u32, Point> = from_json("cell", &json).expect("parse");
        assert_eq!(back, cells[1].1);

        let (id, plain) = runs_at("", 1, (), |_| "c").next().expect("one");
        assert_eq!(id, "run=0");
        let json = to_json("cell", &plain).expect("json");
        assert_eq!(json, serde_json::json!({ "run": 0, "config": "c" }));
        let back: RunCell<String> = from_json("cell", &json).expect("parse");
        assert_eq!(back.config, "c");
    }
}
