//! One experiment cell of Fig. 4.4: the navigation world's secondary task
//! learned off policy by transition-sequence, uniform, prioritized and no
//! replay at equal budgets. `cargo run --release -p agents --example experiment_cell`
use agents::secondary::{SecondaryRun, TwoTasks};
use agents::{AgentConfig, EvalSchedule, LearnerConfig, ReplayLearnerConfig};
use evobot_sim::nav_grid::{Cell, NavFeatures, NavGrid};

fn main() -> Result<(), agents::AgentError> {
    let mut cfg = AgentConfig::new(LearnerConfig::q_learning(0.3, 0.9), 0.1, 60, 1000);
    (cfg.eval.trials, cfg.eval.schedule) = (20, EvalSchedule::Every(10));
    cfg.replay = ReplayLearnerConfig::compared_strategies(100_000);
    let env = NavGrid::thesis();
    let layout = env.layout().clone();
    let (b, t) = (layout.primary_task(), layout.secondary_task());
    let features = NavFeatures::new(&layout);
    let index = |c: &Cell| layout.index(*c);
    let setup = TwoTasks {
        features: &features,
        primary: &b,
        secondary: &t,
        replay_state: index,
    };
    let out = SecondaryRun::new(env, setup, &cfg, rl_core::seed::Seed::root(1))?.run()?;
    for (l, (g, n)) in cfg.replay.iter().zip(out.returns.iter().zip(&out.updates)) {
        let ge = agents::stats::mean(g.iter().copied());
        println!("{:<21} G_e {ge:>7.1}  replay updates {n}", l.name);
    }
    assert_eq!(out.updates[0], out.updates[1], "equal replay budgets");
    Ok(())
}
