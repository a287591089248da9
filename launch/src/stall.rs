//! Stalled robots, as `marlas evaluate` and the experiments count them: a robot has stalled when,
//! over the last [`STALL_TICKS`] ticks, it collected nothing and stayed among at most
//! [`STALL_CELLS`] distinct cells (parked or oscillating on consumed cells), while at least 10% of
//! the field's starting value was still unconsumed. Crossing a consumed area on the way to value
//! visits a new cell every tick and is not a stall.

use std::collections::VecDeque;

use marlas_coordinator::world::{TickRecord, World};
use marlas_shared::Cell;

pub const STALL_TICKS: usize = 20;
pub const STALL_CELLS: usize = 8;

/// Watches one episode for stalled robots.
#[derive(Debug, Clone)]
pub struct StallWatch {
    recent: Vec<VecDeque<(Cell, bool)>>,
    stalled: Vec<bool>,
    threshold: f64,
}

impl StallWatch {
    /// For the episode `world` is about to run.
    pub fn new(world: &World) -> Self {
        let n = world.positions().len();
        Self { recent: vec![VecDeque::new(); n], stalled: vec![false; n], threshold: 0.1 * world.field().sum() }
    }

    /// After each step.
    pub fn tick(&mut self, world: &World, rec: &TickRecord) {
        let open = world.remaining_value() >= self.threshold;
        for (i, d) in rec.data.iter().enumerate() {
            let q = &mut self.recent[i];
            if q.len() == STALL_TICKS {
                q.pop_front();
            }
            q.push_back((world.positions()[i], *d == 0.0));
            if open && world.is_active(i as u16) && q.len() == STALL_TICKS && q.iter().all(|e| e.1) {
                let mut cells: Vec<_> = q.iter().map(|e| e.0).collect();
                cells.sort();
                cells.dedup();
                if cells.len() <= STALL_CELLS {
                    self.stalled[i] = true;
                }
            }
        }
    }

    /// Robots that stalled at least once.
    pub fn count(&self) -> usize {
        self.stalled.iter().filter(|s| **s).count()
    }
}
