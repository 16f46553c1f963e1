// The episode list and the submit form.
"use strict";
(function () {
  GeoNav.initTokenBox();
  const $ = (id) => document.getElementById(id);
  let maps = [];

  function setMode() {
    const custom = $("mode").value === "custom";
    document.querySelectorAll(".custom-only").forEach((el) => { el.hidden = !custom; });
    document.querySelectorAll(".dataset-only").forEach((el) => { el.hidden = custom; });
  }

  async function loadMaps() {
    const data = await GeoNav.api("/v1/maps");
    maps = Array.isArray(data) ? data : (data.maps || data.items || []);
    $("map").innerHTML = maps.map((m) => `<option>${m.name || m.map_name || m}</option>`).join("");
    await loadEpisodes();
  }

  async function loadEpisodes() {
    const map = $("map").value;
    if (!map) return;
    const data = await GeoNav.api(`/v1/maps/${encodeURIComponent(map)}/episodes`);
    const items = Array.isArray(data) ? data : (data.episodes || data.items || []);
    $("episode").innerHTML = items.slice(0, 500).map((e) => {
      const id = e.episode_id || e.id;
      const label = `${e.split || ""} ${e.difficulty || ""} — ${(e.instruction || id).slice(0, 80)}`;
      return `<option value="${id}">${label}</option>`;
    }).join("");
  }

  async function submit(ev) {
    ev.preventDefault();
    GeoNav.showError(null);
    const body = { agent: $("agent").value, seed: Number($("seed").value || 0) };
    if ($("mode").value === "dataset") {
      body.dataset_episode = $("episode").value;
    } else {
      body.custom = { map_name: $("map").value, instruction: $("instruction").value,
                      start_pose: [Number($("sx").value), Number($("sy").value), 50 + groundOf($("map").value), Math.PI / 2] };
    }
    try {
      const r = await GeoNav.api("/v1/episodes", { method: "POST", body });
      await refresh();
      window.location.href = `/view/${r.id}`;
    } catch (e) { GeoNav.showError(e); }
  }

  function groundOf(name) {
    const m = maps.find((x) => (x.name || x.map_name) === name);
    return m && m.ground_level !== undefined ? m.ground_level : 0;
  }

  function row(e) {
    const m = e.metrics || {};
    const instr = (e.instruction || e.dataset_episode || "").replace(/</g, "&lt;");
    return `<tr data-id="${e.id}"><td><a href="/view/${e.id}">${e.id}</a></td>` +
      `<td><span class="status ${e.status}">${e.status}</span></td><td>${e.agent}</td><td>${e.map_name || ""}</td>` +
      `<td>${e.difficulty || ""}</td><td class="step">${e.step}</td><td>${GeoNav.fmt(m.ne)}</td>` +
      `<td>${m.success === undefined ? "–" : (m.success ? "yes" : "no")}</td><td>${GeoNav.fmt(m.spl, 2)}</td>` +
      `<td class="instr">${instr.slice(0, 140)}</td></tr>`;
  }

  async function refresh() {
    try {
      const page = await GeoNav.api("/v1/episodes?limit=100");
      $("episodes").innerHTML = page.items.map(row).join("");
    } catch (e) { GeoNav.showError(e); }
  }

  $("mode").addEventListener("change", setMode);
  $("map").addEventListener("change", () => loadEpisodes().catch(GeoNav.showError));
  $("submit-form").addEventListener("submit", submit);
  setMode();
  loadMaps().catch(GeoNav.showError);
  refresh();
  setInterval(refresh, 2000);
})();
