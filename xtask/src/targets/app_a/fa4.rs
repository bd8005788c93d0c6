//! FA.4: the x, y and heading errors over time of the robot tracking the
//! 1 m circle (thesis Fig. A.4; the runs are [`super::circle`]'s, the same
//! configurations as FA.3's, the experiment [`super::circle_target`]'s).

use std::path::Path;

use agents::stats::mean_curve;

use super::circle::Output;
use super::circle_target::{CircleFigure, Findings, Runs};
use crate::Error;
use crate::reproduce::figure::{Colour, Legend, LinePlot, Series, write_figure};
use crate::reproduce::format::sig;
use crate::reproduce::table::Table;
use crate::reproduce::{Claim, FigureRef, MdTable};
use crate::targets::common::write_series;

/// Bound on `|x_r - x_c|` and `|y_r - y_c|` after the approach, m.
pub const POSITION_BOUND_M: f64 = 0.05;
/// Bound on `|theta_r - theta_c|` after the approach, rad.
pub const HEADING_BOUND_RAD: f64 = 0.1;

/// The FA.4 target.
#[derive(Debug, Clone, Copy, Default)]
pub struct CircleErrors;

impl CircleFigure for CircleErrors {
    const ID: &'static str = "FA.4";
    const TITLE: &'static str =
        "real-time control (Fig. A.4): x, y and heading errors over time on the 1 m circle";
    const THESIS_RUNS: &'static str = "one experiment over 250 s";

    fn findings(&self, runs: &Runs<'_>, dir: &Path) -> Result<Findings, Error> {
        let settle = runs.settle_s;
        let outs = &runs.outs;
        let worst: Vec<(f64, f64, f64)> =
            outs.iter().map(|o| o.worst_errors_after(settle)).collect();
        let first = outs.first().and_then(|o| o.errors().first().copied());
        let fmt3 = |v: &[(f64, f64, f64)], k: usize| {
            v.iter()
                .map(|e| sig([e.0, e.1, e.2][k], 3))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut comparison = MdTable::new(
            "Fig. A.4, the thesis's reading beside ours (errors of the true posture).",
            &["quantity", "thesis", "ours"],
        );
        comparison.push(vec![
            "errors at t = 0 (x, y, heading)".into(),
            "read off the figure: x about 1, heading about 1.5 (the axis spans -1 to 2)".into(),
            first.map_or("none".into(), posture_errors),
        ]);
        comparison.push(vec![
            "convergence".into(),
            "all three decay to about 0 early and stay there until 250 s".into(),
            format!(
                "distance below 5 cm from {} s on (per run)",
                runs.settled_within(0.05)
            ),
        ]);
        comparison.push(vec![
            format!("largest |x|, |y| (m), |heading| (rad) error after {settle} s, per run"),
            "not given".into(),
            format!(
                "x {}; y {}; heading {}",
                fmt3(&worst, 0),
                fmt3(&worst, 1),
                fmt3(&worst, 2)
            ),
        ]);
        let held = !worst.is_empty()
            && worst.iter().all(|e| {
                e.0 < POSITION_BOUND_M && e.1 < POSITION_BOUND_M && e.2 < HEADING_BOUND_RAD
            });
        let start_ok = first.is_some_and(|e| {
            (e.0 - 1.0).abs() < 0.05
                && e.1.abs() < 0.05
                && (e.2 - std::f64::consts::FRAC_PI_2).abs() < 0.1
        });
        let claims = vec![
            Claim::new(
                "Fig. A.4: the errors x_r - x_c, y_r - y_c and theta_r - theta_c converge to zero (the closed loop is asymptotically stable, V is a Lyapunov function)",
                format!(
                    "after the approach ({settle} s), in every run |x| and |y| errors stay below {POSITION_BOUND_M} m and the heading error below {HEADING_BOUND_RAD} rad (sensor noise and the EKF's drift keep them from reaching 0 exactly)"
                ),
                held,
                format!(
                    "largest after {settle} s: x {}; y {}; heading {}",
                    fmt3(&worst, 0),
                    fmt3(&worst, 1),
                    fmt3(&worst, 2)
                ),
            ),
            Claim::new(
                "Fig. A.4: the run starts with an x error of about 1 and a heading error of about 1.5",
                "run 0's first sample has x error 1 +- 0.05 m, y error 0 +- 0.05 m and heading error pi/2 +- 0.1 rad",
                start_ok,
                first.map_or("no sample".into(), posture_errors),
            ),
        ];
        Ok(Findings {
            comparison,
            claims,
            figure: errors_figure(outs, dir)?,
            files: error_series(Self::ID, outs, dir)?,
        })
    }
}

/// `x m, y m, heading rad` of one sample's errors.
fn posture_errors(e: (f64, f64, f64)) -> String {
    format!("{} m, {} m, {} rad", sig(e.0, 3), sig(e.1, 3), sig(e.2, 3))
}

fn errors_figure(outs: &[&Output], dir: &Path) -> Result<FigureRef, Error> {
    let mut run0 = Vec::new();
    if let Some(o) = outs.first() {
        let e = o.errors();
        for (k, name) in ["error in x (m)", "error in y (m)", "error in theta (rad)"]
            .iter()
            .enumerate()
        {
            run0.push(Series::line(
                *name,
                o.t_s.iter().zip(&e).map(|(&t, e)| (t, [e.0, e.1, e.2][k])),
                Colour::Palette(k),
            ));
        }
    }
    let distances: Vec<Vec<f64>> = outs.iter().map(|o| o.distances()).collect();
    let t = outs.first().map_or(&[][..], |o| o.t_s.as_slice());
    let mean_d: Vec<(f64, f64)> = t
        .iter()
        .copied()
        .zip(mean_curve(&distances))
        .filter(|&(t, _)| t > 0.0)
        .map(|(t, d)| (t, d.max(1e-4).log10()))
        .collect();
    let panels = [
        LinePlot::new("run 0", "time (s)", "error", run0).legend_at(Legend::UpperRight),
        LinePlot::new(
            "all runs",
            "time (s)",
            "log10 mean distance to the reference (m)",
            vec![Series::line(
                "log10 mean distance",
                mean_d,
                Colour::Palette(3),
            )],
        )
        .legend_at(Legend::UpperRight),
    ];
    write_figure(
        dir,
        "fig_a4.svg",
        "Fig. A.4 (ours): x_r - x_c, y_r - y_c and theta_r - theta_c of run 0 over time, and the mean distance to the reference over all runs (log scale). Thesis: the errors start at about 1 (x) and 1.5 (heading) and decay to about 0",
        &panels,
        (520, 380),
    )
}

fn error_series(target: &str, outs: &[&Output], dir: &Path) -> Result<Vec<String>, Error> {
    let Some(o) = outs.first() else {
        return Ok(vec![]);
    };
    let e = o.errors();
    let cols = vec![
        ("t_s".to_string(), o.t_s.clone()),
        ("x_error_m".into(), e.iter().map(|e| e.0).collect()),
        ("y_error_m".into(), e.iter().map(|e| e.1).collect()),
        ("heading_error_rad".into(), e.iter().map(|e| e.2).collect()),
        ("ekf_position_error_m".into(), o.ekf_errors()),
    ];
    write_series(target, dir, "errors_run0", Table::from_named_columns(&cols))
}
