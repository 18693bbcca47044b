"""The gesture ontology: the gesture library (gestures, recordings, labels, lemmas, emotions)
and the story domain, behind one :class:`KnowledgeBase` interface.

>>> from narrob_agent.ontology import open_kb
>>> kb = open_kb()                      # the per-user copy of the built-in knowledge base
>>> [g.name for g in kb.find(lemma="cry")]
['CryGesture']

Nothing outside this package imports owlready2 or rdflib.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from narrob_agent._lazy import lazy_exports

if TYPE_CHECKING:
    from narrob_agent.ontology.kb import Agreement, KnowledgeBase, open_kb
    from narrob_agent.ontology.stories import find_story, match_story
    from narrob_agent.ontology.types import (CONCEPT_KINDS, EMOTIONS, GESTURE_TYPES, Concept, GestureInfo,
                                             LabelInfo)

#: Where each public name lives. The modules load on first use: a command that never opens
#: a knowledge base (``narrob map``, ``--help``) does not pay for owlready2 at start-up.
_HOME = {
    "Agreement": "kb", "KnowledgeBase": "kb", "open_kb": "kb", "find_story": "stories", "match_story": "stories",
    "CONCEPT_KINDS": "types", "EMOTIONS": "types", "GESTURE_TYPES": "types", "Concept": "types",
    "GestureInfo": "types", "LabelInfo": "types",
}


__getattr__, __dir__ = lazy_exports(__name__, _HOME)


__all__ = ["open_kb", "find_story", "match_story", "KnowledgeBase", "GestureInfo", "LabelInfo", "Concept", "Agreement",
           "GESTURE_TYPES", "EMOTIONS", "CONCEPT_KINDS"]
