"""Reward scalings: TD-FALCON's Q values live in [0, 1], most tasks' rewards do not.

A scaling maps each raw reward to the reward the agent learns from, knowing whether the step
ended the episode (``scaling(reward, terminated)``). Which one to use depends on how the task
pays:

- :class:`Unit` -- rewards already in [0, 1] and paid (mostly) at the end, as in the minefield
  or FrozenLake. Nothing changes; a reward outside [0, 1] is an error.
- :class:`MinMax` -- ``u(r) = (r - low) / (high - low)`` over declared bounds. Right when the
  reward arrives once, at the end (a win/loss score): the agent's Q is ``u`` of it,
  discounted.
- :class:`DiscountedMinMax` -- for rewards paid at every step (CartPole's +1, MountainCar's
  -1, Taxi, CliffWalking). Each step pays ``(1 - gamma) * u(r)``; a terminating step pays
  ``(1 - gamma) * u(r) + gamma * u(0)``, the value of the absorbing state that pays 0 for
  ever. Then the learned ``Q' = ((1 - gamma) * Q - low) / (high - low)``: an increasing affine
  map of the task's own discounted return ``Q`` onto [0, 1], so the greedy policy is the
  same. (Plain min-max would not be: on MountainCar every step's -1 maps to 0 and the goal
  would be worth no more than failing to reach it.) ``gamma`` must be the agent's
  ``discount``; :func:`tdfalcon.train` fills it in.
- :class:`RunningMinMax` -- :class:`DiscountedMinMax` with bounds taken from the rewards seen
  so far (and 0), for tasks whose reward range is not known; the map shifts while the range
  grows, so early Q values are on a slightly different scale.

Every scaling is a small picklable object; :meth:`describe` says what it does.
"""

from __future__ import annotations

import math
from typing import Optional

__all__ = ["RewardScaling", "Unit", "MinMax", "DiscountedMinMax", "RunningMinMax", "scaling_for"]


def _check_bounds(low: float, high: float) -> tuple:
    for name, value in (("low", low), ("high", high)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
            raise TypeError(f"reward bound {name} must be a number, got {value!r}")
    low, high = float(low), float(high)
    if not (math.isfinite(low) and math.isfinite(high) and low < high):
        raise ValueError(f"reward bounds [{low}, {high}] must be finite with low < high")
    return low, high


class RewardScaling:
    """A map from the task's reward to one in [0, 1] (see the module docs)."""

    #: Whether the scaling needs the agent's discount (``with_discount``).
    needs_discount = False

    def __call__(self, reward: float, terminated: bool) -> float:
        raise NotImplementedError

    def with_discount(self, discount: float) -> "RewardScaling":
        """This scaling for an agent with ``discount`` (unchanged when it needs none)."""
        return self

    def describe(self) -> str:
        return repr(self)


class Unit(RewardScaling):
    """Rewards already in [0, 1], unchanged; another reward is a ``ValueError``."""

    def __call__(self, reward: float, terminated: bool) -> float:
        r = float(reward)
        if not 0.0 <= r <= 1.0:
            raise ValueError(
                f"reward {r} is not in [0, 1]: give train() a reward scaling "
                "(tdfalcon.rewards.MinMax or DiscountedMinMax)"
            )
        return r

    def __repr__(self) -> str:
        return "Unit()"


class MinMax(RewardScaling):
    """``(r - low) / (high - low)``, for rewards paid once at the end; outside is an error."""

    def __init__(self, low: float, high: float) -> None:
        self.low, self.high = _check_bounds(low, high)

    def unit(self, reward: float) -> float:
        r = float(reward)
        if not self.low <= r <= self.high:
            raise ValueError(f"reward {r} is outside the declared bounds [{self.low}, {self.high}]")
        return (r - self.low) / (self.high - self.low)

    def __call__(self, reward: float, terminated: bool) -> float:
        return self.unit(reward)

    def __repr__(self) -> str:
        return f"MinMax(low={self.low}, high={self.high})"


class DiscountedMinMax(MinMax):
    """Per-step rewards mapped so that Q is an affine image of the discounted return in [0, 1].

    ``discount=None`` leaves it to :func:`tdfalcon.train` to take the agent's. The bounds must
    contain 0 (the reward of the absorbing state after termination).
    """

    needs_discount = True

    def __init__(self, low: float, high: float, discount: Optional[float] = None) -> None:
        super().__init__(low, high)
        if not self.low <= 0.0 <= self.high:
            raise ValueError(
                f"reward bounds [{self.low}, {self.high}] must contain 0, the reward after the end"
            )
        if discount is not None and not 0.0 <= float(discount) < 1.0:
            raise ValueError(f"discount {discount} must be in [0, 1)")
        self.discount = None if discount is None else float(discount)

    def with_discount(self, discount: float) -> "DiscountedMinMax":
        if self.discount is not None:
            if abs(self.discount - float(discount)) > 1e-6:
                raise ValueError(
                    f"the scaling's discount {self.discount} differs from the agent's {discount}"
                )
            return self
        return type(self)(self.low, self.high, discount)

    def __call__(self, reward: float, terminated: bool) -> float:
        if self.discount is None:
            raise ValueError("DiscountedMinMax needs the agent's discount: with_discount(gamma)")
        g = self.discount
        r = (1.0 - g) * self.unit(reward)
        if terminated:
            r += g * self.unit(0.0)
        return min(1.0, r)

    def __repr__(self) -> str:
        return f"DiscountedMinMax(low={self.low}, high={self.high}, discount={self.discount})"


class RunningMinMax(DiscountedMinMax):
    """:class:`DiscountedMinMax` over the range of the rewards seen so far (0 included)."""

    def __init__(self, discount: Optional[float] = None) -> None:
        if discount is not None and not 0.0 <= float(discount) < 1.0:
            raise ValueError(f"discount {discount} must be in [0, 1)")
        self.discount = None if discount is None else float(discount)
        self.low, self.high = 0.0, 0.0

    def with_discount(self, discount: float) -> "RunningMinMax":
        if self.discount is None:
            self.discount = float(discount)
        elif abs(self.discount - float(discount)) > 1e-6:
            raise ValueError(f"the scaling's discount {self.discount} differs from the agent's {discount}")
        return self

    def __call__(self, reward: float, terminated: bool) -> float:
        r = float(reward)
        if not math.isfinite(r):
            raise ValueError(f"reward {r} is not finite")
        self.low, self.high = min(self.low, r), max(self.high, r)
        if self.high == self.low:
            return 0.0
        return DiscountedMinMax.__call__(self, r, terminated)

    def __repr__(self) -> str:
        return f"RunningMinMax(discount={self.discount}, seen=[{self.low}, {self.high}])"


def scaling_for(scaling: Optional[RewardScaling], discount: float) -> RewardScaling:
    """The scaling ``train`` uses: ``Unit()`` for ``None``, else bound to the discount."""
    if scaling is None:
        return Unit()
    if not isinstance(scaling, RewardScaling):
        raise TypeError(f"reward_scaling must be a tdfalcon.rewards.RewardScaling, got {type(scaling).__name__}")
    return scaling.with_discount(discount)
