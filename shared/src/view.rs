//! The watch stream: what a run publishes for `marlas watch` (and any other read-only client).
//!
//! The coordinator puts one [`ViewFrame`] per tick on `marlas/<run>/view` (postcard in the
//! protocol's [`Envelope`](crate::protocol::Envelope)), after the tick's metrics: the robots'
//! cells, who failed, the links of the tick, per-robot collected data and the team's reward so
//! far. Every [`KEYFRAME_EVERY`] ticks (and at tick 0) the frame also carries a [`KeyFrame`]: the
//! field as grey levels, nodata cells, what is consumed and the recent trails, so a watcher that
//! attaches mid-run catches up within that many ticks. Between keyframes a watcher marks the
//! cells of active robots consumed, which is the world's own rule.
//!
//! With `marlas run --debug-beliefs` every robot also puts a [`BeliefFrame`] per tick on
//! `marlas/<run>/agent/<id>/belief`: its belief of the reward map and where it believes each
//! teammate is. Both streams are published with congestion control "drop": a slow watcher loses
//! frames, the run never waits for it.

use serde::{Deserialize, Serialize};

use crate::RobotId;
use crate::grid::Cell;

/// A keyframe every this many ticks.
pub const KEYFRAME_EVERY: u32 = 10;

/// How many past cells of each robot a keyframe carries (and a watcher draws).
pub const TRAIL: usize = 16;

/// The grey level that means "nodata" in [`KeyFrame::levels`] and [`BeliefFrame::levels`].
pub const NODATA_LEVEL: u8 = 255;

/// One tick of a run as a watcher sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewFrame {
    /// The tick just done: `positions` are the cells at the start of tick + 1.
    pub tick: u32,
    pub horizon: u32,
    pub positions: Vec<Cell>,
    /// The tick each failed robot failed at (None: active).
    pub failed_at: Vec<Option<u32>>,
    /// The pairs (i < j) linked in this tick.
    pub links: Vec<(RobotId, RobotId)>,
    /// Data each robot collected so far (undiscounted).
    pub collected: Vec<f64>,
    /// The team's discounted reward so far (the headline metric).
    pub discounted_total: f64,
    pub collected_total: f64,
    pub key: Option<KeyFrame>,
}

/// The slow-changing part of a frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KeyFrame {
    pub h: u16,
    pub w: u16,
    /// Row-major field values scaled to 0..=254 of the field's maximum; [`NODATA_LEVEL`]: nodata.
    pub levels: Vec<u8>,
    /// Consumed cells, one bit each, row-major, least significant bit first ([`pack_bits`]).
    pub consumed: Vec<u8>,
    /// Each robot's last [`TRAIL`] cells, oldest first (its current cell last).
    pub trails: Vec<Vec<Cell>>,
}

/// What one robot believes at one tick (the opt-in debug stream).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeliefFrame {
    pub robot: RobotId,
    pub tick: u32,
    pub h: u16,
    pub w: u16,
    /// Its belief of the reward map, scaled like [`KeyFrame::levels`].
    pub levels: Vec<u8>,
    /// For each teammate it tracks: the cell it believes most likely and that probability.
    pub teammates: Vec<(RobotId, Cell, f32)>,
}

/// `values` (row-major) as grey levels of their maximum; `nodata[k]` cells get [`NODATA_LEVEL`].
pub fn levels(values: &[f64], nodata: Option<&[bool]>) -> Vec<u8> {
    let max = values.iter().copied().filter(|v| v.is_finite()).fold(0.0, f64::max);
    values
        .iter()
        .enumerate()
        .map(|(k, &v)| {
            if nodata.is_some_and(|m| m.get(k).copied().unwrap_or(false)) {
                NODATA_LEVEL
            } else if max > 0.0 && v.is_finite() {
                (v.max(0.0) / max * 254.0).round().min(254.0) as u8
            } else {
                0
            }
        })
        .collect()
}

/// Booleans as bits, least significant first.
pub fn pack_bits(bits: &[bool]) -> Vec<u8> {
    let mut out = vec![0u8; bits.len().div_ceil(8)];
    for (k, _) in bits.iter().enumerate().filter(|(_, b)| **b) {
        out[k / 8] |= 1 << (k % 8);
    }
    out
}

/// The first `len` bits of `bytes` (missing bytes read as false).
pub fn unpack_bits(bytes: &[u8], len: usize) -> Vec<bool> {
    (0..len).map(|k| bytes.get(k / 8).is_some_and(|b| b & (1 << (k % 8)) != 0)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{decode, encode};

    #[test]
    fn bits_and_levels_round_trip() {
        let bits = [true, false, false, true, true, false, false, false, true, true];
        assert_eq!(unpack_bits(&pack_bits(&bits), bits.len()), bits);
        assert_eq!(pack_bits(&bits).len(), 2);
        assert_eq!(levels(&[0.0, 1.0, 2.0, f64::NAN], Some(&[false, false, false, true])), [0, 127, 254, 255]);
        assert_eq!(levels(&[0.0, 0.0], None), [0, 0]);
    }

    #[test]
    fn a_frame_is_small_on_the_wire() {
        let n = 5;
        let frame = ViewFrame {
            tick: 57,
            horizon: 200,
            positions: vec![Cell::new(3, 4); n],
            failed_at: vec![None; n],
            links: vec![(0, 1), (1, 2)],
            collected: vec![1.5; n],
            discounted_total: 7.0,
            collected_total: 7.5,
            key: None,
        };
        let bytes = encode(&frame);
        assert!(bytes.len() < 120, "{} bytes", bytes.len());
        assert_eq!(decode::<ViewFrame>(&bytes).unwrap(), frame);
    }
}
