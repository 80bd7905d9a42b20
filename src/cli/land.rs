//! `skycover train-land` and `skycover land-eval`: the shells around the landing environment
//! ([`crate::learn::env::landing`]) and the landing controllers ([`crate::planner::land`]).
//!
//! Training shares [`crate::cli::train`]'s run files (atomic checkpoint with the CSV rows in its
//! metadata, `episodes.csv`, `reward.svg`, `summary.json`, `--resume`) and progress bar; the
//! evaluation writes the paper-style tables, every trial as CSV, and a plot of a few landings.

use crate::cli::train::{
    convergence_episode, reward_gain, rewards_of, run_identity, RecentEpisodes, RunFiles,
};
use crate::io::files::write_atomic;
use crate::io::plot::PALETTE;
use crate::io::progress::progress_bar;
use crate::learn::ddpg::{Ddpg, DdpgConfig, Env};
use crate::learn::env::landing::{ActionFrame, LandingEncoding, LandingEnv};
use crate::model::landing::{LandingScenario, MeasurementNoise, BUNDLED_LANDING};
use crate::planner::land::{
    evaluate, fly, Condition, ConditionStats, LandingController, LandingPolicy, PdTracker, Trial,
};
use anyhow::{Context, Result};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// A landing scenario by bundled name (`land-train`, ...) or path.
pub fn load_landing_scenario(spec: &str) -> Result<LandingScenario> {
    if let Some(s) = LandingScenario::bundled(spec) {
        return Ok(s);
    }
    let path = Path::new(spec);
    if !path.exists() {
        let names: Vec<&str> = BUNDLED_LANDING.iter().map(|(n, _)| *n).collect();
        anyhow::bail!(
            "{spec}: no such file, and not a bundled landing scenario ({})",
            names.join(", ")
        );
    }
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Ok(LandingScenario::from_json(&text, spec)?)
}

/// The DDPG settings of the landing paper: actor and critic 200-100 ReLU (tanh actor output),
/// Adam 1e-4 / 1e-3, batch 64, Ornstein-Uhlenbeck exploration (theta 0.15, sigma 0.2); the rest
/// as [`DdpgConfig::default`] (gamma 0.99, tau 0.005, replay 1e6, 1000 warm-up steps) with the
/// output layers initialised small (Xavier x 0.03, about the U(-3e-3, 3e-3) of Lillicrap et al.).
pub fn paper_landing_config() -> DdpgConfig {
    DdpgConfig {
        actor_hidden: vec![200, 100],
        critic_hidden: vec![200, 100],
        actor_lr: 1e-4,
        critic_lr: 1e-3,
        batch_size: 64,
        noise: crate::learn::ddpg::NoiseConfig::ou_default(),
        final_layer_scale: 0.03,
        ..DdpgConfig::default()
    }
}

/// Options of one landing training run.
#[derive(Debug, Clone)]
pub struct LandTrainOptions {
    /// Episodes in all (a resumed run continues up to this count).
    pub episodes: u64,
    /// Seed of all randomness.
    pub seed: u64,
    /// The policy file to write.
    pub out: PathBuf,
    /// Where the checkpoint, CSV, plot and summary go.
    pub run_dir: PathBuf,
    /// Checkpoint every this many episodes.
    pub checkpoint_every: u64,
    /// Multiplier of the reward the learner sees (logs are unscaled).
    pub reward_scale: f64,
    /// What the action is relative to.
    pub frame: ActionFrame,
    /// Continue from the run directory's checkpoint.
    pub resume: bool,
    /// Draw a progress bar (else a line per checkpoint).
    pub progress: bool,
    /// DDPG hyper-parameters (the seed is overwritten by `seed`).
    pub ddpg: DdpgConfig,
}

/// The CSV header of the landing training log.
pub const LAND_CSV_HEADER: &str =
    "episode,reward,steps,touchdown,t_land,offset_x,offset_y,on_platform,success,critic_loss,actor_loss,steps_per_s";

/// What `train-land` reports at the end.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LandTrainReport {
    /// Scenario name.
    pub scenario: String,
    /// Episodes trained.
    pub episodes: u64,
    /// Environment steps over the whole run.
    pub total_steps: u64,
    /// Seed.
    pub seed: u64,
    /// Action frame.
    pub frame: String,
    /// Wall time of this invocation (s); a resumed run counts only its own part.
    pub wall_time_s: f64,
    /// CPU time of this process (user + system, s), when the OS tells it.
    pub cpu_time_s: Option<f64>,
    /// Mean episode reward of the first 10 episodes.
    pub initial_reward: f64,
    /// Mean episode reward of the last 50.
    pub final_reward: f64,
    /// (final - initial) / |initial|.
    pub gain: f64,
    /// First episode from which the 10-episode mean stays within 5% of the final mean.
    pub converged_at: Option<u64>,
    /// Success rate while training (with exploration noise) over the last 100 episodes.
    pub training_success_last_100: f64,
    /// The deterministic policy on 100 trials of the training scenario (held-out starts).
    pub check: ConditionStats,
}

/// Train (or resume) a landing policy on `scenario`.
pub fn train_land(scenario: LandingScenario, opts: &LandTrainOptions) -> Result<LandTrainReport> {
    let sc = Arc::new(scenario);
    let encoding = LandingEncoding::for_scenario(&sc, opts.frame);
    let mut env = LandingEnv::new(Arc::clone(&sc), encoding, opts.reward_scale);
    let files = RunFiles::create(&opts.run_dir)?;
    let mut identity = run_identity(
        &serde_json::to_string(&sc.to_file())?,
        opts.seed,
        opts.reward_scale,
    );
    identity.insert("train.frame".to_string(), opts.frame.name().to_string());
    let cfg = DdpgConfig {
        seed: opts.seed,
        ..opts.ddpg.clone()
    };
    // Every option that shapes the run is in `identity`, checked on resume.
    let (mut agent, mut rows) = files.open(
        opts.resume,
        &identity,
        &cfg,
        env.obs_dim(),
        env.act_dim(),
        |_, _| Vec::new(),
    )?;
    let start_episode = agent.episodes();
    let bar = progress_bar(
        opts.progress,
        opts.episodes,
        start_episode,
        &format!("train-land {}", sc.name),
    );
    files.say_resuming(
        &format!("train-land {}", sc.name),
        start_episode,
        opts.episodes,
    );
    let policy_meta = |agent: &Ddpg| {
        let mut m = BTreeMap::new();
        encoding.to_metadata(&mut m);
        m.insert("kind".into(), "landing".into());
        m.insert("land.descent_speed".into(), sc.descent_speed.to_string());
        m.insert("land.v_max".into(), sc.v_max.to_string());
        m.insert("scenario".into(), sc.name.clone());
        m.insert("episodes".into(), agent.episodes().to_string());
        m.insert("seed".into(), opts.seed.to_string());
        m.insert("obs_dim".into(), "6".into());
        m.insert("act_dim".into(), "2".into());
        m
    };
    let write = |agent: &Ddpg, rows: &[String]| {
        files.write(
            agent,
            &identity,
            rows,
            LAND_CSV_HEADER,
            &sc.name,
            &opts.out,
            &policy_meta(agent),
        )
    };
    let t0 = Instant::now();
    let mut recent_times = RecentEpisodes::default();
    while agent.episodes() < opts.episodes {
        let t = Instant::now();
        let st = agent.train_episode(&mut env);
        let took = t.elapsed().as_secs_f64();
        let sps = st.steps as f64 / took.max(1e-9);
        recent_times.push(took);
        let ep = env.episode();
        let fin = |x: f64| {
            if x.is_finite() {
                format!("{x:.6}")
            } else {
                String::new()
            }
        };
        let (td, tl, ox, oy, on, ok) = match ep.touchdown {
            Some(d) => (
                1,
                format!("{:.3}", d.t),
                format!("{:.4}", d.offset.x),
                format!("{:.4}", d.offset.y),
                d.on_platform as u8,
                d.success as u8,
            ),
            None => (0, String::new(), String::new(), String::new(), 0, 0),
        };
        rows.push(format!(
            "{},{:.4},{},{td},{tl},{ox},{oy},{on},{ok},{},{},{:.1}",
            st.episode,
            ep.reward,
            ep.steps,
            fin(st.mean_critic_loss),
            fin(st.mean_actor_loss),
            sps
        ));
        let recent = recent_success(&rows, 50);
        bar.set_message(format!(
            "reward {:.1}, success (last 50) {:.0}%, {:.0} steps/s",
            ep.reward,
            100.0 * recent,
            sps
        ));
        bar.set_position(agent.episodes());
        if agent.episodes() % opts.checkpoint_every.max(1) == 0 || agent.episodes() == opts.episodes
        {
            write(&agent, &rows)?;
            if !opts.progress {
                let left = recent_times.time_left(opts.episodes - agent.episodes());
                eprintln!(
                    "train-land {}: episode {}/{}: reward {:.1}, success (last 50) {:.0}%, {:.0} steps/s, about {:.0} s of training left",
                    sc.name,
                    agent.episodes(),
                    opts.episodes,
                    ep.reward,
                    100.0 * recent,
                    sps,
                    left
                );
            }
        }
    }
    if agent.episodes() == start_episode {
        write(&agent, &rows)?;
    }
    bar.finish();
    let rewards = rewards_of(&rows);
    let (initial, final_, gain) = reward_gain(&rewards);
    let bytes = crate::learn::checkpoint::encode_policy(&agent, &policy_meta(&agent))?;
    let policy = LandingPolicy::from_bytes("ddpg", &bytes).map_err(anyhow::Error::msg)?;
    let check: Vec<Trial> = (0..100)
        .map(|k| fly(&sc, &MeasurementNoise::NONE, &policy, CHECK_SEED, k, false))
        .collect();
    let report = LandTrainReport {
        scenario: sc.name.clone(),
        episodes: agent.episodes(),
        total_steps: agent.total_steps(),
        seed: opts.seed,
        frame: opts.frame.name().into(),
        wall_time_s: t0.elapsed().as_secs_f64(),
        cpu_time_s: crate::cli::train::process_cpu_seconds(),
        initial_reward: initial,
        final_reward: final_,
        gain,
        converged_at: convergence_episode(&rewards),
        training_success_last_100: recent_success(&rows, 100),
        check: crate::planner::land::stats(&sc.name, "ddpg", &check),
    };
    write_atomic(
        &files.summary,
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    Ok(report)
}

/// Seed of the post-training check's trials (never a training start: training draws its starts
/// from the agent's own environment stream).
const CHECK_SEED: u64 = 0xC4EC;

fn recent_success(rows: &[String], n: usize) -> f64 {
    let tail = &rows[rows.len().saturating_sub(n)..];
    if tail.is_empty() {
        return 0.0;
    }
    let ok = tail
        .iter()
        .filter(|r| r.split(',').nth(8) == Some("1"))
        .count();
    ok as f64 / tail.len() as f64
}

/// Options of `land-eval`.
#[derive(Debug, Clone)]
pub struct LandEvalOptions {
    /// Scenarios (bundled names or paths), one condition set each.
    pub scenarios: Vec<String>,
    /// Noise levels; each is applied once in physical units and once in normalised units
    /// (0 only once).
    pub sigmas: Vec<f64>,
    /// Trials per condition and controller.
    pub trials: usize,
    /// Output directory.
    pub out: PathBuf,
}

/// The conditions of an evaluation: every scenario under no noise and every sigma, in physical
/// units (m, m/s, and the contact reading) and in normalised state units (sigma times each
/// variable's scale in `encoding`).
pub fn conditions(
    scenarios: &[LandingScenario],
    sigmas: &[f64],
    encoding: &LandingEncoding,
) -> Vec<Condition> {
    let mut out = Vec::new();
    for sc in scenarios {
        let short = sc
            .name
            .strip_prefix("land-")
            .unwrap_or(&sc.name)
            .to_string();
        for &sigma in sigmas {
            if sigma == 0.0 {
                out.push(Condition {
                    label: format!("{short}, no noise"),
                    scenario: sc.clone(),
                    noise: MeasurementNoise::NONE,
                    sigma,
                    units: "physical".into(),
                });
                continue;
            }
            out.push(Condition {
                label: format!("{short}, sigma {sigma} (m, m/s)"),
                scenario: sc.clone(),
                noise: MeasurementNoise {
                    position: sigma,
                    height: sigma,
                    velocity: sigma,
                    contact: sigma,
                },
                sigma,
                units: "physical".into(),
            });
            out.push(Condition {
                label: format!("{short}, sigma {sigma} (normalised)"),
                scenario: sc.clone(),
                noise: encoding.normalised_noise(sigma),
                sigma,
                units: "normalised".into(),
            });
        }
    }
    out
}

/// Run the evaluation of `policy` against the PD baseline and write `summary.md`,
/// `stats.json`, `trials.csv` and `trajectories.svg` into `opts.out`. Returns the summary text.
pub fn land_eval(policy: &LandingPolicy, opts: &LandEvalOptions) -> Result<String> {
    let scenarios: Vec<LandingScenario> = opts
        .scenarios
        .iter()
        .map(|s| load_landing_scenario(s))
        .collect::<Result<_>>()?;
    let conds = conditions(&scenarios, &opts.sigmas, &policy.encoding());
    let pd = PdTracker::default();
    let raw = policy.clone().with_symmetrisation("ddpg-raw", false);
    let ctls: [&dyn LandingController; 3] = [policy, &raw, &pd];
    let results = evaluate(&conds, &ctls, opts.trials, 3);
    std::fs::create_dir_all(&opts.out)
        .with_context(|| format!("cannot create {}", opts.out.display()))?;
    let mut csv = String::from(
        "condition,controller,trial,steps,touchdown,t_land,offset_x,offset_y,on_platform,success\n",
    );
    for (st, trials) in &results {
        for t in trials {
            match t.touchdown {
                Some(d) => csv.push_str(&format!(
                    "\"{}\",{},{},{},1,{},{},{},{},{}\n",
                    st.condition,
                    st.controller,
                    t.index,
                    t.steps,
                    d.t,
                    d.offset.x,
                    d.offset.y,
                    d.on_platform as u8,
                    d.success as u8
                )),
                None => csv.push_str(&format!(
                    "\"{}\",{},{},{},0,,,,0,0\n",
                    st.condition, st.controller, t.index, t.steps
                )),
            }
        }
    }
    write_atomic(&opts.out.join("trials.csv"), csv.as_bytes())?;
    let stats: Vec<&ConditionStats> = results.iter().map(|(s, _)| s).collect();
    write_atomic(
        &opts.out.join("stats.json"),
        serde_json::to_string_pretty(&stats)?.as_bytes(),
    )?;
    let svg = trajectories_svg(&results, &conds);
    write_atomic(&opts.out.join("trajectories.svg"), svg.as_bytes())?;
    let md = summary_markdown(policy, &results, opts.trials);
    write_atomic(&opts.out.join("summary.md"), md.as_bytes())?;
    Ok(md)
}

fn summary_markdown(
    policy: &LandingPolicy,
    results: &[(ConditionStats, Vec<Trial>)],
    trials: usize,
) -> String {
    let meta = policy.metadata();
    let get = |k: &str| meta.get(k).map(String::as_str).unwrap_or("?");
    let mut md = format!(
        "{trials} trials per condition and controller (trial k: the same start and noise draws for every controller). \
`ddpg`: the bundled landing policy (trained on `{}`, {} episodes, seed {}, action frame `{}`), averaged over the \
mirror images of the state as served; `ddpg-raw`: the same actor as trained; `pd`: the PD tracker \
with the platform's velocity fed forward (kp {}, kd {}). t_land and the offsets are mean ± standard deviation over \
the trials that touched down; success = touchdown within the 1.0 m x 1.0 m zone.\n\n",
        get("scenario"),
        get("episodes"),
        get("seed"),
        get("land.frame"),
        PdTracker::default().kp,
        PdTracker::default().kd,
    );
    md.push_str("| condition | controller | success | on platform | t_land (s) | x (m) | y (m) | timeouts |\n");
    md.push_str("|---|---|---:|---:|---:|---:|---:|---:|\n");
    for (s, _) in results {
        md.push_str(&format!(
            "| {} | {} | {:.1}% | {:.1}% | {:.2} ± {:.2} | {:.2} ± {:.2} | {:.2} ± {:.2} | {} |\n",
            s.condition,
            s.controller,
            100.0 * s.success_rate,
            100.0 * s.on_platform_rate,
            s.t_land.mean,
            s.t_land.std,
            s.x.mean,
            s.x.std,
            s.y.mean,
            s.y.std,
            s.timeouts
        ));
    }
    md
}

/// Paths of the first recorded trials of the noise-free conditions: the UAV relative to the
/// platform (x, y offsets) as it descends, per controller, with the platform and the success
/// zone drawn at the origin.
fn trajectories_svg(results: &[(ConditionStats, Vec<Trial>)], conds: &[Condition]) -> String {
    let picked: Vec<&(ConditionStats, Vec<Trial>)> = results
        .iter()
        .filter(|(s, _)| {
            conds
                .iter()
                .any(|c| c.label == s.condition && c.noise.is_none())
        })
        .collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 600)).into_drawing_area();
        let _ = root.fill(&WHITE);
        let panels = root.split_evenly((1, 2));
        for (panel, ctl) in panels.iter().zip(["ddpg", "pd"]) {
            let chart = ChartBuilder::on(panel)
                .caption(
                    format!("{ctl}: UAV relative to the platform (3 trials per condition)"),
                    ("sans-serif", 18),
                )
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-5f64..5f64, -9f64..9f64);
            let Ok(mut chart) = chart else { continue };
            let _ = chart
                .configure_mesh()
                .x_desc("x offset (m)")
                .y_desc("y offset (m)")
                .draw();
            let square = |h: f64| vec![(-h, -h), (h, -h), (h, h), (-h, h), (-h, -h)];
            let _ = chart.draw_series(std::iter::once(PathElement::new(square(0.6), BLACK)));
            let _ = chart.draw_series(std::iter::once(PathElement::new(
                square(0.5),
                RGBColor(44, 160, 44),
            )));
            for (i, (s, trials)) in picked
                .iter()
                .filter(|(s, _)| s.controller == ctl)
                .enumerate()
            {
                let c = PALETTE[i % PALETTE.len()];
                for (k, t) in trials.iter().filter(|t| !t.path.is_empty()).enumerate() {
                    let pts: Vec<(f64, f64)> =
                        t.path.iter().map(|p| (p[1] - p[3], p[2] - p[4])).collect();
                    let series = chart.draw_series(LineSeries::new(pts, c.stroke_width(2)));
                    if k == 0 {
                        if let Ok(l) = series {
                            l.label(s.condition.clone())
                                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
                        }
                    }
                    if let Some(p) = t.path.last() {
                        let _ = chart.draw_series(std::iter::once(Circle::new(
                            (p[1] - p[3], p[2] - p[4]),
                            4,
                            c.filled(),
                        )));
                    }
                }
            }
            let _ = chart
                .configure_series_labels()
                .border_style(BLACK)
                .background_style(WHITE)
                .draw();
        }
        let _ = root.present();
    }
    svg
}
