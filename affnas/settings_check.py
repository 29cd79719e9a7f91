"""The settings a server or worker command runs on, checked: a bad variable, or the simulated trainer not allowed,
is a one-line :class:`~affnas.errors.CommandError` (exit status 2) before anything starts."""

from __future__ import annotations

from typing import TYPE_CHECKING

from affnas.errors import CommandError

if TYPE_CHECKING:
    from core.settings import Settings


def checked_settings() -> Settings:
    """The process's settings; a :class:`CommandError` naming each bad ``AFFNAS_`` variable, and refusing
    ``AFFNAS_TRAINER=simulated`` unless ``AFFNAS_ALLOW_SIMULATED=true``."""
    from pydantic import ValidationError

    from core.settings import get_settings, simulated_refusal

    try:
        settings = get_settings()
    except ValidationError as exc:
        raise CommandError("; ".join(
            f"AFFNAS_{'_'.join(str(part) for part in error['loc']).upper()}: {error['msg']} "
            f"(got {error.get('input')!r})" for error in exc.errors())) from None
    refusal = simulated_refusal(settings)
    if refusal is not None:
        raise CommandError(refusal)
    return settings
