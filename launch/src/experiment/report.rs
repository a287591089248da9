//! Experiment outputs: `results.csv` (one row per trial), `table.md` (mean and 95% CI per setting
//! and method), bar and line charts drawn with `crate::chart`, per-tick curves, and
//! the `REPORT.md` that gathers every experiment's table and plots.

use std::path::Path;

use crate::chart::{Bars, Series, bar_chart, line_chart};
use anyhow::{Context, Result};
use marlas_coordinator::csv_rows::{self, Shown};
use marlas_shared::write_atomic;
use serde::Serialize;

use super::{Curves, Method, Row, Setting};
use crate::stats::mean_ci;

/// A column of the table: a name and how to read it from a row.
#[derive(Clone, Copy)]
pub struct Metric {
    pub name: &'static str,
    pub get: fn(&Row) -> f64,
}

pub const REWARD: Metric = Metric { name: "discounted reward", get: |r| r.summary.discounted_reward };
pub const FRACTION: Metric = Metric { name: "% of bound", get: |r| 100.0 * r.fraction() };
pub const OVERLAP: Metric = Metric { name: "pair-wise overlap", get: |r| r.summary.pairwise_overlap };
pub const OVERLAP_PCT: Metric = Metric { name: "overlap %", get: |r| r.summary.overlap_percentage };
pub const STD: Metric = Metric { name: "std of reward across robots", get: |r| r.summary.discounted_reward_std };
pub const COVERAGE: Metric = Metric { name: "coverage", get: |r| r.summary.coverage };
pub const COMM: Metric = Metric { name: "comm volume", get: |r| r.summary.comm_volume };
pub const COLLECTED: Metric = Metric { name: "collected", get: |r| r.summary.collected };
pub const SURVIVOR: Metric = Metric { name: "robot 0 collected", get: |r| r.robot0_collected };
pub const SURVIVOR_COVERAGE: Metric = Metric { name: "robot 0 coverage", get: |r| r.robot0_coverage };

/// The distinct values of `f` over `rows`, in first-seen order.
pub fn distinct(rows: &[Row], f: impl Fn(&Row) -> &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in rows {
        if !out.iter().any(|s| s == f(r)) {
            out.push(f(r).to_string());
        }
    }
    out
}

fn values(rows: &[Row], setting: &str, method: &str, m: Metric) -> Vec<f64> {
    rows.iter().filter(|r| r.setting == setting && r.method == method).map(m.get).collect()
}

/// One line of `results.csv`: one trial.
#[derive(Default, Serialize)]
struct ResultRow<'a> {
    experiment: &'a str,
    setting: &'a str,
    x: Shown<f64>,
    method: &'a str,
    seed: u64,
    discounted_reward: Shown<f64>,
    bound: Shown<f64>,
    fraction_of_bound: Shown<f64>,
    discounted_reward_std: Shown<f64>,
    pairwise_overlap: Shown<f64>,
    overlap_percentage: Shown<f64>,
    coverage: Shown<f64>,
    comm_volume: Shown<f64>,
    collected: Shown<f64>,
    robot0_collected: Shown<f64>,
    robot0_coverage: Shown<f64>,
    failed_robots: usize,
}

/// Writes `results.csv`.
pub fn write_rows(dir: &Path, experiment: &str, rows: &[Row]) -> Result<()> {
    let lines = rows.iter().map(|r| {
        let m = &r.summary;
        ResultRow {
            experiment,
            setting: &r.setting,
            x: Shown(r.x),
            method: &r.method,
            seed: r.seed,
            discounted_reward: Shown(m.discounted_reward),
            bound: Shown(r.bound),
            fraction_of_bound: Shown(r.fraction()),
            discounted_reward_std: Shown(m.discounted_reward_std),
            pairwise_overlap: Shown(m.pairwise_overlap),
            overlap_percentage: Shown(m.overlap_percentage),
            coverage: Shown(m.coverage),
            comm_volume: Shown(m.comm_volume),
            collected: Shown(m.collected),
            robot0_collected: Shown(r.robot0_collected),
            robot0_coverage: Shown(r.robot0_coverage),
            failed_robots: m.failed_robots.len(),
        }
    });
    csv_rows::write(&dir.join("results.csv"), lines)
}

/// The markdown table: one line per setting and method, `mean ± CI` for each metric.
pub fn table(rows: &[Row], metrics: &[Metric]) -> String {
    let mut s = String::from("| setting | method | trials |");
    metrics.iter().for_each(|m| s.push_str(&format!(" {} |", m.name)));
    s.push_str("\n|---|---|---|");
    metrics.iter().for_each(|_| s.push_str("---|"));
    s.push('\n');
    let methods = distinct(rows, |r| &r.method);
    for setting in distinct(rows, |r| &r.setting) {
        for method in &methods {
            let n = values(rows, &setting, method, REWARD).len();
            if n == 0 {
                continue;
            }
            s.push_str(&format!("| {setting} | {method} | {n} |"));
            for &m in metrics {
                let (mean, ci) = mean_ci(&values(rows, &setting, method, m));
                s.push_str(&format!(" {} ± {} |", fmt(mean), fmt(ci)));
            }
            s.push('\n');
        }
    }
    s
}

fn fmt(v: f64) -> String {
    if v.abs() >= 100.0 { format!("{v:.1}") } else { format!("{v:.3}") }
}

/// Writes `table.md` with a title and a note under it.
pub fn write_table(dir: &Path, title: &str, note: &str, body: &str) -> Result<()> {
    let text = format!("# {title}\n\n{note}\n\n{body}");
    write_atomic(&dir.join("table.md"), text.as_bytes())?;
    println!("{text}");
    Ok(())
}

/// Grouped bars of `m`: groups are settings, bars are methods, error bars the 95% CI.
pub fn bars(rows: &[Row], m: Metric) -> Bars {
    let groups = distinct(rows, |r| &r.setting);
    let methods = distinct(rows, |r| &r.method);
    let mut b = Bars { groups: groups.clone(), methods: methods.clone(), ..Bars::default() };
    for method in &methods {
        let stats: Vec<(f64, f64)> = groups.iter().map(|g| mean_ci(&values(rows, g, method, m))).collect();
        b.mean.push(stats.iter().map(|s| s.0).collect());
        b.lower.push(stats.iter().map(|s| s.0 - s.1).collect());
        b.upper.push(stats.iter().map(|s| s.0 + s.1).collect());
    }
    b
}

pub fn bar_plot(dir: &Path, file: &str, title: &str, rows: &[Row], m: Metric) -> Result<()> {
    let p = dir.join(file);
    bar_chart(title, m.name, &bars(rows, m), &p).with_context(|| format!("cannot write {}", p.display()))
}

/// One line per method of `m` against each setting's x, with a 95% CI band.
pub fn line_plot(dir: &Path, file: &str, title: &str, x_label: &str, rows: &[Row], m: Metric) -> Result<()> {
    let settings = distinct(rows, |r| &r.setting);
    let series: Vec<Series> = distinct(rows, |r| &r.method)
        .into_iter()
        .map(|method| {
            let mut s = Series { name: method.clone(), ..Series::default() };
            let (mut lo, mut up) = (Vec::new(), Vec::new());
            for setting in &settings {
                let v = values(rows, setting, &method, m);
                let Some(x) = rows.iter().find(|r| &r.setting == setting).map(|r| r.x) else { continue };
                if v.is_empty() {
                    continue;
                }
                let (mean, ci) = mean_ci(&v);
                s.x.push(x);
                s.y.push(mean);
                lo.push(mean - ci);
                up.push(mean + ci);
            }
            s.band = Some((lo, up));
            s
        })
        .collect();
    let p = dir.join(file);
    line_chart(title, x_label, m.name, &series, &p).with_context(|| format!("cannot write {}", p.display()))
}

/// The recorded curves of each (method, setting) pair, labelled "method setting", in method
/// then setting order: the groups `curve_series` turns into plotted series.
pub fn curves_by_method<'a>(
    out: &'a [(Row, Option<Curves>)],
    methods: &[Method],
    settings: &[Setting],
) -> Vec<(String, Vec<&'a Curves>)> {
    let mut groups = Vec::new();
    for m in methods {
        for s in settings {
            let cs = out
                .iter()
                .filter(|(r, _)| r.setting == s.label && r.method == m.label())
                .filter_map(|(_, c)| c.as_ref())
                .collect();
            // With one method the setting alone names the curve.
            let name = if methods.len() == 1 { s.label.clone() } else { format!("{} {}", m.label(), s.label) };
            groups.push((name, cs));
        }
    }
    groups
}

/// Mean curves with 95% CI bands, one series per `(label, curves of its trials)`.
pub fn curve_series(groups: &[(String, Vec<&Curves>)], get: fn(&Curves) -> &Vec<f64>) -> Vec<Series> {
    groups
        .iter()
        .map(|(name, cs)| {
            let len = cs.iter().map(|c| get(c).len()).min().unwrap_or(0);
            let mut s = Series { name: name.clone(), ..Series::default() };
            let (mut lo, mut up) = (Vec::new(), Vec::new());
            for t in 0..len {
                let (mean, ci) = mean_ci(&cs.iter().map(|c| get(c)[t]).collect::<Vec<_>>());
                s.x.push((t + 1) as f64);
                s.y.push(mean);
                lo.push(mean - ci);
                up.push(mean + ci);
            }
            s.band = Some((lo, up));
            s
        })
        .collect()
}

/// One line of `curves.csv`: a series' mean and 95% CI bounds at one tick.
#[derive(Default, Serialize)]
struct CurvePoint<'a> {
    curve: &'a str,
    series: &'a str,
    tick: Shown<f64>,
    mean: Shown<f64>,
    lower: Shown<f64>,
    upper: Shown<f64>,
}

/// Writes `curves.csv`: the mean and CI bounds of every series at every tick.
pub fn write_curves(dir: &Path, columns: &[(&str, &[Series])]) -> Result<()> {
    let mut lines = Vec::new();
    for (curve, series) in columns {
        for se in series.iter() {
            let (lo, up) = se.band.clone().unwrap_or_default();
            for k in 0..se.x.len() {
                let (l, u) = (lo.get(k).copied().unwrap_or(f64::NAN), up.get(k).copied().unwrap_or(f64::NAN));
                let (tick, mean) = (Shown(se.x[k]), Shown(se.y.get(k).copied().unwrap_or(f64::NAN)));
                lines.push(CurvePoint { curve, series: &se.name, tick, mean, lower: Shown(l), upper: Shown(u) });
            }
        }
    }
    csv_rows::write(&dir.join("curves.csv"), lines)
}

/// `REPORT.md` in `out`: every experiment's table and plots, with links relative to `out`.
pub fn write_report(out: &Path, names: &[&str]) -> Result<()> {
    let mut s = String::from(
        "# MARLAS experiments\n\nWritten by `marlas experiment all`. Each section is one experiment's \
         `table.md` and plots; `results.csv` in each folder has one row per trial.\n\n",
    );
    for name in names {
        let dir = out.join(name);
        let table = std::fs::read_to_string(dir.join("table.md")).unwrap_or_default();
        // The table's own title (it starts with the experiment's name) becomes a section.
        s.push_str(&table.replacen("# ", "## ", 1));
        s.push('\n');
        let mut pngs: Vec<String> = std::fs::read_dir(&dir)
            .with_context(|| format!("cannot list {}", dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
            .filter(|f| f.ends_with(".png"))
            .collect();
        pngs.sort();
        for p in pngs {
            s.push_str(&format!("![{name} {p}]({name}/{p})\n\n"));
        }
        if let Ok(d) = std::fs::read_to_string(dir.join("distributed.md")) {
            // `--distributed`: the agreement line, under the experiment's own section.
            s.push_str(&d.replacen("# ", "### ", 1));
            s.push('\n');
        }
    }
    Ok(write_atomic(&out.join("REPORT.md"), s.as_bytes())?)
}
