"""A gait command on its way through the bridge: where it is (queued, being defined,
started, running), its progress, and the chunks it runs in.

The legacy firmware cannot interrupt a ``start``: a command runs as consecutive starts of
``chunk_cycles`` cycles (the stop granularity). A sequence (``GaitCommand.sequence``) runs
as consecutive stored gaits, each run once (see :mod:`agents.actuator.sequence`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

from agents.actuator.sequence import chunk_sequence
from common.messages import GaitCommand

__all__ = ["Job"]


@dataclass
class Job:
    """One gait command on its way through the bridge: queued, defined, run in chunks."""

    gait: str
    states: list[int]
    cycles: int
    command_id: int
    state_duration: float
    phase: str = "queued"  # queued, define, start, running
    slot: object = None
    done_cycles: int = 0
    index: int = -1
    state: int = 0
    wire_id: int = 0  # v1: id of the outstanding def/run
    run_id: int = 0
    chunk: int = 0  # legacy: cycles of the running chunk
    chunk_base: int = 0  # legacy: cycles completed before the running chunk
    deadline: float = 0.0
    accepted: bool = False
    stop_reason: str = ""
    stop_cause: str = ""  # GaitStatus.stop_cause of its "stopped" status
    submitted: float = field(default_factory=time.monotonic)
    # A sequence (GaitCommand.sequence): the whole of it, its chunks (each run once, see
    # agents/actuator/sequence.py), the running chunk's number and its first position.
    sequence: list[int] | None = None
    chunks: list[list[int]] = field(default_factory=list)
    chunk_no: int = 0
    seq_base: int = 0

    @property
    def slot_name(self) -> str:
        """The name the slot map knows: every sequence alternates the same two slots."""
        return self.gait if self.sequence is None else f"~sequence{self.chunk_no % 2}"

    @property
    def position(self) -> int:
        """Position in the command's states of the running state (-1: none yet)."""
        return self.seq_base + self.index if self.index >= 0 else -1

    @classmethod
    def of_command(cls, cmd: GaitCommand) -> Job:
        """The job of ``cmd`` (its ``command_id``, else its ``seq``)."""
        cid = cmd.command_id if cmd.command_id >= 0 else max(cmd.seq, 0)
        job = cls(cmd.gait, list(cmd.states), cmd.cycles, cid, cmd.state_duration)
        if cmd.sequence:
            job.sequence = list(cmd.states)
        return job

    def split_sequence(self, fits: Callable[[list[int]], bool]) -> None:
        """Cut the sequence into chunks that ``fits`` one slot; the first becomes the
        states to define (raises ValueError when a state alone does not fit)."""
        self.chunks = chunk_sequence(self.sequence, fits)
        self.states = self.chunks[0]

    @property
    def last_chunk(self) -> bool:
        """Whether the running chunk of a sequence is its last."""
        return self.chunk_no + 1 >= len(self.chunks)

    def next_chunk(self) -> None:
        """Move on to the sequence's next chunk (its states become the ones to define)."""
        self.seq_base += len(self.states)
        self.chunk_no += 1
        self.states = self.chunks[self.chunk_no]
        self.index = -1

    def start_legacy_chunk(self, chunk_cycles: int) -> None:
        """The next ``start`` runs ``chunk_cycles`` cycles, or what is left of the command."""
        self.chunk = min(chunk_cycles, self.cycles - self.done_cycles)
        self.chunk_base = self.done_cycles
