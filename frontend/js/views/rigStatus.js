// Renders one rig object (GET /api/v1/rigs/{id}) into the status panel. Pure DOM writes: the
// controller (rigView.js) decides when a rig object is fresh enough to show.

import { byId, el, setText } from "../lib/dom.js";
import { formatUm } from "../lib/format.js";

const STATUSES = ["idle", "busy", "faulted"];

function renderStatus(rig) {
  const badge = byId("rig-status");
  badge.textContent = rig.status;
  // An unknown status (a newer server) still shows as text, just without a colour.
  badge.className = `status ${STATUSES.includes(rig.status) ? rig.status : ""}`;
  const job = byId("rig-job");
  job.hidden = !rig.job_id;
  job.textContent = rig.job_id ? `job ${rig.job_id}` : "";
}

function renderAxis(axis, position, limits) {
  setText(`pos-${axis}`, formatUm(position));
  setText(`lim-${axis}-min`, formatUm(limits ? limits.min_um : null));
  setText(`lim-${axis}-max`, formatUm(limits ? limits.max_um : null));
}

function renderFaults(faults) {
  const list = byId("rig-faults");
  if (!faults || faults.length === 0) {
    list.replaceChildren(el("li", { className: "none", text: "none" }));
    return;
  }
  list.replaceChildren(...faults.map((f) =>
    el("li", {}, el("span", { className: "device", text: f.device }), `: ${f.message}`)));
}

// The banner says which device failed, what kind it is and why, in the words of the server.
function renderFaultBanner(faults) {
  const banner = byId("fault-banner");
  banner.hidden = !faults || faults.length === 0;
  byId("fault-banner-list").replaceChildren(...(faults || []).map((f) =>
    el("li", {}, el("span", { className: "device", text: `${f.kind} ${f.device}` }), `: ${f.message}`)));
}

// A lost origin: moves are refused until the stage is homed; the reason is the server's.
function renderHomingBanner(reason) {
  byId("homing-banner").hidden = !reason;
  setText("homing-banner-reason", reason || "");
}

export function renderRig(rig) {
  renderStatus(rig);
  const pos = rig.position || {};
  const lim = rig.limits || {};
  renderAxis("x", pos.x_um, lim.x);
  renderAxis("y", pos.y_um, lim.y);
  byId("row-z").hidden = !rig.has_z;
  renderAxis("z", rig.has_z ? pos.z_um : null, rig.has_z ? lim.z : null);
  renderFaults(rig.faults);
  renderFaultBanner(rig.faults);
  renderHomingBanner(rig.needs_homing);
}

// Shown when the rig cannot be read: stale numbers must not look current.
export function renderUnreachable() {
  const badge = byId("rig-status");
  badge.textContent = "unreachable";
  badge.className = "status faulted";
}
