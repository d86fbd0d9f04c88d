// The live tile heat map of one frame: every tile of the frame as pending,
// rendering (with the worker's name), done or failed, a done tile coloured
// by its render time or by its error estimate (a toggle), filled in as tile
// events arrive. A tile is chosen by click or keyboard (arrow keys move
// between tiles, Enter or Space opens it) to show its attempts and logs.
// The snapshot is GET /v1/jobs/{id}/frames/{n}/attempts (tasks in
// row-major order, the index tile events carry).

import { api } from "./api.js";
import { ramp } from "./chart.js";
import { dateTime, duration, errorBox, h, loading, number, replace, throttle } from "./ui.js";

const STATE_OF_TASK = { queued: "pending", leased: "rendering", done: "done", failed: "failed", cancelled: "cancelled" };
const METRICS = {
  time: { label: "render time (wall)", key: "wall", format: (v) => duration(v) },
  error: { label: "error estimate (rmse)", key: "rmse", format: (v) => number(v, 4) },
};

function tileFromTask(task) {
  const attempts = task.attempts || [];
  const last = attempts[attempts.length - 1];
  const done = [...attempts].reverse().find((a) => a.outcome === "done");
  return {
    task: task.task,
    tile: task.tile,
    rect: task.rect,
    state: STATE_OF_TASK[task.state] || task.state,
    worker: last && (task.state === "leased" || task.state === "done") ? last.worker : null,
    wall: done ? (done.wall_seconds ?? done.seconds ?? null) : null,
    cpu: done ? (done.cpu_seconds ?? null) : null,
    rmse: done ? (done.rmse ?? null) : null,
    failures: task.failures || 0,
    lastError: task.last_error || null,
  };
}

export class HeatMap {
  constructor({ job }) {
    this.job = job;
    this.frame = null;
    this.tiles = [];
    this.metric = "time";
    this.selected = null; // tile index shown in the detail panel
    this.focusIndex = 0;
    this.columns = 1;
    this.loadToken = 0;
    this.title = h("h3", { id: "heatmap-title" }, "Tiles");
    this.svg = h("svg", { class: "heatmap", role: "group", "aria-labelledby": "heatmap-title" });
    this.legend = h("div", { class: "legend-row" });
    this.summary = h("p", { class: "tile-summary", "aria-live": "polite" });
    this.detail = h("div", { class: "tile-detail", "aria-live": "polite" });
    this.status = h("div");
    const radio = (value, text) =>
      h(
        "label",
        { class: "toggle" },
        h("input", {
          type: "radio",
          name: `heat-metric-${job.id}`,
          value,
          checked: value === this.metric,
          onchange: () => {
            this.metric = value;
            this.draw();
          },
        }),
        text,
      );
    this.element = h(
      "div",
      { class: "heatmap-panel" },
      h("div", { class: "heatmap-head" }, this.title, h("fieldset", { class: "metric" }, h("legend", {}, "Colour by"), radio("time", "render time"), radio("error", "error estimate"))),
      this.status,
      h("div", { class: "heatmap-body" }, h("div", { class: "heatmap-wrap" }, this.svg, this.legend, this.summary), this.detail),
    );
    this.svg.addEventListener("keydown", (e) => this.key(e));
    this.refetch = throttle(() => this.load(this.frame, { quiet: true }), 1500);
    this.refreshDetail = throttle(() => this.showDetail(this.selected, { quiet: true }), 800);
  }

  /** Loads frame `frame`'s tiles (the snapshot). */
  async load(frame, { quiet = false } = {}) {
    const token = ++this.loadToken;
    if (frame !== this.frame) {
      this.selected = null;
      this.focusIndex = 0;
      replace(this.detail, h("p", { class: "help" }, "Choose a tile (click, or arrow keys and Enter) to see its attempts and logs."));
    }
    this.frame = frame;
    if (!quiet) replace(this.status, loading("Loading tiles…"));
    let answer;
    try {
      answer = await api(`/v1/jobs/${this.job.id}/frames/${frame}/attempts`);
    } catch (e) {
      if (token !== this.loadToken) return;
      replace(this.title, `Tiles of frame ${frame}`);
      replace(this.status, errorBox(e, `The tiles of frame ${frame} could not be loaded`));
      return;
    }
    if (token !== this.loadToken) return;
    replace(this.status);
    replace(this.title, `Tiles of frame ${frame}`);
    this.generation = answer.generation;
    this.frameState = answer.state;
    const tiles = answer.tasks.map(tileFromTask);
    const layout = (list) => list.map((t) => `${t.task}:${t.rect.join(",")}`).join(";");
    const same = this.cells && frame === this.shownFrame && answer.generation === this.shownGeneration && layout(tiles) === layout(this.tiles);
    if (same) {
      // A snapshot read before a tile event that has been applied since
      // must not take a finished tile back.
      tiles.forEach((t, i) => {
        if (this.tiles[i].state === "done" && t.state !== "done") tiles[i] = this.tiles[i];
      });
    }
    this.shownFrame = frame;
    this.shownGeneration = answer.generation;
    this.tiles = tiles;
    const firstRowY = this.tiles.length ? this.tiles[0].rect[1] : 0;
    this.columns = Math.max(1, this.tiles.filter((t) => t.rect[1] === firstRowY).length);
    // The same tiles (a refresh): recolour them in place, keeping focus.
    if (same) this.draw();
    else this.build();
    if (this.selected !== null) this.refreshDetail();
  }

  /** Whether every tile of the frame shown is done. */
  complete() {
    return this.tiles.length > 0 && this.tiles.every((t) => t.state === "done");
  }

  /** Applies a batch of tile events (any job, any frame). */
  apply(events) {
    let changed = false;
    for (const e of events) {
      if (e.job !== this.job.id || e.frame !== this.frame) continue;
      // The tile by its task (every event names it), else by its index.
      const i = e.task !== undefined ? this.tiles.findIndex((x) => x.task === e.task) : (e.tile ?? -1);
      const t = this.tiles[i];
      if (!t) {
        this.refetch(); // a tile we do not know: the frame was requeued, or not loaded yet
        continue;
      }
      t.state = e.state;
      if (e.state === "rendering") t.worker = e.worker || t.worker;
      if (e.state === "done") {
        t.worker = e.worker || t.worker;
        t.wall = e.wall_seconds ?? t.wall;
        t.cpu = e.cpu_seconds ?? t.cpu;
        t.rmse = e.rmse ?? t.rmse;
      }
      if (e.state === "pending") t.worker = null;
      if (e.state === "failed") t.failures += 1;
      changed = true;
      if (this.selected === i) this.refreshDetail();
    }
    if (changed) this.draw();
  }

  build() {
    const w = this.job.width || 1;
    const hgt = this.job.height || 1;
    this.svg.setAttribute("viewBox", `0 0 ${w} ${hgt}`);
    this.svg.setAttribute("width", w);
    this.svg.setAttribute("height", hgt);
    const defs = h(
      "defs",
      {},
      h(
        "pattern",
        { id: `hatch-${this.job.id}`, width: 8, height: 8, patternUnits: "userSpaceOnUse", patternTransform: `rotate(45) scale(${Math.max(1, w / 400)})` },
        h("rect", { class: "hatch-bg", width: 8, height: 8 }),
        h("line", { class: "hatch-line", x1: 0, y1: 0, x2: 0, y2: 8 }),
      ),
    );
    this.svg.replaceChildren(defs);
    this.cells = this.tiles.map((t, i) => {
      const [x, y, tw, th] = t.rect;
      const g = h("g", { class: "tile", role: "button", tabindex: i === this.focusIndex ? 0 : -1, dataset: { tile: i } });
      const rect = h("rect", { x, y, width: tw, height: th });
      const label = h("text", { x: x + tw / 2, y: y + th / 2, "text-anchor": "middle", "dominant-baseline": "central" });
      const tip = h("title");
      g.append(rect, label, tip);
      g.addEventListener("click", () => this.choose(i));
      g.addEventListener("focus", () => (this.focusIndex = i));
      this.svg.append(g);
      return { g, rect, label, tip };
    });
    this.draw();
  }

  draw() {
    if (!this.cells) return;
    const metric = METRICS[this.metric];
    const values = this.tiles.filter((t) => t.state === "done" && Number.isFinite(t[metric.key])).map((t) => t[metric.key]);
    const lo = values.length ? Math.min(...values) : 0;
    const hi = values.length ? Math.max(...values) : 1;
    const counts = { pending: 0, rendering: 0, done: 0, failed: 0, cancelled: 0 };
    this.tiles.forEach((t, i) => {
      const { g, rect, label, tip } = this.cells[i];
      counts[t.state] = (counts[t.state] || 0) + 1;
      g.setAttribute("class", `tile tile-${t.state}${this.selected === i ? " selected" : ""}`);
      let fill = null;
      let text = "";
      if (t.state === "done") {
        const v = t[metric.key];
        fill = Number.isFinite(v) ? ramp(hi > lo ? (v - lo) / (hi - lo) : 0.5) : null;
        if (!Number.isFinite(v)) g.classList.add("no-value");
      } else if (t.state === "rendering") {
        fill = `url(#hatch-${this.job.id})`;
        text = t.worker || "";
      } else if (t.state === "failed") {
        text = "✕";
      }
      rect.style.fill = fill || "";
      label.textContent = text;
      // As large as fits the tile: a seventh of its height, or its width
      // across the worker's name (about 0.6 em a character).
      const [, , tw, th] = t.rect;
      label.style.fontSize = `${Math.max(4, Math.min(th / 7, tw / (0.62 * Math.max(4, text.length + 3))))}px`;
      const desc = this.describe(t);
      tip.textContent = desc;
      g.setAttribute("aria-label", desc);
    });
    replace(
      this.legend,
      h("span", { class: "swatch-item" }, h("span", { class: "swatch tile-pending" }), "pending"),
      h("span", { class: "swatch-item" }, h("span", { class: "swatch tile-rendering" }), "rendering"),
      h("span", { class: "swatch-item" }, h("span", { class: "swatch tile-failed" }), "failed"),
      h(
        "span",
        { class: "swatch-item ramp-item" },
        `done, ${metric.label}: `,
        h("span", { class: "ramp-end" }, values.length ? metric.format(lo) : "–"),
        h("span", { class: "ramp", "aria-hidden": "true" }),
        h("span", { class: "ramp-end" }, values.length ? metric.format(hi) : "–"),
      ),
    );
    const total = this.tiles.length;
    this.summary.textContent =
      `${counts.done} of ${total} tiles done` +
      (counts.rendering ? `, ${counts.rendering} rendering` : "") +
      (counts.failed ? `, ${counts.failed} failed` : "") +
      (counts.pending ? `, ${counts.pending} pending` : "") +
      (this.metric === "error" && counts.done && !values.length ? " (no error estimate: one pass, or a coordinator without tile estimates)" : "");
  }

  describe(t) {
    const where = `tile ${t.tile} (${t.rect[2]}×${t.rect[3]} at ${t.rect[0]},${t.rect[1]})`;
    switch (t.state) {
      case "done":
        return `${where}: done${t.worker ? ` by ${t.worker}` : ""}, ${duration(t.wall)}${t.rmse !== null && t.rmse !== undefined ? `, rmse ${number(t.rmse, 4)}` : ""}`;
      case "rendering":
        return `${where}: rendering${t.worker ? ` on ${t.worker}` : ""}`;
      case "failed":
        return `${where}: failed${t.lastError ? `: ${t.lastError}` : ""}`;
      default:
        return `${where}: ${t.state}`;
    }
  }

  key(e) {
    const n = this.tiles.length;
    if (!n) return;
    let i = this.focusIndex;
    switch (e.key) {
      case "ArrowLeft":
        i -= 1;
        break;
      case "ArrowRight":
        i += 1;
        break;
      case "ArrowUp":
        i -= this.columns;
        break;
      case "ArrowDown":
        i += this.columns;
        break;
      case "Home":
        i = 0;
        break;
      case "End":
        i = n - 1;
        break;
      case "Enter":
      case " ":
        this.choose(i);
        e.preventDefault();
        return;
      default:
        return;
    }
    e.preventDefault();
    i = Math.max(0, Math.min(n - 1, i));
    this.cells[this.focusIndex].g.setAttribute("tabindex", -1);
    this.focusIndex = i;
    this.cells[i].g.setAttribute("tabindex", 0);
    this.cells[i].g.focus();
  }

  choose(i) {
    this.selected = i;
    this.focusIndex = i;
    this.cells.forEach((c, k) => c.g.setAttribute("tabindex", k === i ? 0 : -1));
    this.draw();
    this.showDetail(i);
  }

  async showDetail(i, { quiet = false } = {}) {
    if (i === null || i === undefined) return;
    const frame = this.frame;
    if (!quiet) replace(this.detail, loading(`Loading tile ${i}…`));
    let answer;
    try {
      answer = await api(`/v1/jobs/${this.job.id}/frames/${frame}/attempts`);
    } catch (e) {
      replace(this.detail, errorBox(e, `Tile ${i}'s attempts could not be loaded`));
      return;
    }
    if (frame !== this.frame || i !== this.selected) return;
    const task = answer.tasks[i];
    if (!task) {
      replace(this.detail, errorBox(new Error(`frame ${frame} has no tile ${i}`)));
      return;
    }
    const t = tileFromTask(task);
    replace(
      this.detail,
      h("h4", {}, `Tile ${i} of frame ${frame}`),
      h("p", {}, this.describe({ ...t, ...(this.tiles[i] && this.tiles[i].state === "rendering" ? { state: "rendering", worker: this.tiles[i].worker } : {}) })),
      t.cpu !== null ? h("p", { class: "help" }, `CPU time ${duration(t.cpu)}`) : null,
      task.attempts.length === 0
        ? h("p", { class: "help" }, "No attempt yet: the tile waits for a worker.")
        : h(
            "ol",
            { class: "attempts" },
            task.attempts.map((a) =>
              h(
                "li",
                { class: `attempt outcome-${a.outcome}` },
                h("div", {}, h("strong", {}, `Attempt ${a.attempt}`), ` · ${a.outcome} · ${a.worker || "?"} · ${dateTime(a.started)}`, a.seconds !== null ? ` · ${duration(a.seconds)}` : ""),
                a.message ? h("p", { class: "attempt-message" }, a.message) : null,
                a.log ? h("details", {}, h("summary", {}, "Render log"), h("pre", { class: "log" }, a.log)) : h("p", { class: "help" }, "No render log."),
              ),
            ),
          ),
    );
  }
}
