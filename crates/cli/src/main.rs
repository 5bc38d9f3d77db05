//! `playsafe`: from demonstrated trajectories to a certified controller (see README.md).
//!
//! Exit codes: 0 success, 1 a reported failure (e.g. a run that left the transform's domain),
//! 2 bad usage or bad input (unreadable or invalid files, wrong arguments).

mod bag_cmd;
mod certify_cmd;
mod compare_cmd;
mod dataset_cmd;
mod display;
mod export_cmd;
mod import_cmd;
mod limits;
mod plan_cmd;
mod play_cmd;
mod report_cmd;
mod sampled_cmd;
mod scale_cmd;
mod scenario_cmd;
mod scene_cmd;
mod simulate;
mod validate_cmd;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Turns demonstrated trajectories of a nonlinear plant into a feedback controller with a
/// safety certificate that an independent checker re-verifies exactly.
#[derive(Parser)]
#[command(name = "playsafe", version, about, long_about = None)]
struct Cli {
    /// Folder holding `<scenario>/scenario.toml` and the datasets. Defaults to
    /// $PLAYSAFE_DATASETS, else ./datasets whenever that folder exists, else the scenarios
    /// built into playsafe (its source tree's datasets/). Certificates name dataset files
    /// relative to the folder that holds it (the dataset root, DESIGN.md §4.1).
    #[arg(long, global = true, value_name = "DIR")]
    datasets: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Inspect scenarios: the plant, Init, Goal, Unsafe, input bound, h and T_max.
    Scenario {
        #[command(subcommand)]
        command: ScenarioCommand,
    },
    /// Inspect trajectory datasets (MCAP files, crates/dataset/FORMAT.md).
    Dataset {
        #[command(subcommand)]
        command: DatasetCommand,
    },
    /// Run the nonlinear plant open loop from an input sequence and record it as a dataset.
    ///
    /// The input CSV has a header row and one row per step h (m numbers), or rows
    /// `duration,v1,...,vm` holding the input for `duration` seconds. The run stops at the
    /// first sample in Goal, on entering Unsafe, at T_max, or when the inputs run out (so
    /// inputs past T_max are read and checked but not kept).
    Simulate(SimulateArgs),
    /// Plan valid nominal trajectories from initial states in Init and record them.
    ///
    /// A grid search in output space seeds sequential convex programming on the linear core
    /// (Clarabel); every plan is re-simulated on the nonlinear plant through its transform
    /// and written only if it reaches Goal by T_max, never enters Unsafe (checked between
    /// samples) and keeps the input bound. Infeasible starts are reported (exit code 1).
    Plan(plan_cmd::PlanArgs),
    /// Import sampled flat outputs (positions, e.g. a motion-capture log or another planner's
    /// trajectory) as new nominals and record them with source kind `external`.
    ///
    /// A quintic smoothing spline is fitted to each output; the nominal follows it as an
    /// exact ZOH trajectory of the linear core from the Init state of the first sample's
    /// position, is run on the nonlinear plant, and is written whatever its outcome (goal,
    /// unsafe, timeout, aborted): `playsafe certify` decides whether it is usable.
    Import(import_cmd::ImportArgs),
    /// Certify a scenario from datasets: validate every nominal, synthesise a contracting
    /// tube for each (SDP, with the search over the decay rate α), cover Init with the
    /// tubes' ellipses and write the certificate. Exit code 1 if Init is not fully covered.
    Certify(certify_cmd::CertifyArgs),
    /// Merge the partial certificates of `playsafe certify --shard I/N` (all N shards of one
    /// run): redo the cover proof over every shard's tubes, re-derive the chosen tubes from
    /// the datasets (their SHA-256s must match) and write the certificate — the same one an
    /// unsharded `playsafe certify` writes. Exit code 1 if Init is not fully covered.
    Merge(scale_cmd::MergeArgs),
    /// Check certificates with the independent exact checker (crate playsafe-check, which
    /// shares no code with the synthesis): the proof, the scenario file the certificate names
    /// (compared key by key) and the recorded episodes it cites (bit for bit, with the files'
    /// SHA-256). Prints `valid (…)`, `valid, with caveats: …` when the scenario or the data
    /// could not be compared, or `invalid: <first failed condition>`; exit 0 valid (1 with
    /// caveats under --strict), 1 some invalid, 2 unreadable.
    Check(certify_cmd::CheckArgs),
    /// Show which certified trajectory serves an initial state, and its feedback law.
    Controller(certify_cmd::ControllerArgs),
    /// Fly the certified controller on the nonlinear plant from many initial states (Init's
    /// corners and boundary, states the covered ellipses barely contain, uniform samples) and
    /// check every run at the fine RK4 step: Goal by the goal step, never Unsafe, the input
    /// bound. The certificate is first re-checked (with its datasets' SHA-256). Exit code 1 if
    /// any run violates the scenario (without --disturbance/--noise).
    Validate(validate_cmd::ValidateArgs),
    /// Compare how well trajectories from different sources (people, the operator model, the
    /// planner, external tools) cover Init: each dataset file or folder is certified alone;
    /// per source the valid fraction, covered radii, α, the coverage curve and the number of
    /// trajectories needed for full coverage.
    Compare(compare_cmd::CompareArgs),
    /// Who covered Init: each source's — each player's, for the game's recordings — share of
    /// a certificate's cover proof (the volume of the covered cells assigned to its
    /// trajectories), as a table, `--json` or `--csv`.
    Shares(compare_cmd::SharesArgs),
    /// Write a static HTML report of a certificate (no server needed to open it): the
    /// scenario with the nominals and their output tubes, the Init cover map, tube radii over
    /// time, the coverage curves of the given datasets, closed-loop validation and the
    /// checker's verdict.
    Report(report_cmd::ReportArgs),
    /// Serve the game: people steer the plant in a browser (open the printed URL), every
    /// episode is recorded (source `human`) and certified live; the page shows the tubes and
    /// the coverage of Init growing. Loopback only unless --bind says otherwise.
    Play(play_cmd::PlayArgs),
    /// The operator model: simulated players that play the game over its WebSocket protocol
    /// like a person (reaction delay, intermittent corrections, noise); the server records
    /// their episodes with source `operator-model`, never `human`.
    Bot(play_cmd::BotArgs),
    /// Export the controller of a sampled-data certificate (DESIGN.md §4.2) as code for the
    /// robot: `--lang c` writes a self-contained C99 library (`playsafe_controller.h`,
    /// `playsafe_controller.c`: the certificate's tables as `const` arrays, `ps_select` and
    /// `ps_step`, no heap) that computes exactly the certified sampled law. A continuous-time
    /// certificate is refused. `--lang rust` writes a `no_std` crate (no alloc, no unsafe) with
    /// the same tables and law: `Cargo.toml`, `src/lib.rs`, `src/tables.rs`.
    Export(export_cmd::ExportArgs),
    /// Write a certificate as a Foxglove scene in one MCAP file (opens in Foxglove with no
    /// code): `/playsafe/scene` (foxglove.SceneUpdate) draws Unsafe, Goal and Init, each
    /// nominal with its output tube as a swept band and the tube's disk moving over time, and
    /// the checker's verdict; `/playsafe/nominal_<id>` carries each nominal as a ROS 2
    /// nav_msgs/msg/Path.
    ExportScene(scene_cmd::SceneArgs),
    /// The main job: certify every shipped scenario from its shipped datasets and print
    /// one table; certificates go to certificates/.
    Demo {
        /// Folder for the certificates.
        #[arg(long, default_value = "certificates")]
        out: PathBuf,
        /// Folder for the HTML reports (one sub-folder per scenario).
        #[arg(long, default_value = "reports")]
        reports: PathBuf,
    },
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// Print one scenario in full, with its linear core (A, B, c, C).
    Show {
        /// A scenario name (e.g. rigid-object) or a path to a scenario.toml.
        scenario: String,
    },
    /// List the scenarios in the datasets folder.
    List,
}

#[derive(Subcommand)]
enum DatasetCommand {
    /// Summarise dataset files: episodes, sources, outcomes, durations.
    Info {
        /// MCAP files, or folders searched recursively for *.mcap.
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
        /// List every episode, not only the summary.
        #[arg(long)]
        episodes: bool,
        /// Read damaged or truncated files up to the damage, keeping complete episodes (with
        /// --bag: the topics of the part before the damage).
        #[arg(long)]
        recover: bool,
        /// Read the files as robot bags (any MCAP file, e.g. a ROS 2 bag): list each topic
        /// with its schema, encodings, message count and time span, and whether
        /// `playsafe import --bag` reads it.
        #[arg(long, conflicts_with = "episodes")]
        bag: bool,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Scenario name or path to a scenario.toml.
    #[arg(long)]
    scenario: String,
    /// Input CSV file(s); each becomes one episode.
    #[arg(long = "input", required = true, value_name = "FILE.csv")]
    inputs: Vec<PathBuf>,
    /// Output dataset (MCAP). Refuses to overwrite an existing file unless --force.
    #[arg(long)]
    out: PathBuf,
    /// What the CSV holds: plant inputs u, or linear-core inputs ω (driven through the
    /// exact transform; required for the quadrotor).
    #[arg(long, value_enum, default_value = "plant")]
    input_kind: simulate::InputKind,
    /// Initial offset d in the scenario's Init coordinates, e.g. `--from=-0.05,0.1`
    /// (default: the centre of Init).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    from: Option<Vec<f64>>,
    /// Source kind recorded in the dataset: `external` (inputs from outside playsafe) or
    /// `planner` (inputs produced by a planner). Simulated data is never `human`.
    #[arg(long, default_value = "external")]
    source: String,
    /// Source name recorded with each episode.
    #[arg(long, default_value = "playsafe simulate")]
    name: String,
    /// Largest RK4 step (s); each nominal step h is split evenly. From h/10,000 to h.
    #[arg(long, default_value_t = 1e-3, allow_negative_numbers = true)]
    rk4_step: f64,
    /// Overwrite --out if it exists.
    #[arg(long)]
    force: bool,
}

/// How a command failed.
pub enum Failure {
    /// Bad usage or unreadable/invalid input: exit code 2.
    Input(anyhow::Error),
    /// The command ran and reports a negative result: exit code 1.
    Reported(anyhow::Error),
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Input(e)
    }
}

impl From<playsafe_plants::ScenarioError> for Failure {
    fn from(e: playsafe_plants::ScenarioError) -> Self {
        Failure::Input(e.into())
    }
}

impl From<playsafe_dataset::DatasetError> for Failure {
    fn from(e: playsafe_dataset::DatasetError) -> Self {
        Failure::Input(e.into())
    }
}

impl From<playsafe_certify::record::RecordError> for Failure {
    fn from(e: playsafe_certify::record::RecordError) -> Self {
        Failure::Input(e.into())
    }
}

/// The datasets folder built into playsafe (its source tree's): the fallback when the user
/// has none.
fn built_in_datasets() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets")
}

/// The datasets folder: `--datasets`, else `$PLAYSAFE_DATASETS`, else `./datasets` whenever it
/// is a folder (whatever scenarios it holds), else the built-in one.
fn datasets_dir(flag: Option<PathBuf>) -> PathBuf {
    if let Some(dir) = flag {
        return dir;
    }
    if let Some(dir) = std::env::var_os("PLAYSAFE_DATASETS") {
        return PathBuf::from(dir);
    }
    let local = Path::new("datasets");
    if local.is_dir() {
        return local.to_path_buf();
    }
    built_in_datasets()
}

/// The dataset root of the datasets folder `datasets` (DESIGN.md §4.1): the folder that holds
/// it — the current folder for `./datasets`, the parent of `--datasets DIR` or
/// `$PLAYSAFE_DATASETS` —, or the current folder when `datasets` is the built-in folder (the
/// user has none of their own and only its scenario files are used). Certificates name their
/// dataset files relative to it, and `playsafe check` resolves them against it by default.
/// The current folder is spelled `.`.
pub(crate) fn data_root(datasets: &Path) -> PathBuf {
    let here = PathBuf::from(".");
    if datasets == built_in_datasets() {
        return here;
    }
    let parent = match datasets.canonicalize() {
        Ok(c) => c.parent().map(Path::to_path_buf),
        Err(_) => datasets.parent().map(Path::to_path_buf),
    };
    match parent {
        Some(p) if !p.as_os_str().is_empty() => {
            let cwd = std::env::current_dir().and_then(|c| c.canonicalize());
            if cwd.is_ok_and(|c| c == p) {
                here
            } else {
                p
            }
        }
        _ => here,
    }
}

/// Whether `path` (which need not exist yet) lies inside the folder `root`: its nearest
/// existing ancestor, canonical, with the rest of the path appended.
pub(crate) fn inside(path: &Path, root: &Path) -> bool {
    let Ok(root) = root.canonicalize() else {
        return false;
    };
    let mut rest = Vec::new();
    let mut p = path;
    loop {
        if let Ok(c) = p.canonicalize() {
            let full = rest
                .iter()
                .rev()
                .fold(c, |acc: PathBuf, part| acc.join(part));
            return full.starts_with(&root);
        }
        match (p.parent(), p.file_name()) {
            (Some(parent), Some(name)) => {
                rest.push(name.to_os_string());
                p = if parent.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    parent
                };
            }
            _ => return false,
        }
    }
}

/// A closed standard output (`playsafe plan … | head`) makes `println!` panic; that panic is
/// not a bug to report: it is silenced, and the unwinding still removes every uncommitted
/// temporary file (`playsafe_output::OutputFile`'s `Drop`) before the process exits.
fn quiet_broken_pipe() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if text.starts_with("failed printing to stdout") && text.contains("Broken pipe") {
            return;
        }
        report(info);
    }));
}

fn main() -> ExitCode {
    quiet_broken_pipe();
    let cli = Cli::parse();
    let explicit = cli.datasets.is_some();
    let datasets = datasets_dir(cli.datasets);
    let result = match cli.command {
        Command::Scenario { command } => match command {
            ScenarioCommand::Show { scenario } => scenario_cmd::show(&scenario, &datasets),
            ScenarioCommand::List => scenario_cmd::list(&datasets),
        },
        Command::Dataset { command } => match command {
            DatasetCommand::Info {
                files,
                bag: true,
                recover,
                ..
            } => bag_cmd::info(&files, recover),
            DatasetCommand::Info {
                files,
                episodes,
                recover,
                bag: false,
            } => dataset_cmd::info(&files, episodes, recover),
        },
        Command::Simulate(args) => dataset_cmd::simulate_cmd(args, &datasets),
        Command::Plan(args) => plan_cmd::run(args, &datasets),
        Command::Import(args) => import_cmd::run(args, &datasets),
        Command::Certify(args) => certify_cmd::run(args, &datasets),
        Command::Merge(args) => {
            scale_cmd::run_merge(args, &datasets).and_then(|r| certify_cmd::finish(&r))
        }
        Command::Controller(args) => certify_cmd::controller(args, &datasets),
        Command::Validate(args) => validate_cmd::run(args, &datasets),
        Command::Compare(args) => compare_cmd::run(args, &datasets),
        Command::Shares(args) => compare_cmd::shares(args),
        Command::Report(args) => report_cmd::run(args, &datasets),
        Command::Play(args) => play_cmd::run(args, &datasets),
        Command::Bot(args) => play_cmd::bot(args, &datasets),
        Command::Check(args) => certify_cmd::check(args, &datasets, explicit),
        Command::Export(args) => export_cmd::run(args, &datasets),
        Command::ExportScene(args) => scene_cmd::run(args, &datasets),
        Command::Demo { out, reports } => certify_cmd::demo(&datasets, &out, &reports),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Reported(e)) => {
            eprintln!("playsafe: {}", display::error(&e));
            ExitCode::from(1)
        }
        Err(Failure::Input(e)) => {
            eprintln!("playsafe: error: {}", display::error(&e));
            ExitCode::from(2)
        }
    }
}
