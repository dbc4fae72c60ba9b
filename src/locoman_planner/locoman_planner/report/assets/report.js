// The report page: replay controls and timeline, summary tables, plotly plots, the
// locomotion graph. Reads the plan's data from the JSON script element; fetches nothing.
'use strict';

(function () {
  const DATA = JSON.parse(document.getElementById('report-data').textContent);
  const PALETTE = ['#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
                   '#7f7f7f', '#bcbd22', '#17becf'];
  const EE_COLORS = ['#6a9fd8', '#e8a33d', '#9b6ad8', '#4fb37a'];
  const report = {ready: false, duration: DATA.duration || 0, frameCount: DATA.replay.times.length,
                  plots: [], time: 0, seek};
  window.locomanReport = report;

  const el = (tag, attrs, ...children) => {
    const node = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === 'class') node.className = v;
      else if (k === 'onclick') node.addEventListener('click', v);
      else node.setAttribute(k, v);
    }
    for (const c of children) node.append(c instanceof Node ? c : document.createTextNode(String(c)));
    return node;
  };
  const fmt = (x, d = 3) => (x === null || x === undefined || Number.isNaN(x)) ? '-' : Number(x).toFixed(d);
  const eeNames = [...new Set((DATA.groundings || []).map(g => g.end_effector))];
  const eeColor = ee => EE_COLORS[Math.max(0, eeNames.indexOf(ee)) % EE_COLORS.length];

  // ---- replay ----------------------------------------------------------------------------
  let viewer;
  try {
    viewer = new Viewer3D.Viewer(document.getElementById('scene3d'), DATA.replay);
  } catch (err) {  // the plots and the summary still show; the error says what failed
    console.error(`locoman report: the 3D replay failed: ${err && err.stack || err}`);
    viewer = {draw() {}, resetView() {}};
  }
  const slider = document.getElementById('slider');
  const clock = document.getElementById('clock');
  const playButton = document.getElementById('play');
  const speedSelect = document.getElementById('speed');
  let playing = false, lastTick = null;
  const duration = report.duration;

  function seek(t) {
    t = Math.max(0, Math.min(duration, Number(t) || 0));
    report.time = t;
    viewer.draw(t);
    slider.value = duration > 0 ? Math.round(1000 * t / duration) : 0;
    clock.textContent = `${t.toFixed(2)} s / ${duration.toFixed(2)} s`;
    moveCursors(t);
  }

  function setPlaying(on) {
    playing = on;
    playButton.textContent = on ? '\u275A\u275A pause' : '\u25B6 play';
    if (on) {
      if (report.time >= duration) seek(0);
      lastTick = null;
      requestAnimationFrame(step);
    }
  }

  function step(now) {
    if (!playing) return;
    if (lastTick !== null) {
      const t = report.time + (now - lastTick) / 1000 * Number(speedSelect.value);
      seek(t);
      if (t >= duration) { setPlaying(false); return; }
    }
    lastTick = now;
    requestAnimationFrame(step);
  }

  playButton.addEventListener('click', () => setPlaying(!playing));
  // Space plays and pauses, the arrows step a frame, except while typing in a control.
  document.addEventListener('keydown', e => {
    if (e.target.closest && e.target.closest('input, select, textarea, button')) return;
    if (e.key === ' ') { e.preventDefault(); setPlaying(!playing); }
    else if (e.key === 'ArrowRight' || e.key === 'ArrowLeft') {
      const times = DATA.replay.times;
      const [i, f] = viewer.frameAt ? viewer.frameAt(report.time) : [0, 0];
      const step = e.key === 'ArrowRight' ? 1 : (f > 0 ? 0 : -1);
      const j = Math.max(0, Math.min(times.length - 1, i + step));
      if (times.length) { e.preventDefault(); setPlaying(false); seek(times[j]); }
    }
  });
  slider.addEventListener('input', () => seek(duration * slider.value / 1000));
  document.getElementById('reset-view').addEventListener('click', () => viewer.resetView());

  function buildTimeline() {
    const bands = document.getElementById('bands'), ticks = document.getElementById('ticks');
    const pct = t => `${duration > 0 ? 100 * t / duration : 0}%`;
    for (const g of DATA.groundings || []) {
      bands.append(el('div', {class: 'band', title: `${g.end_effector} grounded on ${g.support} (r ${g.rotation_index}), ` +
                                `${fmt(g.start, 2)}-${fmt(g.end, 2)} s`,
                              style: `left:${pct(g.start)};width:${pct(g.end - g.start)};background:${eeColor(g.end_effector)}`}));
    }
    for (const e of DATA.events || []) {
      ticks.append(el('div', {class: `tick ${e.kind}`, title: `${fmt(e.time, 2)} s: ${e.label}`,
                              style: `left:${pct(e.time)}`, onclick: () => seek(e.time)}));
    }
    const legend = document.getElementById('legend');
    legend.append('timeline:');
    for (const ee of eeNames) legend.append(el('span', {class: 'sw', style: `background:${eeColor(ee)}`}), `${ee} grounded`);
    legend.append(el('span', {class: 'sw', style: 'background:#2a9d3a'}), 'latch',
                  el('span', {class: 'sw', style: 'background:#e07b00'}), 'unlatch');
    legend.append('  \u00b7  3D:');
    for (const [role, rgb] of Object.entries(Viewer3D.COLORS)) {
      legend.append(el('span', {class: 'sw', style: `background:rgb(${rgb.join(',')})`}), role.replace('_', ' '));
    }
    legend.append(el('span', {class: 'sw', style: 'background:#c0392b'}), 'rotation index 1');
  }

  // ---- summary ---------------------------------------------------------------------------
  function table(headers, rows, times) {
    const t = el('table', {}, el('tr', {}, ...headers.map(h => el('th', {}, h))));
    rows.forEach((row, i) => {
      const attrs = times ? {class: 'seek', title: `show ${fmt(times[i], 2)} s in the replay`,
                             onclick: () => seek(times[i])} : {};
      t.append(el('tr', attrs, ...row.map(c => el('td', typeof c === 'number' ? {class: 'num'} : {}, c))));
    });
    return t;
  }

  function buildSummary() {
    const s = DATA.summary || {}, v = DATA.validation;
    const box = document.getElementById('summary');
    document.getElementById('title').textContent = DATA.title || 'locoman plan';
    document.getElementById('subtitle').textContent =
      `robot ${DATA.robot} \u00b7 scene ${DATA.scene} \u00b7 task ${s.task || '-'} \u00b7 ${fmt(duration, 2)} s`;
    const verdict = !v ? el('span', {class: 'verdict none'}, 'not validated')
      : el('span', {class: `verdict ${v.valid ? 'valid' : 'invalid'}`}, v.valid ? 'VALID' : 'INVALID');
    const margin = r => `${fmt(r)} (margin ${fmt(100 * (1 - r), 1)} %)`;
    const kv = [['task', s.task], ...(s.assembly ? [['assembly', s.assembly]] : []),
                ['cost', fmt(s.cost, 4)], ['walking steps', s.walking_steps],
                ['segments', s.segments], ['max torque ratio', margin(s.max_torque_ratio)],
                ['max SI load ratio', margin(s.max_wrench_ratio)],
                ['margin planned', s.margin == null ? '-' : `${fmt(100 * s.margin, 1)} % of every limit`],
                ['velocity, acceleration margin kept', s.velocity_margin == null ? '-' :
                 `${fmt(100 * s.velocity_margin, 1)} %, ${fmt(100 * s.acceleration_margin, 1)} %`]];
    box.append(el('p', {}, 'validation: ', verdict, v && v.error ? `  ${v.error}` : ''));
    box.append(el('table', {class: 'kv'}, ...kv.map(([k, x]) => el('tr', {}, el('td', {}, k), el('td', {}, x ?? '-')))));
    if (v) {
      const vk = [['max torque ratio (simulated)', fmt(v.max_torque_ratio)],
                  ['max SI load ratio (simulated)', fmt(v.max_wrench_ratio)],
                  ['max velocity ratio', fmt(v.max_velocity_ratio)], ['max acceleration ratio', fmt(v.max_acceleration_ratio)],
                  ['min clearance', `${fmt(v.min_clearance, 4)} m ${v.clearance_pair || ''}`],
                  ['attempts', (v.attempts || []).join('; ') || '-']];
      box.append(el('h3', {}, 'Validation'),
                 el('table', {class: 'kv'}, ...vk.map(([k, x]) => el('tr', {}, el('td', {}, k), el('td', {}, x)))));
      const tol = Object.entries(v.tolerances || {});
      if (tol.length) box.append(el('h3', {}, 'Tolerances'), table(['name', 'value'], tol.map(([k, x]) => [k, x])));
      const viol = v.violations || [];
      box.append(el('h3', {}, `Violations (${viol.length})`));
      if (viol.length) {
        box.append(table(['time [s]', 'code', 'subject', 'value', 'limit', 'message'],
                         viol.map(x => [fmt(x.time, 3), x.code, x.subject, fmt(x.value, 4), fmt(x.limit, 4), x.message]),
                         viol.map(x => x.time)));
      } else box.append(el('p', {class: 'note'}, 'none'));
    }
    const d = DATA.dispersions;
    if (d) {
      box.append(el('h3', {}, `Dispersion study: ${d.valid} of ${d.samples} valid ` +
                              `(${fmt(100 * d.valid / Math.max(d.samples, 1), 1)} %), seed ${d.seed}`));
      box.append(table(['magnitude', 'value'], Object.entries(d.magnitudes || {})));
      box.append(table(['worst', 'ratio of its limit', 'sample'],
                       Object.entries(d.worst || {}).map(([k, x]) => [k, fmt(x.ratio, 4), x.sample])));
      box.append(table(['violation', 'samples'], Object.entries(d.by_violation || {})));
      box.append(el('p', {}, `first failing sample: ${d.first_failing < 0 ? 'none' : d.first_failing}` +
                             `; samples run again: ${d.retried}`));
    }
    const steps = s.steps || [];
    box.append(el('h3', {}, `Steps (${steps.length}, click one to see it)`));
    box.append(table(['#', 'kind', 'phase', 'contact', 'start [s]', 'end [s]', 'grounded', 'moving', 'from', 'to',
                      'torque', 'SI load', 'cost'],
                     steps.map((x, i) => [i + 1, x.kind, x.phase, x.contact_index, fmt(x.start, 2), fmt(x.end, 2),
                                          x.grounded, x.moving, x.from, x.to, fmt(x.max_torque_ratio),
                                          fmt(x.max_wrench_ratio), fmt(x.cost, 4)]),
                     steps.map(x => x.start)));
    const latches = s.latch_commands || [];
    box.append(el('h3', {}, `Latch commands (${latches.length})`));
    box.append(table(['time [s]', 'command', 'a', 'b', 'rotation index'],
                     latches.map(x => [fmt(x.time, 3), x.latch ? 'latch' : 'unlatch', x.a, x.b, x.rotation_index]),
                     latches.map(x => x.time)));
  }

  // ---- time plots ------------------------------------------------------------------------
  const cursorPlots = [];  // [plot div, its cursor element]
  const plotJobs = [];

  function timeShapes(withSwitches) {
    const shapes = (DATA.groundings || []).map(g => ({
      type: 'rect', xref: 'x', yref: 'paper', x0: g.start, x1: g.end, y0: 0, y1: 1, layer: 'below',
      line: {width: 0}, fillcolor: eeColor(g.end_effector), opacity: 0.12}));
    if (withSwitches) {
      (DATA.groundings || []).slice(1).forEach(g => shapes.push({
        type: 'line', xref: 'x', yref: 'paper', x0: g.start, x1: g.start, y0: 0, y1: 1,
        line: {color: '#555', width: 1.5, dash: 'dot'}}));
    }
    return shapes;
  }

  const hline = y => ({type: 'line', xref: 'paper', yref: 'y', x0: 0, x1: 1, y0: y, y1: y,
                       line: {color: '#c0392b', width: 1.2, dash: 'dash'}});

  function addPlot(parent, id, title, traces, shapes, yTitle) {
    const div = el('div', {id, class: 'plot'});
    const cursor = el('div', {class: 'cursor'});
    parent.append(el('div', {class: 'plot-box'}, div, cursor));
    // A fixed right margin for the legends, so every time plot's axis spans the same width.
    const layout = {title: {text: title, font: {size: 14}}, margin: {l: 60, r: 160, t: 36, b: 40},
                    xaxis: {title: {text: 't [s]'}, range: [0, duration]}, yaxis: {title: {text: yTitle}},
                    shapes, hovermode: 'x unified', legend: {font: {size: 11}, x: 1.01, xanchor: 'left'},
                    showlegend: true};
    plotJobs.push(Plotly.newPlot(div, traces, layout, {displaylogo: false, responsive: true}).then(() => {
      div.on('plotly_click', ev => { if (ev.points && ev.points.length) seek(Number(ev.points[0].x)); });
      div.on('plotly_relayout', () => placeCursor(div, cursor, report.time));
    }));
    cursorPlots.push([div, cursor]);
    report.plots.push(id);
  }

  // The time cursor is an element over the plot, not a plotly shape: a relayout of every
  // plot costs tens of milliseconds each, too slow to follow the replay frame by frame.
  // Its place comes from plotly's axis (l2p, _offset, _length: internal, but stable since
  // plotly.js 1.x; the version is pinned with the wheel).
  function placeCursor(div, cursor, t) {
    const full = div._fullLayout;
    const xa = full && full.xaxis, ya = full && full.yaxis;
    if (!xa || !ya || typeof xa.l2p !== 'function') { cursor.style.display = 'none'; return; }
    const [lo, hi] = xa.range;
    if (t < Math.min(lo, hi) || t > Math.max(lo, hi)) { cursor.style.display = 'none'; return; }
    cursor.style.display = 'block';
    cursor.style.left = `${xa._offset + xa.l2p(t)}px`;
    cursor.style.top = `${ya._offset}px`;
    cursor.style.height = `${ya._length}px`;
  }

  function moveCursors(t) {
    for (const [div, cursor] of cursorPlots) placeCursor(div, cursor, t);
  }
  window.addEventListener('resize', () => requestAnimationFrame(() => moveCursors(report.time)));

  const line = (x, y, name, color, dashed, group) => ({
    type: 'scatter', mode: 'lines', x, y, name, legendgroup: group || name,
    line: {color, width: dashed ? 1.3 : 1.6, dash: dashed ? 'dash' : 'solid'}});

  function buildJointPlots() {
    const parent = document.getElementById('joint-plots');
    const joints = (DATA.series || {}).joints;
    if (!joints) { parent.append(el('p', {class: 'note'}, 'no joint series')); return; }
    const simJoints = DATA.simulated && DATA.simulated.joints;
    const quantities = [['torque_ratio', 'torque', 'torque / limit'], ['velocity_ratio', 'velocity', 'velocity / limit'],
                        ['acceleration_ratio', 'acceleration', 'acceleration / limit']];
    for (const chain of joints.chains) {
      const sim = simJoints ? simJoints.chains.find(c => c.name === chain.name) : null;
      for (const [key, word, yTitle] of quantities) {
        const traces = chain.joints.map((j, i) => line(joints.times, chain[key][i], j, PALETTE[i % PALETTE.length], false, j));
        if (sim && sim[key]) {
          sim.joints.forEach((j, i) => {
            const k = chain.joints.indexOf(j);
            traces.push(Object.assign(line(simJoints.times, sim[key][i], `${j} (simulated)`,
                                           PALETTE[(k < 0 ? i : k) % PALETTE.length], true, j),
                                      {showlegend: false}));  // one legend entry a joint
          });
        }
        addPlot(parent, `plot-${word}-${chain.name}`, `${chain.name}: joint ${word} / limit` + (sim ? ' (dashed: simulated)' : ''),
                traces, timeShapes(false).concat([hline(1), hline(-1)]), yTitle);
      }
    }
  }

  function buildSiPlots() {
    const parent = document.getElementById('si-plots');
    const si = (DATA.series || {}).si_load;
    if (!si) { parent.append(el('p', {class: 'note'}, 'no SI load series')); return; }
    const sim = DATA.simulated && DATA.simulated.si_load;
    const lim = si.limits || {};
    parent.append(el('p', {class: 'note'}, `The robot's load on the SI it stands on, in that SI's frame. ` +
                     `Limits: axial ${fmt(lim.axial, 0)} N, shear ${fmt(lim.shear, 0)} N, bending ${fmt(lim.bending, 0)} N m, ` +
                     `torsion ${fmt(lim.torsion, 0)} N m; dotted lines: grounding switches.`));
    const groups = [
      ['plot-si-ratios', 'ratios', ['axial', 'shear', 'bending', 'torsion'], 'load / limit',
       'grounded SI: load ratios', [hline(1)]],
      ['plot-si-force', 'force', ['fx', 'fy', 'fz'], 'force [N]', "the robot's force on the grounded SI (SI frame)", []],
      ['plot-si-moment', 'moment', ['mx', 'my', 'mz'], 'moment [N m]', "the robot's moment on the grounded SI (SI frame)", []],
    ];
    for (const [id, key, names, yTitle, title, extra] of groups) {
      const traces = names.map((n, i) => line(si.times, si[key][n], n, PALETTE[i], false, n));
      if (sim && sim[key]) {
        names.forEach((n, i) => {
          if (sim[key][n]) traces.push(Object.assign(line(sim.times, sim[key][n], `${n} (simulated)`, PALETTE[i], true, n),
                                                     {showlegend: false}));
        });
      }
      addPlot(parent, id, title + (sim ? ' (dashed: simulated)' : ''), traces, timeShapes(true).concat(extra), yTitle);
    }
  }

  // ---- locomotion graph ------------------------------------------------------------------
  function principalPlane(points) {
    // The two directions along which the points spread most (power iteration with deflation).
    const n = points.length || 1;
    const mean = [0, 1, 2].map(i => points.reduce((m, p) => m + p[i], 0) / n);
    const C = [[0, 0, 0], [0, 0, 0], [0, 0, 0]];
    for (const p of points) for (let i = 0; i < 3; i++) for (let j = 0; j < 3; j++) C[i][j] += (p[i] - mean[i]) * (p[j] - mean[j]);
    const axes = [];
    for (const guess of [[1, 0.3, 0.1], [0.2, 1, 0.1]]) {
      let v = guess;
      for (let it = 0; it < 100; it++) {
        let w = [0, 1, 2].map(i => C[i][0] * v[0] + C[i][1] * v[1] + C[i][2] * v[2]);
        for (const a of axes) { const d = w[0] * a[0] + w[1] * a[1] + w[2] * a[2]; w = w.map((x, i) => x - d * a[i]); }
        const len = Math.hypot(...w);
        if (len < 1e-12) break;
        v = w.map(x => x / len);
      }
      for (const a of axes) { const d = v[0] * a[0] + v[1] * a[1] + v[2] * a[2]; v = v.map((x, i) => x - d * a[i]); }
      const len = Math.hypot(...v);
      axes.push(len > 1e-9 ? v.map(x => x / len) : (axes.length ? [0, 1, 0] : [1, 0, 0]));
    }
    return p => axes.map(a => (p[0] - mean[0]) * a[0] + (p[1] - mean[1]) * a[1] + (p[2] - mean[2]) * a[2]);
  }

  function buildGraph() {
    const parent = document.getElementById('graph-plot');
    const g = DATA.graph;
    if (!g) { parent.append(el('p', {class: 'note'}, 'no locomotion graph in this plan file')); return; }
    const supportPos = {};
    for (const s of DATA.replay.supports || []) supportPos[s.id] = s.pose.slice(0, 3);
    const pts = g.nodes.map(n => n.position).concat(g.edges.filter(e => e.to === null && supportPos[e.to_support]).map(e => supportPos[e.to_support]));
    const proj = principalPlane(pts.length ? pts : [[0, 0, 0]]);
    // Contact states at the same support (another end effector or rotation index) sit on a
    // small circle around it, so each one stays visible and clickable.
    const all = pts.map(proj);
    const span = Math.max(1e-3, ...[0, 1].map(i => Math.max(...all.map(p => p[i])) - Math.min(...all.map(p => p[i]))));
    const bySpot = {};
    g.nodes.forEach(n => { const key = n.position.map(x => x.toFixed(3)).join(','); (bySpot[key] = bySpot[key] || []).push(n); });
    const xy = {};
    for (const group of Object.values(bySpot)) {
      group.forEach((n, k) => {
        const p = proj(n.position);
        const r = group.length > 1 ? 0.035 * span : 0, a = 2 * Math.PI * k / group.length;
        xy[n.id] = [p[0] + r * Math.cos(a), p[1] + r * Math.sin(a)];
      });
    }
    const target = e => (e.to !== null && xy[e.to]) ? xy[e.to] : (supportPos[e.to_support] ? proj(supportPos[e.to_support]) : null);
    const STATUS = {planned: ['#2b7bba', 'solid'], failed: ['#d62728', 'dash'], no_ik: ['#ff7f0e', 'dot'], not_tried: ['#b0b0b0', 'dot']};
    const traces = [];
    const path = {x: [], y: []};
    for (const e of g.edges) {
      const a = xy[e.from], b = target(e);
      if (a && b && e.on_path) { path.x.push(a[0], b[0], null); path.y.push(a[1], b[1], null); }
    }
    traces.push({type: 'scatter', mode: 'lines', x: path.x, y: path.y, name: 'chosen path', hoverinfo: 'skip',
                 line: {color: '#111', width: 6}, opacity: 0.35});
    const mids = {x: [], y: [], text: []};
    for (const [status, [color, dash]] of Object.entries(STATUS)) {
      const x = [], y = [];
      for (const e of g.edges.filter(e => e.status === status)) {
        const a = xy[e.from], b = target(e);
        if (!a || !b) continue;
        x.push(a[0], b[0], null); y.push(a[1], b[1], null);
        mids.x.push((a[0] + b[0]) / 2); mids.y.push((a[1] + b[1]) / 2);
        mids.text.push(`edge ${e.from} \u2192 ${e.to === null ? e.to_support : e.to}: ${status}, cost ${fmt(e.cost, 4)}`);
      }
      // Many steps not tried hide the graph: they wait behind their legend entry.
      const hidden = status === 'not_tried' && x.length / 3 > 30;
      traces.push({type: 'scatter', mode: 'lines', x, y, name: `edge ${status.replace('_', ' ')}`, hoverinfo: 'skip',
                   line: {color, width: 1.8, dash}, visible: hidden ? 'legendonly' : true});
    }
    traces.push({type: 'scatter', mode: 'markers', x: mids.x, y: mids.y, text: mids.text, hoverinfo: 'text',
                 marker: {size: 8, color: 'rgba(0,0,0,0)'}, showlegend: false, name: 'edges'});
    // Supports that an edge points at but no contact state reached: where the edge ends.
    const reached = new Set(g.nodes.map(n => n.support));
    const unreached = [...new Set(g.edges.filter(e => e.to === null && supportPos[e.to_support] &&
                                                 !reached.has(e.to_support)).map(e => e.to_support))];
    traces.push({type: 'scatter', mode: 'markers', name: 'support not reached',
                 x: unreached.map(id => proj(supportPos[id])[0]), y: unreached.map(id => proj(supportPos[id])[1]),
                 text: unreached, hoverinfo: 'text', marker: {size: 7, color: '#c8c8c8', line: {color: '#888', width: 1}}});
    const nodeTrace = (nodes, name, marker) => ({
      type: 'scatter', mode: 'markers+text', name, x: nodes.map(n => xy[n.id][0]), y: nodes.map(n => xy[n.id][1]),
      text: nodes.map(n => (n.on_path || n.start || n.goal) ? n.support : ''), textposition: 'top center',
      textfont: {size: 10}, hoverinfo: 'text', marker,
      hovertext: nodes.map(n => `node ${n.id}: ${n.label}<br>${n.end_effector} on ${n.support}, r ${n.rotation_index}` +
                               `<br>cost ${fmt(n.cost, 4)}${n.expanded ? ', expanded' : ', explored'}` +
                               `${n.start ? ', start' : ''}${n.goal ? ', goal' : ''}${n.on_path ? ', on path' : ''}`)});
    const plain = g.nodes.filter(n => !n.start && !n.goal);
    traces.push(nodeTrace(plain.filter(n => n.expanded), 'expanded', {size: 11, color: '#2b7bba', line: {color: '#124', width: 1}}));
    traces.push(nodeTrace(plain.filter(n => !n.expanded), 'explored', {size: 11, color: '#fff', line: {color: '#2b7bba', width: 2}}));
    traces.push(nodeTrace(g.nodes.filter(n => n.start), 'start', {size: 14, symbol: 'square', color: '#2a9d3a'}));
    traces.push(nodeTrace(g.nodes.filter(n => n.goal), 'goal', {size: 17, symbol: 'star', color: '#e0572b'}));
    const div = el('div', {id: 'plot-graph', class: 'plot graph'});
    parent.append(div);
    const layout = {title: {text: `${g.nodes.length} contact states, ${g.edges.length} edges (support positions projected on their principal plane)`,
                            font: {size: 14}},
                    margin: {l: 40, r: 20, t: 40, b: 30}, hovermode: 'closest',
                    xaxis: {zeroline: false, title: {text: 'm'}}, yaxis: {zeroline: false, scaleanchor: 'x', title: {text: 'm'}}};
    plotJobs.push(Plotly.newPlot(div, traces, layout, {displaylogo: false, responsive: true}));
    report.plots.push('plot-graph');
  }

  // ---- start -----------------------------------------------------------------------------
  const fail = (what, err) => console.error(`locoman report: ${what} failed: ${err && err.stack || err}`);
  try { buildSummary(); } catch (err) { fail('the summary', err); }
  try { buildTimeline(); } catch (err) { fail('the timeline', err); }
  try { buildJointPlots(); buildSiPlots(); } catch (err) { fail('the plots', err); }
  try { buildGraph(); } catch (err) { fail('the locomotion graph', err); }
  seek(0);
  Promise.all(plotJobs).then(() => { moveCursors(0); report.ready = true; },
                             err => fail('plotting', err));
})();
