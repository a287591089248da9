//! Experiment and training charts (line charts with spread bands, grouped bar charts with error
//! bars), drawn with `plotters` into an RGB buffer and written as PNG.
//!
//! Text uses DejaVu Sans embedded in the binary (`coordinator/assets/fonts/`, licence beside it),
//! registered with plotters' `ab_glyph` font table, so drawing needs no system fonts and works
//! the same in FROM-scratch containers and CI. The buffer is encoded with the `png` crate at
//! fixed settings, so the same inputs give the same bytes for a pinned plotters version.
//! Behind the crate's `charts` feature (on in `marlas`, off in the world's container binary).

mod bar;
mod line;
#[cfg(test)]
mod tests;

use std::ops::Range;
use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, register_font};

pub use bar::{bar_chart, bar_chart_png};
pub use line::{line_chart, line_chart_png};

/// Image size of every chart, so figures in a report line up.
pub const CHART_W: u32 = 900;
pub const CHART_H: u32 = 540;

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

const DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
/// The family name every text style below asks for; the embedded font is registered under it.
const FONT: &str = "sans-serif";
const TITLE_PX: u32 = 26;
const LABEL_PX: u32 = 17;
const TICK_PX: u32 = 15;
const INK: RGBColor = RGBColor(20, 20, 20);
const GRID: RGBColor = RGBColor(225, 225, 225);
const BAND_ALPHA: f64 = 0.25;
/// Names longer than this many characters are shortened so the legend cannot eat the plot.
const MAX_NAME: usize = 24;

/// Registers the embedded font once per process (plotters keeps fonts in a global table).
fn ensure_font() -> Result<()> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| register_font(FONT, FontStyle::Normal, DEJAVU_SANS).is_ok());
    if !ok {
        bail!("the embedded chart font (DejaVu Sans) cannot be read");
    }
    Ok(())
}

/// The series colours: the same categorical palette as the run pictures' robots.
fn colour(i: usize) -> RGBColor {
    let [r, g, b] = super::palette(i);
    RGBColor(r, g, b)
}

fn font(px: u32) -> TextStyle<'static> {
    (FONT, px).into_font().color(&INK)
}

/// The whole image, and a chart on it with data coordinates.
type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;
type Chart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws with `draw` on a white `CHART_W` x `CHART_H` canvas and returns the PNG bytes.
fn render(what: &str, draw: impl FnOnce(&Area<'_>) -> DrawResult) -> Result<Vec<u8>> {
    ensure_font()?;
    let mut rgb = vec![255u8; CHART_W as usize * CHART_H as usize * 3];
    {
        let backend = BitMapBackend::with_buffer_and_format(&mut rgb, (CHART_W, CHART_H))
            .map_err(|e| anyhow!("cannot draw {what}: {e}"))?;
        let root = backend.into_drawing_area();
        draw(&root).map_err(|e| anyhow!("cannot draw {what}: {e}"))?;
        root.present().map_err(|e| anyhow!("cannot draw {what}: {e}"))?;
    }
    encode_png(&rgb).with_context(|| format!("cannot encode {what}"))
}

/// What the drawing functions return: plotters' errors, boxed so any backend error fits.
type DrawResult = std::result::Result<(), Box<dyn std::error::Error + Send + Sync>>;

fn encode_png(rgb: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, CHART_W, CHART_H);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut writer = enc.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

fn save(path: &Path, png: &[u8]) -> Result<()> {
    Ok(marlas_shared::write_atomic(path, png)?)
}

/// The finite min and max of `values`, or `None` if there are none.
fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A drawable range from a data extent: widened if degenerate (equal min and max, or no data),
/// then padded by `pad` of its span on each side. Always finite with `lo < hi`.
fn axis_range(ext: Option<(f64, f64)>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = ext.unwrap_or((0.0, 1.0));
    if !(hi - lo).is_finite() {
        // A span that overflows f64 cannot be mapped to pixels; halve both ends instead.
        (lo, hi) = (lo / 2.0, hi / 2.0);
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        (lo, hi) = (lo - d, hi + d);
    }
    let span = hi - lo;
    let pad = if (span * (1.0 + 2.0 * pad)).is_finite() { span * pad } else { 0.0 };
    (lo - pad, hi + pad)
}

fn shorten(name: &str) -> String {
    if name.chars().count() <= MAX_NAME {
        name.to_string()
    } else {
        name.chars().take(MAX_NAME - 2).chain("..".chars()).collect()
    }
}

const SWATCH: i32 = 16;
const ROW: i32 = 22;

/// The pixel width of the legend box for these names (0 when there is nothing to list).
fn legend_width<'a>(area: &Area<'_>, names: impl IntoIterator<Item = &'a str>) -> i32 {
    let style = font(TICK_PX);
    let widest =
        names.into_iter().filter_map(|n| area.estimate_text_size(&shorten(n), &style).ok()).map(|(w, _)| w).max();
    widest.map_or(0, |w| i32::try_from(w).unwrap_or(400).min(400) + SWATCH + 24)
}

/// A boxed legend with its top-left corner at (x, y): a colour swatch and a name per entry.
fn legend(area: &Area<'_>, (x, y): (i32, i32), names: &[&str]) -> DrawResult {
    if names.is_empty() {
        return Ok(());
    }
    let w = legend_width(area, names.iter().copied());
    let h = i32::try_from(names.len()).unwrap_or(i32::MAX / ROW).saturating_mul(ROW) + 8;
    area.draw(&Rectangle::new([(x, y), (x + w, y.saturating_add(h))], WHITE.filled()))?;
    area.draw(&Rectangle::new([(x, y), (x + w, y.saturating_add(h))], INK.stroke_width(1)))?;
    let style = font(TICK_PX).pos(Pos::new(HPos::Left, VPos::Center));
    for (i, name) in names.iter().enumerate() {
        let row_y = y + 6 + i as i32 * ROW;
        area.draw(&Rectangle::new([(x + 8, row_y), (x + 8 + SWATCH, row_y + SWATCH)], colour(i).filled()))?;
        area.draw(&Text::new(shorten(name), (x + 16 + SWATCH, row_y + SWATCH / 2), style.clone()))?;
    }
    Ok(())
}

/// The title, the plot frame with y gridlines and tick labels (x ticks only if `x_ticks`), the
/// axis titles, and room on the right for the legend of `names`.
fn frame<'a, 'b>(
    root: &'a Area<'b>,
    (title, x_label, y_label): (&str, &str, &str),
    (x, y): (Range<f64>, Range<f64>),
    names: &[&str],
    x_ticks: bool,
) -> std::result::Result<Chart<'a, 'b>, Box<dyn std::error::Error + Send + Sync>> {
    let lw = legend_width(root, names.iter().copied());
    let mut chart = ChartBuilder::on(root)
        .caption(title, font(TITLE_PX))
        .margin_top(12)
        .margin_left(10)
        .margin_right(if lw > 0 { lw + 32 } else { 20 })
        .margin_bottom(10)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x, y)?;
    let mut mesh = chart.configure_mesh();
    mesh.light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .axis_style(INK)
        .y_labels(6)
        .y_label_formatter(&|v| super::compact(*v))
        .label_style(font(TICK_PX))
        .axis_desc_style(font(LABEL_PX))
        .x_desc(x_label)
        .y_desc(y_label);
    if x_ticks {
        mesh.x_labels(6).x_label_formatter(&|v| super::compact(*v));
    } else {
        mesh.disable_x_mesh().x_labels(0);
    }
    mesh.draw()?;
    Ok(chart)
}

/// The frame's box, drawn last so data never covers it, and the legend beside it.
fn finish(root: &Area<'_>, chart: &Chart<'_, '_>, names: &[&str]) -> DrawResult {
    let (x, y) = (chart.x_range(), chart.y_range());
    chart.plotting_area().draw(&Rectangle::new([(x.start, y.start), (x.end, y.end)], INK.stroke_width(1)))?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    legend(root, (px.end + 16, py.start), names)
}
