//! Q(lambda) on a 20-cell corridor: the whole learning loop of the thesis in
//! one page.
//!
//! What it shows:
//! - an [`Environment`] (the toy [`Corridor`]) wrapped in a [`TimeLimit`],
//!   the only source of `Truncated`;
//! - a [`Task`] ([`GoalTask`]) that scores transitions and decides its own
//!   goal, so the goal is terminal *for the task* (no bootstrap);
//! - tabular features ([`Tabular`]: one active feature per cell) feeding a
//!   [`LinearQ`];
//! - an epsilon-greedy behaviour and Watkins-free Q(lambda) with replacing
//!   traces (eq. 2.5-2.8, [`QLambda`] with [`QLambdaParams`]);
//! - evaluation by greedy roll-outs, the average return `g_k` of eq. 3.6
//!   ([`average_return`]), printed as a learning curve, with one-step
//!   Q-learning (lambda = 0) beside it for comparison;
//! - every random number drawn from a named [`Seed`] stream.
//!
//! It exits with status 1 unless the greedy policy learned by Q(lambda)
//! walks straight to the goal from every cell.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p rl-core --example q_lambda
//! ```

use rl_core::eval::{non_goal_start, steps_to_goal};
use rl_core::prelude::*;

/// Corridor length; the goal is the right-most cell.
const CELLS: usize = 20;
const GOAL: usize = CELLS - 1;
/// Learning episodes, and the episodes after which the greedy policy is
/// evaluated (0: before any learning).
const EPISODES: usize = 60;
const EVAL_AT: [usize; 7] = [0, 2, 5, 10, 20, 40, 60];
/// An episode is cut (truncated) after this many steps.
const MAX_STEPS: usize = 100;

/// What one learning run measured.
struct Run {
    /// `(episodes learned, g_k)` at each point of [`EVAL_AT`].
    curve: Vec<(usize, f64)>,
    /// The learned action values.
    q: LinearQ,
}

/// Learns "reach the right end" with Q(lambda) at trace decay `lambda`
/// (0 is one-step Q-learning), evaluating at the points of [`EVAL_AT`].
fn learn(lambda: f64, seed: Seed) -> Result<Run, RlError> {
    // The world: a 20-cell corridor whose episodes start in a random cell,
    // cut after MAX_STEPS steps.
    let mut env = TimeLimit::new(Corridor::new(CELLS)?, MAX_STEPS)?;
    // The task: +100 on reaching the goal, -100 for a bump into an end
    // wall, -10 per step otherwise (the thesis's navigation rewards).
    let task = GoalTask::new(|s: &usize| *s == GOAL, GoalRewards::NAVIGATION);
    let features = Tabular::new(CELLS)?;
    let mut q = LinearQ::zeros(env.num_actions(), features.dim())?;
    // alpha = 0.3, gamma = 0.9 as in the thesis.
    let mut learner = QLambda::new(QLambdaParams::new(0.3, 0.9, lambda)?, &q);
    let behaviour = EpsilonGreedy::new(0.1)?;
    // Independent streams: the world's dynamics, the behaviour's choices,
    // and each evaluation. Evaluating never shifts the learning streams.
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();
    let evaluate = |q: &LinearQ, episode: usize| -> Result<f64, RlError> {
        // Eq. 3.6: 20 trials of 30 greedy actions from random non-goal
        // starts; the roll-out does not stop at the goal, so holding there
        // keeps collecting +100 (the best possible g_k here is below 3000).
        let mut eval_env = Corridor::new(CELLS)?;
        let mut rng = seed.child("eval").index(episode as u64).rng();
        average_return(
            &mut eval_env,
            &task,
            &features,
            q,
            EvalParams::new(20, 30)?,
            &mut rng,
        )
    };

    let mut curve = Vec::new();
    // Reusable buffers: no allocation inside the loop.
    let (mut x, mut x_next) = (
        ActiveFeatures::new(features.dim()),
        ActiveFeatures::new(features.dim()),
    );
    let mut qv = vec![0.0; q.num_actions()];
    for episode in 0..EPISODES {
        if EVAL_AT.contains(&episode) {
            curve.push((episode, evaluate(&q, episode)?));
        }
        let mut s = non_goal_start(&mut env, &task, 1000, &mut env_rng)?;
        loop {
            features.write(&s, &mut x)?;
            q.q_values_into(&x, &mut qv)?;
            let a = behaviour.select(&qv, &mut policy_rng)?;
            let step = env.step(a, &mut env_rng)?;
            let reward = task.reward(&Transition {
                state: &s,
                action: a,
                next_state: &step.state,
                events: step.events,
            });
            // The goal is terminal for the task; the time limit only
            // truncates (the learner still bootstraps from s').
            let status = if task.is_goal(&step.state) {
                EpisodeStatus::Terminated
            } else {
                step.status
            };
            features.write(&step.state, &mut x_next)?;
            learner.update(
                &mut q,
                &Experience {
                    x: &x,
                    action: a,
                    reward,
                    x_next: &x_next,
                    status,
                },
            )?;
            s = step.state;
            if status.is_done() {
                // The learner already cleared its traces on a done status.
                break;
            }
        }
    }
    if EVAL_AT.contains(&EPISODES) {
        curve.push((EPISODES, evaluate(&q, EPISODES)?));
    }
    Ok(Run { curve, q })
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seed = Seed::root(2019).child("example/q_lambda");
    let started = std::time::Instant::now();
    let q_lambda = learn(0.9, seed.child("lambda=0.9"))?;
    let q_learning = learn(0.0, seed.child("lambda=0"))?;

    println!("Q(lambda) on a {CELLS}-cell corridor, goal at cell {GOAL}");
    println!("average greedy return g_k (eq. 3.6, 20 trials x 30 steps):");
    println!(
        "{:>9} {:>14} {:>14}",
        "episodes", "lambda = 0.9", "lambda = 0"
    );
    for (a, b) in q_lambda.curve.iter().zip(&q_learning.curve) {
        println!("{:>9} {:>14.1} {:>14.1}", a.0, a.1, b.1);
    }

    // The check: from every non-goal cell the greedy policy of Q(lambda)
    // walks straight to the goal (GOAL - cell steps).
    let task = GoalTask::new(|s: &usize| *s == GOAL, GoalRewards::NAVIGATION);
    let features = Tabular::new(CELLS)?;
    let mut rng = seed.child("check").rng();
    let mut failures = Vec::new();
    for cell in 0..GOAL {
        let mut env = Corridor::new(CELLS)?.with_start(cell);
        env.reset(&mut rng);
        let steps = steps_to_goal(&mut env, &task, &features, &q_lambda.q, CELLS, &mut rng)?;
        if steps != Some(GOAL - cell) {
            failures.push((cell, steps));
        }
    }
    println!(
        "greedy policy of Q(lambda) after {EPISODES} episodes: {} of {GOAL} start cells reach the goal by the shortest path ({:.1} ms)",
        GOAL - failures.len(),
        started.elapsed().as_secs_f64() * 1e3
    );
    if !failures.is_empty() {
        eprintln!("FAILED: (start cell, greedy steps to goal): {failures:?}");
        std::process::exit(1);
    }
    Ok(())
}
