// One job's progress bar, state badge and message, as every job-running card shows them (the element
// ids share a prefix: `${prefix}-progress`, `${prefix}-state`, `${prefix}-job-message`).

import { byId } from "./dom.js";

const STATE_CLASS = {
  queued: "busy", running: "busy", succeeded: "idle", cancelled: "warn", failed: "faulted",
  interrupted: "faulted",
};

export function renderJobBadge(prefix, job) {
  const progress = byId(`${prefix}-progress`);
  progress.value = job.progress || 0;
  progress.title = `${Math.round((job.progress || 0) * 100)} %`;
  const badge = byId(`${prefix}-state`);
  badge.textContent = job.state;
  badge.className = `status ${STATE_CLASS[job.state] || ""}`;
  badge.dataset.state = job.state;
  byId(`${prefix}-job-message`).textContent = job.message || "";
}
