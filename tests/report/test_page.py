"""report.html as a user sees it: headless Chromium loads the page and every image decodes."""
from __future__ import annotations

import html
import json
import re
import subprocess

import pytest
from PIL import Image


# Appended to a copy of the page only: the product page carries no test hooks.
PROBE = """
<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); });
  var out = document.createElement("pre");
  out.id = "img-probe";
  out.textContent = JSON.stringify({total: imgs.length, loaded: imgs.length - bad.length,
    failed: bad.map(function (i) { return i.alt; }),
    widths: imgs.map(function (i) { return i.naturalWidth; })});
  document.body.appendChild(out);
});
</script>
"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars"]


def _chromium(binary, profile, *args, timeout=120):
    return subprocess.run([binary, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_page_renders_and_all_images_load(chromium, compare_report, tmp_path):
    result = compare_report
    n_images = len(result.figures)
    assert n_images >= 12  # Fig. 2 + five per run + two animations

    # Outside the report directory: the page must need nothing beside it to show its images.
    probe = tmp_path / "probe.html"
    page = result.html.read_text(encoding="utf-8")
    assert "<img" in page and 'src="data:image/png;base64,' in page
    assert "src=\"data:image/gif;base64," in page
    assert not re.search(r'<img[^>]+src="(?!data:)', page), "every image is embedded"
    probe.write_text(page.replace("</body>", PROBE + "</body>"), encoding="utf-8")

    proc = _chromium(chromium, tmp_path / "profile", "--virtual-time-budget=10000",
                     "--dump-dom", probe.as_uri())
    match = re.search(r'<pre id="img-probe">(.*?)</pre>', proc.stdout, re.S)
    assert match, f"no probe output; chromium exit {proc.returncode}: {proc.stderr[-2000:]}"
    status = json.loads(html.unescape(match.group(1)))
    assert status["total"] == n_images
    assert status["failed"] == [] and status["loaded"] == n_images
    assert all(w > 200 for w in status["widths"])

    # And a screenshot of the page as opened: something is drawn, not a blank window.
    shot = tmp_path / "shot.png"
    proc = _chromium(chromium, tmp_path / "profile2", f"--screenshot={shot}",
                     "--window-size=1200,2400", "--virtual-time-budget=5000",
                     result.html.as_uri())
    assert shot.is_file(), proc.stderr[-2000:]
    with Image.open(shot) as im:
        lo, hi = im.convert("L").getextrema()
    assert hi - lo > 100
