//! Dependency-free drawing of the run picture (`run.png`), its animation (`run.gif`) and the
//! tracking picture (`tracking.png`).
//!
//! Text uses an embedded bitmap font, so rendering needs no font files and works the same in
//! FROM-scratch containers and CI. The experiment and training charts are drawn with plotters
//! in `marlas` (`launch/src/chart/`); ARCHITECTURE.md says why the run picture stays here.

mod animation;
mod canvas;
mod color;
mod font;
mod label;
mod run;
#[cfg(test)]
mod tests;
mod tracking;

pub use animation::render_gif;
pub use canvas::Canvas;
pub use color::{colormap, palette};
pub use label::compact;
pub use run::{draw_run, render_run};
pub use tracking::render_tracking;
