"""RigCal: positioning calibration and compensation for microscope micromanipulation rigs."""

__version__ = "0.1.0"
