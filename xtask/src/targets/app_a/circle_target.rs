//! The experiment FA.3 and FA.4 both are: the same cells and runs (those of
//! [`super::circle`]), the same paragraph on what was computed and the same
//! frame of the report section. What tells them apart (id, title, the
//! thesis's runs, the comparison, claims, figure and series) is a
//! [`CircleFigure`]; every [`CircleFigure`] is an [`Experiment`].

use std::path::Path;

use rl_core::seed::Seed;

use super::circle::{self, Cell, Output, runs};
use super::shared::RunError;
use crate::Error;
use crate::reproduce::format::sig;
use crate::reproduce::{Claim, FigureRef, MdTable, Mode, ReportSection};
use crate::targets::common::{Done, Experiment};

/// The finished circle runs a [`CircleFigure`] reports on.
#[derive(Debug, Clone)]
pub struct Runs<'a> {
    /// The approach after which errors are judged, s (run 0's
    /// [`circle::Config::settle_s`]; 40 with no runs).
    pub settle_s: f64,
    /// The outputs, in grid order.
    pub outs: Vec<&'a Output>,
}

impl<'a> Runs<'a> {
    /// The runs among `done`.
    pub fn new(done: &'a [(Cell, Output)]) -> Self {
        Runs {
            settle_s: done.first().map_or(40.0, |(c, _)| c.config.settle_s),
            outs: done.iter().map(|(_, o)| o).collect(),
        }
    }

    /// Per run, the time from which the true distance to the reference
    /// stays below `tol` m (`never` for a run where it does not), joined
    /// with commas.
    pub fn settled_within(&self, tol: f64) -> String {
        self.outs
            .iter()
            .map(|o| o.settled_within(tol).map_or("never".into(), |t| sig(t, 3)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// What a [`CircleFigure`] adds to its report section.
#[derive(Debug)]
pub struct Findings {
    /// The thesis's reading beside ours.
    pub comparison: MdTable,
    /// The claims and their verdicts.
    pub claims: Vec<Claim>,
    /// The figure.
    pub figure: FigureRef,
    /// The data files written.
    pub files: Vec<String>,
}

/// One of the two circle targets (FA.3: the path; FA.4: the errors over
/// time), read off the same runs.
pub trait CircleFigure: Sync {
    /// The target's id ([`Experiment::id`]).
    const ID: &'static str;
    /// The target's title ([`Experiment::title`]).
    const TITLE: &'static str;
    /// What the thesis ran, for the section's runs line.
    const THESIS_RUNS: &'static str;

    /// The comparison and claims from `runs`, writing the figure and then
    /// the series into `dir`.
    fn findings(&self, runs: &Runs<'_>, dir: &Path) -> Result<Findings, Error>;
}

impl<F: CircleFigure> Experiment for F {
    type Cell = Cell;
    type Output = Output;
    type RunError = RunError;

    fn id(&self) -> &'static str {
        F::ID
    }

    fn title(&self) -> &'static str {
        F::TITLE
    }

    fn grid(&self, mode: Mode) -> Vec<(String, Cell)> {
        circle::grid(mode)
    }

    fn run(&self, cell: &Cell, seed: Seed) -> Result<Output, RunError> {
        circle::run(&cell.config, seed)
    }

    fn section(&self, mode: Mode, done: &[Done<Self>], dir: &Path) -> Result<ReportSection, Error> {
        let found = self.findings(&Runs::new(done), dir)?;
        Ok(ReportSection {
            id: F::ID.into(),
            title: F::TITLE.into(),
            computed: computed(),
            runs: format!(
                "{} runs of {} s (thesis: {})",
                runs(mode),
                done.first().map_or(0.0, |(c, _)| c.config.seconds),
                F::THESIS_RUNS
            ),
            comparison: found.comparison,
            tables: vec![],
            claims: found.claims,
            figures: vec![found.figure],
            files: found.files,
        })
    }
}

/// What FA.3 and FA.4 compute.
pub fn computed() -> String {
    "One simulated EvoBot (`evobot_sim::evobot`, 3 m arena, packets every 50-100 ms) through `evobot_drive::SimBackend`, driven by `evobot_control::controller::TrackingController`: the EKF (author's server constants) on the robot's packets, and the Kanayama controller of eq. A.3 (kx = 4, ky = 9, ktheta = 3 from the author's `trajectory_controller.m`, l = 0.098 m, treads saturated at 0.15 m/s turn first) every 50 ms on the robot's own clock. The reference is the circle of radius 1 m around the origin at 0.1 rad/s starting at (1, 0) (`reference_trajectory.m`), sampled every 0.1 s with numerical reference velocities; the robot starts at (0, 0, 0) at the circle's centre, so the initial errors are x 1 m and heading pi/2. The robot stands until its filter has two packets (`evobot_drive::hold`). Errors are the reference posture minus the true posture (world frame, heading wrapped), sampled every 0.5 s.".into()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::targets::app_a::fa3::CirclePath;
    use crate::targets::app_a::fa4::CircleErrors;

    /// A run whose true distance to the reference is `d[k]` at `0.5 k` s.
    fn output(d: &[f64]) -> Output {
        Output {
            t_s: (0..d.len()).map(|k| 0.5 * k as f64).collect(),
            reference: d.iter().map(|&d| (d, 0.0, 0.0)).collect(),
            truth: vec![(0.0, 0.0, 0.0); d.len()],
            ekf: vec![(0.0, 0.0); d.len()],
            blocked_ticks: 0,
        }
    }

    #[test]
    fn settling_times_are_listed_per_run_with_never_for_a_run_that_leaves() {
        let (a, b) = (output(&[1.0, 0.01, 0.02]), output(&[0.01, 1.0, 0.2]));
        let runs = Runs {
            settle_s: 40.0,
            outs: vec![&a, &b],
        };
        assert_eq!(runs.settled_within(0.05), "0.500, never");
        assert_eq!(runs.settled_within(2.0), "0, 0");
        assert_eq!(Runs::new(&[]).settled_within(0.05), "");
        assert_eq!(Runs::new(&[]).settle_s, 40.0);
    }

    #[test]
    fn both_circle_targets_run_the_same_cells_under_their_own_ids() {
        for mode in [Mode::Quick, Mode::Full] {
            let path = Experiment::grid(&CirclePath, mode);
            let errors = Experiment::grid(&CircleErrors, mode);
            assert_eq!(path.len(), runs(mode) as usize);
            assert_eq!(
                serde_json::to_string(&path).unwrap(),
                serde_json::to_string(&errors).unwrap()
            );
        }
        assert_ne!(Experiment::id(&CirclePath), Experiment::id(&CircleErrors));
        assert_ne!(
            Experiment::title(&CirclePath),
            Experiment::title(&CircleErrors)
        );
    }
}
