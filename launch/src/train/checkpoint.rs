//! Training checkpoints: everything needed to resume exactly where a run stopped (weights, the
//! best policy so far, Adam's state, the learning curve). Epoch seeds derive from the run seed,
//! so a resumed run gives the same weights as an uninterrupted one.

use std::path::Path;

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

pub const CHECKPOINT_FORMAT: u16 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveRow {
    pub epoch: u32,
    pub mean_return: f64,
    pub std_return: f64,
    pub min_return: f64,
    pub max_return: f64,
    pub mean_discounted_data: f64,
    pub validation: Option<f64>,
    pub seconds: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: u16,
    /// The settings that must match to resume (everything but the epoch count and output).
    pub fingerprint: String,
    pub epochs_done: u32,
    pub net: Vec<u8>,
    pub best: Vec<u8>,
    pub best_score: f64,
    pub best_epoch: u32,
    pub adam_t: u32,
    pub adam_m: Vec<f32>,
    pub adam_v: Vec<f32>,
    pub curve: Vec<CurveRow>,
}

impl Checkpoint {
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes = postcard::to_stdvec(self).context("cannot encode checkpoint")?;
        marlas_coordinator::output::write_atomic(path, &bytes)
    }

    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).with_context(|| format!("cannot read checkpoint {}", path.display()))?;
        let (ck, rest): (Checkpoint, _) = postcard::take_from_bytes(&bytes)
            .map_err(|e| anyhow::anyhow!("checkpoint {} is corrupt: {e}", path.display()))?;
        if !rest.is_empty() {
            bail!("checkpoint {} is corrupt: {} trailing bytes", path.display(), rest.len());
        }
        if ck.format != CHECKPOINT_FORMAT {
            bail!("checkpoint {} has format {}, this build reads {}", path.display(), ck.format, CHECKPOINT_FORMAT);
        }
        Ok(ck)
    }
}
