// Job forms built from each kind's params_schema (pydantic's JSON Schema): one labelled,
// validated field per parameter, choices for subjects, prostheses, trials and models, and the
// API's 422 errors shown beside the field they name.
"use strict";

window.GSEJobForm = (() => {
  // Parameters whose values are records of the lab: offer them as choices.
  const CHOICES = {
    subject: "capture_subjects", subjects: "subjects", holdout_subjects: "subjects",
    prosthesis: "hips", prostheses: "hips",
    trial: "captures", model: "models", model_equilibrium: "models", model_impedance: "models",
    benchmark: "benchmarks", reference: "references",
  };
  // ... and where a kind means other records by the same name
  const KIND_CHOICES = {
    train: { subjects: "benchmark_subjects", holdout_subjects: "benchmark_subjects" },
    bypass: { trial: "benchmark_trials", model_equilibrium: "models_equilibrium", model_impedance: "models_impedance" },
    simulate: { prosthesis: "rig_prostheses", model_equilibrium: "models_equilibrium", model_impedance: "models_impedance" },
    study: { prostheses: "rig_prostheses" },
  };
  const VALUE_LABELS = { ann: "ANN control (adaptive RBF network)", position: "direct position control",
    equilibrium: "equilibrium angle network", impedance: "impedance (stiffness, damping) network",
    self: "self-selected step", long: "long step", short: "short step" };
  const UNITS = { _mps: "m/s", _s: "s", _m: "m", _n: "N", _nm: "N·m", _deg: "°", _kg: "kg", _percent: "%" };

  function unitOf(name) {
    for (const [suffix, unit] of Object.entries(UNITS)) if (name.endsWith(suffix)) return unit;
    return "";
  }

  const NAMES = { osl_models: "OSL driven by trained models (pairs of model ids)", ann_parts: "ANN parts" };
  // What a parameter is for, where its schema does not say it in a clinician's words
  const HELP = {
    seed: "Fixes the simulated noise and random draws: the same seed repeats a run exactly, another seed gives an independent repeat",
  };

  // The empty choice of an optional list says what happens without a choice (the schema's "(default: …)")
  function defaultChoice(s) {
    const m = /default: ([^)]*)/.exec(s.description || "");
    return m ? m[1].charAt(0).toUpperCase() + m[1].slice(1) : "The lab's usual choice";
  }

  function humanName(name) {
    if (NAMES[name]) return NAMES[name];
    let n = name;
    for (const suffix of Object.keys(UNITS)) if (n.endsWith(suffix)) { n = n.slice(0, -suffix.length); break; }
    n = n.replace(/_/g, " ");
    return n.charAt(0).toUpperCase() + n.slice(1);
  }

  function resolve(schema, root) {
    if (schema && schema.$ref) {
      const key = schema.$ref.split("/").pop();
      return resolve((root.$defs || root.definitions || {})[key], root);
    }
    if (schema && schema.anyOf) {
      const nonNull = schema.anyOf.filter((s) => s.type !== "null");
      const nullable = nonNull.length < schema.anyOf.length;
      if (nonNull.length === 1) return Object.assign({}, schema, resolve(nonNull[0], root), { nullable, anyOf: undefined });
    }
    return schema || {};
  }

  function field(name, raw, root, required, options, prefill, kind) {
    const s = resolve(raw, root);
    const id = "p-" + name;
    const wrap = document.createElement("div");
    wrap.className = "field";
    wrap.dataset.param = name;
    const unit = unitOf(name);
    const label = document.createElement("label");
    label.htmlFor = id;
    label.textContent = humanName(name) + (unit ? ` (${unit})` : "") + (required ? " *" : "");
    wrap.appendChild(label);
    const type = s.type || (s.enum ? "string" : "string");
    let listName = (KIND_CHOICES[kind] || {})[name] || CHOICES[name];
    if (listName && !(options[listName] || []).length && listName === "capture_subjects") listName = "subjects";
    let input;
    const value = prefill !== undefined ? prefill : s.default;
    const itemSchema = type === "array" ? resolve(s.items || {}, root) : null;
    if (type === "object" || (itemSchema && itemSchema.type === "object")) {
      // a structured option (e.g. a study's sensitivity): typed as JSON
      input = document.createElement("input");
      input.type = "text";
      input.dataset.kind = "json";
      let example = s.properties && s.properties.samples ? '{"samples": 200}' : (type === "object" ? '{"name": value}' : '[{...}]');
      if (itemSchema && itemSchema.properties && itemSchema.properties.equilibrium) {
        // a study's OSL arms: one pair of the lab's own models
        const first = (list) => ((options[list] || [])[0] || { value: 1 }).value;
        example = JSON.stringify([{ equilibrium: first("models_equilibrium"), impedance: first("models_impedance") }]);
      }
      input.placeholder = "JSON, e.g. " + example;
      const empty = value === undefined || value === null || (typeof value === "object" && !Object.keys(value).length);
      if (!empty) input.value = JSON.stringify(value);
    } else if (type === "boolean") {
      input = document.createElement("input");
      input.type = "checkbox";
      input.checked = !!value;
    } else if (type === "array") {
      const item = resolve(s.items || {}, root);
      const choices = item.enum ? item.enum.map((v) => ({ value: v, label: VALUE_LABELS[v] || String(v) }))
        : (listName && options[listName]) || null;
      if (choices && choices.length) {
        input = document.createElement("select");
        input.multiple = true;
        input.size = Math.min(6, choices.length);
        const chosen = new Set((value || []).map(String));
        for (const c of choices) {
          const o = document.createElement("option");
          o.value = c.value; o.textContent = c.label; o.selected = chosen.has(String(c.value));
          input.appendChild(o);
        }
        input.dataset.kind = "multi";
        input.dataset.itemType = item.type || "string";
      } else {
        input = document.createElement("input");
        input.type = "text";
        input.value = (value || []).join(", ");
        input.placeholder = "comma-separated";
        input.dataset.kind = "list";
        input.dataset.itemType = item.type || "string";
      }
      if (s.minItems) input.dataset.minItems = s.minItems;
    } else if (s.enum || (listName && options[listName] && options[listName].length)) {
      input = document.createElement("select");
      const choices = s.enum ? s.enum.map((v) => ({ value: v, label: VALUE_LABELS[v] || String(v) })) : options[listName];
      if (!required || s.nullable) {
        const o = document.createElement("option");
        o.value = ""; o.textContent = s.nullable ? defaultChoice(s) : "–";
        input.appendChild(o);
      }
      for (const c of choices) {
        const o = document.createElement("option");
        o.value = c.value; o.textContent = c.label;
        if (value !== undefined && value !== null && String(value) === String(c.value)) o.selected = true;
        input.appendChild(o);
      }
      input.dataset.valueType = type;
    } else {
      input = document.createElement("input");
      if (type === "integer" || type === "number") {
        input.type = "number";
        input.step = type === "integer" ? "1" : "any";
        if (s.minimum !== undefined) input.min = s.minimum;
        if (s.maximum !== undefined) input.max = s.maximum;
        if (s.exclusiveMinimum !== undefined) input.min = s.exclusiveMinimum;
        if (s.exclusiveMaximum !== undefined) input.max = s.exclusiveMaximum;
      } else {
        input.type = "text";
        if (s.maxLength) input.maxLength = s.maxLength;
        if (s.minLength) input.minLength = s.minLength;
        if (s.pattern) input.pattern = s.pattern;
      }
      if (value !== undefined && value !== null) input.value = value;
      input.dataset.valueType = type;
    }
    input.id = id;
    input.name = name;
    if (required && input.type !== "checkbox") input.required = true;
    wrap.appendChild(input);
    const help = document.createElement("div");
    help.className = "help";
    const bits = [];
    if (s.description) bits.push(s.description);
    if (HELP[name]) bits.push(HELP[name]);
    // a range is said where it is the science's (speeds, durations); a storage limit (2³¹ − 1) is not
    const storageLimit = s.maximum !== undefined && s.maximum >= 2147483647;
    if (input.tagName !== "SELECT" && !storageLimit && (s.minimum !== undefined || s.maximum !== undefined)) bits.push(`from ${s.minimum ?? "…"} to ${s.maximum ?? "…"}${unit ? " " + unit : ""}`);
    if (s.default !== undefined && s.default !== null && type !== "boolean" && type !== "object") {
      // a default among the field's choices is said by its name (the prosthesis's, not its slug)
      const named = (v) => {
        const o = input.tagName === "SELECT" ? Array.from(input.options).find((x) => x.value === String(v)) : null;
        return (o && o.value !== "" && o.textContent) || VALUE_LABELS[v] || v;
      };
      const d = Array.isArray(s.default) ? s.default.map(named).join(", ") : named(s.default);
      bits.push(`default ${d}`);
    }
    if (type === "array" && !required) bits.push("leave empty for the lab's default");
    if (input.multiple) bits.push("Ctrl/⌘-click to choose several");
    help.textContent = bits.join(" · ");
    help.id = id + "-help";
    input.setAttribute("aria-describedby", help.id + " " + id + "-error");
    wrap.appendChild(help);
    const err = document.createElement("div");
    err.className = "error";
    err.id = id + "-error";
    err.setAttribute("aria-live", "polite");
    wrap.appendChild(err);
    return wrap;
  }

  function readValue(input) {
    if (input.type === "checkbox") return input.checked;
    const num = (t, v) => (t === "integer" ? parseInt(v, 10) : t === "number" ? Number(v) : v);
    if (input.dataset.kind === "multi") {
      const chosen = Array.from(input.selectedOptions).map((o) => num(input.dataset.itemType, o.value));
      return chosen.length ? chosen : undefined;  // none chosen: the lab's default
    }
    if (input.dataset.kind === "json") {
      if (!input.value.trim()) return undefined;
      try { return JSON.parse(input.value); } catch (e) { return input.value; }  // the server names the bad field
    }
    if (input.dataset.kind === "list") {
      if (!input.value.trim()) return undefined;
      return input.value.split(",").map((x) => x.trim()).filter(Boolean).map((x) => num(input.dataset.itemType, x));
    }
    if (input.value === "") return undefined;
    return num(input.dataset.valueType, input.value);
  }

  function render(form, kind, options, prefill) {
    const box = form.querySelector("#job-fields");
    box.innerHTML = "";
    const schema = kind.params_schema;
    const req = new Set(schema.required || []);
    for (const [name, raw] of Object.entries(schema.properties || {})) {
      if (name === "children") continue;  // noop's fan-out is for tests, not people
      box.appendChild(field(name, raw, schema, req.has(name), options, prefill[name], kind.kind));
    }
    form.querySelector("#job-kind-description").textContent = kind.description || "";
  }

  function init(form) {
    const kinds = JSON.parse(document.getElementById("job-kinds").textContent);
    const options = JSON.parse(document.getElementById("job-options").textContent);
    const prefill = JSON.parse(document.getElementById("job-prefill").textContent);
    const select = form.querySelector("#job-kind");
    const byKind = Object.fromEntries(kinds.map((k) => [k.kind, k]));
    render(form, byKind[select.value], options, prefill);
    select.addEventListener("change", () => render(form, byKind[select.value], options, {}));
    const out = form.querySelector("[role=status]");
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      form.querySelectorAll(".field .error").forEach((e) => (e.textContent = ""));
      if (!form.reportValidity()) return;
      const params = {};
      for (const input of form.querySelectorAll("#job-fields [name]")) {
        const v = readValue(input);
        if (v !== undefined) params[input.name] = v;
      }
      const btn = form.querySelector("button[type=submit]");
      btn.disabled = true;
      GSE.say(out, "Submitting…");
      try {
        const job = await GSE.api("POST", "/jobs", { kind: select.value, params });
        location.href = `/jobs/${job.id}`;
      } catch (err) {
        const p = err.problem || {};
        for (const e of p.errors || []) {
          const loc = e.loc || [];
          const name = loc[loc.indexOf("params") + 1];
          const slot = name && form.querySelector(`#p-${CSS.escape(String(name))}-error`);
          if (slot) slot.textContent = e.msg;
        }
        GSE.say(out, "Not submitted: " + GSE.problemText(err), "bad");
        btn.disabled = false;
      }
    });
  }

  return { init, resolve };
})();
