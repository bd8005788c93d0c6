//! Save/load round trips (priorities included) and rejection of corrupted
//! or inconsistent files.

mod common;

use common::{path, step};
use proptest::prelude::*;
use replay::{
    ExactState, PrioritizedParams, PrioritizedReplay, Replay, ReplayBudget, SampledBatch, Sequence,
    SequenceLibrary, TransitionSequenceParams, TransitionSequenceReplay, UniformReplay,
};
use rl_core::persist;
use rl_core::prelude::*;

proptest! {
    #[test]
    fn prop_prioritized_round_trips(
        deltas in proptest::collection::vec(0.0f64..50.0, 1..40),
        cap in 1usize..20,
        seed in any::<u64>(),
    ) {
        let mut per = PrioritizedReplay::new(PrioritizedParams::new(cap).unwrap().alpha(0.7).unwrap()).unwrap();
        let mut rng = Seed::root(seed).rng();
        let mut batch = SampledBatch::default();
        for (k, &d) in deltas.iter().enumerate() {
            per.push(step(k % common::N_STATES, (k + 1) % common::N_STATES, d)).unwrap();
            per.sample_into(1, &mut rng, &mut batch).unwrap();
            per.update_priorities(&batch, &[d]).unwrap();
        }
        let bytes = persist::to_bytes(&per).unwrap();
        let back: PrioritizedReplay<usize> = persist::from_bytes(&bytes).unwrap();
        prop_assert_eq!(back.len(), per.len());
        for i in 0..per.len() {
            prop_assert_eq!(back.priority(i), per.priority(i));
            prop_assert_eq!(back.generation(i), per.generation(i));
            prop_assert_eq!(back.get(i), per.get(i));
        }
        prop_assert_eq!(back.total_priority(), per.total_priority());
        // Same seed, same batch: the loaded buffer behaves identically.
        let (mut a, mut b) = (SampledBatch::default(), SampledBatch::default());
        per.sample_into(1, &mut Seed::root(seed).child("s").rng(), &mut a).unwrap();
        back.sample_into(1, &mut Seed::root(seed).child("s").rng(), &mut b).unwrap();
        prop_assert_eq!(a, b);
        // New pushes enter at the same (restored) maximum priority.
        let mut per2 = per.clone();
        let mut back2 = back;
        let s1 = per2.push(step(0, 1, 0.0)).unwrap();
        let s2 = back2.push(step(0, 1, 0.0)).unwrap();
        prop_assert_eq!(per2.priority(s1), back2.priority(s2));
    }

    #[test]
    fn prop_uniform_round_trips(n in 0usize..30, cap in 1usize..10) {
        let mut buf = UniformReplay::new(cap, 4).unwrap();
        for k in 0..n {
            buf.push(step(k, k + 1, k as f64)).unwrap();
        }
        let bytes = persist::to_bytes(&buf).unwrap();
        let back: UniformReplay<usize> = persist::from_bytes(&bytes).unwrap();
        prop_assert_eq!(back, buf);
    }
}

fn trained_ts() -> TransitionSequenceReplay<usize, ExactState> {
    let p = TransitionSequenceParams::new(20, 20, 3)
        .unwrap()
        .l(4)
        .unwrap();
    let mut ts = TransitionSequenceReplay::new(p, ExactState).unwrap();
    for (i, t) in path(&[5, 6, 7, 8]).into_iter().enumerate() {
        ts.observe(t, i as f64).unwrap();
    }
    ts.observe(step(8, 9, 100.0), 100.0).unwrap();
    ts.end_episode().unwrap();
    for t in path(&[0, 1, 6, 2]) {
        ts.observe(t, 1.0).unwrap();
    }
    ts.end_episode().unwrap();
    ts.observe(step(3, 4, 0.0), 0.5).unwrap(); // an episode in progress
    ts
}

#[test]
fn transition_sequence_replay_round_trips() {
    let ts = trained_ts();
    assert_eq!(ts.library().len(), 1);
    assert_eq!(ts.virtual_library().len(), 2);
    let bytes = persist::to_bytes(&ts).unwrap();
    let back: TransitionSequenceReplay<usize, ExactState> = persist::from_bytes(&bytes).unwrap();
    assert_eq!(back.library(), ts.library());
    assert_eq!(back.virtual_library(), ts.virtual_library());
    assert_eq!(back.window_len(), ts.window_len());
    assert_eq!(back.params(), ts.params());
    // Identical replay from the loaded state.
    let learner = QLearning::new(0.3, 0.9).unwrap();
    let (mut qa, mut qb) = (
        LinearQ::zeros(2, common::N_STATES).unwrap(),
        LinearQ::zeros(2, common::N_STATES).unwrap(),
    );
    let mut rng = Seed::root(0).rng();
    let (mut a, mut b) = (ts.clone(), back);
    let ra = a
        .replay(&mut qa, &learner, ReplayBudget::Exhaust, &mut rng)
        .unwrap();
    let rb = b
        .replay(&mut qb, &learner, ReplayBudget::Exhaust, &mut rng)
        .unwrap();
    assert_eq!(ra, rb);
    assert_eq!(qa, qb);
    // Libraries on their own.
    let lib_bytes = persist::to_bytes(ts.library()).unwrap();
    let lib: SequenceLibrary<usize> = persist::from_bytes(&lib_bytes).unwrap();
    assert_eq!(&lib, ts.library());
}

#[test]
fn corrupted_or_wrong_files_are_errors() {
    let ts = trained_ts();
    let bytes = persist::to_bytes(&ts).unwrap();
    for i in (0..bytes.len()).step_by(7) {
        let mut bad = bytes.clone();
        bad[i] ^= 0x01;
        assert!(persist::from_bytes::<TransitionSequenceReplay<usize, ExactState>>(&bad).is_err());
    }
    assert!(
        persist::from_bytes::<TransitionSequenceReplay<usize, ExactState>>(
            &bytes[..bytes.len() - 3]
        )
        .is_err()
    );
    // Loading as another kind is refused.
    assert!(persist::from_bytes::<SequenceLibrary<usize>>(&bytes).is_err());
    assert!(persist::from_bytes::<PrioritizedReplay<usize>>(&bytes).is_err());
}

/// A file whose checksum is valid but whose content breaks an invariant is
/// still refused: encode an inconsistent raw form with the right kind.
#[test]
fn inconsistent_payloads_are_refused() {
    #[derive(serde::Serialize)]
    struct FakeSeq {
        transitions: Vec<replay::StoredTransition<usize>>,
        abs_td: Vec<f64>,
    }
    struct Fake(FakeSeq);
    impl serde::Serialize for Fake {
        fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            self.0.serialize(s)
        }
    }
    impl<'de> serde::Deserialize<'de> for Fake {
        fn deserialize<D: serde::Deserializer<'de>>(_: D) -> Result<Self, D::Error> {
            unreachable!("only encoded")
        }
    }
    impl rl_core::persist::Persist for Fake {
        const KIND: &'static str = "replay/Sequence";
        const SCHEMA: u16 = 1;
    }
    let broken_chain = Fake(FakeSeq {
        transitions: vec![step(0, 1, 0.0), step(5, 6, 0.0)],
        abs_td: vec![1.0, 1.0],
    });
    let bytes = persist::to_bytes(&broken_chain).unwrap();
    assert!(persist::from_bytes::<Sequence<usize>>(&bytes).is_err());
    let ok = Fake(FakeSeq {
        transitions: path(&[0, 1, 2]),
        abs_td: vec![1.0, 2.0],
    });
    let bytes = persist::to_bytes(&ok).unwrap();
    assert_eq!(
        persist::from_bytes::<Sequence<usize>>(&bytes)
            .unwrap()
            .max_abs_td(),
        2.0
    );
    let nan_td = Fake(FakeSeq {
        transitions: path(&[0, 1, 2]),
        abs_td: vec![1.0, f64::NAN],
    });
    assert!(persist::from_bytes::<Sequence<usize>>(&persist::to_bytes(&nan_td).unwrap()).is_err());
}

#[test]
fn save_and_load_files() {
    let dir = std::env::temp_dir().join(format!("replay-persist-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("per.eerl");
    let mut per = PrioritizedReplay::new(PrioritizedParams::new(8).unwrap()).unwrap();
    for k in 0..5 {
        per.push(step(k, k + 1, 1.0)).unwrap();
    }
    persist::save(&file, &per).unwrap();
    let back: PrioritizedReplay<usize> = persist::load(&file).unwrap();
    assert_eq!(back.total_priority(), per.total_priority());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn uniform_bad_input_is_a_typed_error() {
    use replay::ReplayError;
    assert!(matches!(
        UniformReplay::<usize>::new(0, 1),
        Err(ReplayError::Param(_))
    ));
    assert!(matches!(
        UniformReplay::<usize>::new(1, 0),
        Err(ReplayError::EmptyBatch)
    ));
    let mut buf = UniformReplay::new(4, 2).unwrap();
    let mut out = Vec::new();
    let mut rng = Seed::root(0).rng();
    assert!(matches!(
        buf.sample_into(1, &mut rng, &mut out),
        Err(ReplayError::BatchTooLarge { .. })
    ));
    let mut bad = step(0, 1, 0.0);
    bad.reward = f64::NAN;
    assert!(buf.push(bad).is_err());
    let mut bad = step(0, 1, 0.0);
    bad.x = ActiveFeatures::new(3);
    assert!(buf.push(bad).is_err()); // dimension mismatch
    let mut q = LinearQ::zeros(2, common::N_STATES).unwrap();
    let learner = QLearning::new(0.3, 0.9).unwrap();
    assert!(matches!(
        buf.replay(&mut q, &learner, ReplayBudget::Exhaust, &mut rng),
        Err(ReplayError::UnboundedBudget { .. })
    ));
    // An empty buffer replays nothing rather than failing.
    assert_eq!(
        buf.replay(&mut q, &learner, ReplayBudget::Updates(8), &mut rng)
            .unwrap()
            .updates,
        0
    );
    // A transition for another model's dimension is a typed error at replay time.
    let mut buf = UniformReplay::new(4, 2).unwrap();
    buf.push(step(0, 1, 0.0)).unwrap();
    let mut small = LinearQ::zeros(2, 3).unwrap();
    assert!(matches!(
        buf.replay(&mut small, &learner, ReplayBudget::Updates(1), &mut rng),
        Err(ReplayError::Rl(_))
    ));
}

#[test]
fn uniform_sampling_is_seeded_and_uniform() {
    let mut buf = UniformReplay::new(10, 10).unwrap();
    for k in 0..10 {
        buf.push(step(k, k + 1, 0.0)).unwrap();
    }
    let draw = |seed| {
        let mut out = Vec::new();
        buf.sample_into(10, &mut Seed::root(seed).rng(), &mut out)
            .unwrap();
        out
    };
    assert_eq!(draw(3), draw(3));
    // Chi-square at p = 0.001 with 9 degrees of freedom: critical value 27.88.
    let mut counts = [0usize; 10];
    let mut rng = Seed::root(11).rng();
    let mut out = Vec::new();
    for _ in 0..2000 {
        buf.sample_into(10, &mut rng, &mut out).unwrap();
        for &i in &out {
            counts[i] += 1;
        }
    }
    let e = 2000.0;
    let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
    assert!(chi2 < 27.88, "chi2 {chi2}, counts {counts:?}");
}
