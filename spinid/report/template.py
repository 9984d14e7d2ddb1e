"""The report's single HTML template and its inline stylesheet (no external resources)."""

from __future__ import annotations

import jinja2

CSS = """
:root {
  --ink: #1d2430; --muted: #5b6573; --line: #d9dee5; --soft: #f4f6f9; --accent: #1f5fa8;
  --good-bg: #e3f3e6; --good-ink: #17602a; --sel-bg: #fff4d6;
}
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; }
body {
  margin: 0; color: var(--ink); background: #ffffff;
  font: 15px/1.55 -apple-system, "Segoe UI", "Helvetica Neue", Arial, "DejaVu Sans", sans-serif;
}
header.top { background: #16263d; color: #ffffff; padding: 28px 0 18px; }
header.top .wrap, main, footer { max-width: 1120px; margin: 0 auto; padding: 0 28px; }
header.top h1 { margin: 0 0 6px; font-size: 26px; font-weight: 650; letter-spacing: .2px; }
header.top .meta { margin: 0; color: #c5d0de; font-size: 13px; }
header.top .meta code { color: #ffffff; background: rgba(255,255,255,.10); }
nav.toc { margin-top: 14px; display: flex; flex-wrap: wrap; gap: 6px; }
nav.toc a {
  color: #dfe7f1; text-decoration: none; font-size: 13px; padding: 3px 10px;
  border: 1px solid rgba(255,255,255,.25); border-radius: 999px;
}
nav.toc a:hover { background: rgba(255,255,255,.12); }
nav.toc a.related { border-style: dashed; }
main { padding-top: 8px; padding-bottom: 24px; }
section.section { padding: 18px 0 8px; border-bottom: 1px solid var(--line); }
section.section:last-of-type { border-bottom: none; }
h2 { font-size: 20px; margin: 6px 0 10px; font-weight: 650; }
p { margin: 6px 0 10px; max-width: 880px; }
ul, ol { margin: 6px 0 10px; padding-left: 22px; max-width: 880px; }
code {
  font-family: "SFMono-Regular", Menlo, Consolas, "DejaVu Sans Mono", monospace;
  font-size: 12.5px; background: var(--soft); padding: 1px 5px; border-radius: 4px;
  overflow-wrap: anywhere;
}
.cards {
  display: grid; grid-template-columns: repeat(auto-fill, minmax(200px, 1fr)); gap: 12px;
  margin: 12px 0 10px;
}
.card {
  border: 1px solid var(--line); border-left: 4px solid var(--accent); border-radius: 8px;
  padding: 10px 14px; background: #fbfcfd;
}
.card .label { color: var(--muted); font-size: 12.5px; font-weight: 500; }
.card .value {
  font-size: 20px; font-weight: 600; margin-top: 2px; font-variant-numeric: tabular-nums;
  overflow-wrap: anywhere;
}
.table-wrap { overflow-x: auto; margin: 8px 0 18px; }
table { border-collapse: collapse; font-size: 13.5px; font-variant-numeric: tabular-nums; }
p.caption { color: var(--muted); font-size: 13px; margin: 0 0 6px; }
th, td { padding: 6px 12px; border-bottom: 1px solid var(--line); text-align: left; }
thead th {
  background: var(--soft); border-bottom: 2px solid #bfc7d2; font-weight: 600;
  white-space: nowrap;
}
tbody tr:nth-child(even) td, tbody tr:nth-child(even) th { background: #fafbfc; }
tbody th { font-weight: 600; white-space: nowrap; }
td.num, th.num { text-align: right; white-space: nowrap; }
td.best { background: var(--good-bg) !important; color: var(--good-ink); font-weight: 700; }
tr.selected td, tr.selected th { background: var(--sel-bg) !important; }
tr.selected th:first-child { box-shadow: inset 4px 0 0 #d9a400; }
td.mono { font-family: "SFMono-Regular", Menlo, Consolas, "DejaVu Sans Mono", monospace;
  font-size: 12px; }
figure { margin: 10px 0 22px; }
figure.interactive .bk-wrap { border: 1px solid var(--line); border-radius: 6px;
  padding: 6px 4px 2px; background: #ffffff; }
.print-fallback { display: none; }
figure img {
  display: block; max-width: 100%; height: auto; border: 1px solid var(--line);
  border-radius: 6px; background: #ffffff;
}
figcaption { color: var(--muted); font-size: 13px; margin-top: 6px; max-width: 880px; }
dl.prov { display: grid; grid-template-columns: 170px 1fr; gap: 4px 16px; margin: 8px 0 14px; }
dl.prov dt { color: var(--muted); }
dl.prov dd { margin: 0; }
footer { color: var(--muted); font-size: 12px; padding-top: 8px; padding-bottom: 28px; }
@media print {
  header.top { background: none; color: var(--ink); }
  header.top .meta, nav.toc a { color: var(--muted); }
  nav.toc { display: none; }
  section.section, figure, table { break-inside: avoid; }
  figure.interactive .bk-wrap { display: none; }
  .print-fallback { display: block; }
}
"""

# Records, once the page has loaded, how many <img> elements decoded to a non-empty image;
# the headless-browser test reads these attributes back with --dump-dom.
IMAGE_CHECK_JS = (
    "(function(){function mark(){var im=document.images,ok=0;"
    "for(var i=0;i<im.length;i++){if(im[i].complete&&im[i].naturalWidth>0){ok++;}}"
    "var b=document.body;b.setAttribute('data-images-total',String(im.length));"
    "b.setAttribute('data-images-loaded',String(ok));}"
    "if(document.readyState==='complete'){mark();}else{window.addEventListener('load',mark);}"
    "})();"
)

TEMPLATE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="spinid {{ prov.spinid_version }}">
<title>{{ title }}</title>
<style>{{ css }}</style>
</head>
<body>
<header class="top"><div class="wrap">
<h1>{{ title }}</h1>
<p class="meta">spinid {{ prov.spinid_version }} &middot; {{ prov.date_utc }}
{%- if command %} &middot; <code>{{ command }}</code>{% endif %}</p>
<nav class="toc">
{%- for s in toc %}<a href="#{{ s.id }}">{{ s.title }}</a>{% endfor -%}
<!--spinid:related--><!--/spinid:related-->
</nav>
</div></header>
<main>
<section id="summary" class="section summary" data-section="Summary">
<h2>Summary</h2>
{{ summary_html }}
{%- if summary_items %}
<div class="cards">
{%- for label, value in summary_items %}
<div class="card"><div class="label">{{ label }}</div><div class="value">{{ value }}</div></div>
{%- endfor %}
</div>
{%- endif %}
</section>
{%- if inputs %}
<section id="inputs" class="section" data-section="Inputs">
<h2>Inputs</h2>
<div class="table-wrap">
<p class="caption">Files this report was computed from (directories hash their sorted files).</p>
<table>
<thead><tr><th>Path</th><th>Kind</th><th class="num">Size</th><th>SHA-256</th></tr></thead>
<tbody>
{%- for f in inputs %}
<tr><td><code>{{ f.path }}</code></td><td>{{ f.kind }}</td><td class="num">{{ f.size }}</td>
<td class="mono">{{ f.sha256 }}</td></tr>
{%- endfor %}
</tbody></table></div>
</section>
{%- endif %}
{%- for s in sections %}
<section id="{{ s.id }}" class="section" data-section="{{ s.title or '' }}">
{%- if s.title %}
<h2>{{ s.title }}</h2>
{%- endif %}
{%- for b in s.blocks %}
{%- if b.kind == "text" %}
{{ b.html }}
{%- elif b.kind == "table" %}
<div class="table-wrap">
{%- if b.caption %}<p class="caption">{{ b.caption }}</p>{% endif %}
<table>
<thead><tr>
{%- for h in b.header %}<th{% if h.num %} class="num"{% endif %}>{{ h.text }}</th>{% endfor -%}
</tr></thead>
<tbody>
{%- for r in b.rows %}
<tr{% if r.selected %} class="selected"{% endif %}>
{%- for c in r.cells -%}
{%- if c.head %}<th>{{ c.text }}</th>
{%- else %}<td{% if c.cls %} class="{{ c.cls }}"{% endif %}>{{ c.text }}</td>{% endif -%}
{%- endfor -%}
</tr>
{%- endfor %}
</tbody></table></div>
{%- elif b.kind == "figure" %}
<figure>
<img src="data:{{ b.mime }};base64,{{ b.data }}" width="{{ b.width }}" height="{{ b.height }}"
 alt="{{ b.alt }}">
{%- if b.caption %}
<figcaption>{{ b.caption }}</figcaption>
{%- endif %}
</figure>
{%- elif b.kind == "bokeh" %}
<figure class="interactive">
<div class="bk-wrap" data-interactive="bokeh">{{ b.div }}</div>
{%- if b.fallback %}
<img class="print-fallback" src="data:{{ b.fallback.mime }};base64,{{ b.fallback.data }}"
 width="{{ b.fallback.width }}" height="{{ b.fallback.height }}" alt="{{ b.fallback.alt }}">
{%- endif %}
{%- if b.caption %}
<figcaption>{{ b.caption }}</figcaption>
{%- endif %}
</figure>
{%- endif %}
{%- endfor %}
</section>
{%- endfor %}
<section id="provenance" class="section" data-section="Provenance">
<h2>Provenance</h2>
<dl class="prov">
<dt>spinid version</dt><dd>{{ prov.spinid_version }}
{%- if prov.source_revision %} (source <code>{{ prov.source_revision }}</code>){% endif %}</dd>
<dt>Command line</dt><dd><code>{{ command or "(not recorded)" }}</code></dd>
<dt>Date</dt><dd>{{ prov.date_utc }}</dd>
<dt>Seeds</dt><dd>
{%- if prov.seeds %}{% for k, v in prov.seeds.items() %}<code>{{ k }}={{ v }}</code> {% endfor %}
{%- else %}none{% endif %}</dd>
<dt>Python</dt><dd>{{ prov.python }} ({{ prov.platform }})</dd>
<dt>Packages</dt><dd>
{%- for k, v in prov.packages.items() %}<code>{{ k }} {{ v }}</code> {% endfor -%}
</dd>
</dl>
</section>
</main>
<footer>Generated by spinid {{ prov.spinid_version }}. Self-contained file: styles, figures
{%- if bokeh_js %} and the interactive plots' JavaScript (BokehJS, inline){% endif %} are
embedded; no network access is needed to view it.
{%- if bokeh_js %} Interactive plots: drag to pan, scroll to zoom the x axis (the toolbar's
wheel-zoom zooms both axes), box-zoom, reset; hover reads values; a click on a legend entry hides
it.
{%- endif %}</footer>
{{ bokeh_js }}
{{ bokeh_script }}
<script>{{ js }}</script>
</body>
</html>
"""

_ENV = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined,
                          keep_trailing_newline=True)


def render_page(**context) -> str:
    """Render the report page; every string in ``context`` is HTML-escaped by autoescape."""
    from markupsafe import Markup

    return _ENV.from_string(TEMPLATE).render(css=Markup(CSS), js=Markup(IMAGE_CHECK_JS),
                                             **context)
