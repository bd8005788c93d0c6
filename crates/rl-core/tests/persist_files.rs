//! Saving and loading through the file system.

use rl_core::PersistError;
use rl_core::persist::{self, Persist};
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

/// A serialisable task, so a whole Horde can be saved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct CellGoal(usize);

impl Task<usize> for CellGoal {
    fn reward(&self, t: &Transition<'_, usize>) -> f64 {
        GoalRewards::NAVIGATION.score(*t.next_state == self.0, t.events)
    }
    fn is_goal(&self, s: &usize) -> bool {
        *s == self.0
    }
}

fn trained_horde() -> Horde<CellGoal> {
    let mut env = Corridor::new(7).unwrap();
    let features = Tabular::new(7).unwrap();
    let mut horde = Horde::new(2, 7).unwrap();
    let p = QLambdaParams::new(0.3, 0.9, 0.9).unwrap().watkins(true);
    for g in [0, 3, 6] {
        horde.add(CellGoal(g), p).unwrap();
    }
    let mut rng = Seed::root(4).rng();
    let mut s = env.reset(&mut rng);
    for t in 0..333 {
        let a = (t * 7 / 3) % 2;
        let step = env.step(a, &mut rng).unwrap();
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&step.state).unwrap(),
        );
        horde
            .observe(&BehaviourStep {
                state: &s,
                x: &x,
                action: a,
                next_state: &step.state,
                x_next: &x2,
                events: step.events,
                status: EpisodeStatus::Running,
            })
            .unwrap();
        s = step.state;
    }
    horde
}

#[test]
fn a_horde_mid_episode_round_trips_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("horde.eerl");
    let horde = trained_horde();
    persist::save(&path, &horde).unwrap();
    let back: Horde<CellGoal> = persist::load(&path).unwrap();
    assert_eq!(back, horde);
    // Traces are saved too, so learning resumes exactly.
    assert!(back.demons().iter().any(|d| !d.learner.traces().is_empty()));
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn truncated_and_corrupted_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("q.eerl");
    let q = LinearQ::from_weights(3, 4, (0..12).map(|i| i as f64 * 0.25).collect()).unwrap();
    persist::save(&path, &q).unwrap();
    let bytes = std::fs::read(&path).unwrap();

    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(
        persist::load::<LinearQ>(&path),
        Err(PersistError::Truncated { .. })
    ));

    let mut bad = bytes.clone();
    let last = bad.len() - 10;
    bad[last] ^= 1;
    std::fs::write(&path, &bad).unwrap();
    assert!(matches!(
        persist::load::<LinearQ>(&path),
        Err(PersistError::Checksum { .. })
    ));

    std::fs::write(&path, b"hello").unwrap();
    assert!(matches!(
        persist::load::<LinearQ>(&path),
        Err(PersistError::BadMagic)
    ));

    assert!(matches!(
        persist::load::<LinearQ>(dir.path().join("missing")),
        Err(PersistError::Io { .. })
    ));
}

#[test]
fn loading_as_the_wrong_kind_is_an_error() {
    let q = LinearQ::zeros(2, 2).unwrap();
    let bytes = persist::to_bytes(&q).unwrap();
    let err = persist::from_bytes::<QLearning>(&bytes).unwrap_err();
    assert!(matches!(err, PersistError::WrongKind { .. }), "{err}");
    assert_eq!(<LinearQ as Persist>::KIND, "rl-core/LinearQ");
}

#[test]
fn a_valid_checksum_cannot_smuggle_in_an_invalid_model() {
    // Hand-build a container whose payload decodes to weights containing
    // NaN: it passes the checksum, but LinearQ's checked Deserialize refuses.
    #[derive(Serialize, Deserialize)]
    struct Raw {
        num_actions: usize,
        dim: usize,
        weights: Vec<f64>,
    }
    impl Persist for Raw {
        const KIND: &'static str = "rl-core/LinearQ";
        const SCHEMA: u16 = 1;
    }
    let raw = Raw {
        num_actions: 1,
        dim: 2,
        weights: vec![1.0, f64::NAN],
    };
    let bytes = persist::to_bytes(&raw).unwrap();
    assert!(matches!(
        persist::from_bytes::<LinearQ>(&bytes),
        Err(PersistError::Decode(_))
    ));
    let raw = Raw {
        num_actions: 2,
        dim: 2,
        weights: vec![1.0],
    };
    let bytes = persist::to_bytes(&raw).unwrap();
    assert!(matches!(
        persist::from_bytes::<LinearQ>(&bytes),
        Err(PersistError::Decode(_))
    ));
}
