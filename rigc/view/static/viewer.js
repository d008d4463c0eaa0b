// rigc's viewer page: draws what the server (or a static report) sends. It does no rig
// math: mesh positions, world and local matrices and guide points are rigc's own values
// (frame blocks, laid out as rigc/view/scene.py documents); the page copies them into
// three.js buffers and places markers by the world matrices as they are.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const BONE_COLOUR = 0xffb000; // bones: the screenshot test looks for this colour
const COLOURS = { mesh: 0x8fa6bf, muscle: 0xc0605a, locator: 0x40d0ff, ikHandle: 0xff40c0,
  control: 0x60ff60, transform: 0xaaaaaa, muscleSection: 0xff8080, muscle_node: 0xff8080,
  pole: 0xff40c0, collider: 0x60ff90, joint: BONE_COLOUR };
const $ = (id) => document.getElementById(id);

// -- data sources: the live server, or the data embedded in a static report ----------
function liveSource() {
  return {
    live: true,
    async scene() {
      const r = await fetch("/api/scene", { cache: "no-store" });
      if (!r.ok) throw new Error(`scene: HTTP ${r.status}`);
      return r.json();
    },
    async frames(version, sets, frames) {
      const r = await fetch("/api/frames", { method: "POST", cache: "no-store",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ version, sets, frames }) });
      if (r.status === 409) return { stale: true };
      if (!r.ok) throw new Error(await r.text());
      return { version: Number(r.headers.get("X-Rigc-Version")),
        data: new Float32Array(await r.arrayBuffer()) };
    },
  };
}

async function inflate(b64, compressed) {
  const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
  if (!compressed) return bytes.buffer;
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Response(stream).arrayBuffer();
}

function staticSource(embedded) {
  let blocks = null;
  return {
    live: false,
    snap: (f) => embedded.frames[nearest(embedded.frames, f)], // only baked frames exist
    async scene() { return embedded.scene; },
    async frames(version, sets, frames) {
      if (blocks === null) blocks = new Float32Array(await inflate(embedded.data, embedded.compressed));
      const stride = embedded.scene.layout.stride, baked = embedded.frames;
      const out = new Float32Array(frames.length * stride);
      frames.forEach((f, k) => {
        const i = nearest(baked, f);
        out.set(blocks.subarray(i * stride, (i + 1) * stride), k * stride);
      });
      return { version, data: out };
    },
  };
}

function nearest(list, f) {
  let best = 0;
  list.forEach((g, i) => { if (Math.abs(g - f) < Math.abs(list[best] - f)) best = i; });
  return best;
}

// -- the viewer -----------------------------------------------------------------------
class Viewer {
  constructor(source) {
    this.source = source;
    this.scene3 = new THREE.Scene();
    this.sets = {};
    this.cache = new Map(); // `${version}|${setsKey}|${frame}` -> Float32Array block
    this.pending = new Map();
    this.frame = 1;
    this.shown = null; // the block on screen
    this.visible = {};
    this.error = null;
    this.playing = false;
    this.drawn = [];
    this.initRenderer();
  }

  initRenderer() {
    const el = $("viewport");
    this.renderer = new THREE.WebGLRenderer({ antialias: false });
    this.renderer.setPixelRatio(window.devicePixelRatio);
    el.appendChild(this.renderer.domElement);
    this.camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1e6);
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.scene3.background = new THREE.Color(0x20242a);
    this.scene3.add(new THREE.HemisphereLight(0xffffff, 0x404050, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(1, 2, 3);
    this.scene3.add(sun);
    this.root = new THREE.Group();
    this.scene3.add(this.root);
    const resize = () => {
      const w = el.clientWidth || 1, h = el.clientHeight || 1;
      this.renderer.setSize(w, h);
      this.camera.aspect = w / h;
      this.camera.updateProjectionMatrix();
      this.dirty = true;
    };
    window.addEventListener("resize", resize);
    resize();
    // draw on demand (a change of frame, camera, visibility): an idle page costs nothing;
    // `continuous` (the fps benchmark) draws every animation frame
    this.frameTimes = [];
    this.dirty = true;
    this.continuous = false;
    this.controls.addEventListener("change", () => { this.dirty = true; });
    const loop = (t) => {
      this.tick(t);
      if (this.dirty || this.continuous) {
        this.dirty = false;
        this.renderer.render(this.scene3, this.camera);
        this.frameTimes.push(t);
      }
      while (this.frameTimes.length && t - this.frameTimes[0] > 1000) this.frameTimes.shift();
      requestAnimationFrame(loop);
    };
    requestAnimationFrame(loop);
  }

  get setsKey() {
    return JSON.stringify(Object.keys(this.sets).sort().map((k) => [k, this.sets[k]]));
  }

  // -- scene ---------------------------------------------------------------------
  async load(keepCamera) {
    const s = await this.source.scene();
    this.s = s;
    this.baseSets = s.baseSets || {}; // `rigc view --set ...`: the server applies them
    this.version = s.version;
    this.cache.clear();
    for (const k of Object.keys(this.sets)) {
      if (!s.channels.some((c) => c.address === k && c.driver === null)) delete this.sets[k];
    }
    this.build();
    this.buildPanel();
    if (!keepCamera) this.frame = s.range[0];
    this.showError(s.error || null);
    await this.setFrame(this.frame);
    if (!keepCamera) this.view("front");
    this.prefetch();
  }

  build() {
    const s = this.s;
    this.root.clear();
    this.layers = {};
    const layer = (name) => {
      if (!this.layers[name]) {
        const g = new THREE.Group();
        g.visible = this.visible[name] !== false;
        this.layers[name] = g;
        this.root.add(g);
      }
      return this.layers[name];
    };
    this.meshes = {};
    s.meshes.forEach((m) => {
      const faces = new Uint32Array(Uint8Array.from(atob(m.faces), (c) => c.charCodeAt(0)).buffer);
      const g = new THREE.BufferGeometry();
      g.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * m.vertexCount), 3));
      g.setIndex(new THREE.BufferAttribute(faces, 1));
      // Lambert with flat shading: the normals come from the triangles on the GPU, so the
      // page computes none (and it draws fast under software WebGL)
      const mat = new THREE.MeshLambertMaterial({ color: COLOURS[m.layer] || COLOURS.mesh,
        flatShading: true, side: THREE.DoubleSide,
        transparent: m.layer === "muscle", opacity: m.layer === "muscle" ? 0.7 : 1 });
      const mesh = new THREE.Mesh(g, mat);
      mesh.frustumCulled = false;
      mesh.name = m.name;
      layer(m.layer === "muscle" ? "muscle surface" : "mesh").add(mesh);
      this.meshes[m.name] = mesh;
    });
    const size = s.size || 1;
    this.size = size;
    // bones: one segment from each joint to its parent
    this.bonePairs = [];
    s.nodes.forEach((n, i) => {
      if (n.kind === "joint" && n.parent >= 0) this.bonePairs.push([i, n.parent]);
    });
    const boneGeo = new THREE.BufferGeometry();
    boneGeo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(6 * this.bonePairs.length), 3));
    this.bones = new THREE.LineSegments(boneGeo, new THREE.LineBasicMaterial({
      color: BONE_COLOUR, depthTest: false }));
    this.bones.renderOrder = 2;
    this.bones.frustumCulled = false;
    layer("joint").add(this.bones);
    // node points (what picking hits), coloured by kind
    const pts = new THREE.BufferGeometry();
    pts.setAttribute("position", new THREE.BufferAttribute(new Float32Array(3 * s.nodes.length), 3));
    const colours = new Float32Array(3 * s.nodes.length);
    s.nodes.forEach((n, i) => new THREE.Color(COLOURS[n.kind] || COLOURS.transform).toArray(colours, 3 * i));
    pts.setAttribute("color", new THREE.BufferAttribute(colours, 3));
    this.points = new THREE.Points(pts, new THREE.PointsMaterial({ size: 6, sizeAttenuation: false,
      vertexColors: true, depthTest: false }));
    this.points.renderOrder = 3;
    this.points.frustumCulled = false;
    this.root.add(this.points);
    // markers placed by each non-joint node's world matrix: axes for locators, handles, ...
    this.markers = [];
    s.nodes.forEach((n, i) => {
      if (n.kind === "joint") return;
      const axes = new THREE.AxesHelper(size * 0.04);
      axes.setColors(0xff4040, 0x40ff40, 0x4080ff); // plain RGB: nothing bone-coloured
      axes.matrixAutoUpdate = false;
      layer(n.kind).add(axes);
      this.markers.push([i, axes]);
    });
    // guides: pole lines and colliders, placed by rigc's guide points
    this.guideLines = [];
    this.guideShapes = [];
    s.guides.forEach((g) => {
      const group = layer(g.kind);
      if (g.shape === "line" || g.shape === "capsule") {
        const geo = new THREE.BufferGeometry();
        geo.setAttribute("position", new THREE.BufferAttribute(new Float32Array(6), 3));
        const line = new THREE.Line(geo, new THREE.LineDashedMaterial({ color: COLOURS[g.kind],
          dashSize: size * 0.01, gapSize: size * 0.01 }));
        line.frustumCulled = false;
        group.add(line);
        this.guideLines.push([g.points, line]);
      }
      if (g.shape === "sphere" || g.shape === "capsule") {
        g.points.forEach((p) => {
          const ball = new THREE.Mesh(new THREE.SphereGeometry(g.radius, 16, 10),
            new THREE.MeshBasicMaterial({ color: COLOURS.collider, wireframe: true }));
          group.add(ball);
          this.guideShapes.push([p, ball]);
        });
      }
    });
    // grid and axes at the origin, sized to the rig
    const step = Math.pow(10, Math.floor(Math.log10(size / 2)));
    const grid = new THREE.GridHelper(step * 20, 20, 0x556070, 0x3a4048);
    layer("grid").add(grid);
    layer("grid").add(new THREE.AxesHelper(step * 2).setColors(0xff4040, 0x40ff40, 0x4080ff));
    this.buildKinds();
  }

  buildKinds() {
    const box = $("kinds");
    box.textContent = "";
    for (const name of Object.keys(this.layers)) {
      const label = document.createElement("label");
      const check = document.createElement("input");
      check.type = "checkbox";
      check.checked = this.layers[name].visible;
      check.dataset.kind = name;
      check.addEventListener("change", () => this.toggle(name, check.checked));
      label.append(check, " " + name);
      box.append(label);
    }
  }

  toggle(kind, on) {
    this.visible[kind] = on;
    if (this.layers[kind]) this.layers[kind].visible = on;
    this.dirty = true;
  }

  // -- frames --------------------------------------------------------------------
  key(frame) { return `${this.version}|${this.setsKey}|${frame}`; }

  async blocks(frames) {
    // fetch the frames the cache lacks, in one request; resolve when all are cached
    const sets = { ...this.sets }, version = this.version, setsKey = this.setsKey;
    const want = [...new Set(frames)].filter((f) => !this.cache.has(this.key(f)));
    const fresh = want.filter((f) => !this.pending.has(this.key(f)));
    if (fresh.length) {
      const request = this.source.frames(version, sets, fresh).then((r) => {
        if (r.stale) return;
        const stride = this.s.layout.stride;
        fresh.forEach((f, k) => this.cache.set(`${version}|${setsKey}|${f}`,
          r.data.subarray(k * stride, (k + 1) * stride)));
      }).finally(() => fresh.forEach((f) => this.pending.delete(`${version}|${setsKey}|${f}`)));
      fresh.forEach((f) => this.pending.set(this.key(f), request));
    }
    await Promise.all(want.map((f) => this.pending.get(this.key(f))).filter(Boolean));
  }

  async setFrame(f) {
    f = Number(f);
    if (!Number.isFinite(f)) return;
    if (this.source.snap) f = this.source.snap(f);
    this.frame = f;
    this.updateTimeline();
    try {
      await this.blocks([f]);
    } catch (e) {
      this.showError(String(e.message || e));
      return;
    }
    if (this.frame !== f) return; // a later frame was asked for meanwhile
    const block = this.cache.get(this.key(f));
    if (block) this.apply(block);
  }

  async prefetch() {
    // the spec's whole range, in the background, so scrubbing and playing hit the cache;
    // in chunks of 16 frames, so a reload or a slider (a new cache key) is not kept
    // waiting behind a long batch, and a prefetch of an outdated rig stops
    const [a, b] = this.s.range, frames = [], key = this.key("");
    const limit = Math.max(1, Math.floor(64e6 / (4 * this.s.layout.stride)));
    for (let f = a; f <= b + 1e-9 && frames.length < limit; f += 1) frames.push(f);
    try {
      for (let k = 0; k < frames.length && this.key("") === key; k += 16) {
        await this.blocks(frames.slice(k, k + 16));
      }
    } catch (e) {
      this.showError(String(e.message || e));
    }
  }

  apply(block) {
    this.shown = block;
    this.shownVersion = this.version; // what the test hook reports: the rig on screen
    const L = this.s.layout;
    this.s.meshes.forEach((m, k) => {
      const attr = this.meshes[m.name].geometry.attributes.position;
      attr.array.set(block.subarray(L.meshOffsets[k], L.meshOffsets[k] + 3 * m.vertexCount));
      attr.needsUpdate = true;
    });
    const at = (i) => L.worlds + 16 * i + 12; // a world matrix's translation column
    const bone = this.bones.geometry.attributes.position;
    this.bonePairs.forEach(([i, p], k) => {
      bone.array.set(block.subarray(at(i), at(i) + 3), 6 * k);
      bone.array.set(block.subarray(at(p), at(p) + 3), 6 * k + 3);
    });
    bone.needsUpdate = true;
    const pts = this.points.geometry.attributes.position;
    this.s.nodes.forEach((n, i) => pts.array.set(block.subarray(at(i), at(i) + 3), 3 * i));
    pts.needsUpdate = true;
    this.points.geometry.computeBoundingSphere();
    this.markers.forEach(([i, obj]) => obj.matrix.fromArray(block, L.worlds + 16 * i));
    const gp = (p) => block.subarray(L.guides + 3 * p, L.guides + 3 * p + 3);
    this.guideLines.forEach(([points, line]) => {
      const pos = line.geometry.attributes.position;
      pos.array.set(gp(points[0]), 0);
      pos.array.set(gp(points[1]), 3);
      pos.needsUpdate = true;
      line.computeLineDistances();
    });
    this.guideShapes.forEach(([p, ball]) => ball.position.fromArray(gp(p)));
    this.showPick();
    this.dirty = true;
  }

  // -- time ----------------------------------------------------------------------
  updateTimeline() {
    $("frame-label").textContent = Number(this.frame.toFixed(3)).toString();
    $("scrub").value = String(this.frame);
    if (document.activeElement !== $("frame-field")) $("frame-field").value = String(this.frame);
  }

  tick(t) {
    if (!this.playing || !this.s) return;
    if (this.lastTick === undefined) this.lastTick = t;
    const [a, b] = this.s.range, step = Math.floor(((t - this.lastTick) / 1000) * this.s.fps);
    if (step >= 1) {
      this.lastTick += (step * 1000) / this.s.fps;
      let f = Math.round(this.frame) + step;
      if (f > b) f = a + ((f - a) % (b - a + 1));
      this.setFrame(f);
    }
  }

  // -- camera ----------------------------------------------------------------------
  bounds() {
    const box = new THREE.Box3();
    Object.values(this.meshes || {}).forEach((m) => {
      m.geometry.computeBoundingBox(); // on demand: the frames do not keep it current
      box.expandByObject(m);
    });
    if (this.points) box.expandByObject(this.points);
    return box;
  }

  view(which) {
    const box = this.bounds();
    const c = box.isEmpty() ? new THREE.Vector3() : box.getCenter(new THREE.Vector3());
    const extent = box.isEmpty() ? 0 : box.getSize(new THREE.Vector3()).length();
    const fit = 2 * Math.tan(THREE.MathUtils.degToRad(this.camera.fov / 2));
    const d = (1.5 * Math.max(extent, this.size || 1)) / fit; // the whole rig in view
    const dir = { front: [0, 0, 1], side: [1, 0, 0], top: [0, 1, 0.0001] }[which];
    this.camera.position.set(c.x + d * dir[0], c.y + d * dir[1], c.z + d * dir[2]);
    this.controls.target.copy(c);
    this.camera.near = d / 1000;
    this.camera.far = d * 100;
    this.camera.updateProjectionMatrix();
    this.controls.update();
    this.dirty = true;
  }

  frameSelection() {
    if (this.selected === undefined || !this.shown) return this.view("front");
    const L = this.s.layout, i = this.selected;
    const p = new THREE.Vector3().fromArray(this.shown, L.worlds + 16 * i + 12);
    const offset = this.camera.position.clone().sub(this.controls.target)
      .setLength(this.size * 0.4);
    this.controls.target.copy(p);
    this.camera.position.copy(p).add(offset);
    this.controls.update();
    this.dirty = true;
  }

  // -- picking ---------------------------------------------------------------------
  pick(event) {
    const rect = this.renderer.domElement.getBoundingClientRect();
    const mouse = new THREE.Vector2(((event.clientX - rect.left) / rect.width) * 2 - 1,
      -((event.clientY - rect.top) / rect.height) * 2 + 1);
    const ray = new THREE.Raycaster();
    ray.params.Points.threshold = this.size * 0.015;
    ray.setFromCamera(mouse, this.camera);
    const hits = ray.intersectObject(this.points);
    if (hits.length) this.select(hits.sort((a, b) => a.distanceToRay - b.distanceToRay)[0].index);
  }

  select(i) {
    this.selected = i;
    this.showPick();
    this.buildSliders();
  }

  matrixRows(offset) {
    // a column-major 4x4 from the shown block as 4 rows
    const m = this.shown, rows = [];
    for (let r = 0; r < 4; r++) rows.push([0, 1, 2, 3].map((c) => m[offset + 4 * c + r]));
    return rows;
  }

  showPick() {
    if (this.selected === undefined || !this.shown) return;
    const n = this.s.nodes[this.selected], L = this.s.layout;
    const fmt = (rows) => rows.map((r) => r.map((x) => x.toFixed(3).padStart(9)).join("")).join("\n");
    const parent = n.parent >= 0 ? this.s.nodes[n.parent].name : "(none)";
    $("pick").textContent = `${n.name} (${n.kind})\nparent: ${parent}\n` +
      `written by: ${n.writer || "-"}\n` +
      (n.drivers.length ? `drivers:\n  ${n.drivers.join("\n  ")}\n` : "") +
      `local:\n${fmt(this.matrixRows(L.locals + 16 * this.selected))}\n` +
      `world:\n${fmt(this.matrixRows(L.worlds + 16 * this.selected))}`;
  }

  // -- attributes -------------------------------------------------------------------
  buildPanel() { this.buildSliders(); this.updateSetText(); }

  buildSliders() {
    const box = $("sliders");
    box.textContent = "";
    const node = this.selected === undefined ? null : this.s.nodes[this.selected]?.name;
    const shown = this.s.channels.filter((c) => c.custom || c.node === node);
    for (const c of shown) box.append(this.slider(c));
  }

  slider(c) {
    const row = document.createElement("div");
    row.className = "slider" + (c.driver ? " driven" : "");
    const label = document.createElement("span");
    row.append(label);
    if (c.driver) {
      label.textContent = `${c.address} — driven by ${c.driver}`;
      return row;
    }
    const value = this.sets[c.address] ?? this.baseSets[c.address] ?? c.value;
    const span = (c.attr.startsWith("rotate") ? 180 : c.attr.startsWith("scale") ? 2
      : c.attr.startsWith("translate") ? this.size / 2 : Math.max(1, Math.abs(c.value)));
    const lo = c.min ?? c.value - span, hi = c.max ?? c.value + span;
    label.textContent = c.address + (c.min !== null || c.max !== null
      ? ` [${c.min ?? "-inf"}, ${c.max ?? "inf"}]` : "");
    const range = document.createElement("input");
    Object.assign(range, { type: "range", min: lo, max: hi, step: "any", value });
    range.dataset.address = c.address;
    const field = document.createElement("input");
    Object.assign(field, { type: "number", step: "any", value: Number(value.toFixed(4)) });
    if (c.min !== null) field.min = c.min;
    if (c.max !== null) field.max = c.max;
    range.addEventListener("input", () => {
      field.value = Number(Number(range.value).toFixed(4));
      this.setAttribute(c.address, Number(range.value));
    });
    field.addEventListener("change", () => {
      range.value = field.value;
      this.setAttribute(c.address, Number(field.value));
    });
    if (!this.source.live) { range.disabled = true; field.disabled = true; }
    row.append(range, field);
    return row;
  }

  async setAttribute(address, value) {
    const c = this.s.channels.find((x) => x.address === address);
    if (!c) throw new Error(`unknown attribute ${address}`);
    if (c.driver) throw new Error(`${address} is driven by ${c.driver}`);
    if (!this.source.live) throw new Error("a static report has no live --set");
    let v = Number(value);
    if (c.min !== null) v = Math.max(c.min, v);
    if (c.max !== null) v = Math.min(c.max, v);
    const back = Math.abs(v - c.value) < 1e-12 && !(address in this.baseSets);
    if (back) delete this.sets[address]; else this.sets[address] = v;
    this.updateSetText();
    await this.setFrame(this.frame);
    clearTimeout(this.prefetchTimer);
    this.prefetchTimer = setTimeout(() => this.prefetch(), 400);
  }

  setText() {
    const all = { ...this.baseSets, ...this.sets };
    return Object.keys(all).sort()
      .map((k) => `--set ${k}=${Number(all[k].toPrecision(8))}`).join(" ");
  }

  updateSetText() { $("set-text").value = this.setText(); }

  // -- live reload --------------------------------------------------------------------
  showError(message) {
    this.error = message;
    $("error").hidden = !message;
    $("error").textContent = message || "";
  }

  connect() {
    const ws = new WebSocket(`ws://${location.host}/ws`);
    ws.onmessage = async (event) => {
      const msg = JSON.parse(event.data);
      if (msg.type === "error") this.showError(msg.message);
      else if (msg.type === "reload" || (msg.type === "hello" && msg.version !== this.version)) {
        await this.load(true);
      }
    };
    ws.onclose = () => setTimeout(() => this.connect(), 1000);
  }
}

// -- wiring ----------------------------------------------------------------------------
function wire(v) {
  document.querySelectorAll("[data-view]").forEach((b) =>
    b.addEventListener("click", () => v.view(b.dataset.view)));
  $("frame-selection").addEventListener("click", () => v.frameSelection());
  $("play").addEventListener("click", () => {
    v.playing = !v.playing;
    v.lastTick = undefined;
    $("play").textContent = v.playing ? "pause" : "play";
  });
  $("scrub").addEventListener("input", (e) => v.setFrame(Number(e.target.value)));
  $("frame-field").addEventListener("change", (e) => v.setFrame(Number(e.target.value)));
  window.addEventListener("keydown", (e) => {
    if (e.target.tagName === "INPUT" && e.target.type !== "range") return;
    if (e.key === "ArrowRight" || e.key === "ArrowLeft") {
      e.preventDefault();
      const [a, b] = v.s.range;
      const f = Math.round(v.frame) + (e.key === "ArrowRight" ? 1 : -1);
      v.setFrame(Math.min(b, Math.max(a, f)));
    }
  });
  $("copy-set").addEventListener("click", () => {
    const text = v.setText();
    $("set-text").value = text;
    $("set-text").select();
    navigator.clipboard?.writeText(text).catch(() => {});
  });
  let down = null;
  v.renderer.domElement.addEventListener("pointerdown", (e) => { down = [e.clientX, e.clientY]; });
  v.renderer.domElement.addEventListener("pointerup", (e) => {
    if (down && Math.hypot(e.clientX - down[0], e.clientY - down[1]) < 4) v.pick(e);
    down = null;
  });
}

async function main() {
  const embedded = document.getElementById("rigc-data");
  const source = embedded ? staticSource(JSON.parse(embedded.textContent)) : liveSource();
  const v = new Viewer(source);
  // the test hook: tests read the page's own geometry through page.evaluate
  window.rigcView = {
    ready: false,
    version: () => v.shownVersion,
    frame: () => v.frame,
    error: () => v.error,
    // drawing rate: draw every animation frame for `ms`, then count the frames of the last second
    fps: async (ms = 1500) => {
      v.continuous = true;
      await new Promise((r) => setTimeout(r, ms));
      v.continuous = false;
      return v.frameTimes.length;
    },
    meshes: () => v.s.meshes.map((m) => m.name),
    positions: (name) => Array.from(v.meshes[name].geometry.attributes.position.array),
    worldMatrix: (name) => v.matrixRows(v.s.layout.worlds + 16 * v.s.nodes.findIndex((n) => n.name === name)),
    setFrame: (f) => v.setFrame(f),
    setAttribute: (address, value) => v.setAttribute(address, value),
    select: (name) => v.select(v.s.nodes.findIndex((n) => n.name === name)),
    pickText: () => $("pick").textContent,
    // where node `name` is drawn, in page pixels (for clicking it in tests)
    screen: (name) => {
      const i = v.s.nodes.findIndex((n) => n.name === name);
      const p = new THREE.Vector3().fromArray(v.shown, v.s.layout.worlds + 16 * i + 12)
        .project(v.camera);
      const r = v.renderer.domElement.getBoundingClientRect();
      return [r.left + ((p.x + 1) / 2) * r.width, r.top + ((1 - p.y) / 2) * r.height];
    },
    setText: () => v.setText(),
    toggle: (kind, on) => v.toggle(kind, on),
    view: (which) => v.view(which),
  };
  wire(v);
  await v.load(false);
  const s = v.s;
  $("name").textContent = s.name;
  $("fps-label").textContent = String(s.fps);
  $("mode-label").textContent = source.live ? "" : "· static report";
  Object.assign($("scrub"), { min: s.range[0], max: s.range[1] });
  if (source.live) v.connect();
  window.rigcView.ready = true;
}

main().catch((e) => {
  const box = document.getElementById("error");
  box.hidden = false;
  box.textContent = String(e.stack || e);
  throw e;
});
