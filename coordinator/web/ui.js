// Small DOM and formatting helpers every page shares. Elements are built
// with `h()` from text, never from HTML strings, so a job or worker name
// cannot inject markup (and nothing needs the inline scripts or styles the
// coordinator's Content-Security-Policy forbids); errors are shown with `errorBox()`, so a failed
// request leaves a message where the panel would have been, never a blank.

/** `h("a", {href: "/jobs", class: "x", onclick: f}, "text", child)`. */
export function h(tag, attrs = {}, ...children) {
  const ns = SVG_TAGS.has(tag) ? "http://www.w3.org/2000/svg" : null;
  const node = ns ? document.createElementNS(ns, tag) : document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith("on") && typeof value === "function") {
      node.addEventListener(key.slice(2), value);
    } else if (key === "style") {
      // Through the CSSOM: the coordinator's Content-Security-Policy
      // (style-src 'self') refuses style attributes written as markup.
      if (typeof value === "string") node.style.cssText = value;
      else Object.assign(node.style, value);
    } else if (key === "dataset") {
      Object.assign(node.dataset, value);
    } else if (key === "value" && !ns) {
      node.value = value;
    } else {
      node.setAttribute(key, value === true ? "" : String(value));
    }
  }
  append(node, children);
  return node;
}

const SVG_TAGS = new Set([
  "svg", "g", "rect", "line", "polyline", "path", "circle", "text", "title", "defs", "pattern",
]);

function append(node, children) {
  for (const child of children) {
    if (child === null || child === undefined || child === false) continue;
    if (Array.isArray(child)) append(node, child);
    else node.append(child instanceof Node ? child : String(child));
  }
}

/** Replaces every child of `node`. */
export function replace(node, ...children) {
  node.replaceChildren();
  append(node, children);
  return node;
}

/** A panel that says what went wrong (an ApiError or any Error). */
export function errorBox(error, what = "") {
  const message = error && error.message ? error.message : String(error);
  const code = error && error.code ? ` (${error.code})` : "";
  return h(
    "div",
    { class: "message error", role: "alert" },
    what ? h("strong", {}, `${what}: `) : null,
    message,
    code,
  );
}

/** A quiet note, e.g. a route this coordinator does not have yet. */
export function note(text) {
  return h("p", { class: "message note" }, text);
}

export function loading(what = "Loading…") {
  return h("p", { class: "loading", "aria-live": "polite" }, what);
}

/** 17.5 → "17:30" (a time of day in hours, wrapped into 0–24). */
export function timeOfDay(hours) {
  if (hours === null || hours === undefined || !Number.isFinite(hours)) return "–";
  let minutes = Math.round((((hours % 24) + 24) % 24) * 60);
  if (minutes === 24 * 60) minutes = 0;
  const hh = String(Math.floor(minutes / 60)).padStart(2, "0");
  const mm = String(minutes % 60).padStart(2, "0");
  return `${hh}:${mm}`;
}

/** Seconds as "0.42 s", "3 min 05 s", "2 h 10 min". */
export function duration(seconds) {
  if (seconds === null || seconds === undefined || !Number.isFinite(seconds)) return "–";
  if (seconds < 10) return `${seconds.toFixed(seconds < 1 ? 2 : 1)} s`;
  if (seconds < 60) return `${Math.round(seconds)} s`;
  const s = Math.round(seconds);
  if (s < 3600) return `${Math.floor(s / 60)} min ${String(s % 60).padStart(2, "0")} s`;
  return `${Math.floor(s / 3600)} h ${String(Math.floor((s % 3600) / 60)).padStart(2, "0")} min`;
}

/** A unix time as local "2026-12-17 15:20:04". */
export function dateTime(unix) {
  if (!unix) return "–";
  const d = new Date(unix * 1000);
  const pad = (n) => String(n).padStart(2, "0");
  return (
    `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ` +
    `${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`
  );
}

/** A unix time as "12 s ago", "5 min ago". */
export function ago(unix) {
  if (!unix) return "never";
  const seconds = Math.max(0, Date.now() / 1000 - unix);
  if (seconds < 60) return `${Math.round(seconds)} s ago`;
  if (seconds < 3600) return `${Math.round(seconds / 60)} min ago`;
  if (seconds < 86400) return `${Math.round(seconds / 3600)} h ago`;
  return dateTime(unix);
}

export function number(value, digits = 1) {
  if (value === null || value === undefined || !Number.isFinite(value)) return "–";
  return value.toFixed(digits);
}

/** A state as a coloured badge ("running", "done", "failed", …). */
export function badge(state) {
  return h("span", { class: `badge state-${state}` }, state);
}

/**
 * Runs `fn` at most once per `ms`, the last call winning (trailing edge),
 * so a burst of events for one job costs one request.
 */
export function throttle(fn, ms) {
  let timer = null;
  let pending = false;
  return (...args) => {
    pending = true;
    if (timer) return;
    timer = setTimeout(() => {
      timer = null;
      if (pending) {
        pending = false;
        fn(...args);
      }
    }, ms);
  };
}

/**
 * A modal question in a <dialog>: resolves to the value of the input
 * (or true without one) when confirmed, null when cancelled.
 */
export function ask({ title, text, confirm = "OK", danger = false, input = null }) {
  return new Promise((resolve) => {
    const field = input
      ? h("input", {
          type: "text",
          id: "dialog-input",
          name: "value",
          required: true,
          placeholder: input.placeholder || "",
          "aria-describedby": "dialog-text",
          autocomplete: "off",
        })
      : null;
    const dialog = h(
      "dialog",
      { class: "dialog", "aria-labelledby": "dialog-title" },
      h(
        "form",
        { method: "dialog" },
        h("h2", { id: "dialog-title" }, title),
        h("p", { id: "dialog-text" }, text),
        field ? h("label", { for: "dialog-input" }, input.label) : null,
        field,
        h(
          "div",
          { class: "dialog-buttons" },
          h("button", { type: "button", value: "cancel", class: "button", onclick: () => dialog.close("cancel") }, "Cancel"),
          h("button", { type: "submit", value: "ok", class: danger ? "button danger" : "button primary" }, confirm),
        ),
      ),
    );
    dialog.addEventListener("close", () => {
      const ok = dialog.returnValue === "ok";
      dialog.remove();
      resolve(ok ? (field ? field.value.trim() : true) : null);
    });
    document.body.append(dialog);
    dialog.showModal();
    (field || dialog.querySelector("button[value=cancel]")).focus();
  });
}

/** A short message at the bottom of the screen that fades by itself. */
export function toast(text, kind = "info") {
  let area = document.getElementById("toasts");
  if (!area) {
    area = h("div", { id: "toasts", role: "status", "aria-live": "polite" });
    document.body.append(area);
  }
  const item = h("div", { class: `toast toast-${kind}` }, text);
  area.append(item);
  setTimeout(() => item.remove(), kind === "error" ? 8000 : 4000);
}
