/* affnas dashboard: the JSON API with the team's key, sign-in state and the page header.
 *
 * The key is kept in this browser's localStorage under "affnas.apiKey" and sent only as
 * the API's `Authorization: Bearer` header. A 401 answer sends the visitor to /signin.
 */
"use strict";

(function (affnas) {
  const {h} = affnas;
  const KEY_ITEM = "affnas.apiKey";
  const API = "/api/v1";

  class ApiError extends Error {
    constructor(status, body) {
      super(ApiError.describe(status, body));
      this.status = status;
      this.body = body;
    }

    /** The 422 problems as [{field, message}] (field: the body field, or null). */
    get problems() {
      const detail = this.body && this.body.detail;
      if (!Array.isArray(detail)) return [{field: null, message: this.message}];
      return detail.map((item) => {
        const loc = Array.isArray(item.loc) ? item.loc : [];
        return {field: loc[0] === "body" && loc.length > 1 ? String(loc[1]) : null,
                path: loc.slice(1).join("."), message: item.msg || JSON.stringify(item)};
      });
    }

    static describe(status, body) {
      const detail = body && body.detail;
      if (typeof detail === "string") return detail;
      if (Array.isArray(detail)) {
        return detail.map((item) => `${(item.loc || []).slice(1).join(".") || "request"}: ${item.msg}`).join("; ");
      }
      return `the API answered ${status}`;
    }
  }

  function key() {
    return window.localStorage.getItem(KEY_ITEM);
  }

  function here() {
    return location.pathname + location.search;
  }

  function toSignIn() {
    location.assign("/signin?next=" + encodeURIComponent(here()));
  }

  async function call(path, options = {}) {
    const {method = "GET", body, raw = false, withKey = key()} = options;
    const headers = {Accept: raw ? "*/*" : "application/json"};
    if (withKey) headers.Authorization = "Bearer " + withKey;
    if (body !== undefined) headers["Content-Type"] = "application/json";
    const response = await fetch(API + path, {method, headers, body: body === undefined ? undefined : JSON.stringify(body)});
    if (!response.ok) {
      let detail = null;
      try {
        detail = await response.json();
      } catch (_) {
        detail = {detail: `${response.status} ${response.statusText}`};
      }
      if (response.status === 401 && !options.withKey) toSignIn();
      throw new ApiError(response.status, detail);
    }
    return raw ? response : response.json();
  }

  /** The API's answer to GET `path` (JSON); a missing key sends the visitor to sign in. */
  async function get(path) {
    if (!key()) {
      toSignIn();
      throw new ApiError(401, {detail: "not signed in"});
    }
    return call(path);
  }

  async function post(path, body) {
    return call(path, {method: "POST", body});
  }

  /** A file from the API, saved by the browser as `filename`. */
  async function download(path, filename) {
    const response = await call(path, {raw: true});
    const url = URL.createObjectURL(await response.blob());
    const link = h("a", {href: url, download: filename});
    document.body.append(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(url), 60000);
  }

  /** An image from the API as a `blob:` URL (an <img> cannot send the key itself). */
  async function imageUrl(path) {
    const response = await call(path, {raw: true});
    return URL.createObjectURL(await response.blob());
  }

  function signIn(apiKey) {
    window.localStorage.setItem(KEY_ITEM, apiKey);
  }

  function signOut() {
    window.localStorage.removeItem(KEY_ITEM);
    location.assign("/signin");
  }

  /** Fills the header: the team signed in and a sign-out button. */
  async function header() {
    const nav = document.getElementById("nav");
    if (!key()) return;
    const team = await get("/team");
    affnas.clear(nav,
      h("a", {href: "/"}, "Searches"),
      h("span", {class: "team", title: "signed in as this team"}, team.name),
      h("button", {type: "button", class: "link", id: "signout", onclick: signOut}, "Sign out"));
    return team;
  }

  /** Runs `draw` (an async function that fills the page) and shows what went wrong instead of a blank page. */
  async function page(draw) {
    const main = document.getElementById("main");
    try {
      await header();
      await draw(main);
      document.body.dataset.rendered = "true";
    } catch (error) {
      if (error instanceof ApiError && error.status === 401) return;  // on the way to /signin
      const back = error instanceof ApiError && error.status === 404
        ? h("p", {}, h("a", {href: "/"}, "Back to your team's searches")) : null;
      affnas.problem(main, error.message || String(error), back);
      document.body.dataset.rendered = "error";
    }
  }

  /** Calls `step` every `ms` while it returns true, and while the tab is visible. */
  function poll(step, ms) {
    let timer = null;
    const tick = async () => {
      let again = false;
      try {
        again = await step();
      } catch (error) {
        again = !(error instanceof ApiError && [401, 404].includes(error.status));
      }
      if (again) timer = setTimeout(tick, ms);
    };
    timer = setTimeout(tick, ms);
    return () => clearTimeout(timer);
  }

  function ids() {
    const data = document.body.dataset;
    return {search: Number(data.searchId), candidate: Number(data.candidateId), run: Number(data.runId),
            final: Number(data.finalId)};
  }

  Object.assign(affnas, {api: {get, post, call, download, imageUrl, key, signIn, signOut, ApiError}, page, poll, ids});
})(window.affnas);
