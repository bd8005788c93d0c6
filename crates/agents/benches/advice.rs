//! The look-up of SOM-advised exploration (Algorithm 7, eq. 5.1): the
//! source most similar to the target's current weights, as
//! `agents::transfer::SourceLibrary::most_similar` makes it at every
//! advised step, on the sources of an 8 x 8 knowledge base (64 nodes of
//! 204 features x 9 actions, the thesis's linear map of Fig. 5.4a) and of a
//! 16 x 16 one (F5.9's cap).
//!
//! Side by side in one run: `library_most_similar` (unit vectors of the
//! sources prepared once, one dot product per source, ties to the first),
//! the same with the author's random tie-break, `reference_scan` (rl-core's
//! `cosine_similarity` per source, what `SourceLibrary::similarities`
//! computes: the definition the fast path is tested against), and
//! som-transfer's `KnowledgeBase::most_similar_node` on the same nodes
//! (cached node norms). `cargo bench -p agents --bench advice`.

use std::hint::black_box;

use agents::transfer::SourceLibrary;
use criterion::{Criterion, criterion_group, criterion_main};
use rand::RngExt;
use rl_core::seed::Seed;
use som_transfer::{KnowledgeBase, SmallMap, SomParams, TieBreak};

fn lookup(c: &mut Criterion) {
    const FEATURES: usize = 204;
    const ACTIONS: usize = 9;
    let dim = FEATURES * ACTIONS;
    for side in [8, 16] {
        let mut rng = Seed::root(11).child("advice").index(side as u64).rng();
        let kb = KnowledgeBase::new(dim, side, SomParams::author(), SmallMap::Keep, &mut rng)
            .expect("valid map");
        let library = SourceLibrary::from_knowledge_base(&kb, ACTIONS).expect("valid library");
        let target: Vec<f64> = (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect();
        // The three agree on the winner (ties aside: random weights have none).
        let (fast, _) = library
            .most_similar(&target, TieBreak::First, &mut rng)
            .expect("sources");
        let (node, _) = kb.most_similar_node(&target).expect("nodes");
        assert_eq!(fast, node, "the library and the map disagree on the winner");

        let mut g = c.benchmark_group(format!("advice_lookup_{side}x{side}"));
        g.bench_function("library_most_similar", |b| {
            b.iter(|| {
                library
                    .most_similar(black_box(&target), TieBreak::First, &mut rng)
                    .unwrap()
            })
        });
        g.bench_function("library_most_similar_random_ties", |b| {
            b.iter(|| {
                library
                    .most_similar(black_box(&target), TieBreak::Random, &mut rng)
                    .unwrap()
            })
        });
        g.bench_function("reference_scan", |b| {
            b.iter(|| {
                let sims = library.similarities(black_box(&target)).unwrap();
                sims.iter()
                    .enumerate()
                    .fold(
                        (0, f64::NEG_INFINITY),
                        |b, (i, &s)| {
                            if s > b.1 { (i, s) } else { b }
                        },
                    )
            })
        });
        g.bench_function("kb_most_similar_node", |b| {
            b.iter(|| kb.most_similar_node(black_box(&target)).unwrap())
        });
        g.finish();
    }
}

criterion_group!(benches, lookup);
criterion_main!(benches);
