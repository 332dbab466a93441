//! The delay studies in the demo's report (issue 13): every stabiliser against the channel's
//! delay on the wall (`studies/delay-wall`) and on the AFM task on both samples
//! (`studies/delay`): a table of verdict, felt stiffness, force error against the delay-free
//! physics and energy dissipated, and figures of the felt stiffness and force error against the
//! delay.

use super::html::FigureRef;
use crate::figure::{Figure, Series, render};
use crate::output::OutputError;
use crate::sweep::{self, SweepError};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// One table of the section: one task, one row per stabiliser, one column per delay.
#[derive(Debug, Clone)]
pub struct DelayTable {
    /// The task (wall, AFM on a sample).
    pub task: String,
    /// Column heads: the one-way delays [ms].
    pub delays_ms: Vec<String>,
    /// Rows: the stabiliser and one cell per delay ("stable, 4682 N/m, 0.08 N, 2e-4 J").
    pub rows: Vec<(String, Vec<String>)>,
}

/// The section's body as the demo page renders it (`templates/delay.html`).
#[derive(askama::Template)]
#[template(path = "delay.html")]
pub struct DelayBody {
    /// The section.
    pub d: DelaySection,
}

/// The section.
#[derive(Debug, Clone)]
pub struct DelaySection {
    /// The commands that run the studies alone.
    pub commands: Vec<String>,
    /// One table per task.
    pub tables: Vec<DelayTable>,
    /// Felt stiffness and force error against the delay, per task.
    pub figures: Vec<FigureRef>,
    /// The trained network as a local model against the two-port TDPA under 100 ms (one row
    /// per approach; filled by the demo, which has the network).
    pub local: Vec<LocalRow>,
}

/// One row of the local-model comparison.
#[derive(Debug, Clone)]
pub struct LocalRow {
    /// What renders the force at the device.
    pub approach: String,
    /// The verdict.
    pub verdict: String,
    /// Felt stiffness [N/m], formatted.
    pub felt: String,
    /// The environment's own stiffness (delay-free physics) [N/m], formatted.
    pub environment: String,
    /// RMS force error against the delay-free physics [N], formatted.
    pub error: String,
}

impl LocalRow {
    /// The row of a run's summary.
    pub fn of(approach: &str, s: &nanotele_core::sim::Summary) -> Self {
        let f = |v: Option<f64>, d: usize| v.map_or("-".into(), |x| format!("{x:.d$}"));
        Self {
            approach: approach.into(),
            verdict: s.verdict.outcome.name().into(),
            felt: f(s.felt_stiffness_n_per_m, 1),
            environment: f(s.environment_stiffness_n_per_m, 1),
            error: f(s.force_rms_error_delay_free_n, 3),
        }
    }
}

/// One point of a study as read back from its points.csv.
struct Point {
    task: String,
    stabiliser: String,
    delay_s: f64,
    verdict: String,
    felt: Option<f64>,
    error: Option<f64>,
    dissipated: Option<f64>,
}

fn read_points(dir: &Path, task: impl Fn(&csv::StringRecord, &[String]) -> String) -> Vec<Point> {
    let Ok(mut r) = csv::Reader::from_path(dir.join("points.csv")) else {
        return Vec::new();
    };
    let head: Vec<String> = r
        .headers()
        .map(|h| h.iter().map(str::to_string).collect())
        .unwrap_or_default();
    let col = |name: &str| head.iter().position(|h| h == name);
    let (Some(st), Some(d), Some(v), Some(f), Some(e), Some(q)) = (
        col("stabiliser.kind"),
        col("channel.delay_s"),
        col("stable"),
        col("felt_stiffness_n_per_m"),
        col("force_rms_error_delay_free_n"),
        col("dissipated_by_stabiliser_j"),
    ) else {
        return Vec::new();
    };
    let num = |rec: &csv::StringRecord, i: usize| rec.get(i).and_then(|s| s.parse::<f64>().ok());
    r.records()
        .flatten()
        .map(|rec| Point {
            task: task(&rec, &head),
            stabiliser: rec.get(st).unwrap_or("").to_string(),
            delay_s: num(&rec, d).unwrap_or(f64::NAN),
            verdict: rec.get(v).unwrap_or("").to_string(),
            felt: num(&rec, f),
            error: num(&rec, e),
            dissipated: num(&rec, q),
        })
        .collect()
}

fn cell(p: &Point) -> String {
    let n = |v: Option<f64>, unit: &str| match v {
        Some(x) => format!("{x:.3} {unit}"),
        None => "-".into(),
    };
    let felt = p.felt.map_or("-".into(), |x| format!("{x:.0} N/m"));
    format!(
        "{}, {}, {}, {}",
        p.verdict,
        felt,
        n(p.error, "N"),
        p.dissipated.map_or("-".into(), |x| format!("{x:.2e} J"))
    )
}

/// Run the delay studies into `out/studies/{delay-wall, delay}` (the AFM one only when
/// `with_afm`) and build the section, its figures drawn into `out`.
pub fn section(out: &Path, with_afm: bool, stop: &AtomicBool) -> Result<DelaySection, SweepError> {
    let mut points = Vec::new();
    let mut commands = Vec::new();
    let names: &[&str] = if with_afm {
        &["delay-wall", "delay"]
    } else {
        &["delay-wall"]
    };
    for name in names {
        let (spec, _) = sweep::studies::load(name)?;
        let prepared = sweep::prepare(spec)?;
        let dir = out.join("studies").join(name);
        sweep::run(&prepared, &dir, None, stop, &|_, _| {})?;
        commands.push(format!("nanotele sweep --study {name} --out DIR"));
        points.extend(read_points(&dir, |rec, head| {
            match head
                .iter()
                .position(|h| h == "tip_sample.youngs_modulus_pa")
            {
                Some(i) => {
                    let e: f64 = rec.get(i).and_then(|s| s.parse().ok()).unwrap_or(f64::NAN);
                    format!("AFM task, E = {} GPa", e / 1e9)
                }
                None => "wall, 0.2 kg, 5000 N/m, 1 kHz".to_string(),
            }
        }));
    }
    // tables and figures per task, in order of appearance
    let mut order: Vec<String> = Vec::new();
    for p in &points {
        if !order.contains(&p.task) {
            order.push(p.task.clone());
        }
    }
    let mut tables = Vec::new();
    let mut figures = Vec::new();
    // beside the report's other figures (`out/figures`, linked from the page as figures/...)
    let figure_dir = out.join("figures");
    std::fs::create_dir_all(&figure_dir).map_err(|source| OutputError::Io {
        path: figure_dir.display().to_string(),
        source,
    })?;
    for (i, task) in order.iter().enumerate() {
        let mine: Vec<&Point> = points.iter().filter(|p| &p.task == task).collect();
        let mut delays: Vec<f64> = Vec::new();
        let mut by: BTreeMap<usize, (String, Vec<&Point>)> = BTreeMap::new();
        let mut names: Vec<String> = Vec::new();
        for p in &mine {
            if !delays.contains(&p.delay_s) {
                delays.push(p.delay_s);
            }
            let k = match names.iter().position(|n| n == &p.stabiliser) {
                Some(k) => k,
                None => {
                    names.push(p.stabiliser.clone());
                    names.len() - 1
                }
            };
            by.entry(k)
                .or_insert_with(|| (p.stabiliser.clone(), Vec::new()))
                .1
                .push(p);
        }
        tables.push(DelayTable {
            task: task.clone(),
            delays_ms: delays.iter().map(|d| format!("{}", d * 1e3)).collect(),
            rows: by
                .values()
                .map(|(n, ps)| (n.clone(), ps.iter().map(|p| cell(p)).collect()))
                .collect(),
        });
        // only the runs that are not unstable (a diverged run's fit says nothing), and not the
        // combinations (in the table; six colours for the five single stabilisers)
        let series = |f: fn(&Point) -> Option<f64>| -> Vec<Series> {
            by.values()
                .filter(|(n, _)| !n.contains('+'))
                .enumerate()
                .map(|(c, (n, ps))| {
                    Series::new(
                        n.clone(),
                        ps.iter()
                            .filter(|p| p.verdict != "unstable")
                            .filter_map(|p| f(p).map(|y| (p.delay_s * 1e3, y)))
                            .collect(),
                    )
                    .colour(c)
                })
                .filter(|s| !s.points.is_empty())
                .collect()
        };
        for (what, unit, pick, stem) in [
            (
                "felt stiffness",
                "N/m",
                (|p: &Point| p.felt) as fn(&Point) -> Option<f64>,
                "felt",
            ),
            (
                "force error against the delay-free physics",
                "N RMS",
                |p: &Point| p.error,
                "error",
            ),
        ] {
            let fig = Figure {
                name: format!("delay_{i}_{stem}"),
                title: format!("{task}: {what} against the delay"),
                x_label: "one-way delay [ms]".into(),
                y_label: format!("{what} [{unit}]"),
                series: series(pick),
                spans: Vec::new(),
                caption: format!(
                    "Each stabiliser's {what} against the channel's one-way delay; runs with an unstable verdict left out, the combinations adaptive+tdpa and adaptive+tdpa-2port in the table only (docs/model.md, \"Delay, the channel and the stabilisers\")."
                ),
                ..Figure::default()
            };
            let (png, svg) = render(&fig, &figure_dir)?;
            figures.push(FigureRef::load(&fig.title, &fig.caption, &png, &svg)?.under("figures"));
        }
    }
    Ok(DelaySection {
        local: Vec::new(),
        commands,
        tables,
        figures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wall_study_gives_one_table_of_every_stabiliser_and_delay_and_two_figures() {
        let dir = tempfile::tempdir().unwrap();
        let d = section(dir.path(), false, &AtomicBool::new(false)).unwrap();
        assert_eq!(d.tables.len(), 1);
        let t = &d.tables[0];
        assert_eq!(t.delays_ms, ["0", "5", "10", "25", "50", "100"]);
        assert_eq!(t.rows.len(), 7);
        assert!(t.rows.iter().all(|(_, cells)| cells.len() == 6));
        // the undelayed wall without a stabiliser: stable, its own 5000 N/m, no error
        let none = &t.rows.iter().find(|(n, _)| n == "none").unwrap().1;
        assert_eq!(none[0], "stable, 5000 N/m, 0.000 N, 0.00e0 J");
        assert!(none[1].starts_with("unstable"), "{}", none[1]);
        assert_eq!(d.figures.len(), 2);
        assert!(dir.path().join("figures/delay_0_felt.png").exists());
        assert!(!dir.path().join("delay_0_felt.png").exists());
        assert_eq!(d.figures[0].png, "figures/delay_0_felt.png");
    }
}
