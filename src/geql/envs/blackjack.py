"""Blackjack exactly as Example 5.1 of Sutton and Barto, *Reinforcement Learning: An Introduction*.

See :class:`BlackjackEnv` for the rules, spaces and rewards; :func:`policy_value` scores a policy
exactly under them, and :func:`decision_regret` splits its gap to the optimum by decision.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium import spaces

# Index = floor(13 * U) for U uniform on [0, 1): one random() call per card.
_CARD_VALUES = (1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 10, 10, 10)

Observation = tuple[int, int, int]


def _total(hard_sum: int, has_ace: bool) -> int:
    """Best total of a hand: one ace counts 11 when that does not bust it."""
    if has_ace and hard_sum <= 11:
        return hard_sum + 10
    return hard_sum


class BlackjackEnv(gym.Env[Observation, int]):
    """Sutton and Barto's Blackjack (Example 5.1 of *Reinforcement Learning: An Introduction*).

    Description
    -----------
    The player plays one hand against a dealer; cards come from an infinite deck (drawn with
    replacement), so each draw is an ace (value 1) with probability 1/13, each of 2..9 with
    probability 1/13 and a ten-valued card (10, jack, queen, king) with probability 4/13. An ace
    counts as 11 ("usable") whenever that does not take the hand over 21.

    Decisions below 12: a player sum below 12 is observed and decided here, as in gymnasium's
    ``Blackjack-v1``; Sutton and Barto's example starts its states at 12, since hitting below 12
    can never bust and is always right. A learner here has to learn that too (``policy_value``
    scores it exactly).

    Action Space
    ------------
    ``Discrete(2)``: 0 = stick, 1 = hit.

    Observation Space
    -----------------
    ``Tuple(Discrete(32), Discrete(11), Discrete(2))``: the player's current sum (4..21 while
    playing, up to 31 after a bust), the dealer's face-up card (1..10, 1 is an ace) and whether the
    player holds a usable ace (0 or 1). These are the spaces of gymnasium's ``Blackjack-v1``, so
    the two can be swapped. Observations are plain ``(int, int, int)`` tuples.

    Rewards
    -------
    0 for a hit that does not bust; -1 for a bust. On sticking the dealer draws until the dealer's
    sum is 17 or more (a soft 17 sticks) and the result is +1 win, 0 draw, -1 loss; a dealer bust
    is a win. A natural (ace plus ten-valued card as the first two cards) wins +1 unless the dealer
    also has a natural, which is a draw (0). These are gymnasium's ``sab=True`` rules.

    Starting State
    --------------
    The player gets two cards, then the dealer gets a face-up and a face-down card (the order in
    which ``_draw_card`` is called; tests rig it).

    Episode End
    -----------
    Termination only: the player sticks or busts. A natural is settled by the player's first action
    whatever it is, because in Sutton and Barto the game is decided the moment a natural is dealt
    (gymnasium, unable to end an episode at reset, lets the player hit on it instead; under any
    policy that sticks on 21 the two environments agree). That first step's info has
    ``action_ignored=True``: geql's learners leave the forced transition out of their training
    data, since it says nothing about the action. There is no truncation.

    Arguments
    ---------
    render_mode : {None, "ansi"}, default None
        Rendering: ``None`` renders nothing (:meth:`render` returns ``None``); ``"ansi"`` makes
        :meth:`render` return a one-line text description of the table.

    Version History
    ---------------
    v0: the first version in geql, registered as ``geql/Blackjack-v0``.
    """

    metadata = {"render_modes": ["ansi"], "render_fps": 4}

    def __init__(self, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(2)
        self.observation_space = spaces.Tuple(
            (spaces.Discrete(32), spaces.Discrete(11), spaces.Discrete(2))
        )
        # Hands are kept as (hard sum, holds an ace): all the rules need, and no list to grow.
        self._player_hard = 0
        self._player_ace = False
        self._player_natural = False
        self._dealer_up = 0
        self._dealer_hard = 0
        self._dealer_ace = False

    def _draw_card(self) -> int:
        """Draw one card value from the infinite deck (tests monkeypatch this to rig the deck)."""
        return _CARD_VALUES[int(self.np_random.random() * 13)]

    def _obs(self) -> Observation:
        usable = self._player_ace and self._player_hard <= 11
        total = self._player_hard + 10 if usable else self._player_hard
        return (total, self._dealer_up, int(usable))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Observation, dict[str, Any]]:
        """Deal two cards to the player and two to the dealer (one face up)."""
        super().reset(seed=seed)
        first, second = self._draw_card(), self._draw_card()
        self._player_hard = first + second
        self._player_ace = first == 1 or second == 1
        self._player_natural = self._player_ace and self._player_hard == 11
        up, hole = self._draw_card(), self._draw_card()
        self._dealer_up = up
        self._dealer_hard = up + hole
        self._dealer_ace = up == 1 or hole == 1
        return self._obs(), {}

    def step(self, action: int) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        """Hit (1) or stick (0); returns ``(obs, reward, terminated, truncated, info)``."""
        if action != 0 and action != 1:
            raise ValueError(f"action must be 0 (stick) or 1 (hit), got {action!r}")
        if self._player_natural:
            # The hand was decided when it was dealt: the action changes nothing, and says so.
            return self._obs(), self._settle(), True, False, {"action_ignored": True}
        if action == 0:
            return self._obs(), self._settle(), True, False, {}
        card = self._draw_card()
        self._player_hard += card
        if card == 1:
            self._player_ace = True
        if self._player_hard > 21:
            return self._obs(), -1.0, True, False, {}
        return self._obs(), 0.0, False, False, {}

    def _settle(self) -> float:
        """Reward when the player stands: naturals first, else the dealer plays out."""
        dealer_natural = self._dealer_ace and self._dealer_hard == 11
        if self._player_natural:
            return 0.0 if dealer_natural else 1.0
        dealer_total = _total(self._dealer_hard, self._dealer_ace)
        while dealer_total < 17:
            card = self._draw_card()
            self._dealer_hard += card
            if card == 1:
                self._dealer_ace = True
            dealer_total = _total(self._dealer_hard, self._dealer_ace)
        if dealer_total > 21:
            return 1.0
        player_total = _total(self._player_hard, self._player_ace)
        return float(player_total > dealer_total) - float(player_total < dealer_total)

    def render(self) -> str | None:
        """Return a one-line text description in ``"ansi"`` mode, else ``None``."""
        if self.render_mode != "ansi":
            return None
        total, dealer_card, usable = self._obs()
        ace = " (usable ace)" if usable else ""
        dealer = "A" if dealer_card == 1 else str(dealer_card)
        return f"player {total}{ace} | dealer shows {dealer}"


# -- exact values ---------------------------------------------------------------------------------
# One card's value and probability in the infinite deck: an ace, 2..9, and the four ten-cards.
_CARD_PROBABILITIES = tuple((value, (4 if value == 10 else 1) / 13) for value in range(1, 11))


def _dealer_final(hard: int, has_ace: bool, memo: dict) -> dict[int, float]:
    """The distribution of the dealer's final total (22 stands for any bust) from a hand."""
    key = (hard, has_ace)
    if key in memo:
        return memo[key]
    total = _total(hard, has_ace)
    if total >= 17:
        result = {min(total, 22): 1.0}
    else:
        result: dict[int, float] = {}
        for card, p in _CARD_PROBABILITIES:
            for final, q in _dealer_final(hard + card, has_ace or card == 1, memo).items():
                result[final] = result.get(final, 0.0) + p * q
    memo[key] = result
    return result


def _stick_values() -> dict[tuple[int, int], float]:
    """Expected reward of sticking on each (player total 4..21, dealer up card), no naturals."""
    memo: dict = {}
    values = {}
    for up in range(1, 11):
        outcome: dict[int, float] = {}
        for hole, p in _CARD_PROBABILITIES:
            for final, q in _dealer_final(up + hole, up == 1 or hole == 1, memo).items():
                outcome[final] = outcome.get(final, 0.0) + p * q
        for total in range(4, 22):
            values[total, up] = sum(
                q * (1.0 if final == 22 else float(total > final) - float(total < final))
                for final, q in outcome.items()
            )
    return values


def _optimal_values() -> Any:
    """A function giving ``(Q*(stick), Q*(hit))`` at ``(hard sum, holds an ace, dealer card)``."""
    stick = _stick_values()
    memo: dict[tuple[int, bool, int], tuple[float, float]] = {}

    def values(hard: int, has_ace: bool, up: int) -> tuple[float, float]:
        key = (hard, has_ace, up)
        if key not in memo:
            hit = 0.0
            for card, p in _CARD_PROBABILITIES:
                if hard + card > 21:
                    hit -= p
                else:
                    hit += p * max(values(hard + card, has_ace or card == 1, up))
            memo[key] = (stick[_total(hard, has_ace), up], hit)
        return memo[key]

    return values


def decision_regret(policy: Any) -> dict[Observation, float]:
    """Where ``policy`` loses value against the optimum, exactly, per decision.

    For each observation ``(player sum, dealer card, usable ace)`` at which ``policy`` ever
    decides: the probability that a hand reaches it under ``policy``, times what its action
    there gives up against the better action followed by optimal play (``Q*(s, a*) - Q*(s,
    policy(s))``). The observation is a Markov state of this env (a non-usable ace never becomes
    usable again), so by the performance difference lemma the values sum to
    ``policy_value("optimal") - policy_value(policy)``: the whole gap, split by decision.
    ``policy`` is a function of the observation, or ``"optimal"`` (zero at every decision).
    """
    optimal = _optimal_values()
    # The probability of reaching each (hard sum, holds an ace, dealer card) under the policy:
    # every card raises the hard sum, so one pass in increasing hard sum settles each state
    # before any state it leads to.
    reach: dict[tuple[int, bool, int], float] = {}
    for first, p1 in _CARD_PROBABILITIES:
        for second, p2 in _CARD_PROBABILITIES:
            for up, p3 in _CARD_PROBABILITIES:
                has_ace = first == 1 or second == 1
                if not (has_ace and first + second == 11):  # a natural is settled at once
                    key = (first + second, has_ace, up)
                    reach[key] = reach.get(key, 0.0) + p1 * p2 * p3
    regret: dict[Observation, float] = {}
    for hard in range(2, 22):
        for has_ace in (False, True):
            for up in range(1, 11):
                probability = reach.get((hard, has_ace, up), 0.0)
                if probability == 0.0:
                    continue
                obs = (_total(hard, has_ace), up, int(has_ace and hard <= 11))
                q = optimal(hard, has_ace, up)
                action = int(q[1] > q[0]) if policy == "optimal" else int(policy(obs))
                regret[obs] = regret.get(obs, 0.0) + probability * (max(q) - q[action])
                if action == 1:
                    for card, p in _CARD_PROBABILITIES:
                        if hard + card <= 21:
                            key = (hard + card, has_ace or card == 1, up)
                            reach[key] = reach.get(key, 0.0) + probability * p
    return regret


def policy_value(policy: Any) -> float:
    """The exact expected reward per hand of a policy, under this env's rules.

    ``policy`` maps an observation ``(player sum, dealer card, usable ace)`` to 0 (stick) or 1
    (hit), or is the string ``"optimal"``. The infinite deck makes the dealer's hole card
    independent of all the player sees, so the value is a finite sum over card draws. The optimal
    policy is worth -0.0431 per hand, always sticking -0.1829.
    """
    stick = _stick_values()
    memo: dict[tuple[int, bool, int], float] = {}

    def value(hard: int, has_ace: bool, up: int) -> float:
        key = (hard, has_ace, up)
        if key in memo:
            return memo[key]
        usable = has_ace and hard <= 11
        total = hard + 10 if usable else hard
        hit = 0.0
        for card, p in _CARD_PROBABILITIES:
            if hard + card > 21:
                hit -= p
            else:
                hit += p * value(hard + card, has_ace or card == 1, up)
        if policy == "optimal":
            result = max(stick[total, up], hit)
        else:
            result = hit if int(policy((total, up, int(usable)))) == 1 else stick[total, up]
        memo[key] = result
        return result

    expected = 0.0
    for first, p1 in _CARD_PROBABILITIES:
        for second, p2 in _CARD_PROBABILITIES:
            for up, p3 in _CARD_PROBABILITIES:
                has_ace = first == 1 or second == 1
                if has_ace and first + second == 11:  # a natural: only a dealer natural draws
                    outcome = 1.0 - (dict(_CARD_PROBABILITIES)[11 - up] if up in (1, 10) else 0)
                else:
                    outcome = value(first + second, has_ace, up)
                expected += p1 * p2 * p3 * outcome
    return expected
