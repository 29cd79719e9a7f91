/* affnas dashboard, page "Final model": a run's best network (/searches/{id}/runs/{run_id}) or one final model
 * of a run (/searches/{id}/finals/{final_id}: a pareto run's front member) trained in full: test metrics per class,
 * grasp-descriptor errors, its learning curve, example overlays, its figures on the microcontroller
 * (TensorFlow Lite Micro's arena and flash of the delivered .tflite, the search's precision, then of the other,
 * and board measurements) and its files. */
"use strict";

(function (affnas) {
  const {h, api, fmt, charts} = affnas;
  const V = affnas.vocabulary;
  const POLL_MS = 3000;
  const DESCRIPTORS = [
    ["barycenter_x", "barycenter x", "% of the mask side", 100],
    ["barycenter_y", "barycenter y", "% of the mask side", 100],
    ["width", "width W", "% of the mask side", 100],
    ["height", "height H", "% of the mask side", 100],
    ["orientation_degrees", "orientation", "degrees", 1],
  ];
  const DOWNLOADS = [["onnx", "ONNX network", "model.onnx"], ["tflite", "TFLite fp32", "model.tflite"],
                     ["tflite_int8", "TFLite int8", "model_int8.tflite"], ["weights", "PyTorch weights", "weights.pt"],
                     ["metrics", "metrics (JSON)", "metrics.json"]];

  /* The final model's .tflite files as TensorFlow Lite Micro ran them: the delivered one (the search's precision)
   * first, then the other; measured beside predicted, their fit on the measured figures, their test accuracy. */
  function deviceTable(final, device) {
    const tflite = (final.metrics || {}).tflite || {};
    const delivered = final.deliverable;
    if (!final.measured) {
      return h("div", {},
        h("p", {id: "tflite-status", class: final.tflite_status === V.tflite.failed ? "error" : "muted"},
          `No TensorFlow Lite files (${final.tflite_status || "not recorded"})`
          + (final.tflite_error ? `: ${final.tflite_error}` : ".")),
        h("p", {id: "deliverable-fit"}, `Whether the delivered ${delivered.precision} file fits the ${device.name} `
          + `is unknown: it was not measured (predicted arena ${fmt.kib(delivered.predicted_arena_bytes)}; a `
          + "prediction alone never says it fits)."));
    }
    const predicted = final.predicted || {};
    const yesNo = (ok) => h("span", {class: ok ? "ok" : "error"}, ok ? "yes" : "no");
    const row = (p) => {
      const m = final.measured[p];
      const acc = (tflite[p] || {}).test_accuracy || {};
      const mine = p === delivered.precision;
      return [mine ? h("td", {}, h("strong", {}, p), " (delivered)") : p, h("td", {class: "num"}, fmt.kib(m.arena_bytes)),
        h("td", {class: "num"}, fmt.kib(mine ? delivered.predicted_arena_bytes : predicted[`${p}_arena_bytes`])),
        h("td", {class: "num"}, fmt.kib(m.flash_bytes)),
        h("td", {class: "num"}, fmt.kib(mine ? delivered.predicted_tflite_bytes : null)),
        yesNo(final.fits_device[p]), h("td", {class: "num"}, fmt.acc(acc.grasp)), h("td", {class: "num"}, fmt.acc(acc.mean))];
    };
    const order = [delivered.precision, ...V.precisions.filter((p) => p !== delivered.precision)];
    return h("div", {},
      affnas.table(["model", "arena (TFLM)", "arena (predicted)", "file (measured)", "file (predicted)",
                    `fits ${device.name}`, "test grasp acc.", "test mean acc."], order.map(row),
                   {id: "device-figures", class: "data compact"}),
      contradictionNote(delivered),
      h("p", {class: "muted small"}, `The delivered file is the ${delivered.precision} .tflite, the search's `
        + `precision; the other is exported too. Contract figures of the same network: peak RAM `
        + `${fmt.kib(predicted.peak_ram_bytes)}, flash ${fmt.kib(predicted.flash_bytes)} (float32). Device: `
        + `${fmt.kib(device.sram_bytes)} SRAM, ${fmt.kib(device.flash_bytes)} flash. fp32 TFLite differs from PyTorch `
        + `by at most ${Number(tflite.fp32_max_abs_diff).toExponential(1)} on ${tflite.checked_inputs} test crops.`));
  }

  /* Where TFLM's figures of the delivered file contradict the search's prediction: both figures, in words. */
  function contradictionNote(delivered) {
    if (!delivered.contradictions.length) return null;
    return h("div", {id: "contradictions", class: "reason"},
      h("p", {}, "The measured figures contradict the prediction the search judged this network by:"),
      h("ul", {}, delivered.contradictions.map((c) => h("li", {}, c.message))));
  }

  function boardTable(board) {
    return affnas.table(["model", "status", "latency", "RAM", "flash", "agent", "error"], board.map((m) => [
      m.precision, affnas.badge(m.status), h("td", {class: "num"}, fmt.seconds(m.latency_s)),
      h("td", {class: "num"}, fmt.kib(m.ram_bytes)), h("td", {class: "num"}, fmt.kib(m.flash_bytes)), m.agent || fmt.DASH,
      m.error ? h("span", {class: "error", title: m.stderr || ""}, m.error) : fmt.DASH]),
    {id: "board-measurements", class: "data compact"});
  }

  function metricsTable(metrics) {
    const names = [...V.classes, "mean"];
    const row = (label, values) => [label, ...names.map((n) => h("td", {class: "num"},
      fmt.acc(values ? values[n] : null)))];
    const iou = Object.assign({}, metrics.test_iou || {}, {mean: metrics.test_miou});
    return affnas.table(["", ...names.map((n) => V.class_names[n] || n)], [
      row("pixel accuracy", metrics.test_accuracy),
      row("IoU", iou),
      row(`weighted F (β² = ${metrics.weighted_f_beta2})`, metrics.test_weighted_f),
    ], {id: "test-metrics", class: "data compact"});
  }

  function descriptorTable(descriptors) {
    const rows = DESCRIPTORS.map(([key, label, unit, scale]) => {
      const d = descriptors[key] || {};
      const value = (x) => (x === null || x === undefined ? fmt.DASH : (x * scale).toFixed(2));
      return [label, h("td", {class: "num"}, value(d.mean)), h("td", {class: "num"}, value(d.standard_error)), unit,
              h("td", {class: "num"}, String(d.count ?? 0))];
    });
    return h("div", {},
      affnas.table(["error", "mean", "standard error", "unit", "images"], rows, {id: "descriptors", class: "data compact"}),
      h("p", {class: "muted small"}, `${descriptors.grasp_missed ?? 0} test images had grasp pixels none of which was `
        + `predicted; orientation is scored for elongated grasp masks only (variance ratio ≥ ${descriptors.elongation_min}).`));
  }

  /** The page of `final`, one of `run`'s final models (null: none queued yet); `network` its candidate, if known;
   *  `prefix` names its downloaded files. */
  async function draw(main, search, run, final, network, prefix) {
    const title = h("div", {class: "title-row"},
      h("h1", {}, ids().final ? `Final model #${final.id} of front member #${final.candidate} `
        : `Final model of run ${fmt.multiplier(run.multiplier)} `, final ? affnas.badge(final.status) : null));
    const back = h("p", {}, h("a", {href: affnas.links.search(search.id)}, `← search #${search.id}`));
    if (!final) {
      affnas.clear(main, title, back, h("p", {class: "muted"}, "The final training is queued once the run's "
        + "evolution has ended."));
      return;
    }
    const metrics = final.metrics;
    const entries = [
      ["Network", h("span", {}, h("a", {href: affnas.links.candidate(search.id, final.candidate)}, `#${final.candidate}`),
        network ? h("code", {class: "small"}, " " + network.canonical) : null)],
      ["Threshold", `${fmt.mflops(run.flops_threshold)} (${fmt.seconds(run.predicted_latency_budget_s)})`],
    ];
    if (network) entries.push(["Predicted latency", fmt.seconds(network.predicted_latency_s)]);
    if (final.progress) entries.push(["Progress", `epoch ${final.progress.epoch}, loss ${fmt.num(final.progress.loss, 4)}`]);
    if (final.error) entries.push(["Error", h("span", {class: "error"}, final.error)]);
    if (metrics) {
      entries.push(["Dataset", `${metrics.dataset}: ${metrics.n_train} training, ${metrics.n_val} validation, `
        + `${metrics.n_test} test crops`], ["Epochs", `${metrics.epochs_run} (best: ${metrics.best_epoch})`],
      ["Training time", fmt.seconds(metrics.train_seconds)]);
    }
    affnas.clear(main, title, back,
      h("dl", {class: "facts"}, entries.flatMap(([term, value]) => [h("dt", {}, term), h("dd", {}, value)])));
    if (!metrics) return;
    const curve = h("div", {id: "final-curve", class: "chart"});
    const overlay = h("img", {id: "overlay", alt: "predicted affordances over test images", class: "overlay"});
    const delivered = final.deliverable.artifact;  // its file first, and said to be the one delivered
    const files = [...DOWNLOADS.filter(([kind]) => kind === delivered), ...DOWNLOADS.filter(([kind]) => kind !== delivered)];
    const downloads = h("p", {class: "downloads"}, files.filter(([kind]) => final.artifacts[kind]).map(
      ([kind, label, name]) => h("button", {type: "button", class: "download", dataset: {kind}, onclick: () =>
        api.download(final.artifacts[kind].replace(/^\/api\/v1/, ""), `${prefix}-${name}`)},
      kind === delivered ? `${label} (delivered)` : label)));
    main.append(
      h("section", {class: "card"}, h("h2", {}, "Test metrics per class"), metricsTable(metrics)),
      h("section", {class: "card"}, h("h2", {}, "Grasp-descriptor errors"), descriptorTable(metrics.grasp_descriptors || {})),
      h("section", {class: "card"}, h("h2", {}, "On the microcontroller (TensorFlow Lite Micro)"),
        deviceTable(final, search.device_profile)),
      ...(final.board.length ? [h("section", {class: "card"}, h("h2", {}, "Measured on the board"),
        boardTable(final.board))] : []),
      h("section", {class: "card"}, h("h2", {}, "Training curve"), curve),
      h("section", {class: "card"}, h("h2", {}, "Examples: test images, truth and prediction"), overlay),
      h("section", {class: "card"}, h("h2", {}, "Files"), downloads));
    const plots = [];
    if ((metrics.history || []).length) plots.push(affnas.plot(curve, charts.trainingCurve(metrics.history)));
    if (final.artifacts) overlay.src = await api.imageUrl(final.artifacts.overlay.replace(/^\/api\/v1/, ""));
    await Promise.all(plots);
  }

  const ids = affnas.ids;

  /** The run and final model the page is of: by the run's id (its best-ranked final), or by the final's own. */
  function located(search) {
    const wanted = ids();
    if (wanted.final) {
      const run = search.runs.find((r) => r.finals.some((f) => f.id === wanted.final));
      if (!run) throw new Error(`search ${wanted.search} has no final model ${wanted.final}`);
      return {run, final: run.finals.find((f) => f.id === wanted.final), prefix: `final-${wanted.final}`};
    }
    const run = search.runs.find((r) => r.id === wanted.run);
    if (!run) throw new Error(`search ${wanted.search} has no run ${wanted.run}`);
    return {run, final: run.final, prefix: `run-${run.id}`};
  }

  affnas.page(async (main) => {
    const searchId = ids().search;
    let network = null;
    const load = async () => {
      const search = await api.get(`/searches/${searchId}`);
      const {run, final, prefix} = located(search);
      document.title = final && ids().final ? `Final model #${final.id} · affnas`
        : `Final model, run ×${run.multiplier} · affnas`;
      if (final && run.best && run.best.id === final.candidate) network = run.best;
      else if (final && (!network || network.id !== final.candidate)) {
        network = await api.get(`/searches/${searchId}/candidates/${final.candidate}`);
      }
      await draw(main, search, run, final, network, prefix);
      return affnas.isActive(run.status) || Boolean(final && affnas.isActive(final.status));
    };
    if (await load()) affnas.poll(load, POLL_MS);
  });
})(window.affnas);
