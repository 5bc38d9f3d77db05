//! A game server in process on a loopback port, and clients that connect to it the way the
//! page (page token, its own Origin) and the operator model (its token) do.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use playsafe_game::protocol::ServerMsg;
use playsafe_game::{serve, Game, GameConfig};
use playsafe_plants::Scenario;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::http::HeaderValue;
use tokio_tungstenite::tungstenite::Message;

pub type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

pub fn scenario(name: &str) -> Scenario {
    Scenario::resolve(
        name,
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets"),
    )
    .unwrap()
}

/// The configuration of the tests: recordings and the live certificate in `dir`, no
/// countdown.
pub fn config(dir: &Path, name: &str, speed: f64) -> GameConfig {
    let mut cfg = GameConfig::new(scenario(name), dir.to_path_buf(), dir.to_path_buf());
    cfg.cert_out = Some(dir.join("live.cert.json"));
    cfg.speed = speed;
    cfg.countdown = 0.0;
    cfg
}

pub struct Server {
    pub addr: SocketAddr,
    pub game: Arc<Game>,
    pub stop: tokio::sync::oneshot::Sender<()>,
    pub handle: tokio::task::JoinHandle<std::io::Result<Vec<PathBuf>>>,
}

impl Server {
    /// The operator model's URL (with its token).
    pub fn bot_url(&self) -> String {
        format!(
            "ws://{}/ws?token={}",
            self.addr,
            self.game.access().bot_token()
        )
    }

    /// The page's own origin.
    pub fn origin(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// Connects like the page: the page token and the page's Origin.
    pub async fn human(&self) -> Ws {
        let token = self.game.access().page_token().to_string();
        connect(self.addr, Some(&token), Some(&self.origin()))
            .await
            .unwrap()
    }

    /// Stops the server and returns its files.
    pub async fn stop(self) -> Vec<PathBuf> {
        let _ = self.stop.send(());
        self.handle.await.unwrap().unwrap()
    }
}

pub async fn start(cfg: GameConfig) -> Server {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let game = Game::new(cfg, addr).unwrap();
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let handle = tokio::spawn(serve(listener, game.clone(), async {
        let _ = rx.await;
    }));
    Server {
        addr,
        game,
        stop,
        handle,
    }
}

/// A WebSocket to `/ws` with an optional token and Origin header.
pub async fn connect(
    addr: SocketAddr,
    token: Option<&str>,
    origin: Option<&str>,
) -> Result<Ws, tokio_tungstenite::tungstenite::Error> {
    let url = match token {
        Some(t) => format!("ws://{addr}/ws?token={t}"),
        None => format!("ws://{addr}/ws"),
    };
    let mut req = url.into_client_request()?;
    if let Some(o) = origin {
        req.headers_mut()
            .insert("origin", HeaderValue::from_str(o).unwrap());
    }
    Ok(tokio_tungstenite::connect_async(req).await?.0)
}

/// Sends one JSON text frame.
pub async fn send(ws: &mut Ws, v: serde_json::Value) {
    ws.send(Message::Text(v.to_string().into())).await.unwrap();
}

/// The next protocol message, or the close code (`Err`) — within 20 s.
pub async fn next(ws: &mut Ws) -> Result<ServerMsg, Option<u16>> {
    loop {
        let m = tokio::time::timeout(Duration::from_secs(20), ws.next())
            .await
            .expect("server silent for 20 s");
        match m {
            Some(Ok(Message::Text(t))) => return Ok(serde_json::from_str(&t).unwrap()),
            Some(Ok(Message::Close(f))) => return Err(f.map(|f| u16::from(f.code))),
            None | Some(Err(_)) => return Err(None),
            Some(Ok(_)) => {}
        }
    }
}
