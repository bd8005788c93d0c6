//! The command line, declared with clap's derive API.

use std::num::NonZeroUsize;
use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::reproduce::{Mode, Options};

/// The root seed used when `--seed` is not given.
pub const DEFAULT_SEED: u64 = 1;

/// The number of proptest cases used when `--cases` is not given.
pub const DEFAULT_PROPTEST_CASES: u32 = 4096;

/// `cargo xtask`: project automation.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Recompute the thesis's figures and tables and write a report.
    Reproduce(ReproduceArgs),
    /// Run every property test (`prop_*`) with many cases, in release mode.
    Proptest(ProptestArgs),
    /// Run `cargo bench --workspace`, passing extra arguments through.
    Bench(BenchArgs),
}

/// Arguments of `cargo xtask reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Few runs per configuration, for CI (the default).
    #[arg(long, conflicts_with = "full")]
    pub quick: bool,
    /// The thesis's run counts.
    #[arg(long)]
    pub full: bool,
    /// Only these targets (ids as in the report, e.g. F5.2); repeatable or
    /// comma separated.
    #[arg(long, value_name = "ID", num_args = 1.., value_delimiter = ',')]
    pub only: Vec<String>,
    /// Worker threads [default: available parallelism].
    #[arg(long, value_name = "N", value_parser = parse_jobs)]
    pub jobs: Option<NonZeroUsize>,
    /// Root seed; every cell's seed derives from it, the target id and the
    /// cell id.
    #[arg(long, value_name = "S", default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Output directory (cells, series, figures, report).
    #[arg(long, value_name = "DIR", default_value = "results")]
    pub out: PathBuf,
    /// Also copy report.md to this path.
    #[arg(long, value_name = "PATH")]
    pub summary: Option<PathBuf>,
    /// List the registered targets and exit.
    #[arg(long)]
    pub list: bool,
}

impl ReproduceArgs {
    /// The harness options these arguments ask for, with progress shown.
    pub fn into_options(self) -> Options {
        let jobs = self
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN));
        Options {
            mode: if self.full { Mode::Full } else { Mode::Quick },
            only: self.only,
            jobs,
            seed: self.seed,
            out: self.out,
            summary: self.summary,
            quiet: false,
        }
    }
}

/// Arguments of `cargo xtask proptest`.
#[derive(Debug, Args)]
pub struct ProptestArgs {
    /// Cases per property (sets `PROPTEST_CASES`).
    #[arg(long, value_name = "N", default_value_t = DEFAULT_PROPTEST_CASES,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub cases: u32,
}

/// Arguments of `cargo xtask bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Arguments passed to `cargo bench` after `--workspace` (give them
    /// after `--`, e.g. `cargo xtask bench -- --bench horde -- --quick`).
    #[arg(last = true, value_name = "ARGS")]
    pub args: Vec<String>,
}

/// Parses `--jobs`: a positive integer.
fn parse_jobs(s: &str) -> Result<NonZeroUsize, String> {
    let n: usize = s
        .parse()
        .map_err(|_| format!("expected a positive integer, got {s:?}"))?;
    NonZeroUsize::new(n).ok_or_else(|| "must be at least 1".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(args: &[&str]) -> Result<Cli, clap::Error> {
        Cli::try_parse_from(std::iter::once("xtask").chain(args.iter().copied()))
    }

    fn reproduce(args: &[&str]) -> ReproduceArgs {
        match parse(args).map(|cli| cli.command) {
            Ok(Command::Reproduce(r)) => r,
            other => panic!("expected reproduce, got {other:?}"),
        }
    }

    #[test]
    fn clap_definition_is_consistent() {
        use clap::CommandFactory;
        Cli::command().debug_assert();
    }

    #[test]
    fn reproduce_defaults() {
        let o = reproduce(&["reproduce"]).into_options();
        assert_eq!(o.mode, Mode::Quick);
        assert_eq!(o.seed, DEFAULT_SEED);
        assert_eq!(o.out, PathBuf::from("results"));
        assert!(o.only.is_empty() && o.summary.is_none());
    }

    #[test]
    fn reproduce_flags() {
        let o = reproduce(&[
            "reproduce",
            "--full",
            "--only",
            "F5.2",
            "T3.1",
            "--only",
            "A,B",
            "--jobs",
            "3",
            "--seed",
            "7",
            "--out",
            "x",
            "--summary",
            "s.md",
        ])
        .into_options();
        assert_eq!(o.mode, Mode::Full);
        assert_eq!(o.only, ["F5.2", "T3.1", "A", "B"]);
        assert_eq!(o.jobs.get(), 3);
        assert_eq!(o.seed, 7);
        assert_eq!(o.out, PathBuf::from("x"));
        assert_eq!(o.summary, Some(PathBuf::from("s.md")));
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        for bad in [
            &["reproduce", "--jobs", "0"][..],
            &["reproduce", "--jobs", "-1"],
            &["reproduce", "--jobs", "many"],
            &["reproduce", "--quick", "--full"],
            &["reproduce", "--seed", "x"],
            &["reproduce", "--only"],
            &["proptest", "--cases", "0"],
            &["frobnicate"],
        ] {
            assert!(parse(bad).is_err(), "{bad:?} was accepted");
        }
    }

    #[test]
    fn bench_passes_everything_after_the_separator() {
        match parse(&["bench", "--", "--bench", "horde", "--", "--quick"]).map(|c| c.command) {
            Ok(Command::Bench(b)) => assert_eq!(b.args, ["--bench", "horde", "--", "--quick"]),
            other => panic!("expected bench, got {other:?}"),
        }
    }

    #[test]
    fn proptest_cases() {
        match parse(&["proptest"]).map(|c| c.command) {
            Ok(Command::Proptest(p)) => assert_eq!(p.cases, DEFAULT_PROPTEST_CASES),
            other => panic!("expected proptest, got {other:?}"),
        }
        match parse(&["proptest", "--cases", "10"]).map(|c| c.command) {
            Ok(Command::Proptest(p)) => assert_eq!(p.cases, 10),
            other => panic!("expected proptest, got {other:?}"),
        }
    }
}
