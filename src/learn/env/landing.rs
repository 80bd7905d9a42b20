//! Landing on a moving platform as a DDPG environment (the landing paper's formulation).
//!
//! **State** (6 numbers, each clipped to [-1, 1]): the UAV's horizontal position relative to
//! the platform over `position_scale` (px, py), its altitude above the platform over
//! `height_scale` (pz), its horizontal velocity relative to the platform over `velocity_scale`
//! (vx, vy), and the platform's contact sensor C (0 or 1). The scales are the
//! [`LandingEncoding`], stored in every landing policy file so the service encodes states the
//! same way whatever scenario it is asked about.
//!
//! **Action** (2 numbers in [-1, 1]): the horizontal velocity reference, `action_scale` m/s per
//! unit. In the `absolute` frame (the paper's) that is the reference itself; in the `platform`
//! frame it is added to the measured platform velocity (the feed-forward a tracking controller
//! would use), so the actor commands a velocity relative to the platform.
//!
//! **Reward**: `shaping_t - shaping_(t-1)`, with the paper's shaping
//! `-100 |p| - 10 |v| - |a| + 10 C (1 - |a_x|) + 10 C (1 - |a_y|)` on the normalised true state
//! and the action (weights from the scenario), `shaping_0` taken at rest with a zero action.
//! The episode ends at touchdown (terminated) or after `max_steps` (truncated). The learner
//! sees the reward times `reward_scale`.
//!
//! **Noise**: the observation (not the reward) carries the scenario's measurement noise, drawn
//! from a stream seeded at reset, so an episode is a function of the reset RNG and the actions.

use crate::learn::ddpg::{Env, Step};
use crate::model::field::Vec2;
use crate::model::landing::{
    add_noise, LandingScenario, LandingSim, Measurement, MeasurementNoise, Touchdown,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use std::sync::Arc;

/// Policy-file metadata key of the landing encoding, and its value for this version.
pub const LANDING_ENCODING_KEY: &str = "encoding";
/// See [`LANDING_ENCODING_KEY`].
pub const LANDING_ENCODING: &str = "land-v1: (px/P, py/P, pz/Z, vx/V, vy/V, C) clipped to [-1, 1]; action (ax, ay) times A m/s, absolute or added to the platform velocity";

/// What the actor's velocity reference is relative to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionFrame {
    /// The action is the velocity reference (the paper).
    Absolute,
    /// The action is added to the measured platform velocity.
    Platform,
}

impl ActionFrame {
    /// `absolute` or `platform`.
    pub fn name(self) -> &'static str {
        match self {
            ActionFrame::Absolute => "absolute",
            ActionFrame::Platform => "platform",
        }
    }

    /// The frame named `s`.
    pub fn from_name(s: &str) -> Option<Self> {
        match s {
            "absolute" => Some(ActionFrame::Absolute),
            "platform" => Some(ActionFrame::Platform),
            _ => None,
        }
    }
}

/// How the landing state and action are normalised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingEncoding {
    /// Horizontal offset that reads 1 (m). Default 6 (the training area's diagonal is 6.7 m).
    pub position_scale: f64,
    /// Altitude that reads 1 (m). Default 5.
    pub height_scale: f64,
    /// Relative speed that reads 1 (m/s). Default 4.
    pub velocity_scale: f64,
    /// Velocity reference of a unit action (m/s). Default the scenario's `uav.v_max`.
    pub action_scale: f64,
    /// What the action is relative to. Default absolute.
    pub frame: ActionFrame,
}

impl LandingEncoding {
    /// The default encoding for a scenario.
    pub fn for_scenario(sc: &LandingScenario, frame: ActionFrame) -> Self {
        LandingEncoding {
            position_scale: 6.0,
            height_scale: 5.0,
            velocity_scale: 4.0,
            action_scale: sc.v_max,
            frame,
        }
    }

    /// The normalised state of a measurement.
    pub fn encode(&self, m: &Measurement) -> [f32; 6] {
        let c = |v: f64| (v.clamp(-1.0, 1.0)) as f32;
        let n = |v: f64, s: f64| if v.is_finite() { c(v / s) } else { 0.0 };
        [
            n(m.position.x, self.position_scale),
            n(m.position.y, self.position_scale),
            n(m.height, self.height_scale),
            n(m.velocity.x, self.velocity_scale),
            n(m.velocity.y, self.velocity_scale),
            if m.contact.is_finite() {
                c(m.contact)
            } else {
                0.0
            },
        ]
    }

    /// The velocity reference (m/s) of an action, given the measurement it was chosen on.
    pub fn decode(&self, action: &[f32], m: &Measurement) -> Vec2 {
        let a = |i: usize| {
            let v = action.get(i).copied().unwrap_or(0.0) as f64;
            if v.is_finite() {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            }
        };
        let r = Vec2::new(a(0), a(1)) * self.action_scale;
        match self.frame {
            ActionFrame::Absolute => r,
            ActionFrame::Platform => r + m.platform_velocity,
        }
    }

    /// Noise of standard deviation `sigma` in normalised units on every state variable, in
    /// physical units: `sigma` times each variable's scale (the contact sensor's scale is 1).
    pub fn normalised_noise(&self, sigma: f64) -> MeasurementNoise {
        MeasurementNoise {
            position: sigma * self.position_scale,
            height: sigma * self.height_scale,
            velocity: sigma * self.velocity_scale,
            contact: sigma,
        }
    }

    /// As policy-file metadata.
    pub fn to_metadata(&self, meta: &mut BTreeMap<String, String>) {
        meta.insert(LANDING_ENCODING_KEY.into(), LANDING_ENCODING.into());
        meta.insert(
            "land.position_scale".into(),
            self.position_scale.to_string(),
        );
        meta.insert("land.height_scale".into(), self.height_scale.to_string());
        meta.insert(
            "land.velocity_scale".into(),
            self.velocity_scale.to_string(),
        );
        meta.insert("land.action_scale".into(), self.action_scale.to_string());
        meta.insert("land.frame".into(), self.frame.name().into());
    }

    /// From policy-file metadata.
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> Result<Self, String> {
        match meta.get(LANDING_ENCODING_KEY) {
            Some(e) if e == LANDING_ENCODING => {}
            Some(e) => {
                return Err(format!(
                    "policy uses encoding {e:?}; this build reads {LANDING_ENCODING:?}"
                ))
            }
            None => return Err(format!("policy metadata lacks {LANDING_ENCODING_KEY}")),
        }
        let num = |k: &str| -> Result<f64, String> {
            let v: f64 = meta
                .get(k)
                .ok_or(format!("policy metadata lacks {k}"))?
                .parse()
                .map_err(|_| format!("policy metadata {k} is not a number"))?;
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(format!("policy metadata {k} must be > 0, got {v}"))
            }
        };
        let frame = meta
            .get("land.frame")
            .and_then(|f| ActionFrame::from_name(f))
            .ok_or("policy metadata land.frame must be absolute or platform")?;
        Ok(LandingEncoding {
            position_scale: num("land.position_scale")?,
            height_scale: num("land.height_scale")?,
            velocity_scale: num("land.velocity_scale")?,
            action_scale: num("land.action_scale")?,
            frame,
        })
    }
}

/// The shaping function of the landing paper (Eq. 10) on a normalised state and an action.
pub fn shaping(sc: &LandingScenario, s: &[f32; 6], action: [f64; 2]) -> f64 {
    let w = &sc.shaping;
    let (px, py, vx, vy, c) = (
        s[0] as f64,
        s[1] as f64,
        s[3] as f64,
        s[4] as f64,
        s[5] as f64,
    );
    let (ax, ay) = (action[0], action[1]);
    -w.position * px.hypot(py) - w.velocity * vx.hypot(vy) - w.action * ax.hypot(ay)
        + w.contact * c * (1.0 - ax.abs())
        + w.contact * c * (1.0 - ay.abs())
}

/// One finished (or running) landing episode, for training logs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LandingEpisode {
    /// Sum of the (unscaled) reward.
    pub reward: f64,
    /// Steps flown.
    pub steps: u32,
    /// The touchdown, if the UAV came down.
    pub touchdown: Option<Touchdown>,
}

/// The landing environment of one scenario.
#[derive(Debug, Clone)]
pub struct LandingEnv {
    scenario: Arc<LandingScenario>,
    encoding: LandingEncoding,
    reward_scale: f64,
    sim: LandingSim,
    noise_rng: ChaCha8Rng,
    seen: Measurement,
    prev_shaping: f64,
    episode: LandingEpisode,
}

impl LandingEnv {
    /// An environment on `scenario` with `encoding`; the learner sees rewards times
    /// `reward_scale`.
    pub fn new(
        scenario: Arc<LandingScenario>,
        encoding: LandingEncoding,
        reward_scale: f64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        let sim = LandingSim::new(&scenario, &mut rng);
        let seen = sim.measure();
        LandingEnv {
            scenario,
            encoding,
            reward_scale,
            sim,
            noise_rng: rng,
            seen,
            prev_shaping: 0.0,
            episode: LandingEpisode::default(),
        }
    }

    /// The encoding states and actions use.
    pub fn encoding(&self) -> LandingEncoding {
        self.encoding
    }

    /// The episode so far (the last one, right after it ended).
    pub fn episode(&self) -> LandingEpisode {
        self.episode
    }

    /// The simulation (UAV, platform, clock).
    pub fn sim(&self) -> &LandingSim {
        &self.sim
    }

    fn observe(&mut self) -> Vec<f32> {
        self.seen = add_noise(
            &self.sim.measure(),
            &self.scenario.noise,
            &mut self.noise_rng,
        );
        self.encoding.encode(&self.seen).to_vec()
    }
}

impl Env for LandingEnv {
    fn obs_dim(&self) -> usize {
        6
    }

    fn act_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) -> Vec<f32> {
        self.sim = LandingSim::new(&self.scenario, rng);
        self.noise_rng = ChaCha8Rng::seed_from_u64(rng.random());
        self.episode = LandingEpisode::default();
        let truth = self.encoding.encode(&self.sim.measure());
        self.prev_shaping = shaping(&self.scenario, &truth, [0.0, 0.0]);
        self.observe()
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let v_ref = self.encoding.decode(action, &self.seen);
        self.sim.step(v_ref);
        let truth = self.encoding.encode(&self.sim.measure());
        let a = |i: usize| (action.get(i).copied().unwrap_or(0.0) as f64).clamp(-1.0, 1.0);
        let s = shaping(&self.scenario, &truth, [a(0), a(1)]);
        let reward = s - self.prev_shaping;
        self.prev_shaping = s;
        self.episode.reward += reward;
        self.episode.steps = self.sim.steps;
        self.episode.touchdown = self.sim.touchdown;
        let terminated = self.sim.touchdown.is_some();
        Step {
            obs: self.observe(),
            reward: (reward * self.reward_scale) as f32,
            terminated,
            truncated: !terminated && self.sim.done(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shaping_matches_the_paper_by_hand() {
        let sc = LandingScenario::from_json("{}", "t").unwrap();
        // p = (0.3, 0.4) -> 0.5; v = (0, 0.1) -> 0.1; a = (0.6, -0.8) -> 1; C = 1:
        // -50 - 1 - 1 + 10 (0.4) + 10 (0.2) = -46.
        let s = [0.3, 0.4, 0.2, 0.0, 0.1, 1.0];
        assert!((shaping(&sc, &s, [0.6, -0.8]) - (-46.0)).abs() < 1e-5);
    }

    #[test]
    fn the_reward_telescopes_to_the_shaping_change() {
        let sc = Arc::new(LandingScenario::from_json("{}", "t").unwrap());
        let enc = LandingEncoding::for_scenario(&sc, ActionFrame::Absolute);
        let mut env = LandingEnv::new(Arc::clone(&sc), enc, 1.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        env.reset(&mut rng);
        let s0 = shaping(&sc, &enc.encode(&env.sim().measure()), [0.0, 0.0]);
        let mut sum = 0.0f64;
        let last = [0.3f32, -0.2];
        loop {
            let st = env.step(&last);
            sum += st.reward as f64;
            if st.terminated || st.truncated {
                assert!(st.terminated);
                break;
            }
        }
        let sl = shaping(
            &sc,
            &enc.encode(&env.sim().measure()),
            [last[0] as f64, last[1] as f64],
        );
        assert!((sum - (sl - s0)).abs() < 1e-3, "{sum} vs {}", sl - s0);
        assert_eq!(env.episode().steps, env.sim().steps);
    }

    #[test]
    fn encoding_round_trips_through_metadata_and_clips() {
        let sc = LandingScenario::from_json("{}", "t").unwrap();
        let enc = LandingEncoding::for_scenario(&sc, ActionFrame::Platform);
        let mut m = BTreeMap::new();
        enc.to_metadata(&mut m);
        assert_eq!(LandingEncoding::from_metadata(&m).unwrap(), enc);
        let meas = Measurement {
            position: Vec2::new(12.0, -3.0),
            height: 2.5,
            velocity: Vec2::new(f64::NAN, -8.0),
            contact: 0.0,
            platform_velocity: Vec2::new(0.5, 0.0),
        };
        assert_eq!(enc.encode(&meas), [1.0, -0.5, 0.5, 0.0, -1.0, 0.0]);
        let r = enc.decode(&[0.5, 2.0], &meas);
        assert_eq!(r, Vec2::new(0.5 * 3.0 + 0.5, 3.0));
    }
}
