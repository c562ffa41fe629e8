"""Helpers shared by the sub-commands of ``delay-vicsek``: the ``--set`` overrides, number
options checked with their valid range, progress bars on stderr, the check of an output bag.

The sub-command modules (``experiments/commands.py``, ``sweep.py``, ``explore.py``,
``viz/commands.py``, ``nodes/demo.py``) import this module, never :mod:`.cli`, which imports
them; bad input raises :class:`~delay_vicsek_ros.errors.UserError`.
"""
from __future__ import annotations

import os
import sys

from .errors import UserError
from .params import parse_override

__all__ = ["overrides", "positive_int", "number", "step_progress", "phase_progress",
           "check_output_bag"]


def overrides(args) -> dict:
    """``--set`` values and the shorthand options as one dict. A key given twice (two ``--set``,
    or ``--seed`` beside ``--set seed=...``) is an error: there is no silent precedence."""
    values: dict = {}
    given: dict = {}
    for text in getattr(args, "set", None) or []:
        key, value = parse_override(text)
        if key in values:
            raise UserError(f"parameter {key!r} is given twice (--set {given[key]} and --set "
                            f"{text}); give it once")
        values[key], given[key] = value, text
    for option, key in (("seed", "seed"), ("every", "record_every"), ("steps", "steps"),
                        ("threads", "threads")):
        value = getattr(args, option, None)
        if value is None:
            continue
        if key in values:
            raise UserError(f"parameter {key!r} is given twice (--{option} {value} and --set "
                            f"{given[key]}); give it once")
        values[key] = value
    return values


def positive_int(text, name: str, high: int = 1024) -> int:
    """``text`` as an integer in [1, high]; a UserError naming ``name`` and the range if not."""
    try:
        value = int(text)
    except (TypeError, ValueError):
        raise UserError(f"{name} = {text!r} is not an integer: valid range [1, {high}]") \
            from None
    if not 1 <= value <= high:
        raise UserError(f"{name} = {value} is out of range: valid range [1, {high}]")
    return value


def number(text, name: str, kind=float):
    """``text`` as a ``kind`` (float or int); a UserError naming ``name`` if it is not one."""
    try:
        return kind(text)
    except (TypeError, ValueError):
        raise UserError(f"{name} = {text!r} is not a{'n integer' if kind is int else ' number'}"
                        ) from None


def step_progress(total: int, desc: str, quiet: bool):
    """A tqdm bar on stderr counting steps: ``(update(step), close())``; no-ops when quiet.
    The bar starts at the first step reported, so that its rate and estimate count steps only
    (not the start-up: imports, compilation, a ROS graph coming up)."""
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    bar = [None]

    def update(step: int) -> None:
        if bar[0] is None:
            bar[0] = tqdm(total=total, initial=step, desc=desc, unit="step", file=sys.stderr,
                          mininterval=0.5, dynamic_ncols=True, leave=False)
        elif step > bar[0].n:
            bar[0].update(step - bar[0].n)

    def close() -> None:
        if bar[0] is not None:
            bar[0].close()

    return update, close


def check_output_bag(out: str, force: bool) -> None:
    """Refuse (one line) an output bag directory ``out`` that exists: with the hint ``--force``
    if the bag writer would replace it, else saying why not (a file, a directory the bag
    writer did not write) and to choose another ``--out``."""
    from msg_tools.bag_writer import overwrite_refusal

    if not os.path.lexists(out):
        return
    why = overwrite_refusal(out)
    if why:
        raise UserError(f"{why}{' or' if why.endswith('by hand') else ';'} choose another --out")
    if not force:
        raise UserError(f"output bag {out} exists; use --force to overwrite it")


def phase_progress(quiet: bool):
    """One tqdm bar per phase (a new phase closes the bars before it), counting frames:
    ``(update(phase, done, total), close())``; no-ops when quiet."""
    if quiet:
        return None, lambda: None
    from tqdm import tqdm

    bars: dict = {}

    def update(phase: str, done: int, total: int) -> None:
        bar = bars.get(phase)
        if bar is None:
            for b in bars.values():
                b.close()
            bar = bars[phase] = tqdm(total=total or None, desc=phase, unit="frame",
                                     file=sys.stderr, mininterval=0.5, leave=False,
                                     dynamic_ncols=True)
        bar.update(done - bar.n)

    def close() -> None:
        for b in bars.values():
            b.close()

    return update, close
