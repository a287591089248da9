//! `marlas sim` on the real GeoTIFFs: the run writes waypoints, and its GeoJSON is valid
//! (read back by the `geojson` crate, checked against RFC 7946's rules) and where it should be.

use std::path::{Path, PathBuf};

use clap::Parser;
use geojson::{GeoJson, Value};

use crate::sim::{SimArgs, run};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    sim: SimArgs,
}

fn sim(out: &Path, extra: &[&str]) {
    let mut v = vec!["x", "--horizon", "60", "--out", out.to_str().unwrap()];
    v.extend_from_slice(extra);
    run(&Cli::parse_from(v).sim).unwrap_or_else(|e| panic!("{e:#}"));
}

fn out(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("marlas-geo-{name}-{}", std::process::id()))
}

/// Parses the file with the `geojson` crate and checks the RFC 7946 rules that matter here:
/// a FeatureCollection of LineStrings with two or more positions of two numbers, and exactly the
/// documented properties. Returns every position.
fn read_back(path: &Path, robots: usize) -> (serde_json::Value, Vec<(f64, f64)>) {
    let text = std::fs::read_to_string(path).unwrap();
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    let GeoJson::FeatureCollection(fc) = text.parse::<GeoJson>().unwrap() else {
        panic!("not a FeatureCollection");
    };
    assert_eq!(fc.features.len(), robots);
    let mut all = Vec::new();
    for (i, f) in fc.features.iter().enumerate() {
        let Some(Value::LineString(line)) = f.geometry.as_ref().map(|g| &g.value) else {
            panic!("feature {i} is not a LineString");
        };
        assert!(line.len() >= 2, "a LineString needs two or more positions");
        for p in line {
            assert_eq!(p.len(), 2, "positions are [x, y]");
            all.push((p[0], p[1]));
        }
        let props = f.properties.as_ref().expect("properties");
        let mut keys: Vec<&str> = props.keys().map(String::as_str).collect();
        keys.sort();
        assert_eq!(keys, ["collected", "failed_at_tick", "robot", "waypoints"], "closed set of properties");
        assert_eq!(props["robot"], serde_json::json!(i));
        assert!(props["collected"].as_f64().is_some_and(|c| c >= 0.0));
    }
    (raw, all)
}

#[test]
fn luxembourg_waypoints_are_in_luxembourg() {
    let dir = out("lux");
    let lux = marlas_shared::field::shared_data("lux_elev_wgs84.tif");
    sim(&dir, &["--field", lux.to_str().unwrap(), "--fail", "2@30"]);
    let (raw, points) = read_back(&dir.join("trajectories.geojson"), 5);
    assert!(raw.get("crs").is_none(), "WGS 84 output is plain RFC 7946: no crs member");
    for (lon, lat) in &points {
        assert!((-180.0..=180.0).contains(lon) && (-90.0..=90.0).contains(lat));
        assert!((5.7..=6.6).contains(lon) && (49.4..=50.2).contains(lat), "({lon}, {lat}) is outside Luxembourg");
    }
    assert_eq!(raw["features"][2]["properties"]["failed_at_tick"], serde_json::json!(30));
    assert!(raw["features"][0]["properties"]["failed_at_tick"].is_null());
    // waypoints.csv: the same positions, with seq and tick.
    let csv = std::fs::read_to_string(dir.join("waypoints.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("robot,seq,x,y,tick"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert!(rows.iter().all(|r| r.len() == 5 && (5.7..=6.6).contains(&r[2]) && (49.4..=50.2).contains(&r[3])));
    assert_eq!(rows[0][..2], [0.0, 0.0]);
    assert!(rows.windows(2).all(|w| w[0][0] != w[1][0] || (w[1][1] == w[0][1] + 1.0 && w[1][4] > w[0][4])));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn meuse_geojson_names_its_crs() {
    let dir = out("meuse");
    let meuse = marlas_shared::field::shared_data("meuse_rd.tif");
    sim(&dir, &["--field", meuse.to_str().unwrap(), "--size", "40x30", "--agents", "3"]);
    let (raw, points) = read_back(&dir.join("trajectories.geojson"), 3);
    let name = raw["crs"]["properties"]["name"].as_str().expect("a crs member naming the CRS");
    assert!(!name.is_empty() && name != "unknown CRS", "{name}");
    // RD coordinates near Stein: easting about 178-182 km, northing 329-334 km.
    for (x, y) in points {
        assert!((170_000.0..190_000.0).contains(&x) && (320_000.0..340_000.0).contains(&y), "({x}, {y})");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_plain_field_with_cell_size_and_origin_gets_waypoints_and_others_none() {
    let dir = out("local");
    sim(&dir, &["--cell-size", "100", "--origin", "-59.6,13.3"]);
    let (_, points) = read_back(&dir.join("trajectories.geojson"), 5);
    // 30 cells of 100 m: within 3 km east and south of the origin.
    assert!(points.iter().all(|&(lon, lat)| (-59.6..-59.57).contains(&lon) && (13.27..13.3).contains(&lat)));
    let plain = out("plain");
    sim(&plain, &[]);
    assert!(!plain.join("trajectories.geojson").exists() && !plain.join("waypoints.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&plain).ok();
}
