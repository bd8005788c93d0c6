//! What both representations of a population provide, and the random draws
//! they share.

use rand::RngExt;
use rand_distr::{Binomial, Distribution, Hypergeometric};
use rl_core::seed::RlRng;

use crate::error::Result;
use crate::rule::{Genotype, ReplicationRule};
use crate::stats::{Snapshot, StepCounts};

/// A population under Algorithm 8: [`crate::Population`] (counts of
/// distinct classes, used everywhere) or [`crate::NaivePopulation`] (one
/// entry per agent, the thesis's loop, kept as the reference).
pub trait PopulationModel: Sized {
    /// Generation 0: `agents` agents, each a single element of E drawn
    /// uniformly, all with lifetime `lifetime`.
    fn seeded<R: ReplicationRule + ?Sized>(
        rule: &R,
        agents: u64,
        lifetime: u32,
        rng: &mut RlRng,
    ) -> Result<Self>;

    /// One generation of Algorithm 8 (lines 5-13): every agent that
    /// satisfies the rule produces one offspring of lifetime L, mutated with
    /// probability `mutation` (additive or subtractive with equal
    /// probability), and its own lifetime decreases by one; agents that fail
    /// the rule are removed, then agents whose lifetime reached 0.
    fn generation<R: ReplicationRule + ?Sized>(
        &mut self,
        rule: &R,
        mutation: f64,
        rng: &mut RlRng,
    ) -> Result<StepCounts>;

    /// Selective extinction: keeps the `survivors` most complex agents
    /// (all of them if there are no more), ties at the boundary length
    /// broken uniformly at random; returns how many were removed.
    fn extinction(&mut self, survivors: u64, rng: &mut RlRng) -> u64;

    /// The metrics of the population under `rule`.
    fn snapshot<R: ReplicationRule + ?Sized>(&self, rule: &R) -> Snapshot;

    /// Number of agents.
    fn size(&self) -> u64;

    /// The agents as `(genotype, lifetime, count)`, sorted by genotype then
    /// lifetime, without zero counts.
    fn classes(&self) -> Vec<(Genotype, u32, u64)>;
}

/// A Binomial(n, p) draw; exact for every `n` (BINV for small n p, BTPE
/// otherwise, from `rand_distr`).
pub(crate) fn binomial(n: u64, p: f64, rng: &mut RlRng) -> u64 {
    if n == 0 || p <= 0.0 {
        return 0;
    }
    if p >= 1.0 {
        return n;
    }
    match Binomial::new(n, p) {
        Ok(d) => d.sample(rng),
        // Unreachable: p lies in (0, 1).
        Err(_) => 0,
    }
}

/// A Hypergeometric draw: how many of a sample of `sample` taken without
/// replacement from `total` items fall among `marked` of them.
pub(crate) fn hypergeometric(total: u64, marked: u64, sample: u64, rng: &mut RlRng) -> u64 {
    if sample == 0 || marked == 0 {
        return 0;
    }
    if sample >= total {
        return marked;
    }
    if marked >= total {
        return sample;
    }
    // HG(N, K, n) = HG(N, n, K): walk the smaller of the two groups.
    let (items, places) = if marked <= sample {
        (marked, sample)
    } else {
        (sample, marked)
    };
    let mode = (sample as f64 + 1.0) * (marked as f64 + 1.0) / (total as f64 + 2.0);
    // rand_distr's set-up for a small mode (its inversion branch) loops over
    // the population, so small cases are drawn by selection sampling.
    if items <= 64 || mode < 16.0 {
        return selection(total, items, places, rng);
    }
    match Hypergeometric::new(total, marked, sample) {
        Ok(d) => d.sample(rng).min(marked).min(sample),
        // Parameters rand_distr cannot handle: the exact slow path.
        Err(_) => selection(total, items, places, rng),
    }
}

/// Selection sampling (Knuth's Algorithm S): of `total` items, `places` are
/// drawn without replacement; returns how many of the first `items` are
/// drawn (each is drawn with probability places left / items left).
fn selection(total: u64, items: u64, places: u64, rng: &mut RlRng) -> u64 {
    let (mut left, mut places, mut hits) = (total, places, 0);
    for _ in 0..items {
        if places == 0 {
            break;
        }
        if rng.random_range(0..left) < places {
            hits += 1;
            places -= 1;
        }
        left -= 1;
    }
    hits
}

/// Spreads `n` items uniformly over `k` categories (a multinomial draw):
/// `out` receives `(category, count)` for the categories that got any, in
/// increasing order. Draws item by item when `n < k`, otherwise by
/// successive conditional binomials.
pub(crate) fn uniform_multinomial(n: u64, k: usize, rng: &mut RlRng, out: &mut Vec<(usize, u64)>) {
    out.clear();
    if n == 0 || k == 0 {
        return;
    }
    if n < k as u64 {
        let mut picks: Vec<usize> = (0..n).map(|_| rng.random_range(0..k)).collect();
        picks.sort_unstable();
        for p in picks {
            match out.last_mut() {
                Some((c, m)) if *c == p => *m += 1,
                _ => out.push((p, 1)),
            }
        }
        return;
    }
    let mut remaining = n;
    for i in 0..k {
        if remaining == 0 {
            break;
        }
        let x = if i + 1 == k {
            remaining
        } else {
            binomial(remaining, 1.0 / (k - i) as f64, rng)
        };
        if x > 0 {
            out.push((i, x));
        }
        remaining -= x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rl_core::seed::Seed;

    #[test]
    fn hypergeometric_has_the_right_mean_on_every_path() {
        let mut rng = Seed::root(1).rng();
        // (total, marked, sample): selection sampling, rand_distr's H2PE.
        for (total, marked, sample) in [(1000u64, 40u64, 300u64), (1_000_000, 200_000, 100_000)] {
            let n = 4000;
            let draws: Vec<u64> = (0..n)
                .map(|_| hypergeometric(total, marked, sample, &mut rng))
                .collect();
            assert!(draws.iter().all(|&x| x <= marked.min(sample)));
            let m = draws.iter().sum::<u64>() as f64 / n as f64;
            let expected = sample as f64 * marked as f64 / total as f64;
            let (t, k, s) = (total as f64, marked as f64, sample as f64);
            let var = s * (k / t) * (1.0 - k / t) * (t - s) / (t - 1.0);
            let se = (var / n as f64).sqrt();
            assert!(
                (m - expected).abs() < 5.0 * se,
                "{m} vs {expected} (se {se})"
            );
        }
        assert_eq!(hypergeometric(10, 3, 10, &mut rng), 3);
        assert_eq!(hypergeometric(10, 10, 4, &mut rng), 4);
        assert_eq!(hypergeometric(10, 0, 4, &mut rng), 0);
    }

    #[test]
    fn multinomial_conserves_and_is_uniform() {
        let mut rng = Seed::root(2).rng();
        let mut out = Vec::new();
        let mut totals = [0u64; 5];
        for n in [0u64, 3, 4, 1000, 1 << 40] {
            uniform_multinomial(n, 5, &mut rng, &mut out);
            assert_eq!(out.iter().map(|p| p.1).sum::<u64>(), n);
            assert!(out.windows(2).all(|w| w[0].0 < w[1].0));
            if n == 1 << 40 {
                for &(i, k) in &out {
                    totals[i] += k;
                }
            }
        }
        // Each category gets a fifth of 2^40 within a few standard errors.
        let expect = (1u64 << 40) as f64 / 5.0;
        let sd = ((1u64 << 40) as f64 * 0.2 * 0.8).sqrt();
        assert!(totals.iter().all(|&t| (t as f64 - expect).abs() < 6.0 * sd));
        assert_eq!(binomial(10, 0.0, &mut rng), 0);
        assert_eq!(binomial(10, 1.0, &mut rng), 10);
        assert!(binomial(u64::MAX / 2, 0.5, &mut rng) > 0);
    }
}
