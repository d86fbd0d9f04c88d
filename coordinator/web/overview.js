// The farm overview (/): queue depth, jobs and workers by state, tiles a
// minute over the last hour, the jobs in progress and the most recently
// finished frames. The snapshot is GET /v1/farm; on a coordinator without
// it the page says so and counts what it can from the first page of jobs
// and of workers. Events refresh it at most every two seconds.

import { api, isMissingRoute, query } from "./api.js";
import { chart } from "./chart.js";
import { progress } from "./jobui.js";
import { ago, badge, duration, errorBox, h, loading, note, number, replace, throttle } from "./ui.js";

const JOB_STATES = ["running", "queued", "paused", "done", "failed", "cancelled"];
const WORKER_STATES = ["rendering", "idle", "draining", "drained", "offline", "quarantined"];

export function mount(root, { events }) {
  document.title = "Farm · dusk";
  let alive = true;
  const status = h("div", { "aria-live": "polite" }, loading("Loading the farm…"));
  const cards = h("div", { class: "cards" });
  const rate = h("section", { class: "panel", "aria-labelledby": "h-rate" }, h("h2", { id: "h-rate" }, "Tiles a minute, last hour"));
  const rateBody = h("div");
  rate.append(rateBody);
  const active = h("section", { class: "panel", "aria-labelledby": "h-active" }, h("h2", { id: "h-active" }, "Jobs in progress"));
  const activeBody = h("div");
  active.append(activeBody);
  const recent = h("section", { class: "panel", "aria-labelledby": "h-recent" }, h("h2", { id: "h-recent" }, "Recently finished frames"));
  const recentBody = h("div");
  recent.append(recentBody);
  replace(root, h("h1", {}, "Farm"), status, cards, h("div", { class: "overview-grid" }, rate, active), recent);

  async function load() {
    let farm = null;
    let missing = false;
    let jobs = null;
    try {
      [farm, jobs] = await Promise.all([
        api("/v1/farm").catch((e) => {
          if (isMissingRoute(e)) {
            missing = true;
            return null;
          }
          throw e;
        }),
        api(`/v1/jobs${query({ limit: 100 })}`),
      ]);
      if (missing) farm = await fallback(jobs);
    } catch (e) {
      if (alive) replace(status, errorBox(e, "The farm could not be loaded"));
      return;
    }
    if (!alive) return;
    replace(status, missing ? note("This coordinator has no farm summary yet (GET /v1/farm): counts below are from the newest 100 jobs and the first 1000 workers; no rate history or recent frames.") : null);
    renderCards(farm);
    renderRate(farm, missing);
    renderActive(jobs.jobs);
    renderRecent(farm, missing);
  }

  async function fallback(jobs) {
    const workers = await api(`/v1/workers${query({ limit: 1000 })}`);
    const farm = { jobs: {}, tasks: { queued: 0, leased: 0 }, workers: {}, tiles_per_minute: [], recent_frames: [] };
    for (const j of jobs.jobs) {
      farm.jobs[j.state] = (farm.jobs[j.state] || 0) + 1;
      farm.tasks.queued += j.tasks.queued;
      farm.tasks.leased += j.tasks.leased;
    }
    for (const w of workers.workers) farm.workers[w.state] = (farm.workers[w.state] || 0) + 1;
    return farm;
  }

  function card(title, rows, main) {
    return h(
      "section",
      { class: "card", "aria-label": title },
      h("h2", {}, title),
      main !== undefined ? h("p", { class: "big" }, String(main)) : null,
      h("ul", { class: "card-rows" }, rows.map(([label, n, cls]) => h("li", { class: cls || "" }, h("span", {}, label), h("strong", {}, String(n ?? 0))))),
    );
  }

  function renderCards(farm) {
    const j = farm.jobs || {};
    const w = farm.workers || {};
    const t = farm.tasks || {};
    replace(
      cards,
      card(
        "Queue",
        t.runnable !== undefined
          ? [["tasks queued, runnable", t.runnable], ["queued in paused jobs", Math.max(0, (t.queued || 0) - t.runnable)], ["tasks rendering", t.leased]]
          : [["tasks queued", t.queued], ["tasks rendering", t.leased]],
        t.runnable ?? t.queued ?? 0,
      ),
      card("Jobs", JOB_STATES.map((s) => [s, j[s] || 0, `state-${s}`]), (j.running || 0) + (j.queued || 0) + (j.paused || 0)),
      card("Workers", WORKER_STATES.filter((s) => (s !== "drained" && s !== "quarantined") || w[s]).map((s) => [s, w[s] || 0, `state-${s}`]), (w.rendering || 0) + (w.idle || 0) + (w.draining || 0)),
    );
    cards.querySelector(".card:nth-child(1) .big").after(h("p", { class: "help" }, "tasks waiting for a worker"));
    cards.querySelector(".card:nth-child(2) .big").after(h("p", { class: "help" }, "active (running, queued or paused)"));
    cards.querySelector(".card:nth-child(3) .big").after(h("p", { class: "help" }, "online"));
  }

  function renderRate(farm, missing) {
    const points = (farm.tiles_per_minute || []).map(([t, n]) => [(t - Date.now() / 1000) / 60, n]);
    if (missing) {
      replace(rateBody, note("Needs GET /v1/farm."));
      return;
    }
    replace(
      rateBody,
      points.length
        ? chart({ label: "Tiles accepted a minute", xLabel: "minutes ago", yLabel: "tiles/min", series: [{ name: "tiles", points, dots: points.length < 30 }], xFormat: (v) => String(Math.round(-v)) })
        : h("p", { class: "help" }, "No tile accepted in the last hour."),
    );
  }

  function renderActive(jobs) {
    const list = jobs.filter((j) => ["running", "queued", "paused"].includes(j.state)).slice(0, 8);
    replace(
      activeBody,
      list.length
        ? h(
            "ul",
            { class: "active-jobs" },
            list.map((j) =>
              h(
                "li",
                {},
                h("div", { class: "active-head" }, h("a", { href: `/jobs/${j.id}` }, `#${j.id} ${j.name || "job"}`), badge(j.state)),
                progress(j),
                h("div", { class: "help" }, `${j.frames_done} / ${j.frames_total} frames · ${number(j.tiles_per_second, 2)} tiles/s · ETA ${j.eta_seconds ? duration(j.eta_seconds) : "–"}`),
              ),
            ),
          )
        : h("p", { class: "help" }, "Nothing in progress. ", h("a", { href: "/jobs" }, "All jobs")),
    );
  }

  function renderRecent(farm, missing) {
    const frames = farm.recent_frames || [];
    replace(
      recentBody,
      frames.length
        ? h(
            "ul",
            { class: "recent" },
            frames.map((f) =>
              h(
                "li",
                {},
                h(
                  "a",
                  { href: `/jobs/${f.job}/frames/${f.frame}`, "aria-label": `Frame ${f.frame} of ${f.name || `job ${f.job}`}, finished ${ago(f.finished)}` },
                  h("img", { src: thumb(f.thumbnail_url, 160), alt: "", loading: "lazy" }),
                  h("span", { class: "recent-name" }, f.name || `job ${f.job}`),
                  h("span", { class: "help" }, `frame ${f.frame} · ${ago(f.finished)}`),
                ),
              ),
            ),
          )
        : missing
          ? note("Needs GET /v1/farm.")
          : h("p", { class: "help" }, "No frame finished yet."),
    );
  }

  function thumb(url, size) {
    const u = new URL(url || "", location.origin);
    u.searchParams.set("size", String(size));
    return u.pathname + u.search;
  }

  const refresh = throttle(load, 2000);
  const unsubscribe = events.subscribe((batch) => {
    if (batch.some((e) => e.type !== "log")) refresh();
  });
  const poll = setInterval(refresh, 30000);
  load();
  return {
    unmount() {
      alive = false;
      unsubscribe();
      clearInterval(poll);
    },
  };
}
