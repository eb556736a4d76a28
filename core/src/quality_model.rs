//! The shape of `quality::MODEL`: one [`MethodModel`] per reconstruction and the step term they
//! share. Below both `quality` (which evaluates it) and `quality_fit` (the generated constants).

use crate::reconstruction::Reconstruction;
use std::borrow::Cow;

/// The fitted error and cost model of one reconstruction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MethodModel {
    pub reconstruction: Reconstruction,
    /// Floor coefficients (RMSE with channels in `[0, 1]`) of `turning * roughness` and of
    /// `curvature`.
    pub shading: f64,
    pub position: f64,
    /// Largest PSNR over-prediction on the fitted runs (dB): predictions are lowered by it, so a
    /// method the model describes badly is chosen only where it still wins.
    pub margin_db: f64,
    /// Time per sample relative to eq. 6.
    pub cost: f64,
    /// Whether the method leaps empty space (its cost scales with the occupied fraction).
    pub leaps: bool,
}

/// The fitted model: the step term shared by all methods, and one [`MethodModel`] each.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// `ln step_error = ln_b + q ln(slope * step)`.
    pub ln_b: f64,
    pub q: f64,
    /// Smallest and largest step fitted (voxels); [`crate::quality::choose`] never leaves `[min_step, max_step]`.
    pub min_step: f32,
    pub max_step: f32,
    /// One entry per reconstruction fitted; a reconstruction without one is never chosen.
    pub methods: Cow<'static, [MethodModel]>,
}
