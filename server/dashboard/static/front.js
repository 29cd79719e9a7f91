/* affnas dashboard and report: the front of a pareto search (GET /searches/{id}/front) on the search page.
 *
 * Its members on the accuracy-against-latency scatter (distinct markers joined by a step line along
 * latency), the hypervolume by generation with the reference point as the API gives it, and Table I
 * as a row per member with its final model, if it has one. Pure functions of the API's JSON but the
 * table, which builds DOM nodes as the rest of the page does.
 */
"use strict";

(function (affnas) {
  const {h, fmt} = affnas;
  const V = affnas.vocabulary;
  const INK = "#111";

  /** Whether the search's objective optimises a front (the vocabulary's objectives say: pareto). */
  function hasFront(search) {
    const objective = V.objectives.find((o) => o.name === search.objective);
    return Boolean(objective && objective.multi_objective);
  }

  function memberText(member) {
    const final = member.final ? `<br>final model #${member.final.id}: ${member.final.status}` : "";
    return `#${member.id} rank ${member.rank_position}, gen ${member.generation}${final}<br>${member.canonical}`;
  }

  /**
   * The front's traces on the scatter: its members (mean validation accuracy against predicted latency,
   * fastest first as the API lists them) joined as a step line along latency, and a ring on each one that has
   * a final model. customdata is the candidate id.
   */
  function scatterTraces(front) {
    const members = front.members.filter((m) => m.val_accuracy && m.val_accuracy.mean !== null);
    const finals = members.filter((m) => m.final);
    return [
      {
        type: "scatter", mode: "lines+markers", name: `front (${front.members.length} non-dominated in error, `
          + "latency and arena)", meta: {kind: "front"},
        x: members.map((m) => m.predicted_latency_s), y: members.map((m) => m.val_accuracy.mean),
        customdata: members.map((m) => m.id), text: members.map(memberText),
        hovertemplate: "%{text}<br>latency %{x:.3f} s, mean accuracy %{y:.3f}<extra>front</extra>",
        line: {shape: "hv", color: INK, width: 2},
        marker: {symbol: "diamond", size: 11, color: "#ffd54f", line: {color: INK, width: 1.5}},
      },
      {
        type: "scatter", mode: "markers", name: "front member with a final model", meta: {kind: "front_final"},
        x: finals.map((m) => m.predicted_latency_s), y: finals.map((m) => m.val_accuracy.mean),
        customdata: finals.map((m) => m.id), text: finals.map(memberText),
        hovertemplate: "%{text}<extra>final model</extra>",
        marker: {symbol: "circle-open", size: 19, color: INK, line: {width: 1.5}},
      },
    ];
  }

  /** The front's hypervolume after each generation with a candidate trained in full, one point each. */
  function hypervolume(front) {
    const points = front.hypervolume;
    return {
      data: [{
        type: "scatter", mode: "lines+markers", name: "hypervolume", meta: {kind: "hypervolume"},
        x: points.map((p) => p.generation), y: points.map((p) => p.hypervolume),
        line: {color: INK}, marker: {size: 7},
        hovertemplate: "generation %{x}: %{y:.4f}<extra>hypervolume</extra>",
      }],
      layout: {
        font: {family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 12}, height: 280,
        margin: {l: 70, r: 20, t: 20, b: 50}, paper_bgcolor: "white", plot_bgcolor: "#fafafa", showlegend: false,
        hovermode: "closest", uirevision: "keep",
        xaxis: {title: {text: "generation"}, dtick: points.length <= 20 ? 1 : undefined},
        yaxis: {title: {text: "hypervolume (share of the unit box)"}, rangemode: "tozero"},
      },
    };
  }

  const bytes = (n) => `${Number(n).toLocaleString("en")} bytes`;
  const seconds = (s) => `${Number(Number(s).toPrecision(4))} s`;

  function pointText(point) {
    return `validation error ${point.validation_error}, predicted latency ${seconds(point.predicted_latency_s)}, `
      + `predicted arena ${bytes(point.predicted_arena_bytes)}`;
  }

  /** The reference and ideal points in words, with how the hypervolume is taken between them. */
  function referenceText(front) {
    return `Reference point (the worst corner): ${pointText(front.reference_point)}; ideal point: `
      + `${pointText(front.ideal_point)}. Each objective is normalised to (value − ideal) / (reference − ideal); `
      + "the hypervolume is the share of the unit box the candidates trained in full up to that generation "
      + "dominate (a number in [0, 1] that never decreases).";
  }

  function accuracyCells(accuracy) {
    return [...V.classes, "mean"].map((name) => h("td", {class: "num"}, fmt.acc(accuracy ? accuracy[name] : null)));
  }

  /** A member's final model: its status (a link to its page), test accuracy and the delivered file's figures. */
  function finalCells(search, member, options) {
    const final = member.final;
    if (!final) return [h("td", {colspan: 6, class: "muted"}, "no final training")];
    const done = final.status === V.search.succeeded && final.metrics;
    const delivered = final.deliverable;
    const fits = delivered.fits_device;
    const file = delivered.url && options.download
      ? h("button", {type: "button", class: "download", dataset: {final: final.id},
                     onclick: () => options.download(delivered.url, `final-${final.id}-${delivered.url.split("/").pop()}`)},
          `${delivered.precision} .tflite`)
      : fmt.DASH;
    return [
      h("td", {}, h("a", {href: options.href(affnas.links.finalModel(search.id, final.id)), class: "final-link"},
        affnas.badge(final.status))),
      h("td", {class: "num"}, fmt.acc(done && final.metrics.test_accuracy ? final.metrics.test_accuracy.mean : null)),
      fits === null ? h("td", {class: "muted", title: "not measured"}, "?")
        : h("td", {class: fits ? "yes" : "no"}, fits ? "✓" : "✗"),
      h("td", {class: "num"}, fmt.kib(delivered.arena_bytes)), h("td", {class: "num"}, fmt.kib(delivered.flash_bytes)),
      h("td", {}, file),
    ];
  }

  /** Table I of a pareto search: a row per member of its front, fastest first, with its final model. */
  function table(search, front, options) {
    const precision = search.precision;
    const span = (text, title) => h("th", {rowspan: 2, class: "num", title}, text);
    const head = h("thead", {},
      h("tr", {}, span("Rank", "its position in the run's selection order (0: the best): Pareto rank, then crowding"),
        h("th", {rowspan: 2}, "Network"), h("th", {colspan: 4}, "validation accuracy"),
        span("Validation error", "the objective minimised: the search's penalty"), span("Predicted latency"),
        span(`Predicted arena (${precision})`),
        h("th", {colspan: 6}, `final model: test accuracy, the delivered ${precision} .tflite as measured`)),
      h("tr", {}, [...V.classes, "mean"].map((n) => h("th", {class: "num"}, V.class_short_names[n] || n)),
        h("th", {}, "Status"), h("th", {class: "num"}, "Test mean"),
        h("th", {title: `whether it fits the ${search.device}'s SRAM and flash as TensorFlow Lite Micro measured it`},
          "Fits"), h("th", {class: "num"}, "Arena"), h("th", {class: "num"}, "File"), h("th", {}, "Download")));
    const rows = front.members.map((m) => h("tr", {dataset: {candidate: m.id}},
      h("td", {class: "num"}, String(m.rank_position)),
      h("td", {class: "network"}, h("a", {href: options.href(affnas.links.candidate(search.id, m.id)),
        class: "candidate-link"}, `#${m.id}`), h("div", {class: "small mono"}, m.canonical)),
      ...accuracyCells(m.val_accuracy),
      h("td", {class: "num"}, fmt.num(m.penalty, 4)), h("td", {class: "num"}, fmt.seconds(m.predicted_latency_s)),
      h("td", {class: "num"}, fmt.kib(m.predicted_arena_bytes)),
      ...finalCells(search, m, options)));
    const body = h("tbody", {}, rows.length ? rows
      : h("tr", {}, h("td", {colspan: 16, class: "muted"}, "no candidate trained in full yet")));
    return h("table", {id: "table-1", class: "data front"}, head, body);
  }

  /** The search with a run per member of its front (its best the member, its final the member's), for the figures
   *  the page draws of each run's network (the paper's Figs. 3, 4, 6 and 7). */
  function asRuns(search, front) {
    const [run] = search.runs;
    return {...search, runs: front.members.map((m) => ({...run, best: m, final: m.final, label: `#${m.id}`}))};
  }

  affnas.front = {hasFront, scatterTraces, hypervolume, referenceText, table, asRuns};
})(window.affnas);
