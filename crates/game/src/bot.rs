//! The operator model (`playsafe bot`): a simulated player that connects to the game server
//! over the page's WebSocket protocol (`PROTOCOL.md`) and plays like a person.
//!
//! Per episode it plans a route of waypoints in output space from the start to the Goal
//! centre around the Unsafe sets (the planner's grid A*, with the widest clearance that has a
//! path), then follows it with a velocity-tracking heuristic: an aimed velocity along the
//! current segment (slower before corners, near obstacles and towards the goal, where it comes
//! to rest, since the server wants the output to stay in Goal for a while) with a pull back
//! onto the route, turned into a stick command by the server's command law (an acceleration
//! command with light damping for the rigid object and the point mass, a velocity command for
//! the quadrotor and the car; the car, which cannot stop, drives through the goal point along
//! the route's last stretch at the assist's lower speed).
//!
//! Like a person it
//! * reacts late: each decision uses the state of `reaction` seconds before (counted in steps
//!   of `h`), which it extrapolates to the present with an internal model of the command law
//!   and the commands in force since (each `state` reports its own, so late commands are
//!   accounted for), and steers from where that model says it will be a moment later (0.3 s;
//!   0.8 s for the quadrotor's slow velocity tracking);
//! * corrects intermittently: a new command only every 0.1–0.3 s (random), held in between;
//! * looks at the present: states that queued up while it was busy (planning its route as the
//!   episode starts, a loaded machine) are taken in first, and only its newest decision is
//!   sent;
//! * is imprecise: Gaussian noise of std `noise` on each command, clipped to the unit disk;
//! * looks at the result: after a recorded episode it waits for that episode's live
//!   certification (at most [`CERTIFIED_WAIT`]) before asking for the next one, whose start
//!   the server then takes from the updated cover.
//!
//! All randomness comes from ChaCha8 generators seeded by [`BotSettings::seed`].

mod pilot;
mod route;
mod scene;
#[cfg(test)]
mod tests;

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use futures_util::{FutureExt, SinkExt, StreamExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{connect_async, MaybeTlsStream, WebSocketStream};

use crate::protocol::{ClientMsg, PlayerKind, ServerMsg};
use pilot::Pilot;
use scene::Scene;

/// How long the bot waits for any server message before giving up.
pub const RECEIVE_TIMEOUT: Duration = Duration::from_secs(30);

/// How long, after a recorded episode, the bot waits for its live certification before asking
/// for the next one (as a person reads the banner's "certifying…"): the next start is then the
/// one the updated cover suggests. A server that does not certify live only costs this wait.
pub const CERTIFIED_WAIT: Duration = Duration::from_secs(5);

/// How the operator model plays.
#[derive(Clone, Debug, PartialEq)]
pub struct BotSettings {
    /// Display name sent in `hello`.
    pub name: String,
    /// Episodes to play.
    pub episodes: usize,
    /// Seed of all randomness (correction intervals and command noise).
    pub seed: u64,
    /// Reaction delay in seconds: decisions use the state this old (default 0.2).
    pub reaction: f64,
    /// Standard deviation of the noise added to each command component (default 0.05).
    pub noise: f64,
    /// Ask for the stabilising assist (default true; always on for the quadrotor).
    pub assist: bool,
    /// Stop before `episodes` once the live cover says Init is covered (`playsafe bot
    /// --until-covered`): the coverage the server sends after this player's last
    /// certification, or at the welcome.
    pub until_covered: bool,
}

impl Default for BotSettings {
    fn default() -> Self {
        Self {
            name: "operator-model".into(),
            episodes: 1,
            seed: 0,
            reaction: 0.2,
            noise: 0.05,
            assist: true,
            until_covered: false,
        }
    }
}

/// What a [`play`] session did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BotReport {
    /// Episodes played to their `end`.
    pub episodes: usize,
    /// The outcome of each episode (`goal`, `unsafe`, `timeout`, `aborted`).
    pub outcomes: Vec<String>,
    /// `state` messages received.
    pub steps_received: u64,
    /// Sum of the `steps` of every `end`.
    pub steps_ended: u64,
    /// Step indices `k` in `1..=steps` of an episode for which no `state` arrived, summed over
    /// the episodes.
    pub dropped_steps: u64,
    /// Wall-clock duration of the session.
    pub seconds: f64,
    /// The last coverage the server sent this player (at the welcome, and after each of its
    /// certifications when it came within [`CERTIFIED_WAIT`]).
    pub coverage: Option<crate::protocol::CoverageMsg>,
    /// The first coverage it saw that said Init is covered (its `episodes` counts the
    /// episodes of all players certified by then).
    pub covered: Option<crate::protocol::CoverageMsg>,
}

type Socket = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// The message types of `PROTOCOL.md` the bot understands; others are skipped.
const KNOWN_TYPES: [&str; 7] = [
    "welcome",
    "episode",
    "state",
    "end",
    "certified",
    "coverage",
    "error",
];

async fn send(ws: &mut Socket, msg: &ClientMsg) -> anyhow::Result<()> {
    let text = serde_json::to_string(msg)?;
    ws.send(Message::text(text))
        .await
        .context("sending to the game server")
}

/// The next protocol message (skipping control frames and unknown message types); an error
/// after [`RECEIVE_TIMEOUT`] of silence, on close, and on a server `error`.
async fn receive(ws: &mut Socket, seen: &mut Seen) -> anyhow::Result<ServerMsg> {
    loop {
        let frame = tokio::time::timeout(RECEIVE_TIMEOUT, ws.next())
            .await
            .map_err(|_| {
                anyhow!(
                    "no message from the game server for {} s",
                    RECEIVE_TIMEOUT.as_secs()
                )
            })?;
        let text = match frame {
            None => bail!("the game server closed the connection"),
            Some(Err(e)) => return Err(e).context("receiving from the game server"),
            Some(Ok(Message::Text(t))) => t,
            Some(Ok(Message::Close(c))) => bail!("the game server closed the connection: {c:?}"),
            Some(Ok(_)) => continue,
        };
        let value: serde_json::Value = serde_json::from_str(text.as_str())
            .with_context(|| format!("the game server sent invalid JSON: {}", short(&text)))?;
        let kind = value["type"].as_str().unwrap_or_default().to_string();
        if !KNOWN_TYPES.contains(&kind.as_str()) {
            continue;
        }
        let msg: ServerMsg = serde_json::from_value(value)
            .with_context(|| format!("the game server sent a bad `{kind}`: {}", short(&text)))?;
        if let ServerMsg::Error { message } = &msg {
            bail!("the game server reported an error: {message}");
        }
        seen.note(&msg);
        return Ok(msg);
    }
}

/// What the bot has seen of the shared cover.
#[derive(Default)]
struct Seen {
    /// The first coverage that said Init is covered (any player's certification).
    covered: Option<crate::protocol::CoverageMsg>,
}

impl Seen {
    fn note(&mut self, msg: &ServerMsg) {
        let cov = match msg {
            ServerMsg::Coverage(c) => c,
            ServerMsg::Welcome { coverage, .. } => coverage,
            _ => return,
        };
        if cov.complete && self.covered.is_none() {
            self.covered = Some(cov.clone());
        }
    }
}

/// The start of a long message, for errors.
fn short(text: &str) -> String {
    text.chars().take(200).collect()
}

/// Per-episode seed derived from the session seed.
fn episode_seed(seed: u64, episode: usize) -> u64 {
    seed ^ (episode as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Waits (at most [`CERTIFIED_WAIT`]) for the live certification of episode `id` and the
/// coverage the server sends right after it; returns that coverage (`None` on time-out).
async fn await_certified(
    ws: &mut Socket,
    seen: &mut Seen,
    id: u64,
) -> anyhow::Result<Option<crate::protocol::CoverageMsg>> {
    let deadline = tokio::time::Instant::now() + CERTIFIED_WAIT;
    let mut done = false;
    loop {
        match tokio::time::timeout_at(deadline, receive(ws, seen)).await {
            Err(_) => return Ok(None),
            Ok(Ok(ServerMsg::Certified { id: c, .. })) if c == id => done = true,
            Ok(Ok(ServerMsg::Coverage(cov))) if done => return Ok(Some(cov)),
            Ok(Ok(_)) => {}
            Ok(Err(e)) => return Err(e),
        }
    }
}

/// Connects to the game server at `url` (e.g. `ws://127.0.0.1:8080/ws`) as an operator model
/// and plays `settings.episodes` episodes one after the other.
pub async fn play(url: &str, settings: &BotSettings) -> anyhow::Result<BotReport> {
    let started = Instant::now();
    let (mut ws, _) = match connect_async(url).await {
        Ok(c) => c,
        // A refused handshake: say why (the server's reason is the body).
        Err(tokio_tungstenite::tungstenite::Error::Http(resp)) => {
            let why = resp
                .body()
                .as_ref()
                .map(|b| String::from_utf8_lossy(b).trim().to_string())
                .unwrap_or_default();
            bail!(
                "the game server at {} refused the connection ({}): {why}",
                short(url.split('?').next().unwrap_or(url)),
                resp.status()
            );
        }
        Err(e) => {
            return Err(e).with_context(|| {
                format!(
                    "connecting to the game server at {}",
                    url.split('?').next().unwrap_or(url)
                )
            })
        }
    };
    // Commands are tiny frames that must not wait for the previous one's ACK (Nagle).
    if let MaybeTlsStream::Plain(tcp) = ws.get_ref() {
        tcp.set_nodelay(true).ok();
    }
    send(
        &mut ws,
        &ClientMsg::Hello {
            name: Some(settings.name.clone()),
            kind: Some(PlayerKind::OperatorModel),
            assist: Some(settings.assist),
        },
    )
    .await?;
    let mut report = BotReport::default();
    let mut cover = Seen::default();
    let scene = loop {
        if let ServerMsg::Welcome {
            scenario,
            h,
            cap,
            assist,
            coverage,
            ..
        } = receive(&mut ws, &mut cover).await?
        {
            report.coverage = Some(coverage);
            break Scene::from_welcome(&scenario, h, cap, assist)?;
        }
    };
    for episode in 0..settings.episodes {
        if settings.until_covered && report.coverage.as_ref().is_some_and(|c| c.complete) {
            break;
        }
        send(&mut ws, &ClientMsg::Start).await?;
        let (id, x0) = loop {
            if let ServerMsg::Episode { id, x0, .. } = receive(&mut ws, &mut cover).await? {
                break (id, x0);
            }
        };
        let y0 = scene.output(&x0);
        let mut pilot = Pilot::new(
            &scene,
            y0,
            scene.velocity(&x0),
            settings.reaction,
            settings.noise,
            episode_seed(settings.seed, episode),
        );
        let command = pilot.first_command();
        send(&mut ws, &ClientMsg::Input { command }).await?;
        let mut seen: Vec<bool> = Vec::new();
        // A decided command not sent yet, and a message already taken from the socket.
        let (mut pending, mut waiting) = (None, None);
        loop {
            let msg = match waiting.take() {
                Some(m) => m,
                None => receive(&mut ws, &mut cover).await?,
            };
            match msg {
                ServerMsg::State {
                    k, x, y, command, ..
                } => {
                    report.steps_received += 1;
                    if let Ok(i) = usize::try_from(k) {
                        if i >= seen.len() {
                            seen.resize(i + 1, false);
                        }
                        seen[i] = true;
                    }
                    if let Some(command) = pilot.observe(k, y, scene.velocity(&x), command) {
                        pending = Some(command);
                    }
                }
                ServerMsg::End {
                    id: ended,
                    outcome,
                    steps,
                    recorded,
                    ..
                } if ended == id => {
                    let missing = (1..=steps)
                        .filter(|&k| !seen.get(k as usize).copied().unwrap_or(false))
                        .count();
                    report.dropped_steps += missing as u64;
                    report.steps_ended += steps;
                    report.outcomes.push(outcome);
                    report.episodes += 1;
                    if recorded {
                        if let Some(cov) = await_certified(&mut ws, &mut cover, id).await? {
                            report.coverage = Some(cov);
                        }
                    }
                    break;
                }
                _ => {}
            }
            // Like a person, act on what is on the screen now: states that queued up while the
            // model was busy (planning its route as the episode started, a loaded machine) are
            // taken in first, and only the newest decision is sent.
            match receive(&mut ws, &mut cover).now_or_never() {
                Some(next) => waiting = Some(next?),
                None => {
                    if let Some(command) = pending.take() {
                        send(&mut ws, &ClientMsg::Input { command }).await?;
                    }
                }
            }
        }
    }
    ws.close(None).await.ok();
    report.covered = cover.covered;
    report.seconds = started.elapsed().as_secs_f64();
    Ok(report)
}
