"""Save a PNG of a run's replay.html at a given time, with the system's headless Chromium.

    python examples/replay_screenshot.py runs/paper/replay.html docs/figures/replay.png --time 4.5

Needs Playwright for Python (``pip install playwright``; no ``playwright install``: it drives
``chromium`` from PATH, e.g. Debian's package). Used for the README's picture of the page.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path, help="a replay.html")
    parser.add_argument("png", type=Path, help="the PNG to write")
    parser.add_argument("--time", type=float, default=0.0, help="simulated time to show, s")
    parser.add_argument("--size", default="1400x820", help="viewport, WIDTHxHEIGHT pixels")
    args = parser.parse_args()
    exe = shutil.which("chromium")
    if exe is None:
        raise SystemExit("error: no chromium on PATH (apt-get install chromium)")
    width, height = (int(v) for v in args.size.split("x"))
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile,
            executable_path=exe,
            headless=True,
            args=ARGS,
            viewport={"width": width, "height": height},
        )
        page = context.new_page()
        page.goto(args.page.resolve().as_uri())
        page.wait_for_selector("body[data-ready='1']", timeout=120_000)
        page.eval_on_selector(
            "#slider",
            "(el, v) => { el.value = v; el.dispatchEvent(new Event('input', {bubbles: true})); }",
            str(args.time),
        )
        page.wait_for_timeout(1000)
        page.screenshot(path=str(args.png))
        context.close()
    print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
