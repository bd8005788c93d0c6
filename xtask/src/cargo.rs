//! `proptest` and `bench`: thin wrappers that run `cargo` itself.
//!
//! `cargo` is the program named by the `CARGO` environment variable (set by
//! `cargo run`, so the same toolchain is used), or `cargo` from `PATH`.

use std::ffi::OsString;
use std::process::{Command, ExitCode};

use crate::Error;

/// Every property test's function name starts with this prefix; it is the
/// test-name filter of `cargo xtask proptest`.
pub const PROPTEST_FILTER: &str = "prop_";

/// The `cargo` program to run.
pub fn cargo_program() -> OsString {
    std::env::var_os("CARGO").unwrap_or_else(|| OsString::from("cargo"))
}

/// `cargo test --workspace --all-features --release prop_` with
/// `PROPTEST_CASES=<cases>`.
pub fn proptest_command(cases: u32) -> Command {
    let mut cmd = Command::new(cargo_program());
    cmd.args([
        "test",
        "--workspace",
        "--all-features",
        "--release",
        PROPTEST_FILTER,
    ])
    .env("PROPTEST_CASES", cases.to_string());
    cmd
}

/// `cargo bench --workspace --all-features <args>` (all features, so the
/// parallel variants are measured beside the sequential ones).
pub fn bench_command(args: &[String]) -> Command {
    let mut cmd = Command::new(cargo_program());
    cmd.args(["bench", "--workspace", "--all-features"])
        .args(args);
    cmd
}

/// Runs `cmd` with inherited standard streams and returns its exit status
/// as this process's exit code (a child killed by a signal gives failure).
pub fn run_passthrough(mut cmd: Command) -> Result<ExitCode, Error> {
    let status = cmd.status().map_err(|source| Error::Spawn {
        program: cmd.get_program().to_string_lossy().into_owned(),
        source,
    })?;
    Ok(match status.code() {
        Some(0) => ExitCode::SUCCESS,
        // Exit codes are 8 bits on Unix; keep a failure a failure elsewhere.
        Some(code) => ExitCode::from(u8::try_from(code).unwrap_or(1).max(1)),
        None => {
            eprintln!(
                "{} was terminated by a signal",
                cmd.get_program().to_string_lossy()
            );
            ExitCode::FAILURE
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::ffi::OsStr;

    fn args(cmd: &Command) -> Vec<&OsStr> {
        cmd.get_args().collect()
    }

    #[test]
    fn proptest_runs_filtered_release_tests_with_cases() {
        let cmd = proptest_command(123);
        assert_eq!(
            args(&cmd),
            [
                "test",
                "--workspace",
                "--all-features",
                "--release",
                "prop_"
            ]
        );
        let envs: Vec<_> = cmd.get_envs().collect();
        assert_eq!(
            envs,
            [(OsStr::new("PROPTEST_CASES"), Some(OsStr::new("123")))]
        );
    }

    #[test]
    fn bench_appends_extra_arguments() {
        let extra = ["--bench".to_string(), "horde".to_string()];
        assert_eq!(
            args(&bench_command(&extra)),
            ["bench", "--workspace", "--all-features", "--bench", "horde"]
        );
        assert_eq!(
            args(&bench_command(&[])),
            ["bench", "--workspace", "--all-features"]
        );
    }

    #[cfg(unix)]
    #[test]
    fn exit_status_is_passed_through() {
        let mut ok = Command::new("sh");
        ok.args(["-c", "exit 0"]);
        assert_eq!(run_passthrough(ok).ok(), Some(ExitCode::SUCCESS));
        let mut bad = Command::new("sh");
        bad.args(["-c", "exit 3"]);
        assert_eq!(run_passthrough(bad).ok(), Some(ExitCode::from(3)));
        assert!(run_passthrough(Command::new("/nonexistent/program")).is_err());
    }
}
