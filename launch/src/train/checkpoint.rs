//! Training checkpoints: everything needed to resume exactly where a run stopped (weights, the
//! best policy so far, Adam's state, the learning curve). Epoch seeds derive from the run seed,
//! so a resumed run gives the same weights as an uninterrupted one.

use std::path::Path;

use anyhow::{Context, Result, bail};
use marlas_coordinator::csv_rows::{Fixed, Shown};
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

/// The settings two fingerprints (JSON objects, `TrainArgs::fingerprint`) disagree on, as
/// `key: checkpoint value -> value now`, nested model numbers as `model.key`.
pub fn differences(checkpoint: &str, now: &str) -> String {
    use serde_json::{Map, Value};
    fn flat(prefix: &str, v: &Value, out: &mut Map<String, Value>) {
        match v {
            Value::Object(m) => m.iter().for_each(|(k, v)| flat(&format!("{prefix}{k}."), v, out)),
            _ => {
                out.insert(prefix.trim_end_matches('.').to_string(), v.clone());
            }
        }
    }
    let parse = |s: &str| {
        let mut m = Map::new();
        serde_json::from_str::<Value>(s).ok().filter(Value::is_object).map(|v| {
            flat("", &v, &mut m);
            m
        })
    };
    let (Some(old), Some(new)) = (parse(checkpoint), parse(now)) else {
        return format!("the checkpoint's settings are from an earlier marlas train ({checkpoint})");
    };
    let missing = Value::String("(absent)".into());
    let keys: std::collections::BTreeSet<&String> = old.keys().chain(new.keys()).collect();
    let diffs: Vec<String> = keys
        .into_iter()
        .filter(|k| old.get(*k) != new.get(*k))
        .map(|k| format!("{k}: {} -> {}", old.get(k).unwrap_or(&missing), new.get(k).unwrap_or(&missing)))
        .collect();
    diffs.join("; ")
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
        Ok(marlas_shared::write_atomic(path, &bytes)?)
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

/// One line of `learning_curve.csv` (a [`CurveRow`] as text; the checkpoint keeps the numbers).
#[derive(Default, Serialize)]
struct CurveLine {
    epoch: u32,
    mean_return: Shown<f64>,
    std_return: Shown<f64>,
    min_return: Shown<f64>,
    max_return: Shown<f64>,
    mean_discounted_data: Shown<f64>,
    validation: Option<Shown<f64>>,
    seconds: Fixed,
}

impl From<&CurveRow> for CurveLine {
    fn from(r: &CurveRow) -> Self {
        Self {
            epoch: r.epoch,
            mean_return: Shown(r.mean_return),
            std_return: Shown(r.std_return),
            min_return: Shown(r.min_return),
            max_return: Shown(r.max_return),
            mean_discounted_data: Shown(r.mean_discounted_data),
            validation: r.validation.map(Shown),
            seconds: Fixed(r.seconds, 3),
        }
    }
}

/// Writes `learning_curve.csv` and `learning_curve.png` to `dir`.
pub fn write_curve(dir: &std::path::Path, curve: &[CurveRow]) -> Result<()> {
    marlas_coordinator::csv_rows::write(&dir.join("learning_curve.csv"), curve.iter().map(CurveLine::from))?;
    let x: Vec<f64> = curve.iter().map(|r| f64::from(r.epoch)).collect();
    let mean: Vec<f64> = curve.iter().map(|r| r.mean_return).collect();
    let lo: Vec<f64> = curve.iter().map(|r| r.mean_return - r.std_return).collect();
    let hi: Vec<f64> = curve.iter().map(|r| r.mean_return + r.std_return).collect();
    let val: Vec<f64> = curve.iter().map(|r| r.validation.map_or(f64::NAN, |v| v / 5.0)).collect();
    let series = vec![
        crate::chart::Series { name: "return per robot, 1 sd".into(), x: x.clone(), y: mean, band: Some((lo, hi)) },
        crate::chart::Series { name: "validation (team / 5)".into(), x, y: val, band: None },
    ];
    let png = dir.join("learning_curve.png");
    crate::chart::line_chart("MARLAS training", "epoch", "discounted return", &series, &png)
        .with_context(|| format!("cannot write {}", png.display()))
}
