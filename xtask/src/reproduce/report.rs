//! The report: one section per target, rendered as Markdown and JSON.
//!
//! Both renderings depend only on the sections (no times, no absolute
//! paths), so a resumed run writes the same bytes as an uninterrupted one.

use std::fmt::{self, Write as _};

use serde::Serialize;

use super::Mode;
use crate::Error;

/// Whether a claim of the thesis held in our run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum Verdict {
    /// Our numbers satisfy the criterion.
    Held,
    /// They do not.
    NotHeld,
}

impl Verdict {
    /// `Held` if `ok`.
    pub fn from_bool(ok: bool) -> Self {
        if ok { Verdict::Held } else { Verdict::NotHeld }
    }
}

impl fmt::Display for Verdict {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Verdict::Held => "HELD",
            Verdict::NotHeld => "NOT HELD",
        })
    }
}

/// A qualitative claim of the thesis and how our run judged it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Claim {
    /// The claim, in the thesis's words where possible.
    pub statement: String,
    /// The test applied to our numbers.
    pub criterion: String,
    /// The outcome of the test.
    pub verdict: Verdict,
    /// The measured quantities the verdict rests on.
    pub evidence: String,
}

impl Claim {
    /// A claim whose verdict is `held`.
    pub fn new(
        statement: impl Into<String>,
        criterion: impl Into<String>,
        held: bool,
        evidence: impl Into<String>,
    ) -> Self {
        Claim {
            statement: statement.into(),
            criterion: criterion.into(),
            verdict: Verdict::from_bool(held),
            evidence: evidence.into(),
        }
    }
}

/// A table of text cells for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MdTable {
    /// Text above the table.
    pub caption: String,
    /// Column headers.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<String>>,
}

impl MdTable {
    /// An empty table with these column headers.
    pub fn new(caption: impl Into<String>, header: &[impl AsRef<str>]) -> Self {
        MdTable {
            caption: caption.into(),
            header: header.iter().map(|h| h.as_ref().to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row.
    pub fn push(&mut self, row: Vec<String>) {
        self.rows.push(row);
    }

    fn render(&self, md: &mut String) {
        let line = |cells: &[String]| {
            let escaped: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
            format!("| {} |\n", escaped.join(" | "))
        };
        if !self.caption.is_empty() {
            let _ = writeln!(md, "{}\n", self.caption);
        }
        md.push_str(&line(&self.header));
        md.push_str(&format!("|{}\n", "---|".repeat(self.header.len())));
        for row in &self.rows {
            md.push_str(&line(row));
        }
        md.push('\n');
    }
}

/// The [`Error::Report`] of target `target` for `message`, as a closure for
/// `map_err`.
pub fn report_error(target: &str) -> impl Fn(String) -> Error + '_ {
    move |message| Error::Report {
        target: target.to_string(),
        message,
    }
}

/// A figure file of a section, relative to the target's directory.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureRef {
    /// File name inside `<out>/<target>/`.
    pub file: String,
    /// What it shows.
    pub caption: String,
}

/// What a target contributes to the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReportSection {
    /// The target's id.
    pub id: String,
    /// The target's title.
    pub title: String,
    /// What was computed, in a paragraph of Markdown.
    pub computed: String,
    /// How many runs (or evaluations) our numbers rest on.
    pub runs: String,
    /// The thesis's numbers beside ours.
    pub comparison: MdTable,
    /// Further tables.
    pub tables: Vec<MdTable>,
    /// The thesis's qualitative claims and their verdicts.
    pub claims: Vec<Claim>,
    /// Figures, in `<out>/<id>/`.
    pub figures: Vec<FigureRef>,
    /// Data files (CSV, JSON) in `<out>/<id>/`.
    pub files: Vec<String>,
}

impl ReportSection {
    /// How many claims held.
    pub fn claims_held(&self) -> usize {
        self.claims
            .iter()
            .filter(|c| c.verdict == Verdict::Held)
            .count()
    }
}

/// Facts about the run as a whole.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Header {
    /// The mode of every cell.
    pub mode: Mode,
    /// The root seed.
    pub seed: u64,
}

/// How the Markdown report refers to figures and data files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Links<'a> {
    /// Links relative to the report's own directory (`<out>/report.md`).
    Relative,
    /// A copy kept elsewhere (the checked-in summary): figures and data are
    /// named by their path under the output directory, as plain text, since
    /// they are not beside the copy.
    Detached {
        /// The output directory as the user passed it, e.g. `results`.
        out: &'a str,
    },
}

/// The Markdown report.
pub fn render_markdown(header: &Header, sections: &[ReportSection], links: Links<'_>) -> String {
    let mut md = String::new();
    md.push_str("# Reproduction report\n\n");
    let _ = writeln!(
        md,
        "Generated by `cargo xtask reproduce --{}` with root seed {}. Every cell's seed is \
         `Seed::root({}).child(target).child(cell)`, so these numbers do not depend on the \
         number of worker threads. {}\n",
        header.mode,
        header.seed,
        header.seed,
        match links {
            Links::Relative =>
                "Figures and data files are relative to this file's directory.".to_string(),
            Links::Detached { out } => format!(
                "Figures and data files are written by the run under `{out}/` and are not checked in."
            ),
        }
    );
    let mut overview = MdTable::new("", &["target", "title", "claims held", "runs"]);
    for s in sections {
        overview.push(vec![
            format!("[{}](#{})", s.id, anchor(s)),
            s.title.clone(),
            format!("{}/{}", s.claims_held(), s.claims.len()),
            s.runs.clone(),
        ]);
    }
    overview.render(&mut md);

    for s in sections {
        let _ = writeln!(md, "## {} {}\n", s.id, s.title);
        let _ = writeln!(md, "**What was computed.** {}\n", s.computed);
        let _ = writeln!(md, "**Runs.** {}\n", s.runs);
        s.comparison.render(&mut md);
        for t in &s.tables {
            t.render(&mut md);
        }
        if !s.claims.is_empty() {
            let mut claims = MdTable::new(
                "**Claims of the thesis.**",
                &["claim", "criterion", "verdict", "evidence"],
            );
            for c in &s.claims {
                claims.push(vec![
                    c.statement.clone(),
                    c.criterion.clone(),
                    format!("**{}**", c.verdict),
                    c.evidence.clone(),
                ]);
            }
            claims.render(&mut md);
        }
        for f in &s.figures {
            let _ = match links {
                Links::Relative => writeln!(
                    md,
                    "![{}]({}/{})\n\n*{}*\n",
                    f.caption, s.id, f.file, f.caption
                ),
                Links::Detached { out } => {
                    writeln!(md, "Figure `{out}/{}/{}`: *{}*\n", s.id, f.file, f.caption)
                }
            };
        }
        if !s.files.is_empty() {
            let files: Vec<String> = s
                .files
                .iter()
                .map(|f| match links {
                    Links::Relative => format!("[`{f}`]({}/{f})", s.id),
                    Links::Detached { out } => format!("`{out}/{}/{f}`", s.id),
                })
                .collect();
            let _ = writeln!(md, "Data: {}.\n", files.join(", "));
        }
    }
    md
}

/// The JSON report: the header and all sections.
pub fn render_json(header: &Header, sections: &[ReportSection]) -> Result<Vec<u8>, Error> {
    #[derive(Serialize)]
    struct Report<'a> {
        header: &'a Header,
        sections: &'a [ReportSection],
    }
    let mut bytes = serde_json::to_vec_pretty(&Report { header, sections })
        .map_err(|e| Error::json("report", e))?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// The GitHub-style anchor of a section's heading.
fn anchor(s: &ReportSection) -> String {
    format!("{} {}", s.id, s.title)
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section() -> ReportSection {
        let mut comparison = MdTable::new("cmp", &["quantity", "thesis", "ours"]);
        comparison.push(vec!["a|b".into(), "1".into(), "2".into()]);
        ReportSection {
            id: "X1.2".into(),
            title: "A title (test)".into(),
            computed: "things".into(),
            runs: "3 runs".into(),
            comparison,
            tables: vec![],
            claims: vec![
                Claim::new("up", "x > 0", true, "x = 1"),
                Claim::new("down", "x < 0", false, "x = 1"),
            ],
            figures: vec![FigureRef {
                file: "f.svg".into(),
                caption: "cap".into(),
            }],
            files: vec!["s.csv".into()],
        }
    }

    #[test]
    fn markdown_has_verdicts_tables_and_links() {
        let md = render_markdown(
            &Header {
                mode: Mode::Quick,
                seed: 9,
            },
            &[section()],
            Links::Relative,
        );
        assert!(md.contains("## X1.2 A title (test)"));
        assert!(md.contains("[X1.2](#x12-a-title-test)"));
        assert!(md.contains("| 1/2 |"));
        assert!(md.contains("| up | x > 0 | **HELD** | x = 1 |"));
        assert!(md.contains("| down | x < 0 | **NOT HELD** | x = 1 |"));
        assert!(md.contains("| a\\|b | 1 | 2 |"));
        assert!(md.contains("![cap](X1.2/f.svg)"));
        assert!(md.contains("[`s.csv`](X1.2/s.csv)"));
        let detached = render_markdown(
            &Header {
                mode: Mode::Quick,
                seed: 9,
            },
            &[section()],
            Links::Detached { out: "results" },
        );
        assert!(detached.contains("Figure `results/X1.2/f.svg`: *cap*"));
        assert!(detached.contains("Data: `results/X1.2/s.csv`."));
        assert!(!detached.contains("](X1.2/"));
    }

    #[test]
    fn json_has_verdicts() {
        let json = render_json(
            &Header {
                mode: Mode::Full,
                seed: 9,
            },
            &[section()],
        )
        .expect("json");
        let v: serde_json::Value = serde_json::from_slice(&json).expect("parse");
        assert_eq!(v["header"]["mode"], "full");
        assert_eq!(v["sections"][0]["claims"][0]["verdict"], "HELD");
        assert_eq!(v["sections"][0]["claims"][1]["verdict"], "NOT_HELD");
    }
}
