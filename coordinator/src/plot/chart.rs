//! Line charts (with optional spread bands) and grouped bar charts with error bars.
//!
//! Both use a fixed image size so figures in a report line up; the plot area shrinks to make
//! room for tick labels and the legend.

use std::path::Path;

use super::axes::{Frame, INK, TICK_SCALE, WHITE, axis_range, compact, extent, legend, legend_width, nice_ticks};
use super::canvas::Canvas;
use super::color::palette;

/// Image size of every chart.
pub const CHART_W: u32 = 900;
pub const CHART_H: u32 = 540;
const TOP: i32 = 56;
const BOTTOM_SPACE: i32 = 64;
const BAND_ALPHA: f64 = 0.25;

/// One line of a line chart; `band` is an optional (lower, upper) spread drawn behind it.
#[derive(Debug, Clone, Default)]
pub struct Series {
    pub name: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// Grouped bars: `mean`, `lower` and `upper` are indexed `[method][group]`.
#[derive(Debug, Clone, Default)]
pub struct Bars {
    pub groups: Vec<String>,
    pub methods: Vec<String>,
    pub mean: Vec<Vec<f64>>,
    pub lower: Vec<Vec<f64>>,
    pub upper: Vec<Vec<f64>>,
}

/// Lays out the plot rectangle: room on the left for the widest y label, on the right for
/// the legend.
fn frame(x: (f64, f64), y: (f64, f64), legend_w: i32) -> Frame {
    let widest =
        nice_ticks(y.0, y.1).into_iter().map(|t| Canvas::text_width(&compact(t), TICK_SCALE)).max().unwrap_or(0);
    let left = 10 + Canvas::text_height(TICK_SCALE) + 12 + widest + 9;
    let legend_space = if legend_w > 0 { legend_w + 16 } else { 0 };
    let right = (CHART_W as i32 - 20 - legend_space).max(left + 50);
    Frame { left, top: TOP, right, bottom: CHART_H as i32 - BOTTOM_SPACE, x, y }
}

/// A line chart with nice ticks, axis titles, a title and a legend. NaN points break a line;
/// a point with no finite neighbour is drawn as a dot so it does not vanish.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series], path: &Path) -> std::io::Result<()> {
    draw_line_chart(title, x_label, y_label, series).save_png(path)
}

pub(crate) fn draw_line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Canvas {
    let xs = extent(series.iter().flat_map(|s| s.x.iter().copied()));
    let ys = extent(series.iter().flat_map(|s| {
        let band = s.band.iter().flat_map(|(lo, up)| lo.iter().chain(up.iter()));
        s.y.iter().chain(band).copied()
    }));
    let fr = frame(axis_range(xs, 0.0), axis_range(ys, 0.05), legend_width(series.iter().map(|s| s.name.as_str())));
    let mut cv = Canvas::new(CHART_W, CHART_H, WHITE);
    fr.draw(&mut cv, title, x_label, y_label, true);

    // All bands before all lines, so no band hides another series' line.
    for (i, s) in series.iter().enumerate() {
        if let Some((lo, up)) = &s.band {
            draw_band(&mut cv, &fr, &s.x, lo, up, palette(i));
        }
    }
    for (i, s) in series.iter().enumerate() {
        let n = s.x.len().min(s.y.len());
        let ok = |k: usize| s.x[k].is_finite() && s.y[k].is_finite();
        for k in 0..n {
            if !ok(k) {
                continue;
            }
            let (x, y) = (fr.px(s.x[k]), fr.py(s.y[k]));
            if k + 1 < n && ok(k + 1) {
                cv.line(x, y, fr.px(s.x[k + 1]), fr.py(s.y[k + 1]), 2.0, palette(i));
            } else if k == 0 || !ok(k - 1) {
                cv.circle(x, y, 3.0, palette(i), None);
            }
        }
    }
    fr.draw_box(&mut cv);
    let entries: Vec<(&str, [u8; 3])> = series.iter().enumerate().map(|(i, s)| (s.name.as_str(), palette(i))).collect();
    legend(&mut cv, fr.right + 16, fr.top, &entries);
    cv
}

/// Fills between `lo` and `up` column by column with a translucent colour. Each pixel column
/// belongs to exactly one segment (half-open ranges), so blending never doubles up at joints.
fn draw_band(cv: &mut Canvas, fr: &Frame, x: &[f64], lo: &[f64], up: &[f64], c: [u8; 3]) {
    let n = x.len().min(lo.len()).min(up.len());
    let ok = |k: usize| x[k].is_finite() && lo[k].is_finite() && up[k].is_finite();
    for k in 0..n.saturating_sub(1) {
        if !ok(k) || !ok(k + 1) {
            continue;
        }
        let (xa, xb) = (fr.px(x[k]), fr.px(x[k + 1]));
        let (l, r) = (xa.min(xb), xa.max(xb));
        let last = k + 2 == n;
        let first_col = (l - 0.5).ceil().max(f64::from(fr.left)) as i32;
        let last_col = (r - 0.5).ceil().min(f64::from(fr.right)) as i32;
        for col in first_col..=last_col {
            let cx = f64::from(col) + 0.5;
            if cx < l || cx > r || (cx == r && !last && r > l) {
                continue;
            }
            let t = if r > l { (cx - xa) / (xb - xa) } else { 0.0 };
            let y_lo = fr.py(lo[k] + (lo[k + 1] - lo[k]) * t);
            let y_up = fr.py(up[k] + (up[k + 1] - up[k]) * t);
            let top = y_lo.min(y_up).round().max(f64::from(fr.top)) as i32;
            let bottom = y_lo.max(y_up).round().min(f64::from(fr.bottom)) as i32;
            for row in top..=bottom {
                cv.blend(col, row, c, BAND_ALPHA);
            }
        }
    }
}

fn value(v: &[Vec<f64>], m: usize, g: usize) -> Option<f64> {
    v.get(m).and_then(|row| row.get(g)).copied().filter(|x| x.is_finite())
}

/// A grouped bar chart: one bar per method in each group, in palette colours, with error bars
/// from `lower` to `upper`. Missing or non-finite values leave a gap instead of failing.
pub fn bar_chart(title: &str, y_label: &str, bars: &Bars, path: &Path) -> std::io::Result<()> {
    draw_bar_chart(title, y_label, bars).save_png(path)
}

pub(crate) fn draw_bar_chart(title: &str, y_label: &str, bars: &Bars) -> Canvas {
    let (ng, nm) = (bars.groups.len(), bars.methods.len());
    let all = [&bars.mean, &bars.lower, &bars.upper];
    let vals = (0..nm).flat_map(|m| (0..ng).flat_map(move |g| all.into_iter().filter_map(move |v| value(v, m, g))));
    // Bars grow from zero, so zero is always on the axis and not padded past.
    let ext = extent(vals.chain([0.0]));
    let (mut lo, mut hi) = axis_range(ext, 0.05);
    if let Some((a, b)) = ext {
        if a >= 0.0 {
            lo = 0.0;
        } else if b <= 0.0 {
            hi = 0.0;
        }
    }
    let fr = frame((0.0, ng.max(1) as f64), (lo, hi), legend_width(bars.methods.iter().map(String::as_str)));
    let mut cv = Canvas::new(CHART_W, CHART_H, WHITE);
    fr.draw(&mut cv, title, "", y_label, false);

    let slot = f64::from(fr.right - fr.left) / ng.max(1) as f64;
    let bw = slot * 0.8 / nm.max(1) as f64;
    let base = fr.py(0.0);
    for g in 0..ng {
        for m in 0..nm {
            let x0 = fr.px(g as f64) + slot * 0.1 + m as f64 * bw;
            let cx = x0 + bw / 2.0;
            if let Some(v) = value(&bars.mean, m, g) {
                let (xa, xb) = (x0.round() as i32, (x0 + bw).round().max(x0.round() + 1.0) as i32);
                cv.fill_rect(xa, base.round() as i32, xb, fr.py(v).round() as i32, palette(m));
            }
            if let (Some(l), Some(u)) = (value(&bars.lower, m, g), value(&bars.upper, m, g)) {
                let (yl, yu) = (fr.py(l), fr.py(u));
                let cap = (bw * 0.2).max(2.0);
                cv.line(cx, yl, cx, yu, 1.5, INK);
                cv.line(cx - cap, yl, cx + cap, yl, 1.5, INK);
                cv.line(cx - cap, yu, cx + cap, yu, 1.5, INK);
            }
        }
        group_label(&mut cv, &bars.groups[g], fr.px(g as f64 + 0.5), slot, fr.bottom + 10);
    }
    fr.draw_box(&mut cv);
    let entries: Vec<(&str, [u8; 3])> =
        bars.methods.iter().enumerate().map(|(i, s)| (s.as_str(), palette(i))).collect();
    legend(&mut cv, fr.right + 16, fr.top, &entries);
    cv
}

/// A group name centred under its slot: smaller text if it does not fit, then shortened.
fn group_label(cv: &mut Canvas, name: &str, centre: f64, slot: f64, y: i32) {
    let room = (slot - 4.0).max(0.0) as i32;
    let scale = if Canvas::text_width(name, TICK_SCALE) <= room { TICK_SCALE } else { 1 };
    let mut label: String = name.to_string();
    while Canvas::text_width(&label, scale) > room && label.pop().is_some() {}
    let w = Canvas::text_width(&label, scale);
    cv.text(centre.round() as i32 - w / 2, y, &label, scale, INK);
}
