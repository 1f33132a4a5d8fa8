// The page: loads the asset's description and geometry, keeps the global clock, asks the
// server's animator for the pose at each displayed frame (one request in flight), and
// draws it. Protocol: JSON text requests {op: configure | pose | param | frame}; replies
// are JSON text ({type: configured | events | graph | recorded | framing | error}) or a
// binary pose frame (session.rs, `encode_pose`). With `--graph` the server's graph drives
// the animator: the page sends parameter changes at its current time and shows the states.

import { Renderer, project } from './gl.js';

const $ = (id) => document.getElementById(id);
const POSE_MAGIC = 0x3150564d; // "MVP1"
const POINTS_MAGIC = 0x3143564d; // "MVC1"
const HEADER_BYTES = 72;
const MAX_PATH_POINTS = 4000;

const state = {
  desc: null,
  playing: false,
  t: 0,
  cycle: 0,
  camera: { target: [0, 0, 0], yaw_deg: 30, pitch_deg: 15, distance: 1, fov_y_deg: 35 },
  bounds: null,
  pose: null,
  posesReceived: 0,
  inFlight: false,
  lastSent: null,
  wanted: 0,
  configured: false,
  fired: [],
  rootPath: [],
  lastError: null,
  framed: 0,
  generation: 0,
  sentGeneration: 0,
  graphStates: null,
  graphValues: null,
  inputsToml: '',
  recorded: 0,
};
window.marionetteView = state;

function showError(message) {
  state.lastError = message;
  const e = $('error');
  e.textContent = message;
  e.hidden = false;
}

function clipFrameRate() {
  const c = state.desc && state.desc.clips[+$('clip').value];
  return c && c.frame_rate_hz ? c.frame_rate_hz : 30;
}

// ---- connection ----

let socket;
const waiting = [];

function send(message) {
  if (socket && socket.readyState === WebSocket.OPEN) socket.send(JSON.stringify(message));
}

function connect() {
  return new Promise((resolve, reject) => {
    socket = new WebSocket(`ws://${location.host}/ws`);
    socket.binaryType = 'arraybuffer';
    socket.onopen = () => resolve();
    socket.onerror = () => reject(new Error('the viewer server is not reachable'));
    socket.onclose = () => {
      showError('connection to the viewer server closed');
      for (const f of waiting.splice(0)) f(); // no pose will come: those waiting see the error
    };
    socket.onmessage = (m) => (typeof m.data === 'string' ? onText(JSON.parse(m.data)) : onPose(m.data));
  });
}

function onText(reply) {
  switch (reply.type) {
    case 'configured':
      state.cycle = reply.cycle_secs;
      state.configured = true;
      state.lastError = null;
      $('scrub').max = String(Math.max(state.cycle, state.desc.graph ? state.t : 0, 1e-3));
      $('error').hidden = true;
      drawMarkers();
      break;
    case 'events':
      for (const e of reply.events) {
        state.fired.push(e);
        const li = document.createElement('li');
        li.textContent = `${e.global_time.toFixed(5)} s  ${e.name} (local ${e.local_time.toFixed(5)} s, pass ${e.pass})`;
        $('events-log').prepend(li);
      }
      break;
    case 'graph':
      state.graphStates = reply.states;
      state.graphValues = reply.values;
      showGraphState();
      break;
    case 'recorded':
      state.inputsToml = reply.inputs_toml;
      state.recorded++;
      $('graph-inputs').textContent = reply.inputs_toml;
      break;
    case 'sprite':
      state.inFlight = false;
      state.pose = { t: reply.t, local: reply.local_secs, progress: -1, sprite: reply, generation: state.sentGeneration, weights: [] };
      state.posesReceived++;
      updateReadout();
      for (const f of waiting.splice(0)) f(); // each re-queues itself until its pose arrives
      break;
    case 'framing':
      state.camera.target = reply.target;
      state.camera.distance = reply.distance;
      state.bounds = { min: reply.min, max: reply.max };
      state.framed++;
      break;
    case 'error':
      showError(reply.message);
      state.inFlight = false;
      for (const f of waiting.splice(0)) f();
      break;
  }
}

function onPose(buf) {
  state.inFlight = false;
  const h = new DataView(buf);
  if (h.getUint32(0, true) === POINTS_MAGIC) {
    const n = h.getUint32(4, true);
    state.pose = {
      t: h.getFloat64(8, true),
      local: h.getFloat64(16, true),
      progress: -1,
      points: new Float32Array(buf, 24, n * 3),
      weights: [],
      generation: state.sentGeneration,
    };
    state.posesReceived++;
    updateReadout();
    for (const f of waiting.splice(0)) f(); // each re-queues itself until its pose arrives
    return;
  }
  if (h.getUint32(0, true) !== POSE_MAGIC) return;
  const p = h.getUint32(4, true);
  const w = h.getUint32(8, true);
  const j = h.getUint32(12, true);
  const c = h.getUint32(68, true);
  const f = new Float32Array(buf, HEADER_BYTES);
  const after = p * 16 + w + j * 16;
  state.pose = {
    t: h.getFloat64(16, true),
    local: h.getFloat64(24, true),
    progress: h.getFloat64(32, true),
    root: Array.from(new Float32Array(buf, 40, 7)),
    palettes: f.subarray(0, p * 16),
    weights: f.subarray(p * 16, p * 16 + w),
    model: f.subarray(p * 16 + w, p * 16 + w + j * 16),
    generation: state.sentGeneration,
    compareModel: c ? f.subarray(after, after + c * 16) : null,
    compareErrors: c ? f.subarray(after + c * 16, after + c * 17) : null,
  };
  state.posesReceived++;
  if ($('root-on').checked) {
    // The path: the root joint (with the accumulated motion applied) on the ground.
    const r = jointPosition(rootWorld(), +$('root-joint').value);
    r[1] = state.bounds ? state.bounds.min[1] : 0;
    const last = state.rootPath[state.rootPath.length - 1];
    if (!last || Math.hypot(last[0] - r[0], last[1] - r[1], last[2] - r[2]) > 1e-6) {
      state.rootPath.push(r);
      if (state.rootPath.length > MAX_PATH_POINTS) state.rootPath.shift();
    }
  }
  updateReadout();
  updateMorphSliders();
  drawErrorCurve();
  for (const f of waiting.splice(0)) f(); // each re-queues itself until its pose arrives
}

function requestPose() {
  if (state.inFlight || !state.configured && state.desc.clips.length) return;
  state.inFlight = true;
  state.lastSent = state.t;
  state.sentGeneration = state.generation;
  send({ op: 'pose', t: state.t });
}

// Whether the pose shown is for the current time and configuration.
function poseCurrent() {
  return state.pose && state.pose.t === state.t && state.pose.generation === state.generation;
}

// Resolves once a pose for the current time has arrived; rejects when the server answers
// with an error instead.
function poseSettled() {
  return new Promise((resolve, reject) => {
    const check = () => {
      if (poseCurrent() && !state.inFlight) resolve();
      else if (state.lastError) reject(new Error(state.lastError));
      else waiting.push(check);
    };
    check();
  });
}
state.settled = poseSettled;

// ---- configuration ----

function configure() {
  if (!state.desc.clips.length) return;
  state.configured = false;
  state.generation++;
  state.rootPath = [];
  state.fired = [];
  $('events-log').textContent = '';
  const config = {
    op: 'configure',
    clip: +$('clip').value,
    rate: +$('rate').value,
    loop: $('loop').value,
  };
  if ($('blend-on').checked) {
    config.blend = { clip: +$('blend-clip').value, weight: +$('blend-weight').value, sync: $('blend-sync').checked };
  }
  if ($('fade-on').checked) {
    config.fade = { clip: +$('blend-clip').value, at_secs: +$('fade-at').value, secs: +$('fade-secs').value, sync: $('fade-sync').checked };
  }
  if ($('root-on').checked) config.root_motion = +$('root-joint').value;
  send(config);
  state.inFlight = false;
}

function frameModel() {
  send({ op: 'frame', yaw_deg: state.camera.yaw_deg, pitch_deg: state.camera.pitch_deg });
}

// ---- time ----

function setTime(t) {
  state.t = Math.max(0, t);
  $('time').value = state.t.toFixed(3);
  if (state.desc.graph) {
    // A graph runs on one clock from spawn: the scrubber spans what has been shown.
    if (state.t > +$('scrub').max) $('scrub').max = String(state.t);
    $('scrub').value = String(state.t);
    return;
  }
  $('scrub').value = String(state.cycle > 0 ? state.t % Math.max(state.cycle, 1e-9) : 0);
}

function setPlaying(on) {
  state.playing = on;
  $('play').textContent = on ? 'pause' : 'play';
}

function updateReadout() {
  const pose = state.pose;
  const clip = state.desc.clips[+$('clip').value];
  if (!pose || !clip) return;
  if (state.desc.graph) {
    // The bottom layer's normalized time; its transition is shown with the states.
    $('readout').textContent = `t ${pose.t.toFixed(3)} s · ${state.desc.graph.machines[0].layer} normalized time ${pose.local.toFixed(3)}`;
    return;
  }
  if (pose.sprite) {
    const name = state.desc.sprite.frame_names[pose.sprite.frame];
    $('readout').textContent = `t ${pose.t.toFixed(3)} s · tag ${pose.local.toFixed(3)} s · step ${pose.sprite.step + 1} / ${clip.frames} · frame ${pose.sprite.frame} '${name}'`;
    $('frame-number').value = String(pose.sprite.step);
    return;
  }
  const rate = clipFrameRate();
  const frame = pose.local * rate;
  const total = clip.frames != null ? clip.frames : Math.round(clip.duration_secs * rate);
  const grid = clip.frame_rate_hz ? `${rate} Hz` : `${rate} Hz, keys off a frame grid`;
  $('readout').textContent = `t ${pose.t.toFixed(3)} s · clip ${pose.local.toFixed(3)} s · frame ${frame.toFixed(2)} / ${total} (${grid})`;
  if (document.activeElement !== $('frame-number')) $('frame-number').value = String(Math.round(frame));
  $('fade-readout').textContent = pose.progress >= 0 ? `cross-fade ${(pose.progress * 100).toFixed(0)} %` : '';
}

// Events (row `markers`) and sync markers (row `sync-markers`) at their global times in one
// cycle of the base clip: rate, reverse and ping-pong's two legs.
function drawMarkers() {
  $('markers').textContent = '';
  $('sync-markers').textContent = '';
  const clip = state.desc.clips[+$('clip').value];
  if (!clip || !state.cycle || state.desc.graph) return;
  const rate = Math.abs(+$('rate').value) || 1;
  const reverse = +$('rate').value < 0;
  const legs = $('loop').value === 'pingpong' ? 2 : 1;
  const place = (items, box, className, what) => {
    for (const e of items) {
      for (let leg = 0; leg < legs; leg++) {
        const backwards = reverse !== (leg === 1);
        const local = backwards ? clip.duration_secs - e.time_secs : e.time_secs;
        const t = (leg * clip.duration_secs + local) / rate;
        if (t < 0 || t > state.cycle + 1e-9) continue;
        const m = document.createElement('div');
        m.className = className;
        m.dataset.name = e.name;
        m.dataset.localTime = String(e.time_secs);
        m.dataset.globalTime = String(t);
        m.style.left = `${(100 * t) / state.cycle}%`;
        m.title = `${what} ${e.name} at ${t.toFixed(3)} s (clip ${e.time_secs} s)`;
        const label = document.createElement('span');
        label.textContent = e.name;
        m.append(label);
        box.append(m);
      }
    }
  };
  place(clip.events, $('markers'), 'marker', 'event');
  place(clip.markers || [], $('sync-markers'), 'sync-marker', 'sync marker');
}

// ---- the graph's parameters and states ----

function sendParam(name, value) {
  send({ op: 'param', name, value, t: state.t });
  state.generation++; // the pose at this time changes
}

function buildGraphControls() {
  const g = state.desc.graph;
  $('graph-section').hidden = false;
  for (const id of ['clip-pick', 'clip-playback', 'second-section']) $(id).hidden = true;
  $('frame-number').parentElement.hidden = true; // frames are a clip's; the graph has none
  $('graph-info').textContent = `${g.file}${g.inputs_file ? ` with ${g.inputs_file}` : ''}: parameters change at the time shown; later inputs are dropped`;
  const box = $('graph-params');
  for (const p of g.params) {
    const label = document.createElement('label');
    label.dataset.param = p.name;
    if (p.kind === 'float') {
      const input = document.createElement('input');
      Object.assign(input, { type: 'range', min: p.min, max: p.max, step: (p.max - p.min) / 300, value: p.default });
      input.id = `param-${p.name}`;
      const out = document.createElement('output');
      out.textContent = p.default.toFixed(2);
      input.addEventListener('input', () => {
        out.textContent = (+input.value).toFixed(2);
        sendParam(p.name, +input.value);
      });
      label.append(`${p.name} `, input, ' ', out);
    } else if (p.kind === 'bool') {
      const input = document.createElement('input');
      Object.assign(input, { type: 'checkbox', checked: p.default !== 0 });
      input.id = `param-${p.name}`;
      input.addEventListener('change', () => sendParam(p.name, input.checked));
      label.append(input, ` ${p.name}`);
    } else {
      const button = document.createElement('button');
      button.id = `param-${p.name}`;
      button.textContent = p.name;
      button.title = `fire the trigger '${p.name}'`;
      button.addEventListener('click', () => sendParam(p.name, true));
      label.append(button);
    }
    box.append(label);
  }
  g.machines.forEach((m, i) => {
    const row = document.createElement('div');
    row.className = 'graph-state';
    row.id = `graph-state-${i}`;
    $('graph-states').append(row);
  });
}

// Each layer's state (and the transition in flight with its progress); the parameters'
// current values (the inputs file may move them) unless the user holds the control.
function showGraphState() {
  state.graphStates.forEach((s, i) => {
    const row = $(`graph-state-${i}`);
    if (!row) return;
    row.dataset.layer = s.layer;
    row.dataset.state = s.state;
    row.dataset.to = s.to == null ? '' : s.to;
    row.dataset.progress = s.progress == null ? '' : String(s.progress);
    row.textContent = s.to == null ? `${s.layer}: ${s.state}` : `${s.layer}: ${s.state} → ${s.to} ${(s.progress * 100).toFixed(0)} %`;
    if (s.to != null) {
      const bar = document.createElement('span');
      bar.className = 'bar';
      bar.style.width = `${Math.round(60 * s.progress)}px`;
      row.append(bar);
    }
  });
  state.desc.graph.params.forEach((p, i) => {
    const input = $(`param-${p.name}`);
    if (!input || document.activeElement === input || p.kind === 'trigger') return;
    const v = state.graphValues[i];
    if (p.kind === 'bool') input.checked = v !== 0;
    else if (+input.value !== v) {
      input.value = String(v);
      input.nextElementSibling.textContent = v.toFixed(2);
    }
  });
}

// ---- morph sliders ----

function buildMorphSliders() {
  const box = $('morphs');
  for (const slot of state.desc.morphs) {
    const h = document.createElement('div');
    h.textContent = slot.label;
    box.append(h);
    for (let i = 0; i < slot.count; i++) {
      const label = document.createElement('label');
      const input = document.createElement('input');
      Object.assign(input, { type: 'range', min: 0, max: 1, step: 0.01, value: 0 });
      input.dataset.index = String(slot.offset + i);
      input.className = 'morph';
      label.append(`weight ${i} `, input);
      box.append(label);
    }
  }
  $('morph-section').hidden = state.desc.morphs.length === 0;
}

function updateMorphSliders() {
  if ($('morph-override').checked) return;
  for (const input of document.querySelectorAll('input.morph')) {
    input.value = String(state.pose.weights[+input.dataset.index] || 0);
  }
}

function displayedWeights() {
  if (!$('morph-override').checked) return state.pose.weights;
  const w = Float32Array.from(state.pose.weights);
  for (const input of document.querySelectorAll('input.morph')) w[+input.dataset.index] = +input.value;
  return w;
}

// ---- the compressed clip's error ----

function drawErrorCurve() {
  const cmp = state.desc.compare;
  if (!cmp) return;
  const canvas = $('error-curve');
  const g = canvas.getContext('2d');
  const { width, height } = canvas;
  const peak = Math.max(cmp.threshold_cm, ...cmp.curve_max_cm) * 1.1;
  const duration = cmp.curve_times[cmp.curve_times.length - 1] || 1;
  const x = (t) => (t / duration) * (width - 1);
  const y = (e) => height - 1 - (e / peak) * (height - 12);
  g.clearRect(0, 0, width, height);
  g.strokeStyle = '#a04040';
  g.beginPath();
  g.moveTo(0, y(cmp.threshold_cm));
  g.lineTo(width, y(cmp.threshold_cm));
  g.stroke();
  g.strokeStyle = '#40c0ff';
  g.beginPath();
  cmp.curve_times.forEach((t, i) => (i ? g.lineTo(x(t), y(cmp.curve_max_cm[i])) : g.moveTo(x(t), y(cmp.curve_max_cm[i]))));
  g.stroke();
  g.fillStyle = '#9aa2b1';
  g.fillText(`${peak.toFixed(4)} cm`, 2, 10);
  const pose = state.pose;
  if (pose && pose.compareErrors) {
    g.strokeStyle = '#ffcf40';
    g.beginPath();
    g.moveTo(x(pose.local), 0);
    g.lineTo(x(pose.local), height);
    g.stroke();
    let worst = 0;
    pose.compareErrors.forEach((e, jj) => {
      if (e > pose.compareErrors[worst]) worst = jj;
    });
    const name = state.desc.joints[worst] ? state.desc.joints[worst].name : `joint ${worst}`;
    $('compare-readout').textContent = `at ${pose.local.toFixed(3)} s: largest ${pose.compareErrors[worst].toFixed(5)} cm (${name})`;
  } else {
    $('compare-readout').textContent = `play clip '${state.desc.clips[cmp.clip].name}' alone (no blend, fade or root motion) to compare`;
  }
}

// ---- sprite sheets: the frame the core's sprite clip shows, scaled by whole pixels ----

let spriteImage = null;

function drawSprite(sprite) {
  const canvas = $('sprite-canvas');
  const g = canvas.getContext('2d');
  g.imageSmoothingEnabled = false;
  g.fillStyle = '#272c35';
  g.fillRect(0, 0, canvas.width, canvas.height);
  if (!spriteImage) return;
  const [x, y, w, h] = sprite.rect;
  const scale = Math.max(1, Math.floor(Math.min((canvas.width * 0.9) / w, (canvas.height * 0.9) / h)));
  const dw = w * scale;
  const dh = h * scale;
  g.drawImage(spriteImage, x, y, w, h, Math.floor((canvas.width - dw) / 2), Math.floor((canvas.height - dh) / 2), dw, dh);
}

// ---- drawing ----

function rootWorld() {
  if (!$('root-on').checked || !state.pose) return new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
  const [tx, ty, tz, x, y, z, w] = state.pose.root;
  return new Float32Array([
    1 - 2 * (y * y + z * z), 2 * (x * y + z * w), 2 * (x * z - y * w), 0,
    2 * (x * y - z * w), 1 - 2 * (x * x + z * z), 2 * (y * z + x * w), 0,
    2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y), 0,
    tx, ty, tz, 1,
  ]);
}

function jointPosition(world, j) {
  const m = state.pose.model;
  const p = [m[j * 16 + 12], m[j * 16 + 13], m[j * 16 + 14]];
  return [0, 1, 2].map((r) => world[r] * p[0] + world[4 + r] * p[1] + world[8 + r] * p[2] + world[12 + r]);
}

function overlay(world) {
  const lines = [];
  const onTop = [];
  const points = [];
  if ($('grid').checked && state.bounds) {
    const { min, max } = state.bounds;
    const c = [0, 1, 2].map((i) => (min[i] + max[i]) / 2);
    const half = Math.max(Math.hypot(max[0] - min[0], max[1] - min[1], max[2] - min[2]) * 0.75, 1e-3);
    const y = min[1];
    const cells = 10;
    const col = [0.35, 0.35, 0.38, 1];
    for (let i = 0; i <= cells; i++) {
      const f = -half + (2 * half * i) / cells;
      lines.push(c[0] + f, y, c[2] - half, ...col, c[0] + f, y, c[2] + half, ...col);
      lines.push(c[0] - half, y, c[2] + f, ...col, c[0] + half, y, c[2] + f, ...col);
    }
  }
  const skeleton = $('skeleton').checked || state.desc.draws.length === 0;
  if (skeleton && state.pose) {
    for (const [child, parent] of state.desc.bones) {
      onTop.push(...jointPosition(world, parent), 1, 0.85, 0.1, 1, ...jointPosition(world, child), 1, 0.85, 0.1, 1);
    }
    const drawn = new Set(state.desc.bones.flat());
    if (!drawn.size) state.desc.joints.forEach((_, j) => drawn.add(j));
    for (const j of drawn) points.push(...jointPosition(world, j), 1, 0.2, 0.1, 1);
  }
  if (state.pose && state.pose.compareModel) {
    // The compressed clip's skeleton over the source's, joints coloured by their error:
    // green within the bound, through yellow to red at four times it.
    const m = state.pose.compareModel;
    const at = (jj) => {
      const q = [m[jj * 16 + 12], m[jj * 16 + 13], m[jj * 16 + 14]];
      return [0, 1, 2].map((r) => world[r] * q[0] + world[4 + r] * q[1] + world[8 + r] * q[2] + world[12 + r]);
    };
    const bound = state.desc.compare.threshold_cm;
    for (const [child, parent] of state.desc.bones) {
      onTop.push(...at(parent), 0.1, 0.8, 1, 1, ...at(child), 0.1, 0.8, 1, 1);
    }
    const drawn = new Set(state.desc.bones.flat());
    if (!drawn.size) state.desc.joints.forEach((_, jj) => drawn.add(jj));
    for (const jj of drawn) {
      const x = Math.min(1, Math.max(0, (state.pose.compareErrors[jj] / bound - 1) / 3));
      points.push(...at(jj), Math.min(1, 2 * x), Math.min(1, 2 * (1 - x)), 0.1, 1);
    }
  }
  if ($('root-on').checked && state.rootPath.length > 1) {
    for (let i = 1; i < state.rootPath.length; i++) {
      onTop.push(...state.rootPath[i - 1], 0.2, 0.9, 1, 1, ...state.rootPath[i], 0.2, 0.9, 1, 1);
    }
  }
  return { lines, onTop, points };
}

let renderer;
let lastFrameMs = null;
let fpsFrames = 0;
let fpsStart = 0;
let viewProj = null;

function tick(nowMs) {
  if (lastFrameMs != null && state.playing) {
    const dt = (nowMs - lastFrameMs) / 1000;
    setTime(state.t + dt);
  }
  lastFrameMs = nowMs;
  if (!poseCurrent()) requestPose();
  if (state.pose && state.pose.sprite) {
    drawSprite(state.pose.sprite);
  } else if (state.pose && state.pose.points && renderer) {
    const p = state.pose.points;
    const points = [];
    for (let i = 0; i < p.length; i += 3) points.push(p[i], p[i + 1], p[i + 2], 0.75, 0.78, 0.85, 1);
    const o = overlay(new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]));
    renderer.pointSize = 3;
    viewProj = renderer.draw(state.camera, new Float32Array(16), o.lines, [], points);
  } else if (state.pose && renderer) {
    renderer.modelMatrices = state.pose.model;
    renderer.setPose(state.pose.palettes, displayedWeights());
    const world = rootWorld();
    const o = overlay(world);
    // With root motion the camera follows the character (its framed target moves with it).
    const t = state.camera.target;
    const target = [0, 1, 2].map((r) => world[r] * t[0] + world[4 + r] * t[1] + world[8 + r] * t[2] + world[12 + r]);
    viewProj = renderer.draw({ ...state.camera, target }, world, o.lines, o.onTop, o.points);
  }
  fpsFrames++;
  if (nowMs - fpsStart > 1000) {
    $('fps').textContent = `${((fpsFrames * 1000) / (nowMs - fpsStart)).toFixed(0)} fps`;
    fpsFrames = 0;
    fpsStart = nowMs;
  }
  requestAnimationFrame(tick);
}

// ---- input ----

function wireControls() {
  const reconfigure = () => {
    configure();
    drawMarkers();
  };
  for (const id of ['clip', 'loop', 'blend-on', 'blend-clip', 'blend-sync', 'fade-on', 'fade-at', 'fade-secs', 'fade-sync', 'root-on', 'root-joint']) {
    $(id).addEventListener('change', reconfigure);
  }
  $('rate').addEventListener('change', reconfigure);
  $('blend-weight').addEventListener('input', () => {
    $('blend-weight-out').textContent = (+$('blend-weight').value).toFixed(2);
    if ($('blend-on').checked) configure();
  });
  $('reverse').addEventListener('click', () => {
    $('rate').value = String(-+$('rate').value);
    reconfigure();
  });
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  const step = (n) => {
    setPlaying(false);
    setTime(state.t + n / clipFrameRate());
  };
  $('step').addEventListener('click', () => step(1));
  $('step-back').addEventListener('click', () => step(-1));
  $('scrub').addEventListener('input', () => {
    setPlaying(false);
    setTime(+$('scrub').value);
  });
  $('time').addEventListener('change', () => {
    setPlaying(false);
    setTime(+$('time').value);
  });
  $('frame-number').addEventListener('change', () => {
    setPlaying(false);
    setTime(+$('frame-number').value / clipFrameRate());
  });
  $('frame').addEventListener('click', frameModel);
  document.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'INPUT' || e.target.tagName === 'SELECT') return;
    if (e.key === ' ') setPlaying(!state.playing);
    else if (e.key === 'f') frameModel();
    else if (e.key === 'ArrowRight') step(1);
    else if (e.key === 'ArrowLeft') step(-1);
    else return;
    e.preventDefault();
  });
  const canvas = $('canvas');
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => {
    drag = { x: e.clientX, y: e.clientY };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointerup', () => (drag = null));
  canvas.addEventListener('pointermove', (e) => {
    if (drag) {
      state.camera.yaw_deg -= (e.clientX - drag.x) * 0.4;
      state.camera.pitch_deg = Math.max(-89, Math.min(89, state.camera.pitch_deg + (e.clientY - drag.y) * 0.4));
      drag = { x: e.clientX, y: e.clientY };
    }
    hover(e);
  });
  canvas.addEventListener('wheel', (e) => {
    e.preventDefault();
    state.camera.distance *= Math.pow(1.1, Math.sign(e.deltaY));
  }, { passive: false });
}

// Joint names on hover: the nearest drawn joint within 10 px.
function hover(e) {
  const tip = $('tooltip');
  tip.hidden = true;
  if (!viewProj || !state.pose || !($('skeleton').checked || state.desc.draws.length === 0)) return;
  const canvas = $('canvas');
  const r = canvas.getBoundingClientRect();
  const x = e.clientX - r.left;
  const y = e.clientY - r.top;
  const world = rootWorld();
  let best = null;
  state.desc.joints.forEach((joint, j) => {
    const s = project(viewProj, jointPosition(world, j), canvas.width, canvas.height);
    if (!s) return;
    const d = Math.hypot(s[0] - x, s[1] - y);
    const error = state.pose.compareErrors ? ` · ${state.pose.compareErrors[j].toFixed(5)} cm` : '';
    if (d < 10 && (!best || d < best.d)) best = { d, name: (joint.name || `joint ${j}`) + error, s };
  });
  if (best) {
    tip.textContent = best.name;
    tip.style.left = `${best.s[0] + 8}px`;
    tip.style.top = `${best.s[1] - 8}px`;
    tip.hidden = false;
  }
}

// ---- start ----

async function main() {
  const params = new URLSearchParams(location.search);
  const size = /^(\d+)x(\d+)$/.exec(params.get('size') || '');
  if (size) {
    $('canvas').width = +size[1];
    $('canvas').height = +size[2];
  }
  const desc = await (await fetch('/api/asset')).json();
  state.desc = desc;
  $('file').textContent = desc.file;
  $('format').textContent = desc.format;
  if (desc.error) {
    showError(desc.error);
    state.ready = true;
    return;
  }
  for (const w of desc.warnings) {
    const li = document.createElement('li');
    li.textContent = w;
    $('warnings').append(li);
  }
  desc.clips.forEach((c, i) => {
    for (const id of ['clip', 'blend-clip']) {
      const o = document.createElement('option');
      o.value = String(i);
      o.textContent = c.name;
      $(id).append(o);
    }
  });
  if (desc.clips.length > 1) $('blend-clip').value = '1';
  desc.joints.forEach((j, i) => {
    const o = document.createElement('option');
    o.value = String(i);
    o.textContent = j.name || `joint ${i}`;
    $('root-joint').append(o);
  });
  buildMorphSliders();
  if (desc.graph) buildGraphControls();
  if (desc.compare) {
    const cmp = desc.compare;
    $('compare-section').hidden = false;
    const max = Math.max(...cmp.curve_max_cm);
    $('compare-info').textContent = `${cmp.file}: clip '${desc.clips[cmp.clip].name}', bound ${cmp.threshold_cm} cm (shell ${cmp.shell_cm} cm); largest ${max.toFixed(5)} cm over ${cmp.curve_times.length} times, ${cmp.recorded_max_cm.toFixed(5)} cm recorded`;
    $('clip').value = String(cmp.clip);
  }
  const geometry = await (await fetch('/api/geometry')).arrayBuffer();
  const images = [];
  const wanted = desc.sprite ? [0] : desc.draws.map((d) => d.image).filter((i) => i != null);
  for (const index of new Set(wanted)) {
    try {
      const blob = await (await fetch(`/api/image/${index}`)).blob();
      images.push([index, await createImageBitmap(blob, { colorSpaceConversion: 'none', premultiplyAlpha: 'none' })]);
    } catch (e) {
      const li = document.createElement('li');
      li.textContent = `image ${index}: ${e.message}; base colour used`;
      $('warnings').append(li);
    }
  }
  if (desc.sprite) {
    $('canvas').hidden = true;
    $('sprite-canvas').hidden = false;
    $('sprite-canvas').width = $('canvas').width;
    $('sprite-canvas').height = $('canvas').height;
    spriteImage = images.length ? images[0][1] : null;
  } else {
    renderer = new Renderer($('canvas'));
    renderer.setAsset(desc, geometry, images);
  }
  await connect();
  wireControls();
  configure();
  requestAnimationFrame(tick);
  await poseSettled();
  if (!desc.sprite) frameModel();
  state.ready = true;
}

main().catch((e) => showError(e.message));
