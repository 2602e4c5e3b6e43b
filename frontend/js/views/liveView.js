// The live camera view: #live-view is refreshed about twice a second, one request at a time (the
// next frame is asked for only once the previous one loaded or failed), and only while the page is
// visible. A crosshair marks the image centre, the target of click-to-centre.

import { cameraFrameUrl } from "../api/client.js";
import { byId } from "../lib/dom.js";
import { startPoller } from "../lib/poller.js";

const FRAME_INTERVAL_MS = 500;
// A frame that hangs this long is abandoned; setting a new src cancels it in the browser.
const FRAME_TIMEOUT_MS = 10000;

let counter = 0; // never reset: each URL is new, so no cache can hand back an old frame

function loadInto(img, url) {
  return new Promise((resolve) => {
    const finish = (ok) => {
      clearTimeout(timer);
      img.removeEventListener("load", onLoad);
      img.removeEventListener("error", onError);
      resolve(ok);
    };
    const onLoad = () => finish(true);
    const onError = () => finish(false);
    const timer = setTimeout(() => finish(false), FRAME_TIMEOUT_MS);
    img.addEventListener("load", onLoad);
    img.addEventListener("error", onError);
    img.src = url;
  });
}

async function refresh(rigId) {
  counter += 1;
  const t = counter;
  const img = byId("live-view");
  const ok = await loadInto(img, cameraFrameUrl(rigId, t));
  byId("live-frame").classList.toggle("stale", !ok);
  if (ok) img.dataset.frame = String(t); // lets tests (and humans) see which frame is shown
  byId("live-caption").textContent = ok
    ? `frame ${t} · ${img.naturalWidth}×${img.naturalHeight} px · ${new Date().toLocaleTimeString()}`
    : `frame ${t} failed to load — retrying`;
}

// The overlay's viewBox is the camera in pixels. Pixel centres sit at integer (u, v) (DESIGN.md),
// so pixel u spans [u, u+1] in SVG units and the centre ((W−1)/2, (H−1)/2) lands at (W/2, H/2).
export function setCameraSize(widthPx, heightPx) {
  byId("live-frame").style.aspectRatio = `${widthPx} / ${heightPx}`;
  byId("live-overlay").setAttribute("viewBox", `0 0 ${widthPx} ${heightPx}`);
  const cx = widthPx / 2;
  const cy = heightPx / 2;
  const line = (id, x1, y1, x2, y2) => {
    const node = byId(id);
    Object.entries({ x1, y1, x2, y2 }).forEach(([k, v]) => node.setAttribute(k, String(v)));
  };
  line("cross-h", 0, cy, widthPx, cy);
  line("cross-v", cx, 0, cx, heightPx);
  byId("cross-c").setAttribute("cx", String(cx));
  byId("cross-c").setAttribute("cy", String(cy));
}

export function startLiveView(rigId) {
  return startPoller(() => refresh(rigId), FRAME_INTERVAL_MS);
}
