// The stitching overlay (#cal-overlay): one registered pair of frames drawn on a canvas, blended 50 %
// each, frame j shifted so that the content they share coincides. If the registration is right the
// overlap looks like one sharp image and each inlier's two markers (○ in frame i, + in frame j) sit on
// top of each other; a wrong offset shows as doubled ruler lines.
//
// Registration convention (GET /coefficient-sets/{id}/registrations): a feature at p in frame i is at
// p + (dx, dy) in frame j. So frame j is drawn at (−dx, −dy) relative to frame i.

import { captureFrameUrl } from "../api/client.js";
import { byId, el } from "../lib/dom.js";
import { formatNumber, formatSigned } from "../lib/format.js";

const MARKER_RADIUS = 10; // canvas px; the canvas is shown at ~1/3 scale, so smaller would vanish
const CACHE_SIZE = 6;    // frames kept decoded: stepping through neighbouring pairs reuses them

const state = {
  captureId: null,
  registrations: [],
  drawToken: 0,      // bumped per draw, so a slow image load cannot paint over a later choice
  images: new Map(), // url → Promise<HTMLImageElement>, in insertion order (oldest first)
};

function loadImage(url) {
  if (state.images.has(url)) return state.images.get(url);
  const promise = new Promise((resolve, reject) => {
    const img = new Image();
    img.decoding = "async";
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error(`could not load ${url}`));
    img.src = url;
  });
  promise.catch(() => state.images.delete(url)); // a failed load may be retried later
  state.images.set(url, promise);
  while (state.images.size > CACHE_SIZE) state.images.delete(state.images.keys().next().value);
  return promise;
}

function pairLabel(reg, index) {
  const inliers = reg.dx_px === null ? "not registered" : `${reg.n_inliers} inliers`;
  return `pair ${index}: frames ${reg.i} → ${reg.j} (${inliers})`;
}

function infoText(reg) {
  if (reg.dx_px === null || reg.dy_px === null) {
    return `frames ${reg.i} → ${reg.j}: not registered (${reg.n_matches} matches, ${reg.n_inliers} inliers)`;
  }
  // theta_deg is the direction of the shift, atan2(dy, dx): the camera angle θ only for a +x move.
  const theta = reg.theta_deg === null ? "—" : `${formatNumber(reg.theta_deg, 5)}°`;
  const shown = Math.min((reg.points_i_px || []).length, (reg.points_j_px || []).length);
  return `frames ${reg.i} → ${reg.j}: dx = ${formatSigned(reg.dx_px, 2)} px, dy = ${formatSigned(reg.dy_px, 2)} px, `
    + `shift direction θ = ${theta}, inliers ${reg.n_inliers} of ${reg.n_matches} matches `
    + `(${shown} drawn), ${reg.n_tracks} tracks`;
}

function drawMarkers(ctx, points, ox, oy, style, cross) {
  ctx.strokeStyle = style;
  ctx.lineWidth = 3;
  ctx.beginPath();
  for (const [u, v] of points) {
    const x = ox + u;
    const y = oy + v;
    if (cross) {
      ctx.moveTo(x - MARKER_RADIUS, y); ctx.lineTo(x + MARKER_RADIUS, y);
      ctx.moveTo(x, y - MARKER_RADIUS); ctx.lineTo(x, y + MARKER_RADIUS);
    } else {
      ctx.moveTo(x + MARKER_RADIUS, y);
      ctx.arc(x, y, MARKER_RADIUS, 0, 2 * Math.PI);
    }
  }
  ctx.stroke();
}

// The line from each point in frame i to its match in frame j, both in the common (aligned) frame:
// its length is that match's residual after the shift, too short to see when all is well.
function drawResiduals(ctx, pointsI, pointsJ, a, b) {
  ctx.strokeStyle = "rgba(255, 60, 60, 0.9)";
  ctx.lineWidth = 2;
  ctx.beginPath();
  const n = Math.min(pointsI.length, pointsJ.length);
  for (let k = 0; k < n; k += 1) {
    ctx.moveTo(a.x + pointsI[k][0], a.y + pointsI[k][1]);
    ctx.lineTo(b.x + pointsJ[k][0], b.y + pointsJ[k][1]);
  }
  ctx.stroke();
}

async function draw(index) {
  const token = ++state.drawToken;
  const reg = state.registrations[index];
  const canvas = byId("cal-overlay");
  const info = byId("cal-overlay-info");
  canvas.dataset.drawn = "false";
  if (!reg) {
    info.textContent = "no registered pairs in this coefficient set";
    canvas.getContext("2d").clearRect(0, 0, canvas.width, canvas.height);
    return;
  }
  info.textContent = `loading frames ${reg.i} and ${reg.j}…`;
  let imgI;
  let imgJ;
  try {
    [imgI, imgJ] = await Promise.all([reg.i, reg.j].map((k) => loadImage(captureFrameUrl(state.captureId, k))));
  } catch (err) {
    if (token === state.drawToken) info.textContent = err.message;
    return;
  }
  if (token !== state.drawToken) return; // another pair was chosen meanwhile

  const registered = reg.dx_px !== null && reg.dy_px !== null;
  const dx = registered ? reg.dx_px : 0;
  const dy = registered ? reg.dy_px : 0;
  // Frame i at a, frame j at a − (dx, dy); the canvas is their union, at the frames' own resolution.
  const a = { x: Math.max(0, dx), y: Math.max(0, dy) };
  const b = { x: a.x - dx, y: a.y - dy };
  canvas.width = Math.ceil(Math.max(a.x + imgI.naturalWidth, b.x + imgJ.naturalWidth));
  canvas.height = Math.ceil(Math.max(a.y + imgI.naturalHeight, b.y + imgJ.naturalHeight));
  const ctx = canvas.getContext("2d");
  ctx.fillStyle = "#000";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  // 50 % each on black: the overlap is the mean of the two frames at full brightness, the parts only
  // one frame covers are at half, so the overlap region stands out as well.
  ctx.globalAlpha = 0.5;
  ctx.drawImage(imgI, a.x, a.y);
  if (registered) ctx.drawImage(imgJ, b.x, b.y);
  ctx.globalAlpha = 1;
  if (registered) {
    const pointsI = reg.points_i_px || [];
    const pointsJ = reg.points_j_px || [];
    drawResiduals(ctx, pointsI, pointsJ, a, b);
    drawMarkers(ctx, pointsI, a.x, a.y, "rgba(0, 220, 255, 0.9)", false);
    drawMarkers(ctx, pointsJ, b.x, b.y, "rgba(255, 210, 0, 0.9)", true);
  }
  info.textContent = infoText(reg);
  canvas.dataset.pair = String(index);
  canvas.dataset.drawn = "true";
}

export function renderOverlay(captureId, registrations) {
  state.captureId = captureId;
  state.registrations = registrations;
  state.images.clear();
  const select = byId("cal-pair");
  select.replaceChildren(...registrations.map((reg, index) => {
    const option = el("option", { text: pairLabel(reg, index) });
    option.value = String(index);
    return option;
  }));
  select.disabled = registrations.length === 0;
  draw(0);
}

export function bindOverlay() {
  byId("cal-pair").addEventListener("change", (event) => draw(Number(event.target.value)));
}
