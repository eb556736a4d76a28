//! Levoy's RGBO volumes, kept by (volume, [`RgboKey`]) within a byte budget, so that frames that
//! share a key pay T1 once, as the paper's model assumes: the server's requests and a viewer
//! worker's bands use this one type, with their own [`RgboPolicy`].
//!
//! The key holds everything the RGBO volume depends on: the transfer function, the resolved
//! shader (material and light, and with a headlight the view direction), the step (opacity
//! correction), the skip threshold and the storage precision. Frames that change only zoom,
//! image size, target, projection or early termination reuse the volume; a new view direction
//! with a headlight does not, because the shading baked into the voxels changes.
//!
//! Least recently used entries are evicted to keep the policy: at most
//! [`RgboPolicy::max_entries`], and their bytes within [`RgboPolicy::budget_bytes`] (all of them,
//! or all but the newest with [`RgboPolicy::keep_newest`]). On a miss, what the new entry will
//! evict anyway is evicted before it is built, so old volumes are freed before a new one is
//! allocated. Concurrent requests for the same missing key build it once: the others wait for
//! the first build and then reuse it.

use std::sync::{Arc, Mutex, PoisonError};
use voxcast_core::{RgboKey, RgboVolume};

/// How an [`RgboCache`] keeps its entries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RgboPolicy {
    /// Bytes of RGBO storage the entries may hold (see [`RgboPolicy::keep_newest`]).
    pub budget_bytes: usize,
    /// Entries kept at most.
    pub max_entries: usize,
    /// Keep the newest entry whatever its size, the budget bounding the others (a viewer's
    /// worker renders the frame's next band with it); else a volume larger than the whole
    /// budget is rendered but not kept.
    pub keep_newest: bool,
}

impl RgboPolicy {
    /// A viewer worker's: the newest entry and one older one within 128 MiB. Coarse frames while
    /// dragging (a larger step) and the full frame at rest (the frame's step) alternate, and each
    /// keeps its volume.
    pub const WORKER: Self = Self { budget_bytes: 128 << 20, max_entries: 2, keep_newest: true };

    /// A server's: as many entries as fit `budget_bytes` together.
    #[must_use]
    pub const fn shared(budget_bytes: usize) -> Self {
        Self { budget_bytes, max_entries: usize::MAX, keep_newest: false }
    }
}

#[derive(Debug)]
struct Entry {
    volume: u128,
    key: RgboKey,
    rgbo: Arc<RgboVolume>,
    bytes: usize,
    last_used: u64,
}

#[derive(Debug, Default)]
struct Inner {
    entries: Vec<Entry>,
    /// Builds under way: requests for the same key wait on the lock.
    building: Vec<(u128, RgboKey, Arc<Mutex<()>>)>,
    bytes: usize,
    tick: u64,
    stats: CacheStats,
}

impl Inner {
    fn lookup(&mut self, volume: u128, key: &RgboKey) -> Option<Arc<RgboVolume>> {
        self.tick += 1;
        let tick = self.tick;
        let e = self.entries.iter_mut().find(|e| e.volume == volume && e.key == *key)?;
        e.last_used = tick;
        Some(e.rgbo.clone())
    }

    /// Evicts the least recently used entries (never `keep`) while more than `max` are held or
    /// the bytes counted exceed `budget` (`keep`'s own not counted when `exempt`).
    fn evict(&mut self, max: usize, budget: usize, keep: Option<(u128, &RgboKey)>, exempt: usize) {
        loop {
            let counted = self.bytes - exempt;
            if self.entries.len() <= max && counted <= budget {
                return;
            }
            let victim = self
                .entries
                .iter()
                .enumerate()
                .filter(|(_, e)| keep.is_none_or(|(v, k)| !(e.volume == v && e.key == *k)))
                .min_by_key(|(_, e)| e.last_used)
                .map(|(i, _)| i);
            let Some(i) = victim else { return };
            let e = self.entries.swap_remove(i);
            self.bytes -= e.bytes;
            self.stats.evictions += 1;
        }
    }
}

/// Counters of a cache (the server's `/metrics`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    pub hits: u64,
    pub misses: u64,
    pub evictions: u64,
    pub entries: usize,
    pub bytes: usize,
    pub budget: usize,
}

/// RGBO volumes by volume identity and key, least recently used evicted first.
#[derive(Debug)]
pub struct RgboCache {
    policy: RgboPolicy,
    inner: Mutex<Inner>,
}

impl RgboCache {
    #[must_use]
    pub fn new(policy: RgboPolicy) -> Self {
        Self { policy, inner: Mutex::default() }
    }

    /// The policy it keeps entries by.
    #[must_use]
    pub fn policy(&self) -> RgboPolicy {
        self.policy
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// The cached RGBO volume for `(volume, key)` (`volume`: the identity of the voxels, such as
    /// a content hash), or the one `build` makes (then cached as the policy allows). Returns
    /// whether this call built it (paid T1). Blocks while another thread builds the same key.
    pub fn get_or_build(
        &self,
        volume: u128,
        key: &RgboKey,
        build: impl FnOnce() -> RgboVolume,
    ) -> (Arc<RgboVolume>, bool) {
        let p = self.policy;
        let gate = {
            let mut inner = self.lock();
            if let Some(hit) = inner.lookup(volume, key) {
                inner.stats.hits += 1;
                return (hit, false);
            }
            let found = inner.building.iter().find(|b| b.0 == volume && b.1 == *key).map(|b| b.2.clone());
            found.unwrap_or_else(|| {
                let gate = Arc::new(Mutex::new(()));
                inner.building.push((volume, key.clone(), gate.clone()));
                gate
            })
        };
        let _building = gate.lock().unwrap_or_else(PoisonError::into_inner);
        {
            let mut inner = self.lock();
            if let Some(hit) = inner.lookup(volume, key) {
                inner.stats.hits += 1;
                return (hit, false);
            }
            inner.stats.misses += 1;
            // What the new entry will evict anyway goes first: the others become older entries.
            let older_budget = if p.keep_newest { p.budget_bytes } else { usize::MAX };
            inner.evict(p.max_entries.saturating_sub(1), older_budget, None, 0);
        }
        let rgbo = Arc::new(build());
        let mut inner = self.lock();
        inner.building.retain(|b| !(b.0 == volume && b.1 == *key));
        let bytes = rgbo.byte_size();
        if p.keep_newest || bytes <= p.budget_bytes {
            inner.tick += 1;
            let last_used = inner.tick;
            inner.bytes += bytes;
            inner.entries.push(Entry { volume, key: rgbo.key.clone(), rgbo: rgbo.clone(), bytes, last_used });
            let exempt = if p.keep_newest { bytes } else { 0 };
            inner.evict(p.max_entries, p.budget_bytes, Some((volume, &rgbo.key)), exempt);
        }
        (rgbo, true)
    }

    /// Drops every entry (a viewer worker's new volume, or a frame that needs none).
    pub fn clear(&self) {
        let mut inner = self.lock();
        inner.entries.clear();
        inner.bytes = 0;
    }

    /// Entries held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.lock().entries.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[must_use]
    pub fn stats(&self) -> CacheStats {
        let inner = self.lock();
        CacheStats { entries: inner.entries.len(), bytes: inner.bytes, budget: self.policy.budget_bytes, ..inner.stats }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::procedural::head_phantom;
    use voxcast_core::{OrbitCamera, Prepared, RenderSettings, system_clock};

    /// Whether a frame at `step` of volume `id` built its RGBO volume.
    fn built(cache: &RgboCache, id: u128, step: f32) -> bool {
        let volume = head_phantom([12, 12, 6]);
        let tf = voxcast_core::Preset::HeadPhantom.transfer_function();
        let settings = RenderSettings { width: 4, height: 4, step, parallel: false, ..RenderSettings::default() };
        let p = Prepared::new(&volume, &tf, &OrbitCamera::default(), &settings).unwrap();
        let (rgbo, built) = cache.get_or_build(id, &p.rgbo_key(), || p.build_rgbo(system_clock));
        assert_eq!(rgbo.key, p.rgbo_key());
        built
    }

    // 12 x 12 x 6 voxels of 4 bytes: 3456 bytes an entry.
    const ENTRY: usize = 3456;

    #[test]
    fn a_worker_alternates_two_keys_without_rebuilding_and_a_third_evicts_the_oldest() {
        let cache = RgboCache::new(RgboPolicy::WORKER);
        assert!(built(&cache, 0, 0.5));
        assert!(built(&cache, 0, 1.0));
        assert!(!built(&cache, 0, 0.5));
        assert!(!built(&cache, 0, 1.0));
        assert_eq!(cache.len(), 2);
        assert!(built(&cache, 0, 2.0)); // evicts 0.5, the least recently used
        assert!(!built(&cache, 0, 1.0));
        assert!(built(&cache, 0, 0.5));
        cache.clear();
        assert!(cache.is_empty());
        assert_eq!(cache.stats().bytes, 0);
    }

    #[test]
    fn a_worker_keeps_older_entries_only_within_the_budget_and_its_newest_always() {
        let cache = RgboCache::new(RgboPolicy { budget_bytes: 3000, ..RgboPolicy::WORKER });
        assert!(built(&cache, 0, 0.5));
        assert_eq!(cache.len(), 1, "the newest is kept, larger than the budget");
        assert!(built(&cache, 0, 1.0));
        assert_eq!(cache.len(), 1, "the older entry does not fit the budget");
        assert!(built(&cache, 0, 0.5));
        let roomy = RgboCache::new(RgboPolicy { budget_bytes: 4000, ..RgboPolicy::WORKER });
        built(&roomy, 0, 0.5);
        built(&roomy, 0, 1.0);
        assert_eq!(roomy.len(), 2);
    }

    #[test]
    fn a_shared_cache_keeps_what_fits_its_budget_by_volume_and_key() {
        let cache = RgboCache::new(RgboPolicy::shared(3 * ENTRY));
        for step in [0.5, 1.0, 1.5] {
            assert!(built(&cache, 1, step));
        }
        assert!(!built(&cache, 1, 0.5), "three fit");
        assert!(built(&cache, 2, 0.5), "another volume: another entry, which evicts the oldest (1, 1.0)");
        assert_eq!(cache.len(), 3);
        assert!(!built(&cache, 1, 0.5) && !built(&cache, 1, 1.5));
        assert!(built(&cache, 1, 1.0));
        let s = cache.stats();
        assert_eq!((s.entries, s.bytes, s.budget, s.evictions), (3, 3 * ENTRY, 3 * ENTRY, 2));
        assert_eq!((s.hits, s.misses), (3, 5));
        // A volume larger than the whole budget is built and returned, not kept.
        let small = RgboCache::new(RgboPolicy::shared(ENTRY - 1));
        assert!(built(&small, 1, 0.5) && built(&small, 1, 0.5));
        assert!(small.is_empty());
    }

    #[test]
    fn concurrent_requests_for_one_missing_key_build_it_once() {
        let cache = RgboCache::new(RgboPolicy::shared(1 << 20));
        let builds: Vec<bool> = std::thread::scope(|s| {
            let threads: Vec<_> = (0..4).map(|_| s.spawn(|| built(&cache, 7, 0.5))).collect();
            threads.into_iter().map(|t| t.join().unwrap()).collect()
        });
        assert_eq!(builds.iter().filter(|b| **b).count(), 1, "{builds:?}");
    }
}
