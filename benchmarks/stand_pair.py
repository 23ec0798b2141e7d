"""The stand mission's RTF with ideal actuators and through CAN, alternating, side by side,
with each process's CPU per lockstep tick (from /proc, sampled during the loop).

    .venv/bin/python -m benchmarks.stand_pair [--pairs 3] [--ideal-s 10] [--emulated-s 4]

On a shared machine single figures are noisy: compare ratios of runs measured
back to back, as this prints them.
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import psutil


class CpuSampler:
    """Per child process (by its process-spec name) CPU seconds, sampled every ``period_s``."""

    def __init__(self, period_s: float = 0.2) -> None:
        self.period_s = period_s
        self.samples: list[tuple[float, dict[str, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        me = psutil.Process()
        procs: dict[int, tuple[str, psutil.Process]] = {}
        while not self._stop.wait(self.period_s):
            for c in me.children(recursive=False):
                if c.pid not in procs:
                    try:
                        procs[c.pid] = (c.cmdline()[-1], c)
                    except psutil.Error:
                        continue
            row = {}
            for name, p in procs.values():
                try:
                    t = p.cpu_times()
                    row[name] = t.user + t.system
                except psutil.Error:
                    pass
            self.samples.append((time.monotonic(), row))

    def __enter__(self) -> CpuSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def per_tick_ms(self, ticks_per_s: float, clock: str = "world-plant") -> dict[str, float]:
        """CPU ms per tick of each process over the samples where the plant's clock ran
        (its CPU rate above half its peak), trimmed by one sample each end."""
        s = self.samples
        if len(s) < 4:
            return {}
        t = np.array([x[0] for x in s])
        plant = np.array([x[1].get(clock, 0.0) for x in s])
        rate = np.diff(plant) / np.diff(t)
        on = np.flatnonzero(rate > 0.5 * rate.max())
        if on.size < 3:
            return {}
        a, b = on[1], on[-1]  # interval a..b (sample indices a .. b), trimmed
        dt = t[b] - t[a]
        out = {}
        for name in s[b][1]:
            if name in s[a][1]:
                out[name] = (s[b][1][name] - s[a][1][name]) / dt / ticks_per_s * 1e3
        return out


def launch(actuators: str, duration_s: float, mission: str = "stand") -> dict[str, object]:
    from mission.config import load_mission, replace
    from mission.launcher import Launcher
    from mission.progress import Progress

    cfg = replace(load_mission(mission), duration_s=duration_s, actuators=actuators,
                  dashboard=False)
    with tempfile.TemporaryDirectory() as tmp, CpuSampler() as cpu:
        rep, _ = Launcher(cfg, Path(tmp), Progress("bench", duration_s, enabled=False)).run()
    ticks = rep["nodes"]["plant"].get("ticks") or 0
    tps = ticks / rep["loop_wall_time_s"]
    return {"ok": rep["ok"], "rtf": rep["rtf"], "ticks_per_s": tps,
            "digest": rep["ground_truth_digest"],
            "cpu_ms_per_tick": {k: round(v, 3) for k, v in cpu.per_tick_ms(tps).items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--ideal-s", type=float, default=10.0)
    ap.add_argument("--emulated-s", type=float, default=4.0)
    ap.add_argument("--mission", default="stand")
    a = ap.parse_args()
    ratios = []
    for i in range(a.pairs):
        ideal = launch("ideal", a.ideal_s, a.mission)
        emu = launch("emulated", a.emulated_s, a.mission)
        r = emu["rtf"] / ideal["rtf"]  # type: ignore[operator]
        ratios.append(r)
        print(f"pair {i}: ideal RTF {ideal['rtf']:.3f}  CAN RTF {emu['rtf']:.3f}  "
              f"ratio {r:.3f}", flush=True)
        print(f"   ideal cpu ms/tick {ideal['cpu_ms_per_tick']}  ok={ideal['ok']}")
        print(f"   CAN   cpu ms/tick {emu['cpu_ms_per_tick']}  ok={emu['ok']} "
              f"digest={emu['digest']}", flush=True)
    print(f"ratios {[round(x, 3) for x in ratios]}  median {float(np.median(ratios)):.3f}")


if __name__ == "__main__":
    main()
