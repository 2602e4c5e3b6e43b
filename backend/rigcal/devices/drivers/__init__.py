"""Real device drivers over pyserial, OpenCV and vendor SDKs; each opens its port with serial.serial_for_url."""
