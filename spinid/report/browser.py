"""Open a written report in headless Chromium and report what a reader's browser does.

``python -m spinid.report.browser REPORT.html`` prints one JSON object; the browser test and
``benchmarks/bench_reports.py`` call :func:`probe`. A copy of the report with a probe script
injected (hooks first in ``<head>``, the checks before ``</body>``; the report itself is not
touched) is opened from a temporary directory with every host name resolving nowhere, and
``--dump-dom`` returns the DOM with the probe's findings as attributes of ``<body>``:

* ``load_ms``: the load event's start, ms after navigation start;
* ``figures`` / ``rendered``: interactive Bokeh figures and how many have a non-blank canvas
  (pixels of more than one colour in the plot's primary layer);
* ``images_total`` / ``images_loaded``: ``<img>`` elements and how many decoded;
* ``requests``: every resource the page fetched that is not a ``data:`` or ``blob:`` URL
  (resource timing, which also records failed fetches);
* ``console_errors``: ``console.error`` calls, uncaught errors and rejections;
* ``zoom``: the first figure's x range before and after a dispatched mouse-wheel event over
  its plot area (the report's active scroll tool zooms the time axis).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HEAD_HOOK = """<script>(function(){var E=window.__spinidProbe={errors:[]};
var ce=console.error;console.error=function(){E.errors.push(Array.prototype.join.call(
arguments,' '));return ce.apply(console,arguments);};
window.addEventListener('error',function(e){E.errors.push('error: '+(e.message||
(e.target&&(e.target.src||e.target.href))||'resource'));},true);
window.addEventListener('unhandledrejection',function(e){E.errors.push('rejection: '+
String(e.reason));});})();</script>"""

TAIL_PROBE = """<script>(function(){
function views(){if(!window.Bokeh||!Bokeh.index){return [];}var out=[];
for(var v of Bokeh.index.query(function(v){return v.canvas_view!==undefined&&
v.model.x_range!==undefined;})){out.push(v);}return out;}
function blank(v){try{var c=v.canvas_view.primary.canvas,x=c.getContext('2d');
if(!c.width||!c.height){return true;}var d=x.getImageData(0,0,c.width,c.height).data;
for(var i=4;i<d.length;i+=4){if(d[i]!==d[0]||d[i+1]!==d[1]||d[i+2]!==d[2]||d[i+3]!==d[3])
{return false;}}return true;}catch(e){return true;}}
function finish(){var b=document.body,P=window.__spinidProbe,vs=views();
var nav=performance.getEntriesByType('navigation')[0];
b.setAttribute('data-probe-load-ms',String(nav?nav.loadEventStart:-1));
b.setAttribute('data-probe-figures',String(document.querySelectorAll(
'[data-interactive]').length));
b.setAttribute('data-probe-plots',String(vs.length));
b.setAttribute('data-probe-rendered',String(vs.filter(function(v){return !blank(v);}).length));
var im=document.images,ok=0;for(var i=0;i<im.length;i++){if(im[i].complete&&
im[i].naturalWidth>0){ok++;}}
b.setAttribute('data-probe-images-total',String(im.length));
b.setAttribute('data-probe-images-loaded',String(ok));
var req=performance.getEntriesByType('resource').map(function(r){return r.name;}).filter(
function(n){return !/^(data|blob):/.test(n);});
b.setAttribute('data-probe-requests',JSON.stringify(req));
var zoom=null;if(vs.length){var v=vs[0],r=v.model.x_range,before=[r.start,r.end];
var el=v.canvas_view.events_el,box=el.getBoundingClientRect();
var f=v.frame.bbox;el.dispatchEvent(new WheelEvent('wheel',{deltaY:-600,deltaMode:0,
clientX:box.left+f.x+f.width/2,clientY:box.top+f.y+f.height/2,bubbles:true,
cancelable:true,composed:true}));zoom={before:before,after:[r.start,r.end]};}
b.setAttribute('data-probe-zoom',JSON.stringify(zoom));
b.setAttribute('data-probe-console-errors',JSON.stringify(P.errors));
b.setAttribute('data-probe-done','1');}
function wait(n){var vs=views(),want=document.querySelectorAll('[data-interactive]').length;
var idle=vs.every(function(v){return v.is_idle!==false;});
if((want===0||vs.length>=want)&&idle&&vs.every(function(v){return !blank(v);})||n>100)
{setTimeout(finish,50);}else{setTimeout(function(){wait(n+1);},100);}}
window.addEventListener('load',function(){wait(0);});})();</script>"""


def chromium() -> str | None:
    """Path of Debian's ``chromium`` (or ``chromium-browser``), None when absent."""
    for candidate in ("/usr/bin/chromium", shutil.which("chromium"),
                      shutil.which("chromium-browser")):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def instrumented(html: str) -> str:
    """The report's HTML with the probe's hooks and checks injected."""
    head = re.search(r"<head[^>]*>", html)
    end = html.rfind("</body>")
    if head is None or end < 0:
        raise ValueError("not a report page: no <head> or no </body>")
    return (html[:head.end()] + HEAD_HOOK + html[head.end():end] + TAIL_PROBE + html[end:])


def run_chromium(binary: str, profile: Path, *args: str, timeout_s: float = 120.0
                 ) -> subprocess.CompletedProcess:
    """Headless Chromium with a fresh profile, no background networking and every host
    name resolving nowhere (a page that reaches for the network fails to)."""
    cmd = [binary, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", "--disable-dev-shm-usage", "--host-resolver-rules=MAP * ~NOTFOUND",
           f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)


def probe(report: str | os.PathLike, binary: str | None = None,
          budget_ms: int = 15000) -> dict:
    """Open ``report`` (instrumented copy) in headless Chromium; the findings (module
    docstring) as a dict.

    Raises
    ------
    RuntimeError
        Chromium is absent, failed, or the probe did not finish.
    """
    binary = binary or chromium()
    if binary is None:
        raise RuntimeError("headless Chromium not installed (Debian package 'chromium')")
    with tempfile.TemporaryDirectory(prefix="spinid-probe-") as tmp:
        page = Path(tmp) / "page.html"
        page.write_text(instrumented(Path(report).read_text(encoding="utf-8")),
                        encoding="utf-8")
        proc = run_chromium(binary, Path(tmp) / "profile", f"--virtual-time-budget={budget_ms}",
                            "--dump-dom", page.as_uri())
    if proc.returncode != 0:
        raise RuntimeError(f"chromium exited {proc.returncode}: {proc.stderr[-500:]}")
    body = re.search(r"<body[^>]*>", proc.stdout)
    attrs = dict(re.findall(r'data-probe-([a-z-]+)="([^"]*)"', body.group(0) if body else ""))
    if attrs.get("done") != "1":
        raise RuntimeError(f"the probe did not finish: {(body.group(0) if body else '')[:300]}")
    from html import unescape

    def js(key: str):
        return json.loads(unescape(attrs[key]))

    return {"load_ms": float(attrs["load-ms"]), "figures": int(attrs["figures"]),
            "plots": int(attrs["plots"]), "rendered": int(attrs["rendered"]),
            "images_total": int(attrs["images-total"]),
            "images_loaded": int(attrs["images-loaded"]), "requests": js("requests"),
            "console_errors": js("console-errors"), "zoom": js("zoom"),
            "net_errors": sorted(set(re.findall(r"net::ERR_[A-Z_]+", proc.stderr)))}


LOAD_HOOK = ("<script>window.addEventListener('load',function(){document.body.setAttribute("
             "'data-probe-load-ms',String(performance.now()));});</script>")


def load_time(report: str | os.PathLike, binary: str | None = None) -> tuple[float, float]:
    """``(load event [ms after navigation start], wall time of the Chromium process [s])``
    of ``report`` in real time (no virtual time; only a load-event hook injected)."""
    import time

    binary = binary or chromium()
    if binary is None:
        raise RuntimeError("headless Chromium not installed (Debian package 'chromium')")
    html = Path(report).read_text(encoding="utf-8")
    end = html.rfind("</body>")
    with tempfile.TemporaryDirectory(prefix="spinid-load-") as tmp:
        page = Path(tmp) / "page.html"
        page.write_text(html[:end] + LOAD_HOOK + html[end:], encoding="utf-8")
        start = time.perf_counter()
        proc = run_chromium(binary, Path(tmp) / "profile", "--dump-dom", page.as_uri())
        wall = time.perf_counter() - start
    found = re.search(r'data-probe-load-ms="([0-9.]+)"', proc.stdout)
    if proc.returncode != 0 or found is None:
        raise RuntimeError(f"no load event recorded (chromium exit {proc.returncode})")
    return float(found.group(1)), wall


def main(argv: list[str] | None = None) -> int:
    """``python -m spinid.report.browser REPORT.html``: print the probe's JSON."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m spinid.report.browser REPORT.html", file=sys.stderr)
        return 2
    print(json.dumps(probe(args[0])))
    return 0


if __name__ == "__main__":
    sys.exit(main())
