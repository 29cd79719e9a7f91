/* affnas dashboard and report: the body of a search page (what the report also holds).
 *
 * affnas.searchView(main, options) builds the sections once and returns update(search, columns, front),
 * which redraws them in place (charts keep the reader's zoom); `front` is a pareto search's
 * GET /searches/{id}/front (null for a threshold search: no front is drawn, no hypervolume shown). options:
 *   href(path)  → the URL of a dashboard page (the report makes them absolute links to the server);
 *   open(path)  → opens one (a click on a scatter point);
 *   download(url, filename) → saves one of the API's files (the dashboard's; the report has none);
 *   controls    → a node put beside the title (the dashboard's cancel and report buttons).
 */
"use strict";

(function (affnas) {
  const {h, fmt, charts} = affnas;
  const frontView = affnas.front;
  const V = affnas.vocabulary;
  const C = V.candidate;
  const COUNT_ORDER = [C.succeeded, C.cached, C.failed, C.running, C.queued, C.rejected];

  function facts(entries) {
    return h("dl", {class: "facts"}, entries.flatMap(([term, value]) => [h("dt", {}, term), h("dd", {}, value)]));
  }

  /** "population 8, tournament 2": the values of the parameters the registry names (V.strategies, V.fidelities). */
  function parameterText(parameters, search) {
    return parameters.map((p) => `${p.label} ${search[p.name]}`).join(", ");
  }

  function strategyText(search) {
    const strategy = V.strategies.find((s) => s.name === search.strategy)
      || {title: search.strategy, mutates: true, parameters: []};
    const fidelity = V.fidelities.find((f) => f.name === search.fidelity) || {in_rungs: false, parameters: []};
    const parts = [strategy.title];
    if (strategy.parameters.length) parts.push(parameterText(strategy.parameters, search));
    if (strategy.mutates) parts.push(`mutations: ${search.mutation}`);
    const rungs = fidelity.in_rungs ? [`rungs of ${search.rung_epochs.join(" → ")} epochs`] : [];
    const details = [parameterText(fidelity.parameters, search), ...rungs].filter(Boolean).join(", ");
    parts.push(details ? `fidelity: ${search.fidelity} (${details})` : `fidelity: ${search.fidelity}`);
    if (search.inherit) parts.push("children inherit their parent's weights");
    return parts.join("; ");
  }

  function summary(search) {
    const p = search.progress;
    return [
      search.status_reason ? h("p", {class: "reason"}, search.status_reason) : null,
      facts([
        ["Dataset", search.dataset],
        ["Device", `${search.device} (${fmt.kib(search.device_profile.sram_bytes)} SRAM, ${fmt.kib(search.device_profile.flash_bytes)} flash)`],
        ["Thresholds", search.flops_multipliers.map(fmt.multiplier).join(" ") + ` of ${fmt.mflops(search.base_flops)}`],
        ["Delivers", h("span", {id: "delivers"}, `the ${search.precision} .tflite of each final model (the other `
          + `precision's is exported too); children must meet: ${search.constraints.join(", ")}`)],
        ["Strategy", h("span", {id: "strategy"}, strategyText(search))],
        ["Deployment", h("span", {id: "deployment"}, `${search.precision}; a child is trained only within `
          + `${search.constraints.join(", ")}`)],
        ["Generations", `${search.generations} generations × ${search.children} children per run`],
        ["Training", `${search.epochs} epoch${search.epochs === 1 ? "" : "s"} per child, batch ${search.batch_size}, lr ${search.lr}, seed ${search.seed}; `
                     + `final training up to ${search.recipe.final_epochs} epochs`],
        ["Children trained", affnas.progressBar(p.children_done, p.children_planned, "children trained")],
        ["Final trainings", affnas.progressBar(p.finals_done, p.finals_planned, "final trainings")],
        ["Training budget", h("span", {id: "budget"}, `${fmt.count(search.budget.images_trained)} images × epochs, `
          + `${fmt.seconds(search.budget.train_seconds)} of worker time, over ${search.budget.children_trained} `
          + "children trained (cached ones cost nothing)")],
        ["Created", fmt.date(search.created_at)],
        ["Duration", fmt.duration(search.started_at, search.finished_at)],
      ]),
    ];
  }

  /** The run's candidates by status, as one stacked bar. */
  function statusBar(run, planned) {
    const counts = run.candidate_counts;
    const total = Math.max(planned, COUNT_ORDER.reduce((n, s) => n + (counts[s] || 0), 0));
    const bar = h("span", {class: "stack", title: COUNT_ORDER.map((s) => `${counts[s] || 0} ${s}`).join(", ")});
    for (const status of COUNT_ORDER) {
      if (!counts[status]) continue;
      bar.append(h("span", {class: "segment status-" + status, style: `width: ${(100 * counts[status]) / total}%`}));
    }
    const text = COUNT_ORDER.filter((s) => counts[s]).map((s) => `${counts[s]} ${s}`).join(" · ") || "none yet";
    return h("div", {}, bar, h("div", {class: "small muted"}, text));
  }

  /** A link to the candidate's page (and, when its result is simulated, a tag saying so). */
  function candidateLink(search, candidate, href, text) {
    const link = h("a", {href: href(affnas.links.candidate(search.id, candidate.id)), class: "candidate-link"},
      text || `#${candidate.id}`);
    return candidate.simulated ? [link, affnas.simulatedTag(candidate)] : link;
  }

  function runsTable(search, href) {
    const planned = search.generations * search.children;
    const rows = search.runs.map((run) => [
      h("td", {}, h("strong", {}, fmt.multiplier(run.multiplier)), h("div", {class: "small muted"},
        `≤ ${fmt.mflops(run.flops_threshold)}, ${fmt.seconds(run.predicted_latency_budget_s)}`)),
      h("td", {}, affnas.badge(run.status), run.error ? h("div", {class: "small error"}, run.error) : null),
      `${run.generation} of ${search.generations}`,
      h("td", {class: "wide"}, statusBar(run, planned)),
      run.best ? h("td", {}, fmt.acc(run.best.val_accuracy && run.best.val_accuracy.mean), " ",
        candidateLink(search, run.best, href)) : fmt.DASH,
      run.final ? h("td", {}, h("a", {href: href(affnas.links.final(search.id, run.id)), class: "final-link"},
        run.final.status), finalsText(search, run)) : fmt.DASH,
    ]);
    return affnas.table(["Threshold", "Status", "Generation", "Children by status", "Best so far (mean accuracy)",
                         "Final model"], rows, {id: "runs", class: "data"});
  }

  /** A pareto run's final models (of members of its front): how many, by status. */
  function finalsText(search, run) {
    if (!frontView.hasFront(search)) return null;
    const counts = new Map();
    for (const final of run.finals) counts.set(final.status, (counts.get(final.status) || 0) + 1);
    return h("div", {class: "small muted finals-count"}, `best-ranked of ${run.finals.length} final models: `
      + [...counts].map(([status, n]) => `${n} ${status}`).join(", "));
  }

  function accuracyCells(accuracy) {
    return [...V.classes, "mean"].map((name) => h("td", {class: "num"}, fmt.acc(accuracy ? accuracy[name] : null)));
  }

  /** The best network per threshold, laid out like the paper's Table I. */
  function tableI(search, href) {
    const head = h("thead", {},
      h("tr", {}, h("th", {rowspan: 2}, "Threshold"), h("th", {rowspan: 2}, "Network"),
        h("th", {colspan: 4}, "validation accuracy"), h("th", {colspan: 4}, "test accuracy (final model)"),
        h("th", {rowspan: 2, title: `whether the final model's delivered ${search.precision} .tflite fits the `
          + `${search.device}'s SRAM and flash, as TensorFlow Lite Micro measured it (?: not measured)`},
          `Fits (${search.precision}, measured)`),
        ...["Flops", "Params", "Predicted latency", "Peak RAM", "Flash"].map((t) => h("th", {rowspan: 2, class: "num"}, t))),
      h("tr", {}, [0, 1].flatMap(() => [...V.classes, "mean"].map((n) => h("th", {class: "num"}, V.class_short_names[n] || n)))));
    const body = h("tbody", {}, search.runs.map((run) => {
      const best = run.best;
      if (!best) {
        return h("tr", {}, h("td", {}, fmt.multiplier(run.multiplier)),
          h("td", {colspan: 15, class: "muted"}, `no trained network (${run.status})`));
      }
      const final = run.final && run.final.status === V.search.succeeded && run.final.metrics ? run.final.metrics : null;
      return h("tr", {},
        h("td", {}, fmt.multiplier(run.multiplier)),
        h("td", {class: "network"}, candidateLink(search, best, href), h("div", {class: "small mono"}, best.canonical)),
        ...accuracyCells(best.val_accuracy), ...accuracyCells(final && final.test_accuracy),
        fitCell(run),
        h("td", {class: "num"}, fmt.count(best.flops)), h("td", {class: "num"}, fmt.count(best.params)),
        h("td", {class: "num"}, fmt.seconds(best.predicted_latency_s)),
        h("td", {class: "num"}, fmt.kib(best.peak_ram_bytes)), h("td", {class: "num"}, fmt.kib(best.flash_bytes)));
    }));
    return h("table", {id: "table-1", class: "data"}, head, body);
  }

  /** Whether the run's delivered file fits, on the measured figures only: ✓, ✗, or ? while not measured. */
  function fitCell(run) {
    const fits = run.final ? run.final.deliverable.fits_device : null;
    if (fits === null) return h("td", {class: "muted", title: "not measured"}, "?");
    return h("td", {class: fits ? "yes" : "no"}, fits ? "✓" : "✗");
  }

  /** One line per contradiction of a final model's measured figures with the prediction, both figures in words. */
  function contradictions(search) {
    const items = search.runs.flatMap((run) => run.finals.flatMap((final) => final.deliverable.contradictions.map((c) =>
      h("li", {}, `${frontView.hasFront(search) ? `front member #${final.candidate}` : fmt.multiplier(run.multiplier)}: `
        + c.message))));
    if (!items.length) return [];
    return [h("p", {}, "The measured figures of these final models contradict the prediction the search judged "
      + "them by:"), h("ul", {}, items)];
  }

  function section(id, title, ...content) {
    return h("section", {id: id + "-section", class: "card"}, h("h2", {}, title), ...content);
  }

  affnas.searchView = function (main, options) {
    const href = options.href || ((path) => path);
    const chart = (id) => h("div", {id, class: "chart"});
    const nodes = {
      title: h("h1", {}), summary: h("div", {}), runs: h("div", {}), table: h("div", {}),
      scatter: chart("scatter"), bestSoFar: chart("best-so-far"), fig3: chart("fig3"), fig4: chart("fig4"),
      fig6: chart("fig6"), fig7: chart("fig7"), finalNote: h("p", {class: "muted"}),
      bestNote: h("p", {class: "muted"}), hardwareNote: h("p", {class: "muted"}),
      contradictions: h("div", {id: "contradictions", class: "reason", hidden: true}),
      scatterNote: h("p", {class: "muted small", id: "scatter-note"}), hypervolume: chart("hypervolume"),
      hypervolumeNote: h("p", {class: "muted"}), reference: h("p", {class: "muted small", id: "hypervolume-reference"}),
    };
    nodes.hypervolumeSection = section("hypervolume", "Hypervolume of the front, by generation", nodes.hypervolumeNote,
      nodes.hypervolume, nodes.reference);
    nodes.tableSection = section("table-1", "", h("div", {class: "scroll"}, nodes.table), nodes.contradictions);
    affnas.clear(main,
      h("div", {class: "title-row"}, nodes.title, options.controls || null),
      nodes.summary,
      section("runs", "Runs", nodes.runs),
      section("scatter", "Accuracy against predicted latency", nodes.scatterNote, nodes.scatter),
      section("best-so-far", "Best so far, by generation", nodes.bestNote, nodes.bestSoFar),
      nodes.hypervolumeSection,
      nodes.tableSection,
      section("finals", "Final models: test accuracy and grasp descriptors (as the paper's Figs. 3 and 4)",
        nodes.finalNote, nodes.fig3, nodes.fig4),
      section("hardware", "Hardware of the best networks (as the paper's Figs. 6 and 7, predicted)",
        nodes.hardwareNote, nodes.fig6, nodes.fig7));

    let bound = false;
    const bindClicks = (searchId) => {
      if (bound) return;
      bound = true;
      nodes.scatter.on("plotly_click", (event) => {
        const point = event.points && event.points[0];
        const kind = point && point.data.meta && point.data.meta.kind;
        if (point && ["trained", C.rejected, "front", "front_final"].includes(kind)) {
          options.open(affnas.links.candidate(searchId, point.customdata));
        }
      });
    };
    // A chart with nothing to show yet is left out (an empty plotly frame reads as a broken one).
    const show = (ready, note, text, ...divs) => {
      note.textContent = ready ? "" : text;
      note.hidden = ready;
      for (const div of divs) div.hidden = !ready;
      return ready;
    };
    const drawnFrom = new Map();
    /** Whether `inputs` (values compared with ===) differ from those `div` was last drawn from; records them. */
    const changed = (div, inputs) => {
      const last = drawnFrom.get(div);
      drawnFrom.set(div, inputs);
      return !last || last.length !== inputs.length || last.some((value, i) => value !== inputs[i]);
    };
    return async function update(search, columns, front) {
      affnas.clear(nodes.title, `Search #${search.id} `, affnas.badge(search.status), affnas.simulatedTag(search));
      affnas.clear(nodes.summary, ...summary(search));
      affnas.clear(nodes.runs, runsTable(search, href));
      // A huge search's columns are a sample (GET /searches/{id}/columns: `total`), its front and bests kept.
      const lead = columns.total > columns.id.length
        ? `A sample of ${columns.id.length.toLocaleString("en")} of the search's ${columns.total.toLocaleString("en")} `
          + "candidates (an even sample by id, with every candidate on the front and each generation's best): "
          + "its trained children (open circles do not fit the device), rejected children "
        : "Every trained child (open circles do not fit the device), rejected children ";
      nodes.scatterNote.textContent = lead
        + "along the bottom at their predicted latency, each run's threshold as a dashed line and "
        + (front ? "the front: the non-dominated candidates in validation error, predicted latency and predicted "
          + "arena (diamonds joined along latency; a ring marks one with a final model)"
          : "the Pareto front") + ". Click a point to open its candidate.";
      nodes.tableSection.querySelector("h2").textContent = front
        ? "The front, a member per row (the paper's Table I of one search)"
        : "Best network per threshold (as the paper's Table I)";
      affnas.clear(nodes.table, front ? frontView.table(search, front, {href, download: options.download})
        : tableI(search, href));
      const contradicted = contradictions(search);
      affnas.clear(nodes.contradictions, ...contradicted);
      nodes.contradictions.hidden = !contradicted.length;
      // A chart is drawn again only when what it shows has changed: a live search is polled every few
      // seconds, and replotting thousands of points each time would keep the browser busy for nothing.
      const runsState = JSON.stringify(search.runs.map((run) => [run.status, run.generation, run.best, run.final]));
      const plots = [];
      if (changed(nodes.scatter, [columns, runsState, front])) {
        plots.push(affnas.plot(nodes.scatter, charts.scatter(search, columns, front)));
      }
      nodes.hypervolumeSection.hidden = !front;
      if (front && changed(nodes.hypervolume, [front])) {
        affnas.clear(nodes.reference, frontView.referenceText(front));
        if (show(front.hypervolume.length > 0, nodes.hypervolumeNote, "This appears once a child has been trained "
                 + "in full.", nodes.hypervolume)) {
          plots.push(affnas.plot(nodes.hypervolume, frontView.hypervolume(front)));
        }
      }
      // a pareto search's figures of "each run's network" are of each member of its front
      const shown = front ? frontView.asRuns(search, front) : search;
      if (changed(nodes.bestSoFar, [columns, runsState])) {
        const best = charts.bestSoFar(search, columns);
        if (show(best.data.some((trace) => trace.y.some((y) => y !== null)), nodes.bestNote,
                 "This appears once a child has been trained.", nodes.bestSoFar)) {
          plots.push(affnas.plot(nodes.bestSoFar, best));
        }
      }
      if (changed(nodes.fig3, [runsState, front]) && show(charts.finishedRuns(shown).length > 0, nodes.finalNote,
                                                           "These appear once a final training has succeeded.",
                                                           nodes.fig3, nodes.fig4)) {
        plots.push(affnas.plot(nodes.fig3, charts.fig3(shown)), affnas.plot(nodes.fig4, charts.fig4(shown)));
      }
      if (changed(nodes.fig6, [runsState, front]) && show(shown.runs.some((run) => run.best), nodes.hardwareNote,
                                                           "These appear once a run has a trained network.",
                                                           nodes.fig6, nodes.fig7)) {
        plots.push(affnas.plot(nodes.fig6, charts.fig6(shown, search.device_profile)),
                   affnas.plot(nodes.fig7, charts.fig7(shown)));
      }
      await Promise.all(plots);
      bindClicks(search.id);
    };
  };
})(window.affnas);
