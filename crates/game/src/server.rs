//! The game server (issue 8): axum + tokio, one WebSocket per player (`PROTOCOL.md`), one
//! authoritative [`Session`] per player stepped at the scenario's `h` (real time, or `speed`
//! times faster), every episode recorded and flushed when it ends, finished episodes certified
//! live in a blocking worker and the coverage broadcast to every player.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::State;
use axum::response::{Html, IntoResponse};
use axum::routing::get;
use axum::Router;
use playsafe_certify::format::{sha256_hex, CertSource};
use playsafe_dataset::{DatasetWriter, Episode, FileMeta, SourceKind};
use playsafe_plants::Scenario;
use rand::{Rng, SeedableRng};
use tokio::sync::broadcast;
use tokio::time::Instant;

use crate::live::Live;
use crate::protocol::{parse_client, ClientMsg, PlayerKind, ServerMsg, MAX_CLIENT_FRAME};
use crate::session::{Ending, Session};

/// The page, embedded in the binary (no build step, no external resources).
pub const INDEX_HTML: &str = include_str!("../assets/index.html");

/// What a game server serves.
#[derive(Clone, Debug)]
pub struct GameConfig {
    /// The scenario played.
    pub scenario: Scenario,
    /// Where recordings go: `<dataset_dir>/human/` and `<dataset_dir>/operator-model/`.
    pub dataset_dir: PathBuf,
    /// Where the live certificate is rewritten after each certification (none: not written).
    pub cert_out: Option<PathBuf>,
    /// The dataset root (DESIGN.md §4.1): the live certificate names each recording relative
    /// to it, as `playsafe certify` would (`playsafe_certify::format::source_file`).
    pub data_root: PathBuf,
    /// Simulation speed relative to real time (1: one step `h` per `h` seconds).
    pub speed: f64,
    /// The human command's cap, a fraction of the input bound.
    pub cap: f64,
    /// Countdown before an episode's first step, in (real, unscaled) seconds.
    pub countdown: f64,
}

/// One open dataset file per source kind.
struct Recorder {
    path: PathBuf,
    writer: DatasetWriter<std::io::BufWriter<std::fs::File>>,
}

/// The shared state of a running game.
pub struct Game {
    config: GameConfig,
    live: Mutex<Live>,
    recorders: Mutex<HashMap<SourceKind, Recorder>>,
    next_episode: AtomicU64,
    next_player: AtomicU64,
    events: broadcast::Sender<Arc<String>>,
    rng: Mutex<rand_chacha::ChaCha8Rng>,
}

impl Game {
    /// A game; nothing is written until the first episode ends.
    pub fn new(config: GameConfig) -> Arc<Self> {
        let (events, _) = broadcast::channel(256);
        Arc::new(Self {
            live: Mutex::new(Live::new(config.scenario.clone(), config.cert_out.clone())),
            config,
            recorders: Mutex::new(HashMap::new()),
            next_episode: AtomicU64::new(0),
            next_player: AtomicU64::new(1),
            events,
            rng: Mutex::new(rand_chacha::ChaCha8Rng::seed_from_u64(0)),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &GameConfig {
        &self.config
    }

    /// Finishes every open dataset file (footer and index): call on shutdown.
    pub fn finish(&self) -> Vec<PathBuf> {
        let mut recs = self.recorders.lock().unwrap_or_else(|e| e.into_inner());
        let mut out = Vec::new();
        for (_, r) in recs.drain() {
            if let Err(e) = r.writer.finish() {
                eprintln!("{}: could not finish: {e}", r.path.display());
            }
            out.push(r.path);
        }
        out
    }

    /// Records one episode (flushed to the OS when this returns) and returns the file.
    fn record(&self, kind: SourceKind, episode: Episode) -> Result<(PathBuf, CertSource), String> {
        let mut recs = self.recorders.lock().unwrap_or_else(|e| e.into_inner());
        let rec = match recs.entry(kind) {
            std::collections::hash_map::Entry::Occupied(o) => o.into_mut(),
            std::collections::hash_map::Entry::Vacant(v) => {
                let dir = self.config.dataset_dir.join(kind.to_string());
                std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
                let stamp = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_millis())
                    .unwrap_or(0);
                let path = dir.join(format!("play-{stamp}-{}.mcap", std::process::id()));
                let meta = FileMeta {
                    scenario_name: self.config.scenario.name.clone(),
                    scenario_toml: self.config.scenario.source_text.clone(),
                    program: "playsafe play".into(),
                    version: env!("CARGO_PKG_VERSION").into(),
                };
                // A new file written in place (never replacing one), each episode readable
                // as soon as it is recorded.
                let writer = DatasetWriter::create_new(&path, &meta).map_err(|e| e.to_string())?;
                v.insert(Recorder { path, writer })
            }
        };
        rec.writer
            .write_episode(&episode)
            .map_err(|e| e.to_string())?;
        let bytes = std::fs::read(&rec.path).map_err(|e| format!("{}: {e}", rec.path.display()))?;
        let source = CertSource {
            // Relative to the dataset root (DESIGN.md §4.1; `playsafe play` refuses a
            // recording folder outside it when it writes a live certificate).
            file: playsafe_certify::format::source_file(&rec.path, &self.config.data_root)
                .unwrap_or_else(|_| rec.path.clone())
                .display()
                .to_string(),
            sha256: sha256_hex(&bytes),
            episode: episode.id(),
            kind: kind.to_string(),
            name: episode.start.source_name.clone(),
        };
        Ok((rec.path.clone(), source))
    }

    fn next_offset(&self) -> Vec<f64> {
        let live = self.live.lock().unwrap_or_else(|e| e.into_inner());
        let s = live.scenario().clone();
        live.next_offset(|| {
            // Init is covered: keep playing from random Init states.
            let mut rng = self.rng.lock().unwrap_or_else(|e| e.into_inner());
            let c = s.init.center();
            loop {
                let d: Vec<f64> = c.iter().map(|v| v + rng.gen_range(-1.0..=1.0)).collect();
                if s.init.contains(&d) {
                    return d;
                }
                let shrink: Vec<f64> = c.iter().zip(&d).map(|(a, b)| a + 0.1 * (b - a)).collect();
                if s.init.contains(&shrink) {
                    return shrink;
                }
            }
        })
    }

    fn broadcast(&self, msg: &ServerMsg) {
        if let Ok(text) = serde_json::to_string(msg) {
            let _ = self.events.send(Arc::new(text));
        }
    }
}

/// The router: `GET /` (the page) and `GET /ws` (the game).
pub fn router(game: Arc<Game>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/ws", get(ws_upgrade))
        .with_state(game)
}

async fn index() -> impl IntoResponse {
    Html(INDEX_HTML)
}

async fn ws_upgrade(ws: WebSocketUpgrade, State(game): State<Arc<Game>>) -> impl IntoResponse {
    // Frames a little above the protocol's limit still arrive, so that the connection can be
    // closed with a reason; far larger ones are cut by the WebSocket layer.
    ws.max_message_size(16 * MAX_CLIENT_FRAME)
        .max_frame_size(16 * MAX_CLIENT_FRAME)
        .on_upgrade(move |socket| connection(socket, game))
}

/// Serves `game` on `listener` until `shutdown` resolves, then finishes the dataset files.
pub async fn serve(
    listener: tokio::net::TcpListener,
    game: Arc<Game>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<Vec<PathBuf>> {
    use axum::serve::ListenerExt;
    // One small frame per step: without TCP_NODELAY, Nagle's algorithm holds states back
    // behind unacknowledged inputs (~40 ms stalls, bursts at high speed).
    let listener = listener.tap_io(|tcp| {
        let _ = tcp.set_nodelay(true);
    });
    axum::serve(listener, router(game.clone()))
        .with_graceful_shutdown(shutdown)
        .await?;
    Ok(game.finish())
}

async fn send(socket: &mut WebSocket, msg: &ServerMsg) -> bool {
    match serde_json::to_string(msg) {
        Ok(text) => socket.send(Message::Text(text.into())).await.is_ok(),
        Err(_) => false,
    }
}

async fn close(socket: &mut WebSocket, code: u16, reason: &str) {
    let _ = send(
        socket,
        &ServerMsg::Error {
            message: reason.to_string(),
        },
    )
    .await;
    let reason: String = reason.chars().take(100).collect();
    let _ = socket
        .send(Message::Close(Some(CloseFrame {
            code,
            reason: reason.into(),
        })))
        .await;
}

struct Running {
    id: u64,
    session: Session,
    next: Instant,
}

struct Player {
    id: u64,
    kind: PlayerKind,
    name: String,
    assist: bool,
}

fn source_kind(k: PlayerKind) -> SourceKind {
    match k {
        PlayerKind::Human => SourceKind::Human,
        PlayerKind::OperatorModel => SourceKind::OperatorModel,
    }
}

fn outcome_name(o: playsafe_dataset::Outcome) -> String {
    serde_json::to_value(o)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{o:?}").to_lowercase())
}

/// Records the finished episode (blocking worker), tells the player, and certifies it live in
/// another worker that broadcasts the result.
async fn finish_episode(
    socket: &mut WebSocket,
    game: &Arc<Game>,
    player: &Player,
    run: Running,
    aborted: bool,
) -> bool {
    let g = game.clone();
    let (kind, name) = (source_kind(player.kind), player.name.clone());
    let steps = run.session.steps() as u64;
    let h = game.config.scenario.h;
    let id = run.id;
    let recorded = tokio::task::spawn_blocking(move || {
        let episode = run.session.record(id, kind, &name, aborted);
        let outcome = outcome_name(episode.end.outcome);
        g.record(kind, episode.clone())
            .map(|(path, source)| (path, source, outcome, episode))
    })
    .await;
    let (path, source, outcome, episode) = match recorded {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => {
            close(socket, 1011, &format!("recording failed: {e}")).await;
            return false;
        }
        Err(e) => {
            close(socket, 1011, &format!("recording failed: {e}")).await;
            return false;
        }
    };
    let ok = send(
        socket,
        &ServerMsg::End {
            id,
            outcome,
            steps,
            t: steps as f64 * h,
            file: path.display().to_string(),
        },
    )
    .await;
    let g = game.clone();
    let pid = player.id;
    tokio::task::spawn_blocking(move || {
        let (certified, coverage) = {
            let mut live = g.live.lock().unwrap_or_else(|e| e.into_inner());
            live.add(pid, &episode, source)
        };
        g.broadcast(&certified);
        g.broadcast(&ServerMsg::Coverage(coverage));
    });
    ok
}

async fn connection(mut socket: WebSocket, game: Arc<Game>) {
    // The first message must be `hello`, within 30 s.
    let hello = match tokio::time::timeout(Duration::from_secs(30), socket.recv()).await {
        Ok(Some(Ok(Message::Text(t)))) => parse_client(&t),
        Ok(Some(Ok(_))) => Err("the first message must be a hello text frame".into()),
        _ => return,
    };
    let player = match hello {
        Ok(ClientMsg::Hello { name, kind, assist }) => Player {
            id: game.next_player.fetch_add(1, Ordering::Relaxed),
            kind,
            name: name
                .filter(|n| !n.trim().is_empty())
                .unwrap_or_else(|| "anonymous".into()),
            assist: assist.unwrap_or(true),
        },
        Ok(_) => {
            close(&mut socket, 1008, "the first message must be hello").await;
            return;
        }
        Err(e) => {
            close(&mut socket, 1008, &e).await;
            return;
        }
    };
    let s = &game.config.scenario;
    let coverage = game
        .live
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .coverage();
    let assist =
        player.assist || s.plant.seam().game_command() == playsafe_plants::GameCommand::Velocity;
    let welcome = ServerMsg::Welcome {
        player: player.id,
        scenario: serde_json::to_value(playsafe_certify::cert_scenario(s)).unwrap_or_default(),
        h: s.h,
        rate_hz: game.config.speed / s.h,
        cap: game.config.cap,
        assist,
        coverage,
    };
    if !send(&mut socket, &welcome).await {
        return;
    }
    let mut events = game.events.subscribe();
    let period = Duration::from_secs_f64(s.h / game.config.speed.max(1e-3));
    let mut running: Option<Running> = None;
    let mut command = [0.0f64; 2];
    loop {
        let deadline = running.as_ref().map(|r| r.next);
        let tick = async move {
            match deadline {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            msg = socket.recv() => {
                let text = match msg {
                    Some(Ok(Message::Text(t))) => t,
                    Some(Ok(Message::Binary(_))) => {
                        close(&mut socket, 1003, "binary frames are not part of the protocol").await;
                        break;
                    }
                    Some(Ok(Message::Ping(_) | Message::Pong(_))) => continue,
                    Some(Ok(Message::Close(_))) | None => break,
                    Some(Err(e)) => {
                        close(&mut socket, 1009, &format!("bad frame: {e}")).await;
                        break;
                    }
                };
                let code = if text.len() > MAX_CLIENT_FRAME { 1009 } else { 1008 };
                match parse_client(&text) {
                    Ok(ClientMsg::Start) if running.is_none() => {
                        let d = game.next_offset();
                        let id = game.next_episode.fetch_add(1, Ordering::Relaxed);
                        let session = Session::new(s, &d, player.assist, game.config.cap);
                        let msg = ServerMsg::Episode {
                            id,
                            offset: d.clone(),
                            x0: session.state().as_slice().to_vec(),
                            countdown: game.config.countdown,
                        };
                        if !send(&mut socket, &msg).await {
                            break;
                        }
                        command = [0.0, 0.0];
                        running = Some(Running {
                            id,
                            session,
                            next: Instant::now() + Duration::from_secs_f64(game.config.countdown),
                        });
                    }
                    Ok(ClientMsg::Start) => {}
                    Ok(ClientMsg::Input { command: c }) => command = c,
                    Ok(ClientMsg::Abort) => {
                        if let Some(run) = running.take() {
                            if !finish_episode(&mut socket, &game, &player, run, true).await {
                                break;
                            }
                        }
                    }
                    Ok(ClientMsg::Hello { .. }) => {
                        close(&mut socket, 1008, "hello was already received").await;
                        break;
                    }
                    Err(e) => {
                        close(&mut socket, code, &e).await;
                        break;
                    }
                }
            }
            ev = events.recv() => {
                match ev {
                    Ok(text) => {
                        if socket.send(Message::Text(text.as_str().into())).await.is_err() {
                            break;
                        }
                    }
                    Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => break,
                }
            }
            () = tick => {
                let Some(run) = running.as_mut() else { continue };
                let st = run.session.step(command);
                run.next += period;
                let msg = ServerMsg::State {
                    k: st.k,
                    t: st.k as f64 * s.h,
                    x: st.x,
                    y: st.y,
                    u: st.u,
                    command,
                };
                if !send(&mut socket, &msg).await {
                    break;
                }
                if let Some(ending) = st.ending {
                    let run = running.take().expect("running");
                    if !finish_episode(&mut socket, &game, &player, run, ending == Ending::Aborted).await {
                        break;
                    }
                }
            }
        }
    }
    // A player who leaves mid-episode: the episode is recorded as aborted.
    if let Some(run) = running.take() {
        let g = game.clone();
        let (kind, name) = (source_kind(player.kind), player.name.clone());
        let _ = tokio::task::spawn_blocking(move || {
            let e = run.session.record(run.id, kind, &name, true);
            g.record(kind, e)
        })
        .await;
    }
}

/// Finishes the recordings a killed server left in `<dataset_dir>/{human,operator-model}/`
/// (no footer): each is read in recover mode — every complete episode kept, the one running
/// at the crash dropped — and rewritten as a finished file (written beside it, then renamed
/// over it, so a second crash cannot lose more). Returns one line per repaired file.
pub fn repair_recordings(dataset_dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    for kind in [SourceKind::Human, SourceKind::OperatorModel] {
        let dir = dataset_dir.join(kind.to_string());
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        // Only the regular files the server wrote: never a symlink (repairing through one
        // would replace the link, not what it points to), a FIFO or a folder.
        let mut files: Vec<PathBuf> = entries
            .flatten()
            .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
            .map(|e| e.path())
            .filter(|p| {
                p.extension().is_some_and(|x| x == "mcap")
                    && p.file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with("play-"))
            })
            .collect();
        files.sort();
        for file in files {
            if playsafe_dataset::read_file(&file).is_ok() {
                continue;
            }
            let opts = playsafe_dataset::ReadOptions {
                recover: true,
                ..Default::default()
            };
            let line = match playsafe_dataset::read_file_with(&file, &opts) {
                Ok(ds) => rewrite(&file, &ds).map_or_else(
                    |e| format!("{}: could not repair: {e}", file.display()),
                    |()| {
                        format!(
                            "{}: repaired after a crash, {} complete episode(s) kept",
                            file.display(),
                            ds.episodes.len()
                        )
                    },
                ),
                Err(e) => format!("{}: left as it is (not recoverable: {e})", file.display()),
            };
            out.push(line);
        }
    }
    out
}

fn rewrite(file: &Path, ds: &playsafe_dataset::Dataset) -> Result<(), String> {
    // The safe output path: a unique temporary beside the file, renamed over it only whole.
    let mut w = DatasetWriter::create(file, &ds.meta, playsafe_dataset::Replace::Regular)
        .map_err(|e| e.to_string())?;
    for e in &ds.episodes {
        w.write_episode(e).map_err(|e| e.to_string())?;
    }
    w.commit().map_err(|e| e.to_string())
}

/// Where `playsafe play` records for scenario `s` under the datasets folder.
pub fn default_dataset_dir(datasets: &Path, s: &Scenario) -> PathBuf {
    datasets.join(&s.name)
}
