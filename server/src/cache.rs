//! Levoy's RGBO volumes, cached per (volume content, [`RgboKey`]) and bounded in bytes, so
//! repeated Levoy renders pay T1 once, as the paper's model assumes.
//!
//! The key holds everything the RGBO volume depends on: the transfer function, the resolved
//! shader (material and light, and with a headlight the view direction), the step (opacity
//! correction), the skip threshold and the storage precision. Renders that change only zoom,
//! image size, target, projection or early termination reuse the volume; a new view direction
//! with a headlight does not, because the shading baked into the voxels changes.
//!
//! Least recently used entries are evicted to stay within the byte budget; a volume larger than
//! the whole budget is rendered but not kept. Concurrent requests for the same missing key build
//! it once: the others wait for the first build and then reuse it.

use std::sync::{Arc, Mutex, PoisonError};
use voxcast_core::{RgboKey, RgboPrecision, RgboVolume};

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

/// Counters of the cache, for `/metrics`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CacheStats {
    pub hits: u64,
    pub misses: u64,
    pub evictions: u64,
    pub entries: usize,
    pub bytes: usize,
    pub budget: usize,
}

/// A byte-bounded LRU cache of RGBO volumes.
#[derive(Debug)]
pub struct RgboCache {
    budget: usize,
    inner: Mutex<Inner>,
}

impl RgboCache {
    #[must_use]
    pub fn new(budget_bytes: usize) -> Self {
        Self { budget: budget_bytes, inner: Mutex::default() }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    fn lookup(inner: &mut Inner, volume: u128, key: &RgboKey) -> Option<Arc<RgboVolume>> {
        inner.tick += 1;
        let tick = inner.tick;
        let e = inner.entries.iter_mut().find(|e| e.volume == volume && e.key == *key)?;
        e.last_used = tick;
        Some(e.rgbo.clone())
    }

    /// The cached RGBO volume for `(volume, key)`, or the one `build` makes (then cached).
    /// Returns whether this call built it (paid T1). Blocks while another thread builds the same
    /// key; call it from a blocking thread.
    pub fn get_or_build(
        &self,
        volume: u128,
        key: &RgboKey,
        build: impl FnOnce() -> RgboVolume,
    ) -> (Arc<RgboVolume>, bool) {
        let gate = {
            let mut inner = self.lock();
            if let Some(hit) = Self::lookup(&mut inner, volume, key) {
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
            if let Some(hit) = Self::lookup(&mut inner, volume, key) {
                inner.stats.hits += 1;
                return (hit, false);
            }
            inner.stats.misses += 1;
        }
        let rgbo = Arc::new(build());
        let mut inner = self.lock();
        inner.building.retain(|b| !(b.0 == volume && b.1 == *key));
        self.insert_locked(&mut inner, volume, rgbo.clone());
        (rgbo, true)
    }

    fn insert_locked(&self, inner: &mut Inner, volume: u128, rgbo: Arc<RgboVolume>) {
        let bytes = rgbo.byte_size();
        if bytes > self.budget {
            return;
        }
        while inner.bytes + bytes > self.budget {
            let Some((i, _)) = inner.entries.iter().enumerate().min_by_key(|(_, e)| e.last_used) else { break };
            let e = inner.entries.swap_remove(i);
            inner.bytes -= e.bytes;
            inner.stats.evictions += 1;
        }
        inner.tick += 1;
        let last_used = inner.tick;
        inner.bytes += bytes;
        inner.entries.push(Entry { volume, key: rgbo.key.clone(), rgbo, bytes, last_used });
    }

    /// Refuses (413 naming `pipeline`) a Levoy render whose RGBO volume of `voxels` voxels at
    /// `precision` would exceed the whole cache budget: building it would allocate that much for
    /// one frame, outside any bound. Checked before anything is built.
    pub fn admit(&self, voxels: usize, precision: RgboPrecision) -> Result<(), crate::AppError> {
        let need = voxels.saturating_mul(precision.voxel_bytes());
        if need > self.budget {
            return Err(crate::AppError::too_large(
                "pipeline",
                format!(
                    "Levoy's pipeline needs an RGBO volume of {need} bytes ({voxels} voxels at {} bytes, rgbo={}) for this \
                     volume, more than this server's RGBO budget of {} bytes (--rgbo-cache-mb)",
                    precision.voxel_bytes(),
                    precision.name(),
                    self.budget
                ),
                "pipeline=fused (no intermediate volume), rgbo=u8, or a larger --rgbo-cache-mb",
            ));
        }
        Ok(())
    }

    #[must_use]
    pub fn stats(&self) -> CacheStats {
        let inner = self.lock();
        CacheStats { entries: inner.entries.len(), bytes: inner.bytes, budget: self.budget, ..inner.stats }
    }
}
