//! The picture of one run, as in the paper's figures: the field as a heat map with every
//! robot's path drawn over it, a colour bar, and an optional title.

use std::path::Path;

use marlas_shared::Cell;
use marlas_shared::field::Field;

use super::canvas::Canvas;
use super::color::{colormap, palette};
use super::label::compact;

const MARGIN: i32 = 16;
const TEXT_SCALE: u32 = 2;
const BAR_GAP: i32 = 20;
const BAR_W: i32 = 20;
pub(crate) const WHITE: [u8; 3] = [255, 255, 255];
pub(crate) const INK: [u8; 3] = [20, 20, 20];
/// Nodata cells (walls): light grey with a darker diagonal hatch.
pub(crate) const NODATA: [u8; 3] = [200, 200, 200];
pub(crate) const HATCH: [u8; 3] = [150, 150, 150];
/// The heat map's longer side aims at this many pixels, so images are about 600-800 px.
const TARGET_SIDE: usize = 720;

/// Where everything goes; shared by the renderer and its tests so both agree on geometry.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RunLayout {
    pub cell: i32,
    pub map_x: i32,
    pub map_y: i32,
    pub bar_x: i32,
    pub bar_h: i32,
    pub width: u32,
    pub height: u32,
}

impl RunLayout {
    pub fn new(h: usize, w: usize, has_title: bool, max_label: &str) -> Self {
        let side = h.max(w).max(1);
        // Integer cells keep every cell the same size; huge fields fall back to 1 px per cell.
        let cell = (TARGET_SIDE / side).clamp(1, TARGET_SIDE) as i32;
        let to_px = |n: usize| i32::try_from(n).unwrap_or(i32::MAX / 2).saturating_mul(cell);
        let (map_w, map_h) = (to_px(w), to_px(h));
        let title_h = if has_title { Canvas::text_height(TEXT_SCALE) + MARGIN } else { 0 };
        let (map_x, map_y) = (MARGIN, MARGIN + title_h);
        let bar_x = map_x.saturating_add(map_w) + BAR_GAP;
        // A very flat field still gets a readable colour bar with separated labels.
        let bar_h = map_h.max(4 * Canvas::text_height(TEXT_SCALE));
        let label_w = Canvas::text_width(max_label, TEXT_SCALE).max(Canvas::text_width("0", TEXT_SCALE));
        let width = bar_x + BAR_W + 8 + label_w + MARGIN;
        let height = map_y.saturating_add(bar_h) + MARGIN;
        Self { cell, map_x, map_y, bar_x, bar_h, width: width.max(1) as u32, height: height.max(1) as u32 }
    }

    /// The pixel coordinates of a cell's centre.
    pub fn centre(&self, c: Cell) -> (f64, f64) {
        let k = f64::from(self.cell);
        (f64::from(self.map_x) + (f64::from(c.col) + 0.5) * k, f64::from(self.map_y) + (f64::from(c.row) + 0.5) * k)
    }
}

/// The heat-map colour of a value: the field is scaled to its own max (an all-zero field is
/// uniformly the bottom colour rather than a division by zero).
pub(crate) fn heat(value: f64, max: f64) -> [u8; 3] {
    colormap(if max > 0.0 { value / max } else { 0.0 })
}

/// The picture of a run: heat map, per-robot paths through cell centres (start as a circle,
/// end as a triangle, both outlined in white), a colour bar with 0/max labels and an optional
/// title. Nodata cells are grey and hatched. Cells outside the field are drawn where they would
/// be and clipped.
pub fn render_run(field: &Field, trajectories: &[Vec<Cell>], title: &str, path: &Path) -> std::io::Result<()> {
    draw_run(field, trajectories, title).save_png(path)
}

/// [`render_run`]'s picture as a canvas (RGB pixels), for callers that show it themselves.
pub fn draw_run(field: &Field, trajectories: &[Vec<Cell>], title: &str) -> Canvas {
    let (mut cv, lay) = draw_field(field, title);
    // Paths first, markers after, so no path hides another robot's start or end.
    for (i, traj) in trajectories.iter().enumerate() {
        for pair in traj.windows(2) {
            let (a, b) = (lay.centre(pair[0]), lay.centre(pair[1]));
            cv.line(a.0, a.1, b.0, b.1, 2.5, palette(i));
        }
    }
    draw_markers(&mut cv, &lay, trajectories);
    cv
}

/// Every robot's start as a circle and end as a triangle, outlined in white.
pub(crate) fn draw_markers(cv: &mut Canvas, lay: &RunLayout, trajectories: &[Vec<Cell>]) {
    let r = (f64::from(lay.cell) * 0.3).clamp(4.0, 12.0);
    for (i, traj) in trajectories.iter().enumerate() {
        if let (Some(&first), Some(&last)) = (traj.first(), traj.last()) {
            let (sx, sy) = lay.centre(first);
            cv.circle(sx, sy, r, palette(i), Some(WHITE));
            let (ex, ey) = lay.centre(last);
            cv.triangle(ex, ey, r * 1.2, palette(i), Some(WHITE));
        }
    }
}

/// The title, the heat map with its nodata cells and the colour bar; the layout to draw on.
pub(crate) fn draw_field(field: &Field, title: &str) -> (Canvas, RunLayout) {
    let (h, w) = (field.h(), field.w());
    let max = field.max();
    let max_label = compact(max);
    let lay = RunLayout::new(h, w, !title.is_empty(), &max_label);
    let mut cv = Canvas::new(lay.width, lay.height, WHITE);

    if !title.is_empty() {
        cv.text(MARGIN, MARGIN, title, TEXT_SCALE, INK);
    }
    let nodata = field.nodata();
    for (i, &v) in field.data().iter().enumerate().take(h.saturating_mul(w)) {
        let (r, c) = ((i / w) as i32, (i % w) as i32);
        let x = lay.map_x + c * lay.cell;
        let y = lay.map_y + r * lay.cell;
        if nodata.is_some_and(|m| m[i]) {
            cv.fill_rect(x, y, x + lay.cell, y + lay.cell, NODATA);
            if lay.cell >= 6 {
                let (x0, y0, k) = (f64::from(x), f64::from(y), f64::from(lay.cell));
                cv.line(x0 + 0.5, y0 + k - 0.5, x0 + k - 0.5, y0 + 0.5, 1.0, HATCH);
            }
        } else {
            cv.fill_rect(x, y, x + lay.cell, y + lay.cell, heat(v, max));
        }
    }

    // Colour bar: max at the top, 0 at the bottom, matching the heat map's scaling.
    let steps = lay.bar_h.max(1);
    for y in 0..steps {
        let t = 1.0 - f64::from(y) / f64::from((steps - 1).max(1));
        let c = colormap(t);
        cv.fill_rect(lay.bar_x, lay.map_y + y, lay.bar_x + BAR_W, lay.map_y + y + 1, c);
    }
    cv.stroke_rect(lay.bar_x - 1, lay.map_y - 1, lay.bar_x + BAR_W + 1, lay.map_y + lay.bar_h + 1, INK);
    let lx = lay.bar_x + BAR_W + 8;
    cv.text(lx, lay.map_y, &max_label, TEXT_SCALE, INK);
    let bottom = lay.map_y + lay.bar_h - Canvas::text_height(TEXT_SCALE);
    cv.text(lx, bottom, "0", TEXT_SCALE, INK);
    (cv, lay)
}
