//! Smoke test of the experiment command: a quick run of a cheap experiment writes every file, with
//! one row per trial, and `all`'s report links what exists.

use super::*;

fn args(name: &str, out: &Path) -> ExperimentArgs {
    ExperimentArgs {
        name: <Experiment as clap::ValueEnum>::from_str(name, false).unwrap(),
        trials: 2,
        out: out.to_path_buf(),
        quick: true,
        data_dir: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data")),
        policy: None,
        independent_policy: None,
        distributed: false,
        distributed_trials: 2,
        fields: Vec::new(),
        start: "corner".into(),
    }
}

/// `team-size --start`: the paper's corner puts every robot in one cell; random spreads them
/// over distinct cells that change with the trial's seed.
#[test]
fn team_size_starts_where_it_is_told() {
    let out = tmp("ts");
    let mut a = args("team-size", &out);
    a.quick = false;
    let starts = |a: &ExperimentArgs, seed: u64| -> Vec<Vec<marlas_shared::Cell>> {
        let ctx = Ctx {
            args: a,
            marlas: Controller::from_name("marlas", None).unwrap(),
            independent: Controller::from_name("independent", None).unwrap(),
        };
        let (methods, settings) = plan(&ctx, "team-size").unwrap();
        settings
            .iter()
            .map(|s| marlas_coordinator::scenario::Scenario::from_args(&s.trial_run(&methods[0], seed)).unwrap().starts)
            .collect()
    };
    let corner = starts(&a, 0);
    assert_eq!(corner.iter().map(Vec::len).collect::<Vec<_>>(), [2, 5, 10, 15, 20]);
    assert!(corner.iter().flatten().all(|&c| c == marlas_shared::Cell::new(0, 0)), "{corner:?}");
    a.start = "random".into();
    let (random, other) = (starts(&a, 0), starts(&a, 1));
    for (cells, again) in random.iter().zip(&other) {
        let mut distinct = cells.clone();
        distinct.sort_by_key(|c| (c.row, c.col));
        distinct.dedup();
        assert_eq!(distinct.len(), cells.len(), "{cells:?}");
        assert_ne!(cells, again, "the same random starts for two seeds");
    }
    assert_eq!(random.iter().map(Vec::len).collect::<Vec<_>>(), [2, 5, 10, 15, 20]);
    // Where it does not apply, the flag is refused rather than ignored.
    let mut bad = args("radius", &out.join("r"));
    bad.start = "random".into();
    assert!(run(&bad).unwrap_err().to_string().contains("--start applies to the team-size experiment"));
}

/// `compare --field`: a user's own files (one not in shared/data, one GeoTIFF with nodata) in
/// place of the four test fields, and the flag refused where it does not apply.
#[test]
fn quick_compare_on_a_users_own_fields() {
    let out = tmp("cmpf");
    std::fs::create_dir_all(&out).unwrap();
    let mine = out.join("mine.csv");
    let rows: Vec<String> =
        (0..12).map(|r| (0..12).map(|c| ((r * c) % 7).to_string()).collect::<Vec<_>>().join(",")).collect();
    std::fs::write(&mine, rows.join("\n") + "\n").unwrap();
    let mut a = args("compare", &out.join("run"));
    a.trials = 1;
    a.fields = vec![mine, a.data_dir.join("lux_elev_wgs84.tif")];
    run(&a).unwrap();
    let results = std::fs::read_to_string(out.join("run/results.csv")).unwrap();
    for label in ["mine", "lux_elev_wgs84"] {
        assert!(
            results.lines().any(|l| l.contains(&format!(",{label},")) || l.starts_with(&format!("{label},"))),
            "{label}: {results}"
        );
    }
    assert!(!results.contains("cshape"), "the built-in fields are replaced");
    let table = std::fs::read_to_string(out.join("run/table.md")).unwrap();
    assert!(table.contains("compare: every method on mine, lux_elev_wgs84"), "{table}");
    let mut bad = args("radius", &out.join("r"));
    bad.fields = vec![out.join("mine.csv")];
    assert!(run(&bad).unwrap_err().to_string().contains("--field applies to the compare experiment"));
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-exp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn quick_robot_failure_writes_every_file() {
    let out = tmp("rf");
    run(&args("robot-failure", &out)).unwrap();
    for f in ["results.csv", "table.md", "curves.csv", "robot_failure_team.png", "robot_failure_survivor.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    // 3 methods x 2 settings x 2 trials, plus the header.
    assert_eq!(csv.lines().count(), 1 + 3 * 2 * 2);
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| robots 1+2 fail | darp | 2 |"), "{table}");
    // Failed robots show in every failure row, and no trial beats its bound.
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[16], if f[1] == "no failure" { "0" } else { "2" }, "{line}");
        assert!(f[7].parse::<f64>().unwrap() <= 1.0, "{line}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn unknown_names_are_refused_clearly() {
    use clap::Parser;
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: ExperimentArgs,
    }
    let e = Cli::try_parse_from(["marlas-experiment", "nope"]).err().expect("refused").to_string();
    assert!(e.contains("invalid value 'nope'") && e.contains("team-size") && e.contains("all"), "{e}");
    let ok = Cli::try_parse_from(["marlas-experiment", "comm-failure"]).expect("parses").args;
    assert_eq!(ok.name.names(), ["comm-failure"]);
    assert_eq!(Experiment::All.names(), NAMES);
}

/// `--distributed` runs every trial of every experiment (full and quick) as `marlas run` with
/// exactly the trial's run (the same `RunArgs` the in-process trial resolves), which resolves.
#[cfg(feature = "net")]
#[test]
fn every_trial_runs_as_processes_with_the_same_run() {
    let out = tmp("flags");
    for quick in [true, false] {
        let mut a = args("all", &out);
        a.quick = quick;
        a.policy = Some(PathBuf::from("/custom/marlas.bin"));
        let ctx = Ctx {
            args: &a,
            marlas: Controller::from_name("marlas", None).unwrap(),
            independent: Controller::from_name("independent", None).unwrap(),
        };
        for name in NAMES {
            let (methods, settings) = plan(&ctx, name).unwrap();
            for s in &settings {
                for m in methods.iter().filter(|m| matches!(m, Method::Brain { .. })) {
                    for seed in [0, 3] {
                        let r = distributed::run_args(&ctx, s, m, seed, &out)
                            .unwrap_or_else(|e| panic!("{name} / {} / {}: {e:#}", s.label, m.label()));
                        assert_eq!(r.run, s.trial_run(m, seed), "{name} / {}", s.label);
                        assert_eq!(r.run.seed, seed);
                        marlas_coordinator::scenario::Scenario::from_args(&r.run)
                            .unwrap_or_else(|e| panic!("{name} / {}: {e}", s.label));
                        let policy = r.robots.policy.as_ref().map(|p| p.display().to_string());
                        let want = (m.label() == "marlas" || m.label() == "marlas-l2")
                            .then(|| "/custom/marlas.bin".to_string());
                        assert_eq!(policy, want, "{name} / {}", m.label());
                    }
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}
