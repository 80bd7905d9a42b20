//! Transit through a city as a learning environment: every episode draws a new city, start and
//! goal from the reset RNG ([`CityConfig::generate`]), adds the fixed obstacles (a scenario's
//! no-fly zones), and flies one UAV at constant speed with a yaw command in [-1, 1]
//! ([`crate::model::navigation`]). The observation is the ray fan, the goal's distance and
//! bearing relative to the heading, and the heading. Episodes end on reaching the goal or a
//! collision (terminated) or at the step limit (truncated, still bootstrapped).
//!
//! The DQN learner drives the same environment with the actions `[-1], [0], [+1]` (yaw right,
//! straight, yaw left by the full 30 degrees).

use rand_chacha::ChaCha8Rng;

use crate::learn::ddpg::{Env, Step};
use crate::model::city::{City, CityConfig, Obstacle, Transit};
use crate::model::navigation::{
    observation, shield, NavConfig, NavReward, NavState, Outcome, ShieldConfig,
};

/// What a finished (or running) episode did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavEpisode {
    /// How it ended ([`Outcome::Flying`] while it runs).
    pub outcome: Outcome,
    /// Steps flown.
    pub steps: usize,
    /// Metres flown.
    pub path_length: f64,
    /// Straight start-to-goal distance (m).
    pub straight_distance: f64,
    /// Undiscounted sum of the (unscaled) rewards.
    pub reward: f64,
}

/// The navigation environment.
#[derive(Debug, Clone)]
pub struct NavEnv {
    /// How cities are drawn.
    pub city_cfg: CityConfig,
    /// Flight and sensors.
    pub nav_cfg: NavConfig,
    /// The reward paid.
    pub reward: NavReward,
    /// Obstacles present in every city (a scenario's no-fly zones).
    pub fixed: Vec<Obstacle>,
    /// Multiplier of the reward the learner sees (the episode log stays unscaled).
    pub reward_scale: f64,
    /// The ray shield between the learner's command and the flight (none by default): trained
    /// with it, a navigator learns the flight it will be served.
    pub shield: Option<ShieldConfig>,
    rays: Vec<f64>,
    city: City,
    state: NavState,
    episode: NavEpisode,
}

impl NavEnv {
    /// An environment; `reset` draws the first city. Panics on an invalid configuration
    /// (validate the configs first: the shells do).
    pub fn new(
        city_cfg: CityConfig,
        nav_cfg: NavConfig,
        reward: NavReward,
        fixed: Vec<Obstacle>,
    ) -> Self {
        city_cfg.validate().expect("valid city config");
        nav_cfg.validate().expect("valid navigation config");
        let city = City {
            width: city_cfg.width,
            height: city_cfg.height,
            obstacles: vec![],
        };
        let state = NavState::new(Default::default(), 0.0, Default::default());
        NavEnv {
            city_cfg,
            nav_cfg,
            reward,
            fixed,
            reward_scale: 1.0,
            shield: None,
            rays: vec![],
            city,
            state,
            episode: NavEpisode {
                outcome: Outcome::Flying,
                steps: 0,
                path_length: 0.0,
                straight_distance: 0.0,
                reward: 0.0,
            },
        }
    }

    /// Start an episode on a given transit (evaluation on a known city); returns the first
    /// observation.
    pub fn start(&mut self, t: Transit) -> Vec<f32> {
        self.city = t.city;
        self.state = NavState::new(t.start, t.heading, t.goal);
        self.episode = NavEpisode {
            outcome: Outcome::Flying,
            steps: 0,
            path_length: 0.0,
            straight_distance: (t.goal - t.start).norm(),
            reward: 0.0,
        };
        let s = &self.state;
        self.rays = self.nav_cfg.cast_rays(&self.city, s.pos, s.heading);
        self.observe()
    }

    /// The current observation.
    pub fn observe(&self) -> Vec<f32> {
        let s = &self.state;
        observation(&self.nav_cfg, &self.rays, s.pos, s.heading, s.goal)
    }

    /// The city of the current episode.
    pub fn city(&self) -> &City {
        &self.city
    }

    /// The UAV's current state.
    pub fn state(&self) -> &NavState {
        &self.state
    }

    /// The current episode so far.
    pub fn episode(&self) -> NavEpisode {
        self.episode
    }
}

impl Env for NavEnv {
    fn obs_dim(&self) -> usize {
        self.nav_cfg.obs_dim()
    }

    fn act_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) -> Vec<f32> {
        let t = self
            .city_cfg
            .generate(&self.fixed, rng)
            .expect("the city config leaves room for a start and a goal");
        self.start(t)
    }

    fn step(&mut self, action: &[f32]) -> Step {
        let (yaw, speed) = match &self.shield {
            Some(sh) => {
                let k = shield(&self.nav_cfg, sh, &self.rays, action[0] as f64)
                    .expect("the environment casts as many rays as its settings say");
                (k.yaw_command, k.speed_fraction)
            }
            None => (action[0] as f64, 1.0),
        };
        let r = self.state.step_at(&self.nav_cfg, &self.city, yaw, speed);
        let reward = self.reward.reward(&self.nav_cfg, &r);
        let s = &self.state;
        self.episode.outcome = r.outcome;
        self.episode.steps = s.steps;
        self.episode.path_length = s.path_length;
        self.episode.reward += reward;
        let obs = observation(&self.nav_cfg, &r.rays, s.pos, s.heading, s.goal);
        self.rays = r.rays;
        Step {
            obs,
            reward: (reward * self.reward_scale) as f32,
            terminated: matches!(r.outcome, Outcome::Reached | Outcome::Collided),
            truncated: r.outcome == Outcome::TimedOut,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn episodes_end_and_cities_change_every_reset() {
        let mut env = NavEnv::new(
            CityConfig::default(),
            NavConfig::default(),
            NavReward::by_name("airsim").unwrap(),
            vec![],
        );
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        env.reset(&mut rng);
        let first = env.city().clone();
        let mut steps = 0;
        loop {
            let st = env.step(&[0.0]);
            steps += 1;
            assert_eq!(st.obs.len(), env.obs_dim());
            if st.terminated || st.truncated {
                break;
            }
        }
        assert!(steps <= env.nav_cfg.max_steps);
        assert_ne!(env.episode().outcome, Outcome::Flying);
        env.reset(&mut rng);
        assert_ne!(env.city(), &first);
    }
}
