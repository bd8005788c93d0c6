//! What the ch. 4 reports compute alike for the learners (or agents) of a
//! run: each learner's learning curve and replay updates, averaged over
//! runs, and their columns and lines.

use agents::stats::{mean, mean_curve};

use crate::reproduce::figure::{Colour, Series, xy};

/// The runs of one configuration: per run, `returns[learner][k]` (the
/// learner's g_k at the k-th evaluation) and `updates[learner]` (its replay
/// updates).
pub struct LearnerRuns<'a> {
    /// Per run, the returns of each learner.
    pub returns: Vec<&'a [Vec<f64>]>,
    /// Per run, the replay updates of each learner.
    pub updates: Vec<&'a [u64]>,
}

impl LearnerRuns<'_> {
    /// Whether every run has `learners` learners' returns and updates.
    pub fn all_have(&self, learners: usize) -> bool {
        self.returns.iter().all(|r| r.len() == learners)
            && self.updates.iter().all(|u| u.len() == learners)
    }

    /// Per learner, its mean learning curve over the runs (truncated to the
    /// shortest run).
    pub fn mean_curves(&self, learners: usize) -> Vec<Vec<f64>> {
        (0..learners)
            .map(|i| {
                let runs: Vec<Vec<f64>> = self.returns.iter().map(|r| r[i].clone()).collect();
                mean_curve(&runs)
            })
            .collect()
    }

    /// Per learner, its mean replay updates per run.
    pub fn mean_updates(&self, learners: usize) -> Vec<f64> {
        (0..learners)
            .map(|i| mean(self.updates.iter().map(|u| u[i] as f64)))
            .collect()
    }
}

/// A learner's name as a column name: spaces become underscores.
pub fn column_name(learner: &str) -> String {
    learner.replace(' ', "_")
}

/// One line per learner: `curves[i]` against `xs`, labelled `names[i]`, in
/// the palette's i-th colour.
pub fn learner_lines(names: &[String], curves: &[Vec<f64>], xs: &[f64]) -> Vec<Series> {
    names
        .iter()
        .zip(curves)
        .enumerate()
        .map(|(i, (name, curve))| Series::line(name.clone(), xy(xs, curve), Colour::Palette(i)))
        .collect()
}
