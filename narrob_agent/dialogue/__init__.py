"""The S-AIML dialogue engine: the dialect's compiler, the interpreter built on python-aiml,
many sessions with event logs, typed actions, and scripted dialogue tests."""

from narrob_agent.dialogue.actions import (ACTIONS, Action, DiscardRecording, ExpressEmotion,
                                           LabelLastRecording, PerformGesture, PlayBack,
                                           StartNarration, StartRecording, StopNarration,
                                           StopRecording)
from narrob_agent.dialogue.engine import DialogueEngine, TurnResult, default_aiml_dir
from narrob_agent.dialogue.events import SessionStore
from narrob_agent.dialogue.queries import QUERIES, KBQueries
from narrob_agent.dialogue.saiml import CompiledKB, compile_dir, compile_text

__all__ = ["ACTIONS", "Action", "DiscardRecording", "ExpressEmotion", "LabelLastRecording",
           "PerformGesture", "PlayBack", "StartNarration", "StartRecording", "StopNarration",
           "StopRecording", "DialogueEngine", "TurnResult", "default_aiml_dir", "SessionStore",
           "QUERIES", "KBQueries", "CompiledKB", "compile_dir", "compile_text"]
