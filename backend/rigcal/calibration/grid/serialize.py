"""Plain-JSON forms of the fitted models (stored in coefficient sets, read back for compensation)."""

import dataclasses
from typing import Any

from rigcal.calibration.errors import CalibrationInputError
from rigcal.calibration.grid.full_model import FullModel
from rigcal.calibration.grid.lens import displacement_grid, lens_from_dict, lens_to_dict
from rigcal.calibration.grid.stage_model import StageErrors
from rigcal.calibration.jsonable import to_jsonable

FULL_SCHEMA = "rigcal.full-model/2"
# /1: radial lens only (k1, k2, pp), no warnings, selection or fixed reasons; still read.
FULL_SCHEMAS_READ = ("rigcal.full-model/1", FULL_SCHEMA)


def full_model_to_dict(*, model: FullModel) -> dict:
    """Return the full model as JSON-able data; units are in the keys."""
    return {"schema": FULL_SCHEMA, "j_px_per_um": list(model.j_px_per_um),
            "distortion": lens_to_dict(lens=model.distortion), "stage": dataclasses.asdict(model.stage),
            "repeat_sigma_um": model.repeat_sigma_um, "width_px": model.width_px, "height_px": model.height_px,
            "ruler_in_view": model.ruler_in_view, "values": to_jsonable(model.values),
            "uncertainties": to_jsonable(model.uncertainties), "zeroed": list(model.zeroed),
            "stats": to_jsonable(model.stats),
            "not_determined": dict(model.not_determined), "fixed": dict(model.fixed),
            "lens_selection": to_jsonable(model.lens_selection), "warnings": to_jsonable(list(model.warnings)),
            # The field on a coarse grid, so that a plot needs no knowledge of the lens model's terms.
            "distortion_map": displacement_grid(lens=model.distortion, width_px=model.width_px,
                                                height_px=model.height_px)}


def full_model_from_dict(*, data: dict) -> FullModel:
    """Rebuild a full model from its JSON form (either schema in FULL_SCHEMAS_READ)."""
    if data.get("schema") not in FULL_SCHEMAS_READ:
        raise CalibrationInputError(f"not a full model of schema {FULL_SCHEMA}: {data.get('schema')!r}", field="schema")
    return FullModel(j_px_per_um=tuple(data["j_px_per_um"]), distortion=lens_from_dict(data=data["distortion"]),
                     stage=StageErrors(**data["stage"]), repeat_sigma_um=data["repeat_sigma_um"],
                     width_px=data["width_px"], height_px=data["height_px"], ruler_in_view=data["ruler_in_view"],
                     values=data["values"], uncertainties=data["uncertainties"], zeroed=tuple(data["zeroed"]),
                     stats=data["stats"], not_determined=data.get("not_determined", {}),
                     fixed=data.get("fixed", {}), lens_selection=data.get("lens_selection", {}),
                     warnings=tuple(data.get("warnings", ())))


PAPER_SCHEMA = "rigcal.paper-model/1"



def _tuples(value):
    return tuple(_tuples(v) for v in value) if isinstance(value, list) else value


def _nan_for_none(row: dict) -> dict[str, Any]:
    return {k: (float("nan") if v is None else v) for k, v in row.items()}


def paper_model_to_dict(*, model) -> dict:
    """Return the paper model as its table (units in the keys) plus the fields that rebuild it."""
    from rigcal.calibration.grid.paper.model import model_to_dict

    return {"schema": PAPER_SCHEMA, "table": model_to_dict(model), "fields": to_jsonable(dataclasses.asdict(model))}


def paper_model_from_dict(*, data: dict):
    """Rebuild a paper model from its stored form."""
    from rigcal.calibration.grid.paper.model import PaperModel
    from rigcal.calibration.grid.paper.pairs import PairResult

    if data.get("schema") != PAPER_SCHEMA:
        raise CalibrationInputError(f"not a paper model of schema {PAPER_SCHEMA}: {data.get('schema')!r}",
                                    field="schema")
    fields: dict[str, Any] = {k: (float("nan") if v is None else _tuples(v)) for k, v in data["fields"].items()
                              if k != "pairs"}
    for name in ("magnification", "magnification_ratio"):
        if fields.get(name) != fields.get(name):
            fields[name] = None
    pairs = tuple(PairResult(**_nan_for_none(p)) for p in data["fields"]["pairs"])
    return PaperModel(**fields, pairs=pairs)
