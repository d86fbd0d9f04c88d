// The workers page (/workers): every worker the store knows, a page at a
// time by name, with its state, current task (a link to the job's frame),
// build, tags, host, last seen, tiles a minute over the last hour, seconds
// a tile, failures and a drain action. Worker and tile events refresh the
// page (at most once a second); "last seen" ticks on its own.

import { api, query } from "./api.js";
import { ago, badge, errorBox, h, loading, number, replace, throttle, toast } from "./ui.js";

const PAGE = 50;

export function mount(root, { events }) {
  document.title = "Workers · dusk";
  let cursors = [null];
  let pageIndex = 0;
  let generation = 0;
  let workers = [];
  const status = h("div", { "aria-live": "polite" });
  const body = h("tbody");
  const counts = h("p", { class: "counts" });
  const table = h(
    "table",
    { class: "workers" },
    h("caption", { class: "visually-hidden" }, "Workers by name"),
    h(
      "thead",
      {},
      h("tr", {}, ["Worker", "State", "Task", "Build", "Tags", "Last seen", "Tiles/min (1 h)", "s/tile", "Tiles done", "Failures", "Actions"].map((t) => h("th", { scope: "col" }, t))),
    ),
    body,
  );
  const prev = h("button", { type: "button", class: "button small", onclick: () => go(pageIndex - 1) }, "← Previous");
  const more = h("button", { type: "button", class: "button small", onclick: () => go(pageIndex + 1) }, "Next →");
  const pageLabel = h("span", { class: "page-label" });
  replace(root, h("h1", {}, "Workers"), counts, status, h("div", { class: "table-wrap" }, table), h("nav", { class: "pager", "aria-label": "Pages of workers" }, prev, pageLabel, more));

  async function go(index) {
    const mine = ++generation;
    if (!workers.length) replace(status, loading("Loading workers…"));
    let page;
    try {
      page = await api(`/v1/workers${query({ limit: PAGE, after: cursors[index] })}`);
    } catch (e) {
      if (mine === generation) replace(status, errorBox(e, "The workers could not be loaded"));
      return;
    }
    if (mine !== generation) return;
    pageIndex = index;
    cursors[index + 1] = page.next;
    workers = page.workers;
    replace(status, workers.length ? null : h("p", { class: "empty" }, "No worker has asked for work yet. Start one with `dusk-worker --coordinator URL --token-file worker.token`."));
    const focused = document.activeElement && document.activeElement.dataset ? document.activeElement.dataset.drain : null;
    replace(body, workers.map(row));
    if (focused) {
      const again = body.querySelector(`[data-drain="${CSS.escape(focused)}"]`);
      if (again) again.focus();
    }
    const by = {};
    for (const w of workers) by[w.state] = (by[w.state] || 0) + 1;
    counts.textContent = Object.keys(by).length ? Object.entries(by).map(([s, n]) => `${n} ${s}`).join(" · ") + (page.next || pageIndex ? " (this page)" : "") : "";
    prev.disabled = pageIndex === 0;
    more.disabled = !page.next;
    pageLabel.textContent = `Page ${pageIndex + 1}`;
  }

  function row(w) {
    const t = w.task;
    const task = t
      ? [
          // A check renders an accepted tile again, to verify a worker.
          t.check ? "checking " : "",
          h("a", { href: `/jobs/${t.job}/frames/${t.frame}` }, `job ${t.job}, frame ${t.frame}`, t.tile || t.check ? `, tile ${t.tile}` : "", t.since ? h("span", { class: "help" }, ` (${ago(t.since).replace(" ago", "")})`) : null),
        ]
      : "–";
    const canDrain = w.state === "idle" || w.state === "rendering";
    return h(
      "tr",
      { dataset: { worker: w.name } },
      h("th", { scope: "row" }, w.name, w.host && w.host !== w.name ? h("div", { class: "help" }, `on ${w.host}`) : null),
      h("td", {}, badge(w.state), w.drained && w.state === "offline" ? h("div", { class: "help" }, "drained") : null, quarantine(w)),
      h("td", { class: "task" }, task),
      h("td", { class: "build" }, w.build || "–"),
      h("td", {}, w.tags && w.tags.length ? w.tags.map((tag) => h("span", { class: "tag" }, tag)) : "–"),
      h("td", { class: "time", dataset: { seen: w.last_seen } }, ago(w.last_seen)),
      h("td", { class: "num" }, number((w.tiles_last_hour || 0) / 60, 1)),
      h("td", { class: "num" }, w.seconds_per_tile === null ? "–" : number(w.seconds_per_tile, 2)),
      h("td", { class: "num" }, String(w.tiles_done ?? "–")),
      h("td", { class: "num" }, String(w.failures ?? "–")),
      h(
        "td",
        {},
        canDrain
          ? h(
              "button",
              {
                type: "button",
                class: "button small",
                "aria-label": `Drain ${w.name}: finish its task and exit`,
                dataset: { drain: w.name },
                onclick: async (e) => {
                  const btn = e.currentTarget;
                  btn.disabled = true;
                  try {
                    await api(`/v1/workers/${encodeURIComponent(w.name)}/drain`, { method: "POST", body: {} });
                    toast(`${w.name} will finish its task and exit.`);
                    refresh();
                  } catch (err) {
                    toast(`Could not drain ${w.name}: ${err.message}`, "error");
                    btn.disabled = false;
                  }
                },
              },
              "Drain",
            )
          : w.state === "draining"
            ? h("span", { class: "help" }, "draining…")
            : w.state === "quarantined"
              ? h(
                  "button",
                  {
                    type: "button",
                    class: "button small",
                    "aria-label": `Let ${w.name} take work again`,
                    dataset: { unquarantine: w.name },
                    onclick: async (e) => {
                      const btn = e.currentTarget;
                      btn.disabled = true;
                      try {
                        await api(`/v1/workers/${encodeURIComponent(w.name)}/quarantine`, { method: "DELETE" });
                        toast(`${w.name} may take work again.`);
                        refresh();
                      } catch (err) {
                        toast(`Could not lift ${w.name}'s quarantine: ${err.message}`, "error");
                        btn.disabled = false;
                      }
                    },
                  },
                  "Allow again",
                )
              : null,
      ),
    );
  }

  // Why a worker is quarantined: the tile a third render disagreed on.
  function quarantine(w) {
    const e = w.quarantine;
    if (w.state !== "quarantined" || !e) return null;
    return h(
      "div",
      { class: "help evidence" },
      h("a", { href: `/jobs/${e.job}/frames/${e.frame}` }, `job ${e.job}, frame ${e.frame}`),
      `: a third render of the tile at ${e.rect[0]},${e.rect[1]} agreed with another worker, not with it`,
    );
  }

  const refresh = throttle(() => go(pageIndex), 1000);
  const unsubscribe = events.subscribe((batch) => {
    if (batch.some((e) => e.type === "worker" || e.type === "resync" || (e.type === "tile" && (e.data.state === "rendering" || e.data.state === "done")))) refresh();
  });
  const ticker = setInterval(() => {
    for (const cell of body.querySelectorAll("td[data-seen]")) cell.textContent = ago(Number(cell.dataset.seen));
  }, 5000);
  // States move with time alone (idle → offline after a lease period).
  const poll = setInterval(refresh, 15000);

  go(0);
  return {
    unmount() {
      generation++;
      unsubscribe();
      clearInterval(ticker);
      clearInterval(poll);
    },
  };
}
