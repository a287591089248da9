//! Training: thread-count independence, exact resume, and refusal of bad settings before work.

use super::*;

fn tiny(out: &std::path::Path) -> TrainArgs {
    TrainArgs {
        spec: None,
        set: Vec::new(),
        typed: marlas_coordinator::spec::Typed::none(),
        epochs: 3,
        lr: 3e-3,
        seed: 9,
        field: "mog".into(),
        field_mode: FieldMode::Random,
        rollouts: 4,
        model: ModelConfig { agents: 2, horizon: 15, history_len: 5, ..ModelConfig::default() },
        credit: Credit::Individual,
        curriculum: Curriculum::Fixed,
        max_agents: 10,
        min_side: 20,
        max_side: 40,
        ridge_share: 0.0,
        validation: Validation::Basic,
        data_dir: field::shared_data(""),
        algo: Algo::Reinforce,
        beta: 1.0,
        beta_decay: 0.5,
        dagger_steps: 5,
        dagger_batch: 64,
        dagger_buffer: 2000,
        init: None,
        eval_every: 2,
        checkpoint_every: 1,
        resume: None,
        out: out.to_path_buf(),
        quiet: true,
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap()
}

#[test]
fn same_seed_same_weights_on_one_or_two_threads() {
    let (a, b) = (tmp("t1"), tmp("t2"));
    let one = pool(1).install(|| run(&tiny(&a))).unwrap();
    let two = pool(2).install(|| run(&tiny(&b))).unwrap();
    assert_eq!(one.net, two.net);
    assert_eq!(std::fs::read(a.join("policy.bin")).unwrap(), std::fs::read(b.join("policy.bin")).unwrap());
    // Training moved the weights.
    let init = Mlp::init(&Mlp::shape(), &mut stream(9, Stream::Init));
    assert_ne!(Mlp::from_bytes(&one.net, "t").unwrap(), init);
    for f in ["learning_curve.csv", "learning_curve.png", "final.bin", "latest.ckpt", "checkpoint-0002.ckpt"] {
        assert!(a.join(f).exists(), "{f} written");
    }
    let csv = std::fs::read_to_string(a.join("learning_curve.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "header and three epochs");
}

#[test]
fn resume_gives_the_uninterrupted_weights() {
    let (a, b) = (tmp("full"), tmp("resumed"));
    let full = run(&tiny(&a)).unwrap();
    let mut first = tiny(&b);
    first.epochs = 1;
    run(&first).unwrap();
    let mut rest = tiny(&b);
    rest.resume = Some(b.join("checkpoint-0001.ckpt"));
    let resumed = run(&rest).unwrap();
    assert_eq!(full.net, resumed.net);
    assert_eq!(full.curve.len(), resumed.curve.len());
}

#[test]
fn bad_settings_and_checkpoints_are_refused() {
    let d = tmp("bad");
    let e = |a: TrainArgs| format!("{:#}", run(&a).unwrap_err());
    let mut a = tiny(&d);
    a.model.agents = 2000;
    assert!(e(a).contains("do not fit"));
    let mut a = tiny(&d);
    a.model.comm_radius = -1.0;
    assert!(format!("{:#}", run(&a).unwrap_err()).contains("comm_radius"));
    let mut a = tiny(&d);
    a.field = "/no/such/field.npy".into();
    assert!(format!("{:#}", run(&a).unwrap_err()).contains("/no/such/field.npy"));
    let mut a = tiny(&d);
    a.resume = Some(d.join("missing.ckpt"));
    assert!(e(a).contains("missing.ckpt"));
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("corrupt.ckpt"), b"\x01\x02garbage").unwrap();
    let mut a = tiny(&d);
    a.resume = Some(d.join("corrupt.ckpt"));
    assert!(e(a).contains("corrupt"));
    // A checkpoint made with other settings.
    let other = tmp("other");
    let mut o = tiny(&other);
    o.epochs = 1;
    run(&o).unwrap();
    let mut a = tiny(&d);
    a.lr = 1e-2;
    a.resume = Some(other.join("latest.ckpt"));
    assert!(e(a).contains("other settings"));
    let mut a = tiny(&d);
    a.dagger_steps = 0;
    assert!(e(a).contains("dagger_steps"));
    let mut a = tiny(&d);
    a.eval_every = 0;
    assert!(e(a).contains("eval_every"));
    let mut a = tiny(&d);
    a.init = Some(d.join("corrupt.ckpt"));
    let refusal = e(a);
    assert!(refusal.contains("--init") && refusal.contains("corrupt.ckpt"), "{refusal}");
}

#[test]
fn the_varied_curriculum_trains_and_resumes_like_the_fixed_one() {
    let (a, b) = (tmp("v1"), tmp("v2"));
    let args = TrainArgs {
        curriculum: Curriculum::Varied,
        max_agents: 4,
        min_side: 12,
        max_side: 16,
        credit: Credit::Difference,
        validation: Validation::Extended,
        epochs: 2,
        ..tiny(&a)
    };
    // Settings differ from epoch to epoch, and follow from the seed alone.
    let cfg = args.config();
    let base = args.base_field().unwrap();
    let s: Vec<(usize, usize)> =
        (0..6).map(|e| epoch_setting(&args, &base, &cfg, e)).map(|s| (s.cfg.agents, s.field.h())).collect();
    let again: Vec<(usize, usize)> =
        (0..6).map(|e| epoch_setting(&args, &base, &cfg, e)).map(|s| (s.cfg.agents, s.field.h())).collect();
    assert_eq!(s, again);
    assert!(s.iter().all(|&(n, side)| (2..=4).contains(&n) && (12..=16).contains(&side)), "{s:?}");
    assert!(s.windows(2).any(|w| w[0] != w[1]), "{s:?}");
    let one = run(&args).unwrap();
    let two = run(&TrainArgs { out: b.clone(), ..args.clone() }).unwrap();
    assert_eq!(one.net, two.net);
    assert!(one.best_score.is_finite());
    let _ = (std::fs::remove_dir_all(&a), std::fs::remove_dir_all(&b));
}

#[test]
fn dagger_trains_the_same_on_one_or_two_threads_and_fine_tunes_from_init() {
    let (a, b, c) = (tmp("d1"), tmp("d2"), tmp("d3"));
    let args = TrainArgs { algo: Algo::Dagger, ..tiny(&a) };
    let one = pool(1).install(|| run(&args)).unwrap();
    let two = pool(2).install(|| run(&TrainArgs { out: b.clone(), ..args.clone() })).unwrap();
    assert_eq!(one.net, two.net);
    let init = Mlp::init(&Mlp::shape(), &mut stream(9, Stream::Init));
    assert_ne!(Mlp::from_bytes(&one.net, "t").unwrap(), init, "imitation moved the weights");
    // Its data set is not checkpointed, so it does not resume.
    let resumed = TrainArgs { resume: Some(a.join("latest.ckpt")), out: c.clone(), ..args.clone() };
    assert!(format!("{:#}", run(&resumed).unwrap_err()).contains("--resume is not supported"));
    // REINFORCE fine-tuning from the imitation policy starts from its weights.
    let tune = TrainArgs { init: Some(a.join("final.bin")), epochs: 1, out: c.clone(), ..tiny(&c) };
    let tuned = run(&tune).unwrap();
    let start = Mlp::load(&a.join("final.bin")).unwrap();
    let after = Mlp::from_bytes(&tuned.net, "t").unwrap();
    assert_ne!(after, start);
    let moved: f32 =
        after.layers[0].w.iter().zip(start.layers[0].w.iter()).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max);
    assert!(moved < 0.01, "one Adam step of lr 3e-3 from the init weights, moved {moved}");
    let wrong = TrainArgs { init: Some(a.join("latest.ckpt")), ..tune.clone() };
    let refusal = format!("{:#}", run(&wrong).unwrap_err());
    assert!(refusal.contains("--init") && refusal.contains("latest.ckpt"), "{refusal}");
    let bad = TrainArgs { beta: 1.5, ..tune };
    assert!(format!("{:#}", run(&bad).unwrap_err()).contains("beta"));
    for d in [a, b, c] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn the_fingerprint_holds_every_flag_that_changes_an_epoch_and_no_other() {
    let base = tiny(&tmp("fp"));
    let f = base.fingerprint();
    let changed = |a: TrainArgs| a.fingerprint() != f;
    // Flags that change what an epoch computes, model numbers included.
    assert!(changed(TrainArgs { credit: Credit::Difference, ..base.clone() }));
    assert!(changed(TrainArgs { ridge_share: 0.25, ..base.clone() }));
    assert!(changed(TrainArgs { dagger_steps: 7, ..base.clone() }));
    assert!(changed(TrainArgs { eval_every: 3, ..base.clone() }));
    let mut radius = base.clone();
    radius.model.comm_radius += 1.0;
    assert!(changed(radius));
    // Flags that do not: a resumed run may extend its epochs, or write elsewhere.
    assert!(!changed(TrainArgs { epochs: base.epochs + 5, out: "elsewhere".into(), quiet: true, ..base.clone() }));
    let mut resumed = base.clone();
    resumed.resume = Some("x.ckpt".into());
    resumed.checkpoint_every = 7;
    resumed.data_dir = "elsewhere".into();
    assert!(!changed(resumed));
    // The refusal names what differs.
    let other = TrainArgs { lr: 0.5, ..base.clone() }.fingerprint();
    let d = super::checkpoint::differences(&f, &other);
    assert!(d.starts_with("lr: ") && d.ends_with(" -> 0.5") && !d.contains(';'), "{d}");
    let mut radius = base.clone();
    radius.model.comm_radius = 9.5;
    assert!(super::checkpoint::differences(&f, &radius.fingerprint()).contains("model.comm_radius: "));
    assert!(super::checkpoint::differences("lr=0.003 seed=1", &f).contains("earlier marlas train"));
}

#[test]
fn difference_credit_only_takes_away_and_is_individual_credit_for_a_lone_robot() {
    let net = Arc::new(Mlp::init(&Mlp::shape(), &mut stream(4, Stream::Init)));
    let field = field::mixture_of_gaussians(12, 12, 4, 3);
    let cfg = |agents| ModelConfig { agents, horizon: 40, history_len: 5, ..ModelConfig::default() };
    // Five robots from one corner on a small map: they cross each other's cells.
    let team = rollout::rollout(&net, &field, &cfg(5), &StartRule::Corner, 2, 0, 0);
    let (own, diff) = (credited(&team, Credit::Individual, 0.9), credited(&team, Credit::Difference, 0.9));
    let mut lowered = 0;
    for (o, d) in own.iter().flatten().zip(diff.iter().flatten()) {
        assert!(d <= o, "the counterfactual only subtracts: {d} > {o}");
        lowered += usize::from(d < o);
    }
    assert!(lowered > 0, "some cell a robot took was reached by a teammate later");
    // Its cells are the world's: each robot's first cell neighbours the corner.
    assert!(team.cells.iter().all(|c| c.len() == 40 && c[0] < 14));
    let alone = rollout::rollout(&net, &field, &cfg(1), &StartRule::Corner, 2, 0, 0);
    assert_eq!(credited(&alone, Credit::Difference, 0.9), alone.rewards);
}

/// The varied curriculum on 12-16 a side with up to `max_agents` robots, its model numbers and
/// base field.
fn small_varied(out: &std::path::Path, max_agents: usize) -> (TrainArgs, ModelConfig, Field) {
    let args = TrainArgs { curriculum: Curriculum::Varied, max_agents, min_side: 12, max_side: 16, ..tiny(out) };
    let (cfg, base) = (args.config(), args.base_field().unwrap());
    (args, cfg, base)
}

#[test]
fn a_ridge_share_trains_on_ridges_and_no_share_leaves_the_curriculum_as_it_was() {
    let d = tmp("ridges");
    let (args, cfg, base) = small_varied(&d, 4);
    let all = TrainArgs { ridge_share: 1.0, ..args.clone() };
    for e in 0..4 {
        let s = epoch_setting(&all, &base, &cfg, e);
        // The epoch's field seed is its stream's first draw; the arc count is 1-4.
        let seed: u64 = stream(all.seed, Stream::Rollout { epoch: e, index: u32::MAX }).random();
        let side = s.field.h();
        assert!((1..=4).any(|k| field::ridges(side, side, k, seed) == s.field), "epoch {e}: not a ridge field");
        // Team and side are drawn before the field: the same as without ridges.
        let before = epoch_setting(&args, &base, &cfg, e);
        assert_eq!((before.cfg.agents, before.field.h()), (s.cfg.agents, side));
    }
    let mut bad = args.clone();
    bad.ridge_share = f64::NAN;
    assert!(format!("{:#}", run(&bad).unwrap_err()).contains("ridge_share"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn without_ridges_the_varied_curriculum_draws_team_side_start_and_field_in_order() {
    let d = tmp("defaults");
    let (args, cfg, base) = small_varied(&d, 6);
    for e in 0..8 {
        // The varied curriculum's draws, in order (the shipped recipe depends on them).
        let mut rng = stream(args.seed, Stream::Rollout { epoch: e, index: u32::MAX });
        let s: u64 = rng.random();
        let agents = rng.random_range(2..=6usize);
        let side = rng.random_range(12..=16usize);
        let start = match rng.random_range(0..3u32) {
            0 => StartRule::Corner,
            1 if 2 * agents <= side => StartRule::Row,
            _ => StartRule::Random,
        };
        let field = if rng.random_range(0..4u32) == 0 {
            field::reaction_diffusion(side, side, s.max(1))
        } else {
            field::mixture_of_gaussians(side, side, rng.random_range(1..=12), s)
        };
        let got = epoch_setting(&args, &base, &cfg, e);
        assert_eq!((got.cfg.agents, got.start, got.field), (agents, start, field), "epoch {e}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
