//! `skycover`'s arguments (clap): one struct per subcommand. Checks that clap cannot express
//! (a finite positive number, a known mode) happen in [`crate::cli::commands`], once, before any
//! work starts.

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// The `skycover` command line.
#[derive(Parser)]
#[command(name = "skycover", version, about = "Coverage planner for UAV swarms")]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The response shape of `skycover evaluate`: which version of `POST /v*/evaluate` it prints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ApiVersion {
    /// Like `POST /v1/evaluate`: scenario, terms, reward_mode and reward at the top level,
    /// `metrics` the coverage metrics.
    V1,
    /// Like `POST /v2/evaluate`: `metrics` as in `POST /v1/plan` (scenario, terms, reward_mode,
    /// reward, coverage).
    V2,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Apply one control period to a swarm and print the positions, reward terms and metrics.
    Evaluate(EvaluateArgs),
    /// Serve the planner HTTP API (see api/openapi.yaml) until SIGTERM or Ctrl-C.
    Serve(ServeArgs),
    /// Print a scenario with every default filled in (bundled name or path).
    Scenario(ScenarioArgs),
    /// Train a DDPG policy on a scenario (progress bar, CSV, plot, atomic checkpoints).
    ///
    /// The reward mode is `coverage` unless --reward-mode says otherwise (the paper's reward as
    /// printed pays the swarm to break apart). An existing policy or training logs are never
    /// overwritten without --force. With --resume, every learner option not given is read from
    /// the checkpoint, and one given with another value is refused by name.
    Train(TrainArgs),
    /// Train a DDPG landing controller (land on a moving platform; progress bar, CSV, plot,
    /// atomic checkpoints, --resume).
    TrainLand(TrainLandArgs),
    /// Print a landing scenario with every default filled in (bundled name or path); the
    /// output is itself a valid landing scenario file.
    LandScenario(LandScenarioArgs),
    /// Evaluate the landing controllers like the landing paper: trials per condition (scenario
    /// x noise) for the trained policy and the PD baseline; writes summary.md, stats.json,
    /// trials.csv and trajectories.svg.
    LandEval(LandEvalArgs),
    /// Write a new random scenario (docs/model.md's paper style) to standard output.
    NewScenario(NewScenarioArgs),
    /// Run closed-loop episodes of scenarios x planners; write CSV, JSON, summary.md and plots.
    ///
    /// Episode k uses seed SEED + k (start positions jittered by up to 5 m, sink at the hub).
    /// With --shard I/N (or, when absent, SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT) only runs
    /// j with j mod N == I are done and only raw results are written; combine with `merge`.
    Run(RunArgs),
    /// Combine the output directories of all shards of a batch into its reports.
    Merge(MergeArgs),
    /// Train a navigator (DQN, DDPG or RDPG) to transit random cities (progress bar, CSV,
    /// plot, atomic checkpoints, --resume).
    TrainNav(crate::cli::train_nav::TrainNavArgs),
    /// Train the general swarm policy (any N, any area) by imitation of the convex planner:
    /// behaviour cloning, then DAgger rounds on random scenarios at the paper's density.
    TrainGeneral(crate::cli::train_general::TrainGeneralArgs),
    /// Fly navigators through held-out random cities side by side (success, collisions,
    /// time-outs, path length against A*'s, trajectory plots).
    NavEval(crate::batch::navigate::NavEvalArgs),
    /// One plan: read a `POST /v1/plan` body, print its answer (the service's code, no server).
    Plan(PlanArgs),
    /// Print a shell completion script: `skycover completions bash > ~/.local/share/bash-completion/completions/skycover`.
    Completions(CompletionsArgs),
    /// Exit 0 when an http:// URL answers 2xx (the container HEALTHCHECK; needs no curl).
    Healthcheck(HealthcheckArgs),
    /// Fly PX4 / ArduPilot vehicles over MAVLink: read their positions and sensor readings,
    /// plan every period, stream velocity set-points to those in offboard / guided mode
    /// (docs/mavlink.md).
    Mavlink(MavlinkArgs),
}

/// The arguments of `skycover evaluate`.
#[derive(Args)]
pub struct EvaluateArgs {
    /// Scenario: a bundled name or a path (default: the embedded paper-n20).
    pub scenario: Option<String>,
    /// The request body: a JSON file, or `-` for standard input.
    #[arg(long, short)]
    pub input: String,
    /// The answer's shape: `v1` (the default, unchanged for scripts) like `POST
    /// /v1/evaluate`, or `v2` like `POST /v2/evaluate`, whose `metrics` is the object
    /// `POST /v1/plan` answers.
    #[arg(long, value_enum, default_value = "v1")]
    pub api: ApiVersion,
}

/// The arguments of `skycover serve`.
#[derive(Args)]
pub struct ServeArgs {
    /// Address to listen on: HOST:PORT, HOST or an IP address (`localhost:8080`,
    /// `0.0.0.0`, `[::1]:9000`); without a port, port 8080 (or --port).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: String,
    /// Port to listen on; replaces the port of --addr.
    #[arg(long, env = "PORT")]
    pub port: Option<u16>,
    /// Which log lines to write: a level (error, warn, info, debug, trace, off) or
    /// directives (`crate::request=off,info`) [default: RUST_LOG when set, else info].
    #[arg(long)]
    pub log_level: Option<String>,
    /// Log lines as text, or as JSON objects (one a line) for log collectors.
    #[arg(long, value_enum, default_value = "text")]
    pub log_format: crate::server::logging::LogFormat,
    /// Also serve every `*.json` scenario in this directory.
    #[arg(long)]
    pub scenarios: Option<std::path::PathBuf>,
    /// Load DDPG policies from this directory.
    #[arg(long)]
    pub policies: Option<std::path::PathBuf>,
    /// Requests handled at once; more are shed with 503.
    #[arg(long, default_value_t = 64)]
    pub max_in_flight: usize,
    /// Largest estimated work of one request (work units: about one evaluation of one
    /// basis function of the field); costlier requests get 422 `scenario_too_large`.
    #[arg(long, default_value_t = crate::api::cost::DEFAULT_WORK_BUDGET)]
    pub max_request_work: f64,
    /// Fly a demo swarm (swarm_id `demo`) in the background so the dashboard at `/` shows a
    /// swarm moving.
    #[arg(long)]
    pub demo: bool,
    /// The demo's planner.
    #[arg(long, default_value = "convex", requires = "demo")]
    pub demo_planner: String,
    /// The demo's scenario.
    #[arg(long, default_value = "paper-n20", requires = "demo")]
    pub demo_scenario: String,
    /// Wall time between the demo's plan calls (ms).
    #[arg(long, default_value_t = 500, requires = "demo")]
    pub demo_period_ms: u64,
    /// Where swarm histories live: `memory` (this process) or a Redis URL
    /// (`redis://HOST:PORT/DB`) shared by every replica (docs/swarm-store.md).
    #[arg(long, env = "SKYCOVER_SWARM_STORE", default_value = "memory",
          value_parser = crate::server::store::SwarmStoreSpec::parse)]
    pub swarm_store: crate::server::store::SwarmStoreSpec,
    /// Seconds Redis keeps a swarm after its last plan call.
    #[arg(long, env = "SKYCOVER_SWARM_STORE_TTL", default_value_t = 86400,
          value_parser = clap::value_parser!(u64).range(1..))]
    pub swarm_store_ttl: u64,
    /// Longest a Redis read or write of the swarm store may take (ms); a plan call then
    /// goes on without it.
    #[arg(long, env = "SKYCOVER_SWARM_STORE_TIMEOUT_MS", default_value_t = 200,
          value_parser = clap::value_parser!(u64).range(1..=60000))]
    pub swarm_store_timeout_ms: u64,
    /// MiB of swarm histories the store may hold (estimated, in the process or in Redis);
    /// beyond it the least recently used swarms are evicted.
    #[arg(long, env = "SKYCOVER_SWARM_STORE_MIB", default_value_t = 64,
          value_parser = clap::value_parser!(u64).range(1..=1048576))]
    pub swarm_store_mib: u64,
    /// MiB of prepared inline scenarios kept, so a sink posting the same inline scenario
    /// every period pays its preparation once (0 keeps none).
    #[arg(long, env = "SKYCOVER_INLINE_CACHE_MIB", default_value_t = 32,
          value_parser = clap::value_parser!(u64).range(0..=65536))]
    pub inline_cache_mib: u64,
    /// Require bearer tokens: one a line, `NAME TOKEN SCOPES [rate=R] [in_flight=K]`,
    /// scopes `plan`, `read`, `admin` (docs/security.md). The file must not be readable by
    /// others. Reloaded on SIGHUP and when it changes.
    #[arg(long, env = "SKYCOVER_TOKENS_FILE", value_name = "FILE")]
    pub tokens: Option<std::path::PathBuf>,
    /// Listen on a non-loopback address without tokens (anyone reaching the port may plan
    /// and read every swarm's state).
    #[arg(long, conflicts_with = "tokens")]
    pub insecure_no_auth: bool,
    /// Serve HTTPS with this certificate chain (PEM); needs --tls-key.
    #[arg(long, value_name = "FILE", requires = "tls_key")]
    pub tls_cert: Option<std::path::PathBuf>,
    /// The private key of --tls-cert (PEM: PKCS#8, PKCS#1 or SEC1).
    #[arg(long, value_name = "FILE", requires = "tls_cert")]
    pub tls_key: Option<std::path::PathBuf>,
    /// Requests per second of a token whose line sets no `rate=` [default: no limit].
    #[arg(long)]
    pub token_rate: Option<f64>,
    /// Requests in flight of a token whose line sets no `in_flight=` [default: half of
    /// --max-in-flight].
    #[arg(long)]
    pub token_in_flight: Option<usize>,
    /// Let pages from this origin (scheme://host[:port]) call the service from a browser
    /// (CORS); repeatable. Default: CORS off.
    #[arg(long = "cors-origin", value_name = "ORIGIN")]
    pub cors_origins: Vec<String>,
}

/// The arguments of `skycover scenario`.
#[derive(Args)]
pub struct ScenarioArgs {
    /// Bundled name or path; `--list` to see the bundled names.
    pub name: Option<String>,
    /// List the bundled scenarios.
    #[arg(long)]
    pub list: bool,
}

/// The arguments of `skycover train`.
#[derive(Args)]
pub struct TrainArgs {
    /// Scenario: a bundled name or a path.
    pub scenario: String,
    /// Episodes in all (a resumed run continues up to this count).
    #[arg(long, default_value_t = 500)]
    pub episodes: u64,
    /// Seed of all randomness [default: 0].
    #[arg(long)]
    pub seed: Option<u64>,
    /// The policy file to write (safetensors). Default: runs/train/<scenario>.safetensors
    /// (outside the bundled policies/ folder; `serve --policies runs/train` serves it).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json.
    /// Default: the policy path with the extension `.train`.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue from the run directory's checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Overwrite an existing policy file and the run directory's logs (a fresh run).
    #[arg(long)]
    pub force: bool,
    /// Checkpoint every this many episodes.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u64,
    /// Multiplier of the reward the learner sees (logs stay unscaled) [default: 0.01].
    #[arg(long)]
    pub reward_scale: Option<f64>,
    /// Ornstein-Uhlenbeck exploration noise (theta 0.15, sigma 0.2) instead of Gaussian 0.1.
    #[arg(long)]
    pub ou_noise: bool,
    /// Reward mode: `coverage` (connected coverage; keeps the swarm together) or `paper`
    /// (Eq. 9 as printed, whose spread term pays for breaking the swarm apart)
    /// [default: coverage].
    #[arg(long)]
    pub reward_mode: Option<String>,
    /// Scale of the actor's and critic's output-layer init (Xavier x this). Small values
    /// start the swarm near hover, which keeps it connected while it learns (Lillicrap et
    /// al. use U(-3e-3, 3e-3), about 0.03 here) [default: 0.03].
    #[arg(long)]
    pub init_scale: Option<f32>,
    /// Environment steps of uniformly random actions before the actor acts and learning
    /// starts [default: 1000].
    #[arg(long)]
    pub warmup_steps: Option<u64>,
    /// Adam learning rate of the actor. Without --actor-preact-penalty, Adam's coherent
    /// steps saturate the tanh outputs within episodes (1e-5 and below only delay it)
    /// [default: 1e-4].
    #[arg(long)]
    pub actor_lr: Option<f32>,
    /// Adam learning rate of the critic [default: 1e-3].
    #[arg(long)]
    pub critic_lr: Option<f32>,
    /// Train without the connectivity shield (the policy's commands fly unchecked).
    #[arg(long)]
    pub no_shield: bool,
    /// Weight of a penalty on the actor's pre-tanh outputs, which keeps the tanh from
    /// saturating (0 = plain DDPG) [default: 0.1].
    #[arg(long)]
    pub actor_preact_penalty: Option<f32>,
}

/// The arguments of `skycover train-land`.
#[derive(Args)]
pub struct TrainLandArgs {
    /// Landing scenario: a bundled name (land-train, land-slow, land-fast, land-random,
    /// land-circular) or a path.
    #[arg(default_value = "land-train")]
    pub scenario: String,
    /// Episodes in all (a resumed run continues up to this count).
    #[arg(long, default_value_t = 1000)]
    pub episodes: u64,
    /// Seed of all randomness.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The policy file to write. Default: runs/train-land/<scenario>.safetensors (outside the
    /// bundled policies/, so a training run never replaces what the next build compiles in).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json.
    /// Default: the policy path with the extension `.train`.
    #[arg(long)]
    pub run_dir: Option<PathBuf>,
    /// Continue from the run directory's checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Overwrite an existing policy file and the run directory's logs (a fresh run).
    #[arg(long)]
    pub force: bool,
    /// Checkpoint every this many episodes.
    #[arg(long, default_value_t = 50)]
    pub checkpoint_every: u64,
    /// Multiplier of the reward the learner sees (logs stay unscaled).
    #[arg(long, default_value_t = 0.1)]
    pub reward_scale: f64,
    /// What the action is relative to: `absolute` (the paper: the velocity reference
    /// itself) or `platform` (added to the measured platform velocity).
    #[arg(long, default_value = "absolute")]
    pub frame: String,
    /// Gaussian exploration noise of this standard deviation instead of the paper's
    /// Ornstein-Uhlenbeck noise (theta 0.15, sigma 0.2).
    #[arg(long)]
    pub gaussian_noise: Option<f32>,
    /// Environment steps of uniformly random actions before learning starts.
    #[arg(long, default_value_t = 1000)]
    pub warmup_steps: u64,
}

/// The arguments of `skycover land-scenario`.
#[derive(Args)]
pub struct LandScenarioArgs {
    /// Bundled name (land-train, land-train-noisy, land-train-altitude-noise, land-slow, land-fast, land-random,
    /// land-circular) or path.
    pub name: String,
}

/// The arguments of `skycover land-eval`.
#[derive(Args)]
pub struct LandEvalArgs {
    /// A landing policy file. Default: the bundled one.
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Landing scenarios (bundled names or paths).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "land-slow,land-fast,land-random,land-circular"
    )]
    pub scenarios: Vec<String>,
    /// Noise standard deviations; each non-zero one is applied in physical units (m, m/s)
    /// and in normalised state units.
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    pub sigmas: Vec<f64>,
    /// Trials per condition and controller.
    #[arg(long, default_value_t = 150)]
    pub trials: usize,
    /// Output directory.
    #[arg(long, default_value = "runs/landing")]
    pub out: PathBuf,
}

/// The arguments of `skycover new-scenario`.
#[derive(Args)]
pub struct NewScenarioArgs {
    /// Scenario name. Without it the file carries no name, so the name a scenario file
    /// gets by default is its file's stem (`skycover new-scenario > windy-n30.json` is `windy-n30`).
    #[arg(long)]
    pub name: Option<String>,
    /// Number of UAVs including the sink.
    #[arg(long, default_value_t = 20)]
    pub uavs: usize,
    /// Area width (m).
    #[arg(long, default_value_t = 1000.0)]
    pub width: f64,
    /// Area height (m).
    #[arg(long, default_value_t = 1000.0)]
    pub height: f64,
    /// Number of Gaussian basis functions.
    #[arg(long, default_value_t = 10)]
    pub bases: usize,
    /// Number of circular no-fly zones.
    #[arg(long, default_value_t = 0)]
    pub no_fly_zones: usize,
    /// Start on a square lattice of this spacing (m) instead of docs/model.md's 10 m ring.
    #[arg(long)]
    pub grid_spacing: Option<f64>,
    /// Generator seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Free-text description.
    #[arg(long)]
    pub description: Option<String>,
    /// Size the area and the number of Gaussians to N at the paper's density (a 1000 m
    /// square with 10 Gaussians for N = 20, side 1000 sqrt(N / 20) m and 10 N / 20
    /// Gaussians in general), instead of --width, --height and --bases.
    #[arg(long, conflicts_with_all = ["width", "height", "bases"])]
    pub paper_density: bool,
    /// Episode length (periods). Default: docs/model.md's 200.
    #[arg(long)]
    pub periods: Option<u32>,
}

/// The arguments of `skycover run`.
#[derive(Args)]
pub struct RunArgs {
    /// Scenarios: bundled names or paths.
    #[arg(required = true)]
    pub scenarios: Vec<String>,
    /// Planners, comma-separated: ddpg, convex, lloyd, lawnmower, hover (ddpg: every policy
    /// file in --policies whose N fits; ddpg:<stem> for one file).
    #[arg(
        long,
        default_value = "ddpg,convex,lloyd,lawnmower,hover",
        value_delimiter = ','
    )]
    pub planners: Vec<String>,
    /// Episodes per scenario and planner.
    #[arg(long, default_value_t = 3)]
    pub episodes: u32,
    /// Batch seed S (episode k uses S + k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory. Default: runs/batch, or runs/batch/shard-I for shard I.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Directory of DDPG policy files, added to the policies compiled into the binary (a
    /// file replaces the bundled policy of its stem) [default: ./policies, when it exists].
    #[arg(long)]
    pub policies: Option<PathBuf>,
    /// Do only shard I of N (0-based): runs j with j mod N == I.
    #[arg(long)]
    pub shard: Option<crate::batch::Shard>,
    /// Also write every episode's trajectories as GeoJSON (WGS84) and a QGroundControl
    /// `.plan` per UAV under OUT/geo/ (the scenarios need a `geodetic` origin).
    #[arg(long)]
    pub export_geo: bool,
    /// Time between two waypoints of the exported plans (s).
    #[arg(long, default_value_t = 10.0, requires = "export_geo")]
    pub waypoint_period: f64,
    /// Noise-robustness runs: Gaussian error (m, per axis) on the positions the planner
    /// sees, comma-separated levels; scored on the true positions.
    #[arg(long, value_delimiter = ',')]
    pub position_noise: Vec<f64>,
    /// Relative Gaussian error on the sensed values the planner sees, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub sensed_noise: Vec<f64>,
    /// Probability that a UAV's report is lost in a period, comma-separated.
    #[arg(long, value_delimiter = ',')]
    pub telemetry_loss: Vec<f64>,
    /// What the planners are told of the field, comma-separated: known, sensed, prior.
    /// Each scenario is run once per mode, named `<scenario>-<mode>` when several are given
    /// (every run is scored on the true field). Default: each scenario's own.
    #[arg(long, value_delimiter = ',', value_parser = crate::cli::commands::parse_field_knowledge)]
    pub field_knowledge: Vec<crate::model::belief::FieldKnowledge>,
    /// Largest offset (m) of each UAV's start from the scenario's start (every UAV but the
    /// sink, drawn from episode k's seed); 0 starts every episode on the scenario's own start.
    #[arg(long, default_value_t = crate::batch::JITTER_M)]
    pub start_jitter: f64,
}

/// The arguments of `skycover merge`.
#[derive(Args)]
pub struct MergeArgs {
    /// Shard output directories (each with manifest.json and results.json).
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// Where the merged reports go.
    #[arg(long)]
    pub out: PathBuf,
}

/// The arguments of `skycover plan`.
#[derive(Args)]
pub struct PlanArgs {
    /// The request body: a JSON file, or `-` for standard input.
    #[arg(long, short)]
    pub input: String,
    /// Also load every `*.json` scenario in this directory (as `serve --scenarios`).
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Also load the DDPG policies in this directory (as `serve --policies`).
    #[arg(long)]
    pub policies: Option<PathBuf>,
}

/// The arguments of `skycover completions`.
#[derive(Args)]
pub struct CompletionsArgs {
    /// The shell.
    pub shell: clap_complete::Shell,
}

/// The arguments of `skycover healthcheck`.
#[derive(Args)]
pub struct HealthcheckArgs {
    /// The URL to GET.
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    pub url: String,
    /// Timeout (s).
    #[arg(long, default_value_t = 3.0)]
    pub timeout: f64,
}

/// The arguments of `skycover mavlink`.
#[derive(Args)]
pub struct MavlinkArgs {
    /// Scenario: a bundled name or a path (default: the embedded paper-n20).
    pub scenario: Option<String>,
    /// A MAVLink endpoint, repeatable: `udpin:0.0.0.0:14550` (listen), `udpout:HOST:PORT`
    /// (send first, as to a PX4 SITL instance), `tcpout:HOST:PORT`, `serial:/dev/ttyUSB0:57600`.
    #[arg(long = "connect", value_name = "URL", required = true)]
    pub connect: Vec<String>,
    /// The planner (`skycover scenario --list` names the scenarios; planners as in /v1/planners).
    #[arg(long, default_value = "convex")]
    pub planner: String,
    /// The WGS84 origin of the scenario's frame (its south-west corner on the ground), as
    /// LAT,LON[,ALT]; default: the scenario's `geodetic`.
    #[arg(long, value_name = "LAT,LON[,ALT]")]
    pub origin: Option<String>,
    /// Wall-clock length of a control period (s) [default: the scenario's tau].
    #[arg(long)]
    pub period_s: Option<f64>,
    /// How often each vehicle's set-point is sent (Hz, 2-100).
    #[arg(long, default_value_t = 10.0)]
    pub setpoint_hz: f64,
    /// Stop after this many periods [default: until Ctrl-C or SIGTERM].
    #[arg(long)]
    pub periods: Option<u64>,
    /// Plan and log, but send no set-point or command.
    #[arg(long)]
    pub dry_run: bool,
    /// Name a vehicle: SYSID=UAV_ID (repeatable) [default: v<system id>].
    #[arg(long = "vehicle", value_name = "SYSID=ID")]
    pub vehicles: Vec<String>,
    /// The UAV id of the vehicle that is the sink [default: the ground station, at the
    /// scenario's sink start position, id "sink"].
    #[arg(long)]
    pub sink_vehicle: Option<String>,
    /// The NAMED_VALUE_FLOAT name under which vehicles send their interest readings.
    #[arg(long, default_value = "sensed")]
    pub sensor_name: String,
    /// A vehicle silent for this many periods is reported lost and left out of the plan.
    #[arg(long, default_value_t = 1.0)]
    pub lost_after_periods: f64,
    /// Write one JSON line per period here (refused if the file exists, unless --force).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Overwrite an existing --log file.
    #[arg(long)]
    pub force: bool,
    /// What to send when stopping.
    #[arg(long, value_enum, default_value_t = crate::bridge::Finish::Hold)]
    pub finish: crate::bridge::Finish,
    /// The bridge's MAVLink system id.
    #[arg(long, default_value_t = 245)]
    pub system_id: u8,
    /// Wait this long for vehicles before the first period (s).
    #[arg(long, default_value_t = 2.0)]
    pub wait_s: f64,
    /// Plan through a running service's `POST /v1/plan` (http://HOST:PORT) instead of in this
    /// process: the fleet is then one of its swarms, on its metrics and dashboard.
    #[arg(long, value_name = "URL")]
    pub service: Option<String>,
    /// The fleet's swarm_id at the service.
    #[arg(long, default_value = "mavlink", requires = "service")]
    pub swarm_id: String,
    /// A bearer token for the service.
    #[arg(long, env = "SKYCOVER_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
}
