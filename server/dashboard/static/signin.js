/* affnas dashboard: sign in with a team's API key (checked against GET /api/v1/team before it is kept). */
"use strict";

(function (affnas) {
  const {h, api} = affnas;

  /** Where to go after signing in: a path of this site only. */
  function next() {
    const target = new URLSearchParams(location.search).get("next") || "/";
    return target.startsWith("/") && !target.startsWith("//") && !target.startsWith("/signin") ? target : "/";
  }

  const main = document.getElementById("main");
  const input = h("input", {id: "api-key", name: "api-key", type: "password", autocomplete: "current-password",
                            required: true, placeholder: "affnas_…", size: 48, "aria-describedby": "signin-error"});
  const error = h("p", {id: "signin-error", class: "field-error", role: "alert"});
  const form = h("form", {id: "signin", class: "card narrow stacked"},
    h("h1", {}, "Sign in"),
    h("p", {class: "muted"}, "Paste your team's API key (", h("code", {}, "affnas team create NAME"),
      " prints one). It stays in this browser and is sent only to this server's API."),
    h("label", {for: "api-key"}, "API key"), input, error,
    h("div", {class: "actions"}, h("button", {type: "submit"}, "Sign in")));
  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const candidate = input.value.trim();
    error.textContent = "";
    try {
      await api.call("/team", {withKey: candidate});
    } catch (problem) {
      error.textContent = problem.status === 401 ? "This key is not a live API key of any team." : problem.message;
      return;
    }
    api.signIn(candidate);
    location.assign(next());
  });
  if (api.key()) {
    form.append(h("p", {class: "muted small", id: "key-kept"}, "A key is already kept in this browser. ",
      h("button", {type: "button", class: "link", id: "forget-key", onclick: api.signOut}, "Sign out"),
      " to forget it."));
  }
  affnas.clear(main, form);
  input.focus();
  document.body.dataset.rendered = "true";
})(window.affnas);
