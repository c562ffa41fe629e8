"""Per-frame CPU breakdown of a node, behind an environment switch.

With ``DELAY_VICSEK_PROFILE=<directory>`` each node times the sections of its frame path with
the CPU clock of the thread that runs the callbacks (``time.thread_time_ns``) and, when it
exits, writes ``<directory>/<node name>.json``: CPU seconds per section, the frames handled, the
CPU of that thread in all (its remainder outside the sections is the executor, rclpy's take and
the timers) and of the whole process (the rest is the DDS threads: receive, send, discovery),
from the end of the first frame to the node's exit (start-up and first calls excluded).
CPU time, not wall time: on a loaded machine it still measures what a node costs. Without the
variable every call is a no-op.
"""
from __future__ import annotations

import json
import os
import resource
import time

__all__ = ["PROFILE_ENV", "Profile", "profile_for"]

PROFILE_ENV = "DELAY_VICSEK_PROFILE"
_clock = time.thread_time_ns


class _Off:
    enabled = False

    def start(self) -> None:
        pass

    def mark(self, section: str) -> None:
        pass

    def frame(self) -> None:
        pass

    def write(self) -> None:
        pass


class Profile:
    """Sections of a node's frame path: :meth:`start` at a callback's entry, :meth:`mark`
    after each section (the CPU since the previous mark goes to that section), :meth:`frame`
    per frame handled."""
    enabled = True

    def __init__(self, name: str, directory: str):
        self.name = name.strip("/").replace("/", "_") or "node"
        self.directory = directory
        self.sections: dict[str, int] = {}
        self.frames = 0
        self._counting = False
        self._t = 0
        self._thread0 = _clock()
        self._proc0 = self._process_ns()

    @staticmethod
    def _process_ns() -> int:
        u = resource.getrusage(resource.RUSAGE_SELF)
        return int((u.ru_utime + u.ru_stime) * 1e9)

    def start(self) -> None:
        self._t = _clock()

    def mark(self, section: str) -> None:
        t = _clock()
        self.sections[section] = self.sections.get(section, 0) + t - self._t
        self._t = t

    def frame(self) -> None:
        if not self._counting:
            # counting starts after the first frame: start-up, imports and the first call of
            # each compiled kernel are not per-frame costs
            self._counting = True
            self.sections.clear()
            self._thread0 = _clock()
            self._proc0 = self._process_ns()
            return
        self.frames += 1

    def result(self) -> dict:
        thread = _clock() - self._thread0
        process = self._process_ns() - self._proc0
        inside = sum(self.sections.values())
        per = max(self.frames, 1)
        ms = {k: round(v / per / 1e6, 4) for k, v in sorted(self.sections.items())}
        ms["executor_take_timers (callback thread outside the sections)"] = round(
            (thread - inside) / per / 1e6, 4)
        ms["dds_threads (process minus callback thread)"] = round(
            (process - thread) / per / 1e6, 4)
        return {"node": self.name, "frames": self.frames,
                "cpu_ms_per_frame": ms,
                "cpu_ms_per_frame_total": round(process / per / 1e6, 4),
                "cpu_s_process": round(process / 1e9, 3),
                "cpu_s_callback_thread": round(thread / 1e9, 3)}

    def write(self) -> None:
        os.makedirs(self.directory, exist_ok=True)
        with open(os.path.join(self.directory, f"{self.name}.json"), "w") as fh:
            json.dump(self.result(), fh, indent=1)


def profile_for(node) -> Profile | _Off:
    """The node's profile: on with ``DELAY_VICSEK_PROFILE`` set, else a no-op."""
    directory = os.environ.get(PROFILE_ENV, "").strip()
    if not directory:
        return _Off()
    return Profile(node.get_fully_qualified_name(), directory)
