//! The learned controllers' inputs (`docs/MODEL.md`, "Features" and "Territory"): the basic 49,
//! read from the belief map as the territory weight has it, and the intent or claims inputs for
//! those layouts. A child of `brain`, so it reads the brain's state directly.

use marlas_shared::Cell;

use super::{Brain, Controller, Heard};
use crate::features::{CLAIMS_FEATURES, FEATURES, INTENT_FEATURES, SCALE, extract_territory};
use crate::teammates::Teammate;

impl Brain {
    /// Fills `self.features[..self.feature_len]` for this tick's decision.
    pub(super) fn learned_inputs(&mut self, tick: u32) {
        let team = self.map.team_at(tick).expect("slot opened this tick");
        let basic: &mut [f32; FEATURES] = (&mut self.features[..FEATURES]).try_into().expect("49 features");
        let blind = !self.estimate_teammates || matches!(self.controller, Controller::Blind(_));
        // Territory (`docs/MODEL.md`): the belief map the inputs read, weighted by who reaches
        // each cell first; a blind robot reads it as if alone, like its teammate inputs, and
        // so do the intent and claims layouts, which were trained on the plain map.
        let stale = self.cfg.rules.territory_stale;
        let fresh = |h: &&Heard| tick.saturating_sub(h.tick) <= stale;
        self.mates.clear();
        if self.cfg.rules.territory < 1.0 && !blind && self.feature_len == FEATURES {
            // Where each teammate's last history ended, while that news is fresh.
            self.mates.extend(self.heard.iter().flatten().filter(fresh).map(|h| h.cell));
        }
        let (fhat, yielded) = (self.map.fhat(), self.cfg.rules.territory as f32);
        extract_territory(self.grid, fhat, team, self.own, &self.mates, yielded, &mut self.feature_scratch, basic);
        if blind {
            self.features[crate::features::REGIONS..2 * crate::features::REGIONS].fill(0.0);
        }
        if self.feature_len == INTENT_FEATURES {
            let points: Vec<Cell> = self
                .heard
                .iter()
                .flatten()
                .filter(|_| !blind)
                .filter_map(|h| crate::features::predicted(self.grid, h.cell, h.velocity, h.tick, tick))
                .collect();
            crate::features::intent(self.grid, self.own, &points, &mut self.features[FEATURES..]);
        }
        if self.feature_len == CLAIMS_FEATURES {
            self.mates.clear();
            self.mates.extend(self.teammates.iter().filter(|_| !blind).map(Teammate::anchor));
            let (fhat, scale) = (self.map.fhat(), self.features[SCALE]);
            let out = &mut self.features[FEATURES..CLAIMS_FEATURES];
            crate::features::claims(self.grid, fhat, self.own, &self.mates, scale, &mut self.feature_scratch, out);
        }
    }
}
