"""The Layer-5 plugin API under the import path plugins were first written against: the names
of :mod:`zenfleet_agent.user_layers.contract`, re-exported (docs/layers.md)."""

from zenfleet_agent.user_layers.contract import *  # noqa: F403
from zenfleet_agent.user_layers.contract import __all__ as __all__  # noqa: PLC0414 - re-exported
