//! One run of Fig. 4.5: replay applied to the *primary* task of the
//! navigation world. Each strategy drives its own agent (its own greedy
//! values decide its behaviour), so the four agents' experience differs;
//! they run in lockstep, episode by episode, so that uniform and prioritized
//! replay get exactly as many updates in each episode as the
//! transition-sequence agent made in that episode (equal replay budgets).

use evobot_sim::nav_grid::{NavFeatures, NavGrid};
use replay::{NoReplay, ReplayBudget, StoredTransition};
use rl_core::prelude::*;
use serde::{Deserialize, Serialize};

use super::nav::{Acted, DEFAULT_MEMORY, Strategy, act, err, goal_status, sequences};

/// The strategies of Fig. 4.5, in output order.
pub const STRATEGIES: [&str; 4] = ["transition sequences", "uniform", "prioritized", "none"];

/// What a run does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrimaryConfig {
    /// Episodes.
    pub episodes: u32,
    /// Exploration of every agent's eps-greedy behaviour.
    pub epsilon: f64,
    /// Step limit of an episode (the thesis gives none).
    pub max_steps: u32,
    /// Eq. 3.6 trials per evaluation.
    pub eval_trials: u32,
    /// Eq. 3.6 greedy steps per trial.
    pub eval_steps: u32,
    /// Evaluate after every this many episodes.
    pub eval_every: u32,
    /// Capacity of the uniform and prioritized buffers.
    pub buffer_capacity: usize,
}

/// What a run measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PrimaryOutput {
    /// `returns[strategy][k]`: the primary task's g_k (eq. 3.6) after the
    /// k-th evaluated episode.
    pub returns: Vec<Vec<f64>>,
    /// Replay updates per strategy, in total.
    pub updates: Vec<u64>,
    /// Behaviour steps per strategy, in total.
    pub steps: Vec<u64>,
}

/// One agent: its values, its replay, its own world and random streams.
struct Agent {
    q: LinearQ,
    strategy: Strategy,
    world: TimeLimit<NavGrid>,
    env_rng: RlRng,
    policy_rng: RlRng,
    replay_rng: RlRng,
    updates: u64,
    steps: u64,
}

/// Runs one run from `seed`.
pub fn run(cfg: &PrimaryConfig, seed: Seed) -> Result<PrimaryOutput, String> {
    let env = NavGrid::thesis();
    let layout = env.layout().clone();
    let features = NavFeatures::new(&layout);
    let primary = layout.primary_task();
    let actions = env.num_actions();
    let dim = features.dim();
    let learner = QLearning::new(0.3, 0.9).map_err(err)?;
    let behaviour = EpsilonGreedy::new(cfg.epsilon).map_err(err)?;
    let eval = EvalParams::new(cfg.eval_trials as usize, cfg.eval_steps as usize).map_err(err)?;
    let strategies = vec![
        sequences(DEFAULT_MEMORY)?,
        Strategy::uniform(cfg.buffer_capacity)?,
        Strategy::prioritized(cfg.buffer_capacity)?,
        Strategy::None(NoReplay),
    ];
    // Common random numbers: every agent's world, policy and replay draw
    // from streams with the same seeds, so the strategies differ only by
    // what they do with them.
    let mut agents = Vec::with_capacity(strategies.len());
    for strategy in strategies {
        agents.push(Agent {
            q: LinearQ::zeros(actions, dim).map_err(err)?,
            strategy,
            world: TimeLimit::new(env.clone(), cfg.max_steps as usize).map_err(err)?,
            env_rng: seed.child("env").rng(),
            policy_rng: seed.child("policy").rng(),
            replay_rng: seed.child("replay").rng(),
            updates: 0,
            steps: 0,
        });
    }
    let mut out = PrimaryOutput {
        returns: vec![Vec::with_capacity(cfg.episodes as usize); agents.len()],
        updates: Vec::new(),
        steps: Vec::new(),
    };
    let index = |c: &evobot_sim::nav_grid::Cell| layout.index(*c);
    let mut qv = vec![0.0; actions];
    for episode in 0..cfg.episodes {
        let mut budget = 0;
        for (i, agent) in agents.iter_mut().enumerate() {
            let mut s = rl_core::eval::non_goal_start(
                &mut agent.world,
                &primary,
                10_000,
                &mut agent.env_rng,
            )
            .map_err(err)?;
            loop {
                let Acted { x, a, step, x2 } = act(
                    &mut agent.world,
                    &features,
                    &agent.q,
                    &behaviour,
                    &mut qv,
                    &s,
                    &mut agent.policy_rng,
                    &mut agent.env_rng,
                )?;
                let tr = Transition {
                    state: &s,
                    action: a,
                    next_state: &step.state,
                    events: step.events,
                };
                let status = goal_status(primary.is_goal(&step.state), step.status);
                let r = primary.reward(&tr);
                let exp = Experience {
                    x: &x,
                    action: a,
                    reward: r,
                    x_next: &x2,
                    status,
                };
                let td = learner
                    .update_weighted(&mut agent.q, &exp, 1.0)
                    .map_err(err)?;
                let t = StoredTransition::new(
                    index(&s),
                    x.clone(),
                    a,
                    r,
                    index(&step.state),
                    x2.clone(),
                    status,
                )
                .map_err(err)?;
                agent.strategy.observe(t, td)?;
                agent.steps += 1;
                s = step.state;
                if status.is_done() {
                    break;
                }
            }
            // Equal budgets: the transition-sequence agent (first) replays
            // its libraries in full (Alg. 5); uniform and prioritized get as
            // many updates in this episode; none gets none.
            let b = match i {
                0 => ReplayBudget::Exhaust,
                1 | 2 => ReplayBudget::Updates(budget),
                _ => ReplayBudget::Updates(0),
            };
            let made =
                agent
                    .strategy
                    .end_episode(&mut agent.q, &learner, b, &mut agent.replay_rng)?;
            if i == 0 {
                budget = made;
            }
            agent.updates += made as u64;
        }
        if (episode + 1) % cfg.eval_every.max(1) != 0 {
            continue;
        }
        for (i, agent) in agents.iter().enumerate() {
            let mut w = env.clone();
            let mut rng = seed.child("eval").index(u64::from(episode)).rng();
            out.returns[i].push(
                average_return(&mut w, &primary, &features, &agent.q, eval, &mut rng)
                    .map_err(err)?,
            );
        }
    }
    out.updates = agents.iter().map(|a| a.updates).collect();
    out.steps = agents.iter().map(|a| a.steps).collect();
    Ok(out)
}
