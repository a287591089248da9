//! Decision-time search (`Rules::search`, `docs/MODEL.md`, "Decision-time search"): the MARLAS
//! policy's move probabilities re-weighted by the lookahead planner's value of each move.
//!
//! Each move a is scored `ln pi(a) + lambda * V(a) / V_cap`, where V(a) is the score of the best
//! sequence of `search_depth` moves starting with a on the robot's own belief map, each cell
//! discounted by the chance a teammate reaches it first (`crate::baselines::lookahead`), and
//! V_cap the most any such sequence could score (the map's largest value on every step). The
//! scores are turned back into probabilities (a softmax), which the deployment rule then reads
//! as it reads the network's. The policy stays the prior: a move it rules out stays out; where
//! the neighbourhood is poor against the map's best the planner pulls little and the network,
//! which sees the whole map at coarse resolutions, leads.

/// The most a sequence of `depth` moves could score on a map whose best value is `best`: that
/// value on every step, discounted by `gamma` (the depth clamped as the planner clamps it).
pub fn value_cap(best: f64, gamma: f64, depth: u32) -> f64 {
    let depth = depth.clamp(1, crate::baselines::lookahead::MAX_DEPTH);
    best * (0..depth).map(|k| gamma.powi(k as i32)).sum::<f64>()
}

/// The probabilities `p` (walls already masked) re-weighted by the per-move values `v` (minus
/// infinity for a move the planner does not take: it gets no bonus) at weight `lambda`, each
/// value as a share of `scale` (at most the best value any sequence could score).
pub fn reweight(p: &[f32; 8], v: &[f64; 8], lambda: f64, scale: f64) -> [f32; 8] {
    if lambda <= 0.0 || scale <= 1e-12 {
        return *p;
    }
    let mut score = [f64::NEG_INFINITY; 8];
    for k in 0..8 {
        if p[k] > 0.0 {
            let bonus = if v[k].is_finite() { v[k].max(0.0) / scale } else { 0.0 };
            score[k] = f64::from(p[k]).ln() + lambda * bonus;
        }
    }
    let top = score.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !top.is_finite() {
        return *p;
    }
    let e = score.map(|s| if s.is_finite() { (s - top).exp() } else { 0.0 });
    let total: f64 = e.iter().sum();
    let mut out = [0.0f32; 8];
    for k in 0..8 {
        out[k] = (e[k] / total) as f32;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_planner_moves_the_choice_only_as_far_as_its_weight() {
        let p = [0.5, 0.3, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut v = [0.0; 8];
        v[2] = 1.0; // the planner prefers the policy's third choice
        v[3] = 2.0; // and a move the policy (or a wall) rules out
        // Off, or nothing to plan for: the network's own probabilities.
        assert_eq!(reweight(&p, &v, 0.0, 2.0), p);
        assert_eq!(reweight(&p, &[0.0; 8], 3.0, 0.0), p);
        // ln 0.2 + lambda/2 > ln 0.5 once lambda > 2 ln 2.5 = 1.83.
        let argmax = |q: [f32; 8]| crate::act::argmax(&q);
        assert_eq!(argmax(reweight(&p, &v, 1.5, 2.0)), 0);
        let q = reweight(&p, &v, 2.0, 2.0);
        assert_eq!(argmax(q), 2);
        assert_eq!(q[3], 0.0, "a move the policy rules out stays out");
        assert!((q.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        // A move the planner cannot take gets no bonus but keeps its prior.
        let mut w = v;
        w[0] = f64::NEG_INFINITY;
        let q = reweight(&p, &w, 2.0, 2.0);
        assert!(q[0] > 0.0 && q[0] < q[2]);
    }

    #[test]
    fn the_cap_is_the_best_value_on_every_discounted_step() {
        assert!((value_cap(2.0, 0.9, 3) - 2.0 * (1.0 + 0.9 + 0.81)).abs() < 1e-12);
        assert_eq!(value_cap(2.0, 0.9, 0), 2.0, "depth 0 plans one move, as the planner does");
        assert_eq!(value_cap(1.0, 1.0, 99), crate::baselines::lookahead::MAX_DEPTH as f64);
    }
}
