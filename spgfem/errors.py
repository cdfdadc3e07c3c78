"""Exceptions that the CLI turns into exit code 2 and one line naming the problem."""
from __future__ import annotations


class UserError(ValueError):
    """Bad input: a case file, card, mesh or option the user can fix. One-line message."""


class CaseError(UserError):
    """A case file field is unknown, missing or out of range."""


class ModelError(UserError):
    """The model (nodes, parts, cells, sets) is inconsistent."""


class SimulationError(RuntimeError):
    """A run failed (non-finite state, singular operator); the last good state was saved."""

    def __init__(self, message: str, *, step: int | None = None, entity: str | None = None,
                 index: int | None = None, quantity: str | None = None, saved: str | None = None):
        parts = [message]
        if step is not None:
            parts.append(f"step {step}")
        if entity is not None and index is not None:
            parts.append(f"{entity} {index}")
        if quantity is not None:
            parts.append(f"quantity {quantity}")
        if saved is not None:
            parts.append(f"last good state saved to {saved}")
        super().__init__("; ".join(parts))
        self.step, self.entity, self.index, self.quantity, self.saved = step, entity, index, quantity, saved
