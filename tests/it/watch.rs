//! `marlas watch` against real runs: it follows an authenticated `marlas run` to its last tick
//! with the `watch` credentials the launcher wrote and exits 0; it gives up within its timeout
//! when there is nothing to watch; and the `watch` user can publish nothing at the router.

use std::process::Stdio;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use marlas_shared::auth::{self, Credentials};
use marlas_shared::net::{self, Member};
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};
use marlas_shared::protocol::encode;

use crate::support::*;

#[test]
fn watch_follows_a_run_to_its_end_and_exits_0() {
    let dir = out_dir("watch");
    let name = run_name("watch");
    let port = free_port().to_string();
    let horizon = 400;
    let flags =
        ["--agents", "3", "--size", "14x14", "--horizon", "400", "--seed", "5", "--name", &name, "--port", &port];
    let mut procs = Procs(vec![spawn_run(&flags, &dir)]);
    let creds = dir.join("watch.credentials");
    assert!(wait_for(Duration::from_secs(20), || creds.is_file()), "marlas run wrote no watch.credentials");
    let ep = format!("tcp/127.0.0.1:{port}");
    // Frames go to a file: a pipe nobody reads until the end would fill and block the watcher.
    let frames = dir.join("frames.txt");
    let watcher = bin("marlas")
        .args(["watch", "--run", &name, "--connect", &ep, "--dump", "--size", "24x100", "--timeout-ms", "20000"])
        .arg("--credentials")
        .arg(&creds)
        .stdout(std::fs::File::create(&frames).unwrap())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    procs.0.push(watcher);
    let done = wait_for(Duration::from_secs(90), || matches!(procs.0[1].try_wait(), Ok(Some(_))));
    assert!(done, "marlas watch did not end within 90 s of the run's start");
    let watched = procs.0.remove(1).wait_with_output().unwrap();
    assert!(watched.status.success(), "marlas watch failed: {}", String::from_utf8_lossy(&watched.stderr));
    let text = std::fs::read_to_string(&frames).unwrap();
    let ticks: Vec<u32> =
        text.lines().filter_map(|l| l.strip_prefix("--- frame ")?.split_once(" tick ")?.1.parse().ok()).collect();
    assert!(!ticks.is_empty(), "no frame:\n{text}");
    assert!(ticks.windows(2).all(|w| w[0] < w[1]), "ticks out of order: {ticks:?}");
    assert_eq!(*ticks.last().unwrap(), horizon - 1, "the last frame is not the run's last tick");
    let last = text.rsplit("--- frame ").next().unwrap();
    assert!(last.contains(&format!("tick {horizon}/{horizon} ENDED")), "{last}");
    assert!(last.contains("active 3/3") && last.contains("links:"), "{last}");
    let run = procs.0.remove(0).wait_with_output().expect("marlas run ends");
    assert!(run.status.success(), "marlas run failed: {}", String::from_utf8_lossy(&run.stderr));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("watch this run: marlas watch --run"), "the launcher did not say how to watch: {err}");
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&creds).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let line = std::fs::read_to_string(&creds).unwrap();
    assert!(line.starts_with("watch:") && line.lines().count() == 1, "only the watch user's line");
}

#[test]
fn watch_gives_up_when_nothing_arrives() {
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![
        bin("marlas-coordinator")
            .args(["--run", &run_name("watchless"), "--listen", &ep, "--agents", "2"])
            .arg("--out")
            .arg(out_dir("watchless"))
            .env_remove(auth::ENV)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    ]);
    let mut w = bin("marlas");
    w.args(["watch", "--run", &run_name("watchless"), "--connect", &ep, "--dump", "--timeout-ms", "1500"])
        .env_remove(auth::ENV)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    procs.0.push(w.spawn().unwrap());
    assert!(
        wait_for(Duration::from_secs(20), || matches!(procs.0[1].try_wait(), Ok(Some(_)))),
        "watch did not give up"
    );
    let out = procs.0.remove(1).wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nothing from run") && err.contains("1500 ms"), "{err}");
}

#[test]
fn the_watch_user_can_publish_nothing() {
    let creds = Credentials::generate(4).unwrap();
    let dir = out_dir("watchacl");
    let name = run_name("watchacl");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let _procs = Procs(vec![
        bin("marlas-coordinator")
            .args(["--agents", "4", "--horizon", "1000000", "--run", &name, "--listen", &ep])
            .arg("--out")
            .arg(&dir)
            .env(auth::ENV, creds.to_text())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    ]);
    let login = |user: &str| (user.to_string(), creds.password(user).unwrap().to_string());
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let (ur, pr) = login(&auth::robot_user(3));
        let robot3 = session_as(&ep, Some((&ur, &pr)), 20_000).await.expect("robot 3 connects");
        let (ul, pl) = login(auth::LAUNCHER);
        let launcher = session_as(&ep, Some((&ul, &pl)), 5000).await.expect("the launcher connects");
        let (uw, pw) = login(auth::WATCH);
        let watch = session_as(&ep, Some((&uw, &pw)), 5000).await.expect("the watch user connects");
        let got = Arc::new(Mutex::new(Vec::<String>::new()));
        let mut subs = Vec::new();
        for (s, key) in [(&robot3, net::world_to(&name, 3)), (&launcher, net::metrics(&name))] {
            let g = got.clone();
            subs.push(
                s.declare_subscriber(key)
                    .callback(move |x| g.lock().unwrap().push(x.key_expr().to_string()))
                    .await
                    .unwrap(),
            );
        }
        let (tokens, _alive) = tokens_declared(&robot3, &name).await;
        let _fake = watch.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        for _ in 0..20 {
            watch.put(net::world_to(&name, 3), encode(&WorldMsg::Stop(StopReason::Aborted))).await.unwrap();
            watch.put(net::history(&name, 1), vec![1, 2, 3]).await.unwrap();
            watch.put(net::act(&name, 3), encode(&AgentMsg::Ready { robot: 3, build: 0 })).await.unwrap();
            watch.put(net::metrics(&name), br#"{"tick": 5}"#.to_vec()).await.unwrap();
            watch.put(net::view(&name), vec![0, 0]).await.unwrap();
            tokio::time::sleep(Duration::from_millis(30)).await;
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(*got.lock().unwrap(), Vec::<String>::new(), "a put of the watch user was delivered");
        assert_eq!(*tokens.lock().unwrap(), vec![net::alive(&name, Member::World)], "the watch user declared a token");
    });
    let report = dir.join("runtime.json");
    let text = std::fs::read_to_string(&report).unwrap_or_default();
    assert!(!text.contains("act_before_start") && !text.contains("history_out_of_tick"), "{text}");
}
