// The replay page of `sim-harness view`: decodes the embedded recordings and draws them
// with hand-written WebGL 2 (no library, no network). See sim-harness/src/view.rs for the
// data format.
'use strict';
(function () {
  const $ = (id) => document.getElementById(id);
  const D = JSON.parse($('viewer-data').textContent);
  const POS_UNIT = D.pos_unit_m, ANG_UNIT = D.ang_unit_rad;
  const REASONS = {
    torso_low: 'fell (torso too low)', torso_tilt: 'fell (torso tilted)',
    lateral_deviation: 'lost the path (sideways)', heading_deviation: 'lost the path (heading)',
    unstable: 'simulation unstable',
  };
  const DEG = 180 / Math.PI;

  // ---------- data ----------
  function bytesOf(b64) {
    const bin = atob(b64);
    const u = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) u[i] = bin.charCodeAt(i);
    return u;
  }

  function decode(m) {
    const u = bytesOf(m.data), dv = new DataView(u.buffer), lay = m.layout;
    const N = m.frames, L = m.links.length, J = m.joints.length;
    const t = new Float32Array(N);
    for (let i = 0; i < N; i++) t[i] = dv.getFloat32(lay.t + 4 * i, true);
    const pos = new Float32Array(N * L * 3);
    for (let k = 0; k < pos.length; k++) pos[k] = dv.getInt32(lay.pos + 4 * k, true) * POS_UNIT;
    const quat = new Float32Array(N * L * 4);
    for (let k = 0; k < quat.length; k++) quat[k] = dv.getInt16(lay.quat + 2 * k, true) / 32767;
    const ang = new Float32Array(N * 3 * J);
    for (let k = 0; k < ang.length; k++) ang[k] = dv.getInt16(lay.ang + 2 * k, true) * ANG_UNIT;
    const tr = {
      m, N, L, J, t, pos, quat, ang,
      contact: u.subarray(lay.contact, lay.contact + N * lay.contact_bytes), cb: lay.contact_bytes,
      t0: t[0], t1: t[N - 1],
    };
    tr.runStart = m.run_start_s != null ? m.run_start_s : tr.t0;
    tr.endT = m.end_s != null ? m.end_s : tr.t1;
    tr.aborted = m.metrics && m.metrics.aborted ? m.metrics.aborted : null;
    tr.abortT = tr.aborted ? tr.runStart + m.metrics.survived_s : null;
    tr.feet0 = feetCentre(tr, tr.runStart);
    return tr;
  }

  // Index i of the last frame with t[i] <= T, and the fraction towards i + 1.
  function locate(tr, T) {
    const t = tr.t;
    if (T <= t[0]) return [0, 0];
    if (T >= t[tr.N - 1]) return [tr.N - 1, 0];
    let lo = 0, hi = tr.N - 1;
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (t[mid] <= T) lo = mid; else hi = mid; }
    return [lo, (T - t[lo]) / Math.max(t[lo + 1] - t[lo], 1e-9)];
  }

  // Link l's pose at T, interpolated: position lerp, quaternion nlerp.
  function pose(tr, T, l, out) {
    const [i, a] = locate(tr, T);
    const j = Math.min(i + 1, tr.N - 1), L = tr.L;
    const p = tr.pos, q = tr.quat;
    for (let c = 0; c < 3; c++) {
      out[c] = p[(i * L + l) * 3 + c] * (1 - a) + p[(j * L + l) * 3 + c] * a;
    }
    let dot = 0;
    for (let c = 0; c < 4; c++) dot += q[(i * L + l) * 4 + c] * q[(j * L + l) * 4 + c];
    const s = dot < 0 ? -1 : 1;
    let n = 0;
    for (let c = 0; c < 4; c++) {
      out[3 + c] = q[(i * L + l) * 4 + c] * (1 - a) + s * q[(j * L + l) * 4 + c] * a;
      n += out[3 + c] * out[3 + c];
    }
    n = Math.sqrt(n) || 1;
    for (let c = 0; c < 4; c++) out[3 + c] /= n;
    return out;
  }

  function nearest(tr, T) {
    const [i, a] = locate(tr, T);
    return a > 0.5 ? Math.min(i + 1, tr.N - 1) : i;
  }

  function inContact(tr, i, l) {
    return (tr.contact[i * tr.cb + (l >> 3)] >> (l & 7)) & 1;
  }

  function angle(tr, i, series, j) { return tr.ang[(i * 3 + series) * tr.J + j]; }

  function feetCentre(tr, T) {
    const r = pose(tr, T, tr.m.feet[0], new Float32Array(7));
    const l = pose(tr, T, tr.m.feet[1], new Float32Array(7));
    return [(r[0] + l[0]) / 2, (r[1] + l[1]) / 2];
  }
  function tiltOf(q) { return Math.acos(Math.min(1, Math.max(-1, 1 - 2 * (q[0] * q[0] + q[1] * q[1])))); }
  function headingOf(q) {
    const [x, y, z, w] = q;
    return Math.atan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z));
  }

  const tracks = D.tracks.map(decode);
  const main = tracks[0], ghost = tracks[1] || null;
  const tMin = main.t0;
  const tMax = Math.max(...tracks.map((t) => t.t1));

  // ---------- matrices (column-major) ----------
  function mul(a, b) {
    const o = new Float32Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
    return o;
  }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), o = new Float32Array(16);
    o[0] = f / aspect; o[5] = f; o[10] = (far + near) / (near - far); o[11] = -1;
    o[14] = 2 * far * near / (near - far);
    return o;
  }
  function sub3(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross3(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm3(a) { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }
  function dot3(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function lookAt(eye, at, up) {
    const z = norm3(sub3(eye, at)), x = norm3(cross3(up, z)), y = cross3(z, x);
    return new Float32Array([x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
      -dot3(x, eye), -dot3(y, eye), -dot3(z, eye), 1]);
  }
  function rotOf(q) {
    const [x, y, z, w] = q;
    return [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y),
      2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x),
      2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)];
  }
  // The model matrix of a box [cx, cy, cz, hx, hy, hz] of a link at pose p (xyz + quaternion).
  function boxModel(p, b) {
    const R = rotOf([p[3], p[4], p[5], p[6]]);
    const o = new Float32Array(16);
    for (let c = 0; c < 3; c++) for (let r = 0; r < 3; r++) o[c * 4 + r] = R[c * 3 + r] * b[3 + c];
    for (let r = 0; r < 3; r++) o[12 + r] = p[r] + R[r] * b[0] + R[3 + r] * b[1] + R[6 + r] * b[2];
    o[15] = 1;
    return { model: o, normal: new Float32Array(R) };
  }
  // Projects straight down onto z = h: the planar shadow of a model matrix.
  function flatten(m, h) {
    const o = new Float32Array(m);
    o[2] = 0; o[6] = 0; o[10] = 0; o[14] = h;
    return o;
  }

  // ---------- WebGL ----------
  const canvas = $('view');
  const gl = canvas.getContext('webgl2', { antialias: true, stencil: true, preserveDrawingBuffer: true });
  if (!gl) { $('nogl').style.display = 'flex'; }

  const MESH_VS = `#version 300 es
  in vec3 aPos; in vec3 aNor;
  uniform mat4 uVP, uModel; uniform mat3 uNorM;
  out vec3 vNor; out vec3 vWorld;
  void main() { vec4 w = uModel * vec4(aPos, 1.0); vWorld = w.xyz; vNor = uNorM * aNor;
    gl_Position = uVP * w; }`;
  const MESH_FS = `#version 300 es
  precision highp float;
  in vec3 vNor; in vec3 vWorld;
  uniform vec4 uColour; uniform vec3 uEye; uniform float uLit; uniform vec3 uFog; uniform vec2 uFogRange;
  out vec4 o;
  void main() {
    vec3 n = normalize(vNor);
    vec3 l1 = normalize(vec3(0.35, -0.55, 0.9)), l2 = normalize(vec3(-0.7, 0.6, 0.25));
    float d = max(dot(n, l1), 0.0) * 0.8 + max(dot(n, l2), 0.0) * 0.3;
    vec3 v = normalize(uEye - vWorld);
    float sp = pow(max(dot(n, normalize(l1 + v)), 0.0), 40.0) * 0.3;
    vec3 c = mix(uColour.rgb, uColour.rgb * (0.38 + 0.72 * d) + sp, uLit);
    float f = clamp((length(uEye - vWorld) - uFogRange.x) / (uFogRange.y - uFogRange.x), 0.0, 1.0);
    o = vec4(mix(c, uFog, f * f), uColour.a);
  }`;
  const FLOOR_VS = `#version 300 es
  in vec3 aPos; uniform mat4 uVP; uniform vec2 uCentre; out vec3 vWorld;
  void main() { vWorld = vec3(aPos.xy * 30.0 + uCentre, 0.0); gl_Position = uVP * vec4(vWorld, 1.0); }`;
  const FLOOR_FS = `#version 300 es
  precision highp float;
  in vec3 vWorld; uniform vec3 uEye; uniform vec3 uFog; uniform vec2 uFogRange; uniform float uEdge;
  out vec4 o;
  // Coverage of lines at the integers of p, half width w (in p's units), antialiased.
  float lines(vec2 p, float w) {
    vec2 fw = fwidth(p), d = abs(fract(p - 0.5) - 0.5);
    vec2 a = 1.0 - smoothstep(vec2(w), vec2(w) + fw * 1.2, d);
    a *= clamp(1.0 - (fw - 0.08) * 4.0, 0.0, 1.0);
    return max(a.x, a.y);
  }
  float band(float x, float c, float w) {
    float fw = fwidth(x);
    return 1.0 - smoothstep(w, w + fw * 1.2, abs(x - c));
  }
  void main() {
    vec2 p = vWorld.xy;
    vec3 c = vec3(0.925, 0.918, 0.894);
    if (abs(p.y) < uEdge) c = vec3(0.955, 0.95, 0.93);
    c = mix(c, vec3(0.80, 0.80, 0.78), lines(p * 10.0, 0.015));
    c = mix(c, vec3(0.55, 0.56, 0.57), lines(p, 0.004));
    c = mix(c, vec3(0.93, 0.66, 0.05), max(band(p.y, uEdge, 0.008), band(p.y, -uEdge, 0.008)));
    c = mix(c, vec3(0.12, 0.13, 0.15), band(p.x, 0.0, 0.006) * step(abs(p.y), uEdge));
    // Walking direction: green chevrons every 0.5 m inside both path edges.
    float u = fract(p.x * 2.0), yy = abs(abs(p.y) - (uEdge - 0.07));
    float chev = step(abs(u - 0.5 + yy * 3.0), 0.05) * step(yy, 0.04) * step(abs(p.y), uEdge);
    c = mix(c, vec3(0.10, 0.58, 0.30), chev);
    float f = clamp((length(uEye - vWorld) - uFogRange.x) / (uFogRange.y - uFogRange.x), 0.0, 1.0);
    o = vec4(mix(c, uFog, f * f), 1.0);
  }`;

  function program(vs, fs) {
    const p = gl.createProgram();
    for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      gl.attachShader(p, s);
    }
    gl.bindAttribLocation(p, 0, 'aPos');
    gl.bindAttribLocation(p, 1, 'aNor');
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    const u = {};
    const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < n; i++) {
      const name = gl.getActiveUniform(p, i).name;
      u[name] = gl.getUniformLocation(p, name);
    }
    return { p, u };
  }

  // A mesh of triangles from interleaved [x y z nx ny nz] vertices.
  function mesh(verts, mode) {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const buf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(verts), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 24, 0);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 24, 12);
    gl.bindVertexArray(null);
    return { vao, buf, count: verts.length / 6, mode: mode === undefined ? gl.TRIANGLES : mode };
  }
  function cubeVerts() {
    const v = [];
    const faces = [[0, 1], [0, -1], [1, 1], [1, -1], [2, 1], [2, -1]];
    for (const [ax, s] of faces) {
      const u = (ax + 1) % 3, w = (ax + 2) % 3;
      const corner = (a, b) => { const p = [0, 0, 0]; p[ax] = s; p[u] = a; p[w] = b; return p; };
      const n = [0, 0, 0]; n[ax] = s;
      let quad = [corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)];
      if (s < 0) quad = quad.reverse();
      for (const k of [0, 1, 2, 0, 2, 3]) v.push(...quad[k], ...n);
    }
    return v;
  }
  function pyramidVerts() {
    // Base square at x = 0 (y, z in [-1, 1]), apex at x = 1.
    const b = [[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1]], apex = [1, 0, 0], v = [];
    for (let i = 0; i < 4; i++) {
      const a = b[i], c = b[(i + 1) % 4];
      const n = norm3(cross3(sub3(c, a), sub3(apex, a)));
      v.push(...a, ...n, ...c, ...n, ...apex, ...n);
    }
    for (const k of [0, 2, 1, 0, 3, 2]) v.push(...b[k], -1, 0, 0);
    return v;
  }

  let meshProg, floorProg, cube, pyramid, floorQuad, ribbons = [];
  if (gl) {
    meshProg = program(MESH_VS, MESH_FS);
    floorProg = program(FLOOR_VS, FLOOR_FS);
    cube = mesh(cubeVerts());
    pyramid = mesh(pyramidVerts());
    floorQuad = mesh([-1, -1, 0, 0, 0, 1, 1, -1, 0, 0, 0, 1, 1, 1, 0, 0, 0, 1,
      -1, -1, 0, 0, 0, 1, 1, 1, 0, 0, 0, 1, -1, 1, 0, 0, 0, 1]);
    // The torso's trace on the floor: a ribbon, 8 mm wide, one vertex pair per frame.
    ribbons = tracks.map((tr) => {
      const v = [], w = 0.004, l = tr.m.torso;
      for (let i = 0; i < tr.N; i++) {
        const a = Math.max(0, i - 1), b = Math.min(tr.N - 1, i + 1);
        const x = tr.pos[(i * tr.L + l) * 3], y = tr.pos[(i * tr.L + l) * 3 + 1];
        let dx = tr.pos[(b * tr.L + l) * 3] - tr.pos[(a * tr.L + l) * 3];
        let dy = tr.pos[(b * tr.L + l) * 3 + 1] - tr.pos[(a * tr.L + l) * 3 + 1];
        const n = Math.hypot(dx, dy);
        if (n < 1e-9) { dx = 1; dy = 0; } else { dx /= n; dy /= n; }
        v.push(x - dy * w, y + dx * w, 0.0012, 0, 0, 1, x + dy * w, y - dx * w, 0.0012, 0, 0, 1);
      }
      return mesh(v, gl.TRIANGLE_STRIP);
    });
  }

  // ---------- state ----------
  const st = {
    T: tMin, playing: false, speed: 1, cam: 'follow', yaw: -65 * Math.PI / 180,
    pitch: 18 * Math.PI / 180, zoom: 1, joint: 0, showGhost: true, showTrace: true, window: 6,
  };
  const CAMS = {
    side: [-Math.PI / 2, 0.10, 1.25], front: [0, 0.10, 1.25], top: [-Math.PI / 2, 1.50, 1.5],
    follow: [-60 * Math.PI / 180, 0.36, 1.6],
  };
  let orbitDist = 1.35;

  // Torso position averaged over ±0.5 s: a steady camera target, a function of T only.
  function target(T) {
    let x = 0, y = 0, h = 0;
    const p = new Float32Array(7);
    for (let k = -5; k <= 5; k++) {
      pose(main, Math.min(Math.max(T + k * 0.1, main.t0), main.t1), main.m.torso, p);
      x += p[0]; y += p[1]; h += headingOf([p[3], p[4], p[5], p[6]]);
    }
    return [x / 11, y / 11, 0.17, h / 11];
  }

  function camera(T, aspect) {
    const [tx, ty, tz, heading] = target(T);
    let yaw, pitch, dist;
    if (st.cam === 'orbit') { yaw = st.yaw; pitch = st.pitch; dist = orbitDist; } else {
      [yaw, pitch, dist] = CAMS[st.cam];
      if (st.cam === 'follow') yaw += heading;
    }
    dist *= st.zoom;
    const eye = [tx + dist * Math.cos(pitch) * Math.cos(yaw), ty + dist * Math.cos(pitch) * Math.sin(yaw),
      tz + dist * Math.sin(pitch)];
    const view = lookAt(eye, [tx, ty, tz], [0, 0, 1]);
    return { eye, vp: mul(perspective(35 * Math.PI / 180, aspect, 0.02, 80), view), yaw, pitch, dist };
  }

  const FOG = [0.86, 0.89, 0.93];
  const CONTACT = [0.12, 0.80, 0.35];
  const PUSH = [1.0, 0.45, 0.0];

  function drawMesh(m, model, normal, colour, lit) {
    gl.uniformMatrix4fv(meshProg.u.uModel, false, model);
    gl.uniformMatrix3fv(meshProg.u.uNorM, false, normal);
    gl.uniform4fv(meshProg.u.uColour, colour);
    gl.uniform1f(meshProg.u.uLit, lit);
    gl.bindVertexArray(m.vao);
    gl.drawArrays(m.mode, 0, m.count);
  }
  const I3 = new Float32Array([1, 0, 0, 0, 1, 0, 0, 0, 1]);
  const I4 = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

  // An arrow from a to b (world), shaft half width w.
  function drawArrow(a, b, w, colour) {
    const d = sub3(b, a), len = Math.hypot(d[0], d[1], d[2]);
    if (len < 1e-6) return;
    const x = norm3(d);
    let y = cross3([0, 0, 1], x);
    if (Math.hypot(...y) < 1e-6) y = [0, 1, 0];
    y = norm3(y);
    const z = cross3(x, y);
    const head = Math.min(len * 0.45, 8 * w), shaft = len - head;
    const basis = (sx, sy, sz, o) => new Float32Array([x[0] * sx, x[1] * sx, x[2] * sx, 0,
      y[0] * sy, y[1] * sy, y[2] * sy, 0, z[0] * sz, z[1] * sz, z[2] * sz, 0, o[0], o[1], o[2], 1]);
    const nm = new Float32Array([...x, ...y, ...z]);
    const mid = [a[0] + x[0] * shaft / 2, a[1] + x[1] * shaft / 2, a[2] + x[2] * shaft / 2];
    drawMesh(cube, basis(shaft / 2, w, w, mid), nm, colour, 1);
    const hb = [a[0] + x[0] * shaft, a[1] + x[1] * shaft, a[2] + x[2] * shaft];
    drawMesh(pyramid, basis(head, 2.4 * w, 2.4 * w, hb), nm, colour, 1);
  }

  function robotBoxes(tr, T) {
    const out = [], p = new Float32Array(7), i = nearest(tr, T);
    for (let l = 0; l < tr.L; l++) {
      pose(tr, T, l, p);
      const link = tr.m.links[l], touch = inContact(tr, i, l);
      for (const b of link.boxes) out.push({ ...boxModel(p, b), colour: link.colour, touch });
    }
    return out;
  }

  // Pushes acting at T, or ended less than 0.6 s ago (fading), with their strength 0..1.
  function pushesAt(tr, T) {
    const out = [];
    for (const p of tr.m.pushes) {
      const end = p.t_s + p.duration_s;
      if (T >= p.t_s && T < end + 0.6) out.push({ p, fade: T < end ? 1 : 1 - (T - end) / 0.6 });
    }
    return out;
  }

  function render() {
    if (!gl) return;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(canvas.clientWidth * dpr));
    const h = Math.max(1, Math.round(canvas.clientHeight * dpr));
    if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    gl.viewport(0, 0, w, h);
    gl.clearColor(FOG[0], FOG[1], FOG[2], 1);
    gl.clearStencil(0);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT | gl.STENCIL_BUFFER_BIT);
    const T = st.T, cam = camera(T, w / h), fogRange = [cam.dist * 2.5, cam.dist * 9 + 6];
    gl.enable(gl.DEPTH_TEST);
    gl.disable(gl.BLEND);
    gl.disable(gl.CULL_FACE);

    gl.useProgram(floorProg.p);
    gl.uniformMatrix4fv(floorProg.u.uVP, false, cam.vp);
    const tg = target(T);
    gl.uniform2f(floorProg.u.uCentre, Math.round(tg[0]), Math.round(tg[1]));
    gl.uniform3fv(floorProg.u.uEye, cam.eye);
    gl.uniform3fv(floorProg.u.uFog, FOG);
    gl.uniform2fv(floorProg.u.uFogRange, fogRange);
    gl.uniform1f(floorProg.u.uEdge, 0.5);
    gl.bindVertexArray(floorQuad.vao);
    gl.drawArrays(gl.TRIANGLES, 0, floorQuad.count);

    gl.useProgram(meshProg.p);
    gl.uniformMatrix4fv(meshProg.u.uVP, false, cam.vp);
    gl.uniform3fv(meshProg.u.uEye, cam.eye);
    gl.uniform3fv(meshProg.u.uFog, FOG);
    gl.uniform2fv(meshProg.u.uFogRange, fogRange);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);

    const shown = tracks.filter((tr, k) => k === 0 || st.showGhost);
    const boxes = shown.map((tr) => robotBoxes(tr, T));
    // Shadows straight down, each floor pixel darkened once (stencil); contacts first, green.
    gl.depthMask(false);
    gl.enable(gl.STENCIL_TEST);
    gl.stencilFunc(gl.EQUAL, 0, 0xff);
    gl.stencilOp(gl.KEEP, gl.KEEP, gl.INCR);
    boxes.forEach((bs, k) => {
      for (const b of bs) if (b.touch) drawMesh(cube, flatten(b.model, 0.0009), I3, [...CONTACT, k ? 0.3 : 0.6], 0);
    });
    boxes.forEach((bs, k) => {
      for (const b of bs) if (!b.touch) drawMesh(cube, flatten(b.model, 0.0009), I3, [0.1, 0.12, 0.15, k ? 0.08 : 0.17], 0);
    });
    gl.disable(gl.STENCIL_TEST);
    if (st.showTrace) {
      shown.forEach((tr, k) => {
        const n = Math.min(tr.N, nearest(tr, T) + 1);
        if (n < 2) return;
        gl.uniformMatrix4fv(meshProg.u.uModel, false, I4);
        gl.uniformMatrix3fv(meshProg.u.uNorM, false, I3);
        gl.uniform4fv(meshProg.u.uColour, k ? [0.45, 0.47, 0.5, 0.6] : [0.48, 0.24, 0.78, 0.85]);
        gl.uniform1f(meshProg.u.uLit, 0);
        gl.bindVertexArray(ribbons[tracks.indexOf(tr)].vao);
        gl.drawArrays(gl.TRIANGLE_STRIP, 0, 2 * n);
      });
    }
    gl.depthMask(true);
    // The robot, then its ghost (translucent, not hiding the robot).
    boxes.forEach((bs, k) => {
      if (k) gl.depthMask(false);
      for (const b of bs) {
        let c = b.colour;
        if (b.touch) c = c.map((v, i) => v * 0.35 + CONTACT[i] * 0.65);
        if (k) c = c.map((v) => v * 0.6 + 0.3);
        drawMesh(cube, b.model, b.normal, [...c, k ? 0.42 : 1], 1);
      }
      gl.depthMask(true);
    });
    // Pushes: an arrow onto the pushed link, 8 cm per newton.
    shown.forEach((tr, k) => {
      for (const { p, fade } of pushesAt(tr, T)) {
        const at = pose(tr, Math.min(T, p.t_s + p.duration_s), p.link, new Float32Array(7));
        // 8 cm per newton, at most 40 cm.
        const f = p.force_n, s = Math.min(0.08, 0.4 / Math.max(Math.hypot(...f), 1e-9));
        const from = [at[0] - f[0] * s, at[1] - f[1] * s, at[2] - f[2] * s];
        drawArrow(from, [at[0], at[1], at[2]], 0.006, [...PUSH, (k ? 0.4 : 1) * fade]);
      }
    });
  }

  // ---------- readouts ----------
  function fmt(x, d) { return (x >= 0 ? '+' : '') + x.toFixed(d); }
  function readout(tr, T) {
    const p = pose(tr, T, tr.m.torso, new Float32Array(7)), q = [p[3], p[4], p[5], p[6]];
    const runT = Math.max(0, Math.min(T, tr.endT) - tr.runStart);
    const fc = feetCentre(tr, Math.min(T, tr.t1));
    const dist = T >= tr.runStart ? fc[0] - tr.feet0[0] : 0;
    const i = nearest(tr, T);
    return {
      runT, dist, speed: runT > 0 ? dist / runT : 0, height: p[2], tilt: tiltOf(q) * DEG,
      heading: headingOf(q) * DEG, lateral: fc[1] - tr.feet0[1],
      contact: [inContact(tr, i, tr.m.feet[0]), inContact(tr, i, tr.m.feet[1])],
    };
  }
  function phase(tr, T) {
    if (T < tr.runStart) return 'settling';
    if (tr.aborted && T >= tr.abortT) return REASONS[tr.aborted] || tr.aborted;
    if (T >= tr.endT - 1e-6) return 'time up';
    return 'walking';
  }

  const rows = [
    ['time', (r, T) => T.toFixed(2) + ' s'], ['run time', (r) => r.runT.toFixed(2) + ' s'],
    ['distance', (r) => fmt(r.dist, 3) + ' m'], ['speed', (r) => fmt(r.speed, 3) + ' m/s'],
    ['sideways', (r) => fmt(r.lateral, 3) + ' m'], ['torso height', (r) => r.height.toFixed(3) + ' m'],
    ['tilt', (r) => r.tilt.toFixed(1) + '°'], ['heading', (r) => fmt(r.heading, 1) + '°'],
    ['feet on floor', (r) => (r.contact[0] ? 'R' : '–') + ' ' + (r.contact[1] ? 'L' : '–')],
  ];

  function updateReadouts() {
    const T = st.T;
    const rs = tracks.map((tr) => readout(tr, T));
    let html = '';
    for (const [name, f] of rows) {
      html += `<tr><td>${name}</td><td>${f(rs[0], T)}</td></tr>`;
      if (ghost && st.showGhost && name !== 'time') html += `<tr class="ghost"><td>&nbsp;&nbsp;ghost</td><td>${f(rs[1], T)}</td></tr>`;
    }
    html += `<tr><td>state</td><td>${phase(main, T)}</td></tr>`;
    if (ghost && st.showGhost) html += `<tr class="ghost"><td>&nbsp;&nbsp;ghost</td><td>${phase(ghost, T)}</td></tr>`;
    $('readouts').innerHTML = html;
    const r = rs[0];
    const i = nearest(main, T);
    const pushes = pushesAt(main, T).filter((x) => x.fade === 1);
    $('overlay').innerHTML = `<b>${T.toFixed(2)} s</b> &nbsp; frame ${i + 1} / ${main.N}<br>` +
      `distance ${fmt(r.dist, 3)} m · speed ${fmt(r.speed, 3)} m/s<br>` +
      `torso ${r.height.toFixed(3)} m · tilt ${r.tilt.toFixed(1)}°` +
      (pushes.length ? `<br><span style="color:#d25f00">push ${Math.hypot(...pushes[0].p.force_n).toFixed(2)} N</span>` : '');
    const banner = $('banner');
    if (main.aborted && T >= main.abortT) {
      banner.className = 'abort';
      banner.textContent = `${REASONS[main.aborted] || main.aborted} at ${main.abortT.toFixed(2)} s`;
    } else if (!main.aborted && T >= main.endT - 1e-6 && main.m.metrics) {
      banner.className = 'done';
      banner.textContent = `time up after ${main.m.metrics.survived_s.toFixed(1)} s: no fall`;
    } else banner.className = '';
    $('clock').textContent = `${T.toFixed(2)} / ${tMax.toFixed(2)} s`;
    $('scrub').value = String(1000 * (T - tMin) / Math.max(tMax - tMin, 1e-9));
    $('play').textContent = st.playing ? 'Pause' : 'Play';
    const s = $('status');
    s.dataset.t = T.toFixed(4);
    s.dataset.frame = String(i);
  }

  function summary() {
    const rowsOf = (tr) => {
      const m = tr.m.metrics, out = [];
      out.push(['recording', tr.m.name]);
      out.push(['frames', `${tr.m.frames_recorded}` + (tr.m.stride > 1 ? ` (every ${tr.m.stride}th shown)` : '')]);
      out.push(['duration', `${(tr.t1 - tr.t0).toFixed(2)} s`]);
      out.push(['frame every', `${(tr.m.every_s * 1000).toFixed(1)} ms`]);
      if (tr.m.run_start_s != null) out.push(['run starts', `${tr.runStart.toFixed(2)} s`]);
      if (m) {
        out.push(['end', tr.aborted ? `${REASONS[tr.aborted] || tr.aborted} at ${tr.abortT.toFixed(2)} s` : `time up at ${tr.endT.toFixed(2)} s`]);
        out.push(['fitness', `${fmt(m.fitness, 3)} m`]);
        out.push(['distance', `${fmt(m.distance_m, 3)} m`]);
        out.push(['speed', `${fmt(m.speed_mps, 3)} m/s`]);
        out.push(['energy', `${m.energy_j.toFixed(1)} J`]);
        out.push(['gear impacts', `${m.gear_impacts}`]);
      }
      out.push(['pushes', `${tr.m.pushes.length}`]);
      return out;
    };
    let html = '';
    tracks.forEach((tr, k) => {
      for (const [a, b] of rowsOf(tr)) html += `<tr${k ? ' class="ghost"' : ''}><td>${k && a === 'recording' ? 'ghost' : a}</td><td>${b}</td></tr>`;
    });
    $('summary').innerHTML = html;
    $('sub').textContent = tracks.map((t, k) => (k ? 'ghost: ' : '') + t.m.name).join('   ·   ');
    const key = (c, text) => `<div><span class="key" style="background:rgb(${c.map((v) => Math.round(v * 255)).join(',')})"></span>${text}</div>`;
    $('legend').innerHTML = key([0.16, 0.40, 0.86], 'right leg') + key([0.86, 0.20, 0.16], 'left leg') +
      key([0.55, 0.68, 0.92], 'right arm') + key([0.94, 0.58, 0.52], 'left arm') +
      key([0.30, 0.33, 0.40], 'torso, head') + key(CONTACT, 'touching the floor') +
      key(PUSH, 'push (8 cm per N, ≤ 40 cm)') + key([0.48, 0.24, 0.78], 'torso trace') +
      key([0.93, 0.66, 0.05], 'path edges, ±0.5 m') + key([0.10, 0.58, 0.30], 'walking direction (+x)') +
      key([0.12, 0.13, 0.15], 'start line') + (ghost ? key([0.8, 0.8, 0.82], 'ghost: ' + ghost.m.name) : '') +
      '<div style="color:var(--muted)">grid 10 cm, lines 1 m</div>';
  }

  // ---------- timeline marks ----------
  function drawMarks() {
    const c = $('marks'), dpr = window.devicePixelRatio || 1;
    c.width = Math.max(1, Math.round(c.clientWidth * dpr)); c.height = Math.round(8 * dpr);
    const g = c.getContext('2d'), W = c.width, H = c.height;
    const x = (t) => 7 * dpr + (W - 14 * dpr) * (t - tMin) / Math.max(tMax - tMin, 1e-9);
    g.clearRect(0, 0, W, H);
    g.fillStyle = '#e4e7eb'; g.fillRect(x(tMin), 0, x(tMax) - x(tMin), H);
    g.fillStyle = '#c5e8d1'; g.fillRect(x(main.runStart), 0, x(main.endT) - x(main.runStart), H);
    g.fillStyle = '#ff7300';
    for (const p of main.m.pushes) g.fillRect(x(p.t_s) - dpr, 0, 2 * dpr, H);
    if (ghost && ghost.aborted) { g.fillStyle = '#8a939e'; g.fillRect(x(ghost.abortT) - 2 * dpr, 0, 4 * dpr, H); }
    if (main.aborted) { g.fillStyle = '#c81e1e'; g.fillRect(x(main.abortT) - 2 * dpr, 0, 4 * dpr, H); }
  }

  // ---------- joint plot ----------
  function drawPlot() {
    const c = $('plot'), dpr = window.devicePixelRatio || 1;
    const W = Math.max(1, Math.round(c.clientWidth * dpr)), H = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== W || c.height !== H) { c.width = W; c.height = H; }
    const g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    const w = W / dpr, h = H / dpr;
    g.clearRect(0, 0, w, h);
    g.font = '12px system-ui, "DejaVu Sans", sans-serif';
    if (main.J === 0) {
      g.fillStyle = '#616e7c';
      g.fillText('This recording has no joint angles (a version 1 recording: poses only).', 12, 24);
      return;
    }
    const j = st.joint, T = st.T, t0 = T - st.window * 2 / 3, t1 = T + st.window / 3;
    const L = { l: 52, r: 12, t: 24, b: 22 };
    const series = (tr, s) => {
      const out = [];
      if (tr.J !== main.J) return out;
      const [a] = locate(tr, t0), [b] = locate(tr, t1);
      for (let i = a; i <= Math.min(b + 1, tr.N - 1); i++) out.push([tr.t[i], angle(tr, i, s, j) * DEG]);
      return out;
    };
    const goal = series(main, 0), pres = series(main, 1), motor = series(main, 2);
    const gpres = ghost && st.showGhost ? series(ghost, 1) : [];
    let lo = Infinity, hi = -Infinity;
    for (const s of [goal, pres, motor, gpres]) for (const [, v] of s) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    const mid = (lo + hi) / 2, span = Math.max(hi - lo, 3) * 1.12;
    lo = mid - span / 2; hi = mid + span / 2;
    const X = (t) => L.l + (w - L.l - L.r) * (t - t0) / (t1 - t0);
    const Y = (v) => L.t + (h - L.t - L.b) * (hi - v) / (hi - lo);
    // Grid and axes.
    g.strokeStyle = '#e4e7eb'; g.lineWidth = 1; g.fillStyle = '#616e7c';
    const stepV = niceStep(span / 5);
    g.textAlign = 'right'; g.textBaseline = 'middle';
    for (let v = Math.ceil(lo / stepV) * stepV; v <= hi; v += stepV) {
      g.beginPath(); g.moveTo(L.l, Y(v)); g.lineTo(w - L.r, Y(v)); g.stroke();
      g.fillText(v.toFixed(stepV < 1 ? 1 : 0) + '°', L.l - 6, Y(v));
    }
    g.textAlign = 'center'; g.textBaseline = 'top';
    const stepT = st.window <= 2 ? 0.25 : st.window <= 6 ? 1 : 2;
    for (let t = Math.ceil(t0 / stepT) * stepT; t <= t1; t += stepT) {
      g.beginPath(); g.moveTo(X(t), L.t); g.lineTo(X(t), h - L.b); g.stroke();
      if (t >= tMin - 1e-9) g.fillText(t.toFixed(stepT < 1 ? 2 : 0) + ' s', X(t), h - L.b + 4);
    }
    g.save();
    g.beginPath(); g.rect(L.l, L.t, w - L.l - L.r, h - L.t - L.b); g.clip();
    const line = (s, colour, width, dash, step) => {
      if (!s.length) return;
      g.strokeStyle = colour; g.lineWidth = width; g.setLineDash(dash);
      g.beginPath();
      s.forEach(([t, v], k) => {
        if (k === 0) g.moveTo(X(t), Y(v));
        else { if (step) g.lineTo(X(t), Y(s[k - 1][1])); g.lineTo(X(t), Y(v)); }
      });
      g.stroke(); g.setLineDash([]);
    };
    line(gpres, '#9aa5b1', 1.5, [5, 4], false);
    line(goal, '#1f2933', 1.5, [6, 3], true);
    line(pres, '#2563eb', 2.4, [], false);
    line(motor, '#f08c00', 1.6, [], false);
    g.strokeStyle = '#c81e1e'; g.lineWidth = 1.2;
    g.beginPath(); g.moveTo(X(T), L.t); g.lineTo(X(T), h - L.b); g.stroke();
    g.restore();
    // Legend and the values at T.
    const i = nearest(main, T);
    const gv = angle(main, i, 0, j) * DEG, pv = angle(main, i, 1, j) * DEG, mv = angle(main, i, 2, j) * DEG;
    g.textAlign = 'left'; g.textBaseline = 'middle';
    let x = L.l;
    const item = (colour, dash, text) => {
      g.strokeStyle = colour; g.lineWidth = 2; g.setLineDash(dash);
      g.beginPath(); g.moveTo(x, 12); g.lineTo(x + 18, 12); g.stroke(); g.setLineDash([]);
      g.fillStyle = '#1f2933'; g.fillText(text, x + 22, 12);
      x += 30 + g.measureText(text).width;
    };
    g.fillStyle = '#1f2933'; g.font = '600 12px system-ui, "DejaVu Sans", sans-serif';
    const jn = main.m.joints[j];
    g.fillText(jn, x, 12); x += g.measureText(jn).width + 16;
    g.font = '12px system-ui, "DejaVu Sans", sans-serif';
    item('#1f2933', [6, 3], `goal ${gv.toFixed(2)}°`);
    item('#2563eb', [], `present (output) ${pv.toFixed(2)}°`);
    item('#f08c00', [], `motor side ${mv.toFixed(2)}°`);
    if (gpres.length) item('#9aa5b1', [5, 4], 'ghost present');
    g.fillStyle = '#616e7c';
    g.fillText(`goal − present ${(gv - pv).toFixed(2)}° · motor − present ${(mv - pv).toFixed(2)}°`, x, 12);
  }
  function niceStep(x) {
    const e = Math.pow(10, Math.floor(Math.log10(x))), f = x / e;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * e;
  }

  // ---------- controls ----------
  function redraw() {
    try { render(); } catch (e) { console.error(e); }
    updateReadouts();
    drawPlot();
  }
  function setTime(T) { st.T = Math.min(Math.max(T, tMin), tMax); redraw(); }
  function stepFrame(k) {
    st.playing = false;
    const i = nearest(main, st.T);
    setTime(main.t[Math.min(Math.max(i + k, 0), main.N - 1)]);
  }
  const SPEEDS = [0.25, 0.5, 1, 2, 4];
  function setSpeed(s) { st.speed = s; $('speed').value = String(s); }
  function setCam(c) { st.cam = c; $('camera').value = c; redraw(); }
  function setJoint(j) {
    if (!main.J) return;
    st.joint = (j + main.J) % main.J; $('joint').value = String(st.joint); redraw();
  }

  const jsel = $('joint');
  main.m.joints.forEach((n, k) => { const o = document.createElement('option'); o.value = String(k); o.textContent = n; jsel.appendChild(o); });
  // Start with the joint that moves most (largest goal range).
  if (main.J) {
    let best = 0, bestR = -1;
    for (let j = 0; j < main.J; j++) {
      let lo = Infinity, hi = -Infinity;
      for (let i = 0; i < main.N; i++) { const v = angle(main, i, 0, j); lo = Math.min(lo, v); hi = Math.max(hi, v); }
      if (hi - lo > bestR) { bestR = hi - lo; best = j; }
    }
    st.joint = best; jsel.value = String(best);
  }

  $('play').onclick = () => { togglePlay(); };
  $('back').onclick = () => stepFrame(-1);
  $('fwd').onclick = () => stepFrame(1);
  $('scrub').oninput = (e) => { st.playing = false; setTime(tMin + (tMax - tMin) * Number(e.target.value) / 1000); };
  $('speed').onchange = (e) => setSpeed(Number(e.target.value));
  $('camera').onchange = (e) => setCam(e.target.value);
  jsel.onchange = (e) => setJoint(Number(e.target.value));
  const WINDOWS = [1, 2, 6, 20];
  function setWindow(w) { st.window = w; $('window').value = String(w); redraw(); }
  $('window').onchange = (e) => setWindow(Number(e.target.value));
  function togglePlay() {
    if (!st.playing && st.T >= tMax - 1e-6) st.T = tMin;
    st.playing = !st.playing; last = null; redraw();
  }
  window.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'SELECT' && !/^[0-9]$/.test(e.key)) return;
    const k = e.key;
    if (k === ' ') togglePlay();
    else if (k === 'ArrowLeft') { if (e.shiftKey) { st.playing = false; setTime(st.T - 1); } else stepFrame(-1); }
    else if (k === 'ArrowRight') { if (e.shiftKey) { st.playing = false; setTime(st.T + 1); } else stepFrame(1); }
    else if (k === 'Home') setTime(tMin);
    else if (k === 'End') setTime(tMax);
    else if (k === '[' || k === ']') {
      const i = SPEEDS.indexOf(st.speed) + (k === ']' ? 1 : -1);
      setSpeed(SPEEDS[Math.min(Math.max(i, 0), SPEEDS.length - 1)]);
    } else if (k >= '1' && k <= '5') setCam(['orbit', 'side', 'front', 'top', 'follow'][Number(k) - 1]);
    else if (k === 'j') setJoint(st.joint + 1);
    else if (k === 'k') setJoint(st.joint - 1);
    else if (k === '-' || k === '=') {
      const i = WINDOWS.indexOf(st.window) + (k === '=' ? 1 : -1);
      setWindow(WINDOWS[Math.min(Math.max(i, 0), WINDOWS.length - 1)]);
    } else if (k === 'g') { st.showGhost = !st.showGhost; redraw(); }
    else if (k === 't') { st.showTrace = !st.showTrace; redraw(); }
    else return;
    e.preventDefault();
  });
  // Mouse: drag orbits (from the current view), wheel zooms.
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => {
    const c = camera(st.T, 1);
    if (st.cam !== 'orbit') { st.yaw = c.yaw; st.pitch = c.pitch; orbitDist = c.dist / st.zoom; setCam('orbit'); }
    drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    st.yaw -= (e.clientX - drag[0]) * 0.008;
    st.pitch = Math.min(1.55, Math.max(-0.05, st.pitch + (e.clientY - drag[1]) * 0.006));
    drag = [e.clientX, e.clientY]; redraw();
  });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('wheel', (e) => {
    st.zoom = Math.min(8, Math.max(0.2, st.zoom * Math.exp(e.deltaY * 0.001))); e.preventDefault(); redraw();
  }, { passive: false });
  window.addEventListener('resize', () => { drawMarks(); redraw(); });

  let last = null;
  function tick(now) {
    if (st.playing) {
      if (last !== null) {
        st.T += (now - last) / 1000 * st.speed;
        if (st.T >= tMax) { st.T = tMax; st.playing = false; }
        redraw();
      }
      last = now;
    } else last = null;
    requestAnimationFrame(tick);
  }

  // ---------- start: URL hash, e.g. #t=end&cam=side&joint=id13_r_knee&play ----------
  const hash = new URLSearchParams(location.hash.replace(/^#/, ''));
  if (hash.has('t')) {
    const v = hash.get('t');
    st.T = v === 'end' ? tMax : v === 'abort' && main.aborted ? main.abortT : Number(v) || tMin;
    st.T = Math.min(Math.max(st.T, tMin), tMax);
  }
  if (hash.has('cam') && (hash.get('cam') in CAMS || hash.get('cam') === 'orbit')) setCam(hash.get('cam'));
  if (hash.has('window') && WINDOWS.includes(Number(hash.get('window')))) setWindow(Number(hash.get('window')));
  if (hash.has('joint')) { const k = main.m.joints.indexOf(hash.get('joint')); if (k >= 0) setJoint(k); }
  // Plays from the start unless a time is given (then paused there) or #paused.
  st.playing = hash.has('play') || (!hash.has('t') && !hash.has('paused'));

  summary();
  drawMarks();
  redraw();
  // What the page loaded, for tests and tools (read back with --dump-dom).
  const s = $('status');
  s.dataset.frames = String(main.m.frames_recorded);
  s.dataset.pageFrames = String(main.N);
  s.dataset.duration = (main.t1 - main.t0).toFixed(4);
  s.dataset.tracks = String(tracks.length);
  s.dataset.webgl = gl ? '1' : '0';
  const tp = pose(main, main.t1, main.m.torso, new Float32Array(7));
  s.dataset.torsoEnd = `${tp[0].toFixed(4)},${tp[1].toFixed(4)},${tp[2].toFixed(4)}`;
  const r = canvas.getBoundingClientRect();
  s.dataset.view = `${Math.round(r.left)},${Math.round(r.top)},${Math.round(r.width)},${Math.round(r.height)}`;
  // Milliseconds from the navigation's start to a drawn page (decoding, first frame).
  s.dataset.loadMs = performance.now().toFixed(0);
  s.dataset.ready = '1';
  document.title = `so2-biped replay: frames=${main.m.frames_recorded} duration=${(main.t1 - main.t0).toFixed(3)} s`;
  requestAnimationFrame(tick);
})();
