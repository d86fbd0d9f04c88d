// The sign-in form: the farm's client token (DATA/client.token) is posted
// once to POST /v1/session, which sets an HttpOnly cookie; the token is
// never kept by the page nor put in a URL. A wrong token (401) and a worker
// token (403) are told apart in the message.

import { api } from "./api.js";
import { h } from "./ui.js";

export function mount(root, { message, onSignedIn }) {
  const status = h("p", { id: "signin-status", class: message ? "message note" : "message", role: "status" }, message || "");
  const token = h("input", {
    id: "token",
    name: "token",
    type: "password",
    required: true,
    autocomplete: "current-password",
    spellcheck: "false",
    "aria-describedby": "token-help signin-status",
  });
  const button = h("button", { type: "submit", class: "button primary" }, "Sign in");
  const form = h(
    "form",
    { class: "signin", "aria-labelledby": "signin-title" },
    h("h1", { id: "signin-title" }, "dusk render farm"),
    h("label", { for: "token" }, "Client token"),
    token,
    h(
      "p",
      { id: "token-help", class: "help" },
      "The farm's client token: the file client.token in the coordinator's data folder (",
      h("code", {}, "cat out/farm/client.token"),
      "). A worker token cannot sign in.",
    ),
    button,
    status,
  );
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    button.disabled = true;
    status.className = "message";
    status.textContent = "Signing in…";
    try {
      const session = await api("/v1/session", { method: "POST", body: { token: token.value.trim() }, auth: false });
      token.value = "";
      onSignedIn(session);
    } catch (err) {
      status.className = "message error";
      status.setAttribute("role", "alert");
      if (err.status === 401) status.textContent = "That token was refused: it is not this farm's client token.";
      else if (err.status === 403) status.textContent = "That is a worker token: sign in with the farm's client token.";
      else status.textContent = `Sign-in failed: ${err.message}`;
      button.disabled = false;
      token.focus();
      token.select();
    }
  });
  root.append(form);
  token.focus();
  return {};
}
