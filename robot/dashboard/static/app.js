// The operator console: draws the scene once as SVG, then applies each snapshot the server streams.
// No framework and no build step: the page must work offline, from the package's own files.
"use strict";

const SVG = "http://www.w3.org/2000/svg";
const COLOURS = ["#14a03c", "#1e5adc", "#eb7814", "#9632be", "#009696", "#8c501e"];
const PX_PER_M = 160;
const MARGIN_M = 0.15;
let scene = null;
let toPx = null;
const colourOf = {};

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

function drawScene(s) {
  scene = s;
  document.getElementById("map-name").textContent = `- ${s.name}`;
  const xs = [...s.nodes.map(n => n.x), ...s.obstacles.flatMap(o => [o.min_x, o.max_x])];
  const ys = [...s.nodes.map(n => n.y), ...s.obstacles.flatMap(o => [o.min_y, o.max_y])];
  const x0 = Math.min(...xs) - MARGIN_M, y1 = Math.max(...ys) + MARGIN_M;
  const w = (Math.max(...xs) + MARGIN_M - x0) * PX_PER_M, h = (y1 - (Math.min(...ys) - MARGIN_M)) * PX_PER_M;
  toPx = (x, y) => [(x - x0) * PX_PER_M, (y1 - y) * PX_PER_M];
  const svg = document.getElementById("map");
  svg.setAttribute("viewBox", `0 0 ${w.toFixed(0)} ${h.toFixed(0)}`);
  svg.replaceChildren();
  const obstacles = el("g", {id: "obstacles"}, svg);
  for (const o of s.obstacles) {
    const [left, top] = toPx(o.min_x, o.max_y), [right, bottom] = toPx(o.max_x, o.min_y);
    el("rect", {class: `obstacle ${o.kind}`, id: `obstacle-${o.id}`, x: left, y: top, width: right - left,
                height: bottom - top}, obstacles);
    if (o.kind !== "wall" && right - left > 30) {
      el("text", {class: "obstacle-label", x: left + 3, y: top + 12}, obstacles).textContent = o.id;
    }
  }
  const tracks = el("g", {id: "tracks"}, svg);
  const byId = Object.fromEntries(s.nodes.map(n => [n.id, n]));
  for (const t of s.tracks) {
    const [ax, ay] = toPx(byId[t.a].x, byId[t.a].y), [bx, by] = toPx(byId[t.b].x, byId[t.b].y);
    el("line", {class: "track", id: `track-${trackKey(t.a, t.b)}`, x1: ax, y1: ay, x2: bx, y2: by}, tracks);
  }
  const nodes = el("g", {id: "nodes"}, svg);
  for (const n of s.nodes) {
    const [x, y] = toPx(n.x, n.y);
    const g = el("g", {class: "node", id: `node-${n.id}`}, nodes);
    el("rect", {x: x - 5, y: y - 5, width: 10, height: 10}, g);
    el("text", {x: x + 7, y: y + 15}, g).textContent = n.id;
  }
  el("g", {id: "boxes"}, svg);
  el("g", {id: "robots-layer"}, svg);
  const select = document.getElementById("op-robot");
  s.robots.forEach((rid, i) => {
    colourOf[rid] = COLOURS[i % COLOURS.length];
    const option = html("option", rid);
    option.value = rid;
    select.appendChild(option);
  });
}

function trackKey(a, b) { return a <= b ? `${a}~${b}` : `${b}~${a}`; }

function drawRobots(robots) {
  const layer = document.getElementById("robots-layer");
  for (const [rid, r] of Object.entries(robots)) {
    let g = document.getElementById(`robot-${rid}`);
    if (!g) {
      g = el("g", {class: "robot", id: `robot-${rid}`}, layer);
      el("circle", {r: 11, fill: colourOf[rid] || "#444"}, g);
      el("line", {x1: 0, y1: 0, x2: 16, y2: 0, class: "heading"}, g);
      el("text", {x: 13, y: -10, fill: colourOf[rid] || "#444"}, g).textContent = rid;
    }
    if (r.x === null || r.x === undefined) { g.classList.add("lost"); continue; }
    g.classList.toggle("lost", !!r.lost);
    const [x, y] = toPx(r.x, r.y);
    g.setAttribute("transform", `translate(${x.toFixed(1)} ${y.toFixed(1)})`);
    g.dataset.x = r.x.toFixed(3);
    g.dataset.y = r.y.toFixed(3);
    g.dataset.heading = (r.heading_deg || 0).toFixed(1);
    g.querySelector("line").setAttribute("transform", `rotate(${-(r.heading_deg || 0)})`);
  }
}

function drawBoxes(boxes) {
  const layer = document.getElementById("boxes");
  layer.replaceChildren();
  for (const [id, b] of Object.entries(boxes)) {
    const [x, y] = toPx(b.x, b.y);
    const dx = b.place ? 12 : 0;    // a box on a place sits beside its node, as the shelf or ramp holds it
    el("rect", {class: "box", id: `box-${id}`, x: x + dx - 5, y: y - 5, width: 10, height: 10}, layer);
    el("text", {class: "box-label", x: x + dx + 7, y: y - 6}, layer).textContent = id;
  }
}

function drawReservations(reserved) {
  for (const node of document.querySelectorAll(".reserved")) {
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

function card(rid) {
  let c = document.getElementById(`card-${rid}`);
  if (c) return c;
  c = html("div", undefined, "card");
  c.id = `card-${rid}`;
  c.style.setProperty("--colour", colourOf[rid] || "#444");
  c.appendChild(html("h3", rid));
  const dl = html("dl");
  for (const field of ["at", "task", "step", "pob", "queue", "waiting", "jobs"]) {
    dl.appendChild(html("dt", field));
    const dd = html("dd", "-", field);
    dl.appendChild(dd);
  }
  c.appendChild(dl);
  const plan = html("ol", undefined, "plan");
  c.appendChild(plan);
  document.getElementById("robots").appendChild(c);
  return c;
}

function drawCards(robots) {
  for (const [rid, r] of Object.entries(robots)) {
    const c = card(rid);
    const set = (cls, text) => { c.querySelector(`dd.${cls}`).textContent = text; };
    set("at", `${r.at || "?"}${r.holding ? ", holding " + r.holding : ""}${r.lost ? " (gone)" : ""}`);
    set("task", r.task || "-");
    set("step", r.steps ? `${r.step}/${r.steps} ${r.doing || ""}` : "-");
    set("pob", r.pob || "-");
    set("queue", (r.queue || []).join(", ") || "-");
    set("waiting", r.waiting ? `for ${r.waiting.join(", ")}` : "-");
    set("jobs", `${r.done} done, ${r.failed} failed, ${r.cancelled} cancelled`);
    const plan = c.querySelector("ol.plan");
    const steps = r.plan || [];
    if (plan.dataset.text !== steps.join("|")) {
      plan.replaceChildren(...steps.map(s => html("li", s)));
      plan.dataset.text = steps.join("|");
    }
    [...plan.children].forEach((li, i) => li.classList.toggle("current", i + 1 === r.step));
  }
}

function fillList(id, items, make) {
  const list = document.getElementById(id);
  list.replaceChildren(...items.map(make));
}

function drawLists(snap) {
  const body = document.querySelector("#tasks tbody");
  body.replaceChildren(...snap.tasks.slice().reverse().map(t => {
    const tr = html("tr", undefined, t.state);
    tr.id = `task-${t.id}`;
    for (const v of [t.id, t.robot || "-", t.state, t.what]) tr.appendChild(html("td", v));
    return tr;
  }));
  fillList("failures", snap.failures.slice().reverse(), f => {
    const li = html("li", `[${f.time_s} s] ${f.task} at ${f.robot}: ${f.reason}`, "failure");
    if (f.diagnosis) li.appendChild(html("span", `diagnosis: ${f.diagnosis}`, "diagnosis"));
    return li;
  });
  fillList("messages", snap.messages.slice().reverse(), m => html("li", m));
  fillList("events", snap.events.slice().reverse(), e => html("li", e));
}

function apply(snap) {
  if (!scene) return;
  document.getElementById("time").textContent = snap.time_s.toFixed(1);
  drawReservations(snap.reserved || {});
  drawBoxes(snap.boxes || {});
  drawRobots(snap.robots || {});
  drawCards(snap.robots || {});
  drawLists(snap);
}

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
    out.textContent = answer.facts ? answer.facts.join("\n")
      : answer.task ? `${answer.task} sent to ${answer.robot}`
      : (answer.replies || []).join("\n");
    out.dataset.outcome = "ok";
  } catch (err) {
    out.className = "error";
    out.dataset.outcome = "error";
    out.textContent = String(err.message || err);
  }
}

function wire() {
  const robot = () => document.getElementById("op-robot").value;
  document.getElementById("op-dispatch").addEventListener("click", () =>
    operator("/api/dispatch", {robot: robot(), tasks: document.getElementById("op-tasks").value}));
  document.getElementById("op-cancel").addEventListener("click", () =>
    operator("/api/cancel", {robot: robot(), id: document.getElementById("op-id").value.trim()}));
  document.getElementById("op-beliefs").addEventListener("click", () => operator("/api/beliefs", {robot: robot()}));
}

async function main() {
  wire();
  drawScene(await (await fetch("/api/scene")).json());
  const events = new EventSource("/events");
  const state = document.getElementById("link-state");
  events.onopen = () => { state.textContent = "live"; };
  events.onerror = () => { state.textContent = "reconnecting"; };
  events.onmessage = (e) => apply(JSON.parse(e.data));
}

main();
