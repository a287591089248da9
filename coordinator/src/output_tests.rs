//! The output folder: one run at a time, no stale results beside a new run, progress lines.

use super::*;

fn fresh(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("marlas-out-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.retain(|n| !n.starts_with('.'));
    v.sort();
    v
}

#[test]
fn a_second_writer_is_refused_at_once() {
    let dir = fresh("lock");
    let first = OutputDir::open(&dir).unwrap();
    let e = format!("{:#}", OutputDir::open(&dir).unwrap_err());
    assert!(e.contains("in use by another run") && e.contains(&std::process::id().to_string()), "{e}");
    assert!(check_free(&dir).is_err());
    first.commit().unwrap();
    check_free(&dir).unwrap();
    OutputDir::open(&dir).unwrap().commit().unwrap();
}

#[test]
fn a_failed_rerun_leaves_no_stale_results() {
    let dir = fresh("stale");
    let run = OutputDir::open(&dir).unwrap();
    assert_eq!(names(&dir), vec!["runtime.json"], "a run in progress says it has not finished");
    for f in ["summary.json", "run.png", "ticks.jsonl", "trajectories.csv"] {
        std::fs::write(run.path().join(f), "old").unwrap();
    }
    run.commit().unwrap();
    assert_eq!(names(&dir), vec!["run.png", "summary.json", "ticks.jsonl", "trajectories.csv"]);
    std::fs::write(dir.join("notes.txt"), "mine").unwrap();

    let again = OutputDir::open(&dir).unwrap();
    assert_eq!(names(&dir), vec!["notes.txt", "runtime.json"], "the old outputs go, the user's file stays");
    std::fs::write(again.path().join("ticks.jsonl"), "new").unwrap();
    std::fs::write(again.path().join("summary.json"), "half").unwrap();
    again.fail("robot 2 failed").unwrap();
    assert_eq!(names(&dir), vec!["notes.txt", "runtime.json", "ticks.jsonl"]);
    let status: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("runtime.json")).unwrap()).unwrap();
    assert_eq!(status["completed"], false);
    assert_eq!(status["aborted"], "robot 2 failed");
    assert_eq!(std::fs::read_to_string(dir.join("ticks.jsonl")).unwrap(), "new");

    // A run that writes its own runtime.json keeps it, failed or not.
    let third = OutputDir::open(&dir).unwrap();
    assert_eq!(names(&dir), vec!["notes.txt", "runtime.json"]);
    std::fs::write(third.path().join("runtime.json"), "{\"completed\": true}").unwrap();
    third.commit().unwrap();
    assert_eq!(std::fs::read_to_string(dir.join("runtime.json")).unwrap(), "{\"completed\": true}");
}

#[test]
fn a_folder_from_before_the_manifest_is_cleared_too() {
    let dir = fresh("legacy");
    std::fs::create_dir_all(&dir).unwrap();
    for f in ["summary.json", "run.png", "runtime.json"] {
        std::fs::write(dir.join(f), "old").unwrap();
    }
    let run = OutputDir::open(&dir).unwrap();
    assert_eq!(names(&dir), vec!["runtime.json"]);
    run.commit().unwrap();
    assert!(names(&dir).is_empty(), "{:?}", names(&dir));
}

#[test]
fn progress_lines_say_how_far_and_how_long() {
    let p = Progress::new("sim", 1000);
    assert_eq!(p.line(250, 30.0), "sim: tick 250/1000 (25.0 %), 30 s elapsed, about 1 min 30 s left");
    assert_eq!(clock(7322.0), "2 h 2 min");
}

/// Symbolic links planted in `dir` at `names`, each to its own file outside it holding "mine".
fn plant(dir: &Path, names: &[&str]) -> Vec<PathBuf> {
    let targets = dir.with_extension("targets");
    let _ = std::fs::remove_dir_all(&targets);
    std::fs::create_dir_all(&targets).unwrap();
    names
        .iter()
        .map(|n| {
            let t = targets.join(n.trim_start_matches('.'));
            std::fs::write(&t, "mine").unwrap();
            let _ = std::fs::remove_file(dir.join(n));
            std::os::unix::fs::symlink(&t, dir.join(n)).unwrap();
            t
        })
        .collect()
}

fn untouched(targets: &[PathBuf]) {
    for t in targets {
        assert_eq!(std::fs::read_to_string(t).unwrap(), "mine", "{} was written through a link", t.display());
    }
}

#[test]
fn a_folder_holding_links_is_refused_and_their_targets_are_untouched() {
    let names = [".marlas.lock", ".outputs", "ticks.jsonl", "summary.json", "runtime.json", "run.png"];
    for name in names {
        let dir = fresh(&format!("link{}", name.trim_start_matches('.')));
        std::fs::create_dir_all(&dir).unwrap();
        let targets = plant(&dir, &[name]);
        for e in [format!("{:#}", check_free(&dir).unwrap_err()), format!("{:#}", OutputDir::open(&dir).unwrap_err())] {
            assert!(e.contains("holds a symbolic link") && e.contains(name), "{name}: {e}");
        }
        untouched(&targets);
        assert!(std::fs::symlink_metadata(dir.join(name)).unwrap().file_type().is_symlink(), "the link stays");
    }
    // The folder itself as a link.
    let dir = fresh("linkdir");
    std::fs::create_dir_all(&dir).unwrap();
    let link = dir.with_extension("link");
    let _ = std::fs::remove_file(&link);
    std::os::unix::fs::symlink(&dir, &link).unwrap();
    let e = format!("{:#}", OutputDir::open(&link).unwrap_err());
    assert!(e.contains("is a symbolic link"), "{e}");
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none(), "nothing written into the folder it points to");
    std::fs::remove_file(&link).unwrap();
}

#[test]
fn links_planted_during_a_run_are_replaced_not_followed() {
    let dir = fresh("linklate");
    let run = OutputDir::open(&dir).unwrap();
    let names = ["ticks.jsonl", "summary.json", "trajectories.csv", "run.png", "runtime.json", "spec.toml"];
    let targets = plant(&dir, &names);
    let field = Field::new(3, 3, vec![0.5; 9]).unwrap();
    let cfg = marlas_shared::config::ModelConfig { agents: 1, horizon: 2, ..Default::default() };
    let plan = crate::plan::FailurePlan::default();
    let mut world = crate::world::World::new(crate::Truth::Static(field), cfg, vec![Cell::new(0, 0)], 1, plan);
    let mut log = TickLog::create(run.path()).unwrap();
    world.messages();
    log.write(&world.step(&[None])).unwrap();
    let summary = world.summary("t", "f");
    write_final(run.path(), &summary, world.field(), world.trajectories(), "t").unwrap();
    write_atomic(&run.path().join("spec.toml"), b"x = 1\n").unwrap();
    run.fail("stopped").unwrap();
    untouched(&targets);
    for n in ["ticks.jsonl", "runtime.json"] {
        assert!(std::fs::symlink_metadata(dir.join(n)).unwrap().is_file(), "{n} is a file of the run's own");
    }
    // A dangling link (or any name) where a new file goes makes the create fail.
    let gone = dir.join("gone");
    std::os::unix::fs::symlink(dir.with_extension("targets").join("nothing"), &gone).unwrap();
    assert!(create_new(&gone).is_err());
    assert!(!dir.with_extension("targets").join("nothing").exists());
}

#[test]
fn a_folder_at_the_lock_is_refused() {
    let dir = fresh("lockdir");
    std::fs::create_dir_all(dir.join(LOCK)).unwrap();
    let e = format!("{:#}", OutputDir::open(&dir).unwrap_err());
    assert!(e.contains(".marlas.lock"), "{e}");
    assert!(check_free(&dir).is_err());
}
