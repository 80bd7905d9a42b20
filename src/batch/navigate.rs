//! `skycover nav-eval`: navigators flown through held-out random cities, side by side.
//!
//! Episode k draws its city, start, heading and goal from ChaCha8 seeded with `seed + k`
//! ([`CityConfig::generate`]); training draws its cities from one stream of the training seed
//! (stream 1, [`crate::learn::ddpg`]'s environment RNG), so with the default
//! `--seed 1000000` no evaluated city is a training city. Every navigator flies the same
//! episodes. Reported per navigator: success, collision and time-out rates, the mean steps to the
//! goal over its successes, and its mean path length over A*'s on the episodes both finished
//! (A* flies the same city with full map knowledge), plus the A* plan's own length; the share
//! of flights that came within the UAV's radius (1 m) of a building and the closest approach;
//! the share of steps the ray shield changed.
//!
//! `--obstacles 20,40,60` flies the same seeds through cities of each obstacle count (one table
//! each); `--turn-rate-deg 30` flies every navigator (A* included) with arcs at that turn rate;
//! `--no-shield` flies the navigators' own commands.
//!
//! Outputs (in `--out`): `summary.md` (the table), `episodes.csv` (one row per navigator and
//! episode) and `plots/episode-K.svg` (the city and every navigator's trajectory for the first
//! few episodes).

use crate::io::files::write_atomic;
use crate::model::city::{City, CityConfig, Obstacle, Transit};
use crate::model::navigation::{NavConfig, Outcome, ShieldConfig};
use crate::planner::navigate::astar::{grid_distances, Astar};
use crate::planner::navigate::learned::Learned;
use crate::planner::navigate::potential::Potential;
use crate::planner::navigate::{fly, Flight, FlyOptions, Navigator};
use anyhow::{bail, Context, Result};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::PathBuf;

/// The command line of `skycover nav-eval`.
#[derive(Debug, Clone, clap::Args)]
pub struct NavEvalArgs {
    /// Episodes (cities) per navigator.
    #[arg(long, default_value_t = 500)]
    pub episodes: u64,
    /// Seed of the first city (episode k uses seed + k).
    #[arg(long, default_value_t = 1_000_000)]
    pub seed: u64,
    /// Navigators: astar, potential, potential-short (12 m rays), the bundled names, or paths of
    /// navigator files; comma-separated. Default: every bundled navigator and both baselines.
    #[arg(long, value_delimiter = ',')]
    pub navigators: Vec<String>,
    /// Output directory.
    #[arg(long, default_value = "runs/nav-eval")]
    pub out: PathBuf,
    /// Episodes plotted (the first ones, of the first density).
    #[arg(long, default_value_t = 3)]
    pub plots: u64,
    /// Obstacle counts of the cities, comma-separated, `default` for the default cities (36
    /// buildings drawn, about 22 obstacles): one table per entry. Default: `default`.
    #[arg(long, value_delimiter = ',')]
    pub obstacles: Vec<String>,
    /// Fly arcs at this turn rate (degrees/s) instead of turn-then-fly.
    #[arg(long)]
    pub turn_rate_deg: Option<f64>,
    /// Fly the navigators' own commands, without the ray shield.
    #[arg(long)]
    pub no_shield: bool,
    /// Clearance the ray shield keeps beyond the UAV's radius (m).
    #[arg(long, default_value_t = 0.5)]
    pub shield_margin: f64,
    /// Start heading: `random` (drawn with the city) or `goal` (pointing at the goal).
    #[arg(long, default_value = "random", value_parser = ["random", "goal"])]
    pub start_heading: String,
}

/// Results of one navigator.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct NavSummary {
    /// Navigator name.
    pub name: String,
    /// Ray reach (m).
    pub ray_range: f64,
    /// Episodes flown.
    pub episodes: u64,
    /// Share that reached the goal.
    pub success: f64,
    /// Share that collided.
    pub collision: f64,
    /// Share that timed out.
    pub timeout: f64,
    /// Mean steps to the goal over the successes.
    pub steps_to_goal: f64,
    /// Mean of (path length / A*'s flown length) over the episodes both reached the goal.
    pub path_vs_astar: f64,
    /// Episodes in that mean.
    pub compared: u64,
    /// The cities: `default` or the obstacle count.
    pub cities: String,
    /// Share of flights whose path came within the UAV's radius of a building.
    pub within_radius: f64,
    /// Median over flights of the closest approach to a building (m).
    pub closest_median: f64,
    /// The least closest approach of any flight (m).
    pub closest_min: f64,
    /// Share of steps whose command the ray shield changed.
    pub shielded_steps: f64,
}

/// A navigator by name: the baselines, a bundled navigator, or a file.
pub fn navigator(spec: &str) -> Result<Box<dyn Navigator>> {
    match spec {
        "astar" => return Ok(Box::new(Astar::new(NavConfig::default()))),
        "potential" => return Ok(Box::new(Potential::new(NavConfig::default()))),
        "potential-short" => {
            let p = Potential::new(NavConfig {
                ray_range: 12.0,
                ..NavConfig::default()
            });
            return Ok(Box::new(NamedPotential(p, "potential-short".into())));
        }
        _ => {}
    }
    if let Some(n) = Learned::bundled().into_iter().find(|n| n.name == spec) {
        return Ok(Box::new(n));
    }
    let path = PathBuf::from(spec);
    if path.is_file() {
        let bytes = std::fs::read(&path).with_context(|| format!("cannot read {spec}"))?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| spec.to_string());
        return Ok(Box::new(
            Learned::from_bytes(&name, &bytes).map_err(|e| anyhow::anyhow!("{spec}: {e}"))?,
        ));
    }
    let names: Vec<String> = Learned::bundled().into_iter().map(|n| n.name).collect();
    bail!(
        "unknown navigator {spec:?}: expected astar, potential, potential-short, a bundled name ({}) or a navigator file",
        names.join(", ")
    )
}

/// A potential field under another name (the short-ray variant).
struct NamedPotential(Potential, String);

impl Navigator for NamedPotential {
    fn name(&self) -> &str {
        &self.1
    }
    fn description(&self) -> String {
        self.0.description()
    }
    fn config(&self) -> &NavConfig {
        self.0.config()
    }
    fn yaw(
        &self,
        input: &crate::planner::navigate::NavInput,
        memory: &mut crate::planner::navigate::NavMemory,
    ) -> Result<f64, crate::planner::navigate::NavError> {
        self.0.yaw(input, memory)
    }
}

/// The transit of held-out episode `k`.
pub fn held_out(city: &CityConfig, fixed: &[Obstacle], seed: u64, k: u64) -> Transit {
    city.generate(fixed, &mut ChaCha8Rng::seed_from_u64(seed + k))
        .expect("the default city settings leave room for a start and a goal")
}

/// Summaries of flights: `flights[n][k]` is navigator n on episode k, `astar[k]` A*'s flight.
pub fn summarise(
    names: &[(String, f64)],
    flights: &[Vec<Flight>],
    astar: &[Flight],
    cities: &str,
    uav_radius: f64,
) -> Vec<NavSummary> {
    names
        .iter()
        .zip(flights)
        .map(|((name, range), fl)| {
            let n = fl.len().max(1) as f64;
            let share = |o: Outcome| fl.iter().filter(|f| f.outcome == o).count() as f64 / n;
            let ok: Vec<&Flight> = fl
                .iter()
                .filter(|f| f.outcome == Outcome::Reached)
                .collect();
            let ratios: Vec<f64> = fl
                .iter()
                .zip(astar)
                .filter(|(f, a)| f.outcome == Outcome::Reached && a.outcome == Outcome::Reached)
                .map(|(f, a)| f.path_length / a.path_length)
                .collect();
            let mut closest: Vec<f64> = fl.iter().map(|f| f.closest_approach).collect();
            closest.sort_by(f64::total_cmp);
            let steps: usize = fl.iter().map(|f| f.steps).sum();
            NavSummary {
                name: name.clone(),
                ray_range: *range,
                episodes: fl.len() as u64,
                success: share(Outcome::Reached),
                collision: share(Outcome::Collided),
                timeout: share(Outcome::TimedOut),
                steps_to_goal: ok.iter().map(|f| f.steps as f64).sum::<f64>()
                    / ok.len().max(1) as f64,
                path_vs_astar: ratios.iter().sum::<f64>() / ratios.len().max(1) as f64,
                compared: ratios.len() as u64,
                cities: cities.to_string(),
                within_radius: closest.iter().filter(|&&c| c < uav_radius).count() as f64 / n,
                closest_median: closest.get(closest.len() / 2).copied().unwrap_or(f64::NAN),
                closest_min: closest.first().copied().unwrap_or(f64::NAN),
                shielded_steps: fl.iter().map(|f| f.shielded_steps).sum::<usize>() as f64
                    / steps.max(1) as f64,
            }
        })
        .collect()
}

/// One density's results: its rows and the mean of A*'s flown path over the shortest grid
/// path.
#[derive(Debug, Clone, serde::Serialize)]
pub struct DensitySummary {
    /// `default` or the obstacle count.
    pub cities: String,
    /// One row per navigator.
    pub rows: Vec<NavSummary>,
    /// A*'s flown path over the shortest grid path, mean.
    pub plan_ratio: f64,
}

/// The summary tables as markdown, one per density; `flight` says how the UAVs flew.
pub fn summary_markdown(
    tables: &[DensitySummary],
    episodes: u64,
    seed: u64,
    flight: &str,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{episodes} held-out cities per navigator and density (seeds {seed}..{}); {flight}.",
        seed + episodes - 1
    );
    for t in tables {
        let what = if t.cities == "default" {
            "Default cities (36 buildings drawn, about 22 obstacles at the flight level)"
                .to_string()
        } else {
            format!("Cities of {} obstacles", t.cities)
        };
        let _ = writeln!(s, "\n{what}:\n");
        let _ = writeln!(
            s,
            "| navigator | ray reach (m) | success | collision | time-out | steps to goal | path / A*'s | within 1 m | closest approach, median / least (m) | shielded steps |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for r in &t.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {:.1}% | {:.1}% | {:.1}% | {:.1} | {:.3} (n = {}) | {:.1}% | {:.2} / {:.2} | {:.1}% |",
                r.name,
                r.ray_range,
                100.0 * r.success,
                100.0 * r.collision,
                100.0 * r.timeout,
                r.steps_to_goal,
                r.path_vs_astar,
                r.compared,
                100.0 * r.within_radius,
                r.closest_median,
                r.closest_min,
                100.0 * r.shielded_steps
            );
        }
        let _ = writeln!(
            s,
            "\nA*'s flown path is {:.3} times the shortest 8-connected grid path (2 m cells, 1.5 m clearance) on average.",
            t.plan_ratio
        );
    }
    let _ = writeln!(
        s,
        "\nPath / A*'s: mean over the episodes both reached the goal of the flown length over A*'s flown length. Within 1 m: share of flights whose path came closer than the UAV's radius (1 m) to a building (collisions with a building included). Closest approach: the least distance from a flight's path to a building, median over the flights and least of all. Shielded steps: share of steps whose command the ray shield changed."
    );
    s
}

/// One episode's city and trajectories as SVG (north up, 1 px per 0.4 m at the default size).
pub fn episode_svg(t: &Transit, tracks: &[(String, &Flight)]) -> String {
    let City {
        width,
        height,
        obstacles,
    } = &t.city;
    let scale = 500.0 / width.max(*height);
    let (w, h) = (width * scale, height * scale);
    let y = |v: f64| h - v * scale;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {:.1} {h:.1}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"{w:.1}\" height=\"{h:.1}\" fill=\"#fafafa\" stroke=\"#333\"/>\n",
        w + 150.0,
        w + 150.0
    );
    for o in obstacles {
        match *o {
            Obstacle::Circle { x, y: cy, radius } => {
                let _ = writeln!(
                    s,
                    "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"{:.1}\" fill=\"#9e9e9e\"/>",
                    x * scale,
                    y(cy),
                    radius * scale
                );
            }
            Obstacle::Rect {
                x,
                y: cy,
                half_width,
                half_height,
            } => {
                let _ = writeln!(
                    s,
                    "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#9e9e9e\"/>",
                    (x - half_width) * scale,
                    y(cy + half_height),
                    2.0 * half_width * scale,
                    2.0 * half_height * scale
                );
            }
        }
    }
    let colours = [
        "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2",
    ];
    for (i, (name, f)) in tracks.iter().enumerate() {
        let c = colours[i % colours.len()];
        let pts: Vec<String> = f
            .trajectory
            .iter()
            .map(|p| format!("{:.1},{:.1}", p.x * scale, y(p.y)))
            .collect();
        let _ = writeln!(
            s,
            "<polyline points=\"{}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.6\"/>",
            pts.join(" ")
        );
        let end = match f.outcome {
            Outcome::Reached => "reached",
            Outcome::Collided => "collided",
            Outcome::TimedOut => "timed out",
            Outcome::Flying => "flying",
        };
        let _ = writeln!(
            s,
            "<line x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\" stroke=\"{c}\" stroke-width=\"3\"/><text x=\"{:.1}\" y=\"{:.1}\">{name}: {end}</text>",
            w + 8.0,
            18.0 + 16.0 * i as f64,
            w + 24.0,
            18.0 + 16.0 * i as f64,
            w + 28.0,
            22.0 + 16.0 * i as f64
        );
    }
    let _ = writeln!(
        s,
        "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"#000\"/><circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"6\" fill=\"none\" stroke=\"#000\" stroke-width=\"2\"/>",
        t.start.x * scale,
        y(t.start.y),
        t.goal.x * scale,
        y(t.goal.y)
    );
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\">dot: start, ring: goal</text>",
        w + 8.0,
        30.0 + 16.0 * tracks.len() as f64
    );
    s.push_str("</svg>\n");
    s
}

/// Run the evaluation and write its outputs; returns the summaries, one per density.
pub fn run(a: &NavEvalArgs) -> Result<Vec<DensitySummary>> {
    if a.episodes == 0 {
        bail!("--episodes must be > 0");
    }
    if !(a.shield_margin.is_finite() && a.shield_margin >= 0.0) {
        bail!("--shield-margin must be a finite number of metres >= 0");
    }
    let turn_rate = match a.turn_rate_deg {
        Some(d) if !(d.is_finite() && d > 0.0) => bail!("--turn-rate-deg must be a number > 0"),
        d => d.map(f64::to_radians),
    };
    let specs: Vec<String> = if a.navigators.is_empty() {
        let mut v: Vec<String> = Learned::bundled().into_iter().map(|n| n.name).collect();
        v.extend(["astar".into(), "potential".into(), "potential-short".into()]);
        v
    } else {
        a.navigators.clone()
    };
    let mut navs: Vec<Box<dyn Navigator>> =
        specs.iter().map(|s| navigator(s)).collect::<Result<_>>()?;
    // A* plans with the dynamics it flies.
    let astar_nav = NavConfig {
        turn_rate,
        ..NavConfig::default()
    };
    for n in navs.iter_mut() {
        if n.name() == "astar" {
            *n = Box::new(Astar::new(astar_nav.clone()));
        }
    }
    let astar = Astar::new(astar_nav);
    let opts = FlyOptions {
        shield: ShieldConfig {
            enabled: !a.no_shield,
            margin: a.shield_margin,
        },
        turn_rate: Some(turn_rate),
    };
    let densities: Vec<Option<usize>> = if a.obstacles.is_empty() {
        vec![None]
    } else {
        a.obstacles
            .iter()
            .map(|d| match d.trim() {
                "default" => Ok(None),
                n => n.parse().map(Some).map_err(|_| {
                    anyhow::anyhow!("--obstacles: {d:?} is neither a count nor `default`")
                }),
            })
            .collect::<Result<_>>()?
    };
    let bar = crate::io::progress::progress_bar(
        std::io::IsTerminal::is_terminal(&std::io::stderr()),
        a.episodes * densities.len() as u64,
        0,
        "nav-eval",
    );
    let mut csv = String::from(
        "cities,episode,navigator,outcome,steps,path_length_m,astar_path_length_m,closest_approach_m,shielded_steps\n",
    );
    std::fs::create_dir_all(a.out.join("plots"))
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let mut tables = Vec::new();
    for (d, density) in densities.iter().enumerate() {
        let city = CityConfig {
            obstacles: density.map(|n| [n, n]),
            ..CityConfig::default()
        };
        city.validate()
            .map_err(|e| anyhow::anyhow!("--obstacles: {e}"))?;
        let label = density.map_or("default".to_string(), |n| n.to_string());
        let mut flights: Vec<Vec<Flight>> = vec![Vec::new(); navs.len()];
        let mut astar_flights = Vec::new();
        let mut plan_ratio = Vec::new();
        for k in 0..a.episodes {
            let mut t = city
                .generate(&[], &mut ChaCha8Rng::seed_from_u64(a.seed + k))
                .with_context(|| {
                    format!("cities of {label} obstacles leave no room for a start and a goal")
                })?;
            if a.start_heading == "goal" {
                let d = t.goal - t.start;
                t.heading = d.y.atan2(d.x);
            }
            let af = fly(&astar, &t, &opts);
            // The shortest grid path (1.5 m clearance, A*'s own) against what A* flew.
            let (nx, grid) = grid_distances(&t.city, t.goal, astar.cfg.cell, 1.5);
            let cell = |p: crate::model::field::Vec2| {
                ((p.y / astar.cfg.cell) as usize).min(grid.len() / nx - 1) * nx
                    + ((p.x / astar.cfg.cell) as usize).min(nx - 1)
            };
            let g = grid[cell(t.start)];
            if af.outcome == Outcome::Reached && g.is_finite() && g > 0.0 {
                plan_ratio.push(af.path_length / g);
            }
            for (n, nav) in navs.iter().enumerate() {
                // A* as a navigator is the reference flight itself.
                let f = if nav.name() == "astar" {
                    af.clone()
                } else {
                    fly(nav.as_ref(), &t, &opts)
                };
                let _ = writeln!(
                    csv,
                    "{label},{k},{},{:?},{},{:.2},{:.2},{:.3},{}",
                    nav.name(),
                    f.outcome,
                    f.steps,
                    f.path_length,
                    af.path_length,
                    f.closest_approach,
                    f.shielded_steps
                );
                flights[n].push(f);
            }
            if d == 0 && k < a.plots {
                let mut tracks: Vec<(String, &Flight)> = navs
                    .iter()
                    .zip(&flights)
                    .map(|(n, f)| (n.name().to_string(), f.last().unwrap()))
                    .collect();
                if !specs.iter().any(|s| s == "astar") {
                    tracks.push(("astar".into(), &af));
                }
                write_atomic(
                    &a.out.join(format!("plots/episode-{k}.svg")),
                    episode_svg(&t, &tracks).as_bytes(),
                )?;
            }
            astar_flights.push(af);
            bar.set_position(d as u64 * a.episodes + k + 1);
        }
        let names: Vec<(String, f64)> = navs
            .iter()
            .map(|n| (n.name().to_string(), n.config().ray_range))
            .collect();
        let radius = NavConfig::default().uav_radius;
        tables.push(DensitySummary {
            rows: summarise(&names, &flights, &astar_flights, &label, radius),
            cities: label,
            plan_ratio: plan_ratio.iter().sum::<f64>() / plan_ratio.len().max(1) as f64,
        });
    }
    bar.finish();
    let flight = format!(
        "start heading {}, {}, {}",
        if a.start_heading == "goal" {
            "pointing at the goal"
        } else {
            "random"
        },
        match turn_rate {
            Some(_) => format!(
                "flown as arcs at {:.0} degrees/s",
                a.turn_rate_deg.unwrap_or_default()
            ),
            None => "flown turn-then-fly".to_string(),
        },
        if a.no_shield {
            "the navigators' own commands (no ray shield)".to_string()
        } else {
            format!("through the ray shield ({} m margin)", a.shield_margin)
        }
    );
    write_atomic(
        &a.out.join("summary.md"),
        summary_markdown(&tables, a.episodes, a.seed, &flight).as_bytes(),
    )?;
    write_atomic(&a.out.join("episodes.csv"), csv.as_bytes())?;
    write_atomic(
        &a.out.join("summary.json"),
        serde_json::to_string_pretty(&tables)?.as_bytes(),
    )?;
    Ok(tables)
}
