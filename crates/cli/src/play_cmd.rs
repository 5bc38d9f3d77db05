//! `playsafe play` (the game server) and `playsafe bot` (the operator model), issue 8.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use anyhow::anyhow;
use playsafe_game::bot::{play, BotSettings};
use playsafe_game::{serve, Game, GameConfig, ServerLimits};
use playsafe_plants::Scenario;

use crate::display::{self, num};
use crate::limits::{self, MAX_COUNTDOWN, MAX_EPISODES, MAX_PLAYERS, MAX_SPEED};
use crate::Failure;

/// Arguments of `playsafe play`.
#[derive(clap::Args)]
pub struct PlayArgs {
    /// The scenario to play (a name in the datasets folder, or a scenario file).
    #[arg(long)]
    scenario: String,
    /// Address to listen on. Loopback by default; anything else exposes the game to the network.
    #[arg(long, default_value = "127.0.0.1:8080")]
    bind: String,
    /// Folder for the recordings (`human/` and `operator-model/` inside); default
    /// `<datasets>/<scenario>/`.
    #[arg(long, value_name = "DIR")]
    dataset: Option<PathBuf>,
    /// Rewrite the live certificate here after every certification.
    #[arg(long, value_name = "FILE")]
    cert_out: Option<PathBuf>,
    /// Simulation speed relative to real time, in (0, 1000] (tests and bots use > 1).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    speed: f64,
    /// The human command's cap, a fraction of the input bound in (0, 1] (the feedback keeps
    /// the rest).
    #[arg(long, default_value_t = 0.6, allow_negative_numbers = true)]
    cap: f64,
    /// Countdown before each episode, seconds, in [0, 3600].
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    countdown: f64,
    /// Also accept players from a page served at this origin (e.g. a reverse proxy's
    /// `https://play.example.org`); repeatable. The page's own origin is always accepted.
    #[arg(long, value_name = "ORIGIN")]
    allow_origin: Vec<String>,
    /// Players at once (more are asked to come back later), in [1, 10000].
    #[arg(long, default_value_t = ServerLimits::default().max_players)]
    max_players: usize,
    /// Players from one IP address at once, in [1, --max-players].
    #[arg(long, default_value_t = ServerLimits::default().max_players_per_address)]
    max_players_per_address: usize,
    /// Blend live (DESIGN.md §2.3): while the plays leave Init uncovered, blends of them
    /// fill the gaps in the live cover; they are written to
    /// `<dataset>/external/live-blends-<unix ms>-<pid>.mcap`, which the live certificate cites.
    #[arg(long)]
    blend: bool,
}

fn config(
    scenario: Scenario,
    datasets: &Path,
    dataset: Option<PathBuf>,
    cert_out: Option<PathBuf>,
    speed: f64,
    cap: f64,
    countdown: f64,
) -> Result<GameConfig, Failure> {
    if !(speed > 0.0 && speed <= MAX_SPEED) {
        return Err(Failure::Input(anyhow!(
            "--speed {}: must be positive and at most {MAX_SPEED} (one step h every h/{MAX_SPEED} s)",
            num(speed)
        )));
    }
    if !(cap > 0.0 && cap <= 1.0) {
        return Err(Failure::Input(anyhow!(
            "--cap {}: must be in (0, 1]",
            num(cap)
        )));
    }
    if !(0.0..=MAX_COUNTDOWN).contains(&countdown) {
        return Err(Failure::Input(anyhow!(
            "--countdown {}: must be from 0 to {MAX_COUNTDOWN} s",
            num(countdown)
        )));
    }
    if let Err(e) = playsafe_certify::suggestable(&scenario) {
        return Err(Failure::Input(anyhow!(
            "{}: not playable: {e}",
            scenario.name
        )));
    }
    let dataset_dir = dataset.unwrap_or_else(|| datasets.join(&scenario.name));
    // The live certificate names the recordings relative to the dataset root (DESIGN.md §4.1):
    // they must be recorded inside it.
    let data_root = crate::data_root(datasets);
    if cert_out.is_some() && !crate::inside(&dataset_dir, &data_root) {
        return Err(Failure::Input(anyhow!(
            "--dataset {}: outside the dataset root {}, so a live certificate (--cert-out) could not name its recordings (DESIGN.md §4.1); record inside it, or choose the datasets folder with --datasets",
            crate::display::path(&dataset_dir),
            crate::display::path(&data_root)
        )));
    }
    Ok(GameConfig {
        dataset_dir,
        scenario,
        cert_out,
        data_root,
        speed,
        cap,
        countdown,
        allow_origins: Vec::new(),
        limits: ServerLimits::default(),
        blend: false,
    })
}

/// The URLs a person can open for a server listening on `local`: for an unspecified bind
/// (`0.0.0.0`, `::`) one per address of the machine, else the bound address.
fn page_urls(local: SocketAddr) -> Vec<String> {
    let url = |ip: std::net::IpAddr| match ip {
        std::net::IpAddr::V4(v4) => format!("http://{v4}:{}/", local.port()),
        std::net::IpAddr::V6(v6) => format!("http://[{v6}]:{}/", local.port()),
    };
    if !local.ip().is_unspecified() {
        return vec![url(local.ip())];
    }
    let mut ips = playsafe_game::addrs::interface_addresses();
    if local.is_ipv4() {
        ips.retain(|a| a.is_ipv4());
    }
    // The machine's other addresses first: those are what other people open.
    ips.sort_by_key(|a| a.is_loopback());
    ips.into_iter().map(url).collect()
}

fn runtime() -> Result<tokio::runtime::Runtime, Failure> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| Failure::Input(anyhow!("cannot start the async runtime: {e}")))
}

/// Runs `playsafe play` until Ctrl-C.
pub fn run(args: PlayArgs, datasets: &Path) -> Result<(), Failure> {
    let scenario = Scenario::resolve(&args.scenario, datasets)?;
    let addr: SocketAddr = args
        .bind
        .parse()
        .map_err(|e| Failure::Input(anyhow!("--bind {}: {e}", args.bind)))?;
    let cfg = config(
        scenario,
        datasets,
        args.dataset,
        args.cert_out,
        args.speed,
        args.cap,
        args.countdown,
    )?;
    let mut cfg = cfg;
    cfg.blend = args.blend;
    let limits = ServerLimits::default();
    limits::count(
        "--max-players",
        args.max_players,
        limits::MAX_GAME_PLAYERS,
        "players at once",
        "run several servers for more",
    )?;
    limits::count(
        "--max-players-per-address",
        args.max_players_per_address,
        limits::MAX_GAME_PLAYERS,
        "players at once",
        "run several servers for more",
    )?;
    cfg.limits = ServerLimits {
        max_players: args.max_players,
        max_players_per_address: args.max_players_per_address.min(args.max_players),
        ..limits
    };
    for o in &args.allow_origin {
        playsafe_game::access::parse_origin(o)
            .map_err(|e| Failure::Input(anyhow!("--allow-origin {e}")))?;
    }
    cfg.allow_origins = args.allow_origin.clone();
    let repaired = playsafe_game::repair::repair_recordings(&cfg.dataset_dir);
    let rt = runtime()?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| Failure::Input(anyhow!("cannot listen on {addr}: {e}")))?;
        let local = listener.local_addr().map_err(|e| anyhow!("{e}"))?;
        if !local.ip().is_loopback() {
            eprintln!("warning: listening on {local}, reachable from the network");
        }
        let urls = page_urls(local);
        println!(
            "playsafe play: {} — open {} in a browser (Ctrl-C to stop)",
            cfg.scenario.name,
            urls.first().map_or_else(|| format!("http://{local}/"), String::clone)
        );
        for u in urls.iter().skip(1) {
            println!("  or {u}");
        }
        println!(
            "recording to {}/{{human,operator-model}}/; every episode is flushed when it ends",
            cfg.dataset_dir.display()
        );
        for line in repaired {
            println!("{}", display::safe(&line));
        }
        let game = Game::new(cfg, local).map_err(|e| Failure::Input(anyhow!("{e}")))?;
        let ws = match local.ip() {
            ip if ip.is_unspecified() => format!("127.0.0.1:{}", local.port()),
            std::net::IpAddr::V6(v6) => format!("[{v6}]:{}", local.port()),
            std::net::IpAddr::V4(v4) => format!("{v4}:{}", local.port()),
        };
        println!(
            "operator model: playsafe bot --url 'ws://{ws}/ws?token={}' (the token records as operator-model; keep it private)",
            game.access().bot_token()
        );
        let files = serve(listener, game.clone(), async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await
        .map_err(|e| anyhow!("server: {e}"))?;
        println!(
            "{} episode(s) recorded; {} without any input not recorded; {} not certified live (queue full)",
            game.recorded_episodes(),
            game.empty_episodes(),
            game.uncertified_episodes()
        );
        for f in files {
            println!("finished {}", f.display());
        }
        Ok::<(), Failure>(())
    })
}

/// Arguments of `playsafe bot`.
#[derive(clap::Args)]
pub struct BotArgs {
    /// The scenario (with --serve; a connected server says its own).
    #[arg(long)]
    scenario: Option<String>,
    /// Episodes per player (at most 100,000).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    episodes: usize,
    /// Concurrent simulated players (at most 64).
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    players: usize,
    /// The game server's WebSocket URL (default: start one in-process, see --serve).
    #[arg(long, value_name = "URL")]
    url: Option<String>,
    /// Start an in-process server on a loopback port and record into --dataset.
    #[arg(long)]
    serve: bool,
    /// With --serve: the recordings folder (default `<datasets>/<scenario>/`).
    #[arg(long, value_name = "DIR")]
    dataset: Option<PathBuf>,
    /// With --serve: simulation speed relative to real time, in (0, 1000].
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    speed: f64,
    /// Seed of the player's noise and timing.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Play without the assist (hard on the rigid object).
    #[arg(long)]
    no_assist: bool,
    /// With --serve: blend live, as `playsafe play --blend` (DESIGN.md §2.3): the blends the
    /// cover uses are written to the recordings folder's `external/`.
    #[arg(long)]
    blend: bool,
    /// Stop once the live cover says Init is covered, and say after how many episodes (of all
    /// players) it was; --episodes is then the most each player plays.
    #[arg(long)]
    until_covered: bool,
    /// The operator model's token of a running `playsafe play` (it prints the whole URL,
    /// token included); added to --url as `?token=`.
    #[arg(long)]
    token: Option<String>,
}

/// Runs `playsafe bot`: simulated players over the game's WebSocket protocol; their episodes
/// are recorded by the server with source kind `operator-model`.
pub fn bot(args: BotArgs, datasets: &Path) -> Result<(), Failure> {
    let more = "run several bots for more";
    limits::count(
        "--players",
        args.players,
        MAX_PLAYERS,
        "players of one bot (each is a session the server steps in real time)",
        more,
    )?;
    limits::count(
        "--episodes",
        args.episodes,
        MAX_EPISODES,
        "episodes per player",
        more,
    )?;
    let rt = runtime()?;
    rt.block_on(async move {
        let (url, server) = match (&args.url, args.serve) {
            (Some(_), false) if args.blend => {
                return Err(Failure::Input(anyhow!(
                    "--blend blends in the server this bot starts (--serve); for a running `playsafe play`, start that with --blend"
                )))
            }
            (Some(u), false) => {
                let url = match &args.token {
                    Some(t) if t.chars().all(|c| c.is_ascii_hexdigit()) => {
                        format!("{u}{}token={t}", if u.contains('?') { '&' } else { '?' })
                    }
                    Some(_) => return Err(Failure::Input(anyhow!("--token: hex digits only"))),
                    None => u.clone(),
                };
                (url, None)
            }
            (None, true) => {
                let name = args
                    .scenario
                    .as_ref()
                    .ok_or_else(|| Failure::Input(anyhow!("--serve needs --scenario")))?;
                let scenario = Scenario::resolve(name, datasets)?;
                let mut cfg = config(scenario, datasets, args.dataset.clone(), None, args.speed, 0.6, 0.0)?;
                cfg.blend = args.blend;
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
                    .await
                    .map_err(|e| anyhow!("cannot listen on loopback: {e}"))?;
                let local = listener.local_addr().map_err(|e| anyhow!("{e}"))?;
                let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
                let game = Game::new(cfg, local).map_err(|e| Failure::Input(anyhow!("{e}")))?;
                let url = format!("ws://{local}/ws?token={}", game.access().bot_token());
                let handle = tokio::spawn(serve(listener, game, async {
                    let _ = stop_rx.await;
                }));
                (url, Some((stop_tx, handle)))
            }
            _ => {
                return Err(Failure::Input(anyhow!(
                    "give either --url ws://HOST:PORT/ws of a running `playsafe play`, or --serve --scenario S"
                )))
            }
        };
        let started = std::time::Instant::now();
        let mut tasks = Vec::new();
        for p in 0..args.players {
            let settings = BotSettings {
                name: format!("operator-model-{p}"),
                episodes: args.episodes,
                seed: args.seed.wrapping_add(p as u64),
                assist: !args.no_assist,
                until_covered: args.until_covered,
                ..BotSettings::default()
            };
            let url = url.clone();
            tasks.push(tokio::spawn(async move { play(&url, &settings).await }));
        }
        let mut failed = Vec::new();
        let (mut episodes, mut dropped, mut steps) = (0, 0, 0);
        let mut covered: Option<playsafe_game::protocol::CoverageMsg> = None;
        let mut last: Option<playsafe_game::protocol::CoverageMsg> = None;
        let mut outcomes = std::collections::BTreeMap::<String, usize>::new();
        for (p, t) in tasks.into_iter().enumerate() {
            match t.await {
                Ok(Ok(r)) => {
                    episodes += r.episodes;
                    dropped += r.dropped_steps;
                    steps += r.steps_received;
                    for o in r.outcomes {
                        *outcomes.entry(o).or_default() += 1;
                    }
                    if let Some(c) = r.covered {
                        if covered.as_ref().is_none_or(|b| c.episodes < b.episodes) {
                            covered = Some(c);
                        }
                    }
                    if let Some(c) = r.coverage {
                        if last.as_ref().is_none_or(|b| c.episodes > b.episodes) {
                            last = Some(c);
                        }
                    }
                }
                Ok(Err(e)) => failed.push(format!("player {p}: {}", display::error(&e))),
                Err(e) => failed.push(format!("player {p}: {e}")),
            }
        }
        println!(
            "{} player(s), {episodes} episodes in {:.1} s: {}; {steps} steps received, {dropped} dropped",
            args.players,
            started.elapsed().as_secs_f64(),
            outcomes
                .iter()
                .map(|(o, n)| format!("{n} {}", display::safe(o)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        match (&covered, &last) {
            (Some(c), _) => println!(
                "Init covered (certified live) after {} episode{} of all players: {} valid, {} in the cover{}",
                c.episodes,
                if c.episodes == 1 { "" } else { "s" },
                c.valid_episodes,
                c.shares.iter().map(|s| s.trajectories).sum::<usize>(),
                if c.blends > 0 { format!(" ({} of them blends)", c.blends) } else { String::new() }
            ),
            (None, Some(c)) if args.until_covered => println!(
                "Init not covered after {} episode{} of all players: {:.3}% certified ({} valid)",
                c.episodes,
                if c.episodes == 1 { "" } else { "s" },
                100.0 * c.fraction,
                c.valid_episodes
            ),
            _ => {}
        }
        if let Some((stop, handle)) = server {
            let _ = stop.send(());
            if let Ok(Ok(files)) = handle.await {
                for f in files {
                    println!("recorded {}", f.display());
                }
            }
        }
        if !failed.is_empty() {
            return Err(Failure::Reported(anyhow!("{}", failed.join("; "))));
        }
        Ok(())
    })
}
