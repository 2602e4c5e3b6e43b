"""The rig file: every wrong field is a ValidationError naming file and field; the examples load.

Real-port examples are parsed and their stage config is handed to the driver factory unconnected;
the emulated and folder examples are opened for real. A hardware rig is opened on emu:// emulators.
"""

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from rigcal.devices.clock import SimClock
from rigcal.devices.drivers import build_stage
from rigcal.devices.errors import DeviceError
from rigcal.devices.rigfile.rigs import load_rigs, parse_rig_file
from rigcal.devices.simulated.emulators.asi import AsiEmulator
from rigcal.devices.simulated.emulators.keyence import KeyenceEmulator
from rigcal.devices.simulated.emulators.registry import register_emulator, unregister_emulator
from rigcal.devices.simulated.emulators.sensor_signal import SensorSignal
from rigcal.errors import ValidationError

EXAMPLES = sorted((Path(__file__).resolve().parents[2] / "examples" / "rigs").glob("*.toml"))
STAGE = '[rig.stage]\ndriver = "asi"\nport = "/dev/ttyUSB0"\nlimits = { x = [-100, 100], y = [-100, 100] }\n'


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


def test_there_are_the_six_examples():
    names = {p.name for p in EXAMPLES}
    assert {"virtual-asi-pty.toml", "asi-ms2000.toml", "prior-proscan.toml", "zaber.toml",
            "keyence-gauge.toml", "folder-camera.toml"} <= names


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_every_example_parses_and_its_real_stage_config_suits_the_driver(path):
    for spec in parse_rig_file(path=path):
        if spec.kind == "hardware":
            config = {k: v for k, v in spec.stage.items() if k != "name"}
            stage = build_stage(config=config, name="s", limits=spec.limits, connect=False)
            assert not stage.transport.is_open and stage.transport.url == spec.stage["port"]


def test_the_virtual_asi_example_opens_the_asi_driver_on_a_pty_and_closes_it():
    registry = load_rigs(path=next(p for p in EXAMPLES if p.name == "virtual-asi-pty.toml"))
    rig = registry.get("virtual-asi")
    line = rig.oracle.lines["asi-stage"]
    assert type(rig.stage).__name__ == "AsiStage" and Path(line.url).is_symlink()
    rig.stage.move_rel(dx_um=123.4, dy_um=-50.0)
    assert (rig.stage.position().x_um, rig.stage.position().y_um) == (123.4, -50.0)
    assert rig.camera.snap().meta["true_lab_um"] == pytest.approx([123.4, -50.0], abs=1.0)
    registry.close()
    assert not Path(line.url).exists() and not Path(line.url).parent.exists()


def test_the_folder_camera_example_replays_its_frames(tmp_path):
    example = next(p for p in EXAMPLES if p.name == "folder-camera.toml")
    shutil.copy(example, tmp_path / example.name)
    (tmp_path / "frames").mkdir()
    for i in range(2):
        cv2.imwrite(str(tmp_path / "frames" / f"f{i}.png"), np.full((30, 40), 10 * i + 5, np.uint8))
    registry = load_rigs(path=tmp_path / example.name)
    rig = registry.get("replay")
    try:
        assert [int(rig.camera.snap().image[0, 0]) for _ in range(3)] == [5, 15, 5]
        assert rig.nominal_um_per_px == 0.5 and type(rig.stage).__name__ == "PriorStage"
        assert rig.ruler_pitch_um is None, "a real camera sees no virtual ruler; the rig file names none"
    finally:
        registry.close()


def test_the_ruler_pitch_comes_from_the_rig_file(tmp_path):
    spec, = parse_rig_file(path=write(tmp_path, '[[rig]]\nid = "r"\nruler_pitch_um = 10.0\n' + STAGE))
    assert spec.kind == "hardware" and spec.ruler_pitch_um == 10.0
    spec, = parse_rig_file(path=write(tmp_path, '[[rig]]\nid = "r"\n' + STAGE))
    assert spec.ruler_pitch_um is None, "no ruler unless the rig file names one"
    registry = load_rigs(path=write(tmp_path, '[[rig]]\nid = "v"\nkind = "virtual"\n'))
    assert registry.get("v").ruler_pitch_um == 50.0, "the virtual rig's own ruler"
    registry.close()
    with pytest.raises(ValidationError) as err:
        parse_rig_file(path=write(tmp_path, '[[rig]]\nid = "r"\nruler_pitch_um = 0\n' + STAGE))
    assert err.value.field == "rig[0].ruler_pitch_um"


def test_a_hardware_rig_opens_its_stage_and_shares_one_keyence_line(tmp_path, request):
    clock = SimClock()
    asi = register_emulator(name="rigfile-asi", emulator=AsiEmulator(clock=clock))
    signals = [SensorSignal(source=lambda v=v: v) for v in (100.0, 200.0)]
    keyence = register_emulator(name="rigfile-keyence", emulator=KeyenceEmulator(signals=signals))
    request.addfinalizer(lambda: [unregister_emulator(name=n) for n in ("rigfile-asi", "rigfile-keyence")])
    path = write(tmp_path, f"""
[[rig]]
id = "bench"
objective = "20x"
binning = 2
[rig.stage]
driver = "asi"
port = "{asi}"
limits = {{ x = [-1000, 1000], y = [-1000, 1000] }}
axes = {{ x = {{ sign = 1 }}, y = {{ sign = -1 }} }}
[[rig.sensors]]
name = "A"
driver = "keyence"
port = "{keyence}"
[[rig.sensors]]
name = "B"
driver = "keyence"
port = "{keyence}"
amplifier = 1
""")
    registry = load_rigs(path=path)
    rig = registry.get("bench")
    try:
        assert rig.kind == "hardware" and rig.objective == "20x" and rig.binning == 2 and rig.camera is None
        rig.stage.move_abs(x_um=10.0, y_um=20.0, wait=False)
        assert rig.sensors["A"].transport is rig.sensors["B"].transport
        assert (rig.sensors["A"].read_um(), rig.sensors["B"].read_um()) == (100.0, 200.0)
    finally:
        registry.close()
    assert not rig.stage.transport.is_open and not rig.sensors["A"].transport.is_open


def test_a_port_that_does_not_open_names_the_file_and_the_rig(tmp_path):
    path = write(tmp_path, '[[rig]]\nid = "gone"\n' + STAGE.replace("/dev/ttyUSB0", str(tmp_path / "no-tty")))
    with pytest.raises(DeviceError) as err:
        load_rigs(path=path)
    assert err.value.file == str(path) and "rig 'gone'" in err.value.message and "no-tty" in err.value.message


RIG = '[[rig]]\nid = "r"\n'
FIELD_ERRORS = [
    ("kind", RIG + 'kind = "robot"\n', "rig[0].kind"),
    ("id", '[[rig]]\nid = "a b"\n', "rig[0].id"),
    ("id twice", RIG + RIG, "rig[1].id"),
    ("binning", RIG + "binning = 0\n", "rig[0].binning"),
    ("nominal", RIG + "nominal_um_per_px = -1.0\n", "rig[0].nominal_um_per_px"),
    ("unknown key", RIG + "colour = 1\n", "rig[0].colour"),
    ("preset", RIG + 'preset = "fancy"\n', "rig[0].preset"),
    ("seed", RIG + 'seed = "one"\n', "rig[0].seed"),
    ("virtual limits", RIG + "limits = { x = [0, 1] }\n", "rig[0].limits.y"),
    ("xyz case", RIG + 'kind = "virtual-xyz"\ncase = 9\n', "rig[0].case"),
    ("line", RIG + 'kind = "virtual-asi"\nline = "usb"\n', "rig[0].line"),
    ("stage on a virtual rig", RIG + 'kind = "virtual"\n' + STAGE, "rig[0].stage"),
    ("no stage", RIG + 'kind = "hardware"\n', "rig[0].stage"),
    ("driver", RIG + STAGE.replace('"asi"', '"newport"'), "rig[0].stage.driver"),
    ("port missing", RIG + STAGE.replace('port = "/dev/ttyUSB0"\n', ""), "rig[0].stage.port"),
    ("port type", RIG + STAGE.replace('"/dev/ttyUSB0"', "5"), "rig[0].stage.port"),
    ("baud type", RIG + STAGE + 'baud = "fast"\n', "rig[0].stage.baud"),
    ("baud sign", RIG + STAGE + "baud = -9600\n", "rig[0].stage.baud"),
    ("baud typo", RIG + STAGE + "buad = 9600\n", "rig[0].stage.buad"),
    ("timeout", RIG + STAGE + "reply_timeout_s = 0\n", "rig[0].stage.reply_timeout_s"),
    ("retries", RIG + STAGE + "query_retries = 50\n", "rig[0].stage.query_retries"),
    ("limits missing", RIG + STAGE.replace("limits = { x = [-100, 100], y = [-100, 100] }\n", ""),
     "rig[0].stage.limits"),
    ("limits order", RIG + STAGE.replace("x = [-100, 100]", "x = [100, -100]"), "rig[0].stage.limits.x"),
    ("limits text", RIG + STAGE.replace("x = [-100, 100]", 'x = ["a", 1]'), "rig[0].stage.limits.x"),
    ("z limits", RIG + STAGE + "axes = { x = {}, y = {}, z = {} }\n", "rig[0].stage.limits"),
    ("axis sign", RIG + STAGE + "axes = { x = { sign = 1 }, y = { sign = 2 } }\n", "rig[0].stage.axes.y.sign"),
    ("axis missing", RIG + STAGE + "axes = { y = { sign = 1 } }\n", "rig[0].stage.axes.x"),
    ("axis key", RIG + STAGE + "axes = { x = { units = 1 }, y = {} }\n", "rig[0].stage.axes.x.units"),
    ("prior xy step", RIG + STAGE.replace('"asi"', '"prior"') + 'axes = { x = { um_per_step = "0.1" }, y = {} }\n',
     "rig[0].stage.axes.x.um_per_step"),
    ("zaber step", RIG + STAGE.replace('"asi"', '"zaber"') + 'axes = { x = { um_per_microstep = "-1" }, y = {} }\n',
     "rig[0].stage.axes.x.um_per_microstep"),
    ("zaber address", RIG + STAGE.replace('"asi"', '"zaber"') + "axes = { x = { address = 0 }, y = {} }\n",
     "rig[0].stage.axes.x.address"),
    ("asi speed key", RIG + STAGE + "max_speed_um_s = 10.0\n", "rig[0].stage.max_speed_um_s"),
    ("busy window", RIG + STAGE + "busy_rise_window_s = 60\n", "rig[0].stage.busy_rise_window_s"),
    ("zaber resolution", RIG + STAGE.replace('"asi"', '"zaber"') + "axes = { x = { microstep_resolution = 0 }, y = {} }\n",
     "rig[0].stage.axes.x.microstep_resolution"),
    ("asi resolution key", RIG + STAGE + "microstep_resolution = 64\n", "rig[0].stage.microstep_resolution"),
    ("camera driver", RIG + STAGE + '[rig.camera]\ndriver = "gopro"\n', "rig[0].camera.driver"),
    ("virtual camera", RIG + STAGE + '[rig.camera]\ndriver = "virtual"\n', "rig[0].camera.driver"),
    ("folder path", RIG + STAGE + '[rig.camera]\ndriver = "folder"\n', "rig[0].camera.path"),
    ("camera source", RIG + STAGE + '[rig.camera]\ndriver = "opencv"\nsource = 1.5\n', "rig[0].camera.source"),
    ("camera key", RIG + STAGE + '[rig.camera]\ndriver = "opencv"\nexposure = 3\n', "rig[0].camera.exposure"),
    ("sensor driver", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "laser"\nport = "p"\n',
     "rig[0].sensors[0].driver"),
    ("sensor name", RIG + STAGE + '[[rig.sensors]]\ndriver = "keyence"\nport = "p"\n', "rig[0].sensors[0].name"),
    ("sensor port", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "microepsilon"\n',
     "rig[0].sensors[0].port"),
    ("sensor twice", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "keyence"\nport = "p"\n'
     '[[rig.sensors]]\nname = "A"\ndriver = "keyence"\nport = "p"\namplifier = 1\n', "rig[0].sensors[1].name"),
    ("amplifier", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "keyence"\nport = "p"\namplifier = 120\n',
     "rig[0].sensors[0].amplifier"),
    ("head", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "keyence"\nport = "p"\nhead = "IL-999"\n',
     "rig[0].sensors[0].head"),
    ("ild key", RIG + STAGE + '[[rig.sensors]]\nname = "A"\ndriver = "microepsilon"\nport = "p"\nhead = "x"\n',
     "rig[0].sensors[0].head"),
    ("datasheet figure", RIG + '[rig.datasheet]\nx = { accuracy_um = -3 }\n', "rig[0].datasheet.x.accuracy_um"),
    ("datasheet key", RIG + '[rig.datasheet]\nx = { precision_um = 1 }\n', "rig[0].datasheet.x.precision_um"),
    ("datasheet empty", RIG + '[rig.datasheet]\nsource = "ASI"\n', "rig[0].datasheet.x"),
    ("top level", '[rigs]\nid = "r"\n', "rigs"),
    ("no rig", "title = 'x'\n", "title"),
    ("empty", "", "rig"),
]


@pytest.mark.parametrize("text, field", [(t, f) for _, t, f in FIELD_ERRORS], ids=[i for i, _, _ in FIELD_ERRORS])
def test_every_wrong_field_is_named_with_the_file(tmp_path, text, field):
    path = write(tmp_path, text)
    with pytest.raises(ValidationError) as err:
        parse_rig_file(path=path)
    assert err.value.field == field and err.value.file == str(path)
    assert str(path) in err.value.message and field in err.value.message


@pytest.mark.parametrize("axes, field", [
    ('axes = { x = {}, y = {} }\n', "rig[0].stage.axes.x.um_per_microstep"),
], ids=["zaber unit missing"])
def test_driver_rules_are_named_with_the_file_before_any_port_opens(tmp_path, axes, field):
    # The driver factory's own checks run unconnected, so the nonexistent port is never tried.
    path = write(tmp_path, RIG + STAGE.replace('"asi"', '"zaber"') + axes)
    with pytest.raises(ValidationError) as err:
        load_rigs(path=path)
    assert err.value.field == field and err.value.file == str(path)


def test_a_datasheet_reaches_the_rig(tmp_path):
    registry = load_rigs(path=write(tmp_path, '[[rig]]\nid = "bench"\nkind = "virtual"\n[rig.datasheet]\n'
                                    'source = "stage manual, table 3"\nx = { accuracy_um = 3, repeatability_um = 0.7 }\n'))
    assert registry.get("bench").datasheet == {"source": "stage manual, table 3", "axes": {
        "x": {"accuracy_um": 3.0, "repeatability_um": 0.7, "reversal_um": None}}}


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ValidationError, match="does not exist"):
        parse_rig_file(path=tmp_path / "none.toml")
    with pytest.raises(ValidationError, match="not valid TOML") as err:
        parse_rig_file(path=write(tmp_path, "[[rig]\n"))
    assert err.value.file == str(tmp_path / "rig.toml")


def test_the_existing_virtual_kinds_load_unchanged(tmp_path):
    registry = load_rigs(path=write(tmp_path, '[[rig]]\nid = "bench-1"\nkind = "virtual"\npreset = "backlash"\n'
                                    'seed = 7\nlimits = { x = [-10000, 10000], y = [-8000, 8000] }\n'
                                    '[[rig]]\nid = "ortho"\nkind = "virtual-xyz"\ncase = 4\n'))
    bench, ortho = registry.get("bench-1"), registry.get("ortho")
    assert bench.kind == "virtual" and bench.oracle.truth.preset == "backlash" and bench.stage.limits.y.max_um == 8000.0
    assert ortho.kind == "virtual-xyz" and sorted(ortho.sensors) == ["A", "B", "C"]


@pytest.mark.parametrize("driver", ["asi", "prior", "zaber"])
def test_each_virtual_driver_kind_runs_the_real_driver_on_a_pty(tmp_path, driver):
    registry = load_rigs(path=write(tmp_path, f'[[rig]]\nid = "e"\nkind = "virtual-{driver}"\nseed = 2\n'
                                    'limits = { x = [-2000, 2000], y = [-2000, 2000] }\n'))
    rig = registry.get("e")
    try:
        assert rig.kind == f"virtual-{driver}" and type(rig.stage).__name__.lower() == f"{driver}stage"
        rig.stage.move_abs(x_um=600.0, y_um=-450.0)
        assert rig.stage.position().x_um == pytest.approx(600.0, abs=0.05)
        assert rig.camera.snap().meta["true_lab_um"] == pytest.approx([600.0, -450.0], abs=2.0)
        with pytest.raises(ValidationError):
            rig.stage.move_abs(x_um=2500.0, y_um=0.0)  # the soft limits of the file, before any byte
    finally:
        registry.close()
