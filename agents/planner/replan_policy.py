"""When the supervisor re-plans: the paper's policies, the interval policy and the surprise
test, and how long a chunk of gait cycles may run before the next decision.

Paper, Sec. "Path Recalculation". Re-planning (from the measured pose) is chosen by the
``[supervisor] replan`` setting:

- ``threshold``, the paper's policies: ``error_threshold`` at a gait switch when the position
  error exceeds ``error_threshold`` (worlds 1 and 2 of the paper) and when a plan ends short
  of the goal; ``interval`` every ``replan_interval`` cycles (world 3); ``error_threshold``
  also when, in closed loop, the next chunk run from the measured pose would enter occupied
  cells (``check_next_chunk``, :mod:`agents.planner.chunk_check`);
- ``interval``: every ``replan_interval`` cycles only (12 when that is 0);
- ``surprise``: after every cycle the measured pose's squared Mahalanobis distance from the
  plan's predicted distribution (predicted pose, covariance propagated along the plan, plus
  one measurement's) is compared with the chi-square quantile ``1 - surprise_risk`` (3 dof);
  a surprised robot re-plans (``surprise``) when the running chunk ends.

With every policy off the run is open loop: a plan that ends short of the goal fails the run.
After a second failed command in a row (no cycle completed in between) the re-plan waits
``command_retry`` s, doubling up to 16 times that, so a bridge that fails every command does
not use up ``max_replans``.
"""

from __future__ import annotations

from collections.abc import Callable

from agents.planner import uncertainty
from common.config import SupervisorSection
from common.messages import PlanReason

__all__ = ["ReplanPolicy", "REPLAN_POLICIES", "DEFAULT_INTERVAL"]

REPLAN_POLICIES = ("threshold", "interval", "surprise")
DEFAULT_INTERVAL = 12  # cycles, replan = "interval" with replan_interval = 0


class ReplanPolicy:
    """The re-planning policy of a ``[supervisor]`` section (checked on construction)."""

    def __init__(self, cfg: SupervisorSection):
        if cfg.chunk_cycles < 1:
            raise ValueError(f"supervisor chunk_cycles must be >= 1, got {cfg.chunk_cycles}")
        if cfg.replan not in REPLAN_POLICIES:
            raise ValueError(
                f"supervisor replan must be one of {REPLAN_POLICIES}, got {cfg.replan!r}"
            )
        if not 0.0 < cfg.surprise_risk < 1.0:
            raise ValueError(f"supervisor surprise_risk must be in (0, 1), got {cfg.surprise_risk}")
        self.cfg = cfg
        # The squared Mahalanobis distance beyond which a measured pose is a surprise.
        self.surprise_limit = uncertainty.chi2_quantile(1.0 - cfg.surprise_risk, 3)

    @property
    def replan_on_error(self) -> bool:
        return self.cfg.replan == "threshold" and self.cfg.replan_on_error

    @property
    def replan_interval(self) -> int:
        """Cycles between interval re-plans (0: none)."""
        if self.cfg.replan == "interval":
            return self.cfg.replan_interval if self.cfg.replan_interval > 0 else DEFAULT_INTERVAL
        return self.cfg.replan_interval if self.cfg.replan == "threshold" else 0

    @property
    def closed_loop(self) -> bool:
        return self.replan_on_error or self.replan_interval > 0 or self.cfg.replan == "surprise"

    def is_surprise(self, mahalanobis2: float) -> bool:
        """Whether a measured pose this far (squared Mahalanobis distance) from the prediction
        is unlikely enough to re-plan for."""
        return mahalanobis2 > self.surprise_limit

    def chunk_cycles(self, remaining: int, cycles_since_plan: int) -> int:
        """Cycles of the next gait command: at most ``chunk_cycles`` of the ``remaining``
        cycles of the plan step (the published firmware cannot be interrupted mid-command),
        and never past the next interval re-plan."""
        cycles = min(remaining, self.cfg.chunk_cycles)
        interval = self.replan_interval
        if interval > 0:
            cycles = min(cycles, max(1, interval - cycles_since_plan))
        return int(cycles)

    def reason_after_chunk(
        self,
        *,
        cycles_since_plan: int,
        surprised: bool,
        switch: bool,
        position_error: float,
        next_chunk_blocked: Callable[[], bool],
    ) -> PlanReason | None:
        """Why to re-plan when a chunk of a plan with steps left has ended, or None to send
        the next chunk. ``switch``: the next chunk runs another gait (a gait switch);
        ``next_chunk_blocked`` is asked last, only in closed loop with ``check_next_chunk``."""
        interval = self.replan_interval
        if interval > 0 and cycles_since_plan >= interval:
            return PlanReason.INTERVAL
        if self.cfg.replan == "surprise" and surprised:
            return PlanReason.SURPRISE
        if self.replan_on_error and switch and position_error > self.cfg.error_threshold:
            return PlanReason.ERROR_THRESHOLD
        if self.closed_loop and self.cfg.check_next_chunk and next_chunk_blocked():
            return PlanReason.ERROR_THRESHOLD
        return None

    def retry_delay(self, failures: int) -> float:
        """Back-off before re-planning after the n-th consecutive failed command: none for
        the first, then ``command_retry`` (0.5 s) doubling up to 16 times that."""
        if failures <= 1:
            return 0.0
        return min(self.cfg.command_retry * 2 ** (failures - 2), 16 * self.cfg.command_retry)
