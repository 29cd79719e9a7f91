/* affnas dashboard, page "Search": runs, plots and tables of one search; live while it runs; cancel; report. */
"use strict";

(function (affnas) {
  const {h, api} = affnas;
  const POLL_MS = 2500;

  /** Whether anything of the search may still change (the search itself, or a run's final training). */
  function live(search) {
    return affnas.isActive(search.status) || search.runs.some((run) => run.final && affnas.isActive(run.final.status));
  }

  /** What changes when candidates do: the columns are fetched again only then. */
  function signature(search) {
    return JSON.stringify(search.runs.map((run) => [run.generation, run.candidate_counts]));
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
    const update = affnas.searchView(main, {controls, open: (path) => location.assign(path)});

    let search = await api.get(`/searches/${id}`);
    let columns = await api.get(`/searches/${id}/columns`);
    let seen = signature(search);
    const draw = async () => {
      cancel.hidden = !affnas.isActive(search.status);
      if (cancel.hidden) confirm.hidden = true;
      document.title = `Search #${search.id} (${search.status}) · affnas`;
      await update(search, columns);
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
        if (now !== seen) {
          columns = await api.get(`/searches/${id}/columns`);
          seen = now;
        }
        await draw();
        return live(search);
      }, POLL_MS);
    }
  });
})(window.affnas);
