//! The `skycover` command line: a thin shell over the library.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use skycover::api::{evaluate, EvaluateRequest};
use skycover::files::load_scenario;
use skycover::generate::{generate, GenerateOptions};
use skycover::model::World;
use skycover::scenario::{Scenario, StartFile, BUNDLED};
use std::io::Read;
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
    },
    /// Print a scenario with every default filled in (bundled name or path).
    Scenario {
        /// Bundled name or path; `--list` to see the bundled names.
        name: Option<String>,
        /// List the bundled scenarios.
        #[arg(long)]
        list: bool,
    },
    /// Write a new random scenario (MODEL.md's paper style) to standard output.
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
        /// Start on a square lattice of this spacing (m) instead of MODEL.md's 10 m ring.
        #[arg(long)]
        grid_spacing: Option<f64>,
        /// Generator seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Free-text description.
        #[arg(long)]
        description: Option<String>,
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
        } => skycover::server::serve(skycover::server::ServeOptions {
            addr,
            scenarios,
            policies,
            config: skycover::server::ServerConfig {
                max_in_flight,
                ..Default::default()
            },
        })?,
        Command::Evaluate { scenario, input } => {
            let world = World::new(load_scenario(scenario.as_deref())?);
            let text = read_input(&input)?;
            let de = &mut serde_json::Deserializer::from_str(&text);
            let req: EvaluateRequest = serde_path_to_error::deserialize(de)
                .map_err(|e| anyhow::anyhow!("{input}: field `{}`: {}", e.path(), e.inner()))?;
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
    }
    Ok(())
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
