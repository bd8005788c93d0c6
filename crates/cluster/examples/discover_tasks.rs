//! Discovering auxiliary tasks while learning a primary one (thesis ch. 3,
//! Algorithms 1 and 2) in the ch. 3 sensor world.
//!
//! What it shows: an agent in the 30 x 30 sensor world of `evobot-sim`
//! (obstacles, a light, a rough floor, a target region) learns its primary
//! task, "reach the target region" (psi = `***1` over the environment
//! features obstacle, light, rough, target), with an epsilon-greedy
//! behaviour. Every environment-feature vector it senses is clustered
//! online by Algorithm 1 ([`AdaptiveClustering`], tolerance n = 1, seed
//! variance 0.1); every new cluster becomes an auxiliary task ("reach a
//! place that looks like this") that [`AuxiliaryTaskDiscovery`] learns off
//! policy from the same steps, in one Horde beside the primary task.
//!
//! At the end it prints the clusters found (their rounded centroids, sizes
//! and the mean |TD error| of their tasks), and evaluates the learned
//! priors of the "light" (`0100`) and "rough" (`0010`) tasks by greedy
//! roll-outs (eq. 3.6) against an agent without one. It exits with status 1
//! unless both places were discovered as tasks and both priors beat no
//! prior.
//!
//! Run it with:
//!
//! ```text
//! cargo run --release -p cluster --example discover_tasks
//! ```

use cluster::adaptive::{AdaptiveClustering, ClusterParams};
use cluster::discovery::{AuxiliaryTaskDiscovery, DiscoveryParams, GoalRule, SensedStep};
use cluster::pattern::{FeaturePattern, Want};
use cluster::sensing::{FeatureGoal, Sensor};
use evobot_sim::sensor_world::{SensorFeatures, SensorState, SensorWorld};
use rl_core::eval::non_goal_start;
use rl_core::prelude::*;

const EPISODES: usize = 1000;
const MAX_STEPS: usize = 2000;
const REWARDS: GoalRewards = GoalRewards::NAVIGATION;

/// `F_e`, the sensor world's environment features.
#[derive(Debug, Clone, Copy)]
struct Fe;

impl Sensor<SensorState> for Fe {
    fn sense<'s>(&self, s: &'s SensorState) -> &'s [f64] {
        &s.fe
    }
}

/// The task "reach a state whose `F_e` matches `pattern`".
fn goal(pattern: FeaturePattern) -> FeatureGoal<Fe> {
    FeatureGoal {
        pattern,
        rewards: REWARDS,
        sensor: Fe,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let started = std::time::Instant::now();
    let seed = Seed::root(2019).child("example/discover_tasks");
    let mut env_rng = seed.child("env").rng();
    let mut policy_rng = seed.child("policy").rng();

    let mut world = TimeLimit::new(SensorWorld::thesis(), MAX_STEPS)?;
    // F = 100 x-bins + 100 y-bins + the 4 environment features: 204.
    let features = SensorFeatures::thesis();
    let dim = FeatureMap::<SensorState>::dim(&features);
    let psi = FeaturePattern::new(vec![
        Want::DontCare,
        Want::DontCare,
        Want::DontCare,
        Want::On,
    ]);
    let primary = goal(psi.clone());
    let params = DiscoveryParams {
        clustering: ClusterParams::new(1.0, 0.1)?,
        // Q(lambda) with alpha split over the 2-6 active features, so one
        // update moves Q(s, a) by alpha delta (see StepScaling).
        learning: QLambdaParams::new(0.3, 0.9, 0.9)?.step_scaling(StepScaling::ByActiveCount),
        rewards: REWARDS,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: None,
    };
    let behaviour = EpsilonGreedy::new(0.3)?;

    // The first state sensed seeds the first cluster (Alg. 2 starts at k = 1).
    let first = non_goal_start(&mut world, &primary, 10_000, &mut env_rng)?;
    let mut agent = AuxiliaryTaskDiscovery::new(psi, SensorWorld::ACTIONS, dim, params, &first.fe)?;

    let (mut x, mut x_next) = (ActiveFeatures::new(dim), ActiveFeatures::new(dim));
    let mut qv = vec![0.0; SensorWorld::ACTIONS];
    let mut reached = 0;
    let mut total_steps = 0;
    for episode in 0..EPISODES {
        let mut s = if episode == 0 {
            first.clone()
        } else {
            non_goal_start(&mut world, &primary, 10_000, &mut env_rng)?
        };
        // Clusters the start observation and returns what the tasks see.
        let mut sensed = agent.start_episode(&s.fe)?;
        loop {
            features.write(&s, &mut x)?;
            // The behaviour is epsilon-greedy on the primary task (demon 0).
            agent.primary().q.q_values_into(&x, &mut qv)?;
            let a = behaviour.select(&qv, &mut policy_rng)?;
            let step = world.step(a, &mut env_rng)?;
            features.write(&step.state, &mut x_next)?;
            // One step of Algorithm 2: cluster the new observation, seed a
            // task for a new cluster, update every task off policy.
            let o = agent.observe(&SensedStep {
                state: &sensed,
                x: &x,
                action: a,
                next_fe: &step.state.fe,
                x_next: &x_next,
                events: step.events,
                status: step.status,
            })?;
            total_steps += 1;
            sensed = o.next;
            s = step.state;
            if o.primary_reached || step.status.is_done() {
                reached += usize::from(o.primary_reached);
                break;
            }
        }
        // Clears the traces (and would apply a cap on the task count).
        agent.end_episode();
    }

    let clustering: &AdaptiveClustering = agent.clustering();
    println!(
        "{EPISODES} episodes, {total_steps} steps, primary goal reached in {reached}; \
         {} observations clustered into {} clusters, {} tasks learned",
        clustering.observations(),
        clustering.len(),
        agent.horde().len()
    );
    println!("(environment features: obstacle, light, rough, target)");
    println!(
        "{:>7}  {:>7}  {:<27}  {:>8}  {:>14}",
        "cluster", "pattern", "centroid", "members", "task mean |TD|"
    );
    for (c, cluster) in clustering.clusters().iter().enumerate() {
        let pattern = FeaturePattern::rounded(cluster.mean());
        let mean: Vec<String> = cluster.mean().iter().map(|m| format!("{m:.2}")).collect();
        let td = agent
            .auxiliary(c)
            .map_or("-".to_string(), |d| format!("{:.2}", d.mean_abs_td_error()));
        println!(
            "{c:>7}  {:>7}  {:<27}  {:>8}  {td:>14}",
            pattern.to_string(),
            format!("[{}]", mean.join(" ")),
            cluster.members()
        );
    }

    // Were the light and rough places discovered as tasks, and are their
    // values, learned off policy while the agent pursued the target, a
    // useful prior? Eq. 3.6 in the world itself, against zero values.
    let zero = LinearQ::zeros(SensorWorld::ACTIONS, dim)?;
    let eval = EvalParams::thesis(); // 100 trials of 100 greedy actions
    let mut ok = true;
    println!("discovered task  cluster  g_k with prior  g_k without (eq. 3.6, 100 x 100 steps)");
    for (name, wants) in [
        ("light", [Want::Off, Want::On, Want::Off, Want::Off]),
        ("rough", [Want::Off, Want::Off, Want::On, Want::Off]),
    ] {
        let pattern = FeaturePattern::new(wants.to_vec());
        let Some(c) = agent.cluster_for_pattern(&pattern) else {
            println!("{name:>10} {pattern}  not discovered");
            ok = false;
            continue;
        };
        let prior = agent.prior(c).ok_or("discovered task without values")?;
        let task = goal(pattern.clone());
        let g = |q: &LinearQ| -> Result<f64, RlError> {
            // The same stream for both, so both start from the same places.
            let mut rng = seed.child("eval").child(name).rng();
            average_return(
                &mut SensorWorld::thesis(),
                &task,
                &features,
                q,
                eval,
                &mut rng,
            )
        };
        let (with, without) = (g(prior)?, g(&zero)?);
        println!("{name:>10} {pattern}  {c:>7}  {with:>14.1}  {without:>11.1}");
        ok &= with > without;
    }
    println!("({} ms)", started.elapsed().as_millis());
    if !ok {
        eprintln!("FAILED: the light and rough tasks were not both discovered with a useful prior");
        std::process::exit(1);
    }
    Ok(())
}
