"""Emulated drives on virtual CAN buses (series-elastic leg drives, wheel drives).

Not built yet: the plant's ideal-actuator path stands in until the drive
emulators land (issue 3); ``--actuators emulated`` is rejected until then.
"""
