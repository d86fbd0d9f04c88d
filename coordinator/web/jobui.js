// What the jobs list and the one-job page both show of a job: the progress
// bar split by task state, the priority edited in place, and the action
// buttons (pause, resume, cancel, retry, requeue frames, delete with a
// confirmation), each calling its route and reporting back.

import { api } from "./api.js";
import { ask, h, toast } from "./ui.js";

const TASK_STATES = ["done", "leased", "queued", "failed", "cancelled"];
const TASK_NAMES = { done: "done", leased: "rendering", queued: "queued", failed: "failed", cancelled: "cancelled" };

/** A bar of the job's tasks by state. */
export function progress(job) {
  const tasks = job.tasks || {};
  const total = TASK_STATES.reduce((n, s) => n + (tasks[s] || 0), 0);
  const text = TASK_STATES.filter((s) => tasks[s]).map((s) => `${tasks[s]} ${TASK_NAMES[s]}`).join(", ") || "no tasks";
  const bar = h("div", {
    class: "progress",
    role: "progressbar",
    "aria-valuemin": 0,
    "aria-valuemax": total,
    "aria-valuenow": tasks.done || 0,
    "aria-label": `Tasks of job ${job.id}`,
    "aria-valuetext": text,
    title: text,
  });
  for (const s of TASK_STATES) {
    const n = tasks[s] || 0;
    if (!n || !total) continue;
    bar.append(h("span", { class: `seg seg-${s}`, style: `width: ${((100 * n) / total).toFixed(3)}%` }));
  }
  return bar;
}

/** A number field that PATCHes the job's priority when changed. */
export function priorityField(job, onChanged) {
  const input = h("input", {
    type: "number",
    step: 1,
    class: "priority",
    value: job.priority,
    "aria-label": `Priority of job ${job.id} (higher runs first)`,
    dataset: { job: job.id },
  });
  let saved = job.priority;
  const commit = async () => {
    const value = Number(input.value);
    if (!Number.isInteger(value)) {
      toast(`Priority must be a whole number (job ${job.id}).`, "error");
      input.value = saved;
      return;
    }
    if (value === saved) return;
    input.disabled = true;
    try {
      const updated = await api(`/v1/jobs/${job.id}`, { method: "PATCH", body: { priority: value } });
      saved = updated.priority;
      input.value = saved;
      input.classList.add("saved");
      setTimeout(() => input.classList.remove("saved"), 1200);
      onChanged(updated);
    } catch (e) {
      input.value = saved;
      toast(`Job ${job.id}: the priority was not changed: ${e.message}`, "error");
    } finally {
      input.disabled = false;
    }
  };
  input.addEventListener("change", commit);
  input.addEventListener("keydown", (e) => {
    if (e.key === "Enter") commit();
    if (e.key === "Escape") input.value = saved;
  });
  return input;
}

/**
 * The buttons for what can be done to a job in its state. `onDone(job,
 * action)` gets the job as the route answered it (null after a delete).
 */
export function actions(job, onDone) {
  const s = job.state;
  const can = {
    pause: s === "queued" || s === "running",
    resume: s === "paused",
    cancel: s === "queued" || s === "running" || s === "paused",
    retry: s === "failed" || s === "cancelled",
    requeue: true,
    delete: true,
  };
  const label = job.name ? `job ${job.id} (${job.name})` : `job ${job.id}`;
  const button = (action, text, run, cls = "button small") =>
    can[action]
      ? h("button", { type: "button", class: cls, "aria-label": `${text} ${label}`, dataset: { action }, onclick: (e) => run(e.currentTarget) }, text)
      : null;
  const post = (action) => async (btn) => {
    btn.disabled = true;
    try {
      onDone(await api(`/v1/jobs/${job.id}/${action}`, { method: "POST", body: {} }), action);
    } catch (e) {
      toast(`Could not ${action} ${label}: ${e.message}`, "error");
      btn.disabled = false;
    }
  };
  const requeue = async (btn) => {
    const frames = await ask({
      title: `Requeue frames of ${label}`,
      text: "Render these frames again (the old images are served until the new ones are in).",
      confirm: "Requeue",
      input: { label: "Frames (e.g. 3,10-12)", placeholder: "3,10-12" },
    });
    if (!frames) return;
    btn.disabled = true;
    try {
      const answer = await api(`/v1/jobs/${job.id}/requeue`, { method: "POST", body: { frames } });
      toast(`Requeued ${answer.frames.length} frame(s) of ${label}: ${answer.tasks_queued} task(s) queued.` + (answer.warning ? ` ${answer.warning}` : ""));
      onDone(null, "requeue");
    } catch (e) {
      toast(`Could not requeue frames of ${label}: ${e.message}`, "error");
    } finally {
      btn.disabled = false;
    }
  };
  const remove = async (btn) => {
    const ok = await ask({
      title: `Delete ${label}?`,
      text: "This deletes the job, its tasks, logs and every stored frame. It cannot be undone.",
      confirm: "Delete",
      danger: true,
    });
    if (!ok) return;
    btn.disabled = true;
    try {
      await api(`/v1/jobs/${job.id}`, { method: "DELETE" });
      toast(`Deleted ${label}.`);
      onDone(null, "delete");
    } catch (e) {
      toast(`Could not delete ${label}: ${e.message}`, "error");
      btn.disabled = false;
    }
  };
  return h(
    "div",
    { class: "actions", role: "group", "aria-label": `Actions for ${label}` },
    button("pause", "Pause", post("pause")),
    button("resume", "Resume", post("resume")),
    button("cancel", "Cancel", post("cancel")),
    button("retry", "Retry", post("retry")),
    button("requeue", "Requeue…", requeue),
    button("delete", "Delete…", remove, "button small danger"),
  );
}

/** The job's duration: the API's duration_seconds, else from its times. */
export function jobDuration(job) {
  if (Number.isFinite(job.duration_seconds)) return job.duration_seconds;
  if ("started" in job && !job.started) return null; // not leased from yet
  const start = job.started ?? job.created;
  if (!start) return null;
  const end = job.ended ?? (["done", "failed", "cancelled"].includes(job.state) ? null : Date.now() / 1000);
  return end ? Math.max(0, end - start) : null;
}
