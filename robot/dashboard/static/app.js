// The operator console: draws the scene once as SVG, then applies each snapshot the server streams.
// No framework and no build step: the page must work offline, from the package's own files.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const COLOURS = ["#14a03c", "#1e5adc", "#eb7814", "#9632be", "#009696", "#8c501e"];
const PX_PER_M = 160;
const MARGIN_M = 0.15;
const MAX_ZOOM = 8;
let scene = null;
let toPx = null;
const colourOf = {};
// Where labels may not go: obstacles, node squares and the labels drawn once with the scene (map units).
let fixedRects = [];
let shelfRects = [];
let home = null;          // the whole map's viewBox
let view = null;          // the part shown (zoom and pan)

function el(name, attrs, parent) {
  const node = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
  if (parent) parent.appendChild(node);
  return node;
}

function html(tag, text, cls) {
  const node = document.createElement(tag);
  if (text !== undefined) node.textContent = text;
  if (cls) node.className = cls;
  return node;
}

// --- labels that never overlap ------------------------------------------------------------------
// Each label tries a few places around what it names, in order, and takes the first that meets no
// rectangle already taken; when none is free, the one that overlaps least.

function overlap(a, b) {
  const w = Math.min(a.x + a.width, b.x + b.width) - Math.max(a.x, b.x);
  const h = Math.min(a.y + a.height, b.y + b.height) - Math.max(a.y, b.y);
  return w > 0 && h > 0 ? w * h : 0;
}

function rectOf(box, pad) {
  return {x: box.x - pad, y: box.y - pad, width: box.width + 2 * pad, height: box.height + 2 * pad};
}

function placeLabel(text, x, y, places, taken) {
  let best = null;
  for (const [dx, dy, anchor] of places) {
    text.setAttribute("x", (x + dx).toFixed(1));
    text.setAttribute("y", (y + dy).toFixed(1));
    text.setAttribute("text-anchor", anchor);
    const box = rectOf(text.getBBox(), 1);
    const cost = taken.reduce((sum, r) => sum + overlap(box, r), 0);
    if (best === null || cost < best.cost) best = {dx, dy, anchor, cost, box};
    if (cost === 0) break;
  }
  text.setAttribute("x", (x + best.dx).toFixed(1));
  text.setAttribute("y", (y + best.dy).toFixed(1));
  text.setAttribute("text-anchor", best.anchor);
  taken.push(best.box);
  return best.box;
}

const AROUND_NODE = [[7, 15, "start"], [-7, 15, "end"], [7, -7, "start"], [-7, -7, "end"], [0, 20, "middle"],
                     [0, -10, "middle"]];
const AROUND_BOX = [[7, -6, "start"], [7, 12, "start"], [-7, -6, "end"], [-7, 12, "end"], [0, -9, "middle"],
                    [0, 19, "middle"], [9, 4, "start"], [-9, 4, "end"], [14, -18, "start"], [-14, -18, "end"],
                    [14, 26, "start"], [-14, 26, "end"]];
const AROUND_ROBOT = [[13, -10, "start"], [-13, -10, "end"], [13, 20, "start"], [-13, 20, "end"],
                      [0, -15, "middle"], [0, 26, "middle"], [16, 4, "start"], [-16, 4, "end"],
                      [24, -22, "start"], [-24, -22, "end"], [24, 34, "start"], [-24, 34, "end"],
                      [0, -30, "middle"], [0, 42, "middle"], [34, 4, "start"], [-34, 4, "end"]];

// --- the scene ------------------------------------------------------------------------------------

function drawScene(s) {
  scene = s;
  document.getElementById("map-name").textContent = `- ${s.name}`;
  const xs = [...s.nodes.map(n => n.x), ...s.obstacles.flatMap(o => [o.min_x, o.max_x])];
  const ys = [...s.nodes.map(n => n.y), ...s.obstacles.flatMap(o => [o.min_y, o.max_y])];
  const x0 = Math.min(...xs) - MARGIN_M, y1 = Math.max(...ys) + MARGIN_M;
  const w = (Math.max(...xs) + MARGIN_M - x0) * PX_PER_M, h = (y1 - (Math.min(...ys) - MARGIN_M)) * PX_PER_M;
  toPx = (x, y) => [(x - x0) * PX_PER_M, (y1 - y) * PX_PER_M];
  const svg = document.getElementById("map");
  home = {x: 0, y: 0, w: Math.round(w), h: Math.round(h)};
  setView({...home});
  svg.replaceChildren();
  el("title", {}, svg).textContent = `warehouse map: ${s.name}`;
  svg.setAttribute("aria-label", `warehouse map: ${s.name}; its contents are listed under "The map in words"`);
  fixedRects = [];
  shelfRects = [];
  const obstacles = el("g", {id: "obstacles"}, svg);
  const obstacleLabels = [];
  for (const o of s.obstacles) {
    const [left, top] = toPx(o.min_x, o.max_y), [right, bottom] = toPx(o.max_x, o.min_y);
    const rect = {x: left, y: top, width: right - left, height: bottom - top};
    el("rect", {class: `obstacle ${o.kind}`, id: `obstacle-${o.id}`, ...rect}, obstacles);
    shelfRects.push(rect);
    if (o.kind !== "wall" && right - left > 30) obstacleLabels.push([o, left, top]);
  }
  const tracks = el("g", {id: "tracks"}, svg);
  const byId = Object.fromEntries(s.nodes.map(n => [n.id, n]));
  for (const t of s.tracks) {
    const [ax, ay] = toPx(byId[t.a].x, byId[t.a].y), [bx, by] = toPx(byId[t.b].x, byId[t.b].y);
    el("line", {class: "track", id: `track-${trackKey(t.a, t.b)}`, x1: ax, y1: ay, x2: bx, y2: by}, tracks);
  }
  const nodes = el("g", {id: "nodes"}, svg);
  const taken = [];
  const texts = [];
  for (const n of s.nodes) {
    const [x, y] = toPx(n.x, n.y);
    const g = el("g", {class: "node", id: `node-${n.id}`}, nodes);
    el("rect", {x: x - 5, y: y - 5, width: 10, height: 10}, g);
    taken.push({x: x - 6, y: y - 6, width: 12, height: 12});
    texts.push([el("text", {x: x + 7, y: y + 15}, g), x, y, n.id]);
  }
  // Obstacle labels sit inside their obstacle, at its top left; the node labels go around them.
  for (const [o, left, top] of obstacleLabels) {
    const text = el("text", {class: "obstacle-label", x: left + 3, y: top + 12}, obstacles);
    text.textContent = o.id;
    taken.push(rectOf(text.getBBox(), 1));
  }
  const avoid = [...taken, ...shelfRects];
  for (const [text, x, y, id] of texts) {
    text.textContent = id;
    placeLabel(text, x, y, AROUND_NODE, avoid);
  }
  fixedRects = avoid;
  el("g", {id: "boxes"}, svg);
  el("g", {id: "robots-layer"}, svg);
  el("g", {id: "robot-labels"}, svg);
  fillPicker("op-node", s.nodes.map(n => n.id).sort(), "no nodes");
  pickerBoxes = s.boxes || [];
  fillPicker("op-box", pickerBoxes, "no boxes yet");
  const select = document.getElementById("op-robot");
  select.replaceChildren();
  s.robots.forEach((rid, i) => {
    colourOf[rid] = COLOURS[i % COLOURS.length];
    const option = html("option", rid);
    option.value = rid;
    select.appendChild(option);
  });
}

function trackKey(a, b) { return a <= b ? `${a}~${b}` : `${b}~${a}`; }

// --- zoom and pan -------------------------------------------------------------------------------

function setView(v) {
  const minW = home.w / MAX_ZOOM;
  const w = Math.min(home.w, Math.max(minW, v.w));
  const h = w * home.h / home.w;
  const x = Math.min(home.x + home.w - w, Math.max(home.x, v.x));
  const y = Math.min(home.y + home.h - h, Math.max(home.y, v.y));
  view = {x, y, w, h};
  const svg = document.getElementById("map");
  svg.setAttribute("viewBox", `${x.toFixed(1)} ${y.toFixed(1)} ${w.toFixed(1)} ${h.toFixed(1)}`);
  svg.classList.toggle("zoomed", w < home.w - 0.5);
  svg.dataset.zoom = (home.w / w).toFixed(2);
}

function zoom(factor, cx, cy) {
  if (!view) return;
  const px = cx === undefined ? view.x + view.w / 2 : cx, py = cy === undefined ? view.y + view.h / 2 : cy;
  const w = view.w / factor, h = view.h / factor;
  setView({x: px - (px - view.x) / factor, y: py - (py - view.y) / factor, w, h});
}

function mapPoint(svg, clientX, clientY) {
  const box = svg.getBoundingClientRect();
  return [view.x + (clientX - box.left) / box.width * view.w, view.y + (clientY - box.top) / box.height * view.h];
}

function wireMap() {
  const svg = document.getElementById("map");
  document.getElementById("zoom-in").addEventListener("click", () => zoom(1.5));
  document.getElementById("zoom-out").addEventListener("click", () => zoom(1 / 1.5));
  document.getElementById("zoom-reset").addEventListener("click", () => setView({...home}));
  svg.addEventListener("wheel", (e) => {           // Ctrl + wheel (and a touchpad's pinch): plain wheel scrolls the page
    if (!e.ctrlKey || !view) return;
    e.preventDefault();
    const [x, y] = mapPoint(svg, e.clientX, e.clientY);
    zoom(e.deltaY < 0 ? 1.25 : 1 / 1.25, x, y);
  }, {passive: false});
  let drag = null;
  svg.addEventListener("pointerdown", (e) => {
    if (!view || view.w >= home.w - 0.5) return;   // nothing to pan at the whole map: let the page scroll
    drag = {x: e.clientX, y: e.clientY, view: {...view}, moved: false, id: e.pointerId};
  });
  svg.addEventListener("pointermove", (e) => {
    if (!drag || e.pointerId !== drag.id) return;
    const box = svg.getBoundingClientRect();
    const dx = (e.clientX - drag.x) / box.width * drag.view.w, dy = (e.clientY - drag.y) / box.height * drag.view.h;
    if (Math.abs(e.clientX - drag.x) + Math.abs(e.clientY - drag.y) > 3) {
      if (!drag.moved) svg.setPointerCapture(drag.id);
      drag.moved = true;
    }
    if (drag.moved) setView({...drag.view, x: drag.view.x - dx, y: drag.view.y - dy});
  });
  const end = () => { if (drag && drag.moved) svg.dataset.dragged = "1"; drag = null; };
  svg.addEventListener("pointerup", end);
  svg.addEventListener("pointercancel", end);
}

// --- what moves -----------------------------------------------------------------------------------

function selectRobot(rid) {
  const select = document.getElementById("op-robot");
  select.value = rid;
  select.dispatchEvent(new Event("change"));
  showSelected();
}

function showSelected() {
  const rid = document.getElementById("op-robot").value;
  for (const g of document.querySelectorAll("#robots-layer .robot")) {
    g.classList.toggle("selected", g.dataset.robot === rid);
    g.setAttribute("aria-pressed", g.dataset.robot === rid ? "true" : "false");
  }
}

function robotMarker(rid, layer) {
  const g = el("g", {class: "robot", id: `robot-${rid}`, role: "button", tabindex: "0",
                     "aria-label": `${rid}: select it in the operator's form`}, layer);
  g.dataset.robot = rid;
  el("circle", {r: 11, fill: colourOf[rid] || "#444"}, g);
  el("line", {x1: 0, y1: 0, x2: 16, y2: 0, class: "heading"}, g);
  const pick = () => {
    const svg = document.getElementById("map");
    if (svg.dataset.dragged) { delete svg.dataset.dragged; return; }   // the end of a pan, not a click
    selectRobot(rid);
  };
  g.addEventListener("click", pick);
  g.addEventListener("keydown", (e) => {
    if (e.key === "Enter" || e.key === " ") { e.preventDefault(); selectRobot(rid); }
  });
  el("text", {class: "robot-label", id: `robot-label-${rid}`}, document.getElementById("robot-labels"))
    .textContent = rid;
  return g;
}

function drawRobots(robots, taken) {
  const layer = document.getElementById("robots-layer");
  for (const [rid, r] of Object.entries(robots)) {
    const g = document.getElementById(`robot-${rid}`) || robotMarker(rid, layer);
    const label = document.getElementById(`robot-label-${rid}`);
    if (r.x === null || r.x === undefined) { g.classList.add("lost"); continue; }
    g.classList.toggle("lost", !!r.lost);
    const [x, y] = toPx(r.x, r.y);
    g.setAttribute("transform", `translate(${x.toFixed(1)} ${y.toFixed(1)})`);
    g.dataset.x = r.x.toFixed(3);
    g.dataset.y = r.y.toFixed(3);
    g.dataset.heading = (r.heading_deg || 0).toFixed(1);
    g.querySelector("line").setAttribute("transform", `rotate(${-(r.heading_deg || 0)})`);
    placeLabel(label, x, y, AROUND_ROBOT, taken);
  }
  showSelected();
}

function drawBoxes(boxes, taken) {
  const layer = document.getElementById("boxes");
  layer.replaceChildren();
  const labels = [];
  for (const [id, b] of Object.entries(boxes)) {
    const [x, y] = toPx(b.x, b.y);
    const dx = b.place ? 12 : 0;    // a box on a place sits beside its node, as the shelf or ramp holds it
    el("rect", {class: "box", id: `box-${id}`, x: x + dx - 5, y: y - 5, width: 10, height: 10}, layer);
    taken.push({x: x + dx - 6, y: y - 6, width: 12, height: 12});
    labels.push([id, x + dx, y]);
  }
  for (const [id, x, y] of labels) {
    const text = el("text", {class: "box-label", id: `box-label-${id}`}, layer);
    text.textContent = id;
    placeLabel(text, x, y, AROUND_BOX, taken);
  }
}

function drawWaits(waits, reserved) {
  // The route a waiting robot wants, dashed in its colour; on what another holds, who holds it.
  for (const node of document.querySelectorAll("#map .wanted")) {
    node.classList.remove("wanted");
    if (node.classList.contains("reserved")) node.style.removeProperty("stroke-dasharray");
    else node.removeAttribute("style");
    delete node.dataset.wantedBy;
    delete node.dataset.heldBy;
    node.querySelector("title.wanted-note")?.remove();
  }
  const holder = {};
  for (const [rid, resources] of Object.entries(reserved)) for (const r of resources) holder[r] = rid;
  for (const [rid, wait] of Object.entries(waits || {})) {
    for (const r of wait.wants || []) {
      const node = document.getElementById(r.includes("~") ? `track-${r}` : `node-${r}`);
      if (!node) continue;
      node.classList.add("wanted");
      node.dataset.wantedBy = rid;
      if (holder[r] && holder[r] !== rid) node.dataset.heldBy = holder[r];
      // Who wants it and who holds it, on hover (the map in words says it too).
      el("title", {class: "wanted-note"}, node).textContent =
        `${r}: wanted by ${rid}` + (node.dataset.heldBy ? `; held by ${node.dataset.heldBy}` : "");
      if (r.includes("~") && !node.classList.contains("reserved")) {
        node.style.stroke = colourOf[rid];
        node.style.strokeDasharray = "6 4";
      }
    }
  }
}

function drawReservations(reserved) {
  // Only the map's own elements: the legend's sample keeps its look.
  for (const node of document.querySelectorAll("#map .reserved")) {
    node.classList.remove("reserved");
    (node.querySelector("rect") || node).removeAttribute("style");
    delete node.dataset.by;
  }
  for (const [rid, resources] of Object.entries(reserved)) {
    for (const r of resources) {
      const node = document.getElementById(r.includes("~") ? `track-${r}` : `node-${r}`);
      if (!node) continue;
      node.classList.add("reserved");
      node.dataset.by = rid;
      if (r.includes("~")) node.style.stroke = colourOf[rid];
      else node.querySelector("rect").style.stroke = colourOf[rid];
    }
  }
}

// --- the map in words (its text alternative) -----------------------------------------------------

function robotStatus(r) {
  if (r.lost) return r.lost_note || "lost";
  if (r.waiting && r.waiting.length) return `waiting for ${r.waiting.join(", ")}`;
  if (r.task) return r.steps ? `working on ${r.task}, step ${r.step} of ${r.steps}` : `working on ${r.task}`;
  return "idle";
}

function drawMapText(snap) {
  const lines = [];
  for (const [rid, r] of Object.entries(snap.robots || {})) {
    const held = (snap.reserved || {})[rid] || [];
    const where = r.heading_to && r.heading_to !== r.at ? `leaving ${r.at || "?"} for ${r.heading_to}` : `at ${r.at || "?"}`;
    const wait = (snap.waits || {})[rid];
    const wants = wait && wait.wants && wait.wants.length
      ? `; wants ${wait.wants.join(", ")}` + (wait.disputed && wait.disputed.length
        ? ` (${(r.waiting || []).join(", ") || "another robot"} holds ${wait.disputed.join(", ")})` : "") : "";
    lines.push(`${rid}: ${where}, ${robotStatus(r)}${r.holding ? ", holding " + r.holding : ""}` +
               (held.length ? `; holds ${held.join(", ")}` : "") + wants);
  }
  for (const [id, b] of Object.entries(snap.boxes || {})) {
    lines.push(`${id}: ${b.place ? "at " + b.place : b.carried_by ? "carried by " + b.carried_by : "on the floor"}`);
  }
  fillIfChanged("map-text", lines, t => html("li", t));
}

function fillIfChanged(id, items, make) {
  // Items are texts or elements (compared by their text): unchanged, a screen reader is not told it again.
  const list = document.getElementById(id);
  const key = items.map(i => typeof i === "string" ? i : i.textContent).join("\n");
  if (list.dataset.text === key) return;
  list.dataset.text = key;
  list.replaceChildren(...items.map(make));
}

// --- cards and lists ------------------------------------------------------------------------------

function card(rid) {
  let c = document.getElementById(`card-${rid}`);
  if (c) return c;
  c = html("div", undefined, "card");
  c.id = `card-${rid}`;
  c.style.setProperty("--colour", colourOf[rid] || "#444");
  const title = html("h3", rid);
  title.id = `card-title-${rid}`;
  c.setAttribute("role", "region");
  c.setAttribute("aria-labelledby", title.id);
  c.appendChild(title);
  const dl = html("dl");
  for (const field of ["status", "at", "task", "step", "pob", "queue", "waiting", "jobs"]) {
    dl.appendChild(html("dt", field));
    const dd = html("dd", "-", field);
    dl.appendChild(dd);
  }
  c.appendChild(dl);
  const plan = html("ol", undefined, "plan");
  plan.tabIndex = 0;
  plan.setAttribute("aria-label", `${rid}'s plan`);
  c.appendChild(plan);
  document.getElementById("robots").appendChild(c);
  return c;
}

let lastSnap = null;

function heldFor(rid) {
  // "for robot2 (it holds n60)": what of the wanted route the others hold.
  const wait = ((lastSnap || {}).waits || {})[rid];
  if (!wait || !wait.disputed || !wait.disputed.length) return "";
  return ` (it holds ${wait.disputed.join(", ")})`;
}

function drawCards(robots) {
  for (const [rid, r] of Object.entries(robots)) {
    const c = card(rid);
    const set = (cls, text) => { c.querySelector(`dd.${cls}`).textContent = text; };
    c.classList.toggle("lost", !!r.lost);
    set("status", robotStatus(r));
    const where = r.heading_to && r.heading_to !== r.at ? `leaving ${r.at || "?"} for ${r.heading_to}` : (r.at || "?");
    set("at", `${where}${r.holding ? ", holding " + r.holding : ""}${r.lost ? " (where it stopped)" : ""}`);
    set("task", r.task || "-");
    set("step", r.steps ? `${r.step}/${r.steps} ${r.doing || ""}` : r.waiting ? "not started: waiting" : "-");
    set("pob", r.pob || "-");
    set("queue", (r.queue || []).join(", ") || "-");
    set("waiting", r.waiting ? `for ${r.waiting.join(", ")}${heldFor(rid)}` : "-");
    set("jobs", `${r.done} done, ${r.failed} failed, ${r.cancelled} cancelled`);
    const plan = c.querySelector("ol.plan");
    const steps = r.plan || [];
    if (plan.dataset.text !== steps.join("|")) {
      plan.replaceChildren(...steps.map(s => html("li", s)));
      plan.dataset.text = steps.join("|");
    }
    [...plan.children].forEach((li, i) => li.classList.toggle("current", !!r.steps && i + 1 === r.step));
  }
}

function fillList(id, items, make) {
  const list = document.getElementById(id);
  list.replaceChildren(...items.map(make));
}

// --- pickers from the map: its nodes (the scene's), its boxes (the scene's and those seen since) ---------
// They only write into the tasks box; the server still checks every name against the map and the fleet.
let pickerBoxes = [];
function fillPicker(id, names, none) {
  const select = document.getElementById(id);
  const keep = select.value;
  select.replaceChildren(...(names.length ? names : [""]).map(name => {
    const option = html("option", name || none);
    option.value = name;
    return option;
  }));
  if (names.includes(keep)) select.value = keep;
}

function updateBoxPicker(snap) {
  const names = [...new Set([...pickerBoxes, ...Object.keys(snap.boxes || {})])].sort();
  if (names.join(" ") !== pickerBoxes.join(" ")) { pickerBoxes = names; fillPicker("op-box", names, "no boxes yet"); }
}

function addToTasks(text, line) {
  const box = document.getElementById("op-tasks");
  if (line) {
    box.value = box.value.trim() ? `${box.value.replace(/\s+$/, "")}\n${text}` : text;
  } else {
    const at = box.selectionStart ?? box.value.length;
    box.value = box.value.slice(0, at) + text + box.value.slice(box.selectionEnd ?? at);
  }
  box.focus();
}

function drawLists(snap) {
  updateBoxPicker(snap);
  const body = document.querySelector("#tasks tbody");
  body.replaceChildren(...snap.tasks.slice().reverse().map(t => {
    // The class is the state (one word: "in progress" is in-progress); the state cell says it in words
    // and, on hover and to a screen reader, the task's life so far: each state with when it began.
    const tr = html("tr", undefined, String(t.state || "").replace(/ /g, "-"));
    tr.id = `task-${t.id}`;
    const time = (v) => (v === null || v === undefined ? "-" : Number(v).toFixed(1));
    const life = (t.states || []).map(c => `${c.state} at ${time(c.at_s)} s`).join(", ");
    const state = t.state === "queued" && t.place ? `queued, place ${t.place}` : t.state;
    for (const v of [t.id, t.robot || "-", state, time(t.started_s), time(t.ended_s), t.what]) {
      tr.appendChild(html("td", v));
    }
    const cell = tr.children[2];
    cell.className = "task-state";
    if (life) { cell.title = life; cell.setAttribute("aria-label", `${state} (${life})`); }
    return tr;
  }));
  drawShift(snap);
  fillIfChanged("failures", (snap.failures || []).slice().reverse().map(failureLine), t => t);
  drawAlerts(snap.failures || []);
  fillList("messages", snap.messages.slice().reverse(), m => html("li", m));
  fillList("events", snap.events.slice().reverse(), e => html("li", e));
}

// --- shift figures: the delivered count, throughput over time, the task history to take away ---------------

function drawShift(snap) {
  const f = snap.figures;
  if (!f) { document.getElementById("shift").hidden = true; return; }
  const done = (snap.tasks || []).filter(t => t.state === "done" || t.state === "delivered").length;
  const figure = document.getElementById("delivered-figure");
  figure.hidden = !f.boxes;
  document.getElementById("delivered").textContent = `${f.delivered}/${f.boxes}`;
  const minutes = snap.time_s / 60;
  const rate = minutes > 0 ? (f.deliveries.length / minutes).toFixed(2) : "0.00";
  document.getElementById("shift-figures").textContent =
    (f.boxes ? `delivered ${f.delivered}/${f.boxes}` : `tasks done ${done}`) +
    ` · ${rate} ${f.boxes ? "boxes" : "tasks"} per simulated minute · contacts ${f.contacts} · deadlocks ${f.deadlocks}`;
  drawThroughput(f.deliveries, snap.time_s);
  drawTimeline(snap, f.waits || {});
  const rows = (snap.tasks || []).map(t => ({id: t.id, robot: t.robot || "", state: t.state, what: t.what,
    created_s: t.created_s ?? null, started_s: t.started_s ?? null, ended_s: t.ended_s ?? null}));
  const cols = ["id", "robot", "state", "what", "created_s", "started_s", "ended_s"];
  const cell = (v) => { const text = v === null ? "" : String(v); return /[",\n]/.test(text) ? `"${text.replace(/"/g, '""')}"` : text; };
  const csv = [cols.join(","), ...rows.map(r => cols.map(c => cell(r[c])).join(","))].join("\n") + "\n";
  document.getElementById("export-csv").href = "data:text/csv;charset=utf-8," + encodeURIComponent(csv);
  // The JSON has each task's life too (the states it went through, each with when it began); the CSV one row a task.
  const full = rows.map((r, i) => ({...r, states: (snap.tasks[i].states || [])}));
  document.getElementById("export-json").href = "data:application/json;charset=utf-8," +
    encodeURIComponent(JSON.stringify(full, null, 1));
}

function drawThroughput(deliveries, now) {
  // Boxes delivered so far against simulated time: a step line, its slope the throughput.
  const svg = document.getElementById("throughput");
  const key = `${deliveries.length}|${Math.floor(now / 5)}`;
  if (svg.dataset.key === key) return;
  svg.dataset.key = key;
  for (const node of [...svg.children]) if (node.tagName !== "title") node.remove();
  const W = 300, H = 120, L = 28, B = 18, T = 6, R = 6;
  const span = Math.max(now, 1), top = Math.max(deliveries.length, 1);
  const x = (t) => L + (W - L - R) * t / span, y = (n) => H - B - (H - B - T) * n / top;
  el("line", {class: "axis", x1: L, y1: H - B, x2: W - R, y2: H - B}, svg);
  el("line", {class: "axis", x1: L, y1: T, x2: L, y2: H - B}, svg);
  let points = `${x(0)},${y(0)}`;
  deliveries.forEach((t, i) => { points += ` ${x(t)},${y(i)} ${x(t)},${y(i + 1)}`; });
  points += ` ${x(now)},${y(deliveries.length)}`;
  el("polyline", {class: "line", points, id: "throughput-line"}, svg);
  el("text", {x: 2, y: T + 8}, svg).textContent = String(top);
  el("text", {x: 2, y: H - B}, svg).textContent = "0";
  el("text", {x: W - R, y: H - 4, "text-anchor": "end"}, svg).textContent = `${now.toFixed(0)} s simulated`;
  el("text", {x: L + 4, y: H - 4}, svg).textContent = "boxes delivered";
}

function drawTimeline(snap, waits) {
  // One row a robot: its tasks as bars from start to end (or now), its waits for a route as thin red bars.
  const svg = document.getElementById("timeline");
  const now = Math.max(snap.time_s || 0, 1);
  const robots = Object.keys(snap.robots || {}).sort();
  // Each robot's spans of work (a task lost or failed by one robot and begun again by another is on both rows).
  const spans = (snap.figures && snap.figures.spans) || (snap.tasks || [])
    .filter(t => t.robot && t.started_s !== null && t.started_s !== undefined)
    .map(t => ({task: t.id, robot: t.robot, state: t.state, began_s: t.started_s, ended_s: t.ended_s}));
  const key = `${Math.floor(now)}|${spans.map(a => `${a.task}${a.robot}${a.state}${a.ended_s}`).join()}|${JSON.stringify(waits)}`;
  if (svg.dataset.key === key) return;
  svg.dataset.key = key;
  for (const node of [...svg.children]) if (node.tagName !== "title") node.remove();
  const W = 300, L = 48, R = 6, ROW = 16, H = Math.max(robots.length, 1) * ROW + 14;
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  const x = (t) => L + (W - L - R) * t / now;
  const words = [];
  robots.forEach((rid, i) => {
    const top = i * ROW + 2;
    el("text", {x: 2, y: top + 10}, svg).textContent = rid;
    const mine = spans.filter(a => a.robot === rid);
    const parts = [];
    for (const a of mine) {
      const open = a.ended_s === null || a.ended_s === undefined;
      const end = open ? now : a.ended_s;
      const bar = el("rect", {class: `span task ${String(a.state).replace(/ /g, "-")}`, id: `span-${rid}-${a.task}`,
                              x: x(a.began_s), y: top, width: Math.max(x(end) - x(a.began_s), 1), height: ROW - 6}, svg);
      el("title", {}, bar).textContent = `${rid} ${a.task} ${a.state}`;
      parts.push(`${a.task} ${a.state} ${a.began_s.toFixed(1)}-${open ? "now" : a.ended_s.toFixed(1)} s`);
    }
    (waits[rid] || []).forEach(([began, ended], k) => {
      const bar = el("rect", {class: `span wait${ended === null ? " open" : ""}`, id: `wait-${rid}-${k + 1}`,
                              x: x(began), y: top + ROW - 5, width: Math.max(x(ended ?? now) - x(began), 1), height: 3}, svg);
      el("title", {}, bar).textContent = `${rid} waited for a route ${began.toFixed(1)}-${ended === null ? "now" : ended.toFixed(1)} s`;
      parts.push(`waited ${began.toFixed(1)}-${ended === null ? "now" : ended.toFixed(1)} s`);
    });
    words.push(`${rid}: ${parts.length ? parts.join("; ") : "nothing yet"}`);
  });
  el("text", {x: W - R, y: H - 2, "text-anchor": "end"}, svg).textContent = `${now.toFixed(0)} s simulated`;
  document.getElementById("timeline-text").replaceChildren(...words.map(w => html("li", w)));
}

// --- alerts: each failure, lost robot or refusal stays on the banner until the operator acknowledges it ---

const ACK_KEY = "khepera-console-acknowledged";
const acknowledged = new Set(JSON.parse(sessionStorage.getItem(ACK_KEY) || "[]"));

function alertKey(f) { return `${f.id}|${f.time_s}|${alertText(f)}`; }
function alertText(f) { return f.text || `${f.task} failed at ${f.robot}: ${f.reason}`; }
function stamp(f) { return `[${Number(f.time_s).toFixed(1)} s]`; }

function failureLine(f) {
  // fillIfChanged compares texts: the list's entries are keyed by their words, so hand it a line per entry.
  const li = html("li", undefined, `failure ${f.kind || "failed"}`);
  li.appendChild(html("span", `${f.kind || "failed"} `, "kind"));
  li.appendChild(document.createTextNode(`${stamp(f)} ${alertText(f)}`));
  if (f.diagnosis) li.appendChild(html("span", `diagnosis: ${f.diagnosis}`, "diagnosis"));
  return li;
}

function drawAlerts(failures) {
  const box = document.getElementById("alerts");
  const open = failures.filter(f => !acknowledged.has(alertKey(f)));
  const keys = new Set(open.map(alertKey));
  for (const li of [...box.children]) if (!keys.has(li.dataset.key)) li.remove();
  const shown = new Set([...box.children].map(li => li.dataset.key));
  for (const f of open) {
    const key = alertKey(f);
    if (shown.has(key)) continue;
    const li = html("li", undefined, `alert ${f.kind || "failed"}`);
    li.dataset.key = key;
    li.dataset.kind = f.kind || "failed";
    const text = `${stamp(f)} ${alertText(f)}`;
    li.appendChild(html("span", text, "alert-text"));
    const ack = html("button", "Acknowledge");
    ack.type = "button";
    ack.setAttribute("aria-label", `Acknowledge: ${alertText(f)}`);
    ack.addEventListener("click", () => {
      acknowledged.add(key);
      sessionStorage.setItem(ACK_KEY, JSON.stringify([...acknowledged]));
      li.remove();
    });
    li.appendChild(ack);
    box.prepend(li);                           // the newest first
  }
}

function apply(snap) {
  if (!scene) return;
  lastSnap = snap;
  document.getElementById("time").textContent = snap.time_s.toFixed(1);
  drawReservations(snap.reserved || {});
  drawWaits(snap.waits || {}, snap.reserved || {});
  const taken = [...fixedRects];
  drawBoxes(snap.boxes || {}, taken);
  drawRobots(snap.robots || {}, [...taken, ...shelfRects]);
  drawCards(snap.robots || {});
  drawLists(snap);
  drawMapText(snap);
}

// --- the operator's requests ---------------------------------------------------------------------

async function operator(path, body) {
  const out = document.getElementById("op-result");
  out.className = "";
  out.textContent = "...";
  try {
    const headers = {"Content-Type": "application/json"};
    const token = document.getElementById("op-token").value.trim();
    if (token) headers["Authorization"] = `Bearer ${token}`;
    const reply = await fetch(path, {method: "POST", headers, body: JSON.stringify(body)});
    const answer = await reply.json();
    if (!reply.ok) throw new Error(answer.error || reply.statusText);
    // The answer in words first (sent, queued and its place, cancelled), the CLAMR exchange below it.
    out.textContent = answer.facts ? answer.facts.join("\n")
      : answer.words ? [answer.words, answer.replies && answer.replies.length ? "CLAMR:\n" + answer.replies.join("\n") : ""]
          .filter(Boolean).join("\n\n")
      : answer.task ? `${answer.task} sent to ${answer.robot}`
      : answer.replies && answer.replies.length ? "CLAMR:\n" + answer.replies.join("\n") : "";
    out.dataset.outcome = "ok";
  } catch (err) {
    out.className = "error";
    out.dataset.outcome = "error";
    out.textContent = `Refused: ${String(err.message || err)}`;
  }
}

function wire() {
  const robot = () => document.getElementById("op-robot").value;
  document.getElementById("op-dispatch").addEventListener("click", () =>
    operator("/api/dispatch", {robot: robot(), tasks: document.getElementById("op-tasks").value}));
  document.getElementById("op-cancel").addEventListener("click", () =>
    operator("/api/cancel", {robot: robot(), id: document.getElementById("op-id").value.trim()}));
  document.getElementById("op-beliefs").addEventListener("click", () => operator("/api/beliefs", {robot: robot()}));
  document.getElementById("op-robot").addEventListener("change", showSelected);
  document.getElementById("op-add-goto").addEventListener("click", () => {
    const node = document.getElementById("op-node").value;
    if (node) addToTasks(`(goto ${robot()} ${node})`, true);
  });
  document.getElementById("op-insert-box").addEventListener("click", () => {
    const name = document.getElementById("op-box").value;
    if (name) addToTasks(name, false);
  });
  for (const id of ["failures", "messages", "events"]) document.getElementById(id).tabIndex = 0;
  document.getElementById("op-result").tabIndex = 0;
  wireMap();
}

// --- the end of a run, and a server that comes back -------------------------------------------------

let ended = null;         // the run's result, once the server says the run is over

function showEnded(end) {
  if (ended && ended.text === end.text) return;
  ended = end;
  const box = document.getElementById("run-end");
  box.replaceChildren(html("span", end.text, "run-end-text"));
  if (end.summary && end.summary.length) box.appendChild(html("pre", end.summary.join("\n")));
  box.hidden = false;
  for (const id of ["op-dispatch", "op-cancel", "op-beliefs", "op-add-goto", "op-insert-box"]) {
    const button = document.getElementById(id);
    button.disabled = true;
    button.title = "the run is over";
  }
  document.getElementById("link-state").textContent = "run ended";
}

async function main() {
  wire();
  const first = await (await fetch("/api/scene")).json();
  drawScene(first);
  const events = new EventSource("/events");
  const state = document.getElementById("link-state");
  let broken = false;
  events.onopen = async () => {
    if (broken) {                          // back after a break: the same server, or another one (a restart)?
      broken = false;
      try {
        const now = await (await fetch("/api/scene")).json();
        if (now.instance !== first.instance) { location.reload(); return; }
      } catch (err) { /* gone again: the next open tells */ }
    }
    state.textContent = ended ? "run ended" : "live";
  };
  events.onerror = () => {
    broken = true;
    state.textContent = ended ? "run ended; the console's server has stopped" : "reconnecting";
  };
  events.onmessage = (e) => {
    const snap = JSON.parse(e.data);
    apply(snap);
    if (snap.ended) showEnded(snap.ended);
  };
}

main();
