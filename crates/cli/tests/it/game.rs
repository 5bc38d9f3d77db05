//! `playsafe play` as a process (issue 8): the printed URL serves the page and the game; a
//! server killed with SIGKILL mid-episode loses at most that episode and leaves its dataset
//! readable (with `--recover`); a restarted server finishes that file and records into a new
//! one; Ctrl-C (SIGINT) finishes the files.

use crate::common::repo;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio_tungstenite::tungstenite::Message;

/// Starts `playsafe [global…] play --scenario rigid-object --bind 127.0.0.1:0 --countdown 0
/// [extra…]` in `cwd`; returns the child, its address (from the first line it prints) and a
/// thread collecting the rest of its standard output (draining it: a closed pipe would kill
/// the server at its next line).
fn start_play(
    global: &[&std::ffi::OsStr],
    extra: &[&std::ffi::OsStr],
    cwd: &Path,
) -> (Child, String, std::thread::JoinHandle<String>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_playsafe"))
        .args(global)
        .args([
            "play",
            "--scenario",
            "rigid-object",
            "--bind",
            "127.0.0.1:0",
            "--countdown",
            "0",
        ])
        .args(extra)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    out.read_line(&mut line).unwrap();
    let rest = std::thread::spawn(move || {
        let (mut all, mut l) = (String::new(), String::new());
        while out.read_line(&mut l).map(|n| n > 0).unwrap_or(false) {
            all += &l;
            l.clear();
        }
        all
    });
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|s| s.split('/').next())
        .unwrap_or_else(|| panic!("no URL in {line:?}"))
        .to_string();
    (child, addr, rest)
}

/// `playsafe play` at 25× real time recording into `dataset`; the child and its address.
fn spawn_server(dataset: &Path) -> (Child, String) {
    let (speed, flag) = (
        std::ffi::OsStr::new("25"),
        std::ffi::OsStr::new("--dataset"),
    );
    let (child, addr, _) = start_play(
        &[],
        &["--speed".as_ref(), speed, flag, dataset.as_os_str()],
        &repo(),
    );
    (child, addr)
}

/// Sends SIGINT (Ctrl-C) to `child`.
fn sigint(child: &Child) {
    assert!(Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// `GET path` from the server at `addr` (blocking, `Connection: close`): the whole response.
fn get(addr: &str, path: &str) -> String {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut body = String::new();
    s.read_to_string(&mut body).unwrap();
    body
}

/// Connects the way the page does: the page's token, the page's Origin.
async fn human(addr: &str) -> Ws {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let page = tokio::task::spawn_blocking({
        let addr = addr.to_string();
        move || get(&addr, "/")
    })
    .await
    .unwrap();
    let token = playsafe_game::access::page_token_of(&page)
        .expect("the page carries its token")
        .to_string();
    let mut req = format!("ws://{addr}/ws?token={token}")
        .into_client_request()
        .unwrap();
    req.headers_mut()
        .insert("origin", format!("http://{addr}").parse().unwrap());
    tokio_tungstenite::connect_async(req).await.unwrap().0
}

async fn next(ws: &mut Ws) -> Value {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .expect("server silent")
            .expect("open")
            .expect("frame");
        if let Message::Text(t) = m {
            return serde_json::from_str(&t).unwrap();
        }
    }
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::Text(v.to_string().into())).await.unwrap();
}

/// Plays until `stop_after` states of the episode, or to its end (`None`); steers to the goal.
async fn play(ws: &mut Ws, stop_after: Option<u64>) -> Option<String> {
    send(ws, json!({"type": "start"})).await;
    loop {
        let m = next(ws).await;
        match m["type"].as_str() {
            Some("state") => {
                let x: Vec<f64> = serde_json::from_value(m["x"].clone()).unwrap();
                let v_des = [(2.0 - x[0]).clamp(-0.5, 0.5), (0.0 - x[2]).clamp(-0.5, 0.5)];
                let c = [2.0 * (v_des[0] - x[1]), 2.0 * (v_des[1] - x[3])];
                send(ws, json!({"type": "input", "command": c})).await;
                if stop_after.is_some_and(|n| m["k"].as_u64() == Some(n)) {
                    return None;
                }
            }
            Some("end") => return m["outcome"].as_str().map(str::to_string),
            _ => {}
        }
    }
}

fn mcaps(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn the_page_is_served_and_a_killed_server_loses_at_most_one_episode() {
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (mut child, addr) = spawn_server(dir.path());
    rt.block_on(async {
        // The page.
        let page = tokio::task::spawn_blocking({
            let addr = addr.clone();
            move || get(&addr, "/")
        })
        .await
        .unwrap();
        assert!(
            page.starts_with("HTTP/1.1 200"),
            "{}",
            &page[..page.len().min(200)]
        );
        assert!(page.contains("<canvas"), "the page draws on a canvas");

        let mut ws = human(&addr).await;
        send(
            &mut ws,
            json!({"type": "hello", "name": "crash-test", "kind": "human"}),
        )
        .await;
        assert_eq!(next(&mut ws).await["type"], "welcome");
        assert_eq!(play(&mut ws, None).await.as_deref(), Some("goal"));
        // Mid-way through the second episode the server is killed.
        play(&mut ws, Some(30)).await;
    });
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let human_dir = dir.path().join("human");
    let files = mcaps(&human_dir);
    assert_eq!(files.len(), 1);
    let strict = playsafe_dataset::read_file(&files[0]);
    assert!(strict.is_err(), "no footer after SIGKILL");
    let recovered = playsafe_dataset::read_file_with(
        &files[0],
        &playsafe_dataset::ReadOptions {
            recover: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        recovered.episodes.len(),
        1,
        "only the running episode is lost"
    );
    assert_eq!(recovered.episodes[0].start.source_name, "crash-test");

    // A restarted server records into a new file; SIGINT finishes it.
    let (mut child, addr) = spawn_server(dir.path());
    rt.block_on(async {
        let mut ws = human(&addr).await;
        send(&mut ws, json!({"type": "hello", "kind": "human"})).await;
        next(&mut ws).await;
        assert_eq!(play(&mut ws, None).await.as_deref(), Some("goal"));
        ws.close(None).await.unwrap();
    });
    sigint(&child);
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
    let files = mcaps(&human_dir);
    assert_eq!(files.len(), 2);
    // The restarted server finished the crashed file (its complete episode kept), and SIGINT
    // finished the new one: both read strictly, so `playsafe certify` takes the folder.
    let finished: Vec<_> = files
        .iter()
        .map(|f| playsafe_dataset::read_file(f).unwrap())
        .collect();
    assert_eq!(finished[0].episodes.len(), 1);
    assert_eq!(finished[0].episodes[0].start.source_name, "crash-test");
    assert_eq!(finished[1].episodes.len(), 1);
}

/// Issue 19: Ctrl-C (SIGINT) with players mid-episode records each running episode as
/// aborted, tells the players the server is stopping (1001), and exits within 2 s.
#[test]
fn sigint_records_running_episodes_as_aborted_and_exits_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (mut child, addr, lines) = start_play(
        &[],
        &["--dataset".as_ref(), dir.path().as_os_str()],
        &repo(),
    );
    let players = rt.block_on(async {
        let mut players = Vec::new();
        for p in 0..5 {
            let mut ws = human(&addr).await;
            send(&mut ws, json!({"type": "hello", "name": format!("p{p}")})).await;
            assert_eq!(next(&mut ws).await["type"], "welcome");
            send(&mut ws, json!({"type": "start"})).await;
            send(&mut ws, json!({"type": "input", "command": [0.3, 0.1]})).await;
            players.push(ws);
        }
        for ws in &mut players {
            while next(ws).await["k"].as_u64().unwrap_or(0) < 10 {}
        }
        players
    });
    let t = std::time::Instant::now();
    sigint(&child);
    let status = child.wait().unwrap();
    let took = t.elapsed();
    assert!(status.success(), "{status:?}");
    eprintln!("SIGINT to exit with 5 players mid-episode: {took:?}");
    assert!(took < Duration::from_secs(2), "exit took {took:?}");
    let codes = rt.block_on(async {
        let mut codes = Vec::new();
        for mut ws in players {
            let code = loop {
                match ws.next().await {
                    Some(Ok(Message::Close(f))) => break f.map(|f| u16::from(f.code)),
                    None | Some(Err(_)) => break None,
                    _ => {}
                }
            };
            codes.push(code);
        }
        codes
    });
    assert!(codes.iter().all(|c| *c == Some(1001)), "{codes:?}");
    let printed = lines.join().unwrap();
    assert!(printed.contains("5 episode(s) recorded"), "{printed}");
    let files = mcaps(&dir.path().join("human"));
    assert_eq!(files.len(), 1);
    let ds = playsafe_dataset::read_file(&files[0]).unwrap();
    assert_eq!(ds.episodes.len(), 5);
    assert!(ds
        .episodes
        .iter()
        .all(|e| e.end.outcome == playsafe_dataset::Outcome::Aborted));
}

/// The live certificate (`--cert-out`) of a server stopped with Ctrl-C is bound to the
/// finished recordings: `playsafe check --strict` compares every cited episode and the files'
/// SHA-256 (the footer written at shutdown changes the hash the live certificate first cited).
#[test]
fn the_live_certificate_checks_against_the_finished_recordings() {
    let root = tempfile::tempdir().unwrap();
    let datasets = root.path().join("datasets");
    std::fs::create_dir_all(datasets.join("rigid-object")).unwrap();
    std::fs::copy(
        repo().join("datasets/rigid-object/scenario.toml"),
        datasets.join("rigid-object/scenario.toml"),
    )
    .unwrap();
    let cert = root.path().join("live.cert.json");
    let (mut child, addr, _) = start_play(
        &["--datasets".as_ref(), datasets.as_os_str()],
        &[
            "--speed".as_ref(),
            "25".as_ref(),
            "--cert-out".as_ref(),
            cert.as_os_str(),
        ],
        root.path(),
    );
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let mut ws = human(&addr).await;
        send(&mut ws, json!({"type": "hello", "name": "bound"})).await;
        assert_eq!(next(&mut ws).await["type"], "welcome");
        assert_eq!(play(&mut ws, None).await.as_deref(), Some("goal"));
        // The live certificate arrives after the certification.
        while next(&mut ws).await["type"] != "coverage" {}
    });
    assert!(cert.is_file(), "the live certificate was written");
    sigint(&child);
    assert!(child.wait().unwrap().success());
    let o = Command::new(env!("CARGO_BIN_EXE_playsafe"))
        .arg("--datasets")
        .arg(&datasets)
        .args(["check", "--strict"])
        .arg(&cert)
        .current_dir(root.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("valid") && text.contains("provenance checked"),
        "{text}"
    );
}
