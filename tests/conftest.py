"""Resource hygiene every test is held to: no leaked child process, thread or NodeIO."""

from __future__ import annotations

import threading
import time

import psutil
import pytest


def _children() -> list[psutil.Process]:
    try:
        return [p for p in psutil.Process().children(recursive=True) if p.is_running()
                and p.status() != psutil.STATUS_ZOMBIE]
    except psutil.NoSuchProcess:
        return []


@pytest.fixture(autouse=True)
def no_leaks():
    from rwlink import session

    threads_before = {t.ident for t in threading.enumerate()}
    yield
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        kids = _children()
        extra = [t for t in threading.enumerate()
                 if t.ident not in threads_before and t.is_alive()]
        if not kids and not extra and not list(session._LIVE):
            return
        time.sleep(0.05)
    for k in _children():
        k.kill()
    assert not _children(), "test leaked child processes"
    assert not extra, f"test leaked threads: {[t.name for t in extra]}"
    assert not list(session._LIVE), "test leaked open NodeIO sessions"


@pytest.fixture(scope="session")
def solved_plan():  # noqa: ANN201 - motion.plan.MpcPlan
    """One real MPC solve: hybrid trot at 1 m/s from the stand (t0 = 0 s)."""
    import numpy as np

    from motion.gait import ContactScheduler, gait_by_name
    from motion.plan_frame import PlanState, VelocityCommand
    from planner.config import MpcParams
    from planner.mpc import WholeBodyMpc, reference_from_command
    from robot_model.robot import load_description

    desc = load_description()
    mpc = WholeBodyMpc(MpcParams())
    q = desc.q_stand_pin()
    ref = reference_from_command(PlanState.from_base(q, desc.stand_base_height_m),
                                 VelocityCommand(1.0, 0.0), mpc.model.const, mpc.N,
                                 mpc.params.dt_s, 0.0)
    contact = ContactScheduler(gait_by_name("trot"), 0.0).horizon(0.0, mpc.params.horizon_s,
                                                                   mpc.params.dt_s)
    plan = mpc.solve(mpc.model.state_from_pin(q, np.zeros(22)), 0.0, ref, contact)
    assert plan.ok, plan.status
    return plan
