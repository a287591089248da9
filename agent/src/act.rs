//! Turning the policy's probabilities into a move: wall masking, argmax, sampling, and the
//! ranked choice of the `split` deployment rule (`ModelConfig::act`, `docs/MODEL.md`,
//! "Start-phase rule").

/// The policy's probabilities renormalised over the moves that do not reach a wall (unchanged
/// when every move is allowed, or when none is).
pub fn mask_walls(mut p: [f32; 8], allowed: [bool; 8]) -> [f32; 8] {
    if allowed.iter().all(|&b| b) || !allowed.iter().any(|&b| b) {
        return p;
    }
    for (v, ok) in p.iter_mut().zip(allowed) {
        if !ok {
            *v = 0.0;
        }
    }
    let total: f32 = p.iter().sum();
    if total > 0.0 {
        p.iter_mut().for_each(|v| *v /= total);
    } else {
        let n = allowed.iter().filter(|&&b| b).count() as f32;
        for (v, ok) in p.iter_mut().zip(allowed) {
            *v = if ok { 1.0 / n } else { 0.0 };
        }
    }
    p
}

/// The first index of the largest probability.
pub fn argmax(p: &[f32; 8]) -> usize {
    let mut best = 0;
    for k in 1..8 {
        if p[k] > p[best] {
            best = k;
        }
    }
    best
}

/// Inverse-CDF sampling with one uniform draw in [0, 1).
pub fn sample(p: &[f32; 8], u: f32) -> usize {
    let mut acc = 0.0;
    for (k, &v) in p.iter().enumerate() {
        acc += v;
        if u < acc {
            return k;
        }
    }
    7
}

/// The (rank+1)-th most probable allowed move (ties by action index), wrapping around when
/// there are fewer allowed moves than `rank + 1`; argmax when no move is allowed.
pub fn ranked(p: &[f32; 8], allowed: [bool; 8], rank: usize) -> usize {
    let mut moves: Vec<usize> = (0..8).filter(|&k| allowed[k]).collect();
    if moves.is_empty() {
        return argmax(p);
    }
    // Stable sort: equal probabilities keep the action order, so rank 0 is `argmax` over them.
    moves.sort_by(|&a, &b| p[b].total_cmp(&p[a]));
    moves[rank % moves.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranked_orders_by_probability_and_wraps() {
        let p = [0.1, 0.4, 0.0, 0.2, 0.0, 0.0, 0.3, 0.0];
        let all = [true; 8];
        assert_eq!(ranked(&p, all, 0), argmax(&p));
        assert_eq!((ranked(&p, all, 1), ranked(&p, all, 2), ranked(&p, all, 3)), (6, 3, 0));
        let three = [false, true, false, true, false, false, true, false];
        assert_eq!((ranked(&p, three, 0), ranked(&p, three, 3), ranked(&p, three, 4)), (1, 1, 6));
        assert_eq!(ranked(&p, [false; 8], 2), 1);
        // Ties keep the action order, as argmax does.
        assert_eq!(ranked(&[0.25, 0.25, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0], all, 0), 0);
    }
}
