// navplan web page: the heatmap of where the model looked, one column per decoding step.
"use strict";

const HEAT = ["#fbfaf7", "#f8cfdd", "#ec7fa5", "#d6336c", "#8f1d46", "#4a0d24"];
const TOP_TRIPLETS = 14;
const SVG_NS = "http://www.w3.org/2000/svg";

function heat(t) {
  const x = Math.max(0, Math.min(1, t)) * (HEAT.length - 1);
  const i = Math.min(Math.floor(x), HEAT.length - 2);
  const mix = (a, b, f) => Math.round(a + (b - a) * f);
  const [c0, c1] = [HEAT[i], HEAT[i + 1]].map((h) => [1, 3, 5].map((k) => parseInt(h.slice(k, k + 2), 16)));
  return `rgb(${c0.map((v, k) => mix(v, c1[k], x - i)).join(",")})`;
}

const HEAT_HINTS = {
  choices: "At each step, how likely the model was to take each edge leaving where the robot is: darker is more likely (a corridor run's share is on the edge that ends it, the rest of a step is stopping).",
  weights: "Decoder attention over the map's triplets at each step: darker is more attention.",
};

// The heatmap as an SVG that fits ``room`` pixels: narrower columns first, then shorter
// labels, then the whole drawing scaled, so the last step (stop) always shows.
// Returns { svg, shown } with the number of triplet rows drawn.
function heatmapSvg(att, behaviors, kind, everyTriplet, room) {
  const weights = att[kind];
  const steps = weights.length;
  const labels = [...behaviors, "stop"].slice(0, steps);
  while (labels.length < steps) labels.push(`step ${labels.length + 1}`);
  const peak = att.triplets.map((_, j) => Math.max(...weights.map((row) => row[j] || 0)));
  let order = att.triplets.map((_, j) => j);
  if (!everyTriplet) order = order.sort((a, b) => peak[b] - peak[a]).slice(0, TOP_TRIPLETS);
  const max = Math.max(1e-9, ...peak);
  let chars = Math.max(...order.map((j) => Math.min(att.triplets[j].length, 24)));
  let cw = 27;
  const span = () => Math.ceil(chars * 6.4) + 14 + steps * cw + 8;
  while (span() > room && cw > 20) cw -= 1;
  while (span() > room && chars > 14) chars -= 1;
  const width = span(), scale = Math.min(1, room / width);
  const crowded = cw * scale < 26;  // behavior names would touch: two staggered rows
  const ch = 19, left = Math.ceil(chars * 6.4) + 14, top = crowded ? 58 : 46;
  const height = top + order.length * ch + 6;
  const svg = document.createElementNS(SVG_NS, "svg");
  svg.setAttribute("width", Math.floor(width * scale));
  svg.setAttribute("height", Math.ceil(height * scale));
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.setAttribute("class", "attention");
  const add = (tag, attrs, text, parent = svg) => {
    const n = document.createElementNS(SVG_NS, tag);
    for (const [k, v] of Object.entries(attrs)) n.setAttribute(k, v);
    if (text !== undefined) n.textContent = text;
    parent.append(n);
    return n;
  };
  labels.forEach((b, s) => {
    const x = left + s * cw + cw / 2;
    add("text", { x, y: top - (crowded ? 38 : 26), "text-anchor": "middle", "font-size": 9, fill: "#6b7686", class: "step-number" }, String(s + 1));
    add("text", { x, y: top - 12 - (crowded && s % 2 ? 12 : 0), "text-anchor": "middle", "font-size": 10, "font-weight": 700, class: "step-name" }, b);
  });
  order.forEach((j, r) => {
    const y = top + r * ch;
    const label = att.triplets[j].length > chars ? att.triplets[j].slice(0, chars - 1) + "…" : att.triplets[j];
    add("text", { x: left - 8, y: y + ch / 2 + 3.5, "text-anchor": "end", "font-size": 10.5 }, label);
    for (let s = 0; s < steps; s++) {
      const w = weights[s][j] || 0;
      const cell = add("rect", { x: left + s * cw + 1, y: y + 1, width: cw - 2, height: ch - 2, rx: 3,
                                 fill: heat(w / max), class: "cell" });
      add("title", {}, `step ${s + 1} (${labels[s]}) · ${att.triplets[j]} · ${w.toFixed(3)}`, cell);
    }
  });
  return { svg, shown: order.length };
}
