//! Benchmarks of `evolve` (figures in docs/performance.md).
//!
//! - `primes_headline/complete_with_extinction`: a whole run of the primes
//!   headline (N = 100, thesis hyperparameters, extinction above 10^6
//!   keeping 10^5) from generation 0 until all 25 primes appear (seed 1:
//!   complete at generation ~214). Target: under 50 ms median.
//! - `generation/{counts,naive}/<P>`: one generation of OneMax from the
//!   same population of about P agents (P = 10^3 .. 10^6; a population
//!   evolved from 100 agents with the thesis's hyperparameters until it
//!   first exceeded P), on the counts representation and on the per-agent
//!   loop; ratio = naive / counts.
//! - `onemax_deap_workload/{counts,naive}`: the workload of the DEAP peer
//!   (`benches/deap_peer.py`): OneMax, Na = 100, L = 4, Pm = 0.2, 60
//!   generations, extinction above 10^4 keeping 10^3. Throughput in agent
//!   generations (the sum over generations of the population stepped) per
//!   second; the count of agent generations per run is printed once.

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use evolve::{
    Agent, Evolution, EvolveConfig, Extinction, NaivePopulation, OneMax, Population,
    PopulationModel, Primes,
};
use rl_core::seed::Seed;
use std::hint::black_box;

fn headline(c: &mut Criterion) {
    let rule = Primes::new(100).expect("N");
    let config = EvolveConfig {
        stop_when_complete: true,
        ..EvolveConfig::thesis()
    }
    .with_extinction(Extinction::THESIS);
    let out = Evolution::new(&rule, &config, Seed::root(1))
        .and_then(|e| e.run())
        .expect("run");
    eprintln!(
        "primes headline, seed 1: complete at generation {:?}, {} extinction events",
        out.completed_at, out.extinctions
    );
    let mut g = c.benchmark_group("primes_headline");
    g.sample_size(30);
    g.bench_function("complete_with_extinction", |b| {
        b.iter(|| {
            let out = Evolution::new(&rule, &config, Seed::root(1))
                .and_then(|e| e.run())
                .expect("run");
            black_box(out.completed_at)
        })
    });
    g.finish();
}

/// A OneMax population evolved from 100 agents until it first exceeds `p`.
fn grown(p: u64) -> Population {
    let rule = OneMax::new();
    let config = EvolveConfig::thesis();
    let mut evo = Evolution::new(&rule, &config, Seed::root(5)).expect("evolution");
    while evo.population().size() <= p {
        evo.step().expect("step");
    }
    evo.population().clone()
}

fn naive_of(p: &Population) -> NaivePopulation {
    let agents = p
        .classes()
        .into_iter()
        .flat_map(|(g, l, n)| {
            (0..n).map(move |_| Agent {
                genotype: g.clone(),
                lifetime: l,
            })
        })
        .collect();
    NaivePopulation::from_agents(p.lifetime(), agents).expect("agents")
}

fn generation(c: &mut Criterion) {
    let rule = OneMax::new();
    let mut g = c.benchmark_group("generation");
    g.sample_size(10);
    for p in [1_000u64, 10_000, 100_000, 1_000_000] {
        let counts = grown(p);
        let naive = naive_of(&counts);
        eprintln!(
            "P = {p}: {} agents in {} classes",
            counts.size(),
            counts.classes().len()
        );
        g.bench_with_input(BenchmarkId::new("counts", p), &counts, |b, pop| {
            let mut rng = Seed::root(9).rng();
            b.iter_batched(
                || pop.clone(),
                |mut pop| black_box(pop.generation(&rule, 0.2, &mut rng).expect("generation")),
                BatchSize::LargeInput,
            )
        });
        g.bench_with_input(BenchmarkId::new("naive", p), &naive, |b, pop| {
            let mut rng = Seed::root(9).rng();
            b.iter_batched(
                || pop.clone(),
                |mut pop| black_box(pop.generation(&rule, 0.2, &mut rng).expect("generation")),
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

/// The DEAP peer's workload; returns the agent generations of the run.
fn deap_workload<P: PopulationModel>(seed: u64) -> u64 {
    let rule = OneMax::new();
    let mut rng = Seed::root(seed).rng();
    let mut pop = P::seeded(&rule, 100, 4, &mut rng).expect("seeded");
    let mut work = 0;
    for _ in 0..60 {
        work += pop.size();
        pop.generation(&rule, 0.2, &mut rng).expect("generation");
        if pop.size() > 10_000 {
            pop.extinction(1_000, &mut rng);
        }
    }
    work
}

fn deap(c: &mut Criterion) {
    let work: Vec<u64> = (0..20).map(deap_workload::<Population>).collect();
    eprintln!(
        "DEAP workload: mean {} agent generations per run (20 seeds)",
        work.iter().sum::<u64>() / 20
    );
    let mut g = c.benchmark_group("onemax_deap_workload");
    g.sample_size(20);
    let mut s = 0u64;
    g.bench_function("counts", |b| {
        b.iter(|| {
            s += 1;
            black_box(deap_workload::<Population>(s % 20))
        })
    });
    g.bench_function("naive", |b| {
        b.iter(|| {
            s += 1;
            black_box(deap_workload::<NaivePopulation>(s % 20))
        })
    });
    g.finish();
}

criterion_group!(benches, headline, generation, deap);
criterion_main!(benches);
