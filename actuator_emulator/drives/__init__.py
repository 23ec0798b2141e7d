"""Emulated drives: series-elastic leg drives, wheel drives, firmware, plant coupling.

Pure computation (no middleware, no wall clock; sim time comes in with the inputs),
vectorized over the drives of a bank.
"""

from actuator_emulator.drives.coupling import (
    DriveBank,
    DriveCommand,
    DriveCouplingOutput,
    DriveStatus,
)
from actuator_emulator.drives.firmware import ControlWord, DriveState, ErrorCode, Firmware, Mode
from actuator_emulator.drives.params import (
    FirmwareParams,
    SafeReaction,
    SeaParams,
    ThermalParams,
    WheelDriveParams,
)
from actuator_emulator.drives.sea import SeaDriveBank
from actuator_emulator.drives.wheel_drive import WheelDriveBank

__all__ = ["ControlWord", "DriveBank", "DriveCommand", "DriveCouplingOutput", "DriveState",
           "DriveStatus", "ErrorCode", "Firmware", "FirmwareParams", "Mode", "SafeReaction",
           "SeaDriveBank", "SeaParams", "ThermalParams", "WheelDriveBank", "WheelDriveParams"]
