//! Recent plan calls of each client swarm, bounded in memory: a ring of the last
//! `history_len` calls per swarm, at most `max_swarms` swarms, and at most `byte_budget` bytes
//! in all (an estimate of every allocation an entry holds: ids, positions, commands, links,
//! history); the least recently used swarms are evicted first.

use crate::api::{UavCommand, UavState};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap, VecDeque};

/// One plan call, as a dashboard plots it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwarmRecord {
    /// When the call was answered (Unix time, ms).
    pub time_ms: u64,
    /// The planner used.
    pub planner: String,
    /// Coverage of the interest mass by the predicted positions (0-1).
    pub coverage_interest: f64,
    /// Share of UAVs connected to the sink after the move (0-1).
    pub connected_fraction: f64,
    /// Energy of the planned period (J).
    pub energy_j: f64,
    /// Weighted reward of the predicted positions.
    pub reward: f64,
}

/// Most radio links kept per swarm (a dense swarm of N UAVs has up to N (N - 1) / 2; the rest
/// are dropped and [`SwarmView::links_truncated`] says so).
pub const MAX_LINKS: usize = 4096;

/// What a map of the swarm needs from the last call: the scenario's radii and area, the sink,
/// and the connectivity of the reported positions.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SwarmView {
    /// Sensing radius r_s (m).
    pub r_s: f64,
    /// Radio range r_c (m).
    pub r_c: f64,
    /// Area width (m).
    pub width: f64,
    /// Area height (m).
    pub height: f64,
    /// Index of the sink in `last_positions`.
    pub sink: usize,
    /// Per UAV (in `last_positions` order): whether it reaches the sink over radio links.
    pub connected: Vec<bool>,
    /// Radio links (i < j, indices into `last_positions`), at most [`MAX_LINKS`].
    pub links: Vec<(u32, u32)>,
    /// Whether links beyond [`MAX_LINKS`] were dropped.
    pub links_truncated: bool,
    /// The scenario's no-fly zones, at most [`MAX_ZONES`].
    pub no_fly_zones: Vec<crate::model::scenario::NoFlyZone>,
    /// Where the swarm's position tracks put each UAV after the call (missing UAVs included);
    /// empty when the swarm keeps no tracks.
    pub tracks: Vec<TrackView>,
}

/// One UAV's position track as `GET /v1/swarms/{id}/state` shows it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackView {
    /// The UAV's id.
    pub id: String,
    /// Estimated east (m).
    pub x: f64,
    /// Estimated north (m).
    pub y: f64,
    /// The estimate's standard deviation per axis (m).
    pub sd_m: f64,
}

impl TrackView {
    /// The tracks of a swarm's memory after a call (planning order): none when it keeps no
    /// tracks (`position_filter` raw or smoothing) or a track is not finite.
    pub fn of_memory(m: &crate::api::SwarmMemory) -> Vec<TrackView> {
        if m.variances.len() != m.ids.len() {
            return Vec::new();
        }
        m.ids
            .iter()
            .zip(&m.positions)
            .zip(&m.variances)
            .filter(|((_, p), var)| p.x.is_finite() && p.y.is_finite() && var.is_finite())
            .map(|((id, p), var)| TrackView {
                id: id.clone(),
                x: p.x,
                y: p.y,
                sd_m: var.max(0.0).sqrt(),
            })
            .collect()
    }
}

/// Most no-fly zones kept per swarm.
pub const MAX_ZONES: usize = 256;

/// What is kept about one swarm.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmEntry {
    /// The scenario of the last call.
    pub scenario: String,
    /// The most recent calls, oldest first.
    pub history: VecDeque<SwarmRecord>,
    /// The positions reported in the last call.
    pub last_positions: Vec<UavState>,
    /// The commands returned by the last call.
    pub last_commands: Vec<UavCommand>,
    /// Map data of the last call (default when recorded without it).
    pub view: SwarmView,
    /// Calls recorded since the swarm was first seen (or last evicted).
    pub calls: u64,
    /// The swarm as last planned, missing UAVs included (for the next call's missing UAVs).
    pub memory: crate::api::SwarmMemory,
    touched: u64,
    bytes: usize,
}

/// Bytes of bookkeeping per heap allocation (allocator header and rounding), in estimates.
const ALLOC_OVERHEAD: usize = 16;

fn string_bytes(s: &str) -> usize {
    if s.is_empty() {
        0
    } else {
        s.len() + ALLOC_OVERHEAD
    }
}

fn vec_bytes<T>(capacity: usize) -> usize {
    if capacity == 0 {
        0
    } else {
        capacity * std::mem::size_of::<T>() + ALLOC_OVERHEAD
    }
}

impl SwarmEntry {
    /// Estimated bytes this entry and its key hold on the heap.
    fn estimate_bytes(&self, id: &str) -> usize {
        let v = &self.view;
        // The key is held twice (the map and the recency index).
        2 * (string_bytes(id) + std::mem::size_of::<String>())
            + std::mem::size_of::<SwarmEntry>()
            + 64 // the map's and the index's own slots
            + string_bytes(&self.scenario)
            + vec_bytes::<SwarmRecord>(self.history.capacity())
            + self.history.iter().map(|r| string_bytes(&r.planner)).sum::<usize>()
            + vec_bytes::<UavState>(self.last_positions.capacity())
            + self.last_positions.iter().map(|u| string_bytes(&u.id)).sum::<usize>()
            + vec_bytes::<UavCommand>(self.last_commands.capacity())
            + self.last_commands.iter().map(|c| string_bytes(&c.id)).sum::<usize>()
            + vec_bytes::<bool>(v.connected.capacity())
            + vec_bytes::<(u32, u32)>(v.links.capacity())
            + vec_bytes::<crate::model::scenario::NoFlyZone>(v.no_fly_zones.capacity())
            + vec_bytes::<TrackView>(v.tracks.capacity())
            + v.tracks.iter().map(|t| string_bytes(&t.id)).sum::<usize>()
            + memory_bytes(&self.memory)
    }
}

/// Estimated heap bytes of what a swarm's last call leaves for the next (ids, positions,
/// commands, missing counts, the tracks' variances and flags, the field belief).
fn memory_bytes(m: &crate::api::SwarmMemory) -> usize {
    string_bytes(&m.scenario)
        + string_bytes(&m.sink)
        + vec_bytes::<String>(m.ids.capacity())
        + m.ids.iter().map(|id| string_bytes(id)).sum::<usize>()
        + vec_bytes::<crate::model::field::Vec2>(m.positions.capacity())
        + vec_bytes::<crate::model::swarm::Command>(m.commands.capacity())
        + vec_bytes::<u32>(m.missing_calls.capacity())
        + vec_bytes::<f64>(m.variances.capacity())
        + vec_bytes::<bool>(m.rejected.capacity())
        + m.belief.as_ref().map_or(0, |b| b.bytes())
}

/// The swarms' histories.
#[derive(Debug, Clone)]
pub struct SwarmStore {
    swarms: HashMap<String, SwarmEntry>,
    /// Swarm ids by last use (the `touched` clock), oldest first.
    recency: BTreeMap<u64, String>,
    max_swarms: usize,
    history_len: usize,
    byte_budget: usize,
    bytes: usize,
    clock: u64,
    evicted: u64,
}

impl SwarmStore {
    /// An empty store for at most `max_swarms` swarms (at least 1) of `history_len` calls each
    /// (at least 1).
    pub fn new(max_swarms: usize, history_len: usize) -> Self {
        Self::with_byte_budget(max_swarms, history_len, usize::MAX)
    }

    /// [`SwarmStore::new`] that also holds at most `byte_budget` bytes (estimated); the swarm
    /// just recorded is kept even when it alone is larger.
    pub fn with_byte_budget(max_swarms: usize, history_len: usize, byte_budget: usize) -> Self {
        SwarmStore {
            swarms: HashMap::new(),
            recency: BTreeMap::new(),
            max_swarms: max_swarms.max(1),
            history_len: history_len.max(1),
            byte_budget,
            bytes: 0,
            clock: 0,
            evicted: 0,
        }
    }

    fn evict_oldest(&mut self) -> bool {
        let Some((_, id)) = self.recency.pop_first() else {
            return false;
        };
        if let Some(e) = self.swarms.remove(&id) {
            self.bytes -= e.bytes;
            self.evicted += 1;
        }
        true
    }

    /// Record a call; evicts the least recently used swarm when a new one would exceed the cap.
    pub fn record(
        &mut self,
        swarm_id: &str,
        scenario: &str,
        record: SwarmRecord,
        positions: Vec<UavState>,
        commands: Vec<UavCommand>,
    ) {
        self.record_with_view(
            swarm_id,
            scenario,
            record,
            positions,
            commands,
            SwarmView::default(),
        )
    }

    /// [`SwarmStore::record`] with the map data of the call (links beyond [`MAX_LINKS`] are
    /// dropped here, so memory stays bounded).
    pub fn record_with_view(
        &mut self,
        swarm_id: &str,
        scenario: &str,
        record: SwarmRecord,
        positions: Vec<UavState>,
        commands: Vec<UavCommand>,
        mut view: SwarmView,
    ) {
        if view.links.len() > MAX_LINKS {
            view.links.truncate(MAX_LINKS);
            view.links.shrink_to_fit();
            view.links_truncated = true;
        }
        view.no_fly_zones.truncate(MAX_ZONES);
        self.clock += 1;
        if !self.swarms.contains_key(swarm_id) && self.swarms.len() >= self.max_swarms {
            self.evict_oldest();
        }
        let history_len = self.history_len;
        let e = self
            .swarms
            .entry(swarm_id.to_string())
            .or_insert_with(|| SwarmEntry {
                scenario: String::new(),
                history: VecDeque::with_capacity(history_len.min(64)),
                last_positions: Vec::new(),
                last_commands: Vec::new(),
                view: SwarmView::default(),
                calls: 0,
                memory: Default::default(),
                touched: 0,
                bytes: 0,
            });
        if e.history.len() >= history_len {
            e.history.pop_front();
        }
        e.history.push_back(record);
        if e.scenario != scenario {
            e.scenario = scenario.to_string();
        }
        e.last_positions = positions;
        e.last_commands = commands;
        e.view = view;
        e.calls += 1;
        let old_touched = std::mem::replace(&mut e.touched, self.clock);
        let old_bytes = e.bytes;
        e.bytes = e.estimate_bytes(swarm_id);
        self.bytes = self.bytes - old_bytes + e.bytes;
        if old_touched != 0 {
            self.recency.remove(&old_touched);
        }
        self.recency.insert(self.clock, swarm_id.to_string());
        // Over the byte budget: evict the least recently used, never the swarm just recorded.
        while self.bytes > self.byte_budget && self.recency.len() > 1 {
            self.evict_oldest();
        }
    }

    /// Keep the swarm as last planned (after [`SwarmStore::record_with_view`] of the same call).
    pub fn set_memory(&mut self, swarm_id: &str, memory: crate::api::SwarmMemory) {
        if let Some(e) = self.swarms.get_mut(swarm_id) {
            e.memory = memory;
            let new_bytes = e.estimate_bytes(swarm_id);
            let old_bytes = std::mem::replace(&mut e.bytes, new_bytes);
            self.bytes = self.bytes - old_bytes + new_bytes;
        }
        // The memory counts toward the byte budget like the rest of the entry.
        while self.bytes > self.byte_budget && self.recency.len() > 1 {
            self.evict_oldest();
        }
    }

    /// One swarm.
    pub fn get(&self, swarm_id: &str) -> Option<&SwarmEntry> {
        self.swarms.get(swarm_id)
    }

    /// The `k` most recently used swarms, most recent first.
    pub fn recent(&self, k: usize) -> Vec<(&str, &SwarmEntry)> {
        self.recency
            .values()
            .rev()
            .take(k)
            .filter_map(|id| self.swarms.get_key_value(id))
            .map(|(k, e)| (k.as_str(), e))
            .collect()
    }

    /// Number of swarms held.
    pub fn len(&self) -> usize {
        self.swarms.len()
    }

    /// Whether no swarm is held.
    pub fn is_empty(&self) -> bool {
        self.swarms.is_empty()
    }

    /// The cap on swarms.
    pub fn max_swarms(&self) -> usize {
        self.max_swarms
    }

    /// The cap on calls kept per swarm.
    pub fn history_len(&self) -> usize {
        self.history_len
    }

    /// Swarms evicted so far.
    pub fn evicted(&self) -> u64 {
        self.evicted
    }

    /// Estimated bytes held now.
    pub fn bytes(&self) -> usize {
        self.bytes
    }

    /// The cap on bytes held.
    pub fn byte_budget(&self) -> usize {
        self.byte_budget
    }
}
