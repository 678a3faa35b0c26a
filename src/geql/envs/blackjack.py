"""Blackjack exactly as Example 5.1 of Sutton and Barto, *Reinforcement Learning: An Introduction*.

The player plays one hand against a dealer; cards come from an infinite deck (drawn with
replacement), so each draw is an ace (value 1) with probability 1/13, each of 2..9 with probability
1/13 and a ten-valued card (10, jack, queen, king) with probability 4/13. An ace counts as 11
("usable") whenever that does not take the hand over 21.

Observation space
    ``Tuple(Discrete(32), Discrete(11), Discrete(2))``: the player's current sum (4..21 while
    playing, up to 31 after a bust), the dealer's face-up card (1..10, 1 is an ace) and whether the
    player holds a usable ace (0 or 1). These are the spaces of gymnasium's ``Blackjack-v1``, so
    the two can be swapped. Observations are plain ``(int, int, int)`` tuples.

Action space
    ``Discrete(2)``: 0 = stick, 1 = hit.

Rewards
    0 for a hit that does not bust; -1 for a bust. On sticking the dealer draws until the dealer's
    sum is 17 or more (a soft 17 sticks) and the result is +1 win, 0 draw, -1 loss; a dealer bust is
    a win. A natural (ace plus ten-valued card as the first two cards) wins +1 unless the dealer
    also has a natural, which is a draw (0). These are gymnasium's ``sab=True`` rules.

Starting state
    The player gets two cards, then the dealer gets a face-up and a face-down card (the order in
    which ``_draw_card`` is called; tests rig it).

Episode end
    Termination only: the player sticks or busts. A natural is settled by the player's first action
    whatever it is, because in Sutton and Barto the game is decided the moment a natural is dealt
    (gymnasium, unable to end an episode at reset, lets the player hit on it instead; under any
    policy that sticks on 21 the two environments agree). There is no truncation.

Rendering
    ``render_mode=None`` or ``"ansi"`` (a one-line text description).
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
    """Sutton and Barto's Blackjack (Example 5.1); see the module docstring for the full rules.

    Parameters
    ----------
    render_mode : {None, "ansi"}
        ``"ansi"`` makes :meth:`render` return a text line describing the table.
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
        if action == 0 or self._player_natural:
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
