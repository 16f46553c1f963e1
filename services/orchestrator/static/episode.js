// One episode: live updates over server-sent events, and a step slider to replay a finished run.
"use strict";
(function () {
  GeoNav.initTokenBox();
  const $ = (id) => document.getElementById(id);
  const id = decodeURIComponent(window.location.pathname.split("/").filter(Boolean).pop());
  const base = `/v1/episodes/${encodeURIComponent(id)}`;
  const state = { points: [], decisions: [], stages: [], priors: null, ortho: null, view: null, live: false, shown: -1 };

  function esc(s) { return String(s === undefined || s === null ? "" : s).replace(/[&<>]/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;" }[c])); }

  function renderView(v) {
    state.view = v;
    $("title").textContent = `${v.id} · ${v.map_name || ""} · ${v.difficulty || ""}`;
    $("status").textContent = v.status; $("status").className = `status ${v.status}`;
    $("agent").textContent = `${v.agent}${v.ablations && v.ablations.length ? " (" + v.ablations.join(", ") + ")" : ""}`;
    $("instruction").textContent = v.instruction || v.dataset_episode || "";
    const m = v.metrics;
    $("metrics").textContent = m ? `NE ${GeoNav.fmt(m.ne)} m · success ${m.success ? "yes" : "no"} · oracle ${m.oracle_success ? "yes" : "no"} · SPL ${GeoNav.fmt(m.spl, 2)} · path ${GeoNav.fmt(m.path_length)} m` : "–";
    $("usage").textContent = `${v.reasoner_calls} LLM calls · ${v.prompt_tokens}+${v.completion_tokens} tokens · ${v.fallbacks} fallbacks`;
    if (!state.live) setStep(v.step, v.stage, v.distance_to_goal);
  }

  function setStep(step, stage, distance) {
    $("step").textContent = step;
    if (stage !== undefined) $("stage").textContent = stage || "–";
    if (distance !== undefined && distance !== null) $("distance").textContent = `${GeoNav.fmt(distance)} m`;
  }

  function addDecision(d) {
    state.decisions.push(d);
    const el = document.createElement("div");
    el.className = "decision";
    el.dataset.step = d.step || 0;
    const actions = (d.actions || []).join(" ");
    el.innerHTML = `<div class="meta">step ${d.step === undefined ? "–" : d.step} · ${esc(d.stage || "plan")} · ${esc(d.backend || "")}${d.fallback ? " · fallback: " + esc(d.fallback) : ""}</div>` +
      `<div>${esc(d.reasoning || d.goal || "")}</div><div class="mono">${esc(actions)}</div>`;
    $("decisions").appendChild(el);
    $("decisions").scrollTop = $("decisions").scrollHeight;
    if (d.query_trace) $("query").textContent = d.query_trace;
    if (d.goal) $("subgoal").textContent = d.goal;
  }

  function toPixel(x, y, canvas) {
    const b = state.priors.bounds;
    return [((x - b.x_min) / (b.x_max - b.x_min)) * canvas.width, ((b.y_max - y) / (b.y_max - b.y_min)) * canvas.height];
  }

  function draw(upto) {
    const canvas = $("traj");
    const ctx = canvas.getContext("2d");
    ctx.fillStyle = "#222"; ctx.fillRect(0, 0, canvas.width, canvas.height);
    if (state.ortho) ctx.drawImage(state.ortho, 0, 0, canvas.width, canvas.height);
    if (!state.priors) return;
    const pts = state.points.filter((p) => upto === undefined || p.step <= upto);
    ctx.lineWidth = 3; ctx.strokeStyle = "#ffd400"; ctx.beginPath();
    pts.forEach((p, i) => { const [px, py] = toPixel(p.pose[0], p.pose[1], canvas); if (i) ctx.lineTo(px, py); else ctx.moveTo(px, py); });
    ctx.stroke();
    const last = pts[pts.length - 1];
    if (last) {
      const [px, py] = toPixel(last.pose[0], last.pose[1], canvas);
      ctx.fillStyle = "#ff2d55"; ctx.beginPath(); ctx.arc(px, py, 7, 0, 2 * Math.PI); ctx.fill();
      const yaw = last.pose[3];
      ctx.strokeStyle = "#ff2d55"; ctx.beginPath(); ctx.moveTo(px, py); ctx.lineTo(px + 18 * Math.cos(yaw), py - 18 * Math.sin(yaw)); ctx.stroke();
    }
  }

  function refreshScm() { $("scm").src = GeoNav.url(`${base}/scm.png`, { size: 768, t: Date.now() }); }
  function refreshCamera() { $("camera").src = GeoNav.url(`${base}/frame.jpg`, { t: Date.now() }); }

  async function refreshHsg() {
    try {
      const s = await GeoNav.api(`${base}/hsg/summary`);
      $("hsg").textContent = JSON.stringify(s, null, 1).slice(0, 2000);
    } catch (e) { /* the memory service may not have this episode yet */ }
  }

  async function loadMap(mapName) {
    if (!mapName || state.priors) return;
    state.priors = await GeoNav.api(`/v1/maps/${encodeURIComponent(mapName)}/priors`);
    const img = new Image();
    img.onload = () => { state.ortho = img; draw(state.shown >= 0 ? state.shown : undefined); };
    img.src = GeoNav.url(`/v1/maps/${encodeURIComponent(mapName)}/orthophoto`);
  }

  function onEvent(kind, data) {
    if (kind === "step") {
      state.points.push(data);
      setStep(data.step, data.stage, data.distance_to_goal);
      draw();
      refreshCamera();
      if (data.step % 5 === 0) { refreshScm(); refreshHsg(); }
    } else if (kind === "decision") {
      addDecision(data);
    } else if (kind === "plan") {
      addDecision({ stage: "plan", reasoning: data.summary, actions: (data.sub_goals || []).map((g) => `${g.strategy}: ${g.goal}`) });
    } else if (kind === "start") {
      state.points.push({ step: 0, pose: data.start_pose });
      loadMap(data.map).catch(GeoNav.showError);
    }
  }

  function live() {
    state.live = true;
    const es = new EventSource(GeoNav.url(`${base}/events`));
    ["start", "plan", "stage", "decision", "step", "status", "end", "hold", "fallback"].forEach((k) =>
      es.addEventListener(k, (ev) => onEvent(k, JSON.parse(ev.data))));
    es.addEventListener("eof", () => { es.close(); state.live = false; finish(); });
    es.onerror = () => { if (es.readyState === EventSource.CLOSED) { state.live = false; } };
  }

  async function finish() {
    const v = await GeoNav.api(base);
    renderView(v);
    refreshScm(); refreshHsg();
    const traj = await GeoNav.api(`${base}/trajectory`);
    state.points = traj.points;
    const slider = $("replay");
    slider.max = state.points.length ? state.points[state.points.length - 1].step : 0;
    slider.value = slider.max;
    $("replay-card").hidden = false;
    showStep(Number(slider.value));
  }

  function showStep(k) {
    state.shown = k;
    $("replay-step").textContent = k;
    const p = state.points.filter((q) => q.step <= k).pop();
    if (p) setStep(p.step, p.stage, p.distance_to_goal);
    document.querySelectorAll(".decision").forEach((el) => el.classList.remove("hl"));
    const shown = [...document.querySelectorAll(".decision")].filter((el) => Number(el.dataset.step) <= k).pop();
    if (shown) { shown.classList.add("hl"); shown.scrollIntoView({ block: "nearest" }); }
    draw(k);
  }

  async function start() {
    try {
      const v = await GeoNav.api(base);
      renderView(v);
      $("maxsteps").textContent = 200;
      await loadMap(v.map_name);
      const trace = await GeoNav.api(`${base}/trace`);
      trace.entries.forEach((e) => { if (e.kind === "decision" || e.kind === "plan") onEvent(e.kind, e.data); });
      refreshScm(); refreshHsg();
      if (v.status === "queued" || v.status === "running") {
        state.decisions = []; $("decisions").innerHTML = "";
        live();
      } else {
        await finish();
      }
    } catch (e) { GeoNav.showError(e); }
  }

  $("replay").addEventListener("input", (ev) => showStep(Number(ev.target.value)));
  start();
  setInterval(async () => { if (state.live) { try { renderView(await GeoNav.api(base)); } catch (e) { /* keep going */ } } }, 3000);
})();
