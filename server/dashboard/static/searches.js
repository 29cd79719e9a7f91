/* affnas dashboard, page "Searches": the team's searches (newest first) and the form to submit one. */
"use strict";

(function (affnas) {
  const {h, api, fmt} = affnas;
  const PAGE_SIZE = 50;
  const POLL_MS = 3000;

  const KIND = affnas.vocabulary.field_kinds;

  function searchRow(search) {
    const p = search.progress;
    return [
      h("td", {}, h("a", {href: affnas.links.search(search.id), class: "search-link"}, `#${search.id}`)),
      h("td", {}, affnas.badge(search.status), affnas.simulatedTag(search)),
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

  function parseNumber(text, integer) {
    const pattern = integer ? /^[-+]?\d+$/ : /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/;
    return pattern.test(text) ? Number(text) : text;  // the API names a value that is not a number
  }

  function parseJson(text) {
    try {
      return JSON.parse(text);
    } catch (_) {
      return text;  // sent as it is: the API says what it should be
    }
  }

  const same = (a, b) => JSON.stringify(a) === JSON.stringify(b);
  const shown = (value) => (typeof value === "string" ? value : JSON.stringify(value));

  function initialText(field) {
    if (!field.has_default || field.default === null) return "";
    if (field.kind === KIND.json) return JSON.stringify(field.default);
    return Array.isArray(field.default) ? field.default.join(", ") : String(field.default);
  }

  /** A select of `values` (any JSON values), the field's default selected; read(): the value chosen. */
  function selectOf(field, id, values, blank) {
    const select = h("select", {id, name: field.name},
      blank ? h("option", {value: ""}, blank) : null,
      values.map((value, i) => h("option", {value: String(i), selected: field.has_default && same(value, field.default)},
        shown(value))));
    return {node: select, focus: select, read: () => (select.value === "" ? {given: false}
      : {given: true, value: values[Number(select.value)]})};
  }

  /** The input of one request field, by its kind: {node, focus (what gets aria-describedby), read() → {given, value}}. */
  function fieldInput(field, lists) {
    const id = "field-" + field.name;
    const optional = field.required ? null : "(the server's default)";
    if (field.kind === KIND.choice) {
      const values = field.choices_from ? (lists[field.name] || []).map((item) => item.name) : field.choices;
      return selectOf(field, id, values, field.has_default && field.default !== null ? null : optional);
    }
    if (field.kind === KIND.boolean && !field.nullable && field.has_default) {
      const box = h("input", {type: "checkbox", id, name: field.name, checked: field.default === true});
      return {node: box, focus: box, read: () => ({given: true, value: box.checked})};
    }
    if (field.kind === KIND.boolean) return selectOf(field, id, [true, false], optional);
    if (field.kind === KIND.choices) {
      const boxes = field.choices.map((value, i) => h("input", {type: "checkbox", id: `${id}-${i}`,
        name: field.name, value: shown(value), checked: field.has_default && (field.default || []).some((d) => same(d, value))}));
      const group = h("span", {id, class: "choices", role: "group"},
        boxes.map((box, i) => h("label", {class: "choice"}, box, " ", shown(field.choices[i]))));
      return {node: group, focus: group,
              read: () => ({given: true, value: field.choices.filter((_, i) => boxes[i].checked)})};
    }
    const integer = field.kind === KIND.integer || (field.kind === KIND.numbers && field.item_kind === KIND.integer);
    const json = field.kind === KIND.json;
    const input = json
      ? h("textarea", {id, name: field.name, rows: 2, cols: 48, spellcheck: "false"}, initialText(field))
      : h("input", {id, name: field.name, value: initialText(field), placeholder: field.bounds || null,
                    inputmode: field.kind === KIND.text ? null : integer ? "numeric" : "decimal",
                    size: field.kind === KIND.numbers ? 32 : field.kind === KIND.text ? 24 : 14});
    const parse = field.kind === KIND.numbers ? parseList : json ? parseJson
      : field.kind === KIND.integer || field.kind === KIND.number ? (text) => parseNumber(text, integer) : (text) => text;
    return {node: input, focus: input, read: () => {
      const text = input.value.trim();
      return text === "" ? {given: false} : {given: true, value: parse(text)};  // empty: the server's default
    }};
  }

  /** What the API says of a field beside its description: required, bounds, whose parameter it is. */
  function notes(field) {
    const parts = [];
    if (field.required) parts.push("required");
    if (field.bounds) parts.push((field.kind === KIND.numbers ? "each " : "") + field.bounds);
    for (const [name, values] of Object.entries(field.parameter_of)) parts.push(`with ${name} ${values.join(" or ")}`);
    return parts.join(" · ");
  }

  /** The form of POST /searches: a row per field the API documents (the vocabulary's `submit_fields`), each
   *  with its default, bounds, choices and description; a refused field shows the API's message beside it. */
  function submitForm(fields, lists) {
    const inputs = {};
    const errors = {};
    const rows = {};
    for (const field of fields) {
      const input = fieldInput(field, lists);
      inputs[field.name] = input;
      errors[field.name] = h("span", {class: "field-error", id: `error-${field.name}`, role: "alert"});
      input.focus.setAttribute("aria-describedby", `error-${field.name} help-${field.name}`);
      const note = notes(field);
      rows[field.name] = h("div", {class: "field", id: `row-${field.name}`},
        h("label", {for: input.focus.tagName === "SPAN" ? null : input.focus.id, class: "mono"}, field.name),
        input.node,
        h("span", {class: "help", id: `help-${field.name}`}, field.description,
          note ? h("span", {class: "notes"}, ` [${note}]`) : null),
        errors[field.name]);
    }
    const byName = Object.fromEntries(fields.map((field) => [field.name, field]));
    /** A strategy's or fidelity's parameter is offered while its owner is chosen, and offered itself: strategy is
     *  one of objective threshold's, so under pareto aging's sample_size is not offered whatever strategy reads. */
    const applies = (field, seen = new Set()) => {
      const owners = Object.entries(field.parameter_of);
      seen.add(field.name);
      return owners.length === 0 || owners.some(([name, values]) => {
        if (!inputs[name] || seen.has(name) || !applies(byName[name], new Set(seen))) return false;
        const chosen = inputs[name].read();
        return chosen.given && values.some((value) => same(value, chosen.value));
      });
    };
    const refresh = () => {
      for (const field of fields) rows[field.name].hidden = !applies(field);
    };
    refresh();
    const general = h("p", {class: "field-error", id: "error-form", role: "alert"});
    const button = h("button", {type: "submit", id: "submit-search"}, "Submit search");
    const form = h("form", {id: "submit", class: "card", novalidate: true},
      h("h2", {}, "Submit a search"),
      h("p", {class: "help"}, "Every field of POST /searches, with the API's defaults; a field left empty takes "
        + "the server's default."),
      fields.map((field) => rows[field.name]), general, h("div", {class: "actions"}, button));
    form.addEventListener("change", refresh);

    form.addEventListener("submit", async (event) => {
      event.preventDefault();
      for (const node of [...Object.values(errors), general]) node.textContent = "";
      const body = {};
      for (const field of fields) {
        if (rows[field.name].hidden) continue;
        const entry = inputs[field.name].read();
        if (entry.given) body[field.name] = entry.value;  // the API names a missing required field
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
          const where = problem.path && problem.path !== problem.field ? `${problem.path}: ` : "";
          target.append(h("span", {class: "message"}, (target === general ? where : "") + problem.message));
        }
      }
    });
    return form;
  }

  affnas.page(async (main) => {
    const fields = affnas.vocabulary.submit_fields;
    const listed = fields.filter((field) => field.choices_from);  // e.g. the team's datasets
    const answers = await Promise.all(listed.map((field) => api.get(field.choices_from)));
    const lists = Object.fromEntries(listed.map((field, i) => [field.name, answers[i]]));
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
      submitForm(fields, lists));
    await load(0);
    affnas.poll(() => load(offset), POLL_MS);
  });
})(window.affnas);
