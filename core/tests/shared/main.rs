//! The core's shared tests: one body per test, run natively (`cargo test`) and on wasm32 under
//! Node and headless Chromium (wasm-bindgen-test), through the `both!` macro.

/// Declares test functions that run natively as `#[test]` and on wasm32 as `#[wasm_bindgen_test]`.
macro_rules! both {
    ($(fn $name:ident() $body:block)*) => {$(
        #[cfg_attr(not(target_arch = "wasm32"), test)]
        #[cfg_attr(target_arch = "wasm32", wasm_bindgen_test::wasm_bindgen_test)]
        fn $name() $body
    )*};
}

mod absolute;
mod batch;
mod borders;
mod camera;
mod common;
mod composite;
mod counters;
mod crop;
mod empty_space;
mod modes;
mod orientation;
mod passes;
mod pick;
mod pipelines;
mod prefilter;
mod presets;
mod procedural;
mod quality;
mod quality_probe;
mod reconstruction;
mod sampling;
mod shading;
mod slice;
mod stability;
mod volume;
