//! Landing controllers (what flies the UAV down onto its moving platform) and the paper-style
//! evaluation that compares them over many trials.
//!
//! - [`PdTracker`]: the classical baseline, a proportional-derivative tracker on the relative
//!   position with the platform's velocity fed forward.
//! - [`LandingPolicy`]: a trained DDPG actor (landing policy file; the bundled one is compiled
//!   in as [`BUNDLED_LANDING_POLICY`]).
//! - [`evaluate`]: trials of a set of conditions (scenario and measurement noise) for each
//!   controller, every controller flying the same starts and the same noise draws.

use crate::learn::checkpoint::decode_policy;
use crate::learn::env::landing::{ActionFrame, LandingEncoding};
use crate::learn::nn::{Mlp, Workspace};
use crate::model::field::Vec2;
use crate::model::landing::{
    add_noise, LandingScenario, LandingSim, Measurement, MeasurementNoise, Touchdown,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// The trained landing controller compiled into the binary, reproduced by
/// `scripts/train-landing-policy.sh`.
pub const BUNDLED_LANDING_POLICY: &[u8] = include_bytes!("../../policies/landing/land.safetensors");

/// Something that turns a measurement into a horizontal velocity reference.
pub trait LandingController: Send + Sync {
    /// The controller's name (`ddpg`, `pd`).
    fn name(&self) -> &str;
    /// The horizontal velocity reference (m/s) for measurement `m`.
    fn velocity_reference(&self, m: &Measurement) -> Vec2;
}

/// Proportional-derivative tracker with the platform's velocity fed forward:
/// `v_ref = v_platform - kp p - kd v`, with `p` and `v` the UAV's position and velocity relative
/// to the platform.
///
/// Gains by pole placement on the model: with the feed-forward the relative motion is the
/// velocity loop alone, `T p'' + p' = -kp p - kd p'`, i.e. `p'' + (1 + kd)/T p' + kp/T p = 0`.
/// A critically damped pair at `w_n = 2 rad/s` (settling in about 2.5 s, well inside the 12 s
/// descent) for `T = 0.3 s` gives `kp = w_n^2 T = 1.2 1/s` and `kd = 2 w_n T - 1 = 0.2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdTracker {
    /// Proportional gain (1/s). Default 1.2.
    pub kp: f64,
    /// Derivative gain (dimensionless: m/s of reference per m/s of relative velocity). Default
    /// 0.2.
    pub kd: f64,
}

impl Default for PdTracker {
    fn default() -> Self {
        PdTracker { kp: 1.2, kd: 0.2 }
    }
}

impl PdTracker {
    /// Gains by pole placement for velocity-loop time constant `t` (s): critically damped at
    /// natural frequency `w_n` (rad/s). Needs `2 w_n t >= 1` for a non-negative `kd`.
    pub fn critically_damped(t: f64, w_n: f64) -> Self {
        PdTracker {
            kp: w_n * w_n * t,
            kd: (2.0 * w_n * t - 1.0).max(0.0),
        }
    }
}

impl LandingController for PdTracker {
    fn name(&self) -> &str {
        "pd"
    }

    fn velocity_reference(&self, m: &Measurement) -> Vec2 {
        m.platform_velocity - m.position * self.kp - m.velocity * self.kd
    }
}

/// A trained landing actor with the encoding it was trained with.
#[derive(Debug, Clone)]
pub struct LandingPolicy {
    name: String,
    actor: Mlp,
    encoding: LandingEncoding,
    descent_speed: f64,
    v_max: f64,
    symmetrised: bool,
    metadata: BTreeMap<String, String>,
}

impl LandingPolicy {
    /// Load a landing policy from the bytes of its file; `name` is how it is selected.
    pub fn from_bytes(name: &str, bytes: &[u8]) -> Result<Self, String> {
        let (actor, metadata) =
            decode_policy(bytes).map_err(|e| format!("not a skycover policy file: {e}"))?;
        let encoding = LandingEncoding::from_metadata(&metadata)?;
        if actor.in_dim() != 6 || actor.out_dim() != 2 {
            return Err(format!(
                "a landing policy maps 6 state variables to 2 actions; this actor has {} inputs and {} outputs",
                actor.in_dim(),
                actor.out_dim()
            ));
        }
        let num = |k: &str| -> Result<f64, String> {
            match metadata.get(k).map(|v| v.parse::<f64>()) {
                Some(Ok(v)) if v.is_finite() && v > 0.0 => Ok(v),
                Some(_) => Err(format!("policy metadata {k} must be a number > 0")),
                None => Err(format!("policy metadata lacks {k}")),
            }
        };
        Ok(LandingPolicy {
            name: name.to_string(),
            actor,
            encoding,
            descent_speed: num("land.descent_speed")?,
            v_max: num("land.v_max")?,
            symmetrised: true,
            metadata,
        })
    }

    /// The bundled landing policy.
    pub fn bundled() -> Self {
        Self::from_bytes("ddpg", BUNDLED_LANDING_POLICY)
            .expect("the bundled landing policy is checked by the tests")
    }

    /// The encoding of states and actions.
    pub fn encoding(&self) -> LandingEncoding {
        self.encoding
    }

    /// The policy file's metadata (scenario, episodes, seed, ...).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }

    /// The same policy, named `name`, flying the actor as trained (`false`) or averaged over the
    /// mirror images of the state (`true`, the default; see [`LandingPolicy::action`]).
    pub fn with_symmetrisation(mut self, name: &str, on: bool) -> Self {
        self.name = name.to_string();
        self.symmetrised = on;
        self
    }

    /// The action in [-1, 1]^2 for measurement `m`.
    ///
    /// Landing is symmetric under mirroring either horizontal axis (negate `px, vx` and the
    /// action's x; likewise y), so the ideal policy is odd in each axis. A trained actor is only
    /// nearly so, and under measurement noise its small asymmetry averages into a steady offset
    /// at touchdown. Symmetrised, the action is the mean over the four mirror images,
    /// `1/4 sum_{sx, sy = +-1} S mu(S s)` with `S = diag(sx, sy)` on the horizontal components:
    /// odd in each axis by construction (one batch-4 forward pass).
    pub fn action(&self, m: &Measurement) -> [f32; 2] {
        let mut ws = Workspace::new();
        let s = self.encoding.encode(m);
        if !self.symmetrised {
            let a = self.actor.forward(&s, 1, &mut ws);
            return [a[0], a[1]];
        }
        const SIGNS: [(f32, f32); 4] = [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)];
        let mut batch = [0.0f32; 24];
        for (k, (sx, sy)) in SIGNS.iter().enumerate() {
            let row = &mut batch[6 * k..6 * k + 6];
            row.copy_from_slice(&s);
            row[0] *= sx;
            row[3] *= sx;
            row[1] *= sy;
            row[4] *= sy;
        }
        let a = self.actor.forward(&batch, 4, &mut ws);
        let mut out = [0.0f32; 2];
        for (k, (sx, sy)) in SIGNS.iter().enumerate() {
            out[0] += sx * a[2 * k] / 4.0;
            out[1] += sy * a[2 * k + 1] / 4.0;
        }
        out
    }

    /// The constant descent speed the policy was trained with (m/s).
    pub fn descent_speed(&self) -> f64 {
        self.descent_speed
    }

    /// The largest horizontal velocity reference of the UAV it was trained for (m/s).
    pub fn v_max(&self) -> f64 {
        self.v_max
    }

    /// Whether the action is added to the platform's velocity.
    pub fn needs_platform_velocity(&self) -> bool {
        self.encoding.frame == ActionFrame::Platform
    }
}

impl LandingController for LandingPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn velocity_reference(&self, m: &Measurement) -> Vec2 {
        self.encoding.decode(&self.action(m), m)
    }
}

/// One flown trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Trial index within its condition.
    pub index: usize,
    /// Steps flown.
    pub steps: u32,
    /// The touchdown, or `None` when the step limit came first.
    pub touchdown: Option<Touchdown>,
    /// Per step when recorded: (t s, UAV x, UAV y, platform x, platform y, altitude).
    pub path: Vec<[f64; 6]>,
}

/// The start and noise stream of trial `index` of a condition with seed `seed`: a fresh
/// ChaCha8 stream per trial, the same for every controller.
pub fn trial_rng(seed: u64, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64 + 1);
    rng
}

/// Fly one trial of `sc` with `controller` reading measurements with `noise`; record the path
/// when `record`.
pub fn fly(
    sc: &LandingScenario,
    noise: &MeasurementNoise,
    controller: &dyn LandingController,
    seed: u64,
    index: usize,
    record: bool,
) -> Trial {
    let mut rng = trial_rng(seed, index);
    let mut sim = LandingSim::new(sc, &mut rng);
    let mut path = Vec::new();
    let push = |sim: &LandingSim, path: &mut Vec<[f64; 6]>| {
        if record {
            let pp = sim.platform_position();
            path.push([
                sim.t,
                sim.uav_position.x,
                sim.uav_position.y,
                pp.x,
                pp.y,
                sim.uav_height,
            ]);
        }
    };
    push(&sim, &mut path);
    while !sim.done() {
        let m = add_noise(&sim.measure(), noise, &mut rng);
        sim.step(controller.velocity_reference(&m));
        push(&sim, &mut path);
    }
    Trial {
        index,
        steps: sim.steps,
        touchdown: sim.touchdown,
        path,
    }
}

/// One evaluation condition: a scenario and the measurement noise.
#[derive(Debug, Clone)]
pub struct Condition {
    /// Label for reports (`slow`, `fast, sigma 1 (m, m/s)`, ...).
    pub label: String,
    /// The scenario (area, platform trajectory and speed, UAV).
    pub scenario: LandingScenario,
    /// Noise on every measured variable.
    pub noise: MeasurementNoise,
    /// The noise's standard deviation as stated (1 for "sigma = 1"), for reports.
    pub sigma: f64,
    /// Units of `sigma`: `physical` (m, m/s) or `normalised` (state units).
    pub units: String,
}

/// Mean and sample standard deviation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MeanStd {
    /// Mean (0 for no samples).
    pub mean: f64,
    /// Sample standard deviation, n - 1 (0 for fewer than two samples).
    pub std: f64,
}

impl MeanStd {
    /// Of `v`.
    pub fn of(v: &[f64]) -> Self {
        let n = v.len() as f64;
        if v.is_empty() {
            return MeanStd {
                mean: 0.0,
                std: 0.0,
            };
        }
        let mean = v.iter().sum::<f64>() / n;
        let std = if v.len() > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        MeanStd { mean, std }
    }
}

/// The paper's figures for one controller under one condition.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ConditionStats {
    /// Condition label.
    pub condition: String,
    /// Controller name.
    pub controller: String,
    /// Trials flown.
    pub trials: usize,
    /// Share of trials that touched down inside the success zone.
    pub success_rate: f64,
    /// Share that touched down on the platform at all.
    pub on_platform_rate: f64,
    /// Trials that ran out of steps before touching down.
    pub timeouts: usize,
    /// Time to touchdown (s), over the trials that touched down.
    pub t_land: MeanStd,
    /// Final x offset from the platform's centre (m), over the trials that touched down.
    pub x: MeanStd,
    /// Final y offset (m), likewise.
    pub y: MeanStd,
}

/// Summarise the trials of one controller under one condition.
pub fn stats(condition: &str, controller: &str, trials: &[Trial]) -> ConditionStats {
    let downs: Vec<Touchdown> = trials.iter().filter_map(|t| t.touchdown).collect();
    let n = trials.len().max(1) as f64;
    ConditionStats {
        condition: condition.to_string(),
        controller: controller.to_string(),
        trials: trials.len(),
        success_rate: downs.iter().filter(|d| d.success).count() as f64 / n,
        on_platform_rate: downs.iter().filter(|d| d.on_platform).count() as f64 / n,
        timeouts: trials.len() - downs.len(),
        t_land: MeanStd::of(&downs.iter().map(|d| d.t).collect::<Vec<_>>()),
        x: MeanStd::of(&downs.iter().map(|d| d.offset.x).collect::<Vec<_>>()),
        y: MeanStd::of(&downs.iter().map(|d| d.offset.y).collect::<Vec<_>>()),
    }
}

/// Every controller flies `trials` trials of every condition (trial k of a condition has the
/// same start and noise draws for each controller); the first `record` trials keep their paths.
pub fn evaluate(
    conditions: &[Condition],
    controllers: &[&dyn LandingController],
    trials: usize,
    record: usize,
) -> Vec<(ConditionStats, Vec<Trial>)> {
    let mut out = Vec::new();
    for c in conditions {
        for ctl in controllers {
            let ts: Vec<Trial> = (0..trials)
                .map(|k| fly(&c.scenario, &c.noise, *ctl, c.scenario.seed, k, k < record))
                .collect();
            out.push((stats(&c.label, ctl.name(), &ts), ts));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_gains_place_the_poles() {
        // s^2 + (1 + kd)/T s + kp/T = (s + 2)^2 for T = 0.3: kp = 1.2, kd = 0.2.
        let pd = PdTracker::critically_damped(0.3, 2.0);
        assert!((pd.kp - 1.2).abs() < 1e-12 && (pd.kd - 0.2).abs() < 1e-12);
        let d = PdTracker::default();
        assert!((d.kp - pd.kp).abs() < 1e-12 && (d.kd - pd.kd).abs() < 1e-12);
    }

    #[test]
    fn pd_lands_on_a_slow_platform_without_noise() {
        let sc = LandingScenario::bundled("land-slow").unwrap();
        let pd = PdTracker::default();
        let ctl: [&dyn LandingController; 1] = [&pd];
        let cond = Condition {
            label: "slow".into(),
            scenario: sc,
            noise: MeasurementNoise::NONE,
            sigma: 0.0,
            units: "physical".into(),
        };
        let r = evaluate(&[cond], &ctl, 30, 0);
        assert_eq!(r[0].0.trials, 30);
        assert!(r[0].0.success_rate >= 0.95, "{:?}", r[0].0);
    }

    #[test]
    fn the_symmetrised_policy_is_odd_in_each_axis() {
        let p = LandingPolicy::bundled();
        let raw = p.clone().with_symmetrisation("raw", false);
        let m = Measurement {
            position: Vec2::new(1.3, -0.4),
            height: 2.0,
            velocity: Vec2::new(-0.2, 0.5),
            contact: 0.0,
            platform_velocity: Vec2::new(0.3, 0.1),
        };
        let mirror = |m: &Measurement, sx: f64, sy: f64| Measurement {
            position: Vec2::new(sx * m.position.x, sy * m.position.y),
            velocity: Vec2::new(sx * m.velocity.x, sy * m.velocity.y),
            ..*m
        };
        let a = p.action(&m);
        let b = p.action(&mirror(&m, -1.0, 1.0));
        let c = p.action(&mirror(&m, 1.0, -1.0));
        assert!((a[0] + b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6);
        assert!((a[0] - c[0]).abs() < 1e-6 && (a[1] + c[1]).abs() < 1e-6);
        // By hand: the mean of the four mirrored raw actions, signs restored.
        let r = |sx: f64, sy: f64| {
            let v = raw.action(&mirror(&m, sx, sy));
            [sx as f32 * v[0], sy as f32 * v[1]]
        };
        let (r1, r2, r3, r4) = (r(1.0, 1.0), r(-1.0, 1.0), r(1.0, -1.0), r(-1.0, -1.0));
        let mean = [
            (r1[0] + r2[0] + r3[0] + r4[0]) / 4.0,
            (r1[1] + r2[1] + r3[1] + r4[1]) / 4.0,
        ];
        assert!((a[0] - mean[0]).abs() < 1e-6 && (a[1] - mean[1]).abs() < 1e-6);
    }

    #[test]
    fn mean_std_by_hand() {
        let m = MeanStd::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m.mean, 2.5);
        assert!((m.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }
}
