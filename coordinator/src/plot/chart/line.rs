//! Line charts with optional spread bands. NaN points break a line; a point with no finite
//! neighbour is drawn as a dot so it does not vanish.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::{Area, BAND_ALPHA, DrawResult, Series, axis_range, colour, extent, finish, frame, render, save};

/// A line chart with ticks, axis titles, a title and a legend, written as PNG to `path`.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series], path: &Path) -> Result<()> {
    save(path, &line_chart_png(title, x_label, y_label, series)?)
}

/// The PNG bytes of [`line_chart`].
pub fn line_chart_png(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<Vec<u8>> {
    render(&format!("line chart '{title}'"), |root| draw(root, title, x_label, y_label, series))
}

/// The runs of consecutive indices `k < n` where `ok(k)` holds.
fn runs(n: usize, ok: impl Fn(usize) -> bool) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for k in 0..=n {
        match (k < n && ok(k), start) {
            (true, None) => start = Some(k),
            (false, Some(s)) => {
                out.push(s..k);
                start = None;
            }
            _ => {}
        }
    }
    out
}

fn draw(root: &Area<'_>, title: &str, x_label: &str, y_label: &str, series: &[Series]) -> DrawResult {
    let xs = extent(series.iter().flat_map(|s| s.x.iter().copied()));
    let ys = extent(series.iter().flat_map(|s| {
        let band = s.band.iter().flat_map(|(lo, up)| lo.iter().chain(up.iter()));
        s.y.iter().chain(band).copied()
    }));
    let (x0, x1) = axis_range(xs, 0.0);
    let (y0, y1) = axis_range(ys, 0.05);
    let names: Vec<&str> = series.iter().map(|s| s.name.as_str()).collect();
    let mut chart = frame(root, (title, x_label, y_label), (x0..x1, y0..y1), &names, true)?;

    // All bands before all lines, so no band hides another series' line.
    for (i, s) in series.iter().enumerate() {
        let Some((lo, up)) = &s.band else { continue };
        let n = s.x.len().min(lo.len()).min(up.len());
        let ok = |k: usize| s.x[k].is_finite() && lo[k].is_finite() && up[k].is_finite();
        for r in runs(n, ok).into_iter().filter(|r| r.len() > 1) {
            let upper = r.clone().map(|k| (s.x[k], up[k]));
            let lower = r.clone().rev().map(|k| (s.x[k], lo[k]));
            chart.draw_series(std::iter::once(Polygon::new(
                upper.chain(lower).collect::<Vec<_>>(),
                colour(i).mix(BAND_ALPHA).filled(),
            )))?;
        }
    }
    for (i, s) in series.iter().enumerate() {
        let n = s.x.len().min(s.y.len());
        for r in runs(n, |k| s.x[k].is_finite() && s.y[k].is_finite()) {
            let points: Vec<(f64, f64)> = r.map(|k| (s.x[k], s.y[k])).collect();
            if points.len() == 1 {
                chart.draw_series(std::iter::once(Circle::new(points[0], 3, colour(i).filled())))?;
            } else {
                chart.draw_series(LineSeries::new(points, colour(i).stroke_width(2)))?;
            }
        }
    }
    finish(root, &chart, &names)
}

#[cfg(test)]
mod tests {
    use super::runs;

    #[test]
    fn runs_split_at_failing_indices() {
        let bad = [false, true, true, false, true, false, false, true];
        assert_eq!(runs(bad.len(), |k| bad[k]), vec![1..3, 4..5, 7..8]);
        assert!(runs(0, |_| true).is_empty());
        assert_eq!(runs(3, |_| true), vec![0..3]);
    }
}
