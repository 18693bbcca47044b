"""The S-AIML dialogue engine: the dialect's compiler, the interpreter built on python-aiml,
the understanding layer in front of it (normalisation, names, discourse memory, intents,
answers from the stories), many sessions with event logs, typed actions, and scripted
dialogue tests."""

from narrob_agent.dialogue.actions import (
                                           ACTIONS,
                                           Action,
                                           DiscardRecording,
                                           ExpressEmotion,
                                           LabelLastRecording,
                                           PerformGesture,
                                           PlayBack,
                                           StartNarration,
                                           StartRecording,
                                           StopNarration,
                                           StopRecording,
)
from narrob_agent.dialogue.engine import DialogueEngine, TurnResult, default_aiml_dir
from narrob_agent.dialogue.events import Busy, SessionStore
from narrob_agent.dialogue.queries import QUERIES, KBQueries
from narrob_agent.dialogue.saiml import CompiledKB, compile_dir, compile_text
from narrob_agent.dialogue.understanding import Understanding

__all__ = [
                                           "ACTIONS",
                                           "QUERIES",
                                           "Action",
                                           "Busy",
                                           "CompiledKB",
                                           "DialogueEngine",
                                           "DiscardRecording",
                                           "ExpressEmotion",
                                           "KBQueries",
                                           "LabelLastRecording",
                                           "PerformGesture",
                                           "PlayBack",
                                           "SessionStore",
                                           "StartNarration",
                                           "StartRecording",
                                           "StopNarration",
                                           "StopRecording",
                                           "TurnResult",
                                           "Understanding",
                                           "compile_dir",
                                           "compile_text",
                                           "default_aiml_dir",
]
