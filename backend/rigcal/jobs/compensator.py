"""One stored coefficient set's models read once, giving compensated commands: click-to-centre and true lab
displacements. Shared by the validation jobs and the compensated-move services."""

import math
import threading
import weakref
from collections import OrderedDict
from dataclasses import dataclass

from rigcal.calibration.grid.full_model import (
    FullModel,
    axis_travels,
    compensation_warnings,
    full_command_for_click,
    full_command_for_displacement,
    lab_displacement_for_click,
)
from rigcal.calibration.grid.paper.compensation import paper_command_for_click, paper_command_for_displacement
from rigcal.calibration.grid.paper.model import PaperModel
from rigcal.calibration.grid.serialize import full_model_from_dict, paper_model_from_dict
from rigcal.errors import ConflictError, ValidationError
from rigcal.storage import captures_repo, coefficients_repo


def _sign(value: float, previous: int) -> int:
    return previous if value == 0 else (1 if value > 0 else -1)


def _check_owner(record, *, rig_id: str | None, objective: str | None, binning: int | None) -> None:
    for name, asked, own in (("rig_id", rig_id, record.rig_id), ("objective", objective, record.objective),
                             ("binning", binning, record.binning)):
        if asked is not None and own is not None and asked != own:
            raise ConflictError(f"coefficient set {record.id} belongs to {name} {own!r}, not {asked!r}", field=name)


def _finish(dx: float, dy: float, prev_x: int, prev_y: int, model: str, warnings: list | None = None) -> dict:
    if not (math.isfinite(dx) and math.isfinite(dy)):
        raise ValidationError("the model gives no finite command for this input", field="model")
    return {"command_dx_um": dx, "command_dy_um": dy, "new_dir_x": _sign(dx, prev_x), "new_dir_y": _sign(dy, prev_y),
            "model": model, "warnings": warnings or []}


def _full_warnings(full: FullModel, d_lab: tuple[float, float], prev_x: int, prev_y: int) -> list[dict]:
    # A move that relies on a parameter the capture did not determine says so (docs/full-model.md, "Warnings").
    travel_x, travel_y = axis_travels(model=full, dx_um=d_lab[0], dy_um=d_lab[1])
    return compensation_warnings(model=full, travel_x=travel_x, travel_y=travel_y, prev_dir_x=prev_x,
                                 prev_dir_y=prev_y)


@dataclass(frozen=True)
class ParsedModels:
    """A coefficient set's two models as objects; `paper` is None when the set holds none (then `paper_error`)."""

    full: FullModel
    paper: PaperModel | None
    paper_error: str


# Parsed models of recently used sets, per database (engine), so that a compensated move parses nothing. A
# stored set never changes, so its id names one content until it is deleted (then forget_set_models drops it,
# since SQLite may hand the freed id to the next set); created_at in the key guards a set written by another
# process. An active profile pointed at another set is simply another key.
_PARSED: "weakref.WeakKeyDictionary[object, OrderedDict[tuple, ParsedModels]]" = weakref.WeakKeyDictionary()
_PARSED_LOCK = threading.Lock()
PARSED_KEPT = 16


def _parsed_of(sessions) -> OrderedDict:
    """Return the cache of one database (created on first use, gone with its engine)."""
    engine = sessions.kw["bind"]
    if engine not in _PARSED:
        _PARSED[engine] = OrderedDict()
    return _PARSED[engine]


def parse_set_models(*, sessions, record) -> ParsedModels:
    """Return the set's models, parsed once per (id, created_at) and kept for the PARSED_KEPT latest sets."""
    key = (record.id, record.created_at)
    with _PARSED_LOCK:
        cache = _parsed_of(sessions)
        if (hit := cache.get(key)) is not None:
            cache.move_to_end(key)
            return hit
    paper, paper_error = None, record.paper_model.get("error", "not fitted")
    if "fields" in record.paper_model:
        try:
            paper, paper_error = paper_model_from_dict(data=record.paper_model), ""
        except ValueError as exc:  # the full model stays usable; asking for the paper model says why not
            paper_error = str(exc)
    models = ParsedModels(full=full_model_from_dict(data=record.full_model), paper=paper, paper_error=paper_error)
    with _PARSED_LOCK:
        cache = _parsed_of(sessions)
        cache[key] = models
        while len(cache) > PARSED_KEPT:
            cache.popitem(last=False)
    return models


def forget_set_models(*, sessions, coefficient_set_id: int) -> None:
    """Drop a deleted set's parsed models."""
    with _PARSED_LOCK:
        cache = _parsed_of(sessions)
        for key in [k for k in cache if k[0] == coefficient_set_id]:
            del cache[key]


@dataclass(frozen=True)
class Compensator:
    """One coefficient set's models, read once: a validation job issues hundreds of moves from it."""

    set_id: int
    capture_id: int
    full: FullModel
    paper: PaperModel | None
    paper_error: str
    nominal_um_per_px: float | None
    none_sign: float = 1.0  # −1 for Fiji tile positions: a tile further right shows content further left

    def _paper(self) -> PaperModel:
        if self.paper is None:
            raise ValidationError(f"coefficient set {self.set_id} has no paper model: {self.paper_error}",
                                  field="model")
        return self.paper

    def _nominal(self) -> float:
        if not self.nominal_um_per_px:
            raise ValidationError("model 'none' needs the capture's nominal_um_per_px, which it lacks", field="model")
        return float(self.nominal_um_per_px)

    def compensate(self, *, dx_um: float, dy_um: float, model: str, prev_dir_x: int, prev_dir_y: int) -> dict:
        """Return the command that moves the stage truly by (dx, dy) µm in the lab frame."""
        if model == "full":
            cx, cy, nx, ny = full_command_for_displacement(model=self.full, dx_um=dx_um, dy_um=dy_um,
                                                           prev_dir_x=prev_dir_x, prev_dir_y=prev_dir_y)
            return _finish(cx, cy, nx, ny, model, _full_warnings(self.full, (dx_um, dy_um), prev_dir_x, prev_dir_y))
        if model == "paper":
            cx, cy = paper_command_for_displacement(model=self._paper(), dx_um=dx_um, dy_um=dy_um)
            return _finish(cx, cy, prev_dir_x, prev_dir_y, model)
        self._nominal()
        return _finish(dx_um, dy_um, prev_dir_x, prev_dir_y, model)

    def click_to_center(self, *, u_px: float, v_px: float, model: str, prev_dir_x: int, prev_dir_y: int) -> dict:
        """Return the relative command that brings the sample point seen at (u, v) to the image centre."""
        full = self.full
        if not (0 <= u_px <= full.width_px - 1 and 0 <= v_px <= full.height_px - 1):
            raise ValidationError(f"({u_px}, {v_px}) is outside the {full.width_px}×{full.height_px} px image",
                                  field="u_px" if not 0 <= u_px <= full.width_px - 1 else "v_px")
        if model == "full":
            cx, cy, nx, ny = full_command_for_click(model=full, u_px=u_px, v_px=v_px, prev_dir_x=prev_dir_x,
                                                    prev_dir_y=prev_dir_y)
            d_lab = lab_displacement_for_click(model=full, u_px=u_px, v_px=v_px)
            return _finish(cx, cy, nx, ny, model, _full_warnings(full, (float(d_lab[0]), float(d_lab[1])),
                                                                 prev_dir_x, prev_dir_y))
        if model == "paper":
            cx, cy = paper_command_for_click(model=self._paper(), u_px=u_px, v_px=v_px, width_px=full.width_px,
                                             height_px=full.height_px)
            return _finish(cx, cy, prev_dir_x, prev_dir_y, model)
        nominal = self._nominal()
        centre_u, centre_v = (full.width_px - 1) / 2.0, (full.height_px - 1) / 2.0
        # An uncalibrated rig: the sample must move by the pixel offset times the nominal scale, in the
        # direction the capture's positions count (stage positions carry the content along; tile positions
        # of a Fiji import count the other way).
        sign = self.none_sign
        return _finish(sign * (centre_u - u_px) * nominal, sign * (centre_v - v_px) * nominal, prev_dir_x,
                       prev_dir_y, model)


def load_compensator(*, sessions, coefficient_set_id: int, rig_id: str | None = None, objective: str | None = None,
                     binning: int | None = None) -> Compensator:
    """Read a coefficient set (404) and check that it belongs to the rig, objective and binning asked (409)."""
    record = coefficients_repo.get_coefficient_set(sessions=sessions, coefficient_set_id=coefficient_set_id)
    _check_owner(record, rig_id=rig_id, objective=objective, binning=binning)
    meta = captures_repo.get_capture(sessions=sessions, capture_id=record.capture_id).meta
    provenance = meta.get("import") or {}  # captures imported before positions_kind was recorded: by layout
    tiles = provenance.get("positions_kind", "tile" if provenance.get("layout") == "fiji" else "stage") == "tile"
    models = parse_set_models(sessions=sessions, record=record)
    return Compensator(set_id=record.id, capture_id=record.capture_id, full=models.full, paper=models.paper,
                       paper_error=models.paper_error, nominal_um_per_px=meta.get("nominal_um_per_px"),
                       none_sign=-1.0 if tiles else 1.0)
