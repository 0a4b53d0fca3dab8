/* teleop dashboard: the page's one script. It opens the stations' /api/live WebSockets (the
 * station that served the page, and the one named by ?slave= or ?master=), keeps ~30 s of
 * their samples in bounded buffers, draws the charts with the vendored uPlot (and the
 * force–indentation scatter on a plain canvas) at most 10 times a second from
 * requestAnimationFrame, shows each station's state, and sends the user's commands — mode to
 * the master, e-stop and reset to every station, impairments to the netem relay (?netem=) —
 * with the bearer token from #token=… or the token field, sent only to this station and the
 * origins its [http] allowed_origins names (GET /api/origins). Plain JS, no build step.
 *
 * For tests: document.body.dataset.snapshots counts every snapshot received (all stations
 * together), dataset.charts is the number of charts last drawn with data, dataset.errors the
 * number of errors shown, dataset.drawMs the mean time one redraw of every chart takes. */
(function () {
  "use strict";

  const WINDOW_S = 30; // seconds of history kept and drawn
  const MAX_ROWS = 100 * WINDOW_S + 500; // 100 Hz samples, plus slack before trimming
  const DRAW_EVERY_MS = 100; // charts redraw at most 10 times a second
  const STATUS_EVERY_MS = 250; // station cards refresh at most 4 times a second
  const STALE_MS = 3000; // an open socket silent this long is closed and reopened
  const NETEM_POLL_MS = 2000;
  const MAX_BACKOFF_MS = 5000;
  const TOKEN_KEY = "teleop.apiToken";
  const MODES = ["direct", "spring", "kv", "hc", "wave", "auto"];
  const SAMPLE_FIELDS = [
    "x_m_mm", "x_s_mm", "x_cmd_mm", "f_m_n", "f_s_n",
    "k", "b", "n", "lambda", "e_est_n", "rtt_ms",
  ];

  const $ = (id) => document.getElementById(id);
  const nowMs = () => performance.timeOrigin + performance.now();
  const num = (v) => (typeof v === "number" && Number.isFinite(v) ? v : null);

  /* ---------------------------------------------------------------- errors */

  const errors = []; // {msg, count, at}
  let errorTotal = 0;

  function showError(msg) {
    console.warn("teleop dashboard:", msg);
    errorTotal += 1;
    document.body.dataset.errors = String(errorTotal);
    const at = errors.findIndex((e) => e.msg === msg);
    const count = at >= 0 ? errors.splice(at, 1)[0].count + 1 : 1;
    errors.unshift({ msg, count, at: new Date() }); // newest first, repeats folded
    errors.length = Math.min(errors.length, 8);
    renderErrors();
  }

  function renderErrors() {
    const box = $("errors-box");
    const list = $("errors");
    list.replaceChildren(
      ...errors.map((e) => {
        const li = document.createElement("li");
        const times = e.count > 1 ? ` (×${e.count})` : "";
        li.textContent = `${e.at.toLocaleTimeString()} ${e.msg}${times}`;
        return li;
      })
    );
    box.hidden = errors.length === 0;
  }

  $("errors-clear").addEventListener("click", () => {
    errors.length = 0;
    renderErrors();
  });

  /* ----------------------------------------------------------------- token */

  let token = null;

  function setToken(value, source) {
    token = value ? value.trim() : null;
    try {
      if (token) sessionStorage.setItem(TOKEN_KEY, token);
      else sessionStorage.removeItem(TOKEN_KEY);
    } catch (_) {
      /* storage disabled: the token lives in this page only */
    }
    $("token-state").textContent = token ? `token set (${source})` : "no token: commands will be refused";
  }

  (function initToken() {
    const frag = new URLSearchParams(location.hash.replace(/^#/, ""));
    const fromUrl = frag.get("token");
    if (fromUrl) {
      setToken(fromUrl, "from the URL");
      // Keep the token out of the address bar (and out of copied links) from now on.
      history.replaceState(null, "", location.pathname + location.search);
      return;
    }
    let stored = null;
    try {
      stored = sessionStorage.getItem(TOKEN_KEY);
    } catch (_) {
      stored = null;
    }
    setToken(stored, "kept for this tab");
  })();

  $("token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    const field = $("token");
    setToken(field.value, "typed");
    field.value = "";
  });

  /* ----------------------------------------------------------- token's reach */

  // The token goes only to the station that served this page and to the origins its
  // [http] allowed_origins names (GET /api/origins): a ?slave= or ?netem= pointing elsewhere
  // gets no command, so a crafted link cannot collect the token.
  const tokenOrigins = new Set([location.origin]);
  const tokenOriginsLoaded = fetch("/api/origins", { cache: "no-store" })
    .then((r) => (r.ok ? r.json() : null))
    .then((o) => {
      const list = o && Array.isArray(o.allowed_origins) ? o.allowed_origins : [];
      for (const origin of list) if (typeof origin === "string") tokenOrigins.add(origin);
    })
    .catch(() => {
      /* an older station without the route: this station only */
    });

  /** The origin of `base`, or null if it is not a URL. */
  function originOf(base) {
    try {
      return new URL(base).origin;
    } catch (_) {
      return null;
    }
  }

  /* ------------------------------------------------------------------ HTTP */

  /** Calls `method base+path` with JSON; resolves to the parsed body, rejects with a message
   * that says what failed (unreachable, 401 with a hint, the server's own error text). A
   * command (not GET) goes only to an origin the token may reach (above). */
  async function api(base, method, path, body) {
    const headers = {};
    if (body !== undefined) headers["Content-Type"] = "application/json";
    if (method !== "GET") {
      await tokenOriginsLoaded;
      const origin = originOf(base);
      if (!tokenOrigins.has(origin)) {
        throw new Error(
          `${method} ${base}${path}: not sent — ${origin} is neither this station nor one of ` +
            `its [http] allowed_origins, and the token goes nowhere else`
        );
      }
      if (token) headers["Authorization"] = `Bearer ${token}`;
    }
    let resp;
    try {
      resp = await fetch(base + path, {
        method,
        headers,
        body: body === undefined ? undefined : JSON.stringify(body),
        cache: "no-store",
      });
    } catch (e) {
      throw new Error(`${method} ${base}${path}: unreachable (${e.message})`);
    }
    const text = await resp.text();
    let data = null;
    try {
      data = text ? JSON.parse(text) : null;
    } catch (_) {
      data = null;
    }
    if (!resp.ok) {
      let why = data && typeof data.error === "string" ? data.error : text.slice(0, 200);
      if (resp.status === 401) {
        why += token ? " — the token is wrong: enter the one the demo printed" : " — no token: enter the one the demo printed";
      }
      throw new Error(`${method} ${base}${path}: HTTP ${resp.status}: ${why}`);
    }
    if (data === null && text) throw new Error(`${method} ${base}${path}: the answer is not JSON`);
    return data;
  }

  /* -------------------------------------------------------------- stations */

  const query = new URLSearchParams(location.search);

  /** The http(s) base URL in query parameter `name`, or null; a bad value is an error shown. */
  function baseFromQuery(name) {
    const raw = query.get(name);
    if (raw === null || raw.trim() === "") return null;
    let url;
    try {
      url = new URL(raw.trim());
    } catch (_) {
      showError(`${name}=${JSON.stringify(raw)} is not a URL; expected e.g. http://127.0.0.1:7081`);
      return null;
    }
    if (url.protocol !== "http:" && url.protocol !== "https:") {
      showError(`${name}=${JSON.stringify(raw)} is not an http:// or https:// URL`);
      return null;
    }
    return url.origin + url.pathname.replace(/\/+$/, "");
  }

  function newTable(fields) {
    const cols = {};
    for (const f of fields) cols[f] = [];
    return { x: [], cols };
  }

  const stations = [];

  function addStation(label, base) {
    if (!base || stations.some((s) => s.base === base)) return;
    stations.push({
      label,
      base,
      role: null,
      ws: null,
      state: "connecting",
      everOpen: false,
      lastMsgMs: 0,
      snapshots: 0,
      reconnects: 0,
      backoffMs: 500,
      timer: null,
      status: null,
      offsetS: null, // page time (s) minus station t_s, the smallest seen
      firstT: null, // station t_s of the oldest and newest buffered sample
      lastT: null,
      lastUptime: null,
      historyAsked: false,
      sam: newTable(SAMPLE_FIELDS),
      card: null,
    });
  }

  if (location.protocol === "http:" || location.protocol === "https:") {
    addStation("this station", location.origin);
  } else {
    showError(`the page was opened from ${location.protocol}; open it from a station's http:// address`);
  }
  addStation("slave", baseFromQuery("slave"));
  addStation("master", baseFromQuery("master"));
  const netemBase = baseFromQuery("netem");

  function byRole(role) {
    return stations.find((s) => s.role === role) || null;
  }

  function resetBuffers(st) {
    st.sam = newTable(SAMPLE_FIELDS);
    st.offsetS = null;
    st.firstT = null;
    st.lastT = null;
  }

  function pushRow(table, x, values) {
    const last = table.x.length ? table.x[table.x.length - 1] : -Infinity;
    table.x.push(x > last ? x : last + 1e-4); // uPlot needs x ascending
    for (const f in table.cols) table.cols[f].push(num(values[f]));
  }

  function trim(table, minX) {
    let cut = 0;
    while (cut < table.x.length && table.x[cut] < minX) cut += 1;
    if (table.x.length - cut > MAX_ROWS) cut = table.x.length - MAX_ROWS;
    if (cut === 0) return;
    table.x.splice(0, cut);
    for (const f in table.cols) table.cols[f].splice(0, cut);
  }

  function noteOffset(st, candidateS) {
    if (st.offsetS === null || candidateS < st.offsetS || candidateS > st.offsetS + 10) {
      st.offsetS = candidateS;
    }
  }

  /** Appends the samples newer than the newest buffered one. */
  function appendSamples(st, samples) {
    for (const s of samples) {
      const t = num(s && s.t_s);
      if (t === null || (st.lastT !== null && t <= st.lastT)) continue;
      if (st.firstT === null) st.firstT = t;
      st.lastT = t;
      pushRow(st.sam, t + st.offsetS, s);
    }
  }

  /** Puts history samples older than the oldest buffered one in front of the buffer. */
  function prependHistory(st, samples) {
    const older = samples.filter((s) => {
      const t = num(s && s.t_s);
      return t !== null && (st.firstT === null || t < st.firstT);
    });
    if (older.length === 0) return;
    const head = newTable(SAMPLE_FIELDS);
    for (const s of older) pushRow(head, s.t_s + st.offsetS, s);
    const tail = st.sam;
    const tailStart = tail.x.length ? tail.x[0] : Infinity;
    if (head.x[head.x.length - 1] >= tailStart) return; // would break the x order: skip
    st.sam.x = head.x.concat(tail.x);
    for (const f in tail.cols) st.sam.cols[f] = head.cols[f].concat(tail.cols[f]);
    st.firstT = older[0].t_s;
    if (st.lastT === null) st.lastT = older[older.length - 1].t_s;
  }

  async function loadHistory(st) {
    st.historyAsked = true;
    try {
      const h = await api(st.base, "GET", `/api/history?seconds=${WINDOW_S}`);
      const samples = Array.isArray(h && h.samples) ? h.samples : [];
      if (samples.length === 0) return;
      const newest = num(samples[samples.length - 1].t_s);
      if (newest !== null) noteOffset(st, nowMs() / 1000 - newest);
      prependHistory(st, samples);
      dirty = true;
    } catch (e) {
      showError(`${st.label}: history: ${e.message}`);
    }
  }

  let snapshotTotal = 0;

  function onSnapshot(st, msg) {
    const nowS = nowMs() / 1000;
    const status = msg.status && typeof msg.status === "object" ? msg.status : null;
    if (status) {
      const up = num(status.uptime_s);
      if (up !== null && st.lastUptime !== null && up + 1 < st.lastUptime) {
        resetBuffers(st); // the station restarted: its clock began again
        showError(`${st.label} (${st.base}) restarted`);
      }
      st.lastUptime = up;
      st.status = status;
      if (typeof status.role === "string" && status.role !== st.role) {
        st.role = status.role;
        st.label = status.role;
        const twin = stations.find((o) => o !== st && o.role === status.role);
        if (twin) showError(`${st.base} and ${twin.base} both say they are the ${status.role}`);
        buildCard(st);
      }
    }
    const samples = Array.isArray(msg.samples) ? msg.samples : [];
    let newest = null;
    for (const s of samples) {
      const t = num(s && s.t_s);
      if (t !== null && (newest === null || t > newest)) newest = t;
    }
    if (newest === null && status && status.sample) newest = num(status.sample.t_s);
    if (newest !== null) {
      if (st.lastT !== null && newest + 1 < st.lastT) resetBuffers(st);
      noteOffset(st, nowS - newest);
    }
    if (st.offsetS !== null) appendSamples(st, samples);
    st.snapshots += 1;
    snapshotTotal += 1;
    document.body.dataset.snapshots = String(snapshotTotal);
    dirty = true;
  }

  function connect(st) {
    const url = st.base.replace(/^http/, "ws") + "/api/live";
    st.state = "connecting";
    let ws;
    try {
      ws = new WebSocket(url);
    } catch (e) {
      st.state = "error";
      showError(`${st.label}: cannot open ${url}: ${e.message}`);
      scheduleReconnect(st);
      return;
    }
    st.ws = ws;
    ws.onopen = () => {
      st.state = "open";
      st.everOpen = true;
      st.backoffMs = 500;
      st.lastMsgMs = nowMs();
      if (!st.historyAsked) loadHistory(st);
    };
    ws.onmessage = (ev) => {
      st.lastMsgMs = nowMs();
      if (st.state !== "open") st.state = "open";
      let msg;
      try {
        msg = JSON.parse(ev.data);
      } catch (_) {
        showError(`${st.label}: a live frame is not JSON`);
        return;
      }
      if (msg && msg.type === "snapshot") onSnapshot(st, msg);
    };
    ws.onclose = (ev) => {
      if (st.ws !== ws) return;
      st.ws = null;
      const wasOpen = st.state === "open" || st.state === "stale";
      st.state = "closed";
      if (wasOpen) {
        showError(`${st.label} (${st.base}): live connection closed (code ${ev.code}); reconnecting`);
      } else {
        diagnose(st, url);
      }
      scheduleReconnect(st);
    };
  }

  /** Says why a WebSocket never opened: the station is down, or it answers HTTP but not WS. */
  async function diagnose(st, url) {
    try {
      await api(st.base, "GET", "/api/status");
      showError(`${st.label}: ${url} refused the WebSocket although /api/status answers`);
    } catch (e) {
      showError(`${st.label}: ${e.message}`);
    }
  }

  function scheduleReconnect(st) {
    if (st.timer) return;
    const delay = st.backoffMs;
    st.backoffMs = Math.min(MAX_BACKOFF_MS, st.backoffMs * 2);
    st.timer = setTimeout(() => {
      st.timer = null;
      st.reconnects += 1;
      connect(st);
    }, delay);
  }

  // A socket that stays open but silent (a stopped process, a dead route) is reopened.
  setInterval(() => {
    const now = nowMs();
    for (const st of stations) {
      if (st.ws && st.state === "open" && now - st.lastMsgMs > STALE_MS) {
        st.state = "stale";
        st.ws.close();
      }
    }
  }, 1000);

  /* ---------------------------------------------------------- station cards */

  const CARD_ROWS = [
    ["identity", "role, version, uptime"],
    ["session", "session"],
    ["mode", "mode (requested → active)"],
    ["link", "link"],
    ["loss", "loss down / up, newest"],
    ["datagrams", "datagrams sent / recv / dropped / invalid"],
    ["estimator", "estimator"],
    ["estimate", "k, b, n"],
    ["lambda", "λ, e_est, confidence"],
    ["safety", "safety"],
    ["engagement", "engagement"],
    ["loop", "loop"],
    ["sample", "latest sample"],
    ["feed", "snapshots, reconnects"],
  ];

  function buildCard(st) {
    let card = st.card;
    if (!card) {
      card = document.createElement("article");
      card.className = "station";
      card.id = `station-${stations.indexOf(st)}`;
      $("stations").appendChild(card);
      st.card = card;
    }
    card.dataset.role = st.role || "";
    card.replaceChildren();
    const h = document.createElement("h2");
    const name = document.createElement("span");
    name.textContent = st.role || st.label;
    const conn = document.createElement("span");
    conn.className = "conn";
    conn.dataset.field = "conn";
    const url = document.createElement("span");
    url.className = "muted small";
    url.textContent = st.base;
    h.append(name, conn, url);
    const dl = document.createElement("dl");
    for (const [key, label] of CARD_ROWS) {
      const dt = document.createElement("dt");
      dt.textContent = label;
      const dd = document.createElement("dd");
      dd.dataset.field = key;
      dd.textContent = "–";
      dl.append(dt, dd);
    }
    card.append(h, dl);
  }

  function fmt(v, digits) {
    const x = num(v);
    if (x === null) return "–";
    const a = Math.abs(x);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return x.toExponential(digits === undefined ? 2 : digits);
    return x.toFixed(digits === undefined ? 3 : digits);
  }

  function setField(card, key, text, cls) {
    const el = card.querySelector(`[data-field="${key}"]`);
    if (!el) return;
    if (el.textContent !== text) el.textContent = text;
    el.className = cls || "";
  }

  function renderCard(st) {
    const c = st.card;
    const conn = c.querySelector('[data-field="conn"]');
    conn.textContent = st.state;
    conn.className = `conn ${st.state}`;
    c.dataset.state = st.state;
    c.dataset.snapshots = String(st.snapshots);
    const s = st.status;
    setField(c, "feed", `${st.snapshots}, ${st.reconnects}`);
    if (!s) return;
    const link = s.link || {};
    const est = s.estimator || {};
    const safety = s.safety || {};
    const loop = s.loop || {};
    const mode = s.mode || {};
    const sample = s.sample || {};
    const session = s.session || {};
    setField(c, "identity", `${s.role || "?"}, ${s.version || "?"}, ${fmt(s.uptime_s, 1)} s`);
    setField(c, "session", `#${session.number === undefined ? "–" : session.number} ${session.id || ""}`);
    const pending = mode.requested && mode.requested !== mode.active;
    setField(c, "mode", `${mode.requested || "–"} → ${mode.active || "–"}`, pending ? "flag-warn" : "");
    setField(
      c,
      "link",
      `${link.connected ? "connected" : "not connected"}, RTT ${fmt(link.rtt_ms, 1)} ms, clock offset ${fmt(link.clock_offset_ms, 1)} ms`,
      link.connected ? "flag-ok" : "flag-bad"
    );
    const pct = (v) => (num(v) === null ? "–" : `${(v * 100).toFixed(1)} %`);
    setField(c, "loss", `${pct(link.loss_down)} / ${pct(link.loss_up)}, ${fmt(link.newest_age_ms, 0)} ms old`);
    setField(
      c,
      "datagrams",
      `${link.datagrams_sent ?? "–"} / ${link.datagrams_received ?? "–"} / ${link.datagrams_dropped ?? "–"} / ${link.invalid ?? "–"}`
    );
    setField(c, "estimator", `${est.model || "–"}, ${est.in_contact ? "in contact" : "no contact"}, ${est.updates ?? "–"} updates`);
    setField(c, "estimate", `${fmt(est.k, 4)}, ${fmt(est.b)}, ${fmt(est.n)}`);
    setField(c, "lambda", `${fmt(est.lambda, 4)}, ${fmt(est.e_est_n)} N, ${fmt(est.confidence, 2)}`);
    const latched = !!safety.estop_latched;
    const watchdog = safety.watchdog || "–";
    const by = latchText(safety);
    setField(
      c,
      "safety",
      `e-stop ${latched ? `LATCHED by ${by || "?"}` : "clear"}, watchdog ${watchdog}, limits hit ${safety.limits_hit ?? "–"}, trips ${safety.watchdog_trips ?? "–"}`,
      latched ? "flag-bad" : watchdog !== "ok" ? "flag-warn" : "flag-ok"
    );
    setField(c, "engagement", engagementText(safety), safety.engagement === "following" ? "flag-ok" : "flag-warn");
    setField(c, "loop", `${fmt(loop.rate_hz, 0)} Hz, p50 ${fmt(loop.period_p50_us, 0)} µs, p99 ${fmt(loop.period_p99_us, 0)} µs, overruns ${loop.overruns ?? "–"}`);
    const x = s.role === "slave" ? sample.x_s_mm : sample.x_m_mm;
    const f = s.role === "slave" ? sample.f_s_n : sample.f_m_n;
    setField(c, "sample", `t ${fmt(sample.t_s, 2)} s, x ${fmt(x, 2)} mm, F ${fmt(f, 3)} N`);
  }

  /** "master (operator), slave (force limit)": the latches in force, by origin. */
  function latchText(safety) {
    const latches = Array.isArray(safety.estop_latches) ? safety.estop_latches : [];
    return latches.map((l) => `${l.origin} (${l.reason})`).join(", ");
  }

  /** "following", or "waiting for alignment: 17.6 mm away (follows within 1.0 mm)". */
  function engagementText(safety) {
    if (safety.engagement !== "waiting for alignment") return safety.engagement || "–";
    const away = num(safety.alignment_distance_mm) === null ? "distance unknown" : `${fmt(safety.alignment_distance_mm, 1)} mm away`;
    return `waiting for alignment: ${away} (follows within ${fmt(safety.align_mm, 1)} mm)`;
  }

  function renderControls() {
    const master = byRole("master");
    const mode = master && master.status && master.status.mode ? master.status.mode : null;
    for (const m of MODES) {
      const b = $(`mode-${m}`);
      b.classList.toggle("active", !!mode && mode.active === m);
      b.classList.toggle("requested", !!mode && mode.requested === m && mode.active !== m);
    }
    $("mode-state").textContent = mode
      ? `requested ${mode.requested || "–"}, active ${mode.active || "–"}`
      : "mode: unknown (no master connected)";
    // Every latch in force, by origin, and the stations that show it.
    const origins = new Map();
    for (const st of stations) {
      const safety = st.status && st.status.safety;
      if (!safety || !safety.estop_latched) continue;
      for (const l of Array.isArray(safety.estop_latches) ? safety.estop_latches : []) {
        const key = `${l.origin} (${l.reason})`;
        if (!origins.has(key)) origins.set(key, []);
        origins.get(key).push(st.role || st.label);
      }
    }
    const banner = $("safety-banner");
    banner.hidden = origins.size === 0;
    banner.textContent = origins.size
      ? `E-STOP LATCHED by ${Array.from(origins.entries()).map(([k, on]) => `${k}, shown on ${on.join(" and ")}`).join("; ")} — reset on the master`
      : "";
    // The master's distance is its own stylus's, live: prefer it.
    const aligning = stations.filter((st) => st.status && st.status.safety && st.status.safety.engagement === "waiting for alignment");
    const waiting = aligning.find((st) => st.role === "master") || aligning[0];
    const align = $("alignment-banner");
    align.hidden = !waiting;
    align.textContent = waiting ? `${waiting.role || waiting.label}: ${engagementText(waiting.status.safety)}` : "";
    const cost = drawMsAvg === null ? "" : ` · one redraw: ${drawMsAvg.toFixed(1)} ms`;
    $("counts").textContent = `snapshots: ${snapshotTotal} · charts drawn: ${chartsDrawn}${cost}`;
  }

  function renderStatus() {
    for (const st of stations) renderCard(st);
    renderControls();
  }

  /* -------------------------------------------------------------- commands */

  function actionState(text) {
    $("action-state").textContent = text;
  }

  for (const m of MODES) {
    $(`mode-${m}`).addEventListener("click", async (ev) => {
      const button = ev.currentTarget;
      const target = byRole("master") || stations[0];
      if (!target) return;
      button.disabled = true;
      try {
        const answer = await api(target.base, "POST", "/api/mode", { mode: m });
        const detail = answer && typeof answer.detail === "string" ? `: ${answer.detail}` : "";
        actionState(`mode ${m} requested on the master${detail}`);
      } catch (e) {
        showError(`mode ${m}: ${e.message}`);
      } finally {
        button.disabled = false;
      }
    });
  }

  /** POSTs `path` to every station at once and reports each one's outcome. */
  async function toEveryStation(what, path) {
    const results = await Promise.all(
      stations.map(async (st) => {
        try {
          await api(st.base, "POST", path, {});
          return `${st.role || st.label} ok`;
        } catch (e) {
          showError(`${what}: ${e.message}`);
          return `${st.role || st.label} FAILED`;
        }
      })
    );
    actionState(`${what}: ${results.join(", ")}`);
  }

  $("estop").addEventListener("click", () => toEveryStation("e-stop", "/api/estop"));
  $("estop-reset").addEventListener("click", () => toEveryStation("e-stop reset", "/api/estop/reset"));

  /* ----------------------------------------------------------------- netem */

  const NETEM_FIELDS = ["delay_ms", "jitter_ms", "loss_pct"];
  const NETEM_STATS = ["received", "sent", "dropped_loss", "dropped_queue", "duplicated", "reordered", "in_queue"];
  let netemLoaded = false;

  function netemValue(dir, field) {
    if (!dir) return null;
    if (field === "loss_pct") return num(dir.loss) === null ? null : dir.loss * 100;
    return num(dir[field]);
  }

  function showNetem(imp, fillInputs) {
    for (const d of ["down", "up"]) {
      for (const f of NETEM_FIELDS) {
        const v = netemValue(imp[d], f);
        const cur = document.querySelector(`[data-cur="${d}.${f}"]`);
        cur.textContent = v === null ? "(–)" : `(now ${+v.toFixed(3)})`;
        if (fillInputs && v !== null) document.querySelector(`[name="${d}.${f}"]`).value = String(+v.toFixed(3));
      }
    }
  }

  function showNetemStats(stats) {
    for (const d of ["down", "up"]) {
      const s = (stats && stats[d]) || {};
      const parts = NETEM_STATS.filter((k) => num(s[k]) !== null).map((k) => `${k} ${s[k]}`);
      document.querySelector(`[data-stats="${d}"]`).textContent = parts.join(", ") || "–";
    }
  }

  function netemConn(state) {
    const el = $("netem-conn");
    el.textContent = state;
    el.className = `conn ${state}`;
  }

  async function pollNetem() {
    try {
      const imp = await api(netemBase, "GET", "/api/netem");
      showNetem(imp, !netemLoaded);
      netemLoaded = true;
      netemConn("open");
    } catch (e) {
      netemConn("error");
      showError(`netem: ${e.message}`);
      return;
    }
    try {
      showNetemStats(await api(netemBase, "GET", "/api/netem/stats"));
    } catch (e) {
      showError(`netem stats: ${e.message}`);
    }
  }

  /** The PUT body from the form; throws naming the first field that is not a valid number. */
  function netemBody() {
    const body = {};
    for (const d of ["down", "up"]) {
      const dir = {};
      for (const f of NETEM_FIELDS) {
        const input = document.querySelector(`[name="${d}.${f}"]`);
        const raw = input.value.trim();
        if (raw === "") continue;
        const v = Number(raw);
        const max = f === "loss_pct" ? 100 : Infinity;
        if (!Number.isFinite(v) || v < 0 || v > max) {
          const range = f === "loss_pct" ? "a number from 0 to 100" : "a number ≥ 0";
          throw new Error(`netem ${d} ${f.replace("_pct", " %")} = ${JSON.stringify(raw)}: expected ${range}`);
        }
        if (f === "loss_pct") dir.loss = v / 100;
        else dir[f] = v;
      }
      if (Object.keys(dir).length) body[d] = dir;
    }
    return body;
  }

  if (netemBase) {
    $("netem").hidden = false;
    $("netem-url").textContent = netemBase;
    $("netem-form").addEventListener("submit", async (ev) => {
      ev.preventDefault();
      let body;
      try {
        body = netemBody();
      } catch (e) {
        showError(e.message);
        return;
      }
      const button = $("netem-apply");
      button.disabled = true;
      try {
        const imp = await api(netemBase, "PUT", "/api/netem", body);
        showNetem(imp, true);
        $("netem-state").textContent = `applied at ${new Date().toLocaleTimeString()}`;
      } catch (e) {
        showError(`netem: ${e.message}`);
      } finally {
        button.disabled = false;
      }
    });
    pollNetem();
    setInterval(pollNetem, NETEM_POLL_MS);
  }

  /* ---------------------------------------------------------------- charts */

  // Each series: its label, the station (by role) whose samples carry it, the field, the look.
  // The master's samples carry the model it renders (as last received from the slave).
  const CHARTS = [
    {
      id: "chart-force",
      series: [
        { label: "f_m rendered (master)", role: "master", field: "f_m_n", stroke: "#d62728" },
        { label: "f_s measured (slave)", role: "slave", field: "f_s_n", stroke: "#1f77b4" },
        { label: "f_s as received by the master", role: "master", field: "f_s_n", stroke: "#8fbce6", dash: [5, 4] },
      ],
    },
    {
      id: "chart-position",
      series: [
        { label: "x_m stylus (master)", role: "master", field: "x_m_mm", stroke: "#d62728" },
        { label: "x_s tool (slave)", role: "slave", field: "x_s_mm", stroke: "#1f77b4" },
        { label: "x_cmd commanded (slave)", role: "slave", field: "x_cmd_mm", stroke: "#2ca02c", dash: [5, 4] },
      ],
    },
    {
      id: "chart-eest",
      series: [
        { label: "e_est (slave)", role: "slave", field: "e_est_n", stroke: "#9467bd" },
        { label: "e_est as received by the master", role: "master", field: "e_est_n", stroke: "#c5b0d5", dash: [5, 4] },
      ],
    },
    {
      id: "chart-k",
      series: [
        { label: "k estimated (slave)", role: "slave", field: "k", stroke: "#1f77b4" },
        { label: "k rendered (master)", role: "master", field: "k", stroke: "#d62728", dash: [5, 4] },
      ],
    },
    {
      id: "chart-b",
      series: [
        { label: "b estimated (slave)", role: "slave", field: "b", stroke: "#1f77b4" },
        { label: "b rendered (master)", role: "master", field: "b", stroke: "#d62728", dash: [5, 4] },
      ],
    },
    {
      id: "chart-n",
      series: [
        { label: "n estimated (slave)", role: "slave", field: "n", stroke: "#1f77b4" },
        { label: "n rendered (master)", role: "master", field: "n", stroke: "#d62728", dash: [5, 4] },
      ],
    },
    {
      id: "chart-lambda",
      series: [
        { label: "λ (slave)", role: "slave", field: "lambda", stroke: "#1f77b4" },
        { label: "λ as received by the master", role: "master", field: "lambda", stroke: "#d62728", dash: [5, 4] },
      ],
    },
    {
      id: "chart-rtt",
      series: [{ label: "RTT (master, from heartbeats)", role: "master", field: "rtt_ms", stroke: "#d62728" }],
    },
  ];

  function tick(v) {
    if (v === null || v === undefined) return "";
    const a = Math.abs(v);
    if (a !== 0 && (a < 1e-2 || a >= 1e5)) return v.toExponential(1);
    return String(+v.toPrecision(4));
  }

  function pad2(n) {
    return String(n).padStart(2, "0");
  }

  /** A time-axis tick (x in s since the epoch) in ISO 8601's 24-hour form, local time:
   *  14:03:27 (uPlot's default would be a US-style 2:03:27pm / 1/21). */
  function timeTick(v) {
    if (v === null || v === undefined || !Number.isFinite(v)) return "";
    const d = new Date(v * 1000);
    return `${pad2(d.getHours())}:${pad2(d.getMinutes())}:${pad2(d.getSeconds())}`;
  }

  const PLOT_HEIGHT = 220;
  const axis = { stroke: "#6a737d", grid: { stroke: "#eceff2", width: 1 }, ticks: { stroke: "#d8dde3", width: 1 } };

  function plotWidth(el) {
    return Math.max(240, Math.floor(el.clientWidth || 460));
  }

  for (const spec of CHARTS) {
    const el = $(spec.id);
    spec.el = el;
    spec.plot = new uPlot(
      {
        width: plotWidth(el),
        height: PLOT_HEIGHT,
        legend: { live: false },
        cursor: { drag: { x: false, y: false } },
        scales: { x: { time: true } },
        axes: [
          Object.assign({ values: (u, splits) => splits.map(timeTick) }, axis),
          Object.assign({ size: 64, values: (u, splits) => splits.map(tick) }, axis),
        ],
        series: [{ value: (u, v) => timeTick(v) }].concat(
          spec.series.map((s) => ({
            label: s.label,
            stroke: s.stroke,
            width: 1.5,
            dash: s.dash,
            points: { show: false },
          }))
        ),
      },
      [[]].concat(spec.series.map(() => [])),
      el
    );
  }

  /** The uPlot data of one chart (sources joined on x), and whether any value is finite. */
  function chartData(spec) {
    const tables = [];
    const where = [];
    for (const s of spec.series) {
      const st = byRole(s.role);
      const table = st ? st.sam : null;
      if (!table || table.x.length === 0) {
        where.push(null);
        continue;
      }
      let ti = tables.findIndex((t) => t.table === table);
      if (ti < 0) {
        ti = tables.length;
        tables.push({ table, fields: [] });
      }
      tables[ti].fields.push(s.field);
      where.push([ti, tables[ti].fields.length - 1]);
    }
    if (tables.length === 0) return { data: null, hasData: false };
    const raw = tables.map((t) => [t.table.x].concat(t.fields.map((f) => t.table.cols[f])));
    const joined = raw.length === 1 ? raw[0] : uPlot.join(raw);
    const firstCol = [];
    let at = 1;
    for (const t of tables) {
      firstCol.push(at);
      at += t.fields.length;
    }
    const len = joined[0].length;
    const data = [joined[0]];
    let hasData = false;
    for (const w of where) {
      if (w === null) {
        data.push(new Array(len).fill(null));
        continue;
      }
      const col = joined[firstCol[w[0]] + w[1]];
      if (!hasData) hasData = col.some((v) => v !== null && v !== undefined);
      data.push(col);
    }
    return { data, hasData };
  }

  /* Force–indentation scatter: slave measured (f_s vs x_s) and master rendered (f_m vs x_m). */
  const SCATTER_SETS = [
    { role: "slave", x: "x_s_mm", y: "f_s_n", rgb: "31,119,180" },
    { role: "master", x: "x_m_mm", y: "f_m_n", rgb: "214,39,40" },
  ];

  function niceTicks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / count;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw) || raw;
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9 && out.length < 50; v += step) out.push(v);
    return out;
  }

  function drawScatter(nowS) {
    const canvas = $("scatter-canvas");
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(240, canvas.clientWidth || 460);
    const h = PLOT_HEIGHT;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
      canvas.width = Math.round(w * dpr);
      canvas.height = Math.round(h * dpr);
    }
    const ctx = canvas.getContext("2d");
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    const sets = [];
    let xlo = Infinity, xhi = -Infinity, ylo = Infinity, yhi = -Infinity;
    const from = nowS - WINDOW_S;
    for (const set of SCATTER_SETS) {
      const st = byRole(set.role);
      if (!st) continue;
      const t = st.sam;
      const xs = t.cols[set.x];
      const ys = t.cols[set.y];
      const pts = [];
      for (let i = 0; i < t.x.length; i++) {
        if (t.x[i] < from || xs[i] === null || ys[i] === null) continue;
        pts.push([xs[i], ys[i], (t.x[i] - from) / WINDOW_S]);
        if (xs[i] < xlo) xlo = xs[i];
        if (xs[i] > xhi) xhi = xs[i];
        if (ys[i] < ylo) ylo = ys[i];
        if (ys[i] > yhi) yhi = ys[i];
      }
      if (pts.length) sets.push({ rgb: set.rgb, pts });
    }
    ctx.font = "12px system-ui, sans-serif";
    if (sets.length === 0) {
      ctx.fillStyle = "#6a737d";
      ctx.fillText("waiting for samples…", 12, h / 2);
      return false;
    }
    const padX = (xhi - xlo) * 0.05 || 0.5;
    const padY = (yhi - ylo) * 0.05 || 0.05;
    xlo -= padX; xhi += padX; ylo -= padY; yhi += padY;
    const L = 56, R = 10, T = 8, B = 30;
    const px = (v) => L + ((v - xlo) / (xhi - xlo)) * (w - L - R);
    const py = (v) => h - B - ((v - ylo) / (yhi - ylo)) * (h - T - B);
    ctx.strokeStyle = "#eceff2";
    ctx.fillStyle = "#6a737d";
    ctx.lineWidth = 1;
    ctx.textAlign = "center";
    for (const v of niceTicks(xlo, xhi, 6)) {
      ctx.beginPath(); ctx.moveTo(px(v), T); ctx.lineTo(px(v), h - B); ctx.stroke();
      ctx.fillText(tick(v), px(v), h - B + 14);
    }
    ctx.textAlign = "right";
    for (const v of niceTicks(ylo, yhi, 5)) {
      ctx.beginPath(); ctx.moveTo(L, py(v)); ctx.lineTo(w - R, py(v)); ctx.stroke();
      ctx.fillText(tick(v), L - 6, py(v) + 4);
    }
    ctx.textAlign = "center";
    ctx.fillText("indentation x (mm)", L + (w - L - R) / 2, h - 2);
    ctx.save();
    ctx.translate(12, T + (h - T - B) / 2);
    ctx.rotate(-Math.PI / 2);
    ctx.fillText("force F (N)", 0, 0);
    ctx.restore();
    // Older points fainter: four alpha levels keep the fillStyle changes few.
    for (const set of sets) {
      for (let level = 0; level < 4; level++) {
        ctx.fillStyle = `rgba(${set.rgb},${0.2 + level * 0.25})`;
        for (const [x, y, age] of set.pts) {
          if (Math.min(3, Math.floor(age * 4)) !== level) continue;
          ctx.fillRect(px(x) - 1.25, py(y) - 1.25, 2.5, 2.5);
        }
      }
    }
    return true;
  }

  let dirty = false;
  let lastDraw = 0;
  let lastStatus = 0;
  let chartsDrawn = 0;

  let drawMsAvg = null;

  function drawCharts() {
    const started = performance.now();
    const nowS = nowMs() / 1000;
    for (const st of stations) {
      trim(st.sam, nowS - WINDOW_S - 1);
    }
    let drawn = 0;
    for (const spec of CHARTS) {
      const { data, hasData } = chartData(spec);
      if (!data) continue;
      spec.plot.batch(() => {
        spec.plot.setData(data);
        spec.plot.setScale("x", { min: nowS - WINDOW_S, max: nowS });
      });
      spec.el.dataset.drawn = hasData ? "1" : "0";
      if (hasData) drawn += 1;
    }
    const scatter = drawScatter(nowS);
    $("chart-scatter").dataset.drawn = scatter ? "1" : "0";
    if (scatter) drawn += 1;
    chartsDrawn = drawn;
    document.body.dataset.charts = String(drawn);
    const took = performance.now() - started;
    drawMsAvg = drawMsAvg === null ? took : 0.9 * drawMsAvg + 0.1 * took;
    document.body.dataset.drawMs = drawMsAvg.toFixed(1); // what one redraw of all charts costs
  }

  function frame() {
    requestAnimationFrame(frame);
    const now = performance.now();
    if (dirty && now - lastDraw >= DRAW_EVERY_MS) {
      lastDraw = now;
      dirty = false;
      drawCharts();
    }
    if (now - lastStatus >= STATUS_EVERY_MS) {
      lastStatus = now;
      renderStatus();
    }
  }

  let resizeTimer = null;
  window.addEventListener("resize", () => {
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(() => {
      for (const spec of CHARTS) spec.plot.setSize({ width: plotWidth(spec.el), height: PLOT_HEIGHT });
      dirty = true;
    }, 150);
  });

  /* ----------------------------------------------------------------- start */

  for (const st of stations) {
    buildCard(st);
    connect(st);
  }
  renderStatus();
  requestAnimationFrame(frame);
})();
