"""The watchfulness dial of the maxent schedule: one number from the paper's method to the most watchful
chaotic patrol (`[schedule] watchfulness`, docs/surveillance.md has the curve it draws).

At 0 the patrol is the paper's: every cell lasts its time, the flow runs free, and the next cell is drawn
from the maximum-entropy chain over cells untilted. Above 0, in turn and all at once:

- the draw leans towards the POI that has waited longest, p(c) ~ p_maxent(c) exp(tilt w_c), with the tilt
  growing in proportion to the dial up to the schedule's IDLE_TILT;
- every cell, the first one included, steers for its POIs until it has seen them (the seeks of
  companion.planner), and hands over from the POI it saw last once it has seen both;
- a POI left out of the cell is overdue past a budget, a fraction of the longest bound of eq. (2.8), that
  shrinks from beyond any cell's time near 0 to OVERDUE_FRACTION_AT_FULL at 1; then one visit of each
  cell POI ends the cell and the next draw brings the overdue one in.

Measured on Figure 10, below OVERDUE_FRACTION_AT_FULL the worst idleness hardly falls while the visit
entropy and the forecast error do, so 1 stops there.
"""

from __future__ import annotations

from dataclasses import dataclass

OVERDUE_FRACTION_AT_FULL = 0.25


@dataclass(frozen=True)
class Watchfulness:
    """The dial's setting, 0 (the paper's method) to 1 (the most watchful), and the levers it sets."""

    level: float

    def tilt(self, full_tilt: float) -> float:
        """The weight of idleness in the draw, given the schedule's weight at full watchfulness."""
        return full_tilt * self.level

    @property
    def seeks(self) -> bool:
        """Whether cells steer for their POIs (and so count visits, hand over and end on overdue POIs)."""
        return self.level > 0.0

    @property
    def overdue_fraction(self) -> float | None:
        """The overdue budget as a fraction of the longest bound of eq. (2.8); None at 0 (no budget)."""
        return OVERDUE_FRACTION_AT_FULL / self.level if self.level > 0.0 else None
