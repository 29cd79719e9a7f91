/* affnas report: the search page's plots and tables drawn from the data embedded in this file.
 * It needs no network: plotly.js and every script are inlined; links lead back to the server. */
"use strict";

(function (affnas) {
  const {h, fmt} = affnas;
  const main = document.getElementById("main");
  const failed = (error) => {
    affnas.problem(main, `the report could not be drawn: ${(error && error.message) || error}`);
    document.body.dataset.rendered = "error";
  };
  try {
    const report = JSON.parse(document.getElementById("affnas-report").textContent);
    const href = (path) => report.server_url + path;
    const note = h("p", {class: "muted small", id: "report-note"},
      `Generated ${fmt.date(report.generated_at)} by affnas ${report.version}. `,
      h("a", {href: href(affnas.links.search(report.search.id))}, "Open this search on the server"),
      " (its dashboard needs the team's key).");
    const body = h("div", {});
    affnas.clear(main, note, body);
    const update = affnas.searchView(body, {href, open: (path) => window.open(href(path), "_blank", "noopener")});
    update(report.search, report.columns, report.front || null).then(() => {
      document.body.dataset.rendered = "true";
    }, failed);
  } catch (error) {
    failed(error);
  }
})(window.affnas);
