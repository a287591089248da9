//! What `marlas watch` knows about the run it watches, built from the frames it received. Frames
//! come from the network: one that does not fit (lengths that disagree, cells off the grid) is
//! refused and counted, never trusted.

use std::collections::VecDeque;

use marlas_shared::view::{self, BeliefFrame, TRAIL, ViewFrame};
use marlas_shared::{Cell, RobotId};

/// The most robots a frame may describe (far above any run; bounds the work per frame).
pub const MAX_ROBOTS: usize = 4096;

#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub cell: Cell,
    pub failed_at: Option<u32>,
    pub collected: f64,
    /// Oldest first, the current cell last.
    pub trail: VecDeque<Cell>,
}

/// The field as the last keyframe and the frames since describe it.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    pub h: usize,
    pub w: usize,
    pub levels: Vec<u8>,
    pub consumed: Vec<bool>,
}

impl Map {
    pub fn contains(&self, c: Cell) -> bool {
        usize::from(c.row) < self.h && usize::from(c.col) < self.w
    }
}

#[derive(Debug, Clone, Default)]
pub struct State {
    pub run: String,
    /// The last tick done, once a frame arrived.
    pub tick: Option<u32>,
    pub horizon: u32,
    pub map: Option<Map>,
    pub robots: Vec<Robot>,
    pub links: Vec<(RobotId, RobotId)>,
    pub discounted_total: f64,
    pub collected_total: f64,
    /// Ticks per second as measured at the watcher.
    pub ticks_per_second: Option<f64>,
    pub frames: u64,
    /// Ticks that never arrived (dropped under congestion, or before the watcher attached).
    pub missed_frames: u64,
    pub refused: u64,
    /// The robot whose beliefs are shown (`--robot`), and its last belief frame.
    pub belief_robot: Option<RobotId>,
    pub belief: Option<BeliefFrame>,
}

impl State {
    pub fn new(run: &str, belief_robot: Option<RobotId>) -> Self {
        Self { run: run.to_string(), belief_robot, ..Self::default() }
    }

    /// Whether the last tick of the run has been seen.
    pub fn ended(&self) -> bool {
        self.tick.is_some_and(|t| self.horizon > 0 && t + 1 >= self.horizon)
    }

    /// Applies a frame; a frame that does not fit is refused (and counted).
    pub fn apply(&mut self, f: ViewFrame) -> Result<(), String> {
        let r = self.try_apply(f);
        if r.is_err() {
            self.refused += 1;
        }
        r
    }

    fn try_apply(&mut self, f: ViewFrame) -> Result<(), String> {
        let n = f.positions.len();
        if n > MAX_ROBOTS || f.failed_at.len() != n || f.collected.len() != n {
            return Err(format!(
                "frame of tick {}: {n} positions, {} states, {} totals",
                f.tick,
                f.failed_at.len(),
                f.collected.len()
            ));
        }
        if f.links.iter().any(|&(a, b)| usize::from(a) >= n || usize::from(b) >= n) {
            return Err(format!("frame of tick {}: a link names a robot outside the team", f.tick));
        }
        if self.tick.is_some_and(|t| f.tick <= t) {
            return Err(format!("frame of tick {} after tick {}", f.tick, self.tick.unwrap_or(0)));
        }
        if let Some(k) = &f.key {
            let cells = usize::from(k.h) * usize::from(k.w);
            if cells == 0 || k.levels.len() != cells || k.consumed.len() != cells.div_ceil(8) || k.trails.len() != n {
                return Err(format!("keyframe of tick {}: sizes do not match a {}x{} grid", f.tick, k.h, k.w));
            }
            let map = Map {
                h: usize::from(k.h),
                w: usize::from(k.w),
                levels: k.levels.clone(),
                consumed: view::unpack_bits(&k.consumed, cells),
            };
            if k.trails.iter().flatten().chain(&f.positions).any(|&c| !map.contains(c)) {
                return Err(format!("keyframe of tick {}: a cell off the grid", f.tick));
            }
            self.map = Some(map);
            self.robots = k
                .trails
                .iter()
                .map(|t| Robot {
                    cell: Cell::new(0, 0),
                    failed_at: None,
                    collected: 0.0,
                    trail: t.iter().copied().collect(),
                })
                .collect();
        }
        if let Some(map) = &self.map
            && f.positions.iter().any(|&c| !map.contains(c))
        {
            return Err(format!("frame of tick {}: a cell off the grid", f.tick));
        }
        if let Some(t) = self.tick {
            self.missed_frames += u64::from(f.tick - t - 1);
        }
        self.update_robots(&f);
        self.tick = Some(f.tick);
        self.horizon = f.horizon;
        self.links = f.links;
        self.discounted_total = f.discounted_total;
        self.collected_total = f.collected_total;
        self.frames += 1;
        Ok(())
    }

    fn update_robots(&mut self, f: &ViewFrame) {
        let n = f.positions.len();
        self.robots.resize_with(n, || Robot {
            cell: Cell::new(0, 0),
            failed_at: None,
            collected: 0.0,
            trail: VecDeque::new(),
        });
        for (i, r) in self.robots.iter_mut().enumerate() {
            r.cell = f.positions[i];
            r.failed_at = f.failed_at[i];
            r.collected = f.collected[i];
            if r.trail.back() != Some(&r.cell) || f.key.is_none() {
                r.trail.push_back(r.cell);
            }
            while r.trail.len() > TRAIL {
                r.trail.pop_front();
            }
            // The world's rule: an active robot consumes the cell it moved to.
            if let Some(map) = &mut self.map
                && r.failed_at.is_none()
            {
                let k = usize::from(r.cell.row) * map.w + usize::from(r.cell.col);
                map.consumed[k] = true;
            }
        }
    }

    /// Applies a belief frame of the watched robot (others, and bad ones, are refused).
    pub fn apply_belief(&mut self, b: BeliefFrame) -> Result<(), String> {
        let cells = usize::from(b.h) * usize::from(b.w);
        let fits = Some(b.robot) == self.belief_robot
            && cells > 0
            && b.levels.len() == cells
            && b.teammates.len() <= MAX_ROBOTS
            && b.teammates.iter().all(|(_, c, _)| c.row < b.h && c.col < b.w);
        if !fits {
            self.refused += 1;
            return Err(format!("belief frame of robot {} does not fit", b.robot));
        }
        self.belief = Some(b);
        Ok(())
    }

    /// Robots still active.
    pub fn active(&self) -> usize {
        self.robots.iter().filter(|r| r.failed_at.is_none()).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::view::KeyFrame;

    pub fn frame(tick: u32, positions: &[Cell], key: bool) -> ViewFrame {
        let n = positions.len();
        ViewFrame {
            tick,
            horizon: 20,
            positions: positions.to_vec(),
            failed_at: vec![None; n],
            links: vec![],
            collected: vec![0.5; n],
            discounted_total: 1.0,
            collected_total: 1.0,
            key: key.then(|| KeyFrame {
                h: 4,
                w: 5,
                levels: vec![100; 20],
                consumed: vec![0; 3],
                trails: positions.iter().map(|&c| vec![c]).collect(),
            }),
        }
    }

    #[test]
    fn frames_build_the_state_and_bad_ones_are_refused() {
        let mut s = State::new("r", None);
        s.apply(frame(0, &[Cell::new(0, 0), Cell::new(3, 4)], true)).unwrap();
        s.apply(frame(2, &[Cell::new(1, 1), Cell::new(3, 3)], false)).unwrap();
        assert_eq!((s.tick, s.frames, s.missed_frames), (Some(2), 2, 1));
        let map = s.map.as_ref().unwrap();
        assert!(map.consumed[5 + 1] && map.consumed[3 * 5 + 3] && !map.consumed[7]);
        assert_eq!(s.robots[0].trail.iter().copied().collect::<Vec<_>>(), [Cell::new(0, 0), Cell::new(1, 1)]);
        assert!(s.apply(frame(2, &[Cell::new(1, 1), Cell::new(3, 3)], false)).is_err(), "a repeated tick");
        assert!(s.apply(frame(3, &[Cell::new(9, 1), Cell::new(3, 3)], false)).is_err(), "off the grid");
        let mut bad = frame(4, &[Cell::new(1, 1)], false);
        bad.failed_at.clear();
        assert!(s.apply(bad).is_err());
        let mut bad_key = frame(5, &[Cell::new(1, 1)], true);
        bad_key.key.as_mut().unwrap().levels.pop();
        assert!(s.apply(bad_key).is_err());
        assert_eq!(s.refused, 4);
        assert!(!s.ended());
        s.apply(frame(19, &[Cell::new(1, 2), Cell::new(3, 3)], false)).unwrap();
        assert!(s.ended());
    }
}
