"""One error root for the project, with specific subclasses."""


class RollerwalkError(Exception):
    """Root of every error rollerwalk raises on purpose."""


class ConfigError(RollerwalkError):
    """A configuration (mission file, CLI option, parameter record) is invalid.

    The message names the offending key and, where there is a closed set, the
    valid choices.
    """


class DecodeError(RollerwalkError):
    """A payload could not be decoded into the schema its key expects."""


class ModelError(RollerwalkError):
    """The robot description could not be built or is inconsistent."""


class SimulationError(RollerwalkError):
    """The plant reached an invalid state (e.g. a NaN)."""


class NodeError(RollerwalkError):
    """A node broke its interface while running (e.g. its step returned a topic it does
    not publish, or a message of another schema than the one it declared)."""
