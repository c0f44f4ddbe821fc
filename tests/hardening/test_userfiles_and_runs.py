"""Issue 11: the user-file reader's limits (alias bombs, tags, sizes), the atomic run-directory
claim, parameter bounds, the sysid torn-line rule and the Dask cluster's loopback binding."""
from __future__ import annotations

import multiprocessing as mp
from pathlib import Path

import pytest

from frankctl.userfiles import MAX_YAML_NODES, UserFileError, parse_yaml, read_text, read_yaml_mapping

ROOT = Path(__file__).resolve().parents[2]


def _bomb(levels: int, width: int = 9) -> str:
    names = [f"l{i}" for i in range(levels + 1)]
    text = f"{names[0]}: &{names[0]} [{', '.join(['x'] * width)}]\n"
    for p, c in zip(names, names[1:]):
        text += f"{c}: &{c} [{', '.join([f'*{p}'] * width)}]\n"
    return text


def test_alias_bomb_is_refused_without_expanding_it():
    text = _bomb(9)  # 9^10 leaves once expanded, ~400 bytes written
    assert len(text) < 600
    with pytest.raises(UserFileError, match=f"more than {MAX_YAML_NODES} nodes"):
        parse_yaml(text, "bomb.yaml")


def test_modest_anchors_still_work():
    data = parse_yaml("base: &b {k: 1, m: 2}\na: *b\nb: *b\n", "ok.yaml")
    assert data == {"base": {"k": 1, "m": 2}, "a": {"k": 1, "m": 2}, "b": {"k": 1, "m": 2}}
    assert parse_yaml(_bomb(2), "small.yaml")["l2"][0][0] == ["x"] * 9  # 9^3 leaves: within budget


def test_recursive_alias_is_refused():
    with pytest.raises(UserFileError, match="recursive alias"):
        parse_yaml("a: &a [1, *a]\n", "rec.yaml")


@pytest.mark.parametrize("text", ["!!python/object/apply:os.system ['true']", "a: !!python/name:os.system"])
def test_python_tags_are_refused(text):
    with pytest.raises(UserFileError, match="tag not allowed"):
        parse_yaml(text, "tag.yaml")


def test_file_size_limit(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text("a: 1\n" * 10)
    with pytest.raises(UserFileError, match="at most 20 bytes"):
        read_text(p, max_bytes=20)


def test_error_names_file_and_rule(tmp_path):
    p = tmp_path / "l.yaml"
    p.write_text("[1, 2]\n")
    with pytest.raises(UserFileError) as e:
        read_yaml_mapping(p, what="config file")
    assert e.value.problems == [f"{p}: top level must be a mapping, got list"]


# ------------------------------------------------------------------ the run-directory claim

def _claim(path: str, barrier, results) -> None:
    from frankctl.runs.rundir import RunWriter

    barrier.wait()
    try:
        run = RunWriter.create(Path(path), Path("unused"), "x", 0)
        run.write_start("a: 1\n", [], 0, "apex_height", "h", "h", ["test"])
        results.put("ok")
    except FileExistsError as e:
        results.put(f"refused: {e}")


@pytest.mark.parametrize("pre_existing", [False, True], ids=["new_dir", "empty_dir"])
def test_exactly_one_of_many_racing_runs_gets_the_directory(tmp_path, pre_existing):
    """Whatever the interleaving: 6 processes released together, one owner (no timing assumed)."""
    out = tmp_path / "same"
    if pre_existing:
        out.mkdir()
    ctx = mp.get_context("fork")
    for trial in range(3):
        target = out / str(trial) if not pre_existing else out
        if pre_existing and trial:
            break
        barrier, results = ctx.Barrier(6), ctx.Queue()
        procs = [ctx.Process(target=_claim, args=(str(target), barrier, results)) for _ in range(6)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(60)
        got = [results.get(timeout=10) for _ in procs]
        assert got.count("ok") == 1, got
        assert all(g == "ok" or g.startswith("refused") for g in got)
        assert not (target / ".frankctl-lock").exists()  # released after the first file


def test_claim_refuses_a_directory_with_files(tmp_path):
    from frankctl.runs.rundir import RunWriter

    (tmp_path / "keep.txt").write_text("x")
    with pytest.raises(FileExistsError, match="not empty"):
        RunWriter.create(tmp_path, Path("unused"), "x", 0)


# ------------------------------------------------------------------ parameter bounds

def test_huge_parameter_names_key_value_and_range():
    from frankctl.config.load import load_experiment
    from frankctl.userfiles import ConfigError

    with pytest.raises(ConfigError) as e:
        load_experiment(ROOT / "configs" / "apex_height.yaml", ["robot.k=1e300"])
    (line,) = e.value.problems
    assert line.startswith("robot.k = ") and "1e300" in line and "[23.89, 238900]" in line


def test_every_shipped_config_is_within_bounds():
    from frankctl.params import PARAM_BOUNDS, load_params

    p = load_params(ROOT / "configs" / "frank.yaml")
    for name, (lo, hi) in PARAM_BOUNDS.items():
        v = getattr(p, name) if name != "d_l" else p.d_l_value
        assert lo <= v <= hi, name


# ------------------------------------------------------------------ sysid: torn last line

def test_trace_cut_after_its_last_comma_is_skipped(tmp_path):
    from typer.testing import CliRunner

    from frankctl.cli.main import app
    from frankctl.sysid.logs import read_log

    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["simulate", str(ROOT / "configs" / "apex_height.yaml"), "-q",
                                 "--set", "commands.hops=2", "--out", str(run)])
    assert r.exit_code == 0, r.output
    trace = run / "trace.csv"
    lines = trace.read_text().splitlines(keepends=True)
    full = len(read_log(run).arrays.t)
    last = lines[-1].rstrip("\n")
    trace.write_text("".join(lines[:-1]) + last[:last.rindex(",") + 1])  # cut just after the last comma
    log = read_log(run)
    assert len(log.arrays.t) == full - 1
    assert any("incomplete" in n for n in log.notes)


# ------------------------------------------------------------------ dask on loopback

def test_local_cluster_binds_loopback_only():
    from frankctl.sweep.run import dask_client

    with dask_client(workers=1) as client:
        assert client.scheduler.address.startswith("tcp://127.0.0.1:")
        # what the HTTP (dashboard) server is really bound to, not what its link says
        hosts = client.run_on_scheduler(_http_hosts)
        assert hosts and set(hosts) == {"127.0.0.1"}, hosts


def _http_hosts(dask_scheduler=None) -> list[str]:
    server = dask_scheduler.http_server
    return sorted({s.getsockname()[0] for s in getattr(server, "_sockets", {}).values()})
