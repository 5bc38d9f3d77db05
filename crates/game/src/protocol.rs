//! The WebSocket messages of `PROTOCOL.md` (one JSON text frame each, tagged by `"type"`).

use serde::{Deserialize, Serialize};

/// Largest client frame accepted (bytes); larger ones close the connection.
pub const MAX_CLIENT_FRAME: usize = 4096;

/// Who a player is: the source kind recorded with its episodes (DESIGN.md §6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlayerKind {
    /// A person at the page.
    Human,
    /// The simulated player `playsafe bot`.
    OperatorModel,
}

impl PlayerKind {
    /// The dataset source kind its episodes are recorded with.
    pub fn source_kind(self) -> playsafe_dataset::SourceKind {
        match self {
            PlayerKind::Human => playsafe_dataset::SourceKind::Human,
            PlayerKind::OperatorModel => playsafe_dataset::SourceKind::OperatorModel,
        }
    }
}

impl std::fmt::Display for PlayerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.source_kind().fmt(f)
    }
}

/// What the player's stick commands (`welcome.command`, PROTOCOL.md), from the plant kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandKind {
    /// The stick sets the linear-core input `ω` (the rigid object, the point mass): with the
    /// assist an acceleration command with the drift cancelled.
    #[default]
    CoreInput,
    /// The stick sets a velocity — direction and speed — that the server tracks (the
    /// quadrotor, the car); the assist is always on.
    Velocity,
}

/// A message from a client.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ClientMsg {
    /// The first message.
    Hello {
        /// Display name (≤ 64 characters).
        #[serde(default)]
        name: Option<String>,
        /// The source kind the client expects to be recorded as (optional; the server decides
        /// it from the connection's token, and refuses a hello that claims another).
        #[serde(default)]
        kind: Option<PlayerKind>,
        /// Stabilising feedback in the loop (default on; always on for the quadrotor).
        #[serde(default)]
        assist: Option<bool>,
    },
    /// Ask for the next episode.
    Start,
    /// The commanded direction and magnitude (unit disk).
    Input {
        /// `[cx, cy]`.
        command: [f64; 2],
    },
    /// End the running episode.
    Abort,
}

/// A covered ellipse `{d : (d − center)ᵀ m (d − center) ≤ 1}` of Init offsets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EllipseMsg {
    /// Centre (the nominal's Init offset).
    pub center: [f64; 2],
    /// The 2×2 matrix.
    pub m: [[f64; 2]; 2],
}

/// What the page draws of a cover of a box Init in `p ≥ 3` dimensions (DESIGN.md §2.2
/// "Suggestions in p dimensions"): Init's box over two offsets cut into pixels, and each
/// pixel's covered share of the other offsets (for the point mass's `X, Y, Ẋ, Ẏ`: of the
/// start velocities from that start position).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoverMapMsg {
    /// The names of the two offsets drawn (Init's `vary`, e.g. `["X", "Y"]`).
    pub axes: [String; 2],
    /// Init's lower corner over them (offsets).
    pub lower: [f64; 2],
    /// Its upper corner.
    pub upper: [f64; 2],
    /// Pixels along each.
    pub n: [usize; 2],
    /// The covered share per pixel in `[0, 1]`, row by row: pixel `(i, j)` is
    /// `covered[j * n[0] + i]`, `i` along the first offset.
    pub covered: Vec<f64>,
}

/// The shared coverage state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoverageMsg {
    /// The dimension `p` of Init's offsets (2 unless Init varies velocities too).
    #[serde(default = "two")]
    pub dim: usize,
    /// For `p ≥ 3`, the coverage map (the ellipses are then empty).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub map: Option<CoverMapMsg>,
    /// Certified covered fraction of Init (a lower bound).
    pub fraction: f64,
    /// Init fully covered.
    pub complete: bool,
    /// Certified episodes so far.
    pub valid_episodes: usize,
    /// Blends of the plays in the cover (`playsafe play --blend`, DESIGN.md §2.3).
    #[serde(default)]
    pub blends: usize,
    /// Each source's — each player's — share of the cover, largest first
    /// (`playsafe_certify::shares`).
    #[serde(default)]
    pub shares: Vec<ShareMsg>,
    /// Episodes played so far (all players).
    pub episodes: usize,
    /// Largest covered-disk radius of one tube.
    pub largest_radius: f64,
    /// The ellipses used by the cover (2-D Init).
    pub ellipses: Vec<EllipseMsg>,
    /// The next suggested Init offset, `dim` numbers (absent when complete): the centre of
    /// the largest uncovered region (DESIGN.md §2.2).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub next: Option<Vec<f64>>,
    /// The next few suggested starts, best first (`next` is the first; for `p ≥ 3` the
    /// largest uncovered cells, `playsafe_coverage::suggest_boxes`): the server hands them out
    /// in turn to the players who start before the cover changes.
    #[serde(default)]
    pub gaps: Vec<Vec<f64>>,
}

fn two() -> usize {
    2
}

/// One player's (one source's) share of the live cover.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShareMsg {
    /// Source kind (`human`, `operator-model`, `external` for blends).
    pub kind: String,
    /// The player's (the source's) name.
    pub name: String,
    /// Its trajectories in the cover.
    pub trajectories: usize,
    /// Its share of the covered volume (the shares sum to 1).
    pub share: f64,
}

/// A message from the server.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum ServerMsg {
    /// The answer to `hello`.
    Welcome {
        /// This player's id.
        player: u64,
        /// The source kind this player's episodes are recorded as (decided by the server).
        kind: PlayerKind,
        /// The certificate's scenario object.
        scenario: serde_json::Value,
        /// Step `h` in seconds.
        h: f64,
        /// Simulation rate.
        rate_hz: f64,
        /// The human command's cap, a fraction of the input bound.
        cap: f64,
        /// Whether the assist is on.
        assist: bool,
        /// What the stick commands (absent from an older server: `core-input`).
        #[serde(default)]
        command: CommandKind,
        /// For a velocity command, the speeds `[released, full stick]` (m/s): the car keeps
        /// going at the first along its heading with the stick released.
        #[serde(skip_serializing_if = "Option::is_none", default)]
        speeds: Option<[f64; 2]>,
        /// The coverage so far.
        coverage: CoverageMsg,
    },
    /// A new episode.
    Episode {
        /// Episode id (unique per server run and dataset).
        id: u64,
        /// Init offset.
        offset: Vec<f64>,
        /// Initial plant state.
        x0: Vec<f64>,
        /// Seconds before the first step.
        countdown: f64,
    },
    /// After every simulated step.
    State {
        /// Step index.
        k: u64,
        /// Time.
        t: f64,
        /// Plant state.
        x: Vec<f64>,
        /// Output.
        y: [f64; 2],
        /// Plant input on the step just simulated.
        u: Vec<f64>,
        /// The player's command in force.
        command: [f64; 2],
    },
    /// The episode ended and was recorded.
    End {
        /// Episode id.
        id: u64,
        /// `goal`, `unsafe`, `timeout` or `aborted`.
        outcome: String,
        /// Steps simulated.
        steps: u64,
        /// Duration.
        t: f64,
        /// Whether it was recorded (an episode in which the player gave no input is not).
        recorded: bool,
        /// The dataset file it was recorded in (absent when not recorded).
        #[serde(skip_serializing_if = "Option::is_none", default)]
        file: Option<String>,
    },
    /// Live certification of a finished episode.
    Certified {
        /// Episode id.
        id: u64,
        /// The player who played it.
        player: u64,
        /// Whether it got a tube.
        valid: bool,
        /// The first reason it did not.
        reason: Option<String>,
        /// Radius of the disk of offsets its tube covers.
        radius: f64,
        /// Its decay rate.
        alpha: f64,
        /// `[x, y, r]`: nominal output and output-tube radius every few steps.
        tube: Vec<[f64; 3]>,
        /// Its covered ellipse.
        ellipse: Option<EllipseMsg>,
    },
    /// The shared coverage state changed.
    Coverage(CoverageMsg),
    /// Sent before closing a connection for a bad message.
    Error {
        /// What was wrong.
        message: String,
    },
}

/// Parses a client text frame; the error is the message sent back before closing.
pub fn parse_client(text: &str) -> Result<ClientMsg, String> {
    if text.len() > MAX_CLIENT_FRAME {
        return Err(format!(
            "frame of {} bytes exceeds {MAX_CLIENT_FRAME}",
            text.len()
        ));
    }
    let msg: ClientMsg = serde_json::from_str(text).map_err(|e| format!("bad message: {e}"))?;
    match &msg {
        ClientMsg::Input { command } if !command.iter().all(|c| c.is_finite()) => {
            Err("input: command must be finite".into())
        }
        ClientMsg::Hello { name: Some(n), .. } if n.chars().count() > 64 => {
            Err("hello: name longer than 64 characters".into())
        }
        _ => Ok(msg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_parse_and_bad_ones_are_rejected() {
        assert_eq!(
            parse_client(r#"{"type":"hello","name":"a","kind":"human"}"#).unwrap(),
            ClientMsg::Hello {
                name: Some("a".into()),
                kind: Some(PlayerKind::Human),
                assist: None
            }
        );
        assert_eq!(
            parse_client(r#"{"type":"input","command":[0.5,-1]}"#).unwrap(),
            ClientMsg::Input {
                command: [0.5, -1.0]
            }
        );
        assert_eq!(
            parse_client(r#"{"type":"hello"}"#).unwrap(),
            ClientMsg::Hello {
                name: None,
                kind: None,
                assist: None
            }
        );
        assert!(parse_client(r#"{"type":"hello","kind":"robot"}"#).is_err());
        assert!(parse_client(r#"{"type":"input","command":[1e999,0]}"#).is_err());
        assert!(parse_client(r#"{"type":"input","command":[0]}"#).is_err());
        assert!(parse_client(r#"{"type":"fly"}"#).is_err());
        assert!(parse_client(r#"{"type":"input","command":[0,0],"x":1}"#).is_err());
        assert!(parse_client(&"x".repeat(5000))
            .unwrap_err()
            .contains("exceeds"));
        let long = format!(
            r#"{{"type":"hello","name":"{}","kind":"human"}}"#,
            "n".repeat(65)
        );
        assert!(parse_client(&long).is_err());
        let s = serde_json::to_string(&ServerMsg::Error {
            message: "x".into(),
        })
        .unwrap();
        assert_eq!(s, r#"{"type":"error","message":"x"}"#);
    }
}
