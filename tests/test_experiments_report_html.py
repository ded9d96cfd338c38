"""Tests of experiments.report_html: the markdown of the summaries as HTML (escaped, tables, nested lists), and a
report page that is one self-contained file: opened in headless Chromium it loads every image, logs
nothing to the console and loads nothing from outside."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
from PIL import Image

from experiments import report_html as html


def test_markdown_subset():
    text = "\n".join([
        "# Title <b>", "", "> **Smoke run (`--quick`)**: no *verdict*", "", "- a", "  - b `x*y*`", "  - c", "- d", "",
        "*Each cell: a mean.*", "", "| a | b |", "|---|---|", "| 1 [0, 2] | n/a |", "", "one", "two", ""])
    out = html.markdown_to_html(text)
    assert "<h1>Title &lt;b&gt;</h1>" in out
    assert ("<blockquote><p><strong>Smoke run (<code>--quick</code>)</strong>: no <em>verdict</em></p></blockquote>"
            in out)
    assert "<ul><li>a<ul><li>b <code>x*y*</code></li><li>c</li></ul></li><li>d</li></ul>" in out
    assert "<p><em>Each cell: a mean.</em></p>" in out
    assert "<tr><th>a</th><th>b</th></tr>" in out and "<tr><td>1 [0, 2]</td><td>n/a</td></tr>" in out
    assert "<p>one two</p>" in out
    assert html.inline("3 * 4 and 5 * 6") == "3 * 4 and 5 * 6"  # a lone asterisk is no emphasis


def test_figures_are_embedded_and_nothing_else_is_loaded(tmp_path):
    png = tmp_path / "fig.png"
    Image.fromarray(np.full((20, 30, 3), 200, np.uint8)).save(png)
    page = html.page("t", "# t", [(png, "a *caption*")])
    (uri,) = re.findall(r'src="([^"]+)"', page)
    assert uri.startswith("data:image/png;base64,") and base64.b64decode(uri.split(",")[1]) == png.read_bytes()
    assert "<figcaption><code>fig.png</code>: a <em>caption</em></figcaption>" in page
    assert "default-src 'none'; img-src data:" in page and "<script" not in page and "://" not in page
    with pytest.raises(ValueError, match="PNG or GIF"):
        html.data_uri(tmp_path / "x.svg")


def test_a_placed_figure_has_one_caption(tmp_path):
    """The summary places a figure and writes its own italic caption under it (for markdown readers); the page
    embeds the figure with its figcaption there and leaves that line out -- but not a later line that merely
    starts the same way after other text."""
    png = tmp_path / "fig.png"
    Image.fromarray(np.full((20, 30, 3), 200, np.uint8)).save(png)
    text = "\n".join(["# t", "", "![a figure](fig.png)", "", "*`fig.png`: the caption in the text.*", "",
                      "more text", "", "*`fig.png`: quoted later.*"])
    page = html.page("t", text, [(png, "the caption of the figure")])
    assert page.count("<figcaption>") == 1 and "the caption of the figure</figcaption>" in page
    assert "the caption in the text" not in page
    assert "quoted later" in page and "more text" in page


def test_report_opens_in_chromium_with_every_image(tmp_path, browser_check):
    png, gif = tmp_path / "fig.png", tmp_path / "ep.gif"
    Image.fromarray(np.tile(np.arange(200, dtype=np.uint8)[:, None, None], (1, 300, 3))).save(png)
    frames = [Image.fromarray(np.full((40, 60, 3), v, np.uint8)) for v in (0, 120, 240)]
    frames[0].save(gif, save_all=True, append_images=frames[1:], duration=100, loop=0)
    page = html.write_report(tmp_path / "report.html", "t", "# Report\n\n| a |\n|---|\n| 1 |\n",
                             [(png, "a figure"), (gif, "a GIF")])
    seen = browser_check(page, tmp_path / "shot.png", height=900)
    assert seen == {"images": 2, "broken": [], "console": []}
    with Image.open(tmp_path / "shot.png") as im:
        assert im.size == (1400, 900) and len(np.unique(np.asarray(im.convert("L")))) > 50  # the gradient is there


def test_the_check_finds_a_broken_image_and_a_blocked_resource(tmp_path, browser_check):
    page = tmp_path / "bad.html"
    page.write_text(html.page("t", "# t", []).replace(
        "</body>", '<img src="data:image/png;base64,AAAA" alt="broken"><img src="elsewhere.png" alt="outside">'
                   "</body>"))
    seen = browser_check(page, tmp_path / "shot.png", height=400)
    assert seen["images"] == 2 and seen["broken"] == ["broken", "outside"]
    assert any("Content Security Policy" in m for m in seen["console"])  # loading from outside was refused
