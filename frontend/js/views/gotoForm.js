// The absolute "go to" form. Only well-formedness is checked here (a number in each field); the
// travel limits are the server's to enforce, so the technician sees the same 422 as rig software.

import { byId } from "../lib/dom.js";

const AXES = ["x", "y", "z"];

function readAxis(axis) {
  const raw = byId(`goto-${axis}`).value.trim();
  const value = Number(raw);
  if (raw === "" || !Number.isFinite(value)) {
    const err = new Error(`enter a number of µm for ${axis}`);
    err.field = `${axis}_um`;
    throw err;
  }
  return value;
}

// Returns {x_um, y_um[, z_um]}; throws an error with `field` set, shaped like an ApiError.
function readTarget(hasZ) {
  const target = { x_um: readAxis("x"), y_um: readAxis("y") };
  if (hasZ) target.z_um = readAxis("z");
  return target;
}

export function bindGoto(getHasZ, onGoto, onInvalid) {
  byId("goto-form").addEventListener("submit", (event) => {
    event.preventDefault();
    let target;
    try {
      target = readTarget(getHasZ());
    } catch (err) {
      onInvalid(err);
      return;
    }
    onGoto(target);
  });
}

// Prefill with the current position, so "go to" starts from where the stage is.
export function fillGoto(rig) {
  byId("goto-z-label").hidden = !rig.has_z;
  for (const axis of AXES) {
    const value = rig.position ? rig.position[`${axis}_um`] : null;
    byId(`goto-${axis}`).value = value === null || value === undefined ? "" : String(value);
  }
}
