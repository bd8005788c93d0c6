//! The cell cache: one JSON file per finished cell, written atomically.
//!
//! A file is reused only if it parses, has this build's format version and
//! records the same target, mode, cell id, seed, configuration and target
//! output version ([`Target::output_version`](super::Target::output_version))
//! as the cell being planned; anything else is recomputed and overwritten.

use std::path::{Path, PathBuf};

use rl_core::seed::Seed;
use serde::{Deserialize, Serialize};

use super::{CellOutput, Mode, write_file};
use crate::Error;

/// Version of the cell file format; bump it when [`CellRecord`] changes.
pub const FORMAT: u32 = 2;

/// The content of a cell file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellRecord {
    /// [`FORMAT`] at the time of writing.
    pub format: u32,
    /// The target's id.
    pub target: String,
    /// The mode the cell belongs to.
    pub mode: Mode,
    /// The cell's id.
    pub cell: String,
    /// The cell's seed (derived from root seed, target id and cell id).
    pub seed: Seed,
    /// The cell's configuration.
    pub config: serde_json::Value,
    /// The target's [`output_version`](super::Target::output_version) at
    /// the time of writing: a target bumps it when the shape or meaning of
    /// its cell output changes, so that cells written by an older build are
    /// recomputed instead of read as the new type. Absent (and 0) for every
    /// target that never bumped it, so their files stay byte-identical.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub output_version: u32,
    /// What the cell computed.
    pub output: CellOutput,
}

impl CellRecord {
    /// Whether `self` was computed for the same cell as `other` (everything
    /// but the output is equal).
    pub fn same_cell(&self, other: &CellRecord) -> bool {
        self.format == other.format
            && self.target == other.target
            && self.mode == other.mode
            && self.cell == other.cell
            && self.seed == other.seed
            && self.config == other.config
            && self.output_version == other.output_version
    }
}

fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// `<out>/cells/<target>/<mode>/<cell>.json`.
pub fn cell_path(out: &Path, target: &str, mode: Mode, cell: &str) -> PathBuf {
    out.join("cells")
        .join(target)
        .join(mode.as_str())
        .join(format!("{cell}.json"))
}

/// What the cache holds for a planned cell.
#[derive(Debug, Clone, PartialEq)]
pub enum Lookup {
    /// A matching record: the cell is done.
    Hit(CellRecord),
    /// No file.
    Missing,
    /// A well-formed record of a different seed, configuration or format.
    Stale(String),
    /// An unreadable or unparsable file.
    Corrupt(String),
}

/// Looks up the cell `expected` (whose output is ignored) at `path`.
pub fn lookup(path: &Path, expected: &CellRecord) -> Lookup {
    match std::fs::read(path) {
        Ok(bytes) => lookup_bytes(&bytes, expected),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Lookup::Missing,
        Err(e) => Lookup::Corrupt(format!("unreadable: {e}")),
    }
}

/// Classifies the content `bytes` of a cell file against the cell
/// `expected` (whose output is ignored): a hit, a stale record or a corrupt
/// file (never [`Lookup::Missing`]).
pub fn lookup_bytes(bytes: &[u8], expected: &CellRecord) -> Lookup {
    let record: CellRecord = match serde_json::from_slice(bytes) {
        Ok(r) => r,
        Err(e) => return Lookup::Corrupt(format!("does not parse: {e}")),
    };
    if record.same_cell(expected) {
        return Lookup::Hit(record);
    }
    let what = if record.format != expected.format {
        "format version"
    } else if record.seed != expected.seed {
        "seed"
    } else if record.config != expected.config {
        "configuration"
    } else if record.output_version != expected.output_version {
        "output version"
    } else {
        "target, mode or cell id"
    };
    Lookup::Stale(format!("different {what}"))
}

/// Writes `record` to `path` atomically (creating directories) and returns
/// the record as read back from the bytes written, so a fresh cell and a
/// cached one are the same value.
pub fn store(path: &Path, record: &CellRecord) -> Result<CellRecord, Error> {
    let what = || format!("cell {}/{}", record.target, record.cell);
    let mut bytes = serde_json::to_vec_pretty(record).map_err(|e| Error::json(what(), e))?;
    bytes.push(b'\n');
    if let Some(dir) = path.parent() {
        super::create_dir(dir)?;
    }
    write_file(path, &bytes)?;
    serde_json::from_slice(&bytes).map_err(|e| Error::json(what(), e))
}

/// Removes the temporary files that an atomic write of one of the cell
/// files `names` left in `dir` when its process was killed between creating
/// and renaming them (`.<file>.<pid>.tmp`, see
/// [`rl_core::persist::write_atomic`]), if that process no longer runs
/// here. Temporaries of other files (another shard's cells, possibly
/// written from another machine into a shared directory) and of live
/// processes are left alone; where liveness cannot be told (no `/proc`),
/// nothing is removed. Returns the number removed; a missing directory
/// holds none.
pub fn sweep_temporaries(
    dir: &Path,
    names: &std::collections::BTreeSet<String>,
) -> Result<usize, Error> {
    let proc_fs = Path::new("/proc/self").exists();
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(Error::io(dir, e)),
    };
    let mut removed = 0;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some((file, pid)) = temporary_of(&name) else {
            continue;
        };
        if proc_fs && names.contains(file) && !Path::new("/proc").join(pid.to_string()).exists() {
            let path = entry.path();
            std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// The file and the writer's pid if `name` is an atomic writer's temporary
/// `.<file>.<pid>.tmp`.
fn temporary_of(name: &str) -> Option<(&str, u32)> {
    let rest = name.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (file, pid) = rest.rsplit_once('.')?;
    if file.is_empty() {
        return None;
    }
    Some((file, pid.parse().ok()?))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use std::sync::atomic::{AtomicBool, Ordering};

    fn record(output: CellOutput) -> CellRecord {
        CellRecord {
            format: FORMAT,
            target: "T".into(),
            mode: Mode::Quick,
            cell: "c=1".into(),
            seed: Seed::root(3).child("T").child("c=1"),
            config: json!({"a": 0.1, "b": [1, 2]}),
            output_version: 0,
            output,
        }
    }

    #[test]
    fn temporaries_of_dead_writers_are_swept_and_the_rest_kept() {
        let dir = tempfile::tempdir().expect("tempdir");
        let own = std::process::id();
        let names = [
            ".c=1.json.4000000000.tmp".to_string(),   // no such process
            format!(".c=2.json.{own}.tmp"),           // a live writer
            ".other.json.4000000000.tmp".to_string(), // not this run's cell
            "c=3.json".to_string(),
            ".hidden".to_string(),
            ".x.notapid.tmp".to_string(),
        ];
        for n in &names {
            std::fs::write(dir.path().join(n), b"x").expect("write");
        }
        let mine: std::collections::BTreeSet<String> = ["c=1.json", "c=2.json", "c=3.json"]
            .map(String::from)
            .into();
        let removed = sweep_temporaries(dir.path(), &mine).expect("sweep");
        let left: Vec<String> = std::fs::read_dir(dir.path())
            .expect("read_dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        if Path::new("/proc/self").exists() {
            assert_eq!(removed, 1);
            assert!(!left.contains(&names[0]));
        } else {
            assert_eq!(removed, 0);
        }
        for kept in &names[1..] {
            assert!(left.contains(kept), "{kept} was removed");
        }
        assert_eq!(
            sweep_temporaries(&dir.path().join("missing"), &mine).expect("missing"),
            0
        );
        assert_eq!(temporary_of(".c=1.json.12.tmp"), Some(("c=1.json", 12)));
        assert_eq!(temporary_of("c=1.json.12.tmp"), None);
        assert_eq!(temporary_of("..12.tmp"), None);
    }

    #[test]
    fn path_layout() {
        let p = cell_path(Path::new("out"), "F5.2", Mode::Full, "gt=0.3");
        assert_eq!(p, Path::new("out/cells/F5.2/full/gt=0.3.json"));
    }

    #[test]
    fn store_then_lookup_hits_and_leaves_no_temporary_files() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = cell_path(dir.path(), "T", Mode::Quick, "c=1");
        let r = record(json!({"x": [0.1, 1e-300, 123456.789, 0.30000000000000004, -0.0]}));
        let back = store(&path, &r).expect("store");
        assert_eq!(back, r, "floats must round-trip exactly");
        assert_eq!(lookup(&path, &record(json!(null))), Lookup::Hit(r));
        let names: Vec<_> = std::fs::read_dir(path.parent().expect("parent"))
            .expect("read_dir")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["c=1.json"]);
    }

    #[test]
    fn lookup_classifies_missing_stale_and_corrupt() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.json");
        let expected = record(json!(null));
        assert_eq!(lookup(&path, &expected), Lookup::Missing);

        store(&path, &record(json!(1))).expect("store");
        assert!(matches!(lookup(&path, &expected), Lookup::Hit(_)));
        let mut other_config = expected.clone();
        other_config.config = json!({"a": 0.2, "b": [1, 2]});
        assert!(
            matches!(lookup(&path, &other_config), Lookup::Stale(m) if m.contains("configuration"))
        );
        let mut other_seed = expected.clone();
        other_seed.seed = Seed::root(4);
        assert!(matches!(lookup(&path, &other_seed), Lookup::Stale(m) if m.contains("seed")));
        let mut other_format = expected.clone();
        other_format.format = FORMAT + 1;
        assert!(matches!(lookup(&path, &other_format), Lookup::Stale(m) if m.contains("format")));
        let mut other_output = expected.clone();
        other_output.output_version = 1;
        assert!(
            matches!(lookup(&path, &other_output), Lookup::Stale(m) if m.contains("output version"))
        );
        // Version 0 is not written: a file of a target that never bumped
        // its version has no such key (its bytes are unchanged), and one
        // that did records it.
        let text = std::fs::read_to_string(&path).expect("read");
        assert!(!text.contains("output_version"), "{text}");
        let mut versioned = record(json!(1));
        versioned.output_version = 3;
        store(&path, &versioned).expect("store");
        let text = std::fs::read_to_string(&path).expect("read");
        assert!(text.contains("\"output_version\": 3"), "{text}");
        assert!(matches!(lookup(&path, &other_output), Lookup::Stale(_)));
        other_output.output_version = 3;
        assert!(matches!(lookup(&path, &other_output), Lookup::Hit(_)));
        store(&path, &record(json!(1))).expect("store");

        let bytes = std::fs::read(&path).expect("read");
        std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("truncate");
        assert!(matches!(lookup(&path, &expected), Lookup::Corrupt(_)));
        std::fs::write(&path, b"").expect("empty");
        assert!(matches!(lookup(&path, &expected), Lookup::Corrupt(_)));
        std::fs::write(&path, b"{\"format\": 1}").expect("partial record");
        assert!(matches!(lookup(&path, &expected), Lookup::Corrupt(_)));
    }

    /// A reader racing a writer that alternates two large records must only
    /// ever see one of them complete, never a torn or empty file. (With a
    /// plain `std::fs::write` this fails within a few iterations.)
    #[test]
    fn cell_writes_are_atomic() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("c.json");
        let big = |v: f64| record(json!({ "series": vec![v; 20_000] }));
        let (a, b) = (big(0.25), big(0.5));
        store(&path, &a).expect("store");
        let done = AtomicBool::new(false);
        let (reads, torn) = std::thread::scope(|s| {
            s.spawn(|| {
                for i in 0..20 {
                    store(&path, if i % 2 == 0 { &b } else { &a }).expect("store");
                }
                done.store(true, Ordering::SeqCst);
            });
            let (mut reads, mut torn) = (0u32, 0u32);
            loop {
                let finished = done.load(Ordering::SeqCst);
                reads += 1;
                let whole = std::fs::read(&path)
                    .ok()
                    .and_then(|bytes| serde_json::from_slice::<CellRecord>(&bytes).ok())
                    .is_some_and(|r| r == a || r == b);
                torn += u32::from(!whole);
                if finished {
                    break (reads, torn);
                }
            }
        });
        assert_eq!(torn, 0, "{torn} of {reads} reads saw a partial file");
    }
}
