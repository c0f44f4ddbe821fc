"""The command horizon tests of test_hw_horizon_device.py, run against the C firmware: the same
test functions with DeviceProtocol replaced by CDevice (so the two cannot drift apart)."""
from __future__ import annotations

import pytest

from frankctl.hardware.cdevice import CDevice

from . import test_hw_horizon_device as _py
from .conftest import need_c_device


@pytest.fixture(autouse=True)
def _c_firmware(monkeypatch):
    need_c_device()
    monkeypatch.setattr(_py, "DeviceProtocol", CDevice)


for _name in dir(_py):
    if _name.startswith("test_"):
        globals()[_name] = getattr(_py, _name)
