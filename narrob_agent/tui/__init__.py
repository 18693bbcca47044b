"""The Textual chat front end (``narrob chat``): a view over the agent, nothing more."""

from narrob_agent.tui.app import NarrobApp, TurnView

__all__ = ["NarrobApp", "TurnView"]
