"""The ``make demo`` report in a real browser: Debian's headless Chromium.

The report is rendered as ``make demo`` makes it (the bundled sample captures through
range, crosstalk, spectrum and autocorr), then opened by ``chromium --headless`` at a
desktop and a phone width.  A copy of the page with a measuring script appended (the
report itself has no script) writes what the browser laid out into the DOM, read back
with ``--dump-dom``: nothing wider than the page, every figure decoded, the summary
before the first section.  Screenshots are kept in ``tests/artifacts/`` for a person.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from click.testing import CliRunner

from randlidar_cli.cli import cli
from randlidar_cli.plotting import FIGURES
from randlidar_cli.report.inputs import FROM_INPUT

ROOT = Path(__file__).parents[1]
SAMPLES = ROOT / "sample_data"
ARTIFACTS = Path(__file__).parent / "artifacts"
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]

MEASURE = """<script>
window.addEventListener('load', function () {
  var w = document.documentElement.clientWidth, over = [];
  document.querySelectorAll('body *').forEach(function (el) {
    var r = el.getBoundingClientRect();
    if (r.width > 0 && (r.right > w + 1 || r.left < -1) && !el.closest('.wide')) {
      over.push(el.tagName + ' ' + Math.round(r.left) + '..' + Math.round(r.right));
    }
  });
  var imgs = Array.prototype.map.call(document.images, function (im) {
    return {ok: im.complete && im.naturalWidth > 0, w: im.getBoundingClientRect().width,
            natural: im.naturalWidth};
  });
  // a table that needs scrolling sideways hides part of a value (the phone's view of
  // 'targets [1]' cut its list at 'PSL of t')
  var scrolled = Array.prototype.filter.call(document.querySelectorAll('.wide'),
    function (d) { return d.scrollWidth > d.clientWidth + 1; }).map(function (d) {
      return d.textContent.slice(0, 60) + ' ' + d.scrollWidth + '>' + d.clientWidth; });
  var summary = document.getElementById('summary');
  var first = document.querySelector('section');
  var out = document.createElement('pre');
  out.id = 'measurements';
  out.textContent = JSON.stringify({
    viewport: w, scroll_width: document.documentElement.scrollWidth, overflowing: over,
    scrolled: scrolled,
    images: imgs, height: document.documentElement.scrollHeight,
    summary_rows: summary ? summary.querySelectorAll('tr').length - 1 : 0,
    summary_first: !!(summary && first &&
      (summary.compareDocumentPosition(first) & Node.DOCUMENT_POSITION_FOLLOWING) &&
      summary.getBoundingClientRect().top < first.getBoundingClientRect().top),
    details_closed: Array.prototype.every.call(document.querySelectorAll('details'),
      function (d) { return !d.open; }),
    sections: document.querySelectorAll('section').length,
    captions: Array.prototype.map.call(document.querySelectorAll('figcaption'), function (c) {
      return {text: c.textContent, clipped: c.scrollHeight > c.clientHeight + 1 ||
                                            c.scrollWidth > c.clientWidth + 1};
    })});
  document.body.appendChild(out);
});
</script>"""


def _first_paragraph(function) -> str:
    lines, paragraph = (function.__doc__ or "").strip().splitlines(), []
    for line in lines:
        if not line.strip():
            break
        paragraph.append(line.strip())
    return " ".join(paragraph)


#: What each figure's caption must read: its function's whole first docstring paragraph.
WHOLE_CAPTIONS = {_first_paragraph(f) for fs in FIGURES.values() for f in fs}


def _have_browser() -> bool:
    if Path(CHROMIUM).exists():
        return True
    if os.environ.get("RANDLIDAR_REQUIRE_BROWSER") == "1":
        pytest.fail(f"chromium required (RANDLIDAR_REQUIRE_BROWSER=1) but not at {CHROMIUM}")
    pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    return False


#: The demo's analyses of the sample captures (its simulated image is left out: 30 s).
DEMO_COMMANDS = ("range", "crosstalk", "spectrum", "autocorr")


def demo_runs() -> list[list[str]]:
    """The ``randlidar`` analysis commands of scripts/demo.sh, as written there (options
    included, ``"$results"`` left for the caller): the test follows the demo."""
    import shlex

    script = (ROOT / "scripts/demo.sh").read_text(encoding="utf-8").replace("\\\n", " ")
    runs = []
    for line in script.splitlines():
        words = shlex.split(line.split("|")[0], comments=True)
        if len(words) > 1 and words[0] == "randlidar" and words[1] in DEMO_COMMANDS:
            runs.append(words[1:])
    return runs


@pytest.fixture(scope="module")
def demo_report(tmp_path_factory) -> Path:
    """The report of the ``make demo`` runs (scripts/demo.sh) on the sample captures."""
    tmp = tmp_path_factory.mktemp("demo")
    results = tmp / "results.h5"
    runs = demo_runs()
    assert [r[0] for r in runs] == ["range", "range", "crosstalk", "spectrum", "autocorr",
                                    "spectrum", "autocorr"]
    for args in runs:
        args = [str(results) if a == "$results" else str(ROOT / a)
                if a.startswith("sample_data/") else a for a in args]
        run = CliRunner().invoke(cli, args, catch_exceptions=False)
        assert run.exit_code == 0, run.output
    out = tmp / "report.html"
    run = CliRunner().invoke(cli, ["report", str(results), "-o", str(out)])
    assert run.exit_code == 0, run.output
    return out


def test_demo_report_has_no_exponent_beside_a_prefix(demo_report):
    """'precision (1σ) 3.2e+02 µm' stood in the demo report's summary and tables."""
    from html.parser import HTMLParser

    class Text(HTMLParser):
        def __init__(self):
            super().__init__()
            self.parts = []

        def handle_data(self, data):
            self.parts.append(data)

    page = Text()
    page.feed(demo_report.read_text(encoding="utf-8"))
    text = " ".join(page.parts).replace("\xa0", " ")
    assert "precision (1σ)" in text
    beside = re.findall(r"\d[eE][+-]?\d+ ?[yzafpnµumkMGTPE](?:s|m|Hz|V|W|A)\b", text)
    assert beside == []


def test_image_headline_counts_channels():
    """The image result's summary row read 'channels 300; frames 4; nx 19'."""
    from randlidar_cli.report.numbers import headline

    summary = {"channels": 300, "frames": 4, "nx": 19, "detected_channels": 221,
               "median_distance_m": 0.3196, "median_precision_m": 9.97e-4}
    labels = [label for label, _ in headline("image", summary)]
    assert labels[:2] == ["detected channels", "channels"] and "nx" not in labels


def test_demo_ranges_in_windows(demo_report):
    """The demo ranged without --window: its report showed precision and P(detection) as
    "—".  Now every range section has both, and no 'candidate' row (all detected)."""
    from randlidar_cli import report

    ranged = [s for s in report.sections(demo_report.with_name("results.h5"))
              if s.kind == "range"]
    assert len(ranged) == 3
    for sec in ranged:
        numbers = dict(sec.numbers)
        assert numbers["detected"] == "yes" and numbers["windows"] != "1"
        assert numbers["precision_m"] != "—" and numbers["detection_probability"] != "—"
        assert not any(key.startswith("candidate") for key in numbers)


def _chromium(args: list[str], profile: Path) -> str:
    out = subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                         capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr[-2000:]
    return out.stdout


@pytest.mark.parametrize(("width", "name"), [(1280, "report-desktop"), (500, "report-phone")])
def test_report_in_chromium(demo_report, tmp_path, width, name):
    _have_browser()
    page = tmp_path / "measured.html"
    page.write_text(demo_report.read_text(encoding="utf-8")
                    .replace("</body>", MEASURE + "</body>"), encoding="utf-8")
    dom = _chromium([f"--window-size={width},1000", "--virtual-time-budget=10000",
                     "--dump-dom", page.as_uri()], tmp_path / "profile")
    found = re.search(r'<pre id="measurements">(.*?)</pre>', dom, re.S)
    assert found, "the measuring script did not run"
    m = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert m["viewport"] <= width
    assert m["scroll_width"] <= m["viewport"], m  # no horizontal scrolling of the page
    assert m["overflowing"] == [], m["overflowing"][:10]
    assert m["scrolled"] == [], "\n".join(m["scrolled"])  # every table fits: nothing hidden
    assert m["sections"] == 8 and m["summary_rows"] == 8  # one summary row per result
    assert m["summary_first"]
    assert m["details_closed"]  # provenance folded away
    # every figure of the page was decoded by the browser (trace + analysis per result;
    # an autocorrelation's trace is its spectrum's, drawn once)
    assert len(m["images"]) == demo_report.read_text(encoding="utf-8").count("<img ") >= 13
    assert all(im["ok"] for im in m["images"]), m["images"]
    assert all(0 < im["w"] <= m["viewport"] for im in m["images"])
    # sharp on a 2x HiDPI screen: two figure pixels or more per CSS pixel shown
    assert all(im["natural"] >= 2 * im["w"] - 1 for im in m["images"]), m["images"]
    # ... in 256 colours: no larger than the page of 100 dpi RGBA figures was (1.08 MB)
    assert demo_report.stat().st_size < 1_000_000
    # every caption is whole: the figure function's first docstring paragraph (the
    # spectrum's was cut after its first line, "... the FSR comb"), nothing clipped
    assert len(m["captions"]) == len(m["images"])
    for caption in m["captions"]:
        assert caption["text"].removesuffix(FROM_INPUT) in WHOLE_CAPTIONS, caption["text"]
        assert not caption["clipped"], caption
    # a person looks at this one: kept as a test artefact (tests/artifacts/ is gitignored)
    ARTIFACTS.mkdir(exist_ok=True)
    shot = ARTIFACTS / f"{name}.png"
    _chromium([f"--window-size={width},{min(m['height'], 16000)}",
               f"--screenshot={shot}", demo_report.as_uri()], tmp_path / "profile2")
    assert shot.stat().st_size > 10_000
