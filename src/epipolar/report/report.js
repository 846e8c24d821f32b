// epipolar report: epipolar explorer and 3D view. No library, no network.
// Coordinates: "original" = pixels of the images as given (OpenCV convention, pixel centres at
// integers); "display" = pixels of the embedded, possibly downscaled JPEG, u = s (x + 0.5) - 0.5 per
// axis; "canvas" = continuous canvas coordinates after the zoom / pan view transform,
// c = z (u + 0.5) + t (display pixel u covers [u - 0.5, u + 0.5] around its centre).
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("epipolar-data").textContent);
  var F = data.F;
  var LINE_COLOR = "#ff00ff";
  var state = {
    ready: false,
    F: F,
    model: data.model,
    images: data.images.map(function (im) {
      return { width: im.width, height: im.height, displayWidth: im.displayWidth,
               displayHeight: im.displayHeight, scale: im.scale };
    }),
    views: [{ z: 1, tx: 0, ty: 0 }, { z: 1, tx: 0, ty: 0 }],
    show: { inliers: true, outliers: true, epilines: false },
    last: null,
    scene: null
  };
  window.epipolarState = state;

  // ------------------------------------------------------------------ geometry
  function matVec(M, v) {
    return [M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2],
            M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2],
            M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2]];
  }
  function matTVec(M, v) {
    return [M[0][0] * v[0] + M[1][0] * v[1] + M[2][0] * v[2],
            M[0][1] * v[0] + M[1][1] * v[1] + M[2][1] * v[2],
            M[0][2] * v[0] + M[1][2] * v[1] + M[2][2] * v[2]];
  }
  // Epipolar line in the other image of point p (original px) of image i: l2 = F x1, l1 = F^T x2,
  // scaled so that a^2 + b^2 = 1 (then |a x + b y + c| is a distance in px).
  function epiline(i, p) {
    var x = [p[0], p[1], 1];
    var l = i === 0 ? matVec(F, x) : matTVec(F, x);
    var n = Math.hypot(l[0], l[1]);
    return n > 0 ? [l[0] / n, l[1] / n, l[2] / n] : l;
  }
  // End points of a x + b y + c = 0 inside [-0.5, w - 0.5] x [-0.5, h - 0.5], or null.
  function clipLine(l, w, h) {
    var a = l[0], b = l[1], c = l[2], x0 = -0.5, y0 = -0.5, x1 = w - 0.5, y1 = h - 0.5, found = [];
    if (Math.abs(b) > 1e-12) {
      [x0, x1].forEach(function (x) { var y = -(a * x + c) / b; if (y >= y0 && y <= y1) found.push([x, y]); });
    }
    if (Math.abs(a) > 1e-12) {
      [y0, y1].forEach(function (y) { var x = -(b * y + c) / a; if (x >= x0 && x <= x1) found.push([x, y]); });
    }
    var best = null, far = 0;
    for (var i = 0; i < found.length; i++) {
      for (var j = i + 1; j < found.length; j++) {
        var dd = Math.hypot(found[i][0] - found[j][0], found[i][1] - found[j][1]);
        if (dd > far) { far = dd; best = [found[i], found[j]]; }
      }
    }
    return best;
  }
  function toDisplay(i, p) {
    var s = state.images[i].scale;
    return [s[0] * (p[0] + 0.5) - 0.5, s[1] * (p[1] + 0.5) - 0.5];
  }
  function toOriginal(i, u) {
    var s = state.images[i].scale;
    return [(u[0] + 0.5) / s[0] - 0.5, (u[1] + 0.5) / s[1] - 0.5];
  }
  var P = [data.matches.pts1, data.matches.pts2];
  var INL = data.matches.inliers;
  var N = INL.length;
  function pt(i, k) { return [P[i][2 * k], P[i][2 * k + 1]]; }
  // Sampson distance (px) of match k under F (Hartley & Zisserman 11.4.3).
  function sampson(k) {
    var x1 = [P[0][2 * k], P[0][2 * k + 1], 1], x2 = [P[1][2 * k], P[1][2 * k + 1], 1];
    var Fx1 = matVec(F, x1), Ftx2 = matTVec(F, x2);
    var num = x2[0] * Fx1[0] + x2[1] * Fx1[1] + x2[2] * Fx1[2];
    var den = Math.sqrt(Fx1[0] * Fx1[0] + Fx1[1] * Fx1[1] + Ftx2[0] * Ftx2[0] + Ftx2[1] * Ftx2[1]);
    return den > 0 ? Math.abs(num) / den : Infinity;
  }
  state.sampson = sampson;

  // A fixed sample of inliers for the "epilines" toggle (every k-th: deterministic).
  var sample = [];
  (function () {
    var ids = [];
    for (var k = 0; k < N; k++) if (INL[k]) ids.push(k);
    var step = Math.max(1, Math.floor(ids.length / 16));
    for (var q = 0; q < ids.length && sample.length < 16; q += step) sample.push(ids[q]);
  })();
  function hue(q, n) { return "hsl(" + Math.round(360 * q / Math.max(n, 1)) + ",95%,55%)"; }

  // ------------------------------------------------------------------ explorer
  var canvases = [document.getElementById("view1"), document.getElementById("view2")];
  var imgs = data.images.map(function (im) { var e = new Image(); e.src = im.src; return e; });
  var info = document.getElementById("pick-info");

  function drawDot(ctx, u, r, color, z) {
    ctx.beginPath();
    ctx.arc(u[0], u[1], r / z, 0, 2 * Math.PI);
    ctx.fillStyle = color;
    ctx.fill();
  }
  function drawSegment(ctx, a, b, color, width, z) {
    ctx.beginPath();
    ctx.moveTo(a[0], a[1]);
    ctx.lineTo(b[0], b[1]);
    ctx.strokeStyle = color;
    ctx.lineWidth = width / z;
    ctx.stroke();
  }
  function render(i) {
    var cv = canvases[i], ctx = cv.getContext("2d"), v = state.views[i], j = 1 - i;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#111";
    ctx.fillRect(0, 0, cv.width, cv.height);
    ctx.setTransform(v.z, 0, 0, v.z, v.tx, v.ty);
    ctx.imageSmoothingEnabled = v.z < 2;
    ctx.drawImage(imgs[i], 0, 0, cv.width, cv.height);
    ctx.translate(0.5, 0.5);  // overlays are drawn in display pixel coordinates (centres at integers)
    var z = v.z;
    var r = Math.max(1.6, Math.min(3, 2.2 * Math.sqrt(cv.width / 1000)));
    for (var pass = 0; pass < 2; pass++) {
      var inl = pass === 1;
      if ((inl && !state.show.inliers) || (!inl && !state.show.outliers)) continue;
      for (var k = 0; k < N; k++) {
        if (!!INL[k] !== inl) continue;
        drawDot(ctx, toDisplay(i, pt(i, k)), r, inl ? "#3ccf4e" : "#ff3b30", z);
      }
    }
    if (state.show.epilines && F) {
      sample.forEach(function (k, q) {
        var color = hue(q, sample.length);
        var ends = clipLine(epiline(j, pt(j, k)), state.images[i].width, state.images[i].height);
        if (ends) drawSegment(ctx, toDisplay(i, ends[0]), toDisplay(i, ends[1]), color, 1.5, z);
        drawDot(ctx, toDisplay(i, pt(i, k)), 4, color, z);
      });
    }
    var last = state.last;
    if (last) {
      // A dark underlay keeps the picked line visible on any background.
      if (last.target === i + 1 && last.drawn) {
        drawSegment(ctx, last.drawn[0], last.drawn[1], "#000", 4.5, z);
        drawSegment(ctx, last.drawn[0], last.drawn[1], LINE_COLOR, 2.5, z);
      }
      if (last.source === i + 1) {
        var c = toDisplay(i, last.point);
        [["#000", 4.5], [LINE_COLOR, 2.5]].forEach(function (st) {
          drawSegment(ctx, [c[0] - 10 / z, c[1]], [c[0] + 10 / z, c[1]], st[0], st[1], z);
          drawSegment(ctx, [c[0], c[1] - 10 / z], [c[0], c[1] + 10 / z], st[0], st[1], z);
        });
      }
      if (last.nearest) {
        var u = toDisplay(i, pt(i, last.nearest.index));
        ctx.beginPath();
        ctx.arc(u[0], u[1], 7 / z, 0, 2 * Math.PI);
        ctx.strokeStyle = "#ffffff";
        ctx.lineWidth = 2 / z;
        ctx.stroke();
      }
    }
  }
  function renderBoth() { render(0); render(1); }

  function fixed(v, n) { return (v >= 0 ? " " : "") + v.toFixed(n); }
  function pick(i, p) {
    var j = 1 - i;
    var last = { source: i + 1, target: j + 1, point: p, line: null, endpoints: null, drawn: null, nearest: null };
    var best = -1, bestD = Infinity;
    for (var k = 0; k < N; k++) {
      var d = Math.hypot(P[i][2 * k] - p[0], P[i][2 * k + 1] - p[1]);
      if (d < bestD) { bestD = d; best = k; }
    }
    var text = "image " + (i + 1) + " point (" + p[0].toFixed(2) + ", " + p[1].toFixed(2) + ")";
    if (F) {
      last.line = epiline(i, p);
      last.endpoints = clipLine(last.line, state.images[j].width, state.images[j].height);
      last.drawn = last.endpoints ? last.endpoints.map(function (q) { return toDisplay(j, q); }) : null;
      text += "\n  epipolar line in image " + (j + 1) + ": " + fixed(last.line[0], 6) + " x " +
        (last.line[1] < 0 ? "- " : "+ ") + Math.abs(last.line[1]).toFixed(6) + " y " +
        (last.line[2] < 0 ? "- " : "+ ") + Math.abs(last.line[2]).toFixed(3) + " = 0" +
        (last.endpoints ? "" : "  (outside the image)");
    }
    if (best >= 0) {
      var s = F ? sampson(best) : NaN;
      last.nearest = { index: best, distancePx: bestD, sampsonPx: s, inlier: !!INL[best] };
      var a = pt(0, best), b = pt(1, best);
      text += "\n  nearest match #" + best + " at " + bestD.toFixed(2) + " px: (" + a[0].toFixed(1) + ", " +
        a[1].toFixed(1) + ") <-> (" + b[0].toFixed(1) + ", " + b[1].toFixed(1) + "), " +
        (INL[best] ? "inlier" : "outlier") + (F ? ", Sampson distance " + s.toFixed(3) + " px" +
        (data.thresholdPx ? " (threshold " + data.thresholdPx + " px)" : "") : "");
    }
    state.last = last;
    info.textContent = text;
    renderBoth();
  }

  function canvasPoint(cv, e) {
    var rect = cv.getBoundingClientRect();
    return [(e.clientX - rect.left) * cv.width / rect.width, (e.clientY - rect.top) * cv.height / rect.height];
  }
  function clampView(i) {
    var v = state.views[i], cv = canvases[i];
    v.z = Math.min(Math.max(v.z, 1), 40);
    v.tx = Math.min(0, Math.max(cv.width * (1 - v.z), v.tx));
    v.ty = Math.min(0, Math.max(cv.height * (1 - v.z), v.ty));
  }
  canvases.forEach(function (cv, i) {
    var drag = null;
    cv.addEventListener("pointerdown", function (e) {
      drag = { c: canvasPoint(cv, e), tx: state.views[i].tx, ty: state.views[i].ty, moved: false };
      if (cv.setPointerCapture) cv.setPointerCapture(e.pointerId);
    });
    cv.addEventListener("pointermove", function (e) {
      if (!drag) return;
      var c = canvasPoint(cv, e), dx = c[0] - drag.c[0], dy = c[1] - drag.c[1];
      if (Math.hypot(dx, dy) > 3) drag.moved = true;
      if (drag.moved) {
        state.views[i].tx = drag.tx + dx;
        state.views[i].ty = drag.ty + dy;
        clampView(i);
        render(i);
      }
    });
    cv.addEventListener("pointerup", function (e) {
      if (drag && !drag.moved) {
        var c = canvasPoint(cv, e), v = state.views[i];
        pick(i, toOriginal(i, [(c[0] - v.tx) / v.z - 0.5, (c[1] - v.ty) / v.z - 0.5]));
      }
      drag = null;
    });
    cv.addEventListener("wheel", function (e) {
      e.preventDefault();
      var c = canvasPoint(cv, e), v = state.views[i];
      var z = Math.min(Math.max(v.z * Math.exp(-e.deltaY * 0.0015), 1), 40);
      v.tx = c[0] - (c[0] - v.tx) * z / v.z;
      v.ty = c[1] - (c[1] - v.ty) * z / v.z;
      v.z = z;
      clampView(i);
      render(i);
    }, { passive: false });
  });
  function bindToggle(id, key) {
    var box = document.getElementById(id);
    if (!box) return;
    box.addEventListener("change", function () { state.show[key] = box.checked; renderBoth(); });
  }
  bindToggle("show-inliers", "inliers");
  bindToggle("show-outliers", "outliers");
  bindToggle("show-epilines", "epilines");
  var reset = document.getElementById("reset-zoom");
  if (reset) reset.addEventListener("click", function () {
    state.views = [{ z: 1, tx: 0, ty: 0 }, { z: 1, tx: 0, ty: 0 }];
    renderBoth();
  });

  // ------------------------------------------------------------------ 3D view
  function setupScene() {
    var cv = document.getElementById("view3d");
    var scene = data.scene;
    if (!cv || !scene) return;
    var ctx = cv.getContext("2d");
    var xyz = scene.xyz, rgb = scene.rgb, n = xyz.length / 3;
    // Robust centre and size: median and 90th percentile, so a few far points do not shrink the rest.
    function median(a) { var s = a.slice().sort(function (p, q) { return p - q; }); return s.length ? s[s.length >> 1] : 0; }
    var xs = [], ys = [], zs = [];
    for (var k = 0; k < n; k++) { xs.push(xyz[3 * k]); ys.push(xyz[3 * k + 1]); zs.push(xyz[3 * k + 2]); }
    // Orbit around the middle of camera 1 and the cloud's median, framing both cameras and most points
    // (90th percentile distance, so a few far points do not shrink the rest).
    var c2 = scene.cameras[1].C;
    var mid = n ? [median(xs), median(ys), median(zs)] : [c2[0] / 2, c2[1] / 2, c2[2] / 2 + 1];
    var target = [mid[0] / 2, mid[1] / 2, mid[2] / 2];
    var dists = [];
    for (k = 0; k < n; k++) dists.push(Math.hypot(xs[k] - target[0], ys[k] - target[1], zs[k] - target[2]));
    dists.sort(function (p, q) { return p - q; });
    var radius = Math.max(dists.length ? dists[Math.floor(0.9 * (dists.length - 1))] : 1,
                          Math.hypot(target[0], target[1], target[2]),
                          Math.hypot(c2[0] - target[0], c2[1] - target[1], c2[2] - target[2]), 0.5);
    var depth = Math.min(Math.max(0.08 * median(zs), 0.25), 2);  // frustum depth, baseline units
    var frusta = scene.cameras.map(function (cam) {
      var K = cam.K, w = cam.size[0], h = cam.size[1], R = cam.R, C = cam.C;
      var corners = [[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]].map(function (uv) {
        var y = (uv[1] - K[1][2]) / K[1][1];
        var x = (uv[0] - K[0][2] - K[0][1] * y) / K[0][0];
        var ray = [x * depth, y * depth, depth];
        var wv = matVec(R, ray);
        return [C[0] + wv[0], C[1] + wv[1], C[2] + wv[2]];
      });
      return { C: C, corners: corners };
    });
    var view = { yaw: -0.6, pitch: -0.35, dist: 2.1 * radius, f: 1, ox: 0, oy: 0 };
    state.scene = { view: view, points: n, rendered: 0 };
    var colors = [];
    for (k = 0; k < n; k++) colors.push("rgb(" + rgb[3 * k] + "," + rgb[3 * k + 1] + "," + rgb[3 * k + 2] + ")");

    function project(p) {
      var rx = p[0] - target[0], ry = p[1] - target[1], rz = p[2] - target[2];
      var cy = Math.cos(view.yaw), sy = Math.sin(view.yaw), cp = Math.cos(view.pitch), sp = Math.sin(view.pitch);
      var x1 = cy * rx - sy * rz, z1 = sy * rx + cy * rz;
      var y2 = cp * ry - sp * z1, z2 = sp * ry + cp * z1 + view.dist;
      if (z2 < 1e-3 * view.dist) return null;
      return [cv.width / 2 + view.f * x1 / z2 + view.ox, cv.height / 2 + view.f * y2 / z2 + view.oy, z2];
    }
    // Fit the first view: scale and shift so that both cameras and the central 90 % of the points
    // fill most of the canvas; rotating and zooming then keep that scale.
    function fit() {
      view.f = 1; view.ox = 0; view.oy = 0;
      var sx = [], sy = [];
      for (var q = 0; q < n; q++) {
        var s = project([xyz[3 * q], xyz[3 * q + 1], xyz[3 * q + 2]]);
        if (s) { sx.push(s[0]); sy.push(s[1]); }
      }
      sx.sort(function (a, b) { return a - b; });
      sy.sort(function (a, b) { return a - b; });
      var lo = [], hi = [];
      if (sx.length) {
        lo = [sx[Math.floor(0.05 * (sx.length - 1))], sy[Math.floor(0.05 * (sy.length - 1))]];
        hi = [sx[Math.ceil(0.95 * (sx.length - 1))], sy[Math.ceil(0.95 * (sy.length - 1))]];
      }
      frusta.forEach(function (fr) {
        [fr.C].concat(fr.corners).forEach(function (p) {
          var s = project(p);
          if (!s) return;
          lo = lo.length ? [Math.min(lo[0], s[0]), Math.min(lo[1], s[1])] : [s[0], s[1]];
          hi = hi.length ? [Math.max(hi[0], s[0]), Math.max(hi[1], s[1])] : [s[0], s[1]];
        });
      });
      var bw = Math.max(hi[0] - lo[0], 1e-9), bh = Math.max(hi[1] - lo[1], 1e-9);
      view.f = 0.85 * Math.min(cv.width / bw, cv.height / bh);
      view.ox = -view.f * ((lo[0] + hi[0]) / 2 - cv.width / 2);
      view.oy = -view.f * ((lo[1] + hi[1]) / 2 - cv.height / 2);
    }
    function draw() {
      ctx.setTransform(1, 0, 0, 1, 0, 0);
      ctx.fillStyle = "#15171a";
      ctx.fillRect(0, 0, cv.width, cv.height);
      var order = [];
      for (var q = 0; q < n; q++) {
        var s = project([xyz[3 * q], xyz[3 * q + 1], xyz[3 * q + 2]]);
        if (s) order.push([s[2], s[0], s[1], q]);
      }
      order.sort(function (a, b) { return b[0] - a[0]; });  // far to near
      var size = Math.max(2, Math.min(5, 160 / Math.sqrt(n + 1)));
      order.forEach(function (o) {
        ctx.fillStyle = colors[o[3]];
        ctx.fillRect(o[1] - size / 2, o[2] - size / 2, size, size);
      });
      frusta.forEach(function (fr, idx) {
        var color = idx === 0 ? "#4aa3ff" : "#ff9f1a";
        var apex = project(fr.C), cs = fr.corners.map(project);
        ctx.strokeStyle = color;
        ctx.lineWidth = 2;
        ctx.beginPath();
        for (var e = 0; e < 4; e++) {
          var a = cs[e], b = cs[(e + 1) % 4];
          if (a && b) { ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); }
          if (apex && a) { ctx.moveTo(apex[0], apex[1]); ctx.lineTo(a[0], a[1]); }
        }
        ctx.stroke();
        if (apex) {
          ctx.fillStyle = color;
          ctx.font = "bold 14px sans-serif";
          ctx.fillText(String(idx + 1), apex[0] + 6, apex[1] - 6);
        }
      });
      ctx.fillStyle = "#aaa";
      ctx.font = "12px sans-serif";
      ctx.fillText(n + " points", 10, cv.height - 10);
      state.scene.rendered += 1;
    }
    var drag = null;
    cv.addEventListener("pointerdown", function (e) {
      drag = { x: e.clientX, y: e.clientY, yaw: view.yaw, pitch: view.pitch };
      if (cv.setPointerCapture) cv.setPointerCapture(e.pointerId);
    });
    cv.addEventListener("pointermove", function (e) {
      if (!drag) return;
      view.yaw = drag.yaw + (e.clientX - drag.x) * 0.008;
      view.pitch = Math.max(-1.55, Math.min(1.55, drag.pitch - (e.clientY - drag.y) * 0.008));
      draw();
    });
    cv.addEventListener("pointerup", function () { drag = null; });
    cv.addEventListener("wheel", function (e) {
      e.preventDefault();
      view.dist = Math.min(Math.max(view.dist * Math.exp(e.deltaY * 0.0015), 0.05 * radius), 50 * radius);
      draw();
    }, { passive: false });
    fit();
    draw();
  }

  Promise.all(imgs.map(function (e) { return e.decode(); })).then(function () {
    renderBoth();
    setupScene();
    state.ready = true;
  });
})();
