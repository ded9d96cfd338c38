"""One self-contained ``report.html`` per run directory: the summary's text and tables, and every figure
embedded as a ``data:`` URI, so a reader opens a single file that needs nothing else (no scripts, no
fonts, no style sheets or images from anywhere).

The summaries are markdown written by this project (:mod:`experiments.tables`), so :func:`markdown_to_html`
converts exactly the subset they use, and nothing else: ``#`` headings, paragraphs, ``>`` quotes, ``-``
lists nested by two spaces, pipe tables with a ``|---|`` rule, and inline ``**bold**``, ``*italic*`` and
```code```. Every piece of text is HTML-escaped first, so no table cell or file name can inject markup.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Sequence
from pathlib import Path

from experiments.files import atomic_write_text

MIME = {".png": "image/png", ".gif": "image/gif"}
_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*(.+?)\*\*")
_ITALIC = re.compile(r"(?<![\w*])\*(?=\S)(.+?)(?<=\S)\*(?![\w*])")
# nothing but the page itself and its data: images may load (and no script may run)
CSP = ('<meta http-equiv="Content-Security-Policy" content="default-src \'none\'; img-src data:; '
       'style-src \'unsafe-inline\'">')
STYLE = """
body { font-family: sans-serif; max-width: 1500px; margin: 1.5em auto; padding: 0 1em; line-height: 1.45;
       color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #ccc; }
blockquote { background: #fff4d6; border-left: 4px solid #e0a800; margin: 1em 0; padding: 0.5em 1em; }
.table { overflow-x: auto; margin: 0.5em 0 1em; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; } tr:nth-child(even) td { background: #f8f8f8; }
code { background: #f0f0f0; padding: 0 0.2em; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; margin-top: 0.3em; }
"""


def inline(text: str) -> str:
    """One line of markdown text as HTML: escaped, with ```code```, ``**bold**`` and ``*italic*`` (code spans
    are set aside first, so emphasis may enclose them and nothing inside them is emphasis)."""
    codes: list[str] = []

    def keep(m: re.Match) -> str:
        codes.append(f"<code>{html.escape(m.group(1))}</code>")
        return f"\x00{len(codes) - 1}\x00"

    out = html.escape(_CODE.sub(keep, text))
    out = _ITALIC.sub(r"<em>\1</em>", _BOLD.sub(r"<strong>\1</strong>", out))
    return re.sub("\x00(\\d+)\x00", lambda m: codes[int(m.group(1))], out)


def _cells(line: str) -> list[str]:
    """The cells of a table row: split at the bars that are not escaped (``\\|`` is a bar inside a cell)."""
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") and not body.endswith("\\|") else body
    cells = re.split(r"(?<!\\)\|", body)
    return [c.strip().replace("\\|", "|").replace("\\\\", "\\") for c in cells]


def _table(lines: list[str]) -> str:
    head, body = _cells(lines[0]), [_cells(ln) for ln in lines[2:]]
    rows = ["<tr>" + "".join(f"<th>{inline(c)}</th>" for c in head) + "</tr>"]
    rows += ["<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>" for r in body]
    return '<div class="table"><table>\n' + "\n".join(rows) + "\n</table></div>"


def _list(lines: list[str]) -> str:
    """Nested ``<ul>`` from ``- item`` lines, two spaces of indent per level (a deeper list sits inside the
    item before it; a level is never skipped)."""
    out, depth = [], -1
    for ln in lines:
        level = min((len(ln) - len(ln.lstrip(" "))) // 2, depth + 1)
        if level > depth:
            out.append("<ul>")
            depth += 1
        else:
            out.append("</li>")
            while depth > level:
                out.append("</ul></li>")
                depth -= 1
        out.append(f"<li>{inline(ln.strip()[2:])}")
    out.append("</li>")
    while depth > 0:
        out.append("</ul></li>")
        depth -= 1
    out.append("</ul>")
    return "".join(out)


def markdown_to_html(text: str) -> str:
    """The HTML body of a summary (see the module docstring for the markdown it understands)."""
    blocks: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        ln = lines[i]
        if not ln.strip():
            i += 1
            continue
        if ln.startswith("#"):
            level = len(ln) - len(ln.lstrip("#"))
            blocks.append(f"<h{level}>{inline(ln[level:].strip())}</h{level}>")
            i += 1
            continue
        kind = "table" if ln.startswith("|") else "quote" if ln.startswith(">") else \
            "list" if ln.lstrip(" ").startswith("- ") else "para"
        group = []
        while i < len(lines) and lines[i].strip() and not lines[i].startswith("#") and _kind(lines[i], kind):
            group.append(lines[i])
            i += 1
        if kind == "table" and len(group) >= 2 and set(group[1].replace("|", "").strip()) <= set("-: "):
            blocks.append(_table(group))
        elif kind == "list":
            blocks.append(_list(group))
        elif kind == "quote":
            blocks.append("<blockquote><p>" + " ".join(inline(g.lstrip(">").strip()) for g in group) +
                          "</p></blockquote>")
        else:
            blocks.append("<p>" + " ".join(inline(g.strip()) for g in group) + "</p>")
    return "\n".join(blocks)


def _kind(line: str, kind: str) -> bool:
    """Whether ``line`` continues a block of ``kind``."""
    if kind == "table":
        return line.startswith("|")
    if kind == "quote":
        return line.startswith(">")
    if kind == "list":
        return line.lstrip(" ").startswith("- ")
    return not (line.startswith(("|", ">")) or line.lstrip(" ").startswith("- "))


def data_uri(path: str | Path) -> str:
    """The file as a ``data:`` URI (PNG or GIF)."""
    path = Path(path)
    mime = MIME.get(path.suffix.lower())
    if mime is None:
        raise ValueError(f"report figures must be PNG or GIF files, got {path.name!r}")
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode('ascii')}"


_PLACED = re.compile(r"^!\[[^\]]*\]\(([^)\s]+\.(?:png|gif))\)$")  # a figure placed in the text: ![alt](file.png)


def _figure(path: str | Path, caption: str) -> str:
    p = Path(path)
    return (f'<figure id="{html.escape(p.stem)}"><img src="{data_uri(p)}" alt="{html.escape(p.name)}">'
            f"<figcaption><code>{html.escape(p.name)}</code>: {inline(caption)}</figcaption></figure>")


def page(title: str, markdown: str, figures: Sequence[tuple[str | Path, str]]) -> str:
    """The whole page: ``markdown`` (a summary) and every figure (``(path, caption)``) embedded. A figure the
    summary places on a line of its own (``![what](learning_curves.png)``, a file of ``figures``) is embedded
    there, with its caption (which replaces the text's own italic caption line of it, ``*`file.png`: ...*``,
    if one follows); the others follow the text."""
    by_name = {Path(p).name: (p, caption) for p, caption in figures}
    placed: set[str] = set()
    parts, chunk = [], []
    just_placed = None  # the figure placed last, while only blank lines followed it
    for line in markdown.splitlines():
        m = _PLACED.match(line.strip())
        if m and m.group(1) in by_name:
            parts.append(markdown_to_html("\n".join(chunk)))
            chunk = []
            parts.append(_figure(*by_name[m.group(1)]))
            placed.add(m.group(1))
            just_placed = m.group(1)
        elif just_placed and line.strip().startswith(f"*`{just_placed}`:"):
            just_placed = None  # the text's own caption of that figure: the figure's caption says it
        else:
            chunk.append(line)
            just_placed = just_placed if not line.strip() else None
    parts.append(markdown_to_html("\n".join(chunk)))
    figs = "\n".join(_figure(p, c) for p, c in figures if Path(p).name not in placed)
    body = "\n".join(x for x in parts if x)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n{CSP}\n'
            f"<title>{html.escape(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}\n"
            f"<h2>Figures</h2>\n{figs or '<p>No other figure was drawn.</p>'}\n</body>\n</html>\n")


def write_report(path: str | Path, title: str, markdown: str, figures: Sequence[tuple[str | Path, str]]) -> Path:
    """Write :func:`page` to ``path`` atomically."""
    return atomic_write_text(path, page(title, markdown, figures))
