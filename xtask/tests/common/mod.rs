//! Helpers shared by the harness's integration tests.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file under `dir` whose path relative to `dir` `keep` accepts,
/// relative path -> bytes, for byte-for-byte comparisons of outputs.
pub fn snapshot_where(dir: &Path, keep: &dyn Fn(&Path) -> bool) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(
        root: &Path,
        dir: &Path,
        keep: &dyn Fn(&Path) -> bool,
        files: &mut BTreeMap<PathBuf, Vec<u8>>,
    ) {
        for entry in std::fs::read_dir(dir).expect("read_dir") {
            let path = entry.expect("entry").path();
            let rel = path.strip_prefix(root).expect("under root").to_path_buf();
            if !keep(&rel) {
                continue;
            }
            if path.is_dir() {
                walk(root, &path, keep, files);
            } else {
                files.insert(rel, std::fs::read(&path).expect("read"));
            }
        }
    }
    let mut files = BTreeMap::new();
    walk(dir, dir, keep, &mut files);
    files
}

/// Every file under `dir`.
#[allow(dead_code)] // not every test file uses every helper
pub fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    snapshot_where(dir, &|_| true)
}

/// Whether the last component of `rel` is hidden (an atomic writer's
/// temporary, which a SIGKILL can leave behind).
#[allow(dead_code)]
pub fn visible(rel: &Path) -> bool {
    !rel.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
}
