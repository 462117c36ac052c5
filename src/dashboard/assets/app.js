// regimewatch dashboard: renders the monitor's state as the server reports it; computes
// nothing about the math. No outside URL: everything comes from this server.
'use strict';

const SVGNS = 'http://www.w3.org/2000/svg';
const COLORS = ['#4a6fa5', '#c8553d', '#2a9d8f', '#8e6c8a', '#e9c46a', '#6c757d', '#588157', '#bc6c25'];

// An element with attributes and children (strings become text: never parsed as HTML).
function el(tag, attrs, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v !== undefined && v !== null) e.setAttribute(k, v);
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined) continue;
    e.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return e;
}

function s(tag, attrs, text) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function num(x, digits = 3) {
  return x === null || x === undefined || !Number.isFinite(Number(x)) ? '—' : Number(x).toFixed(digits);
}

function streamPath(name) {
  return name.split('/').map(encodeURIComponent).join('/');
}

async function getJson(url) {
  const r = await fetch(url, { cache: 'no-store' });
  if (!r.ok) throw new Error(url + ': HTTP ' + r.status);
  return r.json();
}

// The weights table of a card: the final regime's with intervals when known, else the
// provisional ones, said to be provisional.
function weightsTable(names, current) {
  const fin = current && current.final;
  const prov = current && current.provisional;
  let weights = null, ci = null, caption;
  if (fin && Array.isArray(fin.weights)) {
    weights = fin.weights;
    ci = fin.weights_ci || null;
    const conf = fin.uncertainty && fin.uncertainty.confidence;
    caption = 'regime ' + (fin.start_label ?? '') + '–' + (fin.end_label ?? '') +
      (ci ? ' (' + Math.round((conf || 0.9) * 100) + '% interval)' : ' (no interval)');
  } else if (current && current.confirmed && current.confirmed.regime && Array.isArray(current.confirmed.regime.weights)) {
    const r = current.confirmed.regime;
    weights = r.weights;
    ci = r.weights_ci || null;
    const conf = r.uncertainty && r.uncertainty.confidence;
    caption = 'confirmed regime since ' + (r.start_label ?? '') + ', up to ' + (r.end_label ?? '') +
      (ci ? ' (' + Math.round((conf || 0.9) * 100) + '% interval)' : ' (no interval)');
  } else if (prov && Array.isArray(prov.weights)) {
    weights = prov.weights;
    caption = prov.provisional ? 'provisional: no interval yet' : 'current regime: no interval';
  } else {
    const why = prov && Array.isArray(prov.not_identified) && prov.not_identified.length
      ? ': ' + prov.not_identified.join('; ') : '';
    return el('p', { class: 'note' }, prov && prov.regimes === null
      ? 'no regime yet (fewer episodes than the minimum regime length)'
      : 'weights not identified for the current regime' + why);
  }
  const rows = weights.map((w, i) => el('tr', {},
    el('th', { scope: 'row' }, names[i] ?? ('ω' + (i + 1))),
    el('td', {}, num(w)),
    el('td', {}, ci && ci[i] ? '[' + num(ci[i][0]) + ', ' + num(ci[i][1]) + ']' : ''),
    el('td', {}, el('meter', { min: 0, max: 1, value: Number.isFinite(w) ? w : 0, 'aria-label': (names[i] ?? '') + ' weight' }))));
  return el('table', { class: 'weights' },
    el('caption', {}, caption),
    el('tbody', {}, rows));
}

function alarmText(a) {
  if (!a) return 'none';
  const what = a.confirmed === false ? 'provisional shift' : (a.kind === 'withdrawn' ? 'withdrawn' : 'confirmed change');
  const change = a.change_label ?? (a.new_change_labels ? a.new_change_labels.join(', ') : '');
  const ci = a.interval_labels ? ' [' + a.interval_labels[0] + '–' + a.interval_labels[1] + ']' : '';
  const p = a.evidence ? ', p = ' + num(a.evidence.p_value, 3) : '';
  return what + (change ? ' at ' + change : '') + ci + ' (after ' + a.label + p + ')';
}

function regimeText(c) {
  const cur = c.current || {};
  if (cur.confirmed) {
    const n = cur.confirmed.changes;
    const prov = cur.provisional;
    return 'since ' + (cur.confirmed.since_label ?? '—') + ' (' + n + ' confirmed change' + (n === 1 ? '' : 's') + ')' +
      (prov && prov.since_label ? '; provisional: ' + prov.regimes + ' regimes, last since ' + prov.since_label : '');
  }
  if (cur.provisional && cur.provisional.since_label) {
    return 'since ' + cur.provisional.since_label + ' (' + cur.provisional.regimes + ' regimes, not tested)';
  }
  return 'not enough episodes yet';
}

function healthText(h) {
  const parts = [];
  parts.push('lag ' + (h.lag_s === null ? '—' : num(h.lag_s, 1) + ' s'));
  parts.push('rate ' + (h.rate_per_min === null ? '—' : num(h.rate_per_min, 1) + '/min'));
  parts.push(h.gaps + ' gap' + (h.gaps === 1 ? '' : 's'));
  if (h.incomplete_episodes) parts.push(h.incomplete_episodes + ' incomplete');
  if (h.invalid_episodes) parts.push(h.invalid_episodes + ' invalid');
  if (h.decision_ms !== null && h.decision_ms !== undefined) parts.push('decided in ' + num(h.decision_ms, 1) + ' ms');
  if (h.dashboard_dropped_records) parts.push(h.dashboard_dropped_records + ' records not shown (dashboard behind)');
  return parts.join(' · ');
}

function card(c, link) {
  const title = link
    ? el('a', { href: '/stream/' + streamPath(c.name) }, c.name)
    : c.name;
  const alarm = c.last_alarm;
  return el('article', { class: 'card', 'data-stream': c.name, 'aria-label': 'stream ' + c.name },
    el('h3', {}, title, el('span', { class: 'phase ' + c.phase }, c.phase.replace('_', ' '))),
    el('dl', {},
      el('dt', {}, 'episodes'), el('dd', { class: 'episodes' }, String(c.episodes) + ' ' + c.unit),
      el('dt', {}, 'last'), el('dd', { class: 'last-label' }, c.last_label ?? '—'),
      el('dt', {}, 'regime'), el('dd', { class: 'regime' }, regimeText(c)),
      el('dt', {}, 'last alarm'), el('dd', { class: alarm && alarm.kind === 'appeared' ? 'alarm last-alarm' : 'last-alarm' }, alarmText(alarm)),
      el('dt', {}, 'health'), el('dd', { class: 'health' }, healthText(c.health))),
    weightsTable(c.feature_names, c.current));
}

function setConnection(state, text) {
  const e = document.getElementById('connection');
  if (!e) return;
  e.className = 'connection ' + state;
  e.textContent = text;
}

// The event feed, with a note when it drops and automatic reconnection (EventSource's own).
function listen(onChange, onResync) {
  const es = new EventSource('/api/events');
  es.addEventListener('open', () => setConnection('live', 'live'));
  es.addEventListener('error', () => setConnection('lost', 'connection lost; retrying…'));
  es.addEventListener('change', (m) => onChange(JSON.parse(m.data)));
  es.addEventListener('resync', () => onResync());
  return es;
}

// ---- the fleet overview ----------------------------------------------------------------

async function fleet() {
  const box = document.getElementById('cards');
  const empty = document.getElementById('empty');
  const put = (c) => {
    const old = box.querySelector('article[data-stream="' + CSS.escape(c.name) + '"]');
    const fresh = card(c, true);
    if (old) old.replaceWith(fresh); else box.append(fresh);
    empty.hidden = true;
  };
  const load = async () => {
    const data = await getJson('/api/streams');
    box.replaceChildren();
    data.streams.forEach(put);
    empty.hidden = data.streams.length > 0;
  };
  listen((ch) => put(ch.card), () => load().catch(console.error));
  await load();
}

// ---- one stream ------------------------------------------------------------------------

function axisLabels(g, xs, labels, y, every) {
  labels.forEach((l, i) => {
    if (i % every === 0 || i === labels.length - 1) {
      g.append(s('text', { x: xs(i), y, 'text-anchor': 'middle', 'font-size': 11, fill: 'currentColor' }, l));
    }
  });
}

function timelineSvg(v) {
  const pts = v.timeline;
  const n = pts.length;
  const W = 900, H = 150, L = 40, R = 20, T = 20;
  const svg = s('svg', { viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-labelledby': 'timeline-desc' });
  const desc = s('title', { id: 'timeline-desc' });
  svg.append(desc);
  if (n === 0) { desc.textContent = 'no episode yet'; return svg; }
  const labels = pts.map((p) => p.label);
  const pos = new Map(labels.map((l, i) => [l, i]));
  const w = (W - L - R) / n;
  const xs = (i) => L + (i + 0.5) * w;
  // regimes of the watched segmentation after the last episode
  const status = v.status || {};
  const cps = (status.change_labels || []).map((l) => pos.get(l)).filter((i) => i !== undefined);
  const starts = [0, ...cps];
  starts.forEach((a, j) => {
    const b = j + 1 < starts.length ? starts[j + 1] : n;
    svg.append(s('rect', { x: L + a * w, y: T, width: (b - a) * w, height: 40, fill: COLORS[j % COLORS.length], opacity: 0.55 },
    ));
    const label = (b - a) * w > 110 ? 'regime ' + (j + 1) + ' from ' + labels[a] : ((b - a) * w > 40 ? labels[a] : '');
    svg.append(s('text', { x: L + a * w + 3, y: T + 14, 'font-size': 11, fill: 'currentColor' }, label));
  });
  // confirmed changes with their intervals (from the alarms)
  const confirmed = (status.confirmation && status.confirmation.confirmed) || [];
  const intervals = new Map();
  for (const a of v.alarms) {
    if (a.confirmed !== false && a.kind === 'appeared' && a.interval) intervals.set(a.change_point, a.interval);
  }
  for (const c of confirmed) {
    const i = pos.get(c.label);
    if (i === undefined) continue;
    const ci = intervals.get(c.position);
    if (ci) {
      svg.append(s('rect', { x: L + (ci[0] - (pts[0].episode)) * w, y: T - 8, width: (ci[1] - ci[0] + 1) * w, height: 70, fill: '#b42318', opacity: 0.15 }));
    }
    svg.append(s('line', { x1: L + i * w, x2: L + i * w, y1: T - 8, y2: T + 62, stroke: '#b42318', 'stroke-width': 2 }));
    svg.append(s('text', { x: L + i * w + 3, y: T + 58, 'font-size': 11, fill: '#b42318' }, 'confirmed ' + c.label));
  }
  // where each episode's current regime started when it arrived
  const y0 = T + 75;
  pts.forEach((p, i) => {
    const a = p.since_label !== null ? pos.get(p.since_label) : undefined;
    if (a === undefined) return;
    svg.append(s('line', { x1: L + a * w, x2: xs(i), y1: y0 + (i % 3) * 3, y2: y0 + (i % 3) * 3, stroke: '#57606a', 'stroke-width': 1, opacity: 0.5 }));
  });
  axisLabels(svg, xs, labels, H - 8, Math.max(1, Math.ceil(n / 12)));
  desc.textContent = `${n} ${v.unit} from ${labels[0]} to ${labels[n - 1]}; ${starts.length} regime(s) in the watched segmentation; ${confirmed.length} confirmed change(s)`;
  return svg;
}

function weightsSvg(v) {
  const pts = v.timeline;
  const n = pts.length;
  const names = v.feature_names;
  const W = 900, H = 260, L = 40, R = 140, T = 15, B = 30;
  const svg = s('svg', { viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-labelledby': 'weights-desc' });
  const desc = s('title', { id: 'weights-desc' }, `weights of ${names.join(', ')} over ${n} ${v.unit}`);
  svg.append(desc);
  if (n === 0) return svg;
  const labels = pts.map((p) => p.label);
  const xs = (i) => L + (n === 1 ? 0.5 : i / (n - 1)) * (W - L - R);
  const ys = (w) => T + (1 - w) * (H - T - B);
  // the final regimes' intervals, as bands over their spans
  const regimes = (v.summary && ((v.summary.confirmed && v.summary.confirmed.regimes) ||
    (v.summary.sink && v.summary.sink.confirmed_regimes) || (v.summary.penalized && v.summary.penalized.regimes))) ||
    (v.confirmed_regimes && v.confirmed_regimes.regimes) || [];
  const pos = new Map(labels.map((l, i) => [l, i]));
  for (const r of regimes) {
    if (!r.weights_ci) continue;
    const a = pos.get(r.start_label ?? String(r.start)), b = pos.get(r.end_label ?? String(r.end));
    if (a === undefined || b === undefined) continue;
    r.weights_ci.forEach((ci, f) => {
      svg.append(s('rect', { x: xs(a), y: ys(ci[1]), width: Math.max(2, xs(b) - xs(a)), height: Math.max(1, ys(ci[0]) - ys(ci[1])), fill: COLORS[f % COLORS.length], opacity: 0.18 }));
    });
  }
  for (const t of [0, 0.5, 1]) {
    svg.append(s('line', { x1: L, x2: W - R, y1: ys(t), y2: ys(t), stroke: '#d0d7de' }));
    svg.append(s('text', { x: L - 6, y: ys(t) + 4, 'text-anchor': 'end', 'font-size': 11, fill: 'currentColor' }, t.toFixed(1)));
  }
  names.forEach((name, f) => {
    let d = '';
    pts.forEach((p, i) => {
      const w = p.weights ? p.weights[f] : null;
      if (w === null || w === undefined || !Number.isFinite(w)) { d += ' '; return; }
      d += (d.endsWith(' ') || d === '' ? 'M' : 'L') + xs(i).toFixed(1) + ',' + ys(w).toFixed(1);
    });
    svg.append(s('path', { d: d.trim(), fill: 'none', stroke: COLORS[f % COLORS.length], 'stroke-width': 2 }));
    svg.append(s('text', { x: W - R + 8, y: T + 14 + f * 16, 'font-size': 12, fill: COLORS[f % COLORS.length], class: 'feature-name' }, name));
  });
  axisLabels(svg, xs, labels, H - 8, Math.max(1, Math.ceil(n / 12)));
  return svg;
}

function lossSvg(v) {
  const status = v.status || {};
  let loss = status.loss;
  if (!Array.isArray(loss) && v.summary) {
    const segs = v.summary.segmentations || (v.summary.sink && v.summary.sink.segmentation && v.summary.sink.segmentation.segmentations);
    if (segs) loss = segs.map((k) => k.total_cost);
  }
  const W = 420, H = 200, L = 60, R = 15, T = 15, B = 30;
  const svg = s('svg', { viewBox: `0 0 ${W} ${H}`, width: W, height: H, role: 'img', 'aria-labelledby': 'loss-desc' });
  const desc = s('title', { id: 'loss-desc' }, 'no loss curve yet');
  svg.append(desc);
  if (!Array.isArray(loss) || loss.every((x) => x === null)) return svg;
  const vals = loss.map((x) => (x === null ? NaN : x));
  const finite = vals.filter(Number.isFinite);
  const lo = Math.min(...finite), hi = Math.max(...finite);
  const xs = (k) => L + (vals.length === 1 ? 0.5 : k / (vals.length - 1)) * (W - L - R);
  const ys = (y) => T + (hi === lo ? 0.5 : (hi - y) / (hi - lo)) * (H - T - B);
  let d = '';
  vals.forEach((y, k) => {
    if (!Number.isFinite(y)) return;
    d += (d ? 'L' : 'M') + xs(k).toFixed(1) + ',' + ys(y).toFixed(1);
    svg.append(s('circle', { cx: xs(k), cy: ys(y), r: 3, fill: '#4a6fa5' }));
    svg.append(s('text', { x: xs(k), y: H - 10, 'text-anchor': 'middle', 'font-size': 11, fill: 'currentColor' }, String(k + 1)));
  });
  svg.append(s('path', { d, fill: 'none', stroke: '#4a6fa5', 'stroke-width': 2 }));
  svg.append(s('text', { x: L - 6, y: ys(hi) + 4, 'text-anchor': 'end', 'font-size': 11, fill: 'currentColor' }, hi.toPrecision(3)));
  svg.append(s('text', { x: L - 6, y: ys(lo) + 4, 'text-anchor': 'end', 'font-size': 11, fill: 'currentColor' }, lo.toPrecision(3)));
  desc.textContent = 'optimal loss for k = 1..' + vals.length + ' regimes';
  return svg;
}

function alarmRows(v) {
  return v.alarms.map((a) => {
    const e = a.evidence || {};
    const what = a.confirmed === false ? 'provisional shift (not tested)' : (a.kind === 'withdrawn' ? 'withdrawn' : 'confirmed change');
    const change = a.change_label ?? (a.new_change_labels ? a.new_change_labels.join(', ') : '');
    return el('tr', { class: a.confirmed === false ? 'provisional' : 'alarm-row' },
      el('td', {}, a.label ?? ''),
      el('td', {}, what),
      el('td', {}, change),
      el('td', {}, a.interval_labels ? a.interval_labels[0] + '–' + a.interval_labels[1] : ''),
      el('td', {}, num(e.statistic, 2)),
      el('td', {}, num(e.threshold, 2)),
      el('td', {}, num(e.p_value, 3)),
      el('td', {}, num(e.pointwise_p_value, 3)),
      el('td', {}, a.reason ?? a.message ?? ''));
  });
}

function logRows(v) {
  return [...v.log].reverse().map((l) => el('tr', {},
    el('td', {}, new Date(l.at_ms).toLocaleTimeString()),
    el('td', {}, l.event.replaceAll('_', ' ')),
    el('td', {}, l.label ?? ''),
    el('td', {}, l.message)));
}

async function streamPage() {
  const name = location.pathname.replace(/^\/stream\//, '').split('/').map(decodeURIComponent).join('/');
  document.getElementById('stream-name').textContent = name;
  document.title = 'regimewatch — ' + name;
  const url = '/api/streams/' + streamPath(name);
  const render = (v) => {
    document.getElementById('card').replaceChildren(card(v.card, false));
    document.getElementById('timeline').replaceChildren(timelineSvg(v));
    document.getElementById('weights').replaceChildren(weightsSvg(v));
    document.getElementById('loss').replaceChildren(lossSvg(v));
    document.querySelector('#alarms tbody').replaceChildren(...alarmRows(v));
    if (v.alarms.length === 0) {
      document.querySelector('#alarms tbody').append(el('tr', {}, el('td', { colspan: 9 }, 'no alarm yet')));
    }
    document.querySelector('#log tbody').replaceChildren(...logRows(v));
  };
  // At most one fetch in flight and a few per second, however fast episodes arrive.
  let busy = false, again = false;
  const refresh = async () => {
    if (busy) { again = true; return; }
    busy = true;
    try {
      render(await getJson(url));
    } catch (e) {
      document.getElementById('card').replaceChildren(el('p', { class: 'note' }, 'no data for this stream yet (' + e.message + ')'));
    }
    setTimeout(() => { busy = false; if (again) { again = false; refresh(); } }, 250);
  };
  listen((ch) => { if (ch.stream === name) refresh(); }, refresh);
  await refresh();
}

// A page that fails says so where the operator looks, instead of going quietly stale.
function pageError(message) {
  setConnection('lost', 'page error: ' + message);
}
window.addEventListener('error', (e) => pageError(e.message));
window.addEventListener('unhandledrejection', (e) => pageError(String(e.reason)));

if (document.body.dataset.page === 'fleet') fleet().catch((e) => pageError(e.message));
else streamPage().catch((e) => pageError(e.message));
