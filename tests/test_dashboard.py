"""The web dashboard in real headless Chromium (Debian's package, through
Playwright) against a real coordinator and real workers on loopback.

Every test fails on a console error, an uncaught page exception, a failed
request or an HTTP error answer it did not cause on purpose (the `page`
fixture's PageLog, tests/browser.py). Jobs are small (keyframes.json at
160×120 in 40-pixel tiles, 12 tiles a frame) and workers single-threaded;
the heat map test's job is slowed with --aa so that tiles arrive one by
one rather than in a single burst.
"""

from __future__ import annotations

import json
import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import requests
from axe_playwright_python.sync_playwright import Axe
from browser import PageLog, launch, sign_in
from farm import ROOT, Coordinator, Worker, submit
from farm import wait_until as wait_for
from playwright.sync_api import Browser, BrowserContext, Page, expect, sync_playwright

KEYFRAMES = ROOT / "scenes" / "keyframes.json"
SMALL = ("--size", "160x120", "--tile", "40")
TILES_A_FRAME = 12
TIMEOUT_MS = 20_000
expect.set_options(timeout=TIMEOUT_MS)


class Farm:
    """A coordinator of the test's own; the test starts workers when it
    wants tiles to flow, so a job can be watched from its first tile."""

    def __init__(self, data: Path, env: dict[str, str] | None = None) -> None:
        self.coordinator = Coordinator(data, env=env or {}).start()
        self.workers: list[Worker] = []

    @property
    def url(self) -> str:
        return self.coordinator.url

    def start_worker(self, name: str, env: dict[str, str] | None = None) -> Worker:
        worker = Worker(self.coordinator, name, env=env or {}).start()
        self.workers.append(worker)
        return worker

    def api(self, method: str, path: str, **kwargs: Any) -> requests.Response:
        return requests.request(
            method,
            self.url + path,
            headers=self.coordinator.auth("client"),
            timeout=30,
            **kwargs,
        )

    def job(self, job: int) -> dict[str, Any]:
        return self.coordinator.job(job)

    def submit(self, *args: str) -> int:
        return submit(self.coordinator, str(KEYFRAMES), *SMALL, *args)

    def stop(self) -> None:
        for w in self.workers:
            w.kill(signal.SIGTERM)
        self.coordinator.kill(signal.SIGTERM)


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        try:
            b = launch(p)
        except FileNotFoundError as e:
            # As for the other services (conftest.py): make test requires it.
            if os.environ.get("DUSK_REQUIRE_SERVICES") == "1":
                pytest.fail(f"{e} (DUSK_REQUIRE_SERVICES=1)", pytrace=False)
            pytest.skip(str(e))
        yield b
        b.close()


@pytest.fixture
def farm(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[Farm]:
    """The test's farm; a test parametrized indirectly gives the
    coordinator's environment."""
    f = Farm(tmp_path / "farm", getattr(request, "param", None))
    yield f
    f.stop()


@pytest.fixture
def context(browser: Browser, farm: Farm) -> Iterator[BrowserContext]:
    ctx = browser.new_context(
        base_url=farm.url, viewport={"width": 1366, "height": 900}
    )
    ctx.set_default_timeout(TIMEOUT_MS)
    yield ctx
    ctx.close()


@pytest.fixture
def log(context: BrowserContext) -> Iterator[PageLog]:
    """The test's page with its PageLog; the test fails if anything it did
    not allow went wrong on the page."""
    page = context.new_page()
    page_log = PageLog(page)
    yield page_log
    problems = list(page_log.problems)
    assert not problems, "the page logged problems:\n" + "\n".join(problems)


@pytest.fixture
def page(log: PageLog) -> Page:
    return log.page


@pytest.fixture
def signed_in(context: BrowserContext, farm: Farm, page: Page) -> Page:
    """The page with a session in its cookie jar (signed in as the form
    does), before it has loaded anything."""
    sign_in(context.request, farm.url, farm.coordinator.token("client"))
    return page


def wait_until(what: str, ready: Any, timeout: float = 20.0) -> Any:
    """farm.wait_until, with a timeout in the scale of this file's jobs."""
    return wait_for(what, ready, timeout=timeout)


def time_of_day(hours: float) -> str:
    """As the page shows it (ui.js timeOfDay)."""
    minutes = round((hours % 24) * 60) % (24 * 60)
    return f"{minutes // 60:02d}:{minutes % 60:02d}"


def tile_states(page: Page) -> dict[str, int]:
    return page.evaluate("""() => {
          const n = {};
          for (const g of document.querySelectorAll('.heatmap .tile')) {
            const s = [...g.classList].find((c) => c.startsWith('tile-')).slice(5);
            n[s] = (n[s] || 0) + 1;
          }
          return n;
        }""")


def test_sign_in_and_a_wrong_token_is_refused(
    farm: Farm, page: Page, log: PageLog
) -> None:
    log.allow("response", r"GET .*/v1/session -> 401")
    log.allow("response", r"POST .*/v1/session -> 401")
    log.allow("console", r"status of 401.*/v1/session")
    page.goto("/")
    expect(page.get_by_label("Client token")).to_be_visible()
    expect(page.get_by_role("navigation", name="Main")).to_be_hidden()

    page.get_by_label("Client token").fill("not-the-token")
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("alert")).to_contain_text("refused")
    expect(page.get_by_role("navigation", name="Main")).to_be_hidden()

    page.get_by_label("Client token").fill(farm.coordinator.token("client"))
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="Farm", level=1)).to_be_visible()
    expect(page.get_by_role("navigation", name="Main")).to_be_visible()
    # The session is an HttpOnly cookie: the page's script cannot read it.
    assert "dusk_session" not in page.evaluate("document.cookie")
    assert any(c["name"] == "dusk_session" for c in page.context.cookies())

    page.reload()  # the cookie keeps the page signed in
    expect(page.get_by_role("heading", name="Farm", level=1)).to_be_visible()

    page.get_by_role("button", name="Sign out").click()
    expect(page.get_by_label("Client token")).to_be_visible()
    assert page.context.request.get(f"{farm.url}/v1/session").status == 401


def test_a_worker_token_cannot_sign_in(farm: Farm, page: Page, log: PageLog) -> None:
    log.allow("response", r"GET .*/v1/session -> 401")
    log.allow("response", r"POST .*/v1/session -> 403")
    log.allow("console", r"status of (401|403).*/v1/session")
    page.goto("/jobs")
    page.get_by_label("Client token").fill(farm.coordinator.token("worker"))
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("alert")).to_contain_text("worker token")
    expect(page.get_by_role("navigation", name="Main")).to_be_hidden()
    assert not any(c["name"] == "dusk_session" for c in page.context.cookies())


def test_a_submitted_job_appears_and_its_tiles_fill_in(
    farm: Farm, signed_in: Page
) -> None:
    page = signed_in
    page.goto("/jobs")
    expect(page.get_by_text("No jobs yet")).to_be_visible()
    page.evaluate("window.__noReload = true")

    job = farm.submit("--frames", "0-19x10", "--aa", "12", "--name", "live-tiles")
    row = page.locator(f"tr[data-job='{job}']")
    expect(row).to_contain_text("live-tiles")
    expect(row).to_contain_text("queued")
    expect(row).to_contain_text("@")  # submitted_by: user@host, from the client

    # To the job (a client-side route: still the same document).
    row.get_by_role("link").click()
    expect(page.get_by_role("heading", name="Tiles of frame 0")).to_be_visible()
    page.get_by_label("Frame shown on the heat map").select_option("0")
    expect(page).to_have_url(re.compile(f"/jobs/{job}/frames/0$"))
    wait_until("the heat map's tiles", lambda: tile_states(page) == {"pending": 12})
    # Record every state the heat map passes through as tiles arrive.
    page.evaluate("""() => {
          window.__doneCounts = [];
          const svg = document.querySelector('.heatmap');
          new MutationObserver(() => {
            const n = svg.querySelectorAll('.tile-done').length;
            const seen = window.__doneCounts;
            if (seen[seen.length - 1] !== n) seen.push(n);
          }).observe(svg, {subtree: true, childList: true, attributes: true, attributeFilter: ['class']});
        }""")
    farm.start_worker("w1")
    wait_until(
        "frame 0's tiles all done on the heat map",
        lambda: tile_states(page).get("done") == TILES_A_FRAME,
        timeout=60,
    )
    counts = page.evaluate("window.__doneCounts")
    between = [n for n in counts if 0 < n < TILES_A_FRAME]
    assert len(between) >= TILES_A_FRAME // 2, f"tiles did not fill in: {counts}"
    assert counts == sorted(counts), counts
    assert page.evaluate("window.__noReload") is True

    # A finished tile shows its attempts and render log, by mouse or keyboard.
    page.locator(".heatmap .tile").first.click()
    detail = page.locator(".tile-detail")
    expect(detail).to_contain_text("Tile 0 of frame 0")
    expect(detail).to_contain_text("Attempt 1")
    expect(detail).to_contain_text("done by w1")
    detail.get_by_text("Render log").click()
    expect(detail.locator("pre.log")).to_contain_text("frame 0")
    page.locator(".heatmap .tile").first.focus()
    page.keyboard.press("ArrowRight")
    page.keyboard.press("Enter")
    expect(detail).to_contain_text("Tile 1 of frame 0")

    # The flipbook shows finished frames: both once the job is done.
    wait_until("the job to finish", lambda: farm.job(job)["state"] == "done", 60)
    strip = page.get_by_role("list", name="Finished frames")
    expect(strip.get_by_role("listitem")).to_have_count(2)
    frames = {f["frame"]: f for f in farm.job(job)["frames"]}
    player = page.get_by_role("group", name=re.compile("Flipbook of job"))
    caption = page.locator(".player-caption")
    player.focus()
    page.keyboard.press("Home")
    expect(caption).to_contain_text("Frame 0")
    expect(caption).to_contain_text(time_of_day(frames[0]["time"]))
    page.keyboard.press("ArrowRight")
    expect(caption).to_contain_text("Frame 10")
    expect(caption).to_contain_text(time_of_day(frames[10]["time"]))
    page.keyboard.press("Home")
    expect(caption).to_contain_text("Frame 0")
    page.keyboard.press("End")
    expect(caption).to_contain_text("Frame 10")
    image = page.locator(".player-image")
    expect(image).to_have_attribute("src", re.compile(f"/v1/jobs/{job}/frames/10/"))
    page.wait_for_function(
        "() => { const i = document.querySelector('.player-image');"
        " return i.complete && i.naturalWidth > 0; }"
    )
    # Space plays from the start to the end, then stops.
    page.keyboard.press("Home")
    page.keyboard.press(" ")
    expect(page.get_by_role("button", name="Pause", exact=True)).to_be_visible()
    expect(caption).to_contain_text("Frame 10")
    expect(page.get_by_role("button", name="Play", exact=True)).to_be_visible()


def test_pause_and_resume_from_the_page_take_effect(
    farm: Farm, signed_in: Page, context: BrowserContext
) -> None:
    page = signed_in
    job = farm.submit("--frames", "0-3", "--name", "pausable")
    page.goto(f"/jobs/{job}")
    actions = page.get_by_role("group", name=re.compile(f"Actions for job {job}"))
    actions.get_by_role("button", name="Pause").click()
    wait_until("the job paused at the API", lambda: farm.job(job)["state"] == "paused")
    expect(page.locator(".job-title .badge")).to_have_text("paused")

    # Workers get nothing from a paused job.
    farm.start_worker("w1")
    time.sleep(1.5)
    assert farm.job(job)["tasks"]["done"] == 0

    actions.get_by_role("button", name="Resume").click()
    wait_until("the job done after resuming", lambda: farm.job(job)["state"] == "done")
    expect(page.locator(".job-title .badge")).to_have_text("done")

    # The page's actions carry the CSRF header: without it a cookie alone
    # does nothing.
    r = context.request.post(f"{farm.url}/v1/jobs/{job}/pause")
    assert r.status == 403, r.text()


def test_a_priority_edit_persists(farm: Farm, signed_in: Page) -> None:
    page = signed_in
    job = farm.submit("--frames", "0", "--name", "prioritised")
    page.goto("/jobs")
    field = page.get_by_label(f"Priority of job {job}")
    field.fill("7")
    field.press("Enter")
    wait_until("the priority at the API", lambda: farm.job(job)["priority"] == 7)
    page.reload()
    expect(page.get_by_label(f"Priority of job {job}")).to_have_value("7")


def test_a_coordinator_restart_is_survived(
    farm: Farm, signed_in: Page, log: PageLog
) -> None:
    # While the coordinator is down the stream breaks and reconnects are
    # refused: expected here, and only for the event stream.
    log.allow("requestfailed", r"/v1/events")
    log.allow("console", r"ERR_(CONNECTION_REFUSED|INCOMPLETE_CHUNKED).*/v1/events")
    page = signed_in
    page.goto("/jobs")
    expect(page.locator("#live")).to_have_text("live")
    page.evaluate("window.__noReload = true")
    # Seen through the stream, so the page's EventSource has an event id
    # and reconnects with Last-Event-ID: the replay is what catches up.
    first = farm.submit("--frames", "0", "--name", "before-restart")
    expect(page.locator(f"tr[data-job='{first}']")).to_be_visible()

    farm.coordinator.kill(signal.SIGKILL)
    expect(page.locator("#live")).to_have_text("reconnecting…")
    farm.coordinator.start()
    # Changes made at once, before the page's stream is back: the page
    # must catch up on them (replayed from Last-Event-ID, or a resync).
    second = farm.submit("--frames", "0", "--name", "after-restart")
    assert farm.api("POST", f"/v1/jobs/{first}/pause").status_code == 200

    expect(page.locator("#live")).to_have_text("live", timeout=30_000)
    expect(page.locator(f"tr[data-job='{second}']")).to_contain_text("after-restart")
    expect(page.locator(f"tr[data-job='{first}']")).to_contain_text("paused")
    assert page.evaluate("window.__noReload") is True


def axe_violations(page: Page) -> list[str]:
    """axe-core's serious and critical violations on the page as it is."""
    results = Axe().run(page)
    return [
        f"{v['id']} ({v['impact']}): {v['help']}: "
        + "; ".join(n["target"][0] for n in v["nodes"][:5])
        for v in results.response["violations"]
        if v["impact"] in ("serious", "critical")
    ]


def test_pages_are_accessible_and_errors_are_shown(
    farm: Farm, signed_in: Page, log: PageLog, browser: Browser
) -> None:
    page = signed_in
    job = farm.submit("--frames", "0-19x10", "--name", "accessible")
    farm.start_worker("w1")
    wait_until("the job to finish", lambda: farm.job(job)["state"] == "done", 60)
    problems: list[str] = []
    for scheme in ("light", "dark"):
        page.emulate_media(color_scheme=scheme)
        for path, ready in (
            ("/", ".cards .card"),
            ("/jobs", f"tr[data-job='{job}']"),
            (f"/jobs/{job}/frames/0", ".heatmap .tile-done"),
            ("/workers", "tr[data-worker='w1']"),
        ):
            page.goto(path)
            page.wait_for_selector(ready)
            problems += [f"{path} ({scheme}): {p}" for p in axe_violations(page)]
    signed_out = browser.new_context(base_url=farm.url)
    try:
        form = signed_out.new_page()
        form_log = PageLog(form)
        form_log.allow("response", r"GET .*/v1/session -> 401")
        form_log.allow("console", r"status of 401.*/v1/session")
        form.goto("/")
        form.wait_for_selector("#token")
        problems += [f"sign-in: {p}" for p in axe_violations(form)]
        assert not form_log.problems, form_log.problems
    finally:
        signed_out.close()
    assert not problems, "axe-core found:\n" + "\n".join(problems)

    # An API error is a message on the page, never a blank panel.
    log.allow("response", r"GET .*/v1/jobs/999999 -> 404")
    log.allow("console", r"status of 404.*/v1/jobs/999999")
    page.goto("/jobs/999999")
    expect(page.get_by_role("alert")).to_contain_text("No such job")
    expect(page.get_by_role("alert")).to_contain_text("999999")


def test_jobs_are_filtered_and_paged(farm: Farm, signed_in: Page) -> None:
    page = signed_in
    scene = json.loads((ROOT / "scenes" / "minimal.json").read_text())
    ids = []
    for i in range(26):
        r = farm.api(
            "POST",
            "/v1/jobs",
            json={"scene": scene, "name": f"{'alpha' if i % 2 else 'beta'}-{i}"},
        )
        assert r.status_code == 201, r.text
        ids.append(r.json()["id"])
    assert farm.api("POST", f"/v1/jobs/{ids[3]}/pause").status_code == 200
    page.goto("/jobs")
    rows = page.locator("tr.job-row")
    expect(rows).to_have_count(25)  # a page of 25, newest first
    expect(rows.first).to_have_attribute("data-job", str(ids[-1]))
    page.get_by_role("button", name="Older").click()
    expect(rows).to_have_count(1)
    expect(rows.first).to_have_attribute("data-job", str(ids[0]))
    page.get_by_role("button", name="Newer").click()
    expect(rows).to_have_count(25)

    page.get_by_label("State", exact=True).select_option("paused")
    expect(rows).to_have_count(1)
    expect(rows.first).to_have_attribute("data-job", str(ids[3]))
    page.get_by_label("State", exact=True).select_option("")
    page.get_by_label("Name", exact=True).fill("ALPHA-2")
    expect(page).to_have_url(re.compile(r"/jobs\?name=ALPHA-2$"))
    # alpha-21, alpha-23, alpha-25 (case-insensitive substring)
    expect(rows).to_have_count(3)
    page.reload()  # the filters live in the URL
    expect(page.get_by_label("Name", exact=True)).to_have_value("ALPHA-2")
    expect(rows).to_have_count(3)


def test_a_worker_is_drained_from_the_page(farm: Farm, signed_in: Page) -> None:
    page = signed_in
    worker = farm.start_worker("w1")
    page.goto("/workers")
    row = page.locator("tr[data-worker='w1']")
    expect(row).to_contain_text("idle")
    row.get_by_role("button", name="Drain w1").click()
    assert worker.proc is not None
    worker.proc.wait(timeout=20)  # it heard the drain and exited
    expect(row).to_contain_text("offline")
    expect(row).to_contain_text("drained")
    expect(row.get_by_role("button", name="Drain w1")).to_have_count(0)


@pytest.mark.parametrize("farm", [{"DUSK_VERIFY_FRACTION": "1"}], indirect=True)
def test_a_quarantined_worker_shows_why_and_is_let_back(
    farm: Farm, signed_in: Page
) -> None:
    page = signed_in
    job = farm.submit("--frames", "0-19x5")
    faulty = farm.start_worker("w-bad", env={"DUSK_FAULT_CORRUPT_TILES": "1"})

    def state(name: str) -> dict[str, Any]:
        listed = farm.api("GET", "/v1/workers").json()["workers"]
        return next((w for w in listed if w["name"] == name), {})

    wait_until("its first tiles", lambda: state("w-bad").get("tiles_done", 0) >= 3)
    farm.start_worker("w1")
    farm.start_worker("w2")
    wait_until(
        "w-bad quarantined", lambda: state("w-bad").get("state") == "quarantined"
    )
    faulty.kill(signal.SIGTERM)
    # The job page says what `dusk status` does of its verification.
    page.goto(f"/jobs/{job}")
    verified = page.locator("[data-verification]")
    expect(verified).to_contain_text("sampled tiles rendered again and identical")
    expect(verified).to_contain_text("convicted a worker")
    page.goto("/workers")
    row = page.locator("tr[data-worker='w-bad']")
    expect(row).to_contain_text("quarantined")
    evidence = state("w-bad")["quarantine"]
    expect(row).to_contain_text(f"job {evidence['job']}, frame {evidence['frame']}")
    expect(row).to_contain_text("a third render of the tile")
    expect(page.locator("tr[data-worker='w1']")).not_to_contain_text("quarantined")
    row.get_by_role("button", name="Let w-bad take work again").click()
    expect(row).not_to_contain_text("quarantined")
    assert state("w-bad")["quarantined"] is None
    wait_until("the job done", lambda: farm.job(job)["state"] == "done")


def test_requeue_and_delete_ask_first(farm: Farm, signed_in: Page) -> None:
    page = signed_in
    farm.start_worker("w1")
    job = farm.submit("--frames", "0,10", "--name", "second-thoughts", "--wait")
    page.goto("/jobs")
    actions = page.get_by_role("group", name=f"Actions for job {job} (second-thoughts)")

    actions.get_by_role("button", name="Requeue").click()
    dialog = page.get_by_role("dialog")
    dialog.get_by_label("Frames").fill("10")
    dialog.get_by_role("button", name="Requeue").click()
    expect(dialog).to_have_count(0)
    wait_until(
        "frame 10 requeued",
        lambda: {f["frame"]: f["generation"] for f in farm.job(job)["frames"]}
        == {0: 0, 10: 1},
    )

    actions.get_by_role("button", name="Delete").click()
    page.get_by_role("dialog").get_by_role("button", name="Cancel").click()
    expect(page.get_by_role("dialog")).to_have_count(0)
    assert farm.api("GET", f"/v1/jobs/{job}").status_code == 200
    actions.get_by_role("button", name="Delete").click()
    page.get_by_role("dialog").get_by_role("button", name="Delete").click()
    expect(page.locator(f"tr[data-job='{job}']")).to_have_count(0)
    assert farm.api("GET", f"/v1/jobs/{job}").status_code == 404
