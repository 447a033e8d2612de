"""The agent's rate guard (issue 22): at most one action per control period, however fast states come."""


class RateGuard:
    """At most one action per control period of sensor time (the states' stamps), however fast states come.

    A token bucket: a state stamped `dt` after the previous one earns dt / period tokens, up to BURST; acting
    costs one. States at the control period (the sim's ticks, exact; the car's poll, jittered by up to half a
    period) always have one, so a seeded run is unchanged; a burst (issue 22: sonar sets at 836 Hz, the agent
    acted at 84 Hz) gets one action per period and the rest are dropped and counted. A stamp that goes back
    (a restarted sim, or made up) earns nothing: stamps alternating back and forth cannot buy actions.
    """

    BURST = 1.5  # tokens at most: a state up to half a period early still finds one

    def __init__(self, period_s: float):
        self.period_ns = round(period_s * 1e9)
        self.tokens = self.BURST
        self.last_ns: int | None = None
        self.dropped = 0  # states not acted on: faster than the control period

    def admit(self, stamp_ns: int, spend: bool = True) -> bool:
        """Whether a state stamped `stamp_ns` may be acted on; `spend`: it is (a crash state only ends the episode)."""
        if self.last_ns is not None:
            self.tokens = min(self.BURST, self.tokens + max(0, stamp_ns - self.last_ns) / self.period_ns)
        self.last_ns = stamp_ns
        if not spend:
            return True
        if self.tokens < 1.0 - 1e-9:
            self.dropped += 1
            return False
        self.tokens -= 1.0
        return True
