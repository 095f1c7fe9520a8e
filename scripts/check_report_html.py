"""Open a demo report in headless Chromium: check that it renders and that every figure decodes.

    python scripts/check_report_html.py roadscale-demo/report.html --screenshot docs/img/demo_report.png

Reads back the ``data-images-loaded`` mark the page sets on load ("3/3") from
the DOM Chromium serialises after running the page, and optionally saves a
full-width screenshot. Exit status 0 when every image loaded, 1 otherwise.
Needs Debian's ``chromium`` (``apt-get install chromium``).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--no-first-run",
    "--virtual-time-budget=10000",
]


def find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


def images_loaded(html_path: Path, browser: str, timeout: float = 120.0) -> tuple[int, int]:
    """(loaded, total) images of the page after Chromium has run it."""
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [browser, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", html_path.resolve().as_uri()],
            capture_output=True,
            text=True,
            timeout=timeout,
            check=True,
        ).stdout
    match = re.search(r'<body[^>]*data-images-loaded="(\d+)/(\d+)"', dom)
    if match is None:
        raise RuntimeError(
            f"{html_path}: the page did not finish loading in Chromium (no load mark in its DOM)"
        )
    return int(match.group(1)), int(match.group(2))


def screenshot(
    html_path: Path, out: Path, browser: str, size: str = "1280,2400", timeout: float = 120.0
) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                browser,
                *FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={size}",
                f"--screenshot={out.resolve()}",
                html_path.resolve().as_uri(),
            ],
            capture_output=True,
            timeout=timeout,
            check=True,
        )
    if not out.is_file():
        raise RuntimeError(f"Chromium wrote no screenshot to {out}")


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("html", type=Path)
    parser.add_argument("--screenshot", type=Path, help="also save a PNG of the page here")
    parser.add_argument("--size", default="1280,2400", help="screenshot window WIDTH,HEIGHT")
    args = parser.parse_args()
    browser = find_chromium()
    if browser is None:
        print("no chromium on PATH: apt-get install chromium", file=sys.stderr)
        return 2
    loaded, total = images_loaded(args.html, browser)
    print(f"{args.html}: {loaded} of {total} images loaded in {browser}")
    if args.screenshot:
        screenshot(args.html, args.screenshot, browser, args.size)
        print(f"screenshot: {args.screenshot}")
    return 0 if total > 0 and loaded == total else 1


if __name__ == "__main__":
    sys.exit(main())
