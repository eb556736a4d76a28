//! Time for the frame statistics, without I/O: the caller passes a [`Clock`].

/// Seconds from an arbitrary, fixed origin; monotonic.
pub type Clock = fn() -> f64;

/// The platform's monotonic clock where std has one (not on bare `wasm32-unknown-unknown`, where
/// `Instant::now` would panic and this returns 0: the browser build passes its own clock).
#[must_use]
pub fn system_clock() -> f64 {
    #[cfg(not(target_arch = "wasm32"))]
    {
        use std::sync::OnceLock;
        use std::time::Instant;
        static ORIGIN: OnceLock<Instant> = OnceLock::new();
        ORIGIN.get_or_init(Instant::now).elapsed().as_secs_f64()
    }
    #[cfg(target_arch = "wasm32")]
    {
        0.0
    }
}
