//! Checkpoints as bytes in the safetensors format (the library does no file I/O; callers write
//! the bytes, e.g. temp file + fsync + rename).
//!
//! Two encodings:
//! - **policy** ([`encode_policy`] / [`decode_policy`]): the online actor only, for deployment.
//! - **training state** ([`encode_state`] / [`decode_state`]): everything needed to resume
//!   training bit for bit (actor, critic, both targets, Adam moments and step counts, replay
//!   buffer contents and ring position, both RNG states, step and episode counters, OU noise
//!   state, and the full [`DdpgConfig`]). Resuming from a checkpoint taken between episodes gives
//!   exactly the run that was never interrupted (tested below).
//!
//! # Layout
//! All tensors are little-endian `F32`.
//! - `{net}.{l}.weight`, shape `[out, in]` row-major (PyTorch `nn.Linear` convention,
//!   `y = x W^T + b`), and `{net}.{l}.bias`, shape `[out]`, for layer `l = 0, 1, ..` (consecutive
//!   linear layers; ReLU between them, the output activation after the last). `{net}` is
//!   `actor` in a policy; `actor`, `critic`, `actor_target`, `critic_target` in a state. The
//!   critic's input is `concat(state, action)`.
//! - state only: `actor_adam.m`, `actor_adam.v`, `critic_adam.m`, `critic_adam.v`, shape
//!   `[n_params]`, in the flat order of [`crate::learn::nn`] (per layer: weight row-major, then
//!   bias); `replay.obs` `[len, obs_dim]`, `replay.action` `[len, act_dim]`, `replay.reward`
//!   `[len]`, `replay.next_obs` `[len, obs_dim]`, `replay.terminated` `[len]` (1.0 / 0.0), in
//!   ring-slot order; `noise.ou` `[act_dim]`.
//!
//! Metadata (string to string): the caller's entries (scenario name, N, normalisation, ...) are
//! stored as given; keys starting with `skycover.` are reserved for this module:
//! `skycover.format` (`skycover.policy.v1` / `skycover.ddpg_state.v1`), `skycover.sha256`
//! (the content hash, [`HASH_KEY`], checked on load when present),
//! `skycover.actor.sizes` (e.g. `"3,400,300,1"`), `skycover.actor.output` (`tanh`), and in a
//! state also `skycover.config` (JSON), `skycover.obs_dim`, `skycover.act_dim`,
//! `skycover.total_steps`, `skycover.episodes`, `skycover.actor_adam.t`,
//! `skycover.critic_adam.t`, `skycover.replay.head`, `skycover.rng`, `skycover.env_rng`
//! (ChaCha8 as `seed_hex:stream:word_pos`).
//!
//! The header is written in a fixed order (metadata keys sorted), so the same content gives the
//! same bytes.
//!
//! The DQN and RDPG encodings (`skycover.dqn_policy.v1`, `skycover.dqn_state.v1`,
//! `skycover.rdpg_policy.v1`, `skycover.rdpg_state.v1`) follow the same rules: MLPs as above
//! (`q`, `q_target`; `{net}.head`), an LSTM as one flat tensor `{net}.lstm` in the layout of
//! [`crate::learn::lstm`], Adam moments as `{name}.m` / `{name}.v`.
//!
//! Python: `safetensors.numpy.load(data)` gives the arrays; `safe_open(...).metadata()` the map.

use std::collections::{BTreeMap, HashMap};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use super::ddpg::{Ddpg, DdpgConfig};
use super::dqn::{Dqn, DqnConfig};
use super::finetune::{critic_inputs, FineTuner, SwarmReplay, SwarmTransition};
use super::lstm::Lstm;
use super::nn::{Adam, Mlp, OutputActivation};
use super::rdpg::{Rdpg, RdpgConfig, RecurrentNet, RecurrentPolicy};

/// Format tag of a policy encoding.
pub const POLICY_FORMAT: &str = "skycover.policy.v1";
/// Format tag of a training-state encoding.
pub const STATE_FORMAT: &str = "skycover.ddpg_state.v1";
/// Prefix of the metadata keys this module writes.
pub const RESERVED_PREFIX: &str = "skycover.";

/// Why a checkpoint could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// The safetensors container itself is malformed.
    #[error("safetensors: {0}")]
    Safetensors(String),
    /// A required tensor or metadata entry is absent.
    #[error("missing {0}")]
    Missing(String),
    /// An entry is present but has the wrong format, dtype or shape.
    #[error("malformed {0}")]
    Malformed(String),
    /// The content does not match the recorded content hash.
    #[error("corrupt: {0}")]
    Corrupt(String),
    /// A caller metadata key uses the reserved `skycover.` prefix.
    #[error("metadata key {0:?} uses the reserved prefix \"skycover.\"")]
    ReservedKey(String),
}

fn st_err(e: safetensors::SafeTensorError) -> CheckpointError {
    CheckpointError::Safetensors(e.to_string())
}

/// Tensors being assembled: name -> (shape, little-endian bytes).
#[derive(Default)]
struct Builder {
    tensors: Vec<(String, Vec<usize>, Vec<u8>)>,
    meta: HashMap<String, String>,
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len() * 4);
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out
}

impl Builder {
    fn new(format: &str, user: &BTreeMap<String, String>) -> Result<Self, CheckpointError> {
        let mut b = Builder::default();
        for (k, v) in user {
            if k.starts_with(RESERVED_PREFIX) {
                return Err(CheckpointError::ReservedKey(k.clone()));
            }
            b.meta.insert(k.clone(), v.clone());
        }
        b.meta("format", format.to_string());
        Ok(b)
    }

    fn meta(&mut self, key: &str, value: String) {
        self.meta.insert(format!("{RESERVED_PREFIX}{key}"), value);
    }

    fn tensor(&mut self, name: &str, shape: Vec<usize>, data: &[f32]) {
        debug_assert_eq!(shape.iter().product::<usize>(), data.len());
        self.tensors
            .push((name.to_string(), shape, f32_bytes(data)));
    }

    fn mlp(&mut self, prefix: &str, net: &Mlp) {
        for (l, lr) in net.layer_ranges().iter().enumerate() {
            let p = net.params();
            self.tensor(
                &format!("{prefix}.{l}.weight"),
                vec![lr.fan_out, lr.fan_in],
                &p[lr.weight..lr.bias],
            );
            self.tensor(
                &format!("{prefix}.{l}.bias"),
                vec![lr.fan_out],
                &p[lr.bias..lr.bias + lr.fan_out],
            );
        }
    }

    fn finish(mut self) -> Result<Vec<u8>, CheckpointError> {
        let hash = {
            let tensors = self
                .tensors
                .iter()
                .map(|(n, s, d)| (n.as_str(), s.as_slice(), d.as_slice()));
            content_hash(tensors, &self.meta)
        };
        self.meta.insert(HASH_KEY.to_string(), hash);
        let views = self
            .tensors
            .iter()
            .map(|(n, s, d)| {
                TensorView::new(Dtype::F32, s.clone(), d)
                    .map(|v| (n.clone(), v))
                    .map_err(st_err)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let bytes = safetensors::serialize(views, Some(self.meta)).map_err(st_err)?;
        canonical_header(&bytes)
    }
}

/// Metadata key of the content hash: SHA-256 (hex) over every tensor (name, shape, data, in
/// name order) and every other metadata entry (key and value, in key order), each piece
/// prefixed by its length. It names the content, not the container: a file re-encoded with the
/// same tensors and metadata has the same hash.
pub const HASH_KEY: &str = "skycover.sha256";

/// The content hash of tensors `(name, shape, little-endian data)` and metadata (the
/// [`HASH_KEY`] entry itself left out).
fn content_hash<'a>(
    tensors: impl Iterator<Item = (&'a str, &'a [usize], &'a [u8])>,
    meta: &HashMap<String, String>,
) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let mut piece = |b: &[u8]| {
        h.update((b.len() as u64).to_le_bytes());
        h.update(b);
    };
    let mut tensors: Vec<_> = tensors.collect();
    tensors.sort_by(|a, b| a.0.cmp(b.0));
    piece(b"tensors");
    for (name, shape, data) in tensors {
        piece(name.as_bytes());
        let dims: Vec<u8> = shape
            .iter()
            .flat_map(|d| (*d as u64).to_le_bytes())
            .collect();
        piece(&dims);
        piece(data);
    }
    piece(b"metadata");
    let sorted: BTreeMap<&String, &String> = meta.iter().filter(|(k, _)| *k != HASH_KEY).collect();
    for (k, v) in sorted {
        piece(k.as_bytes());
        piece(v.as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// `bytes` (a safetensors container) with its JSON header rewritten in a fixed order
/// (`__metadata__` first with its keys sorted, then the tensors in data order), so the same
/// content always gives the same bytes; safetensors writes the metadata in hash-map order.
fn canonical_header(bytes: &[u8]) -> Result<Vec<u8>, CheckpointError> {
    let (header_len, md) = SafeTensors::read_metadata(bytes).map_err(st_err)?;
    let data = &bytes[8 + header_len..];
    let mut json = String::from("{");
    let q = |s: &str| serde_json::to_string(s).expect("a string serialises");
    if let Some(meta) = md.metadata() {
        json.push_str("\"__metadata__\":{");
        let sorted: BTreeMap<&String, &String> = meta.iter().collect();
        let entries: Vec<String> = sorted
            .iter()
            .map(|(k, v)| format!("{}:{}", q(k), q(v)))
            .collect();
        json.push_str(&entries.join(","));
        json.push('}');
    }
    let mut tensors: Vec<_> = md.tensors().into_iter().collect();
    tensors.sort_by_key(|(_, info)| info.data_offsets);
    for (name, info) in tensors {
        if json.len() > 1 {
            json.push(',');
        }
        let shape: Vec<String> = info.shape.iter().map(|d| d.to_string()).collect();
        json.push_str(&format!(
            "{}:{{\"dtype\":\"{:?}\",\"shape\":[{}],\"data_offsets\":[{},{}]}}",
            q(&name),
            info.dtype,
            shape.join(","),
            info.data_offsets.0,
            info.data_offsets.1
        ));
    }
    json.push('}');
    let mut header = json.into_bytes();
    header.resize(header.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + header.len() + data.len());
    out.extend_from_slice(&(header.len() as u64).to_le_bytes());
    out.extend_from_slice(&header);
    out.extend_from_slice(data);
    // What we wrote must read back as the same container.
    SafeTensors::deserialize(&out).map_err(st_err)?;
    Ok(out)
}

/// Whether `bytes` carry a content hash ([`HASH_KEY`]); files written before hashes were
/// added (the bundled policies among them) do not, and load unchecked.
pub fn has_content_hash(bytes: &[u8]) -> bool {
    SafeTensors::read_metadata(bytes)
        .ok()
        .and_then(|(_, md)| md.metadata().as_ref().map(|m| m.contains_key(HASH_KEY)))
        .unwrap_or(false)
}

/// A parsed container: tensors plus metadata.
struct Reader<'a> {
    st: SafeTensors<'a>,
    meta: HashMap<String, String>,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8], format: &str) -> Result<Self, CheckpointError> {
        let (_, md) = SafeTensors::read_metadata(bytes).map_err(st_err)?;
        let meta = md.metadata().clone().unwrap_or_default();
        let st = SafeTensors::deserialize(bytes).map_err(st_err)?;
        if let Some(expected) = meta.get(HASH_KEY) {
            let names = st.names();
            let views: Vec<_> = names
                .iter()
                .map(|n| (&**n, st.tensor(n)))
                .collect::<Vec<_>>();
            let mut parts = Vec::with_capacity(views.len());
            for (n, v) in &views {
                let v = v
                    .as_ref()
                    .map_err(|e| CheckpointError::Safetensors(e.to_string()))?;
                parts.push((*n, v.shape(), v.data()));
            }
            let actual = content_hash(parts.into_iter(), &meta);
            if &actual != expected {
                return Err(CheckpointError::Corrupt(format!(
                    "content hash {actual} differs from the recorded {expected}: the file is damaged or was edited"
                )));
            }
        }
        let r = Reader { st, meta };
        let f = r.meta("format")?;
        if f != format {
            return Err(CheckpointError::Malformed(format!(
                "format {f:?}, expected {format:?}"
            )));
        }
        Ok(r)
    }

    fn meta(&self, key: &str) -> Result<&str, CheckpointError> {
        let k = format!("{RESERVED_PREFIX}{key}");
        self.meta
            .get(&k)
            .map(|s| s.as_str())
            .ok_or(CheckpointError::Missing(format!("metadata {k}")))
    }

    fn meta_parse<T: std::str::FromStr>(&self, key: &str) -> Result<T, CheckpointError> {
        self.meta(key)?
            .parse()
            .map_err(|_| CheckpointError::Malformed(format!("metadata {RESERVED_PREFIX}{key}")))
    }

    fn user_meta(&self) -> BTreeMap<String, String> {
        self.meta
            .iter()
            .filter(|(k, _)| !k.starts_with(RESERVED_PREFIX))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    fn tensor(&self, name: &str, shape: &[usize]) -> Result<Vec<f32>, CheckpointError> {
        let t = self
            .st
            .tensor(name)
            .map_err(|_| CheckpointError::Missing(format!("tensor {name}")))?;
        if t.dtype() != Dtype::F32 || t.shape() != shape {
            return Err(CheckpointError::Malformed(format!(
                "tensor {name}: {:?} {:?}, expected F32 {shape:?}",
                t.dtype(),
                t.shape()
            )));
        }
        Ok(t.data()
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }

    fn mlp_into(&self, prefix: &str, net: &mut Mlp) -> Result<(), CheckpointError> {
        let ranges = net.layer_ranges().to_vec();
        for (l, lr) in ranges.iter().enumerate() {
            let w = self.tensor(&format!("{prefix}.{l}.weight"), &[lr.fan_out, lr.fan_in])?;
            let b = self.tensor(&format!("{prefix}.{l}.bias"), &[lr.fan_out])?;
            let p = net.params_mut();
            p[lr.weight..lr.bias].copy_from_slice(&w);
            p[lr.bias..lr.bias + lr.fan_out].copy_from_slice(&b);
        }
        Ok(())
    }

    fn sizes(&self, key: &str) -> Result<Vec<usize>, CheckpointError> {
        let s = self.meta(key)?;
        let v: Result<Vec<usize>, _> = s.split(',').map(|x| x.trim().parse()).collect();
        match v {
            Ok(v) if v.len() >= 2 && v.iter().all(|&x| x > 0) => Ok(v),
            _ => Err(CheckpointError::Malformed(format!(
                "metadata {key} = {s:?}"
            ))),
        }
    }

    fn rng(&self, key: &str) -> Result<ChaCha8Rng, CheckpointError> {
        let s = self.meta(key)?;
        let bad = || CheckpointError::Malformed(format!("metadata {RESERVED_PREFIX}{key}"));
        let parts: Vec<&str> = s.split(':').collect();
        if parts.len() != 3 || parts[0].len() != 64 {
            return Err(bad());
        }
        let mut seed = [0u8; 32];
        for (i, b) in seed.iter_mut().enumerate() {
            *b = u8::from_str_radix(&parts[0][2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        let stream: u64 = parts[1].parse().map_err(|_| bad())?;
        let pos: u128 = parts[2].parse().map_err(|_| bad())?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

fn sizes_str(s: &[usize]) -> String {
    s.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

fn rng_str(r: &ChaCha8Rng) -> String {
    let hex: String = r.get_seed().iter().map(|b| format!("{b:02x}")).collect();
    format!("{hex}:{}:{}", r.get_stream(), r.get_word_pos())
}

/// Encode the agent's online actor as a policy checkpoint, with the caller's `metadata`.
pub fn encode_policy(
    agent: &Ddpg,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(POLICY_FORMAT, metadata)?;
    write_actor_meta(&mut b, agent.actor());
    b.mlp("actor", agent.actor());
    b.finish()
}

/// Encode an actor network alone as a policy checkpoint (one trained elsewhere and converted,
/// for example), with the caller's `metadata`. [`decode_policy`] reads it back.
pub fn encode_actor(
    actor: &Mlp,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(POLICY_FORMAT, metadata)?;
    write_actor_meta(&mut b, actor);
    b.mlp("actor", actor);
    b.finish()
}

fn write_actor_meta(b: &mut Builder, actor: &Mlp) {
    b.meta("actor.sizes", sizes_str(actor.sizes()));
    b.meta("actor.output", actor.output_activation().name().to_string());
}

fn read_actor_shape(r: &Reader) -> Result<Mlp, CheckpointError> {
    let sizes = r.sizes("actor.sizes")?;
    let out = r.meta("actor.output")?;
    let act = OutputActivation::from_name(out)
        .ok_or_else(|| CheckpointError::Malformed(format!("actor output {out:?}")))?;
    Ok(Mlp::zeros(&sizes, act))
}

/// Decode a policy checkpoint: the actor network and the caller's metadata (reserved keys
/// removed). Evaluate it with [`Mlp::forward`]; actions are in [-1, 1].
pub fn decode_policy(bytes: &[u8]) -> Result<(Mlp, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, POLICY_FORMAT)?;
    let mut actor = read_actor_shape(&r)?;
    r.mlp_into("actor", &mut actor)?;
    Ok((actor, r.user_meta()))
}

/// Encode the complete training state of `agent`, with the caller's `metadata`.
pub fn encode_state(
    agent: &Ddpg,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(STATE_FORMAT, metadata)?;
    write_actor_meta(&mut b, &agent.actor);
    let cfg = serde_json::to_string(&agent.cfg)
        .map_err(|e| CheckpointError::Malformed(format!("config: {e}")))?;
    b.meta("config", cfg);
    b.meta("obs_dim", agent.obs_dim.to_string());
    b.meta("act_dim", agent.act_dim.to_string());
    b.meta("total_steps", agent.total_steps.to_string());
    b.meta("episodes", agent.episodes.to_string());
    b.meta("actor_adam.t", agent.actor_opt.t.to_string());
    b.meta("critic_adam.t", agent.critic_opt.t.to_string());
    b.meta("replay.head", agent.buffer.head.to_string());
    b.meta("rng", rng_str(&agent.rng));
    b.meta("env_rng", rng_str(&agent.env_rng));
    b.mlp("actor", &agent.actor);
    b.mlp("critic", &agent.critic);
    b.mlp("actor_target", &agent.actor_target);
    b.mlp("critic_target", &agent.critic_target);
    for (name, opt) in [
        ("actor_adam", &agent.actor_opt),
        ("critic_adam", &agent.critic_opt),
    ] {
        b.tensor(&format!("{name}.m"), vec![opt.m.len()], &opt.m);
        b.tensor(&format!("{name}.v"), vec![opt.v.len()], &opt.v);
    }
    let rb = &agent.buffer;
    let (n, od, ad) = (rb.len(), agent.obs_dim, agent.act_dim);
    b.tensor("replay.obs", vec![n, od], &rb.obs);
    b.tensor("replay.action", vec![n, ad], &rb.act);
    b.tensor("replay.reward", vec![n], &rb.rew);
    b.tensor("replay.next_obs", vec![n, od], &rb.next_obs);
    b.tensor("replay.terminated", vec![n], &rb.term);
    b.tensor("noise.ou", vec![ad], &agent.ou);
    b.finish()
}

/// Decode a training-state checkpoint into an agent that continues exactly where the encoded one
/// stopped, plus the caller's metadata (reserved keys removed).
pub fn decode_state(bytes: &[u8]) -> Result<(Ddpg, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, STATE_FORMAT)?;
    let cfg: DdpgConfig = serde_json::from_str(r.meta("config")?)
        .map_err(|e| CheckpointError::Malformed(format!("config: {e}")))?;
    cfg.validate()
        .map_err(|e| CheckpointError::Malformed(format!("config: {e}")))?;
    let od: usize = r.meta_parse("obs_dim")?;
    let ad: usize = r.meta_parse("act_dim")?;
    // Fresh agent of the right shapes; every piece of state is overwritten below.
    let mut agent = Ddpg::new(cfg.clone(), od, ad)
        .map_err(|e| CheckpointError::Malformed(format!("config: {e}")))?;
    if agent.actor.sizes() != r.sizes("actor.sizes")?.as_slice() {
        return Err(CheckpointError::Malformed(
            "actor.sizes disagrees with the config".into(),
        ));
    }
    r.mlp_into("actor", &mut agent.actor)?;
    r.mlp_into("critic", &mut agent.critic)?;
    r.mlp_into("actor_target", &mut agent.actor_target)?;
    r.mlp_into("critic_target", &mut agent.critic_target)?;
    let read_adam = |name: &str, n: usize, lr: f32| -> Result<Adam, CheckpointError> {
        let mut a = Adam::new(n, lr);
        a.m = r.tensor(&format!("{name}.m"), &[n])?;
        a.v = r.tensor(&format!("{name}.v"), &[n])?;
        a.t = r.meta_parse(&format!("{name}.t"))?;
        Ok(a)
    };
    agent.actor_opt = read_adam("actor_adam", agent.actor.num_params(), cfg.actor_lr)?;
    agent.critic_opt = read_adam("critic_adam", agent.critic.num_params(), cfg.critic_lr)?;
    let n =
        r.st.tensor("replay.reward")
            .map_err(|_| CheckpointError::Missing("tensor replay.reward".into()))?
            .shape()
            .first()
            .copied()
            .unwrap_or(0);
    if n > cfg.buffer_capacity {
        return Err(CheckpointError::Malformed(
            "replay holds more than its capacity".into(),
        ));
    }
    let rb = &mut agent.buffer;
    rb.obs = r.tensor("replay.obs", &[n, od])?;
    rb.act = r.tensor("replay.action", &[n, ad])?;
    rb.rew = r.tensor("replay.reward", &[n])?;
    rb.next_obs = r.tensor("replay.next_obs", &[n, od])?;
    rb.term = r.tensor("replay.terminated", &[n])?;
    rb.head = r.meta_parse("replay.head")?;
    if rb.head >= cfg.buffer_capacity || (n < cfg.buffer_capacity && rb.head != n) {
        return Err(CheckpointError::Malformed("replay.head".into()));
    }
    agent.ou = r.tensor("noise.ou", &[ad])?;
    agent.total_steps = r.meta_parse("total_steps")?;
    agent.episodes = r.meta_parse("episodes")?;
    agent.rng = r.rng("rng")?;
    agent.env_rng = r.rng("env_rng")?;
    Ok((agent, r.user_meta()))
}

/// Format tag of a DQN policy (the Q network and its action set).
pub const DQN_POLICY_FORMAT: &str = "skycover.dqn_policy.v1";
/// Format tag of a DQN training state.
pub const DQN_STATE_FORMAT: &str = "skycover.dqn_state.v1";
/// Format tag of a recurrent (RDPG) policy.
pub const RDPG_POLICY_FORMAT: &str = "skycover.rdpg_policy.v1";
/// Format tag of an RDPG training state.
pub const RDPG_STATE_FORMAT: &str = "skycover.rdpg_state.v1";

fn json_err(e: serde_json::Error) -> CheckpointError {
    CheckpointError::Malformed(format!("config: {e}"))
}

fn write_adam(b: &mut Builder, name: &str, opt: &Adam) {
    b.tensor(&format!("{name}.m"), vec![opt.m.len()], &opt.m);
    b.tensor(&format!("{name}.v"), vec![opt.v.len()], &opt.v);
    b.meta(&format!("{name}.t"), opt.t.to_string());
}

fn read_adam_into(r: &Reader, name: &str, opt: &mut Adam) -> Result<(), CheckpointError> {
    let n = opt.m.len();
    opt.m = r.tensor(&format!("{name}.m"), &[n])?;
    opt.v = r.tensor(&format!("{name}.v"), &[n])?;
    opt.t = r.meta_parse(&format!("{name}.t"))?;
    Ok(())
}

fn stored_len(r: &Reader, name: &str, capacity: usize) -> Result<usize, CheckpointError> {
    let n =
        r.st.tensor(name)
            .map_err(|_| CheckpointError::Missing(format!("tensor {name}")))?
            .shape()
            .first()
            .copied()
            .unwrap_or(0);
    if n > capacity {
        return Err(CheckpointError::Malformed(
            "replay holds more than its capacity".into(),
        ));
    }
    Ok(n)
}

fn check_head(head: usize, n: usize, capacity: usize) -> Result<(), CheckpointError> {
    if head >= capacity || (n < capacity && head != n) {
        return Err(CheckpointError::Malformed("replay.head".into()));
    }
    Ok(())
}

/// Encode a DQN's online Q network and action set as a policy.
pub fn encode_dqn_policy(
    agent: &Dqn,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(DQN_POLICY_FORMAT, metadata)?;
    b.meta("q.sizes", sizes_str(agent.q.sizes()));
    b.meta(
        "actions",
        serde_json::to_string(&agent.cfg.actions).map_err(json_err)?,
    );
    b.mlp("q", &agent.q);
    b.finish()
}

/// Decode a DQN policy: the Q network, the action vectors (one per output) and the caller's
/// metadata.
#[allow(clippy::type_complexity)]
pub fn decode_dqn_policy(
    bytes: &[u8],
) -> Result<(Mlp, Vec<Vec<f32>>, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, DQN_POLICY_FORMAT)?;
    let mut q = Mlp::zeros(&r.sizes("q.sizes")?, OutputActivation::Identity);
    let actions: Vec<Vec<f32>> = serde_json::from_str(r.meta("actions")?).map_err(json_err)?;
    if actions.len() != q.out_dim() {
        return Err(CheckpointError::Malformed(
            "actions disagree with the Q network's outputs".into(),
        ));
    }
    r.mlp_into("q", &mut q)?;
    Ok((q, actions, r.user_meta()))
}

/// Encode a DQN's complete training state.
pub fn encode_dqn_state(
    agent: &Dqn,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(DQN_STATE_FORMAT, metadata)?;
    b.meta(
        "config",
        serde_json::to_string(&agent.cfg).map_err(json_err)?,
    );
    b.meta("obs_dim", agent.obs_dim.to_string());
    b.meta("total_steps", agent.total_steps.to_string());
    b.meta("episodes", agent.episodes.to_string());
    b.meta("updates", agent.updates.to_string());
    b.meta("replay.head", agent.buffer.head.to_string());
    b.meta("rng", rng_str(&agent.rng));
    b.meta("env_rng", rng_str(&agent.env_rng));
    b.mlp("q", &agent.q);
    b.mlp("q_target", &agent.q_target);
    write_adam(&mut b, "adam", &agent.opt);
    let rb = &agent.buffer;
    let (n, od) = (rb.len(), agent.obs_dim);
    b.tensor("replay.obs", vec![n, od], &rb.obs);
    b.tensor("replay.action", vec![n, 1], &rb.act);
    b.tensor("replay.reward", vec![n], &rb.rew);
    b.tensor("replay.next_obs", vec![n, od], &rb.next_obs);
    b.tensor("replay.terminated", vec![n], &rb.term);
    b.finish()
}

/// Decode a DQN training state into an agent that continues exactly where it stopped.
pub fn decode_dqn_state(bytes: &[u8]) -> Result<(Dqn, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, DQN_STATE_FORMAT)?;
    let cfg: DqnConfig = serde_json::from_str(r.meta("config")?).map_err(json_err)?;
    let od: usize = r.meta_parse("obs_dim")?;
    let mut a = Dqn::new(cfg.clone(), od).map_err(CheckpointError::Malformed)?;
    r.mlp_into("q", &mut a.q)?;
    r.mlp_into("q_target", &mut a.q_target)?;
    read_adam_into(&r, "adam", &mut a.opt)?;
    let n = stored_len(&r, "replay.reward", cfg.buffer_capacity)?;
    let rb = &mut a.buffer;
    rb.obs = r.tensor("replay.obs", &[n, od])?;
    rb.act = r.tensor("replay.action", &[n, 1])?;
    rb.rew = r.tensor("replay.reward", &[n])?;
    rb.next_obs = r.tensor("replay.next_obs", &[n, od])?;
    rb.term = r.tensor("replay.terminated", &[n])?;
    rb.head = r.meta_parse("replay.head")?;
    check_head(rb.head, n, cfg.buffer_capacity)?;
    a.total_steps = r.meta_parse("total_steps")?;
    a.episodes = r.meta_parse("episodes")?;
    a.updates = r.meta_parse("updates")?;
    a.rng = r.rng("rng")?;
    a.env_rng = r.rng("env_rng")?;
    Ok((a, r.user_meta()))
}

impl Builder {
    fn recurrent(&mut self, prefix: &str, net: &RecurrentNet) {
        let l = &net.lstm;
        self.tensor(&format!("{prefix}.lstm"), vec![l.num_params()], l.params());
        self.mlp(&format!("{prefix}.head"), &net.head);
    }
}

impl Reader<'_> {
    fn recurrent_into(&self, prefix: &str, net: &mut RecurrentNet) -> Result<(), CheckpointError> {
        let n = net.lstm.num_params();
        let p = self.tensor(&format!("{prefix}.lstm"), &[n])?;
        net.lstm.params_mut().copy_from_slice(&p);
        self.mlp_into(&format!("{prefix}.head"), &mut net.head)
    }
}

/// Encode an RDPG agent's actor as a recurrent policy (LSTM, head, window).
pub fn encode_rdpg_policy(
    agent: &Rdpg,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(RDPG_POLICY_FORMAT, metadata)?;
    let p = agent.policy();
    b.meta("obs_dim", p.obs_dim.to_string());
    b.meta("act_dim", p.act_dim.to_string());
    b.meta("window", p.window.to_string());
    b.meta("lstm.hidden", p.net.lstm.hidden().to_string());
    b.meta("head.sizes", sizes_str(p.net.head.sizes()));
    b.recurrent("actor", &p.net);
    b.finish()
}

/// Decode a recurrent policy and the caller's metadata.
pub fn decode_rdpg_policy(
    bytes: &[u8],
) -> Result<(RecurrentPolicy, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, RDPG_POLICY_FORMAT)?;
    let od: usize = r.meta_parse("obs_dim")?;
    let ad: usize = r.meta_parse("act_dim")?;
    let window: usize = r.meta_parse("window")?;
    let h: usize = r.meta_parse("lstm.hidden")?;
    let sizes = r.sizes("head.sizes")?;
    if od == 0 || ad == 0 || h == 0 || window == 0 || sizes[0] != h || sizes[sizes.len() - 1] != ad
    {
        return Err(CheckpointError::Malformed("recurrent policy shapes".into()));
    }
    let mut net = RecurrentNet {
        lstm: Lstm::zeros(od + ad, h),
        head: Mlp::zeros(&sizes, OutputActivation::Tanh),
    };
    r.recurrent_into("actor", &mut net)?;
    Ok((
        RecurrentPolicy {
            net,
            window,
            obs_dim: od,
            act_dim: ad,
        },
        r.user_meta(),
    ))
}

/// Encode an RDPG agent's complete training state.
pub fn encode_rdpg_state(
    agent: &Rdpg,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(RDPG_STATE_FORMAT, metadata)?;
    b.meta(
        "config",
        serde_json::to_string(&agent.cfg).map_err(json_err)?,
    );
    b.meta("obs_dim", agent.obs_dim.to_string());
    b.meta("act_dim", agent.act_dim.to_string());
    b.meta("total_steps", agent.total_steps.to_string());
    b.meta("episodes", agent.episodes.to_string());
    b.meta("replay.head", agent.buffer.head.to_string());
    b.meta("rng", rng_str(&agent.rng));
    b.meta("env_rng", rng_str(&agent.env_rng));
    b.recurrent("actor", &agent.actor);
    b.recurrent("critic", &agent.critic);
    b.recurrent("actor_target", &agent.actor_target);
    b.recurrent("critic_target", &agent.critic_target);
    for (k, name) in [
        "adam.actor_lstm",
        "adam.actor_head",
        "adam.critic_lstm",
        "adam.critic_head",
    ]
    .iter()
    .enumerate()
    {
        write_adam(&mut b, name, &agent.opts[k]);
    }
    let rb = &agent.buffer;
    let (n, od, ad) = (rb.len(), agent.obs_dim, agent.act_dim);
    b.tensor("replay.obs", vec![n, od], &rb.obs);
    b.tensor("replay.prev_action", vec![n, ad], &rb.prev_act);
    b.tensor("replay.action", vec![n, ad], &rb.act);
    b.tensor("replay.reward", vec![n], &rb.rew);
    b.tensor("replay.next_obs", vec![n, od], &rb.next_obs);
    b.tensor("replay.terminated", vec![n], &rb.term);
    // Episode numbers and step indices fit f32 exactly below 2^24.
    let ep: Vec<f32> = rb.episode.iter().map(|&e| e as f32).collect();
    let ix: Vec<f32> = rb.index.iter().map(|&i| i as f32).collect();
    b.tensor("replay.episode", vec![n], &ep);
    b.tensor("replay.index", vec![n], &ix);
    b.finish()
}

/// Decode an RDPG training state into an agent that continues exactly where it stopped.
pub fn decode_rdpg_state(
    bytes: &[u8],
) -> Result<(Rdpg, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, RDPG_STATE_FORMAT)?;
    let cfg: RdpgConfig = serde_json::from_str(r.meta("config")?).map_err(json_err)?;
    let od: usize = r.meta_parse("obs_dim")?;
    let ad: usize = r.meta_parse("act_dim")?;
    let mut a = Rdpg::new(cfg.clone(), od, ad).map_err(CheckpointError::Malformed)?;
    r.recurrent_into("actor", &mut a.actor)?;
    r.recurrent_into("critic", &mut a.critic)?;
    r.recurrent_into("actor_target", &mut a.actor_target)?;
    r.recurrent_into("critic_target", &mut a.critic_target)?;
    for (k, name) in [
        "adam.actor_lstm",
        "adam.actor_head",
        "adam.critic_lstm",
        "adam.critic_head",
    ]
    .iter()
    .enumerate()
    {
        read_adam_into(&r, name, &mut a.opts[k])?;
    }
    let n = stored_len(&r, "replay.reward", cfg.buffer_capacity)?;
    let rb = &mut a.buffer;
    rb.obs = r.tensor("replay.obs", &[n, od])?;
    rb.prev_act = r.tensor("replay.prev_action", &[n, ad])?;
    rb.act = r.tensor("replay.action", &[n, ad])?;
    rb.rew = r.tensor("replay.reward", &[n])?;
    rb.next_obs = r.tensor("replay.next_obs", &[n, od])?;
    rb.term = r.tensor("replay.terminated", &[n])?;
    rb.episode = r
        .tensor("replay.episode", &[n])?
        .iter()
        .map(|&v| v as u64)
        .collect();
    rb.index = r
        .tensor("replay.index", &[n])?
        .iter()
        .map(|&v| v as u32)
        .collect();
    rb.head = r.meta_parse("replay.head")?;
    check_head(rb.head, n, cfg.buffer_capacity)?;
    a.total_steps = r.meta_parse("total_steps")?;
    a.episodes = r.meta_parse("episodes")?;
    a.rng = r.rng("rng")?;
    a.env_rng = r.rng("env_rng")?;
    Ok((a, r.user_meta()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learn::ddpg::{EpisodeStats, NoiseConfig};
    use crate::learn::env::pendulum::Pendulum;
    use crate::learn::nn::Workspace;

    fn cfg(noise: NoiseConfig) -> DdpgConfig {
        DdpgConfig {
            actor_hidden: vec![16, 8],
            critic_hidden: vec![24],
            batch_size: 16,
            buffer_capacity: 500, // smaller than the run: the ring wraps before the checkpoint
            warmup_steps: 150,
            noise,
            seed: 11,
            ..DdpgConfig::default()
        }
    }

    /// Everything observable about an agent's state, bit for bit.
    fn fingerprint(a: &Ddpg) -> Vec<u32> {
        let mut v: Vec<u32> = Vec::new();
        for net in [&a.actor, &a.critic, &a.actor_target, &a.critic_target] {
            v.extend(net.params().iter().map(|x| x.to_bits()));
        }
        for o in [&a.actor_opt, &a.critic_opt] {
            v.extend(o.m.iter().chain(&o.v).map(|x| x.to_bits()));
            v.push(o.t as u32);
        }
        let rb = &a.buffer;
        for s in [&rb.obs, &rb.act, &rb.rew, &rb.next_obs, &rb.term, &a.ou] {
            v.extend(s.iter().map(|x| x.to_bits()));
        }
        v.extend([rb.head as u32, a.total_steps as u32, a.episodes as u32]);
        v
    }

    fn stats_bits(s: &EpisodeStats) -> (u64, u64, u64, u64, usize) {
        (
            s.ret.to_bits(),
            s.mean_critic_loss.to_bits(),
            s.mean_actor_loss.to_bits(),
            s.total_steps,
            s.updates,
        )
    }

    #[test]
    fn learn_checkpoint_resume_is_bit_exact() {
        for noise in [
            NoiseConfig::Gaussian { std: 0.1 },
            NoiseConfig::ou_default(),
        ] {
            let mut env = Pendulum::new();
            // Uninterrupted: 5 episodes (1000 steps).
            let mut a = Ddpg::new(cfg(noise), 3, 1).unwrap();
            let full: Vec<_> = (0..5)
                .map(|_| stats_bits(&a.train_episode(&mut env)))
                .collect();
            // Interrupted after 3 episodes (600 steps, past warm-up, ring wrapped).
            let mut b = Ddpg::new(cfg(noise), 3, 1).unwrap();
            let mut part: Vec<_> = (0..3)
                .map(|_| stats_bits(&b.train_episode(&mut env)))
                .collect();
            let mut meta = BTreeMap::new();
            meta.insert("scenario".to_string(), "pendulum".to_string());
            let bytes = encode_state(&b, &meta).unwrap();
            drop(b);
            let (mut c, m) = decode_state(&bytes).unwrap();
            assert_eq!(m, meta);
            part.extend((0..2).map(|_| stats_bits(&c.train_episode(&mut env))));
            assert_eq!(full, part, "episode stats differ after resume ({noise:?})");
            assert_eq!(
                fingerprint(&a),
                fingerprint(&c),
                "state differs ({noise:?})"
            );
            assert_eq!(a.rng, c.rng);
            assert_eq!(a.env_rng, c.env_rng);
        }
    }

    #[test]
    fn learn_checkpoint_policy_roundtrip_and_layout() {
        let mut env = Pendulum::new();
        let mut a = Ddpg::new(cfg(NoiseConfig::None), 3, 1).unwrap();
        a.train_episode(&mut env);
        let mut meta = BTreeMap::new();
        meta.insert("n_uav".to_string(), "20".to_string());
        let bytes = encode_policy(&a, &meta).unwrap();
        let (actor, m) = decode_policy(&bytes).unwrap();
        assert_eq!(m, meta);
        let obs = [0.3f32, -0.9, 1.7];
        let y = actor.forward(&obs, 1, &mut Workspace::new()).to_vec();
        assert_eq!(y, a.act(&obs));
        // Layout, read back with safetensors directly: [out, in] row-major like PyTorch.
        let st = SafeTensors::deserialize(&bytes).unwrap();
        let mut names = st.names();
        names.sort();
        assert_eq!(
            names,
            [
                "actor.0.bias",
                "actor.0.weight",
                "actor.1.bias",
                "actor.1.weight",
                "actor.2.bias",
                "actor.2.weight"
            ]
        );
        let w0 = st.tensor("actor.0.weight").unwrap();
        assert_eq!(w0.shape(), &[16, 3]);
        // Element [1][2] of W0 is params[1 * 3 + 2].
        let d = w0.data();
        let e = f32::from_le_bytes([d[20], d[21], d[22], d[23]]);
        assert_eq!(e, a.actor.params()[5]);
        assert_eq!(st.tensor("actor.2.weight").unwrap().shape(), &[1, 8]);
    }

    #[test]
    fn learn_checkpoint_rejects_bad_input() {
        let a = Ddpg::new(cfg(NoiseConfig::None), 3, 1).unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("skycover.format".to_string(), "x".to_string());
        assert!(matches!(
            encode_policy(&a, &meta),
            Err(CheckpointError::ReservedKey(_))
        ));
        let policy = encode_policy(&a, &BTreeMap::new()).unwrap();
        // A policy is not a training state, and garbage is not a checkpoint.
        assert!(matches!(
            decode_state(&policy),
            Err(CheckpointError::Malformed(_))
        ));
        assert!(decode_policy(&[1, 2, 3]).is_err());
        let mut cut = policy.clone();
        cut.truncate(policy.len() - 4);
        assert!(decode_policy(&cut).is_err());
    }
}

/// Format of an imitation training state ([`encode_imitation_state`]).
pub const IMITATION_STATE_FORMAT: &str = "skycover.imitation_state.v1";

/// What an imitation run needs to continue: the network, its optimiser and the demonstrations
/// gathered so far (`[rows, in]` inputs, `[rows, out]` targets).
#[derive(Debug, Clone, PartialEq)]
pub struct ImitationState {
    /// The learner.
    pub net: Mlp,
    /// Its optimiser.
    pub adam: Adam,
    /// Inputs of every demonstration, row-major.
    pub inputs: Vec<f32>,
    /// Targets of every demonstration, row-major.
    pub targets: Vec<f32>,
}

/// Encode an imitation training state with the caller's `metadata`.
pub fn encode_imitation_state(
    s: &ImitationState,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(IMITATION_STATE_FORMAT, metadata)?;
    write_imitation(&mut b, s);
    b.finish()
}

/// The tensors of an imitation state: the learner, its Adam and the demonstrations (also the
/// first part of a fine-tuning state).
fn write_imitation(b: &mut Builder, s: &ImitationState) {
    write_actor_meta(b, &s.net);
    b.mlp("actor", &s.net);
    write_adam(b, "adam", &s.adam);
    let rows = s.targets.len() / s.net.out_dim();
    b.tensor("inputs", vec![rows, s.net.in_dim()], &s.inputs);
    b.tensor("targets", vec![rows, s.net.out_dim()], &s.targets);
}

/// Read what [`write_imitation`] wrote.
fn read_imitation(r: &Reader) -> Result<ImitationState, CheckpointError> {
    let mut net = read_actor_shape(r)?;
    r.mlp_into("actor", &mut net)?;
    let mut adam = Adam::new(net.num_params(), 1e-3);
    read_adam_into(r, "adam", &mut adam)?;
    let rows = stored_len(r, "targets", usize::MAX)?;
    let inputs = r.tensor("inputs", &[rows, net.in_dim()])?;
    let targets = r.tensor("targets", &[rows, net.out_dim()])?;
    Ok(ImitationState {
        net,
        adam,
        inputs,
        targets,
    })
}

/// Decode what [`encode_imitation_state`] wrote.
pub fn decode_imitation_state(
    bytes: &[u8],
) -> Result<(ImitationState, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, IMITATION_STATE_FORMAT)?;
    Ok((read_imitation(&r)?, r.user_meta()))
}

/// Format of an imitation state with a fine-tuning stage under way
/// ([`encode_finetune_state`]).
pub const FINETUNE_STATE_FORMAT: &str = "skycover.finetune_state.v1";

/// An imitation run continued by fine-tuning ([`crate::learn::finetune`]): the imitation state
/// (its demonstrations feed the imitation term), the fine-tuner (actor, critic, both targets,
/// both Adams, minibatch RNG), the replay, and the best actor so far.
#[derive(Debug, Clone, PartialEq)]
pub struct FinetuneState {
    /// The imitation stage's state, as it ended.
    pub imitation: ImitationState,
    /// The learner.
    pub tuner: FineTuner,
    /// Whole-swarm transitions.
    pub replay: SwarmReplay,
    /// The actor the run would ship now (its caller's choice, e.g. the best on validation).
    pub best: Mlp,
    /// The exploration RNG of the flights.
    pub flight_rng: ChaCha8Rng,
}

fn write_transitions<'a>(
    b: &mut Builder,
    name: &str,
    ts: impl Iterator<Item = &'a SwarmTransition>,
    od: usize,
    ad: usize,
) {
    let (mut obs, mut act, mut next, mut rew, mut agents) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for t in ts {
        obs.extend_from_slice(&t.obs);
        act.extend_from_slice(&t.act);
        next.extend_from_slice(&t.next_obs);
        rew.push(t.reward);
        agents.push((t.obs.len() / od) as f32);
    }
    let rows = obs.len() / od;
    b.tensor(&format!("{name}.obs"), vec![rows, od], &obs);
    b.tensor(&format!("{name}.action"), vec![rows, ad], &act);
    b.tensor(&format!("{name}.next_obs"), vec![rows, od], &next);
    b.tensor(&format!("{name}.reward"), vec![rew.len()], &rew);
    b.tensor(&format!("{name}.agents"), vec![agents.len()], &agents);
}

fn read_transitions(
    r: &Reader,
    name: &str,
    od: usize,
    ad: usize,
) -> Result<Vec<SwarmTransition>, CheckpointError> {
    let count = stored_len(r, &format!("{name}.reward"), usize::MAX)?;
    let rows = stored_len(r, &format!("{name}.obs"), usize::MAX)?;
    let agents = r.tensor(&format!("{name}.agents"), &[count])?;
    let rew = r.tensor(&format!("{name}.reward"), &[count])?;
    let obs = r.tensor(&format!("{name}.obs"), &[rows, od])?;
    let act = r.tensor(&format!("{name}.action"), &[rows, ad])?;
    let next = r.tensor(&format!("{name}.next_obs"), &[rows, od])?;
    let bad = || CheckpointError::Malformed(format!("{name}.agents"));
    let mut out = Vec::with_capacity(count);
    let mut off = 0usize;
    for (k, &a) in agents.iter().enumerate() {
        if !(a >= 1.0 && a.fract() == 0.0) {
            return Err(bad());
        }
        let n = a as usize;
        if off + n > rows {
            return Err(bad());
        }
        out.push(SwarmTransition {
            obs: obs[off * od..(off + n) * od].to_vec(),
            act: act[off * ad..(off + n) * ad].to_vec(),
            reward: rew[k],
            next_obs: next[off * od..(off + n) * od].to_vec(),
        });
        off += n;
    }
    if off != rows {
        return Err(bad());
    }
    Ok(out)
}

/// Encode a fine-tuning state with the caller's `metadata`.
pub fn encode_finetune_state(
    s: &FinetuneState,
    metadata: &BTreeMap<String, String>,
) -> Result<Vec<u8>, CheckpointError> {
    let mut b = Builder::new(FINETUNE_STATE_FORMAT, metadata)?;
    write_imitation(&mut b, &s.imitation);
    let t = &s.tuner;
    b.meta("critic.sizes", sizes_str(t.critic.sizes()));
    b.mlp("ft_actor", &t.actor);
    b.mlp("ft_actor_target", &t.actor_target);
    b.mlp("critic", &t.critic);
    b.mlp("critic_target", &t.critic_target);
    b.mlp("best", &s.best);
    for (name, opt) in [
        ("ft_actor_adam", &t.actor_adam),
        ("critic_adam", &t.critic_adam),
    ] {
        write_adam(&mut b, name, opt);
        b.meta(&format!("{name}.lr"), opt.lr.to_string());
    }
    b.meta("rng", rng_str(&t.rng));
    b.meta("flight_rng", rng_str(&s.flight_rng));
    b.meta("updates", t.updates.to_string());
    b.meta("replay.capacity_rows", s.replay.capacity_rows.to_string());
    let (od, ad) = (t.actor.in_dim(), t.actor.out_dim());
    write_transitions(&mut b, "replay.demos", s.replay.demos.iter(), od, ad);
    write_transitions(&mut b, "replay.flown", s.replay.flown.iter(), od, ad);
    b.finish()
}

/// Decode what [`encode_finetune_state`] wrote.
pub fn decode_finetune_state(
    bytes: &[u8],
) -> Result<(FinetuneState, BTreeMap<String, String>), CheckpointError> {
    let r = Reader::new(bytes, FINETUNE_STATE_FORMAT)?;
    let imitation = read_imitation(&r)?;
    let net = &imitation.net;
    let critic_sizes = r.sizes("critic.sizes")?;
    let (od, ad) = (net.in_dim(), net.out_dim());
    if critic_sizes.first() != Some(&critic_inputs(od, ad)) || critic_sizes.last() != Some(&1) {
        return Err(CheckpointError::Malformed("critic.sizes".into()));
    }
    let mut actor = net.clone();
    let mut actor_target = net.clone();
    let mut best = net.clone();
    let mut critic = Mlp::zeros(&critic_sizes, OutputActivation::Identity);
    let mut critic_target = critic.clone();
    r.mlp_into("ft_actor", &mut actor)?;
    r.mlp_into("ft_actor_target", &mut actor_target)?;
    r.mlp_into("best", &mut best)?;
    r.mlp_into("critic", &mut critic)?;
    r.mlp_into("critic_target", &mut critic_target)?;
    let mut actor_adam = Adam::new(actor.num_params(), 1e-3);
    let mut critic_adam = Adam::new(critic.num_params(), 1e-3);
    for (name, opt) in [
        ("ft_actor_adam", &mut actor_adam),
        ("critic_adam", &mut critic_adam),
    ] {
        read_adam_into(&r, name, opt)?;
        opt.lr = r.meta_parse(&format!("{name}.lr"))?;
    }
    let mut replay = SwarmReplay::new(od, r.meta_parse("replay.capacity_rows")?);
    replay.demos = read_transitions(&r, "replay.demos", od, ad)?;
    replay.flown = read_transitions(&r, "replay.flown", od, ad)?.into();
    let tuner = FineTuner {
        actor,
        actor_target,
        critic,
        critic_target,
        actor_adam,
        critic_adam,
        rng: r.rng("rng")?,
        updates: r.meta_parse("updates")?,
    };
    Ok((
        FinetuneState {
            imitation,
            tuner,
            replay,
            best,
            flight_rng: r.rng("flight_rng")?,
        },
        r.user_meta(),
    ))
}

/// The format tag of a checkpoint's bytes, if it has one.
pub fn format_of(bytes: &[u8]) -> Option<String> {
    let (_, md) = SafeTensors::read_metadata(bytes).ok()?;
    md.metadata()
        .as_ref()?
        .get(&format!("{RESERVED_PREFIX}format"))
        .cloned()
}

#[cfg(test)]
mod finetune_state_tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn learn_checkpoint_finetune_state_roundtrips_and_refuses_another_format() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (od, ad) = (3, 2);
        let net = Mlp::new(&[od, 5, ad], OutputActivation::Tanh, 1.0, &mut rng);
        let mut tuner = FineTuner::new(net.clone(), &[4], 1e-3, 2e-3, 3);
        let mut replay = SwarmReplay::new(od, 100);
        let t = |n: usize, rng: &mut ChaCha8Rng| SwarmTransition {
            obs: (0..n * od).map(|_| rng.random()).collect(),
            act: (0..n * ad).map(|_| rng.random()).collect(),
            reward: rng.random(),
            next_obs: (0..n * od).map(|_| rng.random()).collect(),
        };
        replay.push_demo(t(2, &mut rng));
        replay.push(t(4, &mut rng));
        replay.push(t(1, &mut rng));
        let cfg = crate::learn::finetune::FinetuneConfig {
            gamma: 0.9,
            tau: 0.1,
            batch: 2,
            demo_batch: 2,
        };
        tuner.update(&replay, &[0.1; 6], &[0.2; 4], 0.5, &cfg, true);
        let s = FinetuneState {
            imitation: ImitationState {
                adam: Adam::new(net.num_params(), 1e-3),
                net: net.clone(),
                inputs: vec![0.1; 6],
                targets: vec![0.2; 4],
            },
            tuner,
            replay,
            best: net,
            flight_rng: ChaCha8Rng::seed_from_u64(77),
        };
        let meta = BTreeMap::from([("k".to_string(), "v".to_string())]);
        let bytes = encode_finetune_state(&s, &meta).unwrap();
        assert_eq!(format_of(&bytes).as_deref(), Some(FINETUNE_STATE_FORMAT));
        let (mut back, m) = decode_finetune_state(&bytes).unwrap();
        // The RNGs come back at the same stream position (their buffers are refilled lazily,
        // so compare what they draw next).
        let mut s = s;
        for (a, b) in [
            (&mut back.tuner.rng, &mut s.tuner.rng),
            (&mut back.flight_rng, &mut s.flight_rng),
        ] {
            let (x, y): ([u64; 4], [u64; 4]) = (a.random(), b.random());
            assert_eq!(x, y);
            *a = b.clone();
        }
        assert_eq!(back, s);
        assert_eq!(m, meta);
        // Another format is refused, not misread.
        let im = encode_imitation_state(&s.imitation, &meta).unwrap();
        assert!(decode_finetune_state(&im).is_err());
    }
}
