//! Sharded reproduction: the matrix of cells split into `N` shards that run
//! anywhere (for example as the tasks of a SLURM array), and the merge of
//! their outputs into exactly the files a single run writes.
//!
//! - **Assignment.** Every planned cell belongs to exactly one shard. Cells
//!   are sorted by estimated cost (largest first; ties by target id, then
//!   cell id) and each goes to the shard with the least estimated work so
//!   far (ties to the lowest index): the longest-processing-time rule. The
//!   assignment is a function of the selected targets' cell ids and
//!   configurations alone, so any machine recomputes it.
//! - **Manifest.** A shard writes `shard-K-of-N.json` beside its cells
//!   (one file per shard, so shards may share a directory): the shard,
//!   the mode, seed and targets, and two fingerprints, of the code (the
//!   running executable's bytes) and of the matrix (every planned cell's
//!   target, id, seed and configuration). Merge refuses a shard whose
//!   fingerprints differ from its own: other code, seed or options.
//! - **Merge.** Every cell of the matrix must be found in the shard
//!   directories, as a record of exactly the planned cell; a cell found in
//!   several with different bytes is an error naming it. The cells are
//!   copied into the output directory and the report is built from them by
//!   the same code a single run uses, so the files are byte-identical.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::cache::{self, CellRecord};
use super::cells::PlannedCell;
use super::{Mode, write_file};
use crate::Error;

/// Shard `index` of `count` (0-based), written `K/N` on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Shard {
    /// This shard, `0..count`.
    pub index: u32,
    /// The number of shards, at least 1.
    pub count: u32,
}

impl FromStr for Shard {
    type Err = String;

    /// Parses `K/N` with `0 <= K < N`.
    ///
    /// ```
    /// use xtask::reproduce::shard::Shard;
    /// assert_eq!("2/4".parse(), Ok(Shard { index: 2, count: 4 }));
    /// assert!("4/4".parse::<Shard>().is_err());
    /// assert!("1/0".parse::<Shard>().is_err());
    /// assert!("x".parse::<Shard>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("expected K/N (shard K of N, 0-based), got {s:?}"))?;
        let number = |v: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| format!("expected K/N with non-negative integers, got {s:?}"))
        };
        let (index, count) = (number(k)?, number(n)?);
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= K < N"));
        }
        Ok(Shard { index, count })
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// An estimate of the work of a cell from its configuration, in arbitrary
/// units: for every agent configuration in it (an object with `episodes`
/// and `max_steps`), the episodes times the number of value functions it
/// learns (its replay learners, at least one); 1 for a cell without one.
///
/// ```
/// use serde_json::json;
/// use xtask::reproduce::shard::estimated_cost;
/// assert_eq!(estimated_cost(&json!({"run": 1})), 1.0);
/// let cell = json!({"run": 0, "config": {"episodes": 100, "max_steps": 10, "replay": [1, 2, 3]}});
/// assert_eq!(estimated_cost(&cell), 300.0);
/// ```
pub fn estimated_cost(config: &serde_json::Value) -> f64 {
    fn walk(v: &serde_json::Value, total: &mut f64) {
        match v {
            serde_json::Value::Object(m) => {
                if let (Some(e), Some(_)) = (
                    m.get("episodes").and_then(|e| e.as_f64()),
                    m.get("max_steps"),
                ) {
                    let learners = m
                        .get("replay")
                        .and_then(|r| r.as_array())
                        .map_or(1, |r| r.len().max(1));
                    *total += e * learners as f64;
                }
                m.values().for_each(|x| walk(x, total));
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, total)),
            _ => {}
        }
    }
    let mut total = 0.0;
    walk(config, &mut total);
    if total > 0.0 { total } else { 1.0 }
}

/// The shard of each cell, in the order of `cells` (`(target, cell,
/// cost)`), by the longest-processing-time rule (see the module docs).
///
/// ```
/// use xtask::reproduce::shard::assign;
/// let cells = [("T", "a", 5.0), ("T", "b", 3.0), ("T", "c", 3.0), ("T", "d", 1.0)];
/// // a -> 0; b -> 1; c -> 1 (3 < 5); d -> 0 (5 < 6).
/// assert_eq!(assign(&cells, 2), vec![0, 1, 1, 0]);
/// ```
pub fn assign(cells: &[(&str, &str, f64)], count: u32) -> Vec<u32> {
    let mut order: Vec<usize> = (0..cells.len()).collect();
    order.sort_by(|&a, &b| {
        let (ta, ca, wa) = cells[a];
        let (tb, cb, wb) = cells[b];
        wb.total_cmp(&wa).then(ta.cmp(tb)).then(ca.cmp(cb))
    });
    let count = count.max(1) as usize;
    let mut load = vec![0.0f64; count];
    let mut shard = vec![0u32; cells.len()];
    for i in order {
        let (best, _) = load
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |(bi, bl), (k, &l)| {
                    if l < bl { (k, l) } else { (bi, bl) }
                },
            );
        load[best] += cells[i].2.max(0.0);
        shard[i] = best as u32;
    }
    shard
}

/// The cells of `plan` that belong to `shard`, in plan order, and the
/// estimated work of each shard.
pub fn select<'a>(plan: Vec<PlannedCell<'a>>, shard: Shard) -> (Vec<PlannedCell<'a>>, Vec<f64>) {
    let costs: Vec<f64> = plan
        .iter()
        .map(|c| {
            c.target.cost(&super::CellSpec {
                id: c.record.cell.clone(),
                config: c.record.config.clone(),
            })
        })
        .collect();
    let keys: Vec<(&str, &str, f64)> = plan
        .iter()
        .zip(&costs)
        .map(|(c, &w)| (c.record.target.as_str(), c.record.cell.as_str(), w))
        .collect();
    let owner = assign(&keys, shard.count);
    let mut load = vec![0.0; shard.count as usize];
    for (&k, &w) in owner.iter().zip(&costs) {
        load[k as usize] += w;
    }
    let mine = plan
        .into_iter()
        .zip(owner)
        .filter(|&(_, k)| k == shard.index)
        .map(|(c, _)| c)
        .collect();
    (mine, load)
}

/// Version of the shard manifest; bump it when [`Manifest`] changes.
pub const MANIFEST_FORMAT: u32 = 1;

/// What a shard writes beside its cells (`shard.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: u32,
    /// The shard.
    pub shard: Shard,
    /// Quick or full.
    pub mode: Mode,
    /// The root seed.
    pub seed: u64,
    /// The selected targets, in registry order.
    pub targets: Vec<String>,
    /// [`code_fingerprint`] of the executable that ran the shard.
    pub code: String,
    /// [`matrix_fingerprint`] of the whole matrix (all shards).
    pub matrix: String,
    /// The shard's cells, `target/cell`, in plan order.
    pub cells: Vec<String>,
}

impl Manifest {
    /// `<dir>/shard-<K>-of-<N>.json`: one file per shard, so shards can
    /// share an output directory.
    pub fn path(dir: &Path, shard: Shard) -> PathBuf {
        dir.join(format!("shard-{}-of-{}.json", shard.index, shard.count))
    }

    /// Writes the manifest into `dir` atomically.
    pub fn write(&self, dir: &Path) -> Result<(), Error> {
        let mut bytes =
            serde_json::to_vec_pretty(self).map_err(|e| Error::json("shard manifest", e))?;
        bytes.push(b'\n');
        write_file(&Self::path(dir, self.shard), &bytes)
    }

    /// Reads the manifest at `path`.
    pub fn read(path: &Path) -> Result<Self, Error> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let m: Manifest = serde_json::from_slice(&bytes)
            .map_err(|e| Error::json(format!("shard manifest {}", path.display()), e))?;
        if m.format != MANIFEST_FORMAT {
            return Err(Error::Shard {
                dir: dir.to_path_buf(),
                message: format!(
                    "manifest format {} (this build reads {MANIFEST_FORMAT})",
                    m.format
                ),
            });
        }
        if Self::path(dir, m.shard) != path {
            return Err(Error::Shard {
                dir: dir.to_path_buf(),
                message: format!("{} holds the manifest of shard {}", path.display(), m.shard),
            });
        }
        Ok(m)
    }

    /// Every shard manifest in `dir`, by shard index.
    pub fn read_all(dir: &Path) -> Result<Vec<Self>, Error> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let mut paths = Vec::new();
        for entry in entries {
            let path = entry.map_err(|e| Error::io(dir, e))?.path();
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            if name.is_some_and(|n| n.starts_with("shard-") && n.ends_with(".json")) {
                paths.push(path);
            }
        }
        let mut all = paths
            .iter()
            .map(|p| Self::read(p))
            .collect::<Result<Vec<_>, Error>>()?;
        all.sort_by_key(|m| m.shard.index);
        Ok(all)
    }
}

/// 64-bit CRC (CRC-64/XZ) of `bytes`, as 16 hex digits.
fn crc64_hex(bytes: &[u8]) -> String {
    const CRC: crc::Crc<u64> = crc::Crc::<u64>::new(&crc::CRC_64_XZ);
    format!("{:016x}", CRC.checksum(bytes))
}

/// A fingerprint of the code: the CRC-64 of the running executable. Two
/// shards computed by different builds differ here (a rebuild of the same
/// source normally gives the same bytes).
pub fn code_fingerprint() -> Result<String, Error> {
    let exe = std::env::current_exe().map_err(|e| Error::io("the running executable", e))?;
    let bytes = std::fs::read(&exe).map_err(|e| Error::io(&exe, e))?;
    Ok(crc64_hex(&bytes))
}

/// A fingerprint of the matrix: every planned cell's record without its
/// output (format, target, mode, cell id, seed, configuration), in plan
/// order.
pub fn matrix_fingerprint(plan: &[PlannedCell<'_>]) -> Result<String, Error> {
    let records: Vec<&CellRecord> = plan.iter().map(|c| &c.record).collect();
    let bytes = serde_json::to_vec(&records).map_err(|e| Error::json("the cell matrix", e))?;
    Ok(crc64_hex(&bytes))
}

/// What merging found for each cell: the bytes to use.
pub(crate) struct Gathered {
    /// Cells copied into the output directory.
    pub copied: usize,
    /// Cells already in the output directory (identical).
    pub present: usize,
}

/// Checks the shard manifests in `dirs` against this build and `plan`,
/// then gathers every planned cell from them into its path in `plan`.
pub(crate) fn gather(
    plan: &[PlannedCell<'_>],
    mode: Mode,
    out: &Path,
    dirs: &[PathBuf],
) -> Result<Gathered, Error> {
    let code = code_fingerprint()?;
    let matrix = matrix_fingerprint(plan)?;
    let mut shards: BTreeMap<u32, PathBuf> = BTreeMap::new();
    let mut count = None;
    for dir in dirs {
        let manifests = Manifest::read_all(dir)?;
        if manifests.is_empty() {
            return Err(Error::Shard {
                dir: dir.clone(),
                message: "no shard manifest (shard-K-of-N.json): not a finished shard".into(),
            });
        }
        for m in manifests {
            let refuse = |message: String| Error::Shard {
                dir: dir.clone(),
                message,
            };
            if m.code != code {
                return Err(refuse(format!(
                    "shard {} was computed by another build of xtask (code fingerprint {}, this build {code}); rerun it with this build",
                    m.shard, m.code
                )));
            }
            if m.matrix != matrix {
                return Err(refuse(format!(
                    "shard {} was computed for another matrix (fingerprint {}, this merge {matrix}): its seed, mode or targets differ (shard: seed {}, {}, targets {})",
                    m.shard,
                    m.matrix,
                    m.seed,
                    m.mode,
                    m.targets.join(",")
                )));
            }
            if *count.get_or_insert(m.shard.count) != m.shard.count {
                return Err(refuse(format!(
                    "shard {} belongs to a split into {} shards; other manifests to a split into {}",
                    m.shard,
                    m.shard.count,
                    count.unwrap_or(0)
                )));
            }
            if let Some(other) = shards.insert(m.shard.index, dir.clone())
                && other != *dir
            {
                return Err(refuse(format!(
                    "shard {} is also in {}",
                    m.shard,
                    other.display()
                )));
            }
        }
    }
    let count = count.unwrap_or(0);
    let absent: Vec<String> = (0..count)
        .filter(|k| !shards.contains_key(k))
        .map(|k| format!("{k}/{count}"))
        .collect();

    let mut unique_dirs: Vec<&PathBuf> = shards.values().collect();
    unique_dirs.sort();
    unique_dirs.dedup();
    let mut gathered = Gathered {
        copied: 0,
        present: 0,
    };
    let mut missing = Vec::new();
    for cell in plan {
        let name = format!("{}/{}", cell.record.target, cell.record.cell);
        let mut found: Option<(PathBuf, Vec<u8>)> = None;
        for dir in &unique_dirs {
            let path = cache::cell_path(dir, &cell.record.target, mode, &cell.record.cell);
            let bytes = match std::fs::read(&path) {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(Error::io(&path, e)),
            };
            match cache::lookup_bytes(&bytes, &cell.record) {
                cache::Lookup::Hit(_) => {}
                cache::Lookup::Stale(why) | cache::Lookup::Corrupt(why) => {
                    return Err(Error::MergeConflict {
                        cell: name,
                        message: format!("{} is not this matrix's cell: {why}", path.display()),
                    });
                }
                cache::Lookup::Missing => continue,
            }
            if let Some((first, b)) = &found {
                if *b != bytes {
                    return Err(Error::MergeConflict {
                        cell: name,
                        message: format!(
                            "{} and {} hold different results",
                            first.display(),
                            path.display()
                        ),
                    });
                }
            } else {
                found = Some((path, bytes));
            }
        }
        let Some((from, bytes)) = found else {
            missing.push(name);
            continue;
        };
        let to = cache::cell_path(out, &cell.record.target, mode, &cell.record.cell);
        if std::fs::read(&to).ok().as_deref() == Some(&bytes[..]) {
            gathered.present += 1;
            continue;
        }
        if from != to {
            if let Some(parent) = to.parent() {
                super::create_dir(parent)?;
            }
            write_file(&to, &bytes)?;
            gathered.copied += 1;
        }
    }
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(10).map(String::as_str).collect();
        return Err(Error::MissingCells {
            missing: missing.len(),
            total: plan.len(),
            first: shown.join(", "),
            absent_shards: if absent.is_empty() {
                "none".into()
            } else {
                absent.join(", ")
            },
        });
    }
    Ok(gathered)
}

/// How many cells of each selected target the directories `dirs` hold,
/// as `(target, done, total)` in plan order of the targets.
pub fn progress(
    plan: &[PlannedCell<'_>],
    mode: Mode,
    dirs: &[PathBuf],
) -> Vec<(String, usize, usize)> {
    let mut rows: Vec<(String, usize, usize)> = Vec::new();
    for cell in plan {
        let done = dirs.iter().any(|d| {
            let path = cache::cell_path(d, &cell.record.target, mode, &cell.record.cell);
            matches!(cache::lookup(&path, &cell.record), cache::Lookup::Hit(_))
        });
        match rows.last_mut() {
            Some(r) if r.0 == cell.record.target => {
                r.1 += usize::from(done);
                r.2 += 1;
            }
            _ => rows.push((cell.record.target.clone(), usize::from(done), 1)),
        }
    }
    rows
}
