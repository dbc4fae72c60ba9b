"""The plan report as one self-contained HTML file: a 3D replay drawn on a 2D canvas, plotly
plots of the joints and the grounded SI's load, the locomotion graph and the summary.

The file opens offline in any browser: plotly.js (from the plotly wheel), the page's own
JavaScript and CSS, and the data (``report_data``'s dict, as JSON) are all inline, and a
Content-Security-Policy forbids every network load.
"""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from html import escape
from pathlib import Path
from typing import Any

ASSETS = Path(__file__).resolve().parent / "assets"
SIGNIFICANT_DIGITS = 5
_PLACEHOLDER = re.compile(r"__(TITLE|CSS|DATA|PLOTLY|JS)__")


def compact(value: Any, digits: int = SIGNIFICANT_DIGITS) -> Any:
    """``value`` with every float rounded to ``digits`` significant digits and every NaN or
    infinity replaced by None (JSON has neither; plotly draws a gap)."""
    if isinstance(value, float):
        if not math.isfinite(value):
            return None
        return float(f"{value:.{digits}g}")
    if isinstance(value, dict):
        return {k: compact(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [compact(v, digits) for v in value]
    if hasattr(value, "tolist"):  # numpy arrays and scalars
        return compact(value.tolist(), digits)
    return value


def _fix_still_shapes(data: dict) -> dict:
    """``data`` with every moving shape that never moves given one fixed pose instead of a
    pose per frame (objects left where they are are most of a replay's bytes otherwise)."""
    replay = data.get("replay") or {}
    shapes = []
    for shape in replay.get("shapes") or []:
        poses = shape.get("poses")
        if poses and all(p == poses[0] for p in poses):
            shape = dict(shape, pose=poses[0], poses=None)
        shapes.append(shape)
    return dict(data, replay=dict(replay, shapes=shapes)) if replay else data


def _inline_json(text: str) -> str:
    """JSON safe inside a <script> element: no '</' can close it early ('<' only occurs in
    JSON strings, where '<\\/' reads as '</')."""
    return text.replace("</", "<\\/")


def _inline_js(text: str) -> str:
    """JavaScript safe inside a <script> element (plotly's own HTML export inlines it raw)."""
    return re.sub(r"</(script)", r"<\/\1", text, flags=re.IGNORECASE)


def _plotly_js() -> str:
    # Imported here: plotly takes a quarter of a second to load, and only the report needs it.
    from plotly.offline import get_plotlyjs
    return get_plotlyjs()


def render_html(data: dict) -> str:
    """The report page for ``data`` (the dict of ``report.data.report_data``)."""
    payload = json.dumps(_fix_still_shapes(compact(data)), separators=(",", ":"), allow_nan=False)
    parts = {
        "TITLE": escape(str(data.get("title") or "locoman plan")),
        "CSS": (ASSETS / "report.css").read_text(encoding="utf-8"),
        "DATA": _inline_json(payload),
        "PLOTLY": _inline_js(_plotly_js()),
        "JS": _inline_js((ASSETS / "viewer3d.js").read_text(encoding="utf-8") + "\n"
                      + (ASSETS / "report.js").read_text(encoding="utf-8")),
    }
    template = (ASSETS / "report.html").read_text(encoding="utf-8")
    # One pass, so nothing inserted is scanned again for placeholders.
    return _PLACEHOLDER.sub(lambda m: parts[m.group(1)], template)


def write_html(data: dict, path: str | os.PathLike) -> None:
    """Writes the report to ``path`` atomically: beside it, then renamed over it."""
    path = Path(path)
    text = render_html(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
