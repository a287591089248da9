//! `tracking.png`: the run picture's field with, per robot, the path a vehicle executed on the
//! smoothed plan (thick, the robot's colour) under the planned grid path (thin, dark), as the
//! paper's water-tank figure puts planned and executed paths side by side.

use std::path::Path;

use marlas_shared::Cell;
use marlas_shared::field::Field;

use super::canvas::Canvas;
use super::color::palette;
use super::run::{INK, RunLayout, draw_field, draw_markers};
use crate::mission::Frame;
use crate::mission::track::{Kind, Track};

/// The title over the picture: which line is which.
pub const TITLE: &str = "planned grid path (thin) and executed path (thick)";

/// Draws `tracking.png` (see the module doc).
pub fn render_tracking(
    field: &Field,
    trajectories: &[Vec<Cell>],
    tracks: &[Track],
    frame: &Frame,
    path: &Path,
) -> std::io::Result<()> {
    draw_tracking(field, trajectories, tracks, frame).save_png(path)
}

/// The pixel position of a point in metres.
fn pixel(lay: &RunLayout, frame: &Frame, p: (f64, f64)) -> (f64, f64) {
    let (col, row) = frame.pixel(p.0, p.1);
    let k = f64::from(lay.cell);
    (f64::from(lay.map_x) + col * k, f64::from(lay.map_y) + row * k)
}

pub(crate) fn draw_tracking(field: &Field, trajectories: &[Vec<Cell>], tracks: &[Track], frame: &Frame) -> Canvas {
    let (mut cv, lay) = draw_field(field, TITLE);
    for t in tracks.iter().filter(|t| t.kind == Kind::Smoothed) {
        for pair in t.executed.windows(2) {
            let (a, b) = (pixel(&lay, frame, pair[0]), pixel(&lay, frame, pair[1]));
            cv.line(a.0, a.1, b.0, b.1, 3.0, palette(t.robot));
        }
    }
    for traj in trajectories {
        let cells: Vec<Cell> = crate::geo::waypoints(traj).into_iter().map(|(_, c)| c).collect();
        for pair in cells.windows(2) {
            let (a, b) = (lay.centre(pair[0]), lay.centre(pair[1]));
            cv.line(a.0, a.1, b.0, b.1, 1.0, INK);
        }
    }
    draw_markers(&mut cv, &lay, trajectories);
    cv
}
