//! Shared chart furniture: data ranges, "nice" ticks, compact number labels, the plot frame
//! with its axes and titles, and the legend box.

use super::canvas::Canvas;

pub(crate) const WHITE: [u8; 3] = [255, 255, 255];
pub(crate) const INK: [u8; 3] = [20, 20, 20];
pub(crate) const GRID: [u8; 3] = [225, 225, 225];
pub(crate) const TICK_SCALE: u32 = 2;
pub(crate) const TITLE_SCALE: u32 = 3;

/// Formats a number compactly: "0", "0.5", "1000", "2.5e-4". Six significant digits at most,
/// which also hides float noise like 0.30000000000000004 in computed tick values.
pub fn compact(v: f64) -> String {
    if v.is_nan() {
        return "NaN".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor();
    if !(-3.0..6.0).contains(&mag) {
        let s = format!("{v:.5e}");
        let (mantissa, exp) = s.split_once('e').unwrap_or((&s, "0"));
        return format!("{}e{exp}", trim_zeros(mantissa));
    }
    let decimals = (5.0 - mag).clamp(0.0, 9.0) as usize;
    let s = trim_zeros(&format!("{v:.decimals$}")).to_string();
    if s == "-0" { "0".into() } else { s }
}

fn trim_zeros(s: &str) -> &str {
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.') } else { s }
}

/// The finite min and max of `values`, or `None` if there are none.
pub(crate) fn extent(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values.into_iter().filter(|v| v.is_finite()).fold(None, |acc, v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// A drawable range from a data extent: widened if degenerate (equal min and max, or no data),
/// then padded by `pad` of its span on each side. Always finite with `lo < hi`.
pub(crate) fn axis_range(ext: Option<(f64, f64)>, pad: f64) -> (f64, f64) {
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
    (lo - span * pad, hi + span * pad)
}

/// About five round tick values (steps of 1, 2, 2.5 or 5 times a power of ten) inside [lo, hi].
pub(crate) fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = hi - lo;
    if !span.is_finite() || span <= 0.0 {
        return if lo.is_finite() { vec![lo] } else { Vec::new() };
    }
    let mag = 10f64.powf((span / 5.0).log10().floor());
    // The round step whose interval count is closest to five.
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .min_by(|a, b| (span / a - 5.0).abs().total_cmp(&(span / b - 5.0).abs()))
        .unwrap_or(mag);
    let first = (lo / step).ceil();
    (0..12)
        .map(|k| (first + f64::from(k)) * step)
        .take_while(|&t| t <= hi + step * 1e-9)
        // Snap values that should be exactly zero but carry rounding error.
        .map(|t| if t.abs() < step * 1e-9 { 0.0 } else { t })
        .collect()
}

/// The plot rectangle in pixels and the data ranges it shows.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Frame {
    pub left: i32,
    pub top: i32,
    pub right: i32,
    pub bottom: i32,
    pub x: (f64, f64),
    pub y: (f64, f64),
}

impl Frame {
    pub fn px(&self, x: f64) -> f64 {
        let f = (x - self.x.0) / (self.x.1 - self.x.0);
        f64::from(self.left) + f * f64::from(self.right - self.left)
    }

    /// y grows upwards in data and downwards on screen.
    pub fn py(&self, y: f64) -> f64 {
        let f = (y - self.y.0) / (self.y.1 - self.y.0);
        f64::from(self.bottom) - f * f64::from(self.bottom - self.top)
    }

    /// Title at the top, y gridlines with tick labels, optional numeric x ticks, axis titles.
    pub fn draw(&self, cv: &mut Canvas, title: &str, x_label: &str, y_label: &str, x_ticks: bool) {
        let th = Canvas::text_height(TICK_SCALE);
        let title_w = Canvas::text_width(title, TITLE_SCALE);
        let title_x = ((self.left + self.right - title_w) / 2).max(4);
        cv.text(title_x, 12, title, TITLE_SCALE, INK);

        for t in nice_ticks(self.y.0, self.y.1) {
            let y = self.py(t).round() as i32;
            cv.fill_rect(self.left, y, self.right, y + 1, GRID);
            cv.fill_rect(self.left - 5, y, self.left, y + 1, INK);
            let label = compact(t);
            let lw = Canvas::text_width(&label, TICK_SCALE);
            cv.text(self.left - 9 - lw, y - th / 2, &label, TICK_SCALE, INK);
        }
        if x_ticks {
            for t in nice_ticks(self.x.0, self.x.1) {
                let x = self.px(t).round() as i32;
                cv.fill_rect(x, self.top, x + 1, self.bottom, GRID);
                cv.fill_rect(x, self.bottom, x + 1, self.bottom + 5, INK);
                let label = compact(t);
                let lw = Canvas::text_width(&label, TICK_SCALE);
                cv.text(x - lw / 2, self.bottom + 9, &label, TICK_SCALE, INK);
            }
        }
        let xw = Canvas::text_width(x_label, TICK_SCALE);
        cv.text((self.left + self.right - xw) / 2, self.bottom + 18 + th, x_label, TICK_SCALE, INK);
        let yh = Canvas::text_width(y_label, TICK_SCALE);
        cv.text_up(10, ((self.top + self.bottom - yh) / 2).max(0), y_label, TICK_SCALE, INK);
    }

    /// The axis lines, drawn last so data never covers them.
    pub fn draw_box(&self, cv: &mut Canvas) {
        cv.stroke_rect(self.left - 1, self.top - 1, self.right + 1, self.bottom + 1, INK);
    }
}

const SWATCH: i32 = 16;
const ROW: i32 = 22;

/// Names longer than this many characters are shortened so the legend cannot eat the plot.
const MAX_NAME: usize = 24;

fn shorten(name: &str) -> String {
    if name.chars().count() <= MAX_NAME {
        name.to_string()
    } else {
        name.chars().take(MAX_NAME - 2).chain("..".chars()).collect()
    }
}

/// The pixel width of the legend box for these names (0 when there is nothing to list).
pub(crate) fn legend_width<'a>(names: impl IntoIterator<Item = &'a str>) -> i32 {
    let widest = names.into_iter().map(|n| Canvas::text_width(&shorten(n), TICK_SCALE)).max();
    widest.map_or(0, |w| w + SWATCH + 24)
}

/// A boxed legend with its top-left corner at (x, y): a colour swatch and a name per entry.
pub(crate) fn legend(cv: &mut Canvas, x: i32, y: i32, entries: &[(&str, [u8; 3])]) {
    if entries.is_empty() {
        return;
    }
    let w = legend_width(entries.iter().map(|e| e.0));
    let n = i32::try_from(entries.len()).unwrap_or(i32::MAX / ROW);
    let h = n.saturating_mul(ROW) + 8;
    cv.fill_rect(x, y, x + w, y.saturating_add(h), WHITE);
    cv.stroke_rect(x, y, x + w, y.saturating_add(h), INK);
    let th = Canvas::text_height(TICK_SCALE);
    for (i, (name, c)) in entries.iter().enumerate() {
        let row_y = y + 6 + i as i32 * ROW;
        cv.fill_rect(x + 8, row_y, x + 8 + SWATCH, row_y + SWATCH, *c);
        cv.text(x + 16 + SWATCH, row_y + (SWATCH - th) / 2, &shorten(name), TICK_SCALE, INK);
    }
}
