use super::*;
use crate::mission::MissionKeys;
use marlas_shared::geo::GeoRef;

const BOAT: Vehicle = Vehicle { speed: 2.0, turn_radius: 10.0 };

fn missions(period: Option<f64>) -> Missions {
    let keys = MissionKeys { missions: None, tick_period: period, vehicle: Some(BOAT) };
    keys.resolve(Some(&GeoRef::local(250.0, 6.13, 49.61).unwrap()), Grid::new(12, 12)).unwrap().unwrap()
}

/// A lawn-mower with every kind of turn an 8-connected plan makes: 45, 90 and 135 degrees and
/// straight back, with a wait.
fn zigzag() -> Vec<Cell> {
    let c = Cell::new;
    let mut t = vec![c(1, 1), c(1, 2), c(1, 3), c(1, 4), c(2, 5), c(3, 5), c(3, 4), c(3, 3), c(3, 3)];
    t.extend([c(4, 2), c(4, 3), c(5, 4), c(6, 4), c(5, 4), c(5, 5), c(6, 6), c(7, 7), c(7, 8)]);
    t
}

#[test]
fn a_boat_tracks_the_smoothed_plan_closely_and_the_raw_one_less_so() {
    let m = missions(None);
    let s = track(0, &zigzag(), &m, &BOAT, Kind::Smoothed, Grid::new(12, 12));
    let r = track(0, &zigzag(), &m, &BOAT, Kind::Raw, Grid::new(12, 12));
    assert_eq!((s.planned_cells, s.cells_passed), (16, 16), "{s:?}");
    assert_eq!(r.planned_cells, 16);
    // Measured: smoothed 0.04 m mean, 0.75 m max; raw 0.30 m mean, 20.5 m max (the reversal).
    assert!(s.cross_track_mean < 0.1 && s.cross_track_max < 1.5, "{s:?}");
    assert!(r.cross_track_max > 10.0 * s.cross_track_max, "raw {r:?} smoothed {s:?}");
    // At the default tick period the diagonals need top speed; the smoothed path's few metres
    // more are made up on the straight legs (measured: no lag at all).
    assert!(s.lag_end < 5.0 && s.lag_max < 5.0, "{s:?}");
    assert!(s.length > r.length);
}

#[test]
fn a_schedule_too_fast_for_the_boat_shows_as_lag() {
    // 10 s ticks: 250 m in 10 s asks for 25 m/s of a 2 m/s boat.
    let m = missions(Some(10.0));
    let raw = track(0, &zigzag(), &m, &BOAT, Kind::Raw, Grid::new(12, 12));
    let due_end = 17.0 * 10.0;
    let at_top_speed = raw.length / BOAT.speed;
    assert!((raw.lag_end - (at_top_speed - due_end)).abs() < 0.05 * at_top_speed, "{raw:?}");
    assert!(raw.lag_max >= raw.lag_end);
}

#[test]
fn a_robot_that_never_moves_is_tracked_trivially_and_rows_name_their_path() {
    let m = missions(None);
    let t = track_all(&[vec![Cell::new(2, 2); 5]], &m, &BOAT, Grid::new(12, 12));
    assert_eq!(t.len(), 2);
    assert_eq!((t[0].planned_cells, t[0].cells_passed, t[0].lag_end), (1, 1, 0.0));
    let text = String::from_utf8(crate::csv_rows::to_bytes(rows(&t)).unwrap()).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(
            "robot,path,planned_cells,cells_passed,cell_fraction,cross_track_mean_m,cross_track_max_m,lag_max_s,lag_end_s,length_m"
        )
    );
    assert_eq!(lines.next(), Some("0,smoothed,1,1,1.0000,0.00,0.00,0.0,0.0,0.0"));
    assert_eq!(lines.next(), Some("0,raw,1,1,1.0000,0.00,0.00,0.0,0.0,0.0"));
}
