//! Missions an autopilot loads and paths a boat can follow: pymavlink (installed from PyPI into a
//! virtual environment) reads every `mission-<robot>.waypoints` of a Luxembourg run with the
//! waypoints of `waypoints.csv`; the `.plan` files carry QGroundControl's fields; a 2 m/s boat
//! with a 10 m turning radius on 250 m cells passes through the planned cells; `marlas run`
//! writes the same files as `marlas sim`; and keys that cannot be met are refused by name.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::support::*;

/// The pymavlink version the test installs (the current release when the test was written).
const PYMAVLINK: &str = "pymavlink==2.4.50";

/// Loads every waypoint file named on the command line with `MAVWPLoader().load` and prints, per
/// file, every item as [seq, command, frame, x (latitude), y (longitude), z].
const LOAD: &str = r#"
import json, sys
from pymavlink import mavwp
out = {}
for name in sys.argv[1:]:
    loader = mavwp.MAVWPLoader()
    n = loader.load(name)
    items = [loader.wp(i) for i in range(loader.count())]
    assert n == len(items)
    out[name] = [[w.seq, w.command, w.frame, w.x, w.y, w.z] for w in items]
print(json.dumps(out))
"#;

/// A Python with pymavlink: `MARLAS_PYMAVLINK_PYTHON` if set, else a virtual environment beside
/// the binaries (`target/pymavlink-venv`, made and filled from PyPI on first use; `.ci/run`
/// fills it before the tests). `None` (the test is skipped) only when there is no python3.
fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MARLAS_PYMAVLINK_PYTHON") {
        return Some(PathBuf::from(p));
    }
    if Command::new("python3").arg("--version").output().is_err() {
        eprintln!("SKIPPED: no python3 on PATH, so pymavlink cannot read the missions");
        return None;
    }
    let venv = bin_dir().parent().expect("target/<profile> has a parent").join("pymavlink-venv");
    let py = venv.join("bin/python");
    let has = |py: &Path| Command::new(py).args(["-c", "import pymavlink"]).stderr(Stdio::null()).status();
    if !has(&py).is_ok_and(|s| s.success()) {
        run_ok(Command::new("python3").args(["-m", "venv"]).arg(&venv), Duration::from_secs(120));
        run_ok(
            Command::new(&py).args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", PYMAVLINK]),
            Duration::from_secs(300),
        );
    }
    Some(py)
}

fn spec(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("spec-in.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn lux() -> String {
    marlas_shared::field::shared_data("lux_elev_wgs84.tif").display().to_string()
}

/// waypoints.csv as robot -> [(x, y)] in order.
fn csv_waypoints(path: &Path) -> Vec<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let (robot, seq): (usize, usize) = (f[0].parse().unwrap(), f[1].parse().unwrap());
        if out.len() <= robot {
            out.resize(robot + 1, Vec::new());
        }
        assert_eq!(out[robot].len(), seq, "waypoints.csv is in order");
        out[robot].push((f[2].parse().unwrap(), f[3].parse().unwrap()));
    }
    out
}

#[test]
fn pymavlink_reads_every_mission_of_a_luxembourg_run_as_waypoints_csv() {
    let Some(py) = python() else { return };
    let dir = out_dir("missions-lux");
    let out = dir.join("out");
    let s = spec(&dir, &format!("field = {:?}\nagents = 4\nmissions = true\ntick_period = 600\n", lux()));
    sim(&["--spec", s.to_str().unwrap()], &out);
    let csv = csv_waypoints(&out.join("waypoints.csv"));
    assert_eq!(csv.len(), 4);
    let files: Vec<String> = (0..4).map(|r| out.join(format!("mission-{r}.waypoints")).display().to_string()).collect();
    let o = run_ok(Command::new(&py).arg("-c").arg(LOAD).args(&files), Duration::from_secs(60));
    let loaded: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut total = 0;
    for (robot, file) in files.iter().enumerate() {
        let items = loaded[file].as_array().unwrap();
        // Item 0 is home, the start cell, in frame 0; then waypoints and speed changes only.
        assert_eq!((items[0][0].as_u64(), items[0][1].as_u64(), items[0][2].as_u64()), (Some(0), Some(16), Some(0)));
        let nav: Vec<&serde_json::Value> = items[1..].iter().filter(|w| w[1] == 16).collect();
        assert!(items[1..].iter().all(|w| w[1] == 16 || w[1] == 178), "{file}");
        assert_eq!(nav.len(), csv[robot].len(), "{file}: count");
        for (k, (w, &(lon, lat))) in nav.iter().zip(&csv[robot]).enumerate() {
            let (x, y) = (w[3].as_f64().unwrap(), w[4].as_f64().unwrap());
            assert!((x - lat).abs() <= 1e-7 && (y - lon).abs() <= 1e-7, "{file} waypoint {k}: {x},{y} vs {lat},{lon}");
            assert_eq!((w[2].as_u64(), w[5].as_f64()), (Some(3), Some(0.0)), "surface: relative frame, altitude 0");
        }
        assert_eq!((items[0][3].as_f64(), items[0][4].as_f64()), (nav[0][3].as_f64(), nav[0][4].as_f64()));
        total += nav.len();
        check_plan(&out.join(format!("mission-{robot}.plan")), &csv[robot]);
    }
    eprintln!("pymavlink read {total} waypoints of 4 robots, as waypoints.csv");
}

/// The `.plan` file: the fields QGroundControl's "Plan File Format" documents, the same
/// waypoints, speed changes between them.
fn check_plan(path: &Path, csv: &[(f64, f64)]) {
    let plan = json(path);
    assert_eq!(plan["fileType"], "Plan");
    assert_eq!(plan["version"], 1);
    assert!(plan["groundStation"].is_string());
    assert_eq!(plan["geoFence"]["version"], 2);
    assert_eq!(plan["rallyPoints"]["version"], 2);
    let m = &plan["mission"];
    assert_eq!(m["version"], 2);
    assert_eq!(m["vehicleType"], 11, "MAV_TYPE_SURFACE_BOAT");
    assert!(m["firmwareType"].is_u64() && m["cruiseSpeed"].is_number() && m["hoverSpeed"].is_number());
    let home = m["plannedHomePosition"].as_array().unwrap();
    assert!(
        (home[0].as_f64().unwrap() - csv[0].1).abs() <= 1e-7 && (home[1].as_f64().unwrap() - csv[0].0).abs() <= 1e-7
    );
    let items = m["items"].as_array().unwrap();
    let mut nav = Vec::new();
    for (i, it) in items.iter().enumerate() {
        assert_eq!(it["type"], "SimpleItem");
        assert_eq!(it["doJumpId"], i as u64 + 1);
        assert_eq!(it["autoContinue"], true);
        assert_eq!(it["params"].as_array().unwrap().len(), 7);
        match it["command"].as_u64() {
            Some(16) => {
                assert_eq!((it["frame"].as_u64(), it["AltitudeMode"].as_u64()), (Some(3), Some(1)));
                assert!(it["AMSLAltAboveTerrain"].is_null() && it["Altitude"] == 0.0);
                nav.push((it["params"][5].as_f64().unwrap(), it["params"][4].as_f64().unwrap()));
            }
            Some(178) => assert!(it["params"][1].as_f64().unwrap() > 0.0, "a speed change sets a speed"),
            other => panic!("{}: unexpected command {other:?}", path.display()),
        }
    }
    assert_eq!(nav.len(), csv.len());
    assert!(nav.iter().zip(csv).all(|(a, b)| (a.0 - b.0).abs() <= 1e-7 && (a.1 - b.1).abs() <= 1e-7));
}

/// robot, path, cell_fraction, cross_track_mean_m, cross_track_max_m of `tracking.csv`.
fn tracking(path: &Path) -> Vec<(usize, String, f64, f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let head: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (f, m, x) = (col("cell_fraction"), col("cross_track_mean_m"), col("cross_track_max_m"));
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (
                v[0].parse().unwrap(),
                v[1].to_string(),
                v[f].parse().unwrap(),
                v[m].parse().unwrap(),
                v[x].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_boat_on_250_m_cells_passes_through_the_planned_cells_of_the_smoothed_plan() {
    let dir = out_dir("missions-boat");
    let out = dir.join("out");
    let s = spec(
        &dir,
        "cell_size = 250.0\norigin = [6.13, 49.61]\nmissions = true\n[vehicle]\nspeed = 2\nturn_radius = 10\n",
    );
    sim(&["--spec", s.to_str().unwrap(), "--field", "cshape"], &out);
    let rows = tracking(&out.join("tracking.csv"));
    assert_eq!(rows.len(), 10, "5 robots, smoothed and raw");
    for (robot, kind, fraction, mean, max) in &rows {
        eprintln!(
            "robot {robot} {kind:>8}: {:.1} % of planned cells, cross-track mean {mean:.2} m, max {max:.2} m",
            100.0 * fraction
        );
        if kind == "smoothed" {
            assert!(*fraction >= 0.95, "robot {robot}: {fraction}");
        }
    }
    let png = std::fs::read(out.join("tracking.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    assert!(out.join("mission-0.plan").is_file());
}

#[test]
fn marlas_run_writes_the_missions_and_tracking_of_marlas_sim() {
    let dir = out_dir("missions-eq");
    let (a, b) = (dir.join("sim"), dir.join("run"));
    let s = spec(
        &dir,
        "missions = true\ncell_size = 50.0\norigin = [6.13, 49.61]\n[vehicle]\nspeed = 1.5\nturn_radius = 5\n",
    );
    let flags = ["--spec", s.to_str().unwrap(), "--agents", "3", "--horizon", "40"];
    sim(&flags, &a);
    let name = run_name("missions-eq");
    run_ok(bin("marlas").arg("run").args(flags).args(["--name", &name]).arg("--out").arg(&b), Duration::from_secs(120));
    let mut files = vec!["summary.json", "spec.toml", "tracking.csv", "tracking.png"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    for r in 0..3 {
        files.push(format!("mission-{r}.waypoints"));
        files.push(format!("mission-{r}.plan"));
    }
    assert_same_files(&a, &b, &files.iter().map(String::as_str).collect::<Vec<_>>());
    let spec_out = std::fs::read_to_string(a.join("spec.toml")).unwrap();
    assert!(spec_out.contains("missions = true") && spec_out.contains("[vehicle]"), "{spec_out}");
}

#[test]
fn keys_that_cannot_be_met_are_refused_by_name() {
    let dir = out_dir("missions-refused");
    let refused = |text: &str, extra: &[&str]| {
        let s = spec(&dir, text);
        let o = bin("marlas")
            .args(["sim", "--spec", s.to_str().unwrap()])
            .args(extra)
            .arg("--out")
            .arg(dir.join("out"))
            .output()
            .unwrap();
        assert!(!o.status.success(), "{text} ran");
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = refused("missions = true\ntick_period = 60\n", &[]);
    assert!(e.contains("missions = true needs a georeferenced field"), "{e}");
    let geo = "cell_size = 250.0\norigin = [6.13, 49.61]\n";
    let e = refused(&format!("{geo}[vehicle]\nspeed = 0\nturn_radius = 10\n"), &[]);
    assert!(e.contains("vehicle.speed = 0"), "{e}");
    let e = refused(&format!("{geo}[vehicle]\nspeed = 2\nturn_radius = -1\n"), &[]);
    assert!(e.contains("vehicle.turn_radius = -1"), "{e}");
    let e = refused(&format!("{geo}[vehicle]\nspeed = 2\nturn_radius = 10\nyaw = 1\n"), &[]);
    assert!(e.contains("yaw"), "{e}");
    let meuse = marlas_shared::field::shared_data("meuse_rd.tif").display().to_string();
    let e = refused(&format!("missions = true\ntick_period = 60\nfield = {meuse:?}\n"), &[]);
    assert!(e.contains("missions = true writes longitude/latitude"), "{e}");
    assert!(!dir.join("out").join("summary.json").exists());
}
