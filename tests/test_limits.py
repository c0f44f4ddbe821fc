"""The bounds on what reaches the currents (frankctl/limits.py, docs/limits.md): each one
refuses a value just outside it and accepts one just inside, on a shipped config."""
from __future__ import annotations

from pathlib import Path

import pytest

from frankctl import limits
from frankctl.config.load import load_experiment
from frankctl.userfiles import ConfigError

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "configs" / "apex_height.yaml"


def load_config(path, overrides=None):
    return load_experiment(path, overrides)[0]


def _edges(b: limits.Bound):
    """(key, value just inside, value just outside) for a bound, on the base config."""
    cfg = load_config(BASE)
    hi = b.hi(cfg) if b.hi is not None else None
    lo = b.lo(cfg) if b.lo is not None else None
    if b.key == "controller.poles.omega_n":  # the faster pole of the pair is checked: zeta = 1 there
        return hi * 0.999, hi * 1.001
    if hi is not None:
        return hi * 0.999 if hi > 0 else hi - 1e-6, hi * 1.001 if hi > 0 else hi + 1e-6
    return lo * 1.001 if lo > 0 else lo + 1e-6, lo * 0.999 if lo > 0 else lo - 1e-6


@pytest.mark.parametrize("b", limits.BOUNDS, ids=lambda b: b.key)
def test_each_bound_sits_where_it_says(b):
    inside, outside = _edges(b)
    extra = []
    if b.key.startswith("touchdown.theta_m"):  # keep min < max
        extra = ["touchdown.theta_min_deg=-59", "touchdown.theta_max_deg=59"]
    load_config(BASE, extra + [f"{b.key}={inside!r}"])
    with pytest.raises(ConfigError) as e:
        load_config(BASE, extra + [f"{b.key}={outside!r}"])
    msg = str(e.value)
    named = "controller.poles" if b.key == "controller.poles.omega_n" else b.key  # the pair is named as a pair
    assert msg.startswith(f"{named} = ") and "docs/limits.md" in msg and "\n" not in msg, msg
    if b.absolute:
        with pytest.raises(ConfigError):
            load_config(BASE, extra + [f"{b.key}={-outside!r}"])


def test_poles_follow_the_rate():
    # 400 1/s is fine at 1 kHz (limit 628) and too fast at 500 Hz (limit 314)
    load_config(BASE, ["controller.poles.p3=400"])
    with pytest.raises(ConfigError, match="at most 314.159"):
        load_config(BASE, ["controller.poles.p3=400", "controller.rate_hz=500"])
    # an overdamped pair: omega_n 200 with zeta 2 has a pole at 746 1/s
    with pytest.raises(ConfigError, match=r"controller.poles = '\{omega_n: 200, zeta: 2\}': the pair's faster pole is 746.4"):
        load_config(BASE, ["controller.poles.omega_n=200", "controller.poles.zeta=2"])
    # zeta alone can make the pair too fast: the message names the pair, with the zeta typed
    with pytest.raises(ConfigError, match=r"zeta: 1e\+300"):
        load_config(BASE, ["controller.poles.zeta=1e300"])


def test_every_shipped_config_is_inside_the_bounds():
    for p in sorted((ROOT / "configs").rglob("*.yaml")):
        text = p.read_text()
        if ("kind: sysid_excite" in text or "\nbase:" in text or text.startswith("base:") or p.name == "frank.yaml"
                or "\nviability:" in text):  # excitation, sweep, robot and viability files are not run configs
            continue
        load_config(p)


def test_docs_print_the_table():
    assert limits.markdown_table() in (ROOT / "docs" / "limits.md").read_text()


def test_excite_chirps_stay_within_u_max():
    from frankctl.sysid.logs import load_excite_config

    exc = ROOT / "configs" / "sysid_excite.yaml"
    load_excite_config(exc, ["episodes.0.sea_chirp.amplitude_A=10"])
    with pytest.raises(ConfigError, match="robot.u_max = 15 A"):
        load_excite_config(exc, ["episodes.0.sea_chirp.amplitude_A=1e300"])
