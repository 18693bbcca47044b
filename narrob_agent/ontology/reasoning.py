"""``narrob kb check``: the reasoner and the integrity report.

HermiT (bundled with owlready2, run with the installed Java) classifies the saved ontology in
a World of its own, so the knowledge base in use is never changed by inferred facts. The
report says whether the ontology is consistent, lists the members the reasoner infers for
the defined classes (``JoyfulGesture`` ...), and cross-checks them against the asserted
emotions: a gesture that can express joy must be classified a JoyfulGesture.
"""

from __future__ import annotations

import io
import shutil
import time
from dataclasses import dataclass, field

from narrob_agent.ontology.schema import EMOTION_CLASSES, ONTOLOGY_IRI


@dataclass(frozen=True)
class CheckReport:
    """The outcome of :func:`check`."""

    problems: tuple[str, ...]
    consistent: bool | None            # None when the reasoner was not run
    inferred: dict = field(default_factory=dict)  # defined class -> sorted member names
    reasoner_s: float = 0.0
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return not self.problems and self.consistent is not False


def run_hermit(owl_bytes: bytes) -> tuple[bool, dict[str, list[str]], str]:
    """Classify ``owl_bytes`` with HermiT; (consistent, defined class -> members, message)."""
    import owlready2

    world = owlready2.World()
    onto = world.get_ontology(ONTOLOGY_IRI).load(fileobj=io.BytesIO(owl_bytes))
    try:
        with onto:
            owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    except owlready2.OwlReadyInconsistentOntologyError as exc:
        return False, {}, " ".join(str(exc).split())[:300] or "inconsistent"
    inferred = {}
    for cls_name in (*EMOTION_CLASSES.values(), "EmotionalGesture", "PlayableGesture"):
        cls = onto[cls_name]
        if cls is not None:
            inferred[cls_name] = sorted(i.name for i in cls.instances(world=world))
    return True, inferred, ""


def check(kb, reasoner: bool = True) -> CheckReport:
    """Integrity of ``kb``'s files and, with ``reasoner``, HermiT on its saved ontology."""
    problems = list(kb.integrity())
    notes = [f"stray recording file {p.name} (no gesture names it; safe to delete)" for p in kb.stray_files()]
    if kb.dirty:
        notes.append("the knowledge base has unsaved changes; the reasoner reads the saved file")
    if not reasoner:
        return CheckReport(tuple(problems), None, {}, 0.0, tuple(notes))
    if shutil.which("java") is None:
        problems.append("the reasoner did not run: no `java` on PATH (install a Java runtime, 11 or later)")
        return CheckReport(tuple(problems), None, {}, 0.0, tuple(notes))
    start = time.perf_counter()
    try:
        consistent, inferred, message = run_hermit(kb.owl_path.read_bytes())
    except Exception as exc:  # noqa: BLE001 - Java failures arrive as several exception kinds
        problems.append(f"the reasoner failed: {' '.join(str(exc).split())[:300]}")
        return CheckReport(tuple(problems), None, {}, time.perf_counter() - start, tuple(notes))
    seconds = time.perf_counter() - start
    if not consistent:
        problems.append(f"HermiT finds the ontology inconsistent: {message}")
        return CheckReport(tuple(problems), False, {}, seconds, tuple(notes))
    if not kb.dirty:
        for emotion, cls_name in EMOTION_CLASSES.items():
            asserted = sorted(g.name for g in kb.find(emotion=emotion))
            if asserted != inferred.get(cls_name, []):
                problems.append(f"{cls_name}: the reasoner infers {inferred.get(cls_name)}, "
                                f"the asserted emotions give {asserted}")
    return CheckReport(tuple(problems), True, inferred, seconds, tuple(notes))
