/* MotionCraft motion viewer: an animated SMPL-X skeleton (fingers included) you can orbit, play, pause and scrub.
 *
 * No dependencies and no network: the page (or notebook cell) embeds this script and each
 * <div class="mc-viewer" data-motion="{...}"> carries its JSON payload, made by
 * motioncraft.viewer (world joint positions per frame, parents, fps, floor height). The
 * skeleton is ~54 line segments, drawn on a 2D canvas with a perspective camera, so it needs no WebGL and
 * runs in headless browsers, notebooks and remote desktops alike.
 *
 * Mouse/touch: drag to orbit, wheel/pinch-free "+"/"-" buttons to zoom; space toggles play when focused.
 * Each mounted element gets el.mcViewer = {play(), pause(), seek(frame), frame(), playing(), numFrames}.
 */
(function () {
  "use strict";
  if (window.MotionCraftViewer) { window.MotionCraftViewer.scan(); return; }

  var LEFT = "#2f6fdb", RIGHT = "#d9534f", MID = "#3d3d3d", FLOOR_A = "#e9e6e0", FLOOR_B = "#d9d5cd";

  function decode(b64) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Float32Array(bytes.buffer);
  }

  function mount(el) {
    if (el.dataset.mcMounted || !el.dataset.motion) return;
    el.dataset.mcMounted = "1";
    var data = JSON.parse(el.dataset.motion);
    var pos = decode(data.positions), J = data.parents.length, F = data.frames, fps = data.fps;
    var canvas = el.querySelector("canvas.mc-canvas");
    var button = el.querySelector("button.mc-play");
    var slider = el.querySelector("input.mc-scrub");
    var label = el.querySelector("span.mc-time");
    var ctx = canvas.getContext("2d");
    slider.max = String(F - 1);

    // orbit camera around the motion's centre
    var cx = data.center[0], cy = data.center[1], cz = data.center[2];
    var cam = { yaw: data.yaw, pitch: 0.25, dist: data.distance, fov: 0.7 };
    var frame = Math.max(0, Math.min(F - 1, data.start | 0)), playing = true, last = null, acc = 0;

    function joint(f, j) { var k = (f * J + j) * 3; return [pos[k], pos[k + 1], pos[k + 2]]; }

    function basis() {
      var cp = Math.cos(cam.pitch), sp = Math.sin(cam.pitch);
      var eye = [cx + cam.dist * cp * Math.sin(cam.yaw), cy + cam.dist * sp, cz + cam.dist * cp * Math.cos(cam.yaw)];
      var fw = norm([cx - eye[0], cy - eye[1], cz - eye[2]]);
      var right = norm(cross(fw, [0, 1, 0]));
      var up = cross(right, fw);
      return { eye: eye, fw: fw, right: right, up: up };
    }
    function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
    function norm(a) { var n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; }

    function project(b, p, w, h) {
      var d = [p[0] - b.eye[0], p[1] - b.eye[1], p[2] - b.eye[2]];
      var z = d[0] * b.fw[0] + d[1] * b.fw[1] + d[2] * b.fw[2];
      if (z < 0.05) return null;
      var f = h / (2 * Math.tan(cam.fov / 2));
      var x = d[0] * b.right[0] + d[1] * b.right[1] + d[2] * b.right[2];
      var y = d[0] * b.up[0] + d[1] * b.up[1] + d[2] * b.up[2];
      return [w / 2 + f * x / z, h / 2 - f * y / z, z];
    }

    function resize() {
      var ratio = window.devicePixelRatio || 1, w = Math.max(canvas.clientWidth, 16), h = Math.max(canvas.clientHeight, 16);
      if (canvas.width !== Math.round(w * ratio) || canvas.height !== Math.round(h * ratio)) {
        canvas.width = Math.round(w * ratio); canvas.height = Math.round(h * ratio);
      }
      ctx.setTransform(ratio, 0, 0, ratio, 0, 0);
      return [w, h];
    }

    function draw() {
      var size = resize(), w = size[0], h = size[1], b = basis();
      ctx.fillStyle = "#f7f5f2"; ctx.fillRect(0, 0, w, h);
      // checkered floor around the motion's centre
      var step = 0.5, n = 6, fy = data.floor_y;
      for (var i = -n; i < n; i++) {
        for (var k = -n; k < n; k++) {
          var x0 = Math.floor(cx / step) * step + i * step, z0 = Math.floor(cz / step) * step + k * step;
          var quad = [[x0, fy, z0], [x0 + step, fy, z0], [x0 + step, fy, z0 + step], [x0, fy, z0 + step]]
            .map(function (p) { return project(b, p, w, h); });
          if (quad.some(function (q) { return q === null; })) continue;
          ctx.fillStyle = ((i + k) & 1) ? FLOOR_A : FLOOR_B;
          ctx.beginPath(); ctx.moveTo(quad[0][0], quad[0][1]);
          for (var q = 1; q < 4; q++) ctx.lineTo(quad[q][0], quad[q][1]);
          ctx.closePath(); ctx.fill();
        }
      }
      // root trajectory
      ctx.strokeStyle = "rgba(120,120,120,0.5)"; ctx.lineWidth = 1; ctx.beginPath();
      for (var f = 0; f < F; f++) {
        var r = joint(f, 0), pr = project(b, [r[0], fy, r[2]], w, h);
        if (pr) { if (f === 0) ctx.moveTo(pr[0], pr[1]); else ctx.lineTo(pr[0], pr[1]); }
      }
      ctx.stroke();
      // bones, far to near
      var pts = [];
      for (var j = 0; j < J; j++) pts.push(project(b, joint(frame, j), w, h));
      var bones = [];
      for (j = 0; j < J; j++) {
        var p = data.parents[j];
        if (p < 0 || !pts[j] || !pts[p]) continue;
        bones.push([j, p, (pts[j][2] + pts[p][2]) / 2]);
      }
      bones.sort(function (a, c) { return c[2] - a[2]; });
      var scale = h / (2 * Math.tan(cam.fov / 2));
      bones.forEach(function (bone) {
        var j = bone[0], p = bone[1], side = data.sides[j], finger = j >= 25;
        ctx.strokeStyle = side > 0 ? LEFT : side < 0 ? RIGHT : MID;
        ctx.lineWidth = Math.max(1, scale * (finger ? 0.008 : 0.025) / bone[2]);
        ctx.lineCap = "round";
        ctx.beginPath(); ctx.moveTo(pts[p][0], pts[p][1]); ctx.lineTo(pts[j][0], pts[j][1]); ctx.stroke();
      });
      label.textContent = (frame / fps).toFixed(2) + " / " + (F / fps).toFixed(2) + " s";
      slider.value = String(frame);
      button.textContent = playing ? "❚❚" : "▶";
      button.setAttribute("aria-label", playing ? "pause" : "play");
    }

    function tick(t) {
      if (!el.isConnected) return;  // element replaced (new result): stop this loop
      if (playing) {
        if (last !== null) acc += (t - last) / 1000;
        var advance = Math.floor(acc * fps);
        if (advance > 0) { frame = (frame + advance) % F; acc -= advance / fps; }
      }
      last = t;
      draw();
      window.requestAnimationFrame(tick);
    }

    button.addEventListener("click", function () { playing = !playing; acc = 0; draw(); });
    slider.addEventListener("input", function () { playing = false; frame = parseInt(slider.value, 10) || 0; draw(); });
    el.querySelectorAll("button.mc-zoom").forEach(function (z) {
      z.addEventListener("click", function () { cam.dist *= z.dataset.zoom === "in" ? 0.8 : 1.25; draw(); });
    });
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault(); cam.dist = Math.min(50, Math.max(0.5, cam.dist * Math.exp(e.deltaY * 0.001))); draw();
    }, { passive: false });
    var drag = null;
    canvas.addEventListener("pointerdown", function (e) { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointermove", function (e) {
      if (!drag) return;
      cam.yaw -= (e.clientX - drag[0]) * 0.01;
      cam.pitch = Math.min(1.45, Math.max(-0.2, cam.pitch + (e.clientY - drag[1]) * 0.01));
      drag = [e.clientX, e.clientY]; draw();
    });
    canvas.addEventListener("pointerup", function () { drag = null; });
    el.addEventListener("keydown", function (e) { if (e.key === " ") { e.preventDefault(); button.click(); } });

    el.mcViewer = {
      play: function () { playing = true; draw(); },
      pause: function () { playing = false; draw(); },
      seek: function (f) { frame = Math.max(0, Math.min(F - 1, f | 0)); draw(); },
      frame: function () { return frame; },
      playing: function () { return playing; },
      numFrames: F,
      fps: fps,
    };
    window.requestAnimationFrame(tick);
  }

  function scan(root) {
    (root || document).querySelectorAll("div.mc-viewer").forEach(mount);
  }

  window.MotionCraftViewer = { mount: mount, scan: scan };
  var observer = new MutationObserver(function () { scan(); });
  function start() { scan(); observer.observe(document.body, { childList: true, subtree: true }); }
  if (document.body) start(); else document.addEventListener("DOMContentLoaded", start);
})();
