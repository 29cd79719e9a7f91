/* affnas dashboard, page "Search": runs, plots and tables of one search (and a pareto search's front); live while
 * it runs; cancel; report. */
"use strict";

(function (affnas) {
  const {h, api} = affnas;
  const POLL_MS = 2500;

  /** Whether anything of the search may still change (the search itself, or one of its final trainings). */
  function live(search) {
    return affnas.isActive(search.status)
      || search.runs.some((run) => run.finals.some((final) => affnas.isActive(final.status)));
  }

  /** What changes when candidates do: the columns are fetched again only then. */
  function signature(search) {
    return JSON.stringify(search.runs.map((run) => [run.generation, run.candidate_counts]));
  }

  /** What the front shows besides the candidates: its members' final trainings. */
  function finalsSignature(search) {
    return JSON.stringify(search.runs.map((run) => run.finals.map((final) => final.status)));
  }

  /** A pareto search's front (GET /searches/{id}/front); null for a search without one. */
  function frontOf(search) {
    return affnas.front.hasFront(search) ? api.get(`/searches/${search.id}/front`) : Promise.resolve(null);
  }

  affnas.page(async (main) => {
    const id = affnas.ids().search;
    const status = h("span", {class: "muted small", id: "live-status", "aria-live": "polite"});
    const cancel = h("button", {type: "button", id: "cancel-search", class: "danger"}, "Cancel search");
    const confirm = h("span", {id: "cancel-confirm", hidden: true}, "Cancel this search? Queued work is withdrawn. ",
      h("button", {type: "button", id: "cancel-yes", class: "danger"}, "Yes, cancel it"), " ",
      h("button", {type: "button", id: "cancel-no"}, "No"));
    const report = h("button", {type: "button", id: "download-report"}, "Download report (HTML)");
    const controls = h("div", {class: "controls"}, status, report, cancel, confirm);
    const download = (url, filename) => api.download(url.replace(/^\/api\/v1/, ""), filename);
    const update = affnas.searchView(main, {controls, download, open: (path) => location.assign(path)});

    let search = await api.get(`/searches/${id}`);
    let [columns, front] = await Promise.all([api.get(`/searches/${id}/columns`), frontOf(search)]);
    let seen = signature(search);
    let seenFinals = finalsSignature(search);
    const draw = async () => {
      cancel.hidden = !affnas.isActive(search.status);
      if (cancel.hidden) confirm.hidden = true;
      document.title = `Search #${search.id} (${search.status}) · affnas`;
      await update(search, columns, front);
      status.textContent = live(search) ? `updated ${new Date().toLocaleTimeString()}` : "";
    };
    await draw();

    cancel.addEventListener("click", () => {
      confirm.hidden = false;
      cancel.hidden = true;
    });
    confirm.querySelector("#cancel-no").addEventListener("click", () => {
      confirm.hidden = true;
      cancel.hidden = false;
    });
    confirm.querySelector("#cancel-yes").addEventListener("click", async () => {
      try {
        await api.post(`/searches/${id}/cancel`);
      } catch (error) {
        status.textContent = error.message;
      }
      search = await api.get(`/searches/${id}`);
      await draw();
    });
    report.addEventListener("click", async () => {
      report.disabled = true;
      try {
        await api.download(`/searches/${id}/report.html`, `affnas-search-${id}.html`);
      } catch (error) {
        status.textContent = error.message;
      } finally {
        report.disabled = false;
      }
    });

    if (live(search)) {
      affnas.poll(async () => {
        search = await api.get(`/searches/${id}`);
        const now = signature(search);
        const finalsNow = finalsSignature(search);
        if (now !== seen) columns = await api.get(`/searches/${id}/columns`);
        if (now !== seen || finalsNow !== seenFinals) front = await frontOf(search);
        seen = now;
        seenFinals = finalsNow;
        await draw();
        return live(search);
      }, POLL_MS);
    }
  });
})(window.affnas);
