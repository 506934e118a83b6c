"""Files (issue 15, part 5): scenario files, CaseResult.load and the safe writers.

Scenario files: a size limit, UTF-8 with or without a BOM, every decoding or nesting
problem a ScenarioFileError naming the file and the line. CaseResult.load: one
ResultFileError for every damaged or foreign file, a dtype and a size check. Writers:
nothing through a symlink, no overwrite without asking, every file listed, every output
path checked before the run. The references are the rules of the issue; no tolerance.
"""

from __future__ import annotations

import io
import os
import struct
import subprocess
import sys
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

import pantors
from conftest import make_result
from pantors import CaseResult, OutputFileError, ResultFileError, ScenarioFileError, _io
from pantors.cli import main
from pantors.config import MAX_SCENARIO_BYTES

# -- scenario files ---------------------------------------------------------------------


def _scenario_error(path: Path | str) -> ScenarioFileError:
    with pytest.raises(ScenarioFileError) as info:
        pantors.build_config(scenario=path)
    assert str(path) in str(info.value) and info.value.path == str(path)
    return info.value


def test_latin1_file_names_the_file_and_the_line(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes("speed_kmh = 200\n# Caténaire\n".encode("latin-1"))
    error = _scenario_error(path)
    assert error.line == 2 and "line 2" in str(error) and "UTF-8" in str(error)


def test_utf8_bom_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbfspeed_kmh = 200\n")
    assert pantors.build_config(scenario=path)["speed_kmh"] == 200.0


def test_deep_nesting_is_refused_with_its_line(tmp_path: Path) -> None:
    path = tmp_path / "deep.toml"
    path.write_text("speed_kmh = 200\nx = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    error = _scenario_error(path)
    assert error.line == 2 and "nested" in str(error)


def test_brackets_in_strings_do_not_count_as_nesting(tmp_path: Path) -> None:
    path = tmp_path / "strings.toml"
    path.write_text('# [[[[\n[wire]\nkind = "trolley" # ' + "[" * 100 + "\n", encoding="utf-8")
    assert pantors.build_config(scenario=path)["wire"]["kind"] == "trolley"


def test_invalid_toml_names_the_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("speed_kmh = 200\n\n[wire\n", encoding="utf-8")
    assert _scenario_error(path).line == 3


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_dev_zero_is_refused_by_the_size_limit() -> None:
    error = _scenario_error("/dev/zero")
    assert f"{MAX_SCENARIO_BYTES:,}" in str(error)


def test_missing_file_and_folder(tmp_path: Path) -> None:
    _scenario_error(tmp_path / "missing.toml")
    _scenario_error(tmp_path)


def test_cli_reports_a_bad_scenario_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n", encoding="utf-8")
    assert main(["config", "--scenario", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "line 1" in err


# -- CaseResult.load ------------------------------------------------------------------------


def _load_error(path: Path) -> ResultFileError:
    with pytest.raises(ResultFileError) as info:
        CaseResult.load(path)
    assert str(path) in str(info.value) or info.value.path
    return info.value


def test_load_missing_file(tmp_path: Path) -> None:
    assert "does not exist" in str(_load_error(tmp_path / "none.npz"))


def test_load_truncated_and_garbage_npz(tmp_path: Path) -> None:
    good = make_result().save(tmp_path / "good.npz")
    data = good.read_bytes()
    for i, cut in enumerate((0, 10, len(data) // 2, len(data) - 5)):
        path = tmp_path / f"cut{i}.npz"
        path.write_bytes(data[:cut])
        _load_error(path)
    path = tmp_path / "garbage.npz"
    path.write_bytes(b"PK\x03\x04" + os.urandom(2000))
    _load_error(path)


def test_load_foreign_npz_names_what_is_missing(tmp_path: Path) -> None:
    path = tmp_path / "foreign.npz"
    np.savez(path, a=np.arange(3.0))
    assert "__pantors_metadata__" in str(_load_error(path))
    path = tmp_path / "no_time.npz"
    meta = '{"format": "pantors-npz/1", "metadata": {}}'
    np.savez(path, contact_force=np.arange(3.0), __pantors_metadata__=np.array(meta))
    assert "'time'" in str(_load_error(path))
    path = tmp_path / "bad_meta.npz"
    np.savez(path, time=np.arange(3.0), __pantors_metadata__=np.array("not json"))
    _load_error(path)


def test_load_refuses_a_complex_channel(tmp_path: Path) -> None:
    path = tmp_path / "complex.npz"
    meta = '{"format": "pantors-npz/1", "metadata": {}}'
    np.savez(path, time=np.arange(3.0) + 1j, __pantors_metadata__=np.array(meta))
    assert "complex" in str(_load_error(path))


def _zip_of_zeros(path: Path, name: str, head: bytes, n_zeros: int) -> None:
    """A zip with one deflated member ``head`` + ``n_zeros`` zero bytes, written by hand.

    The deflate stream of a block of zeros ends in a full flush, so it can be repeated:
    building a 1 GiB member takes a second instead of compressing 1 GiB.
    """
    chunk = bytes(2**24)
    assert n_zeros % len(chunk) == 0
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = comp.compress(head) + comp.flush(zlib.Z_FULL_FLUSH)
    block = comp.compress(chunk) + comp.flush(zlib.Z_FULL_FLUSH)
    data = first + block * (n_zeros // len(chunk)) + comp.flush()
    crc = zlib.crc32(head)
    for _ in range(n_zeros // len(chunk)):
        crc = zlib.crc32(chunk, crc)
    size = len(head) + n_zeros
    raw = name.encode()
    local = struct.pack(
        "<IHHHHHIIIHH", 0x04034B50, 20, 0, 8, 0, 0, crc, len(data), size, len(raw), 0
    )
    central = struct.pack(
        "<IHHHHHHIIIHHHHHII",
        0x02014B50,
        20,
        20,
        0,
        8,
        0,
        0,
        crc,
        len(data),
        size,
        len(raw),
        0,
        0,
        0,
        0,
        0,
        0,
    )
    offset = len(local) + len(raw) + len(data)
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 1, 1, len(central) + len(raw), offset, 0)
    path.write_bytes(local + raw + data + central + raw + end)


def test_load_refuses_a_result_that_expands_beyond_the_cap(tmp_path: Path) -> None:
    # A 1 GiB float64 channel of zeros in an npz of about 1 MB: refused from the zip's
    # sizes and the array header, before any of it is expanded.
    path = tmp_path / "bomb.npz"
    header = io.BytesIO()
    n = 2**27  # float64: 1 GiB
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (n,)}
    )
    _zip_of_zeros(path, "time.npy", header.getvalue(), 8 * n)
    assert path.stat().st_size < 2 * 2**20
    with zipfile.ZipFile(path) as archive:  # a valid zip: the member expands to 1 GiB
        assert archive.infolist()[0].file_size > 2**30
    assert "more than the limit" in str(_load_error(path))


def test_load_refuses_a_lying_header(tmp_path: Path) -> None:
    # A header that claims 10^15 elements over 16 bytes of data: refused, not allocated.
    path = tmp_path / "lying.npz"
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**15,)}
    )
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("time.npy", header.getvalue() + bytes(16))
    _load_error(path)


def test_load_damaged_csv(tmp_path: Path) -> None:
    path = make_result().save(tmp_path / "r.csv")
    sidecar = tmp_path / "r.json"
    text = sidecar.read_text(encoding="utf-8")
    sidecar.write_text(text[: len(text) // 2], encoding="utf-8")
    _load_error(path)
    sidecar.write_text('{"format": "pantors-csv/1"}', encoding="utf-8")
    _load_error(path)
    sidecar.write_text("[" * 100000, encoding="utf-8")
    _load_error(path)
    sidecar.unlink()
    assert "metadata" in str(_load_error(path))


def test_load_csv_with_a_missing_column_names_it(tmp_path: Path) -> None:
    path = make_result().save(tmp_path / "r.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    lines[0] = lines[0].replace("contact_force", "other_force")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert "'contact_force'" in str(_load_error(path))


# -- writers ----------------------------------------------------------------------------


def test_save_refuses_to_overwrite_and_lists_every_file(tmp_path: Path) -> None:
    result = make_result()
    files = result.write(tmp_path / "r.csv")
    assert [p.name for p in files] == ["r.csv", "r.json", "r_steps.csv"]
    with pytest.raises(OutputFileError):
        result.save(tmp_path / "r.csv")
    (tmp_path / "s.json").write_text("{}", encoding="utf-8")  # a sibling only
    with pytest.raises(OutputFileError) as info:
        result.save(tmp_path / "s.csv")
    assert info.value.path.endswith("s.json")
    assert not (tmp_path / "s.csv").exists()  # nothing written
    assert result.save(tmp_path / "r.csv", overwrite=True) == tmp_path / "r.csv"
    assert CaseResult.load(tmp_path / "r.csv") == result


def test_save_never_writes_through_a_symlink(tmp_path: Path) -> None:
    outside = tmp_path / "outside.txt"
    outside.write_text("keep me", encoding="utf-8")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "r.npz").symlink_to(outside)
    with pytest.raises(OutputFileError, match="symlink"):
        make_result().save(folder / "r.npz")
    make_result().save(folder / "r.npz", overwrite=True)
    assert outside.read_text(encoding="utf-8") == "keep me"
    assert not (folder / "r.npz").is_symlink()


def test_plan_refuses_names_out_of_the_folder(tmp_path: Path) -> None:
    with pytest.raises(OutputFileError):
        _io.plan_in_folder(tmp_path, ["../escape.csv"])
    (tmp_path / "file").write_text("", encoding="utf-8")
    with pytest.raises(OutputFileError, match="not a folder"):
        _io.plan_in_folder(tmp_path / "file", ["a.csv"])


def test_a_failed_writer_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "x.png"

    def failing_writer() -> None:
        with _io.written(target) as tmp:
            tmp.write_text("partial", encoding="utf-8")
            raise RuntimeError("writer failed")

    with pytest.raises(RuntimeError):
        failing_writer()
    assert list(tmp_path.iterdir()) == []


def test_cli_run_rejects_bad_outputs_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import pantors.simulation

    def no_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("the run must not start")

    monkeypatch.setattr(pantors.simulation, "run_case", no_run)
    base = ["run", "--speed", "300"]
    assert main([*base, "--save", str(tmp_path / "r.txt")]) == 2
    assert main([*base, "--plot", str(tmp_path / "f.xyz")]) == 2
    (tmp_path / "r.json").write_text("{}", encoding="utf-8")
    assert main([*base, "--save", str(tmp_path / "r.csv")]) == 2
    assert main([*base, "--save", str(tmp_path / "q.csv"), "--plot", str(tmp_path / "q.json")])
    err = capsys.readouterr().err
    assert ".npz or .csv" in err and ".png" in err and "exists already" in err


@pytest.mark.core
def test_cli_run_lists_every_saved_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["run", "--speed", "300", "--set", "x_end=5", "--save", str(tmp_path / "d.csv")]
    assert main(args) == 0
    out = capsys.readouterr().out
    for name in ("d.csv", "d.json", "d_steps.csv"):
        assert str(tmp_path / name) in out
    assert main(args) == 2  # exists now
    assert main([*args, "--overwrite"]) == 0


@pytest.mark.core
def test_paper_refuses_an_existing_study_and_symlinks(tmp_path: Path) -> None:
    from pantors.paper import run_study

    outside = tmp_path / "outside.txt"
    outside.write_text("keep me", encoding="utf-8")
    out = tmp_path / "study"
    out.mkdir()
    (out / "results.csv").symlink_to(outside)
    kw = {"speeds": [300.0], "controls": ["none"], "overrides": {"x_end": 2.0}, "workers": 0}
    with pytest.raises(OutputFileError, match="symlink"):
        run_study(out, progress=False, **kw)  # type: ignore[arg-type]
    assert not (out / "cases.zarr").exists()  # refused before the store is made
    study = run_study(out, progress=False, overwrite=True, **kw)  # type: ignore[arg-type]
    assert outside.read_text(encoding="utf-8") == "keep me"
    # Every file written is listed; beside them, the study store of the cases.
    assert {p.name for p in study.files} | {"cases.zarr"} == {p.name for p in out.iterdir()}
    with pytest.raises(OutputFileError, match="exists already"):
        run_study(out, progress=False, **kw)  # type: ignore[arg-type]


def test_broken_pipe_ends_quietly(package_env: dict[str, str]) -> None:
    # Like `pantors config | head -1`: the reader closes the pipe after one line.
    reader = subprocess.Popen(
        [sys.executable, "-c", "import sys; sys.stdin.readline()"],
        stdin=subprocess.PIPE,
    )
    assert reader.stdin is not None
    # Big output (the schema, 200 times over a pipe of 64 KiB) so the pipe fills up.
    writer = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys\nfrom pantors.cli import main\n"
            "for _ in range(200):\n    status = main(['config', '--schema'])\n"
            "    if status: sys.exit(status)\n",
        ],
        stdout=reader.stdin,
        stderr=subprocess.PIPE,
        env=package_env,
        timeout=120,
        check=False,
    )
    reader.stdin.close()
    reader.wait(timeout=30)
    assert writer.returncode == 141
    assert b"Broken pipe" not in writer.stderr and b"Traceback" not in writer.stderr
