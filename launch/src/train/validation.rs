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
/// team reward divided by its team size so both sizes weigh alike. Large adds N = 15 on a 69x69
/// mixture (seed 1006) and N = 20 on an 80x80 mixture (seed 1007), from the corner, scaled alike.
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

/// One validation episode's score: the team's discounted reward, divided by N/5 in `Extended`
/// and `Large`.
fn score(controller: &Controller, f: &Field, c: &ModelConfig, rule: &StartRule, seed: u64, v: Validation) -> f64 {
    // Built-in settings: valid by construction, so a failure here is a bug, not input.
    let r =
        crate::episode::deploy(controller, f, c, rule, seed).expect("a valid validation setting").0.discounted_reward;
    if v == Validation::Basic { r } else { r * 5.0 / c.agents as f64 }
}

/// The validation episodes (field, configuration, start rule, seed) of `v` for seeds 0..seeds.
fn cases(cfg: &ModelConfig, v: Validation, seeds: u64) -> Vec<(Field, ModelConfig, StartRule, u64)> {
    let fields = validation_fields();
    let mut cases: Vec<(Field, ModelConfig, StartRule, u64)> = Vec::new();
    let rules: &[StartRule] = match v {
        Validation::Basic => &[StartRule::Row, StartRule::Corner],
        Validation::Extended | Validation::Large => &[StartRule::Row, StartRule::Corner, StartRule::Random],
    };
    for f in &fields {
        for r in rules {
            cases.extend((0..seeds).map(|s| (f.clone(), cfg.clone(), r.clone(), s)));
        }
    }
    let mut corner = |agents: usize, side: usize, seed: u64| {
        let c = ModelConfig { agents, ..cfg.clone() };
        let f = field::mixture_of_gaussians(side, side, field::TRAINING_COMPONENTS, seed);
        cases.extend((0..seeds).map(|s| (f.clone(), c.clone(), StartRule::Corner, s)));
    };
    if v != Validation::Basic {
        corner(10, 45, 1004);
        corner(10, 45, 1005);
    }
    if v == Validation::Large {
        corner(15, 69, 1006);
        corner(20, 80, 1007);
    }
    cases
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_validation_set_adds_its_own_settings() {
        let cfg = ModelConfig::default();
        let sizes = |v| cases(&cfg, v, 2).iter().map(|(f, c, _, _)| (c.agents, f.grid().h)).collect::<Vec<_>>();
        let (basic, extended, large) =
            (sizes(Validation::Basic), sizes(Validation::Extended), sizes(Validation::Large));
        assert_eq!(basic.len(), 3 * 2 * 2);
        assert_eq!(extended.len(), 3 * 3 * 2 + 2 * 2);
        assert_eq!(&large[..extended.len()], &extended[..], "large is extended plus its own");
        assert_eq!(&large[extended.len()..], &[(15, 69), (15, 69), (20, 80), (20, 80)]);
    }
}
