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
