//! The world's side of the watch stream (`marlas_shared::view`): one [`ViewFrame`] per tick,
//! with a keyframe every `KEYFRAME_EVERY` ticks.

use marlas_shared::view::{self, KEYFRAME_EVERY, KeyFrame, TRAIL, ViewFrame};

use crate::world::{Status, World};

/// The frame of the tick just stepped (`world.tick()` is already the next one).
pub fn frame(world: &World) -> ViewFrame {
    let tick = world.tick().saturating_sub(1);
    let mut links = Vec::new();
    for (i, l) in world.links().iter().enumerate() {
        links.extend(l.iter().filter(|&&j| usize::from(j) > i).map(|&j| (i as u16, j)));
    }
    let key = tick.is_multiple_of(KEYFRAME_EVERY).then(|| keyframe(world));
    ViewFrame {
        tick,
        horizon: world.horizon(),
        positions: world.positions().to_vec(),
        failed_at: world
            .status()
            .iter()
            .map(|s| match s {
                Status::Active => None,
                Status::Failed(t) => Some(*t),
            })
            .collect(),
        links,
        collected: world.collected_by_robot(),
        discounted_total: world.discounted_so_far(),
        collected_total: world.collected_so_far(),
        key,
    }
}

fn keyframe(world: &World) -> KeyFrame {
    let f = world.field();
    KeyFrame {
        h: f.h().min(usize::from(u16::MAX)) as u16,
        w: f.w().min(usize::from(u16::MAX)) as u16,
        levels: view::levels(f.data(), f.nodata()),
        consumed: view::pack_bits(world.consumed()),
        trails: world.trajectories().iter().map(|t| t[t.len().saturating_sub(TRAIL)..].to_vec()).collect(),
    }
}

#[cfg(test)]
mod tests {
    use marlas_shared::config::ModelConfig;
    use marlas_shared::field::Field;
    use marlas_shared::{Action, Cell};

    use super::*;
    use crate::Truth;
    use crate::plan::FailurePlan;

    #[test]
    fn frames_follow_the_world_and_carry_keyframes() {
        let field = Field::new(4, 5, (0..20).map(f64::from).collect()).unwrap();
        let cfg = ModelConfig { agents: 2, horizon: 12, ..ModelConfig::default() };
        let starts = vec![Cell::new(0, 0), Cell::new(3, 4)];
        let mut w = World::new(Truth::Static(field), cfg, starts, 1, FailurePlan::default());
        let mut frames = Vec::new();
        while !w.done() {
            w.messages();
            w.step(&[Some(Action::ALL[0]), None]);
            frames.push(frame(&w));
        }
        assert_eq!(frames.len(), 12);
        assert_eq!(frames[3].tick, 3);
        assert_eq!(frames[3].positions, w.trajectories().iter().map(|t| t[4]).collect::<Vec<_>>());
        assert!(frames[0].key.is_some() && frames[10].key.is_some() && frames[5].key.is_none());
        let key = frames[10].key.as_ref().unwrap();
        assert_eq!((key.h, key.w, key.levels.len()), (4, 5, 20));
        assert_eq!(key.levels[19], 254);
        assert!(view::unpack_bits(&key.consumed, 20)[0], "a start cell is consumed");
        assert_eq!(key.trails[1].len(), TRAIL.min(12));
        assert_eq!(frames[11].collected, w.collected_by_robot());
    }
}
