# SPDX-License-Identifier: Apache-2.0
"""The manual as a reader sees it: pages rendered in headless Chromium at 1280 px.

    python test/docs_check.py [DIR]          (make docs-check; needs /usr/bin/chromium:
                                             apt-get install chromium)

Builds the manual as ``make docs`` does, then renders the landing page, the parameter
reference, a node page and the robot and arm pages, and checks in the rendered page what a
reader would see: every figure loaded (not a broken image), the tables there, and no table
wider than the theme's column (so that no description sits off-screen behind a horizontal
scroll). Writes a screenshot of each page into DIR (default build-docs/check/) and prints one
line per page.
test/test_docs.py runs the same check where Chromium is installed.
"""
from __future__ import annotations

import json
from pathlib import Path
import re
import shutil
import subprocess
import sys

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_docs import build  # noqa: E402

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WIDTH = 1280            # px: the reader's window
# page: (figures it must show at least, tables it must show at least)
PAGES = {"index.html": (1, 0), "parameters.html": (0, 6), "nodes/controller_node.html": (0, 3),
         "robot.html": (0, 0), "arm.html": (1, 2)}
# Chromium as the workplace runs it headless: no sandbox as root, nothing fetched.
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--allow-file-access-from-files", "--hide-scrollbars"]
# Loads the page in a frame of the reader's width and writes what it shows into #result.
PROBE = """<!doctype html><html><body style="margin:0">
<iframe id="page" src="{src}" style="width:{width}px;height:900px;border:0"></iframe>
<pre id="result">not loaded</pre>
<script>
const frame = document.getElementById("page");
frame.addEventListener("load", () => setTimeout(() => {{
  const d = frame.contentDocument;
  const main = d.querySelector('[role="main"]') || d.body;
  const images = [...main.querySelectorAll("img")].map(i => ({{
    src: i.getAttribute("src"), loaded: i.complete && i.naturalWidth > 0}}));
  const tables = [...main.querySelectorAll("table")].map(t => {{
    const box = t.closest(".wy-table-responsive") || t.parentElement;
    return {{rows: t.rows.length, hidden: box.scrollWidth - box.clientWidth}};
  }});
  document.getElementById("result").textContent = JSON.stringify({{
    images, tables, page_hidden: d.documentElement.scrollWidth - d.documentElement.clientWidth}});
}}, 300));
</script></body></html>"""


def rendered(page: Path, scratch: Path) -> dict:
    """Return what ``page`` shows at WIDTH px: its images, its tables and what they hide."""
    probe = scratch / f"probe-{page.stem}.html"
    probe.write_text(PROBE.format(src=page.as_uri(), width=WIDTH))
    done = subprocess.run([CHROMIUM, *FLAGS, "--virtual-time-budget=10000", "--dump-dom",
                           probe.as_uri()], capture_output=True, text=True, timeout=120)
    found = re.search(r'<pre id="result">(.*?)</pre>', done.stdout, re.S)
    if not found or found.group(1) == "not loaded":
        raise RuntimeError(f"chromium rendered nothing of {page}: {done.stderr[-1000:]}")
    return json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def screenshot(page: Path, path: Path) -> None:
    subprocess.run([CHROMIUM, *FLAGS, f"--window-size={WIDTH},2400", f"--screenshot={path}",
                    page.as_uri()], capture_output=True, timeout=120, check=True)


def problems(name: str, shown: dict) -> list[str]:
    """Return what a reader would miss on page ``name`` (empty: nothing)."""
    figures, tables = PAGES[name]
    out = [f"{name}: figure {i['src']} does not load" for i in shown["images"] if not i["loaded"]]
    if len(shown["images"]) < figures:
        out.append(f"{name}: {len(shown['images'])} figures, expected {figures} or more")
    if len(shown["tables"]) < tables:
        out.append(f"{name}: {len(shown['tables'])} tables, expected {tables} or more")
    out += [f"{name}: table {i + 1} ({t['rows']} rows) hides {t['hidden']} px behind a "
            f"horizontal scroll" for i, t in enumerate(shown["tables"]) if t["hidden"] > 0]
    if shown["page_hidden"] > 0:
        out.append(f"{name}: the page is {shown['page_hidden']} px wider than {WIDTH} px")
    return out


def check(index: Path, screenshots: Path | None = None) -> tuple[dict, list[str]]:
    """Render every page of PAGES next to ``index``: (what each shows, the problems found)."""
    if CHROMIUM is None:
        raise FileNotFoundError("no chromium on PATH: apt-get install chromium")
    scratch = index.parent.parent / "probes"
    scratch.mkdir(exist_ok=True)
    shown, found = {}, []
    for name in PAGES:
        page = index.parent / name
        shown[name] = rendered(page, scratch)
        found += problems(name, shown[name])
        if screenshots is not None:
            screenshots.mkdir(parents=True, exist_ok=True)
            screenshot(page, screenshots / f"{name.replace('/', '-').removesuffix('.html')}.png")
    return shown, found


if __name__ == "__main__":
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "build-docs/check").resolve()
    landing, warnings = build(folder / "manual")
    shown, found = check(landing, folder)
    for name, page in shown.items():
        print(f"{name}: {len(page['images'])} figures, all loaded: "
              f"{all(i['loaded'] for i in page['images'])}; {len(page['tables'])} tables, the "
              f"widest hides {max([t['hidden'] for t in page['tables']] or [0])} px")
    print("\n".join(warnings + found), file=sys.stderr)
    print(f"screenshots: {folder}")
    sys.exit(1 if warnings or found else 0)
