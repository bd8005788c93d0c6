//! Proportional prioritized replay against no replay, in one learning loop.
//!
//! What it shows: the loop every replay strategy of this crate plugs into
//! ([`Replay`]). An agent learns "reach the right end" of a 20-cell corridor
//! by one-step Q-learning (eq. 2.4) with an epsilon-greedy behaviour. After
//! each online update it hands the transition and that update's TD error to
//! the strategy ([`Replay::observe`]); at the end of each episode it calls
//! [`Replay::end_episode`] and then [`Replay::replay`] with the budget its
//! [`ReplaySchedule`] gives (here 200 replayed transitions per episode).
//! [`PrioritizedReplay`] (Schaul et al. 2016, the thesis's prioritized
//! baseline with exponent alpha = 1) samples transitions in proportion to
//! their last |TD error|, so the few transitions that carry the goal reward
//! are replayed first and their value flows back along the corridor far
//! sooner than online learning alone ([`NoReplay`]) can carry it.
//!
//! Both agents run the same 10 seeds. The example prints the mean greedy
//! return g_k (eq. 3.6) of each over the episodes and the number of
//! episodes each needs before its greedy policy walks straight to the goal
//! from every cell. It exits with status 1 unless prioritized replay gets
//! there in every run, and in fewer episodes on average than no replay.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p replay --example prioritized
//! ```

use replay::{
    NoReplay, PrioritizedParams, PrioritizedReplay, Replay, ReplayPoint, ReplaySchedule,
    StoredTransition,
};
use rl_core::eval::{non_goal_start, steps_to_goal};
use rl_core::prelude::*;

const CELLS: usize = 20;
const GOAL: usize = CELLS - 1;
const EPISODES: usize = 100;
const MAX_STEPS: usize = 100;
const RUNS: u64 = 10;
/// Replayed transitions at the end of every episode.
const BUDGET: usize = 200;
const SCHEDULE: ReplaySchedule = ReplaySchedule::PerEpisode(BUDGET);
/// Episodes after which g_k is printed.
const CURVE_AT: [usize; 7] = [1, 2, 5, 10, 20, 50, 100];

type Error = Box<dyn std::error::Error>;

/// What one learning run measured.
struct Run {
    /// g_k after each episode (index 0: after the first).
    returns: Vec<f64>,
    /// The first episode after which the greedy policy takes the shortest
    /// path from every cell, if any.
    solved_at: Option<usize>,
    /// Replay updates applied over the run.
    replayed: usize,
}

/// Whether the greedy policy of `q` walks straight to the goal from every cell.
fn solved(q: &LinearQ, task: &impl Task<usize>, rng: &mut RlRng) -> Result<bool, Error> {
    let features = Tabular::new(CELLS)?;
    for cell in 0..GOAL {
        let mut env = Corridor::new(CELLS)?.with_start(cell);
        env.reset(rng);
        if steps_to_goal(&mut env, task, &features, q, CELLS, rng)? != Some(GOAL - cell) {
            return Ok(false);
        }
    }
    Ok(true)
}

/// One learning run with replay strategy `strategy`, from `seed`.
fn run<R: Replay<usize>>(mut strategy: R, seed: Seed) -> Result<Run, Error> {
    let mut env = TimeLimit::new(Corridor::new(CELLS)?, MAX_STEPS)?;
    let task = GoalTask::new(|s: &usize| *s == GOAL, GoalRewards::NAVIGATION);
    let features = Tabular::new(CELLS)?;
    let mut q = LinearQ::zeros(env.num_actions(), CELLS)?;
    let mut learner = QLearning::new(0.3, 0.9)?;
    let behaviour = EpsilonGreedy::new(0.1)?;
    // One stream per component: the dynamics, the behaviour, the replay
    // sampler, and the evaluations. A strategy that draws no random numbers
    // (NoReplay) therefore leaves the behaviour's stream as it is.
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();
    let mut replay_rng = seed.child("replay").rng();
    let mut out = Run {
        returns: Vec::new(),
        solved_at: None,
        replayed: 0,
    };
    let mut qv = vec![0.0; 2];
    for episode in 1..=EPISODES {
        let mut s = non_goal_start(&mut env, &task, 1000, &mut env_rng)?;
        loop {
            let x = features.features(&s)?;
            q.q_values_into(&x, &mut qv)?;
            let a = behaviour.select(&qv, &mut policy_rng)?;
            let step = env.step(a, &mut env_rng)?;
            let reward = task.reward(&Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            });
            let status = if task.is_goal(&step.state) {
                EpisodeStatus::Terminated
            } else {
                step.status
            };
            let x_next = features.features(&step.state)?;
            // The online update first; its TD error goes with the
            // transition into the replay memory.
            let delta = learner.update(
                &mut q,
                &Experience {
                    x: &x,
                    action: a,
                    reward,
                    x_next: &x_next,
                    status,
                },
            )?;
            let stored = StoredTransition::new(s, x, a, reward, step.state, x_next, status)?;
            strategy.observe(stored, delta)?;
            // A per-step schedule would replay here; this one's step
            // budget is 0, so the call returns at once.
            let budget = SCHEDULE.budget_at(ReplayPoint::Step);
            out.replayed += strategy
                .replay(&mut q, &learner, budget, &mut replay_rng)?
                .updates;
            s = step.state;
            if status.is_done() {
                break;
            }
        }
        strategy.end_episode()?;
        let budget = SCHEDULE.budget_at(ReplayPoint::EpisodeEnd);
        out.replayed += strategy
            .replay(&mut q, &learner, budget, &mut replay_rng)?
            .updates;

        let mut eval_rng = seed.child("eval").index(episode as u64).rng();
        out.returns.push(average_return(
            &mut Corridor::new(CELLS)?,
            &task,
            &features,
            &q,
            EvalParams::new(20, 30)?,
            &mut eval_rng,
        )?);
        if out.solved_at.is_none() && solved(&q, &task, &mut eval_rng)? {
            out.solved_at = Some(episode);
        }
    }
    Ok(out)
}

fn main() -> Result<(), Error> {
    let started = std::time::Instant::now();
    let root = Seed::root(2019).child("example/prioritized");
    let params = PrioritizedParams::new(10_000)?; // alpha 1, beta 0.4, batch 32
    let (mut none, mut per) = (Vec::new(), Vec::new());
    for r in 0..RUNS {
        // The same seed for both agents: the same worlds and the same
        // behaviour streams, so only the replay differs.
        let seed = root.index(r);
        none.push(run(NoReplay, seed)?);
        per.push(run(PrioritizedReplay::<usize>::new(params)?, seed)?);
    }

    let mean = |runs: &[Run], episode: usize| {
        runs.iter().map(|r| r.returns[episode - 1]).sum::<f64>() / runs.len() as f64
    };
    println!(
        "Q-learning on a {CELLS}-cell corridor, mean of {RUNS} runs; prioritized replays {BUDGET} transitions per episode"
    );
    println!("mean greedy return g_k (eq. 3.6) after each episode:");
    println!(
        "{:>9} {:>12} {:>12}",
        "episodes", "no replay", "prioritized"
    );
    for e in CURVE_AT {
        println!("{e:>9} {:>12.1} {:>12.1}", mean(&none, e), mean(&per, e));
    }

    // Episodes until the greedy policy is optimal everywhere; a run that
    // never got there counts as EPISODES + 1.
    let solved = |runs: &[Run]| -> (f64, usize) {
        let n = runs.iter().filter(|r| r.solved_at.is_some()).count();
        let total: usize = runs
            .iter()
            .map(|r| r.solved_at.unwrap_or(EPISODES + 1))
            .sum();
        (total as f64 / runs.len() as f64, n)
    };
    let (none_at, none_n) = solved(&none);
    let (per_at, per_n) = solved(&per);
    println!("episodes until the greedy policy is optimal from every cell:");
    println!("  no replay:   {none_at:5.1} on average ({none_n} of {RUNS} runs solved)");
    println!(
        "  prioritized: {per_at:5.1} on average ({per_n} of {RUNS} runs solved, {} replay updates per run)",
        per[0].replayed
    );
    println!("({} ms)", started.elapsed().as_millis());
    if per_n as u64 != RUNS || per_at >= none_at {
        eprintln!("FAILED: prioritized replay did not learn in fewer episodes than no replay");
        std::process::exit(1);
    }
    Ok(())
}
