//! Grouped bar charts with error bars: one bar per method in each group, in palette colours.
//! Missing or non-finite values leave a gap instead of failing.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{
    Area, Bars, Chart, DrawResult, INK, TICK_PX, axis_range, colour, extent, finish, font, frame, render, save,
};

/// A grouped bar chart with error bars from `lower` to `upper`, written as PNG to `path`.
pub fn bar_chart(title: &str, y_label: &str, bars: &Bars, path: &Path) -> Result<()> {
    save(path, &bar_chart_png(title, y_label, bars)?)
}

/// The PNG bytes of [`bar_chart`].
pub fn bar_chart_png(title: &str, y_label: &str, bars: &Bars) -> Result<Vec<u8>> {
    render(&format!("bar chart '{title}'"), |root| draw(root, title, y_label, bars))
}

fn value(v: &[Vec<f64>], m: usize, g: usize) -> Option<f64> {
    v.get(m).and_then(|row| row.get(g)).copied().filter(|x| x.is_finite())
}

/// The y range: bars grow from zero, so zero is always on the axis and not padded past.
fn y_range(bars: &Bars) -> (f64, f64) {
    let (ng, nm) = (bars.groups.len(), bars.methods.len());
    let all = [&bars.mean, &bars.lower, &bars.upper];
    let vals = (0..nm).flat_map(|m| (0..ng).flat_map(move |g| all.into_iter().filter_map(move |v| value(v, m, g))));
    let ext = extent(vals.chain([0.0]));
    let (mut lo, mut hi) = axis_range(ext, 0.05);
    if let Some((a, b)) = ext {
        if a >= 0.0 {
            lo = 0.0;
        } else if b <= 0.0 {
            hi = 0.0;
        }
    }
    (lo, hi)
}

fn draw(root: &Area<'_>, title: &str, y_label: &str, bars: &Bars) -> DrawResult {
    let (ng, nm) = (bars.groups.len(), bars.methods.len());
    let (y0, y1) = y_range(bars);
    let names: Vec<&str> = bars.methods.iter().map(String::as_str).collect();
    let mut chart = frame(root, (title, "", y_label), (0.0..ng.max(1) as f64, y0..y1), &names, false)?;

    let bw = 0.8 / nm.max(1) as f64;
    let base = 0.0f64.clamp(y0, y1);
    for g in 0..ng {
        for m in 0..nm {
            let x = g as f64 + 0.1 + m as f64 * bw;
            if let Some(v) = value(&bars.mean, m, g) {
                chart.draw_series(std::iter::once(Rectangle::new([(x, base), (x + bw, v)], colour(m).filled())))?;
            }
            if let (Some(l), Some(u)) = (value(&bars.lower, m, g), value(&bars.upper, m, g)) {
                let (cx, cap) = (x + bw / 2.0, bw * 0.2);
                let style = INK.stroke_width(2);
                for seg in [[(cx, l), (cx, u)], [(cx - cap, l), (cx + cap, l)], [(cx - cap, u), (cx + cap, u)]] {
                    chart.draw_series(std::iter::once(PathElement::new(seg.to_vec(), style)))?;
                }
            }
        }
    }
    group_labels(root, &chart, bars)?;
    finish(root, &chart, &names)
}

/// Each group's name centred under its slot: smaller text if it does not fit, then shortened.
fn group_labels(root: &Area<'_>, chart: &Chart<'_, '_>, bars: &Bars) -> DrawResult {
    let (_, py) = chart.plotting_area().get_pixel_range();
    for (g, name) in bars.groups.iter().enumerate() {
        let (left, _) = chart.backend_coord(&(g as f64, 0.0));
        let (right, _) = chart.backend_coord(&(g as f64 + 1.0, 0.0));
        let room = u32::try_from(right - left - 4).unwrap_or(0);
        let mut px = TICK_PX;
        let fits = |label: &str, px: u32| root.estimate_text_size(label, &font(px)).is_ok_and(|(w, _)| w <= room);
        if !fits(name, px) {
            px = TICK_PX * 3 / 4;
        }
        let mut label = name.clone();
        while !fits(&label, px) && label.pop().is_some() {}
        let style = font(px).pos(Pos::new(HPos::Center, VPos::Top));
        root.draw(&Text::new(label, ((left + right) / 2, py.end + 8), style))?;
    }
    Ok(())
}
