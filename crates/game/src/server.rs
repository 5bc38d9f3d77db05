//! The game server (issues 8 and 19): one WebSocket per player (`PROTOCOL.md`), one
//! authoritative [`Session`](crate::session::Session) per player stepped at the scenario's `h`
//! (real time, or `speed` times faster), every episode in which the player moved recorded by
//! one writer thread ([`Recorder`]), finished episodes certified live by one worker thread
//! ([`LiveQueue`]) and the coverage broadcast to every player.
//!
//! Safe to put in front of players: who may connect is decided by [`Access`] (Host and
//! Origin allow-lists, per-server tokens that decide the source kind); every count and wait
//! is bounded by [`ServerLimits`]; Ctrl-C records the running episodes as aborted and exits
//! within [`ServerLimits::shutdown_grace`].

use std::collections::HashMap;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::extract::{Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Extension, Router};
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use playsafe_dataset::FileMeta;
use playsafe_plants::Scenario;
use rand::{Rng, SeedableRng};
use tokio::io::AsyncWriteExt;
use tokio::sync::{broadcast, watch};

use crate::access::{query_param, Access};
use crate::live::{Live, LiveQueue};
use crate::protocol::{CoverageMsg, ServerMsg, MAX_CLIENT_FRAME};
use crate::recorder::{Recorder, RecorderConfig, DEFAULT_QUEUE, DEFAULT_ROTATE_BYTES};

/// The page, embedded in the binary (no build step, no external resources). `GET /` serves
/// it with [`PAGE_TOKEN_PLACEHOLDER`] replaced by the server's page token.
pub const INDEX_HTML: &str = include_str!("../assets/index.html");

/// The text in [`INDEX_HTML`] that `GET /` replaces by the page token.
pub const PAGE_TOKEN_PLACEHOLDER: &str = "__PLAYSAFE_PAGE_TOKEN__";

/// Every bound the server keeps (issue 19: "a person hosting a public playtest").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServerLimits {
    /// Players (WebSocket connections) at once; more are closed with 1013.
    pub max_players: usize,
    /// Players from one IP address at once; more are closed with 1013.
    pub max_players_per_address: usize,
    /// TCP connections at once (players, page loads and half-open requests); more get a 503.
    pub max_connections: usize,
    /// TCP connections from one IP address at once; more get a 503.
    pub max_connections_per_address: usize,
    /// Time a client has to send a request's headers (slow or half-open requests are closed).
    pub header_timeout: Duration,
    /// Time a new player has to send `hello`.
    pub hello_timeout: Duration,
    /// A player who sends nothing for this long outside an episode is closed (1001).
    pub idle_timeout: Duration,
    /// Messages waiting for a player who does not read; past it the player is dropped.
    pub outgoing_queue: usize,
    /// Longest a single frame may take to send before the player is dropped.
    pub send_timeout: Duration,
    /// On shutdown, how long players get to have their episodes recorded and be closed.
    pub shutdown_grace: Duration,
    /// Finished episodes waiting for live certification; past it they are recorded but not
    /// certified live.
    pub live_queue: usize,
    /// Finished episodes waiting to be written (back-pressure on the players past it).
    pub record_queue: usize,
    /// A recording file past this size is finished and the next episode starts a new one.
    pub rotate_bytes: u64,
}

impl Default for ServerLimits {
    fn default() -> Self {
        Self {
            max_players: 200,
            max_players_per_address: 64,
            max_connections: 1024,
            max_connections_per_address: 128,
            header_timeout: Duration::from_secs(10),
            hello_timeout: Duration::from_secs(30),
            idle_timeout: Duration::from_secs(600),
            outgoing_queue: 512,
            send_timeout: Duration::from_secs(10),
            shutdown_grace: Duration::from_millis(1500),
            live_queue: 64,
            record_queue: DEFAULT_QUEUE,
            rotate_bytes: DEFAULT_ROTATE_BYTES,
        }
    }
}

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
    /// Origins allowed besides the page's own (`--allow-origin`, e.g. a reverse proxy's
    /// `https://play.example.org`).
    pub allow_origins: Vec<String>,
    /// The server's bounds.
    pub limits: ServerLimits,
    /// Blend live (`playsafe play --blend`, DESIGN.md §2.3): while the plays leave Init
    /// uncovered, blends of them fill the gaps; they are written to
    /// `<dataset_dir>/external/live-blends-<unix ms>-<pid>.mcap`, which the live certificate
    /// cites.
    pub blend: bool,
}

impl GameConfig {
    /// A configuration with the defaults of `playsafe play` (real time, cap 0.6, countdown
    /// 3 s, no live certificate, default limits).
    pub fn new(scenario: Scenario, dataset_dir: PathBuf, data_root: PathBuf) -> Self {
        Self {
            scenario,
            dataset_dir,
            cert_out: None,
            data_root,
            speed: 1.0,
            cap: 0.6,
            countdown: 3.0,
            allow_origins: Vec::new(),
            limits: ServerLimits::default(),
            blend: false,
        }
    }
}

/// Players connected, per address and in total.
#[derive(Default)]
struct Counts {
    total: usize,
    per_address: HashMap<IpAddr, usize>,
}

impl Counts {
    /// Counts one more `what` (connections, players) from `ip`, or says why not.
    fn take(
        &mut self,
        ip: IpAddr,
        max_total: usize,
        max_per: usize,
        what: &str,
    ) -> Result<(), String> {
        let mine = self.per_address.get(&ip).copied().unwrap_or(0);
        if self.total >= max_total {
            return Err(format!(
                "the game server is full ({max_total} {what}); try again later"
            ));
        }
        if mine >= max_per {
            return Err(format!(
                "{max_per} {what} from your address already; try again later"
            ));
        }
        self.total += 1;
        *self.per_address.entry(ip).or_default() += 1;
        Ok(())
    }

    fn give_back(&mut self, ip: IpAddr) {
        self.total = self.total.saturating_sub(1);
        if let Some(n) = self.per_address.get_mut(&ip) {
            *n -= 1;
            if *n == 0 {
                self.per_address.remove(&ip);
            }
        }
    }
}

/// A counted connection or player, given back when dropped.
pub(crate) struct Slot {
    counts: Arc<Mutex<Counts>>,
    ip: IpAddr,
    active: Option<watch::Sender<usize>>,
}

impl Drop for Slot {
    fn drop(&mut self) {
        self.counts
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .give_back(self.ip);
        if let Some(a) = &self.active {
            a.send_modify(|n| *n = n.saturating_sub(1));
        }
    }
}

/// The peer of an HTTP connection and its counted slot (a request extension).
#[derive(Clone)]
pub(crate) struct Peer {
    pub(crate) addr: SocketAddr,
    /// Held by the WebSocket too, so an upgraded connection still counts.
    pub(crate) _slot: Arc<Slot>,
}

/// How many of the last starts handed out the next one keeps away from (a `p`-D Init:
/// players starting at once fill different gaps).
const RECENT_STARTS: usize = 8;

/// The shared state of a running game.
pub struct Game {
    pub(crate) config: GameConfig,
    pub(crate) access: Access,
    page: String,
    pub(crate) recorder: Recorder,
    pub(crate) live: LiveQueue,
    pub(crate) coverage: Arc<Mutex<CoverageMsg>>,
    pub(crate) next_episode: AtomicU64,
    pub(crate) next_player: AtomicU64,
    pub(crate) events: broadcast::Sender<Arc<String>>,
    rng: Mutex<rand_chacha::ChaCha8Rng>,
    /// The last [`RECENT_STARTS`] starts handed out from the suggestions
    /// ([`Game::next_offset`]).
    handed: Mutex<std::collections::VecDeque<Vec<f64>>>,
    connections: Arc<Mutex<Counts>>,
    players: Arc<Mutex<Counts>>,
    /// Players connected now (for the shutdown wait).
    active: watch::Sender<usize>,
    /// `true` once the server is stopping.
    pub(crate) stop: watch::Sender<bool>,
    /// Episodes ended without any input from the player (not recorded).
    pub(crate) empty: AtomicU64,
    /// Episodes recorded.
    pub(crate) recorded: AtomicU64,
    /// At most this many episodes are re-simulated for recording at once (bounded threads).
    pub(crate) rollouts: tokio::sync::Semaphore,
}

/// Where and how [`GameConfig::blend`] blends.
fn live_blending(config: &GameConfig) -> crate::live::LiveBlending {
    let ms = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis());
    let name = format!("live-blends-{ms}-{}.mcap", std::process::id());
    let out = config.dataset_dir.join("external").join(&name);
    // Named as the recordings are: relative to the dataset root (the file does not exist yet).
    let cited = playsafe_certify::format::source_file(&config.dataset_dir, &config.data_root)
        .map(|p| p.join("external").join(&name))
        .unwrap_or_else(|_| out.clone())
        .display()
        .to_string();
    crate::live::LiveBlending {
        out,
        cited,
        options: playsafe_certify::blend::BlendOptions {
            budget: 24,
            ..Default::default()
        },
    }
}

impl Game {
    /// A game served on `listen` (the listener's bound address: the `Host` and `Origin`
    /// names allowed derive from it, [`Access::new`]); nothing is written until the first
    /// episode ends. Errors on a malformed `allow_origins` entry.
    pub fn new(config: GameConfig, listen: SocketAddr) -> Result<Arc<Self>, String> {
        let (interfaces, names) = if listen.ip().is_unspecified() {
            let names: Vec<String> = crate::addrs::host_name().into_iter().collect();
            (crate::addrs::interface_addresses(), names)
        } else {
            (Vec::new(), Vec::new())
        };
        let access = Access::new(listen, &interfaces, &names, &config.allow_origins)?;
        let (events, _) = broadcast::channel(256);
        let mut live = Live::new(config.scenario.clone(), config.cert_out.clone());
        if config.blend {
            live = live.with_blending(live_blending(&config));
        }
        let coverage = Arc::new(Mutex::new(live.coverage()));
        let (snapshot, publish_events) = (coverage.clone(), events.clone());
        let live = LiveQueue::start(live, config.limits.live_queue, move |certified, cov| {
            *snapshot.lock().unwrap_or_else(|e| e.into_inner()) = cov.clone();
            for msg in [certified, ServerMsg::Coverage(cov)] {
                if let Ok(text) = serde_json::to_string(&msg) {
                    let _ = publish_events.send(Arc::new(text));
                }
            }
        });
        let meta = FileMeta {
            scenario_name: config.scenario.name.clone(),
            scenario_toml: config.scenario.source_text.clone(),
            program: "playsafe play".into(),
            version: env!("CARGO_PKG_VERSION").into(),
        };
        let recorder = Recorder::start(RecorderConfig {
            dataset_dir: config.dataset_dir.clone(),
            meta,
            data_root: config.data_root.clone(),
            rotate_bytes: config.limits.rotate_bytes,
            queue: config.limits.record_queue,
        });
        let page = INDEX_HTML.replace(PAGE_TOKEN_PLACEHOLDER, access.page_token());
        let cpus = std::thread::available_parallelism().map_or(2, |n| n.get());
        Ok(Arc::new(Self {
            access,
            page,
            recorder,
            live,
            coverage,
            next_episode: AtomicU64::new(0),
            next_player: AtomicU64::new(1),
            events,
            rng: Mutex::new(rand_chacha::ChaCha8Rng::seed_from_u64(0)),
            handed: Mutex::default(),
            connections: Arc::default(),
            players: Arc::default(),
            active: watch::channel(0).0,
            stop: watch::channel(false).0,
            empty: AtomicU64::new(0),
            recorded: AtomicU64::new(0),
            rollouts: tokio::sync::Semaphore::new(cpus),
            config,
        }))
    }

    /// The configuration.
    pub fn config(&self) -> &GameConfig {
        &self.config
    }

    /// Who may connect, and the tokens (print [`Access::bot_token`] for `playsafe bot`).
    pub fn access(&self) -> &Access {
        &self.access
    }

    /// Episodes that ended without any input from their player, and so were not recorded.
    pub fn empty_episodes(&self) -> u64 {
        self.empty.load(Ordering::Relaxed)
    }

    /// Episodes recorded so far.
    pub fn recorded_episodes(&self) -> u64 {
        self.recorded.load(Ordering::Relaxed)
    }

    /// Episodes recorded but not certified live (the certification queue was full).
    pub fn uncertified_episodes(&self) -> u64 {
        self.live.skipped()
    }

    /// The latest shared coverage state.
    pub fn coverage(&self) -> CoverageMsg {
        self.coverage
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// A player's slot, or why there is none (the server is full).
    pub(crate) fn take_player(&self, ip: IpAddr) -> Result<Slot, String> {
        let l = &self.config.limits;
        self.players
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take(ip, l.max_players, l.max_players_per_address, "players")?;
        self.active.send_modify(|n| *n += 1);
        Ok(Slot {
            counts: self.players.clone(),
            ip,
            active: Some(self.active.clone()),
        })
    }

    fn take_connection(&self, ip: IpAddr) -> Result<Slot, String> {
        let l = &self.config.limits;
        self.connections
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take(
                ip,
                l.max_connections,
                l.max_connections_per_address,
                "connections",
            )?;
        Ok(Slot {
            counts: self.connections.clone(),
            ip,
            active: None,
        })
    }

    /// The Init offset of the next episode: the first of the latest coverage's suggestions
    /// ([`CoverageMsg::gaps`]: the largest uncovered regions) that is not within
    /// [`crate::live::AVOID_RADIUS`] half-widths of one of the last [`RECENT_STARTS`] starts
    /// handed out (else the suggestions in turn), so that players starting at once fill
    /// different gaps; once Init is covered, a random point of Init.
    pub(crate) fn next_offset(&self) -> Vec<f64> {
        let s = &self.config.scenario;
        let cov = self.coverage();
        if !cov.gaps.is_empty() {
            let mut recent = self.handed.lock().unwrap_or_else(|e| e.into_inner());
            // The first suggestion away from the starts handed out last (players still
            // flying them, or whose episodes the cover has just taken in); else in turn.
            let half: Vec<f64> = s.init.half_widths();
            let near = |a: &[f64], b: &[f64]| {
                a.iter()
                    .zip(b)
                    .zip(&half)
                    .all(|((x, y), w)| (x - y).abs() <= crate::live::AVOID_RADIUS * w)
            };
            let d = cov
                .gaps
                .iter()
                .find(|g| !recent.iter().any(|r| near(g, r)))
                .unwrap_or(&cov.gaps[recent.len() % cov.gaps.len()])
                .clone();
            if recent.len() >= RECENT_STARTS {
                recent.pop_front();
            }
            recent.push_back(d.clone());
            if s.init.contains(&d) {
                return d;
            }
        }
        if let Some(d) = cov.next {
            if s.init.contains(&d) {
                return d;
            }
        }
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
    }
}

/// The router: `GET /` (the page), `GET /scenario` (the course, for the start screen) and
/// `GET /ws` (the game). Every route checks the `Host` header first.
pub fn router(game: Arc<Game>) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/scenario", get(scenario))
        .route("/ws", get(crate::player::upgrade))
        .with_state(game)
}

/// A plain-text error response.
pub(crate) fn refuse(status: StatusCode, text: impl Into<String>) -> Response {
    (
        status,
        [(header::CONTENT_TYPE, "text/plain; charset=utf-8")],
        format!("{}\n", text.into()),
    )
        .into_response()
}

pub(crate) fn host(headers: &HeaderMap) -> Option<&str> {
    headers.get(header::HOST).and_then(|v| v.to_str().ok())
}

async fn index(State(game): State<Arc<Game>>, headers: HeaderMap) -> Response {
    if let Err(r) = game.access.check_host(host(&headers)) {
        return refuse(StatusCode::FORBIDDEN, r.to_string());
    }
    let mut resp = axum::response::Html(game.page.clone()).into_response();
    let h = resp.headers_mut();
    // The page carries a token: never cached, never framed by another site.
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static("frame-ancestors 'none'"),
    );
    h.insert(header::X_FRAME_OPTIONS, HeaderValue::from_static("DENY"));
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    resp
}

async fn scenario(State(game): State<Arc<Game>>, headers: HeaderMap) -> Response {
    if let Err(r) = game.access.check_host(host(&headers)) {
        return refuse(StatusCode::FORBIDDEN, r.to_string());
    }
    let (command, speeds) = crate::session::stick(&game.config.scenario);
    let body = serde_json::json!({
        "scenario": playsafe_certify::cert_scenario(&game.config.scenario),
        "command": command,
        "speeds": speeds,
        "coverage": game.coverage(),
    });
    let mut resp = axum::Json(body).into_response();
    resp.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    resp
}

/// A connection over the caps: a short 503 and close.
async fn refuse_busy(mut tcp: tokio::net::TcpStream, why: String) {
    let body = format!("{why}\n");
    let head = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: text/plain; charset=utf-8\r\nretry-after: 10\r\nconnection: close\r\ncontent-length: {}\r\n\r\n",
        body.len()
    );
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        let _ = tcp.write_all(head.as_bytes()).await;
        let _ = tcp.write_all(body.as_bytes()).await;
        let _ = tcp.shutdown().await;
    })
    .await;
}

/// On shutdown, how long an HTTP request in flight may take to finish.
const HTTP_GRACE: Duration = Duration::from_millis(250);

/// Serves `game` on `listener` until `shutdown` resolves. Then: no new connections; every
/// player's running episode is recorded as aborted and the player closed with 1001; after
/// at most [`ServerLimits::shutdown_grace`] whatever is left is cut; every queued episode is
/// written and the dataset files are finished (footer and index). Returns the files.
pub async fn serve(
    listener: tokio::net::TcpListener,
    game: Arc<Game>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> std::io::Result<Vec<PathBuf>> {
    let router = router(game.clone());
    let limits = game.config.limits;
    let mut tasks = tokio::task::JoinSet::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            accepted = listener.accept() => {
                let (tcp, addr) = match accepted {
                    Ok(a) => a,
                    Err(e) => {
                        // Out of file descriptors and the like: wait a little, keep serving.
                        eprintln!("playsafe play: accept: {e}");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                };
                let slot = match game.take_connection(addr.ip()) {
                    Ok(s) => s,
                    Err(why) => {
                        tasks.spawn(refuse_busy(tcp, why));
                        continue;
                    }
                };
                // One small frame per step: without TCP_NODELAY, Nagle's algorithm holds
                // states back behind unacknowledged inputs (~40 ms stalls).
                let _ = tcp.set_nodelay(true);
                let peer = Peer { addr, _slot: Arc::new(slot) };
                let service = TowerToHyperService::new(router.clone().layer(Extension(peer)));
                let mut stop = game.stop.subscribe();
                tasks.spawn(async move {
                    let mut builder = hyper::server::conn::http1::Builder::new();
                    builder
                        .timer(TokioTimer::new())
                        .header_read_timeout(limits.header_timeout)
                        .max_buf_size(64 * 1024);
                    let conn = builder
                        .serve_connection(TokioIo::new(tcp), service)
                        .with_upgrades();
                    tokio::pin!(conn);
                    tokio::select! {
                        _ = conn.as_mut() => {}
                        _ = stopped(&mut stop) => {
                            // A request in flight (the page, /scenario: small) gets a
                            // moment; an idle or half-open connection is simply closed.
                            conn.as_mut().graceful_shutdown();
                            let grace = HTTP_GRACE.min(limits.shutdown_grace);
                            let _ = tokio::time::timeout(grace, conn).await;
                        }
                    }
                });
            }
            Some(_) = tasks.join_next(), if !tasks.is_empty() => {}
        }
    }
    drop(listener);
    let deadline = tokio::time::Instant::now() + limits.shutdown_grace;
    game.stop.send_replace(true);
    let mut active = game.active.subscribe();
    let _ = tokio::time::timeout_at(deadline, active.wait_for(|n| *n == 0)).await;
    let _ = tokio::time::timeout_at(deadline, async {
        while tasks.join_next().await.is_some() {}
    })
    .await;
    tasks.abort_all();
    let files = game.recorder.finish().await;
    // The finished files have their footers now: bind the live certificate to them.
    if game.config.cert_out.is_some() {
        let g = game.clone();
        let finished: Vec<(String, String)> = game
            .recorder
            .finished_files()
            .into_iter()
            .map(|f| (f.file, f.sha256))
            .collect();
        let wait = limits.shutdown_grace / 4;
        let rebound = tokio::task::spawn_blocking(move || g.live.stop_and_rebind(&finished, wait))
            .await
            .ok()
            .flatten();
        if rebound.is_none() {
            eprintln!(
                "playsafe play: the live certificate was being updated at shutdown and still cites the recordings' unfinished hashes; `playsafe certify` on the recordings makes one bound to the files"
            );
        }
    }
    Ok(files)
}

/// Resolves once the server is stopping (the watch guard is not held across an await).
pub(crate) async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// Where `playsafe play` records for scenario `s` under the datasets folder.
pub fn default_dataset_dir(datasets: &Path, s: &Scenario) -> PathBuf {
    datasets.join(&s.name)
}

/// The `token` query parameter of a request.
pub(crate) fn token(req: &Request) -> Option<&str> {
    query_param(req.uri().query(), "token")
}

/// The largest frame the WebSocket layer reads; frames a little above the protocol's limit
/// still arrive, so that the connection can be closed with a reason (1009).
pub const MAX_FRAME: usize = 16 * MAX_CLIENT_FRAME;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_cap_per_address_and_in_total() {
        let mut c = Counts::default();
        let (a, b): (IpAddr, IpAddr) = ("127.0.0.1".parse().unwrap(), "::1".parse().unwrap());
        assert!(c.take(a, 3, 2, "players").is_ok());
        assert!(c.take(a, 3, 2, "players").is_ok());
        assert!(c
            .take(a, 3, 2, "players")
            .unwrap_err()
            .contains("your address"));
        assert!(c.take(b, 3, 2, "players").is_ok());
        assert!(c.take(b, 3, 2, "players").unwrap_err().contains("full"));
        c.give_back(a);
        assert!(c.take(b, 3, 2, "players").is_ok());
        c.give_back(a);
        c.give_back(b);
        c.give_back(b);
        assert_eq!(c.total, 0);
        assert!(c.per_address.is_empty());
    }
}
