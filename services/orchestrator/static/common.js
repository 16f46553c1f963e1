// Shared helpers of the viewer pages: the API token (session storage) and authenticated requests.
"use strict";
const GeoNav = {
  token() { return sessionStorage.getItem("geonav-token") || ""; },
  setToken(t) { if (t) sessionStorage.setItem("geonav-token", t); else sessionStorage.removeItem("geonav-token"); },
  headers(extra) {
    const h = Object.assign({}, extra || {});
    if (this.token()) h["Authorization"] = "Bearer " + this.token();
    return h;
  },
  // URL for <img> and EventSource, which cannot send headers.
  url(path, params) {
    const u = new URL(path, window.location.origin);
    for (const [k, v] of Object.entries(params || {})) u.searchParams.set(k, v);
    if (this.token()) u.searchParams.set("access_token", this.token());
    return u.toString();
  },
  async api(path, opts) {
    opts = opts || {};
    const extra = Object.assign({}, opts.headers || {});
    if (opts.body !== undefined) extra["Content-Type"] = "application/json";
    const r = await fetch(path, { method: opts.method || "GET", headers: this.headers(extra),
                                  body: opts.body === undefined ? undefined : JSON.stringify(opts.body) });
    const text = await r.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch (e) { data = text; }
    if (!r.ok) {
      const msg = data && data.error ? data.error.message : (r.status + " " + r.statusText);
      const err = new Error(msg); err.status = r.status; throw err;
    }
    return data;
  },
  showError(e) {
    const el = document.getElementById("error");
    if (el) el.textContent = e ? (e.status === 401 ? "Unauthorized: enter the API token above." : String(e.message || e)) : "";
  },
  fmt(v, d) { return (v === null || v === undefined || Number.isNaN(v)) ? "–" : Number(v).toFixed(d === undefined ? 1 : d); },
  initTokenBox() {
    const box = document.getElementById("token");
    if (!box) return;
    box.value = this.token();
    box.addEventListener("change", () => { this.setToken(box.value.trim()); window.location.reload(); });
  },
};
