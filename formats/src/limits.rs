//! What a parse may cost: the voxel limit and the byte budget, checked against the sizes a header
//! declares before anything is allocated, inflated or decoded.

use crate::convert::ScalarType;
use crate::error::widen;
use crate::{Format, FormatError, Inflation, MAX_VOXELS};

/// The default byte budget of [`Limits`]: 4 GiB on 64-bit targets, 1 GiB on 32-bit ones (wasm32,
/// whose whole address space is 4 GiB).
pub const DEFAULT_MAX_BYTES: u64 = if cfg!(target_pointer_width = "32") { 1 << 30 } else { 4 << 30 };

/// Bounds on what one parse may hold in memory.
///
/// Every parser computes, from the header alone and with overflow-checked arithmetic, the voxel
/// count, the stored bytes (after decompression) and the bytes of the decoded volume (the type
/// policy's worst case: 1 byte a voxel for `uint8`, 2 for `uint16`, 4 for every other type, since
/// `int8` and `int16` become `f32` when a voxel is negative, and any scaled type becomes `f32`).
/// The parse is refused with [`FormatError::TooLarge`] when the count exceeds `max_voxels` or
/// either byte figure exceeds `max_bytes`, before any buffer of that size exists and before
/// decompression starts. A server passes its volume budget here (what is left of
/// `--max-volume-mb`, or a smaller per-upload cap on inflated size).
///
/// Besides, every byte any decompressing path produces is counted against `inflation`, one
/// budget for the whole parse ([`Inflation`]); clones of a `Limits` share that count.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Most voxels in the volume; at most [`MAX_VOXELS`] whatever is set.
    pub max_voxels: u64,
    /// Most bytes of voxel data: the stored (inflated) bytes and the decoded volume, each.
    pub max_bytes: u64,
    /// What all the decompression of this parse may produce together.
    pub inflation: Inflation,
}

/// How the default inflation budget is raised, for its error message.
const DEFAULT_RAISE: &str = "a larger `Limits::inflation` (twice `max_bytes` by default)";

impl Default for Limits {
    /// [`MAX_VOXELS`] voxels, [`DEFAULT_MAX_BYTES`] bytes, an inflation budget of twice that.
    fn default() -> Self {
        Self::with_max_bytes(DEFAULT_MAX_BYTES)
    }
}

/// The sizes a header declares, once they passed [`Limits`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Declared {
    /// Voxels.
    pub count: usize,
    /// Stored bytes of those voxels (`count * ty.size()`).
    pub bytes: usize,
}

impl Limits {
    /// Limits with the default voxel limit, `max_bytes` as the byte budget and twice that as
    /// the inflation budget (pixels plus headers, with room for a second series in a set).
    #[must_use]
    pub fn with_max_bytes(max_bytes: u64) -> Self {
        Self {
            max_voxels: widen(MAX_VOXELS),
            max_bytes,
            inflation: Inflation::new(max_bytes.saturating_mul(2), DEFAULT_RAISE),
        }
    }

    /// The same limits with `inflation` as the inflation budget.
    #[must_use]
    pub fn with_inflation(self, inflation: Inflation) -> Self {
        Self { inflation, ..self }
    }

    fn voxel_limit(&self) -> u64 {
        self.max_voxels.min(widen(MAX_VOXELS))
    }

    /// The voxel count of `dims` (no zero, no overflow, within the voxel limit).
    pub(crate) fn voxels(&self, format: Format, dims: &[u64]) -> Result<usize, FormatError> {
        if dims.contains(&0) {
            return Err(FormatError::inconsistent(format, format!("dims {dims:?} contain a zero")));
        }
        let limit = self.voxel_limit();
        let needed = dims.iter().try_fold(1u64, |n, &d| n.checked_mul(d));
        match needed.filter(|&n| n <= limit).and_then(|n| usize::try_from(n).ok()) {
            Some(n) => Ok(n),
            None => Err(FormatError::TooLarge {
                format,
                dims: dims.to_vec(),
                what: format!("dims {dims:?}"),
                needed,
                limit,
                unit: "voxels",
                limit_name: "voxel limit",
            }),
        }
    }

    /// Voxel count and stored bytes of `dims` voxels of `ty`, refused past the voxel limit or
    /// the byte budget (stored bytes, and decoded bytes in the type policy's worst case).
    pub(crate) fn declare(&self, format: Format, dims: &[u64], ty: ScalarType) -> Result<Declared, FormatError> {
        let count = self.voxels(format, dims)?;
        let n = widen(count);
        let stored = n.checked_mul(widen(ty.size()));
        self.check_bytes(format, dims, || format!("dims {dims:?} of {}", ty.name()), stored)?;
        let decoded = n.checked_mul(worst_decoded_size(ty));
        self.check_bytes(format, dims, || format!("dims {dims:?} decoded from {}", ty.name()), decoded)?;
        let bytes = stored.and_then(|b| usize::try_from(b).ok()).ok_or_else(|| too_many_bytes(format, dims, self))?;
        Ok(Declared { count, bytes })
    }

    /// Refuses `needed` bytes (`None`: overflowed) past the byte budget.
    pub(crate) fn check_bytes(
        &self,
        format: Format,
        dims: &[u64],
        what: impl FnOnce() -> String,
        needed: Option<u64>,
    ) -> Result<(), FormatError> {
        if needed.is_some_and(|n| n <= self.max_bytes) {
            return Ok(());
        }
        Err(FormatError::TooLarge {
            format,
            dims: dims.to_vec(),
            what: what(),
            needed,
            limit: self.max_bytes,
            unit: "bytes",
            limit_name: "volume budget",
        })
    }
}

fn too_many_bytes(format: Format, dims: &[u64], limits: &Limits) -> FormatError {
    FormatError::TooLarge {
        format,
        dims: dims.to_vec(),
        what: format!("dims {dims:?}"),
        needed: None,
        limit: limits.max_bytes,
        unit: "bytes",
        limit_name: "address space of this target",
    }
}

/// Bytes a voxel of `ty` may take once decoded (see the type policy in `convert`).
pub(crate) const fn worst_decoded_size(ty: ScalarType) -> u64 {
    match ty {
        ScalarType::U8 => 1,
        ScalarType::U16 => 2,
        _ => 4,
    }
}
