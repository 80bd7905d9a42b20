//! `skycover._skycover`: the Python binding of the skycover library (PyO3).
//!
//! A shell like the CLI: it parses what Python hands it, calls the library and returns numpy
//! arrays or JSON text. The Python package (`python/skycover/`) builds the Gymnasium and
//! PettingZoo environments, the planners' and evaluation's Python API and the HTTP client on
//! top of it.
//!
//! - [`Scenario`]: a validated scenario prepared for stepping (bundled name or JSON text).
//! - [`SwarmCore`]: one swarm environment (docs/model.md section 9's state and action encoding),
//!   stepped with numpy arrays; [`VecSwarmCore`]: many of them stepped in one call, across
//!   threads, with the interpreter lock released.
//! - [`Planner`], [`plan_json`], [`evaluate_json`], [`rollout`]: every planner and the evaluation.
//! - [`save_policy`], [`load_policy`], [`agent_obs_matrix`]: policy files for networks trained in
//!   Python.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyFileExistsError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skycover::api::{self, EvaluateRequest, UavState};
use skycover::batch::{jittered_start, run_episode, VALUE_NAMES};
use skycover::learn::checkpoint::{decode_policy, encode_actor};
use skycover::learn::ddpg::standard_normal;
use skycover::learn::env::swarm::{decode_action, Normalisation};
use skycover::learn::nn::{Mlp, OutputActivation};
use skycover::model::belief::{EpisodeBelief, FieldKnowledge};
use skycover::model::field::Vec2;
use skycover::model::reward::RewardTerms;
use skycover::model::scenario::{Scenario as ModelScenario, BUNDLED};
use skycover::model::swarm::Command;
use skycover::model::{SwarmState, World};
use skycover::planner::ddpg::{self as ddpg, DdpgPolicy, ENCODING, ENCODING_KEY, SHIELD_KEY};
use skycover::planner::{by_name, sanitize, Planner as PlannerTrait, BUILT_IN};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

// ------------------------------------------------------------------------------------------
// Scenarios
// ------------------------------------------------------------------------------------------

/// A validated scenario, prepared for stepping (its metrics grid built once).
#[pyclass(module = "skycover._skycover", frozen)]
pub struct Scenario {
    world: Arc<World>,
}

#[pymethods]
impl Scenario {
    /// A bundled scenario by name.
    #[staticmethod]
    fn bundled(name: &str) -> PyResult<Self> {
        ModelScenario::bundled(name)
            .map(|s| Scenario {
                world: Arc::new(World::new(s)),
            })
            .ok_or_else(|| {
                value_error(format!(
                    "unknown scenario {name:?}: the bundled ones are {}",
                    bundled_names().join(", ")
                ))
            })
    }

    /// Parse and validate scenario JSON; `source` names it in errors and is its default name.
    #[staticmethod]
    #[pyo3(signature = (text, source = "inline"))]
    fn from_json(py: Python<'_>, text: &str, source: &str) -> PyResult<Self> {
        let text = text.to_string();
        let source = source.to_string();
        py.detach(move || {
            let s =
                ModelScenario::from_json(&text, &source).map_err(|e| value_error(e.to_string()))?;
            Ok(Scenario {
                world: Arc::new(World::new(s)),
            })
        })
    }

    /// The resolved scenario as JSON, every default written out.
    fn to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.world.scenario.to_file())
            .map_err(|e| value_error(e.to_string()))
    }

    /// Name.
    #[getter]
    fn name(&self) -> String {
        self.world.scenario.name.clone()
    }
    /// N, the number of UAVs.
    #[getter]
    fn n(&self) -> usize {
        self.world.scenario.n()
    }
    /// Index of the sink.
    #[getter]
    fn sink(&self) -> usize {
        self.world.scenario.sink
    }
    /// Whether the sink may move.
    #[getter]
    fn sink_moves(&self) -> bool {
        self.world.scenario.sink_moves
    }
    /// Area width W (m).
    #[getter]
    fn width(&self) -> f64 {
        self.world.scenario.area.width
    }
    /// Area height H (m).
    #[getter]
    fn height(&self) -> f64 {
        self.world.scenario.area.height
    }
    /// Sensing radius (m).
    #[getter]
    fn r_s(&self) -> f64 {
        self.world.scenario.r_s
    }
    /// Communication radius (m).
    #[getter]
    fn r_c(&self) -> f64 {
        self.world.scenario.r_c
    }
    /// Largest speed (m/s).
    #[getter]
    fn v_max(&self) -> f64 {
        self.world.scenario.v_max
    }
    /// Control period (s).
    #[getter]
    fn tau(&self) -> f64 {
        self.world.scenario.tau
    }
    /// Samples per period M.
    #[getter]
    fn samples_per_period(&self) -> usize {
        self.world.scenario.samples_per_period()
    }
    /// Periods per episode.
    #[getter]
    fn episode_length(&self) -> u32 {
        self.world.scenario.episode_length
    }
    /// How much of the field the planners are told: "known", "sensed" or "prior".
    #[getter]
    fn field_knowledge(&self) -> &'static str {
        self.world.scenario.field_knowledge.name()
    }
    /// The reward mode (`paper` or `coverage`).
    #[getter]
    fn reward_mode(&self) -> &'static str {
        self.world.scenario.reward_mode.name()
    }
    /// The state normalisation (W, H, M * delta_max) of docs/model.md section 9.
    #[getter]
    fn normalisation(&self) -> (f64, f64, f64) {
        let n = Normalisation::of(&self.world);
        (n.width, n.height, n.phi_scale)
    }
    /// (lat, lon, alt, flight_altitude) of the geodetic origin, or None.
    #[getter]
    fn geodetic(&self) -> Option<(f64, f64, f64, f64)> {
        self.world
            .scenario
            .geodetic
            .map(|g| (g.lat, g.lon, g.alt, g.flight_altitude))
    }

    /// Start positions, shape (N, 2).
    fn start<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, &self.world.scenario.start)
    }

    /// The start of batch episode seed `seed` (every UAV but the sink up to 5 m from the
    /// scenario's start), shape (N, 2).
    fn jittered_start<'py>(&self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray2<f64>> {
        points_array(py, &jittered_start(&self.world.scenario, seed))
    }

    /// delta(p) at each of `points` (K, 2).
    fn field_value<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let pts = read_points(&points)?;
        let f = &self.world.scenario.field;
        Ok(pts
            .iter()
            .map(|p| f.value(*p))
            .collect::<Vec<_>>()
            .into_pyarray(py))
    }

    /// WGS84 (lat, lon, ellipsoidal height) of local `points` (K, 2) at `up` m above the origin
    /// (default: the flight altitude). Needs a geodetic origin.
    #[pyo3(signature = (points, up = None))]
    fn to_wgs84<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<'py, f64>,
        up: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let g = self.world.scenario.geodetic.ok_or_else(|| {
            value_error(format!(
                "scenario {:?} has no geodetic origin (\"geodetic\": {{\"lat\", \"lon\"}})",
                self.world.scenario.name
            ))
        })?;
        let pts = read_points(&points)?;
        let up = up.unwrap_or(g.flight_altitude);
        let mut out = Vec::with_capacity(3 * pts.len());
        for p in pts {
            let w = g.to_wgs84_at(p, up);
            out.extend([w.lat, w.lon, w.alt]);
        }
        Ok(Array2::from_shape_vec((out.len() / 3, 3), out)
            .expect("3 per point")
            .into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({:?}, n={})",
            self.world.scenario.name,
            self.world.scenario.n()
        )
    }
}

/// Names of the bundled scenarios.
#[pyfunction]
fn bundled_names() -> Vec<&'static str> {
    BUNDLED.iter().map(|(n, _)| *n).collect()
}

fn points_array<'py>(py: Python<'py>, pts: &[Vec2]) -> Bound<'py, PyArray2<f64>> {
    let flat: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
    Array2::from_shape_vec((pts.len(), 2), flat)
        .expect("2 per point")
        .into_pyarray(py)
}

fn read_points(a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<Vec2>> {
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(value_error(format!(
            "expected points of shape (K, 2), got {:?}",
            v.shape()
        )));
    }
    Ok(v.rows()
        .into_iter()
        .map(|r| Vec2::new(r[0], r[1]))
        .collect())
}

// ------------------------------------------------------------------------------------------
// Environments
// ------------------------------------------------------------------------------------------

/// One swarm environment's state and options (shared by the single and the vector core).
#[derive(Clone)]
struct Core {
    world: Arc<World>,
    norm: Normalisation,
    shield: bool,
    squash: bool,
    jitter: bool,
    metrics: bool,
    reward_scale: f64,
    positions: Vec<Vec2>,
    sensed: Vec<f64>,
    /// What the swarm has learned of a field its scenario does not tell (None when it does).
    belief: Option<EpisodeBelief>,
    /// Report noise on the observation: per-axis standard deviation of the positions (m) and
    /// relative standard deviation of the sensed values (0: exact).
    position_noise_m: f64,
    sensed_noise: f64,
    /// The noise's own stream, seeded by the episode (so the dynamics' draws do not move).
    noise_rng: ChaCha8Rng,
    /// The current observation (noisy when asked), drawn once per reset and step.
    observed: Vec<f32>,
    t: u32,
    rng: ChaCha8Rng,
    last: Option<(
        RewardTerms,
        f64,
        Option<skycover::model::metrics::CoverageMetrics>,
    )>,
}

struct StepOut {
    reward: f64,
    truncated: bool,
}

impl Core {
    fn new(
        world: Arc<World>,
        shield: bool,
        squash: bool,
        jitter: bool,
        metrics: bool,
        reward_scale: f64,
    ) -> PyResult<Core> {
        if !reward_scale.is_finite() {
            return Err(value_error(format!(
                "reward_scale must be finite, got {reward_scale}"
            )));
        }
        let norm = Normalisation::of(&world);
        let mut c = Core {
            world,
            norm,
            shield,
            squash,
            jitter,
            metrics,
            reward_scale,
            positions: Vec::new(),
            sensed: Vec::new(),
            belief: None,
            position_noise_m: 0.0,
            sensed_noise: 0.0,
            noise_rng: ChaCha8Rng::seed_from_u64(0),
            observed: Vec::new(),
            t: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            last: None,
        };
        c.restart(0);
        Ok(c)
    }

    fn n(&self) -> usize {
        self.world.scenario.n()
    }

    /// Start an episode from the start of episode seed `episode_seed`.
    fn restart(&mut self, episode_seed: u64) {
        let s = &self.world.scenario;
        self.positions = if self.jitter {
            jittered_start(s, episode_seed)
        } else {
            s.start.clone()
        };
        self.sensed = self
            .positions
            .iter()
            .map(|p| self.world.sensed_at(*p))
            .collect();
        let start = SwarmState::at_start(&self.world, self.positions.clone());
        self.belief = EpisodeBelief::new(&self.world, &start);
        self.noise_rng = ChaCha8Rng::seed_from_u64(episode_seed ^ 0x6e6f_6973_655f_6f62);
        self.t = 0;
        self.last = None;
        self.observe();
    }

    /// Report noise on the observation ([`Core::observe`]); errors name the bad option.
    fn with_noise(mut self, position_noise_m: f64, sensed_noise: f64) -> PyResult<Core> {
        if !(position_noise_m.is_finite() && (0.0..=1000.0).contains(&position_noise_m)) {
            return Err(value_error(format!(
                "position_noise_m must be in [0, 1000] metres, got {position_noise_m}"
            )));
        }
        if !(sensed_noise.is_finite() && (0.0..=10.0).contains(&sensed_noise)) {
            return Err(value_error(format!(
                "sensed_noise must be in [0, 10] (relative), got {sensed_noise}"
            )));
        }
        self.position_noise_m = position_noise_m;
        self.sensed_noise = sensed_noise;
        self.observe();
        Ok(self)
    }

    /// Draw the current observation: the true state, or with report noise the positions moved
    /// by a Gaussian per axis (clamped to the area, as the service clamps reports) and the
    /// sensed values scaled by 1 + a Gaussian (at least 0; the encoding caps it as any value).
    fn observe(&mut self) {
        if self.position_noise_m == 0.0 && self.sensed_noise == 0.0 {
            self.observed = self.norm.encode(&self.positions, &self.sensed);
            return;
        }
        let area = self.world.scenario.area;
        let (sp, ss) = (self.position_noise_m, self.sensed_noise);
        let rng = &mut self.noise_rng;
        let positions: Vec<Vec2> = self
            .positions
            .iter()
            .map(|p| {
                let dx = sp * standard_normal(rng);
                let dy = sp * standard_normal(rng);
                area.clamp(p + Vec2::new(dx, dy))
            })
            .collect();
        let sensed: Vec<f64> = self
            .sensed
            .iter()
            .map(|y| (y * (1.0 + ss * standard_normal(rng))).max(0.0))
            .collect();
        self.observed = self.norm.encode(&positions, &sensed);
    }

    /// Seed the environment's stream and start an episode from its first draw.
    fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let ep = self.rng.next_u64();
        self.restart(ep);
    }

    fn obs_into(&self, out: &mut [f32]) {
        out.copy_from_slice(&self.observed);
    }

    fn step(&mut self, action: &[f32]) -> StepOut {
        let world = Arc::clone(&self.world);
        let s = &world.scenario;
        let squashed: Vec<f32>;
        let a = if self.squash {
            squashed = action.iter().map(|x| x.tanh()).collect();
            &squashed[..]
        } else {
            action
        };
        let mut commands: Vec<Command> = decode_action(a, s.v_max)
            .into_iter()
            .map(|c| sanitize(c, s.v_max))
            .collect();
        if self.shield {
            commands =
                skycover::model::shield::shield(&world, &self.positions, &commands, s.sink).0;
        }
        let moved = world.step(&self.positions, &commands, s.sink);
        let a = world.assess(&moved, s.sink, self.metrics);
        if let Some(b) = self.belief.as_mut() {
            b.observe(&world, &self.positions, &moved.positions, &moved.sensed);
        }
        self.positions = moved.positions;
        self.sensed = moved.sensed;
        self.t += 1;
        self.last = Some((a.terms, a.reward, a.metrics));
        self.observe();
        StepOut {
            reward: a.reward * self.reward_scale,
            truncated: self.t >= s.episode_length,
        }
    }

    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("t", self.t)?;
        if let Some((t, reward, m)) = &self.last {
            d.set_item("reward_unscaled", *reward)?;
            d.set_item("interest", t.interest)?;
            d.set_item("spread", t.spread)?;
            d.set_item("connected", t.connected)?;
            d.set_item("energy_j", t.energy_j)?;
            d.set_item("collisions", t.collisions)?;
            d.set_item("coverage_connected", t.coverage_connected)?;
            if let Some(m) = m {
                d.set_item("coverage_interest", m.coverage_interest)?;
                d.set_item("coverage_area", m.coverage_area)?;
                d.set_item("connected_fraction", m.connected_fraction)?;
                d.set_item("lloyd_cost", m.lloyd_cost)?;
            }
        }
        Ok(d)
    }
}

fn read_action<'a>(a: &'a PyReadonlyArray1<'_, f32>, len: usize) -> PyResult<&'a [f32]> {
    let s = a
        .as_slice()
        .map_err(|_| value_error("the action must be a contiguous float32 array"))?;
    if s.len() != len {
        return Err(value_error(format!(
            "expected an action of {len} numbers (2 per UAV), got {}",
            s.len()
        )));
    }
    if s.iter().any(|x| !x.is_finite()) {
        return Err(value_error("the action holds a non-finite number"));
    }
    Ok(s)
}

/// One swarm environment: docs/model.md section 9's state (3N numbers) and action (2N numbers
/// in [-1, 1], or any reals when `squash`, which passes them through tanh first).
#[pyclass(module = "skycover._skycover")]
pub struct SwarmCore {
    core: Core,
}

#[pymethods]
impl SwarmCore {
    #[new]
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (scenario, shield = false, squash = false, jitter = true, metrics = false, reward_scale = 1.0, position_noise_m = 0.0, sensed_noise = 0.0))]
    fn new(
        scenario: &Scenario,
        shield: bool,
        squash: bool,
        jitter: bool,
        metrics: bool,
        reward_scale: f64,
        position_noise_m: f64,
        sensed_noise: f64,
    ) -> PyResult<Self> {
        Ok(SwarmCore {
            core: Core::new(
                scenario.world.clone(),
                shield,
                squash,
                jitter,
                metrics,
                reward_scale,
            )?
            .with_noise(position_noise_m, sensed_noise)?,
        })
    }

    /// N.
    #[getter]
    fn n(&self) -> usize {
        self.core.n()
    }
    /// Periods done in this episode.
    #[getter]
    fn t(&self) -> u32 {
        self.core.t
    }

    /// Start an episode from the stream seeded with `seed`; the observation.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray1<f32>> {
        self.core.reset(seed);
        self.core.observed.clone().into_pyarray(py)
    }

    /// Start an episode from exactly the start `skycover run` gives episode seed
    /// `episode_seed` (the scenario's start when the core does not jitter); the observation.
    fn reset_to_batch_start<'py>(
        &mut self,
        py: Python<'py>,
        episode_seed: u64,
    ) -> Bound<'py, PyArray1<f32>> {
        self.core.restart(episode_seed);
        self.core.observed.clone().into_pyarray(py)
    }

    /// One control period: (observation, reward, terminated, truncated, info).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let a = read_action(&action, 2 * self.core.n())?;
        let out = self.core.step(a);
        let obs = self.core.observed.clone();
        Ok((
            obs.into_pyarray(py),
            out.reward,
            false,
            out.truncated,
            self.core.info(py)?,
        ))
    }

    /// Positions (N, 2) (m).
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        points_array(py, &self.core.positions)
    }

    /// phi of each UAV over the last period.
    fn sensed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.core.sensed.clone().into_pyarray(py)
    }

    /// The per-UAV observations of the current state, shape (N, 3N + 2) ([`agent_obs_matrix`]).
    fn agent_observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let g = &self.core.observed;
        agent_obs(py, g, self.core.n(), self.core.world.scenario.sink)
    }

    /// What the swarm believes of a field its scenario does not tell ([`Belief::maps`]), from
    /// the episode's sensed values so far; None when the scenario knows its field.
    fn belief<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        self.core
            .belief
            .as_ref()
            .map(|b| belief_maps(py, b, &self.core.world))
            .transpose()
    }
}

/// A belief's maps on the scenario's metrics grid, as a dict of numpy arrays (ny, nx): `mean`,
/// `std`, `unexplored`, and `unexplored_share`, `nrmse` (against the scenario's field, the
/// simulator's truth), `periods`.
fn belief_maps<'py>(
    py: Python<'py>,
    b: &EpisodeBelief,
    world: &World,
) -> PyResult<Bound<'py, PyDict>> {
    let s = &world.scenario;
    let (nx, ny) = world.grid.dims();
    let maps = b.belief.maps(&s.area, s.cell);
    let grid = |v: Vec<f64>| {
        Array2::from_shape_vec((ny, nx), v)
            .expect("the maps are on the metrics grid")
            .into_pyarray(py)
    };
    let prior = (b.knowledge == FieldKnowledge::Prior).then(|| world.grid.density().to_vec());
    let d = PyDict::new(py);
    d.set_item("unexplored_share", maps.unexplored_share())?;
    d.set_item("nrmse", maps.nrmse(world, prior.as_deref()))?;
    d.set_item("periods", b.belief.periods())?;
    let unexplored: Vec<bool> = maps.unexplored();
    d.set_item(
        "unexplored",
        Array2::from_shape_vec((ny, nx), unexplored)
            .expect("the maps are on the metrics grid")
            .into_pyarray(py),
    )?;
    d.set_item("mean", grid(maps.mean))?;
    d.set_item("std", grid(maps.std))?;
    Ok(d)
}

/// What a swarm believes of a field its scenario does not tell (`field_knowledge` `sensed` or
/// `prior`): the model's Bayesian fit to what the UAVs sensed, which [`Planner::plan`] plans on
/// for such a scenario, as the service does with a swarm's memory.
#[pyclass(module = "skycover._skycover")]
pub struct Belief {
    world: Arc<World>,
    inner: EpisodeBelief,
}

#[pymethods]
impl Belief {
    /// A belief that has taken in the swarm at `positions` (N, 2), hovering there and sensing
    /// `sensed` (N,) (default: what the scenario's field gives there, for simulations).
    #[new]
    #[pyo3(signature = (scenario, positions, sensed = None))]
    fn new(
        scenario: &Scenario,
        positions: PyReadonlyArray2<'_, f64>,
        sensed: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let world = scenario.world.clone();
        let pts = read_points(&positions)?;
        let mut start = SwarmState::at_start(&world, pts);
        if let Some(v) = sensed {
            start.sensed = read_values(&v, start.positions.len(), "sensed")?;
        }
        let inner = EpisodeBelief::new(&world, &start).ok_or_else(|| {
            value_error(format!(
                "scenario {:?} knows its field (field_knowledge \"known\"): it needs no belief",
                world.scenario.name
            ))
        })?;
        Ok(Belief { world, inner })
    }

    /// Take in one period: the UAVs flew from `start` to `end` (N, 2) and sensed `sensed` (N,)
    /// along the way (the sum of the field at the period's samples, docs/model.md).
    fn observe(
        &mut self,
        start: PyReadonlyArray2<'_, f64>,
        end: PyReadonlyArray2<'_, f64>,
        sensed: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<()> {
        let (a, b) = (read_points(&start)?, read_points(&end)?);
        if a.len() != b.len() {
            return Err(value_error(format!(
                "start has {} UAVs and end {}",
                a.len(),
                b.len()
            )));
        }
        let y = read_values(&sensed, a.len(), "sensed")?;
        self.inner.observe(&self.world, &a, &b, &y);
        Ok(())
    }

    /// Its maps on the scenario's metrics grid: `mean`, `std`, `unexplored` (ny, nx), and
    /// `unexplored_share`, `nrmse` (against the scenario's field), `periods`.
    fn maps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        belief_maps(py, &self.inner, &self.world)
    }
}

/// `len` finite values >= 0 from `a`, or an error naming `what`.
fn read_values(a: &PyReadonlyArray1<'_, f64>, len: usize, what: &str) -> PyResult<Vec<f64>> {
    let v = a.as_array().to_vec();
    if v.len() != len {
        return Err(value_error(format!(
            "{what} has {} values for {len} UAVs",
            v.len()
        )));
    }
    if v.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
        return Err(value_error(format!(
            "{what} holds a negative or non-finite value"
        )));
    }
    Ok(v)
}

/// The observation of UAV i built from the global one `g` (3N numbers, (x, y, phi) per UAV):
/// its own (x, y, phi), the sink's (x, y) relative to it, then every other UAV j = i+1, i+2, ...
/// (mod N) as (x_j - x_i, y_j - y_i, phi_j): 3N + 2 numbers, a linear function of `g`.
fn agent_obs_row(g: &[f32], n: usize, sink: usize, i: usize, out: &mut Vec<f32>) {
    let (xi, yi) = (g[3 * i], g[3 * i + 1]);
    out.extend([xi, yi, g[3 * i + 2], g[3 * sink] - xi, g[3 * sink + 1] - yi]);
    for m in 1..n {
        let j = (i + m) % n;
        out.extend([g[3 * j] - xi, g[3 * j + 1] - yi, g[3 * j + 2]]);
    }
}

fn agent_obs<'py>(py: Python<'py>, g: &[f32], n: usize, sink: usize) -> Bound<'py, PyArray2<f32>> {
    let mut out = Vec::with_capacity(n * (3 * n + 2));
    for i in 0..n {
        agent_obs_row(g, n, sink, i, &mut out);
    }
    Array2::from_shape_vec((n, 3 * n + 2), out)
        .expect("3N + 2 per UAV")
        .into_pyarray(py)
}

/// The linear maps P_i with agent observation i = P_i @ global observation: shape
/// (N, 3N + 2, 3N).
#[pyfunction]
fn agent_obs_matrix<'py>(
    py: Python<'py>,
    n: usize,
    sink: usize,
) -> PyResult<Bound<'py, PyArray3<f32>>> {
    if n == 0 || sink >= n {
        return Err(value_error(format!(
            "expected N >= 1 and a sink index below N, got N = {n}, sink = {sink}"
        )));
    }
    let (rows, cols) = (3 * n + 2, 3 * n);
    let mut p = Array3::<f32>::zeros((n, rows, cols));
    for i in 0..n {
        let mut set = |r: usize, c: usize, v: f32| p[[i, r, c]] += v;
        set(0, 3 * i, 1.0);
        set(1, 3 * i + 1, 1.0);
        set(2, 3 * i + 2, 1.0);
        set(3, 3 * sink, 1.0);
        set(3, 3 * i, -1.0);
        set(4, 3 * sink + 1, 1.0);
        set(4, 3 * i + 1, -1.0);
        for m in 1..n {
            let j = (i + m) % n;
            let r = 5 + 3 * (m - 1);
            set(r, 3 * j, 1.0);
            set(r, 3 * i, -1.0);
            set(r + 1, 3 * j + 1, 1.0);
            set(r + 1, 3 * i + 1, -1.0);
            set(r + 2, 3 * j + 2, 1.0);
        }
    }
    Ok(p.into_pyarray(py))
}

/// Many swarm environments of one scenario, stepped in one call. An environment whose episode
/// ends is reset in the same call (its next start drawn from its own stream); the observation it
/// returns is then the new episode's first, and the last one of the ended episode is in
/// `final_obs`.
#[pyclass(module = "skycover._skycover")]
pub struct VecSwarmCore {
    cores: Vec<Core>,
    threads: usize,
}

#[pymethods]
impl VecSwarmCore {
    #[new]
    #[pyo3(signature = (scenario, num_envs, shield = false, squash = false, jitter = true, metrics = false, reward_scale = 1.0, threads = 1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario: &Scenario,
        num_envs: usize,
        shield: bool,
        squash: bool,
        jitter: bool,
        metrics: bool,
        reward_scale: f64,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(value_error("num_envs must be at least 1"));
        }
        let core = Core::new(
            scenario.world.clone(),
            shield,
            squash,
            jitter,
            metrics,
            reward_scale,
        )?;
        Ok(VecSwarmCore {
            cores: vec![core; num_envs],
            threads: threads.clamp(1, num_envs),
        })
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.cores.len()
    }

    /// Reset environment i with seed `seeds[i]`; observations (K, 3N).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if seeds.len() != self.cores.len() {
            return Err(value_error(format!(
                "expected {} seeds, got {}",
                self.cores.len(),
                seeds.len()
            )));
        }
        for (c, s) in self.cores.iter_mut().zip(seeds) {
            c.reset(s);
        }
        Ok(self.observations(py))
    }

    /// Step every environment: (observations (K, 3N), rewards (K,), terminated (K,),
    /// truncated (K,), final observations (K, 3N), valid where truncated).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray2<f32>>,
    )> {
        let k = self.cores.len();
        let n = self.cores[0].n();
        let a = actions.as_array();
        if a.shape() != [k, 2 * n] {
            return Err(value_error(format!(
                "expected actions of shape ({k}, {}), got {:?}",
                2 * n,
                a.shape()
            )));
        }
        let flat: Vec<f32> = a.iter().copied().collect();
        if flat.iter().any(|x| !x.is_finite()) {
            return Err(value_error("the actions hold a non-finite number"));
        }
        let threads = self.threads;
        let cores = &mut self.cores;
        let (obs, rewards, truncated, finals) = py.detach(move || {
            let mut obs = vec![0f32; k * 3 * n];
            let mut finals = vec![0f32; k * 3 * n];
            let mut rewards = vec![0f64; k];
            let mut truncated = vec![false; k];
            let work = |cores: &mut [Core],
                        acts: &[f32],
                        obs: &mut [f32],
                        finals: &mut [f32],
                        rewards: &mut [f64],
                        truncated: &mut [bool]| {
                for (i, c) in cores.iter_mut().enumerate() {
                    let out = c.step(&acts[i * 2 * n..(i + 1) * 2 * n]);
                    rewards[i] = out.reward;
                    truncated[i] = out.truncated;
                    if out.truncated {
                        c.obs_into(&mut finals[i * 3 * n..(i + 1) * 3 * n]);
                        let ep = c.rng.next_u64();
                        c.restart(ep);
                    }
                    c.obs_into(&mut obs[i * 3 * n..(i + 1) * 3 * n]);
                }
            };
            if threads <= 1 {
                work(
                    cores,
                    &flat,
                    &mut obs,
                    &mut finals,
                    &mut rewards,
                    &mut truncated,
                );
            } else {
                let per = k.div_ceil(threads);
                std::thread::scope(|sc| {
                    let chunks = cores
                        .chunks_mut(per)
                        .zip(flat.chunks(per * 2 * n))
                        .zip(obs.chunks_mut(per * 3 * n))
                        .zip(finals.chunks_mut(per * 3 * n))
                        .zip(rewards.chunks_mut(per))
                        .zip(truncated.chunks_mut(per));
                    for (((((c, a), o), f), r), t) in chunks {
                        sc.spawn(move || work(c, a, o, f, r, t));
                    }
                });
            }
            (obs, rewards, truncated, finals)
        });
        let shape = (k, 3 * n);
        Ok((
            Array2::from_shape_vec(shape, obs)
                .expect("shape")
                .into_pyarray(py),
            rewards.into_pyarray(py),
            vec![false; k].into_pyarray(py),
            truncated.into_pyarray(py),
            Array2::from_shape_vec(shape, finals)
                .expect("shape")
                .into_pyarray(py),
        ))
    }

    /// Observations of every environment now (K, 3N).
    fn observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let n = self.cores[0].n();
        let mut out = vec![0f32; self.cores.len() * 3 * n];
        for (i, c) in self.cores.iter().enumerate() {
            c.obs_into(&mut out[i * 3 * n..(i + 1) * 3 * n]);
        }
        Array2::from_shape_vec((self.cores.len(), 3 * n), out)
            .expect("shape")
            .into_pyarray(py)
    }
}

// ------------------------------------------------------------------------------------------
// Planners and evaluation
// ------------------------------------------------------------------------------------------

/// A planner by name: a built-in one, `ddpg` (the bundled policy for the scenario or its N),
/// `ddpg:<bundled stem>`, or `ddpg:<path to a .safetensors policy file>`.
fn make_planner(name: &str) -> PyResult<Box<dyn PlannerTrait>> {
    if let Some(p) = by_name(name) {
        return Ok(p);
    }
    if name == "ddpg" {
        return Ok(Box::new(ddpg::selector(&ddpg::bundled())));
    }
    if let Some(rest) = name.strip_prefix("ddpg:") {
        if let Some(p) = ddpg::bundled().into_iter().find(|p| p.name() == name) {
            return Ok(match p {
                ddpg::LoadedPolicy::Fixed(p) => Box::new(p),
                ddpg::LoadedPolicy::General(p) => Box::new(p),
            });
        }
        let path = Path::new(rest);
        if path.is_file() {
            let bytes = std::fs::read(path)
                .map_err(|e| PyOSError::new_err(format!("cannot read policy {rest}: {e}")))?;
            let p = DdpgPolicy::from_bytes(name, &bytes)
                .map_err(|e| value_error(format!("{rest}: {e}")))?;
            return Ok(Box::new(p));
        }
    }
    Err(value_error(format!(
        "unknown planner {name:?}: the planners are {}",
        planner_names().join(", ")
    )))
}

/// The planners [`Planner`] accepts by name (and `ddpg:<path to a policy file>`).
#[pyfunction]
fn planner_names() -> Vec<String> {
    let mut v: Vec<String> = BUILT_IN.iter().map(|s| s.to_string()).collect();
    v.push("ddpg".into());
    v.extend(ddpg::bundled().iter().map(|p| p.name().to_string()));
    v
}

/// A planner, for planning many periods from Python.
#[pyclass(module = "skycover._skycover", frozen)]
pub struct Planner {
    inner: Box<dyn PlannerTrait>,
}

#[pymethods]
impl Planner {
    #[new]
    fn new(name: &str) -> PyResult<Self> {
        Ok(Planner {
            inner: make_planner(name)?,
        })
    }

    /// The planner's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    /// What it does.
    #[getter]
    fn description(&self) -> String {
        self.inner.description()
    }

    /// The one N it accepts, or None.
    #[getter]
    fn swarm_size(&self) -> Option<usize> {
        self.inner.swarm_size()
    }

    /// Commands (N, 2) of (speed m/s, heading rad) for a swarm at `positions` (N, 2): validated
    /// like a request (inside the area, finite); `sensed` (N,) defaults to hover values, `sink`
    /// to the scenario's sink index. Returns (commands, fallback reason or None).
    /// A scenario that is not told its field is planned on `belief` ([`Belief`]), which it
    /// then needs. `scenario` is a Scenario or anything `skycover.load_scenario` reads (a
    /// bundled name, a path, a dict in the scenario file format).
    #[pyo3(signature = (scenario, positions, sensed = None, sink = None, belief = None))]
    fn plan<'py>(
        &self,
        py: Python<'py>,
        scenario: &Bound<'py, PyAny>,
        positions: PyReadonlyArray2<'py, f64>,
        sensed: Option<PyReadonlyArray1<'py, f64>>,
        sink: Option<usize>,
        belief: Option<PyRef<'py, Belief>>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Option<String>)> {
        let loaded;
        let scenario: PyRef<'py, Scenario> = match scenario.extract() {
            Ok(s) => s,
            Err(_) => {
                loaded = py
                    .import("skycover")?
                    .getattr("load_scenario")?
                    .call1((scenario,))?;
                loaded.extract()?
            }
        };
        let scenario: &Scenario = &scenario;
        let believed = match (&belief, scenario.world.scenario.field_knowledge) {
            (Some(b), k) if k != FieldKnowledge::Known => Some(b.inner.planning_world(&scenario.world)),
            (None, k) if k != FieldKnowledge::Known => {
                return Err(value_error(format!(
                    "scenario {:?} is not told its field (field_knowledge {:?}): pass belief=Belief(...), updated every period, to plan on what the swarm sensed",
                    scenario.world.scenario.name,
                    k.name()
                )))
            }
            (Some(_), _) => {
                return Err(value_error(
                    "belief= is for a scenario that is not told its field; this one knows it",
                ))
            }
            (None, _) => None,
        };
        let world: &World = believed.as_ref().unwrap_or(scenario.world.as_ref());
        let pts = read_points(&positions)?;
        let sensed: Option<Vec<f64>> = sensed.map(|s| s.as_array().to_vec());
        if let Some(s) = &sensed {
            if s.len() != pts.len() {
                return Err(value_error(format!(
                    "sensed has {} values for {} UAVs",
                    s.len(),
                    pts.len()
                )));
            }
        }
        let mut uavs = UavState::numbered(&pts);
        if let Some(s) = &sensed {
            for (u, &v) in uavs.iter_mut().zip(s) {
                u.sensed = Some(v);
            }
        }
        let sink_id = match sink {
            Some(i) if i >= pts.len() => {
                return Err(value_error(format!(
                    "sink {i} is not a UAV index below {}",
                    pts.len()
                )))
            }
            Some(i) => Some(format!("u{i}")),
            None => None,
        };
        let planner = self.inner.as_ref();
        let (commands, fallback) = py
            .detach(|| -> Result<_, String> {
                let state = SwarmState::validate(world, &uavs, sink_id.as_deref())
                    .map_err(|e| field_message(&e))?;
                if let Some(n) = planner.swarm_size() {
                    if n != state.ids.len() {
                        return Err(format!(
                            "planner {:?} plans for exactly N = {n} UAVs, got {}",
                            planner.name(),
                            state.ids.len()
                        ));
                    }
                }
                let plan = planner.plan(world, &state).map_err(|e| e.message)?;
                let v_max = world.scenario.v_max;
                let c: Vec<f64> = plan
                    .commands
                    .iter()
                    .flat_map(|c| {
                        let c = sanitize(*c, v_max);
                        [c.speed, c.heading]
                    })
                    .collect();
                Ok((c, plan.fallback))
            })
            .map_err(value_error)?;
        let n = commands.len() / 2;
        Ok((
            Array2::from_shape_vec((n, 2), commands)
                .expect("2 per UAV")
                .into_pyarray(py),
            fallback,
        ))
    }
}

fn field_message(e: &api::RequestError) -> String {
    match &e.field {
        Some(f) => format!("{f}: {}", e.message),
        None => e.message.clone(),
    }
}

/// `POST /v1/plan`'s response (JSON) for a request body of `{"uavs": [...], "sink"?}` (JSON).
#[pyfunction]
fn plan_json(
    py: Python<'_>,
    scenario: &Scenario,
    planner: &Planner,
    request: &str,
) -> PyResult<String> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Body {
        uavs: Vec<UavState>,
        #[serde(default)]
        sink: Option<String>,
    }
    let body: Body =
        serde_json::from_str(request).map_err(|e| value_error(format!("request: {e}")))?;
    let world = &scenario.world;
    let p = planner.inner.as_ref();
    py.detach(|| {
        let planned = api::plan_swarm(world, p, &body.uavs, body.sink.as_deref())
            .map_err(|e| value_error(field_message(&e)))?;
        serde_json::to_string(&planned.response).map_err(|e| value_error(e.to_string()))
    })
}

/// `skycover evaluate --api API`'s response (JSON) for its request body (JSON): `api` is `v1`
/// (the `POST /v1/evaluate` shape) or `v2` (`POST /v2/evaluate`).
#[pyfunction]
#[pyo3(signature = (scenario, request, api = "v1"))]
fn evaluate_json(
    py: Python<'_>,
    scenario: &Scenario,
    request: &str,
    api: &str,
) -> PyResult<String> {
    let v2 = match api {
        "v1" => false,
        "v2" => true,
        other => {
            return Err(value_error(format!(
                "api: expected \"v1\" or \"v2\", got {other:?}"
            )))
        }
    };
    let req: EvaluateRequest =
        serde_json::from_str(request).map_err(|e| value_error(format!("request: {e}")))?;
    let world = &scenario.world;
    py.detach(|| {
        let r = api::evaluation(world, &req).map_err(|e| value_error(field_message(&e)))?;
        if !r.is_finite() {
            return Err(value_error(api::non_finite_error().message));
        }
        let text = if v2 {
            serde_json::to_string(&r)
        } else {
            serde_json::to_string(&api::EvaluateResponse::from(r))
        };
        text.map_err(|e| value_error(e.to_string()))
    })
}

/// One closed-loop episode as `skycover run` flies it (episode seed `seed`): (values (T, 11),
/// value names, fallback per period (T,), trajectory (T + 1, N, 2)).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn rollout<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    planner: &Planner,
    seed: u64,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Vec<&'static str>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray3<f64>>,
)> {
    let world = &scenario.world;
    let p = planner.inner.as_ref();
    let (steps, tr) = py
        .detach(|| run_episode(world, p, seed, true))
        .map_err(|e| value_error(e.message))?;
    let tr = tr.expect("asked for the trajectory");
    let values: Vec<f64> = steps.iter().flat_map(|s| s.values.as_array()).collect();
    let fallbacks: Vec<bool> = steps.iter().map(|s| s.fallback).collect();
    let n = world.scenario.n();
    let flat: Vec<f64> = tr
        .iter()
        .flat_map(|ps| ps.iter().flat_map(|p| *p))
        .collect();
    Ok((
        Array2::from_shape_vec((steps.len(), VALUE_NAMES.len()), values)
            .expect("shape")
            .into_pyarray(py),
        VALUE_NAMES.to_vec(),
        fallbacks.into_pyarray(py),
        Array3::from_shape_vec((tr.len(), n, 2), flat)
            .expect("shape")
            .into_pyarray(py),
    ))
}

// ------------------------------------------------------------------------------------------
// Policy files
// ------------------------------------------------------------------------------------------

/// Write an actor trained elsewhere as a skycover policy file for `scenario`: `layers` is a list
/// of (weight [out, in], bias [out]) float32 arrays, ReLU between layers and tanh after the
/// last (docs/model.md's encoding: 3N inputs, 2N outputs). `metadata` adds string entries (how
/// it was trained). Refuses to overwrite an existing file unless `overwrite`.
#[pyfunction]
#[pyo3(signature = (path, scenario, layers, shield, metadata = None, overwrite = false))]
fn save_policy(
    path: &str,
    scenario: &Scenario,
    layers: Vec<(PyReadonlyArray2<'_, f32>, PyReadonlyArray1<'_, f32>)>,
    shield: bool,
    metadata: Option<BTreeMap<String, String>>,
    overwrite: bool,
) -> PyResult<()> {
    let s = &scenario.world.scenario;
    let n = s.n();
    if layers.is_empty() {
        return Err(value_error("layers is empty"));
    }
    let mut sizes = vec![layers[0].0.as_array().ncols()];
    for (k, (w, b)) in layers.iter().enumerate() {
        let (w, b) = (w.as_array(), b.as_array());
        if w.ncols() != *sizes.last().expect("non-empty") || b.len() != w.nrows() {
            return Err(value_error(format!(
                "layer {k}: weight {:?} and bias {:?} do not chain (expected {} inputs and a bias per output)",
                w.shape(),
                b.shape(),
                sizes.last().expect("non-empty")
            )));
        }
        sizes.push(w.nrows());
    }
    if sizes[0] != 3 * n || *sizes.last().expect("non-empty") != 2 * n {
        return Err(value_error(format!(
            "a policy for {} (N = {n}) maps 3N = {} inputs to 2N = {} outputs; the layers map {} to {}",
            s.name,
            3 * n,
            2 * n,
            sizes[0],
            sizes.last().expect("non-empty")
        )));
    }
    let mut actor = Mlp::zeros(&sizes, OutputActivation::Tanh);
    let ranges = actor.layer_ranges().to_vec();
    for ((w, b), r) in layers.iter().zip(ranges) {
        let params = actor.params_mut();
        let (w, b) = (w.as_array(), b.as_array());
        for (dst, v) in params[r.weight..r.bias].iter_mut().zip(w.iter()) {
            *dst = *v;
        }
        for (dst, v) in params[r.bias..r.bias + r.fan_out].iter_mut().zip(b.iter()) {
            *dst = *v;
        }
    }
    if actor.params().iter().any(|v| !v.is_finite()) {
        return Err(value_error("the network holds a non-finite parameter"));
    }
    let mut meta = metadata.unwrap_or_default();
    if let Some(k) = meta.keys().find(|k| k.starts_with("skycover.")) {
        return Err(value_error(format!(
            "metadata key {k:?} uses the reserved prefix \"skycover.\""
        )));
    }
    meta.insert(ENCODING_KEY.into(), ENCODING.into());
    meta.insert("scenario".into(), s.name.clone());
    meta.insert("n".into(), n.to_string());
    meta.insert("obs_dim".into(), (3 * n).to_string());
    meta.insert("act_dim".into(), (2 * n).to_string());
    meta.insert("reward_mode".into(), s.reward_mode.name().into());
    meta.insert("v_max".into(), s.v_max.to_string());
    meta.insert(
        SHIELD_KEY.into(),
        if shield { "connectivity" } else { "none" }.into(),
    );
    meta.entry("episodes".into()).or_insert_with(|| "?".into());
    meta.entry("seed".into()).or_insert_with(|| "?".into());
    Normalisation::of(&scenario.world).to_metadata(&mut meta);
    let bytes = encode_actor(&actor, &meta).map_err(|e| value_error(e.to_string()))?;
    // The file must load as a planner exactly as the service will load it.
    DdpgPolicy::from_bytes("check", &bytes).map_err(value_error)?;
    let p = Path::new(path);
    if p.exists() && !overwrite {
        return Err(PyFileExistsError::new_err(format!(
            "{path} exists; pass overwrite=True to replace it"
        )));
    }
    skycover::io::files::write_atomic(p, &bytes).map_err(|e| PyOSError::new_err(format!("{e:#}")))
}

/// Read a policy file: (layers [(weight, bias)], metadata).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn load_policy<'py>(
    py: Python<'py>,
    path: &str,
) -> PyResult<(
    Vec<(Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>)>,
    BTreeMap<String, String>,
)> {
    let bytes =
        std::fs::read(path).map_err(|e| PyOSError::new_err(format!("cannot read {path}: {e}")))?;
    let (actor, meta) = decode_policy(&bytes).map_err(|e| value_error(format!("{path}: {e}")))?;
    let mut layers = Vec::new();
    for r in actor.layer_ranges() {
        let w = actor.params()[r.weight..r.bias].to_vec();
        let b = actor.params()[r.bias..r.bias + r.fan_out].to_vec();
        layers.push((
            Array2::from_shape_vec((r.fan_out, r.fan_in), w)
                .expect("shape")
                .into_pyarray(py),
            b.into_pyarray(py),
        ));
    }
    Ok((layers, meta))
}

#[pymodule]
fn _skycover(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("VALUE_NAMES", VALUE_NAMES.to_vec())?;
    m.add_class::<Scenario>()?;
    m.add_class::<SwarmCore>()?;
    m.add_class::<VecSwarmCore>()?;
    m.add_class::<Planner>()?;
    m.add_class::<Belief>()?;
    m.add_function(wrap_pyfunction!(bundled_names, m)?)?;
    m.add_function(wrap_pyfunction!(planner_names, m)?)?;
    m.add_function(wrap_pyfunction!(plan_json, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate_json, m)?)?;
    m.add_function(wrap_pyfunction!(rollout, m)?)?;
    m.add_function(wrap_pyfunction!(agent_obs_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(save_policy, m)?)?;
    m.add_function(wrap_pyfunction!(load_policy, m)?)?;
    Ok(())
}
