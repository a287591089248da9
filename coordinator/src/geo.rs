//! Coordinates out: for a georeferenced field, every run also writes its trajectories as vehicle
//! waypoints, `trajectories.geojson` and `waypoints.csv` (`docs/MODEL.md`, "Coordinates").
//!
//! A waypoint is the centre of a cell a robot enters; a robot that stays in its cell (a wall, a
//! missed deadline, a failure) adds none, so consecutive waypoints are always distinct cells.
//! Each waypoint keeps the tick at which the robot reached it.
//!
//! `trajectories.geojson` is a FeatureCollection with one LineString per robot and the
//! properties `robot`, `collected` (data collected, undiscounted), `failed_at_tick` (null for a
//! robot that finished) and `waypoints`. For a WGS 84 field it follows RFC 7946 (longitude,
//! latitude, 7 decimals, about 1 cm). For any other CRS the coordinates are in the field's own
//! CRS (3 decimals) and the collection carries a `crs` member naming it, as the 2008 GeoJSON
//! format did: RFC 7946 allows only WGS 84, so such a file is a documented deviation that GDAL,
//! QGIS and most GIS tools read.

use std::path::Path;

use anyhow::Result;
use marlas_shared::geo::GeoRef;
use marlas_shared::{Cell, write_atomic};
use serde_json::{Value, json};

use crate::csv_rows::Fixed;
use crate::world::{Status, World};

/// One robot's waypoints: (tick, cell), consecutive cells distinct.
pub fn waypoints(trajectory: &[Cell]) -> Vec<(usize, Cell)> {
    let mut out: Vec<(usize, Cell)> = Vec::new();
    for (t, &c) in trajectory.iter().enumerate() {
        if out.last().is_none_or(|&(_, last)| last != c) {
            out.push((t, c));
        }
    }
    out
}

fn decimals(geo: &GeoRef) -> i32 {
    if geo.crs.kind == marlas_shared::geo::CrsKind::Geographic { 7 } else { 3 }
}

fn round(x: f64, d: i32) -> f64 {
    let k = 10f64.powi(d);
    (x * k).round() / k
}

/// The run's trajectories as GeoJSON (see the module doc).
pub fn geojson(world: &World, geo: &GeoRef) -> String {
    let d = decimals(geo);
    let collected = world.collected_by_robot();
    let features: Vec<Value> = world
        .trajectories()
        .iter()
        .enumerate()
        .map(|(i, traj)| {
            let points = waypoints(traj);
            let mut coords: Vec<Value> = points
                .iter()
                .map(|&(_, c)| {
                    let (x, y) = geo.centre(c);
                    json!([round(x, d), round(y, d)])
                })
                .collect();
            if coords.len() == 1 {
                // A LineString needs two positions: a robot that never moved repeats its cell.
                coords.push(coords[0].clone());
            }
            let failed = match world.status().get(i) {
                Some(Status::Failed(t)) => json!(t),
                _ => Value::Null,
            };
            json!({
                "type": "Feature",
                "geometry": { "type": "LineString", "coordinates": coords },
                "properties": {
                    "robot": i,
                    "collected": collected.get(i).copied().unwrap_or(0.0),
                    "failed_at_tick": failed,
                    "waypoints": points.len(),
                },
            })
        })
        .collect();
    let mut fc = json!({ "type": "FeatureCollection", "features": features });
    if !geo.crs.is_wgs84() {
        let name = match geo.crs.epsg {
            Some(code) => format!("urn:ogc:def:crs:EPSG::{code}"),
            None => geo.crs.name(),
        };
        fc["crs"] = json!({ "type": "name", "properties": { "name": name } });
    }
    let mut s = serde_json::to_string_pretty(&fc).expect("GeoJSON serialises");
    s.push('\n');
    s
}

/// `robot,seq,x,y,tick`: x and y are longitude and latitude for a geographic field, easting and
/// northing in the field's CRS otherwise.
pub fn waypoint_rows(world: &World, geo: &GeoRef) -> Vec<WaypointRow> {
    let d = decimals(geo) as usize;
    let mut rows = Vec::new();
    for (robot, traj) in world.trajectories().iter().enumerate() {
        for (seq, (tick, c)) in waypoints(traj).into_iter().enumerate() {
            let (x, y) = geo.centre(c);
            rows.push(WaypointRow { robot, seq, x: Fixed(x, d), y: Fixed(y, d), tick });
        }
    }
    rows
}

/// One line of `waypoints.csv`.
#[derive(Debug, Default, serde::Serialize)]
pub struct WaypointRow {
    pub robot: usize,
    pub seq: usize,
    pub x: Fixed,
    pub y: Fixed,
    pub tick: usize,
}

/// Writes both files into `dir` when the run has a georeference; nothing otherwise.
pub fn write(dir: &Path, world: &World, geo: Option<&GeoRef>) -> Result<()> {
    let Some(geo) = geo else {
        return Ok(());
    };
    write_atomic(&dir.join("trajectories.geojson"), geojson(world, geo).as_bytes())?;
    crate::csv_rows::write(&dir.join("waypoints.csv"), waypoint_rows(world, geo))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waypoints_skip_stays_and_keep_ticks() {
        let t = [Cell::new(0, 0), Cell::new(0, 0), Cell::new(0, 1), Cell::new(1, 1), Cell::new(1, 1)];
        assert_eq!(waypoints(&t), vec![(0, Cell::new(0, 0)), (2, Cell::new(0, 1)), (3, Cell::new(1, 1))]);
        assert_eq!(waypoints(&[]), vec![]);
    }
}
