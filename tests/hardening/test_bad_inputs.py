"""Issue 11: every command, every kind of bad input -> exit 2, one line naming the key or the
file (and the rule), no traceback, nothing written outside --out (docs/limits.md).

Table-driven: each input kind is a function that writes the bad file(s) into a scratch
directory and says which name the message must contain; each command is a function of the
bad config / file it is given. Run in-process through the typer app (typer.testing.CliRunner),
from an empty working directory, so a stray results/ would show.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from frankctl.cli.main import app

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"
runner = CliRunner()

ALIAS_BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [*{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}, *{p}]\n"
    for p, c in zip("abcdefgh", "bcdefghi"))


def _base(name: str) -> dict:
    data = yaml.safe_load((CONFIGS / name).read_text())
    data["robot"] = str(CONFIGS / "frank.yaml")
    return data


def _write(path: Path, content: str | bytes) -> Path:
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    return path


# ---------------------------------------------------------------- kinds of bad config file
# kind(tmp, base) -> (path of the config to pass, text the one message line must contain)

def k_empty(tmp, base):
    p = _write(tmp / "empty.yaml", "")
    return p, "empty.yaml"


def k_binary(tmp, base):
    p = _write(tmp / "binary.yaml", bytes(range(256)) * 4)
    return p, "binary.yaml"


def k_directory(tmp, base):
    p = tmp / "adir.yaml"
    p.mkdir()
    return p, "adir.yaml"


def k_list(tmp, base):
    p = _write(tmp / "list.yaml", "- 1\n- 2\n")
    return p, "list.yaml"


def k_python_tag(tmp, base):
    p = _write(tmp / "tag.yaml", "robot: !!python/object/apply:os.system ['echo pwned']\n")
    return p, "tag.yaml"


def k_alias_bomb(tmp, base):
    p = _write(tmp / "bomb.yaml", ALIAS_BOMB)
    return p, "bomb.yaml"


def k_not_yaml(tmp, base):
    p = _write(tmp / "broken.yaml", "robot: [1, 2\nkind: {\n")
    return p, "broken.yaml"


def k_missing_file(tmp, base):
    return tmp / "nowhere" / "missing.yaml", "missing.yaml"


def _with(tmp, base, name, edit):
    data = _base(base)
    edit(data)
    return _write(tmp / name, yaml.safe_dump(data))


def k_robot_dir(tmp, base):
    (tmp / "robotdir").mkdir()
    return _with(tmp, base, "robot_dir.yaml", lambda d: d.update(robot=str(tmp / "robotdir"))), "robotdir"


def k_robot_binary(tmp, base):
    _write(tmp / "robot.bin", b"\xff\xfe\x00\x01" * 64)
    return _with(tmp, base, "robot_bin.yaml", lambda d: d.update(robot=str(tmp / "robot.bin"))), "robot.bin"


def k_robot_missing(tmp, base):
    return _with(tmp, base, "robot_missing.yaml", lambda d: d.update(robot=str(tmp / "gone.yaml"))), "gone.yaml"


def _robot_value(value):
    def kind(tmp, base):
        def edit(d):
            d["robot"] = yaml.safe_load((CONFIGS / "frank.yaml").read_text())
            d["robot"]["k"] = value
        return _with(tmp, base, "value.yaml", edit), "robot.k"
    kind.__name__ = f"k_robot_k_{value}"
    return kind


def k_missing_key(tmp, base):
    return _with(tmp, base, "nokey.yaml", lambda d: d.pop("robot")), "robot"


def k_unknown_key(tmp, base):
    return _with(tmp, base, "unknown.yaml", lambda d: d.update(gainz=1)), "gainz"


FILE_KINDS = [k_empty, k_binary, k_directory, k_list, k_python_tag, k_alias_bomb, k_not_yaml, k_missing_file,
              k_robot_dir, k_robot_binary, k_robot_missing, _robot_value(float("nan")), _robot_value(float("inf")),
              _robot_value(1e300), _robot_value(-5.0), k_missing_key, k_unknown_key]


# ---------------------------------------------------------------- commands taking a config
# command(config, out) -> argv; base: which shipped config the value kinds start from

def c_simulate(cfg, out):
    return ["simulate", str(cfg), "-q", "--out", str(out)]


def c_run_hardware(cfg, out):
    return ["run-hardware", str(cfg), "--port", "socket://127.0.0.1:9", "--yes", "--out", str(out)]


def c_emulate(cfg, out):
    return ["emulate", str(cfg), "--tcp", "0", "--quiet"]


def c_sysid_excite(cfg, out):
    return ["sysid", "excite", str(cfg), "--out", str(out)]


def c_sweep(cfg, out):
    return ["sweep", str(cfg), "--out", str(out), "-q"]


def c_sweep_base(cfg, out):
    """The bad config as a sweep's base."""
    spec = out.parent / "files" / f"sweep_of_{cfg.name}.sweep.yaml"
    spec.write_text(yaml.safe_dump({"base": str(cfg), "grid": {"controller.poles.zeta": [1.0, 1.2]}}))
    return ["sweep", str(spec), "--out", str(out), "-q"]


CONFIG_COMMANDS = [(c_simulate, "apex_height.yaml"), (c_run_hardware, "apex_height.yaml"),
                   (c_emulate, "apex_height.yaml"), (c_sysid_excite, "sysid_excite.yaml"),
                   (c_sweep_base, "apex_height.yaml")]


def check_clean_error(result, needle: str, cwd: Path, out: Path | None) -> None:
    """Exit 2, exactly one non-empty line on stderr, naming ``needle``; no traceback; nothing
    written in the working directory or at --out. (stdout may have said what was validated.)"""
    text = result.stderr
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output!r} {result.exception!r}"
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line, got {lines}"
    assert needle in lines[0], f"{needle!r} not in {lines[0]!r}"
    assert len(lines[0]) < 400, "the message must not print an expanded value"
    assert not any(cwd.iterdir()), f"written outside --out: {list(cwd.iterdir())}"
    if out is not None:
        assert not out.exists(), f"--out {out} was created"


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    files = tmp_path / "files"
    files.mkdir()
    monkeypatch.chdir(cwd)
    return cwd, files, tmp_path / "out"


@pytest.mark.parametrize("kind", FILE_KINDS, ids=lambda k: k.__name__[2:])
@pytest.mark.parametrize("command,base", CONFIG_COMMANDS, ids=lambda c: getattr(c, "__name__", "")[2:] or None)
def test_bad_config_is_a_clean_error(scratch, command, base, kind):
    cwd, files, out = scratch
    cfg, needle = kind(files, base)
    if command is c_sweep_base and kind in (k_directory, k_missing_file):
        needle = cfg.name
    check_clean_error(runner.invoke(app, command(cfg, out)), needle, cwd, out)


SWEEP_FILE_KINDS = [k_empty, k_binary, k_directory, k_list, k_python_tag, k_alias_bomb, k_not_yaml, k_missing_file]


@pytest.mark.parametrize("kind", SWEEP_FILE_KINDS, ids=lambda k: k.__name__[2:])
def test_bad_sweep_file_is_a_clean_error(scratch, kind):
    cwd, files, out = scratch
    spec, needle = kind(files, "apex_height.yaml")
    check_clean_error(runner.invoke(app, c_sweep(spec, out)), needle, cwd, out)


@pytest.mark.parametrize("spec, needle", [
    ({"random": {"samples": 10**9, "perturb": {"k": 5}}}, "random.samples"),
    ({"grid": {f"controller.poles.{k}": list(range(1, 41)) for k in ("omega_n", "zeta", "p3", "p4")}},
     "at most 100000 points"),
    ({"seeds": {"count": 10**9}}, "at most 100000 seeds"),
])
def test_sweep_size_limits(scratch, spec, needle):
    cwd, files, out = scratch
    p = _write(files / "big.yaml", yaml.safe_dump({"base": str(CONFIGS / "apex_height.yaml"), **spec}))
    check_clean_error(runner.invoke(app, ["sweep", str(p), "--dry-run"]), needle, cwd, None)


@pytest.mark.parametrize("override, needle", [
    ("robot.k=1e300", "robot.k"), ("robot.k=.inf", "robot.k"), ("robot.k=.nan", "robot.k"),
    ("robot.m_s=1e-9", "robot.m_s"), ("plant.scale={k: 1e300}", "plant.scale.k"),
    ("commands.hops=1000000000", "commands.hops"), ("commands.hold_hops=99999", "commands.hold_hops"),
    ("commands.h_apex.0=1e9", "commands.h_apex"), ("controller.rate_hz=1e12", "controller.rate_hz"),
    ("robot=[1, 2]", "robot"), ("a: &a [1]", "--set"),
    ("sensors={contact_delay_ticks: 20, contact_debounce_ticks: 20}", "sensors.contact_debounce_ticks"),
    ("sensors.contact_debounce_ticks=-1", "sensors.contact_debounce_ticks"),
    # issue 28: absurd values that reached the currents (frankctl/limits.py)
    ("controller.poles.p4=1e300", "controller.poles.p4"), ("controller.poles.p3=1e300", "controller.poles.p3"),
    ("controller.poles.omega_n=1e300", "omega_n: 1e+300"), ("controller.poles.zeta=1e300", "zeta: 1e+300"),
    ("touchdown.K=1e300", "touchdown.K"), ("controller.t_blend_s=1e300", "controller.t_blend_s"),
    ("touchdown.theta0_deg=1e300", "touchdown.theta0_deg"), ("sensors.L.noise_std=1e300", "sensors.L.noise_std"),
    ("controller.rate_hz=0.001", "controller.rate_hz"), ("controller.La_flight=1e300", "controller.La_flight"),
    ("controller.sea_kp=1e300", "controller.sea_kp"),
])
@pytest.mark.parametrize("command", [c_simulate, c_run_hardware, c_emulate], ids=lambda c: c.__name__[2:])
def test_bad_override_is_a_clean_error(scratch, command, override, needle):
    cwd, files, out = scratch
    argv = command(CONFIGS / "apex_height.yaml", out) + ["--set", override]
    check_clean_error(runner.invoke(app, argv), needle, cwd, out)


# ---------------------------------------------------------------- --out

def _out_cases(files: Path):
    f = _write(files / "afile.txt", "precious\n")
    return [(f, "afile.txt"), (f / "sub", "afile.txt")]


@pytest.mark.parametrize("which", [0, 1], ids=["out_is_a_file", "out_under_a_file"])
@pytest.mark.parametrize("command", [c_simulate, c_run_hardware, c_sysid_excite, c_sweep],
                         ids=lambda c: c.__name__[2:])
def test_out_that_is_a_file_is_a_clean_error(scratch, command, which):
    cwd, files, _ = scratch
    out, needle = _out_cases(files)[which]
    cfg = CONFIGS / ("sysid_excite.yaml" if command is c_sysid_excite else
                     "sweep_gains.yaml" if command is c_sweep else "apex_height.yaml")
    argv = command(cfg, out)
    if command is c_simulate:
        argv += ["--set", "commands.hops=1"]
    r = runner.invoke(app, argv)
    check_clean_error(r, needle, cwd, None)
    assert (files / "afile.txt").read_text() == "precious\n"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_unwritable_out_is_a_clean_error(scratch):
    cwd, files, _ = scratch
    ro = files / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        r = runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", ro / "run"))
        check_clean_error(r, "ro/run", cwd, None)
    finally:
        ro.chmod(0o700)


# ---------------------------------------------------------------- emulate options

@pytest.mark.parametrize("args, needle", [
    (["--tcp", "99999"], "--tcp"), (["--tcp", "-1"], "--tcp"), (["--protocol-major", "300"], "--protocol-major"),
    (["--watchdog-ms", "0"], "--watchdog-ms"), (["--u-max", "nan"], "u_max"), (["--firmware", "1.2.999"], "--firmware"),
    (["--lockstep-watchdog-ms", "0"], "--lockstep-watchdog-ms"), (["--stats", "/"], "--stats"),
    (["--stats", "/nonexistent/dir/s.json"], "--stats"), (["--device", "rust"], "--device"),
    (["--u-max", "1e300"], "--u-max 1e+300: must be in (0, robot.u_max = 15] A"), (["--u-max", "15.5"], "--u-max"),
    (["--fault", "delay:1e300"], "a delay is at most 1000 ms"),
    (["--fault", "delay:5", "--clock", "lockstep"], "--fault delay: needs --clock realtime"),
])
def test_emulate_options_out_of_range(scratch, args, needle):
    cwd, files, _ = scratch
    r = runner.invoke(app, ["emulate", str(CONFIGS / "apex_height.yaml"), "--quiet", *args])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and isinstance(r.exception, SystemExit)
    assert needle in r.output
    assert not any(cwd.iterdir())


def test_emulate_device_c_without_a_compiler_is_a_clean_error(scratch, monkeypatch, tmp_path):
    from frankctl.hardware import cdevice

    cwd, files, _ = scratch
    monkeypatch.setattr(cdevice, "_lib", None)  # not the library an earlier test loaded
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))  # nothing cached: it must compile
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    monkeypatch.delenv("FRANKCTL_FIRMWARE_LIB", raising=False)
    r = runner.invoke(app, ["emulate", str(CONFIGS / "apex_height.yaml"), "--quiet", "--device", "c"])
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output and isinstance(r.exception, SystemExit)
    assert "--device c" in r.output and "no-such-cc" in r.output
    assert not any(cwd.iterdir())


# ---------------------------------------------------------------- sysid fit --params

@pytest.mark.parametrize("kind", [k_empty, k_binary, k_directory, k_list, k_python_tag, k_alias_bomb,
                                  k_not_yaml, k_missing_file], ids=lambda k: k.__name__[2:])
def test_bad_params_file_is_a_clean_error(scratch, kind):
    cwd, files, _ = scratch
    params, needle = kind(files, "apex_height.yaml")
    out = files / "fitted.yaml"
    r = runner.invoke(app, ["sysid", "fit", str(files), "--params", str(params), "--out", str(out)])
    check_clean_error(r, needle, cwd, out)


# ---------------------------------------------------------------- report and sweep --resume

def _fake_run(d: Path, metadata: str | bytes) -> Path:
    d.mkdir(parents=True)
    _write(d / "metadata.json", metadata)
    _write(d / "status.json", '{"status": "completed", "reason": "", "hops": 0}')
    _write(d / "config.yaml", "kind: apex_height\n")
    _write(d / "steps.csv", "hop\n")
    return d


@pytest.mark.parametrize("metadata", ["[1, 2]", b"\xff\xfe\x00", "{not json"], ids=["list", "binary", "broken"])
def test_report_of_run_with_bad_metadata_is_a_clean_error(scratch, metadata):
    cwd, files, _ = scratch
    run = _fake_run(files / "run", metadata)
    out = files / "report"
    # The report keeps going: a broken file of one run is a noted problem of that run, not a crash.
    r = runner.invoke(app, ["report", str(run), "--out", str(out), "--no-animation"])
    assert r.exit_code in (0, 2) and (r.exception is None or isinstance(r.exception, SystemExit)), \
        (r.output, r.exception)
    assert "Traceback" not in r.output
    assert not any(cwd.iterdir())
    # sysid fit needs the run's identity: there a broken metadata.json is the error
    real = files / "real"
    assert runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", real) + ["--set", "commands.hops=1"]
                         ).exit_code == 0
    _write(real / "metadata.json", metadata)
    fitted = files / "fitted.yaml"
    r = runner.invoke(app, ["sysid", "fit", str(real), "--params", str(CONFIGS / "frank.yaml"), "--out", str(fitted)])
    check_clean_error(r, "metadata.json", cwd, fitted)


def _fake_sweep(d: Path, sweep_json: str | bytes, points: str | bytes) -> Path:
    d.mkdir(parents=True)
    _write(d / "sweep.json", sweep_json)
    _write(d / "points.csv", points)
    return d


@pytest.mark.parametrize("sweep_json, points, needle", [
    ("[1]", "point,status\n", "sweep.json"),
    (b"\xff\x00", "point,status\n", "sweep.json"),
    ("{broken", "point,status\n", "sweep.json"),
    ('{"name": "x", "axes": [], "metrics": []}', b"\xff\xfe\x00\x00garbage", "points.csv"),
])
def test_report_of_bad_sweep_dir_is_a_clean_error(scratch, sweep_json, points, needle):
    cwd, files, _ = scratch
    sd = _fake_sweep(files / "sweep", sweep_json, points)
    r = runner.invoke(app, ["report", str(sd), "--out", str(files / "rep")])
    check_clean_error(r, needle, cwd, files / "rep")


@pytest.mark.parametrize("sweep_json, points, needle", [
    ("[1]", "point\n", "sweep.json"),
    (b"\xff\x00", "point\n", "sweep.json"),
])
def test_sweep_resume_of_bad_sweep_dir_is_a_clean_error(scratch, sweep_json, points, needle):
    cwd, files, _ = scratch
    sd = _fake_sweep(files / "sweep", sweep_json, points)
    r = runner.invoke(app, ["sweep", str(CONFIGS / "sweep_gains.yaml"), "--out", str(sd), "--resume", "-q"])
    check_clean_error(r, needle, cwd, None)


def test_resume_with_binary_points_csv_is_a_clean_error(scratch):
    from frankctl.sweep.run import prepare_sweep_dir
    from frankctl.sweep.spec import load_sweep

    cwd, files, _ = scratch
    sd = files / "sweep"
    prepare_sweep_dir(load_sweep(CONFIGS / "sweep_gains.yaml"), sd, resume=False)
    _write(sd / "points.csv", b"\x00\xff" * 100)
    r = runner.invoke(app, ["sweep", str(CONFIGS / "sweep_gains.yaml"), "--out", str(sd), "--resume", "-q"])
    check_clean_error(r, "points.csv", cwd, None)


@pytest.mark.parametrize("hops", ["0-100000000", "0-1000,2000-3000", "5-3", "x"])
def test_report_hops_range_is_limited(scratch, hops):
    cwd, files, _ = scratch
    run = files / "run"
    run.mkdir()
    r = runner.invoke(app, ["report", str(run), "--hops", hops, "--out", str(files / "rep")])
    check_clean_error(r, "--hops", cwd, files / "rep")


# ---------------------------------------------------------------- planted links (issue 28)

def _one_clean_line(result, needle: str) -> str:
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output!r} {result.exception!r}"
    assert isinstance(result.exception, SystemExit), repr(result.exception)
    assert "Traceback" not in result.output
    lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], lines
    return lines[0]


def test_world_writable_existing_out_is_refused(scratch):
    """The issue's case: an existing, empty, world-writable --out, where anyone can plant
    steps.csv/trace.csv links once the lock appears. Refused before anything is written."""
    cwd, files, _ = scratch
    victim = _write(files / "victim.txt", "precious\n")
    out = files / "shared"
    out.mkdir()
    out.chmod(0o777)
    r = runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", out) + ["--set", "commands.hops=1"])
    assert "writable by others" in _one_clean_line(r, str(out))
    assert list(out.iterdir()) == [] and victim.read_text() == "precious\n"
    assert not any(cwd.iterdir())


@pytest.mark.parametrize("planted", ["steps.csv", "trace.csv"])
def test_link_planted_after_the_lock_is_not_written_through(scratch, monkeypatch, planted):
    """steps.csv or trace.csv planted as a symlink to a file outside --out right after the run
    claimed it (the race of issue 28, here made certain): the run stops with exit 2 naming the
    file, the file outside is untouched, and the run's status says error."""
    import frankctl.runs.rundir as runs  # where RunWriter.write_start calls release_claim

    cwd, files, _ = scratch
    victim = _write(files / "victim.txt", "precious\n")
    out = files / "run"
    release = runs.release_claim

    def release_and_plant(path):
        release(path)
        (Path(path) / planted).symlink_to(victim)

    monkeypatch.setattr(runs, "release_claim", release_and_plant)
    r = runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", out) + ["--set", "commands.hops=1"])
    _one_clean_line(r, str(out / planted))
    assert victim.read_text() == "precious\n"
    assert (out / planted).is_symlink()
    assert yaml.safe_load((out / "status.json").read_text())["status"] == "error"
    assert not list(out.glob("*.tmp")) and not any(cwd.iterdir())


# ---------------------------------------------------------------- issue 28: validated before created

def k_fifo(tmp, base):
    p = tmp / "fifo.yaml"
    os.mkfifo(p)  # open() would block until a writer came: refused from its stat
    return p, "fifo.yaml"


def k_duplicate_key(tmp, base):
    text = yaml.safe_dump(_base(base)) + "seed: 7\nseed: 8\n"
    return _write(tmp / "dup.yaml", text), "seed"


def k_bool_for_int(tmp, base):
    data = _base(base)
    data["seed"] = True
    return _write(tmp / "boolseed.yaml", yaml.safe_dump(data)), "seed"


def k_duplicate_kind(tmp, base):
    # was reported as "commands.step_length = None ..." (the second kind's schema), not as the duplicate
    other = "step_length" if _base(base)["kind"] != "step_length" else "apex_height"
    return _write(tmp / "dupkind.yaml", yaml.safe_dump(_base(base)) + f"kind: {other}\n"), "'kind': duplicate key"


def k_bool_count_in_file(tmp, base):
    # `commands.hops: true` ran 1 hop; the excitation config's count of the same kind is rate_hz
    data = _base(base)
    if "commands" in data:
        data["commands"]["hops"] = True
        return _write(tmp / "boolhops.yaml", yaml.safe_dump(data)), "commands.hops = True: true is a boolean"
    data["rate_hz"] = True
    return _write(tmp / "boolrate.yaml", yaml.safe_dump(data)), "rate_hz = True: true is a boolean"


ISSUE28_KINDS = [k_fifo, k_duplicate_key, k_bool_for_int, k_duplicate_kind, k_bool_count_in_file]


@pytest.mark.parametrize("kind", ISSUE28_KINDS, ids=lambda k: k.__name__[2:])
@pytest.mark.parametrize("command,base", [(c_simulate, "apex_height.yaml"), (c_sysid_excite, "sysid_excite.yaml"),
                                          (c_sweep_base, "apex_height.yaml")],
                         ids=lambda c: getattr(c, "__name__", "")[2:] or None)
def test_issue28_bad_config_is_a_clean_error(scratch, command, base, kind):
    cwd, files, out = scratch
    cfg, needle = kind(files, base)
    check_clean_error(runner.invoke(app, command(cfg, out)), needle, cwd, out)


@pytest.mark.parametrize("override", ["commands.hops=true", "robot.k=true", "controller.poles.p4=false"])
def test_boolean_where_a_number_is_expected(scratch, override):
    cwd, files, out = scratch
    r = runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", out) + ["--set", override])
    check_clean_error(r, override.split("=")[0], cwd, out)
    assert "boolean" in r.stderr


def test_duplicate_key_in_a_nested_mapping_names_the_dotted_key(tmp_path):
    from frankctl.userfiles import UserFileError, parse_yaml

    with pytest.raises(UserFileError, match=r"commands\.hops.*duplicate key \(line 3\)"):
        parse_yaml("commands:\n  hops: 2\n  hops: 3\n", "x.yaml")
    # a key overriding a << merge is not a duplicate; safe_load's result otherwise
    text = "a: &a {x: 1, y: 2}\nb:\n  <<: *a\n  x: 5\n"
    assert parse_yaml(text, "m.yaml") == yaml.safe_load(text)


@pytest.mark.parametrize("argv", [
    ["simulate", str(CONFIGS / "apex_height.yaml"), "-q"],
    ["sweep", str(CONFIGS / "sweep_gains.yaml"), "-q"],
    ["report", "."],
    ["sysid", "fit", ".", "--params", str(CONFIGS / "frank.yaml")],
], ids=["simulate", "sweep", "report", "sysid_fit"])
def test_empty_out_is_refused(scratch, argv):
    cwd, files, _ = scratch
    check_clean_error(runner.invoke(app, argv + ["--out", ""]), "--out ''", cwd, None)


@pytest.mark.parametrize("scheduler, needle", [("tcp://127.0.0.1:1", "cannot reach"),
                                               ("garbage://", "not a scheduler address")])
def test_unusable_scheduler_leaves_nothing_behind(scratch, scheduler, needle):
    cwd, files, out = scratch
    r = runner.invoke(app, c_sweep(CONFIGS / "sweep_gains.yaml", out) + ["--scheduler", scheduler])
    check_clean_error(r, needle, cwd, out)


def test_out_name_too_long_is_a_clean_error(scratch):
    cwd, files, _ = scratch
    out = files / ("x" * 300)
    # the one line quotes the 300-character name itself, so check_clean_error's length cap does not apply
    _one_clean_line(runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", out)), "File name too long")
    assert not any(files.iterdir()) and not any(cwd.iterdir())  # (out.exists() itself raises ENAMETOOLONG)


def _read_only_dir(files: Path) -> Path:
    """A directory writes into fail with EROFS (a read-only tmpfs) or EACCES (chmod, not root)."""
    ro = files / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        import subprocess

        if subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)],
                          capture_output=True).returncode != 0:
            pytest.skip("root without mount: no read-only directory to try")
    else:
        ro.chmod(0o500)
    return ro


@pytest.fixture
def read_only(scratch):
    ro = _read_only_dir(scratch[1])
    yield ro
    if os.geteuid() == 0:
        import subprocess

        subprocess.run(["umount", str(ro)], capture_output=True)
    else:
        ro.chmod(0o700)


@pytest.fixture
def short_run(scratch):
    run = scratch[1] / "run"
    assert runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", run) + ["--set", "commands.hops=2"]
                         ).exit_code == 0
    return run


def test_report_into_a_read_only_or_file_out_is_a_clean_error(scratch, read_only, short_run):
    cwd, files, _ = scratch
    r = runner.invoke(app, ["report", str(short_run), "--no-animation", "--out", str(read_only / "rep")])
    check_clean_error(r, str(read_only / "rep"), cwd, read_only / "rep")
    f = _write(files / "afile", "x")
    r = runner.invoke(app, ["report", str(short_run), "--no-animation", "--out", str(f)])
    check_clean_error(r, "is a file", cwd, None)


def test_sysid_fit_out_is_checked_before_the_fit(scratch, read_only, short_run, monkeypatch):
    from frankctl.sysid import fit as F

    cwd, files, _ = scratch

    def no_fit(*a, **k):
        raise AssertionError("the fit ran before --out was checked")

    monkeypatch.setattr(F, "fit", no_fit)
    args = ["sysid", "fit", str(short_run), "--params", str(CONFIGS / "frank.yaml"), "--out"]
    check_clean_error(runner.invoke(app, args + [str(read_only / "fitted.yaml")]), "fitted.yaml", cwd,
                      read_only / "fitted.yaml")
    (files / "od").mkdir()
    check_clean_error(runner.invoke(app, args + [str(files / "od"), "--force"]), "is a directory", cwd, None)
    _write(files / "x_report", "")
    check_clean_error(runner.invoke(app, args + [str(files / "x.yaml"), "--force"]), "x_report", cwd, files / "x.yaml")


# ---------------------------------------------------------------- messages (issue 28)

def test_a_union_names_the_member_the_user_meant(scratch):
    # seeds: a list of ints or {count, start}; a mapping with a bad count is about seeds.count,
    # not "seeds.list[int]: Input should be a valid list"
    cwd, files, out = scratch
    p = _write(files / "s.yaml", f"name: s\nbase: {CONFIGS / 'apex_height.yaml'}\nseeds: {{count: -1}}\n")
    r = runner.invoke(app, ["sweep", str(p), "--dry-run"])
    check_clean_error(r, "seeds.count = -1: Input should be greater than or equal to 1", cwd, None)
    assert "list" not in r.stderr and "SeedRange" not in r.stderr


def test_an_unrelated_robot_file_is_not_echoed(scratch):
    cwd, files, out = scratch
    _write(files / "other.yaml", "password: hunter2-SECRET\nuser: me\n")
    cfg = _write(files / "c.yaml", (CONFIGS / "apex_height.yaml").read_text().replace("robot: frank.yaml",
                                                                                        "robot: other.yaml"))
    r = runner.invoke(app, c_simulate(cfg, out))
    check_clean_error(r, "robot: 2 unknown keys (password, user)", cwd, out)
    assert "hunter2" not in r.output


def test_several_problems_are_one_line_with_a_count(scratch):
    cwd, files, out = scratch
    r = runner.invoke(app, c_simulate(CONFIGS / "apex_height.yaml", out) + [
        "--set", "robot.k=-1", "--set", "robot.m_s=-1", "--set", "controller.zeta_x=1"])
    check_clean_error(r, "(and 2 more problems)", cwd, out)


@pytest.mark.parametrize("draw, needle", [
    ("{uniform: [1]}", "random.draws.robot.k.uniform = [1]: needs two numbers [low, high], got 1"),
    ("{normal: {mean: 0, std: -1}}", "random.draws.robot.k.normal.std = -1: Input should be greater than or equal to 0"),
    ("{normal: [0, -1]}", "random.draws.robot.k.normal = [0, -1]: needs a mapping {mean, std}"),
    ("{uniform: [.nan, 1]}", "random.draws.robot.k.uniform = [nan, 1]: need finite low <= high"),
    ("{uniform: [1, 0]}", "random.draws.robot.k.uniform = [1, 0]: need finite low <= high"),
    ("{choice: []}", "random.draws.robot.k.choice = []: List should have at least 1 item"),
    ("{integers: [5, 1]}", "random.draws.robot.k.integers = [5, 1]: need low < high"),
    ("{bogus: 1}", "random.draws.robot.k = {'bogus': 1}: a draw is one mapping of uniform"),
    ("{uniform: [0, 1], choice: [1]}", "random.draws.robot.k = {'uniform': [0, 1], 'choice': [1]}: a draw is one"),
])
def test_a_bad_draw_is_one_line_about_the_draw_written(scratch, draw, needle):
    # issue 28: each of these printed 7-8 lines of every union member's complaint, four of them
    # starting with the uniform member's ("uniform: required key is missing") whatever was written
    cwd, files, out = scratch
    p = _write(files / "s.yaml", f"name: s\nbase: {CONFIGS / 'apex_height.yaml'}\nrandom:\n  samples: 2\n"
                                 f"  draws:\n    robot.k: {draw}\n")
    check_clean_error(runner.invoke(app, ["sweep", str(p), "--dry-run"]), needle, cwd, None)


def test_drawn_points_breaking_one_rule_are_one_line(scratch):
    # every drawn k is out of bounds, each with its own value: one problem, its first point named
    cwd, files, out = scratch
    p = _write(files / "s.yaml", f"name: s\nbase: {CONFIGS / 'apex_height.yaml'}\nrandom:\n  samples: 5\n"
                                 "  draws:\n    robot.k: {uniform: [1, 2]}\n")
    r = runner.invoke(app, ["sweep", str(p), "--dry-run"])
    check_clean_error(r, "robot.k = 1.", cwd, None)
    assert "outside the allowed range" in r.stderr and "[5 of 5 points, first point 0 (robot.k=1." in r.stderr


def test_a_whole_file_rule_names_its_key_not_the_top_level(scratch):
    # issue 28's chirp case said "(top level) = {...}: episodes.0.sea_chirp.amplitude_A = 1e+300: ...":
    # a rule checked on the whole file that names its own key is printed as that key's
    cwd, files, out = scratch
    r = runner.invoke(app, c_sysid_excite(CONFIGS / "sysid_excite.yaml", out)
                      + ["--set", "episodes.0.sea_chirp.amplitude_A=1e300"])
    check_clean_error(r, "config error: episodes.0.sea_chirp.amplitude_A = 1e+300: a chirp", cwd, out)
    assert "(top level)" not in r.stderr
