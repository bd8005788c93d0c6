//! The counts representation and the naive per-agent loop give the same
//! distribution of outcomes on small populations: per class, the same
//! expected counts within sampling error, and the same distribution of the
//! final population size (a two-sample chi-square test), at a fixed set of
//! seeds.

use std::collections::BTreeMap;

use evolve::{
    Agent, Extinction, Genotype, NaivePopulation, OneMax, Population, PopulationModel, Primes,
    ReplicationRule,
};
use rl_core::seed::{RlRng, Seed};

const RUNS: u64 = 1500;

/// The start: a few [2], [2, 3] and [4] agents of mixed lifetimes (L = 3).
fn start() -> Vec<(Genotype, u32, u64)> {
    vec![
        (vec![2], 3, 3),
        (vec![2], 1, 2),
        (vec![2, 3], 2, 2),
        (vec![2, 3, 5], 3, 1),
        (vec![4], 3, 2),
    ]
}

fn counts_start() -> Population {
    let mut p = Population::empty(3).expect("L");
    for (g, l, n) in start() {
        p.add(&g, l, n).expect("add");
    }
    p
}

fn naive_start() -> NaivePopulation {
    let agents = start()
        .into_iter()
        .flat_map(|(g, l, n)| {
            (0..n).map(move |_| Agent {
                genotype: g.clone(),
                lifetime: l,
            })
        })
        .collect();
    NaivePopulation::from_agents(3, agents).expect("agents")
}

type Outcome = (BTreeMap<(Genotype, u32), u64>, u64);

fn evolve<P: PopulationModel>(
    mut pop: P,
    rule: &dyn ReplicationRule,
    extinction: Option<Extinction>,
    rng: &mut RlRng,
) -> Outcome {
    for _ in 0..3 {
        pop.generation(rule, 0.4, rng).expect("generation");
        if let Some(e) = extinction {
            if pop.size() > e.threshold {
                pop.extinction(e.survivors, rng);
            }
        }
    }
    let classes = pop
        .classes()
        .into_iter()
        .map(|(g, l, n)| ((g, l), n))
        .collect();
    (classes, pop.size())
}

/// Mean and variance of each class's count over the runs.
fn moments(outcomes: &[Outcome]) -> BTreeMap<(Genotype, u32), (f64, f64)> {
    let mut keys: Vec<(Genotype, u32)> =
        outcomes.iter().flat_map(|o| o.0.keys().cloned()).collect();
    keys.sort();
    keys.dedup();
    let n = outcomes.len() as f64;
    keys.into_iter()
        .map(|k| {
            let xs: Vec<f64> = outcomes
                .iter()
                .map(|o| o.0.get(&k).copied().unwrap_or(0) as f64)
                .collect();
            let m = xs.iter().sum::<f64>() / n;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
            (k, (m, v))
        })
        .collect()
}

/// The chi-square statistic of a two-sample homogeneity test on the
/// histograms `a` and `b` (equal sample sizes), bins with fewer than 10
/// expected merged into their neighbour; returns (statistic, degrees of
/// freedom).
fn chi_square(a: &[u64], b: &[u64]) -> (f64, usize) {
    let mut bins: Vec<(f64, f64)> = Vec::new();
    let (mut ca, mut cb) = (0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        ca += x as f64;
        cb += y as f64;
        if ca + cb >= 20.0 {
            bins.push((ca, cb));
            ca = 0.0;
            cb = 0.0;
        }
    }
    if let Some(last) = bins.last_mut() {
        last.0 += ca;
        last.1 += cb;
    }
    let stat = bins
        .iter()
        .map(|&(x, y)| {
            let e = (x + y) / 2.0;
            (x - e).powi(2) / e + (y - e).powi(2) / e
        })
        .sum();
    (stat, bins.len().saturating_sub(1))
}

/// The 0.999 quantile of chi-square with `df` degrees of freedom
/// (Wilson-Hilferty).
fn chi_square_999(df: usize) -> f64 {
    let k = df as f64;
    let z = 3.090_232;
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

fn compare(rule: &dyn ReplicationRule, extinction: Option<Extinction>, label: &str) {
    let root = Seed::root(2024).child(label);
    let counts: Vec<Outcome> = (0..RUNS)
        .map(|r| {
            evolve(
                counts_start(),
                rule,
                extinction,
                &mut root.child("counts").index(r).rng(),
            )
        })
        .collect();
    let naive: Vec<Outcome> = (0..RUNS)
        .map(|r| {
            evolve(
                naive_start(),
                rule,
                extinction,
                &mut root.child("naive").index(r).rng(),
            )
        })
        .collect();
    // Same expected count in every class, within sampling error (|z| < 4.5
    // over a few dozen classes: a false alarm has probability < 1e-4).
    let (mc, mn) = (moments(&counts), moments(&naive));
    let mut keys: Vec<&(Genotype, u32)> = mc.keys().chain(mn.keys()).collect();
    keys.sort();
    keys.dedup();
    let mut compared = 0;
    for k in keys {
        let (m1, v1) = mc.get(k).copied().unwrap_or((0.0, 0.0));
        let (m2, v2) = mn.get(k).copied().unwrap_or((0.0, 0.0));
        let se = ((v1 + v2) / RUNS as f64).sqrt();
        if se == 0.0 {
            assert_eq!(m1, m2, "{label}: class {k:?}");
            continue;
        }
        let z = (m1 - m2) / se;
        assert!(
            z.abs() < 4.5,
            "{label}: class {k:?}: counts {m1:.3} vs naive {m2:.3} (z = {z:.2})"
        );
        compared += 1;
    }
    assert!(compared >= 10, "{label}: only {compared} classes compared");
    // Same distribution of the final population size.
    let max = counts.iter().chain(&naive).map(|o| o.1).max().unwrap_or(0) as usize;
    let hist = |os: &[Outcome]| {
        let mut h = vec![0u64; max + 1];
        for o in os {
            h[o.1 as usize] += 1;
        }
        h
    };
    let (stat, df) = chi_square(&hist(&counts), &hist(&naive));
    assert!(df >= 3, "{label}: too few bins ({df})");
    assert!(
        stat < chi_square_999(df),
        "{label}: chi-square {stat:.1} with {df} df exceeds {:.1}",
        chi_square_999(df)
    );
}

#[test]
fn counts_and_naive_agree_on_primes() {
    compare(&Primes::new(6).expect("N"), None, "primes");
}

#[test]
fn counts_and_naive_agree_with_extinction() {
    compare(
        &Primes::new(6).expect("N"),
        Some(Extinction {
            threshold: 20,
            survivors: 12,
        }),
        "primes-extinction",
    );
}

#[test]
fn counts_and_naive_agree_on_onemax() {
    struct OneMaxFrom2(OneMax);
    impl ReplicationRule for OneMaxFrom2 {
        fn name(&self) -> &str {
            "OneMax over {2, 3}"
        }
        fn alphabet(&self) -> &[u32] {
            &[2, 3]
        }
        // Genotypes of the start that begin with 2 replicate iff all 2s.
        fn replicates(&self, g: &[u32]) -> bool {
            let ones: Vec<u32> = g.iter().map(|&e| u32::from(e == 2)).collect();
            self.0.replicates(&ones)
        }
    }
    compare(&OneMaxFrom2(OneMax::new()), None, "onemax");
}

#[test]
fn the_test_detects_a_wrong_mutation_rate() {
    // The same comparison must fail if the two sides differ: counts with
    // Pm = 0.4 against counts with Pm = 0.25.
    let rule = Primes::new(6).expect("N");
    let root = Seed::root(7);
    let run = |pm: f64, side: &str| -> Vec<u64> {
        (0..RUNS)
            .map(|r| {
                let mut rng = root.child(side).index(r).rng();
                let mut p = counts_start();
                for _ in 0..3 {
                    p.generation(&rule, pm, &mut rng).expect("generation");
                }
                p.size()
            })
            .collect()
    };
    let (a, b) = (run(0.4, "a"), run(0.25, "b"));
    let max = a.iter().chain(&b).copied().max().unwrap_or(0) as usize;
    let hist = |xs: &[u64]| {
        let mut h = vec![0u64; max + 1];
        for &x in xs {
            h[x as usize] += 1;
        }
        h
    };
    let (stat, df) = chi_square(&hist(&a), &hist(&b));
    assert!(
        stat > chi_square_999(df),
        "chi-square {stat:.1} ({df} df) missed a real difference"
    );
}
