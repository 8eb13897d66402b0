// A small perspective renderer on a 2-D canvas: ground grid, root trail and a stick skeleton.
// World axes as in walkvae: metres, Y up, the walker faces +Z at the start. No libraries.
"use strict";

const Render = (() => {
  const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const unit = (a) => { const n = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / n, a[1] / n, a[2] / n]; };
  const NEAR = 0.05;

  // A look-at camera: world point -> camera coordinates (x right, y up, z forward, z > 0 visible).
  class Camera {
    constructor(fovDeg) { this.focal = 1 / Math.tan((fovDeg * Math.PI) / 360); this.lookAt([0, 2, -4], [0, 1, 0]); }
    lookAt(eye, target) {
      this.eye = eye;
      this.fwd = unit(sub(target, eye));
      this.right = unit(cross(this.fwd, [0, 1, 0]));
      this.up = cross(this.right, this.fwd);
    }
    toCamera(p) { const d = sub(p, this.eye); return [dot(d, this.right), dot(d, this.up), dot(d, this.fwd)]; }
  }

  // Camera-space point -> pixel coordinates on a canvas of width w, height h.
  function toScreen(c, cam, w, h) {
    const s = (cam.focal * h) / 2;
    return [w / 2 + (s * c[0]) / c[2], h / 2 - (s * c[1]) / c[2]];
  }

  // A world-space segment clipped to the near plane, in pixels, or null when wholly behind the camera.
  function segment(a, b, cam, w, h) {
    let ca = cam.toCamera(a), cb = cam.toCamera(b);
    if (ca[2] < NEAR && cb[2] < NEAR) return null;
    if (ca[2] < NEAR || cb[2] < NEAR) {
      const t = (NEAR - ca[2]) / (cb[2] - ca[2]);
      const cut = [ca[0] + t * (cb[0] - ca[0]), ca[1] + t * (cb[1] - ca[1]), NEAR];
      if (ca[2] < NEAR) ca = cut; else cb = cut;
    }
    return [toScreen(ca, cam, w, h), toScreen(cb, cam, w, h), (ca[2] + cb[2]) / 2];
  }

  function line(ctx, seg) { ctx.beginPath(); ctx.moveTo(seg[0][0], seg[0][1]); ctx.lineTo(seg[1][0], seg[1][1]); ctx.stroke(); }

  function drawGrid(ctx, cam, w, h, center, extent) {
    const cx = Math.round(center[0]), cz = Math.round(center[2]);
    for (let i = -extent; i <= extent; i++) {
      const major = (cx + i) % 5 === 0;
      ctx.strokeStyle = major ? "#c9c9c0" : "#e4e4dc";
      ctx.lineWidth = major ? 1.5 : 1;
      let seg = segment([cx + i, 0, cz - extent], [cx + i, 0, cz + extent], cam, w, h);
      if (seg) line(ctx, seg);
      ctx.strokeStyle = (cz + i) % 5 === 0 ? "#c9c9c0" : "#e4e4dc";
      seg = segment([cx - extent, 0, cz + i], [cx + extent, 0, cz + i], cam, w, h);
      if (seg) line(ctx, seg);
    }
  }

  function drawTrail(ctx, cam, w, h, trail) {
    ctx.strokeStyle = "#9bb59b";
    ctx.lineWidth = 2;
    for (let i = 1; i < trail.length; i++) {
      const seg = segment(trail[i - 1], trail[i], cam, w, h);
      if (seg) line(ctx, seg);
    }
  }

  // frame: flat [J * 3] world positions; parents [J]; colours [J] (bone to the parent drawn in the child's).
  function drawSkeleton(ctx, cam, w, h, frame, parents, colours, head) {
    const joint = (j) => [frame[3 * j], frame[3 * j + 1], frame[3 * j + 2]];
    const bones = [];
    for (let j = 1; j < parents.length; j++) {
      const seg = segment(joint(parents[j]), joint(j), cam, w, h);
      if (seg) bones.push([seg, colours[j]]);
    }
    bones.sort((a, b) => b[0][2] - a[0][2]); // far first
    ctx.lineCap = "round";
    for (const [seg, colour] of bones) {
      ctx.strokeStyle = colour;
      ctx.lineWidth = Math.max(2, 40 / seg[2]);
      line(ctx, seg);
    }
    // joints as dots, the head larger
    for (let j = 0; j < parents.length; j++) {
      const c = cam.toCamera(joint(j));
      if (c[2] < NEAR) continue;
      const p = toScreen(c, cam, w, h);
      ctx.fillStyle = colours[j];
      ctx.beginPath();
      ctx.arc(p[0], p[1], Math.max(1.5, 28 / c[2]) * (j === head ? 3 : 1), 0, 2 * Math.PI);
      ctx.fill();
    }
  }

  return { Camera, drawGrid, drawTrail, drawSkeleton, segment, toScreen };
})();
