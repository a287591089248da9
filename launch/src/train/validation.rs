//! The validation settings that pick the shipped checkpoint: fields that are neither the training
//! map nor a test field. Never a test field.

use std::path::Path;

use anyhow::{Context, Result, bail};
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

/// The survey rasters of `Families`, in `--data-dir`: real fields that are not test fields (the
/// test fields are the Barbados bathymetry and the Andros reef).
pub const FAMILY_RASTERS: [&str; 2] = ["lux_elev_wgs84.tif", "meuse_rd.tif"];

/// One `--validation` choice with its fields built once (the Gray-Scott patterns take a
/// simulation each; the rasters are read from disk), so training pays for them once, not at
/// every validation.
#[derive(Debug, Clone)]
pub struct ValidationSet {
    v: Validation,
    /// `Families` only, with their group names: fields of each kind the test fields are (three
    /// Gray-Scott patterns, three ridge fields, two rasters), N = 5 on 30x30 from every start.
    families: Vec<(&'static str, Field)>,
}

impl ValidationSet {
    /// The settings of `v` for teams of `agents` robots; `Families` reads its rasters from
    /// `data_dir` and names the file it cannot read or that has too few open cells for the team.
    pub fn new(v: Validation, data_dir: &Path, agents: usize) -> Result<ValidationSet> {
        let mut families = Vec::new();
        if v == Validation::Families {
            let s = field::TRAINING_SIZE;
            for seed in [1001u64, 1002, 1003] {
                // Seed 0 is the test field `diffusion`; no ridge field is near the c-shape (test).
                families.push(("gray-scott", field::reaction_diffusion(s, s, seed)));
                families.push(("ridges", field::ridges(s, s, 1 + (seed % 3) as usize, seed)));
            }
            for name in FAMILY_RASTERS {
                let p = data_dir.join(name);
                let f = field::load_resampled(&p, s, s).with_context(|| {
                    format!("validation field {} (--validation families reads it from --data-dir)", p.display())
                })?;
                let open = marlas_shared::Walls::of(&f).passable_cells().len();
                if open < agents {
                    bail!(
                        "validation field {}: {open} open cells at {s}x{s}, fewer than the {agents} robots of a \
                         random start",
                        p.display()
                    );
                }
                families.push(("rasters", f));
            }
        }
        Ok(ValidationSet { v, families })
    }

    /// The settings of `v` when it needs no file (every choice but `Families`).
    pub fn generated(v: Validation) -> ValidationSet {
        assert!(v != Validation::Families, "the families validation set reads rasters: use ValidationSet::new");
        ValidationSet { v, families: Vec::new() }
    }
}

/// Mean team discounted data reward of argmax deployment over the validation fields, with
/// robots in a row and in the corner, seeds 0..4.
pub fn validate(controller: &Controller, cfg: &ModelConfig) -> f64 {
    validate_with(controller, cfg, &ValidationSet::generated(Validation::Basic))
}

/// The validation score for a choice of validation settings. Extended adds random starts (N = 5)
/// and N = 10 robots from the corner on two 45x45 mixtures (seeds 1004 and 1005), each setting's
/// team reward divided by its team size so both sizes weigh alike. Large adds N = 15 on a 69x69
/// mixture (seed 1006) and N = 20 on an 80x80 mixture (seed 1007), from the corner, scaled alike.
/// Families adds N = 5 on 30x30 from every start on three Gray-Scott patterns, three ridge
/// fields and two survey rasters (`ValidationSet::new`). Spread is on its own: N = 10 on a
/// 57x57 mixture (seed 1008) and N = 20 on two 80x80 mixtures (seeds 1007, 1009), from random
/// starts, scaled alike.
pub fn validate_with(controller: &Controller, cfg: &ModelConfig, set: &ValidationSet) -> f64 {
    let cases = cases(cfg, set, 4);
    let scores: Vec<f64> =
        cases.par_iter().map(|(f, c, rule, s, _)| score(controller, f, c, rule, *s, set.v)).collect();
    scores.iter().sum::<f64>() / cases.len() as f64
}

/// Per seed 0..seeds, the mean score over the validation settings of `set` (seeds 0..4 give the
/// training score `validate_with` as their mean): the spread across seeds gives a CI.
pub fn validate_seeds(controller: &Controller, cfg: &ModelConfig, set: &ValidationSet, seeds: u64) -> Vec<f64> {
    validate_detail(controller, cfg, set, seeds).per_seed
}

/// Per-seed scores overall and per group of settings (one kind of field, or one large team).
#[derive(Debug, Clone, PartialEq)]
pub struct Detail {
    /// The mean over every setting, per seed 0..seeds (what `validate_seeds` returns).
    pub per_seed: Vec<f64>,
    /// The geometric mean over every setting, per seed: two networks' ratio of it is the
    /// geometric mean of their per-setting ratios, the statistic of the test table
    /// (`marlas evaluate`), where a field of large values does not outweigh one of small values.
    pub geometric: Vec<f64>,
    /// Each group's name and its mean per seed, in the order the groups are added.
    pub groups: Vec<(&'static str, Vec<f64>)>,
}

impl Detail {
    /// The mean over seeds 0..4: [`validate_with`]'s training score (up to the order of the sums).
    pub fn training_score(&self) -> f64 {
        self.per_seed[..4].iter().sum::<f64>() / 4.0
    }

    /// The same scores for the first `n` seeds only.
    pub fn first(&self, n: usize) -> Detail {
        let cut = |v: &[f64]| v[..n.min(v.len())].to_vec();
        Detail {
            per_seed: cut(&self.per_seed),
            geometric: cut(&self.geometric),
            groups: self.groups.iter().map(|(g, v)| (*g, cut(v))).collect(),
        }
    }
}

/// [`validate_seeds`] with each group's per-seed means beside it, from the same episodes.
pub fn validate_detail(controller: &Controller, cfg: &ModelConfig, set: &ValidationSet, seeds: u64) -> Detail {
    let cases = cases(cfg, set, seeds);
    let scores: Vec<(&'static str, u64, f64)> =
        cases.par_iter().map(|(f, c, rule, s, g)| (*g, *s, score(controller, f, c, rule, *s, set.v))).collect();
    let mean_of = |keep: &dyn Fn(&str) -> bool| -> Vec<f64> {
        (0..seeds)
            .map(|seed| {
                let mine: Vec<f64> =
                    scores.iter().filter(|(g, s, _)| *s == seed && keep(g)).map(|(_, _, x)| *x).collect();
                mine.iter().sum::<f64>() / mine.len().max(1) as f64
            })
            .collect()
    };
    let mut names: Vec<&'static str> = Vec::new();
    for (_, _, _, _, g) in &cases {
        if !names.contains(g) {
            names.push(g);
        }
    }
    let geometric = (0..seeds)
        .map(|seed| {
            // A setting where a team collects nothing counts as a tiny value, not as minus infinity.
            let logs: Vec<f64> =
                scores.iter().filter(|(_, s, _)| *s == seed).map(|(_, _, x)| x.max(1e-9).ln()).collect();
            (logs.iter().sum::<f64>() / logs.len().max(1) as f64).exp()
        })
        .collect();
    Detail {
        per_seed: mean_of(&|_| true),
        geometric,
        groups: names.iter().map(|&n| (n, mean_of(&|g| g == n))).collect(),
    }
}

/// One validation episode's score: the team's discounted reward, divided by N/5 in every set but
/// `Basic`.
fn score(controller: &Controller, f: &Field, c: &ModelConfig, rule: &StartRule, seed: u64, v: Validation) -> f64 {
    // Built-in settings, and rasters checked for the team in `ValidationSet::new`: a failure
    // here is a bug, not input.
    let r =
        crate::episode::deploy(controller, f, c, rule, seed).expect("a valid validation setting").0.discounted_reward;
    if v == Validation::Basic { r } else { r * 5.0 / c.agents as f64 }
}

/// One validation episode: field, configuration, start rule, seed and the group it counts in.
type Case = (Field, ModelConfig, StartRule, u64, &'static str);

/// The validation episodes of `set` for seeds 0..seeds.
fn cases(cfg: &ModelConfig, set: &ValidationSet, seeds: u64) -> Vec<Case> {
    let v = set.v;
    let mut cases: Vec<Case> = Vec::new();
    let rules: &[StartRule] = match v {
        Validation::Basic => &[StartRule::Row, StartRule::Corner],
        Validation::Extended | Validation::Large | Validation::Families | Validation::Spread => {
            &[StartRule::Row, StartRule::Corner, StartRule::Random]
        }
    };
    let every_start = |cases: &mut Vec<Case>, fields: &[(&'static str, Field)]| {
        for (g, f) in fields {
            for r in rules {
                cases.extend((0..seeds).map(|s| (f.clone(), cfg.clone(), r.clone(), s, *g)));
            }
        }
    };
    if v != Validation::Spread {
        let mixtures: Vec<(&str, Field)> = validation_fields().into_iter().map(|f| ("mixtures N=5", f)).collect();
        every_start(&mut cases, &mixtures);
    }
    let mut mixture = |agents: usize, side: usize, seed: u64, start: StartRule, g: &'static str| {
        let c = ModelConfig { agents, ..cfg.clone() };
        let f = field::mixture_of_gaussians(side, side, field::TRAINING_COMPONENTS, seed);
        cases.extend((0..seeds).map(|s| (f.clone(), c.clone(), start.clone(), s, g)));
    };
    if matches!(v, Validation::Extended | Validation::Large | Validation::Families) {
        mixture(10, 45, 1004, StartRule::Corner, "mixtures N=10 45x45");
        mixture(10, 45, 1005, StartRule::Corner, "mixtures N=10 45x45");
    }
    if matches!(v, Validation::Large | Validation::Families) {
        mixture(15, 69, 1006, StartRule::Corner, "mixtures N=15 69x69");
        mixture(20, 80, 1007, StartRule::Corner, "mixtures N=20 80x80");
    }
    if v == Validation::Spread {
        mixture(10, 57, 1008, StartRule::Random, "random N=10 57x57");
        mixture(20, 80, 1007, StartRule::Random, "random N=20 80x80");
        mixture(20, 80, 1009, StartRule::Random, "random N=20 80x80");
    }
    every_start(&mut cases, &set.families);
    cases
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_validation_set_adds_its_own_settings() {
        let cfg = ModelConfig::default();
        let data = field::shared_data("");
        let sizes = |v| {
            let set = ValidationSet::new(v, &data, 5).unwrap();
            cases(&cfg, &set, 2)
                .iter()
                .map(|(f, c, _, _, _)| (c.agents, f.grid().h, f.has_nodata()))
                .collect::<Vec<_>>()
        };
        let (basic, extended, large, families) = (
            sizes(Validation::Basic),
            sizes(Validation::Extended),
            sizes(Validation::Large),
            sizes(Validation::Families),
        );
        // Spread is its own: large teams from random starts, nothing else.
        let set = ValidationSet::new(Validation::Spread, &data, 5).unwrap();
        let spread: Vec<_> =
            cases(&cfg, &set, 2).iter().map(|(f, c, r, _, g)| (c.agents, f.grid().h, r.clone(), *g)).collect();
        let random = |n, side, g| (n, side, StartRule::Random, g);
        assert_eq!(
            spread,
            [
                random(10, 57, "random N=10 57x57"),
                random(10, 57, "random N=10 57x57"),
                random(20, 80, "random N=20 80x80"),
                random(20, 80, "random N=20 80x80"),
                random(20, 80, "random N=20 80x80"),
                random(20, 80, "random N=20 80x80")
            ]
        );
        assert_eq!(basic.len(), 3 * 2 * 2);
        assert_eq!(extended.len(), 3 * 3 * 2 + 2 * 2);
        assert_eq!(&large[..extended.len()], &extended[..], "large is extended plus its own");
        assert_eq!(&large[extended.len()..], &[(15, 69, false), (15, 69, false), (20, 80, false), (20, 80, false)]);
        assert_eq!(&families[..large.len()], &large[..], "families is large plus its own");
        let own = &families[large.len()..];
        // 3 Gray-Scott + 3 ridges + 2 rasters, every start, 2 seeds; the rasters keep their walls.
        assert_eq!(own.len(), 8 * 3 * 2);
        assert!(own.iter().all(|&(n, side, _)| n == 5 && side == 30));
        assert_eq!(own.iter().filter(|c| c.2).count(), 2 * 3 * 2);
    }

    #[test]
    fn the_groups_split_the_same_episodes_as_the_overall_score() {
        // Extended, one seed, a short horizon: 9 settings with N = 5 and 2 with N = 10.
        let cfg = ModelConfig { horizon: 12, ..ModelConfig::default() };
        let set = ValidationSet::generated(Validation::Extended);
        let d = validate_detail(&Controller::Greedy, &cfg, &set, 1);
        let names: Vec<&str> = d.groups.iter().map(|(g, _)| *g).collect();
        assert_eq!(names, ["mixtures N=5", "mixtures N=10 45x45"]);
        let (five, ten) = (d.groups[0].1[0], d.groups[1].1[0]);
        assert!(((9.0 * five + 2.0 * ten) / 11.0 - d.per_seed[0]).abs() < 1e-9, "{d:?}");
        // The geometric mean of the same 11 episodes: at most the arithmetic one, and above zero.
        assert!(d.geometric[0] > 0.0 && d.geometric[0] <= d.per_seed[0] + 1e-12, "{d:?}");
        assert_eq!(d.per_seed, validate_seeds(&Controller::Greedy, &cfg, &set, 1));
        // The first seeds of a longer run are the shorter run's, and seeds 0-3 give the training
        // score.
        let four = validate_detail(&Controller::Greedy, &cfg, &set, 4);
        assert_eq!(four.first(1), d);
        let training = validate_with(&Controller::Greedy, &cfg, &set);
        assert!((four.training_score() - training).abs() < 1e-9, "{} vs {training}", four.training_score());
    }

    #[test]
    fn the_families_set_names_a_raster_it_cannot_read() {
        let e = ValidationSet::new(Validation::Families, Path::new("/nonexistent/data"), 5).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("/nonexistent/data/lux_elev_wgs84.tif") && msg.contains("--data-dir"), "{msg}");
        // The other sets read nothing.
        assert!(ValidationSet::new(Validation::Large, Path::new("/nonexistent/data"), 5).is_ok());
        // A raster with fewer open cells than robots is refused by name, not a panic in an episode.
        let e = ValidationSet::new(Validation::Families, &field::shared_data(""), 900).unwrap_err();
        let msg = format!("{e:#}");
        assert!(msg.contains("lux_elev_wgs84.tif") && msg.contains("fewer than the 900 robots"), "{msg}");
    }

    #[test]
    fn no_family_field_is_a_test_field() {
        let set = ValidationSet::new(Validation::Families, &field::shared_data(""), 5).unwrap();
        let s = field::TRAINING_SIZE;
        // The evaluation's fields (`evaluate::test_fields`), the training map among them.
        let tests: Vec<Field> = crate::evaluate::test_fields(&field::shared_data(""))
            .unwrap()
            .iter()
            .map(|(_, r)| {
                let (h, w) = r.size;
                field::by_name(&r.name, h, w, r.seed)
                    .unwrap_or_else(|| field::load_resampled(Path::new(&r.name), h, w).unwrap())
            })
            .collect();
        assert_eq!(tests.len(), 5);
        assert_eq!(set.families.len(), 8);
        // Not a copy, nor close to one: somewhere every family field differs from each test field
        // by more than a tenth of the range.
        for (g, f) in &set.families {
            assert_eq!((f.h(), f.w()), (s, s));
            for t in &tests {
                let far = f.data().iter().zip(t.data()).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                assert!(far > 0.1, "a {g} field is within {far} of a test field");
            }
        }
    }
}
