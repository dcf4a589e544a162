// GSE Lab dashboard: API calls with the session's CSRF token, figures, live job progress,
// uploads, and the job forms built from each kind's parameter schema.
"use strict";

const GSE = (() => {
  function csrf() {
    const m = document.cookie.match(/(?:^|;\s*)gse_csrf=([^;]+)/);
    return m ? decodeURIComponent(m[1]) : "";
  }

  async function api(method, path, body, extraHeaders) {
    const headers = Object.assign({ "X-CSRF-Token": csrf(), Accept: "application/json" }, extraHeaders || {});
    let payload = body;
    if (body !== undefined && !(body instanceof FormData)) {
      headers["Content-Type"] = "application/json";
      payload = JSON.stringify(body);
    }
    const r = await fetch("/api/v1" + path, { method, headers, body: payload, credentials: "same-origin" });
    let doc = null;
    const text = await r.text();
    try { doc = text ? JSON.parse(text) : null; } catch (e) { doc = { detail: text }; }
    if (!r.ok) {
      const err = new Error((doc && (doc.detail || doc.title)) || r.statusText);
      err.status = r.status; err.problem = doc || {};
      throw err;
    }
    return doc;
  }

  // On a phone a figure keeps its plot area: slimmer margins, labels of the right margin (the SI limits)
  // drawn inside the plot, category labels turned upright one per line instead of side by side.
  function narrow(layout, width) {
    const m = layout.margin || {};
    layout.margin = Object.assign({}, m, { l: Math.min(m.l ?? 70, 52), r: Math.min(m.r ?? 20, 12) });
    (layout.annotations || []).forEach((a) => {
      if (a.xref === "paper" && a.x >= 1) { a.x = 1; a.xanchor = "right"; a.xshift = -2; a.font = Object.assign({}, a.font, { size: 9 }); }
    });
    const ax = layout.xaxis || {};
    if (ax.title && typeof ax.title.text === "string" && ax.title.text.length > 40) ax.title.text = ax.title.text.split(" (")[0];
    if (Array.isArray(ax.ticktext) && ax.ticktext.length > 2) {
      const longest = Math.max(...ax.ticktext.map((t) => String(t).replace(/<br>/g, " ").length));
      ax.ticktext = ax.ticktext.map((t) => String(t).replace(/<br>/g, " "));
      ax.tickangle = -90;
      ax.tickfont = Object.assign({}, ax.tickfont, { size: 10 });
      const extra = Math.round(longest * 5.5);
      layout.margin.b = (layout.margin.b ?? 60) + extra;
      layout.height = (layout.height || 400) + extra;
      if (layout.legend && typeof layout.legend.y === "number") {
        const plot = layout.height - (layout.margin.t ?? 40) - layout.margin.b;
        layout.legend.y = -Math.min(2, (extra + 92) / Math.max(120, plot));
      }
    }
    if (layout.font) layout.font = Object.assign({}, layout.font, { size: Math.min(layout.font.size || 13, 12) });
    return width;
  }

  // --- figures: <script type="application/json" data-figure="id"> next to <div id="id" class="plot"> ---
  function drawFigures(root) {
    if (typeof Plotly === "undefined") return;
    (root || document).querySelectorAll("script[data-figure]").forEach((s) => {
      const el = document.getElementById(s.dataset.figure);
      if (!el || el.dataset.drawn) return;
      const fig = JSON.parse(s.textContent);
      el.dataset.drawn = "1";
      if (el.clientWidth && el.clientWidth < 600) narrow(fig.layout || {}, el.clientWidth);
      el.style.height = ((fig.layout && fig.layout.height) || 400) + "px";
      Plotly.newPlot(el, fig.data, fig.layout, { responsive: true, displaylogo: false });
    });
  }

  // --- live job progress (server-sent events) ---
  const STATUS_TEXT = { queued: "queued", running: "running", succeeded: "succeeded", failed: "failed", cancelled: "cancelled" };

  function showProgress(box, job) {
    const bar = box.querySelector(".progress > span");
    const pct = Math.round(100 * (job.progress.fraction || 0));
    if (bar) bar.style.width = pct + "%";
    const prog = box.querySelector(".progress");
    if (prog) { prog.setAttribute("aria-valuenow", String(pct)); }
    const st = box.querySelector(".status");
    if (st) { st.textContent = STATUS_TEXT[job.status] || job.status; st.className = "badge status " + job.status; }
    const msg = box.querySelector(".message");
    if (msg) msg.textContent = (job.progress.message || "") + (pct ? ` (${pct} %)` : "");
    if (["succeeded", "failed", "cancelled"].includes(job.status)) {
      box.querySelectorAll("[data-while-live]").forEach((el) => el.remove());
    }
  }

  function watchJob(box, onEnd) {
    const id = box.dataset.jobId;
    const log = box.querySelector("pre.log");
    const es = new EventSource(`/api/v1/jobs/${id}/events`);
    es.addEventListener("progress", (e) => showProgress(box, JSON.parse(e.data)));
    es.addEventListener("log", (e) => {
      if (!log) return;
      const d = JSON.parse(e.data);
      if (log.dataset.lastSeq && Number(log.dataset.lastSeq) >= d.seq) return;
      log.dataset.lastSeq = d.seq;
      log.textContent += d.line + "\n";
      log.scrollTop = log.scrollHeight;
    });
    es.addEventListener("end", (e) => {
      es.close();
      const d = JSON.parse(e.data);
      box.dataset.ended = d.status;
      if (onEnd) onEnd(d.status);
    });
    es.onerror = () => { /* the browser reconnects by itself */ };
    return es;
  }

  function watchJobs() {
    const boxes = Array.from(document.querySelectorAll("[data-job-id][data-live]"));
    // Browsers allow about six connections per host: stream a few, poll the rest.
    boxes.slice(0, 3).forEach((b) => watchJob(b, b.dataset.reloadOnEnd ? () => setTimeout(() => location.reload(), 400) : null));
    const rest = boxes.slice(3);
    if (rest.length) {
      const tick = async () => {
        for (const b of rest) {
          if (b.dataset.ended) continue;
          try {
            const j = await api("GET", `/jobs/${b.dataset.jobId}`);
            showProgress(b, j);
            if (["succeeded", "failed", "cancelled"].includes(j.status)) b.dataset.ended = j.status;
          } catch (e) { /* keep polling */ }
        }
        if (rest.some((b) => !b.dataset.ended)) setTimeout(tick, 1500);
      };
      tick();
    }
  }

  function problemText(err) {
    const p = err.problem || {};
    let text = p.detail || err.message;
    if (p.errors && p.errors.length) text += ": " + p.errors.map((e) => `${(e.loc || []).slice(-1)[0]} — ${e.msg}`).join("; ");
    return text;
  }

  function say(el, text, kind) {
    if (!el) return;
    el.textContent = text;
    el.className = "notice" + (kind ? " " + kind : "");
    el.hidden = !text;
  }

  // --- forms posting to the API ---
  function wireUpload(form) {
    const out = form.querySelector("[role=status]");
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const btn = form.querySelector("button[type=submit]");
      const fd = new FormData();
      for (const f of form.querySelector("input[type=file]").files) fd.append("file", f);
      for (const name of ["subject_id", "speed_mps", "prosthesis", "notes"]) {
        const el = form.elements[name];
        if (el && el.value !== "") fd.append(name, el.value);
      }
      btn.disabled = true;
      say(out, "Uploading and checking the file…");
      try {
        const t = await api("POST", "/trials", fd);
        say(out, `Stored as trial ${t.id}; its analysis has started.`, "ok");
        location.href = `/trials/${t.id}`;
      } catch (err) {
        say(out, "Not stored: " + problemText(err), "bad");
      } finally { btn.disabled = false; }
    });
  }

  function wireJson(form) {
    // <form data-api="POST /subjects" data-next="/subjects/{id}">; fields become a JSON body.
    const [method, path] = form.dataset.api.split(" ");
    const out = form.querySelector("[role=status]");
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      const body = {};
      for (const el of form.elements) {
        if (!el.name || el.type === "submit") continue;
        if (el.type === "checkbox") { body[el.name] = el.checked; continue; }
        if (el.value === "") continue;
        body[el.name] = el.type === "number" ? Number(el.value) : el.value;
      }
      try {
        const doc = await api(method, path, method === "POST" && Object.keys(body).length === 0 ? undefined : body);
        if (form.dataset.next) location.href = form.dataset.next.replace("{id}", doc && doc.id);
        else location.reload();
      } catch (err) { say(out, problemText(err), "bad"); }
    });
  }

  // --- page buttons (no inline scripts or handlers: the pages run under a strict CSP) ---
  function wireButtons() {
    const cancel = document.getElementById("cancel-job");
    if (cancel) {
      cancel.addEventListener("click", async () => {
        cancel.disabled = true;
        try { await api("POST", `/jobs/${cancel.dataset.job}/cancel`); }
        catch (err) { say(document.getElementById("job-action-status"), problemText(err), "bad"); cancel.disabled = false; }
      });
    }
    const re = document.getElementById("reanalyse");
    if (re) {
      re.addEventListener("click", async () => {
        re.disabled = true;
        try { await api("POST", `/trials/${re.dataset.trial}/analyze`); location.reload(); }
        catch (err) { say(document.getElementById("trial-status"), problemText(err), "bad"); re.disabled = false; }
      });
    }
    document.querySelectorAll("[data-action=back]").forEach((a) => a.addEventListener("click", (ev) => {
      if (history.length > 1) { ev.preventDefault(); history.back(); }
    }));
  }

  function init() {
    wireButtons();
    drawFigures();
    watchJobs();
    document.querySelectorAll("form[data-upload]").forEach(wireUpload);
    document.querySelectorAll("form[data-api]").forEach(wireJson);
    const jf = document.getElementById("job-form");
    if (jf && window.GSEJobForm) window.GSEJobForm.init(jf);
  }

  document.addEventListener("DOMContentLoaded", init);
  return { api, csrf, drawFigures, watchJob, problemText, say };
})();
