// The Rig tab's controller: which rig is shown, its status polling, the live view, and the motion
// commands (jog, go to, HALT, reconnect, reset of a virtual rig). It owns the rule for which rig object may be
// shown (see `showPolled`).

import { getRig, haltStage, homeStage, moveStage, reconnectRig, resetSimulation } from "../api/client.js";
import { byId } from "../lib/dom.js";
import { messenger } from "../lib/message.js";
import { startPoller } from "../lib/poller.js";
import { bindGoto, fillGoto } from "./gotoForm.js";
import { bindJog, bindJogKeys, showZJog } from "./jogControls.js";
import { bindClickToMove, jogsCompensated, moveCompensated, refreshCompensated } from "./rigCompensated.js";
import { clearLiveView, setCameraSize, showNoCamera, startLiveView } from "./liveView.js";
import { renderRig, renderUnreachable } from "./rigStatus.js";

const msg = messenger("rig");

const STATUS_INTERVAL_MS = 1000;

const state = {
  rigId: null,
  rig: null,       // the last rig object shown
  fresh: false,    // true until the first rig object of a newly selected rig is shown
  inFlight: 0,     // motion/halt commands awaiting their answer
  epoch: 0,        // bumped whenever a command settles, to discard polls that started before it
  pollers: [],
  live: null,      // the live view's poller, started once the rig is known to have a camera
  running: false,
};

function updateMotionEnabled() {
  // One command at a time (no queue of jogs behind a slow move), none while a job holds the rig.
  // HALT is not a .motion control: it is never disabled.
  const blocked = state.inFlight > 0 || !state.rig || state.rig.status === "busy";
  for (const control of document.querySelectorAll(".motion")) control.disabled = blocked;
}

function show(rig) {
  if (rig.id !== state.rigId) return; // an answer about a rig no longer selected
  state.rig = rig;
  if (state.fresh) {
    state.fresh = false;
    fillGoto(rig);
    showZJog(rig.has_z);
    if (rig.camera) {
      setCameraSize(rig.camera.width_px, rig.camera.height_px);
      startLive();
    } else {
      showNoCamera(rig);
    }
  }
  byId("reset-simulation").hidden = rig.kind !== "virtual"; // only the simulator has a power-on state to restore
  renderRig(rig);
  updateMotionEnabled();
}

// A poll may have read the rig before a command changed it; showing it after the command's own
// answer would make the position jump back. So polls are shown only when no command ran meanwhile.
async function showPolled() {
  const { rigId, epoch } = state;
  try {
    const rig = await getRig(rigId);
    if (epoch === state.epoch && state.inFlight === 0) {
      show(rig);
      await refreshCompensated(rigId);
    }
  } catch (err) {
    if (rigId === state.rigId) renderUnreachable();
  }
}

async function command(send, doneText) {
  if (!state.rigId) {
    msg.error({ message: "no rig selected", field: "rig_id" });
    return;
  }
  msg.clear();
  state.inFlight += 1;
  updateMotionEnabled();
  try {
    show(await send());
    if (doneText) msg.info(doneText);
  } catch (err) {
    msg.error(err);
  } finally {
    state.epoch += 1;
    state.inFlight -= 1;
    updateMotionEnabled();
  }
}

// A rig without a camera (a gauge rig) never gets a live view: no frame requests, no previous rig's image.
function startLive() {
  if (state.running && !state.live && state.rig && state.rig.camera) state.live = startLiveView(state.rigId);
}

function startPolling() {
  state.pollers = [startPoller(showPolled, STATUS_INTERVAL_MS)];
  startLive();
}

function stopPolling() {
  state.pollers.forEach((p) => p.stop());
  state.pollers = [];
  if (state.live) state.live.stop();
  state.live = null;
}

export function selectRig(rigId) {
  stopPolling();
  if (rigId !== state.rigId) clearLiveView();
  Object.assign(state, { rigId, rig: null, fresh: true, epoch: state.epoch + 1 });
  updateMotionEnabled();
  if (state.running) startPolling();
}

// Called by the tab bar: the live view streams only while the Rig tab is shown.
export function setRigTabActive(active) {
  state.running = active;
  stopPolling();
  if (active && state.rigId) startPolling();
}

// A jog through the active profile moves truly by the step in the lab frame; z, or no profile: a raw move.
async function jog(delta) {
  if (delta.z_um === undefined && jogsCompensated()) {
    await moveCompensated(state.rigId, delta);
    return getRig(state.rigId);
  }
  return moveStage(state.rigId, delta, true);
}

export function initRigView() {
  const rigId = () => state.rigId;
  bindJog((delta) => command(() => jog(delta)));
  bindJogKeys(() => state.running);
  bindClickToMove(rigId, (move) => command(async () => {
    await move();
    return getRig(rigId());
  }));
  bindGoto(() => Boolean(state.rig && state.rig.has_z),
    (target) => command(() => moveStage(rigId(), target, false)),
    msg.error);
  byId("halt").addEventListener("click", () => command(() => haltStage(rigId()), "Stage halted."));
  // A reconnect that fails again answers 503: its message is shown, and the banner keeps the new fault.
  byId("reconnect").addEventListener("click", () => command(() => reconnectRig(rigId()), "Rig reconnected."));
  byId("home-stage").addEventListener("click", () => command(() => homeStage(rigId()), "Stage homed."));
  byId("reset-simulation").addEventListener("click", () => command(() => resetSimulation(rigId()),
    "Virtual rig reset: stage at its start, as at power-on."));
  state.running = true;
  updateMotionEnabled();
}
