//! Inline scenarios prepared once: a sink that posts the same inline scenario every period
//! (the MAVLink bridge through a service does) pays for validating it and computing its metrics
//! grid on the first call only.
//!
//! [`PreparedWorlds`] is a least-recently-used map from a scenario's content key
//! ([`content_key`]: SHA-256 of its canonical JSON, keys sorted, so two spellings of one object
//! share an entry) to the prepared [`World`], bounded in entries and in estimated bytes
//! ([`World::bytes`]). Whether a request is accepted never depends on the cache: a hit is checked
//! against the work budget exactly as the first call was.

use crate::model::World;
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, Mutex};

/// What identifies an inline scenario's content.
pub type ContentKey = [u8; 32];

/// The key of an inline scenario: SHA-256 of its JSON with object keys in sorted order (the
/// order `serde_json::Value` keeps them in) and numbers as serde_json writes them.
pub fn content_key(value: &serde_json::Value) -> ContentKey {
    let mut h = Sha256::new();
    // Writing into the hasher cannot fail.
    let _ = serde_json::to_writer(HashWriter(&mut h), value);
    h.finalize().into()
}

struct HashWriter<'a>(&'a mut Sha256);

impl std::io::Write for HashWriter<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.update(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Prepared inline scenarios, least recently used evicted first.
#[derive(Debug)]
pub struct PreparedWorlds(Mutex<Lru>);

#[derive(Debug)]
struct Lru {
    max_entries: usize,
    byte_budget: usize,
    bytes: usize,
    clock: u64,
    worlds: HashMap<ContentKey, (Arc<World>, u64, usize)>,
    /// Keys by last use, oldest first.
    recency: BTreeMap<u64, ContentKey>,
    hits: u64,
    misses: u64,
}

/// What the cache holds, for `/metrics`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PreparedStats {
    /// Worlds held.
    pub entries: usize,
    /// Their estimated bytes.
    pub bytes: usize,
    /// Lookups that found a world.
    pub hits: u64,
    /// Lookups that did not.
    pub misses: u64,
}

impl PreparedWorlds {
    /// An empty cache of at most `max_entries` worlds and `byte_budget` bytes (0 of either
    /// keeps nothing).
    pub fn new(max_entries: usize, byte_budget: usize) -> Self {
        PreparedWorlds(Mutex::new(Lru {
            max_entries,
            byte_budget,
            bytes: 0,
            clock: 0,
            worlds: HashMap::new(),
            recency: BTreeMap::new(),
            hits: 0,
            misses: 0,
        }))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Lru> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The world prepared from the scenario with this key, marked used.
    pub fn get(&self, key: &ContentKey) -> Option<Arc<World>> {
        let mut lru = self.lock();
        lru.clock += 1;
        let now = lru.clock;
        let Some((world, touched, _)) = lru.worlds.get_mut(key) else {
            lru.misses += 1;
            return None;
        };
        let world = world.clone();
        let old = std::mem::replace(touched, now);
        lru.recency.remove(&old);
        lru.recency.insert(now, *key);
        lru.hits += 1;
        Some(world)
    }

    /// Keep `world`, prepared from the scenario with this key; a world larger than the whole
    /// budget is not kept.
    pub fn insert(&self, key: ContentKey, world: Arc<World>) {
        let bytes = world.bytes();
        let mut lru = self.lock();
        if bytes > lru.byte_budget || lru.max_entries == 0 || lru.worlds.contains_key(&key) {
            return;
        }
        while lru.worlds.len() >= lru.max_entries || lru.bytes + bytes > lru.byte_budget {
            let Some((_, oldest)) = lru.recency.pop_first() else {
                break;
            };
            if let Some((_, _, b)) = lru.worlds.remove(&oldest) {
                lru.bytes -= b;
            }
        }
        lru.clock += 1;
        let now = lru.clock;
        lru.recency.insert(now, key);
        lru.worlds.insert(key, (world, now, bytes));
        lru.bytes += bytes;
    }

    /// Entries, bytes, hits and misses.
    pub fn stats(&self) -> PreparedStats {
        let lru = self.lock();
        PreparedStats {
            entries: lru.worlds.len(),
            bytes: lru.bytes,
            hits: lru.hits,
            misses: lru.misses,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::scenario::Scenario;

    fn world() -> Arc<World> {
        Arc::new(World::new(Scenario::bundled("paper-n20").unwrap()))
    }

    #[test]
    fn the_key_ignores_key_order_and_whitespace_but_not_values() {
        let a: serde_json::Value = serde_json::from_str(r#"{"a": 1, "b": [1.5, 2]}"#).unwrap();
        let b: serde_json::Value = serde_json::from_str(r#"{ "b":[1.5,2],"a":1 }"#).unwrap();
        let c: serde_json::Value = serde_json::from_str(r#"{"a": 1, "b": [1.5, 3]}"#).unwrap();
        assert_eq!(content_key(&a), content_key(&b));
        assert_ne!(content_key(&a), content_key(&c));
        // SHA-256 of the canonical text, computed independently.
        let text = r#"{"a":1,"b":[1.5,2]}"#;
        assert_eq!(content_key(&a), <[u8; 32]>::from(Sha256::digest(text)));
    }

    #[test]
    fn the_least_recently_used_world_goes_first_and_the_bytes_stay_within_budget() {
        let w = world();
        let one = w.bytes();
        // paper-n20: a 100 x 100 grid of f64 densities, at least 80 kB.
        assert!(one >= 80_000, "{one}");
        let cache = PreparedWorlds::new(10, 2 * one + one / 2);
        let (k1, k2, k3) = ([1u8; 32], [2u8; 32], [3u8; 32]);
        cache.insert(k1, w.clone());
        cache.insert(k2, w.clone());
        assert!(
            cache.get(&k1).is_some(),
            "k1 used again: k2 is now the oldest"
        );
        cache.insert(k3, w.clone());
        assert!(cache.get(&k2).is_none());
        assert!(cache.get(&k1).is_some() && cache.get(&k3).is_some());
        let s = cache.stats();
        assert_eq!((s.entries, s.bytes, s.hits, s.misses), (2, 2 * one, 3, 1));

        let small = PreparedWorlds::new(1, usize::MAX);
        small.insert(k1, w.clone());
        small.insert(k2, w.clone());
        assert_eq!(small.stats().entries, 1);
        assert!(small.get(&k2).is_some());
        let tiny = PreparedWorlds::new(10, one - 1);
        tiny.insert(k1, w);
        assert_eq!(
            tiny.stats().entries,
            0,
            "a world over the whole budget is not kept"
        );
    }
}
