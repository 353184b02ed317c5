"""The simulated robots, registered once: ``roughgen sim`` and ``roughgen report`` loop over these.

Adding a robot is its package under ``sim/`` with an ``entry.py`` defining ``ROBOT`` (a
:class:`sim.campaign.SimRobot`), and one line here.
"""

from __future__ import annotations

from sim.biped.entry import ROBOT as BIPED
from sim.campaign import SimRobot
from sim.rover.entry import ROBOT as ROVER
from sim.sixtrack.entry import ROBOT as SIXTRACK

#: By name, in the order ``all`` runs them and the report shows them.
ROBOTS: dict[str, SimRobot] = {r.name: r for r in (SIXTRACK, ROVER, BIPED)}
