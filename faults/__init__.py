"""Fault injection: the catalogue of fault types, the fault spec and its written forms.

Importing this package loads no node (a mission file with faults parses without MuJoCo,
Pinocchio or the drives). The injectors live where each fault lives: the CAN fault
insertion unit in :mod:`faults.can_unit`, the drive, sensor and environment faults in
:mod:`faults.injectors` (applied by the drive emulators and the plant), process and
network faults in the launcher.
"""

from faults.catalogue import BY_KEY, CATALOGUE, DETECTORS, LAYERS, REACTIONS, FaultType, Param, fault_type
from faults.spec import (
    EVENTS,
    FaultSpec,
    check_in_mission,
    parse_fault,
    parse_faults,
    parse_text,
    seed_sequence,
)

__all__ = ["BY_KEY", "CATALOGUE", "DETECTORS", "EVENTS", "LAYERS", "REACTIONS", "FaultSpec",
           "FaultType", "Param", "check_in_mission", "fault_type", "parse_fault", "parse_faults",
           "parse_text", "seed_sequence"]
