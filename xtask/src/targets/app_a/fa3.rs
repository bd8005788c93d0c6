//! FA.3: the driven path of the robot tracking the 1 m circle from the
//! posture (0, 0, 0) (thesis Fig. A.3; the runs are [`super::circle`]'s,
//! the experiment [`super::circle_target`]'s).

use std::path::Path;

use agents::stats::mean;

use super::circle::Output;
use super::circle_target::{CircleFigure, Findings, Runs};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable};
use crate::targets::common::write_series;

/// Bound on the RMS true tracking error after the approach, m.
pub const RMS_BOUND_M: f64 = 0.03;
/// Bound on the largest true tracking error after the approach, m.
pub const MAX_BOUND_M: f64 = 0.06;

/// The FA.3 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct CirclePath;

impl CircleFigure for CirclePath {
    const ID: &'static str = "FA.3";
    const TITLE: &'static str =
        "real-time control (Fig. A.3): the path of the robot tracking a 1 m circle from (0, 0, 0)";
    const THESIS_RUNS: &'static str = "one experiment, 250 s in Fig. A.4";

    fn findings(&self, runs: &Runs<'_>, dir: &Path) -> Result<Findings, Error> {
        let settle = runs.settle_s;
        let outs = &runs.outs;
        let track: Vec<(f64, f64)> = outs.iter().map(|o| o.tracking_after(settle)).collect();
        let ekf_max: Vec<f64> = outs
            .iter()
            .map(|o| o.ekf_errors().into_iter().fold(0.0, f64::max))
            .collect();
        let rms_mean = mean(track.iter().map(|t| t.0));
        let worst = track.iter().map(|t| t.1).fold(0.0, f64::max);
        let blocked: u32 = outs.iter().map(|o| o.blocked_ticks).sum();
        let mut comparison = MdTable::new(
            "Fig. A.3, the thesis's reading beside ours (true positions of the simulated robot).",
            &["quantity", "thesis", "ours"],
        );
        comparison.push(vec![
            "driven path".into(),
            "from (0, 0) the robot joins the 1 m reference circle and stays on it (no numbers given)".into(),
            format!(
                "within 5 cm of the reference from {} s on (per run)",
                runs.settled_within(0.05)
            ),
        ]);
        comparison.push(vec![
            format!("RMS / largest distance to the reference after {settle} s (m)"),
            "not given".into(),
            format!(
                "{} / {} (mean RMS, worst run's largest)",
                sig(rms_mean, 3),
                sig(worst, 3)
            ),
        ]);
        comparison.push(vec![
            "largest EKF position error (m)".into(),
            "not given".into(),
            sig(ekf_max.iter().copied().fold(0.0, f64::max), 3),
        ]);
        let claims = vec![Claim::new(
            "Fig. A.3: the robot follows the reference trajectory (a circle of radius 1 m from the initial posture (0, 0, 0))",
            format!(
                "after the approach ({settle} s), in every run the RMS true distance to the reference is below {RMS_BOUND_M} m and the largest below {MAX_BOUND_M} m, and the robot never touches a wall"
            ),
            !track.is_empty()
                && track.iter().all(|t| t.0 < RMS_BOUND_M && t.1 < MAX_BOUND_M)
                && blocked == 0,
            format!(
                "RMS per run {}; largest {}; blocked ticks {blocked}",
                track
                    .iter()
                    .map(|t| sig(t.0, 3))
                    .collect::<Vec<_>>()
                    .join(", "),
                track
                    .iter()
                    .map(|t| sig(t.1, 3))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )];
        Ok(Findings {
            comparison,
            claims,
            figure: path_figure(outs, dir)?,
            files: path_series(Self::ID, outs, dir)?,
        })
    }
}

fn path_figure(outs: &[&Output], dir: &Path) -> Result<FigureRef, Error> {
    let mut series = Vec::new();
    if let Some(o) = outs.first() {
        series.push(Series::line(
            "reference trajectory",
            o.reference.iter().map(|r| (r.0, r.1)),
            Colour::Palette(0),
        ));
        series.push(Series::line(
            "current position (true)",
            o.truth.iter().map(|c| (c.0, c.1)),
            Colour::Palette(3),
        ));
        series.push(Series::line(
            "EKF estimate",
            o.ekf.iter().copied(),
            Colour::Palette(2),
        ));
    }
    let plot = LinePlot::new("run 0", "x (m)", "y (m)", series).legend_at(Legend::UpperRight);
    write_figure(
        dir,
        "fig_a3.svg",
        "Fig. A.3 (ours): the reference circle (blue) and the path the robot drove from (0, 0, 0), run 0. Thesis: the robot converges onto the circle and follows it",
        &[plot],
        (560, 520),
    )
}

fn path_series(target: &str, outs: &[&Output], dir: &Path) -> Result<Vec<String>, Error> {
    let Some(o) = outs.first() else {
        return Ok(vec![]);
    };
    let col = |f: &dyn Fn(usize) -> f64| (0..o.t_s.len()).map(f).collect::<Vec<f64>>();
    let cols = vec![
        ("t_s".to_string(), o.t_s.clone()),
        ("x_ref_m".into(), col(&|k| o.reference[k].0)),
        ("y_ref_m".into(), col(&|k| o.reference[k].1)),
        ("x_true_m".into(), col(&|k| o.truth[k].0)),
        ("y_true_m".into(), col(&|k| o.truth[k].1)),
        ("x_ekf_m".into(), col(&|k| o.ekf[k].0)),
        ("y_ekf_m".into(), col(&|k| o.ekf[k].1)),
    ];
    write_series(target, dir, "path_run0", Table::from_named_columns(&cols))
}
