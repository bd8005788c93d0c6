//! Project automation for the workspace, run as `cargo xtask <command>`.
//!
//! - `reproduce` recomputes the thesis's figures and tables from a registry
//!   of [reproduction targets](targets), in parallel and resumably, and
//!   writes a report that puts the thesis's numbers beside ours and checks
//!   each of its qualitative claims (see [`reproduce`]).
//! - `proptest` runs every property test (test functions named `prop_*`)
//!   with many cases (see [`cargo`]).
//! - `bench` runs the benchmarks.
//!
//! The binary (`src/main.rs`) only parses the command line and calls
//! [`run`]; everything else lives in this library so it can be tested.

pub mod cargo;
pub mod cli;
pub mod error;
pub mod reproduce;
pub mod targets;

use std::process::ExitCode;

pub use error::Error;

/// Runs one parsed command line and returns the process's exit code.
///
/// Errors (bad input, failed cells, unwritable files) are returned, not
/// printed; `cargo` subcommands pass the child's exit status through.
pub fn run(cli: cli::Cli) -> Result<ExitCode, Error> {
    match cli.command {
        cli::Command::Reproduce(args) => {
            let registry = targets::registry();
            if args.list {
                for target in &registry {
                    println!("{:<8} {}", target.id(), target.title());
                }
                return Ok(ExitCode::SUCCESS);
            }
            let options = args.into_options();
            let outcome = reproduce::run(&registry, &options)?;
            for section in &outcome.sections {
                println!(
                    "{}: {}/{} claims held",
                    section.id,
                    section.claims_held(),
                    section.claims.len()
                );
            }
            if let Some(summary) = &options.summary {
                println!("summary: {}", summary.display());
            }
            println!("report: {}", outcome.report_md.display());
            Ok(ExitCode::SUCCESS)
        }
        cli::Command::Proptest(args) => cargo::run_passthrough(cargo::proptest_command(args.cases)),
        cli::Command::Bench(args) => cargo::run_passthrough(cargo::bench_command(&args.args)),
    }
}
