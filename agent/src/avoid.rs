//! Potential-field collision avoidance (paper section 3, after Khatib 1986). Within d_o of the
//! nearest teammate the policy's action is replaced by the 8-way action best aligned with the
//! repulsive force; when a teammate is in the robot's own cell the action is random. Moves into a
//! wall (a nodata cell) are never chosen: both the aligned and the random action are taken among
//! the moves `Walls::allows`.
//!
//! By default (`ModelConfig::avoid_replace`) the controller's move stands when it already points
//! away from the teammates within d_o; `always` replaces it whenever avoidance is active (the
//! paper's wording).
//!
//! Where the teammates are ([`Sightings::targets`], `ModelConfig::avoid_on`, `docs/MODEL.md`,
//! "Collision avoidance"): by default a teammate heard from this tick is at the cell its history
//! ends on, and any other where the sensor detected it on this tick and, within one move, on the
//! previous one; `detections` takes every raw detection, false positives included.

use marlas_shared::config::AvoidOn;
use marlas_shared::{Action, Cell, RobotId, Walls};
use rand::Rng as _;

/// What avoidance decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Avoidance {
    /// Nobody within d_o: keep the controller's action.
    Inactive,
    /// Replace the action.
    Replace(Action),
}

/// The sensor's detections of the current and the previous tick, each with the teammate whose
/// reading it is.
#[derive(Debug, Clone, Default)]
pub struct Sightings {
    now: Vec<(RobotId, Cell)>,
    before: Vec<(RobotId, Cell)>,
}

impl Sightings {
    /// Starts a tick: the current detections become the previous ones.
    pub fn next_tick(&mut self) {
        std::mem::swap(&mut self.now, &mut self.before);
        self.now.clear();
    }

    /// This tick's detections of teammate `id`.
    pub fn add(&mut self, id: RobotId, cells: &[Cell]) {
        self.now.extend(cells.iter().map(|&c| (id, c)));
    }

    /// The cells avoidance steers away from under `rule`. `mates` gives every teammate with the
    /// cell its history of this tick ends on, if one arrived.
    pub fn targets(&self, rule: AvoidOn, mates: impl Iterator<Item = (RobotId, Option<Cell>)>) -> Vec<Cell> {
        match rule {
            AvoidOn::Detections => self.now.iter().map(|&(_, c)| c).collect(),
            AvoidOn::Known => {
                let mut cells = Vec::new();
                for (id, heard) in mates {
                    match heard {
                        Some(cell) => cells.push(cell),
                        None => cells.extend(self.confirmed(id)),
                    }
                }
                cells
            }
        }
    }

    /// This tick's detections of `id` that the previous tick backs: the same teammate detected
    /// within one move (a 2-of-2 track confirmation, so one false positive steers nobody).
    fn confirmed(&self, id: RobotId) -> impl Iterator<Item = Cell> + '_ {
        let backed = move |cell: Cell| {
            self.before.iter().any(|&(j, c)| j == id && c.row.abs_diff(cell.row) <= 1 && c.col.abs_diff(cell.col) <= 1)
        };
        self.now.iter().filter(move |&&(j, c)| j == id && backed(c)).map(|&(_, c)| c)
    }
}

/// A uniformly random move among those allowed from `own` (one draw; with no wall in reach it is
/// `Action::ALL[random_range(0..8)]`, the draw the brains always made).
pub fn random_allowed(walls: &Walls, own: Cell, rng: &mut marlas_shared::rng::Rng) -> Action {
    let ok = walls.allowed(own);
    if ok.iter().all(|&b| b) {
        return Action::ALL[rng.random_range(0..8)];
    }
    let moves: Vec<Action> = Action::ALL.into_iter().filter(|a| ok[a.index()]).collect();
    if moves.is_empty() {
        return Action::N;
    }
    moves[rng.random_range(0..moves.len())]
}

/// `sensed` are the teammates' cells ([`Sightings::targets`]). `keep` is the controller's move
/// when it may stand (`AvoidReplace::UnlessAway`): it does if it points away from the teammates
/// within d_o (a positive component along the repulsive force) and none shares the robot's cell.
pub fn avoid(
    own: Cell,
    sensed: &[Cell],
    avoid_radius: f64,
    keep: Option<Action>,
    walls: &Walls,
    rng: &mut marlas_shared::rng::Rng,
) -> Avoidance {
    let near: Vec<(Cell, f64)> =
        sensed.iter().map(|&c| (c, own.distance(c))).filter(|&(_, d)| d <= avoid_radius).collect();
    if near.is_empty() {
        return Avoidance::Inactive;
    }
    if near.iter().any(|&(_, d)| d == 0.0) {
        return Avoidance::Replace(random_allowed(walls, own, rng));
    }
    // Khatib's repulsive force: eta (1/d - 1/d_o) / d^2 along the unit vector away from the other.
    let (mut fr, mut fc) = (0.0f64, 0.0f64);
    for &(c, d) in &near {
        let gain = (1.0 / d - 1.0 / avoid_radius.max(d + 1e-9)) / (d * d) + 1e-6;
        fr += gain * (f64::from(own.row) - f64::from(c.row)) / d;
        fc += gain * (f64::from(own.col) - f64::from(c.col)) / d;
    }
    if fr.abs() < 1e-12 && fc.abs() < 1e-12 {
        // Forces cancel (teammates on opposite sides): any move is as good; pick at random.
        return Avoidance::Replace(random_allowed(walls, own, rng));
    }
    if let Some(a) = keep {
        let (dr, dc) = a.delta();
        if fr * dr as f64 + fc * dc as f64 > 1e-12 {
            return Avoidance::Inactive;
        }
    }
    let mut best = (Action::N, f64::NEG_INFINITY);
    let ok = walls.allowed(own);
    for a in Action::ALL.into_iter().filter(|a| ok[a.index()]) {
        let (dr, dc) = a.delta();
        let norm = ((dr * dr + dc * dc) as f64).sqrt();
        let align = (fr * dr as f64 + fc * dc as f64) / norm;
        if align > best.1 {
            best = (a, align);
        }
    }
    if best.1 == f64::NEG_INFINITY {
        // Walled in on every side: no move leaves the cell, so keep the controller's.
        return Avoidance::Inactive;
    }
    Avoidance::Replace(best.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::rng::{Stream, stream};

    #[test]
    fn pushes_away_from_the_nearest_teammate() {
        let mut rng = stream(1, Stream::Robot(0));
        let own = Cell::new(5, 5);
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        assert_eq!(avoid(own, &[Cell::new(5, 6)], 2.0, None, &w, &mut rng), Avoidance::Replace(Action::W));
        assert_eq!(avoid(own, &[Cell::new(6, 6)], 2.0, None, &w, &mut rng), Avoidance::Replace(Action::NW));
        assert_eq!(avoid(own, &[Cell::new(5, 9)], 2.0, None, &w, &mut rng), Avoidance::Inactive);
        // Two teammates: the nearer one dominates.
        assert_eq!(
            avoid(own, &[Cell::new(4, 5), Cell::new(7, 5)], 2.0, None, &w, &mut rng),
            Avoidance::Replace(Action::S)
        );
    }

    #[test]
    fn a_move_that_already_points_away_stands() {
        let mut rng = stream(1, Stream::Robot(0));
        let own = Cell::new(5, 5);
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        let east = [Cell::new(5, 6)];
        // Away from a teammate east: W, NW and SW stand; N (across) and E (towards) are replaced.
        for a in [Action::W, Action::NW, Action::SW] {
            assert_eq!(avoid(own, &east, 2.0, Some(a), &w, &mut rng), Avoidance::Inactive, "{a:?}");
        }
        for a in [Action::N, Action::E, Action::NE] {
            assert_eq!(avoid(own, &east, 2.0, Some(a), &w, &mut rng), Avoidance::Replace(Action::W), "{a:?}");
        }
        // A teammate in the robot's own cell is a collision: the random escape, whatever the move.
        assert!(matches!(avoid(own, &[own], 2.0, Some(Action::W), &w, &mut rng), Avoidance::Replace(_)));
    }

    #[test]
    fn shared_cell_gives_a_random_move() {
        let mut rng = stream(1, Stream::Robot(0));
        let mut seen = std::collections::BTreeSet::new();
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        for _ in 0..64 {
            if let Avoidance::Replace(a) = avoid(Cell::new(5, 5), &[Cell::new(5, 5)], 2.0, None, &w, &mut rng) {
                seen.insert(a);
            }
        }
        assert!(seen.len() >= 6, "random escapes should vary, saw {seen:?}");
    }

    #[test]
    fn never_pushes_into_a_wall() {
        // Walls west of column 5: the push away from a teammate to the east would go west.
        let nodata: Vec<bool> = (0..100).map(|k| k % 10 < 5).collect();
        let f = marlas_shared::field::Field::with_nodata(10, 10, vec![1.0; 100], nodata).unwrap();
        let w = Walls::of(&f);
        let mut rng = stream(1, Stream::Robot(0));
        let own = Cell::new(5, 5);
        for _ in 0..32 {
            for sensed in [[Cell::new(5, 6)], [Cell::new(5, 5)]] {
                match avoid(own, &sensed, 2.0, None, &w, &mut rng) {
                    Avoidance::Replace(a) => assert!(w.allows(own, a), "{a:?} reaches a wall"),
                    Avoidance::Inactive => panic!("a teammate in range must trigger avoidance"),
                }
            }
        }
    }
}
