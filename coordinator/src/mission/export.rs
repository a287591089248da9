//! Autopilot missions, one robot each: `mission-<robot>.waypoints` (the MAVLink plain-text
//! format `QGC WPL 110` that QGroundControl, Mission Planner, MAVProxy and pymavlink read) and
//! `mission-<robot>.plan` (QGroundControl's JSON plan), the same items in both.
//!
//! Item 0 of the `.waypoints` file is the home position (the robot's start cell; frame 0,
//! altitude 0), as Mission Planner and ArduPilot expect; the `.plan` file carries it as
//! `plannedHomePosition`. Then a `MAV_CMD_NAV_WAYPOINT` (16) for every waypoint of
//! `waypoints.csv`, in its order, at altitude 0 relative to home (frame 3,
//! `MAV_FRAME_GLOBAL_RELATIVE_ALT`: a surface vehicle), hold 0 s, acceptance radius 0 (the
//! autopilot's own). Before waypoint k a `MAV_CMD_DO_CHANGE_SPEED` (178; ground speed, frame 2)
//! sets the speed that arrives on schedule, `distance(k-1, k) / ((tick_k - tick_(k-1)) *
//! tick_period)` to the millimetre per second, whenever it differs from the speed before.
//! Coordinates have 8 decimals (about a millimetre).

use std::path::Path;

use anyhow::Result;
use marlas_shared::{Cell, write_atomic};
use serde_json::{Value, json};

use super::Missions;
use crate::world::World;

pub const MAV_CMD_NAV_WAYPOINT: u16 = 16;
pub const MAV_CMD_DO_CHANGE_SPEED: u16 = 178;
const MAV_FRAME_GLOBAL: u8 = 0;
const MAV_FRAME_MISSION: u8 = 2;
const MAV_FRAME_GLOBAL_RELATIVE_ALT: u8 = 3;
/// `MAV_TYPE_SURFACE_BOAT`.
pub const VEHICLE_TYPE: u8 = 11;
/// `MAV_AUTOPILOT_ARDUPILOTMEGA` (ArduPilot Rover drives boats; QGroundControl converts the
/// plan when it is loaded for another firmware).
pub const FIRMWARE_TYPE: u8 = 3;

/// One mission item: command, frame and the seven parameters (5-7: latitude, longitude, altitude).
#[derive(Debug, Clone, PartialEq)]
pub struct Item {
    pub command: u16,
    pub frame: u8,
    pub params: [f64; 7],
}

fn round(x: f64, d: i32) -> f64 {
    let k = 10f64.powi(d);
    (x * k).round() / k
}

/// A robot's mission: its home (latitude, longitude) and items (see the module doc).
pub fn items(trajectory: &[Cell], m: &Missions) -> ((f64, f64), Vec<Item>) {
    let points = crate::geo::waypoints(trajectory);
    let lat_lon = |c: Cell| {
        let (lon, lat) = m.geo.centre(c);
        (round(lat, 8), round(lon, 8))
    };
    let nav = |c: Cell| {
        let (lat, lon) = lat_lon(c);
        Item {
            command: MAV_CMD_NAV_WAYPOINT,
            frame: MAV_FRAME_GLOBAL_RELATIVE_ALT,
            params: [0.0, 0.0, 0.0, 0.0, lat, lon, 0.0],
        }
    };
    let home = points.first().map_or((0.0, 0.0), |&(_, c)| lat_lon(c));
    let mut out = Vec::new();
    let mut speed = f64::NAN;
    for (k, &(tick, cell)) in points.iter().enumerate() {
        if k > 0 {
            let (t0, c0) = points[k - 1];
            let metres = super::path::dist(m.frame.centre(c0), m.frame.centre(cell));
            let v = round(metres / ((tick - t0) as f64 * m.tick_period), 3);
            if v != speed {
                let params = [1.0, v, -1.0, 0.0, 0.0, 0.0, 0.0];
                out.push(Item { command: MAV_CMD_DO_CHANGE_SPEED, frame: MAV_FRAME_MISSION, params });
                speed = v;
            }
        }
        out.push(nav(cell));
    }
    (home, out)
}

/// The `QGC WPL 110` text: a header, then one tab-separated line per item (home first).
pub fn waypoints_text(home: (f64, f64), items: &[Item]) -> String {
    let mut s = String::from("QGC WPL 110\n");
    let line = |s: &mut String, seq: usize, current: u8, it: &Item| {
        let p = &it.params;
        s.push_str(&format!(
            "{seq}\t{current}\t{}\t{}\t{}\t{}\t{}\t{}\t{:.8}\t{:.8}\t{}\t1\n",
            it.frame, it.command, p[0], p[1], p[2], p[3], p[4], p[5], p[6]
        ));
    };
    let home_item = Item {
        command: MAV_CMD_NAV_WAYPOINT,
        frame: MAV_FRAME_GLOBAL,
        params: [0.0, 0.0, 0.0, 0.0, home.0, home.1, 0.0],
    };
    line(&mut s, 0, 1, &home_item);
    for (i, it) in items.iter().enumerate() {
        line(&mut s, i + 1, 0, it);
    }
    s
}

/// The QGroundControl plan (format version 1, mission version 2; fields as QGroundControl's
/// "Plan File Format" documents them). Items that take an altitude carry `Altitude`,
/// `AltitudeMode` (1: relative to home) and `AMSLAltAboveTerrain`, as QGroundControl writes them.
pub fn plan_json(home: (f64, f64), items: &[Item], cruise_speed: f64) -> String {
    let items: Vec<Value> = items
        .iter()
        .enumerate()
        .map(|(i, it)| {
            let mut v = json!({
                "autoContinue": true,
                "command": it.command,
                "doJumpId": i + 1,
                "frame": it.frame,
                "params": it.params,
                "type": "SimpleItem",
            });
            if it.command == MAV_CMD_NAV_WAYPOINT {
                v["AMSLAltAboveTerrain"] = Value::Null;
                v["Altitude"] = json!(it.params[6]);
                v["AltitudeMode"] = json!(1);
            }
            v
        })
        .collect();
    let plan = json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "MARLAS",
        "geoFence": { "circles": [], "polygons": [], "version": 2 },
        "rallyPoints": { "points": [], "version": 2 },
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_TYPE,
            "vehicleType": VEHICLE_TYPE,
            "cruiseSpeed": cruise_speed,
            "hoverSpeed": cruise_speed,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [home.0, home.1, 0.0],
            "items": items,
        },
    });
    let mut s = serde_json::to_string_pretty(&plan).expect("a plan serialises");
    s.push('\n');
    s
}

/// Writes both files of every robot into `dir`.
pub fn write(dir: &Path, world: &World, m: &Missions) -> Result<()> {
    for (robot, traj) in world.trajectories().iter().enumerate() {
        let (home, items) = items(traj, m);
        let fastest =
            items.iter().filter(|it| it.command == MAV_CMD_DO_CHANGE_SPEED).map(|it| it.params[1]).fold(0.0, f64::max);
        let cruise = m.vehicle.map_or(fastest, |v| v.speed);
        write_atomic(&dir.join(format!("mission-{robot}.waypoints")), waypoints_text(home, &items).as_bytes())?;
        write_atomic(&dir.join(format!("mission-{robot}.plan")), plan_json(home, &items, cruise).as_bytes())?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::MissionKeys;
    use marlas_shared::Grid;
    use marlas_shared::geo::GeoRef;

    fn missions(period: f64) -> Missions {
        let keys = MissionKeys { missions: Some(true), tick_period: Some(period), vehicle: None };
        keys.resolve(Some(&GeoRef::local(250.0, 6.13, 49.61).unwrap()), Grid::new(10, 10)).unwrap().unwrap()
    }

    #[test]
    fn speeds_keep_the_schedule_and_change_only_when_they_must() {
        let m = missions(125.0);
        let c = |r, col| Cell::new(r, col);
        // East, east (one tick each: 2 m/s), wait a tick then south-east (sqrt 2 * 250 m in 2 ticks).
        let traj = [c(0, 0), c(0, 1), c(0, 2), c(0, 2), c(1, 3)];
        let (home, items) = items(&traj, &m);
        let commands: Vec<u16> = items.iter().map(|i| i.command).collect();
        assert_eq!(commands, [16, 178, 16, 16, 178, 16]);
        assert!((items[1].params[1] - 2.0).abs() < 0.002, "{:?}", items[1]);
        assert!((items[4].params[1] - 2f64.sqrt()).abs() < 0.002, "{:?}", items[4]);
        let (lon, lat) = m.geo.centre(c(0, 0));
        assert_eq!((home, items[0].params[4], items[0].params[5]), ((round(lat, 8), round(lon, 8)), home.0, home.1));
        let text = waypoints_text(home, &items);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "QGC WPL 110");
        assert_eq!(lines.len(), 8);
        assert!(lines[1].starts_with("0\t1\t0\t16\t"), "{}", lines[1]);
        assert!(lines[3].starts_with("2\t0\t2\t178\t1\t2\t-1\t0\t"), "{}", lines[3]);
        assert!(lines.iter().skip(1).all(|l| l.split('\t').count() == 12));
    }

    #[test]
    fn the_plan_has_the_documented_fields() {
        let m = missions(125.0);
        let (home, items) = items(&[Cell::new(2, 2), Cell::new(2, 3)], &m);
        let plan: Value = serde_json::from_str(&plan_json(home, &items, 2.0)).unwrap();
        assert_eq!((plan["fileType"].as_str(), plan["version"].as_u64()), (Some("Plan"), Some(1)));
        let mission = &plan["mission"];
        assert_eq!(mission["vehicleType"], 11);
        assert_eq!(mission["plannedHomePosition"], json!([home.0, home.1, 0.0]));
        let it = mission["items"].as_array().unwrap();
        assert_eq!(it.len(), 3);
        assert_eq!((it[1]["command"].as_u64(), it[1]["doJumpId"].as_u64()), (Some(178), Some(2)));
        assert!(it[1].get("Altitude").is_none());
        assert_eq!((it[2]["frame"].as_u64(), it[2]["AltitudeMode"].as_u64()), (Some(3), Some(1)));
        assert!(it[2]["AMSLAltAboveTerrain"].is_null());
    }
}
