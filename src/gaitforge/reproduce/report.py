"""``report.html``: one self-contained page with both papers' reproduced results (and the
``beyond`` section: passive walking and closed-loop execution).

Everything the page shows is read back from the stage directories (their manifests, tables and
images), so a resumed run gives the same report as a fresh one. Images and GIF animations are
embedded as base64 ``data:`` URIs and the CSS and the small table-sorting script are inline:
the page needs no network and no other file. Stage text is Markdown, rendered by
:func:`markdown_to_html` (markdown-it-py: CommonMark and pipe tables) with raw HTML disabled,
so no stage text can inject markup.
"""

from __future__ import annotations

import base64
import csv
import datetime as _dt
import html
import math
import re
from pathlib import Path
from typing import Iterable

from markdown_it import MarkdownIt

from .. import __version__
from ..io import write_text
from .stage import Comparison

PAPER_INFO = {
    "khan_chen": (
        "Khan & Chen — Natural Oscillation and Optimal Gaits for Humanoid Biped Models",
        "Describing-function analysis of two- and four-link bipeds: natural oscillation "
        "frequencies and amplitudes, and the optimal sinusoidal (jogging) gaits.",
    ),
    "hardt": (
        "Hardt, Kreutz-Delgado, Helton & von Stryk — Obtaining Minimum Energy Biped Walking "
        "Gaits with Symbolic Models and Numerical Optimal Control",
        "A five-link planar biped: recursive multibody dynamics, two-phase periodic walking "
        "gaits by direct collocation, minimum-energy gaits over a range of speeds.",
    ),
    "beyond": (
        "Beyond the papers: passive walking and closed-loop execution",
        "Passive dynamic walking (the simplest walker of Garcia et al. 1998, the compass gait of "
        "Goswami et al. 1998): limit cycles, Floquet multipliers, period doubling; and the "
        "five-link optima walked over many steps under feedback (virtual constraints, "
        "Westervelt et al. 2007), with their open- and closed-loop stability and robustness margins; "
        "and a biped with feet (seven links, heel-toe): where its speed of least energy per metre lies.",
    ),
}


# --------------------------------------------------------------------------- Markdown
_E = html.escape
# CommonMark with pipe tables; ``html: False`` shows any raw HTML in stage text as text, and
# markdown-it's link validation drops javascript:, vbscript:, file: and data: URLs.
_MD = MarkdownIt("commonmark", {"html": False}).enable("table")


def _inline(text: str) -> str:
    """Inline Markdown (code, emphasis, links) of a table cell, every HTML character escaped.

    >>> _inline("a <b> & `x<y` **bold** *it* [t](https://e.org) k_o_1")
    'a &lt;b&gt; &amp; <code>x&lt;y</code> <strong>bold</strong> <em>it</em> <a href="https://e.org">t</a> k_o_1'
    >>> _inline("[x](javascript:alert(1))")
    '[x](javascript:alert(1))'
    """
    return _MD.renderInline(text)


def markdown_to_html(text: str, heading_offset: int = 3) -> str:
    """Render stage text (CommonMark and pipe tables) to HTML, with raw HTML escaped.

    ``#`` becomes ``<h{1+heading_offset}>`` (capped at h6) so that stage text nests under the
    stage's own heading; tables get the class ``md``.

    >>> print(markdown_to_html("# T\\n\\nSome *text* <i>."), end="")
    <h4>T</h4>
    <p>Some <em>text</em> &lt;i&gt;.</p>
    """
    tokens = _MD.parse(text)
    for tok in tokens:
        if tok.type in ("heading_open", "heading_close"):
            tok.tag = f"h{min(6, int(tok.tag[1]) + heading_offset)}"
        elif tok.type == "table_open":
            tok.attrSet("class", "md")
    return _MD.renderer.render(tokens, _MD.options, {})


# --------------------------------------------------------------------------- numbers
def fmt_number(value) -> str:
    """Numbers to 5 significant digits, other values as text.

    >>> fmt_number(3.14159265), fmt_number(12), fmt_number(None), fmt_number("n/a")
    ('3.1416', '12', '—', 'n/a')
    """
    if value is None:
        return "—"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.5g}"
    return str(value)


def fmt_relative(rel: float | None) -> str:
    """A relative difference as a signed percentage.

    >>> fmt_relative(0.01234), fmt_relative(-0.5), fmt_relative(2e-7), fmt_relative(None)
    ('+1.23 %', '-50.0 %', '+2.0e-05 %', '—')
    """
    if rel is None:
        return "—"
    pct = 100 * rel
    if pct == 0:
        return "0 %"
    if abs(pct) < 0.01:
        return f"{pct:+.1e} %"
    return f"{pct:+.{2 if abs(pct) < 10 else 1 if abs(pct) < 100 else 0}f} %"


def _sort_value(value) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f' data-v="{float(value)!r}"'
    return ""


def comparison_rows(comparisons: Iterable[Comparison], stage_cell: str | None = None) -> str:
    rows = []
    for c in comparisons:
        rel = c.relative_difference
        verdict, state, cls = "", "none", "rel"
        if rel is not None and c.tolerance is not None:
            state = "within" if abs(rel) <= c.tolerance else "outside"
            verdict = f"<br><small>{state} ±{100 * c.tolerance:.3g} %</small>"
            cls += " ok" if state == "within" else " bad"
        kind = (
            '<span class="tag fitted" title="the calibration was fitted to this number">fitted</span>'
            if c.fitted
            else '<span class="tag pred" title="computed, not fitted">prediction</span>'
        )
        cells = [stage_cell] if stage_cell is not None else []
        cells += [
            f"<td>{_inline(c.quantity)}</td>",
            f"<td{_sort_value(c.paper)}>{_E(fmt_number(c.paper))}</td>",
            f"<td{_sort_value(c.ours)}>{_E(fmt_number(c.ours))}</td>",
            f"<td>{_E(c.unit)}</td>",
            f'<td{_sort_value(abs(rel) if rel is not None else None)} class="{cls}">'
            f"{fmt_relative(rel)}{verdict}</td>",
            f"<td>{kind}</td>",
            f"<td>{_inline(c.remark)}</td>",
        ]
        kind_name = "fitted" if c.fitted else "prediction"
        rows.append(f'<tr data-kind="{kind_name}" data-verdict="{state}">' + "".join(cells) + "</tr>")
    return "".join(rows)


_CMP_HEAD = (
    "<th>quantity</th><th>paper</th><th>gaitforge</th><th>unit</th>"
    "<th>relative difference</th><th>kind</th><th>remark</th>"
)


def comparison_table(comparisons: list[Comparison], stage_cells: list[str] | None = None) -> str:
    head = ("<th>stage</th>" if stage_cells is not None else "") + _CMP_HEAD
    if stage_cells is None:
        body = comparison_rows(comparisons)
    else:
        body = "".join(comparison_rows([c], s) for c, s in zip(comparisons, stage_cells))
    return (
        f'<table class="cmp sortable"><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table>"
    )


def _csv_table(path: Path) -> str:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return ""
    head = "".join(f"<th>{_E(c)}</th>" for c in rows[0])
    body = []
    for row in rows[1:]:
        cells = []
        for cell in row:
            try:
                v = float(cell)
                if not math.isfinite(v):
                    raise ValueError(cell)  # shown as text; NaN cannot be sorted
                shown = fmt_number(int(v) if re.fullmatch(r"-?\d+", cell) else v)
                cells.append(f'<td data-v="{v!r}" title="{_E(cell)}">{_E(shown)}</td>')
            except ValueError:
                cells.append(f"<td>{_E(cell)}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    table = f'<table class="data sortable"><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table>'
    return f'<div class="scroll">{table}</div>'


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


# --------------------------------------------------------------------------- page
_CSS = """
body{font:15px/1.5 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:0;color:#1d232a;background:#fafbfc}
main{max-width:1150px;margin:0 auto;padding:1rem 1.5rem 4rem}
header{background:#1f3a5f;color:#fff;padding:1.2rem 1.5rem}header h1{margin:0;font-size:1.6rem}
header p{margin:.3rem 0 0;opacity:.9}
h2{border-bottom:2px solid #1f3a5f;padding-bottom:.2rem;margin-top:2.5rem}
h3{margin-top:2rem;border-left:4px solid #6b8fbf;padding-left:.5rem}
section.stage{background:#fff;border:1px solid #e1e5ea;border-radius:6px;padding:.2rem 1rem 1rem;margin:1rem 0}
table{border-collapse:collapse;margin:.6rem 0;font-size:.9rem}
th,td{border:1px solid #d5dbe2;padding:.25rem .5rem;text-align:left;vertical-align:top}
th{background:#eef2f6}table.sortable th{cursor:pointer;user-select:none}
table.sortable th.asc::after{content:" \\25B2"}table.sortable th.desc::after{content:" \\25BC"}
td[data-v]{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
.scroll{max-width:100%;max-height:32rem;overflow:auto;margin:.6rem 0}.scroll table{margin:0}
.scroll thead th{position:sticky;top:0}
td.ok{background:#e5f5e8}td.bad{background:#fbe7e5}td.rel{white-space:nowrap}
td.stagecell{font-size:.8rem;max-width:13rem}
.filters button{font:inherit;font-size:.85rem;margin:0 .3rem .3rem 0;padding:.1rem .6rem;
border:1px solid #9fb2c8;border-radius:4px;background:#fff;cursor:pointer}
.filters button.on{background:#1f3a5f;color:#fff}
.tag{display:inline-block;border-radius:3px;padding:0 .35rem;font-size:.8rem;white-space:nowrap}
.fitted{background:#fff0c2}.pred{background:#dcecff}
.badge{font-size:.8rem;padding:.05rem .45rem;border-radius:9px;margin-left:.5rem;vertical-align:middle;
font-weight:normal}
.done,.resumed{background:#d9f2de}.kept{background:#e6eefb}.failed{background:#f9d6d2}.notrun{background:#eee}
.quick{background:#fff0c2}
.error{background:#fdecea;border:1px solid #f2b8b0;padding:.5rem .8rem;border-radius:4px}
.notice{background:#fff8e1;border:1px solid #f0d68a;padding:.5rem .8rem;border-radius:4px}
pre{background:#f3f5f7;padding:.5rem;overflow:auto;font-size:.8rem}
.gallery{display:flex;flex-wrap:wrap;gap:1rem;align-items:flex-start}
figure{margin:.5rem 0;max-width:100%}figure img{max-width:100%;height:auto;border:1px solid #e1e5ea}
figcaption{font-size:.85rem;color:#555}
figure img{cursor:zoom-in}figure.zoom{flex-basis:100%}figure.zoom img{width:100%;cursor:zoom-out}
.files a{margin-right:.6rem;font-size:.85rem}
nav li{margin:.1rem 0}caption{text-align:left;font-weight:600;padding:.2rem 0}
"""

_JS = """
(function () {
  function key(cell) {
    var v = cell.getAttribute('data-v');
    return v === null ? null : parseFloat(v);
  }
  document.querySelectorAll('figure img').forEach(function (img) {
    img.title = 'click to enlarge';
    img.addEventListener('click', function () { img.parentNode.classList.toggle('zoom'); });
  });
  var buttons = document.querySelectorAll('.filters button');
  buttons.forEach(function (button) {
    button.addEventListener('click', function () {
      var show = button.getAttribute('data-show');
      buttons.forEach(function (b) { b.classList.toggle('on', b === button); });
      document.querySelectorAll('#overview-table tbody tr').forEach(function (row) {
        var keep = show === 'all' || row.getAttribute('data-kind') === show ||
          row.getAttribute('data-verdict') === show;
        row.style.display = keep ? '' : 'none';
      });
    });
  });
  document.querySelectorAll('table.sortable').forEach(function (table) {
    var heads = table.tHead ? table.tHead.rows[0].cells : [];
    Array.prototype.forEach.call(heads, function (th, col) {
      th.title = 'click to sort';
      th.addEventListener('click', function () {
        var body = table.tBodies[0];
        var rows = Array.prototype.slice.call(body.rows);
        var asc = !th.classList.contains('asc');
        Array.prototype.forEach.call(heads, function (h) { h.classList.remove('asc', 'desc'); });
        th.classList.add(asc ? 'asc' : 'desc');
        rows.sort(function (a, b) {
          var ca = a.cells[col], cb = b.cells[col];
          if (!ca || !cb) { return 0; }
          var ka = key(ca), kb = key(cb), r;
          if (ka !== null && kb !== null) { r = ka - kb; }
          else if (ka !== null) { r = -1; } else if (kb !== null) { r = 1; }
          else { r = ca.textContent.localeCompare(cb.textContent); }
          return asc ? r : -r;
        });
        rows.forEach(function (r) { body.appendChild(r); });
      });
    });
  });
})();
"""

_STATUS_TEXT = {
    "done": "computed in this run",
    "resumed": "complete on disk (resumed)",
    "kept": "from an earlier run (not selected)",
    "not run": "not run",
    "failed": "FAILED",
}


def _anchor(key: str) -> str:
    return "stage-" + re.sub(r"[^A-Za-z0-9_-]", "-", key)


def _stage_html(r, out_dir: Path) -> str:
    m = r.manifest or {}
    badge_cls = r.status.replace(" ", "")
    parts = [
        f'<section class="stage" id="{_anchor(r.key)}">',
        f"<h3>{_E(r.title)} <span class=\"badge {badge_cls}\">{_E(_STATUS_TEXT.get(r.status, r.status))}</span>"
        + ('<span class="badge quick">quick mode</span>' if m.get("quick") else "")
        + "</h3>",
        f"<p class=\"files\"><code>{_E(r.key)}</code>"
        + (f" · {m['elapsed_s']:.1f} s" if "elapsed_s" in m else "")
        + (f" · made {_E(m['created_utc'])}" if "created_utc" in m else "")
        + "</p>",
    ]
    if r.status == "failed":
        parts.append(f'<div class="error"><strong>Error:</strong> {_E(r.error)}'
                     f"<details><summary>traceback</summary><pre>{_E(r.traceback)}</pre></details></div>")
    if r.status == "not run":
        parts.append('<p class="notice">Not selected in this run (<code>--only</code>) and no '
                     "complete result on disk.</p>")
    if not m:
        parts.append("</section>")
        return "\n".join(parts)
    d = r.directory
    rel = d.relative_to(out_dir).as_posix() if d.is_relative_to(out_dir) else d.as_posix()
    if m.get("text"):
        parts.append(markdown_to_html(m["text"]))
    comps = [Comparison(**c) for c in m.get("comparisons", [])]
    if comps:
        parts.append("<h4>Paper versus gaitforge</h4>" + comparison_table(comps))
    for t in m.get("tables", []):
        parts.append(f"<h4>{_E(t['title'])}</h4>")
        parts.append(_csv_table(d / f"{t['name']}.csv"))
        if t.get("note"):
            parts.append(markdown_to_html(t["note"]))
        parts.append(f'<p class="files"><a href="{_E(rel)}/{_E(t["name"])}.csv">CSV</a>'
                     f'<a href="{_E(rel)}/{_E(t["name"])}.md">Markdown</a></p>')
    gallery = []
    for name in m.get("figures", []):
        gallery.append(
            f'<figure><img alt="{_E(name)}" src="{_data_uri(d / f"{name}.png", "image/png")}">'
            f'<figcaption>{_E(name)} · <a href="{_E(rel)}/{_E(name)}.png">PNG</a> '
            f'<a href="{_E(rel)}/{_E(name)}.svg">SVG</a></figcaption></figure>'
        )
    for name in m.get("animations", []):
        gallery.append(
            f'<figure><img class="anim" alt="{_E(name)} (animation)" '
            f'src="{_data_uri(d / f"{name}.gif", "image/gif")}">'
            f'<figcaption>animation {_E(name)} · <a href="{_E(rel)}/{_E(name)}.gif">GIF</a>'
            "</figcaption></figure>"
        )
    if gallery:
        parts.append('<div class="gallery">' + "".join(gallery) + "</div>")
    parts.append(f'<p class="files">raw results: <a href="{_E(rel)}/{_E(m.get("raw", ""))}">'
                 f"{_E(m.get('raw', ''))}</a></p></section>")
    return "\n".join(parts)


def _about_html(summary, papers, by_paper) -> str:
    """How the results were made: per stage status, mode, time, versions; and the layout."""
    rows = []
    versions: dict[str, str] = {}
    for p in papers:
        for r in by_paper.get(p, []):
            m = r.manifest or {}
            versions.update(m.get("versions", {}))
            mode = "" if not m else ("quick" if m.get("quick") else "full")
            secs = m.get("elapsed_s", r.elapsed if r.status == "failed" else None)
            rows.append(
                f"<tr><td>{_E(p)}</td><td><a href=\"#{_anchor(r.key)}\">{_E(r.title)}</a></td>"
                f"<td><code>{_E(r.key)}</code></td><td>{_E(r.status)}</td><td>{mode}</td>"
                f"<td{_sort_value(secs)}>{'' if secs is None else f'{secs:.1f}'}</td>"
                f"<td>{_E(m.get('created_utc', ''))}</td></tr>"
            )
    vers = ", ".join(f"{_E(k)} {_E(v)}" for k, v in sorted(versions.items()))
    return (
        '<section id="about"><h2>About this run</h2>'
        '<table class="sortable"><thead><tr><th>paper</th><th>stage</th><th>key</th>'
        "<th>status</th><th>mode</th><th>time (s)</th><th>made (UTC)</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>"
        + (f"<p>Software: {vers}.</p>" if vers else "")
        + "<p>Files: every stage writes into <code>&lt;paper&gt;/&lt;stage key&gt;/</code> next to "
        "this page: figures as PNG and SVG, tables as CSV and Markdown, animations as GIF (with a "
        "still <code>-frame.png</code>), the raw results with parameters, solver settings, "
        "versions and creation time as <code>&lt;stage key&gt;.json</code>, and "
        "<code>manifest.json</code> (sha256 of each file; a stage whose files no longer match is "
        "recomputed by the next <code>gaitforge reproduce</code>).</p></section>"
    )


def _header_html(summary) -> str:
    n_failed = sum(r.status == "failed" for r in summary.results)
    n_ok = sum(r.status in ("done", "resumed", "kept") for r in summary.results)
    now = _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()
    head = (
        "<header><h1>gaitforge reproduce — report</h1>"
        f"<p>gaitforge {_E(__version__)} · {'quick (coarse) run' if summary.quick else 'full run'}"
        f" · built {_E(now)} · {n_ok} stage(s) with results, {n_failed} failed</p></header><main>"
    )
    if n_failed:
        head += f'<p class="error">{n_failed} stage(s) failed; their errors are shown below.</p>'
    return head


def _toc_html(papers, by_paper) -> str:
    toc = ["<nav><h2>Contents</h2><ul>",
           '<li><a href="#overview">Overview: paper versus gaitforge</a></li>']
    for p in papers:
        toc.append(f'<li><a href="#paper-{_E(p)}">{_E(PAPER_INFO.get(p, (p,))[0])}</a><ul>')
        toc += [f'<li><a href="#{_anchor(r.key)}">{_E(r.title)}</a></li>' for r in by_paper[p]]
        toc.append("</ul></li>")
    toc.append('<li><a href="#about">About this run</a></li></ul></nav>')
    return "".join(toc)


_OVERVIEW_INTRO = (
    "<p>Every number the papers state and gaitforge recomputed. <em>Relative difference</em>"
    " is (gaitforge − paper)/|paper|. <span class=\"tag fitted\">fitted</span> marks numbers "
    "a calibration was fitted to (agreement there is by construction); "
    "<span class=\"tag pred\">prediction</span> marks numbers computed without using them. "
    "Green/red: within/outside the tolerance a test asserts. Click a column head to sort.</p>"
)
_FILTERS = (
    '<p class="filters">Show: <button data-show="all" class="on">all</button>'
    '<button data-show="prediction">predictions</button>'
    '<button data-show="fitted">fitted</button>'
    '<button data-show="outside">outside tolerance</button></p>'
)


def _overview_html(papers, by_paper) -> str:
    """Every comparison of every stage in one filterable, sortable table."""
    comps, stage_cells = [], []
    for p in papers:
        for r in by_paper[p]:
            for c in (r.manifest or {}).get("comparisons", []):
                comps.append(Comparison(**c))
                stage_cells.append(
                    f'<td class="stagecell"><a href="#{_anchor(r.key)}">{_E(r.title)}</a></td>')
    parts = ['<section id="overview"><h2>Overview: paper versus gaitforge</h2>', _OVERVIEW_INTRO]
    if not comps:
        return "".join(parts) + "<p>No comparisons yet.</p></section>"
    n_out = sum(
        c.relative_difference is not None and c.tolerance is not None
        and abs(c.relative_difference) > c.tolerance for c in comps
    )
    parts.append(
        f"<p>{len(comps)} comparisons: {sum(not c.fitted for c in comps)} predictions, "
        f"{sum(c.fitted for c in comps)} fitted; {n_out} outside their tolerance.</p>" + _FILTERS
    )
    table = comparison_table(comps, stage_cells)
    parts.append(table.replace('class="cmp sortable"', 'id="overview-table" class="cmp sortable"', 1))
    return "".join(parts) + "</section>"


def _paper_html(p, results, out_dir: Path) -> str:
    title, what = PAPER_INFO.get(p, (p, ""))
    body = [f'<section id="paper-{_E(p)}"><h2>{_E(title)}</h2><p>{_E(what)}</p>']
    body += [_stage_html(r, out_dir) for r in results]
    return "\n".join(body) + "</section>"


def build_report(summary) -> str:
    """The whole page as a string, from a :class:`~gaitforge.reproduce.runner.RunSummary`."""
    by_paper: dict[str, list] = {}
    for r in summary.results:
        by_paper.setdefault(r.paper, []).append(r)
    papers = [p for p in PAPER_INFO if p in by_paper] + sorted(set(by_paper) - set(PAPER_INFO))
    body = [_header_html(summary), _toc_html(papers, by_paper), _overview_html(papers, by_paper)]
    body += [_paper_html(p, by_paper[p], Path(summary.out_dir)) for p in papers]
    body += [_about_html(summary, papers, by_paper), "</main>"]
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
        # A blank favicon: otherwise a browser asks the (absent) server for /favicon.ico.
        "<link rel=\"icon\" href=\"data:,\">"
        "<title>gaitforge reproduce — report</title>"
        f"<style>{_CSS}</style></head><body>\n" + "\n".join(body)
        + f"\n<script>{_JS}</script>\n</body></html>\n"
    )


def write_report(summary) -> Path:
    """Write ``report.html`` into the run's output directory (atomically); return its path."""
    return write_text(Path(summary.out_dir) / "report.html", build_report(summary))
