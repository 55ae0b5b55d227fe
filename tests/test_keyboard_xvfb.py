"""The keyboard path end to end: `latent_keyboard` through LeRobot's pynput `KeyboardTeleop`, with keys typed
into a virtual X server (Debian's `xvfb`) by pynput's XTest controller.

pynput's `dummy` backend cannot be driven (its listener is the abstract base, which never runs), and
LeRobot's `KeyboardTeleop` does not import pynput at all without `DISPLAY` on Linux, so the test needs an
X server: the one in `DISPLAY`, else an `Xvfb` it starts. It runs in a subprocess, because pynput picks
its backend (`PYNPUT_BACKEND=xorg` here, `dummy` in the rest of the suite) once per process."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Types keys with pynput's controller and prints `get_action()` after each chord, one JSON line each.
PROBE = """
import json, pathlib, sys, tempfile, time
from pynput.keyboard import Controller
from lerobot_latent.teleop.devices import LatentKeyboardConfig, LatentKeyboardTeleop

device = LatentKeyboardTeleop(LatentKeyboardConfig(calibration_dir=pathlib.Path(tempfile.mkdtemp())))
device.connect()
keys = Controller()
time.sleep(0.3)
for chord in ["dwc", "asm", "f", ""]:
    for key in chord:
        keys.press(key)
    time.sleep(0.3)
    print(json.dumps(device.get_action()), flush=True)
    for key in chord:
        keys.release(key)
    time.sleep(0.1)
device.disconnect()
del keys
"""


@pytest.fixture
def display():
    """An X display: the session's, or a fresh Xvfb (stopped afterwards)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if shutil.which("Xvfb") is None:
        pytest.skip(
            "no X display and no Xvfb (apt-get install xvfb): pynput's dummy backend cannot listen, and "
            "LeRobot's KeyboardTeleop needs DISPLAY"
        )
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "320x240x24", "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write)
    with os.fdopen(read) as pipe:
        number = pipe.readline().strip()
    try:
        if not number:
            pytest.skip("Xvfb did not start")
        yield f":{number}"
    finally:
        server.terminate()
        server.wait(timeout=10)


def test_typed_keys_reach_get_action(display):
    env = {
        **os.environ,
        "DISPLAY": display,
        "PYNPUT_BACKEND": "xorg",
        "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])),
    }
    done = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=120, check=False
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    assert len(lines) == 4, done.stderr[-2000:]
    right_up_close, left_down_mode, finished, released = (json.loads(line) for line in lines)
    assert right_up_close == {"latent.0": 1.0, "latent.1": 1.0, "gripper": 1.0, "mode": 0.0, "done": 0.0}
    assert left_down_mode == {"latent.0": -1.0, "latent.1": -1.0, "gripper": 0.0, "mode": 1.0, "done": 0.0}
    assert finished["done"] == 1.0 and finished["latent.0"] == 0.0
    assert not any(released.values())
