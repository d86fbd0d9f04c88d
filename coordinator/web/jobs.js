// The jobs list (/jobs): a page of jobs at a time (keyset paging, as the
// API pages), filtered by state and name, each row with its progress by
// task state, rate, ETA, priority edited in place and its actions. Job
// events refetch the rows they name; a submitted job shows at the top of
// the first page without a reload; tile events refresh a row's progress at
// most once a second.

import { api, query } from "./api.js";
import { actions, jobDuration, priorityField, progress } from "./jobui.js";
import { badge, dateTime, duration, errorBox, h, loading, note, number, replace, throttle } from "./ui.js";

const PAGE = 25;
const STATES = ["queued", "running", "paused", "done", "failed", "cancelled"];

export function mount(root, { query: initial, events }) {
  document.title = "Jobs · dusk";
  const state = { state: initial.get("state") || "", name: initial.get("name") || "" };
  let cursors = [null]; // cursors[i]: the `after` of page i
  let pageIndex = 0;
  let next = null;
  let rows = new Map(); // job id → <tr>
  let jobs = new Map();
  let serverFilters = true; // false when this coordinator refuses state/name
  let generation = 0;

  const stateSelect = h(
    "select",
    { id: "filter-state", name: "state" },
    h("option", { value: "" }, "any state"),
    STATES.map((s) => h("option", { value: s }, s)),
  );
  stateSelect.value = state.state;
  const nameInput = h("input", { id: "filter-name", name: "name", type: "search", value: state.name, placeholder: "part of a name", autocomplete: "off" });
  const filters = h(
    "form",
    { class: "filters", role: "search", "aria-label": "Filter jobs", onsubmit: (e) => e.preventDefault() },
    h("label", { for: "filter-state" }, "State"),
    stateSelect,
    h("label", { for: "filter-name" }, "Name"),
    nameInput,
  );
  const status = h("div", { class: "list-status", "aria-live": "polite" });
  const body = h("tbody");
  const table = h(
    "table",
    { class: "jobs" },
    h("caption", { class: "visually-hidden" }, "Jobs, newest first"),
    h(
      "thead",
      {},
      h(
        "tr",
        {},
        ["Job", "State", "Progress", "Tiles/s", "ETA", "Priority", "Submitted by", "Submitted", "Duration", "Actions"].map((t) => h("th", { scope: "col" }, t)),
      ),
    ),
    body,
  );
  const prev = h("button", { type: "button", class: "button small", onclick: () => go(pageIndex - 1) }, "← Newer");
  const more = h("button", { type: "button", class: "button small", onclick: () => go(pageIndex + 1) }, "Older →");
  const pageLabel = h("span", { class: "page-label" });
  const pager = h("nav", { class: "pager", "aria-label": "Pages of jobs" }, prev, pageLabel, more);
  replace(root, h("h1", {}, "Jobs"), filters, status, h("div", { class: "table-wrap" }, table), pager);

  const applyFilters = () => {
    state.state = stateSelect.value;
    state.name = nameInput.value.trim();
    history.replaceState(null, "", `/jobs${query(state)}`);
    cursors = [null];
    go(0);
  };
  stateSelect.addEventListener("change", applyFilters);
  let typing = null;
  nameInput.addEventListener("input", () => {
    clearTimeout(typing);
    typing = setTimeout(applyFilters, 300);
  });

  function matches(job) {
    return (!state.state || job.state === state.state) && (!state.name || (job.name || "").toLowerCase().includes(state.name.toLowerCase()));
  }

  async function fetchPage(after) {
    const filtered = serverFilters && (state.state || state.name);
    const params = { limit: PAGE, after, ...(filtered ? state : {}) };
    try {
      return await api(`/v1/jobs${query(params)}`);
    } catch (e) {
      if (filtered && e.status === 400) {
        // A coordinator without the filters: filter each page here instead.
        serverFilters = false;
        return api(`/v1/jobs${query({ limit: PAGE, after })}`);
      }
      throw e;
    }
  }

  async function go(index) {
    const mine = ++generation;
    if (!rows.size) replace(status, loading("Loading jobs…"));
    let page;
    try {
      page = await fetchPage(cursors[index]);
    } catch (e) {
      if (mine !== generation) return;
      replace(status, errorBox(e, "The jobs could not be loaded"));
      return;
    }
    if (mine !== generation) return;
    pageIndex = index;
    next = page.next;
    cursors[index + 1] = next;
    const shown = serverFilters ? page.jobs : page.jobs.filter(matches);
    replace(
      status,
      serverFilters ? null : note("This coordinator cannot filter jobs (GET /v1/jobs has no state or name filter yet): only this page is filtered."),
      shown.length ? null : h("p", { class: "empty" }, state.state || state.name ? "No job matches these filters." : "No jobs yet. Submit one with `dusk submit SCENE`."),
    );
    const focused = focusKey();
    rows = new Map();
    jobs = new Map();
    replace(body, shown.map((job) => row(job)));
    restoreFocus(focused);
    prev.disabled = pageIndex === 0;
    more.disabled = !next;
    pageLabel.textContent = `Page ${pageIndex + 1}`;
  }

  function row(job) {
    jobs.set(job.id, job);
    const tr = h(
      "tr",
      { dataset: { job: job.id }, class: `job-row state-${job.state}` },
      h("td", {}, h("a", { href: `/jobs/${job.id}` }, h("span", { class: "id" }, `#${job.id} `), job.name || "job")),
      h("td", {}, badge(job.state), job.warning ? h("div", { class: "warning", title: job.warning }, "⚠ ", job.warning) : null),
      h("td", { class: "progress-cell" }, progress(job), h("span", { class: "frames" }, `${job.frames_done} / ${job.frames_total} frames`)),
      h("td", { class: "num" }, number(job.tiles_per_second, 2)),
      h("td", { class: "num" }, job.eta_seconds ? duration(job.eta_seconds) : "–"),
      h("td", {}, priorityField(job, (updated) => update(updated))),
      h("td", {}, job.submitted_by || "–"),
      h("td", { class: "time" }, dateTime(job.created)),
      h("td", { class: "num" }, duration(jobDuration(job))),
      h("td", {}, actions(job, (updated, action) => (action === "delete" ? drop(job.id) : updated ? update(updated) : refetch(job.id)))),
    );
    rows.set(job.id, tr);
    return tr;
  }

  function focusKey() {
    const a = document.activeElement;
    const tr = a && a.closest && a.closest("tr[data-job]");
    if (!tr || !body.contains(tr)) return null;
    return { job: Number(tr.dataset.job), action: a.dataset.action || null, priority: a.classList.contains("priority") };
  }

  function restoreFocus(key) {
    if (!key) return;
    const tr = rows.get(key.job);
    if (!tr) return;
    const target = (key.priority && tr.querySelector("input.priority")) || (key.action && tr.querySelector(`[data-action="${key.action}"]`)) || tr.querySelector("a");
    if (target) target.focus();
  }

  function update(job) {
    const old = rows.get(job.id);
    if (!old) return;
    const a = document.activeElement;
    if (a && a.classList.contains("priority") && old.contains(a)) {
      // Someone is typing a priority: leave the row alone until they are done.
      jobs.set(job.id, job);
      return;
    }
    const key = focusKey();
    const tr = row(job);
    old.replaceWith(tr);
    restoreFocus(key);
  }

  function drop(id) {
    const tr = rows.get(id);
    if (tr) tr.remove();
    rows.delete(id);
    jobs.delete(id);
  }

  async function refetch(id) {
    try {
      const job = await api(`/v1/jobs/${id}`);
      delete job.frames;
      if (serverFilters || matches(job)) update(job);
      else drop(id);
    } catch (e) {
      if (e.status === 404) drop(id);
      else console.warn(`dusk: job ${id} could not be refreshed: ${e.message}`);
    }
  }

  const reloadPage = throttle(() => go(pageIndex), 500);
  const refreshers = new Map();
  function refreshSoon(id) {
    if (!refreshers.has(id)) refreshers.set(id, throttle(() => refetch(id), 1000));
    refreshers.get(id)();
  }

  const unsubscribe = events.subscribe((batch) => {
    for (const { type, data } of batch) {
      if (type === "resync") {
        reloadPage();
      } else if (type === "job") {
        if (data.change === "submitted") {
          if (pageIndex === 0) reloadPage();
        } else if (data.change === "deleted") {
          drop(data.job);
        } else if (rows.has(data.job)) {
          refreshSoon(data.job);
        } else if (pageIndex === 0 && (state.state || state.name)) {
          // It may have come into the filter (a state change).
          reloadPage();
        }
      } else if ((type === "tile" || type === "frame") && rows.has(data.job)) {
        refreshSoon(data.job);
      }
    }
  });
  // Durations and "running" rows move on without events too.
  const ticker = setInterval(() => {
    for (const [id, job] of jobs) if (job.state === "running") refreshSoon(id);
  }, 10000);

  go(0);
  return {
    unmount() {
      unsubscribe();
      clearInterval(ticker);
      generation++;
    },
  };
}
