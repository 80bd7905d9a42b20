//! The `skycover` command line: a thin shell over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use skycover::api::{evaluate, EvaluateRequest};
use skycover::batch;
use skycover::cli::files::load_scenario;
use skycover::cli::healthcheck;
use skycover::cli::train;
use skycover::learn::ddpg::{DdpgConfig, NoiseConfig};
use skycover::model::generate::{generate, GenerateOptions};
use skycover::model::scenario::{json_path, Scenario, StartFile, BUNDLED};
use skycover::model::World;
use std::io::{IsTerminal, Read};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "skycover", version, about = "Coverage planner for UAV swarms")]
struct Cli {
    #[command(subcommand)]
    command: Command,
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
    },
    /// Serve the planner HTTP API (see api/openapi.yaml) until SIGTERM or Ctrl-C.
    Serve {
        /// Address to listen on.
        #[arg(long, default_value = "127.0.0.1:8080")]
        addr: std::net::SocketAddr,
        /// Also serve every `*.json` scenario in this directory.
        #[arg(long)]
        scenarios: Option<std::path::PathBuf>,
        /// Load DDPG policies from this directory.
        #[arg(long)]
        policies: Option<std::path::PathBuf>,
        /// Requests handled at once; more are shed with 503.
        #[arg(long, default_value_t = 64)]
        max_in_flight: usize,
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
    Train {
        /// Scenario: a bundled name or a path.
        scenario: String,
        /// Episodes in all (a resumed run continues up to this count).
        #[arg(long, default_value_t = 500)]
        episodes: u64,
        /// Seed of all randomness.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The policy file to write (safetensors). Default: policies/<scenario>.safetensors.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Directory for the checkpoint, episodes.csv, reward.svg and summary.json.
        /// Default: the policy path with the extension `.train`.
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Continue from the run directory's checkpoint.
        #[arg(long)]
        resume: bool,
        /// Checkpoint every this many episodes.
        #[arg(long, default_value_t = 10)]
        checkpoint_every: u64,
        /// Multiplier of the reward the learner sees (logs stay unscaled).
        #[arg(long, default_value_t = 0.01)]
        reward_scale: f64,
        /// Ornstein-Uhlenbeck exploration noise (theta 0.15, sigma 0.2) instead of Gaussian 0.1.
        #[arg(long)]
        ou_noise: bool,
        /// Override the scenario's reward mode (`paper` or `coverage`).
        #[arg(long)]
        reward_mode: Option<String>,
        /// Scale of the actor's and critic's output-layer init (Xavier x this). Small values
        /// start the swarm near hover, which keeps it connected while it learns (Lillicrap et
        /// al. use U(-3e-3, 3e-3), about 0.03 here).
        #[arg(long, default_value_t = 0.03)]
        init_scale: f32,
        /// Environment steps of uniformly random actions before the actor acts and learning
        /// starts.
        #[arg(long, default_value_t = 1000)]
        warmup_steps: u64,
        /// Adam learning rate of the actor. Without --actor-preact-penalty, Adam's coherent
        /// steps saturate the tanh outputs within episodes (1e-5 and below only delay it).
        #[arg(long, default_value_t = 1e-4)]
        actor_lr: f32,
        /// Adam learning rate of the critic.
        #[arg(long, default_value_t = 1e-3)]
        critic_lr: f32,
        /// Train without the connectivity shield (the policy's commands fly unchecked).
        #[arg(long)]
        no_shield: bool,
        /// Weight of a penalty on the actor's pre-tanh outputs, which keeps the tanh from
        /// saturating (0 = plain DDPG).
        #[arg(long, default_value_t = 0.1)]
        actor_preact_penalty: f32,
    },
    /// Write a new random scenario (docs/model.md's paper style) to standard output.
    NewScenario {
        /// Scenario name.
        #[arg(long, default_value = "generated")]
        name: String,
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
        /// Planners, comma-separated: ddpg, convex, lloyd, hover (ddpg: every policy file in
        /// --policies whose N fits; ddpg:<stem> for one file).
        #[arg(long, default_value = "ddpg,convex,lloyd,hover", value_delimiter = ',')]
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
        /// Directory of DDPG policy files.
        #[arg(long, default_value = "policies")]
        policies: PathBuf,
        /// Do only shard I of N (0-based): runs j with j mod N == I.
        #[arg(long)]
        shard: Option<batch::Shard>,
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
    /// Fly navigators through held-out random cities side by side (success, collisions,
    /// time-outs, path length against A*'s, trajectory plots).
    NavEval(skycover::batch::navigate::NavEvalArgs),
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
            scenarios,
            policies,
            max_in_flight,
            demo,
            demo_planner,
            demo_scenario,
            demo_period_ms,
        } => skycover::server::serve(skycover::server::ServeOptions {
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
                ..Default::default()
            },
        })?,
        Command::Evaluate { scenario, input } => {
            let world = World::new(load_scenario(scenario.as_deref())?);
            let text = read_input(&input)?;
            let de = &mut serde_json::Deserializer::from_str(&text);
            let req: EvaluateRequest =
                serde_path_to_error::deserialize(de).map_err(|e| match json_path(e.path()) {
                    p if p.is_empty() => anyhow::anyhow!("{input}: {}", e.inner()),
                    p => anyhow::anyhow!("{input}: field `{p}`: {}", e.inner()),
                })?;
            let resp = evaluate(&world, &req).map_err(|e| match &e.field {
                Some(f) => anyhow::anyhow!("{input}: field `{f}`: {}", e.message),
                None => anyhow::anyhow!("{input}: {}", e.message),
            })?;
            println!("{}", serde_json::to_string_pretty(&resp)?);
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
            if let Some(mode) = reward_mode {
                sc.reward_mode = serde_json::from_value(serde_json::Value::String(mode.clone()))
                    .map_err(|_| {
                        anyhow::anyhow!("unknown reward mode {mode:?}: expected paper or coverage")
                    })?;
            }
            if !(reward_scale.is_finite() && reward_scale > 0.0) {
                anyhow::bail!("--reward-scale must be a finite number > 0, got {reward_scale}");
            }
            let out =
                out.unwrap_or_else(|| PathBuf::from(format!("policies/{}.safetensors", sc.name)));
            let run_dir = run_dir.unwrap_or_else(|| train::default_run_dir(&out));
            if !(actor_preact_penalty.is_finite() && actor_preact_penalty >= 0.0) {
                anyhow::bail!("--actor-preact-penalty must be a finite number >= 0, got {actor_preact_penalty}");
            }
            if !(init_scale.is_finite() && init_scale > 0.0) {
                anyhow::bail!("--init-scale must be a finite number > 0, got {init_scale}");
            }
            let mut ddpg = DdpgConfig {
                final_layer_scale: init_scale,
                warmup_steps,
                actor_lr,
                critic_lr,
                actor_preact_penalty,
                ..DdpgConfig::default()
            };
            if ou_noise {
                ddpg.noise = NoiseConfig::ou_default();
            }
            let opts = train::TrainOptions {
                episodes,
                seed,
                out: out.clone(),
                run_dir: run_dir.clone(),
                checkpoint_every,
                reward_scale,
                resume,
                progress: std::io::stderr().is_terminal(),
                shield: !no_shield,
                ddpg,
            };
            let report = train::train(sc, &opts)?;
            println!("{}", serde_json::to_string_pretty(&report)?);
            eprintln!("policy: {}; logs: {}", out.display(), run_dir.display());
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
        } => {
            let opts = GenerateOptions {
                name: name.clone(),
                uavs,
                width,
                height,
                bases,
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
            // Refuse to print a scenario that would not load.
            Scenario::resolve(file.clone(), &name).context("the generated scenario is invalid")?;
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
        } => {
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
                policies,
                shard,
                progress: std::io::stderr().is_terminal(),
            };
            let done = batch::run(&opts)?;
            if done.reports {
                eprintln!("{} runs; reports in {}", done.runs, done.out.display());
            } else {
                eprintln!(
                    "shard {shard}: {} runs; raw results in {} (combine with `skycover merge`)",
                    done.runs,
                    done.out.display()
                );
            }
        }
        Command::Merge { dirs, out } => {
            let done = batch::merge(&dirs, &out)?;
            eprintln!(
                "merged {} shards, {} runs; reports in {}",
                dirs.len(),
                done.runs,
                done.out.display()
            );
        }
        Command::TrainNav(args) => {
            let r = skycover::cli::train_nav::run(args, std::io::stderr().is_terminal())?;
            println!("{}", serde_json::to_string_pretty(&r)?);
        }
        Command::NavEval(args) => {
            let rows = skycover::batch::navigate::run(&args)?;
            println!("{}", serde_json::to_string_pretty(&rows)?);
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
        std::fs::read_to_string(input).with_context(|| format!("cannot read {input}"))
    }
}
