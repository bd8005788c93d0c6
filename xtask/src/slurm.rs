//! `cargo xtask slurm`: the reproduction matrix as a SLURM job array of
//! shards plus a merge job that depends on it. SLURM does the scheduling;
//! this module only writes the scripts, submits them and reads job states.
//!
//! Layout under `--out DIR`: `DIR/slurm/reproduce.sbatch` (the array: task
//! `K` runs `reproduce --shard K/N --out DIR/shards/K` with `--jobs
//! $SLURM_CPUS_PER_TASK`), `DIR/slurm/merge.sbatch` (merges every shard into
//! `DIR`), and their logs. A failed or preempted task is resubmitted alone
//! (`sbatch --array=K DIR/slurm/reproduce.sbatch`); its finished cells are
//! reused from its directory, never recomputed. The scripts call the
//! `xtask` executable that wrote them by its absolute path, so compute
//! nodes need no cargo, and every shard runs the same build (merge checks
//! it).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use crate::Error;
use crate::cli::SlurmArgs;

/// The two scripts of a submission.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scripts {
    /// The array of shards.
    pub array: String,
    /// The merge job.
    pub merge: String,
}

/// Single-quotes `s` for a POSIX shell.
///
/// ```
/// assert_eq!(xtask::slurm::quote("a b"), "'a b'");
/// assert_eq!(xtask::slurm::quote("it's"), "'it'\\''s'");
/// ```
pub fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn quote_path(p: &Path) -> String {
    quote(&p.to_string_lossy())
}

/// The `#SBATCH` lines the options ask for.
fn directives(args: &SlurmArgs, name: &str, log: &Path) -> String {
    let mut d = vec![
        format!("#SBATCH --job-name={name}"),
        format!("#SBATCH --output={}", log.display()),
        format!("#SBATCH --cpus-per-task={}", args.cpus),
    ];
    for (flag, value) in [
        ("partition", &args.partition),
        ("time", &args.time),
        ("mem", &args.mem),
        ("account", &args.account),
    ] {
        if let Some(v) = value {
            d.push(format!("#SBATCH --{flag}={v}"));
        }
    }
    d.join("\n")
}

/// The scripts for `args`, calling `exe`, with outputs under `out` (an
/// absolute path).
pub fn scripts(args: &SlurmArgs, shards: u32, exe: &Path, out: &Path) -> Scripts {
    let slurm = out.join("slurm");
    let matrix = args
        .matrix
        .to_args()
        .iter()
        .map(|a| quote(a))
        .collect::<Vec<_>>()
        .join(" ");
    let array = format!(
        "#!/bin/bash\n\
         # Written by `cargo xtask slurm`: shard $SLURM_ARRAY_TASK_ID of {shards} of the\n\
         # reproduction matrix. Resubmit one failed task with\n\
         #   sbatch --array=K {script}\n\
         {directives}\n\
         #SBATCH --array=0-{last}\n\
         set -euo pipefail\n\
         exec {exe} reproduce {matrix} --shard \"$SLURM_ARRAY_TASK_ID/{shards}\" \\\n  \
         --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\" --out {shards_dir}/\"$SLURM_ARRAY_TASK_ID\"\n",
        script = slurm.join("reproduce.sbatch").display(),
        directives = directives(args, "eerl-reproduce", &slurm.join("shard-%a.log")),
        last = shards - 1,
        exe = quote_path(exe),
        shards_dir = quote_path(&out.join("shards")),
    );
    let dirs = (0..shards)
        .map(|k| quote_path(&out.join("shards").join(k.to_string())))
        .collect::<Vec<_>>()
        .join(" \\\n  ");
    let merge = format!(
        "#!/bin/bash\n\
         # Written by `cargo xtask slurm`: merges the {shards} shards into the report.\n\
         {directives}\n\
         set -euo pipefail\n\
         exec {exe} merge {matrix} --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\" {out} \\\n  {dirs}\n",
        directives = directives(args, "eerl-merge", &slurm.join("merge.log")),
        exe = quote_path(exe),
        out = quote_path(out),
    );
    Scripts { array, merge }
}

/// Runs `command`, returning its standard output; fails on a non-zero exit.
fn output(command: &mut Command) -> Result<String, Error> {
    let name = format!("{command:?}");
    let out = command.output().map_err(|source| Error::Spawn {
        program: name.clone(),
        source,
    })?;
    if !out.status.success() {
        return Err(Error::Slurm {
            command: name,
            message: format!(
                "{}: {}",
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        });
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// `sbatch --parsable` prints `jobid` or `jobid;cluster`.
fn job_id(parsable: &str) -> Result<String, Error> {
    let id = parsable.split(';').next().unwrap_or("").trim();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(Error::Slurm {
            command: "sbatch --parsable".into(),
            message: format!("unexpected output {parsable:?}"),
        });
    }
    Ok(id.to_string())
}

/// The state of job `id` (`PENDING`, `RUNNING`, `COMPLETED`, `FAILED`,
/// ...) from `scontrol`, or `None` once SLURM has forgotten it. For an
/// array, every task's state.
fn job_states(id: &str) -> Result<Option<Vec<String>>, Error> {
    let out = Command::new("scontrol")
        .args(["show", "job", "-o", id])
        .output()
        .map_err(|source| Error::Spawn {
            program: "scontrol".into(),
            source,
        })?;
    if !out.status.success() {
        return Ok(None);
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let states: Vec<String> = text
        .split_whitespace()
        .filter_map(|w| w.strip_prefix("JobState="))
        .map(String::from)
        .collect();
    Ok((!states.is_empty()).then_some(states))
}

/// Writes the scripts (and with `--submit` submits them; with `--wait`
/// waits for the merge job). Returns what was done, for the user.
pub fn run(args: &SlurmArgs, shards: u32) -> Result<String, Error> {
    crate::reproduce::create_dir(&args.out)?;
    let out = std::fs::canonicalize(&args.out).map_err(|e| Error::io(&args.out, e))?;
    let exe = std::env::current_exe().map_err(|e| Error::io("the running executable", e))?;
    let s = scripts(args, shards, &exe, &out);
    let dir = out.join("slurm");
    crate::reproduce::create_dir(&dir)?;
    let (array, merge) = (dir.join("reproduce.sbatch"), dir.join("merge.sbatch"));
    crate::reproduce::write_file(&array, s.array.as_bytes())?;
    crate::reproduce::write_file(&merge, s.merge.as_bytes())?;
    let mut said = format!("wrote {} and {}", array.display(), merge.display());
    if !args.submit {
        said.push_str(&format!(
            "\nsubmit with: jid=$(sbatch --parsable {}) && sbatch --dependency=afterok:$jid {}",
            array.display(),
            merge.display()
        ));
        return Ok(said);
    }
    let array_id = job_id(&output(
        Command::new("sbatch").arg("--parsable").arg(&array),
    )?)?;
    let merge_id = job_id(&output(
        Command::new("sbatch")
            .arg("--parsable")
            .arg(format!("--dependency=afterok:{array_id}"))
            .arg(&merge),
    )?)?;
    said.push_str(&format!(
        "\nsubmitted array job {array_id} ({shards} shards) and merge job {merge_id}"
    ));
    if let Some(seconds) = args.wait {
        let state = wait(&merge_id, Duration::from_secs(seconds), &out)?;
        said.push_str(&format!("\nmerge job {merge_id}: {state}"));
    }
    Ok(said)
}

/// Waits until job `id` has ended, at most `limit`; fails unless it
/// completed. A job SLURM has forgotten counts as completed if its report
/// exists.
fn wait(id: &str, limit: Duration, out: &Path) -> Result<String, Error> {
    let start = Instant::now();
    let ended = |s: &str| {
        !matches!(
            s,
            "PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED" | "REQUEUED"
        )
    };
    loop {
        let states = job_states(id)?;
        match states {
            Some(states) if states.iter().all(|s| ended(s)) => {
                return if states.iter().all(|s| s == "COMPLETED") {
                    Ok("COMPLETED".into())
                } else {
                    Err(Error::Slurm {
                        command: format!("merge job {id}"),
                        message: format!(
                            "ended as {} (logs in {})",
                            states.join(","),
                            out.join("slurm").display()
                        ),
                    })
                };
            }
            None if out.join("report.md").exists() => {
                return Ok("COMPLETED (forgotten by SLURM)".into());
            }
            None => {
                return Err(Error::Slurm {
                    command: format!("merge job {id}"),
                    message: "SLURM does not know the job and there is no report".into(),
                });
            }
            Some(_) => {}
        }
        if start.elapsed() > limit {
            return Err(Error::Slurm {
                command: format!("merge job {id}"),
                message: format!("not ended after {} s", limit.as_secs()),
            });
        }
        std::thread::sleep(Duration::from_millis(500));
    }
}

/// The directories of a sharded run under `out`: `out` itself and every
/// `out/shards/K`.
pub fn shard_dirs(out: &Path) -> Vec<PathBuf> {
    let mut dirs = vec![out.to_path_buf()];
    if let Ok(entries) = std::fs::read_dir(out.join("shards")) {
        let mut shards: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        shards.sort();
        dirs.extend(shards);
    }
    dirs
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn args(extra: &[&str]) -> SlurmArgs {
        let cli = crate::cli::Cli::try_parse_from(
            ["xtask", "slurm", "--shards", "4"]
                .iter()
                .chain(extra.iter()),
        )
        .expect("parse");
        match cli.command {
            crate::cli::Command::Slurm(a) => a,
            other => panic!("expected slurm, got {other:?}"),
        }
    }

    #[test]
    fn the_array_runs_one_shard_per_task_and_the_merge_reads_them_all() {
        let a = args(&[
            "--full",
            "--only",
            "F4.4,F5.2",
            "--seed",
            "9",
            "--cpus",
            "8",
            "--partition",
            "long",
            "--time",
            "02:00:00",
        ]);
        let s = scripts(
            &a,
            4,
            Path::new("/opt/x task/xtask"),
            Path::new("/data/out"),
        );
        assert!(s.array.contains("#SBATCH --array=0-3"), "{}", s.array);
        assert!(s.array.contains("#SBATCH --cpus-per-task=8"));
        assert!(s.array.contains("#SBATCH --partition=long"));
        assert!(s.array.contains("#SBATCH --time=02:00:00"));
        assert!(s.array.contains("exec '/opt/x task/xtask' reproduce '--full' '--only' 'F4.4,F5.2' '--seed' '9' --shard \"$SLURM_ARRAY_TASK_ID/4\""));
        assert!(
            s.array
                .contains("--out '/data/out/shards'/\"$SLURM_ARRAY_TASK_ID\"")
        );
        assert!(!s.merge.contains("--array"));
        assert!(
            s.merge
                .contains("merge '--full' '--only' 'F4.4,F5.2' '--seed' '9'")
        );
        for k in 0..4 {
            assert!(s.merge.contains(&format!("'/data/out/shards/{k}'")));
        }
        assert!(!s.merge.contains("shards/4"));
    }

    #[test]
    fn job_ids_are_parsed_strictly() {
        assert_eq!(job_id("123").ok(), Some("123".into()));
        assert_eq!(job_id("123;cluster").ok(), Some("123".into()));
        assert!(job_id("Submitted batch job 5").is_err());
        assert!(job_id("").is_err());
    }
}
