//! Random scenarios in the style of docs/model.md's paper scenarios: a seeded generator writes the
//! field's basis functions (and optional no-fly zones) into a scenario file, which then holds the
//! resulting list.

use crate::model::field::Rbf;
use crate::model::reward::{RewardMode, RewardWeights};
use crate::model::scenario::{
    Area, MetricsFile, NoFlyZone, Point, RewardFile, ScenarioFile, StartFile,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What to generate.
#[derive(Debug, Clone)]
pub struct GenerateOptions {
    /// Scenario name.
    pub name: String,
    /// Number of UAVs including the sink.
    pub uavs: usize,
    /// Area width and height (m). Default 1000 x 1000.
    pub width: f64,
    /// See `width`.
    pub height: f64,
    /// Number of Gaussians. Default 10.
    pub bases: usize,
    /// Range of sigma (m). Default [50, 150].
    pub sigma: (f64, f64),
    /// Range of beta. Default [0.5, 1.0].
    pub beta: (f64, f64),
    /// Number of circular no-fly zones. Default 0.
    pub no_fly_zones: usize,
    /// Range of their radii (m). Default [30, 80].
    pub zone_radius: (f64, f64),
    /// How the swarm starts. Default: docs/model.md's ring of 10 m.
    pub start: StartFile,
    /// Seed of the generator, also written as the scenario's seed.
    pub seed: u64,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        GenerateOptions {
            name: "generated".into(),
            uavs: 20,
            width: 1000.0,
            height: 1000.0,
            bases: 10,
            sigma: (50.0, 150.0),
            beta: (0.5, 1.0),
            no_fly_zones: 0,
            zone_radius: (30.0, 80.0),
            start: StartFile::Ring { radius: 10.0 },
            seed: 0,
        }
    }
}

impl GenerateOptions {
    /// The paper's density for `uavs` UAVs: the paper scenarios' 1000 m square and 10 Gaussians
    /// for N = 20, scaled so that area per UAV and Gaussians per UAV stay the same (a square of
    /// side 1000 sqrt(N / 20) m, 10 N / 20 Gaussians rounded, at least 3). The general policy is
    /// trained and judged on such scenarios.
    pub fn at_paper_density(uavs: usize, seed: u64) -> Self {
        let side = (1000.0 * (uavs as f64 / 20.0).sqrt()).round();
        GenerateOptions {
            uavs,
            width: side,
            height: side,
            bases: ((uavs as f64 / 2.0).round() as usize).max(3),
            seed,
            ..GenerateOptions::default()
        }
    }
}

/// A scenario file: centres uniform in the area, sigma and beta uniform in their ranges; no-fly
/// zones uniform too but kept clear of the hub (centre of the area) by the start cluster's size
/// plus 2 r_c, so the swarm starts outside them and can leave the hub.
pub fn generate(opts: &GenerateOptions) -> ScenarioFile {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let mut uniform = |lo: f64, hi: f64| {
        if hi > lo {
            rng.random_range(lo..hi)
        } else {
            lo
        }
    };
    let field: Vec<Rbf> = (0..opts.bases)
        .map(|_| Rbf {
            x: round2(uniform(0.0, opts.width)),
            y: round2(uniform(0.0, opts.height)),
            sigma: round2(uniform(opts.sigma.0, opts.sigma.1)),
            beta: round3(uniform(opts.beta.0, opts.beta.1)),
        })
        .collect();
    let hub = Point {
        x: opts.width / 2.0,
        y: opts.height / 2.0,
    };
    let cluster = match &opts.start {
        StartFile::Ring { radius } => *radius,
        StartFile::Grid { spacing } => spacing * ((opts.uavs as f64).sqrt() / 2.0 + 1.0) * 1.5,
        StartFile::Positions(p) => p
            .iter()
            .map(|q| ((q.x - hub.x).powi(2) + (q.y - hub.y).powi(2)).sqrt())
            .fold(0.0, f64::max),
    };
    let mut zones = Vec::new();
    let mut tries = 0;
    while zones.len() < opts.no_fly_zones && tries < 100_000 {
        tries += 1;
        let z = NoFlyZone {
            x: round2(uniform(0.0, opts.width)),
            y: round2(uniform(0.0, opts.height)),
            radius: round2(uniform(opts.zone_radius.0, opts.zone_radius.1)),
        };
        let d = ((z.x - hub.x).powi(2) + (z.y - hub.y).powi(2)).sqrt();
        if d > z.radius + cluster + 320.0 {
            zones.push(z);
        }
    }
    let w = RewardWeights::default();
    ScenarioFile {
        name: Some(opts.name.clone()),
        area: Some(Area {
            width: opts.width,
            height: opts.height,
        }),
        uav_count: Some(opts.uavs),
        start: Some(opts.start.clone()),
        sink: Some(0),
        sink_moves: Some(false),
        hub: Some(hub),
        // docs/model.md's defaults, written out so the file documents itself.
        r_s: Some(80.0),
        r_c: Some(160.0),
        e0: Some(8.0),
        tau: Some(1.0),
        v_max: Some(20.0),
        f: Some(4.0),
        episode_length: Some(200),
        field: Some(field),
        no_fly_zones: Some(zones),
        no_fly_clearance: None,
        reward: Some(RewardFile {
            mode: Some(RewardMode::Paper),
            w_interest: Some(w.interest),
            w_spread: Some(w.spread),
            w_connect: Some(w.connect),
            w_energy: Some(w.energy),
            w_collision: Some(w.collision),
        }),
        metrics: Some(MetricsFile { cell: Some(10.0) }),
        seed: Some(opts.seed),
        ..ScenarioFile::default()
    }
}

fn round2(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
