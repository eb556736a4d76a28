//! Whether a volume's values are Hounsfield units, from its histogram: the test behind the
//! inferred modality of [`crate::defaults`] ("CT in HU"), which the presets and windows placed in
//! HU ([`crate::presets`], [`crate::window`]) also ask for.

use crate::histogram::Histogram;

/// Whether the histogram is that of CT in Hounsfield units (the rule in [`crate::defaults`], "CT in
/// HU"); `Err` says why not.
pub fn hounsfield_check(h: &Histogram) -> Result<(), String> {
    let (lo, hi) = h.range();
    if lo > -500.0 {
        return Err(format!("the minimum is {lo}, not at or below -500 HU (air is about -1000 HU)"));
    }
    let air = h.fraction_between(-1100.0, -900.0);
    if air < 0.005 {
        return Err(format!("{:.2} % of the voxels lie in the air band -1100..-900 HU, under 0.5 %", air * 100.0));
    }
    if h.quantile(0.99) <= -200.0 {
        return Err("99 % of the voxels are below -200 HU: no tissue".into());
    }
    if hi > 40000.0 {
        return Err(format!("the maximum {hi} is beyond any CT number"));
    }
    Ok(())
}
