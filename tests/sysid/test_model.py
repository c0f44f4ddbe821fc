"""The open-loop runner reproduces the plant: same equations, same RK4, same currents."""
import numpy as np

from frankctl.sysid.excite import EXCITE_COLUMNS
from frankctl.sysid.logs import read_log
from frankctl.sysid.model import KIND_STANCE, simulate_chunks
from frankctl.sysid.segments import build_dataset, make_chunks

from .conftest import excite_custom

NOISELESS = {c: {"noise_std": 0.0, "resolution": 0.0} for c in ("theta", "L", "La", "x", "y")}


def test_chunks_replay_plant_truth(tmp_path, prior):
    scale = {"k": 1.2, "gamma": 0.8, "b2": 1.3}
    run = excite_custom(tmp_path / "r", [{"kind": "bench", "duration_s": 0.6}, {"kind": "drop", "duration_s": 1.0}],
                        scale=scale, sensors=NOISELESS)
    log = read_log(run)
    tr = np.genfromtxt(run / "trace.csv", delimiter=",", names=True)
    ds = build_dataset([log.arrays])
    chunks = make_chunks(ds, max_chunk_s=0.3, min_rows=10).chunks
    assert {c.kind for c in chunks} == {0, 1, 2}
    X0 = np.zeros((len(chunks), 8))
    for i, c in enumerate(chunks):
        r = tr[c.start]
        if c.kind == KIND_STANCE:
            X0[i, :6] = (r["theta"], r["L"], r["La"], r["thetad"], r["Ld"], r["Lad"])
        else:
            X0[i] = (r["x"], r["y"], r["theta"], r["La"], r["xd"], r["yd"], r["thetad"], r["Lad"])
    out = np.zeros((len(ds.t), 3))
    p = prior.scaled(scale).to_array()
    simulate_chunks(np.array([c.kind for c in chunks]), np.array([c.start for c in chunks]),
                    np.array([c.n for c in chunks]), X0, ds.t, ds.u_leg, ds.u_hip, p, 4, out)
    for c in chunks:
        sl = slice(c.start, c.stop)
        assert np.max(np.abs(out[sl, 2] - tr["La"][sl])) < 1e-9
        if c.kind != 2:
            assert np.max(np.abs(out[sl, 0] - tr["theta"][sl])) < 1e-9
        if c.kind == KIND_STANCE:
            assert np.max(np.abs(out[sl, 1] - tr["L"][sl])) < 1e-9
    assert len(EXCITE_COLUMNS) == len(tr.dtype.names)
