"""firmware/ builds: warning-free C99 with the system compilers, the freestanding Cortex-M4F
image and its sizes, and a bounded libFuzzer run. The cross compiler and clang are host
packages (make firmware-deps): without them these tests skip locally and fail under CI=true."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FW = ROOT / "firmware"
DOC = ROOT / "docs" / "firmware.md"
WARN = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]


def need(tool: str) -> str:
    path = shutil.which(tool)
    if path is None:
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(f"{tool} not installed: .ci/run must call make firmware-deps")
        pytest.skip(f"{tool} not installed (make firmware-deps)")
    return path


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_core_is_warning_free_c99_with_only_memcpy_and_memset(cc, tmp_path):
    need(cc)
    obj = tmp_path / "frank.o"
    extra = ["-Wconversion", "-Wshadow", "-Wstrict-prototypes", "-ffreestanding"]
    subprocess.run([cc, *WARN, *extra, "-O2", "-c", str(FW / "core" / "frank.c"), "-o", str(obj)], check=True)
    nm = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True, check=True).stdout.split()
    undefined = {s for s in nm if s != "U"}
    assert undefined <= {"memcpy", "memset"}, undefined  # no libc beyond <string.h>'s two
    src = (FW / "core" / "frank.c").read_text() + (FW / "core" / "frank.h").read_text()
    assert set(re.findall(r"#include <([^>]+)>", src)) <= {"stdint.h", "stddef.h", "string.h"}
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", src)  # no heap


def _cortexm_build() -> str:
    need("arm-none-eabi-gcc")
    res = subprocess.run(["make", "-s", "firmware-cortexm"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return res.stdout


def _sizes(out: str) -> dict[str, tuple[int, int, int]]:
    got = {}
    for m in re.finditer(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+\d+\s+[0-9a-f]+\s+\S*?(frank\.(?:o|elf))$", out, re.M):
        got[m.group(4)] = (int(m.group(1)), int(m.group(2)), int(m.group(3)))
    return got


def test_bare_metal_cortex_m4f_build_fits_and_matches_the_docs():
    out = _cortexm_build()
    sizes = _sizes(out)
    assert set(sizes) == {"frank.o", "frank.elf"}, out
    core_text, core_data, core_bss = sizes["frank.o"]
    img_text, img_data, img_bss = sizes["frank.elf"]
    state = int(re.search(r"frank_dev \(the whole protocol state\): (\d+) bytes", out).group(1))
    assert core_data == core_bss == 0  # all state is in the caller's frank_dev
    assert "memcpy memset" in out.split("external symbols:")[1]
    # A microcontroller's budget at ~3x today's figures: 16 KiB of flash, 8 KiB of RAM
    assert core_text < 8 * 1024 and img_text < 16 * 1024 and img_bss < 8 * 1024 and state < 4 * 1024
    # docs/firmware.md quotes this build's figures
    doc = DOC.read_text()
    for name, figs in (("core", sizes["frank.o"]), ("image", sizes["frank.elf"])):
        row = re.search(rf"^\| {name} \|[^|]*\| (\d+) \| (\d+) \| (\d+) \|", doc, re.M)
        assert row, f"docs/firmware.md has no sizes row for {name}"
        assert tuple(int(g) for g in row.groups()) == figs, (name, row.groups(), figs)
    assert f"{state} bytes" in doc


@pytest.mark.slow
def test_bounded_libfuzzer_run_finds_nothing(tmp_path):
    """CI's bounded run of the fuzz target (make fuzz runs longer): ASan, UBSan and the target's
    own checks (every accepted frame well-formed, device invariants) see nothing in ~25 s."""
    clang = need("clang")
    exe = tmp_path / "fuzz_decoder"
    flags = ["-std=c99", "-g", "-O1", "-Wall", "-Wextra", "-Werror", "-fsanitize=fuzzer,address,undefined",
             "-fno-sanitize-recover=undefined"]
    res = subprocess.run([clang, *flags, str(FW / "core" / "frank.c"), str(FW / "fuzz" / "fuzz_decoder.c"),
                          "-o", str(exe)], capture_output=True, text=True)
    if res.returncode != 0 and "fuzzer" in res.stderr and os.environ.get("CI", "").lower() != "true":
        pytest.skip(f"clang without libFuzzer: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    seeds, corpus = tmp_path / "seeds", tmp_path / "corpus"
    subprocess.run([sys.executable, str(FW / "fuzz" / "make_corpus.py"), str(seeds), "32"], check=True, cwd=ROOT)
    corpus.mkdir()
    run = subprocess.run([str(exe), "-max_total_time=25", "-print_final_stats=1", str(corpus), str(seeds)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    m = re.search(r"fuzz_decoder: (\d+) inputs, (\d+) frames judged, (\d+) accepted", run.stderr)
    assert m and int(m.group(2)) > 1000 and int(m.group(3)) > 100, run.stderr[-2000:]
    assert "ERROR" not in run.stderr


def test_fuzz_target_catches_a_decoder_that_accepts_a_bad_crc(tmp_path):
    """The harness is not vacuous: a decoder that skips the CRC check is caught on the seeds."""
    clang = need("clang")
    bad = tmp_path / "frank_bad.c"
    src = (FW / "core" / "frank.c").read_text()
    broken = src.replace("if (frank_crc16(body, n - CRCLEN) != get_u16(body + n - CRCLEN)) return FRANK_V_CRC;", "")
    assert broken != src
    bad.write_text(broken.replace('#include "frank.h"', f'#include "{FW / "core" / "frank.h"}"'))
    exe = tmp_path / "fuzz_bad"
    res = subprocess.run([clang, "-std=c99", "-O1", "-fsanitize=fuzzer", str(bad), str(FW / "fuzz" / "fuzz_decoder.c"),
                          "-o", str(exe)], capture_output=True, text=True)
    if res.returncode != 0 and os.environ.get("CI", "").lower() != "true":
        pytest.skip(f"clang without libFuzzer: {res.stderr.strip()[:200]}")
    assert res.returncode == 0, res.stderr
    seeds = tmp_path / "seeds"
    subprocess.run([sys.executable, str(FW / "fuzz" / "make_corpus.py"), str(seeds), "8"], check=True, cwd=ROOT)
    run = subprocess.run([str(exe), "-runs=0", str(seeds)], capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode != 0 and "deadly signal" in run.stderr
