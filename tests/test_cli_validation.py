"""The command line rejects bad arguments and unusable output folders before any work starts."""

from __future__ import annotations

import os
import time

import pytest

from skillweave.cli import build_parser, check_out_dir, main


@pytest.mark.parametrize("seeds", ["0", "-3", "two", "1.5"])
def test_non_positive_or_non_integer_seeds_are_rejected(seeds, capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["reproduce", "random-walk", f"--seeds={seeds}"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "--seeds" in err and "positive integer" in err and "Traceback" not in err


def test_non_positive_workers_are_rejected(capsys):
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["demo", "--workers", "0"])
    assert e.value.code == 2 and "--workers" in capsys.readouterr().err


def test_valid_seeds_parse():
    assert build_parser().parse_args(["reproduce", "random-walk", "--seeds", "3"]).seeds == 3


@pytest.mark.parametrize("name", ["lfii-navigation", "gear-assembly"])
def test_out_that_is_a_file_is_rejected_before_the_run(tmp_path, capsys, name):
    target = tmp_path / "results.json"
    target.write_text("{}")
    t0 = time.perf_counter()
    with pytest.raises(SystemExit) as e:
        main(["reproduce", name, "--quick", "--out", str(target)])
    # lfii --quick computes for over a minute and gear for several: exiting this fast means nothing ran
    assert time.perf_counter() - t0 < 5.0
    assert e.value.code == 2
    assert f"--out {target} is an existing file" in capsys.readouterr().err
    assert target.read_text() == "{}"


def test_out_below_a_file_is_unwritable(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    with pytest.raises(SystemExit) as e:
        main(["demo", "--out", str(tmp_path / "f" / "sub")])
    assert e.value.code == 2 and "is not writable" in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_is_unwritable(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert "not writable" in (check_out_dir(ro) or "")
    finally:
        ro.chmod(0o700)


def test_writable_out_is_created_and_left_clean(tmp_path):
    out = tmp_path / "a" / "b"
    assert check_out_dir(out) is None
    assert out.is_dir() and not list(out.iterdir())


def test_inspect_on_a_bad_checkpoint_is_one_line_exit_2(tmp_path, capsys):
    (tmp_path / "gse").mkdir()
    (tmp_path / "gse" / "config.json").write_text("{ torn")
    (tmp_path / "gse" / "model.safetensors").write_bytes(b"\x00" * 8)
    code = main(["inspect", "gse", "--model", str(tmp_path / "gse"), "--episodes", str(tmp_path / "none")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert f"{tmp_path / 'gse' / 'config.json'} is not valid JSON" in err
