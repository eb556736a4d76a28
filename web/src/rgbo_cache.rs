//! A worker's RGBO volumes, kept by key: Levoy's intermediate volume is rebuilt only when its
//! [`RgboKey`] (transfer function, resolved shader, step, threshold, precision) changes.
//!
//! Two entries at most, and only while they fit a byte budget: coarse frames while dragging (a
//! larger step) and the full frame at rest (the frame's step) alternate, and each keeps its
//! volume. The newest entry is always kept, whatever its size.

use voxcast_core::{RgboKey, RgboVolume};

/// Entries kept at most.
pub const ENTRIES: usize = 2;
/// Bytes of RGBO storage a worker keeps beyond its newest entry.
pub const BUDGET_BYTES: usize = 128 << 20;

/// RGBO volumes by key, most recently used first.
#[derive(Debug)]
pub struct RgboCache {
    entries: Vec<RgboVolume>,
    budget: usize,
}

impl Default for RgboCache {
    fn default() -> Self {
        Self::with_budget(BUDGET_BYTES)
    }
}

/// What [`RgboCache::get_or_build`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Built {
    pub seconds: f64,
    pub voxels_classified: u64,
    pub voxels_shaded: u64,
}

impl RgboCache {
    /// A cache keeping older entries only while they sum to at most `budget` bytes.
    #[must_use]
    pub fn with_budget(budget: usize) -> Self {
        Self { entries: Vec::new(), budget }
    }

    /// The volume for `key`, built by `build` when no entry has that key (and then `Some` of what
    /// the build cost).
    pub fn get_or_build(&mut self, key: &RgboKey, build: impl FnOnce() -> RgboVolume) -> (&RgboVolume, Option<Built>) {
        let built = match self.entries.iter().position(|r| r.key == *key) {
            Some(i) => {
                let hit = self.entries.remove(i);
                self.entries.insert(0, hit);
                None
            }
            None => {
                // Make room first: the old volumes are freed before the new one is allocated.
                self.keep_older(0);
                let rgbo = build();
                let built = Built {
                    seconds: rgbo.build_seconds,
                    voxels_classified: rgbo.voxels_classified,
                    voxels_shaded: rgbo.voxels_shaded,
                };
                self.entries.insert(0, rgbo);
                self.keep_older(1);
                Some(built)
            }
        };
        (&self.entries[0], built)
    }

    /// Drops every entry (a new volume, or a pipeline that needs none).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Entries held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Keeps, from index `from` on, at most `ENTRIES - 1` entries whose bytes sum to at most
    /// the budget (newest first); entries before `from` stay.
    fn keep_older(&mut self, from: usize) {
        let mut bytes = 0;
        let mut keep = from;
        for r in &self.entries[from.min(self.entries.len())..] {
            bytes += r.byte_size();
            if keep - from == ENTRIES - 1 || bytes > self.budget {
                break;
            }
            keep += 1;
        }
        self.entries.truncate(keep.min(self.entries.len()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::procedural::head_phantom;
    use voxcast_core::{OrbitCamera, Prepared, RenderSettings, system_clock};

    fn build_count(cache: &mut RgboCache, step: f32) -> bool {
        let volume = head_phantom([12, 12, 6]);
        let tf = voxcast_core::Preset::HeadPhantom.transfer_function();
        let settings = RenderSettings { width: 4, height: 4, step, parallel: false, ..RenderSettings::default() };
        let p = Prepared::new(&volume, &tf, &OrbitCamera::default(), &settings).unwrap();
        let (rgbo, built) = cache.get_or_build(&p.rgbo_key(), || p.build_rgbo(system_clock));
        assert_eq!(rgbo.key, p.rgbo_key());
        built.is_some()
    }

    #[test]
    fn two_keys_alternate_without_rebuilding_and_a_third_evicts_the_oldest() {
        let mut cache = RgboCache::default();
        assert!(build_count(&mut cache, 0.5));
        assert!(build_count(&mut cache, 1.0));
        assert!(!build_count(&mut cache, 0.5));
        assert!(!build_count(&mut cache, 1.0));
        assert_eq!(cache.len(), 2);
        assert!(build_count(&mut cache, 2.0)); // evicts 0.5, the least recently used
        assert!(!build_count(&mut cache, 1.0));
        assert!(build_count(&mut cache, 0.5));
        cache.clear();
        assert!(cache.is_empty());
    }

    #[test]
    fn older_entries_are_kept_only_within_the_byte_budget() {
        // 12 x 12 x 6 voxels of 4 bytes: 3456 bytes an entry.
        let mut cache = RgboCache::with_budget(3000);
        assert!(build_count(&mut cache, 0.5));
        assert!(build_count(&mut cache, 1.0));
        assert_eq!(cache.len(), 1, "the older entry does not fit the budget");
        assert!(build_count(&mut cache, 0.5));
        let mut roomy = RgboCache::with_budget(4000);
        build_count(&mut roomy, 0.5);
        build_count(&mut roomy, 1.0);
        assert_eq!(roomy.len(), 2);
    }
}
