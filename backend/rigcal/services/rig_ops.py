"""Direct rig operations for the API: status, jog and absolute moves, halt, live frames (one or the stream),
reconnect, homing;
and the liveness document (version, database, rig status).

Reads (`describe_rig`) never touch a device: they show the state the rig's holder keeps current
(docs/devices.md, "Reads never wait on the device"). Every operation that moves or reopens a device
holds the rig's lease from its first command to its last reply, so nothing slips in between.
"""

import logging
from collections.abc import AsyncIterator
from typing import TYPE_CHECKING

from rigcal import __version__
from rigcal.devices.errors import DeviceError, DeviceStateError
from rigcal.devices.live_feed import LiveFrame
from rigcal.devices.registry import Rig
from rigcal.errors import ConflictError, RigCalError
from rigcal.jobs.runner import JobRunner
from rigcal.storage.db import check_database

if TYPE_CHECKING:  # rig_motion imports this module
    from rigcal.services.rig_motion import MotionTracker

log = logging.getLogger(__name__)
MANUAL_MOVE = "manual move"


def describe_rig(*, rig: Rig, runner: JobRunner) -> dict:
    """Return a rig's status, last known position, limits, camera and faults, without device I/O."""
    snap = rig.stage.snapshot()
    faults = rig.faults()
    holder = rig.lease.holder
    status = "faulted" if faults else "busy" if holder else "needs_homing" if snap.homing_required else "idle"
    camera = None
    if rig.camera is not None:
        height, width = rig.camera.shape_px
        camera = {"width_px": width, "height_px": height}
    # A faulted stage's last reading is history, not its position.
    position = None if rig.stage.fault is not None or snap.position is None else snap.position.to_dict()
    return {"id": rig.id, "name": rig.name, "kind": rig.kind, "status": status, "has_z": rig.stage.has_z,
            "position": position, "position_age_s": snap.age_s(), "moving": snap.moving, "holder": holder,
            "needs_homing": snap.homing_required,
            "last_move": None if snap.last_move is None else snap.last_move.to_dict(),
            "limits": rig.stage.limits.to_dict(), "faults": faults, "camera": camera,
            "sensors": sorted(rig.sensors), "job_id": runner.holder_of(rig_id=rig.id), "objective": rig.objective,
            "binning": rig.binning, "nominal_um_per_px": rig.nominal_um_per_px, "datasheet": rig.datasheet}


def move_stage(*, rig: Rig, x_um: float, y_um: float, z_um: float | None, relative: bool) -> dict:
    """Move the stage as one move under the rig's lease; return the move's outcome (`reached`, `position`).

    A rig held by a job (or another manual move) gives 409, a target outside the limits 422; a halted
    move ends with `reached: false` and where it stopped; a failed one is 503 saying `may_have_moved`.
    """
    with rig.lease.hold(holder=MANUAL_MOVE):
        if relative:
            outcome = rig.stage.move_rel(dx_um=x_um, dy_um=y_um, dz_um=z_um or 0.0, must_reach=False)
        else:
            outcome = rig.stage.move_abs(x_um=x_um, y_um=y_um, z_um=z_um, must_reach=False)
    assert outcome is not None  # a move that waits has an outcome
    return outcome.to_dict()


def home_stage(*, rig: Rig) -> None:
    """Run the controller's homing (after a lost origin) under the rig's lease; 409 for a stage without one."""
    home = getattr(rig.stage, "home", None)
    if home is None:
        raise DeviceStateError(f"stage {rig.stage.name!r} has no homing move", field="rig_id")
    with rig.lease.hold(holder="homing"):
        home()


def halt_rig(*, rig: Rig, runner: JobRunner) -> str | None:
    """Stop the stage now and cancel the job holding the rig, if any; return that job's id."""
    job_id = runner.cancel_rig_job(rig_id=rig.id)
    rig.stage.halt()
    return job_id


def reset_simulation(*, rig: Rig, tracker: "MotionTracker | None" = None) -> None:
    """Reset a virtual rig to its power-on state; 409 while anything holds it or when it is not virtual."""
    with rig.lease.hold(holder="reset"):
        if rig.oracle is None or not rig.oracle.can_reset:
            raise ConflictError(f"rig {rig.id!r} is a {rig.kind} rig; only a virtual rig can be reset",
                                field="rig_id")
        rig.oracle.reset()
        rig.stage.position()  # the stage's record follows it back to the start
    if tracker is not None:
        tracker.forget(rig_id=rig.id)  # the tracked backlash state and lab position belonged to the old physics


def read_frame_png(*, rig: Rig, seq: int | None) -> bytes:
    """Return a frame as PNG: the announced frame `seq` of the live feed, or (no seq) one snapped after now.

    Either way the frame comes from the rig's one grab loop (concurrent requests share a snap); a
    viewer of the live stream asks by `seq` and never causes a snap.
    """
    if rig.camera is None or rig.feed is None:
        raise DeviceStateError(f"rig {rig.id!r} has no camera", field="rig_id")
    frame = rig.feed.frame(seq=seq) if seq is not None else None
    return (frame or rig.feed.fresh_frame()).png()


def follow_frames(*, rig: Rig) -> AsyncIterator[dict]:
    """Return the live stream of a rig's camera (checked now: a rig without one is 409 before streaming)."""
    if rig.feed is None:
        raise DeviceStateError(f"rig {rig.id!r} has no camera", field="rig_id")
    return _frames(rig.feed)


async def _frames(feed) -> AsyncIterator[dict]:
    """Yield `frame` descriptions of the feed's live frames, or `fault` messages, while the caller watches.

    The feed sets the cadence (its rate, lower while a job runs), so every stream announces the same
    frames and each is encoded once; a frame snapped only for a fresh-frame request is not announced.
    """
    announced = 0
    with feed.watching(), feed.bus.subscribe(feed.topic) as sub:
        latest = feed.bus.latest(feed.topic)
        if latest is not None and isinstance(latest[1], LiveFrame):
            announced = latest[1].seq
            yield {"event": "frame", **latest[1].describe()}
        while True:
            _, value = await sub.next_value()
            if isinstance(value, RigCalError):
                yield {"event": "fault", "message": value.message}
                continue
            # The slot holds only the newest value: a request's frame may have displaced a live one.
            frame = value if isinstance(value, LiveFrame) and value.live else feed.newest_live()
            if frame is not None and frame.seq > announced:
                announced = frame.seq
                yield {"event": "frame", **frame.describe()}


def _reopen(device) -> str | None:
    """Reconnect one faulted device; return None, or the new fault when it fails again (kept on the device)."""
    try:
        device.reconnect()
        return None
    except DeviceError as exc:
        device.fault = exc.message
    except (OSError, TimeoutError, ValueError) as exc:
        device.fault = f"reconnect failed: {type(exc).__name__}: {exc}"
    return device.fault


def _read_back(rig: Rig) -> None:
    """Read the position after a reconnect: it proves the controller answers and records where it stands.

    A controller that lost only its cable may still be finishing the move it had; a move sent before it
    stops would start from a place nobody knows, so the read waits for the stage to stand still.
    """
    try:
        rig.stage.wait()
        rig.stage.position()
    except DeviceError:
        pass  # the stage is faulted again; the caller reports it as a failed reconnect


def reconnect_rig(*, rig: Rig) -> None:
    """Reopen every faulted device of a rig; 409 while a job holds it, 503 naming each device still failing."""
    failed = []
    with rig.lease.hold(holder="reconnect"):
        for device in rig.devices():
            if device.fault is not None:
                fault = _reopen(device)
                log.info("rig %s: reconnect %s %r: %s", rig.id, device.kind, device.name, fault or "ok")
                if fault is not None:
                    failed.append((device, fault))
        if not failed and rig.stage.fault is None:
            _read_back(rig)
    if failed:
        text = "; ".join(f"{d.kind} {d.name!r}: {fault}" for d, fault in failed)
        raise DeviceError(f"rig {rig.id!r}: reconnect failed: {text}", device=failed[0][0].name)
    if rig.stage.fault is not None:
        raise DeviceError(f"rig {rig.id!r}: reconnect failed: stage {rig.stage.name!r}: {rig.stage.fault}",
                          device=rig.stage.name)


def describe_health(*, engine, rigs, runner) -> dict:
    """Return the health document; status is "ok" only if the database answers."""
    database = check_database(engine=engine)
    rig_status = [{"id": r.id, "status": describe_rig(rig=r, runner=runner)["status"]} for r in rigs.all()]
    return {"status": "ok" if database == "ok" else "degraded", "version": __version__, "database": database,
            "rigs": rig_status}
