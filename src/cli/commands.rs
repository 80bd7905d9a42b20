//! What each subcommand does, given its parsed arguments ([`crate::cli::args`]): the checks
//! clap cannot express, then one call into the library.

use crate::api::{evaluation, EvaluateRequest, EvaluateResponse};
use crate::batch;
use crate::cli::args::*;
use crate::cli::healthcheck;
use crate::cli::land;
use crate::cli::train;
use crate::io::files::load_scenario;
use crate::learn::ddpg::{DdpgConfig, NoiseConfig};
use crate::learn::env::landing::ActionFrame;
use crate::model::generate::{generate, GenerateOptions};
use crate::model::scenario::{json_path, Scenario, StartFile, BUNDLED};
use crate::model::World;
use crate::planner::land::LandingPolicy;
use anyhow::{Context, Result};
use std::io::{IsTerminal, Read};
use std::path::PathBuf;

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    if matches!(
        cli.command,
        Command::Scenario(_)
            | Command::LandScenario(_)
            | Command::NewScenario(_)
            | Command::Completions(_)
            | Command::Evaluate(_)
            | Command::Plan(_)
    ) {
        quiet_on_closed_pipe();
    }
    match cli.command {
        Command::Serve(args) => serve(args),
        Command::Evaluate(args) => evaluate(args),
        Command::Scenario(args) => print_scenario(args),
        Command::Train(args) => train_swarm(args),
        Command::TrainLand(args) => train_landing(args),
        Command::LandScenario(args) => print_landing_scenario(args),
        Command::LandEval(args) => evaluate_landing(args),
        Command::NewScenario(args) => new_scenario(args),
        Command::Run(args) => run_batch(args),
        Command::Merge(args) => merge_shards(args),
        Command::TrainNav(args) => train_navigator(args),
        Command::TrainGeneral(args) => train_general_policy(args),
        Command::NavEval(args) => evaluate_navigators(args),
        Command::Plan(args) => plan_once(args),
        Command::Completions(args) => completions(args),
        Command::Healthcheck(args) => probe(args),
        Command::Mavlink(args) => crate::cli::mavlink::fly(args),
    }
}

/// A command that prints and exits ends quietly, as a Unix filter does, when its reader goes
/// (`skycover scenario paper-n20 | head`): the default action of SIGPIPE, which Rust's runtime
/// sets to ignore (so `println!` would panic on the closed pipe). Not for commands holding
/// sockets or running long jobs: they get the error instead.
fn quiet_on_closed_pipe() {
    // SAFETY: setting a signal's disposition to its default before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

fn serve(args: ServeArgs) -> Result<()> {
    let ServeArgs {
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
        swarm_store_mib,
        inline_cache_mib,
        tokens,
        insecure_no_auth,
        tls_cert,
        tls_key,
        token_rate,
        token_in_flight,
        cors_origins,
    } = args;
    if !(max_request_work.is_finite() && max_request_work > 0.0) {
        anyhow::bail!("--max-request-work must be a finite number > 0, got {max_request_work}");
    }
    let addr = crate::server::listen_addr(&addr, port)?;
    crate::server::logging::init(log_level.as_deref(), log_format)?;
    if let Some(r) = token_rate {
        if !(r.is_finite() && r > 0.0) {
            anyhow::bail!("--token-rate must be a finite number > 0, got {r}");
        }
    }
    if token_in_flight == Some(0) {
        anyhow::bail!("--token-in-flight must be at least 1");
    }
    crate::server::serve(crate::server::ServeOptions {
        addr,
        scenarios,
        policies,
        demo: demo.then(|| crate::server::demo::DemoOptions {
            planner: demo_planner,
            scenario: demo_scenario,
            period: std::time::Duration::from_millis(demo_period_ms),
        }),
        config: crate::server::ServerConfig {
            max_in_flight,
            max_request_work,
            swarm_store,
            swarm_store_ttl: std::time::Duration::from_secs(swarm_store_ttl),
            swarm_store_timeout: std::time::Duration::from_millis(swarm_store_timeout_ms),
            swarm_store_bytes: usize::try_from(swarm_store_mib << 20).unwrap_or(usize::MAX),
            inline_cache_bytes: usize::try_from(inline_cache_mib << 20).unwrap_or(usize::MAX),
            cors_origins,
            token_rate,
            token_in_flight,
            ..Default::default()
        },
        tokens,
        insecure_no_auth,
        tls: tls_cert.zip(tls_key),
    })?;
    Ok(())
}

fn evaluate(args: EvaluateArgs) -> Result<()> {
    let EvaluateArgs {
        scenario,
        input,
        api,
    } = args;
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
        anyhow::bail!("{input}: {}", crate::api::non_finite_error().message);
    }
    let text = match api {
        ApiVersion::V1 => serde_json::to_string_pretty(&EvaluateResponse::from(resp)),
        ApiVersion::V2 => serde_json::to_string_pretty(&resp),
    };
    println!("{}", text?);
    Ok(())
}

fn print_scenario(args: ScenarioArgs) -> Result<()> {
    let ScenarioArgs { name, list } = args;
    if list {
        for (n, text) in BUNDLED {
            let s = Scenario::from_json(text, n)?;
            println!("{n}\tN={}\t{}", s.n(), s.description);
        }
        return Ok(());
    }
    let s = load_scenario(name.as_deref())?;
    println!("{}", serde_json::to_string_pretty(&s.to_file())?);
    Ok(())
}

fn train_swarm(args: TrainArgs) -> Result<()> {
    let TrainArgs {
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
    } = args;
    let mut sc = load_scenario(Some(&scenario))?;
    let out = out.unwrap_or_else(|| PathBuf::from(format!("runs/train/{}.safetensors", sc.name)));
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
        .map_err(|_| anyhow::anyhow!("unknown reward mode {mode:?}: expected coverage or paper"))?;
    let reward_scale = reward_scale
        .or(base.as_ref().map(|b| b.reward_scale))
        .unwrap_or(0.01);
    if !(reward_scale.is_finite() && reward_scale > 0.0) {
        anyhow::bail!("--reward-scale must be a finite number > 0, got {reward_scale}");
    }
    let actor_preact_penalty = actor_preact_penalty.unwrap_or(start.actor_preact_penalty);
    if !(actor_preact_penalty.is_finite() && actor_preact_penalty >= 0.0) {
        anyhow::bail!(
            "--actor-preact-penalty must be a finite number >= 0, got {actor_preact_penalty}"
        );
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
    Ok(())
}

fn train_landing(args: TrainLandArgs) -> Result<()> {
    let TrainLandArgs {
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
    } = args;
    let sc = land::load_landing_scenario(&scenario)?;
    if !(reward_scale.is_finite() && reward_scale > 0.0) {
        anyhow::bail!("--reward-scale must be a finite number > 0, got {reward_scale}");
    }
    let frame = ActionFrame::from_name(&frame)
        .ok_or_else(|| anyhow::anyhow!("--frame must be absolute or platform, got {frame:?}"))?;
    let mut ddpg = land::paper_landing_config();
    ddpg.warmup_steps = warmup_steps;
    if let Some(std) = gaussian_noise {
        if !(std.is_finite() && std >= 0.0) {
            anyhow::bail!("--gaussian-noise must be a finite number >= 0, got {std}");
        }
        ddpg.noise = NoiseConfig::Gaussian { std };
    }
    let out =
        out.unwrap_or_else(|| PathBuf::from(format!("runs/train-land/{}.safetensors", sc.name)));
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
    Ok(())
}

fn print_landing_scenario(args: LandScenarioArgs) -> Result<()> {
    let LandScenarioArgs { name } = args;
    let s = land::load_landing_scenario(&name)?;
    println!("{}", serde_json::to_string_pretty(&s.to_file())?);
    Ok(())
}

fn evaluate_landing(args: LandEvalArgs) -> Result<()> {
    let LandEvalArgs {
        policy,
        scenarios,
        sigmas,
        trials,
        out,
    } = args;
    let policy = match policy {
        Some(p) => {
            let bytes =
                std::fs::read(&p).with_context(|| format!("cannot read {}", p.display()))?;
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
    Ok(())
}

fn new_scenario(args: NewScenarioArgs) -> Result<()> {
    let NewScenarioArgs {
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
    } = args;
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
    Ok(())
}

fn run_batch(args: RunArgs) -> Result<()> {
    let RunArgs {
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
        start_jitter,
    } = args;
    if !(start_jitter.is_finite() && (0.0..=1000.0).contains(&start_jitter)) {
        anyhow::bail!("--start-jitter must be a distance in [0, 1000] m, got {start_jitter}");
    }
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
        jitter_m: start_jitter,
    };
    let done = batch::run(&opts)?;
    if done.reports {
        eprintln!(
            "{}; reports in {}",
            crate::io::plural(done.runs, "run"),
            done.out.display()
        );
    } else {
        eprintln!(
            "shard {shard}: {}; raw results in {} (combine with `skycover merge`)",
            crate::io::plural(done.runs, "run"),
            done.out.display()
        );
    }
    Ok(())
}

fn merge_shards(args: MergeArgs) -> Result<()> {
    let MergeArgs { dirs, out } = args;
    let done = batch::merge(&dirs, &out)?;
    eprintln!(
        "merged {}, {}; reports in {}",
        crate::io::plural(dirs.len(), "shard"),
        crate::io::plural(done.runs, "run"),
        done.out.display()
    );
    Ok(())
}

fn train_navigator(args: crate::cli::train_nav::TrainNavArgs) -> Result<()> {
    let r = crate::cli::train_nav::run(args, std::io::stderr().is_terminal())?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}

fn train_general_policy(args: crate::cli::train_general::TrainGeneralArgs) -> Result<()> {
    let r = crate::cli::train_general::run(args, std::io::stderr().is_terminal())?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    Ok(())
}

fn evaluate_navigators(args: crate::batch::navigate::NavEvalArgs) -> Result<()> {
    let rows = crate::batch::navigate::run(&args)?;
    println!("{}", serde_json::to_string_pretty(&rows)?);
    Ok(())
}

fn plan_once(args: PlanArgs) -> Result<()> {
    let PlanArgs {
        input,
        scenarios,
        policies,
    } = args;
    let text = read_input(&input)?;
    let resp = crate::cli::plan::plan(&text, &input, scenarios.as_deref(), policies.as_deref())?;
    println!("{}", serde_json::to_string_pretty(&resp)?);
    Ok(())
}

fn completions(args: CompletionsArgs) -> Result<()> {
    let CompletionsArgs { shell } = args;
    use clap::CommandFactory;
    clap_complete::generate(
        shell,
        &mut Cli::command(),
        "skycover",
        &mut std::io::stdout(),
    );
    Ok(())
}

fn probe(args: HealthcheckArgs) -> Result<()> {
    let HealthcheckArgs { url, timeout } = args;
    if !(timeout.is_finite() && timeout > 0.0) {
        anyhow::bail!("--timeout must be a number of seconds > 0");
    }
    healthcheck::check(&url, std::time::Duration::from_secs_f64(timeout))?;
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
        crate::io::files::read_text(
            std::path::Path::new(input),
            crate::io::files::MAX_SCENARIO_BYTES,
            "input",
        )
    }
}

/// `--field-knowledge`'s values.
pub fn parse_field_knowledge(s: &str) -> Result<crate::model::belief::FieldKnowledge, String> {
    crate::model::belief::FieldKnowledge::parse(s)
        .ok_or_else(|| format!("{s:?} is not a field knowledge mode: known, sensed or prior"))
}
