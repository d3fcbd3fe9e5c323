"""The companion's errors, one tree, so a caller can tell bad input from a broken link or a bug.

::

    CompanionError
    ├── InputError            input a person can fix; the message is one line saying how
    │   ├── ConfigError       a configuration file or value (``ScenarioError``: a scenario file)
    │   ├── MapFormatError    a Moving AI map or scenario file
    │   ├── FlightLogError    a file that is not a flight log
    │   ├── PlanningInputError  a start or goal a planner cannot take (``GridTooLargeError``)
    │   └── SimulationError   a simulation that cannot start as asked (its ports in use, ...)
    └── LinkError             the autopilot or the network refused or did not answer
        └── ZenohError        a Zenoh session that cannot be opened or used

The command line turns an :class:`InputError` into one line and exit status 2; anything else is
a bug or a fault and keeps its traceback.
"""

from __future__ import annotations


class CompanionError(Exception):
    """Root of every error the companion raises on purpose."""


class InputError(CompanionError):
    """Input a person can fix; the message is one line that says what is wrong and how."""


class ConfigError(InputError):
    """A configuration that cannot be used; the message names the file, the key and the value."""


class MapFormatError(InputError):
    """A map or scenario file that cannot be read; the message names the file and the line."""


class FlightLogError(InputError):
    """A file that is not a flight log; the message names the line and what is wrong."""


class PlanningInputError(InputError):
    """Input a planner cannot take (start or goal outside the grid or blocked, ...)."""


class GridTooLargeError(PlanningInputError):
    """The grid is above the planner's configured size limit; the message names the limit."""


class SimulationError(InputError):
    """A simulation that cannot start as asked (its ports in use, ...); the message says what
    to change."""


class LinkError(CompanionError):
    """The autopilot or the network refused or did not answer."""


class ZenohError(LinkError):
    """The Zenoh session could not be opened or used."""


class AutopilotLinkError(InputError):
    """The autopilot link cannot be opened (a serial port absent or not ours, a busy UDP port):
    one line saying which and what to check, not a traceback."""
