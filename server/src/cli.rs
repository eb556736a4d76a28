//! The `voxcast` command line: `serve` (the default) and `render`.

use crate::render::{etag, render_png};
use crate::{AppState, Config, head_phantom_entry, load};
use anyhow::{Context, bail};
use clap::{Args, Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;
use voxcast_request::{Fields, Limits, RenderRequest};

#[derive(Debug, Parser)]
#[command(
    name = "voxcast",
    version,
    about = "Direct volume rendering: an HTTP render service (default) or one PNG from the command line.",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    serve: ServeArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Serve the REST API, the metrics and the web viewer (the default command).
    Serve(Box<ServeArgs>),
    /// Render one PNG with the parameters of `GET /api/render`, without a server.
    Render(RenderArgs),
    /// Write a volume (any file or folder `--volume` reads) as an OME-Zarr 0.5 pyramid (Zarr
    /// version 3, gzip chunks), so that any supported format can be made multiscale.
    Convert(ConvertArgs),
}

#[derive(Debug, Args)]
struct ConvertArgs {
    /// The volume to read: a file, a DICOM folder, a Zarr folder (as `serve --volume`).
    input: PathBuf,
    /// The folder to write (new, or empty), e.g. `head.ome.zarr`.
    output: PathBuf,
    /// The chunk edge, voxels.
    #[arg(long, default_value_t = 64)]
    chunk: usize,
    /// Most levels of the pyramid, level 0 included; levels stop earlier once one fits in a chunk.
    #[arg(long, default_value_t = 8)]
    levels: usize,
    /// The patient directions of the volume's voxel axes, replacing the file's (see
    /// `serve --orientation`).
    #[arg(long, value_name = "AXES")]
    orientation: Option<String>,
}

#[derive(Debug, Args)]
struct ServeArgs {
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: SocketAddr,
    /// A volume file, a folder of DICOM files (`DIR`, or `DIR#SERIES_UID` to pick a series), a
    /// Zarr or OME-Zarr folder (`DIR.zarr`, or `DIR.zarr#LEVEL` for one level of a pyramid) or
    /// store URL (`http://HOST/image.ome.zarr[#LEVEL]`), to serve besides the embedded head
    /// phantom (repeatable). Detached headers read their data files only from their own folder.
    #[arg(long = "volume", value_name = "PATH")]
    volumes: Vec<PathBuf>,
    /// The orientation of a `--volume` whose file states none or a wrong one (repeatable): its
    /// name (the file name without extensions, e.g. `CThead`) and the patient directions its
    /// voxel axes i, j, k point to, e.g. `CThead=LPI` for slices stored crown first. Replaces the
    /// file's direction (the origin is kept), with a note.
    #[arg(long = "orientation", value_name = "NAME=AXES")]
    orientations: Vec<String>,
    /// Folder of the web viewer's static files, served at `/`; without an index.html there, `/`
    /// is a small page of server-rendered previews.
    #[arg(long, default_value = "web/dist", value_name = "DIR")]
    web_dir: PathBuf,
    /// Largest upload, MiB.
    #[arg(long, default_value_t = 256)]
    max_body_mb: usize,
    /// Largest width * height of a render.
    #[arg(long, default_value_t = 2048 * 2048)]
    max_pixels: u64,
    /// Deadline of a render request (queueing included), ms.
    #[arg(long, default_value_t = 30_000)]
    render_timeout_ms: u64,
    /// Renders admitted at once [default: four per core]; the CPU is shared between them fairly.
    #[arg(long)]
    max_renders: Option<usize>,
    /// Renders that may wait for a slot; more get 503 [default: 4 per core, at least 16].
    #[arg(long)]
    max_queue: Option<usize>,
    /// Uploads received and parsed at once; more get 503.
    #[arg(long, default_value_t = 2)]
    max_uploads: usize,
    /// Byte budget of Levoy's RGBO cache, MiB.
    #[arg(long, default_value_t = 512)]
    rgbo_cache_mb: usize,
    /// Byte budget of all loaded volumes (voxels plus 4 KiB each), MiB.
    #[arg(long, default_value_t = 4096)]
    max_volume_mb: usize,
    /// Byte budget of the bricks (decoded chunks) of multiscale volumes whose finest level does
    /// not fit --max-volume-mb, MiB: a render reads the level and box its view needs within it; 0
    /// renders them from the level held only.
    #[arg(long, default_value_t = 1024)]
    brick_budget_mb: usize,
    /// Largest voxel bytes of one uploaded volume after decompression, MiB.
    #[arg(long, default_value_t = 512)]
    max_upload_volume_mb: usize,
    /// A connection must send a whole request head within this, ms; also the idle keep-alive
    /// timeout.
    #[arg(long, default_value_t = 10_000)]
    header_timeout_ms: u64,
    /// Open connections at most [default: 4096, or half the descriptor limit if lower].
    #[arg(long)]
    max_connections: Option<usize>,
    /// A request body may pause at most this long, ms, and must average --min-body-rate after it.
    #[arg(long, default_value_t = 5_000)]
    body_grace_ms: u64,
    /// Slowest average rate of a request body (and of a volume download's reader), bytes/s.
    #[arg(long, default_value_t = 64 << 10)]
    min_body_rate: u64,
    /// Volume downloads streaming at once; more get 503.
    #[arg(long, default_value_t = 16)]
    max_downloads: usize,
    /// Allow anyone to `DELETE /api/volumes/{id}` (uploaded and file volumes; never the embedded
    /// phantom). Without this or --admin-token, DELETE answers 403.
    #[arg(long, conflicts_with = "admin_token")]
    allow_delete: bool,
    /// Allow `DELETE /api/volumes/{id}` to requests with `Authorization: Bearer TOKEN` [default:
    /// env VOXCAST_ADMIN_TOKEN, which keeps the token out of the process list].
    #[arg(long, value_name = "TOKEN")]
    admin_token: Option<String>,
    /// Folder of the content-addressed volume store shared by replicas: every loaded and
    /// uploaded volume is written there once and served again after a restart; `none` keeps
    /// volumes in memory only [default: $XDG_DATA_HOME/voxcast/store or
    /// ~/.local/share/voxcast/store].
    #[arg(long, value_name = "DIR|none")]
    store: Option<String>,
    /// Byte budget of the volume store on disk, MiB; an upload past it gets 507.
    #[arg(long, default_value_t = 65_536)]
    store_max_mb: usize,
    /// What one request's parsing may inflate in total (gzip, zip entries, deflated DICOM, RLE,
    /// JPEG), MiB; past it 413.
    #[arg(long, default_value_t = 1024)]
    max_inflate_mb: usize,
    /// Largest width * height of a slice image; larger slices get 413.
    #[arg(long, default_value_t = 4096 * 4096)]
    max_slice_pixels: u64,
    /// Bytes of output buffers renders and slices in flight may hold together, MiB; past it 503.
    #[arg(long, default_value_t = 1024)]
    max_work_mb: usize,
    /// The cost model's time per eq. 6 sample on one core, ns, until the rate of a method is
    /// learned from its renders: renders predicted past their deadline are refused (422) before
    /// any work; 0 admits every render.
    #[arg(long, default_value_t = 5.0)]
    render_ns_per_sample: f64,
    /// Renders predicted to take at most this long (ms), and slices, use a lane of their own.
    #[arg(long, default_value_t = 100)]
    cheap_render_ms: u64,
    /// Slots of the cheap lane [default: two per core; its queue is four times this].
    #[arg(long)]
    max_cheap_renders: Option<usize>,
    /// A DICOMweb archive (PACS) the viewer may search (QIDO-RS) and retrieve series from
    /// (WADO-RS), its root URL, e.g. `http://127.0.0.1:8042/dicom-web` (repeatable; plain http).
    #[arg(long = "dicomweb", value_name = "URL")]
    dicomweb: Vec<String>,
    /// A file holding the whole `Authorization` header value (e.g. `Basic dXNlcjpwYXNz`) for the
    /// `--dicomweb` of the same position (repeatable; `none` for one without).
    #[arg(long = "dicomweb-auth", value_name = "FILE|none")]
    dicomweb_auth: Vec<String>,
    /// A DICOMweb request (a search, or a series' retrieval) must end within this, ms.
    #[arg(long, default_value_t = 120_000)]
    dicomweb_timeout_ms: u64,
}

#[derive(Debug, Args)]
struct RenderArgs {
    /// The PNG to write.
    #[arg(long, short)]
    out: PathBuf,
    /// The volume file to render [default: the embedded head phantom].
    #[arg(long, value_name = "PATH")]
    volume: Option<PathBuf>,
    /// The patient directions the volume's voxel axes i, j, k point to, e.g. `LPI`, replacing the
    /// file's (see `serve --orientation`).
    #[arg(long, value_name = "AXES")]
    orientation: Option<String>,
    /// A JSON body as for `POST /api/render` (may carry a full transfer_function).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Render parameters as in the query string, e.g. `width=256 pipeline=levoy azimuth=60`;
    /// they override the JSON body's.
    #[arg(value_name = "KEY=VALUE")]
    params: Vec<String>,
}

impl ServeArgs {
    /// The `--dicomweb` archives, each with its `--dicomweb-auth` file's header value.
    fn dicomweb(&self) -> anyhow::Result<Vec<crate::dicomweb_source::DicomWebSource>> {
        if self.dicomweb_auth.len() > self.dicomweb.len() {
            anyhow::bail!(
                "{} --dicomweb-auth files for {} --dicomweb archives: give one per archive, in the same order (`none` for one without)",
                self.dicomweb_auth.len(),
                self.dicomweb.len()
            );
        }
        self.dicomweb
            .iter()
            .enumerate()
            .map(|(i, url)| {
                let auth = match self.dicomweb_auth.get(i).map(String::as_str) {
                    None | Some("none") => None,
                    Some(file) => Some(
                        std::fs::read_to_string(file)
                            .map_err(|e| anyhow::anyhow!("--dicomweb-auth {file}: cannot read it: {e}"))?,
                    ),
                };
                crate::dicomweb_source::DicomWebSource::new(url, auth.as_deref()).map_err(anyhow::Error::msg)
            })
            .collect()
    }

    fn config(&self) -> Config {
        let d = Config::default();
        Config {
            max_body_bytes: mib(self.max_body_mb),
            max_pixels: self.max_pixels,
            render_timeout: Duration::from_millis(self.render_timeout_ms),
            max_concurrent_renders: self.max_renders.unwrap_or(d.max_concurrent_renders),
            max_queued_renders: self.max_queue.unwrap_or(d.max_queued_renders),
            max_concurrent_uploads: self.max_uploads,
            rgbo_cache_bytes: mib(self.rgbo_cache_mb),
            max_volume_bytes: mib(self.max_volume_mb),
            max_upload_volume_bytes: mib(self.max_upload_volume_mb),
            web_dir: Some(self.web_dir.clone()),
            header_timeout: Duration::from_millis(self.header_timeout_ms),
            max_connections: self.max_connections.unwrap_or(d.max_connections),
            body_grace: Duration::from_millis(self.body_grace_ms),
            min_body_rate: self.min_body_rate,
            max_concurrent_downloads: self.max_downloads,
            max_inflate_bytes: mib(self.max_inflate_mb),
            max_slice_pixels: self.max_slice_pixels,
            max_work_bytes: mib(self.max_work_mb),
            render_ns_per_sample: self.render_ns_per_sample,
            cheap_render: Duration::from_millis(self.cheap_render_ms),
            max_cheap_renders: self.max_cheap_renders.unwrap_or(d.max_cheap_renders),
            dicomweb_timeout: Duration::from_millis(self.dicomweb_timeout_ms),
            delete: match (
                &self.admin_token.clone().or_else(|| std::env::var("VOXCAST_ADMIN_TOKEN").ok()),
                self.allow_delete,
            ) {
                (Some(t), _) if !t.is_empty() => crate::DeletePolicy::Token(t.clone()),
                (_, true) => crate::DeletePolicy::Anyone,
                _ => crate::DeletePolicy::Disabled,
            },
            ..d
        }
    }
}

/// Runs the command line `args` (the first being the program name).
pub fn run<I: IntoIterator<Item = std::ffi::OsString>>(args: I) -> anyhow::Result<()> {
    let cli = Cli::parse_from(args);
    match cli.command {
        Some(Command::Render(r)) => render(&r),
        Some(Command::Convert(c)) => convert(&c),
        Some(Command::Serve(s)) => serve(&s),
        None => serve(&cli.serve),
    }
}

/// `mb` mebibytes in bytes, saturating (a huge flag value means no limit, not a wrapped one).
fn mib(mb: usize) -> usize {
    mb.saturating_mul(1 << 20)
}

/// The store `--store` names (the default folder when absent), or `None` for `none`.
fn open_store(args: &ServeArgs) -> anyhow::Result<Option<crate::store::Store>> {
    let dir = match args.store.as_deref() {
        Some("none") => return Ok(None),
        Some(dir) => PathBuf::from(dir),
        None => crate::store::default_dir()
            .context("no data folder for the default volume store (set XDG_DATA_HOME or HOME, or pass --store)")?,
    };
    let max = u64::try_from(mib(args.store_max_mb)).unwrap_or(u64::MAX);
    let store = crate::store::Store::open(&dir, max)?;
    Ok(Some(store))
}

fn serve(args: &ServeArgs) -> anyhow::Result<()> {
    let dicomweb = args.dicomweb()?;
    let store = open_store(args)?;
    let state = AppState::with_default_volume_in(Config { dicomweb, ..args.config() }, store);
    let assumed = crate::orientation::parse_assumed(&args.orientations)?;
    if let Some(store) = state.volumes.store() {
        let started = std::time::Instant::now();
        let (loaded, skipped) = state.volumes.load_store();
        eprintln!(
            "voxcast: volume store {}: {loaded} volumes loaded in {:.3} s",
            store.dir().display(),
            started.elapsed().as_secs_f64()
        );
        for line in skipped {
            eprintln!("voxcast:   not loaded: {line}");
        }
    }
    for path in &args.volumes {
        let room = state.volumes.max_bytes().saturating_sub(state.volumes.bytes());
        let entry = load::load_path_with_bricks(path, room, mib(args.brick_budget_mb))?;
        let entry = match assumed.iter().find(|(name, _)| name.eq_ignore_ascii_case(&entry.name)) {
            Some((_, axes)) => crate::orientation::assume(entry, axes)?,
            None => entry,
        };
        let inserted = state.volumes.insert(entry).map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message))?;
        if let crate::volumes::Inserted::Existing(e) = &inserted {
            eprintln!("voxcast: {} holds the same voxels as `{}`, not loaded again", path.display(), e.id);
            continue;
        }
        let entry = inserted.entry();
        let [x, y, z] = entry.volume.dims();
        eprintln!(
            "voxcast: loaded {} as `{}` ({x}x{y}x{z} {})",
            path.display(),
            entry.id,
            entry.volume.voxel_type().name()
        );
        for note in &entry.notes {
            eprintln!("voxcast:   {note}");
        }
    }
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(args.addr)
            .await
            .with_context(|| format!("cannot listen on {}", args.addr))?;
        let addr = listener.local_addr()?;
        let web = state.config.web_dir.as_ref().filter(|d| d.join("index.html").is_file());
        eprintln!(
            "voxcast: listening on http://{addr}/ ({} volumes; web viewer: {})",
            state.volumes.list().len(),
            web.map_or("not built, placeholder page".to_owned(), |d| d.display().to_string())
        );
        eprintln!("voxcast: try  curl -o head.png 'http://{addr}/api/render?width=512&height=512'");
        crate::serve::serve(listener, state, shutdown_signal()).await?;
        eprintln!("voxcast: stopped");
        anyhow::Ok(())
    })
}

/// Resolves on SIGINT or SIGTERM; renders in flight are then cancelled, responses in flight
/// finish, and the server stops within its shutdown grace (3 s).
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
    eprintln!("voxcast: shutting down, finishing requests in flight");
}

fn convert(args: &ConvertArgs) -> anyhow::Result<()> {
    anyhow::ensure!((1..=1024).contains(&args.chunk), "--chunk {} must be 1 to 1024 voxels", args.chunk);
    anyhow::ensure!(args.levels >= 1, "--levels must be at least 1");
    let entry = load::load_path(&args.input)?;
    let entry = match &args.orientation {
        Some(axes) => crate::orientation::assume(entry, axes)?,
        None => entry,
    };
    let options = voxcast_formats::ZarrWriteOptions { chunk: args.chunk, max_levels: args.levels };
    let written = crate::zarr::convert(&entry.volume, &entry.name, &args.output, options)?;
    let levels: Vec<String> = written.levels.iter().map(|[x, y, z]| format!("{x}x{y}x{z}")).collect();
    eprintln!(
        "voxcast: wrote {} ({} levels: {}; {} chunks, {} bytes)",
        args.output.display(),
        written.levels.len(),
        levels.join(", "),
        written.chunks,
        written.bytes
    );
    for note in entry.notes.iter().chain(&written.notes) {
        eprintln!("voxcast:   {note}");
    }
    Ok(())
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let entry = match &args.volume {
        Some(path) => load::load_path(path)?,
        None => head_phantom_entry(),
    };
    let entry = match &args.orientation {
        Some(axes) => crate::orientation::assume(entry, axes)?,
        None => entry,
    };
    let mut fields = match &args.json {
        Some(path) => {
            let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            Fields::from_json(&bytes).map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.message))?
        }
        None => Fields::default(),
    };
    for p in &args.params {
        let Some((k, v)) = p.split_once('=') else { bail!("`{p}` is not KEY=VALUE") };
        if k == "volume" {
            bail!("choose the volume with --volume PATH");
        }
        fields.set_text(k, v);
    }
    let limits = Limits { max_pixels: u64::MAX };
    let mut params = RenderRequest::parse(fields, &limits).map_err(|e| anyhow::anyhow!("{e}"))?;
    entry.resolve_transfer(&mut params).map_err(|e| anyhow::anyhow!("{}", describe(&e)))?;
    let (features, probes) =
        (voxcast_request::FeatureCache::with_capacity(1), voxcast_request::ProbeCache::with_capacity(1));
    params.resolve_quality(entry.hash, &entry.volume, &features, &probes).map_err(|e| anyhow::anyhow!("{e}"))?;
    let out = render_png(&entry, &params, None, None).map_err(|e| anyhow::anyhow!("{}", describe(&e)))?;
    std::fs::write(&args.out, &out.png).with_context(|| format!("cannot write {}", args.out.display()))?;
    let s = &out.frame.stats;
    eprintln!(
        "{}: {} {}x{} of `{}`: {} samples ({} skipped, {} shaded), T1 {:.1} ms, rays {:.1} ms, RGBO {} bytes, ETag {}",
        args.out.display(),
        params.settings.pipeline.name(),
        params.settings.width,
        params.settings.height,
        entry.name,
        s.samples,
        s.samples_skipped,
        s.samples_shaded,
        s.rgbo_build_seconds * 1e3,
        s.render_seconds * 1e3,
        s.intermediate_bytes,
        etag(&entry, &params)
    );
    Ok(())
}

fn describe(e: &crate::AppError) -> String {
    match &e.allowed {
        Some(a) => format!("{} (allowed: {a})", e.message),
        None => e.message.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serve_args(args: &[&str]) -> ServeArgs {
        let cli = Cli::parse_from(["voxcast", "serve"].iter().chain(args));
        let Some(Command::Serve(s)) = cli.command else { panic!("not serve") };
        *s
    }

    #[test]
    fn each_dicomweb_archive_takes_the_auth_file_of_its_position() {
        let dir = std::env::temp_dir().join(format!("voxcast-cli-auth-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("auth");
        std::fs::write(&file, "Bearer abc\n").unwrap();
        let f = file.to_str().unwrap();
        let s = serve_args(&[
            "--dicomweb",
            "http://a:1/dw",
            "--dicomweb",
            "http://b:2/",
            "--dicomweb-auth",
            "none",
            "--dicomweb-auth",
            f,
        ]);
        let sources = s.dicomweb().unwrap();
        assert_eq!(
            sources.iter().map(|d| (d.root.as_str(), d.authorized())).collect::<Vec<_>>(),
            [("http://a:1/dw", false), ("http://b:2", true)]
        );
        let too_many = serve_args(&["--dicomweb", "http://a/", "--dicomweb-auth", f, "--dicomweb-auth", f]);
        assert!(too_many.dicomweb().unwrap_err().to_string().contains("2 --dicomweb-auth files for 1"));
        let missing = serve_args(&["--dicomweb", "http://a/", "--dicomweb-auth", "/nonexistent/auth"]);
        assert!(missing.dicomweb().unwrap_err().to_string().contains("cannot read it"));
        let https = serve_args(&["--dicomweb", "https://pacs/dicom-web"]);
        assert!(https.dicomweb().unwrap_err().to_string().contains("https is not supported"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
