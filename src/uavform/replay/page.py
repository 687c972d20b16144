"""``replay.html``: one self-contained page that replays a run in any browser, offline.

Contract: :func:`render_replay` returns the whole page as a string — plotly.js and the page's
own script (``assets/obstacles.js``, ``assets/body.js`` then ``assets/replay.js``, one
element) inlined, the data
of :func:`~uavform.replay.data.replay_data` embedded as ``<script type="application/json">``
(``<``, ``>``, ``&`` escaped as ``\\u003c`` …, read with ``JSON.parse``, never run as code).
A Content-Security-Policy admits only the page's own scripts (by SHA-256) and no request to
any network. Text from the scenario file is escaped
where it enters HTML and only ever set as ``textContent`` by the script.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import html
import importlib.util
import json
import os
import re
from importlib import resources
from pathlib import Path
from string import Template
from typing import TYPE_CHECKING, Any

from uavform.replay.data import ReplayLimits, replay_data

if TYPE_CHECKING:
    from uavform.results.run import Run

__all__ = [
    "REPLAY_FILE",
    "ReplayError",
    "json_for_html",
    "plotly_js",
    "render_replay",
    "write_replay",
]

#: Name of the page in a run folder.
REPLAY_FILE = "replay.html"


class ReplayError(RuntimeError):
    """The page cannot be made here (e.g. plotly, which provides plotly.js, is missing)."""


@functools.cache
def plotly_js() -> str:
    """The minified plotly.js bundle that ships inside the ``plotly`` Python package.

    Read from the package data without importing plotly itself (which is slow to import and
    not needed); raises :class:`ReplayError` when plotly is not installed.
    """
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise ReplayError("replay.html needs plotly.js from the plotly package: pip install plotly")
    bundle = Path(next(iter(spec.submodule_search_locations))) / "package_data" / "plotly.min.js"
    try:
        return bundle.read_text(encoding="utf-8")
    except OSError as exc:
        raise ReplayError(
            f"cannot read plotly.js from the plotly package ({bundle}): {exc}"
        ) from None


def _asset(name: str) -> str:
    return (resources.files("uavform.replay") / "assets" / name).read_text(encoding="utf-8")


_CLOSE = re.compile(r"</(script)|<!--", re.IGNORECASE)


def _inline_script(code: str) -> str:
    """``code`` made safe inside ``<script>…</script>``: no ``</script`` or ``<!--`` can end or
    bend the element (``<\\/`` and ``<\\!`` mean the same to JavaScript in strings, regular
    expressions and comments, the only places they can occur)."""
    return _CLOSE.sub(lambda m: f"<\\/{m.group(1)}" if m.group(1) else "<\\!--", code)


def _sha256(code: str) -> str:
    digest = hashlib.sha256(code.encode("utf-8")).digest()
    return "'sha256-" + base64.b64encode(digest).decode("ascii") + "'"


def json_for_html(data: Any) -> str:
    """``data`` as JSON that can sit inside ``<script type="application/json">`` as it is:
    ``<``, ``>`` and ``&`` are written as ``\\u003c``, ``\\u003e``, ``\\u0026``, so no text from
    a scenario can close the element or start markup; ``JSON.parse`` gives the same values."""
    text = json.dumps(data, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def render_replay(
    run: Run, metrics: dict[str, Any] | None = None, limits: ReplayLimits | None = None
) -> str:
    """The complete ``replay.html`` of ``run`` (see the module contract)."""
    data = replay_data(run, metrics, limits)
    library = _inline_script(plotly_js())
    scripts = ("obstacles.js", "body.js", "replay.js")
    page_js = _inline_script("\n".join(_asset(name) for name in scripts))
    # 'unsafe-eval': plotly's WebGL layer (regl) compiles its shaders' glue code at run time.
    csp = (
        "default-src 'none'; "
        f"script-src {_sha256(library)} {_sha256(page_js)} 'unsafe-eval'; "
        "style-src 'unsafe-inline'; img-src data: blob:; font-src data:"
    )
    name = run.scenario.name
    return Template(_asset("page.html")).substitute(
        csp=html.escape(csp),
        title=html.escape(f"{name} — uavform replay"),
        style=_asset("replay.css"),
        data=json_for_html(data),
        plotly=library,
        script=page_js,
    )


def write_replay(
    run: Run,
    path: str | Path,
    metrics: dict[str, Any] | None = None,
    limits: ReplayLimits | None = None,
) -> Path:
    """Write the page of ``run`` to ``path`` (a folder gets ``replay.html``), atomically.

    Returns the written path. Raises ``ValueError`` for a run without samples and
    :class:`ReplayError` when plotly.js is unavailable.
    """
    path = Path(path)
    if path.is_dir():
        path = path / REPLAY_FILE
    text = render_replay(run, metrics, limits)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)  # a reader sees the old page or the new one, never half of one
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
