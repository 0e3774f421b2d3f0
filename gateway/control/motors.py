"""The motors' bus states: EtherCAT OP, or dropped out of it.

A motor that leaves OP (a cable, a drive's reset; in the sim, ``_sim/motor_dropout``)
reports ``INIT`` in ``motor_status`` and error code 30 (master offline) until it is back;
meanwhile the robot's status is ``Init`` (the document: "Init also after a motor drops
out of EtherCAT OP"), every motor is disabled with its brake holding, motions are
dropped and new ones refused. When the last motor is back in OP the codes clear, the
robot holds where it is and is Idle again.
"""

from __future__ import annotations

from typing import Final

import numpy as np

OP: Final = "OP"
DROPPED: Final = "INIT"
OFFLINE_CODE: Final = 30  # master offline
MAX_DROPOUT_S: Final = 60.0


class Motors:
    """Bus states of ``n`` motors."""

    def __init__(self, n: int) -> None:
        self.status = [OP] * n
        self._until = np.full(n, -np.inf)
        self.dropped = False

    def drop(self, joint: int, t: float, seconds: float) -> None:
        """Motor ``joint`` leaves OP at ``t`` for ``seconds``."""
        if not 0.0 < seconds <= MAX_DROPOUT_S:
            raise ValueError(f"seconds must be in (0, {MAX_DROPOUT_S:g}], got {seconds}")
        self._until[joint] = max(self._until[joint], t + seconds)
        self.status[joint] = DROPPED
        self.dropped = True

    def update(self, t: float) -> bool:
        """Bring back the motors whose time is up; True when the last one just did."""
        if not self.dropped:
            return False
        for j in np.flatnonzero(self._until <= t):
            if self.status[j] != OP:
                self.status[j] = OP
        if all(s == OP for s in self.status):
            self.dropped = False
            self._until[:] = -np.inf
            return True
        return False

    def offline(self) -> list[int]:
        """The motors out of OP, by index."""
        return [j for j, s in enumerate(self.status) if s != OP]
