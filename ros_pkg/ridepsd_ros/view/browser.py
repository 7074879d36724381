"""A headless Chromium for screenshots of the page (Debian's ``chromium`` and
``chromium-driver``; Selenium drives it)."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

__all__ = ["BROWSER", "DRIVER", "available", "headless_chromium"]

BROWSER = "/usr/bin/chromium"
DRIVER = "/usr/bin/chromedriver"
# what a closed network needs: no background connections, no first-run work
FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
)


def available() -> str | None:
    """None when a headless Chromium can be started here, else why not."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install 'ridepsd[view]')"
    missing = [p for p in (BROWSER, DRIVER) if not Path(p).exists()]
    if missing:
        return f"{' and '.join(missing)} not found (Debian: apt install chromium chromium-driver)"
    return None


class headless_chromium:  # a context manager, named like open
    """``with headless_chromium(width, height) as driver:`` a Selenium WebDriver on a
    fresh profile, removed afterwards."""

    def __init__(self, width: int = 1400, height: int = 1700):
        self.size = (width, height)

    def __enter__(self):
        from selenium import webdriver

        self.profile = tempfile.mkdtemp(prefix="ridepsd-chromium-")
        options = webdriver.ChromeOptions()
        options.binary_location = BROWSER
        for flag in (*FLAGS, f"--user-data-dir={self.profile}"):
            options.add_argument(flag)
        options.add_argument(f"--window-size={self.size[0]},{self.size[1]}")
        self.driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(DRIVER))
        return self.driver

    def __exit__(self, *exc):
        self.driver.quit()
        shutil.rmtree(self.profile, ignore_errors=True)
