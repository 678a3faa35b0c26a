"""TensorBoard logging of a learning run, as Stable-Baselines3 users expect.

``agent.learn(..., tensorboard_log=DIR)``, ``geql train --tensorboard DIR`` and ``geql run
--tensorboard DIR`` write, after every episode, scalars in TensorBoard's event format, with the
env steps so far as the step (SB3's x-axis, so both sit in one TensorBoard):

- ``rollout/ep_return`` and ``rollout/ep_length``: the episode's return and length;
- ``train/<name>`` for what the agent reports (``Agent.training_scalars``): ``epsilon`` (the
  exploration rate), ``step_size`` (the approximator's alpha_t), ``trees`` (how many small trees
  the model reads), the booster's ``target_refreshes`` under a frozen target (the Bellman
  backups so far, which bound how many steps ahead its values see), RMax's ``known_pairs``.

Every run writes into a folder of its own, never into an existing one: ``learn`` takes the next
free ``DIR/<name>_<k>`` as SB3 does, an experiment trial ``DIR/<config>/trial-<n>`` (or
``trial-<n>_<k>`` when an interrupted attempt left one), so a crash can cut a log short but never
damages an earlier one. The events are streamed (TensorBoard reads them while the run goes on),
so this is the one kind of file geql writes without the atomic writer.

The event file writer is TensorBoard's own (``pip install 'geql[tensorboard]'``); a missing
package is a ``ConfigError`` before any learning starts.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

from geql.errors import ConfigError

MISSING = "TensorBoard logging needs the tensorboard package: pip install 'geql[tensorboard]'"


def _writer_parts() -> tuple[Any, Any, Any]:
    try:
        from tensorboard.compat.proto import event_pb2, summary_pb2
        from tensorboard.summary.writer.event_file_writer import EventFileWriter
    except ImportError as error:
        raise ConfigError(MISSING) from error
    return EventFileWriter, event_pb2, summary_pb2


def check_available() -> None:
    """A ``ConfigError`` now if TensorBoard logging could not run later."""
    _writer_parts()


def check_log_root(root: str | os.PathLike[str], what: str = "--tensorboard") -> Path:
    """``root`` if run folders can be made under it, else a one-line ConfigError.

    Checks the package too; called before any work starts.
    """
    check_available()
    if os.fspath(root) == "":
        raise ConfigError(f"{what} needs a folder name, got an empty one")
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise ConfigError(f"{what} {root} is a file, not a folder")
    existing = root
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():  # afile/sub: the folder cannot be made under a file
        raise ConfigError(f"cannot make {what} {root}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"cannot write TensorBoard logs under {root}: permission denied")
    return root


def fresh_folder(root: str | os.PathLike[str], name: str, first: int | None = 1) -> Path:
    """``root/name_<k>`` for the first free ``k >= first`` (``first=None``: try ``name`` first)."""
    root = Path(root)
    if first is None:
        if not (root / name).exists():
            return root / name
        first = 2
    k = first
    while (root / f"{name}_{k}").exists():
        k += 1
    return root / f"{name}_{k}"


class TensorBoardLog:
    """Scalars per episode into one new run folder (see the module docstring)."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        writer_cls, self._event_pb2, self._summary_pb2 = _writer_parts()
        self.folder = Path(folder)
        try:
            self.folder.mkdir(parents=True, exist_ok=False)
        except FileExistsError as error:
            raise ConfigError(f"TensorBoard run folder {self.folder} exists already") from error
        except OSError as error:
            raise ConfigError(f"cannot create TensorBoard folder {self.folder}: {error}") from error
        self._writer = writer_cls(str(self.folder))
        self.steps = 0

    def scalars(self, values: dict[str, float], step: int) -> None:
        """Write ``tag -> value`` at ``step``."""
        summary = self._summary_pb2.Summary(
            value=[
                self._summary_pb2.Summary.Value(tag=tag, simple_value=float(value))
                for tag, value in values.items()
            ]
        )
        self._writer.add_event(
            self._event_pb2.Event(wall_time=time.time(), step=int(step), summary=summary)
        )

    def episode(self, episode_return: float, length: int, training: dict[str, float]) -> None:
        """Log one finished episode: its return and length, then what the agent reported."""
        self.steps += int(length)
        values = {"rollout/ep_return": episode_return, "rollout/ep_length": float(length)}
        values |= {f"train/{name}": value for name, value in training.items()}
        self.scalars(values, self.steps)

    def close(self) -> None:
        """Flush and close the event file."""
        self._writer.close()
