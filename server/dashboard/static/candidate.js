/* affnas dashboard, page "Candidate": one network as a block diagram, its cost against the device, its
 * learning curve, its parent and the mutation that made it. */
"use strict";

(function (affnas) {
  const {h, api, fmt, charts} = affnas;
  const V = affnas.vocabulary;

  /** The genome as the network it builds: input, every block, the LR-ASPP head with its two taps, the mask. */
  function blockDiagram(network) {
    const flow = h("ol", {class: "blocks", id: "block-diagram", "aria-label": "network blocks, input first"});
    flow.append(h("li", {class: "block io"}, h("div", {class: "block-title"}, "input"),
      h("div", {}, `${network.input_size} × ${network.input_size} × 3`)));
    for (const block of network.blocks) {
      const taps = [block.index === network.low_tap ? "low tap" : null,
                    block.index === network.high_tap ? "high tap" : null].filter(Boolean);
      flow.append(h("li", {class: "block" + (taps.length ? " tapped" : ""), dataset: {index: block.index}},
        h("div", {class: "block-title"}, `block ${block.index}`, block.residual ? h("span", {class: "tag"}, "residual") : null),
        h("div", {}, `expand ${block.expand_filters}`),
        h("div", {}, `kernel ${block.kernel_size}, stride ${block.stride}`),
        h("div", {}, block.activation),
        h("div", {}, `filters ${block.in_channels} → ${block.out_channels}`),
        h("div", {class: "small muted"}, `${block.in_size} → ${block.out_size} px`),
        taps.map((tap) => h("div", {class: "tag tap"}, `LR-ASPP ${tap}`))));
    }
    flow.append(h("li", {class: "block head"}, h("div", {class: "block-title"}, "LR-ASPP head"),
      h("div", {}, `${network.head_filters} filters`),
      h("div", {class: "small muted"}, `taps: block ${network.low_tap} (low), block ${network.high_tap} (high)`)));
    flow.append(h("li", {class: "block io"}, h("div", {class: "block-title"}, "mask"),
      h("div", {}, `${network.mask_size} × ${network.mask_size} × 3 classes`)));
    return flow;
  }

  function accuracyTable(accuracy) {
    const names = [...V.classes, "mean"];
    return affnas.table(names.map((n) => V.class_names[n] || n), [names.map((n) => fmt.acc(accuracy ? accuracy[n] : null))],
      {class: "data compact", id: "val-accuracy"});
  }

  affnas.page(async (main) => {
    const ids = affnas.ids();
    const [candidate, search] = await Promise.all([
      api.get(`/searches/${ids.search}/candidates/${ids.candidate}`),
      api.get(`/searches/${ids.search}`),
    ]);
    const run = search.runs.find((r) => r.id === candidate.run);
    const searchLink = h("a", {href: affnas.links.search(search.id)}, `search #${search.id}`);
    const candidateLink = (id) => h("a", {href: affnas.links.candidate(search.id, id)}, `#${id}`);
    document.title = `Candidate #${candidate.id} · affnas`;
    const device = candidate.device;
    const threshold = run ? run.flops_threshold : null;
    const entries = [
      ["Search", h("span", {}, searchLink, run ? `, run ${fmt.multiplier(run.multiplier)}` : "")],
      ["Generation", `${candidate.generation}` + (candidate.slot === null ? "" : `, child ${candidate.slot}`)],
      ["Parent", candidate.parent === null ? h("span", {}, "the search's start genome ", h("code", {}, candidate.parent_canonical))
        : h("span", {}, candidateLink(candidate.parent), " ", h("code", {class: "small"}, candidate.parent_canonical))],
      ["Mutation", candidate.mutation || fmt.DASH],
      ["Genome", h("code", {id: "canonical"}, candidate.canonical)],
      ["Flops", `${fmt.mflops(candidate.flops)}` + (threshold ? ` (threshold ${fmt.mflops(threshold)})` : "")],
      ["Parameters", fmt.count(candidate.params)],
      ["Predicted latency", `${fmt.seconds(candidate.predicted_latency_s)} on ${device.name}`
        + (run ? ` (budget ${fmt.seconds(run.predicted_latency_budget_s)})` : "")],
      ["Fits the device", candidate.fits_device ? "yes" : "no"],
    ];
    if (candidate.predicted_arena_bytes !== null) {
      entries.push(["Predicted memory", `${fmt.kib(candidate.predicted_arena_bytes)} ${search.precision} TFLM arena `
        + `(SRAM ${fmt.kib(device.sram_bytes)}), ${fmt.kib(candidate.predicted_tflite_bytes)} .tflite `
        + `(flash ${fmt.kib(device.flash_bytes)})`]);
    }
    if (candidate.rejection_reason) entries.push(["Rejected", candidate.rejection_reason]);
    if (candidate.cached_from) entries.push(["Result reused from", candidateLink(candidate.cached_from)]);
    if (candidate.error) entries.push(["Error", h("span", {class: "error"}, candidate.error)]);
    if (candidate.val_loss !== null) {
      entries.push(["Validation loss", fmt.num(candidate.val_loss, 4)], ["Penalty", fmt.num(candidate.penalty, 4)],
                   ["Epochs", String(candidate.epochs_run)], ["Training time", fmt.seconds(candidate.train_seconds)],
                   ["Worker", candidate.worker || fmt.DASH]);
    }
    if (candidate.rung !== null) {
      entries.push(["Halving rung", `${candidate.rung} (trains up to ${candidate.epochs_target} epochs)`
        + (candidate.fully_trained ? "; fully trained" : "; stopped below the recipe's epochs: never a parent")]);
    }
    if (candidate.inherited) {
      const inh = candidate.inherited;
      entries.push(["Inherited", h("span", {id: "inherited"}, candidateLink(inh.parent_candidate_id),
        ` ${fmt.count(inh.params)} of ${fmt.count(inh.params_total)} parameters`
        + (inh.fresh_layers.length ? `; fresh: ${inh.fresh_layers.join(", ")}` : ""))]);
    }
    const resources = h("div", {id: "resources", class: "chart small-chart"});
    const curve = h("div", {id: "training-curve", class: "chart"});
    const history = candidate.history || [];
    affnas.clear(main,
      h("div", {class: "title-row"}, h("h1", {}, `Candidate #${candidate.id} `, affnas.badge(candidate.status),
        affnas.simulatedTag(candidate))),
      h("dl", {class: "facts"}, entries.flatMap(([term, value]) => [h("dt", {}, term), h("dd", {}, value)])),
      h("section", {class: "card"}, h("h2", {}, "Validation accuracy"), accuracyTable(candidate.val_accuracy)),
      h("section", {class: "card"}, h("h2", {}, "Network"), h("div", {class: "scroll"}, blockDiagram(candidate.network))),
      h("section", {class: "card"}, h("h2", {}, `Memory against the ${device.name}`), resources),
      h("section", {class: "card"}, h("h2", {}, "Training curve"),
        history.length ? curve : h("p", {class: "muted", id: "no-curve"},
          candidate.status === V.candidate.rejected ? "Rejected children are never trained."
            : candidate.status === V.candidate.cached ? "Its result is reused from an identical genome (see that candidate)."
              : "No epoch recorded yet.")),
      h("section", {class: "card"}, h("h2", {}, "Genome (JSON)"),
        h("pre", {id: "genome-json"}, JSON.stringify(candidate.genome, null, 2))));
    const drawn = [affnas.plot(resources, charts.resources(candidate, device))];
    if (history.length) drawn.push(affnas.plot(curve, charts.trainingCurve(history)));
    await Promise.all(drawn);
  });
})(window.affnas);
