//! `BatchHorde` against `Horde`: bit-identical TD errors and weights on
//! random streams, typed errors on bad input, checked save/load.
//! Property test names start with `prop_` so `cargo xtask proptest` runs
//! them with more cases.

use proptest::prelude::*;
use rl_core::persist::{self, Persist};
use rl_core::prelude::*;
use rl_core::traces::SparseTraces;
use rl_core::{DimensionError, PersistError};
use serde::{Deserialize, Serialize};

/// A goal cell with its rewards; `poison` makes the reward NaN on entering
/// that cell (to exercise the failed-update path).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Cell {
    goal: usize,
    rewards: (f64, f64, f64),
    poison: Option<usize>,
}

impl Task<usize> for Cell {
    fn reward(&self, t: &Transition<'_, usize>) -> f64 {
        if self.poison == Some(*t.next_state) {
            return f64::NAN;
        }
        let (goal, bump, step) = self.rewards;
        GoalRewards { goal, bump, step }.score(*t.next_state == self.goal, t.events)
    }
    fn is_goal(&self, s: &usize) -> bool {
        *s == self.goal
    }
}

/// A `w x h` grid; actions 1-4 move up, down, left, right, every other
/// action stays. Features (`kind`): 0 tabular (one per cell); 1 x one-hot,
/// y one-hot and the parity of x + y; 2 those and an always-on bias; 3 those
/// and x y mod 3 one-hot (five active); 4 tabular except that cell 0 has no
/// active feature at all.
#[derive(Debug, Clone, Copy)]
struct Grid {
    w: usize,
    h: usize,
    kind: u8,
}

impl Grid {
    fn dim(&self) -> usize {
        match self.kind {
            0 | 4 => self.w * self.h,
            _ => self.w + self.h + 6,
        }
    }

    fn features(&self, s: usize) -> ActiveFeatures {
        let (x, y) = (s % self.w, s / self.w);
        let (w, h) = (self.w, self.h);
        let idx = match self.kind {
            0 => vec![s],
            1 => vec![x, w + y, w + h + (x + y) % 2],
            2 => vec![x, w + y, w + h + (x + y) % 2, w + h + 2],
            3 => vec![
                x,
                w + y,
                w + h + (x + y) % 2,
                w + h + 2,
                w + h + 3 + x * y % 3,
            ],
            _ if s == 0 => vec![],
            _ => vec![s],
        };
        ActiveFeatures::from_indices(self.dim(), idx).unwrap()
    }

    /// The next state and whether the move was blocked.
    fn step(&self, s: usize, a: usize) -> (usize, Events) {
        let (x, y) = ((s % self.w) as i64, (s / self.w) as i64);
        let (nx, ny) = match a {
            1 => (x, y - 1),
            2 => (x, y + 1),
            3 => (x - 1, y),
            4 => (x + 1, y),
            _ => (x, y),
        };
        if nx < 0 || ny < 0 || nx >= self.w as i64 || ny >= self.h as i64 {
            (s, Events::BUMP)
        } else {
            (ny as usize * self.w + nx as usize, Events::NONE)
        }
    }
}

#[derive(Debug, Clone)]
struct TaskSpec {
    goal: usize,
    rewards: (f64, f64, f64),
    poison: Option<usize>,
    /// 0: zeros; 1: small random values; 2: small values with huge weights
    /// on the features x = 0 and y = 0 (overflowing sums there); 3: negative
    /// zeros (so that the sign of every zero sum must match too).
    prior: u8,
    prior_values: Vec<f64>,
}

fn task_spec() -> impl Strategy<Value = TaskSpec> {
    (
        0usize..100,
        prop_oneof![
            4 => Just((100.0, -100.0, -10.0)),
            1 => Just((1.0, 0.0, -0.0)),
            1 => Just((-0.0, -0.0, -0.0)),
            1 => (-5.0..5.0f64, -5.0..5.0f64, -5.0..5.0f64),
        ],
        prop_oneof![6 => Just(None), 1 => (0usize..100).prop_map(Some)],
        prop_oneof![3 => Just(0u8), 2 => Just(1u8), 1 => Just(2u8), 1 => Just(3u8)],
        proptest::collection::vec(-50.0..50.0f64, 400),
    )
        .prop_map(|(goal, rewards, poison, prior, prior_values)| TaskSpec {
            goal,
            rewards,
            poison,
            prior,
            prior_values,
        })
}

fn make_task(spec: &TaskSpec, grid: &Grid, num_actions: usize) -> (Cell, LinearQ) {
    let cells = grid.w * grid.h;
    let task = Cell {
        goal: spec.goal % cells,
        rewards: spec.rewards,
        poison: spec.poison.map(|p| p % cells),
    };
    let n = num_actions * grid.dim();
    let mut w: Vec<f64> = match spec.prior {
        0 => vec![0.0; n],
        3 => vec![-0.0; n],
        _ => spec.prior_values.iter().cycle().take(n).copied().collect(),
    };
    if spec.prior == 2 {
        // Cell 0 under tabular features.
        let huge = if matches!(grid.kind, 0 | 4) {
            vec![0]
        } else {
            vec![0, grid.w]
        };
        for f in huge {
            for a in 0..num_actions {
                w[f * num_actions + a] = 1e308;
            }
        }
    }
    (
        task,
        LinearQ::from_weights(num_actions, grid.dim(), w).unwrap(),
    )
}

fn params() -> impl Strategy<Value = QLambdaParams> {
    let unit = || prop_oneof![Just(0.0), Just(0.5), Just(0.9), Just(1.0), 0.0..=1.0f64];
    (
        prop_oneof![Just(0.1), Just(0.3), Just(1.0), 0.01..=1.0f64],
        unit(),
        unit(),
        any::<bool>(),
        prop_oneof![Just(0.0), Just(1e-4), Just(1e-2), Just(0.3), 0.0..0.9f64],
        any::<bool>(),
    )
        .prop_map(|(alpha, gamma, lambda, watkins, threshold, by_count)| {
            QLambdaParams::new(alpha, gamma, lambda)
                .unwrap()
                .watkins(watkins)
                .trace_threshold(threshold)
                .unwrap()
                .step_scaling(if by_count {
                    StepScaling::ByActiveCount
                } else {
                    StepScaling::PerFeature
                })
        })
}

/// One operation of a stream: `(kind, action, roll)`.
/// kind 0-15: a behaviour step (roll 0: Terminated, 1: Truncated,
/// 2: TerminatedAtLimit);
/// 16: `reset_episode`; 17: add a task; 18: save and load the BatchHorde.
fn ops() -> impl Strategy<Value = Vec<(u8, usize, u8)>> {
    proptest::collection::vec((0u8..19, 0usize..32, 0u8..24), 1..160)
}

fn bits(q: &LinearQ) -> Vec<u64> {
    q.weights().iter().map(|w| w.to_bits()).collect()
}

fn assert_same(batch: &BatchHorde<Cell>, horde: &Horde<Cell>) -> Result<(), TestCaseError> {
    prop_assert_eq!(batch.len(), horde.len());
    for (k, d) in horde.demons().iter().enumerate() {
        prop_assert_eq!(
            batch.last_td_error(k).unwrap().to_bits(),
            d.last_td_error.to_bits(),
            "td error of task {}",
            k
        );
        prop_assert_eq!(
            batch.mean_abs_td_error(k).unwrap().to_bits(),
            d.mean_abs_td_error().to_bits()
        );
        prop_assert_eq!(batch.updates(k).unwrap(), d.updates);
        prop_assert_eq!(
            bits(&batch.to_linear_q(k).unwrap()),
            bits(&d.q),
            "weights of task {}",
            k
        );
    }
    Ok(())
}

proptest! {
    #[test]
    fn prop_batch_horde_is_bit_identical_to_horde(
        shape in (2usize..5, 1usize..5, 0u8..5),
        num_actions in prop_oneof![Just(2usize), Just(5), Just(18)],
        params in params(),
        specs in proptest::collection::vec(task_spec(), 0..20),
        extra in proptest::collection::vec(task_spec(), 3),
        start in 0usize..100,
        ops in ops(),
    ) {
        let grid = Grid { w: shape.0, h: shape.1, kind: shape.2 };
        let cells = grid.w * grid.h;
        let mut batch = BatchHorde::new(num_actions, grid.dim(), params).unwrap();
        let mut horde = Horde::new(num_actions, grid.dim()).unwrap();
        for spec in &specs {
            let (task, prior) = make_task(spec, &grid, num_actions);
            batch.add_with_values(task.clone(), prior.clone()).unwrap();
            horde.add_with_values(task, prior, params).unwrap();
        }
        let mut extra = extra.into_iter();
        let mut s = start % cells;
        for (kind, action, roll) in ops {
            match kind {
                16 => {
                    batch.reset_episode();
                    horde.reset_episode();
                }
                17 => {
                    if let Some(spec) = extra.next() {
                        let (task, prior) = make_task(&spec, &grid, num_actions);
                        let a = batch.add_with_values(task.clone(), prior.clone()).unwrap();
                        let b = horde.add_with_values(task, prior, params).unwrap();
                        prop_assert_eq!(a, b);
                    }
                }
                18 => {
                    let bytes = persist::to_bytes(&batch).unwrap();
                    let loaded = persist::from_bytes::<BatchHorde<Cell>>(&bytes);
                    // Overflowing priors can drive weights to infinity, and
                    // a model with a non-finite weight is refused on loading
                    // (as a LinearQ is); otherwise the copy is exact.
                    let finite = (0..batch.len())
                        .all(|k| batch.to_linear_q(k).unwrap().weights().iter().all(|w| w.is_finite()));
                    if finite {
                        let back = loaded.unwrap();
                        prop_assert!(back == batch);
                        batch = back;
                    } else {
                        prop_assert!(loaded.is_err());
                    }
                }
                _ => {
                    let a = action % num_actions;
                    let (s2, events) = grid.step(s, a);
                    let status = match roll {
                        0 => EpisodeStatus::Terminated,
                        1 => EpisodeStatus::Truncated,
                        2 => EpisodeStatus::TerminatedAtLimit,
                        _ => EpisodeStatus::Running,
                    };
                    let (x, x2) = (grid.features(s), grid.features(s2));
                    let step = BehaviourStep {
                        state: &s, x: &x, action: a, next_state: &s2, x_next: &x2, events, status,
                    };
                    let rb = batch.observe(&step);
                    let rh = horde.observe(&step);
                    prop_assert_eq!(
                        rb.as_ref().map_err(|e| e.to_string()),
                        rh.as_ref().map_err(|e| e.to_string())
                    );
                    s = if status.is_done() { (s2 * 7 + action + 1) % cells } else { s2 };
                }
            }
            assert_same(&batch, &horde)?;
        }
    }
}

fn corridor_step<'a>(
    s: &'a usize,
    x: &'a ActiveFeatures,
    a: usize,
    s2: &'a usize,
    x2: &'a ActiveFeatures,
) -> BehaviourStep<'a, usize> {
    BehaviourStep {
        state: s,
        x,
        action: a,
        next_state: s2,
        x_next: x2,
        events: Events::NONE,
        status: EpisodeStatus::Running,
    }
}

fn cell(goal: usize) -> Cell {
    Cell {
        goal,
        rewards: (100.0, -100.0, -10.0),
        poison: None,
    }
}

/// A BatchHorde of three tasks on a 7-cell corridor, trained mid-episode.
fn trained() -> BatchHorde<Cell> {
    let features = Tabular::new(7).unwrap();
    let p = QLambdaParams::new(0.3, 0.9, 0.9).unwrap().watkins(true);
    let mut horde = BatchHorde::new(2, 7, p).unwrap();
    for g in [0, 3, 6] {
        horde.add(cell(g)).unwrap();
    }
    let mut s = 3usize;
    for t in 0..333usize {
        let a = (t * 7 / 3) % 2;
        let s2 = if a == 1 {
            (s + 1).min(6)
        } else {
            s.saturating_sub(1)
        };
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&s2).unwrap(),
        );
        horde.observe(&corridor_step(&s, &x, a, &s2, &x2)).unwrap();
        s = s2;
    }
    horde
}

#[test]
fn bad_input_is_a_typed_error_and_changes_nothing() {
    let mut horde = trained();
    let before = horde.clone();
    let bytes = persist::to_bytes(&horde).unwrap();
    let x = ActiveFeatures::from_indices(7, [2]).unwrap();
    let wrong = ActiveFeatures::from_indices(8, [2]).unwrap();
    let r = horde.observe(&corridor_step(&2, &wrong, 0, &1, &x));
    assert!(matches!(
        r,
        Err(RlError::Dimension(DimensionError {
            expected: 7,
            actual: 8,
            ..
        }))
    ));
    let r = horde.observe(&corridor_step(&2, &x, 0, &1, &wrong));
    assert!(matches!(r, Err(RlError::Dimension(_))));
    let r = horde.observe(&corridor_step(&2, &x, 2, &1, &x));
    assert!(matches!(
        r,
        Err(RlError::InvalidAction {
            action: 2,
            num_actions: 2
        })
    ));
    let r = horde.add_with_values(cell(1), LinearQ::zeros(3, 7).unwrap());
    assert!(matches!(r, Err(RlError::Dimension(_))));
    assert_eq!(horde, before);
    assert_eq!(persist::to_bytes(&horde).unwrap(), bytes);

    // Queries check their arguments too.
    let mut out = [0.0; 2];
    assert!(matches!(
        horde.q_values(3, &x, &mut out),
        Err(RlError::InvalidTask { index: 3, len: 3 })
    ));
    assert!(matches!(
        horde.q_values(0, &wrong, &mut out),
        Err(RlError::Dimension(_))
    ));
    assert!(matches!(
        horde.q_values(0, &x, &mut [0.0; 3]),
        Err(RlError::Dimension(_))
    ));
    assert!(matches!(
        horde.to_linear_q(3),
        Err(RlError::InvalidTask { .. })
    ));
    assert!(matches!(
        horde.last_td_error(3),
        Err(RlError::InvalidTask { .. })
    ));
    assert!(matches!(
        horde.mean_abs_td_error(3),
        Err(RlError::InvalidTask { .. })
    ));
    assert!(matches!(horde.updates(3), Err(RlError::InvalidTask { .. })));
    assert!(matches!(horde.task(3), Err(RlError::InvalidTask { .. })));
    let p = QLambdaParams::new(0.3, 0.9, 0.9).unwrap();
    assert!(matches!(
        BatchHorde::<Cell>::new(0, 7, p),
        Err(RlError::Param(_))
    ));
    assert!(matches!(
        BatchHorde::<Cell>::new(2, 0, p),
        Err(RlError::Param(_))
    ));
}

#[test]
fn a_non_finite_reward_leaves_only_that_task_unchanged() {
    let features = Tabular::new(4).unwrap();
    let p = QLambdaParams::new(0.5, 0.9, 0.9).unwrap();
    let mut batch = BatchHorde::new(2, 4, p).unwrap();
    let mut horde = Horde::new(2, 4).unwrap();
    let tasks = [
        cell(3),
        Cell {
            poison: Some(2),
            ..cell(3)
        },
        cell(0),
    ];
    for t in &tasks {
        batch.add(t.clone()).unwrap();
        horde.add(t.clone(), p).unwrap();
    }
    let mut saw_error = false;
    for (s, s2) in [(0usize, 1usize), (1, 2), (2, 1), (1, 2), (2, 3), (3, 2)] {
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&s2).unwrap(),
        );
        let a = usize::from(s2 > s);
        let before = batch.to_linear_q(1).unwrap();
        let step = corridor_step(&s, &x, a, &s2, &x2);
        let rb = batch.observe(&step);
        let rh = horde.observe(&step);
        if s2 == 2 {
            saw_error = true;
            assert!(
                matches!(rb, Err(RlError::NonFinite { what: "reward", .. })),
                "{rb:?}"
            );
            assert!(rh.is_err());
            assert_eq!(batch.to_linear_q(1).unwrap(), before);
        } else {
            rb.unwrap();
            rh.unwrap();
        }
        for k in 0..3 {
            assert_eq!(batch.to_linear_q(k).unwrap(), horde.demon(k).unwrap().q);
            assert_eq!(batch.updates(k).unwrap(), horde.demon(k).unwrap().updates);
        }
    }
    assert!(saw_error);
    assert_eq!(batch.updates(0).unwrap(), 6);
    assert_eq!(batch.updates(1).unwrap(), 3);
}

#[test]
fn a_mid_episode_batch_horde_round_trips_through_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("batch.eerl");
    let mut horde = trained();
    persist::save(&path, &horde).unwrap();
    let mut back: BatchHorde<Cell> = persist::load(&path).unwrap();
    assert_eq!(back, horde);
    // Both carry on identically: the traces were saved too.
    let features = Tabular::new(7).unwrap();
    for (s, s2) in [(3usize, 4usize), (4, 5), (5, 6), (6, 5)] {
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&s2).unwrap(),
        );
        let step = corridor_step(&s, &x, usize::from(s2 > s), &s2, &x2);
        horde.observe(&step).unwrap();
        back.observe(&step).unwrap();
    }
    for k in 0..3 {
        assert_eq!(
            bits(&back.to_linear_q(k).unwrap()),
            bits(&horde.to_linear_q(k).unwrap())
        );
    }
    assert_eq!(back, horde);
    assert_eq!(<BatchHorde<Cell> as Persist>::KIND, "rl-core/BatchHorde");

    // Wrong kind, truncation and corruption are errors.
    let bytes = persist::to_bytes(&horde).unwrap();
    assert!(matches!(
        persist::from_bytes::<Horde<Cell>>(&bytes),
        Err(PersistError::WrongKind { .. })
    ));
    assert!(persist::from_bytes::<BatchHorde<Cell>>(&bytes[..bytes.len() - 3]).is_err());
    let mut bad = bytes.clone();
    bad[40] ^= 0x04;
    assert!(persist::from_bytes::<BatchHorde<Cell>>(&bad).is_err());
}

/// The serialised form of a BatchHorde, field for field, to hand-build
/// invalid payloads.
#[derive(Clone, Serialize, Deserialize)]
struct Raw {
    num_actions: usize,
    dim: usize,
    params: QLambdaParams,
    tasks: Vec<Cell>,
    weights: Vec<f64>,
    last_td_error: Vec<f64>,
    abs_td_error_sum: Vec<f64>,
    updates: Vec<u64>,
    cut: Vec<u64>,
    private: Vec<Option<SparseTraces>>,
    step: u64,
    traces: Vec<(u32, f64, u64)>,
}

impl Persist for Raw {
    const KIND: &'static str = "rl-core/BatchHorde";
    const SCHEMA: u16 = 1;
}

#[test]
fn a_valid_checksum_cannot_smuggle_in_an_invalid_batch_horde() {
    let raw: Raw = persist::from_bytes(&persist::to_bytes(&trained()).unwrap()).unwrap();
    assert!(!raw.traces.is_empty());
    let load = |r: &Raw| persist::from_bytes::<BatchHorde<Cell>>(&persist::to_bytes(r).unwrap());
    assert!(load(&raw).is_ok());
    type Breakage = fn(&mut Raw);
    let breakages: [(&str, Breakage); 9] = [
        ("NaN weight", |r| r.weights[3] = f64::NAN),
        ("short weights", |r| {
            r.weights.pop();
        }),
        ("missing cut", |r| {
            r.cut.pop();
        }),
        ("cut in the future", |r| r.cut[0] = r.step + 1),
        ("trace out of range", |r| r.traces[0].0 = 14),
        ("trace listed twice", |r| {
            let e = r.traces[0];
            r.traces.push(e);
        }),
        ("trace above 1", |r| r.traces[0].1 = 2.0),
        ("trace set in the future", |r| r.traces[0].2 = r.step),
        ("NaN TD error", |r| r.last_td_error[1] = f64::NAN),
    ];
    for (what, breakage) in breakages {
        let mut bad = raw.clone();
        breakage(&mut bad);
        assert!(
            matches!(load(&bad), Err(PersistError::Decode(_))),
            "{what} was accepted"
        );
    }
}

#[test]
fn many_tasks_added_between_steps_match_a_horde() {
    // Crosses several capacity doublings, with steps in between.
    let features = Tabular::new(9).unwrap();
    let p = QLambdaParams::new(0.3, 0.9, 0.9).unwrap().watkins(true);
    let mut batch = BatchHorde::new(3, 9, p).unwrap();
    let mut horde = Horde::new(3, 9).unwrap();
    let mut s = 4usize;
    for t in 0..400usize {
        if t % 9 == 0 {
            batch.add(cell(t % 9 + t / 9 % 9)).unwrap();
            horde.add(cell(t % 9 + t / 9 % 9), p).unwrap();
        }
        let a = (t * 5 / 3 + t / 11) % 3;
        let s2 = match a {
            0 => s.saturating_sub(1),
            1 => (s + 1).min(8),
            _ => s,
        };
        let (x, x2) = (
            features.features(&s).unwrap(),
            features.features(&s2).unwrap(),
        );
        let step = corridor_step(&s, &x, a, &s2, &x2);
        batch.observe(&step).unwrap();
        horde.observe(&step).unwrap();
        s = s2;
    }
    assert_eq!(batch.len(), 45);
    for k in 0..batch.len() {
        assert_eq!(
            bits(&batch.to_linear_q(k).unwrap()),
            bits(&horde.demon(k).unwrap().q)
        );
    }
}
