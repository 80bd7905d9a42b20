//! The `skycover` command line: a thin shell over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use skycover::api::{evaluation, EvaluateRequest, EvaluateResponse};
use skycover::batch;
use skycover::cli::healthcheck;
use skycover::cli::land;
use skycover::cli::train;
use skycover::io::files::load_scenario;
use skycover::learn::ddpg::{DdpgConfig, NoiseConfig};
use skycover::learn::env::landing::ActionFrame;
use skycover::model::generate::{generate, GenerateOptions};
use skycover::model::scenario::{json_path, Scenario, StartFile, BUNDLED};
use skycover::model::World;
use skycover::planner::land::LandingPolicy;
use std::io::{IsTerminal, Read};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "skycover", version, about = "Coverage planner for UAV swarms")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// The response shape of `skycover evaluate`: which version of `POST /v*/evaluate` it prints.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ApiVersion {
    /// Like `POST /v1/evaluate`: scenario, terms, reward_mode and reward at the top level,
    /// `metrics` the coverage metrics.
    V1,
    /// Like `POST /v2/evaluate`: `metrics` as in `POST /v1/plan` (scenario, terms, reward_mode,
    /// reward, coverage).
    V2,
}

#[derive(Subcommand)]
enum Command {
    /// Apply one control period to a swarm and print the positions, reward terms and metrics.
    Evaluate {
        /// Scenario: a bundled name or a path (default: the embedded paper-n20).
        scenario: Option<String>,
        /// The request body: a JSON file, or `-` for standard input.
        #[arg(long, short)]
        input: String,
        /// The answer's shape: `v1` (the default, unchanged for scripts) like `POST
        /// /v1/evaluate`, or `v2` like `POST /v2/evaluate`, whose `metrics` is the object
        /// `POST /v1/plan` answers.
        #[arg(long, value_enum, default_value = "v1")]
        api: ApiVersion,
    },
    /// Serve the planner HTTP API (see api/openapi.yaml) until SIGTERM or Ctrl-C.
    Serve {
        /// Address to listen on: HOST:PORT, HOST or an IP address (`localhost:8080`,
        /// `0.0.0.0`, `[::1]:9000`); without a port, port 8080 (or --port).
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: String,
        /// Port to listen on; replaces the port of --addr.
        #[arg(long, env = "PORT")]
        port: Option<u16>,
        /// Which log lines to write: a level (error, warn, info, debug, trace, off) or
        /// directives (`skycover::request=off,info`) [default: RUST_LOG when set, else info].
        #[arg(long)]
        log_level: Option<String>,
        /// Log lines as text, or as JSON objects (one a line) for log collectors.
        #[arg(long, value_enum, default_value = "text")]
        log_format: skycover::server::logging::LogFormat,
        /// Also serve every `*.json` scenario in this directory.
        #[arg(long)]
        scenarios: Option<std::path::PathBuf>,
        /// Load DDPG policies from this directory.
        #[arg(long)]
        policies: Option<std::path::PathBuf>,
        /// Requests handled at once; more are shed with 503.
        #[arg(long, default_value_t = 64)]
        max_in_flight: usize,
        /// Largest estimated work of one request (work units: about one evaluation of one
        /// basis function of the field); costlier requests get 422 `scenario_too_large`.
        #[arg(long, default_value_t = skycover::api::cost::DEFAULT_WORK_BUDGET)]
        max_request_work: f64,
        /// Fly a demo swarm (swarm_id `demo`) in the background so the dashboard at `/` shows a
        /// swarm moving.
        #[arg(long)]
        demo: bool,
        /// The demo's planner.
        #[arg(long, default_value = "convex", requires = "demo")]
        demo_planner: String,
        /// The demo's scenario.
        #[arg(long, default_value = "paper-n20", requires = "demo")]
        demo_scenario: String,
        /// Wall time between the demo's plan calls (ms).
        #[arg(long, default_value_t = 500, requires = "demo")]
        demo_period_ms: u64,
        /// Where swarm histories live: `memory` (this process) or a Redis URL
        /// (`redis://HOST:PORT/DB`) shared by every replica (docs/swarm-store.md).
        #[arg(long, env = "SKYCOVER_SWARM_STORE", default_value = "memory",
              value_parser = skycover::server::store::SwarmStoreSpec::parse)]
        swarm_store: skycover::server::store::SwarmStoreSpec,
        /// Seconds Redis keeps a swarm after its last plan call.
        #[arg(long, env = "SKYCOVER_SWARM_STORE_TTL", default_value_t = 86400,
              value_parser = clap::value_parser!(u64).range(1..))]
        swarm_store_ttl: u64,
        /// Longest a Redis read or write of the swarm store may take (ms); a plan call then
        /// goes on without it.
        #[arg(long, env = "SKYCOVER_SWARM_STORE_TIMEOUT_MS", default_value_t = 200,
              value_parser = clap::value_parser!(u64).range(1..=60000))]
        swarm_store_timeout_ms: u64,
        /// Require bearer tokens: one a line, `NAME TOKEN SCOPES [rate=R] [in_flight=K]`,
        /// scopes `plan`, `read`, `admin` (docs/security.md). The file must not be readable by
        /// others. Reloaded on SIGHUP and when it changes.
        #[arg(long, env = "SKYCOVER_TOKENS_FILE", value_name = "FILE")]
        tokens: Option<std::path::PathBuf>,
        /// Listen on a non-loopback address without tokens (anyone reaching the port may plan
        /// and read every swarm's state).
        #[arg(long, conflicts_with = "tokens")]
        insecure_no_auth: bool,
        /// Serve HTTPS with this certificate chain (PEM); needs --tls-key.
        #[arg(long, value_name = "FILE", requires = "tls_key")]
        tls_cert: Option<std::path::PathBuf>,
        /// The private key of --tls-cert (PEM: PKCS#8, PKCS#1 or SEC1).
        #[arg(long, value_name = "FILE", requires = "tls_cert")]
        tls_key: Option<std::path::PathBuf>,
        /// Requests per second of a token whose line sets no `rate=` [default: no limit].
        #[arg(long)]
        token_rate: Option<f64>,
        /// Requests in flight of a token whose line sets no `in_flight=` [default: half of
        /// --max-in-flight].
        #[arg(long)]
        token_in_flight: Option<usize>,
        /// Let pages from this origin (scheme://host[:port]) call the service from a browser
        /// (CORS); repeatable. Default: CORS off.
        #[arg(long = "cors-origin", value_name = "ORIGIN")]
        cors_origins: Vec<String>,
    },
    /// Print a scenario with every default filled in (bundled name or path).
    Scenario {
        /// Bundled name or path; `--list` to see the bundled names.
        name: Option<String>,
        /// List the bundled scenarios.
        #[arg(long)]
        list: bool,
    },
    /// Train a DDPG policy on a scenario (progress bar, CSV, plot, atomic checkpoints).
    ///
    /// The reward mode is `coverage` unless --reward-mode says otherwise (the paper's reward as
    /// printed pays the swarm to break apart). An existing policy or training logs are never
    /// overwritten without --force. With --resume, every learner option not given is read from
    /// the checkpoint, and one given with another value is refused by name.
    Train {
        /// Scenario: a bundled name or a path.
        scenario: String,
        /// Episodes in all (a resumed run continues up to this count).
        #[arg(long, default_value_t = 500)]
        episodes: u64,
        /// Seed of all randomness [default: 0].
        #[arg(long)]
        seed: Option<u64>,
        /// The policy file to write (safetensors). Default: runs/train/<scenario>.safetensors
        /// (outside the bundled policies/ folder; `serve --policies runs/train` serves it).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json.
        /// Default: the policy path with the extension `.train`.
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Continue from the run directory's checkpoint.
        #[arg(long)]
        resume: bool,
        /// Overwrite an existing policy file and the run directory's logs (a fresh run).
        #[arg(long)]
        force: bool,
        /// Checkpoint every this many episodes.
        #[arg(long, default_value_t = 10)]
        checkpoint_every: u64,
        /// Multiplier of the reward the learner sees (logs stay unscaled) [default: 0.01].
        #[arg(long)]
        reward_scale: Option<f64>,
        /// Ornstein-Uhlenbeck exploration noise (theta 0.15, sigma 0.2) instead of Gaussian 0.1.
        #[arg(long)]
        ou_noise: bool,
        /// Reward mode: `coverage` (connected coverage; keeps the swarm together) or `paper`
        /// (Eq. 9 as printed, whose spread term pays for breaking the swarm apart)
        /// [default: coverage].
        #[arg(long)]
        reward_mode: Option<String>,
        /// Scale of the actor's and critic's output-layer init (Xavier x this). Small values
        /// start the swarm near hover, which keeps it connected while it learns (Lillicrap et
        /// al. use U(-3e-3, 3e-3), about 0.03 here) [default: 0.03].
        #[arg(long)]
        init_scale: Option<f32>,
        /// Environment steps of uniformly random actions before the actor acts and learning
        /// starts [default: 1000].
        #[arg(long)]
        warmup_steps: Option<u64>,
        /// Adam learning rate of the actor. Without --actor-preact-penalty, Adam's coherent
        /// steps saturate the tanh outputs within episodes (1e-5 and below only delay it)
        /// [default: 1e-4].
        #[arg(long)]
        actor_lr: Option<f32>,
        /// Adam learning rate of the critic [default: 1e-3].
        #[arg(long)]
        critic_lr: Option<f32>,
        /// Train without the connectivity shield (the policy's commands fly unchecked).
        #[arg(long)]
        no_shield: bool,
        /// Weight of a penalty on the actor's pre-tanh outputs, which keeps the tanh from
        /// saturating (0 = plain DDPG) [default: 0.1].
        #[arg(long)]
        actor_preact_penalty: Option<f32>,
    },
    /// Train a DDPG landing controller (land on a moving platform; progress bar, CSV, plot,
    /// atomic checkpoints, --resume).
    TrainLand {
        /// Landing scenario: a bundled name (land-train, land-slow, land-fast, land-random,
        /// land-circular) or a path.
        #[arg(default_value = "land-train")]
        scenario: String,
        /// Episodes in all (a resumed run continues up to this count).
        #[arg(long, default_value_t = 1000)]
        episodes: u64,
        /// Seed of all randomness.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The policy file to write. Default: runs/train-land/<scenario>.safetensors (outside the
        /// bundled policies/, so a training run never replaces what the next build compiles in).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json.
        /// Default: the policy path with the extension `.train`.
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Continue from the run directory's checkpoint.
        #[arg(long)]
        resume: bool,
        /// Overwrite an existing policy file and the run directory's logs (a fresh run).
        #[arg(long)]
        force: bool,
        /// Checkpoint every this many episodes.
        #[arg(long, default_value_t = 50)]
        checkpoint_every: u64,
        /// Multiplier of the reward the learner sees (logs stay unscaled).
        #[arg(long, default_value_t = 0.1)]
        reward_scale: f64,
        /// What the action is relative to: `absolute` (the paper: the velocity reference
        /// itself) or `platform` (added to the measured platform velocity).
        #[arg(long, default_value = "absolute")]
        frame: String,
        /// Gaussian exploration noise of this standard deviation instead of the paper's
        /// Ornstein-Uhlenbeck noise (theta 0.15, sigma 0.2).
        #[arg(long)]
        gaussian_noise: Option<f32>,
        /// Environment steps of uniformly random actions before learning starts.
        #[arg(long, default_value_t = 1000)]
        warmup_steps: u64,
    },
    /// Print a landing scenario with every default filled in (bundled name or path); the
    /// output is itself a valid landing scenario file.
    LandScenario {
        /// Bundled name (land-train, land-train-noisy, land-train-altitude-noise, land-slow, land-fast, land-random,
        /// land-circular) or path.
        name: String,
    },
    /// Evaluate the landing controllers like the landing paper: trials per condition (scenario
    /// x noise) for the trained policy and the PD baseline; writes summary.md, stats.json,
    /// trials.csv and trajectories.svg.
    LandEval {
        /// A landing policy file. Default: the bundled one.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Landing scenarios (bundled names or paths).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "land-slow,land-fast,land-random,land-circular"
        )]
        scenarios: Vec<String>,
        /// Noise standard deviations; each non-zero one is applied in physical units (m, m/s)
        /// and in normalised state units.
        #[arg(long, value_delimiter = ',', default_value = "0,1")]
        sigmas: Vec<f64>,
        /// Trials per condition and controller.
        #[arg(long, default_value_t = 150)]
        trials: usize,
        /// Output directory.
        #[arg(long, default_value = "runs/landing")]
        out: PathBuf,
    },
    /// Write a new random scenario (docs/model.md's paper style) to standard output.
    NewScenario {
        /// Scenario name. Without it the file carries no name, so the name a scenario file
        /// gets by default is its file's stem (`skycover new-scenario > windy-n30.json` is `windy-n30`).
        #[arg(long)]
        name: Option<String>,
        /// Number of UAVs including the sink.
        #[arg(long, default_value_t = 20)]
        uavs: usize,
        /// Area width (m).
        #[arg(long, default_value_t = 1000.0)]
        width: f64,
        /// Area height (m).
        #[arg(long, default_value_t = 1000.0)]
        height: f64,
        /// Number of Gaussian basis functions.
        #[arg(long, default_value_t = 10)]
        bases: usize,
        /// Number of circular no-fly zones.
        #[arg(long, default_value_t = 0)]
        no_fly_zones: usize,
        /// Start on a square lattice of this spacing (m) instead of docs/model.md's 10 m ring.
        #[arg(long)]
        grid_spacing: Option<f64>,
        /// Generator seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Free-text description.
        #[arg(long)]
        description: Option<String>,
        /// Size the area and the number of Gaussians to N at the paper's density (a 1000 m
        /// square with 10 Gaussians for N = 20, side 1000 sqrt(N / 20) m and 10 N / 20
        /// Gaussians in general), instead of --width, --height and --bases.
        #[arg(long, conflicts_with_all = ["width", "height", "bases"])]
        paper_density: bool,
        /// Episode length (periods). Default: docs/model.md's 200.
        #[arg(long)]
        periods: Option<u32>,
    },
    /// Run closed-loop episodes of scenarios x planners; write CSV, JSON, summary.md and plots.
    ///
    /// Episode k uses seed SEED + k (start positions jittered by up to 5 m, sink at the hub).
    /// With --shard I/N (or, when absent, SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT) only runs
    /// j with j mod N == I are done and only raw results are written; combine with `merge`.
    Run {
        /// Scenarios: bundled names or paths.
        #[arg(required = true)]
        scenarios: Vec<String>,
        /// Planners, comma-separated: ddpg, convex, lloyd, lawnmower, hover (ddpg: every policy
        /// file in --policies whose N fits; ddpg:<stem> for one file).
        #[arg(
            long,
            default_value = "ddpg,convex,lloyd,lawnmower,hover",
            value_delimiter = ','
        )]
        planners: Vec<String>,
        /// Episodes per scenario and planner.
        #[arg(long, default_value_t = 3)]
        episodes: u32,
        /// Batch seed S (episode k uses S + k).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output directory. Default: runs/batch, or runs/batch/shard-I for shard I.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Directory of DDPG policy files, added to the policies compiled into the binary (a
        /// file replaces the bundled policy of its stem) [default: ./policies, when it exists].
        #[arg(long)]
        policies: Option<PathBuf>,
        /// Do only shard I of N (0-based): runs j with j mod N == I.
        #[arg(long)]
        shard: Option<batch::Shard>,
        /// Also write every episode's trajectories as GeoJSON (WGS84) and a QGroundControl
        /// `.plan` per UAV under OUT/geo/ (the scenarios need a `geodetic` origin).
        #[arg(long)]
        export_geo: bool,
        /// Time between two waypoints of the exported plans (s).
        #[arg(long, default_value_t = 10.0, requires = "export_geo")]
        waypoint_period: f64,
        /// Noise-robustness runs: Gaussian error (m, per axis) on the positions the planner
        /// sees, comma-separated levels; scored on the true positions.
        #[arg(long, value_delimiter = ',')]
        position_noise: Vec<f64>,
        /// Relative Gaussian error on the sensed values the planner sees, comma-separated.
        #[arg(long, value_delimiter = ',')]
        sensed_noise: Vec<f64>,
        /// Probability that a UAV's report is lost in a period, comma-separated.
        #[arg(long, value_delimiter = ',')]
        telemetry_loss: Vec<f64>,
        /// What the planners are told of the field, comma-separated: known, sensed, prior.
        /// Each scenario is run once per mode, named `<scenario>-<mode>` when several are given
        /// (every run is scored on the true field). Default: each scenario's own.
        #[arg(long, value_delimiter = ',', value_parser = parse_field_knowledge)]
        field_knowledge: Vec<skycover::model::belief::FieldKnowledge>,
    },
    /// Combine the output directories of all shards of a batch into its reports.
    Merge {
        /// Shard output directories (each with manifest.json and results.json).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where the merged reports go.
        #[arg(long)]
        out: PathBuf,
    },
    /// Train a navigator (DQN, DDPG or RDPG) to transit random cities (progress bar, CSV,
    /// plot, atomic checkpoints, --resume).
    TrainNav(skycover::cli::train_nav::TrainNavArgs),
    /// Train the general swarm policy (any N, any area) by imitation of the convex planner:
    /// behaviour cloning, then DAgger rounds on random scenarios at the paper's density.
    TrainGeneral(skycover::cli::train_general::TrainGeneralArgs),
    /// Fly navigators through held-out random cities side by side (success, collisions,
    /// time-outs, path length against A*'s, trajectory plots).
    NavEval(skycover::batch::navigate::NavEvalArgs),
    /// One plan: read a `POST /v1/plan` body, print its answer (the service's code, no server).
    Plan {
        /// The request body: a JSON file, or `-` for standard input.
        #[arg(long, short)]
        input: String,
        /// Also load every `*.json` scenario in this directory (as `serve --scenarios`).
        #[arg(long)]
        scenarios: Option<PathBuf>,
        /// Also load the DDPG policies in this directory (as `serve --policies`).
        #[arg(long)]
        policies: Option<PathBuf>,
    },
    /// Print a shell completion script: `skycover completions bash > ~/.local/share/bash-completion/completions/skycover`.
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Exit 0 when an http:// URL answers 2xx (the container HEALTHCHECK; needs no curl).
    Healthcheck {
        /// The URL to GET.
        #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
        url: String,
        /// Timeout (s).
        #[arg(long, default_value_t = 3.0)]
        timeout: f64,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Serve {
            addr,
            port,
            log_level,
            log_format,
            scenarios,
            policies,
            max_in_flight,
            max_request_work,
            demo,
            demo_planner,
            demo_scenario,
            demo_period_ms,
            swarm_store,
            swarm_store_ttl,
            swarm_store_timeout_ms,
            tokens,
            insecure_no_auth,
            tls_cert,
            tls_key,
            token_rate,
            token_in_flight,
            cors_origins,
        } => {
            if !(max_request_work.is_finite() && max_request_work > 0.0) {
                anyhow::bail!(
                    "--max-request-work must be a finite number > 0, got {max_request_work}"
                );
            }
            let addr = skycover::server::listen_addr(&addr, port)?;
            skycover::server::logging::init(log_level.as_deref(), log_format)?;
            if let Some(r) = token_rate {
                if !(r.is_finite() && r > 0.0) {
                    anyhow::bail!("--token-rate must be a finite number > 0, got {r}");
                }
            }
            if token_in_flight == Some(0) {
                anyhow::bail!("--token-in-flight must be at least 1");
            }
            skycover::server::serve(skycover::server::ServeOptions {
                addr,
                scenarios,
                policies,
                demo: demo.then(|| skycover::server::demo::DemoOptions {
                    planner: demo_planner,
                    scenario: demo_scenario,
                    period: std::time::Duration::from_millis(demo_period_ms),
                }),
                config: skycover::server::ServerConfig {
                    max_in_flight,
                    max_request_work,
                    swarm_store,
                    swarm_store_ttl: std::time::Duration::from_secs(swarm_store_ttl),
                    swarm_store_timeout: std::time::Duration::from_millis(swarm_store_timeout_ms),
                    cors_origins,
                    token_rate,
                    token_in_flight,
                    ..Default::default()
                },
                tokens,
                insecure_no_auth,
                tls: tls_cert.zip(tls_key),
            })?
        }
        Command::Evaluate {
            scenario,
            input,
            api,
        } => {
            let world = World::new(load_scenario(scenario.as_deref())?);
            let text = read_input(&input)?;
            let de = &mut serde_json::Deserializer::from_str(&text);
            let req: EvaluateRequest =
                serde_path_to_error::deserialize(de).map_err(|e| match json_path(e.path()) {
                    p if p.is_empty() => anyhow::anyhow!("{input}: {}", e.inner()),
                    p => anyhow::anyhow!("{input}: field `{p}`: {}", e.inner()),
                })?;
            let resp = evaluation(&world, &req).map_err(|e| match &e.field {
                Some(f) => anyhow::anyhow!("{input}: field `{f}`: {}", e.message),
                None => anyhow::anyhow!("{input}: {}", e.message),
            })?;
            if !resp.is_finite() {
                anyhow::bail!("{input}: {}", skycover::api::non_finite_error().message);
            }
            let text = match api {
                ApiVersion::V1 => serde_json::to_string_pretty(&EvaluateResponse::from(resp)),
                ApiVersion::V2 => serde_json::to_string_pretty(&resp),
            };
            println!("{}", text?);
        }
        Command::Scenario { name, list } => {
            if list {
                for (n, text) in BUNDLED {
                    let s = Scenario::from_json(text, n)?;
                    println!("{n}\tN={}\t{}", s.n(), s.description);
                }
                return Ok(());
            }
            let s = load_scenario(name.as_deref())?;
            println!("{}", serde_json::to_string_pretty(&s.to_file())?);
        }
        Command::Train {
            scenario,
            episodes,
            seed,
            out,
            run_dir,
            resume,
            force,
            checkpoint_every,
            reward_scale,
            ou_noise,
            reward_mode,
            init_scale,
            warmup_steps,
            actor_lr,
            critic_lr,
            no_shield,
            actor_preact_penalty,
        } => {
            let mut sc = load_scenario(Some(&scenario))?;
            let out =
                out.unwrap_or_else(|| PathBuf::from(format!("runs/train/{}.safetensors", sc.name)));
            let run_dir = run_dir.unwrap_or_else(|| train::default_run_dir(&out));
            // A resumed run starts from the checkpoint's options; those given must agree
            // (the library refuses, naming each that differs).
            let ckpt = run_dir.join("checkpoint.safetensors");
            let base = if resume && ckpt.exists() {
                Some(train::checkpoint_options(&ckpt)?)
            } else {
                None
            };
            let d = DdpgConfig {
                final_layer_scale: 0.03,
                actor_preact_penalty: 0.1,
                ..DdpgConfig::default()
            };
            let start = base.as_ref().map(|b| b.ddpg.clone()).unwrap_or(d);
            let mode = reward_mode
                .or_else(|| base.as_ref().and_then(|b| b.reward_mode.clone()))
                .unwrap_or_else(|| "coverage".into());
            sc.reward_mode = serde_json::from_value(serde_json::Value::String(mode.clone()))
                .map_err(|_| {
                    anyhow::anyhow!("unknown reward mode {mode:?}: expected coverage or paper")
                })?;
            let reward_scale = reward_scale
                .or(base.as_ref().map(|b| b.reward_scale))
                .unwrap_or(0.01);
            if !(reward_scale.is_finite() && reward_scale > 0.0) {
                anyhow::bail!("--reward-scale must be a finite number > 0, got {reward_scale}");
            }
            let actor_preact_penalty = actor_preact_penalty.unwrap_or(start.actor_preact_penalty);
            if !(actor_preact_penalty.is_finite() && actor_preact_penalty >= 0.0) {
                anyhow::bail!("--actor-preact-penalty must be a finite number >= 0, got {actor_preact_penalty}");
            }
            let init_scale = init_scale.unwrap_or(start.final_layer_scale);
            if !(init_scale.is_finite() && init_scale > 0.0) {
                anyhow::bail!("--init-scale must be a finite number > 0, got {init_scale}");
            }
            let mut ddpg = DdpgConfig {
                final_layer_scale: init_scale,
                warmup_steps: warmup_steps.unwrap_or(start.warmup_steps),
                actor_lr: actor_lr.unwrap_or(start.actor_lr),
                critic_lr: critic_lr.unwrap_or(start.critic_lr),
                actor_preact_penalty,
                ..start.clone()
            };
            if ou_noise {
                ddpg.noise = NoiseConfig::ou_default();
            }
            train::check_outputs(&out, &run_dir, resume, force)?;
            let opts = train::TrainOptions {
                episodes,
                seed: seed.or(base.as_ref().map(|b| b.seed)).unwrap_or(0),
                out: out.clone(),
                run_dir: run_dir.clone(),
                checkpoint_every,
                reward_scale,
                resume,
                progress: std::io::stderr().is_terminal(),
                shield: !no_shield && base.as_ref().is_none_or(|b| b.shield),
                ddpg,
            };
            let report = train::train(sc, &opts)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
            eprintln!("policy: {}; logs: {}", out.display(), run_dir.display());
        }
        Command::TrainLand {
            scenario,
            episodes,
            seed,
            out,
            run_dir,
            resume,
            force,
            checkpoint_every,
            reward_scale,
            frame,
            gaussian_noise,
            warmup_steps,
        } => {
            let sc = land::load_landing_scenario(&scenario)?;
            if !(reward_scale.is_finite() && reward_scale > 0.0) {
                anyhow::bail!("--reward-scale must be a finite number > 0, got {reward_scale}");
            }
            let frame = ActionFrame::from_name(&frame).ok_or_else(|| {
                anyhow::anyhow!("--frame must be absolute or platform, got {frame:?}")
            })?;
            let mut ddpg = land::paper_landing_config();
            ddpg.warmup_steps = warmup_steps;
            if let Some(std) = gaussian_noise {
                if !(std.is_finite() && std >= 0.0) {
                    anyhow::bail!("--gaussian-noise must be a finite number >= 0, got {std}");
                }
                ddpg.noise = NoiseConfig::Gaussian { std };
            }
            let out = out.unwrap_or_else(|| {
                PathBuf::from(format!("runs/train-land/{}.safetensors", sc.name))
            });
            let run_dir = run_dir.unwrap_or_else(|| train::default_run_dir(&out));
            train::check_outputs(&out, &run_dir, resume, force)?;
            let opts = land::LandTrainOptions {
                episodes,
                seed,
                out: out.clone(),
                run_dir: run_dir.clone(),
                checkpoint_every,
                reward_scale,
                frame,
                resume,
                progress: std::io::stderr().is_terminal(),
                ddpg,
            };
            let report = land::train_land(sc, &opts)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
            eprintln!("policy: {}; logs: {}", out.display(), run_dir.display());
        }
        Command::LandScenario { name } => {
            let s = land::load_landing_scenario(&name)?;
            println!("{}", serde_json::to_string_pretty(&s.to_file())?);
        }
        Command::LandEval {
            policy,
            scenarios,
            sigmas,
            trials,
            out,
        } => {
            let policy = match policy {
                Some(p) => {
                    let bytes = std::fs::read(&p)
                        .with_context(|| format!("cannot read {}", p.display()))?;
                    LandingPolicy::from_bytes("ddpg", &bytes)
                        .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?
                }
                None => LandingPolicy::bundled(),
            };
            if trials == 0 || trials > 100_000 {
                anyhow::bail!("--trials must be 1..=100000, got {trials}");
            }
            if let Some(s) = sigmas.iter().find(|s| !(s.is_finite() && **s >= 0.0)) {
                anyhow::bail!("--sigmas must be finite numbers >= 0, got {s}");
            }
            let md = land::land_eval(
                &policy,
                &land::LandEvalOptions {
                    scenarios,
                    sigmas,
                    trials,
                    out: out.clone(),
                },
            )?;
            print!("{md}");
            eprintln!("reports in {}", out.display());
        }
        Command::NewScenario {
            name,
            uavs,
            width,
            height,
            bases,
            no_fly_zones,
            grid_spacing,
            seed,
            description,
            paper_density,
            periods,
        } => {
            let sized = if paper_density {
                GenerateOptions::at_paper_density(uavs, seed)
            } else {
                GenerateOptions {
                    width,
                    height,
                    bases,
                    ..GenerateOptions::default()
                }
            };
            let opts = GenerateOptions {
                name: name.clone().unwrap_or_default(),
                uavs,
                width: sized.width,
                height: sized.height,
                bases: sized.bases,
                no_fly_zones,
                start: match grid_spacing {
                    Some(spacing) => StartFile::Grid { spacing },
                    None => StartFile::Ring { radius: 10.0 },
                },
                seed,
                ..GenerateOptions::default()
            };
            let mut file = generate(&opts);
            file.description = description;
            if periods.is_some() {
                file.episode_length = periods;
            }
            file.name = name.clone();
            // Refuse to print a scenario that would not load.
            Scenario::resolve(file.clone(), name.as_deref().unwrap_or("new-scenario"))
                .context("the generated scenario is invalid")?;
            println!("{}", serde_json::to_string_pretty(&file)?);
        }
        Command::Run {
            scenarios,
            planners,
            episodes,
            seed,
            out,
            policies,
            shard,
            export_geo,
            waypoint_period,
            position_noise,
            sensed_noise,
            telemetry_loss,
            field_knowledge,
        } => {
            let noise = batch::NoiseLevel::grid(&position_noise, &sensed_noise, &telemetry_loss)
                .map_err(anyhow::Error::msg)?;
            let shard = match shard {
                Some(s) => s,
                None => slurm_shard()?.unwrap_or(batch::Shard::ALL),
            };
            let out = out.unwrap_or_else(|| match shard.count {
                1 => PathBuf::from("runs/batch"),
                _ => PathBuf::from(format!("runs/batch/shard-{}", shard.index)),
            });
            let opts = batch::BatchOptions {
                scenarios,
                planners,
                episodes,
                seed,
                out,
                policies: match policies {
                    Some(dir) if !dir.is_dir() => {
                        anyhow::bail!("--policies {}: not a directory", dir.display())
                    }
                    Some(dir) => dir,
                    None => PathBuf::from("policies"),
                },
                shard,
                progress: std::io::stderr().is_terminal(),
                export_geo: export_geo.then_some(batch::GeoExport {
                    waypoint_period_s: waypoint_period,
                }),
                noise,
                field_knowledge,
            };
            let done = batch::run(&opts)?;
            if done.reports {
                eprintln!(
                    "{}; reports in {}",
                    skycover::io::plural(done.runs, "run"),
                    done.out.display()
                );
            } else {
                eprintln!(
                    "shard {shard}: {}; raw results in {} (combine with `skycover merge`)",
                    skycover::io::plural(done.runs, "run"),
                    done.out.display()
                );
            }
        }
        Command::Merge { dirs, out } => {
            let done = batch::merge(&dirs, &out)?;
            eprintln!(
                "merged {}, {}; reports in {}",
                skycover::io::plural(dirs.len(), "shard"),
                skycover::io::plural(done.runs, "run"),
                done.out.display()
            );
        }
        Command::TrainNav(args) => {
            let r = skycover::cli::train_nav::run(args, std::io::stderr().is_terminal())?;
            println!("{}", serde_json::to_string_pretty(&r)?);
        }
        Command::TrainGeneral(args) => {
            let r = skycover::cli::train_general::run(args, std::io::stderr().is_terminal())?;
            println!("{}", serde_json::to_string_pretty(&r)?);
        }
        Command::NavEval(args) => {
            let rows = skycover::batch::navigate::run(&args)?;
            println!("{}", serde_json::to_string_pretty(&rows)?);
        }
        Command::Plan {
            input,
            scenarios,
            policies,
        } => {
            let text = read_input(&input)?;
            let resp = skycover::cli::plan::plan(
                &text,
                &input,
                scenarios.as_deref(),
                policies.as_deref(),
            )?;
            println!("{}", serde_json::to_string_pretty(&resp)?);
        }
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(
                shell,
                &mut Cli::command(),
                "skycover",
                &mut std::io::stdout(),
            );
        }
        Command::Healthcheck { url, timeout } => {
            if !(timeout.is_finite() && timeout > 0.0) {
                anyhow::bail!("--timeout must be a number of seconds > 0");
            }
            healthcheck::check(&url, std::time::Duration::from_secs_f64(timeout))?;
        }
    }
    Ok(())
}

/// The shard of a Slurm array task: SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT, when both
/// are set. (Arrays must start at 0 with step 1, e.g. `--array=0-3`.)
fn slurm_shard() -> Result<Option<batch::Shard>> {
    let (Ok(id), Ok(count)) = (
        std::env::var("SLURM_ARRAY_TASK_ID"),
        std::env::var("SLURM_ARRAY_TASK_COUNT"),
    ) else {
        return Ok(None);
    };
    let shard: batch::Shard = format!("{id}/{count}")
        .parse()
        .map_err(|e| anyhow::anyhow!("SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT: {e}"))?;
    eprintln!("shard {shard} from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT");
    Ok(Some(shard))
}

fn read_input(input: &str) -> Result<String> {
    if input == "-" {
        let mut s = String::new();
        std::io::stdin()
            .read_to_string(&mut s)
            .context("cannot read standard input")?;
        Ok(s)
    } else {
        skycover::io::files::read_text(
            std::path::Path::new(input),
            skycover::io::files::MAX_SCENARIO_BYTES,
            "input",
        )
    }
}

/// `--field-knowledge`'s values.
fn parse_field_knowledge(s: &str) -> Result<skycover::model::belief::FieldKnowledge, String> {
    skycover::model::belief::FieldKnowledge::parse(s)
        .ok_or_else(|| format!("{s:?} is not a field knowledge mode: known, sensed or prior"))
}
