//! DAgger: the teacher's labels are the oracle's moves, beta = 1 drives the world exactly as the
//! oracle does, the reservoir stays bounded, and imitation lowers the loss.

use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::Truth;
use marlas_shared::Walls;
use marlas_shared::field;

use super::*;

fn cfg(agents: usize, horizon: u32) -> ModelConfig {
    ModelConfig {
        agents,
        horizon,
        comm_radius: 5.0,
        sense_radius: Some(5.0),
        history_len: 8,
        rules: marlas_shared::config::Rules { stall_guard: 0, ..Default::default() },
        ..ModelConfig::default()
    }
}

fn net(seed: u64) -> Arc<Mlp> {
    Arc::new(Mlp::init(&Mlp::shape(), &mut stream(seed, Stream::Init)))
}

/// Wraps the teacher and checks each tick's labels against `oracle::plan`, robot by robot, with
/// the world's own consumed cells and the claims of the earlier robots' plans.
struct Check {
    teacher: Teacher,
    checked: usize,
    /// Labels whose move leaves the grid (no deployed robot can take it: not a sample).
    off_grid: usize,
}

impl Observer for Check {
    fn decision(&mut self, robot: RobotId, brain: &Brain, d: &Decision) {
        self.teacher.decision(robot, brain, d);
    }

    fn steer(&mut self, world: &World, actions: &mut [Option<Action>]) {
        let labels = self.teacher.labels(world);
        let grid = world.grid();
        let mut claimed = world.consumed().to_vec();
        for (i, label) in labels.iter().enumerate() {
            let (a, path) =
                oracle::plan(grid, world.field().data(), &claimed, world.positions()[i], 0.9, oracle::DEPTH);
            path.iter().for_each(|&k| claimed[k] = true);
            assert_eq!(*label, Some(a), "robot {i} at tick {}", world.tick());
            self.checked += 1;
            let ((dr, dc), own) = (a.delta(), world.positions()[i]);
            self.off_grid += usize::from(!grid.contains(i64::from(own.row) + dr, i64::from(own.col) + dc));
        }
        self.teacher.steer(world, actions);
    }

    fn tick(&mut self, world: &World, rec: &TickRecord) {
        self.teacher.tick(world, rec);
    }
}

#[test]
fn labels_are_the_oracles_moves_for_each_robot_in_each_state() {
    let f = field::mixture_of_gaussians(14, 14, 4, 3);
    let cfg = cfg(3, 30);
    let starts = StartRule::Corner.cells(&Walls::of(&f), 3, &mut stream(1, Stream::Starts)).unwrap();
    let mut world = World::new(Truth::Static(f), cfg.clone(), starts, 1, FailurePlan::default());
    // beta = 0.5: the states are a mix of the student's and the teacher's doing.
    let teacher = Teacher::new(&world, cfg.gamma, oracle::DEPTH, 0.5, stream(2, Stream::Init));
    let mut check = Check { teacher, checked: 0, off_grid: 0 };
    episode::run(&mut world, &Controller::Marlas(net(1)), Selection::Argmax, false, &mut check).unwrap();
    assert_eq!(check.checked, 3 * 30);
    let t = &check.teacher;
    assert!(t.teacher_moves > 20 && t.teacher_moves < 70, "about half the moves: {}", t.teacher_moves);
    // Every decision is labelled (minus moves off the grid), with the student's input.
    assert_eq!(t.samples.len(), 3 * 30 - check.off_grid);
    assert!(check.off_grid < 30, "{} of 90 labels leave the grid", check.off_grid);
    assert!(t.samples.iter().all(|s| s.features[..marlas_agent::features::FEATURES].iter().any(|&v| v != 0.0)));
    assert!(t.samples.iter().all(|s| usize::from(s.label) < 8 && usize::from(s.student) < 8));
}

#[test]
fn with_beta_one_the_rollout_is_the_oracles_episode() {
    let f = field::mixture_of_gaussians(16, 16, 5, 7);
    let cfg = cfg(4, 40);
    let r = rollout(&net(3), &f, &cfg, &StartRule::Random, 1.0, 5, 2, 1);
    assert_eq!(r.teacher_moves, 4 * 40);
    // The same world as the rollout's, driven by the oracle itself.
    let world_seed: u64 = stream(5, Stream::Rollout { epoch: 2, index: 1 }).random();
    let starts = StartRule::Random.cells(&Walls::of(&f), 4, &mut stream(world_seed, Stream::Starts)).unwrap();
    let mut world = World::new(Truth::Static(f.clone()), cfg.clone(), starts, world_seed, FailurePlan::default());
    oracle::run(&mut world, cfg.gamma, oracle::DEPTH, &mut ());
    let oracle_reward = world.summary("oracle", "t").discounted_reward;
    assert!((r.discounted_data - oracle_reward).abs() < 1e-12, "{} vs oracle {oracle_reward}", r.discounted_data);
    // With beta = 0 the student drives: it collects less than its teacher here.
    let s = rollout(&net(3), &f, &cfg, &StartRule::Random, 0.0, 5, 2, 1);
    assert_eq!(s.teacher_moves, 0);
    assert!(s.discounted_data < oracle_reward, "student {} vs oracle {oracle_reward}", s.discounted_data);
    assert!(!s.samples.is_empty());
}

#[test]
fn the_reservoir_is_bounded_and_keeps_a_sample_of_everything() {
    let mut buf = Buffer::new(2, 100);
    let mut rng = stream(4, Stream::Init);
    for k in 0..1000u32 {
        buf.push(&[k as f32, 0.0, 9.0], (k % 8) as u8, &mut rng);
    }
    assert_eq!((buf.len(), buf.seen()), (100, 1000));
    let kept: Vec<f32> = (0..100).map(|k| buf.row(k).0[0]).collect();
    // Rows from the whole stream, not only the first or the last 100, with their own labels.
    assert!(kept.iter().any(|&v| v < 300.0) && kept.iter().any(|&v| v >= 700.0), "{kept:?}");
    assert!((0..100).all(|k| buf.row(k).1 == (buf.row(k).0[0] as usize) % 8));
    let mean = kept.iter().sum::<f32>() / 100.0;
    assert!((350.0..650.0).contains(&mean), "uniform: mean {mean}");
}

#[test]
fn imitation_lowers_the_loss_and_raises_agreement() {
    let cfg = cfg(3, 25);
    let setting = super::super::EpochSetting {
        cfg: cfg.clone(),
        field: field::mixture_of_gaussians(14, 14, 4, 11),
        start: StartRule::Random,
    };
    let p = DaggerParams { beta: 1.0, decay: 0.5, steps: 30, batch: 128, buffer: 5000 };
    let mut student = (*net(6)).clone();
    let mut adam = Adam::new(&student, 3e-3);
    let mut buf = Buffer::new(student.input_size(), p.buffer);
    let stats: Vec<EpochStats> =
        (0..4).map(|e| epoch(&mut student, &mut adam, &mut buf, &setting, &p, 4, 21, e)).collect();
    assert!((stats[0].beta - 1.0).abs() < 1e-12 && (stats[2].beta - 0.25).abs() < 1e-12);
    let start = stats[0].loss_first;
    assert!((start - 8f32.ln()).abs() < 0.5, "an untrained net is near uniform: {start}");
    let end = stats[3].loss_last;
    // Measured 0.383 of the start; 10% margin.
    assert!(end < 0.42 * start, "imitation loss {start} -> {end}");
    assert!(stats[3].agreement > stats[0].agreement, "{} -> {}", stats[0].agreement, stats[3].agreement);
    assert_eq!(buf.len(), stats[3].buffer);
    assert!(stats.iter().all(|s| s.returns.len() == 4 && s.discounted_data > 0.0));
    // The same seed gives the same weights.
    let mut again = (*net(6)).clone();
    let mut adam2 = Adam::new(&again, 3e-3);
    let mut buf2 = Buffer::new(again.input_size(), p.buffer);
    (0..4).for_each(|e| {
        epoch(&mut again, &mut adam2, &mut buf2, &setting, &p, 4, 21, e);
    });
    assert_eq!(again, student);
}
