// The dashboard's shell: decides between the sign-in form and the app (GET
// /v1/session on load), owns the live event stream, and routes the
// client-side paths (/, /jobs, /jobs/<id>, /jobs/<id>/frames/<n>, /workers)
// with the History API to one page module at a time. A page module exports
// mount(root, ctx) and returns {unmount, route?}: `route(params)` lets a page
// take a change of its own parameters (another frame of the same job)
// without being built again.

import { api, onUnauthorized, setCsrf } from "./api.js";
import { Events } from "./events.js";
import { errorBox, h, replace } from "./ui.js";
import * as overview from "./overview.js";
import * as jobs from "./jobs.js";
import * as job from "./job.js";
import * as workers from "./workers.js";
import * as signin from "./signin.js";

const ROUTES = [
  { pattern: /^\/$/, page: overview, nav: "/" },
  { pattern: /^\/jobs\/?$/, page: jobs, nav: "/jobs" },
  { pattern: /^\/jobs\/(?<job>\d+)(?:\/frames\/(?<frame>\d+))?\/?$/, page: job, nav: "/jobs" },
  { pattern: /^\/workers\/?$/, page: workers, nav: "/workers" },
];

const main = document.getElementById("main");
const header = document.getElementById("bar");
const live = document.getElementById("live");
const events = new Events();
let current = null; // {route, instance}
let session = null;

events.checkSession = async () => {
  try {
    await api("/v1/session");
    return true;
  } catch {
    return false; // a 401 has already sent the page to the sign-in form
  }
};

events.onStatus((status) => {
  const text = { live: "live", connecting: "connecting…", reconnecting: "reconnecting…", stopped: "" }[status];
  live.textContent = text;
  live.className = `live live-${status}`;
  live.title = status === "live" ? "Receiving live updates" : "The live update stream is not connected";
});

onUnauthorized((error) => {
  if (!session) return;
  showSignin("Your session has expired or was ended: sign in again. (" + error.message + ")");
});

document.getElementById("signout").addEventListener("click", async () => {
  try {
    await api("/v1/session", { method: "DELETE" });
  } catch (e) {
    // Signed out already, or the coordinator is away: the form shows either way.
  }
  showSignin("Signed out.");
});

/** Goes to a client-side path (pushState), as a link does. */
export function navigate(path, { replace: replaceState = false } = {}) {
  if (path === location.pathname + location.search) return render(false);
  if (replaceState) history.replaceState(null, "", path);
  else history.pushState(null, "", path);
  render(true);
}

// Links inside the app are routed here, not loaded by the browser.
document.addEventListener("click", (e) => {
  const a = e.target.closest("a[href]");
  if (!a || e.defaultPrevented || e.button !== 0 || e.metaKey || e.ctrlKey || e.shiftKey || e.altKey) return;
  const url = new URL(a.href, location.href);
  if (url.origin !== location.origin || a.target || a.hasAttribute("download")) return;
  if (url.pathname.startsWith("/v1/") || url.pathname.startsWith("/assets/")) return;
  e.preventDefault();
  navigate(url.pathname + url.search);
});

window.addEventListener("popstate", () => render(true));

function render(pageChanged) {
  if (!session) return;
  const path = location.pathname;
  let route = null;
  let params = {};
  for (const r of ROUTES) {
    const m = r.pattern.exec(path);
    if (m) {
      route = r;
      params = { ...(m.groups || {}) };
      break;
    }
  }
  const query = new URLSearchParams(location.search);
  for (const link of header.querySelectorAll("nav a")) {
    if (route && link.getAttribute("href") === route.nav) link.setAttribute("aria-current", "page");
    else link.removeAttribute("aria-current");
  }
  if (current && route && current.route === route && current.instance.route) {
    if (current.instance.route(params, query)) return;
  }
  unmount();
  if (!route) {
    document.title = "Not found · dusk";
    replace(main, h("h1", {}, "Not found"), errorBox(new Error(`Nothing here: ${path}`)), h("p", {}, h("a", { href: "/" }, "To the farm overview")));
    return;
  }
  const root = h("div", { class: "page" });
  replace(main, root);
  try {
    const instance = route.page.mount(root, { params, query, events, navigate, session });
    current = { route, instance: instance || {} };
  } catch (e) {
    console.error(e);
    replace(root, errorBox(e, "This page failed"));
  }
  if (pageChanged) main.focus({ preventScroll: true });
}

function unmount() {
  if (current && current.instance.unmount) current.instance.unmount();
  current = null;
}

function showApp(sessionInfo) {
  session = sessionInfo;
  setCsrf(sessionInfo.csrf);
  header.hidden = false;
  events.start();
  render(false);
}

function showSignin(message = "") {
  session = null;
  setCsrf(null);
  events.stop();
  unmount();
  header.hidden = true;
  document.title = "Sign in · dusk";
  const root = h("div", { class: "page signin-page" });
  replace(main, root);
  signin.mount(root, { message, onSignedIn: showApp });
}

async function start() {
  try {
    showApp(await api("/v1/session", { auth: false }));
  } catch (e) {
    if (e.status === 401) {
      showSignin();
    } else {
      header.hidden = true;
      replace(
        main,
        h("h1", {}, "dusk"),
        errorBox(e, "The coordinator did not answer"),
        h("button", { class: "button", type: "button", onclick: start }, "Try again"),
      );
    }
  }
}

start();
