/* affnas dashboard and report: the figures, as plotly.js {data, layout} built from the API's JSON.
 *
 * Pure functions of a search (GET /searches/{id}), its candidate columns
 * (GET /searches/{id}/columns) or one candidate; `affnas.plot` draws one into a <div>.
 * Every trace carries `meta.kind` ("trained", "rejected", "pareto", ...) so that a reader
 * (or a test) can tell what it shows.
 */
"use strict";

(function (affnas) {
  const V = affnas.vocabulary;
  const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                   "#bcbd22", "#17becf"];
  const FONT = {family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 12};

  function runColour(index) {
    return PALETTE[index % PALETTE.length];
  }

  /** "×0.25", or the label a run stands under (a pareto search's front member: affnas.front.asRuns). */
  function runLabel(run) {
    return run.label || `×${run.multiplier}`;
  }

  function baseLayout(extra) {
    return Object.assign({
      font: FONT, margin: {l: 60, r: 20, t: 30, b: 50}, hovermode: "closest", uirevision: "keep",
      legend: {orientation: "h", y: -0.2}, paper_bgcolor: "white", plot_bgcolor: "#fafafa",
    }, extra);
  }

  /** Indices of `columns` grouped by run id, for the statuses in `statuses`. */
  function indicesByRun(columns, statuses) {
    const byRun = new Map();
    for (let i = 0; i < columns.id.length; i++) {
      if (!statuses.includes(columns.status[i])) continue;
      if (!byRun.has(columns.run[i])) byRun.set(columns.run[i], []);
      byRun.get(columns.run[i]).push(i);
    }
    return byRun;
  }

  /** The candidates no other beats on both axes: lower predicted latency and higher accuracy. */
  function paretoFront(points) {
    const sorted = points.slice().sort((a, b) => a.x - b.x || b.y - a.y);
    const front = [];
    let best = -Infinity;
    for (const point of sorted) {
      if (point.y > best) {
        front.push(point);
        best = point.y;
      }
    }
    return front;
  }

  /**
   * Mean validation accuracy against predicted latency: one trace of trained candidates per run,
   * the rejected ones (never trained) along the bottom at their predicted latency, the Pareto
   * front, and each run's threshold as a vertical line. customdata is the candidate id. With a pareto
   * search's `front` (GET /searches/{id}/front), the front drawn is its members (affnas.front), not the
   * candidates no other beats on these two axes.
   */
  function scatter(search, columns, front) {
    const runs = search.runs;
    const trained = indicesByRun(columns, [V.candidate.succeeded]);
    const data = runs.map((run, r) => {
      const rows = trained.get(run.id) || [];
      return {
        type: "scatter", mode: "markers", name: `${runLabel(run)} trained`,
        meta: {kind: "trained", run: run.id},
        x: rows.map((i) => columns.predicted_latency_s[i]),
        y: rows.map((i) => columns.val_accuracy_mean[i]),
        customdata: rows.map((i) => columns.id[i]),
        text: rows.map((i) => `#${columns.id[i]} gen ${columns.generation[i]}<br>${columns.canonical[i]}`),
        hovertemplate: "%{text}<br>latency %{x:.3f} s, mean accuracy %{y:.3f}<extra>" + runLabel(run) + "</extra>",
        marker: {color: runColour(r), size: 7, opacity: 0.8,
                 symbol: rows.map((i) => (columns.fits_device[i] ? "circle" : "circle-open"))},
      };
    });
    const rejected = [];
    for (let i = 0; i < columns.id.length; i++) if (columns.status[i] === V.candidate.rejected) rejected.push(i);
    data.push({
      type: "scatter", mode: "markers", name: "rejected (over threshold, never trained)",
      meta: {kind: V.candidate.rejected},
      x: rejected.map((i) => columns.predicted_latency_s[i]),
      y: rejected.map(() => 0),
      customdata: rejected.map((i) => columns.id[i]),
      text: rejected.map((i) => `#${columns.id[i]} ${(columns.flops[i] / 1e6).toFixed(2)} MFlops<br>${columns.canonical[i]}`),
      hovertemplate: "%{text}<br>latency %{x:.3f} s<extra>rejected</extra>",
      marker: {color: "#999", symbol: "x-thin-open", size: 8, line: {width: 1.5}},
    });
    const points = [];
    for (const rows of trained.values()) {
      for (const i of rows) {
        if (columns.val_accuracy_mean[i] !== null) {
          points.push({x: columns.predicted_latency_s[i], y: columns.val_accuracy_mean[i], id: columns.id[i]});
        }
      }
    }
    const line = front ? [] : paretoFront(points);
    data.push(...(front ? affnas.front.scatterTraces(front) : [{
      type: "scatter", mode: "lines", name: "Pareto front", meta: {kind: "pareto"}, line: {shape: "hv", color: "#333",
        width: 1.5, dash: "dot"}, x: line.map((p) => p.x), y: line.map((p) => p.y),
      customdata: line.map((p) => p.id), hoverinfo: "skip",
    }]));
    const shapes = runs.map((run, r) => ({
      type: "line", xref: "x", yref: "paper", x0: run.predicted_latency_budget_s, x1: run.predicted_latency_budget_s,
      y0: 0, y1: 1, line: {color: runColour(r), width: 1, dash: "dash"},
    }));
    const annotations = runs.map((run, r) => ({
      x: run.predicted_latency_budget_s, y: 1, xref: "x", yref: "paper", yanchor: "bottom", showarrow: false,
      text: `${runLabel(run)} threshold`, font: {color: runColour(r), size: 10},
    }));
    return {
      data,
      layout: baseLayout({
        height: 460,
        xaxis: {title: {text: `predicted latency on ${search.device} (s)`}, rangemode: "tozero"},
        yaxis: {title: {text: "mean validation accuracy"}, range: [-0.03, 1.03]},
        shapes, annotations, margin: {l: 60, r: 20, t: 40, b: 50},
      }),
    };
  }

  /** The best mean validation accuracy found up to each generation, one line per run. */
  function bestSoFar(search, columns) {
    const ranked = indicesByRun(columns, V.ranked);
    const data = search.runs.map((run, r) => {
      const best = new Array(search.generations).fill(null);
      for (const i of ranked.get(run.id) || []) {
        const g = columns.generation[i] - 1;
        const accuracy = columns.val_accuracy_mean[i];
        if (accuracy !== null && g >= 0 && g < best.length && (best[g] === null || accuracy > best[g])) best[g] = accuracy;
      }
      let running = null;
      const y = best.map((value) => (running = value === null ? running : running === null ? value : Math.max(running, value)));
      const reached = Math.min(search.generations, Math.max(run.generation, 0));
      return {
        type: "scatter", mode: "lines+markers", name: runLabel(run), meta: {kind: "best_so_far", run: run.id},
        x: y.slice(0, Math.max(reached, 1)).map((_, g) => g + 1), y: y.slice(0, Math.max(reached, 1)),
        line: {color: runColour(r)}, hovertemplate: "generation %{x}: %{y:.3f}<extra>" + runLabel(run) + "</extra>",
      };
    });
    return {
      data,
      layout: baseLayout({
        height: 360,
        xaxis: {title: {text: "generation"}, dtick: search.generations <= 20 ? 1 : undefined,
                range: [0.5, Math.max(search.generations, 1) + 0.5]},
        yaxis: {title: {text: "best mean accuracy so far"}},
      }),
    };
  }

  /** Runs whose final model succeeded, by predicted latency of the network. */
  function finishedRuns(search) {
    return search.runs
      .filter((run) => run.best && run.final && run.final.status === V.search.succeeded && run.final.metrics)
      .sort((a, b) => a.best.predicted_latency_s - b.best.predicted_latency_s);
  }

  /** The paper's Fig. 3: per-class test pixel accuracy of each run's final network against its predicted latency. */
  function fig3(search) {
    const runs = finishedRuns(search);
    const x = runs.map((run) => run.best.predicted_latency_s);
    const data = [...V.classes, "mean"].map((name) => ({
      type: "scatter", mode: "lines+markers", name: V.class_names[name] || name, meta: {kind: "test_accuracy", class: name},
      x, y: runs.map((run) => (run.final.metrics.test_accuracy || {})[name] ?? null),
      text: runs.map(runLabel), line: {color: V.class_colours[name], dash: name === "mean" ? "dot" : "solid"},
      hovertemplate: "%{text}: %{y:.3f} at %{x:.3f} s<extra>" + (V.class_names[name] || name) + "</extra>",
    }));
    return {
      data,
      layout: baseLayout({
        height: 380,
        xaxis: {title: {text: "predicted latency (s)"}},
        yaxis: {title: {text: "test pixel accuracy"}, range: [0, 1.02]},
      }),
    };
  }

  /** The paper's Fig. 4: grasp-descriptor errors (mean ± standard error) of each final network against latency. */
  function fig4(search) {
    const runs = finishedRuns(search);
    const x = runs.map((run) => run.best.predicted_latency_s);
    const panels = [
      {axis: "y", keys: [["orientation_degrees", "orientation", "#9467bd"]], title: "orientation<br>error (°)", scale: 1},
      {axis: "y2", keys: [["barycenter_x", "barycenter x", "#1f77b4"], ["barycenter_y", "barycenter y", "#ff7f0e"]],
       title: "barycenter<br>error (% of side)", scale: 100},
      {axis: "y3", keys: [["width", "width W", "#2ca02c"], ["height", "height H", "#d62728"]],
       title: "W, H error<br>(% of side)", scale: 100},
    ];
    const data = [];
    for (const panel of panels) {
      for (const [key, label, colour] of panel.keys) {
        const values = runs.map((run) => ((run.final.metrics.grasp_descriptors || {})[key]) || {});
        data.push({
          type: "scatter", mode: "lines+markers", name: label, meta: {kind: "descriptor", key}, x, yaxis: panel.axis,
          y: values.map((v) => (v.mean === null || v.mean === undefined ? null : v.mean * panel.scale)),
          error_y: {type: "data", visible: true, array: values.map((v) => (v.standard_error ?? 0) * panel.scale)},
          text: runs.map((run, i) => `${runLabel(run)}, ${values[i].count ?? 0} images`),
          line: {color: colour}, hovertemplate: "%{text}: %{y:.2f}<extra>" + label + "</extra>",
        });
      }
    }
    return {
      data,
      layout: baseLayout({
        height: 620, grid: {rows: 3, columns: 1, pattern: "independent", roworder: "top to bottom"},
        xaxis: {anchor: "y3", title: {text: "predicted latency (s)"}},
        yaxis: {domain: [0.7, 1], title: {text: panels[0].title}, rangemode: "tozero"},
        yaxis2: {domain: [0.36, 0.64], title: {text: panels[1].title}, rangemode: "tozero"},
        yaxis3: {domain: [0, 0.3], title: {text: panels[2].title}, rangemode: "tozero"},
        legend: {orientation: "v", x: 1.02, y: 1},
        margin: {l: 80, r: 130, t: 20, b: 50},
      }),
    };
  }

  /** The best networks of the runs, by their cost. */
  function bestRuns(search) {
    return search.runs.filter((run) => run.best).sort((a, b) => a.best.flops - b.best.flops);
  }

  /**
   * The paper's Fig. 6 (predicted): memory (KiB) and latency (s) of each run's best network against
   * its parameters and its Flops, with the device's limits as lines.
   */
  function fig6(search, device) {
    const runs = bestRuns(search);
    const params = runs.map((run) => run.best.params);
    const flops = runs.map((run) => run.best.flops / 1e3);
    const ram = runs.map((run) => run.best.peak_ram_bytes / 1024);
    const flash = runs.map((run) => run.best.flash_bytes / 1024);
    const latency = runs.map((run) => run.best.predicted_latency_s);
    const text = runs.map(runLabel);
    const point = (name, x, y, xaxis, yaxis, colour, showlegend, kind) => ({
      type: "scatter", mode: "markers", name, x, y, text, xaxis, yaxis, showlegend, meta: {kind},
      marker: {symbol: "star", size: 11, color: colour}, legendgroup: name,
      hovertemplate: "%{text}: %{y:.2f} at %{x}<extra>" + name + "</extra>",
    });
    const data = [
      point("flash (KiB)", params, flash, "x", "y", "#1f77b4", true, "flash"),
      point("peak RAM (KiB)", params, ram, "x", "y", "#d62728", true, "ram"),
      point("flash (KiB)", flops, flash, "x2", "y2", "#1f77b4", false, "flash"),
      point("peak RAM (KiB)", flops, ram, "x2", "y2", "#d62728", false, "ram"),
      point("predicted latency (s)", params, latency, "x3", "y3", "#2ca02c", true, "latency"),
      point("predicted latency (s)", flops, latency, "x4", "y4", "#2ca02c", false, "latency"),
    ];
    const shapes = [];
    const annotations = [];
    if (device) {
      const limits = [["SRAM", device.sram_bytes / 1024, "#d62728"], ["flash", device.flash_bytes / 1024, "#1f77b4"]];
      for (const [xref, yref] of [["x domain", "y"], ["x2 domain", "y2"]]) {
        for (const [name, limit, colour] of limits) {
          shapes.push({type: "line", xref, yref, x0: 0, x1: 1, y0: limit, y1: limit,
                       line: {color: colour, width: 1, dash: "dash"}});
          annotations.push({xref, yref, x: 1, y: Math.log10(limit), xanchor: "right", yanchor: "bottom",
                            showarrow: false, text: `${device.name} ${name} (${limit.toFixed(0)} KiB)`,
                            font: {color: colour, size: 10}});
        }
      }
    }
    return {
      data,
      layout: baseLayout({
        height: 560, grid: {rows: 2, columns: 2, pattern: "independent"}, shapes, annotations,
        xaxis: {title: {text: "parameters"}}, xaxis2: {title: {text: "KFlops"}},
        xaxis3: {title: {text: "parameters"}}, xaxis4: {title: {text: "KFlops"}},
        yaxis: {title: {text: "KiB"}, type: "log"}, yaxis2: {title: {text: "KiB"}, type: "log"},
        yaxis3: {title: {text: "s"}}, yaxis4: {title: {text: "s"}},
        legend: {orientation: "h", y: -0.15},
      }),
    };
  }

  /** The paper's Fig. 7 (predicted): latency, peak RAM and flash of each run's best network against its input size. */
  function fig7(search) {
    const runs = bestRuns(search);
    const size = runs.map((run) => run.best.genome.input_size);
    const text = runs.map(runLabel);
    const panel = (y, axis, xaxis, name, colour, kind) => ({
      type: "scatter", mode: "markers", name, x: size, y, xaxis, yaxis: axis, text, meta: {kind},
      marker: {symbol: "star", size: 11, color: colour},
      hovertemplate: "%{text}: %{y:.2f} at %{x} px<extra>" + name + "</extra>",
    });
    const titles = ["predicted latency (s)", "peak RAM (KiB)", "flash (KiB)"];
    return {
      data: [
        panel(runs.map((run) => run.best.predicted_latency_s), "y", "x", titles[0], "#2ca02c", "latency"),
        panel(runs.map((run) => run.best.peak_ram_bytes / 1024), "y2", "x2", titles[1], "#d62728", "ram"),
        panel(runs.map((run) => run.best.flash_bytes / 1024), "y3", "x3", titles[2], "#1f77b4", "flash"),
      ],
      layout: baseLayout({
        height: 320, grid: {rows: 1, columns: 3, pattern: "independent"}, showlegend: false,
        margin: {l: 60, r: 20, t: 30, b: 50},
        annotations: titles.map((text, i) => ({xref: `x${i ? i + 1 : ""} domain`, yref: `y${i ? i + 1 : ""} domain`,
                                               x: 0.5, y: 1, xanchor: "center", yanchor: "bottom", showarrow: false,
                                               text, font: {size: 12}})),
        xaxis: {title: {text: "input size (px)"}}, xaxis2: {title: {text: "input size (px)"}},
        xaxis3: {title: {text: "input size (px)"}},
        yaxis: {title: {text: "s"}}, yaxis2: {title: {text: "KiB"}}, yaxis3: {title: {text: "KiB"}},
      }),
    };
  }

  /** A learning curve: training and validation loss, and validation accuracy, per epoch. */
  function trainingCurve(history) {
    const epochs = history.map((r) => r.epoch);
    return {
      data: [
        {type: "scatter", mode: "lines+markers", name: "training loss", meta: {kind: "train_loss"}, x: epochs,
         y: history.map((r) => r.train_loss), line: {color: "#1f77b4"}},
        {type: "scatter", mode: "lines+markers", name: "validation loss", meta: {kind: "val_loss"}, x: epochs,
         y: history.map((r) => r.val_loss), line: {color: "#ff7f0e"}},
        {type: "scatter", mode: "lines+markers", name: "validation mean accuracy", meta: {kind: "val_accuracy"}, x: epochs,
         y: history.map((r) => r.val_accuracy_mean), yaxis: "y2", line: {color: "#2ca02c", dash: "dot"}},
      ],
      layout: baseLayout({
        height: 360,
        xaxis: {title: {text: "epoch"}, dtick: epochs.length <= 20 ? 1 : undefined},
        yaxis: {title: {text: "cross-entropy loss"}, rangemode: "tozero"},
        yaxis2: {title: {text: "mean accuracy"}, overlaying: "y", side: "right", range: [0, 1], tickmode: "auto",
                 showgrid: false, zeroline: false},
        margin: {l: 60, r: 60, t: 20, b: 50},
      }),
    };
  }

  /** Peak RAM and flash of a network against the device's SRAM and flash, in KiB. */
  function resources(candidate, device) {
    const names = ["peak RAM", "flash"];
    const used = [candidate.peak_ram_bytes / 1024, candidate.flash_bytes / 1024];
    const limits = [device.sram_bytes / 1024, device.flash_bytes / 1024];
    return {
      data: [
        {type: "bar", orientation: "h", name: "used", meta: {kind: "used"}, y: names, x: used,
         marker: {color: used.map((u, i) => (u <= limits[i] ? "#2ca02c" : "#d62728"))},
         text: used.map((u, i) => `${u.toFixed(1)} KiB (${((100 * u) / limits[i]).toFixed(1)} % of ${limits[i].toFixed(0)})`),
         textposition: "outside", hovertemplate: "%{y}: %{x:.1f} KiB<extra></extra>"},
        {type: "bar", orientation: "h", name: `${device.name} limit`, meta: {kind: "limit"}, y: names, x: limits,
         marker: {color: "rgba(0,0,0,0.08)", line: {color: "#555", width: 1}}, hovertemplate: "limit %{x:.0f} KiB<extra></extra>"},
      ],
      layout: baseLayout({
        barmode: "overlay", height: 200, xaxis: {title: {text: "KiB"}, type: "log"},
        margin: {l: 80, r: 30, t: 10, b: 40}, legend: {orientation: "h", y: -0.45},
      }),
    };
  }

  const CONFIG = {responsive: true, displaylogo: false, modeBarButtonsToRemove: ["select2d", "lasso2d"]};

  /** Draws `figure` into `div` (again in place, keeping the reader's zoom, when it is redrawn). */
  function plot(div, figure) {
    return window.Plotly.react(div, figure.data, figure.layout, CONFIG);
  }

  affnas.charts = {scatter, bestSoFar, fig3, fig4, fig6, fig7, trainingCurve, resources, paretoFront, finishedRuns,
                   runColour, runLabel};
  affnas.plot = plot;
})(window.affnas);
