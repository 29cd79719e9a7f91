/* affnas dashboard and report: the state vocabulary, DOM building and number formatting.
 *
 * A classic script: it defines the global `affnas`, which the other scripts extend. Text
 * always enters the page as text (textContent, attributes), never as HTML.
 */
"use strict";

window.affnas = (function () {
  const vocabulary = JSON.parse(document.getElementById("affnas-vocabulary").textContent);

  /** h("td", {class: "num", title: "..."}, "text", childNode, ...): an element. */
  function h(tag, props, ...children) {
    const node = document.createElement(tag);
    for (const [name, value] of Object.entries(props || {})) {
      if (value === null || value === undefined || value === false) continue;
      if (name === "class") node.className = value;
      else if (name === "dataset") Object.assign(node.dataset, value);
      else if (name.startsWith("on")) node.addEventListener(name.slice(2), value);
      else node.setAttribute(name, value === true ? "" : String(value));
    }
    append(node, children);
    return node;
  }

  function append(node, children) {
    for (const child of children.flat()) {
      if (child === null || child === undefined || child === false) continue;
      node.append(child instanceof Node ? child : document.createTextNode(String(child)));
    }
    return node;
  }

  /** Empties `node`, then appends `children` as h() does (null, undefined and false are skipped). */
  function clear(node, ...children) {
    while (node.firstChild) node.removeChild(node.firstChild);
    return append(node, children);
  }

  const DASH = "–";

  const fmt = {
    DASH,
    /** A share 0..1 with three decimals, as the paper's Table I prints accuracies. */
    acc: (x) => (x === null || x === undefined ? DASH : x.toFixed(3)),
    pct: (x, digits = 1) => (x === null || x === undefined ? DASH : (100 * x).toFixed(digits) + " %"),
    seconds: (s) => {
      if (s === null || s === undefined) return DASH;
      return s < 1 ? (1000 * s).toFixed(0) + " ms" : s.toFixed(s < 10 ? 2 : 1) + " s";
    },
    mflops: (n) => (n === null || n === undefined ? DASH : (n / 1e6).toFixed(2) + " MFlops"),
    count: (n) => {
      if (n === null || n === undefined) return DASH;
      if (n >= 1e6) return (n / 1e6).toFixed(2) + " M";
      if (n >= 1e4) return (n / 1e3).toFixed(1) + " K";
      return String(n);
    },
    kib: (bytes) => (bytes === null || bytes === undefined ? DASH : (bytes / 1024).toFixed(1) + " KiB"),
    num: (x, digits = 3) => (x === null || x === undefined ? DASH : Number(x).toFixed(digits)),
    multiplier: (m) => "×" + m,
    date: (iso) => (iso ? new Date(iso).toLocaleString() : DASH),
    age: (iso) => {
      if (!iso) return DASH;
      const s = Math.max(0, (Date.now() - new Date(iso).getTime()) / 1000);
      if (s < 60) return Math.round(s) + " s ago";
      if (s < 3600) return Math.round(s / 60) + " min ago";
      if (s < 86400) return (s / 3600).toFixed(1) + " h ago";
      return (s / 86400).toFixed(1) + " days ago";
    },
    duration: (startIso, endIso) => {
      if (!startIso) return DASH;
      const s = ((endIso ? new Date(endIso) : new Date()) - new Date(startIso)) / 1000;
      if (s < 120) return Math.round(s) + " s";
      if (s < 7200) return (s / 60).toFixed(1) + " min";
      return (s / 3600).toFixed(1) + " h";
    },
  };

  /** A status as a coloured badge. */
  function badge(status) {
    return h("span", {class: "badge status-" + status}, status);
  }

  /** A "simulated" tag for a search or candidate whose results a simulated trainer made up (null for a real one). */
  function simulatedTag(thing) {
    if (!thing.simulated) return null;
    return h("span", {class: "tag simulated", title: "made up by the simulated trainer (AFFNAS_TRAINER=simulated, "
      + "benchmarks of the orchestration only): not a trained network's score"}, "simulated");
  }

  /** A bar of `done` out of `total`, with its figures. */
  function progressBar(done, total, label) {
    const share = total > 0 ? Math.min(1, done / total) : 0;
    const bar = h("span", {class: "bar", role: "progressbar", "aria-valuemin": 0, "aria-valuemax": total,
                           "aria-valuenow": done, "aria-label": label || "progress"});
    bar.append(h("span", {class: "fill", style: `width: ${(100 * share).toFixed(1)}%`}));
    return h("span", {class: "progress"}, bar, h("span", {class: "figures"}, `${done} / ${total}`));
  }

  /** A table from column headers and rows of cells (strings or nodes); a column of numbers is right-aligned. */
  function table(headers, rows, props) {
    const body = rows.map((cells) => cells.map((cell) =>
      cell instanceof Node && cell.tagName === "TD" ? cell : h("td", {}, cell)));
    const numeric = headers.map((_, j) => body.length > 0 && body.every((cells) =>
      cells[j] && cells[j].classList.contains("num")));
    return h("table", props || {},
      h("thead", {}, h("tr", {}, headers.map((title, j) => h("th", {scope: "col", class: numeric[j] ? "num" : null},
        title)))),
      h("tbody", {}, body.map((cells) => h("tr", {}, cells))));
  }

  function isActive(status) {
    return vocabulary.active.includes(status);
  }

  /** The dashboard's pages (paths on the server; the report makes them absolute). */
  const links = {
    search: (id) => `/searches/${id}`,
    candidate: (searchId, id) => `/searches/${searchId}/candidates/${id}`,
    final: (searchId, runId) => `/searches/${searchId}/runs/${runId}`,
    finalModel: (searchId, finalId) => `/searches/${searchId}/finals/${finalId}`,
  };

  /** Shown in place of a page that cannot be drawn (`extra`: nodes after the message, e.g. a way back). */
  function problem(main, message, ...extra) {
    clear(main, h("div", {class: "card narrow problem"}, h("p", {class: "error", role: "alert"}, message), ...extra));
  }

  return {vocabulary, h, append, clear, fmt, badge, simulatedTag, progressBar, table, isActive, problem, links, DASH};
})();
