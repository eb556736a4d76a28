//! Counters for `GET /metrics`, in the Prometheus text exposition format (version 0.0.4).

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::{Mutex, PoisonError};
use voxcast_core::{Pipeline, RenderStats};
use voxcast_request::CacheStats;

/// Upper bounds (seconds) of the render-time histogram buckets.
pub const BUCKETS: [f64; 14] = [0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0];

#[derive(Debug, Default, Clone)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    count: u64,
    sum: f64,
}

#[derive(Debug, Default, Clone, Copy)]
struct Work {
    renders: u64,
    samples: u64,
    samples_skipped: u64,
    samples_leapt: u64,
    samples_shaded: u64,
    rays: u64,
    rgbo_builds: u64,
    rgbo_build_seconds: f64,
}

/// Reads one counter of a pipeline's [`Work`], formatted.
type WorkValue = fn(&Work) -> String;

#[derive(Debug, Default)]
struct Inner {
    /// (route, method, status) -> count.
    requests: BTreeMap<(String, String, u16), u64>,
    render_seconds: BTreeMap<&'static str, Histogram>,
    work: BTreeMap<&'static str, Work>,
    rejected: BTreeMap<&'static str, u64>,
    cancelled: BTreeMap<&'static str, u64>,
    downloads: BTreeMap<&'static str, u64>,
    uploads: BTreeMap<&'static str, u64>,
}

/// What the service counts.
#[derive(Debug, Default)]
pub struct Metrics {
    inner: Mutex<Inner>,
}

/// Gauges read at scrape time.
#[derive(Debug, Clone, Copy)]
pub struct Gauges {
    pub renders_running: usize,
    pub renders_waiting: usize,
    pub render_slots: usize,
    pub volumes: usize,
    pub volume_bytes: usize,
    /// Bytes of the volumes' caches (macrocell ranges, B-spline coefficients).
    pub volume_cache_bytes: usize,
    pub cache: CacheStats,
    pub uptime_seconds: f64,
}

impl Metrics {
    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// One answered request; `route` is the matched route pattern (bounded cardinality).
    pub fn request(&self, route: &str, method: &str, status: u16) {
        *self.lock().requests.entry((route.to_owned(), method.to_owned(), status)).or_default() += 1;
    }

    /// The wall time of one render that ran (T1 included), whether it finished, was cancelled or
    /// ended past its deadline.
    pub fn render_seconds(&self, pipeline: Pipeline, seconds: f64) {
        let mut inner = self.lock();
        let h = inner.render_seconds.entry(pipeline.name()).or_default();
        for (c, le) in h.counts.iter_mut().zip(BUCKETS) {
            if seconds <= le {
                *c += 1;
            }
        }
        h.count += 1;
        h.sum += seconds;
    }

    /// A render stopped before its end: `deadline`, `client_gone` or `shutdown`.
    pub fn cancelled(&self, reason: &'static str) {
        *self.lock().cancelled.entry(reason).or_default() += 1;
    }

    /// A volume download: `served` or `refused` (no download place).
    pub fn download(&self, outcome: &'static str) {
        *self.lock().downloads.entry(outcome).or_default() += 1;
    }

    /// The counters of one finished render (its time goes to [`Metrics::render_seconds`]).
    pub fn render(&self, pipeline: Pipeline, stats: &RenderStats) {
        let mut inner = self.lock();
        let w = inner.work.entry(pipeline.name()).or_default();
        w.renders += 1;
        w.samples += stats.samples;
        w.samples_skipped += stats.samples_skipped;
        w.samples_leapt += stats.samples_leapt;
        w.samples_shaded += stats.samples_shaded;
        w.rays += stats.rays;
        if stats.rgbo_built {
            w.rgbo_builds += 1;
            w.rgbo_build_seconds += stats.rgbo_build_seconds;
        }
    }

    /// A render refused: `overloaded` (no slot or queue place) or `deadline` (took too long).
    pub fn rejected(&self, reason: &'static str) {
        *self.lock().rejected.entry(reason).or_default() += 1;
    }

    /// An upload: `accepted` or `rejected`.
    pub fn upload(&self, outcome: &'static str) {
        *self.lock().uploads.entry(outcome).or_default() += 1;
    }

    /// The exposition text.
    #[must_use]
    pub fn render_text(&self, g: &Gauges) -> String {
        let inner = self.lock();
        let mut out = String::new();
        let family = |out: &mut String, name: &str, kind: &str, help: &str| {
            let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
        };
        family(
            &mut out,
            "voxcast_http_requests_total",
            "counter",
            "HTTP requests answered, by route pattern, method and status.",
        );
        for ((route, method, status), n) in &inner.requests {
            let _ = writeln!(
                out,
                "voxcast_http_requests_total{{route=\"{}\",method=\"{}\",status=\"{status}\"}} {n}",
                escape(route),
                escape(method)
            );
        }
        let mut errors: BTreeMap<(&str, &str), u64> = BTreeMap::new();
        for ((route, _, status), n) in &inner.requests {
            if *status >= 400 {
                *errors.entry((route, if *status >= 500 { "5xx" } else { "4xx" })).or_default() += n;
            }
        }
        family(&mut out, "voxcast_http_errors_total", "counter", "HTTP error responses (4xx and 5xx), by route.");
        for ((route, class), n) in &errors {
            let _ = writeln!(out, "voxcast_http_errors_total{{route=\"{}\",class=\"{class}\"}} {n}", escape(route));
        }

        family(
            &mut out,
            "voxcast_render_seconds",
            "histogram",
            "Wall time of renders that ran (RGBO build included; cancelled and late ones too), by pipeline.",
        );
        for (pipeline, h) in &inner.render_seconds {
            for (c, le) in h.counts.iter().zip(BUCKETS) {
                let _ = writeln!(out, "voxcast_render_seconds_bucket{{pipeline=\"{pipeline}\",le=\"{le}\"}} {c}");
            }
            let _ = writeln!(out, "voxcast_render_seconds_bucket{{pipeline=\"{pipeline}\",le=\"+Inf\"}} {}", h.count);
            let _ = writeln!(out, "voxcast_render_seconds_sum{{pipeline=\"{pipeline}\"}} {}", h.sum);
            let _ = writeln!(out, "voxcast_render_seconds_count{{pipeline=\"{pipeline}\"}} {}", h.count);
        }
        let counters: [(&str, &str, WorkValue); 7] = [
            ("voxcast_samples_total", "Samples taken along rays, by pipeline.", |w| w.samples.to_string()),
            ("voxcast_samples_skipped_total", "Samples skipped as transparent (section 3.2).", |w| {
                w.samples_skipped.to_string()
            }),
            ("voxcast_samples_leapt_total", "Sample positions leapt over in empty macrocells.", |w| {
                w.samples_leapt.to_string()
            }),
            ("voxcast_samples_shaded_total", "Samples shaded (fused pipeline).", |w| w.samples_shaded.to_string()),
            ("voxcast_rays_total", "Rays that met a volume.", |w| w.rays.to_string()),
            ("voxcast_rgbo_builds_total", "RGBO volumes built (T1 paid), Levoy's pipeline.", |w| {
                w.rgbo_builds.to_string()
            }),
            ("voxcast_rgbo_build_seconds_total", "Seconds spent building RGBO volumes (T1).", |w| {
                w.rgbo_build_seconds.to_string()
            }),
        ];
        for (name, help, get) in counters {
            family(&mut out, name, "counter", help);
            for (pipeline, w) in &inner.work {
                let _ = writeln!(out, "{name}{{pipeline=\"{pipeline}\"}} {}", get(w));
            }
        }
        family(
            &mut out,
            "voxcast_renders_rejected_total",
            "counter",
            "Renders refused: overloaded, deadline, predicted past the deadline at admission, or late behind slower renders.",
        );
        for reason in ["overloaded", "deadline", "predicted", "late"] {
            let n = inner.rejected.get(reason).copied().unwrap_or(0);
            let _ = writeln!(out, "voxcast_renders_rejected_total{{reason=\"{reason}\"}} {n}");
        }
        family(
            &mut out,
            "voxcast_renders_cancelled_total",
            "counter",
            "Renders stopped before their end: deadline passed, late behind slower renders, client gone, or shutdown.",
        );
        for reason in crate::fair::CancelReason::ALL.map(crate::fair::CancelReason::name) {
            let n = inner.cancelled.get(reason).copied().unwrap_or(0);
            let _ = writeln!(out, "voxcast_renders_cancelled_total{{reason=\"{reason}\"}} {n}");
        }
        family(&mut out, "voxcast_downloads_total", "counter", "Volume downloads, by outcome.");
        for outcome in ["served", "refused"] {
            let n = inner.downloads.get(outcome).copied().unwrap_or(0);
            let _ = writeln!(out, "voxcast_downloads_total{{outcome=\"{outcome}\"}} {n}");
        }
        family(&mut out, "voxcast_uploads_total", "counter", "Volume uploads, by outcome.");
        for outcome in ["accepted", "deduplicated", "rejected"] {
            let n = inner.uploads.get(outcome).copied().unwrap_or(0);
            let _ = writeln!(out, "voxcast_uploads_total{{outcome=\"{outcome}\"}} {n}");
        }
        let c = &g.cache;
        let gauges: [(&str, &str, &str, String); 12] = [
            ("voxcast_renders_running", "gauge", "Renders running now.", g.renders_running.to_string()),
            ("voxcast_renders_waiting", "gauge", "Renders waiting for a slot.", g.renders_waiting.to_string()),
            ("voxcast_render_slots", "gauge", "Renders that may run at once.", g.render_slots.to_string()),
            ("voxcast_volumes", "gauge", "Volumes loaded.", g.volumes.to_string()),
            ("voxcast_volume_bytes", "gauge", "Bytes of voxels loaded.", g.volume_bytes.to_string()),
            (
                "voxcast_volume_cache_bytes",
                "gauge",
                "Bytes of the volumes' caches (macrocell ranges, B-spline coefficients).",
                g.volume_cache_bytes.to_string(),
            ),
            ("voxcast_rgbo_cache_hits_total", "counter", "RGBO cache hits.", c.hits.to_string()),
            ("voxcast_rgbo_cache_misses_total", "counter", "RGBO cache misses.", c.misses.to_string()),
            ("voxcast_rgbo_cache_evictions_total", "counter", "RGBO volumes evicted.", c.evictions.to_string()),
            ("voxcast_rgbo_cache_bytes", "gauge", "Bytes of cached RGBO volumes.", c.bytes.to_string()),
            ("voxcast_rgbo_cache_budget_bytes", "gauge", "Byte budget of the RGBO cache.", c.budget.to_string()),
            (
                "voxcast_uptime_seconds",
                "gauge",
                "Seconds since the service started.",
                format!("{:.3}", g.uptime_seconds),
            ),
        ];
        for (name, kind, help, value) in gauges {
            family(&mut out, name, kind, help);
            let _ = writeln!(out, "{name} {value}");
        }
        family(&mut out, "voxcast_rgbo_cache_entries", "gauge", "RGBO volumes cached.");
        let _ = writeln!(out, "voxcast_rgbo_cache_entries {}", c.entries);
        out
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}
