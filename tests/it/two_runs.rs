//! Two runs at once on one host, with the same configuration and the two coordinators' routers
//! linked, so every message of one run reaches the other's network: the run names keep them
//! apart and each equals `marlas sim`.

use std::process::Stdio;
use std::time::Duration;

use crate::support::*;

#[test]
fn two_runs_on_linked_routers_never_hear_each_other() {
    let flags = ["--agents", "3", "--horizon", "80"];
    let dir = out_dir("tworuns");
    sim(&flags, &dir.join("sim"));
    let (pa, pb) = (free_port(), free_port());
    let (ea, eb) = (format!("tcp/127.0.0.1:{pa}"), format!("tcp/127.0.0.1:{pb}"));
    let runs = [
        (run_name("alpha"), ea.clone(), None, dir.join("alpha")),
        (run_name("beta"), eb.clone(), Some(ea.clone()), dir.join("beta")),
    ];
    let mut procs = Procs(Vec::new());
    for (name, listen, connect, out) in &runs {
        let mut c = bin("marlas-coordinator");
        c.args(flags).args(["--run", name, "--listen", listen]).arg("--out").arg(out).stdout(Stdio::null());
        if let Some(other) = connect {
            c.args(["--connect", other]);
        }
        procs.0.push(c.spawn().unwrap());
    }
    for (name, listen, _, _) in &runs {
        for i in 0..3 {
            procs.0.push(
                bin("marlas-agent").args(["--id", &i.to_string(), "--run", name, "--connect", listen]).spawn().unwrap(),
            );
        }
    }
    let (a, b) = procs.0.split_at_mut(1);
    let finished = wait_for(Duration::from_secs(60), || {
        matches!(a[0].try_wait(), Ok(Some(_))) && matches!(b[0].try_wait(), Ok(Some(_)))
    });
    assert!(finished, "the runs did not finish");
    for (name, _, _, out) in &runs {
        assert_same_files(&dir.join("sim"), out, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
        let rt = json(&out.join("runtime.json"));
        assert_eq!(rt["dropped"], serde_json::json!({}), "{name} heard something foreign");
    }
}
