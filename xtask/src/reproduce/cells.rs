//! Planning and running cells: cache lookup, the rayon pool, progress.

use std::num::NonZeroUsize;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use super::cache::{self, CellRecord, Lookup};
use super::target::{cell_seed, validate_cell_id};
use super::{Mode, Target};
use crate::Error;

/// A cell ready to run: its target, the record it will produce (output still
/// null) and its file.
pub struct PlannedCell<'a> {
    /// The target the cell belongs to.
    pub target: &'a dyn Target,
    /// Everything but the output.
    pub record: CellRecord,
    /// Where the finished cell is stored.
    pub path: PathBuf,
}

/// What a run did with each cell, as `target/cell` names in plan order.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RunStats {
    /// Cells taken from the cache.
    pub reused: Vec<String>,
    /// Cells that had no file.
    pub computed: Vec<String>,
    /// Cells whose file was stale (other seed, configuration or format).
    pub stale: Vec<String>,
    /// Cells whose file was unreadable or unparsable.
    pub corrupt: Vec<String>,
    /// Worker threads used: `--jobs`, but never more than the cells to
    /// compute (so `--jobs 10000` does not start 10,000 threads).
    pub threads: usize,
}

impl RunStats {
    /// Every cell that was (re)computed in this run, in plan order.
    pub fn recomputed(&self) -> Vec<&str> {
        let mut all: Vec<&str> = self
            .computed
            .iter()
            .chain(&self.stale)
            .chain(&self.corrupt)
            .map(String::as_str)
            .collect();
        all.sort_unstable();
        all
    }
}

/// The cells of `targets` in `mode`, with seeds derived from `root_seed`
/// and files under `out`. Rejects invalid or duplicate cell ids.
pub fn plan<'a>(
    targets: &[&'a dyn Target],
    mode: Mode,
    root_seed: u64,
    out: &Path,
) -> Result<Vec<PlannedCell<'a>>, Error> {
    let mut planned = Vec::new();
    for &target in targets {
        let specs = target.cells(mode)?;
        let mut seen = std::collections::HashSet::new();
        for spec in specs {
            let invalid = |reason| Error::InvalidCellId {
                target: target.id().to_string(),
                cell: spec.id.clone(),
                reason,
            };
            validate_cell_id(&spec.id).map_err(invalid)?;
            if !seen.insert(spec.id.clone()) {
                return Err(invalid("used twice"));
            }
            planned.push(PlannedCell {
                target,
                path: cache::cell_path(out, target.id(), mode, &spec.id),
                record: CellRecord {
                    format: cache::FORMAT,
                    target: target.id().to_string(),
                    mode,
                    seed: cell_seed(root_seed, target.id(), &spec.id),
                    cell: spec.id,
                    config: spec.config,
                    output_version: target.output_version(),
                    output: serde_json::Value::Null,
                },
            });
        }
    }
    Ok(planned)
}

/// Runs the cells of `plan` that the cache does not hold on `jobs` threads
/// and returns every finished cell in plan order.
///
/// Every cell is attempted; each finished one is stored as soon as it is
/// done, so a failure or a kill loses only the cells in flight. If any cell
/// failed, the first failure (in plan order) is returned.
///
/// With `cached_only` (a merge), nothing is computed: a cell the cache does
/// not hold is an [`Error::MissingCells`]. The pool has at most as many
/// threads as there are cells to compute.
pub fn run(
    plan: &[PlannedCell<'_>],
    jobs: NonZeroUsize,
    quiet: bool,
    cached_only: bool,
) -> Result<(Vec<CellRecord>, RunStats), Error> {
    let mut stats = RunStats::default();
    let mut slots: Vec<Option<CellRecord>> = Vec::with_capacity(plan.len());
    let mut todo = Vec::new();
    // A run killed mid-write leaves its writer's temporaries behind. Only
    // this plan's cells are swept: another shard may be writing its own
    // cells into the same directory from another machine.
    let mut dirs: std::collections::BTreeMap<&Path, std::collections::BTreeSet<String>> =
        Default::default();
    for cell in plan {
        if let (Some(dir), Some(name)) = (cell.path.parent(), cell.path.file_name()) {
            dirs.entry(dir)
                .or_default()
                .insert(name.to_string_lossy().into_owned());
        }
    }
    for (dir, names) in &dirs {
        cache::sweep_temporaries(dir, names)?;
    }
    for (i, cell) in plan.iter().enumerate() {
        let name = format!("{}/{}", cell.record.target, cell.record.cell);
        match cache::lookup(&cell.path, &cell.record) {
            Lookup::Hit(record) => {
                stats.reused.push(name);
                slots.push(Some(record));
                continue;
            }
            Lookup::Missing => stats.computed.push(name),
            Lookup::Stale(why) => {
                note(
                    quiet,
                    &format!("recomputing {name}: cached cell has a {why}"),
                );
                stats.stale.push(name);
            }
            Lookup::Corrupt(why) => {
                note(
                    quiet,
                    &format!(
                        "recomputing {name}: cached cell {} {why}",
                        cell.path.display()
                    ),
                );
                stats.corrupt.push(name);
            }
        }
        slots.push(None);
        todo.push(i);
    }
    if !stats.reused.is_empty() {
        note(
            quiet,
            &format!(
                "{} of {} cells reused from the cache",
                stats.reused.len(),
                plan.len()
            ),
        );
    }

    if cached_only && !todo.is_empty() {
        let names: Vec<String> = todo
            .iter()
            .take(10)
            .map(|&i| format!("{}/{}", plan[i].record.target, plan[i].record.cell))
            .collect();
        return Err(Error::MissingCells {
            missing: todo.len(),
            total: plan.len(),
            first: names.join(", "),
            absent_shards: "none".into(),
        });
    }
    let bar = progress_bar(todo.len(), quiet);
    let threads = jobs.get().min(todo.len().max(1));
    stats.threads = threads;
    if threads < jobs.get() {
        note(
            quiet,
            &format!("{} threads for {} cells", threads, todo.len()),
        );
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("cell-worker-{i}"))
        .build()?;
    let results: Vec<(usize, Result<CellRecord, Error>)> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                let result = compute(&plan[i]);
                bar.inc(1);
                if let Err(e) = &result {
                    bar.suspend(|| note(quiet, &format!("error: {}", e.chain())));
                }
                (i, result)
            })
            .collect()
    });
    bar.finish_and_clear();

    // `results` is in plan order, so the first failure is the first in plan
    // order whatever the scheduling.
    let mut failures = Vec::new();
    for (i, result) in results {
        match result {
            Ok(record) => slots[i] = Some(record),
            Err(e) => failures.push(e),
        }
    }
    if !failures.is_empty() {
        return Err(Error::CellsFailed {
            failed: failures.len(),
            total: todo.len(),
            first: Box::new(failures.swap_remove(0)),
        });
    }
    let finished = slots.into_iter().flatten().collect::<Vec<_>>();
    debug_assert_eq!(finished.len(), plan.len());
    Ok((finished, stats))
}

/// Computes and stores one cell, turning a panic into an error.
fn compute(cell: &PlannedCell<'_>) -> Result<CellRecord, Error> {
    let spec = super::CellSpec {
        id: cell.record.cell.clone(),
        config: cell.record.config.clone(),
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        cell.target.run_cell(&spec, cell.record.seed)
    }));
    let output = match outcome {
        Ok(result) => result?,
        Err(payload) => {
            let message = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "non-string panic payload".to_string());
            return Err(Error::CellPanicked {
                target: cell.record.target.clone(),
                cell: cell.record.cell.clone(),
                message,
            });
        }
    };
    let record = CellRecord {
        output,
        ..cell.record.clone()
    };
    cache::store(&cell.path, &record)
}

/// A progress bar on stderr over `len` cells (hidden when `quiet`, and by
/// indicatif when stderr is not a terminal).
fn progress_bar(len: usize, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len as u64);
    let style = ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} cells  {per_sec}  ETA {eta}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

/// A note on stderr unless `quiet`.
fn note(quiet: bool, message: &str) {
    if !quiet {
        eprintln!("{message}");
    }
}
