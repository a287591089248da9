//! Dependency-free plotting for run pictures and experiment charts, written as PNG.
//!
//! Text uses an embedded bitmap font, so rendering needs no font files and works the same in
//! FROM-scratch containers and CI.

mod animation;
mod axes;
mod canvas;
mod chart;
mod color;
mod font;
mod run;
#[cfg(test)]
mod tests;

pub use animation::render_gif;
pub use axes::compact;
pub use canvas::Canvas;
pub use chart::{Bars, CHART_H, CHART_W, Series, bar_chart, line_chart};
pub use color::{colormap, palette};
pub use run::render_run;
