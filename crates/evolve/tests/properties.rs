//! Invariants of Algorithm 8 on both representations: conservation of
//! agents, lifetimes that only decrease, mutations that change the length by
//! exactly one, typed errors, determinism across threads, save/load.

use std::collections::BTreeMap;

use evolve::{
    Agent, Evolution, EvolveConfig, EvolveError, Extinction, Genotype, NaivePopulation, OneMax,
    Population, PopulationModel, Primes, ReplicationRule,
};
use proptest::prelude::*;
use rl_core::persist;
use rl_core::seed::Seed;

struct Empty;
impl ReplicationRule for Empty {
    fn name(&self) -> &str {
        "empty"
    }
    fn alphabet(&self) -> &[u32] {
        &[]
    }
    fn replicates(&self, _: &[u32]) -> bool {
        true
    }
}

#[test]
fn bad_parameters_are_typed_errors() {
    let ok = EvolveConfig::thesis();
    let rule = OneMax::new();
    let seed = Seed::root(0);
    for pm in [-0.1, 1.01, f64::NAN] {
        let c = EvolveConfig {
            mutation: pm,
            ..ok.clone()
        };
        assert!(matches!(
            Evolution::new(&rule, &c, seed),
            Err(EvolveError::Param(_))
        ));
    }
    let c = EvolveConfig {
        lifetime: 0,
        ..ok.clone()
    };
    assert!(matches!(
        Evolution::new(&rule, &c, seed),
        Err(EvolveError::Param(_))
    ));
    let c = EvolveConfig {
        initial_agents: 0,
        ..ok.clone()
    };
    assert!(matches!(
        Evolution::new(&rule, &c, seed),
        Err(EvolveError::Param(_))
    ));
    assert!(matches!(
        Evolution::new(&Empty, &ok, seed),
        Err(EvolveError::EmptyAlphabet)
    ));
    assert!(matches!(
        Primes::new(1),
        Err(EvolveError::PrimesBelowTwo { n: 1 })
    ));
    assert!(matches!(
        Primes::new(0),
        Err(EvolveError::PrimesBelowTwo { n: 0 })
    ));
    assert_eq!(
        Primes::new(2).map(|p| p.primes().to_vec()).ok(),
        Some(vec![2])
    );
    let c = ok.clone().with_extinction(Extinction {
        threshold: 10,
        survivors: 11,
    });
    assert!(matches!(
        Evolution::new(&rule, &c, seed),
        Err(EvolveError::Extinction { .. })
    ));
    let c = ok.with_extinction(Extinction {
        threshold: 10,
        survivors: 0,
    });
    assert!(matches!(
        Evolution::new(&rule, &c, seed),
        Err(EvolveError::Param(_))
    ));
    assert!(Population::empty(0).is_err());
}

/// Checks one generation from `before` to `after` (class lists of a model).
fn check_generation(
    rule: &dyn ReplicationRule,
    lifetime: u32,
    before: &[(Genotype, u32, u64)],
    after: &[(Genotype, u32, u64)],
    births: u64,
    deaths: u64,
) {
    let n_before: u64 = before.iter().map(|c| c.2).sum();
    let n_after: u64 = after.iter().map(|c| c.2).sum();
    // Conservation: births - deaths = change.
    assert_eq!(n_before + births - deaths, n_after);
    assert!(after.iter().all(|c| c.2 > 0), "a zero count is listed");
    let viable: Vec<&(Genotype, u32, u64)> =
        before.iter().filter(|c| rule.replicates(&c.0)).collect();
    assert_eq!(births, viable.iter().map(|c| c.2).sum::<u64>());
    let mut old: BTreeMap<(&[u32], u32), u64> = BTreeMap::new();
    for c in &viable {
        *old.entry((&c.0, c.1)).or_default() += c.2;
    }
    let mut newborn = 0;
    for (g, l, n) in after {
        if *l == lifetime {
            newborn += n;
        }
        // Lifetimes only decrease: an agent of lifetime l < L was a viable
        // agent of lifetime l + 1.
        if *l < lifetime {
            assert_eq!(
                old.get(&(g.as_slice(), l + 1)).copied(),
                Some(*n),
                "{g:?} {l}"
            );
        }
        if *l == lifetime {
            // A newborn is a copy of a viable parent or differs from one by
            // exactly one appended element of E or one removed element.
            let ok = viable.iter().any(|p| {
                let pg = &p.0;
                pg == g
                    || (g.len() == pg.len() + 1
                        && g[..pg.len()] == pg[..]
                        && rule.alphabet().contains(&g[pg.len()]))
                    || (g.len() + 1 == pg.len()
                        && (0..pg.len()).any(|i| pg[..i] == g[..i] && pg[i + 1..] == g[i..]))
            });
            assert!(ok, "newborn {g:?} is not a copy or a one-step mutant");
        }
    }
    // Parents at lifetime L in `after` can only exist if L - 1 >= L (never):
    // every agent at lifetime L is a newborn, one per birth.
    let parents_aged: u64 = viable.iter().filter(|c| c.1 > 1).map(|c| c.2).sum();
    assert_eq!(newborn + parents_aged, n_after);
    assert_eq!(newborn, births);
}

fn rule_for(kind: u8) -> Box<dyn ReplicationRule> {
    match kind {
        0 => Box::new(OneMax::new()),
        1 => Box::new(Primes::new(10).expect("N = 10")),
        _ => Box::new(Primes::new(3).expect("N = 3")),
    }
}

fn walk<P: PopulationModel>(
    rule: &dyn ReplicationRule,
    seed: u64,
    agents: u64,
    lifetime: u32,
    pm: f64,
    generations: u32,
) {
    let mut rng = Seed::root(seed).rng();
    let mut pop = P::seeded(rule, agents, lifetime, &mut rng).expect("seeded");
    assert_eq!(pop.size(), agents);
    for _ in 0..generations {
        let before = pop.classes();
        let step = pop.generation(rule, pm, &mut rng).expect("generation");
        let after = pop.classes();
        check_generation(rule, lifetime, &before, &after, step.births, step.deaths());
        assert!(step.mutated <= step.births);
        let snap = pop.snapshot(rule);
        assert_eq!(snap.population, pop.size());
        assert_eq!(snap.distinct_genotypes as usize, {
            let mut g: Vec<&Genotype> = after.iter().map(|c| &c.0).collect();
            g.dedup();
            g.len()
        });
        if pop.size() > 200 {
            let n = pop.size();
            let removed = pop.extinction(150, &mut rng);
            assert_eq!(removed, n - 150);
            assert_eq!(pop.size(), 150);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(64)
    ))]

    #[test]
    fn prop_counts_conserve_age_and_mutate_by_one(
        seed in any::<u64>(), kind in 0u8..3, agents in 1u64..60,
        lifetime in 1u32..5, pm in 0.0f64..=1.0, generations in 1u32..8,
    ) {
        walk::<Population>(&*rule_for(kind), seed, agents, lifetime, pm, generations);
    }

    #[test]
    fn prop_naive_conserve_age_and_mutate_by_one(
        seed in any::<u64>(), kind in 0u8..3, agents in 1u64..60,
        lifetime in 1u32..5, pm in 0.0f64..=1.0, generations in 1u32..8,
    ) {
        walk::<NaivePopulation>(&*rule_for(kind), seed, agents, lifetime, pm, generations);
    }

    #[test]
    fn prop_extinction_keeps_the_most_complex(
        seed in any::<u64>(), lens in proptest::collection::vec((1usize..6, 1u64..50), 1..12),
        survivors in 1u64..200,
    ) {
        let mut pop = Population::empty(3).expect("L = 3");
        for (i, (len, n)) in lens.iter().enumerate() {
            let g: Vec<u32> = (0..*len as u32).map(|e| e + i as u32).collect();
            pop.add(&g, 1 + (i as u32 % 3), *n).expect("add");
        }
        let before = pop.classes();
        let total = pop.size();
        let mut rng = Seed::root(seed).rng();
        let removed = pop.extinction(survivors, &mut rng);
        prop_assert_eq!(pop.size(), total.min(survivors));
        prop_assert_eq!(removed, total - pop.size());
        let after = pop.classes();
        prop_assert_eq!(after.iter().map(|c| c.2).sum::<u64>(), pop.size());
        // Every kept agent is at least as long as every removed one.
        let min_kept = after.iter().map(|c| c.0.len()).min().unwrap_or(usize::MAX);
        for (g, l, n) in &before {
            let kept = after.iter().find(|c| &c.0 == g && c.1 == *l).map_or(0, |c| c.2);
            prop_assert!(kept <= *n);
            if kept < *n {
                prop_assert!(g.len() <= min_kept);
            }
        }
    }
}

#[test]
fn a_run_is_identical_for_any_thread_count() {
    let rule = Primes::new(100).expect("N");
    let config = EvolveConfig {
        generations: 60,
        ..EvolveConfig::thesis()
    }
    .with_extinction(Extinction::above(20_000));
    let run = |s: u64| Evolution::new(&rule, &config, Seed::root(s)).and_then(|e| e.run());
    let seeds: Vec<u64> = (0..6).collect();
    let one: Vec<_> = seeds.iter().map(|&s| run(s).expect("run")).collect();
    let two: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = seeds
            .chunks(3)
            .map(|chunk| {
                scope.spawn(|| {
                    chunk
                        .iter()
                        .map(|&s| run(s).expect("run"))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("thread"))
            .collect()
    });
    assert_eq!(one, two);
    // And different seeds give different runs.
    assert_ne!(one[1].history, one[2].history);
}

#[test]
fn a_population_saves_and_loads_with_version_and_checksum() {
    let rule = OneMax::new();
    let config = EvolveConfig {
        generations: 30,
        ..EvolveConfig::thesis()
    };
    let mut evo = Evolution::new(&rule, &config, Seed::root(4)).expect("evolution");
    for _ in 0..12 {
        evo.step().expect("step");
    }
    let pop = evo.population().clone();
    let bytes = persist::to_bytes(&pop).expect("encode");
    let back: Population = persist::from_bytes(&bytes).expect("decode");
    assert_eq!(back.classes(), pop.classes());
    assert_eq!(back.size(), pop.size());
    let mut bad = bytes.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x01;
    assert!(matches!(
        persist::from_bytes::<Population>(&bad),
        Err(rl_core::PersistError::Checksum { .. })
    ));
    assert!(persist::from_bytes::<Population>(&bytes[..bytes.len() - 3]).is_err());
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("pop.eerl");
    persist::save(&path, &pop).expect("save");
    let loaded: Population = persist::load(&path).expect("load");
    assert_eq!(loaded, back);
    // A loaded population resumes.
    let mut resumed = Evolution::resume(&rule, &config, loaded, 12, Seed::root(4)).expect("resume");
    let g = resumed.step().expect("step");
    assert_eq!(g.generation, 13);
    assert_eq!(
        g.snapshot.population,
        pop.size() + g.step.births - g.step.deaths()
    );
}

#[test]
fn naive_population_rejects_bad_lifetimes() {
    let a = |l| Agent {
        genotype: vec![1],
        lifetime: l,
    };
    assert!(NaivePopulation::from_agents(2, vec![a(0)]).is_err());
    assert!(NaivePopulation::from_agents(0, vec![]).is_err());
    assert!(NaivePopulation::from_agents(2, vec![a(2), a(1)]).is_ok());
}

#[test]
fn counts_stop_at_the_exact_limit_and_never_overflow() {
    let rule = OneMax::new();
    let mut rng = Seed::root(1).rng();
    // Just under the limit: one generation runs and stays exact.
    let mut pop = Population::empty(4).expect("L");
    pop.add(&[1], 4, evolve::EXACT_LIMIT).expect("add");
    let step = pop.generation(&rule, 0.2, &mut rng).expect("generation");
    assert_eq!(step.births, evolve::EXACT_LIMIT);
    assert_eq!(pop.size(), 2 * evolve::EXACT_LIMIT);
    assert_eq!(pop.classes().iter().map(|c| c.2).sum::<u64>(), pop.size());
    // Above it: refused, not wrapped.
    assert!(matches!(
        pop.generation(&rule, 0.2, &mut rng),
        Err(EvolveError::CountLimit { .. })
    ));
    // A run without extinction ends there with a typed reason.
    let out = Evolution::new(&rule, &EvolveConfig::thesis(), Seed::root(3))
        .and_then(|e| e.run())
        .expect("run");
    assert_eq!(out.stop, evolve::StopReason::CountLimit);
    assert!(out.last().population > evolve::EXACT_LIMIT);
    assert!(out.best_viable_complexity() > 5);
    // Adding past u64 is an error.
    let mut p = Population::empty(1).expect("L");
    p.add(&[1], 1, u64::MAX).expect("add");
    assert!(p.add(&[0], 1, 1).is_err());
}
