//! Transition-sequence replay (thesis section 4.3, Alg. 3-5) against
//! uniform replay at the same number of replay updates, and no replay.
//!
//! What it shows: a secondary task learned off policy, as in the thesis's
//! Fig. 4.4. The behaviour learns a *primary* task, "reach the left end"
//! of a 20-cell corridor, with epsilon-greedy Q-learning; from the same
//! transitions the agent learns a *secondary* task, "reach the right end",
//! which the behaviour rarely does. Only the secondary task uses replay:
//!
//! - [`TransitionSequenceReplay`] keeps the sequence of transitions that
//!   led to a high reward (L, Alg. 3), joins later trajectories that cross
//!   it into virtual sequences (L_v, Alg. 4, exact state intersections with
//!   [`TabularState`]), and at the end of each episode replays all of them
//!   once (Alg. 5, [`ReplayBudget::Exhaust`]);
//! - [`UniformReplay`] then gets exactly as many replay updates in that
//!   episode as transition-sequence replay used (the thesis's equal-budget
//!   comparison);
//! - [`NoReplay`] is plain off-policy Q-learning.
//!
//! It prints the mean secondary return g_k (eq. 3.6) over 10 runs, the
//! mean over all episodes (the thesis's Ge), and the share of behaviour
//! transitions that reached the secondary goal (rho). It exits with status
//! 1 unless transition-sequence replay has a higher Ge than no replay.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p replay --example transition_sequences
//! ```

use replay::{
    NoReplay, Replay, ReplayBudget, StoredTransition, TabularState, TransitionSequenceParams,
    TransitionSequenceReplay, UniformReplay,
};
use rl_core::eval::{ge, non_goal_start};
use rl_core::prelude::*;

const CELLS: usize = 20;
const EPISODES: usize = 60;
const MAX_STEPS: usize = 100;
const RUNS: u64 = 10;
const CURVE_AT: [usize; 6] = [1, 5, 10, 20, 40, 60];

type Error = Box<dyn std::error::Error>;

/// How many transitions a strategy may replay at the end of an episode.
enum Budget<'a> {
    /// Whatever the strategy offers once (transition-sequence replay).
    Exhaust,
    /// The count another run used in the same episode.
    Match(&'a [usize]),
}

struct Run {
    /// Secondary g_k after each episode.
    returns: Vec<f64>,
    /// Replay updates in each episode.
    replayed: Vec<usize>,
    /// Behaviour transitions, and those into the secondary goal.
    steps: usize,
    secondary_hits: usize,
}

fn run<R: Replay<usize>>(mut strategy: R, budget: Budget<'_>, seed: Seed) -> Result<Run, Error> {
    let mut env = TimeLimit::new(Corridor::new(CELLS)?, MAX_STEPS)?;
    let features = Tabular::new(CELLS)?;
    let primary = GoalTask::new(|s: &usize| *s == 0, GoalRewards::NAVIGATION);
    let secondary = GoalTask::new(|s: &usize| *s == CELLS - 1, GoalRewards::NAVIGATION);
    let (mut q_primary, mut q_secondary) = (LinearQ::zeros(2, CELLS)?, LinearQ::zeros(2, CELLS)?);
    let mut learner = QLearning::new(0.3, 0.9)?;
    let behaviour = EpsilonGreedy::new(0.1)?;
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();
    let mut replay_rng = seed.child("replay").rng();
    let mut out = Run {
        returns: Vec::new(),
        replayed: Vec::new(),
        steps: 0,
        secondary_hits: 0,
    };
    let mut qv = vec![0.0; 2];
    for episode in 0..EPISODES {
        let mut s = non_goal_start(&mut env, &primary, 1000, &mut env_rng)?;
        loop {
            let x = features.features(&s)?;
            // The behaviour follows the primary task only.
            q_primary.q_values_into(&x, &mut qv)?;
            let a = behaviour.select(&qv, &mut policy_rng)?;
            let step = env.step(a, &mut env_rng)?;
            let x_next = features.features(&step.state)?;
            let t = Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            };
            // Each task sees its own goal as terminal. The behaviour episode
            // ends at the primary goal, which for the secondary task is a
            // cut: it still bootstraps from s'.
            let primary_done = primary.is_goal(&step.state);
            let primary_status = if primary_done {
                EpisodeStatus::Terminated
            } else {
                step.status
            };
            let secondary_status = if secondary.is_goal(&step.state) {
                EpisodeStatus::Terminated
            } else if primary_done {
                EpisodeStatus::Truncated
            } else {
                step.status
            };
            learner.update(
                &mut q_primary,
                &Experience {
                    x: &x,
                    action: a,
                    reward: primary.reward(&t),
                    x_next: &x_next,
                    status: primary_status,
                },
            )?;
            let r2 = secondary.reward(&t);
            let delta = learner.update(
                &mut q_secondary,
                &Experience {
                    x: &x,
                    action: a,
                    reward: r2,
                    x_next: &x_next,
                    status: secondary_status,
                },
            )?;
            out.steps += 1;
            out.secondary_hits += usize::from(secondary.is_goal(&step.state));
            let stored = StoredTransition::new(s, x, a, r2, step.state, x_next, secondary_status)?;
            strategy.observe(stored, delta)?;
            s = step.state;
            if primary_status.is_done() {
                break;
            }
        }
        strategy.end_episode()?;
        let b = match budget {
            Budget::Exhaust => ReplayBudget::Exhaust,
            Budget::Match(counts) => ReplayBudget::Updates(counts[episode]),
        };
        let report = strategy.replay(&mut q_secondary, &learner, b, &mut replay_rng)?;
        out.replayed.push(report.updates);

        let mut eval_rng = seed.child("eval").index(episode as u64).rng();
        out.returns.push(average_return(
            &mut Corridor::new(CELLS)?,
            &secondary,
            &features,
            &q_secondary,
            EvalParams::new(20, 30)?,
            &mut eval_rng,
        )?);
    }
    Ok(out)
}

fn main() -> Result<(), Error> {
    let started = std::time::Instant::now();
    let root = Seed::root(2019).child("example/transition_sequences");
    // m_b = m_t = 100 (an episode's length), n_v = 20 virtual sequences;
    // a reward of at least 100 (the goal's) is high. Forward replay order,
    // as Alg. 5 is written.
    let params = TransitionSequenceParams::new(MAX_STEPS, MAX_STEPS, 20)?;
    let (mut none, mut uniform, mut ts) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..RUNS {
        // One seed per run, shared by the three agents: the behaviour's
        // choices depend only on the primary task, so all three see the
        // same transitions and differ only in what they replay.
        let seed = root.index(r);
        let t = run(
            TransitionSequenceReplay::new(params, TabularState::new(CELLS)?)?,
            Budget::Exhaust,
            seed,
        )?;
        uniform.push(run(
            UniformReplay::<usize>::new(10_000, 32)?,
            Budget::Match(&t.replayed),
            seed,
        )?);
        none.push(run(NoReplay, Budget::Exhaust, seed)?);
        ts.push(t);
    }

    let mean_at = |runs: &[Run], e: usize| {
        runs.iter().map(|r| r.returns[e - 1]).sum::<f64>() / runs.len() as f64
    };
    let mean_ge =
        |runs: &[Run]| runs.iter().filter_map(|r| ge(&r.returns)).sum::<f64>() / runs.len() as f64;
    let steps: usize = ts.iter().map(|r| r.steps).sum();
    let hits: usize = ts.iter().map(|r| r.secondary_hits).sum();
    let updates: usize = ts.iter().flat_map(|r| &r.replayed).sum();
    println!(
        "secondary task (reach cell {}) learned off policy, mean of {RUNS} runs",
        CELLS - 1
    );
    println!(
        "rho = {:.4} of behaviour transitions reach the secondary goal; {:.0} replay updates per run",
        hits as f64 / steps as f64,
        updates as f64 / RUNS as f64
    );
    println!(
        "{:>9} {:>10} {:>10} {:>12}",
        "episodes", "no replay", "uniform", "sequences"
    );
    for e in CURVE_AT {
        println!(
            "{e:>9} {:>10.1} {:>10.1} {:>12.1}",
            mean_at(&none, e),
            mean_at(&uniform, e),
            mean_at(&ts, e)
        );
    }
    let (g_none, g_uniform, g_ts) = (mean_ge(&none), mean_ge(&uniform), mean_ge(&ts));
    println!("{:>9} {g_none:>10.1} {g_uniform:>10.1} {g_ts:>12.1}", "Ge");
    println!("({} ms)", started.elapsed().as_millis());
    if g_ts <= g_none {
        eprintln!("FAILED: transition-sequence replay did not beat no replay");
        std::process::exit(1);
    }
    Ok(())
}
