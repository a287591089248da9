//! The learned controllers' inputs (`docs/MODEL.md`, "Features" and "Territory"): the 49
//! features, read from the belief map as the territory weight has it. A child of `brain`, so it
//! reads the brain's state directly.

use super::{Brain, Controller, Heard};
use crate::features::{FEATURES, REGIONS, extract_territory};

impl Brain {
    /// Fills `self.features` for this tick's decision.
    pub(super) fn learned_inputs(&mut self, tick: u32) {
        let team = self.map.team_at(tick).expect("slot opened this tick");
        let blind = !self.estimate_teammates || matches!(self.controller, Controller::Blind(_));
        // Territory (`docs/MODEL.md`): the belief map the inputs read, weighted by who reaches
        // each cell first; a blind robot reads it as if alone, like its teammate inputs.
        let stale = self.cfg.rules.territory_stale;
        let fresh = |h: &&Heard| tick.saturating_sub(h.tick) <= stale;
        self.mates.clear();
        if self.cfg.rules.territory < 1.0 && !blind {
            // Where each teammate's last history ended, while that news is fresh.
            self.mates.extend(self.heard.iter().flatten().filter(fresh).map(|h| h.cell));
        }
        let (fhat, yielded) = (self.map.fhat(), self.cfg.rules.territory as f32);
        let out: &mut [f32; FEATURES] = &mut self.features;
        extract_territory(self.grid, fhat, team, self.own, &self.mates, yielded, &mut self.feature_scratch, out);
        if blind {
            self.features[REGIONS..2 * REGIONS].fill(0.0);
        }
    }
}
