"""Screenshots of report pages, taken with headless Chromium (the browser the tests use).

    ndso reproduce --out results
    python examples/report_screenshots.py results --ids 4.1-set2 4.4 --out docs/img

Each picture is the top of an experiment's section of ``report.html``: its heading, outcome and
claims, and its first figure (for a run that breaks a limit, the joints with the inset on the
excess). Needs Selenium (``pip install -e ".[test]"`` installs it, or ``pip install selenium``)
and chromium and chromedriver (Debian: ``apt-get install chromium chromium-driver``).
"""

from __future__ import annotations

import argparse
import base64
import io
import shutil
import sys
import tempfile
from pathlib import Path


def browser(width: int = 1200, height: int = 1000):
    """A headless Chromium driven by Selenium through the OS's chromedriver."""
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        sys.exit('needs Selenium: pip install selenium (or pip install -e ".[test]", which has it)')

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver_path = shutil.which("chromedriver")
    if not (chromium and driver_path):
        sys.exit("needs chromium and chromedriver on the PATH (apt-get install chromium chromium-driver)")
    opts = webdriver.ChromeOptions()
    opts.binary_location = chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run", "--hide-scrollbars",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--window-size={width},{height}", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 f"--user-data-dir={tempfile.mkdtemp(prefix='ndso-chromium-')}"):  # fmt: skip
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(driver_path), options=opts)


def section_top(driver, exp_id: str) -> dict:
    """The page region [CSS px] from the section's heading to the bottom of its first figure."""
    box = driver.execute_script(
        """
        const s = document.getElementById(arguments[0]);
        if (!s) return null;
        const img = s.querySelector('img');
        const top = s.getBoundingClientRect().top + window.scrollY;
        const end = (img || s).getBoundingClientRect().bottom + window.scrollY;
        const r = s.getBoundingClientRect();
        return {x: Math.max(0, r.left + window.scrollX - 8), y: Math.max(0, top - 8), width: r.width + 16,
                height: end - top + 16};
        """,
        exp_id,
    )
    if box is None:
        sys.exit(f"report.html has no section {exp_id!r}")
    return box


def main(argv: list[str] | None = None) -> int:
    """Write <out>/report-<id>.png for every id."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("results", help="a folder written by `ndso reproduce` (holds report.html)")
    p.add_argument("--ids", nargs="+", default=["4.1-set2", "4.4"])
    p.add_argument("--out", default="docs/img")
    args = p.parse_args(argv)
    from PIL import Image

    page = Path(args.results) / "report.html"
    if not page.is_file():
        sys.exit(f"no {page}: run `ndso reproduce --out {args.results}` first")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    driver = browser()
    try:
        driver.get(page.resolve().as_uri())
        driver.execute_script("return new Promise(r => setTimeout(r, 1000));")  # images decoded
        for exp_id in args.ids:
            clip = section_top(driver, exp_id) | {"scale": 1}
            shot = driver.execute_cdp_cmd("Page.captureScreenshot",
                                          {"format": "png", "clip": clip, "captureBeyondViewport": True})  # fmt: skip
            with Image.open(io.BytesIO(base64.b64decode(shot["data"]))) as im:
                small = im.convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT,
                                                   dither=Image.Dither.NONE)  # fmt: skip
            target = out / f"report-{exp_id}.png"
            small.save(target, optimize=True)
            print(f"wrote {target} ({small.width}×{small.height} px, {target.stat().st_size // 1024} KiB)")
    finally:
        driver.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main())
