// navplan web page: pick a map, click a start, type an instruction, see the route.
"use strict";

const BEHAVIOR_WORDS = {
  ool: "exit and turn left", oor: "exit and turn right", iol: "turn left and enter",
  ior: "turn right and enter", oio: "exit and enter straight ahead", lt: "turn left",
  rt: "turn right", cf: "follow the corridor", sp: "go straight at the T",
  chl: "cross the hall and turn left", chr: "cross the hall and turn right",
  chs: "cross the hall and go straight", "<stop>": "stop",
};

const state = { maps: [], mapId: null, doc: null, etag: null, start: null, result: null,
                choices: [], shown: null };
const $ = (id) => document.getElementById(id);

async function request(path, options = {}) {
  const response = await fetch(path, options);
  const type = response.headers.get("content-type") || "";
  const body = type.includes("json") ? await response.json() : await response.text();
  if (!response.ok) {
    const err = new Error(body && body.detail ? body.detail : `HTTP ${response.status}`);
    err.problems = (body && body.problems) || [];
    err.status = response.status;
    throw err;
  }
  return { body, response };
}

async function api(path, options = {}) { return (await request(path, options)).body; }

function writeHeaders(extra = {}) {
  const headers = { "content-type": "application/json", ...extra };
  const token = $("token").value.trim();
  if (token) headers.authorization = `Bearer ${token}`;
  return headers;
}

const mapPath = (id) => `/maps/${encodeURIComponent(id)}`;

function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === "class") node.className = v;
    else if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else node.setAttribute(k, v);
  }
  for (const child of children) node.append(child);
  return node;
}

function showMessage(text, problems = [], ok = false) {
  const box = $("message");
  box.replaceChildren(text);
  box.classList.toggle("ok", ok);
  if (problems.length) {
    box.append(el("ul", {}, ...problems.slice(0, 12).map(  // problems, or warnings' lines
      (p) => el("li", {}, typeof p === "string" ? p : `${p.location}: ${p.message}`))));
  }
  box.hidden = false;
}

function clearMessage() { $("message").hidden = true; }

function nodeName(id) {
  const node = state.doc && state.doc.nodes.find((n) => n.id === id);
  // A corridor position of a fine map reads as its place: C-2@3:E is "C-2 · 3 E".
  const at = node && node.place && node.place !== id && /@(-?\d+):([NESW])$/.exec(id);
  if (at) return `${node.place} · ${at[1]} ${at[2]}`;
  return node && node.name ? `${id} · ${node.name}` : id;
}

async function refreshStatus() {
  const box = $("status");
  try {
    const ready = await fetch("/readyz").then((r) => r.json());
    if (ready.status === "ready") {
      const model = await api("/models");
      box.className = "status ready";
      $("status-text").textContent = `${model.name}@${model.version}` +
        (model.fine_model ? ` · fine maps: ${model.fine_model}` : "");
    } else {
      box.className = "status";
      $("status-text").textContent = ready.status === "failed" ? "map store unavailable" : "starting…";
      setTimeout(refreshStatus, ready.status === "loading" ? 1000 : 5000);
    }
  } catch (err) {
    box.className = "status down";
    $("status-text").textContent = "service unreachable";
  }
}

function renderMapList() {
  $("map-list").replaceChildren(...state.maps.map((m) => el("li", {}, el("button", {
    type: "button", "data-map-id": m.id, "aria-current": String(m.id === state.mapId),
    onclick: () => selectMap(m.id),
  }, el("span", { class: "map-name" }, m.id, ...(m.read_only ? [el("span", { class: "tag" }, "bundled")] : [])),
     el("span", { class: "map-meta" }, `${m.nodes} places · ${m.edges} triplets` +
        (m.routes ? ` · ${m.routes} routes` : ""))))));
}

async function loadMaps(select) {
  state.maps = await api("/maps");
  renderMapList();
  if (select) await selectMap(select);
  else if (!state.mapId && state.maps.length) await selectMap(state.maps[0].id);
}

async function selectMap(id) {
  state.mapId = id;
  state.start = null;
  state.result = null;
  state.shown = null;
  for (const b of document.querySelectorAll("#map-list button")) {
    b.setAttribute("aria-current", String(b.dataset.mapId === id));
  }
  $("map-title").textContent = id;
  $("results").hidden = true;
  document.querySelector(".layout").classList.add("no-results");
  clearMessage();
  await loadDoc();
  updateStart();
  await draw();
}

async function loadDoc() {
  const { body, response } = await request(mapPath(state.mapId));
  state.doc = body;
  state.etag = response.headers.get("etag");
  showRoutes();
}

// Driven routes: the corridor counts of routes a robot drove guide later plans on the map.
function showRoutes() {
  const routes = (state.doc && state.doc.routes) || [];
  const summary = state.maps.find((m) => m.id === state.mapId);
  const readOnly = !summary || summary.read_only;
  $("driven").hidden = !state.doc;
  $("driven-count").textContent = String(routes.length);
  $("driven-hint").textContent = readOnly
    ? "Bundled maps are read-only; upload a map to add routes to it."
    : routes.length ? "Their corridor counts, and the words saved with them, guide the plans on this map."
      : "None yet. Add routes the robot drove here, and plans take this map's corridor counts from them.";
  $("driven-list").replaceChildren(...routes.map((r, i) => el("li", {}, el("code", {}, r.plan),
    ...(r.instruction ? [el("q", { class: "words" }, r.instruction)] : []),
    ...(readOnly ? [] : [el("button", { type: "button", class: "remove", title: "remove this route",
                                        "aria-label": `remove route ${i + 1}`, onclick: () => removeRoute(i) }, "×")]))));
  $("driven-form").hidden = readOnly;
  $("refine").hidden = readOnly || summary.granularity !== "place-level" ||
    !(routes.length || drawnToScale(state.doc));
  $("keep-route").hidden = readOnly || !state.shown;
}

async function afterRouteChange(text) {
  state.maps = await api("/maps");
  renderMapList();
  await loadDoc();
  showMessage(text, [], true);
}

async function writeRoutes(path, options, done) {
  try {
    const summary = await api(path, { ...options, headers: writeHeaders(options.headers) });
    await afterRouteChange(done(summary));
  } catch (err) {
    if (err.status === 412) {
      await loadDoc();
      return showMessage("The map changed since it was shown; here it is again. Try once more.");
    }
    showMessage(`Routes not changed: ${err.message}`, err.problems);
  }
}

async function addRoutes(plans, instruction) {
  if (!plans.length) return showMessage("Type a route first: the start, then behavior and place, e.g. O-3 oor C-0 iol K-0.");
  const routes = plans.map((plan) => (instruction ? { plan, instruction } : { plan }));
  await writeRoutes(`${mapPath(state.mapId)}/routes`, {
    method: "POST", body: JSON.stringify({ routes }),
  }, (s) => `Added ${plans.length} route${plans.length === 1 ? "" : "s"}; ${s.id} has ${s.routes}.`);
}

async function addTypedRoutes(event) {
  event.preventDefault();
  const plans = $("driven-plans").value.split("\n").map((l) => l.trim().split(/\s+/).join(" ")).filter(Boolean);
  const words = $("driven-words").value.trim();
  const before = (state.doc.routes || []).length;
  await addRoutes(plans, words || null);
  if ((state.doc.routes || []).length > before) $("driven-plans").value = $("driven-words").value = "";
}

async function keepRoute() {
  const { behaviors, path } = state.shown;
  // with the words it was planned from: the landmark goals read where such words lead
  await addRoutes([[path[0], ...behaviors.flatMap((b, i) => [b, path[i + 1]])].join(" ")],
                  state.words);
}

async function removeRoute(i) {
  const headers = state.etag ? { "if-match": state.etag } : {};
  await writeRoutes(`${mapPath(state.mapId)}/routes?index=${i}`, { method: "DELETE", headers },
    (s) => `Removed route ${i + 1}; ${s.id} has ${s.routes}.`);
}

// Refining: the routes' corridor counts (or, without routes, the x/y layout's) solved into a
// fine-grained map, stored under a new id.
function drawnToScale(doc) {
  return Boolean(doc && doc.nodes.length && doc.nodes.every((n) => n.x != null && n.y != null));
}

async function refineMap() {
  const source = state.mapId;
  const fromLayout = !(state.doc.routes || []).length;
  try {
    const s = await api(`${mapPath(source)}/refine${fromLayout ? "?from_layout=true" : ""}`,
                        { method: "POST", headers: writeHeaders() });
    await loadMaps(s.id);
    showMessage(`Made ${s.id} from the ${fromLayout ? "layout" : "routes"} of ${source}: ` +
                `${s.nodes} nodes, ${s.edges} edges.`, [], true);
  } catch (err) {
    showMessage(`Not refined: ${err.message}`, err.problems);
  }
}

function updateStart() {
  const chip = $("start-chip");
  chip.hidden = !state.start;
  $("start-label").textContent = state.start ? nodeName(state.start) : "";
  $("start-hint").textContent = state.start
    ? "Now type an instruction and plan. Click another room to start elsewhere."
    : "Click a room on the drawing to start there.";
  $("plan-button").disabled = !state.start;
}

async function draw(behaviors, path) {
  const params = new URLSearchParams();
  if (state.start) params.set("start", state.start);
  if (behaviors && behaviors.length) params.set("plan", behaviors.join(" "));
  if (behaviors && behaviors.length && path) params.set("path", path.join(" "));
  const query = params.toString();
  const drawing = $("drawing");
  try {
    const svg = await api(`/maps/${encodeURIComponent(state.mapId)}/render.svg${query ? "?" + query : ""}`);
    drawing.innerHTML = svg;
  } catch (err) {
    drawing.replaceChildren(el("div", { class: "empty" }, `Cannot draw this map: ${err.message}`));
    return;
  }
  for (const g of drawing.querySelectorAll("g.node[data-node-id]")) {
    g.addEventListener("click", () => chooseStart(g.dataset.nodeId));
    if (g.dataset.nodeId === state.start) g.classList.add("chosen");
  }
}

// No plan on screen: the results hidden and the map drawn without a route.
async function clearRoute() {
  state.result = null;
  state.shown = null;
  showRoutes();
  $("results").hidden = true;
  document.querySelector(".layout").classList.add("no-results");
  await draw();
}

async function chooseStart(nodeId) {
  state.start = nodeId;
  updateStart();
  await clearRoute();
  $("instruction").focus();
}

async function plan(event) {
  event.preventDefault();
  const instruction = $("instruction").value;
  if (!state.start) return showMessage("Click a start node on the drawing first.");
  if (!instruction.trim()) {
    await clearRoute();
    return showMessage("Type an instruction first.");
  }
  const button = $("plan-button");
  button.disabled = true;
  button.textContent = "Planning…";
  clearMessage();
  try {
    const result = await api("/plan", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ map_id: state.mapId, start: state.start, instruction,
                             beam_size: Number($("beam").value), attention: true }),
    });
    state.result = result;
    state.shown = result;
    state.words = instruction;  // kept with the route if it is saved as driven
    showResult(result);
    showRoutes();
    await draw(result.behaviors, result.path);
  } catch (err) {
    await clearRoute();  // the route on screen would read as the answer to this instruction
    showMessage(err.message, err.problems);
  } finally {
    button.disabled = !state.start;
    button.textContent = "Plan route";
  }
}

function showResult(result) {
  $("results").hidden = false;
  document.querySelector(".layout").classList.remove("no-results");
  const steps = [el("li", { class: "origin" }, el("span", { class: "num" }, "S"),
                    el("span", { class: "what" }, "start"), el("span", { class: "node" }, nodeName(result.path[0])))];
  result.behaviors.forEach((b, i) => {
    const last = i === result.behaviors.length - 1;
    steps.push(el("li", { class: last ? "goal" : "" }, el("span", { class: "num" }, String(i + 1)),
      el("span", { class: "what" }, el("span", { class: "code" }, b), BEHAVIOR_WORDS[b] || b),
      el("span", { class: "node" }, nodeName(result.path[i + 1]))));
  });
  if (!result.behaviors.length) {
    steps.push(el("li", {}, el("span", { class: "num" }, "·"), el("span", { class: "what" }, "stay where you are"), el("span")));
  }
  $("route").replaceChildren(...steps);
  $("route-meta").textContent = `${result.behaviors.length} steps · goal ${result.goal} · log p ${result.score.toFixed(2)} · ${result.model}`;
  $("warnings").replaceChildren(...(result.warnings || []).map((w) => el("li", {}, w)));
  // The plan shown first, then the other n-best plans (whether or not the list repeats it).
  const others = (result.alternatives || []).filter((a) => a.behaviors.join(" ") !== result.behaviors.join(" "));
  state.choices = others.length ? [result, ...others] : [];
  $("alternatives").replaceChildren(...(state.choices.length ? [el("h2", {}, "Alternatives"), ...state.choices.map((a, i) =>
    el("button", { type: "button", "aria-pressed": String(i === 0), onclick: (e) => showAlternative(i, e.currentTarget) },
      el("span", { class: "seq" }, shorten(a.behaviors)), el("span", { class: "meta" }, a.score.toFixed(2))))] : []));
  drawHeatmap();
}

function shorten(behaviors) {
  if (!behaviors.length) return "(stop at once)";
  return behaviors.length > 12 ? behaviors.slice(0, 12).join(" ") + ` … (+${behaviors.length - 12})` : behaviors.join(" ");
}

async function showAlternative(i, button) {
  for (const b of document.querySelectorAll("#alternatives button")) b.setAttribute("aria-pressed", "false");
  button.setAttribute("aria-pressed", "true");
  const alt = state.choices[i];
  state.shown = alt;
  await draw(alt.behaviors, alt.path);
}

function drawHeatmap() {
  const box = $("heatmap");
  const att = state.result && state.result.attention;
  const hasChoices = Boolean(att && att.choices && att.choices.length);
  $("heat-kind-label").hidden = !hasChoices;
  const kind = hasChoices ? $("heat-kind").value : "weights";
  $("heat-hint").textContent = HEAT_HINTS[kind];
  if (!att || !att.weights.length) {
    box.replaceChildren(el("p", { class: "hint" }, "No attention weights for this plan."));
    return;
  }
  const all = $("all-triplets").checked;
  const { svg, shown } = heatmapSvg(att, state.result.behaviors, kind, all,
                                    Math.max(240, box.clientWidth - 2));
  box.replaceChildren(svg);
  if (!all && att.triplets.length > shown) {
    box.append(el("p", { class: "hint" }, `The ${shown} ${kind === "choices" ? "likeliest" : "most attended"} of ${att.triplets.length} triplets.`));
  }
}

async function upload(event) {
  event.preventDefault();
  const file = $("upload-file").files[0];
  if (!file) return showMessage("Choose a JSON map file first.");
  try {
    const summary = await api("/maps", { method: "POST", headers: writeHeaders(), body: await file.text() });
    await loadMaps(summary.id);
    const warnings = summary.warnings || [];
    showMessage(`Uploaded ${summary.id}: ${summary.nodes} places, ${summary.edges} triplets` +
                (warnings.length ? `, with ${warnings.length} warning${warnings.length > 1 ? "s" : ""}:` : "."),
                warnings, true);
  } catch (err) {
    showMessage(`Upload failed: ${err.message}`, err.problems);
  }
}

window.addEventListener("DOMContentLoaded", () => {
  $("plan-form").addEventListener("submit", plan);
  $("upload-form").addEventListener("submit", upload);
  $("driven-form").addEventListener("submit", addTypedRoutes);
  $("keep-route").addEventListener("click", keepRoute);
  $("refine").addEventListener("click", refineMap);
  $("all-triplets").addEventListener("change", drawHeatmap);
  $("heat-kind").addEventListener("change", drawHeatmap);
  window.addEventListener("resize", () => { if (!$("results").hidden) drawHeatmap(); });
  $("instruction").addEventListener("keydown", (e) => {
    if (e.key === "Enter" && (e.ctrlKey || e.metaKey)) $("plan-form").requestSubmit();
  });
  refreshStatus();
  loadMaps().catch((err) => showMessage(`Cannot list maps: ${err.message}`));
});
