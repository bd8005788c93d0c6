//! The sharded reproduction on a real SLURM: `cargo xtask slurm --submit`
//! runs F5.2's cells as an array of 4 shards plus the merge job, and the
//! merged output equals a local run byte for byte.
//!
//! Needs a running SLURM (`scripts/slurm-local.sh start`); without one the
//! test says so and passes, unless `EERL_REQUIRE_SLURM=1` (CI sets it),
//! which makes a missing SLURM a failure.

use std::path::Path;

mod common;

/// Every file but the shards' and SLURM's own.
fn outputs(dir: &Path) -> std::collections::BTreeMap<std::path::PathBuf, Vec<u8>> {
    common::snapshot_where(dir, &|rel| {
        !rel.starts_with("shards") && !rel.starts_with("slurm")
    })
}
use std::process::Command;

fn slurm_is_up() -> bool {
    Command::new("scontrol")
        .arg("ping")
        .output()
        .is_ok_and(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).contains("UP"))
}

#[test]
fn a_slurm_array_of_shards_merges_to_a_local_run() {
    if !slurm_is_up() {
        assert!(
            std::env::var("EERL_REQUIRE_SLURM").as_deref() != Ok("1"),
            "EERL_REQUIRE_SLURM=1 but no SLURM answers `scontrol ping`"
        );
        eprintln!("skipped: no SLURM here (start one with scripts/slurm-local.sh start)");
        return;
    }
    let xtask = env!("CARGO_BIN_EXE_xtask");
    let (sharded, local) = (
        tempfile::tempdir().expect("tempdir"),
        tempfile::tempdir().expect("tempdir"),
    );
    let out = Command::new(xtask)
        .args([
            "slurm", "--quick", "--only", "F5.2", "--seed", "4", "--shards", "4",
        ])
        .arg("--out")
        .arg(sharded.path())
        .args(["--submit", "--wait", "300"])
        .output()
        .expect("run xtask slurm");
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "xtask slurm failed: {said}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(said.contains("COMPLETED"), "{said}");
    for k in 0..4 {
        assert!(
            sharded
                .path()
                .join(format!("shards/{k}/shard-{k}-of-4.json"))
                .exists(),
            "shard {k} did not run"
        );
    }
    let status = Command::new(xtask)
        .args([
            "reproduce",
            "--quick",
            "--only",
            "F5.2",
            "--seed",
            "4",
            "--out",
        ])
        .arg(local.path())
        .status()
        .expect("local run");
    assert!(status.success());
    let (a, b) = (outputs(sharded.path()), outputs(local.path()));
    assert!(a.contains_key(Path::new("report.md")));
    assert_eq!(a, b, "the merged SLURM run differs from the local run");

    let progress = Command::new(xtask)
        .args([
            "slurm", "--quick", "--only", "F5.2", "--seed", "4", "--status", "--out",
        ])
        .arg(sharded.path())
        .output()
        .expect("status");
    let text = String::from_utf8_lossy(&progress.stdout);
    assert!(text.contains("F5.2          4/4"), "{text}");
}
