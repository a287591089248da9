//! Plans a vehicle can load and follow, for a georeferenced run (docs/MODEL.md, "Missions and
//! vehicles"). Three run-spec keys, all optional, none written back when left out (so a run
//! without them has the same `spec.toml` and `summary.json` as before they existed):
//!
//! - `missions = true`: every robot's waypoints as an autopilot mission,
//!   `mission-<robot>.waypoints` (MAVLink `QGC WPL 110`) and `mission-<robot>.plan`
//!   (QGroundControl), with speed changes that keep the plan's schedule ([`export`]).
//! - `tick_period`: the seconds one tick stands for (the schedule of missions and tracking).
//! - `[vehicle]`: `speed` (top speed, m/s) and `turn_radius` (m). Every grid path is smoothed into
//!   one that vehicle can follow, a simulated vehicle tracks the smoothed and the raw path, and
//!   the run writes `tracking.csv` and `tracking.png` ([`track`], [`crate::plot::render_tracking`]).
//!
//! Everything is checked when the run is resolved, before any robot starts: a key that cannot be
//! met is refused naming it.

mod dubins;
pub mod export;
pub mod frame;
mod path;
pub mod track;

use std::path::Path;

use anyhow::{Context, Result};
use marlas_shared::Grid;
use marlas_shared::geo::{CrsKind, GeoRef};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::world::World;
pub use frame::Frame;

/// The run-spec keys (flattened into the spec's top level; `vehicle` is a table).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MissionKeys {
    /// Write `mission-<robot>.waypoints` and `mission-<robot>.plan` (needs a georeference in
    /// longitude/latitude).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub missions: Option<bool>,
    /// Seconds per tick: waypoint k of a robot is due at `tick * tick_period`. Default with a
    /// `[vehicle]`: the time its top speed needs for the longest (diagonal) move.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tick_period: Option<f64>,
    /// The vehicle every robot is, for tracking.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<Vehicle>,
}

/// A surface vehicle: speed between 0 and `speed`, changed at once, and a path curvature of at
/// most `1 / turn_radius` (a Dubins car that may slow down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Top speed, metres per second.
    pub speed: f64,
    /// Smallest turning radius, metres.
    pub turn_radius: f64,
}

/// A key that cannot be met, named.
#[derive(Debug, Error, PartialEq)]
#[error("{0}")]
pub struct MissionError(pub String);

/// What the keys resolve to for one run: `None` from [`MissionKeys::resolve`] when none asks
/// for anything.
#[derive(Debug, Clone, PartialEq)]
pub struct Missions {
    /// Write the mission files.
    pub export: bool,
    pub tick_period: f64,
    pub vehicle: Option<Vehicle>,
    /// Cells in metres (a local plane for a geographic field).
    pub frame: Frame,
    pub geo: GeoRef,
}

fn positive(key: &str, v: f64, unit: &str) -> Result<(), MissionError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(MissionError(format!("{key} = {v}: must be a positive number of {unit}")))
    }
}

impl Vehicle {
    /// Refuses a vehicle that cannot move or turn, naming the key.
    pub fn validate(&self) -> Result<(), MissionError> {
        positive("vehicle.speed", self.speed, "metres per second")?;
        positive("vehicle.turn_radius", self.turn_radius, "metres")
    }
}

impl MissionKeys {
    /// Checks the keys against the run's georeference and grid.
    pub fn resolve(&self, geo: Option<&GeoRef>, grid: Grid) -> Result<Option<Missions>, MissionError> {
        let export = self.missions == Some(true);
        if let Some(p) = self.tick_period {
            positive("tick_period", p, "seconds")?;
        }
        if let Some(v) = &self.vehicle {
            v.validate()?;
        }
        if !export && self.vehicle.is_none() {
            return Ok(None);
        }
        let asked = if export { "missions = true" } else { "[vehicle]" };
        let geo = geo.ok_or_else(|| {
            MissionError(format!(
                "{asked} needs a georeferenced field: a GeoTIFF, or --cell-size and --origin (docs/MODEL.md, \"Coordinates\")"
            ))
        })?;
        if export && geo.crs.kind != CrsKind::Geographic {
            return Err(MissionError(format!(
                "missions = true writes longitude/latitude, but the field is in {} ({:?}): reproject it to WGS 84 first",
                geo.crs.name(),
                geo.crs.kind
            )));
        }
        let frame = Frame::of(geo, grid).map_err(|why| MissionError(format!("{asked}: {why}")))?;
        let tick_period = match (self.tick_period, &self.vehicle) {
            (Some(p), _) => p,
            (None, Some(v)) => frame.longest_move() / v.speed,
            (None, None) => {
                return Err(MissionError(
                    "missions = true needs tick_period (the seconds one tick stands for) or a [vehicle] table to derive it from".into(),
                ));
            }
        };
        positive("tick_period", tick_period, "seconds")?;
        Ok(Some(Missions { export, tick_period, vehicle: self.vehicle, frame, geo: geo.clone() }))
    }
}

/// Writes the mission files and the tracking report of a finished run into `dir`.
pub fn write(dir: &Path, world: &World, m: &Missions) -> Result<()> {
    if m.export {
        export::write(dir, world, m)?;
    }
    if let Some(v) = &m.vehicle {
        let tracks = track::track_all(world.trajectories(), m, v, world.grid());
        track::write(dir, &tracks)?;
        let png = dir.join("tracking.png");
        crate::plot::render_tracking(world.field(), world.trajectories(), &tracks, &m.frame, &png)
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geo() -> GeoRef {
        GeoRef::local(250.0, 6.13, 49.61).unwrap()
    }

    #[test]
    fn keys_are_checked_and_named() {
        let grid = Grid::new(10, 10);
        let err = |k: MissionKeys, g: Option<&GeoRef>| k.resolve(g, grid).unwrap_err().0;
        let boat = |speed, turn_radius| Some(Vehicle { speed, turn_radius });
        assert_eq!(MissionKeys::default().resolve(None, grid), Ok(None));
        let off = MissionKeys { missions: Some(false), ..Default::default() };
        assert_eq!(off.resolve(None, grid), Ok(None));
        let on = MissionKeys { missions: Some(true), tick_period: Some(60.0), vehicle: None };
        assert!(err(on.clone(), None).starts_with("missions = true needs a georeferenced field"));
        let e = err(MissionKeys { vehicle: boat(0.0, 10.0), ..Default::default() }, Some(&geo()));
        assert_eq!(e, "vehicle.speed = 0: must be a positive number of metres per second");
        let e = err(MissionKeys { vehicle: boat(2.0, -1.0), ..Default::default() }, Some(&geo()));
        assert_eq!(e, "vehicle.turn_radius = -1: must be a positive number of metres");
        assert!(
            err(MissionKeys { vehicle: boat(2.0, 10.0), ..Default::default() }, None).starts_with("[vehicle] needs")
        );
        let e = err(MissionKeys { tick_period: Some(f64::NAN), ..on.clone() }, Some(&geo()));
        assert_eq!(e, "tick_period = NaN: must be a positive number of seconds");
        let e = err(MissionKeys { tick_period: None, ..on.clone() }, Some(&geo()));
        assert!(e.contains("needs tick_period"), "{e}");
        let mut projected = geo();
        projected.crs = marlas_shared::geo::Crs { kind: CrsKind::Projected, epsg: Some(2169), citation: None };
        assert!(err(on.clone(), Some(&projected)).contains("EPSG:2169"));
        // A projected field still has metres for a vehicle.
        let v = MissionKeys { vehicle: boat(2.0, 10.0), ..Default::default() };
        assert!(v.resolve(Some(&projected), grid).unwrap().is_some());
    }

    #[test]
    fn the_tick_period_defaults_to_a_diagonal_at_top_speed() {
        let keys = MissionKeys { vehicle: Some(Vehicle { speed: 2.0, turn_radius: 10.0 }), ..Default::default() };
        let m = keys.resolve(Some(&geo()), Grid::new(10, 10)).unwrap().unwrap();
        // 250 m cells at the origin's latitude; the frame measures at the grid's centre, 1.25 km
        // south, where a degree of longitude is a few centimetres longer.
        let diagonal = 250.0 * 2f64.sqrt();
        assert!((m.tick_period - diagonal / 2.0).abs() < 0.05, "{}", m.tick_period);
        assert!(!m.export);
    }
}
