"""Every fault type the in-process loop injects, in a short stand: injected where it
lives (the CAN fault insertion unit, the drive emulators, the plant), noticed by the
onboard component the catalogue names from its own inputs, within the catalogue's time,
and met with the safety policy's reaction; the robot does not fall."""

from __future__ import annotations

import pytest

from faults import BY_KEY, parse_fault
from mission.harness import IN_PROCESS_FAULTS, ClosedLoop, HarnessConfig

#: One short injection per type: the fault, the reaction the policy should take.
CASES = {
    "can.frame_loss": ("can.frame_loss bus=LF p=0.3 at=0.8 for=0.3", "ride_through"),
    "can.delay": ("can.delay bus=RF delay_ms=5 at=0.8 for=0.3", "safe_stop"),
    "can.duplicate": ("can.duplicate bus=LH p=0.5 at=0.8 for=0.3", "ride_through"),
    "can.corrupt": ("can.corrupt bus=RH p=0.3 at=0.8 for=0.3", "ride_through"),
    "can.stale_counter": ("can.stale_counter bus=LF p=0.3 at=0.8 for=0.3", "ride_through"),
    "can.bus_off": ("can.bus_off bus=LF at=0.8 for=0.3", "safe_stop"),
    "can.babbling": ("can.babbling bus=RF at=0.8 for=0.3", "safe_stop"),
    "can.wrong_id": ("can.wrong_id bus=LH at=0.8 for=0.3", "safe_stop"),
    "drive.encoder_offset": ("drive.encoder_offset joint=LF_HFE at=0.8", "ride_through"),
    "drive.encoder_stuck": ("drive.encoder_stuck joint=RF_KFE at=0.8 for=0.3", "ride_through"),
    "drive.encoder_noise": ("drive.encoder_noise joint=LH_HAA at=0.8", "ride_through"),
    "drive.torque_loss": ("drive.torque_loss joint=RH_HAA scale=0.3 at=0.8", "ride_through"),
    "drive.locked_joint": ("drive.locked_joint joint=LF_WHEEL at=0.8", "ride_through"),
    "drive.over_temperature": ("drive.over_temperature joint=RF_HFE at=0.5", "safe_stop"),
    "drive.fault_state": ("drive.fault_state joint=LH_KFE at=0.8", "safe_stop"),
    "sensor.imu_bias": ("sensor.imu_bias imu=imu at=0.8", "ride_through"),
    "sensor.imu_freeze": ("sensor.imu_freeze imu=imu at=0.8 for=0.3", "stop"),
    "sensor.imu_dropout": ("sensor.imu_dropout imu=imu at=0.8 for=0.3", "stop"),
    "sensor.gyro_saturation": ("sensor.gyro_saturation imu=imu at=0.8", "ride_through"),
    "env.push": ("env.push base=base impulse_ns=10 at=0.8", "ride_through"),
    "env.friction": ("env.friction wheel=RH mu=0.1 at=0.8", "ride_through"),
    "env.payload": ("env.payload base=base mass_kg=5 at=0.8", "ride_through"),
}


def test_every_in_process_type_has_a_case():
    assert set(CASES) == set(IN_PROCESS_FAULTS)
    for key, (text, reaction) in CASES.items():
        assert parse_fault(text).type == key
        assert reaction == BY_KEY[key].reaction, key


@pytest.mark.parametrize("key", sorted(CASES))
def test_the_fault_is_detected_and_met_with_its_reaction(key):
    text, reaction = CASES[key]
    loop = ClosedLoop(HarnessConfig("stand", duration_s=1.6, faults=(text,),
                                    stop_after_fall_s=None))
    trajectory = loop.run()
    (entry,) = loop.fault_report()
    kind = BY_KEY[key]
    assert entry["injected_at_s"] == pytest.approx(parse_fault(text).at_s, abs=1e-9)
    if kind.detectable:
        assert entry["detected_by"] == kind.detected_by
        assert 0.0 <= entry["detected_at_s"] - entry["injected_at_s"] <= kind.detect_within_s
    else:
        assert entry["detected_at_s"] is None
    assert entry["reaction"] == reaction
    assert trajectory.falls == 0 and not entry["fell_within_2s"]
    if reaction in ("stop", "safe_stop"):
        assert loop.core.safety.latched == reaction
        assert abs(trajectory.base_linvel_mps[-1, :2]).max() < 0.2


def test_a_faulty_run_replays_to_the_same_trajectory():
    def run():
        loop = ClosedLoop(HarnessConfig("stand", duration_s=1.0, faults=(
            "can.frame_loss bus=LF p=0.5 burst=2 at=0.3 for=0.4",
            "sensor.imu_dropout imu=imu p=0.2 at=0.4 for=0.1")))
        return loop.run().base_pos_m, loop.drives.master.health[0].timeouts

    (a, ta), (b, tb) = run(), run()
    assert ta == tb > 0
    assert (a == b).all()
