//! One player's connection (`PROTOCOL.md`, issues 8 and 19): the WebSocket handshake with
//! the access checks, then the player's loop — hello, episodes stepped at the scenario's `h`,
//! recording, live certification, broadcasts — with every wait bounded.
//!
//! Outgoing messages go through a bounded queue to a writer task, so the loop never blocks
//! on a player who does not read: when the queue is full the player is dropped (the running
//! episode recorded as aborted). A player who sends a frame far over the limit gets a close
//! frame (1009) and the rest of the frame is read and discarded, so the close is not lost to
//! a TCP reset.

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Extension;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt, StreamExt};
use hyper_util::rt::TokioIo;
use playsafe_dataset::Outcome;
use tokio::io::AsyncReadExt;
use tokio::sync::{broadcast, mpsc};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite::handshake::derive_accept_key;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;
use tokio_tungstenite::tungstenite::protocol::{CloseFrame, Role, WebSocketConfig};
use tokio_tungstenite::tungstenite::{Error as WsError, Message};
use tokio_tungstenite::WebSocketStream;

use crate::live::LiveJob;
use crate::protocol::{parse_client, ClientMsg, PlayerKind, ServerMsg, MAX_CLIENT_FRAME};
use crate::server::{host, refuse, token, Game, Peer, Slot, MAX_FRAME};
use crate::session::{Ending, Session};

type Ws = WebSocketStream<TokioIo<hyper::upgrade::Upgraded>>;

/// How a connection is closed: the close code, its reason, and whether the client may still
/// be sending (the rest of its frame is then read and discarded before closing).
#[derive(Debug)]
struct Close {
    code: u16,
    reason: String,
    drain: bool,
}

impl Close {
    fn new(code: u16, reason: impl Into<String>) -> Self {
        Self {
            code,
            reason: reason.into(),
            drain: false,
        }
    }

    fn stopping() -> Self {
        Self::new(1001, "the server is stopping")
    }
}

/// The close for a frame the WebSocket layer refused.
fn frame_error(e: &WsError) -> Option<Close> {
    match e {
        WsError::Capacity(c) => Some(Close {
            code: 1009,
            reason: format!("frame too large ({c}); messages are at most {MAX_CLIENT_FRAME} bytes"),
            drain: true,
        }),
        WsError::Protocol(p) => Some(Close::new(1002, format!("protocol error: {p}"))),
        WsError::Utf8 => Some(Close::new(1007, "a text frame that is not UTF-8")),
        _ => None,
    }
}

/// `GET /ws`: checks the handshake, then [`Access::admit`](crate::access::Access::admit)
/// (Host, Origin, token: refused with 403 and the reason), then upgrades. A player over the
/// caps is upgraded and closed with 1013 and the reason, so that the page can show it.
pub(crate) async fn upgrade(
    State(game): State<Arc<Game>>,
    Extension(peer): Extension<Peer>,
    mut req: Request,
) -> Response {
    let headers = req.headers();
    let has = |name: header::HeaderName, token: &str| {
        headers.get_all(name).iter().any(|v| {
            v.to_str()
                .is_ok_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
        })
    };
    let Some(key) = headers.get(header::SEC_WEBSOCKET_KEY).cloned() else {
        return refuse(
            StatusCode::BAD_REQUEST,
            "this is the game's WebSocket endpoint (PROTOCOL.md); open / in a browser",
        );
    };
    if !has(header::UPGRADE, "websocket") || !has(header::CONNECTION, "upgrade") {
        return refuse(StatusCode::BAD_REQUEST, "not a WebSocket handshake");
    }
    if headers
        .get(header::SEC_WEBSOCKET_VERSION)
        .and_then(|v| v.to_str().ok())
        != Some("13")
    {
        let mut r = refuse(StatusCode::UPGRADE_REQUIRED, "WebSocket version 13 only");
        r.headers_mut().insert(
            header::SEC_WEBSOCKET_VERSION,
            HeaderValue::from_static("13"),
        );
        return r;
    }
    let origin = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok());
    let kind = match game.access.admit(host(headers), origin, token(&req)) {
        Ok(k) => k,
        Err(r) => return refuse(StatusCode::FORBIDDEN, r.to_string()),
    };
    if *game.stop.borrow() {
        return refuse(StatusCode::SERVICE_UNAVAILABLE, "the server is stopping");
    }
    let Some(on_upgrade) = req.extensions_mut().remove::<hyper::upgrade::OnUpgrade>() else {
        return refuse(
            StatusCode::INTERNAL_SERVER_ERROR,
            "the connection cannot be upgraded",
        );
    };
    let accept = derive_accept_key(key.as_bytes());
    let slot = game.take_player(peer.addr.ip());
    tokio::spawn(async move {
        let Ok(upgraded) = on_upgrade.await else {
            return;
        };
        let config = WebSocketConfig::default()
            .max_message_size(Some(MAX_FRAME))
            .max_frame_size(Some(MAX_FRAME))
            .max_write_buffer_size(1 << 20);
        let ws =
            WebSocketStream::from_raw_socket(TokioIo::new(upgraded), Role::Server, Some(config))
                .await;
        connection(ws, game, kind, peer, slot).await;
    });
    let mut resp = StatusCode::SWITCHING_PROTOCOLS.into_response();
    let h = resp.headers_mut();
    h.insert(header::UPGRADE, HeaderValue::from_static("websocket"));
    h.insert(header::CONNECTION, HeaderValue::from_static("upgrade"));
    if let Ok(v) = HeaderValue::from_str(&accept) {
        h.insert(header::SEC_WEBSOCKET_ACCEPT, v);
    }
    resp
}

/// Sends the queued messages in order, each within `timeout`; returns the sink when the
/// queue closes or a close frame was sent, `None` when the player stopped reading.
async fn write_all(
    mut sink: SplitSink<Ws, Message>,
    mut rx: mpsc::Receiver<Message>,
    timeout: Duration,
) -> Option<SplitSink<Ws, Message>> {
    while let Some(m) = rx.recv().await {
        let close = matches!(m, Message::Close(_));
        match tokio::time::timeout(timeout, sink.send(m)).await {
            Ok(Ok(())) => {}
            _ => return None,
        }
        if close {
            break;
        }
    }
    Some(sink)
}

/// Reads and discards what the client is still sending (at most 32 MiB, 1 s).
async fn drain(io: &mut TokioIo<hyper::upgrade::Upgraded>) {
    let mut buf = vec![0u8; 64 * 1024];
    let mut total = 0usize;
    let _ = tokio::time::timeout(Duration::from_secs(1), async {
        while let Ok(n) = io.read(&mut buf).await {
            total += n;
            if n == 0 || total > 32 << 20 {
                break;
            }
        }
    })
    .await;
}

/// A close reason fits a control frame (≤ 123 bytes), cut at a character boundary.
fn short_reason(reason: &str) -> String {
    let mut out = String::new();
    for c in reason.chars() {
        if out.len() + c.len_utf8() > 120 {
            break;
        }
        out.push(c);
    }
    out
}

async fn connection(
    ws: Ws,
    game: Arc<Game>,
    kind: PlayerKind,
    peer: Peer,
    slot: Result<Slot, String>,
) {
    let limits = game.config.limits;
    let (sink, mut stream) = ws.split();
    let (out, rx) = mpsc::channel::<Message>(limits.outgoing_queue.max(8));
    let writer = tokio::spawn(write_all(sink, rx, limits.send_timeout));
    // The player stays counted until its close frame is out (the shutdown waits for that).
    let (close, slot) = match slot {
        Err(why) => (Some(Close::new(1013, why)), None),
        Ok(slot) => (play(&mut stream, &out, &game, kind).await, Some(slot)),
    };
    if let Some(c) = &close {
        let error = ServerMsg::Error {
            message: c.reason.clone(),
        };
        if let Ok(text) = serde_json::to_string(&error) {
            let _ = out.try_send(Message::text(text));
        }
        let _ = out.try_send(Message::Close(Some(CloseFrame {
            code: CloseCode::from(c.code),
            reason: short_reason(&c.reason).into(),
        })));
    }
    drop(out);
    let sink = tokio::time::timeout(Duration::from_secs(1), writer).await;
    drop(slot);
    if let (Some(c), Ok(Ok(Some(sink)))) = (close, sink) {
        if c.drain {
            if let Ok(mut ws) = sink.reunite(stream) {
                drain(ws.get_mut()).await;
            }
        }
    }
    drop(peer);
}

struct Running {
    id: u64,
    session: Session,
    next: Instant,
    /// Whether a step was simulated with a nonzero command (an episode without is not
    /// recorded: PROTOCOL.md `end`).
    moved: bool,
}

struct Player {
    id: u64,
    kind: PlayerKind,
    name: String,
    assist: bool,
}

fn outcome_name(o: Outcome) -> String {
    serde_json::to_value(o)
        .ok()
        .and_then(|v| v.as_str().map(str::to_string))
        .unwrap_or_else(|| format!("{o:?}").to_lowercase())
}

/// Queues `msg` for the player; `false` when the player is gone or not reading.
fn push(out: &mpsc::Sender<Message>, msg: &ServerMsg) -> bool {
    match serde_json::to_string(msg) {
        Ok(text) => out.try_send(Message::text(text)).is_ok(),
        Err(_) => false,
    }
}

/// Ends `run`: records it (unless the player never moved) and tells the player; certifies
/// it live unless the server is stopping.
async fn finish_episode(
    out: &mpsc::Sender<Message>,
    game: &Arc<Game>,
    player: &Player,
    run: Running,
    ending: Ending,
    live: bool,
) -> Result<(), Close> {
    let aborted = ending == Ending::Aborted;
    let steps = run.session.steps() as u64;
    let h = game.config.scenario.h;
    let id = run.id;
    let end = |outcome: String, file: Option<String>| ServerMsg::End {
        id,
        outcome,
        steps,
        t: steps as f64 * h,
        recorded: file.is_some(),
        file,
    };
    if !run.moved {
        game.empty.fetch_add(1, Ordering::Relaxed);
        let outcome = match ending {
            Ending::Goal => "goal",
            Ending::Unsafe => "unsafe",
            Ending::Timeout => "timeout",
            Ending::Aborted => "aborted",
        };
        push(out, &end(outcome.into(), None));
        return Ok(());
    }
    let kind = player.kind.source_kind();
    let name = player.name.clone();
    let episode = {
        // The validated re-run is CPU work: a few at a time, never a thread per player.
        let _permit = game.rollouts.acquire().await;
        tokio::task::spawn_blocking(move || run.session.record(id, kind, &name, aborted))
            .await
            .map_err(|e| Close::new(1011, format!("recording failed: {e}")))?
    };
    let outcome = outcome_name(episode.end.outcome);
    let recorded = game
        .recorder
        .record(kind, episode.clone())
        .await
        .map_err(|e| Close::new(1011, format!("recording failed: {e}")))?;
    game.recorded.fetch_add(1, Ordering::Relaxed);
    push(
        out,
        &end(outcome, Some(recorded.path.display().to_string())),
    );
    if live {
        game.live.submit(LiveJob {
            player: player.id,
            episode,
            source: recorded.source,
        });
    }
    Ok(())
}

/// The hello, or how to close.
fn hello(text: &str, kind: PlayerKind, game: &Game) -> Result<Player, Close> {
    let code = if text.len() > MAX_CLIENT_FRAME {
        1009
    } else {
        1008
    };
    match parse_client(text) {
        Ok(ClientMsg::Hello {
            name,
            kind: claimed,
            assist,
        }) => {
            if let Some(c) = claimed.filter(|c| *c != kind) {
                return Err(Close::new(
                    1008,
                    format!("this connection's token makes it {kind}; it cannot record as {c}"),
                ));
            }
            let name: String = name
                .unwrap_or_default()
                .chars()
                .filter(|c| !c.is_control())
                .collect();
            let name = name.trim();
            Ok(Player {
                id: game.next_player.fetch_add(1, Ordering::Relaxed),
                kind,
                name: if name.is_empty() { "anonymous" } else { name }.to_string(),
                assist: assist.unwrap_or(true),
            })
        }
        Ok(_) => Err(Close::new(1008, "the first message must be hello")),
        Err(e) => Err(Close::new(code, e)),
    }
}

/// The player's loop, from hello to the end; returns how to close (`None`: the player left).
async fn play(
    stream: &mut SplitStream<Ws>,
    out: &mpsc::Sender<Message>,
    game: &Arc<Game>,
    kind: PlayerKind,
) -> Option<Close> {
    let limits = game.config.limits;
    let mut stop = game.stop.subscribe();
    let first = tokio::select! {
        m = tokio::time::timeout(limits.hello_timeout, stream.next()) => m,
        _ = crate::server::stopped(&mut stop) => return Some(Close::stopping()),
    };
    let text = match first {
        Err(_) => {
            return Some(Close::new(
                1008,
                format!("no hello within {} s", limits.hello_timeout.as_secs()),
            ))
        }
        Ok(None | Some(Ok(Message::Close(_)))) => return None,
        Ok(Some(Ok(Message::Text(t)))) => t,
        Ok(Some(Ok(Message::Binary(_)))) => {
            return Some(Close::new(
                1003,
                "binary frames are not part of the protocol",
            ))
        }
        Ok(Some(Ok(_))) => return Some(Close::new(1008, "the first message must be hello")),
        Ok(Some(Err(e))) => return frame_error(&e),
    };
    let player = match hello(text.as_str(), kind, game) {
        Ok(p) => p,
        Err(c) => return Some(c),
    };
    let s = &game.config.scenario;
    let assist =
        player.assist || s.plant.seam().game_command() == playsafe_plants::GameCommand::Velocity;
    let (command, speeds) = crate::session::stick(s);
    let welcome = ServerMsg::Welcome {
        player: player.id,
        kind,
        scenario: serde_json::to_value(playsafe_certify::cert_scenario(s)).unwrap_or_default(),
        h: s.h,
        rate_hz: game.config.speed / s.h,
        cap: game.config.cap,
        assist,
        command,
        speeds,
        coverage: game.coverage(),
    };
    if !push(out, &welcome) {
        return None;
    }
    let mut events = game.events.subscribe();
    let period = Duration::from_secs_f64(s.h / game.config.speed.max(1e-3));
    let mut running: Option<Running> = None;
    let mut command = [0.0f64; 2];
    let mut idle_at = Instant::now() + limits.idle_timeout;
    // Ends the running episode as aborted (the player left, lagged or the server stops).
    macro_rules! leave {
        ($close:expr, $live:expr) => {{
            if let Some(run) = running.take() {
                if let Err(c) =
                    finish_episode(out, game, &player, run, Ending::Aborted, $live).await
                {
                    return Some(c);
                }
            }
            return $close;
        }};
    }
    loop {
        let deadline = running.as_ref().map(|r| r.next);
        let tick = async move {
            match deadline {
                Some(t) => tokio::time::sleep_until(t).await,
                None => std::future::pending::<()>().await,
            }
        };
        let idle = running.is_none();
        tokio::select! {
            biased;
            _ = crate::server::stopped(&mut stop) => leave!(Some(Close::stopping()), false),
            msg = stream.next() => {
                idle_at = Instant::now() + limits.idle_timeout;
                let text = match msg {
                    Some(Ok(Message::Text(t))) => t,
                    Some(Ok(Message::Binary(_))) => leave!(
                        Some(Close::new(1003, "binary frames are not part of the protocol")),
                        true
                    ),
                    Some(Ok(Message::Ping(_) | Message::Pong(_) | Message::Frame(_))) => continue,
                    Some(Ok(Message::Close(_))) | None => leave!(None, true),
                    Some(Err(e)) => leave!(frame_error(&e), true),
                };
                let code = if text.len() > MAX_CLIENT_FRAME { 1009 } else { 1008 };
                match parse_client(text.as_str()) {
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
                        if !push(out, &msg) {
                            return None;
                        }
                        command = [0.0, 0.0];
                        running = Some(Running {
                            id,
                            session,
                            next: Instant::now() + Duration::from_secs_f64(game.config.countdown),
                            moved: false,
                        });
                    }
                    Ok(ClientMsg::Start) => {}
                    Ok(ClientMsg::Input { command: c }) => command = c,
                    Ok(ClientMsg::Abort) => {
                        if let Some(run) = running.take() {
                            if let Err(c) = finish_episode(out, game, &player, run, Ending::Aborted, true).await {
                                return Some(c);
                            }
                        }
                    }
                    Ok(ClientMsg::Hello { .. }) => {
                        leave!(Some(Close::new(1008, "hello was already received")), true)
                    }
                    Err(e) => leave!(Some(Close::new(code, e)), true),
                }
            }
            ev = events.recv() => {
                match ev {
                    Ok(text) => {
                        if out.try_send(Message::text(text.as_str())).is_err() {
                            leave!(None, true);
                        }
                    }
                    Err(broadcast::error::RecvError::Lagged(_)) => {}
                    Err(broadcast::error::RecvError::Closed) => leave!(None, true),
                }
            }
            () = tick => {
                let Some(run) = running.as_mut() else { continue };
                run.moved |= command != [0.0, 0.0];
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
                if !push(out, &msg) {
                    // Not reading: the episode is recorded as aborted.
                    leave!(None, true);
                }
                if let Some(ending) = st.ending {
                    let run = running.take().expect("running");
                    if let Err(c) = finish_episode(out, game, &player, run, ending, true).await {
                        return Some(c);
                    }
                }
            }
            () = tokio::time::sleep_until(idle_at), if idle => {
                return Some(Close::new(
                    1001,
                    format!("idle for {} minutes", limits.idle_timeout.as_secs().div_ceil(60)),
                ));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn close_reasons_fit_a_control_frame() {
        let long = "é".repeat(200);
        let r = short_reason(&long);
        assert!(r.len() <= 120 && r.len() >= 118, "{}", r.len());
        assert!(r.chars().all(|c| c == 'é'));
        assert_eq!(short_reason("ok"), "ok");
    }
}
