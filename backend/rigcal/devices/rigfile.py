"""Read the rig configuration file (TOML) and build its rigs; the virtual rig when there is none."""

import tomllib
from pathlib import Path

from rigcal.devices.clock import SimClock
from rigcal.devices.interfaces import AxisLimits, StageLimits
from rigcal.devices.registry import Rig, RigRegistry
from rigcal.devices.simulated.gauge_stage import build_virtual_xyz_rig
from rigcal.devices.simulated.rig import DEFAULT_LIMITS, build_virtual_rig
from rigcal.errors import ValidationError


def _limits_from(table: dict, *, file: str, where: str) -> StageLimits:
    try:
        axes = {name: AxisLimits(float(table[name][0]), float(table[name][1])) for name in ("x", "y")}
        z = AxisLimits(float(table["z"][0]), float(table["z"][1])) if "z" in table else None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise ValidationError(f"{where}.limits must hold x, y (and z) as [min_um, max_um]: {exc}",
                              file=file, field=f"{where}.limits") from None
    return StageLimits(x=axes["x"], y=axes["y"], z=z)


def _build_rig(table: dict, *, index: int, file: str, time_scale: float) -> Rig:
    where = f"rig[{index}]"
    kind = table.get("kind", "virtual")
    if kind == "virtual-xyz":
        return build_virtual_xyz_rig(rig_id=str(table.get("id", f"virtual-xyz-{index}")),
                                     case=int(table.get("case", 1)), seed=int(table.get("seed", 1)),
                                     clock=SimClock(real_time_scale=time_scale))
    if kind != "virtual":
        raise ValidationError(f"{where}.kind {kind!r} is not supported (supported: virtual, virtual-xyz)",
                              file=file, field=f"{where}.kind")
    limits = _limits_from(table["limits"], file=file, where=where) if "limits" in table else DEFAULT_LIMITS
    return build_virtual_rig(rig_id=str(table.get("id", f"virtual-{index}")),
                             preset=str(table.get("preset", "typical")), seed=int(table.get("seed", 1)),
                             clock=SimClock(real_time_scale=time_scale), limits=limits)


def load_rigs(*, path: Path | None, preset: str = "typical", seed: int = 1, time_scale: float = 0.0) -> RigRegistry:
    """Build the rigs of a TOML file (`[[rig]]` tables), or the default virtual rig when path is None."""
    if path is None:
        return RigRegistry([
            build_virtual_rig(preset=preset, seed=seed, clock=SimClock(real_time_scale=time_scale)),
            build_virtual_xyz_rig(seed=seed, clock=SimClock(real_time_scale=time_scale))])
    try:
        doc = tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValidationError(f"rig file {path} does not exist", file=str(path)) from None
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(f"rig file {path} is not valid TOML: {exc}", file=str(path)) from None
    tables = doc.get("rig", [])
    if not tables:
        raise ValidationError("the rig file defines no [[rig]] table", file=str(path), field="rig")
    return RigRegistry([_build_rig(t, index=i, file=str(path), time_scale=time_scale) for i, t in enumerate(tables)])
