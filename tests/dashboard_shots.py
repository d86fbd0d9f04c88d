"""Screenshots of the dashboard (`make dashboard-shots`): starts a local farm
(a coordinator and two single-threaded workers in a temporary folder),
renders sample scenes on it (the keyframed animation of
scenes/keyframes.json and two stills), and photographs each page (sign-in,
farm overview, jobs, one job, workers) in light and dark mode into
docs/dashboard/ with Debian's Chromium. A last, larger job is left
running while the pages are taken, so they show a farm at work.

A third worker is a faulty machine (`DUSK_FAULT_CORRUPT_TILES=1`, a fault
switch of test builds, as tests/test_dashboard.py -k quarantined uses):
with a share of the tiles checked by re-rendering, it is caught and
quarantined before the pages are taken, so they show its badge and
evidence, and the job pages their verification.

Usage: DUSK_BIN=target/debug .venv/bin/python tests/dashboard_shots.py --out docs/dashboard
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import time
from pathlib import Path

import requests

sys.path.insert(0, str(Path(__file__).resolve().parent))

from browser import PageLog, launch, sign_in  # noqa: E402
from farm import ROOT, Coordinator, Worker, submit, wait_until  # noqa: E402
from playwright.sync_api import Page, sync_playwright  # noqa: E402

SCENES = ROOT / "scenes"
VIEWPORT = {"width": 1366, "height": 860}
# Enough checks to catch the faulty worker within its first few tiles,
# few enough not to slow the sample renders much.
VERIFY_FRACTION = "0.3"
FAULTY = {"DUSK_FAULT_CORRUPT_TILES": "1"}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "dashboard")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="dusk-shots-") as tmp:
        coordinator = Coordinator(
            Path(tmp) / "farm", args=["--verify-fraction", VERIFY_FRACTION]
        ).start()
        # The faulty machine first, so that the first tiles are its own.
        workers = [Worker(coordinator, "render-3", env=FAULTY).start()]
        workers += [Worker(coordinator, f"render-{i}").start() for i in (1, 2)]
        try:
            shoot(coordinator, args.out)
        finally:
            for w in workers:
                w.kill(signal.SIGTERM)
            coordinator.kill(signal.SIGTERM)
    print(f"screenshots in {args.out}")
    return 0


def shoot(coordinator: Coordinator, out: Path) -> None:
    def job(*args: str) -> int:
        return submit(coordinator, *args)

    animation = job(
        str(SCENES / "keyframes.json"),
        *("--frames", "0-19", "--size", "256x192", "--tile", "64"),
        *("--name", "keyframes preview"),
    )
    still = job(
        str(SCENES / "reflections.json"),
        *("--size", "256x192", "--tile", "64", "--name", "reflections"),
    )
    job(str(SCENES / "dof.json"), "--size", "192x144", "--name", "depth of field")
    wait_until(
        "the faulty worker quarantined",
        lambda: worker_state(coordinator, "render-3") == "quarantined",
        timeout=300,
    )
    wait_until(
        "the sample renders",
        lambda: all(coordinator.job(j)["state"] == "done" for j in (animation, still)),
        timeout=600,
    )
    # A larger job at work while the pages are taken, and one waiting.
    busy = job(
        str(SCENES / "keyframes.json"),
        *("--frames", "0-19", "--size", "384x288", "--tile", "96", "--aa", "8"),
        *("--name", "keyframes final", "--priority", "5"),
    )
    waiting = job(str(SCENES / "glossy.json"), "--size", "256x192", "--name", "glossy")
    r = coordinator_post(coordinator, f"/v1/jobs/{waiting}/pause")
    assert r < 300, r
    wait_until(
        "the busy job's first frame",
        lambda: coordinator.job(busy)["frames_done"] >= 2,
        timeout=300,
    )

    with sync_playwright() as p:
        browser = launch(p)
        for scheme in ("light", "dark"):
            context = browser.new_context(
                base_url=coordinator.url, viewport=VIEWPORT, color_scheme=scheme
            )
            page = context.new_page()
            log = PageLog(page)
            log.allow("response", r"GET .*/v1/session -> 401")
            log.allow("console", r"status of 401.*/v1/session")
            page.goto("/")
            page.wait_for_selector("#token")
            page.fill("#token", "")
            page.screenshot(path=str(out / f"signin-{scheme}.png"))
            sign_in(context.request, coordinator.url, coordinator.token("client"))

            take(page, "/", ".recent img", out / f"overview-{scheme}.png", full=True)
            take(page, "/jobs", f"tr[data-job='{busy}']", out / f"jobs-{scheme}.png")
            take(
                page,
                f"/jobs/{animation}/frames/10",
                ".heatmap .tile-done",
                out / f"job-{scheme}.png",
                full=True,
            )
            take(
                page, f"/jobs/{busy}", ".heatmap .tile", out / f"job-live-{scheme}.png"
            )
            take(page, "/workers", "tr[data-worker]", out / f"workers-{scheme}.png")
            if log.problems:
                print("the page logged problems:", *log.problems, sep="\n  ")
            context.close()
        browser.close()


def worker_state(coordinator: Coordinator, name: str) -> str | None:
    r = coordinator.get("/v1/workers")
    r.raise_for_status()
    return next((w["state"] for w in r.json()["workers"] if w["name"] == name), None)


def coordinator_post(coordinator: Coordinator, path: str) -> int:
    r = requests.post(
        coordinator.url + path, headers=coordinator.auth("client"), timeout=30
    )
    return r.status_code


def take(page: Page, path: str, ready: str, file: Path, full: bool = False) -> None:
    page.goto(path)
    page.wait_for_selector(ready)
    # Every image loaded (the event stream never lets the network idle),
    # then a moment for the charts and the live parts to settle.
    page.wait_for_function(
        "() => [...document.images].every((i) => i.complete || i.loading === 'lazy')"
    )
    time.sleep(1.0)
    page.evaluate("document.activeElement && document.activeElement.blur()")
    page.screenshot(path=str(file), full_page=full)
    print(f"  {file}")


if __name__ == "__main__":
    sys.exit(main())
