"""Inputs that would break a tool instead of failing a check end in one line naming what is
wrong: configs and ``--set`` values nested 5000 deep or with 5000-digit integers, a sweep grid
of 10⁹ runs, a bag written onto a full disk."""
from __future__ import annotations

import errno

import pytest

from delay_vicsek_ros.cli import main
from delay_vicsek_ros.params import MAX_INT_DIGITS, MAX_NESTING

DEEP = "[" * 5000 + "]" * 5000
HUGE = "9" * 5000


def _err(capsys, argv) -> tuple[int, str]:
    rc = main(argv)
    return rc, capsys.readouterr().err


@pytest.mark.parametrize("where, value, message", [
    ("set", DEEP, f"'noise' is nested more than {MAX_NESTING} levels deep"),
    ("set", HUGE, "'noise' = 999999999999... (5000 digits) is out of range: valid range [0, pi]"),
    ("file", DEEP, f"line 3: 'noise' is nested more than {MAX_NESTING} levels deep"),
    ("file", "-" + HUGE, "line 3: 'noise' = -99999999999... (5000 digits) is out of range"),
    ("set", "1" * (MAX_INT_DIGITS + 1), f"({MAX_INT_DIGITS + 1} digits) is out of range"),
])
def test_deep_lists_and_huge_integers_are_one_line_naming_the_parameter(tmp_path, capsys,
                                                                        where, value, message):
    if where == "set":
        argv = ["run", "sudden_turn", "--set", f"noise={value}"]
    else:
        cfg = tmp_path / "cfg.yaml"
        cfg.write_text(f"/**:\n  ros__parameters:\n    noise: {value}\n")
        argv = ["run", str(cfg)]
    rc, err = _err(capsys, argv + ["--out", str(tmp_path / "o"), "--quiet", "--no-plot"])
    assert rc == 2 and err.count("\n") == 1 and message in err, err[-300:]
    assert not (tmp_path / "o").exists()


def test_a_sweep_of_a_billion_runs_is_refused_with_its_count(tmp_path, capsys):
    from delay_vicsek_ros.experiments.sweep import MAX_RUNS

    values = ",".join(f"{k / 1000:g}" for k in range(1, 1001))
    rc, err = _err(capsys, ["sweep", "sudden_turn", "--grid", f"turn_angle={values}",
                            "--grid", f"noise={values}", "--grid", f"speed={values}",
                            "--out", str(tmp_path / "s.csv"), "--no-cache"])
    assert rc == 2 and err.count("\n") == 1, err
    assert (f"the sweep has 1000000000 runs (1000 (turn_angle) x 1000 (noise) x 1000 (speed) "
            f"point(s) x 1 realization(s)), more than the limit of {MAX_RUNS} runs") in err
    rc, err = _err(capsys, ["sweep", "sudden_turn", "--grid", "delay=0,1",
                            "--realizations", str(MAX_RUNS // 2 + 1),
                            "--out", str(tmp_path / "s.csv"), "--no-cache"])
    assert rc == 2 and f"has {MAX_RUNS + 2} runs" in err, err
    assert not list(tmp_path.iterdir())


class _FullDisk:
    """A file on a disk with ``room`` bytes left: a write beyond it raises ENOSPC."""

    def __init__(self, file, room: int):
        self._file, self._room = file, room

    def write(self, data) -> int:
        if len(data) > self._room:
            raise OSError(errno.ENOSPC, "No space left on device")
        self._room -= len(data)
        return self._file.write(data)

    def __getattr__(self, name):
        return getattr(self._file, name)


def test_run_onto_a_full_disk_says_truthfully_what_is_left(tmp_path, capsys, monkeypatch):
    import builtins

    import msg_tools.bag_writer

    def small_disk(path, mode="r", *args, **kw):
        f = builtins.open(path, mode, *args, **kw)
        return _FullDisk(f, 60_000) if str(path).endswith(".mcap") and "x" in mode else f

    monkeypatch.setattr(msg_tools.bag_writer, "open", small_disk, raising=False)
    out = tmp_path / "bag"
    rc, err = _err(capsys, ["run", "sudden_turn", "--steps", "400", "--out", str(out),
                            "--quiet", "--no-plot"])
    assert rc == 2 and err.count("\n") == 1, err
    assert f"cannot write bag '{out}' (writing the last chunk: No space left on device) after " \
        "401 frame(s)" in err
    assert "the incomplete bag was removed, nothing of the run was kept" in err
    assert "recover" not in err and not out.exists()


def test_a_sweep_whose_tables_land_on_a_full_disk_is_one_line(tmp_path, capsys):
    out = tmp_path / "s.csv"
    out.symlink_to("/dev/full")              # every write there: ENOSPC
    rc, err = _err(capsys, ["sweep", "sudden_turn", "--grid", "delay=0", "--steps", "5",
                            "--out", str(out), "--no-cache", "--quiet", "--force", "--jobs", "1"])
    assert rc == 2 and err.count("\n") == 1, err
    assert f"cannot write the sweep's outputs --out '{out}': No space left on device; " \
           "nothing was kept (--no-cache)" in err


def test_any_sub_command_meeting_a_full_disk_says_so_in_one_line(capsys, monkeypatch):
    import delay_vicsek_ros.cli as cli

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", "runs/x.png")

    monkeypatch.setattr(cli, "cmd_params", full)
    rc, err = _err(capsys, ["params"])
    assert (rc, err) == (2, "delay-vicsek: error: cannot write an output: No space left on "
                            "device (runs/x.png)\n")
