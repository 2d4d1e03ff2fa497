"""A screenshot of the viewer in headless Chromium, checked to show a rendered 3-D view and plot
(design.md §7.5).

    python -m gcs_scripts.view.screenshot FILE.rrd OUT.png [--width 1280 --height 720] [--timeout 120]

Serves FILE.rrd on loopback (:func:`gcs_scripts.view.stream.serve_recording_file`), opens it in
Debian's Chromium (``/usr/bin/chromium``, ``apt-get install chromium``; driven by playwright, no
browser download) with software WebGL (SwiftShader), waits until :func:`render_check` passes on
the page, and writes the PNG. Every request that would leave 127.0.0.1 is blocked and reported.
The README's picture is ``navig8 fly paper --in-process --wind paper --rrd out/paper.rrd``, then
``python -m gcs_scripts.view.screenshot out/paper.rrd docs/img/viewer-paper.png``.
"""

from __future__ import annotations

import argparse
import io
import sys
import time
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["CHROMIUM", "CHROMIUM_ARGS", "RenderCheck", "render_check", "capture", "main"]

CHROMIUM = "/usr/bin/chromium"
#: Headless, sandbox-free (CI runs as root), no GPU (SwiftShader's software WebGL), nothing fetched
#: in the background.
CHROMIUM_ARGS = ("--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 "--disable-quic", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-default-apps")
#: The layout's regions as fractions of the page (x0, y0, x1, y1): the 3-D view fills the left
#: three fifths, the position-error plot is the top of the right column.
VIEW3D = (0.18, 0.12, 0.58, 0.92)
PLOT = (0.64, 0.10, 0.98, 0.26)
#: The desired path's colour, as :mod:`gcs_scripts.view.stream` draws it.
PATH_RGB = (40, 120, 230)
#: The error series' colours (x, y, z), as :mod:`gcs_scripts.view.stream` draws them.
SERIES_RGB = ((220, 60, 60), (60, 170, 60), (60, 90, 220))


@dataclass
class RenderCheck:
    """What a screenshot shows: the 3-D region's spread of brightness and of colours, and the
    plot region's pixels in the series colours."""

    view3d_std: float
    view3d_colours: int
    view3d_path_px: int
    plot_series_px: int
    ok: bool = field(default=False)


def _region(img: np.ndarray, box) -> np.ndarray:
    h, w = img.shape[:2]
    return img[int(box[1] * h):int(box[3] * h), int(box[0] * w):int(box[2] * w)]


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int32)


def render_check(png: bytes) -> RenderCheck:
    """Is the 3-D view rendered (not blank: brightness spread > 2, > 30 distinct colours, > 30
    pixels within 50 of the desired path's colour) and the position-error plot drawn (> 150 pixels
    within 40 of a series colour)?"""
    img = _pixels(png)
    v3 = _region(img, VIEW3D)
    lum = v3.mean(axis=2)
    colours = len(np.unique((v3[..., 0] << 16) | (v3[..., 1] << 8) | v3[..., 2]))
    pl = _region(img, PLOT)
    series = sum(int(np.sum(np.all(np.abs(pl - np.array(c)) <= 40, axis=2))) for c in SERIES_RGB)
    path = int(np.sum(np.all(np.abs(v3 - np.array(PATH_RGB)) <= 50, axis=2)))
    chk = RenderCheck(float(lum.std()), colours, path, series)
    chk.ok = (chk.view3d_std > 2.0 and chk.view3d_colours > 30 and chk.view3d_path_px > 30
              and chk.plot_series_px > 150)
    return chk


def capture(url: str, out_png: Path | None = None, *, width: int = 1280, height: int = 720,
            timeout_s: float = 120.0, settle_s: float = 3.0) -> tuple[bytes, RenderCheck, list[str]]:
    """Open ``url`` in headless Chromium and wait until :func:`render_check` passes and the plots
    stay the same over ``settle_s`` (the recording has loaded); returns (PNG, its check, the
    blocked external URLs). Raises TimeoutError with the last check if it never passes."""
    from playwright.sync_api import sync_playwright

    blocked: list[str] = []

    def _route(route):
        host = urllib.parse.urlparse(route.request.url).hostname
        if host in ("127.0.0.1", "localhost"):
            route.continue_()
        else:
            blocked.append(route.request.url)
            route.abort()

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.route("**/*", _route)
            page.goto(url, wait_until="load", timeout=timeout_s * 1000)
            page.wait_for_selector("canvas", timeout=timeout_s * 1000)
            deadline = time.monotonic() + timeout_s
            chk, last = None, None
            while time.monotonic() < deadline:  # rendered, and the plots no longer change (all loaded)
                png = page.screenshot(timeout=timeout_s * 1000)
                chk = render_check(png)
                plots = _region(_pixels(png), PLOT)
                if chk.ok and last is not None and np.array_equal(plots, last):
                    break
                last = plots
                time.sleep(settle_s)
            else:
                if out_png is not None:  # what it showed, for the error report
                    Path(out_png).with_suffix(".failed.png").write_bytes(png)
                raise TimeoutError(f"the viewer did not render within {timeout_s:g} s: {chk}")
        finally:
            browser.close()
    if out_png is not None:
        out_png = Path(out_png)
        out_png.parent.mkdir(parents=True, exist_ok=True)
        out_png.write_bytes(_small_png(png))
    return png, chk, blocked


def _small_png(png: bytes) -> bytes:
    """The screenshot as a 256-colour PNG (a third of the size, the same picture to the eye)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.open(io.BytesIO(png)).convert("RGB").quantize(256).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_scripts.view.screenshot",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path, help="a recording (navig8 fly --rrd FILE)")
    ap.add_argument("out", type=Path, help="the PNG to write")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--timeout", type=float, default=120.0, metavar="S")
    a = ap.parse_args(argv)
    from playwright.sync_api import Error as PlaywrightError

    from gcs_scripts.view.stream import ViewerUnavailable, serve_recording_file

    try:
        url = serve_recording_file(a.rrd, note=lambda s: None)
        _, chk, blocked = capture(url, a.out, width=a.width, height=a.height, timeout_s=a.timeout)
    except (ViewerUnavailable, FileNotFoundError, ValueError, TimeoutError, PlaywrightError) as exc:
        print(f"screenshot: {exc}", file=sys.stderr)
        return 1
    print(f"wrote {a.out} ({a.out.stat().st_size} bytes): {chk}; blocked external requests: {blocked}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
