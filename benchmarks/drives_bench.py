"""Per-tick cost of the drive emulator cores, as one CAN bus's emulator runs them.

Per 2.5 ms tick: ``SeaDriveBank(3)`` (HAA, HFE, KFE; 25 substeps of the 10 kHz torque
loop) and ``WheelDriveBank(1)``, each with a fresh command. Two cases: "hold" (JOINT_PD
holding a standing posture, joint q/dq near rest; the wheel in VELOCITY at ~0) and
"torque" (TORQUE setpoints). Prints the median (and p90) microseconds per tick.

    .venv/bin/python benchmarks/drives_bench.py [--ticks N] [--baseline DIR] [--json]

``--baseline DIR``: also time a copy of the drives package found in DIR as package
``orig_drives`` (e.g. a pre-optimization copy with its imports renamed), side by side.
``--json``: print the figures of this tree as one JSON object instead (``make bench``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time

import numpy as np

TICK = 0.0025
Q_STAND = np.array([0.0, 0.6, -1.2])        # HAA, HFE, KFE
TAU_G = np.array([1.5, -12.0, 25.0])        # gravity feed-forward, Nm


def _operational(mod, bank):
    n = bank.n
    z = np.zeros(n)
    for w in (mod.ControlWord.ENABLE, mod.ControlWord.OPERATE):
        bank.tick(0.0, z, z, mod.DriveCommand.make(n, mod.Mode.FREEZE), np.full(n, int(w)))


def _inputs(case: str, ticks: int, seed: int = 0):
    """Per-tick joint states (near rest) and command arguments for both banks."""
    rng = np.random.default_rng(seed)
    q = Q_STAND + 1e-3 * rng.standard_normal((ticks, 3))
    dq = 2e-2 * rng.standard_normal((ticks, 3))
    wq = np.cumsum(0.0025 * 0.5 + 1e-3 * rng.standard_normal(ticks))[:, None]
    wdq = 0.5 + 5e-2 * rng.standard_normal((ticks, 1))
    if case == "hold":
        sea = dict(mode="JOINT_PD", tau_ff=TAU_G, q_des=Q_STAND, kp=150.0, kd=4.0)
        wheel = dict(mode="VELOCITY", dq_des=0.5)
    else:
        sea = dict(mode="TORQUE", tau_ff=TAU_G + 5.0 * np.sin(np.arange(3)))
        wheel = dict(mode="TORQUE", tau_ff=3.0)
    return q, dq, wq, wdq, sea, wheel


def run(mod, case: str, ticks: int) -> dict[str, float]:
    """Median/p90 us per tick of each bank (and both) for drives package ``mod``."""
    sea = mod.SeaDriveBank(3, q0_rad=Q_STAND)
    wheel = mod.WheelDriveBank(1)
    _operational(mod, sea)
    _operational(mod, wheel)
    q, dq, wq, wdq, sc, wc = _inputs(case, ticks)
    sc = dict(sc, mode=mod.Mode[sc["mode"]])
    wc = dict(wc, mode=mod.Mode[wc["mode"]])
    make = mod.DriveCommand.make
    ts, tw = np.empty(ticks), np.empty(ticks)
    clock = time.perf_counter
    for k in range(ticks):
        t = k * TICK
        c_sea, c_wheel = make(3, **sc), make(1, **wc)   # fresh commands, as from the bus
        t0 = clock()
        sea.tick(t, q[k], dq[k], c_sea)
        t1 = clock()
        wheel.tick(t, wq[k], wdq[k], c_wheel)
        t2 = clock()
        ts[k], tw[k] = t1 - t0, t2 - t1
    tot = ts + tw
    us = 1e6
    return {"sea": float(np.median(ts)) * us, "wheel": float(np.median(tw)) * us,
            "both": float(np.median(tot)) * us, "both_p90": float(np.percentile(tot, 90)) * us}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=4000)
    ap.add_argument("--baseline", default=None,
                    help="directory holding a copy of the drives package as 'orig_drives'")
    ap.add_argument("--json", action="store_true", help="print this tree's figures as JSON")
    a = ap.parse_args()
    mods = {"current": importlib.import_module("actuator_emulator.drives")}
    if a.json:
        out = {}
        for case in ("hold", "torque"):
            run(mods["current"], case, 200)  # warm-up
            out[f"{case}_us"] = run(mods["current"], case, a.ticks)
        print(json.dumps(out))
        return
    if a.baseline:
        sys.path.insert(0, a.baseline)
        mods = {"baseline": importlib.import_module("orig_drives"), **mods}
    print(f"us per 2.5 ms tick, median of {a.ticks} (SeaDriveBank(3) + WheelDriveBank(1))")
    print(f"{'impl':10s} {'case':7s} {'sea':>8s} {'wheel':>8s} {'both':>8s} {'both p90':>9s}")
    for case in ("hold", "torque"):
        for name, mod in mods.items():
            run(mod, case, 200)  # warm-up
            r = run(mod, case, a.ticks)
            print(f"{name:10s} {case:7s} {r['sea']:8.1f} {r['wheel']:8.1f} {r['both']:8.1f} "
                  f"{r['both_p90']:9.1f}")


if __name__ == "__main__":
    main()
