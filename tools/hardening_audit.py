"""Re-run issue 28's failing cases (bad inputs and file-system faults) and print a table.

    python tools/hardening_audit.py [--markdown] [--only GROUP,...]

Each case runs the installed `frankctl` in a scratch directory and is *clean* when it exits 2
(or, for a run that is not a user error, the exit code stated), prints one error line on stderr
(warnings aside) without a traceback, and leaves nothing it should not (no run directory for a
refused command, no file outside its --out). Cases that need root (a tmpfs for the disk-full
case) are marked skipped without it. The table-driven test (tests/hardening/test_bad_inputs.py)
holds most of these in the suite; this script is the audit as a tester would run it, end to end.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CFG = ROOT / "configs" / "apex_height.yaml"
EXC = ROOT / "configs" / "sysid_excite.yaml"
# the console script installed beside this interpreter (pip install -e .), else the one on PATH
_script = Path(sys.executable).parent / "frankctl"
FRANKCTL = [str(_script) if _script.exists() else (shutil.which("frankctl") or "frankctl")]


@dataclass
class Outcome:
    case: str
    rc: int | None
    err_lines: int
    traceback: bool
    left: str           # what was left behind that should not be ("" = nothing)
    expect_rc: int = 2
    note: str = ""
    command: str = ""   # the command line, scratch paths shortened
    first_line: str = ""  # stderr's first error line

    @property
    def clean(self) -> bool:
        if self.rc is None:
            return False
        return self.rc == self.expect_rc and not self.traceback and self.err_lines <= 1 and not self.left


def run(args: list[str], cwd: Path, timeout: float = 120, stdin: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1")
    try:
        return subprocess.run(FRANKCTL + args, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env,
                              input=stdin)
    except subprocess.TimeoutExpired as e:  # a command that blocks is not clean: rc None
        return subprocess.CompletedProcess(e.cmd, None, str(e.stdout or ""), f"blocked for {timeout:g} s")


def is_error_line(ln: str) -> bool:
    """Warnings and progress lines are not error lines: "report: drawing ... (1.2 s)",
    "sysid fit: ... (3 s)", run-hardware's "connected to FRANK ..." and "hop N: apex ..."."""
    if not ln.strip() or ln.startswith(("warning:", "note:", "connected to FRANK ")):
        return False
    if ln.startswith(("report: ", "sysid fit: ")) and ln.rstrip().endswith(" s)"):
        return False
    return not (ln.startswith("hop ") and ": apex " in ln)


def error_lines(stderr: str) -> int:
    return sum(1 for ln in stderr.splitlines() if is_error_line(ln))


_TMP: list[str] = []  # the scratch root, shortened to $TMP in the table


def shown_command(args) -> str:
    if isinstance(args, (list, tuple)):
        args = list(args)
        if args[:len(FRANKCTL)] == FRANKCTL:
            args = ["frankctl"] + args[len(FRANKCTL):]
        text = " ".join(a if a and " " not in a and len(a) < 60 else repr(a[:40] + "...") if len(a) >= 60 else repr(a)
                        for a in map(str, args))
    else:
        text = str(args)
    for t in _TMP:
        text = text.replace(t, "$TMP")
    return text.replace(str(ROOT) + "/", "")


def first_error_line(stderr: str) -> str:
    return next((ln.strip() for ln in stderr.splitlines() if is_error_line(ln)), "")


def outcome(case: str, p: subprocess.CompletedProcess, left: str = "", expect_rc: int = 2, note: str = "") -> Outcome:
    tb = "Traceback" in p.stderr or "Traceback" in p.stdout
    return Outcome(case, p.returncode, error_lines(p.stderr), tb, left, expect_rc, note, shown_command(p.args),
                   first_error_line(p.stderr))


def read_only_dir(d: Path) -> Path:
    """A directory writes into fail: a read-only tmpfs as root (root ignores modes), else chmod."""
    ro = d / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(ro)], capture_output=True)
    else:
        ro.chmod(0o500)
    return ro


def release(ro: Path) -> None:
    if os.geteuid() == 0:
        subprocess.run(["umount", str(ro)], capture_output=True)
    else:
        ro.chmod(0o700)


def entries(d: Path) -> str:
    return ", ".join(sorted(x.name for x in d.iterdir())) if d.exists() else ""


GROUPS = ("symlink", "absurd", "filesystem", "fifo", "created", "types", "messages", "link")


def cases(tmp: Path, groups: tuple[str, ...] = GROUPS):
    def want(group: str) -> bool:
        return group in groups

    base = CFG.read_text()

    def scratch(name: str) -> Path:
        d = tmp / name
        d.mkdir()
        return d

    # -- a planted symlink (1): an existing world-writable --out, where anyone could plant links
    if want("symlink"):
        d = scratch("shared_out")
        victim = d / "victim.txt"
        victim.write_text("precious\n")
        (d / "shared").mkdir()
        (d / "shared").chmod(0o777)
        p = run(["simulate", str(CFG), "--out", "shared", "-q", "--set", "commands.hops=1"], d)
        left = entries(d / "shared") + ("" if victim.read_text() == "precious\n" else " victim.txt overwritten")
        yield outcome("simulate --out <existing world-writable dir>", p, left.strip())

    # -- absurd values (13)
    if want("absurd"):
        for s in ["controller.poles.p4=1e300", "controller.poles.omega_n=1e300", "controller.poles.zeta=1e300",
                  "controller.poles.p3=1e300", "touchdown.K=1e300", "controller.t_blend_s=1e300",
                  "touchdown.theta0_deg=1e300", "sensors.L.noise_std=1e300", "controller.rate_hz=0.001",
                  "controller.La_flight=1e300"]:
            d = scratch(s.replace("=", "_"))
            p = run(["simulate", str(CFG), "--set", s, "--out", "run", "-q"], d)
            yield outcome(f"simulate --set {s}", p, entries(d))
        d = scratch("chirp")
        p = run(["sysid", "excite", str(EXC), "--set", "episodes.0.sea_chirp.amplitude_A=1e300", "--out", "x"], d)
        yield outcome("sysid excite sea_chirp.amplitude_A=1e300", p, entries(d))
        d = scratch("umax")
        p = run(["emulate", str(CFG), "--u-max", "1e300", "--quiet"], d)
        yield outcome("emulate --u-max 1e300", p, entries(d))
        d = scratch("delay")
        p = run(["emulate", str(CFG), "--fault", "delay:1e300", "--quiet"], d)
        yield outcome("emulate --fault delay:1e300", p, entries(d))

    # -- file-system errors
    if want("filesystem"):
        d = scratch("long")
        p = run(["simulate", str(CFG), "--out", "x" * 300, "-q", "--set", "commands.hops=1"], d)
        yield outcome("simulate --out <300 characters>", p, entries(d))
        yield from disk_full(tmp)
        yield from disk_full_hardware(tmp)
        d = scratch("fit_ro")
        sim0 = d / "sim"
        run(["simulate", str(CFG), "--out", str(sim0), "-q", "--set", "commands.hops=2"], d)
        ro = read_only_dir(d)
        t0 = time.monotonic()
        p = run(["sysid", "fit", str(sim0), "--params", str(ROOT / "configs" / "frank.yaml"), "--out", str(ro / "f.yaml")], d)
        took = time.monotonic() - t0
        left = entries(ro)
        release(ro)
        yield outcome("sysid fit --out on a read-only path", p, left, note=f"refused in {took:.0f} s")
        d = scratch("fit_dir")
        (d / "od").mkdir()
        p = run(["sysid", "fit", str(d / "nolog"), "--out", "od", "--force"], d)
        yield outcome("sysid fit --out DIR --force", p, "od.tmp" if (d / "od.tmp").exists() else "")
        d = scratch("fit_report_file")
        (d / "f_report").write_text("x")
        p = run(["sysid", "fit", str(d / "nolog"), "--out", "f.yaml", "--force"], d)
        yield outcome("sysid fit --force, <stem>_report a file", p)
        d = scratch("report_ro")
        sim = d / "sim"
        q = run(["simulate", str(CFG), "--out", str(sim), "-q", "--no-trace", "--set", "commands.hops=2"], d)
        ro = read_only_dir(d)
        p = run(["report", str(sim), "--out", str(ro / "rep"), "--no-animation"], d)
        left = entries(ro)
        release(ro)
        yield outcome("report --out read-only", p, left, note="" if q.returncode == 0 else "simulate failed")
        (d / "afile").write_text("x")
        p = run(["report", str(sim), "--out", "afile", "--no-animation"], d)
        yield outcome("report --out a file", p)

    # -- FIFO config
    if want("fifo"):
        d = scratch("fifo")
        os.mkfifo(d / "cfg.yaml")
        try:
            p = run(["simulate", "cfg.yaml", "--out", "run"], d, timeout=30)
            yield outcome("simulate FIFO config", p, ", ".join(x for x in entries(d).split(", ") if x != "cfg.yaml"))
        except subprocess.TimeoutExpired:
            yield Outcome("simulate FIFO config", None, 0, False, "blocked 30 s")

    # -- created before validated (4)
    if want("created"):
        d = scratch("empty_out")
        p = run(["simulate", str(CFG), "--out", "", "-q"], d)
        yield outcome('simulate --out ""', p, entries(d))
        for url in ("tcp://127.0.0.1:1", "garbage://x"):
            d = scratch("sched" + str(len(url)))
            spec = d / "s.yaml"
            spec.write_text(f"name: s\nbase: {CFG}\nseeds: {{count: 2}}\n")
            p = run(["sweep", str(spec), "--scheduler", url, "--out", "sw", "-q"], d, timeout=90)
            yield outcome(f"sweep --scheduler {url}", p, entries(d / "sw"))
        d = scratch("port")
        p = run(["sysid", "excite", str(EXC), "--port", "/dev/nonexistent", "--yes", "--bench-clamped", "--out", "x"], d)
        yield outcome("sysid excite --port /dev/nonexistent", p, entries(d),
                      note="claims a DISARM" if "DISARM" in p.stderr else "")

    # -- types and duplicates (3)
    if want("types"):
        d = scratch("hops_true")
        p = run(["simulate", str(CFG), "--set", "commands.hops=true", "--out", "run", "-q"], d)
        yield outcome("commands.hops: true", p, entries(d))
        d = scratch("dup_seed")
        (d / "c.yaml").write_text(f"seed: 1\n{base.replace('robot: frank.yaml', f'robot: {ROOT}/configs/frank.yaml')}\nseed: 2\n")
        p = run(["simulate", "c.yaml", "--out", "run", "-q"], d)
        yield outcome("duplicate seed:", p, ", ".join(x for x in entries(d).split(", ") if x != "c.yaml"))
        d = scratch("dup_kind")
        (d / "c.yaml").write_text(base.replace("robot: frank.yaml", f"robot: {ROOT}/configs/frank.yaml") + "\nkind: step_length\n")
        p = run(["simulate", "c.yaml", "--out", "run", "-q"], d)
        yield outcome("duplicate kind:", p, ", ".join(x for x in entries(d).split(", ") if x != "c.yaml"),
                      note="" if "kind" in p.stderr else "does not name kind")

    # -- messages (10)
    if want("messages"):
        # random.draws (docs/sweep.md); each message must name the draw the user wrote and its rule
        draws = {"uniform [1]": ("{uniform: [1]}", "uniform = [1]"),
                 "normal std -1": ("{normal: {mean: 0, std: -1}}", "normal.std = -1"),
                 "normal [0, -1]": ("{normal: [0, -1]}", "normal = [0, -1]"),
                 "uniform [nan, 1]": ("{uniform: [.nan, 1]}", "uniform = [nan, 1]"),
                 "uniform [1, 0]": ("{uniform: [1, 0]}", "uniform = [1, 0]"),
                 "choice []": ("{choice: []}", "choice = []"), "integers [5, 1]": ("{integers: [5, 1]}", "integers = [5, 1]")}
        for i, (label, (draw, needle)) in enumerate(draws.items()):
            d = scratch(f"draw{i}")
            (d / "s.yaml").write_text(f"name: s\nbase: {CFG}\nrandom:\n  samples: 2\n  draws:\n    robot.k: {draw}\n")
            p = run(["sweep", "s.yaml", "--dry-run"], d)
            named = f"random.draws.robot.k.{needle}" in p.stderr
            left = entries(d).replace("s.yaml", "").strip(", ") + ("" if named else " names another key or rule")
            yield outcome(f"sweep draw {label}", p, left.strip())
        d = scratch("seeds_neg")
        (d / "s.yaml").write_text(f"name: s\nbase: {CFG}\nseeds: {{count: -1}}\n")
        p = run(["sweep", "s.yaml", "--dry-run"], d)
        yield outcome("sweep seeds.count: -1", p, "" if "seeds.count" in p.stderr else "names the wrong key")
        d = scratch("perturb_neg")
        (d / "s.yaml").write_text(f"name: s\nbase: {CFG}\nrandom: {{samples: 2, perturb: {{k: -10}}}}\n")
        p = run(["sweep", "s.yaml", "--dry-run"], d)
        yield outcome("sweep perturb {k: -10}", p, "" if "perturb.k" in p.stderr else "names the wrong key")
        d = scratch("robot_secret")
        (d / "other.yaml").write_text("password: hunter2-SECRET\nuser: me\n")
        (d / "c.yaml").write_text(base.replace("robot: frank.yaml", "robot: other.yaml"))
        p = run(["simulate", "c.yaml", "--out", "run", "-q"], d)
        yield outcome("robot: an unrelated YAML", p, entries(d / "run"), note="echoes a value" if "hunter2" in p.stderr else "")
        d = scratch("trace_cols")
        sim2 = d / "sim"
        q = run(["simulate", str(CFG), "--out", str(sim2), "-q", "--set", "commands.hops=2"], d)
        if q.returncode != 0:
            raise SystemExit(f"audit set-up: simulate failed: {q.stderr.strip()}")
        tr = (sim2 / "trace.csv").read_text().splitlines()
        (sim2 / "trace.csv").write_text("\n".join([tr[0] + ",bogus_col"] + [r + ",0" for r in tr[1:]]) + "\n")
        p = run(["report", str(sim2), "--no-animation", "--out", str(d / "rep")], d)
        warned = "bogus_col" in p.stderr
        yield Outcome("report over trace.csv with unknown columns", p.returncode, 0, "Traceback" in p.stderr,
                      "" if warned else "no warning", expect_rc=0, note="warns, names the column" if warned else "",
                      command=shown_command(p.args),
                      first_line=next((ln for ln in p.stderr.splitlines() if "bogus_col" in ln), ""))
        d = scratch("zero_steps")
        sim3 = d / "sim"
        run(["simulate", str(CFG), "--out", str(sim3), "-q", "--set", "commands.hops=2"], d)
        lines = (sim3 / "steps.csv").read_text().splitlines()
        (sim3 / "steps.csv").write_text(lines[0] + "\n")
        p = run(["report", str(sim3), "--no-animation", "--out", str(d / "rep")], d)
        yield outcome("report over a run with 0 usable steps", p, entries(d / "rep"))

    # -- link (3)
    if want("link"):
        d = scratch("delay_lockstep")
        p = run(["emulate", str(CFG), "--fault", "delay:5", "--clock", "lockstep", "--quiet"], d, timeout=30)
        yield outcome("emulate --fault delay --clock lockstep", p, entries(d))
        yield kill9(scratch("kill9"))
        yield kill9_report(tmp / "kill9")
        # eight moments across the start-up (imports, config, compile check, claiming --out, the
        # first hops); not before 0.25 s: the interpreter's own start-up (site, the editable
        # install's path hook, ~0.1 s here) is CPython's, before any frankctl code runs
        for i, delay in enumerate((0.25, 0.5, 0.9, 1.4, 2.0, 2.8, 3.8, 5.0)):
            yield sigint_startup(scratch(f"sigint{i}"), delay)


def disk_full(tmp: Path):
    mnt = tmp / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        yield Outcome("simulate on a full disk (200 kB tmpfs)", None, 0, False, "", note="skipped: needs root")
        return
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode:
        yield Outcome("simulate on a full disk (200 kB tmpfs)", None, 0, False, "", note="skipped: mount failed")
        return
    try:
        p = run(["simulate", str(CFG), "--out", str(mnt / "run"), "-q", "--set", "commands.hops=30"], tmp)
        status = (mnt / "run" / "status.json").read_text() if (mnt / "run" / "status.json").exists() else ""
        left = "status.json says running" if '"running"' in status else ""
        left += " status.json.tmp left" if (mnt / "run" / "status.json.tmp").exists() else ""
        yield outcome("simulate on a full disk (200 kB tmpfs)", p, left.strip())
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def disk_full_hardware(tmp: Path):
    """run-hardware against a lockstep emulator, --out on a 200 kB tmpfs: status.json must end
    "error" saying so, the command one line, exit 2, the device disarmed."""
    case = "run-hardware on a full disk (200 kB tmpfs)"
    mnt = tmp / "small_hw"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        yield Outcome(case, None, 0, False, "", note="skipped: needs root")
        return
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=200k", "tmpfs", str(mnt)], capture_output=True).returncode:
        yield Outcome(case, None, 0, False, "", note="skipped: mount failed")
        return
    em = subprocess.Popen(FRANKCTL + ["emulate", str(CFG), "--tcp", "0", "--clock", "lockstep", "--quiet",
                                      "--stats", str(tmp / "em_stats.json")],
                          cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = em.stdout.readline().strip()
        p = run(["run-hardware", str(CFG), "--port", url, "--yes", "--out", str(mnt / "run"),
                 "--set", "commands.hops=30"], tmp, timeout=300)
        status = (mnt / "run" / "status.json").read_text() if (mnt / "run" / "status.json").exists() else ""
        left = "" if '"error"' in status and "No space left" in status else f"status.json: {status.strip()[:60]!r}"
        left += " status.json.tmp left" if (mnt / "run" / "status.json.tmp").exists() else ""
        yield outcome(case, p, left.strip())
    finally:
        em.terminate()
        em.communicate(timeout=60)
        subprocess.run(["umount", str(mnt)], capture_output=True)


def kill9_report(d: Path) -> Outcome:
    """report over the run kill9() left: its warning must say the run ended without a word."""
    p = run(["report", "run", "--no-animation", "--out", "rep"], d, timeout=300)
    said = "ended without a word" in p.stderr
    o = outcome("report after kill -9 of simulate", p, "" if said else "no warning", expect_rc=0,
                note="warns: ended without a word" if said else "")
    o.err_lines = 0  # the warning is the point here
    o.first_line = next((ln for ln in p.stderr.splitlines() if "ended without a word" in ln), "")
    return o


def kill9(d: Path) -> Outcome:
    env = dict(os.environ, COLUMNS="200")
    proc = subprocess.Popen(FRANKCTL + ["simulate", str(CFG), "--out", "run", "-q", "--set", "commands.hops=2000"],
                            cwd=d, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not (d / "run" / "steps.csv").exists():
        time.sleep(0.2)
    time.sleep(1.0)
    proc.kill()
    proc.wait()
    p = run(["status", "run"], d)
    said = "ended without a word" in p.stdout + p.stderr
    return Outcome("status after kill -9 of simulate", p.returncode, 0, "Traceback" in p.stderr,
                   "" if said else "says running", expect_rc=1, note="ended without a word" if said else "",
                   command="frankctl status run (after kill -9)", first_line=p.stdout.strip().splitlines()[0]
                   if p.stdout.strip() else "")


def sigint_startup(d: Path, delay_s: float) -> Outcome:
    env = dict(os.environ, COLUMNS="200", NO_COLOR="1")
    # SIGINT back to its default in the child: a shell's background job (nohup ... &) ignores it,
    # and Python then never installs its handler, which is not what a terminal user has.
    # a run far longer than the start-up: a late SIGINT lands in the run, never after its end
    proc = subprocess.Popen(FRANKCTL + ["simulate", str(CFG), "--out", "run", "-q", "--no-trace",
                                        "--set", "commands.hops=100000"], cwd=d, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(delay_s)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        out, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # the interrupt was lost: not clean, and not left running
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        return Outcome(f"SIGINT {delay_s:g} s into start-up", None, error_lines(err), False,
                       "still running 120 s after the SIGINT", expect_rc=130, first_line=first_error_line(err))
    said = "interrupted" in err + out  # start-up: a line on stderr; in the run: the table's status
    hop = re.search(r"interrupted by Ctrl-C \(SIGINT\) during hop \d+", out)
    return Outcome(f"SIGINT {delay_s:g} s into start-up", proc.returncode, error_lines(err),
                   "Traceback" in err or "KeyboardInterrupt" in err, "" if said else "says nothing", expect_rc=130,
                   command=f"frankctl simulate configs/apex_height.yaml --out run -q --no-trace --set "
                           f"commands.hops=100000, SIGINT after {delay_s:g} s",
                   first_line=first_error_line(err), note=f"in the run; its table: {hop.group(0)}" if hop else "")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--only", help=f"comma-separated groups of cases to run: {', '.join(GROUPS)}")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="frankctl-audit-") as t:
        _TMP.append(t)
        groups = tuple(a.only.split(",")) if a.only else GROUPS
        unknown = set(groups) - set(GROUPS)
        if unknown:
            ap.error(f"--only {a.only}: unknown group {', '.join(sorted(unknown))} (one of {', '.join(GROUPS)})")
        for o in cases(Path(t), groups):
            rows.append(o)
            mark = "clean" if o.clean else ("skipped" if o.rc is None and "skipped" in o.note else "NOT CLEAN")
            if not a.markdown:
                print(f"{mark:9s} {o.case:45s} rc={o.rc} (want {o.expect_rc}) err_lines={o.err_lines} "
                      f"traceback={o.traceback} left={o.left or '-'} {o.note}", flush=True)
    if a.markdown:
        def cell(text: str) -> str:
            return text.replace("|", "\\|").replace("`", "'")

        print("| # | case | command | exit (expected) | stderr first line | clean |")
        print("|---|---|---|---|---|---|")
        for i, o in enumerate(rows, 1):
            v = "yes" if o.clean else ("skipped" if o.rc is None and "skipped" in o.note else "**no**")
            why = "; ".join(x for x in (o.note, o.left and f"left: {o.left}",
                                        o.traceback and "traceback", o.err_lines > 1 and f"{o.err_lines} lines") if x)
            first = o.first_line if len(o.first_line) <= 160 else o.first_line[:157] + "..."
            print(f"| {i} | {cell(o.case)} | `{cell(o.command)}` | {o.rc} ({o.expect_rc}) | {cell(first) or '–'} | "
                  f"{v}{(' (' + cell(why) + ')') if why else ''} |")
    bad = [o for o in rows if not o.clean and not (o.rc is None and "skipped" in o.note)]
    print(f"{len(rows) - len(bad)} of {len(rows)} clean or skipped", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
