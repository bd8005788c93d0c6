//! The thesis's headline (section 6.2): with periodic selective extinction
//! (whenever the population exceeds 10^6), Algorithm 8 with the thesis's
//! hyperparameters (N = 100, Pm = 0.2, Na = 100, L = 4) discovers the
//! complete sequence of the 25 primes <= 100. The thesis took "in the order
//! of a minute"; this prints our generations and wall time for 10 seeds and
//! exits non-zero if a run whose population did not die out fails to
//! complete within Gmax = 500 generations.
//!
//! `cargo run --release -p evolve --example primes`

use std::time::Instant;

use evolve::{Evolution, EvolveConfig, Extinction, Primes, StopReason};
use rl_core::seed::Seed;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rule = Primes::new(100)?;
    let config = EvolveConfig {
        stop_when_complete: true,
        ..EvolveConfig::thesis()
    }
    .with_extinction(Extinction::THESIS);
    let mut failures = 0;
    for s in 0..10 {
        let start = Instant::now();
        let out = Evolution::new(&rule, &config, Seed::root(s))?.run()?;
        let ms = start.elapsed().as_secs_f64() * 1e3;
        match out.stop {
            StopReason::Completed => println!(
                "seed {s}: all 25 primes at generation {} ({} extinction events), {ms:.1} ms",
                out.completed_at.unwrap_or(0),
                out.extinctions
            ),
            StopReason::DiedOut if out.history.len() == 1 => println!(
                "seed {s}: no initial agent was [2] (probability 0.99^100 = 0.37); died out in generation 1"
            ),
            StopReason::DiedOut => println!(
                "seed {s}: the [2] lineage was lost to mutations; died out in generation {}",
                out.history.len()
            ),
            other => {
                failures += 1;
                println!(
                    "seed {s}: FAILED ({other:?} at generation {}, best complexity {})",
                    out.history.len(),
                    out.best_viable_complexity()
                );
            }
        }
    }
    if failures > 0 {
        return Err(format!("{failures} runs did not find the primes").into());
    }
    Ok(())
}
