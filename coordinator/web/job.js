// One job (/jobs/<id>, /jobs/<id>/frames/<n>): its summary and actions,
// the flipbook of finished frames, the live tile heat map of the selected
// frame, charts of render time and error estimate per frame, the
// preview-first dispatch order against the finish order, the scene plan
// (what `dusk-render explain` says, with the job's overrides) and the
// failures. Without a frame in the path, the heat map follows the frame
// being rendered; choosing a frame pins it (and puts it in the path).

import { api, isMissingRoute } from "./api.js";
import { chart } from "./chart.js";
import { Flipbook } from "./flipbook.js";
import { HeatMap } from "./heatmap.js";
import { actions, jobDuration, priorityField, progress } from "./jobui.js";
import { badge, dateTime, duration, errorBox, h, loading, note, number, replace, throttle, timeOfDay } from "./ui.js";

export function mount(root, { params, events, navigate }) {
  const id = Number(params.job);
  let pinnedFrame = params.frame !== undefined ? Number(params.frame) : null;
  let job = null;
  let flipbook = null;
  let heatmap = null;
  let followFrame = null;
  let alive = true;
  const liveFailures = [];

  document.title = `Job ${id} · dusk`;
  const head = h("div", { class: "job-head" }, loading(`Loading job ${id}…`));
  const flipSection = section("flipbook", "Flipbook");
  const heatSection = section("tiles", "Tiles");
  const chartSection = section("charts", "Per frame");
  const orderSection = section("order", "Dispatch order");
  const planSection = section("plan", "Plan");
  const failSection = section("failures", "Failures");
  const frameSelect = h("select", { id: "frame-select", "aria-label": "Frame shown on the heat map" });
  const followNote = h("span", { class: "help follow-note" });
  replace(
    root,
    h("p", { class: "crumbs" }, h("a", { href: "/jobs" }, "Jobs"), " / ", `Job ${id}`),
    head,
    h("div", { class: "job-grid" }, flipSection.el, heatSection.el),
    chartSection.el,
    h("div", { class: "job-grid" }, orderSection.el, failSection.el),
    planSection.el,
  );
  frameSelect.addEventListener("change", () => pick(Number(frameSelect.value)));

  function section(key, title) {
    const body = h("div", { class: "section-body" });
    const el = h("section", { class: `panel panel-${key}`, "aria-labelledby": `h-${key}` }, h("h2", { id: `h-${key}` }, title), body);
    return { el, body };
  }

  /** The user chose a frame: pin the heat map to it and put it in the path. */
  function pick(frame) {
    if (!job) return;
    navigate(`/jobs/${id}/frames/${frame}`, { replace: pinnedFrame !== null });
  }

  function heatFrame() {
    if (pinnedFrame !== null) return pinnedFrame;
    if (followFrame !== null) return followFrame;
    const frames = job.frames || [];
    const rendering = frames.find((f) => f.state === "rendering");
    const pending = frames.find((f) => f.state === "pending");
    const done = frames.filter((f) => f.state === "done");
    const f = rendering || (done.length ? done[done.length - 1] : null) || pending || frames[0];
    return f ? f.frame : 0;
  }

  async function loadJob() {
    try {
      const fresh = await api(`/v1/jobs/${id}`);
      if (!alive) return;
      job = fresh;
    } catch (e) {
      if (!alive) return;
      if (!job) {
        replace(head, h("h1", {}, `Job ${id}`), errorBox(e, e.status === 404 ? "No such job" : "The job could not be loaded"));
        for (const s of [flipSection, heatSection, chartSection, orderSection, planSection, failSection]) s.el.hidden = true;
      } else if (e.status === 404) {
        replace(head, h("h1", {}, `Job ${id}`), errorBox(e, "This job is gone (deleted)"));
      } else {
        console.warn(`dusk: job ${id} could not be refreshed: ${e.message}`);
      }
      return;
    }
    renderHead();
    if (!flipbook) {
      flipbook = new Flipbook({ job, onPick: pick });
      replace(flipSection.body, flipbook.element);
      heatmap = new HeatMap({ job });
      replace(
        heatSection.body,
        h("div", { class: "frame-picker" }, h("label", { for: "frame-select" }, "Frame"), frameSelect, followNote),
        heatmap.element,
      );
      heatmap.load(heatFrame());
    }
    // A missed event must not leave the heat map stale: reload it when the
    // frame's state in the summary differs from the tiles shown.
    const shown = (job.frames || []).find((f) => f.frame === heatmap.frame);
    const stale = shown && ((shown.state === "done" && !heatmap.complete()) || (heatmap.generation !== undefined && shown.generation !== heatmap.generation));
    if (stale) heatmap.load(heatmap.frame, { quiet: true });
    flipbook.setFrames(job.frames || []);
    if (pinnedFrame !== null) flipbook.showFrame(pinnedFrame);
    renderFrameSelect();
    renderCharts();
    renderFailures();
  }

  function renderHead() {
    const split = job.split === "frame" ? "one task a frame" : `${job.split.tile}×${job.split.tile} tiles`;
    document.title = `${job.name || "job"} (job ${id}) · dusk`;
    replace(
      head,
      h("div", { class: "job-title" }, h("h1", {}, `#${job.id} ${job.name || "job"}`), badge(job.state)),
      job.error ? errorBox(new Error(job.error), "Failed") : null,
      job.warning ? h("p", { class: "message warning", role: "status" }, "⚠ ", job.warning) : null,
      h("div", { class: "job-progress" }, progress(job), h("span", {}, `${job.frames_done} / ${job.frames_total} frames`)),
      h(
        "dl",
        { class: "facts" },
        fact("Size", `${job.width}×${job.height}, ${split}, ${job.format || "png"}`),
        fact("Tiles/s", number(job.tiles_per_second, 2)),
        fact("ETA", job.eta_seconds ? duration(job.eta_seconds) : "–"),
        fact("Priority", priorityField(job, (updated) => Object.assign(job, updated))),
        fact("Submitted by", job.submitted_by || "–"),
        fact("Submitted", dateTime(job.created)),
        fact("Duration", duration(jobDuration(job))),
      ),
      h(
        "p",
        { class: "help build-line" },
        job.build ? `Rendered by ${job.build}` : "No worker has leased from it yet",
        job.requires && job.requires.length ? ` · requires ${job.requires.join(", ")}` : "",
      ),
      verificationLine(job.verification),
      actions(job, (updated, action) => {
        if (action === "delete") navigate("/jobs");
        else if (updated) {
          Object.assign(job, updated);
          renderHead();
          refreshJob();
        } else refreshJob();
      }),
    );
  }

  /**
   * How much of the job was verified by re-rendering (what `dusk status`
   * prints as `verified …`): nothing from a coordinator without
   * verification, or with no tile sampled yet.
   */
  function verificationLine(v) {
    if (!v || !v.sampled) return null;
    const parts = [`${v.matched || 0} of ${v.sampled} sampled tiles rendered again and identical`];
    for (const [key, what] of [
      ["mismatched", "different"],
      ["pending", "waiting for another worker"],
      ["dropped", "dropped"],
      ["convicted", "convicted a worker"],
      ["undecided", "undecided"],
      ["suspect_frames", "suspect frames rendering again"],
    ]) {
      if (v[key]) parts.push(`${v[key]} ${what}`);
    }
    const alarm = v.mismatched || v.convicted || v.undecided || v.suspect_frames;
    return h(
      "p",
      { class: alarm ? "verify-line message warning" : "help verify-line", "data-verification": "" },
      h("strong", {}, "Verified: "),
      parts.join(" · "),
    );
  }

  function fact(term, value) {
    return h("div", { class: "fact" }, h("dt", {}, term), h("dd", {}, value));
  }

  function renderFrameSelect() {
    const frames = job.frames || [];
    const shown = heatFrame();
    if (frameSelect.options.length !== frames.length) {
      replace(
        frameSelect,
        frames.map((f) => h("option", { value: f.frame }, `${f.frame} (${timeOfDay(f.time)})`)),
      );
    }
    for (const option of frameSelect.options) {
      const f = frames.find((x) => String(x.frame) === option.value);
      if (f) option.textContent = `${f.frame} (${timeOfDay(f.time)}), ${f.state}`;
    }
    frameSelect.value = String(shown);
    followNote.textContent = pinnedFrame === null ? "following the frame being rendered" : "";
  }

  function renderCharts() {
    const frames = (job.frames || []).filter((f) => f.state === "done");
    const wall = frames.map((f) => [f.frame, f.wall_seconds || null]);
    const cpu = frames.map((f) => [f.frame, f.cpu_seconds || null]);
    const rmse = frames.map((f) => [f.frame, f.rmse ?? null]);
    replace(
      chartSection.body,
      h(
        "div",
        { class: "charts" },
        h(
          "figure",
          {},
          chart({ label: "Render time per frame", xLabel: "frame", yLabel: "seconds", xInteger: true, series: [{ name: "wall", points: wall }, { name: "CPU", points: cpu }] }),
          h("figcaption", {}, "Render time per frame (summed over its tiles): wall and CPU seconds"),
        ),
        h(
          "figure",
          {},
          chart({ label: "Error estimate per frame", xLabel: "frame", yLabel: "rmse", xInteger: true, series: [{ name: "rmse", points: rmse, index: 2 }] }),
          h("figcaption", {}, "Estimated error per frame (rmse of the pixel mean, from the renderer's passes)"),
        ),
      ),
    );
  }

  async function renderOrder() {
    let timeline;
    try {
      timeline = await api(`/v1/jobs/${id}/timeline`);
    } catch (e) {
      if (!alive) return;
      replace(
        orderSection.body,
        isMissingRoute(e) ? note("This coordinator has no dispatch timeline yet (GET /v1/jobs/{id}/timeline): the order frames were sent out in cannot be shown.") : errorBox(e, "The dispatch order could not be loaded"),
      );
      return;
    }
    if (!alive) return;
    const frames = timeline.frames || [];
    const finished = frames.filter((f) => f.finished).sort((a, b) => a.finished - b.finished);
    const rank = new Map(finished.map((f, i) => [f.frame, i]));
    const points = frames.filter((f) => rank.has(f.frame)).map((f) => [f.dispatch, rank.get(f.frame)]);
    const byDispatch = [...frames].sort((a, b) => a.dispatch - b.dispatch);
    const list = (items) => items.slice(0, 24).map((f) => f.frame).join(", ") + (items.length > 24 ? ", …" : "");
    replace(
      orderSection.body,
      h(
        "figure",
        {},
        chart({ label: "Dispatch order against finish order", xLabel: "sent out (position)", yLabel: "finished (position)", xInteger: true, line: false, series: [{ name: "frame", points, line: false, index: 3 }] }),
        h("figcaption", {}, "Each dot a frame: when it was sent out in the preview-first order against when it finished. On the diagonal: finished in the order sent."),
      ),
      h("dl", { class: "orders" }, h("dt", {}, "Sent out"), h("dd", {}, list(byDispatch) || "–"), h("dt", {}, "Finished"), h("dd", {}, list(finished) || "none yet")),
    );
  }

  async function renderPlan() {
    let plan;
    try {
      plan = await api(`/v1/jobs/${id}/plan`);
    } catch (e) {
      if (!alive) return;
      replace(
        planSection.body,
        isMissingRoute(e) ? note("This coordinator cannot explain a job's scene yet (GET /v1/jobs/{id}/plan).") : errorBox(e, "The plan could not be loaded"),
      );
      return;
    }
    if (!alive) return;
    const overrides = Object.entries(plan.overrides || {});
    replace(
      planSection.body,
      overrides.length
        ? h("p", {}, "Overrides: ", overrides.map(([k, v], i) => [i ? ", " : "", h("code", {}, `${k} = ${JSON.stringify(v)}`)]))
        : h("p", { class: "help" }, "No overrides: the scene as written."),
      h("pre", { class: "plan", tabindex: 0, "aria-label": "What dusk-render explain says of this job's scene" }, plan.plan || ""),
    );
  }

  let failedFramesSeen = "";
  const failureLogs = new Map(); // frame → [attempt rows]
  async function renderFailures() {
    const failedFrames = (job.frames || []).filter((f) => f.state === "failed").map((f) => f.frame);
    const key = failedFrames.join(",") + "|" + liveFailures.length;
    if (key === failedFramesSeen) return;
    failedFramesSeen = key;
    const frames = [...new Set([...failedFrames, ...liveFailures.map((l) => l.frame)])].slice(0, 12);
    await Promise.all(
      frames.map(async (frame) => {
        try {
          const answer = await api(`/v1/jobs/${id}/frames/${frame}/attempts`);
          failureLogs.set(
            frame,
            answer.tasks.flatMap((t) => t.attempts.filter((a) => a.outcome === "failed").map((a) => ({ ...a, tile: t.tile }))),
          );
        } catch (e) {
          failureLogs.set(frame, { error: e });
        }
      }),
    );
    if (!alive) return;
    const items = [];
    for (const frame of frames) {
      const rows = failureLogs.get(frame);
      if (!rows) continue;
      if (rows.error) {
        items.push(h("li", {}, errorBox(rows.error, `Frame ${frame}'s attempts could not be loaded`)));
        continue;
      }
      for (const a of rows) {
        items.push(
          h(
            "li",
            { class: "failure" },
            h("div", {}, h("strong", {}, `Frame ${frame}, tile ${a.tile}`), ` · attempt ${a.attempt} · ${a.worker || "?"} · ${dateTime(a.ended || a.started)}`),
            h("p", { class: "attempt-message" }, a.message || "(no message)"),
            a.log ? h("details", {}, h("summary", {}, "Render log"), h("pre", { class: "log" }, a.log)) : null,
          ),
        );
      }
    }
    const failedTasks = (job.tasks && job.tasks.failed) || 0;
    replace(
      failSection.body,
      items.length
        ? h("ol", { class: "failures" }, items)
        : h("p", { class: "help" }, failedTasks ? `${failedTasks} task(s) failed for good.` : "No failures: every attempt so far has either rendered its tile or is still running."),
      frames.length >= 12 ? note("Only the first 12 frames with failures are shown; `dusk log JOB FRAME` shows any frame's.") : null,
    );
  }

  const refreshJob = throttle(loadJob, 1000);
  const refreshOrder = throttle(renderOrder, 3000);

  const unsubscribe = events.subscribe((batch) => {
    if (!job) return;
    const tiles = [];
    let mine = false;
    for (const { type, data } of batch) {
      if (type === "resync") {
        refreshJob();
        refreshOrder();
        if (heatmap && heatmap.frame !== null) heatmap.load(heatmap.frame, { quiet: true });
        continue;
      }
      if (data.job !== id) continue;
      mine = true;
      if (type === "tile") {
        tiles.push(data);
        // Following: stay on a frame until its tiles are all in, then
        // move to the next frame a worker starts on.
        const settled = followFrame === null || (heatmap && heatmap.frame === followFrame && heatmap.complete());
        if (pinnedFrame === null && data.state === "rendering" && data.frame !== followFrame && settled) {
          followFrame = data.frame;
        }
      } else if (type === "frame") {
        refreshOrder();
      } else if (type === "job") {
        if (data.change === "deleted") {
          replace(head, h("h1", {}, `Job ${id}`), errorBox(new Error("This job was deleted."), "Gone"));
          return;
        }
        if (data.change === "requeued" && heatmap) heatmap.load(heatmap.frame, { quiet: true });
      } else if (type === "log" && data.outcome === "failed") {
        liveFailures.push(data);
      }
    }
    if (!mine) return;
    if (heatmap) {
      const want = heatFrame();
      if (want !== heatmap.frame) {
        // Following the render to another frame: swap the tiles quietly.
        heatmap.load(want, { quiet: true });
        frameSelect.value = String(want);
      } else heatmap.apply(tiles);
    }
    refreshJob();
  });

  loadJob().then(() => {
    if (!alive || !job) return;
    renderOrder();
    renderPlan();
  });

  return {
    route(next) {
      if (Number(next.job) !== id) return false;
      pinnedFrame = next.frame !== undefined ? Number(next.frame) : null;
      if (job && heatmap) {
        heatmap.load(heatFrame());
        if (pinnedFrame !== null) flipbook.showFrame(pinnedFrame);
        renderFrameSelect();
      }
      return true;
    },
    unmount() {
      alive = false;
      unsubscribe();
      if (flipbook) flipbook.destroy();
    },
  };
}
