//! The page at `/` when no web viewer is built: the loaded volumes, each with a rendered
//! preview, and a small form that re-renders the preview through `GET /api/render`.

use crate::AppState;
use axum::extract::State;
use axum::response::Html;
use std::fmt::Write;
use voxcast_core::{Pipeline, TransferFunction};

/// Escapes text for HTML element content and attribute values.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

pub async fn index(State(s): State<AppState>) -> Html<String> {
    let volumes = s.volumes.list();
    let mut rows = String::new();
    let mut options = String::new();
    for e in &volumes {
        let v = &e.volume;
        let [x, y, z] = v.dims();
        let (lo, hi) = v.value_range();
        let id = esc(&e.id);
        let _ = write!(
            rows,
            "<tr><td><code>{id}</code></td><td>{name}</td><td>{x}&times;{y}&times;{z}</td><td>{t}</td>\
             <td>{lo} .. {hi}</td><td>{fmt}</td>\
             <td><img loading=lazy width=128 height=128 alt=\"{id}\" src=\"/api/render?volume={id}&amp;width=128&amp;height=128\"></td></tr>",
            name = esc(&e.name),
            t = v.voxel_type().name(),
            fmt = esc(&e.format),
        );
        let _ = write!(options, "<option value=\"{id}\">{id}</option>");
    }
    let presets: String = TransferFunction::PRESETS
        .iter()
        .map(|p| format!("<option value=\"{0}\">{0}</option>", p.name()))
        .collect::<Vec<_>>()
        .join("");
    let default = voxcast_core::RenderSettings::default().pipeline;
    let pipelines: String = Pipeline::ALL
        .iter()
        .map(|&p| format!("<option{}>{}</option>", if p == default { " selected" } else { "" }, p.name()))
        .collect();
    let first = volumes.first().map(|e| esc(&e.id)).unwrap_or_default();
    Html(format!(
        r#"<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>voxcast</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>
body {{ font: 15px/1.4 system-ui, sans-serif; margin: 2rem; color: #222; max-width: 70rem; }}
table {{ border-collapse: collapse; }} td, th {{ padding: .3rem .7rem; border-bottom: 1px solid #ddd; text-align: left; }}
img {{ background: #000; }} form {{ display: flex; flex-wrap: wrap; gap: .6rem 1.2rem; margin: 1rem 0; }}
label {{ display: flex; flex-direction: column; font-size: 13px; }}
</style></head><body>
<h1>voxcast</h1>
<p>Direct volume rendering service. The browser viewer is not built on this server
(no <code>index.html</code> in its <code>--web-dir</code>), so this page shows renders from
<code>GET /api/render</code>. API: <a href="/api/openapi.json">/api/openapi.json</a>,
<a href="/api/volumes">/api/volumes</a>, <a href="/metrics">/metrics</a>.</p>
<h2>Volumes</h2>
<table><tr><th>id</th><th>name</th><th>dims</th><th>type</th><th>values</th><th>format</th><th>preview</th></tr>
{rows}</table>
<h2>Render</h2>
<form id="f">
<label>volume <select name="volume">{options}</select></label>
<label>pipeline <select name="pipeline">{pipelines}</select></label>
<label>preset <select name="preset"><option value="">volume default</option>{presets}</select></label>
<label>azimuth <input name="azimuth" type="range" min="-180" max="180" value="30"></label>
<label>elevation <input name="elevation" type="range" min="-90" max="90" value="20"></label>
<label>up <select name="up"><option>z</option><option>-z</option><option>y</option><option>-y</option><option>x</option><option>-x</option></select></label>
<label>zoom <input name="zoom" type="range" min="0.5" max="4" step="0.05" value="1"></label>
<label>step <input name="step" type="number" min="0.05" max="4" step="0.05" value="0.5"></label>
<label>shading <select name="shading"><option>on</option><option>off</option></select></label>
</form>
<p><img id="preview" width="512" height="512" alt="render" src="/api/render?volume={first}&amp;width=512&amp;height=512"></p>
<p id="stats"></p>
<script>
const f = document.getElementById('f'), img = document.getElementById('preview'), stats = document.getElementById('stats');
let pending = null;
f.addEventListener('input', () => {{
  clearTimeout(pending);
  pending = setTimeout(async () => {{
    const q = new URLSearchParams([...new FormData(f)].filter(([, v]) => v !== ''));
    q.set('width', 512); q.set('height', 512);
    const r = await fetch('/api/render?' + q);
    if (!r.ok) {{ stats.textContent = (await r.json()).error.message; return; }}
    img.src = URL.createObjectURL(await r.blob());
    stats.textContent = `${{r.headers.get('x-render-time-ms')}} ms, ${{r.headers.get('x-samples')}} samples, ` +
      `${{r.headers.get('x-samples-shaded')}} shaded, RGBO ${{r.headers.get('x-rgbo-bytes')}} bytes` +
      (r.headers.get('x-rgbo-built') === 'true' ? ' (built)' : '');
  }}, 80);
}});
</script>
</body></html>
"#
    ))
}
