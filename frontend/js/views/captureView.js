// The Capture tab's controller: starts a grid capture on the selected rig and follows its job to the
// end, cancels it, imports bundles, and keeps the list of stored captures current.

import { cancelJob, getJob, getRig, startCaptureSequence } from "../api/client.js";
import { byId } from "../lib/dom.js";
import { isFinished, watchJob } from "../lib/jobStream.js";
import { clearMessage, showError, showInfo } from "../lib/message.js";
import { bindBundleImport } from "./bundleImport.js";
import { bindCaptureForm, setCaptureRunning } from "./captureForm.js";
import { refreshCaptureList } from "./captureList.js";
import { renderCaptureJob, resetCaptureProgress } from "./captureProgress.js";

const state = {
  getRigId: () => null,
  jobId: null,   // the capture job shown in the Progress card while it runs
  watcher: null,
};

const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;

function reportEnd(job) {
  const result = job.result || {};
  const frames = plural(result.frames || 0, "frame");
  if (job.state === "succeeded") {
    showInfo(`Capture ${result.capture_id} complete: ${frames}.`);
  } else if (job.state === "cancelled") {
    // The frames taken before the cancel are stored (as a partial capture), so say where.
    const kept = result.capture_id ? ` — kept as capture ${result.capture_id}` : "";
    showInfo(`Capture cancelled after ${frames}${kept}.`);
  } else {
    showError(job.error || { message: `capture ${job.state}: ${job.message}` });
  }
}

async function follow(jobId) {
  state.jobId = jobId;
  state.watcher = watchJob(jobId, renderCaptureJob);
  setCaptureRunning(true);
  try {
    reportEnd(await state.watcher.done);
  } catch (err) {
    showError(err);
  } finally {
    state.jobId = null;
    state.watcher = null;
    setCaptureRunning(false);
    refreshCaptureList();
  }
}

async function start(params) {
  const rigId = state.getRigId();
  if (!rigId) {
    showError({ message: "no rig selected", field: "rig_id" });
    return;
  }
  clearMessage();
  setCaptureRunning(true); // no second start while the first request is in flight
  let created;
  try {
    created = await startCaptureSequence(rigId, params);
  } catch (err) {
    setCaptureRunning(false);
    showError(err);
    return;
  }
  resetCaptureProgress();
  follow(created.job_id);
}

async function cancel() {
  const { jobId } = state;
  if (!jobId) return;
  byId("capture-cancel").disabled = true; // one request; the stream tells when the job stopped
  try {
    const job = await cancelJob(jobId);
    // The stream may already have shown the end; an answer read before it must not overwrite it.
    if (state.jobId === jobId) renderCaptureJob(job);
  } catch (err) {
    showError(err);
  }
}

// After a reload (or a capture started elsewhere), pick up the capture job running on the rig.
async function attachToRunningCapture() {
  const rigId = state.getRigId();
  if (state.jobId || !rigId) return;
  try {
    const rig = await getRig(rigId);
    if (!rig.job_id || state.jobId) return;
    const job = await getJob(rig.job_id);
    if (job.kind === "capture" && !isFinished(job) && !state.jobId) {
      resetCaptureProgress();
      follow(job.id);
    }
  } catch (err) {
    console.warn("could not check for a running capture", err);
  }
}

// Called by the tab bar.
export function setCaptureTabActive(active) {
  if (!active) return; // a running capture is followed even while another tab is shown
  const select = byId("rig-select");
  const option = select.selectedOptions[0];
  byId("capture-rig").textContent = option ? option.textContent : "—";
  refreshCaptureList();
  attachToRunningCapture();
}

export function initCaptureView({ getRigId }) {
  state.getRigId = getRigId;
  bindCaptureForm(start, showError);
  byId("capture-cancel").addEventListener("click", cancel);
  bindBundleImport({
    onStart: (file) => showInfo(`Uploading ${file.name}…`),
    onDone: (file, created) => {
      showInfo(`Imported ${file.name} as capture ${created.id}: ${plural(created.frames, "frame")}.`);
      refreshCaptureList();
    },
    onError: showError,
  });
}
