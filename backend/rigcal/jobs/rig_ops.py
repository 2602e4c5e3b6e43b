"""Direct rig operations for the API: status, jog and absolute moves, halt, live frames."""

import cv2

from rigcal.devices.registry import Rig
from rigcal.errors import DeviceStateError, RigBusyError, ValidationError
from rigcal.jobs.runner import JobRunner


def describe_rig(*, rig: Rig, runner: JobRunner) -> dict:
    """Return a rig's status, position, limits, camera and faults."""
    faults = rig.faults()
    job_id = runner.holder_of(rig_id=rig.id)
    status = "faulted" if faults else ("busy" if job_id else "idle")
    position = None
    if rig.stage.fault is None:
        pos = rig.stage.position()
        position = {"x_um": pos.x_um, "y_um": pos.y_um, "z_um": pos.z_um}
    camera = None
    if rig.camera is not None:
        height, width = rig.camera.shape_px
        camera = {"width_px": width, "height_px": height}
    return {"id": rig.id, "name": rig.name, "kind": rig.kind, "status": status, "has_z": rig.stage.has_z,
            "position": position, "limits": rig.stage.limits.to_dict(), "faults": faults, "camera": camera,
            "sensors": sorted(rig.sensors), "job_id": job_id, "objective": rig.objective,
            "binning": rig.binning, "nominal_um_per_px": rig.nominal_um_per_px}


def move_stage(*, rig: Rig, runner: JobRunner, x_um: float, y_um: float, z_um: float | None,
               relative: bool) -> None:
    """Move the stage as one move; a rig held by a job gives 409, a target outside the limits 422."""
    holder = runner.holder_of(rig_id=rig.id)
    if holder:
        raise RigBusyError(f"rig {rig.id!r} is running job {holder}; halt it first", field="rig_id")
    if relative:
        rig.stage.move_rel(dx_um=x_um, dy_um=y_um, dz_um=z_um or 0.0)
    else:
        rig.stage.move_abs(x_um=x_um, y_um=y_um, z_um=z_um)


def halt_rig(*, rig: Rig, runner: JobRunner) -> str | None:
    """Stop the stage now and cancel the job holding the rig, if any; return that job's id."""
    job_id = runner.cancel_rig_job(rig_id=rig.id)
    rig.stage.halt()
    return job_id


def snap_png(*, rig: Rig) -> bytes:
    """Snap a frame and return it as PNG bytes."""
    if rig.camera is None:
        raise DeviceStateError(f"rig {rig.id!r} has no camera", field="rig_id")
    ok, buf = cv2.imencode(".png", rig.camera.snap().image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise ValidationError("the camera frame could not be encoded")
    return buf.tobytes()
