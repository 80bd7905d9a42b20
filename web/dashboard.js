// skycover live dashboard: plain JS, no dependencies. Reads only the dashboard's JSON endpoints
// (with a read token when the service asks for one) and redraws every second. When it has drawn, it writes a machine-checkable summary into the
// data-rendered attribute of the body element (used by scripts/dashboard-test.sh).
(function () {
  'use strict';
  var REFRESH_MS = 1000;
  var FIELD_CELLS = 50;
  var CHARTS = [
    { key: 'coverage_interest', color: '#1f6fff', fmt: 3 },
    { key: 'connected_fraction', color: '#0a9b55', fmt: 3 },
    { key: 'energy_j', color: '#d9730d', fmt: 1 },
    { key: 'reward', color: '#8e44ad', fmt: 1 }
  ];
  var field = null; // { scenario, grid } or { scenario, grid: null } when unavailable
  // Swarms (id + scenario) whose scenario knows its field: they keep no belief to draw.
  var knowsField = {};
  var select = document.getElementById('swarm');
  var statusEl = document.getElementById('status');
  var summaryEl = document.getElementById('summary');
  var mapLegend = document.getElementById('field-legend');

  function hashSwarm() {
    var m = /(?:^#|&)swarm=([^&]*)/.exec(location.hash);
    return m ? decodeURIComponent(m[1]) : null;
  }

  // A service started with --tokens answers 401 without a token: the page then asks for a
  // read token once and keeps it in this tab's session storage (gone when the tab closes).
  var TOKEN_KEY = 'skycover-read-token';
  var login = document.getElementById('login');
  var tokenInput = document.getElementById('token');

  function storedToken() {
    try { return sessionStorage.getItem(TOKEN_KEY); } catch (e) { return null; }
  }

  function askForToken(message) {
    try { sessionStorage.removeItem(TOKEN_KEY); } catch (e) { /* storage off: ask each time */ }
    login.hidden = false;
    tokenInput.focus();
    return new Error(message);
  }

  login.addEventListener('submit', function (ev) {
    ev.preventDefault();
    var t = tokenInput.value.trim();
    if (!t) return;
    try { sessionStorage.setItem(TOKEN_KEY, t); } catch (e) { /* storage off */ }
    tokenInput.value = '';
    login.hidden = true;
    setStatus('');
    schedule(0);
  });

  function getJSON(url) {
    var t = storedToken();
    var headers = t ? { Authorization: 'Bearer ' + t } : {};
    return fetch(url, { cache: 'no-store', headers: headers }).then(function (r) {
      if (r.status === 401) throw askForToken('this service needs a read token');
      if (r.status === 403) throw askForToken('this token lacks the read scope: enter a read token');
      return r.json().then(function (j) {
        if (!r.ok) {
          var e = j && j.error ? j.error.code + ': ' + j.error.message : 'HTTP ' + r.status;
          throw new Error(e);
        }
        return j;
      });
    });
  }

  function setStatus(t) { statusEl.textContent = t || ''; }

  function updateSelect(swarms, chosen) {
    var ids = swarms.map(function (s) { return s.swarm_id; });
    var have = Array.prototype.map.call(select.options, function (o) { return o.value; });
    if (ids.join('\n') !== have.join('\n')) {
      while (select.firstChild) select.removeChild(select.firstChild);
      swarms.forEach(function (s) {
        var o = document.createElement('option');
        o.value = s.swarm_id;
        select.appendChild(o);
      });
    }
    swarms.forEach(function (s, i) {
      select.options[i].textContent = s.swarm_id + ' (' + s.scenario + ', ' + s.calls + ' calls)';
    });
    if (chosen !== null) select.value = chosen;
  }

  select.addEventListener('change', function () {
    location.hash = 'swarm=' + encodeURIComponent(select.value);
  });
  window.addEventListener('hashchange', function () { schedule(0); });

  // A perceptual ramp (turbo-like) for the heat map; t in [0, 1].
  var RAMP = [[48, 18, 59], [40, 188, 235], [164, 252, 60], [251, 128, 34], [122, 4, 3]];
  function heat(t) {
    t = Math.max(0, Math.min(1, t)) * (RAMP.length - 1);
    var i = Math.min(Math.floor(t), RAMP.length - 2), f = t - i, a = RAMP[i], b = RAMP[i + 1];
    return 'rgb(' + Math.round(a[0] + (b[0] - a[0]) * f) + ',' + Math.round(a[1] + (b[1] - a[1]) * f) + ',' +
      Math.round(a[2] + (b[2] - a[2]) * f) + ')';
  }

  function drawMap(st, grid) {
    var cv = document.getElementById('map');
    var ctx = cv.getContext('2d');
    var W = st.area.width, H = st.area.height;
    var size = Math.min(cv.width, cv.height), pad = 4;
    var s = (size - 2 * pad) / Math.max(W, H, 1e-9);
    function X(x) { return pad + x * s; }
    function Y(y) { return pad + (H - y) * s; } // north up
    ctx.clearRect(0, 0, cv.width, cv.height);
    ctx.save();
    ctx.beginPath();
    ctx.rect(X(0), Y(H), W * s, H * s);
    ctx.clip(); // discs and zones that reach past the area edge are cut at it
    ctx.fillStyle = '#30123b';
    ctx.fillRect(X(0), Y(H), W * s, H * s);
    var cells = 0;
    if (grid && grid.nx > 0 && grid.ny > 0) {
      // A scenario's field (values, max) or a swarm's belief (mean, unexplored): the belief's
      // mean on the same ramp, its unexplored ground veiled in grey.
      var values = grid.values || grid.mean.map(function (v) { return Math.max(0, v); });
      var max = grid.values ? grid.max : Math.max.apply(null, values);
      if (!(max > 0)) max = 1;
      for (var iy = 0; iy < grid.ny; iy++) {
        for (var ix = 0; ix < grid.nx; ix++) {
          var k = iy * grid.nx + ix;
          var x0 = X(ix * grid.cell_w), y0 = Y((iy + 1) * grid.cell_h);
          // +0.5 px overlap hides seams between cells
          var w = grid.cell_w * s + 0.5, h = grid.cell_h * s + 0.5;
          ctx.fillStyle = heat(values[k] / max);
          ctx.fillRect(x0, y0, w, h);
          if (grid.unexplored && grid.unexplored[k]) {
            ctx.fillStyle = 'rgba(128,128,128,0.55)';
            ctx.fillRect(x0, y0, w, h);
          }
          cells++;
        }
      }
    }
    // No-fly zones: hatched grey circles.
    (st.no_fly_zones || []).forEach(function (z) {
      ctx.beginPath();
      ctx.arc(X(z.x), Y(z.y), z.radius * s, 0, 2 * Math.PI);
      ctx.fillStyle = 'rgba(60,60,60,0.75)';
      ctx.fill();
      ctx.lineWidth = 2;
      ctx.strokeStyle = '#111';
      ctx.setLineDash([6, 4]);
      ctx.stroke();
      ctx.setLineDash([]);
    });
    var P = st.positions;
    // Sensing discs.
    ctx.lineWidth = 1;
    P.forEach(function (p) {
      ctx.beginPath();
      ctx.arc(X(p.x), Y(p.y), st.r_s * s, 0, 2 * Math.PI);
      ctx.fillStyle = 'rgba(255,255,255,0.16)';
      ctx.fill();
      ctx.strokeStyle = 'rgba(255,255,255,0.75)';
      ctx.stroke();
    });
    // Radio links.
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = 'rgba(255,255,255,0.9)';
    var links = 0;
    st.links.forEach(function (l) {
      var a = P[l[0]], b = P[l[1]];
      if (!a || !b) return;
      ctx.beginPath();
      ctx.moveTo(X(a.x), Y(a.y));
      ctx.lineTo(X(b.x), Y(b.y));
      ctx.stroke();
      links++;
    });
    // Commands: a short line along the heading, length proportional to speed.
    var cmd = {};
    st.commands.forEach(function (c) { cmd[c.id] = c; });
    ctx.strokeStyle = '#ffd400';
    ctx.lineWidth = 2;
    P.forEach(function (p) {
      var c = cmd[p.id];
      if (!c || !(c.speed > 0)) return;
      var len = 4 + c.speed * 0.8;
      ctx.beginPath();
      ctx.moveTo(X(p.x), Y(p.y));
      ctx.lineTo(X(p.x) + len * Math.cos(c.heading), Y(p.y) - len * Math.sin(c.heading));
      ctx.stroke();
    });
    // Position tracks: where the filter puts each UAV, inside a dashed circle holding it with
    // 95% probability (radius sqrt(2 ln 20) = 2.45 standard deviations per axis).
    var tracks = 0;
    ctx.lineWidth = 1.5;
    ctx.strokeStyle = '#00e5ff';
    ctx.setLineDash([3, 3]);
    (st.tracks || []).forEach(function (t) {
      ctx.beginPath();
      ctx.arc(X(t.x), Y(t.y), Math.max(2, 2.45 * t.sd_m * s), 0, 2 * Math.PI);
      ctx.stroke();
      tracks++;
    });
    ctx.setLineDash([]);
    // UAVs: connected small blue, disconnected large red; the sink a black square.
    var drawn = 0, lost = 0;
    P.forEach(function (p, i) {
      var x = X(p.x), y = Y(p.y);
      if (i === st.sink) {
        ctx.fillStyle = '#000';
        ctx.fillRect(x - 7, y - 7, 14, 14);
        ctx.lineWidth = 3;
        ctx.strokeStyle = '#ffd400';
        ctx.strokeRect(x - 7, y - 7, 14, 14);
        ctx.fillStyle = '#fff';
        ctx.font = 'bold 12px sans-serif';
        ctx.fillText('sink', x + 10, y - 8);
      } else if (st.connected[i]) {
        ctx.beginPath();
        ctx.arc(x, y, 5, 0, 2 * Math.PI);
        ctx.fillStyle = '#1f6fff';
        ctx.fill();
        ctx.lineWidth = 1.5;
        ctx.strokeStyle = '#fff';
        ctx.stroke();
      } else {
        ctx.beginPath();
        ctx.arc(x, y, 9, 0, 2 * Math.PI);
        ctx.fillStyle = '#e8112d';
        ctx.fill();
        ctx.lineWidth = 3;
        ctx.strokeStyle = '#fff';
        ctx.stroke();
        lost++;
      }
      drawn++;
    });
    ctx.restore();
    ctx.lineWidth = 1;
    ctx.strokeStyle = '#000';
    ctx.strokeRect(X(0), Y(H), W * s, H * s);
    return { uavs: drawn, links: links, disconnected: lost, cells: cells, tracks: tracks };
  }

  function fmt(v, d) {
    if (!isFinite(v)) return '-';
    var a = Math.abs(v);
    if (a >= 1e5) return v.toExponential(2);
    return v.toFixed(a >= 100 ? Math.min(d, 1) : d);
  }

  function drawChart(cv, spec, history) {
    var ctx = cv.getContext('2d');
    var w = cv.width, h = cv.height, l = 56, r = 8, t = 8, b = 20;
    ctx.clearRect(0, 0, w, h);
    var pts = history.filter(function (p) { return isFinite(p[spec.key]); });
    ctx.font = '11px sans-serif';
    ctx.fillStyle = '#555';
    if (pts.length === 0) {
      ctx.fillText('no data yet', l, h / 2);
      return 0;
    }
    var t0 = pts[0].time_ms, t1 = pts[pts.length - 1].time_ms;
    var lo = Infinity, hi = -Infinity;
    pts.forEach(function (p) { lo = Math.min(lo, p[spec.key]); hi = Math.max(hi, p[spec.key]); });
    if (spec.key === 'coverage_interest' || spec.key === 'connected_fraction') { lo = Math.min(lo, 0); hi = Math.max(hi, 1); }
    if (hi - lo < 1e-12) { hi += 0.5; lo -= 0.5; }
    var span = Math.max(t1 - t0, 1);
    function px(p, i) { return l + (pts.length === 1 ? 0.5 : (p.time_ms - t0) / span) * (w - l - r); }
    function py(v) { return t + (1 - (v - lo) / (hi - lo)) * (h - t - b); }
    ctx.strokeStyle = '#ddd';
    ctx.lineWidth = 1;
    ctx.beginPath();
    [lo, (lo + hi) / 2, hi].forEach(function (v) { ctx.moveTo(l, py(v)); ctx.lineTo(w - r, py(v)); });
    ctx.stroke();
    ctx.textAlign = 'right';
    ctx.fillText(fmt(hi, spec.fmt), l - 4, py(hi) + 4);
    ctx.fillText(fmt(lo, spec.fmt), l - 4, py(lo) + 4);
    ctx.textAlign = 'left';
    ctx.fillText(t1 > t0 ? '-' + ((t1 - t0) / 1000).toFixed(0) + ' s' : 'now', l, h - 5);
    ctx.textAlign = 'right';
    ctx.fillText('now: ' + fmt(pts[pts.length - 1][spec.key], spec.fmt), w - r, h - 5);
    ctx.textAlign = 'left';
    ctx.strokeStyle = spec.color;
    ctx.lineWidth = 2;
    ctx.beginPath();
    pts.forEach(function (p, i) {
      var x = px(p, i), y = py(p[spec.key]);
      if (i === 0) ctx.moveTo(x, y); else ctx.lineTo(x, y);
    });
    ctx.stroke();
    if (pts.length === 1) {
      ctx.fillStyle = spec.color;
      ctx.fillRect(px(pts[0]) - 2, py(pts[0][spec.key]) - 2, 4, 4);
    }
    return pts.length;
  }

  function drawCharts(history) {
    var canvases = document.querySelectorAll('canvas.chart');
    var drawn = 0, minPoints = Infinity;
    Array.prototype.forEach.call(canvases, function (cv) {
      var spec = CHARTS.filter(function (c) { return c.key === cv.getAttribute('data-key'); })[0];
      if (!spec) return;
      var n = drawChart(cv, spec, history);
      if (n > 0) drawn++;
      minPoints = Math.min(minPoints, n);
    });
    return { charts: drawn, points: isFinite(minPoints) ? minPoints : 0 };
  }

  function loadField(scenario) {
    if (field && field.scenario === scenario) return Promise.resolve(field.grid);
    return getJSON('/v1/scenarios/' + encodeURIComponent(scenario) + '/field?cells=' + FIELD_CELLS)
      .then(function (g) { field = { scenario: scenario, grid: g }; return g; },
        function () { field = { scenario: scenario, grid: null }; return null; }); // inline scenarios have no field endpoint
  }

  // What the map draws under the swarm: its belief when its scenario does not know the field
  // (GET /v1/swarms/{id}/field), else the scenario's field.
  function loadMapField(id, scenario) {
    var key = id + '\u0000' + scenario;
    if (knowsField[key]) return loadField(scenario).then(function (g) { return { grid: g, kind: g ? 'scenario' : 'none' }; });
    return getJSON('/v1/swarms/' + encodeURIComponent(id) + '/field').then(
      function (b) { return { grid: b, kind: 'belief' }; },
      function (e) {
        if (String(e && e.message).indexOf('no_belief') === 0) knowsField[key] = true;
        return loadField(scenario).then(function (g) { return { grid: g, kind: g ? 'scenario' : 'none' }; });
      });
  }

  var timer = null;
  function schedule(ms) {
    if (timer !== null) clearTimeout(timer);
    timer = setTimeout(tick, ms);
  }

  function tick() {
    timer = null;
    getJSON('/v1/swarms').then(function (list) {
      var wanted = hashSwarm();
      var ids = list.swarms.map(function (s) { return s.swarm_id; });
      var id = wanted !== null && ids.indexOf(wanted) >= 0 ? wanted : (ids.length ? ids[0] : null);
      updateSelect(list.swarms, id);
      if (id === null) {
        setStatus('no swarms yet: send POST /v1/plan with a swarm_id, or start skycover serve --demo');
        document.body.setAttribute('data-rendered', 'swarm= uavs=0 links=0 disconnected=0 cells=0 charts=0 points=0');
        return;
      }
      if (wanted !== null && wanted !== id) setStatus('swarm ' + wanted + ' not found; showing ' + id);
      else setStatus('');
      var enc = encodeURIComponent(id);
      return Promise.all([getJSON('/v1/swarms/' + enc + '/state'), getJSON('/v1/swarms/' + enc + '/metrics')])
        .then(function (r) {
          var st = r[0], met = r[1];
          return loadMapField(id, st.scenario).then(function (f) {
            var m = drawMap(st, f.grid);
            var c = drawCharts(met.history);
            var last = st.last;
            summaryEl.textContent = st.scenario + ' | ' + last.planner + ' | N=' + st.positions.length +
              ' | calls ' + st.calls + ' | coverage ' + fmt(last.coverage_interest, 3) +
              ' | connected ' + fmt(last.connected_fraction, 3) +
              (f.kind === 'belief' ? ' | belief: ' + fmt(100 * f.grid.unexplored_share, 0) + '% unexplored' : '');
            mapLegend.textContent = f.kind === 'belief' ? 'what the swarm believes (grey: unexplored)' : 'interest field';
            document.body.setAttribute('data-rendered',
              'swarm=' + id + ' uavs=' + m.uavs + ' links=' + m.links + ' disconnected=' + m.disconnected +
              ' cells=' + m.cells + ' field=' + f.kind + ' tracks=' + m.tracks + ' charts=' + c.charts +
              ' points=' + c.points);
          });
        });
    }).catch(function (e) {
      setStatus(String(e && e.message ? e.message : e));
    }).then(function () { if (login.hidden) schedule(REFRESH_MS); });
  }

  tick();
})();
