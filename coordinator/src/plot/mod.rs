//! Every picture MARLAS draws, with one palette and one PNG encoder: the run picture
//! (`run.png`), its animation (`run.gif`) and the tracking picture (`tracking.png`), drawn by a
//! small rasteriser with an embedded bitmap font; and the experiment and training charts
//! ([`chart`], with plotters, feature `charts`). No font files are read, so drawing works the
//! same in FROM-scratch containers and CI; ARCHITECTURE.md says why the run picture is not
//! drawn with plotters.

mod animation;
mod canvas;
#[cfg(feature = "charts")]
pub mod chart;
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
