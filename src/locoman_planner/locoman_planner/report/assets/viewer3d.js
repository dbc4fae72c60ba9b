// A small 3D viewer on the Canvas 2D API: flat-shaded convex polygon meshes, painter's
// algorithm, a headlight. No WebGL, so it renders in headless browsers without a GPU.
// World frame: z up, metres. Poses are [x, y, z, qx, qy, qz, qw].
'use strict';

const Viewer3D = (function () {
  const COLORS = {
    body: [150, 172, 196], support: [214, 160, 60], robot: [70, 118, 196],
    end_effector: [224, 87, 43], object: [60, 160, 80],
  };
  const ALPHA = {body: 0.32, support: 1, robot: 1, end_effector: 1, object: 0.95};
  const FOV = 40 * Math.PI / 180;
  const SUPPORT_DISC = [0.06, 0.008];  // m: radius, thickness

  function rotate(q, v) {
    // v' = v + 2w (u x v) + 2 u x (u x v), u = (qx, qy, qz)
    const [x, y, z, w] = [q[3], q[4], q[5], q[6]];
    const tx = 2 * (y * v[2] - z * v[1]), ty = 2 * (z * v[0] - x * v[2]), tz = 2 * (x * v[1] - y * v[0]);
    return [v[0] + w * tx + (y * tz - z * ty) + q[0],
            v[1] + w * ty + (z * tx - x * tz) + q[1],
            v[2] + w * tz + (x * ty - y * tx) + q[2]];
  }

  function lerpPose(a, b, s) {
    if (s <= 0) return a;
    if (s >= 1) return b;
    const sign = (a[3] * b[3] + a[4] * b[4] + a[5] * b[5] + a[6] * b[6]) < 0 ? -1 : 1;
    const out = new Array(7);
    for (let i = 0; i < 3; i++) out[i] = a[i] + (b[i] - a[i]) * s;
    let n = 0;
    for (let i = 3; i < 7; i++) { out[i] = a[i] + (sign * b[i] - a[i]) * s; n += out[i] * out[i]; }
    n = Math.sqrt(n) || 1;
    for (let i = 3; i < 7; i++) out[i] /= n;
    return out;
  }

  // Meshes in the shape's local frame: vertices and convex planar faces (index lists).
  function ring(r, z, n) {
    const pts = [];
    for (let i = 0; i < n; i++) {
      const a = 2 * Math.PI * i / n;
      pts.push([r * Math.cos(a), r * Math.sin(a), z]);
    }
    return pts;
  }

  function lathe(profile, n) {
    // profile: [[radius, z], ...] from bottom to top; radius 0 at a pole.
    const verts = [], faces = [];
    const rows = profile.map(([r, z]) => { const start = verts.length; verts.push(...ring(r, z, n)); return start; });
    for (let k = 0; k + 1 < profile.length; k++) {
      for (let i = 0; i < n; i++) {
        const j = (i + 1) % n;
        const face = [rows[k] + i, rows[k] + j, rows[k + 1] + j, rows[k + 1] + i];
        // Drop the repeated vertex of a face touching a pole.
        if (profile[k][0] === 0) face.splice(0, 1);
        else if (profile[k + 1][0] === 0) face.splice(3, 1);
        faces.push(face);
      }
    }
    if (profile[0][0] > 0) faces.push([...Array(n).keys()].map(i => rows[0] + i));
    const last = profile.length - 1;
    if (profile[last][0] > 0) faces.push([...Array(n).keys()].map(i => rows[last] + i));
    return {verts, faces};
  }

  function hemisphere(r, z0, up, steps) {
    const prof = [];
    for (let k = 0; k <= steps; k++) {
      const a = (Math.PI / 2) * k / steps;
      prof.push([r * Math.cos(a), z0 + up * r * Math.sin(a)]);
    }
    prof[steps][0] = 0;
    return prof;
  }

  function meshFor(kind, dims) {
    if (kind === 'box') {
      const [hx, hy, hz] = dims.map(d => d / 2);
      const verts = [];
      for (const sx of [-1, 1]) for (const sy of [-1, 1]) for (const sz of [-1, 1]) verts.push([sx * hx, sy * hy, sz * hz]);
      const faces = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [2, 3, 7, 6], [0, 2, 6, 4], [1, 3, 7, 5]];
      return {verts, faces};
    }
    if (kind === 'cylinder') {
      const [r, l] = dims;
      return lathe([[r, -l / 2], [r, l / 2]], 20);
    }
    if (kind === 'sphere') {
      const r = dims[0];
      const prof = [];
      for (let k = 0; k <= 8; k++) {
        const a = -Math.PI / 2 + Math.PI * k / 8;
        prof.push([k === 0 || k === 8 ? 0 : r * Math.cos(a), r * Math.sin(a)]);
      }
      return lathe(prof, 14);
    }
    if (kind === 'capsule') {
      const [r, l] = dims;
      const bottom = hemisphere(r, -l / 2, -1, 3).reverse();
      const top = hemisphere(r, l / 2, 1, 3);
      return lathe(bottom.concat(top), 16);
    }
    return {verts: [], faces: []};
  }

  function shade(rgb, k) {
    return `rgb(${Math.round(rgb[0] * k)},${Math.round(rgb[1] * k)},${Math.round(rgb[2] * k)})`;
  }

  class Viewer {
    constructor(canvas, replay) {
      this.canvas = canvas;
      this.ctx = canvas.getContext('2d');
      this.times = replay.times;
      this.shapes = replay.shapes.map(s => Object.assign({mesh: meshFor(s.kind, s.dims)}, s));
      this.supports = replay.supports || [];
      // A support without a shape of its own is drawn as a thin disc on its face.
      const drawn = new Set(this.shapes.filter(s => s.role === 'support').map(s => s.id));
      for (const sup of this.supports) {
        if (drawn.has(sup.id)) continue;
        const pose = rotate(sup.pose, [0, 0, SUPPORT_DISC[1] / 2]).concat(sup.pose.slice(3));
        this.shapes.push({id: sup.id, role: 'support', kind: 'cylinder', dims: SUPPORT_DISC, pose,
                          mesh: meshFor('cylinder', SUPPORT_DISC)});
      }
      this.fitView();
      this.home = Object.assign({}, this.cam);
      this.attachControls();
    }

    fitView() {
      // Frame the fixed shapes and the moving ones at every 10th frame, by their vertices.
      const pts = [];
      for (const s of this.shapes) {
        const poses = s.pose ? [s.pose] : (s.poses || []).filter((_, i) => i % 10 === 0);
        for (const p of poses) for (const v of s.mesh.verts) pts.push(rotate(p, v));
      }
      if (!pts.length) pts.push([-1, -1, -1], [1, 1, 1]);
      const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
      for (const p of pts) for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], p[i]); hi[i] = Math.max(hi[i], p[i]); }
      const center = lo.map((v, i) => (v + hi[i]) / 2);
      const radius = Math.max(0.1, Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) / 2);
      this.cam = {target: center, yaw: -1.15, pitch: 0.55, dist: radius / Math.sin(FOV / 2)};
      // The bounding sphere leaves a margin; shrink the distance until the box's corners
      // fill about 90 % of the canvas's width or height.
      const corners = [];
      for (const x of [lo[0], hi[0]]) for (const y of [lo[1], hi[1]]) for (const z of [lo[2], hi[2]]) corners.push([x, y, z]);
      const W = this.canvas.width, H = this.canvas.height, focal = H / (2 * Math.tan(FOV / 2));
      for (let it = 0; it < 4; it++) {
        const cam = this.camera();
        let fill = 0;
        for (const c of corners) {
          const d = sub(c, cam.eye), z = dot(d, cam.f);
          if (z <= 0.05) { fill = 2; break; }
          fill = Math.max(fill, Math.abs(focal * dot(d, cam.r) / z) / (W / 2), Math.abs(focal * dot(d, cam.u) / z) / (H / 2));
        }
        this.cam.dist = Math.max(0.2, this.cam.dist * (0.3 + 0.7 * fill / 0.9));
      }
    }

    resetView() { this.cam = Object.assign({}, this.home, {target: this.home.target.slice()}); this.draw(this.lastTime || 0); }

    attachControls() {
      let drag = null;
      const c = this.canvas;
      c.addEventListener('pointerdown', e => { drag = [e.clientX, e.clientY]; c.setPointerCapture(e.pointerId); });
      c.addEventListener('pointermove', e => {
        if (!drag) return;
        const dx = e.clientX - drag[0], dy = e.clientY - drag[1];
        drag = [e.clientX, e.clientY];
        this.cam.yaw -= dx * 0.01;
        this.cam.pitch = Math.max(-1.55, Math.min(1.55, this.cam.pitch + dy * 0.01));
        this.draw(this.lastTime || 0);
      });
      const end = () => { drag = null; };
      c.addEventListener('pointerup', end);
      c.addEventListener('pointercancel', end);
      c.addEventListener('wheel', e => {
        e.preventDefault();
        this.cam.dist *= Math.exp(Math.max(-100, Math.min(100, e.deltaY)) * 0.002);
        this.draw(this.lastTime || 0);
      }, {passive: false});
    }

    frameAt(t) {
      // Index i and fraction s with times[i] <= t < times[i + 1].
      const ts = this.times;
      if (!ts.length || t <= ts[0]) return [0, 0];
      if (t >= ts[ts.length - 1]) return [ts.length - 1, 0];
      let lo = 0, hi = ts.length - 1;
      while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (ts[mid] <= t) lo = mid; else hi = mid; }
      return [lo, (t - ts[lo]) / (ts[hi] - ts[lo])];
    }

    poseOf(shape, i, s) {
      if (shape.pose) return shape.pose;
      if (!shape.poses || !shape.poses.length) return null;
      const a = shape.poses[i], b = shape.poses[Math.min(i + 1, shape.poses.length - 1)];
      return lerpPose(a, b, s);
    }

    camera() {
      const {target, yaw, pitch, dist} = this.cam;
      const eye = [target[0] + dist * Math.cos(pitch) * Math.cos(yaw),
                   target[1] + dist * Math.cos(pitch) * Math.sin(yaw),
                   target[2] + dist * Math.sin(pitch)];
      const f = norm(sub(target, eye));
      let r = cross(f, [0, 0, 1]);
      if (Math.hypot(...r) < 1e-6) r = [1, 0, 0];
      r = norm(r);
      const u = cross(r, f);
      // The light comes from over the viewer's left shoulder, so faces towards the viewer are lit.
      const light = norm([-f[0] + 0.5 * u[0] - 0.4 * r[0], -f[1] + 0.5 * u[1] - 0.4 * r[1], -f[2] + 0.5 * u[2] - 0.4 * r[2]]);
      return {eye, f, r, u, light};
    }

    draw(t) {
      this.lastTime = t;
      const ctx = this.ctx, W = this.canvas.width, H = this.canvas.height;
      const cam = this.camera();
      const focal = H / (2 * Math.tan(FOV / 2));
      const toView = p => { const d = sub(p, cam.eye); return [dot(d, cam.r), dot(d, cam.u), dot(d, cam.f)]; };
      const project = v => [W / 2 + focal * v[0] / v[2], H / 2 - focal * v[1] / v[2]];
      const [i, s] = this.frameAt(t);
      const prims = [];
      for (const shape of this.shapes) {
        const pose = this.poseOf(shape, i, s);
        if (!pose) continue;
        const world = shape.mesh.verts.map(v => rotate(pose, v));
        const view = world.map(toView);
        const center = [pose[0], pose[1], pose[2]];
        const rgb = COLORS[shape.role] || [128, 128, 128];
        for (const face of shape.mesh.faces) {
          if (face.some(k => view[k][2] < 0.02)) continue;  // behind the near plane
          const a = world[face[0]], b = world[face[1]], c = world[face[2]];
          let n = norm(cross(sub(b, a), sub(c, a)));
          const mid = face.reduce((m, k) => add(m, world[k]), [0, 0, 0]).map(x => x / face.length);
          if (dot(n, sub(mid, center)) < 0) n = n.map(x => -x);  // convex meshes: outward
          if (dot(n, sub(cam.eye, mid)) <= 0) continue;  // back face
          const k = 0.38 + 0.62 * Math.max(0, dot(n, cam.light));
          const depth = face.reduce((m, j) => m + view[j][2], 0) / face.length;
          prims.push({depth, pts: face.map(j => project(view[j])), color: shade(rgb, k), alpha: ALPHA[shape.role] || 1});
        }
      }
      for (const sup of this.supports) {
        // Sorted with their support's disc (its centre's depth), so they sit on top of it.
        const centre = toView(sup.pose);
        sup.marks.forEach((m, j) => {
          const v = toView(m);
          if (v[2] < 0.02) return;
          prims.push({depth: centre[2] - 0.01, dot: project(v), radius: Math.max(1.5, focal * 0.008 / v[2]),
                      color: j === 0 ? '#c0392b' : '#333', alpha: 1});
        });
      }
      prims.sort((p, q) => q.depth - p.depth);
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.globalAlpha = 1;
      ctx.fillStyle = '#fdfdfd';
      ctx.fillRect(0, 0, W, H);
      ctx.lineJoin = 'round';
      for (const p of prims) {
        ctx.globalAlpha = p.alpha;
        ctx.fillStyle = p.color;
        ctx.beginPath();
        if (p.dot) {
          ctx.arc(p.dot[0], p.dot[1], p.radius, 0, 2 * Math.PI);
          ctx.fill();
          continue;
        }
        ctx.moveTo(p.pts[0][0], p.pts[0][1]);
        for (let k = 1; k < p.pts.length; k++) ctx.lineTo(p.pts[k][0], p.pts[k][1]);
        ctx.closePath();
        ctx.fill();
        if (p.alpha === 1) {  // hide the anti-aliasing seams between faces of a solid
          ctx.strokeStyle = p.color;
          ctx.lineWidth = 0.6;
          ctx.stroke();
        }
      }
      ctx.globalAlpha = 1;
      this.drawAxes(toView, project);
    }

    drawAxes(toView, project) {
      // A small world triad in the corner, showing the orientation only.
      const ctx = this.ctx, H = this.canvas.height;
      const cam = this.camera();
      const o = [46, H - 46];
      [[1, 0, 0, '#d33', 'x'], [0, 1, 0, '#3a3', 'y'], [0, 0, 1, '#33d', 'z']].forEach(([x, y, z, col, name]) => {
        const d = [x, y, z];
        const px = o[0] + 30 * dot(d, cam.r), py = o[1] - 30 * dot(d, cam.u);
        ctx.strokeStyle = col; ctx.fillStyle = col; ctx.lineWidth = 2;
        ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(px, py); ctx.stroke();
        ctx.font = '12px sans-serif'; ctx.fillText(name, px + 3, py + 3);
      });
    }
  }

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function add(a, b) { return [a[0] + b[0], a[1] + b[1], a[2] + b[2]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function norm(a) { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }

  return {Viewer, COLORS};
})();
