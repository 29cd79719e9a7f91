/* affnas dashboard, page "Searches": the team's searches (newest first) and the form to submit one. */
"use strict";

(function (affnas) {
  const {h, api, fmt} = affnas;
  const PAGE_SIZE = 50;
  const POLL_MS = 3000;

  /** The form's fields: name in the API, label, input attributes. Bounds, defaults and choices (a "choice"'s
   *  options: the names the OpenAPI document lists, the registries' of search_space) come from the API. */
  const FIELDS = [
    {name: "dataset", label: "Dataset", kind: "select"},
    {name: "flops_multipliers", label: "Flops threshold multipliers", kind: "list",
     help: "of the base Flops, one run each, e.g. 0.25, 0.5, 1 (empty: the paper's seven)"},
    {name: "generations", label: "Generations", kind: "integer", help: "per run"},
    {name: "children", label: "Children per generation (λ)", kind: "integer"},
    {name: "epochs", label: "Training epochs per child", kind: "integer"},
    {name: "seed", label: "Seed", kind: "integer"},
    {name: "strategy", label: "Strategy", kind: "choice"},
    {name: "mutation", label: "Mutation reach", kind: "choice"},
    {name: "fidelity", label: "Fidelity", kind: "choice"},
  ];

  function searchRow(search) {
    const p = search.progress;
    return [
      h("td", {}, h("a", {href: affnas.links.search(search.id), class: "search-link"}, `#${search.id}`)),
      h("td", {}, affnas.badge(search.status)),
      search.dataset,
      h("td", {class: "multipliers"}, search.flops_multipliers.map(fmt.multiplier).join(" ")),
      h("td", {}, affnas.progressBar(p.children_done, p.children_planned, "children trained")),
      h("td", {}, `${p.finals_done} / ${p.finals_planned}`),
      h("td", {title: fmt.date(search.created_at)}, fmt.age(search.created_at)),
      fmt.duration(search.started_at, search.finished_at),
    ];
  }

  function drawList(container, page, offset, load) {
    const rows = page.items.map(searchRow);
    const pager = h("p", {class: "pager"},
      offset > 0 ? h("button", {type: "button", onclick: () => load(Math.max(0, offset - PAGE_SIZE))}, "Newer") : null,
      ` ${page.total ? offset + 1 : 0}–${offset + page.items.length} of ${page.total} `,
      offset + page.items.length < page.total
        ? h("button", {type: "button", onclick: () => load(offset + PAGE_SIZE)}, "Older") : null);
    affnas.clear(container,
      page.total === 0
        ? h("p", {class: "muted", id: "no-searches"}, "No searches yet: submit one below.")
        : affnas.table(["Search", "Status", "Dataset", "Thresholds", "Children trained", "Final trainings",
                        "Created", "Duration"], rows, {id: "searches", class: "data"}),
      page.total > PAGE_SIZE ? pager : null);
  }

  function parseList(text) {
    const parts = text.split(/[\s,]+/).filter(Boolean);
    return parts.map((part) => (/^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(part) ? Number(part) : part));
  }

  function parseInteger(text) {
    return /^[-+]?\d+$/.test(text) ? Number(text) : text;
  }

  function submitForm(schema, datasets) {
    const properties = (schema && schema.properties) || {};
    const inputs = {};
    const errors = {};
    const rows = FIELDS.map((field) => {
      const property = properties[field.name] || {};
      let input;
      if (field.kind === "select") {
        input = h("select", {id: "field-" + field.name, name: field.name},
          datasets.map((d) => h("option", {value: d.name}, d.kind === d.name ? d.name : `${d.name} (${d.kind})`)));
      } else if (field.kind === "choice") {
        input = h("select", {id: "field-" + field.name, name: field.name},
          (property.enum || []).map((name) => h("option", {value: name, selected: name === property.default}, name)));
      } else {
        const initial = property.default === undefined ? ""
          : Array.isArray(property.default) ? property.default.join(", ") : String(property.default);
        const bounds = field.kind === "list" ? property.items || {} : property;
        const range = bounds.minimum !== undefined ? `${bounds.minimum}–${bounds.maximum}` : "";
        input = h("input", {id: "field-" + field.name, name: field.name, value: initial,
                            inputmode: field.kind === "integer" ? "numeric" : "decimal",
                            placeholder: range, size: field.kind === "list" ? 32 : 12});
      }
      inputs[field.name] = input;
      errors[field.name] = h("span", {class: "field-error", id: `error-${field.name}`, role: "alert"});
      input.setAttribute("aria-describedby", `error-${field.name}`);
      return h("div", {class: "field"},
        h("label", {for: input.id}, field.label), input,
        field.help ? h("span", {class: "help"}, field.help) : null, errors[field.name]);
    });
    const general = h("p", {class: "field-error", id: "error-form", role: "alert"});
    const button = h("button", {type: "submit", id: "submit-search"}, "Submit search");
    const form = h("form", {id: "submit", class: "card", novalidate: true},
      h("h2", {}, "Submit a search"), rows, general, h("div", {class: "actions"}, button));

    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      for (const node of [...Object.values(errors), general]) node.textContent = "";
      const body = {};
      for (const field of FIELDS) {
        const text = inputs[field.name].value.trim();
        if (text === "") continue;  // the API names a missing required field
        body[field.name] = field.kind === "list" ? parseList(text) : field.kind === "integer" ? parseInteger(text) : text;
      }
      button.disabled = true;
      try {
        const search = await api.post("/searches", body);
        location.assign(affnas.links.search(search.id));
      } catch (error) {
        button.disabled = false;
        if (!(error instanceof api.ApiError)) throw error;
        for (const problem of error.problems) {
          const target = problem.field && errors[problem.field] ? errors[problem.field] : general;
          target.append(h("span", {class: "message"}, problem.message));
        }
      }
    });
    return form;
  }

  affnas.page(async (main) => {
    const [datasets, openapi] = await Promise.all([
      api.get("/datasets"),
      fetch("/openapi.json").then((r) => r.json()),
    ]);
    const list = h("section", {id: "search-list", class: "card"});
    let offset = 0;
    let active = false;
    const load = async (newOffset) => {
      offset = newOffset;
      const page = await api.get(`/searches?limit=${PAGE_SIZE}&offset=${offset}`);
      drawList(list, page, offset, load);
      active = page.items.some((s) => affnas.isActive(s.status));
      return active;
    };
    affnas.clear(main, h("h1", {}, "Searches"), list,
      submitForm(openapi.components.schemas.SearchRequest, datasets));
    await load(0);
    affnas.poll(() => load(offset), POLL_MS);
  });
})(window.affnas);
