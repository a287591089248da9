//! The validation settings that pick the shipped checkpoint: mixtures of Gaussians that are
//! neither the training map nor a test field. Never a test field.

use marlas_agent::Controller;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use rayon::prelude::*;

use super::Validation;

/// The validation fields: mixtures of Gaussians that are neither the training map nor a test
/// field. The shipped policy is the one that scores best on them.
pub fn validation_fields() -> Vec<Field> {
    [1001u64, 1002, 1003].iter().map(|&s| field::mixture_of_gaussians(30, 30, field::TRAINING_COMPONENTS, s)).collect()
}

/// Mean team discounted data reward of argmax deployment over the validation fields, with
/// robots in a row and in the corner, seeds 0..4.
pub fn validate(controller: &Controller, cfg: &ModelConfig) -> f64 {
    validate_with(controller, cfg, Validation::Basic)
}

/// The validation score for a choice of validation settings. Extended adds random starts (N = 5)
/// and N = 10 robots from the corner on two 45x45 mixtures (seeds 1004 and 1005), each setting's
/// team reward divided by its team size so both sizes weigh alike.
pub fn validate_with(controller: &Controller, cfg: &ModelConfig, v: Validation) -> f64 {
    let cases = cases(cfg, v, 4);
    let scores: Vec<f64> = cases.par_iter().map(|(f, c, rule, s)| score(controller, f, c, rule, *s, v)).collect();
    scores.iter().sum::<f64>() / cases.len() as f64
}

/// Per seed 0..seeds, the mean score over the validation settings of `v` (seeds 0..4 give the
/// training score `validate_with` as their mean): the spread across seeds gives a CI.
pub fn validate_seeds(controller: &Controller, cfg: &ModelConfig, v: Validation, seeds: u64) -> Vec<f64> {
    let cases = cases(cfg, v, seeds);
    let scores: Vec<(u64, f64)> =
        cases.par_iter().map(|(f, c, rule, s)| (*s, score(controller, f, c, rule, *s, v))).collect();
    (0..seeds)
        .map(|seed| {
            let mine: Vec<f64> = scores.iter().filter(|(s, _)| *s == seed).map(|(_, x)| *x).collect();
            mine.iter().sum::<f64>() / mine.len().max(1) as f64
        })
        .collect()
}

/// One validation episode's score: the team's discounted reward, divided by N/5 in `Extended`.
fn score(controller: &Controller, f: &Field, c: &ModelConfig, rule: &StartRule, seed: u64, v: Validation) -> f64 {
    // Built-in settings: valid by construction, so a failure here is a bug, not input.
    let r =
        crate::episode::deploy(controller, f, c, rule, seed).expect("a valid validation setting").0.discounted_reward;
    if v == Validation::Extended { r * 5.0 / c.agents as f64 } else { r }
}

/// The validation episodes (field, configuration, start rule, seed) of `v` for seeds 0..seeds.
fn cases(cfg: &ModelConfig, v: Validation, seeds: u64) -> Vec<(Field, ModelConfig, StartRule, u64)> {
    let fields = validation_fields();
    let mut cases: Vec<(Field, ModelConfig, StartRule, u64)> = Vec::new();
    let rules: &[StartRule] = match v {
        Validation::Basic => &[StartRule::Row, StartRule::Corner],
        Validation::Extended => &[StartRule::Row, StartRule::Corner, StartRule::Random],
    };
    for f in &fields {
        for r in rules {
            cases.extend((0..seeds).map(|s| (f.clone(), cfg.clone(), r.clone(), s)));
        }
    }
    if v == Validation::Extended {
        let big = ModelConfig { agents: 10, ..cfg.clone() };
        for seed in [1004u64, 1005] {
            let f = field::mixture_of_gaussians(45, 45, field::TRAINING_COMPONENTS, seed);
            cases.extend((0..seeds).map(|s| (f.clone(), big.clone(), StartRule::Corner, s)));
        }
    }
    cases
}
