"""Emulated drives on virtual CAN buses (series-elastic leg drives, wheel drives).

The world host's drives: the models (``drives``: series-elastic and wheel drives,
firmware, watchdog, the impedance coupling to the plant), the CAN protocol
(``protocol``: the DBC file and its codecs), one bus's emulator core
(``bus_core``) and the process shell (``node``).
"""
