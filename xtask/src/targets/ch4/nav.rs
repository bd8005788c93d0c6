//! One run of a ch. 4 experiment (navigation: Fig. 4.4, Table 4.1; mountain
//! car: Fig. 4.7, Table 4.2): the primary task B learned epsilon-greedily by
//! Q-learning, the secondary task T learned off policy from the same
//! behaviour by Q-learning plus one of the replay strategies. All learners of a run share one behaviour stream,
//! so the strategies are compared on identical experience; uniform and
//! prioritized replay get, at each episode end, exactly as many updates as
//! the default transition-sequence learner made (equal replay budgets, as
//! the thesis requires).

use evobot_sim::mountain_car::MountainCarVariant;
use evobot_sim::nav_grid::{NavFeatures, NavGrid};
use replay::{
    ExactState, NoReplay, PrioritizedParams, PrioritizedReplay, Replay, ReplayBudget, ReplayOrder,
    StoredTransition, TransitionSequenceParams, TransitionSequenceReplay, UniformReplay,
};
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

/// A transition-sequence setting (m_b, m_t, n_v) of Table 4.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Memory {
    /// Length of Theta_b.
    pub m_b: usize,
    /// Length of Theta_t.
    pub m_t: usize,
    /// Size of L_v.
    pub n_v: usize,
}

/// The thesis's default memory parameters.
pub const DEFAULT_MEMORY: Memory = Memory {
    m_b: 1000,
    m_t: 1000,
    n_v: 50,
};

/// What a run does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavConfig {
    /// Episodes.
    pub episodes: u32,
    /// Behaviour exploration on the primary task.
    pub epsilon: f64,
    /// Step limit of an episode (the thesis gives none).
    pub max_steps: u32,
    /// Eq. 3.6 trials per evaluation.
    pub eval_trials: u32,
    /// Eq. 3.6 greedy steps per trial.
    pub eval_steps: u32,
    /// Evaluate after every this many episodes (1: every episode, as the
    /// thesis does; G_e is then the mean over the evaluated episodes).
    pub eval_every: u32,
    /// Extra transition-sequence settings beyond the default (Table 4.1).
    pub extra_memories: Vec<Memory>,
    /// Capacity of the uniform and prioritized buffers.
    pub buffer_capacity: usize,
    /// Add a learner that replays the default libraries last transition
    /// first (not the thesis's order).
    pub backward_variant: bool,
}

/// The learners of a run, in output order.
pub fn learner_names(cfg: &NavConfig) -> Vec<String> {
    let mut names = vec![
        "transition sequences".to_string(),
        "uniform".to_string(),
        "prioritized".to_string(),
        "none".to_string(),
    ];
    for m in &cfg.extra_memories {
        names.push(format!("TS mb={} mt={} nv={}", m.m_b, m.m_t, m.n_v));
    }
    if cfg.backward_variant {
        names.push("TS, sequences replayed last transition first".to_string());
    }
    names
}

/// What a run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NavOutput {
    /// `returns[learner][k]`: the secondary task's g_k (eq. 3.6) after the
    /// k-th evaluated episode.
    pub returns: Vec<Vec<f64>>,
    /// Replay updates each learner made, in total.
    pub updates: Vec<u64>,
    /// Behaviour steps in all.
    pub steps: u64,
    /// Behaviour steps that reached the secondary goal T.
    pub secondary_hits: u64,
    /// Behaviour episodes that reached T at least once: the thesis's
    /// difficulty ratio counts "executed behavior policies", i.e. episodes.
    /// Absent (0) in cells computed before it was recorded.
    #[serde(default)]
    pub secondary_episodes: u64,
}

/// A replay strategy of the ch. 4 experiments, behind one pair of calls.
pub(super) enum Strategy {
    /// Transition sequences (Alg. 3-5).
    Sequences(TransitionSequenceReplay<usize, ExactState>),
    /// Uniform replay.
    Uniform(UniformReplay<usize>),
    /// Proportional prioritized replay.
    Prioritized(PrioritizedReplay<usize>),
    /// No replay.
    None(NoReplay),
}

impl Strategy {
    /// Uniform replay over `capacity` transitions, batches of 32.
    pub(super) fn uniform(capacity: usize) -> Result<Self, String> {
        Ok(Strategy::Uniform(
            UniformReplay::new(capacity, 32).map_err(err)?,
        ))
    }

    /// Prioritized replay over `capacity` transitions with the thesis's
    /// exponent 1.
    pub(super) fn prioritized(capacity: usize) -> Result<Self, String> {
        Ok(Strategy::Prioritized(
            PrioritizedReplay::new(
                PrioritizedParams::new(capacity)
                    .map_err(err)?
                    .alpha(1.0)
                    .map_err(err)?,
            )
            .map_err(err)?,
        ))
    }

    /// Record one transition with the TD error of its online update.
    pub(super) fn observe(&mut self, t: StoredTransition<usize>, td: f64) -> Result<(), String> {
        match self {
            Strategy::Sequences(r) => r.observe(t, td),
            Strategy::Uniform(r) => r.observe(t, td),
            Strategy::Prioritized(r) => r.observe(t, td),
            Strategy::None(r) => Replay::<usize>::observe(r, t, td),
        }
        .map_err(err)
    }

    /// End the episode and replay into `q` under `budget`; the updates made.
    pub(super) fn end_episode(
        &mut self,
        q: &mut LinearQ,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<usize, String> {
        let report = match self {
            Strategy::Sequences(r) => r
                .end_episode()
                .and_then(|()| r.replay(q, learner, budget, rng)),
            Strategy::Uniform(r) => r
                .end_episode()
                .and_then(|()| r.replay(q, learner, budget, rng)),
            Strategy::Prioritized(r) => r
                .end_episode()
                .and_then(|()| r.replay(q, learner, budget, rng)),
            Strategy::None(r) => Replay::<usize>::end_episode(r)
                .and_then(|()| Replay::<usize>::replay(r, q, learner, budget, rng)),
        }
        .map_err(err)?;
        Ok(report.updates)
    }
}

struct Learner {
    q: LinearQ,
    strategy: Strategy,
    updates: u64,
}

pub(super) fn err(e: impl std::fmt::Display) -> String {
    e.to_string()
}

impl Learner {
    fn observe(&mut self, t: StoredTransition<usize>, td: f64) -> Result<(), String> {
        self.strategy.observe(t, td)
    }

    fn end_episode(
        &mut self,
        learner: &QLearning,
        budget: ReplayBudget,
        rng: &mut RlRng,
    ) -> Result<usize, String> {
        let made = self
            .strategy
            .end_episode(&mut self.q, learner, budget, rng)?;
        self.updates += made as u64;
        Ok(made)
    }
}

pub(super) fn sequences(m: Memory) -> Result<Strategy, String> {
    sequences_in(m, ReplayOrder::Forward)
}

fn sequences_in(m: Memory, order: ReplayOrder) -> Result<Strategy, String> {
    let p = TransitionSequenceParams::new(m.m_b, m.m_t, m.n_v)
        .map_err(err)?
        .order(order);
    Ok(Strategy::Sequences(
        TransitionSequenceReplay::new(p, ExactState).map_err(err)?,
    ))
}

/// One eps-greedy behaviour step of the ch. 4 experiments: the features of
/// `s`, the action chosen on `q`, the world's step, and the features of the
/// next state.
pub(super) struct Acted<S> {
    /// Features of the state acted in.
    pub x: ActiveFeatures,
    /// The action.
    pub a: usize,
    /// What the world did.
    pub step: Step<S>,
    /// Features of the next state.
    pub x2: ActiveFeatures,
}

/// Act eps-greedily on `q` from `s` (`qv` is a reusable buffer of Q-values).
#[allow(clippy::too_many_arguments)]
pub(super) fn act<E: Environment, F: FeatureMap<E::State>>(
    world: &mut E,
    features: &F,
    q: &LinearQ,
    behaviour: &EpsilonGreedy,
    qv: &mut [f64],
    s: &E::State,
    policy_rng: &mut RlRng,
    env_rng: &mut RlRng,
) -> Result<Acted<E::State>, String> {
    let x = features.features(s).map_err(err)?;
    q.q_values_into(&x, qv).map_err(err)?;
    let a = behaviour.select(qv, policy_rng).map_err(err)?;
    let step = world.step(a, env_rng).map_err(err)?;
    let x2 = features.features(&step.state).map_err(err)?;
    Ok(Acted { x, a, step, x2 })
}

/// The status a task sees: terminal at its own goal, else the world's.
pub(super) fn goal_status(reached: bool, world: EpisodeStatus) -> EpisodeStatus {
    if reached {
        EpisodeStatus::Terminated
    } else {
        world
    }
}

/// Which ch. 4 world a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum World {
    /// The navigation grid of Fig. 4.3.
    Navigation,
    /// The mountain car variant of Fig. 4.6.
    MountainCar,
}

/// Runs one run from `seed` in `world`.
pub fn run(world: World, cfg: &NavConfig, seed: Seed) -> Result<NavOutput, String> {
    match world {
        World::Navigation => {
            let env = NavGrid::thesis();
            let layout = env.layout().clone();
            let features = NavFeatures::new(&layout);
            let index = |c: &evobot_sim::nav_grid::Cell| layout.index(*c);
            run_in(
                cfg,
                seed,
                env,
                &features,
                &layout.primary_task(),
                &layout.secondary_task(),
                index,
            )
        }
        World::MountainCar => {
            let env = MountainCarVariant::thesis();
            let features = env.features();
            let (b, t) = (env.point_b_task(), env.point_t_task());
            // The one active tabular feature names the cell.
            let index = move |s: &evobot_sim::mountain_car::CarState| {
                features
                    .features(s)
                    .map_or(usize::MAX, |x| x.indices()[0] as usize)
            };
            run_in(cfg, seed, env, &features, &b, &t, index)
        }
    }
}

/// The experiment in any world: `index` names a state for the replay
/// strategies' intersections (the tabular cell).
fn run_in<E, F, P, T>(
    cfg: &NavConfig,
    seed: Seed,
    env: E,
    features: &F,
    primary: &P,
    secondary: &T,
    index: impl Fn(&E::State) -> usize,
) -> Result<NavOutput, String>
where
    E: Environment + Clone,
    F: FeatureMap<E::State>,
    P: Task<E::State>,
    T: Task<E::State>,
{
    let eval_env = env.clone();
    let actions = env.num_actions();
    let mut world = TimeLimit::new(env, cfg.max_steps as usize).map_err(err)?;
    let dim = features.dim();
    let learner = QLearning::new(0.3, 0.9).map_err(err)?;
    let behaviour = EpsilonGreedy::new(cfg.epsilon).map_err(err)?;
    let (mut env_rng, mut policy_rng, mut replay_rng) = (
        seed.child("env").rng(),
        seed.child("policy").rng(),
        seed.child("replay").rng(),
    );
    let mut q_primary = LinearQ::zeros(actions, dim).map_err(err)?;
    let zeros = LinearQ::zeros(actions, dim).map_err(err)?;
    let mut learners = vec![
        Learner {
            q: zeros.clone(),
            strategy: sequences(DEFAULT_MEMORY)?,
            updates: 0,
        },
        Learner {
            q: zeros.clone(),
            strategy: Strategy::uniform(cfg.buffer_capacity)?,
            updates: 0,
        },
        Learner {
            q: zeros.clone(),
            strategy: Strategy::prioritized(cfg.buffer_capacity)?,
            updates: 0,
        },
        Learner {
            q: zeros.clone(),
            strategy: Strategy::None(NoReplay),
            updates: 0,
        },
    ];
    for &m in &cfg.extra_memories {
        learners.push(Learner {
            q: zeros.clone(),
            strategy: sequences(m)?,
            updates: 0,
        });
    }
    // Not the thesis's order: Alg. 5 replays each sequence first to last;
    // last-to-first moves the goal reward back the whole sequence in one
    // pass. Shown to separate the effect of the order from that of the data.
    learners.push(Learner {
        q: zeros.clone(),
        strategy: sequences_in(DEFAULT_MEMORY, ReplayOrder::Backward)?,
        updates: 0,
    });
    let eval = EvalParams::new(cfg.eval_trials as usize, cfg.eval_steps as usize).map_err(err)?;
    let mut out = NavOutput {
        returns: vec![Vec::with_capacity(cfg.episodes as usize); learners.len()],
        updates: Vec::new(),
        steps: 0,
        secondary_hits: 0,
        secondary_episodes: 0,
    };
    let mut qv = vec![0.0; actions];
    for episode in 0..cfg.episodes {
        let mut s = rl_core::eval::non_goal_start(&mut world, primary, 10_000, &mut env_rng)
            .map_err(err)?;
        let mut hit_this_episode = false;
        loop {
            let Acted { x, a, step, x2 } = act(
                &mut world,
                features,
                &q_primary,
                &behaviour,
                &mut qv,
                &s,
                &mut policy_rng,
                &mut env_rng,
            )?;
            let tr = Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            };
            let reached_b = primary.is_goal(&step.state);
            let p_status = goal_status(reached_b, step.status);
            learner
                .update_weighted(
                    &mut q_primary,
                    &Experience {
                        x: &x,
                        action: a,
                        reward: primary.reward(&tr),
                        x_next: &x2,
                        status: p_status,
                    },
                    1.0,
                )
                .map_err(err)?;
            // The secondary task: terminal at T; when the behaviour episode
            // ends elsewhere, T's values bootstrap from s' (truncated).
            let r2 = secondary.reward(&tr);
            let reached_t = secondary.is_goal(&step.state);
            out.secondary_hits += u64::from(reached_t);
            hit_this_episode |= reached_t;
            out.steps += 1;
            let s_status = if reached_t {
                EpisodeStatus::Terminated
            } else if reached_b || step.status.is_done() {
                EpisodeStatus::Truncated
            } else {
                EpisodeStatus::Running
            };
            for l in &mut learners {
                let exp = Experience {
                    x: &x,
                    action: a,
                    reward: r2,
                    x_next: &x2,
                    status: s_status,
                };
                let td = learner.update_weighted(&mut l.q, &exp, 1.0).map_err(err)?;
                let t = StoredTransition::new(
                    index(&s),
                    x.clone(),
                    a,
                    r2,
                    index(&step.state),
                    x2.clone(),
                    s_status,
                )
                .map_err(err)?;
                l.observe(t, td)?;
            }
            s = step.state;
            if reached_b || step.status.is_done() {
                break;
            }
        }
        out.secondary_episodes += u64::from(hit_this_episode);
        // Equal budgets: the default transition-sequence learner replays its
        // libraries in full (Alg. 5); uniform and prioritized replay get the
        // same number of updates; the extra TS settings replay in full.
        let budget = learners[0].end_episode(&learner, ReplayBudget::Exhaust, &mut replay_rng)?;
        for (i, l) in learners.iter_mut().enumerate().skip(1) {
            let b = match i {
                1 | 2 => ReplayBudget::Updates(budget),
                3 => ReplayBudget::Updates(0),
                _ => ReplayBudget::Exhaust,
            };
            l.end_episode(&learner, b, &mut replay_rng)?;
        }
        if (episode + 1) % cfg.eval_every.max(1) != 0 {
            continue;
        }
        for (i, l) in learners.iter().enumerate() {
            let mut w = eval_env.clone();
            let mut rng = seed.child("eval").index(u64::from(episode)).rng();
            out.returns[i].push(
                average_return(&mut w, secondary, features, &l.q, eval, &mut rng).map_err(err)?,
            );
        }
    }
    out.updates = learners.iter().map(|l| l.updates).collect();
    Ok(out)
}
