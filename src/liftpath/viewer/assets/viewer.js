// The liftpath viewer: a site, its cranes and a lift plan (liftpath-plan/1) in three.js.
// World frame as in liftpath: x east, y north, z up, metres; angles in radians.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import {
  PART_NAMES,
  craneBoxes,
  hookPoint,
  sampleTrack,
  shieldedAt,
  stampAt,
  trackFromFile,
} from "liftpath/cranes.js";

const data = JSON.parse(document.getElementById("liftpath-data").textContent);
const site = data.site;
const plan = data.plan;
const clearance = data.clearance;

const CRANE_COLOURS = ["#f2a900", "#e0531f", "#1e88e5", "#8e24aa"];
const KIND_COLOURS = {
  building: "#cbc4b6",
  module: "#a9c8e8",
  core: "#8e9296",
  truck: "#e39a4f",
  site_object: "#8db27a",
};
const OTHER_KIND = "#bdbdbd";
const PART_COLOURS = { trolley: "#37474f", rope: "#202427", hook: "#455a64", load: "#fff1c1" };
const LOAD = PART_NAMES.indexOf("load");
// the anti-collision shield: the parts tinted while it changes the crane's command
const SHIELD_COLOUR = "#00acc1";
const SHIELD_PARTS = ["jib", "counter_jib", "trolley"].map((name) => PART_NAMES.indexOf(name));
const esc = (text) =>
  String(text).replace(/[&<>"']/g, (ch) => `&#${ch.charCodeAt(0)};`);

THREE.Object3D.DEFAULT_UP.set(0, 0, 1);

// MODEL: one entry per crane of the site; cranes the plan leaves out stand at their start
const cranes = site.cranes.map((crane, k) => {
  const entry = plan.cranes.find((c) => c.id === crane.id);
  const lifts = site.lifts.filter((l) => l.crane === crane.id); // in order: a storey has many
  return {
    k,
    site: crane,
    colour: CRANE_COLOURS[k % CRANE_COLOURS.length],
    track: entry ? trackFromFile(entry) : null,
    lifts,
    lift: lifts[0] || null,
    external: clearance.external.find((e) => e.crane === crane.id) || null,
  };
});
const times = plan.cranes.flatMap((c) => c.t_s);
const t0 = Math.min(...times);
const t1 = Math.max(...times);
const events = cranes.flatMap((c) =>
  c.track ? c.track.events.map((e) => ({ ...e, crane: c })) : [],
);
const shielded = cranes.filter((c) => c.track && c.track.shielded);

function craneState(c, t) {
  if (!c.track) return { q: c.site.start, loaded: false };
  return sampleTrack(c.track, t);
}

function eventTime(c, kind, module) {
  const e = c.track ? c.track.events.find((x) => x.kind === kind && x.module === module) : null;
  return e ? e.t_s : null;
}

// the lift a crane is on at time t: the first whose module it has not yet set down
function liftAt(c, t) {
  const open = c.lifts.find((l) => {
    const release = eventTime(c, "release", l.module);
    return release === null || t < release;
  });
  return open || c.lifts[c.lifts.length - 1] || null;
}

function boxesAt(k, t) {
  const c = cranes[k];
  const { q } = craneState(c, t);
  const lift = liftAt(c, t);
  const size = lift ? lift.size : [0, 0, 0];
  return craneBoxes(c.site, q, size, site.rope_half_width, site.hook_half_width);
}

// RENDERER, SCENE, CAMERA
const container = document.getElementById("scene");
let renderer;
try {
  renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
} catch (err) {
  fail(`WebGL is not available in this browser, so the 3D view cannot be drawn (${err.message}).`);
  throw err;
}
renderer.setPixelRatio(Math.min(window.devicePixelRatio || 1, 2));
renderer.setSize(window.innerWidth, window.innerHeight);
renderer.shadowMap.enabled = true;
container.appendChild(renderer.domElement);

const scene = new THREE.Scene();
scene.background = new THREE.Color("#dde6eb");
scene.add(new THREE.HemisphereLight("#ffffff", "#8a8f7a", 1.9));
const sun = new THREE.DirectionalLight("#ffffff", 1.6);
sun.position.set(-70, -110, 160);
sun.castShadow = true;
sun.shadow.mapSize.set(2048, 2048);
scene.add(sun, sun.target);

const camera = new THREE.PerspectiveCamera(38, window.innerWidth / window.innerHeight, 1, 5000);

function fail(message) {
  const box = document.getElementById("message");
  box.textContent = message;
  box.hidden = false;
  window.liftpath = { ready: false, error: message };
}

function boxMesh(box, material) {
  const [cx, cy, cz, hx, hy, hz, yaw] = box;
  const mesh = new THREE.Mesh(new THREE.BoxGeometry(2 * hx, 2 * hy, 2 * hz), material);
  mesh.position.set(cx, cy, cz);
  mesh.rotation.z = yaw;
  return mesh;
}

function edges(geometry, colour, opacity) {
  const material = new THREE.LineBasicMaterial({ color: colour, transparent: true, opacity });
  return new THREE.LineSegments(new THREE.EdgesGeometry(geometry), material);
}

// SITE: ground, obstacles, targets
const extent = new THREE.Box3();
for (const o of site.obstacles) {
  const [cx, cy, , hx, hy] = o.box;
  const r = Math.hypot(hx, hy);
  extent.expandByPoint(new THREE.Vector3(cx - r, cy - r, 0));
  extent.expandByPoint(new THREE.Vector3(cx + r, cy + r, 0));
}
for (const c of site.cranes) {
  const reach = Math.max(c.jib_length, c.counter_jib_length);
  extent.expandByPoint(new THREE.Vector3(c.base[0] - reach, c.base[1] - reach, 0));
  extent.expandByPoint(new THREE.Vector3(c.base[0] + reach, c.base[1] + reach, 0));
}
{
  const size = extent.getSize(new THREE.Vector3());
  const centre = extent.getCenter(new THREE.Vector3());
  const side = Math.ceil((Math.max(size.x, size.y) + 20) / 10) * 10;
  const ground = new THREE.Mesh(
    new THREE.PlaneGeometry(side, side),
    new THREE.MeshLambertMaterial({ color: "#d5d9c8" }),
  );
  ground.position.set(centre.x, centre.y, -0.02);
  ground.receiveShadow = true;
  sun.target.position.set(centre.x, centre.y, 0);
  sun.position.set(centre.x - 70, centre.y - 110, 160);
  const shadow = sun.shadow.camera;
  shadow.left = shadow.bottom = -0.6 * side;
  shadow.right = shadow.top = 0.6 * side;
  shadow.far = 600;
  shadow.updateProjectionMatrix();
  scene.add(ground);
  const grid = new THREE.GridHelper(side, side / 10, "#b3b8a6", "#c2c7b5");
  grid.rotation.x = Math.PI / 2;
  grid.position.set(centre.x, centre.y, 0.0);
  scene.add(grid);
}

const kindMaterials = {};
for (const o of site.obstacles) {
  const colour = KIND_COLOURS[o.kind] || OTHER_KIND;
  kindMaterials[o.kind] ||= new THREE.MeshLambertMaterial({ color: colour });
  const mesh = boxMesh(o.box, kindMaterials[o.kind]);
  mesh.name = o.id;
  mesh.add(edges(mesh.geometry, "#3a3f44", 0.35));
  mesh.castShadow = mesh.receiveShadow = true;
  scene.add(mesh);
}

function poseBox(pose, size) {
  const [x, y, z] = pose.position;
  return [x, y, z + size[2] / 2, size[0] / 2, size[1] / 2, size[2] / 2, pose.yaw];
}

// TRUCK BAYS: painted on the ground around each lift's pick point (once per point)
const bays = new Set();
for (const c of cranes) {
  for (const lift of c.lifts) {
    const key = lift.pick.position.join(",");
    if (bays.has(key)) continue;
    bays.add(key);
    const [x, y] = lift.pick.position;
    const [length, width] = lift.size;
    const bay = new THREE.Mesh(
      new THREE.PlaneGeometry(length * 2.5, width * 1.6),
      new THREE.MeshBasicMaterial({ color: c.colour, transparent: true, opacity: 0.28 }),
    );
    bay.position.set(x, y, 0.03);
    bay.rotation.z = lift.pick.yaw;
    bay.receiveShadow = true;
    scene.add(bay);
    const outline = edges(bay.geometry, c.colour, 0.9);
    outline.position.copy(bay.position);
    outline.rotation.z = bay.rotation.z;
    scene.add(outline);
  }
}

// MODULES OFF THE HOOK: on the truck while their lift is the crane's next, in place after the
// release; an outline marks every place still to fill
const material = new THREE.MeshLambertMaterial({ color: PART_COLOURS.load });
for (const c of cranes) {
  for (const lift of c.lifts) {
    lift.mesh = boxMesh(poseBox(lift.pick, lift.size), material);
    lift.mesh.add(edges(lift.mesh.geometry, c.colour, 1.0));
    lift.mesh.castShadow = lift.mesh.receiveShadow = true;
    scene.add(lift.mesh);
    const target = edges(
      new THREE.BoxGeometry(lift.size[0], lift.size[1], lift.size[2]),
      c.colour,
      0.95,
    );
    const [x, y, z, , , , yaw] = poseBox(lift.place, lift.size);
    target.position.set(x, y, z);
    target.rotation.z = yaw;
    scene.add(target);
  }
}

// CRANES: one unit box per part, scaled and placed every frame
const unitBox = new THREE.BoxGeometry(1, 1, 1);
const shieldMaterial = new THREE.MeshLambertMaterial({ color: SHIELD_COLOUR });
for (const c of cranes) {
  const steel = new THREE.MeshLambertMaterial({ color: c.colour });
  c.parts = PART_NAMES.map((name) => {
    const material =
      name in PART_COLOURS ? new THREE.MeshLambertMaterial({ color: PART_COLOURS[name] }) : steel;
    const mesh = new THREE.Mesh(unitBox, material);
    mesh.name = `${c.site.id}.${name}`;
    mesh.castShadow = true;
    if (name === "load") mesh.add(edges(unitBox, c.colour, 1.0));
    else if (name !== "rope") mesh.add(edges(unitBox, "#2b2b2b", 0.45));
    scene.add(mesh);
    return mesh;
  });
  c.materials = c.parts.map((mesh) => mesh.material);
  c.shielding = false;
  c.label = label(c.site.id, c.colour);
  const top = c.site.jib_z + c.site.geometry.jib_depth + 5;
  c.label.position.set(c.site.base[0], c.site.base[1], top);
  scene.add(c.label);
}

function label(text, colour) {
  const canvas = document.createElement("canvas");
  canvas.width = 192;
  canvas.height = 96;
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = colour;
  ctx.beginPath();
  ctx.roundRect(8, 8, 176, 80, 18);
  ctx.fill();
  ctx.fillStyle = "#ffffff";
  ctx.font = "bold 54px system-ui, sans-serif";
  ctx.textAlign = "center";
  ctx.textBaseline = "middle";
  ctx.fillText(text, 96, 50);
  const texture = new THREE.CanvasTexture(canvas);
  texture.colorSpace = THREE.SRGBColorSpace;
  const sprite = new THREE.Sprite(new THREE.SpriteMaterial({ map: texture, depthTest: false }));
  sprite.scale.set(8, 4, 1);
  return sprite;
}

// LIFT PATHS: the hook's path, faint while empty, strong while loaded
for (const c of cranes) {
  if (!c.track) continue;
  const all = [];
  const carried = [];
  c.track.t.forEach((t, i) => {
    const p = new THREE.Vector3(...hookPoint(c.site, sampleTrack(c.track, t).q));
    all.push(p);
    if (c.track.loaded[i]) carried.push(p);
  });
  const faint = new THREE.LineBasicMaterial({ color: c.colour, transparent: true, opacity: 0.5 });
  scene.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(all), faint));
  if (carried.length > 1) {
    const strong = new THREE.LineBasicMaterial({ color: c.colour });
    scene.add(new THREE.Line(new THREE.BufferGeometry().setFromPoints(carried), strong));
  }
}

// CAMERA FRAMING: the whole site from the south-east, clear of the panel
const bounds = extent.clone();
for (const c of site.cranes) {
  bounds.expandByPoint(new THREE.Vector3(c.base[0], c.base[1], c.jib_z + c.geometry.jib_depth));
}
const sphere = bounds.getBoundingSphere(new THREE.Sphere());
const home = new THREE.Vector3(0.62, -0.78, 0.62).normalize();
const controls = new OrbitControls(camera, renderer.domElement);

function frameSite() {
  const fov = THREE.MathUtils.degToRad(camera.fov);
  const fit = Math.min(fov, 2 * Math.atan(Math.tan(fov / 2) * camera.aspect));
  const distance = (sphere.radius * 0.56) / Math.sin(fit / 2);
  controls.target.copy(sphere.center).setZ(sphere.center.z * 0.6);
  camera.position.copy(controls.target).addScaledVector(home, distance);
  controls.update();
}

function layout() {
  const w = window.innerWidth;
  const h = window.innerHeight;
  renderer.setSize(w, h);
  camera.aspect = w / h;
  const panel = document.getElementById("panel").getBoundingClientRect();
  const shift = w > 900 ? Math.round((panel.right + 12) / 2) : 0;
  camera.setViewOffset(w, h, -shift, 0, w, h);
  camera.updateProjectionMatrix();
  drawStrip();
  requestRender();
}
controls.addEventListener("change", requestRender);

// PANEL
const fmt = (v, digits = 2) => (Math.abs(v) >= 1e5 ? "—" : v.toFixed(digits));
const rules = site.rules;
document.getElementById("site-name").textContent = site.name;
document.getElementById("plan-info").textContent =
  `plan: ${plan.method} · ${fmt(t1 - t0, 1)} s · dt ${plan.dt_s} s` +
  (data.source ? ` · ${data.source}` : "");

const craneBlocks = document.getElementById("cranes");
for (const c of cranes) {
  const div = document.createElement("div");
  div.className = "crane";
  div.dataset.crane = c.site.id;
  const flags = c.track ? c.track.shielded : null;
  let badge = "";
  if (flags) {
    const changed = flags.filter(Boolean).length;
    const title = `the shield changes the command now (${changed} of ${flags.length - 1} steps)`;
    badge = `<span class="badge" data-f="shield" hidden style="background:${SHIELD_COLOUR}"
      title="${esc(title)}">shield</span>`;
  }
  div.innerHTML = `
    <h2><span class="swatch" style="background:${c.colour}"></span>${esc(c.site.id)}
      <span class="note" data-f="module"></span>${badge}</h2>
    <div class="row"><span class="k">q</span><span data-f="q"></span></div>
    <div class="row"><span class="k">external</span>
      <span><span class="value" data-f="external"></span>
      <span class="note">rule ≥ ${rules.min_clearance_m} m</span></span></div>
    <div class="row"><span class="k">nearest</span><span data-f="nearest"></span></div>`;
  craneBlocks.appendChild(div);
  c.panel = div;
}
const internalBlock = document.getElementById("internal");
const pairs = clearance.internal.map((p) => {
  const div = document.createElement("div");
  div.className = "crane";
  div.innerHTML = `
    <h2>${esc(p.cranes.join(" – "))} <span class="note">internal clearance</span></h2>
    <div class="row"><span class="k">distance</span>
      <span><span class="value" data-f="internal"></span>
      <span class="note">rule ≥ ${rules.min_crane_separation_m} m</span></span></div>
    <div class="row"><span class="k">closest</span><span data-f="parts"></span></div>`;
  internalBlock.appendChild(div);
  return { p, div };
});

function setField(div, name, text, ok) {
  const el = div.querySelector(`[data-f="${name}"]`);
  el.textContent = text;
  if (ok !== undefined) el.className = `value ${ok ? "ok" : "bad"}`;
}

function updatePanel(t, states) {
  const i = stampAt(clearance.t_s, t);
  document.getElementById("clock").textContent = `t = ${fmt(t, 1)} s of ${fmt(t1, 1)} s`;
  for (const c of cranes) {
    const { q, loaded } = states[c.k];
    const deg = (q[0] * 180) / Math.PI;
    const lift = liftAt(c, t);
    const of = c.lifts.length > 1 ? ` (${c.lifts.indexOf(lift) + 1} of ${c.lifts.length})` : "";
    const module = lift ? `module ${lift.module}${of}${loaded ? " · loaded" : ""}` : "no lift";
    setField(c.panel, "module", module);
    const badge = c.panel.querySelector('[data-f="shield"]');
    if (badge) badge.hidden = !c.shielding;
    setField(
      c.panel,
      "q",
      `slew ${fmt(deg, 1)}°  trolley ${fmt(q[1])} m  hook ${fmt(q[2])} m`,
    );
    if (c.external) {
      const d = c.external.clearance_m[i];
      const ok = c.external.ok[i];
      const corridor = ok && d < rules.min_clearance_m ? " (set-down corridor)" : "";
      setField(c.panel, "external", `${fmt(d, 3)} m${corridor}`, ok);
      setField(c.panel, "nearest", `${c.external.nearest[i]} · ${c.external.part[i]}`);
    }
  }
  for (const { p, div } of pairs) {
    setField(div, "internal", `${fmt(p.clearance_m[i], 3)} m`, p.ok[i]);
    setField(div, "parts", p.parts[i].join(" / "));
  }
}

// LEGEND
{
  const legend = document.getElementById("legend");
  const lifted = (c) => (c.lifts.length > 1 ? `${c.lifts.length} modules` : c.lift.module);
  const rows = cranes.map((c) => [c.colour, `${c.site.id}${c.lift ? ` · ${lifted(c)}` : ""}`]);
  const kinds = [...new Set(site.obstacles.map((o) => o.kind))];
  rows.push(...kinds.map((k) => [KIND_COLOURS[k] || OTHER_KIND, k.replace("_", " ")]));
  rows.push([PART_COLOURS.load, "module being lifted"]);
  if (shielded.length) rows.push([SHIELD_COLOUR, "shield intervenes (jib, trolley)"]);
  legend.innerHTML = rows
    .map(([colour, text]) => `<div><span class="swatch" style="background:${colour}"></span>${esc(text)}</div>`,
    )
    .join("");
}

// TIMELINE: scrubber, events, rule breaks
const slider = document.getElementById("timeline");
slider.min = String(t0);
slider.max = String(t1);
const eventBox = document.getElementById("events");
const LABELLED_EVENTS = 8; // a storey has dozens: their marks keep only the module, as a tooltip
for (const e of events) {
  const mark = document.createElement("span");
  mark.className = "event";
  mark.style.left = `${(100 * (e.t_s - t0)) / (t1 - t0 || 1)}%`;
  mark.style.background = e.crane.colour;
  if (events.length <= LABELLED_EVENTS) mark.textContent = `${e.crane.site.id} ${e.kind}`;
  else mark.classList.add("bare");
  mark.title = `${e.crane.site.id} ${e.kind}s module ${e.module} at ${fmt(e.t_s, 1)} s`;
  mark.addEventListener("click", () => setTime(e.t_s));
  eventBox.appendChild(mark);
}

const shieldStrip = document.getElementById("shield-strip");
if (shielded.length) {
  shieldStrip.hidden = false;
  document.getElementById("track").classList.add("shielded");
}

function drawStrip() {
  if (shielded.length) drawShieldStrip();
  const strip = document.getElementById("strip");
  const w = Math.max(1, Math.round(strip.getBoundingClientRect().width));
  strip.width = w;
  const ctx = strip.getContext("2d");
  ctx.fillStyle = "#9ccc9c";
  ctx.fillRect(0, 0, w, strip.height);
  ctx.fillStyle = "#c62828";
  const n = clearance.t_s.length;
  for (let i = 0; i < n; i++) {
    const broken =
      clearance.external.some((e) => !e.ok[i]) || clearance.internal.some((p) => !p.ok[i]);
    if (!broken) continue;
    const x = ((clearance.t_s[i] - t0) / (t1 - t0 || 1)) * w;
    ctx.fillRect(Math.floor(x) - 1, 0, 3, strip.height);
  }
}

// the steps at which the shield changed a crane's command (each flag ends its step)
function drawShieldStrip() {
  const w = Math.max(1, Math.round(shieldStrip.getBoundingClientRect().width));
  shieldStrip.width = w;
  const ctx = shieldStrip.getContext("2d");
  ctx.clearRect(0, 0, w, shieldStrip.height);
  ctx.fillStyle = SHIELD_COLOUR;
  const x = (t) => ((t - t0) / (t1 - t0 || 1)) * w;
  for (const c of shielded) {
    const { t, shielded: flags } = c.track;
    for (let i = 1; i < t.length; i++) {
      if (!flags[i]) continue;
      const a = Math.floor(x(t[i - 1]));
      ctx.fillRect(a, 0, Math.max(2, Math.ceil(x(t[i])) - a), shieldStrip.height);
    }
  }
}

// TIME AND PLAYBACK
let now = t0;
let playing = false;
let lastFrame = null;
let needsRender = true;
const playButton = document.getElementById("play");
const speed = document.getElementById("speed");

function requestRender() {
  needsRender = true;
}

function placeParts(t) {
  const states = cranes.map((c) => craneState(c, t));
  for (const c of cranes) {
    const boxes = boxesAt(c.k, t);
    boxes.forEach(([cx, cy, cz, hx, hy, hz, yaw], p) => {
      const mesh = c.parts[p];
      mesh.position.set(cx, cy, cz);
      mesh.scale.set(2 * hx, 2 * hy, 2 * hz);
      mesh.rotation.z = yaw;
      mesh.visible = p !== LOAD || (states[c.k].loaded && hz > 0);
    });
    c.shielding = c.track ? shieldedAt(c.track, t) : false;
    for (const p of SHIELD_PARTS) {
      c.parts[p].material = c.shielding ? shieldMaterial : c.materials[p];
    }
    const current = liftAt(c, t);
    for (const lift of c.lifts) {
      const pick = eventTime(c, "pick", lift.module);
      const release = eventTime(c, "release", lift.module);
      const placed = release !== null && t >= release;
      const waiting = lift === current && !states[c.k].loaded && (pick === null || t < pick);
      lift.mesh.visible = placed || waiting;
      lift.placed = placed;
      const [x, y, z, , , , yaw] = poseBox(placed ? lift.place : lift.pick, lift.size);
      lift.mesh.position.set(x, y, z);
      lift.mesh.rotation.z = yaw;
    }
  }
  return states;
}

function setTime(t) {
  now = Math.min(Math.max(t, t0), t1);
  const states = placeParts(now);
  updatePanel(now, states);
  slider.value = String(now);
  document.getElementById("time-label").textContent = `${fmt(now, 1)} / ${fmt(t1, 1)} s`;
  renderer.render(scene, camera);
  needsRender = false;
  return now;
}

function setPlaying(on) {
  playing = on;
  if (on && now >= t1) setTime(t0);
  playButton.innerHTML = on ? "&#10073;&#10073;" : "&#9654;";
  playButton.setAttribute("aria-pressed", String(on));
  lastFrame = null;
}

playButton.addEventListener("click", () => setPlaying(!playing));
slider.addEventListener("input", () => setTime(Number(slider.value)));
window.addEventListener("keydown", (e) => {
  if (e.target instanceof HTMLSelectElement) return;
  if (e.code === "Space") {
    e.preventDefault();
    setPlaying(!playing);
  } else if (e.code === "ArrowRight" || e.code === "ArrowLeft") {
    setTime(now + (e.code === "ArrowRight" ? 1 : -1) * plan.dt_s);
  } else if (e.code === "Home") {
    setTime(t0);
  } else if (e.code === "KeyF") {
    frameSite();
  }
});
window.addEventListener("resize", layout);

function frame(stamp) {
  if (playing) {
    if (lastFrame !== null) {
      const next = now + ((stamp - lastFrame) / 1000) * Number(speed.value);
      setTime(next);
      if (next >= t1) setPlaying(false);
    }
    lastFrame = stamp;
  }
  if (needsRender) {
    renderer.render(scene, camera);
    needsRender = false;
  }
  requestAnimationFrame(frame);
}

// START
layout();
frameSite();
setTime(t0);
requestAnimationFrame(frame);

// For tests and the console: read the model and what is drawn.
window.liftpath = {
  ready: true,
  t0,
  t1,
  setTime,
  time: () => now,
  play: () => setPlaying(true),
  pause: () => setPlaying(false),
  playing: () => playing,
  cranes: cranes.map((c) => c.site.id),
  placedModules: () => cranes.flatMap((c) => c.lifts.filter((l) => l.placed).map((l) => l.module)),
  boxesAt,
  drawnBoxes: (k) =>
    cranes[k].parts.map((m) => [
      m.position.x,
      m.position.y,
      m.position.z,
      m.scale.x / 2,
      m.scale.y / 2,
      m.scale.z / 2,
      m.rotation.z,
    ]),
  loadVisible: (k) => cranes[k].parts[LOAD].visible,
  shielding: (k) => cranes[k].shielding,
  tinted: (k) => SHIELD_PARTS.every((p) => cranes[k].parts[p].material === shieldMaterial),
  panelText: () => document.getElementById("panel").innerText,
  gl: () => {
    const gl = renderer.getContext();
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    return info ? gl.getParameter(info.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER);
  },
};
document.documentElement.dataset.ready = "true";
