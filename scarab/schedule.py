"""What every code of a comparison must agree on, computed once from the case and handed
to each: the steps a run goes by, and the equilibrium criterion.

Steps are whole steps n (t_n = n dt):
- `end`: the last step, round(end_time / dt);
- `ramps_end`: the first step at which gravity and every load are at full value,
  ceil(ramp_end / dt) (to 1e-9 of a step, so that a ramp time that is a whole number of
  steps in decimal ends at that step);
- `resets`: the steps of the paper's relaxation resets, round(t_reset / dt), each after an
  averaging window of the steps (previous reset or average_from, reset]; those after `end`
  never come;
- `checks`: equilibrium checks at every multiple of `check_every` from `ramps_end` on.

The criterion (`unbalanced_ratio`): the largest net force on a ball over the mean elastic
normal force k_n overlap of the contacts that overlap. It is elastic because every code can
compute that sum (LIGGGHTS' deck can only add up per-contact columns, its overlaps), and the
dashpots, which the total force would add, vanish at rest anyway.
"""

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Schedule:
    """The whole steps of a run of one case (see the module docstring)."""

    end: int
    ramps_end: int
    average_from: int     # relaxation: the step after which the first window averages (0 without)
    resets: tuple         # steps of the relaxation resets
    check_every: int      # equilibrium check interval in steps (0: no equilibrium stop)

    def is_check(self, n):
        """Whether the equilibrium is checked at step n."""
        return self.check_every > 0 and n >= self.ramps_end and n % self.check_every == 0

    def checks(self):
        """The steps of the equilibrium checks, ascending (a range; empty without a stop)."""
        if not self.check_every:
            return range(0)
        first = max(self.check_every, -(-self.ramps_end // self.check_every) * self.check_every)
        return range(first, self.end + 1, self.check_every)

    def windows(self):
        """(first, last) steps of each relaxation averaging window, the last one a reset."""
        starts = [self.average_from] + list(self.resets[:-1])
        return [(start + 1, reset) for start, reset in zip(starts, self.resets)]


def schedule_of(case):
    """The Schedule of `case`."""
    dt = case.dt
    relaxation, stop = case.relaxation, case.equilibrium
    end = int(round(case.end_time / dt))
    resets = tuple(int(round(t / dt)) for t in relaxation.reset_at) if relaxation else ()
    return Schedule(
        end=end,
        ramps_end=int(math.ceil(case.ramp_end / dt - 1e-9)),
        average_from=int(round(relaxation.average_from / dt)) if relaxation else 0,
        resets=tuple(n for n in resets if n <= end),  # a reset after the end never comes
        check_every=stop.check_every if stop else 0,
    )


def unbalanced_ratio(net_forces, elastic_normal, overlap):
    """max |F_net| over balls ((3, n) N) / mean k_n overlap (N) over the contacts whose
    `overlap` (m) is positive; inf without such contacts."""
    touching = overlap > 0.0
    if not touching.any():
        return math.inf
    largest = float(np.sqrt(np.max(np.add.reduce(net_forces * net_forces, 0))))
    return largest / float(elastic_normal[touching].mean())
