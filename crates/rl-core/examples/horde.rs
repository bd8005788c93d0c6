//! A Horde: four tasks learned off policy from one behaviour stream.
//!
//! What it shows: a single random-walk behaviour in a 20-cell corridor, and
//! four "go to cell g" tasks (g = 0, 6, 13, 19) learned at the same time
//! from the same transitions by a [`Horde`]. Each step's features are
//! computed once; every demon scores the transition under its own task and
//! applies its own Q(lambda) update. A demon's goal is terminal for that
//! demon only (no bootstrap, traces cleared) while the behaviour walks on,
//! which is how the thesis learns auxiliary and secondary tasks (ch. 3-5).
//! The behaviour never tries to reach any of the goals.
//!
//! Q(lambda) uses Watkins's cut here: with a random behaviour most actions
//! are not greedy for a given task, and the cut keeps the traces from
//! crediting that task's values with returns of actions it would not take.
//!
//! It exits with status 1 unless every task's greedy policy walks straight
//! to its own goal from every cell.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p rl-core --example horde
//! ```

use rl_core::eval::steps_to_goal;
use rl_core::prelude::*;

const CELLS: usize = 20;
/// The goal cell of each task.
const GOALS: [usize; 4] = [0, 6, 13, 19];
const EPISODES: usize = 300;
const MAX_STEPS: usize = 60;
/// Episodes after which every task is evaluated.
const EVAL_AT: [usize; 5] = [0, 25, 50, 100, 300];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let started = std::time::Instant::now();
    let seed = Seed::root(2019).child("example/horde");
    let mut env_rng = seed.child("env").rng();
    let mut behaviour_rng = seed.child("behaviour").rng();

    let mut env = TimeLimit::new(Corridor::new(CELLS)?, MAX_STEPS)?;
    let features = Tabular::new(CELLS)?;
    // One closure type for every task, so they fit one `Horde<T>`.
    let goal_task = |g: usize| GoalTask::new(move |s: &usize| *s == g, GoalRewards::NAVIGATION);
    let params = QLambdaParams::new(0.3, 0.9, 0.9)?.watkins(true);
    let mut horde = Horde::new(env.num_actions(), features.dim())?;
    for g in GOALS {
        horde.add(goal_task(g), params)?;
    }

    // The behaviour: uniformly random actions (epsilon-greedy with
    // epsilon = 1 never looks at the values it is given).
    let behaviour = EpsilonGreedy::new(1.0)?;
    let no_values = vec![0.0; env.num_actions()];

    let evaluate = |horde: &Horde<_>, episode: usize| -> Result<Vec<f64>, RlError> {
        let mut returns = Vec::new();
        for (i, demon) in horde.demons().iter().enumerate() {
            let mut rng = seed
                .child("eval")
                .index(episode as u64)
                .index(i as u64)
                .rng();
            returns.push(average_return(
                &mut Corridor::new(CELLS)?,
                &demon.task,
                &features,
                &demon.q,
                EvalParams::new(20, 30)?,
                &mut rng,
            )?);
        }
        Ok(returns)
    };

    let mut curve = Vec::new();
    let (mut x, mut x_next) = (
        ActiveFeatures::new(features.dim()),
        ActiveFeatures::new(features.dim()),
    );
    let mut steps = 0usize;
    for episode in 0..=EPISODES {
        if EVAL_AT.contains(&episode) {
            curve.push((episode, evaluate(&horde, episode)?));
        }
        if episode == EPISODES {
            break;
        }
        let mut s = env.reset(&mut env_rng);
        loop {
            let a = behaviour.select(&no_values, &mut behaviour_rng)?;
            let step = env.step(a, &mut env_rng)?;
            features.write(&s, &mut x)?;
            features.write(&step.state, &mut x_next)?;
            // One behaviour transition, scored and learned by every task.
            horde.observe(&BehaviourStep {
                state: &s,
                x: &x,
                action: a,
                next_state: &step.state,
                x_next: &x_next,
                events: step.events,
                // Only the time limit ends a behaviour episode: Truncated.
                status: step.status,
            })?;
            steps += 1;
            s = step.state;
            if step.status.is_done() {
                break;
            }
        }
    }

    println!(
        "{} tasks learned off policy from one random walk ({steps} transitions)",
        horde.len()
    );
    // A goal's own values are never learned (it is terminal for its task),
    // so a greedy roll-out steps off an interior goal and back: interior
    // goals score about half the goal reward per step once reached.
    println!("average greedy return g_k (eq. 3.6) per task:");
    print!("{:>9}", "episodes");
    for g in GOALS {
        print!(" {:>9}", format!("goal {g}"));
    }
    println!();
    for (episode, returns) in &curve {
        print!("{episode:>9}");
        for r in returns {
            print!(" {r:>9.1}");
        }
        println!();
    }

    // The check: each task's greedy policy takes the shortest path to its
    // own goal from every other cell.
    let mut rng = seed.child("check").rng();
    let mut ok = true;
    for demon in horde.demons() {
        let goal = GOALS
            .into_iter()
            .find(|&g| demon.task.is_goal(&g))
            .ok_or("task without a goal")?;
        let mut optimal = 0;
        for cell in (0..CELLS).filter(|&c| c != goal) {
            let mut world = Corridor::new(CELLS)?.with_start(cell);
            world.reset(&mut rng);
            let n = steps_to_goal(
                &mut world,
                &demon.task,
                &features,
                &demon.q,
                CELLS,
                &mut rng,
            )?;
            if n == Some(cell.abs_diff(goal)) {
                optimal += 1;
            }
        }
        println!(
            "goal {goal:>2}: shortest path from {optimal} of {} cells, mean |TD error| {:.2}",
            CELLS - 1,
            demon.mean_abs_td_error()
        );
        ok &= optimal == CELLS - 1;
    }
    println!("({:.1} ms)", started.elapsed().as_secs_f64() * 1e3);
    if !ok {
        eprintln!("FAILED: some task's greedy policy does not go straight to its goal");
        std::process::exit(1);
    }
    Ok(())
}
