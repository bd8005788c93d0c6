//! The Algorithm 2 run in the thesis's sensor world (evobot-sim): clusters
//! are found, the run is deterministic, and divergence is a typed outcome.

use agents::discovery::{DiscoveryRun, DiscoveryWorld, Sensor};
use agents::{AgentConfig, DiscoveryConfig, EvalSchedule, LearnerConfig};
use cluster::discovery::GoalRule;
use cluster::pattern::{FeaturePattern, Want};
use evobot_sim::sensor_world::{SensorFeatures, SensorState, SensorWorld};
use rl_core::prelude::*;

#[derive(Debug, Clone, Copy)]
struct Fe;

impl Sensor<SensorState> for Fe {
    fn sense<'s>(&self, s: &'s SensorState) -> &'s [f64] {
        &s.fe
    }
}

fn config(learner: LearnerConfig, episodes: u32) -> AgentConfig {
    let mut c = AgentConfig::new(learner, 0.3, episodes, 2000);
    c.eval.trials = 2;
    c.eval.steps = 10;
    c.eval.schedule = EvalSchedule::At(vec![0, episodes]);
    c.discovery = Some(DiscoveryConfig {
        tolerance: 1.0,
        seed_variance: 0.1,
        rewards: GoalRewards::NAVIGATION,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: None,
        variance_rule: cluster::adaptive::VarianceRule::Eq32,
        starts: agents::DiscoveryStarts::EveryEpisode,
        initial_weights: agents::InitialWeights::Zero,
        auxiliary_learning: cluster::AuxiliaryLearning::OffPolicy,
    });
    c
}

fn run(cfg: &AgentConfig, seed: u64) -> (agents::discovery::DiscoveryOutput, Vec<usize>) {
    use Want::{DontCare, Off, On};
    let features = SensorFeatures::thesis();
    let world = DiscoveryWorld {
        env: SensorWorld::thesis(),
        features: &features,
        sensor: Fe,
        primary: FeaturePattern::new(vec![DontCare, DontCare, DontCare, On]),
        reported: vec![
            FeaturePattern::new(vec![DontCare, DontCare, DontCare, On]),
            FeaturePattern::new(vec![Off, On, Off, Off]),
        ],
    };
    let mut seen = Vec::new();
    let (out, _) =
        DiscoveryRun::run(world, cfg, Seed::root(seed), &mut |_, c| seen.push(c)).expect("run");
    (out, seen)
}

#[test]
fn a_run_finds_clusters_and_is_deterministic() {
    let cfg = config(LearnerConfig::q_lambda(0.3, 0.9, 0.9, true), 4);
    let (a, seen) = run(&cfg, 2);
    assert_eq!(a, run(&cfg, 2).0);
    assert!(a.diverged.is_none());
    assert_eq!(a.clusters.len(), 4);
    assert!(*a.clusters.last().unwrap() >= 2);
    assert_eq!(a.evals.len(), 2);
    assert_eq!(a.evals[0].returns.len(), 2);
    assert!(a.evals[0].discovered[0]);
    let steps: u32 = a.steps.iter().sum();
    assert_eq!(seen.len(), steps as usize, "observe sees every step");
    assert_eq!(a.patterns.len(), a.members.len());
}

#[test]
fn divergence_ends_the_run_as_a_typed_outcome() {
    // alpha 1 on every one of the sensor world's active features at once,
    // gamma 1, lambda 1, no cut: off-policy Q(lambda) blows up.
    let mut learner = LearnerConfig::q_lambda(1.0, 1.0, 1.0, false);
    learner.step_scaling = StepScaling::PerFeature;
    let cfg = config(learner, 200);
    let (out, _) = run(&cfg, 1);
    let d = out.diverged.expect("this setting diverges");
    assert!(d.episode < 200);
    assert!(d.message.contains("max |w|"), "{}", d.message);
    assert_eq!(out.clusters.len(), d.episode as usize + 1);
}

#[test]
fn a_discovery_run_needs_q_lambda_and_a_discovery_configuration() {
    let mut cfg = config(LearnerConfig::q_learning(0.3, 0.9), 2);
    assert!(cfg.check().is_err());
    cfg.learner = LearnerConfig::q_lambda(0.3, 0.9, 0.9, false);
    cfg.discovery = None;
    let features = SensorFeatures::thesis();
    let world = DiscoveryWorld {
        env: SensorWorld::thesis(),
        features: &features,
        sensor: Fe,
        primary: FeaturePattern::new(vec![Want::DontCare; 4]),
        reported: vec![],
    };
    let err = DiscoveryRun::run(world, &cfg, Seed::root(1), &mut |_, _| {}).err();
    assert!(matches!(err, Some(agents::AgentError::Config(_))));
}
