"""Inputs that would break a tool instead of failing a check end in one line naming what is
wrong: configs and ``--set`` values nested 5000 deep or with 5000-digit integers, a sweep grid
of 10⁹ runs, a bag written onto a full disk."""
from __future__ import annotations

import errno

import pytest

import msg_tools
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
