//! The reproduce harness with cells whose configuration is an
//! [`AgentConfig`]: the cache key is the whole configuration (changing any
//! hyperparameter recomputes the cell), and results are byte-identical for
//! `--jobs 1`, `--jobs 2`, and a run killed with SIGKILL and resumed.
//!
//! The kill test runs the harness in a child process: this test binary
//! re-executes itself with only the `worker` test selected and the
//! worker's arguments in the environment.

use std::num::NonZeroUsize;
use std::path::Path;

mod common;
use common::{snapshot_where, visible};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use agents::secondary::{SecondaryRun, TwoTasks};
use agents::{
    AgentConfig, BudgetRule, DiscoveryConfig, EvalSchedule, LearnerConfig, ReplayConfig,
    ReplayLearnerConfig,
};
use cluster::discovery::GoalRule;
use replay::ReplayOrder;
use rl_core::prelude::*;
use serde_json::Value;
use xtask::Error;
use xtask::reproduce::{
    CellOutput, CellSpec, Claim, MdTable, Mode, Options, ReportSection, Target, run,
};

/// A configuration that uses every part of [`AgentConfig`]: Q(lambda)
/// traces, every replay strategy and budget rule, the author's reading's
/// fields (written only when they differ from the thesis's, so they are
/// set here to non-thesis values), and Algorithm 2's settings (the run below ignores the traces and the discovery settings;
/// the cache must not).
fn full_config(episodes: u32) -> AgentConfig {
    let mut c = AgentConfig::new(
        LearnerConfig::q_lambda(0.3, 0.9, 0.9, false),
        0.2,
        episodes,
        40,
    );
    c.eval.trials = 3;
    c.eval.steps = 10;
    c.eval.schedule = EvalSchedule::Every(1);
    c.replay = vec![
        ReplayLearnerConfig {
            name: "ts".into(),
            strategy: ReplayConfig::sequences(20, 20, 4, ReplayOrder::Forward),
            budget: BudgetRule::Exhaust,
        },
        ReplayLearnerConfig {
            name: "uniform".into(),
            strategy: ReplayConfig::uniform(100),
            budget: BudgetRule::Updates(9),
        },
        ReplayLearnerConfig {
            name: "prioritized".into(),
            strategy: ReplayConfig::prioritized(100),
            budget: BudgetRule::SameAs(1),
        },
        ReplayLearnerConfig {
            name: "none".into(),
            strategy: ReplayConfig::None,
            budget: BudgetRule::Updates(0),
        },
        // The author's reading's strategies (issue 9).
        ReplayLearnerConfig {
            name: "published uniform".into(),
            strategy: ReplayConfig::RandomEviction {
                capacity: 50,
                sampling: replay::Sampling::Uniform,
                per_step: agents::StepReplay::Bernoulli { tries: 4, p: 0.5 },
            },
            budget: BudgetRule::TopUp(30),
        },
        ReplayLearnerConfig {
            name: "published sequences".into(),
            strategy: ReplayConfig::StepSequences(replay::StepSequenceParams {
                m_b: 20,
                m_t: 30,
                keep: 5,
                tau: 1.0,
                high_reward: 100.0,
                sources: replay::Sources::OldestOnly,
            }),
            budget: BudgetRule::Updates(0),
        },
    ];
    c.bootstrap_at_goal = true;
    c.discovery = Some(DiscoveryConfig {
        tolerance: 1.0,
        seed_variance: 0.1,
        rewards: GoalRewards::NAVIGATION,
        goal_rule: GoalRule::RoundedCentroid,
        max_auxiliary: None,
        variance_rule: cluster::adaptive::VarianceRule::PublishedSqrt,
        starts: agents::DiscoveryStarts::FixedPerRun,
        initial_weights: agents::InitialWeights::PUBLISHED,
        auxiliary_learning: cluster::AuxiliaryLearning::Frozen,
    });
    c
}

/// A target of agent cells: `cells` cells, cell 0 with `config`, the rest
/// with `full_config(episodes)`; each runs the ch. 4 secondary-task
/// experiment on a corridor, and sleeps `sleep_ms` so a kill lands mid-run.
struct AgentCells {
    config: AgentConfig,
    cells: u32,
    episodes: u32,
    sleep_ms: u64,
}

impl Target for AgentCells {
    fn id(&self) -> &'static str {
        "A0.1"
    }
    fn title(&self) -> &'static str {
        "agent cells"
    }
    fn cells(&self, _mode: Mode) -> Result<Vec<CellSpec>, Error> {
        (0..self.cells)
            .map(|i| {
                let c = if i == 0 {
                    self.config.clone()
                } else {
                    full_config(self.episodes)
                };
                CellSpec::new(format!("run={i}"), &c)
            })
            .collect()
    }
    fn run_cell(&self, cell: &CellSpec, seed: Seed) -> Result<CellOutput, Error> {
        let cfg: AgentConfig = cell.config_as()?;
        std::thread::sleep(Duration::from_millis(self.sleep_ms));
        let fail = |e: agents::AgentError| Error::Cell {
            target: self.id().into(),
            cell: cell.id.clone(),
            message: e.to_string(),
        };
        let features = Tabular::new(8).map_err(|e| fail(e.into()))?;
        let b = GoalTask::new(|s: &usize| *s == 7, GoalRewards::NAVIGATION);
        let t = GoalTask::new(|s: &usize| *s == 0, GoalRewards::NAVIGATION);
        let env = Corridor::new(8).map_err(|e| fail(e.into()))?.with_start(4);
        let setup = TwoTasks {
            features: &features,
            primary: &b,
            secondary: &t,
            replay_state: |s: &usize| *s,
        };
        let out = SecondaryRun::new(env, setup, &cfg, seed)
            .and_then(|r| r.run())
            .map_err(fail)?;
        serde_json::to_value(out).map_err(|e| Error::json("agent cell", e))
    }
    fn report(
        &self,
        _mode: Mode,
        cells: &[(CellSpec, CellOutput)],
        _out_dir: &Path,
    ) -> Result<ReportSection, Error> {
        let steps: u64 = cells.iter().filter_map(|(_, o)| o["steps"].as_u64()).sum();
        Ok(ReportSection {
            id: self.id().into(),
            title: self.title().into(),
            computed: format!("{steps} behaviour steps"),
            runs: format!("{} cells", cells.len()),
            comparison: MdTable::new("", &["q"]),
            tables: vec![],
            claims: vec![Claim::new(
                "the agents acted",
                "steps > 0",
                steps > 0,
                steps.to_string(),
            )],
            figures: vec![],
            files: vec![],
        })
    }
}

fn options(out: &Path, jobs: usize) -> Options {
    Options {
        mode: Mode::Quick,
        only: vec![],
        jobs: NonZeroUsize::new(jobs).expect("jobs > 0"),
        seed: 5,
        out: out.to_path_buf(),
        summary: None,
        quiet: true,
        shard: None,
        reading: xtask::reproduce::Readings::Both,
    }
}

/// Every leaf of `v` (numbers, bools, strings, nulls), as JSON pointers.
fn leaves(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                leaves(x, format!("{at}/{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                leaves(x, format!("{at}/{i}"), out);
            }
        }
        _ => out.push(at),
    }
}

/// Candidate changes of one leaf, most natural first.
fn candidates(v: &Value) -> Vec<Value> {
    let alternative = |s: &str| -> Option<Value> {
        Some(match s {
            "PerFeature" => "ByActiveCount".into(),
            "ByActiveCount" => "PerFeature".into(),
            "Forward" => "Backward".into(),
            "Backward" => "Forward".into(),
            "RoundedCentroid" => "Member".into(),
            "Member" => "RoundedCentroid".into(),
            "Exhaust" => serde_json::json!({ "Updates": 5 }),
            "Uniform" => "FixedPriority".into(),
            "FixedPriority" => "Uniform".into(),
            "OldestOnly" => "All".into(),
            "All" => "OldestOnly".into(),
            "PublishedSqrt" => "Eq32".into(),
            "FixedPerRun" => "EveryEpisode".into(),
            "Frozen" => "OffPolicy".into(),
            "None" => serde_json::json!({ "Uniform": { "capacity": 10, "batch": 2 } }),
            _ => return None,
        })
    };
    match v {
        Value::Bool(b) => vec![Value::Bool(!b)],
        Value::Null => vec![serde_json::json!(3)],
        Value::String(s) => alternative(s)
            .into_iter()
            .chain([Value::String(format!("{s}-changed"))])
            .collect(),
        Value::Number(n) => match (n.as_u64(), n.as_f64()) {
            (Some(u), _) => [u + 1, u.saturating_sub(1)]
                .into_iter()
                .filter(|&x| x != u)
                .map(|x| serde_json::json!(x))
                .collect(),
            (None, Some(f)) => vec![
                serde_json::json!(f * 0.5 + 0.01),
                serde_json::json!(f * 2.0),
            ],
            _ => vec![],
        },
        _ => vec![],
    }
}

/// Every leaf of the configuration changed in turn, to a value that still
/// checks: the cell with the changed configuration (and only it) is
/// recomputed.
#[test]
fn changing_any_hyperparameter_recomputes_the_cell() {
    let base = full_config(3);
    let json = serde_json::to_value(&base).expect("json");
    let mut paths = Vec::new();
    leaves(&json, String::new(), &mut paths);
    assert!(paths.len() >= 40, "only {} leaves", paths.len());
    let dir = tempfile::tempdir().expect("tempdir");
    let target = |config: AgentConfig| -> Vec<Box<dyn Target>> {
        vec![Box::new(AgentCells {
            config,
            cells: 2,
            episodes: 3,
            sleep_ms: 0,
        })]
    };
    run(&target(base.clone()), &options(dir.path(), 1)).expect("first run");
    let again = run(&target(base.clone()), &options(dir.path(), 1)).expect("rerun");
    assert_eq!(again.stats.reused.len(), 2, "an unchanged cell is reused");
    let mut changed = 0;
    for path in &paths {
        let old = json.pointer(path).expect("leaf").clone();
        let Some(config) = candidates(&old).into_iter().find_map(|new| {
            let mut j = json.clone();
            *j.pointer_mut(path).expect("leaf") = new;
            serde_json::from_value::<AgentConfig>(j)
                .ok()
                .filter(|c| c.check().is_ok() && *c != base)
        }) else {
            panic!("no valid change found for {path} = {old}");
        };
        let outcome =
            run(&target(config), &options(dir.path(), 1)).unwrap_or_else(|e| panic!("{path}: {e}"));
        assert_eq!(
            outcome.stats.stale,
            ["A0.1/run=0"],
            "changing {path} must recompute the cell"
        );
        assert_eq!(outcome.stats.reused, ["A0.1/run=1"], "{path}");
        changed += 1;
    }
    assert_eq!(changed, paths.len());
}

const WORKER_OUT: &str = "XTASK_AGENT_CELLS_WORKER_OUT";
const WORKER_JOBS: &str = "XTASK_AGENT_CELLS_WORKER_JOBS";
const CELLS: u32 = 16;

fn slow_registry() -> Vec<Box<dyn Target>> {
    vec![Box::new(AgentCells {
        config: full_config(30),
        cells: CELLS,
        episodes: 30,
        sleep_ms: 150,
    })]
}

/// Not a check on its own: the child process of
/// [`jobs_and_a_killed_and_resumed_run_give_identical_files`]. Does nothing
/// unless the worker's environment is set.
#[test]
fn worker() {
    let (Ok(out), Ok(jobs)) = (std::env::var(WORKER_OUT), std::env::var(WORKER_JOBS)) else {
        return;
    };
    let jobs = jobs.parse().expect("jobs");
    run(&slow_registry(), &options(Path::new(&out), jobs)).expect("worker run");
}

fn worker_command(out: &Path, jobs: usize) -> Command {
    let mut c = Command::new(std::env::current_exe().expect("test binary"));
    c.args(["--exact", "worker", "--test-threads=1"])
        .env(WORKER_OUT, out)
        .env(WORKER_JOBS, jobs.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

fn cell_files(out: &Path) -> usize {
    std::fs::read_dir(out.join("cells/A0.1/quick"))
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| !e.file_name().to_string_lossy().starts_with('.'))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn jobs_and_a_killed_and_resumed_run_give_identical_files() {
    let (one, two, killed) = (
        tempfile::tempdir().expect("tempdir"),
        tempfile::tempdir().expect("tempdir"),
        tempfile::tempdir().expect("tempdir"),
    );
    for (dir, jobs) in [(one.path(), 1), (two.path(), 2)] {
        let status = worker_command(dir, jobs).status().expect("spawn");
        assert!(status.success(), "worker --jobs {jobs} failed");
    }
    // Kill -9 once a few cells are stored, then resume.
    let mut child = worker_command(killed.path(), 2).spawn().expect("spawn");
    let deadline = Instant::now() + Duration::from_secs(120);
    while cell_files(killed.path()) < 4 {
        assert!(Instant::now() < deadline, "no cells written in time");
        assert!(
            child.try_wait().expect("try_wait").is_none(),
            "the worker ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    child.wait().expect("wait");
    let stored = cell_files(killed.path());
    assert!(
        stored < CELLS as usize && !killed.path().join("report.md").exists(),
        "the kill came too late to test a resume ({stored} cells stored)"
    );
    let status = worker_command(killed.path(), 2).status().expect("spawn");
    assert!(status.success(), "resumed worker failed");
    let litter: Vec<_> = std::fs::read_dir(killed.path().join("cells/A0.1/quick"))
        .expect("cells")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .map(|e| e.file_name())
        .collect();
    assert!(
        litter.is_empty(),
        "temporaries left after the resume: {litter:?}"
    );

    let a = snapshot_where(one.path(), &visible);
    assert_eq!(
        a.keys().filter(|p| p.starts_with("cells")).count(),
        CELLS as usize
    );
    assert!(a.contains_key(Path::new("report.md")));
    assert_eq!(
        a,
        snapshot_where(two.path(), &visible),
        "--jobs 1 and --jobs 2 differ"
    );
    assert_eq!(
        a,
        snapshot_where(killed.path(), &visible),
        "a killed and resumed run differs from an uninterrupted one"
    );
}
