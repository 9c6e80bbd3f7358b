"""Headless Chromium for voxfuse serve's page (tests/browser/test_viewer.py and
bench/bench_viewer.py): Debian's chromium, chromium-driver and python3-selenium, a skip (exit
77, CTest's skip code) with a message when one is missing, the URL `voxfuse serve` prints,
and a driver."""
import os
import re
import shutil
import sys
import time


def skip(why):
    print("SKIP: " + why + " (install with VOXFUSE_WITH_BROWSER=1 scripts/install-deps.sh)")
    sys.exit(77)


try:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
except ImportError:
    skip("python3-selenium is not installed")

CHROMIUM = shutil.which("chromium")
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
if not CHROMIUM or not os.path.exists(DRIVER):
    skip("chromium or chromium-driver is not installed")


def served_url(server, limit_s):
    """The URL a `voxfuse serve` process (stdout piped, text) prints, or None."""
    t0 = time.time()
    while time.time() - t0 < limit_s:
        line = server.stdout.readline()
        if not line:
            return None
        m = re.search(r"open (http://\S+)", line)
        if m:
            return m.group(1)
    return None


def chrome(script_timeout_s):
    """A headless Chromium at 1100x1000."""
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1100,1000",
              "--disable-dev-shm-usage"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    driver.set_script_timeout(script_timeout_s)
    return driver
