//! Potential-field collision avoidance (paper section 3, after Khatib 1986). Within d_o of the
//! nearest teammate the policy's action is replaced by the 8-way action best aligned with the
//! repulsive force; when a teammate is in the robot's own cell the action is random. Moves into a
//! wall (a nodata cell) are never chosen: both the aligned and the random action are taken among
//! the moves `Walls::allows`.
//!
//! The rule is `Rules::avoidance` (`docs/MODEL.md`, "Collision avoidance"). Under `marlas`:
//! teammates are where the robot knows them to be ([`Sightings::targets`]: a teammate heard from
//! this tick at the cell its history ends on, any other where the sensor detected it on this tick
//! and, within one move, on the previous one); the controller's move stands when it already
//! points away from them; avoidance picks only moves onto the neighbour they point at, not into
//! a cell where a teammate within d_o is placed, falling back to every allowed move when none is
//! left ([`candidates`]). A controller move that points away stands even if it points off the
//! grid or, between two teammates, onto one of them. Under `paper`: every raw detection repels,
//! every move is replaced while a teammate is within d_o, and any allowed move may be picked (a
//! move off the grid stays in the cell).

use marlas_shared::config::AvoidRule;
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
    pub fn targets(&self, rule: AvoidRule, mates: impl Iterator<Item = (RobotId, Option<Cell>)>) -> Vec<Cell> {
        if !rule.known_teammates() {
            return self.now.iter().map(|&(_, c)| c).collect();
        }
        let mut cells = Vec::new();
        for (id, heard) in mates {
            match heard {
                Some(cell) => cells.push(cell),
                None => cells.extend(self.confirmed(id)),
            }
        }
        cells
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

/// The moves avoidance may choose from `own` under `rule`, with `near` the teammates' cells within
/// d_o: under `marlas` the moves onto the neighbour they point at ([`Walls::leaving`]) and not
/// into a cell in `near`, or every allowed move when that leaves none (in a corner boxed in by
/// teammates only moves off the grid align with the push, so the robot stays); under `paper`
/// every allowed move. The `split` rule ranks the same set with no teammate given.
pub fn candidates(walls: &Walls, own: Cell, near: &[Cell], rule: AvoidRule) -> [bool; 8] {
    let allowed = walls.allowed(own);
    if !rule.leaving_only() {
        return allowed;
    }
    let mut ok = walls.leaving(own);
    for a in Action::ALL {
        if ok[a.index()] && near.contains(&walls.grid().step(own, a)) {
            ok[a.index()] = false;
        }
    }
    if ok.iter().any(|&b| b) { ok } else { allowed }
}

/// A uniformly random move among `ok` (one draw; with every move in it this is
/// `Action::ALL[random_range(0..8)]`, the draw the brains always made).
pub fn random_among(ok: [bool; 8], rng: &mut marlas_shared::rng::Rng) -> Action {
    if ok.iter().all(|&b| b) {
        return Action::ALL[rng.random_range(0..8)];
    }
    let moves: Vec<Action> = Action::ALL.into_iter().filter(|a| ok[a.index()]).collect();
    if moves.is_empty() {
        return Action::N;
    }
    moves[rng.random_range(0..moves.len())]
}

/// A uniformly random move among those allowed from `own` (the `random` controller's step).
pub fn random_allowed(walls: &Walls, own: Cell, rng: &mut marlas_shared::rng::Rng) -> Action {
    random_among(walls.allowed(own), rng)
}

/// What avoidance asks of the robot at `own`: [`avoid`]'s arguments that are not positions.
#[derive(Debug, Clone, Copy)]
pub struct Rules {
    /// d_o in cells.
    pub radius: f64,
    /// The rule (which moves it picks from).
    pub rule: AvoidRule,
}

/// `sensed` are the teammates' cells ([`Sightings::targets`]). `keep` is the controller's move
/// when it may stand (under `marlas`): it does if it points away from the teammates within d_o
/// (a positive component along the repulsive force) and none shares the robot's cell.
/// The random move (a teammate in the robot's cell, or forces that cancel) and the aligned one
/// are taken among [`candidates`].
pub fn avoid(
    own: Cell,
    sensed: &[Cell],
    rules: Rules,
    keep: Option<Action>,
    walls: &Walls,
    rng: &mut marlas_shared::rng::Rng,
) -> Avoidance {
    let avoid_radius = rules.radius;
    let near: Vec<Cell> = sensed.iter().copied().filter(|&c| own.distance(c) <= avoid_radius).collect();
    if near.is_empty() {
        return Avoidance::Inactive;
    }
    let ok = candidates(walls, own, &near, rules.rule);
    if near.contains(&own) {
        return Avoidance::Replace(random_among(ok, rng));
    }
    // Khatib's repulsive force: eta (1/d - 1/d_o) / d^2 along the unit vector away from the other.
    let (mut fr, mut fc) = (0.0f64, 0.0f64);
    for &c in &near {
        let d = own.distance(c);
        let gain = (1.0 / d - 1.0 / avoid_radius.max(d + 1e-9)) / (d * d) + 1e-6;
        fr += gain * (f64::from(own.row) - f64::from(c.row)) / d;
        fc += gain * (f64::from(own.col) - f64::from(c.col)) / d;
    }
    if fr.abs() < 1e-12 && fc.abs() < 1e-12 {
        // Forces cancel (teammates on opposite sides): any move is as good; pick at random.
        return Avoidance::Replace(random_among(ok, rng));
    }
    if let Some(a) = keep {
        let (dr, dc) = a.delta();
        if fr * dr as f64 + fc * dc as f64 > 1e-12 {
            return Avoidance::Inactive;
        }
    }
    let mut best = (Action::N, f64::NEG_INFINITY);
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

    const R: Rules = Rules { radius: 2.0, rule: AvoidRule::Marlas };
    const ANY: Rules = Rules { radius: 2.0, rule: AvoidRule::Paper };

    #[test]
    fn pushes_away_from_the_nearest_teammate() {
        let mut rng = stream(1, Stream::Robot(0));
        let own = Cell::new(5, 5);
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        assert_eq!(avoid(own, &[Cell::new(5, 6)], R, None, &w, &mut rng), Avoidance::Replace(Action::W));
        assert_eq!(avoid(own, &[Cell::new(6, 6)], R, None, &w, &mut rng), Avoidance::Replace(Action::NW));
        assert_eq!(avoid(own, &[Cell::new(5, 9)], R, None, &w, &mut rng), Avoidance::Inactive);
        // Two teammates: the nearer one dominates.
        assert_eq!(
            avoid(own, &[Cell::new(4, 5), Cell::new(7, 5)], R, None, &w, &mut rng),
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
            assert_eq!(avoid(own, &east, R, Some(a), &w, &mut rng), Avoidance::Inactive, "{a:?}");
        }
        for a in [Action::N, Action::E, Action::NE] {
            assert_eq!(avoid(own, &east, R, Some(a), &w, &mut rng), Avoidance::Replace(Action::W), "{a:?}");
        }
        // A teammate in the robot's own cell is a collision: the random escape, whatever the move.
        assert!(matches!(avoid(own, &[own], R, Some(Action::W), &w, &mut rng), Avoidance::Replace(_)));
    }

    #[test]
    fn shared_cell_gives_a_random_move() {
        let mut rng = stream(1, Stream::Robot(0));
        let mut seen = std::collections::BTreeSet::new();
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        for _ in 0..64 {
            if let Avoidance::Replace(a) = avoid(Cell::new(5, 5), &[Cell::new(5, 5)], R, None, &w, &mut rng) {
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
                match avoid(own, &sensed, R, None, &w, &mut rng) {
                    Avoidance::Replace(a) => assert!(w.allows(own, a), "{a:?} reaches a wall"),
                    Avoidance::Inactive => panic!("a teammate in range must trigger avoidance"),
                }
            }
        }
    }

    #[test]
    fn in_a_corner_it_moves_along_the_edge_instead_of_off_the_grid() {
        let mut rng = stream(1, Stream::Robot(0));
        let w = Walls::none(marlas_shared::Grid::new(10, 10));
        let corner = Cell::new(0, 0);
        // A teammate diagonally inside: the push points off the grid (north-west). Under `paper` that
        // move is chosen and the world keeps the robot in its corner; under `marlas` it takes the
        // best-aligned move onto a free neighbour, along the edge, never onto the teammate.
        let mate = [Cell::new(1, 1)];
        assert_eq!(avoid(corner, &mate, ANY, None, &w, &mut rng), Avoidance::Replace(Action::NW));
        assert_eq!(avoid(corner, &mate, R, None, &w, &mut rng), Avoidance::Replace(Action::E));
        assert_eq!(
            candidates(&w, corner, &mate, AvoidRule::Marlas),
            [false, false, true, false, true, false, false, false]
        );
        // Every free neighbour taken: it stays (the only moves left point off the grid).
        let around = [Cell::new(0, 1), Cell::new(1, 0), Cell::new(1, 1)];
        assert_eq!(candidates(&w, corner, &around, AvoidRule::Marlas), [true; 8]);
        let Avoidance::Replace(boxed) = avoid(corner, &around, R, None, &w, &mut rng) else {
            panic!("a teammate in range must trigger avoidance")
        };
        assert_eq!(w.step(corner, boxed), corner);
        // Sharing the corner: the random escape leaves it under `marlas`, and often not under `paper`.
        let (mut leaving, mut any) = (std::collections::BTreeSet::new(), 0);
        for _ in 0..64 {
            if let Avoidance::Replace(a) = avoid(corner, &[corner], R, None, &w, &mut rng) {
                leaving.insert(a);
            }
            if let Avoidance::Replace(a) = avoid(corner, &[corner], ANY, None, &w, &mut rng) {
                any += usize::from(w.step(corner, a) == corner);
            }
        }
        assert_eq!(leaving, [Action::E, Action::SE, Action::S].into_iter().collect());
        assert!(any > 8, "under `paper` 3 of 8 draws (N, W, NW) stay, saw {any} of 64");
    }
}
