//! `quality=auto`'s scene features, kept per (volume identity, transfer function): measuring them
//! is a pass over up to 2^21 voxels, and they depend on nothing else, so orbiting, zooming or
//! changing the budget reuses them. The server keeps [`CAPACITY`] of them for all its volumes, a
//! viewer's session one for its volume ([`FeatureCache::with_capacity`]).

use crate::mru::Mru;
use voxcast_core::quality::SceneFeatures;
use voxcast_core::{TransferFunction, Volume};

/// Entries a server keeps (each is a few dozen bytes plus its transfer function's text).
pub const CAPACITY: usize = 64;

/// The features by (volume identity, transfer function as JSON).
#[derive(Debug)]
pub struct FeatureCache(Mru<(u128, String), SceneFeatures>);

/// [`CAPACITY`] entries.
impl Default for FeatureCache {
    fn default() -> Self {
        Self::with_capacity(CAPACITY)
    }
}

impl FeatureCache {
    /// A cache of at most `capacity` entries (at least one).
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        Self(Mru::with_capacity(capacity))
    }

    /// The features of `volume` (identity `hash`, such as a content hash) under `tf`, and
    /// whether they were cached.
    /// Measuring runs outside the lock, so concurrent requests never wait on each other's pass.
    pub fn get_or_measure(&self, hash: u128, volume: &Volume, tf: &TransferFunction) -> (SceneFeatures, bool) {
        let key = (hash, serde_json::to_string(tf).unwrap_or_default());
        if let Some(found) = self.0.get(&key) {
            return (found, true);
        }
        let features = SceneFeatures::measure(volume, tf);
        self.0.insert(key, features);
        (features, false)
    }

    /// Entries held.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use voxcast_core::Preset;
    use voxcast_core::procedural::head_phantom;

    #[test]
    fn measures_once_per_volume_and_transfer_function_and_evicts_the_oldest() {
        let cache = FeatureCache::default();
        let volume = head_phantom([16, 16, 8]);
        let (skin, bone) = (Preset::CtSkin.transfer_function(), Preset::CtBone.transfer_function());
        let (first, cached) = cache.get_or_measure(1, &volume, &skin);
        assert!(!cached);
        assert_eq!(first, SceneFeatures::measure(&volume, &skin));
        assert_eq!(cache.get_or_measure(1, &volume, &skin), (first, true));
        assert!(!cache.get_or_measure(1, &volume, &bone).1, "another transfer function");
        assert!(!cache.get_or_measure(2, &volume, &skin).1, "another volume");
        for hash in 10..10 + CAPACITY as u128 {
            cache.get_or_measure(hash, &volume, &skin);
        }
        assert_eq!(cache.len(), CAPACITY);
        assert!(!cache.get_or_measure(1, &volume, &skin).1, "the oldest entries went first");
        // A viewer's session keeps the last one.
        let one = FeatureCache::with_capacity(1);
        assert!(!one.get_or_measure(0, &volume, &skin).1 && one.get_or_measure(0, &volume, &skin).1);
        assert!(!one.get_or_measure(0, &volume, &bone).1 && !one.get_or_measure(0, &volume, &skin).1);
        assert_eq!(one.len(), 1);
    }
}
