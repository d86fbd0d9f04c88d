// The one way the page talks to the coordinator. It owns what every request
// needs: the session cookie (same-origin credentials), the CSRF header on
// anything but GET, JSON in and out, and the API's error body
// {"error": {"code", "message"}} turned into an ApiError with a readable
// message. A 401 on any route means the session is gone: the app is told
// (onUnauthorized) and shows the sign-in form with a message.

let csrf = null;
let unauthorized = () => {};

export class ApiError extends Error {
  constructor(status, code, message, path) {
    super(message);
    this.name = "ApiError";
    this.status = status;
    this.code = code;
    this.path = path;
  }
}

/** Where a 401 goes (set once by app.js). */
export function onUnauthorized(handler) {
  unauthorized = handler;
}

/** The CSRF token of the live session, kept in memory only. */
export function setCsrf(token) {
  csrf = token;
}

/**
 * `api("/v1/jobs/7")`, `api("/v1/jobs/7", {method: "PATCH", body: {...}})`.
 * Resolves to the parsed JSON (null for 204), or rejects with an ApiError.
 * `auth: false` leaves a 401 to the caller (sign-in, the session check).
 */
export async function api(path, { method = "GET", body, auth = true, signal } = {}) {
  const headers = { Accept: "application/json" };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  if (method !== "GET" && method !== "HEAD" && csrf) headers["X-Dusk-CSRF"] = csrf;
  let response;
  try {
    response = await fetch(path, {
      method,
      headers,
      body: body === undefined ? undefined : JSON.stringify(body),
      credentials: "same-origin",
      cache: "no-store",
      signal,
    });
  } catch (e) {
    if (e.name === "AbortError") throw e;
    throw new ApiError(0, "network", "The coordinator cannot be reached (is it running?)", path);
  }
  if (response.status === 204) return null;
  const text = await response.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = null;
    }
  }
  if (!response.ok) {
    const error = errorOf(response, data, text, path);
    if (response.status === 401 && auth) unauthorized(error);
    throw error;
  }
  return data;
}

function errorOf(response, data, text, path) {
  if (data && data.error && typeof data.error.message === "string") {
    return new ApiError(response.status, data.error.code || "error", data.error.message, path);
  }
  const what = text && text.length < 200 && !text.trimStart().startsWith("<") ? `: ${text.trim()}` : "";
  return new ApiError(
    response.status,
    response.status === 404 ? "not_found" : "http",
    `${path} answered ${response.status} ${response.statusText}${what}`,
    path,
  );
}

/** A 404 from a route this coordinator does not have (as opposed to no such job). */
export function isMissingRoute(error) {
  return (
    error instanceof ApiError &&
    (error.status === 405 || (error.status === 404 && /no such route/i.test(error.message)))
  );
}

/** A query string of the given parameters, leaving out empty ones. */
export function query(params) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(params)) {
    if (v !== null && v !== undefined && v !== "") q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `?${s}` : "";
}
