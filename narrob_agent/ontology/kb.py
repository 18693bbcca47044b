"""The knowledge base: the gesture library and the story domain behind one interface.

:class:`KnowledgeBase` wraps one KB folder (see :mod:`narrob_agent.ontology.storage`): an
owlready2 World of its own (owlready2's quadstore is per process and a World per KB keeps two
KBs apart), the recordings folder beside the ontology, and the named SPARQL queries of
:mod:`narrob_agent.ontology.queries`. The parts live in their own modules: loading and writing
(:mod:`.persistence`), SPARQL rows (:mod:`.rows`), entity look-ups (:mod:`.entities`), what a
recording must be (:mod:`.recordings`), the story domain (:mod:`.concepts`) and error messages
(:mod:`.owl_errors`); this class holds the gestures and their labels and keeps the parts in step.

Changes stay in memory until :meth:`save`, which takes the write lock (waiting up to
``lock_timeout_s`` for another writer), writes the new recordings, then replaces the ontology
file atomically. Every change is also kept as a step of a journal: when another process saved
the knowledge base since it was opened, the save reloads the file and replays the journal on
it (so two people labelling at once both keep their work); a step that no longer applies (the
gesture was removed meanwhile) refuses the save with one line and changes nothing on disk.

Nothing outside ``narrob_agent.ontology`` imports owlready2 or rdflib: callers get the frozen
values of :mod:`narrob_agent.ontology.types`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from narrob_agent.errors import NarrobError
from narrob_agent.ontology import names as _names
from narrob_agent.ontology import persistence, recordings, storage
from narrob_agent.ontology.concepts import StoryDomain
from narrob_agent.ontology.entities import CLASS_TYPES, Entities
from narrob_agent.ontology.lemmas import check_synset, lemma_and_sense
from narrob_agent.ontology.owl_errors import os_error
from narrob_agent.ontology.queries import NAMED
from narrob_agent.ontology.rows import MAX_QUERY_ROWS, MAX_QUERY_SECONDS, Rows
from narrob_agent.ontology.schema import build_schema
from narrob_agent.ontology.types import EMOTIONS, GESTURE_TYPES, Concept, GestureInfo, LabelInfo

__all__ = ["KnowledgeBase", "Agreement", "open_kb"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Agreement:
    """How many evaluators gave a gesture labels with one lemma."""

    lemma: str
    evaluators: tuple[str, ...]
    share: float  # evaluators who agree / all evaluators of the gesture


def _to_ms(when: datetime) -> datetime:
    # owlready2 writes xsd:dateTime to the millisecond: keep no more, so a reload is exact.
    return when.replace(microsecond=when.microsecond // 1000 * 1000)


def _now() -> datetime:
    return _to_ms(datetime.now(UTC).replace(tzinfo=None))


def _digest(*parts: str) -> str:
    return hashlib.sha1("\x00".join(parts).encode("utf-8")).hexdigest()[:16]


#: One change, as the public call that made it: (method name, positional, keyword arguments).
_Step = tuple[str, tuple[Any, ...], dict[str, Any]]


class KnowledgeBase:
    """One knowledge base folder, loaded into memory.

    Use :func:`open_kb`; ``KnowledgeBase(folder)`` opens a folder that already holds
    ``narrob.owl``. ``KnowledgeBase.create(folder)`` makes an empty one (vocabulary only).
    """

    def __init__(self, folder: str | os.PathLike[str], *, lock_timeout_s: float = storage.LOCK_TIMEOUT_S):
        self.folder = Path(folder)
        self.owl_path = self.folder / storage.OWL_NAME
        self.recordings_dir = self.folder / storage.RECORDINGS
        self.lock_timeout_s = lock_timeout_s
        self.loaded_from_cache = False
        self._journal: list[_Step] = []
        self._replaying = False
        self._dirty = False
        if self.owl_path.exists():
            self._use(persistence.load(self.folder, self.owl_path))
        else:
            world, onto = persistence.new_world()
            self._use(persistence.Loaded(world, onto, False, None))

    def _use(self, loaded: persistence.Loaded) -> None:
        """Work on ``loaded`` from now on; every cache of the previous World goes."""
        self._world = loaded.world
        self._onto = loaded.onto
        self._signature = loaded.signature
        self.loaded_from_cache = loaded.from_cache
        self._rows = Rows(self._world)
        self._entities = Entities(self._onto, self.owl_path)
        self._stories = StoryDomain(self._world, self._entities, self._rows, self.folder)
        self._info: dict[str, GestureInfo] = {}
        self._pending: dict[str, bytes] = {}   # recording file name -> bytes to write on save
        self._doomed: set[str] = set()         # recording files to delete after the next save
        self._files: set[str] | None = None    # recording file names the ontology uses
        self._labels: list[LabelInfo] | None = None
        self._all_infos = False                # True once every gesture's info is in _info

    # ------------------------------------------------------------------ opening and saving

    @classmethod
    def create(cls, folder: str | os.PathLike[str]) -> KnowledgeBase:
        """A new, empty knowledge base in ``folder`` (vocabulary and emotions only; unsaved)."""
        folder = Path(folder)
        if (folder / storage.OWL_NAME).exists():
            raise NarrobError(f"{folder / storage.OWL_NAME} exists already")
        kb = cls(folder)
        build_schema(kb._onto)
        kb._dirty = True
        return kb

    @property
    def dirty(self) -> bool:
        """True when there are changes :meth:`save` has not written yet."""
        return self._dirty

    def save(self) -> None:
        """Write the knowledge base: locked, recordings first, then the ontology atomically.

        When another process saved meanwhile, its file is loaded and this knowledge base's
        changes are made again on it before writing (see the module's docstring).
        """
        try:
            with storage.locked(self.folder, self.lock_timeout_s):
                if storage.signature(self.owl_path) != self._signature:
                    self._merge()
                self._signature = persistence.write(self.folder, self._world, self._onto,
                                                    self._pending, self._doomed)
        except OSError as exc:  # the lock file of a read-only folder
            raise os_error(exc, "cannot save the knowledge base", self.folder) from None
        self._pending.clear()
        self._doomed.clear()
        self._journal.clear()
        self._dirty = False

    def _merge(self) -> None:
        """Load the file another process saved and replay this knowledge base's changes on it."""
        if self._signature is None:
            raise NarrobError(f"{self.owl_path} was created by another process meanwhile; "
                              f"open it and repeat the change")
        before = (self._world, self._onto, self._signature, self.loaded_from_cache, self._rows,
                  self._entities, self._stories, self._info, self._pending, self._doomed,
                  self._files, self._labels, self._all_infos)
        journal = list(self._journal)
        self._use(persistence.load(self.folder, self.owl_path))
        self._replaying = True
        try:
            for method, args, kwargs in journal:
                getattr(self, method)(*args, **kwargs)
        except NarrobError as exc:
            (self._world, self._onto, self._signature, self.loaded_from_cache, self._rows,
             self._entities, self._stories, self._info, self._pending, self._doomed,
             self._files, self._labels, self._all_infos) = before
            raise NarrobError(f"{self.owl_path} was changed by another process and this change "
                              f"no longer applies to it ({exc}); nothing was saved") from None
        finally:
            self._replaying = False
        self._journal = journal
        log.info("merged %d change(s) with another process's save of %s", len(journal), self.owl_path)

    def _step(self, method: str, *args: Any, **kwargs: Any) -> None:
        """Keep a change for :meth:`_merge` (not while replaying one)."""
        self._dirty = True
        if not self._replaying:
            self._journal.append((method, args, kwargs))

    # ------------------------------------------------------------------ queries

    def run_query(self, name: str, **params: Any) -> list[tuple[Any, ...]]:
        """Run the named query ``name`` with its parameters bound (never pasted into the text).

        Entities in the result come back as their names. See ``queries.NAMED`` for the names.
        """
        if name not in NAMED:
            raise NarrobError(f"no query named {name!r}; known: {', '.join(sorted(NAMED))}")
        wanted, _body = NAMED[name]
        if set(params) != set(wanted):
            raise NarrobError(f"query {name} takes {', '.join(wanted) or 'no parameters'}; "
                              f"got {', '.join(sorted(params)) or 'none'}")
        values = []
        for key in wanted:
            value = params[key]
            if key == "type_class":
                value = self._entities.type_class(value)
            elif key == "kind_class":
                value = self._entities.kind_class(value)
            elif key == "emotion":
                value = self._entities.emotion(value)
            elif key in ("story", "concept"):
                value = self._entities.concept(value)
            elif not isinstance(value, str):
                raise NarrobError(f"query {name}: {key} must be text")
            values.append(value)
        return self._rows.names(name, values)

    def sparql(self, query: str, *, max_rows: int = MAX_QUERY_ROWS,
               timeout_s: float = MAX_QUERY_SECONDS) -> list[tuple[Any, ...]]:
        """Run a user's read-only SELECT query (``narrob:`` and the usual prefixes known).

        More than ``max_rows`` rows, or a query running longer than ``timeout_s``, is a
        NarrobError, as is any error of the query (one line)."""
        return self._rows.user_query(query, max_rows=max_rows, timeout_s=timeout_s)

    # ------------------------------------------------------------------ gestures

    @staticmethod
    def _assemble(name: str, types: set[str], labels: list[tuple[Any, ...]], emotions: set[str],
                  recording: tuple[Any, Any, Any] | None) -> GestureInfo:
        """A GestureInfo from its parts; ``labels`` as (created, order, text, lemma, synset)."""
        texts: list[str] = []
        lemmas: list[str] = []
        synsets: list[str] = []
        for _created, _order, text, lemma, synset in sorted(labels, key=lambda x: (x[0], x[1])):
            if text not in texts:
                texts.append(text)
            if lemma is not None and lemma not in lemmas:
                lemmas.append(lemma)
            if synset and synset not in synsets:
                synsets.append(synset)
        file_name, duration, frames = recording if recording else (None, 0.0, 0)
        return GestureInfo(
            name=name, types=tuple(t for t in GESTURE_TYPES if t in types), labels=tuple(texts),
            lemmas=tuple(lemmas), synsets=tuple(synsets), emotions=tuple(e for e in EMOTIONS if e in emotions),
            recording=file_name, duration_s=float(duration or 0.0), frame_count=int(frames or 0))

    def _make_info(self, g: Any) -> GestureInfo:
        types = {CLASS_TYPES[c.name] for c in g.is_a if getattr(c, "name", None) in CLASS_TYPES}
        labels = []
        for lab in g.hasLabel:
            lem = lab.hasLemma
            labels.append((lab.createdAt or datetime.min, lab.storid, lab.labelText,
                           lem.lemmaText if lem is not None else None, lem.synsetId if lem is not None else None))
        emotions = {e.name for e in g.canExpress}
        rec = g.hasRecording
        recording = (rec.fileName, rec.durationSeconds, rec.frameCount) if rec is not None else None
        return self._assemble(g.name, types, labels, emotions, recording)

    def _build_all_infos(self) -> None:
        """Every gesture's info from four queries (far faster than one gesture at a time)."""
        parts: dict[str, dict[str, Any]] = {}

        def part(name: str) -> dict[str, Any]:
            return parts.setdefault(name, {"types": set(), "labels": [], "emotions": set(), "rec": None})

        names = {g for (g,) in self._rows.names("gestures")}
        for g in names:
            part(g)
        for g, cls in self._rows.names("gesture_classes"):
            if cls in CLASS_TYPES:
                part(g)["types"].add(CLASS_TYPES[cls])
        for order, (g, text, lemma, synset, _who, created, _label) in enumerate(self._rows.names("labels")):
            part(g)["labels"].append((created, order, text, lemma, synset))
        for g, emotion in self._rows.names("gesture_emotions"):
            part(g)["emotions"].add(emotion)
        for g, file_name, duration, frames in self._rows.names("gesture_recordings"):
            part(g)["rec"] = (file_name, duration, frames)
        self._info = {name: self._assemble(name, p["types"], p["labels"], p["emotions"], p["rec"])
                      for name, p in parts.items() if name in names}
        self._all_infos = True

    def _infos(self, names: Iterable[str]) -> list[GestureInfo]:
        names = list(names)
        if not self._all_infos and len(names) > 32:
            self._build_all_infos()
        out = []
        for name in names:
            info = self._info.get(name)
            if info is None:
                info = self._info[name] = self._make_info(self._onto[name])
            out.append(info)
        return sorted(out, key=lambda i: i.name)

    def _info_of(self, g: Any) -> GestureInfo:
        info = self._info.get(g.name)
        if info is None:
            info = self._info[g.name] = self._make_info(g)
        return info

    def _changed(self, *names: str) -> None:
        self._dirty = True
        self._labels = None
        for name in names:
            self._info.pop(name, None)

    def gesture(self, name: str) -> GestureInfo:
        """The gesture called ``name``; NarrobError naming it when unknown."""
        return self._info_of(self._entities.gesture(name))

    def gestures(self) -> list[GestureInfo]:
        """Every gesture, by name."""
        return self._infos(row[0] for row in self._rows.names("gestures"))

    def __len__(self) -> int:
        return len(self._rows.names("gestures"))

    def labels(self) -> list[LabelInfo]:
        """Every label of every gesture with its lemma and sense (the story annotator's input).

        Kept until a label changes, so the annotator may ask for it per story.
        """
        if self._labels is None:
            out = [LabelInfo(gesture=g, text=text, lemma=lemma, synset=synset or None,
                             evaluator=evaluator, created=created)
                   for g, text, lemma, synset, evaluator, created, _l in self._rows.names("labels")]
            self._labels = sorted(out, key=lambda x: (x.gesture, x.created, x.text, x.evaluator))
        return list(self._labels)

    def find(self, *, label: str | None = None, lemma: str | None = None, synset: str | None = None,
             type: str | None = None, emotion: str | None = None) -> list[GestureInfo]:
        """Gestures matching every criterion given (label text, lemma, synset id, type, emotion).

        Label and lemma compare case-insensitively and with white space made single; with no
        criterion, every gesture.
        """
        criteria: list[tuple[str, list[Any]]] = []
        if label is not None:
            criteria.append(("gestures_by_label", [" ".join(str(label).split()).lower()]))
        if lemma is not None:
            criteria.append(("gestures_by_lemma", [" ".join(str(lemma).split()).lower()]))
        if synset is not None:
            criteria.append(("gestures_by_synset", [str(synset).strip()]))
        if type is not None:
            criteria.append(("gestures_by_type", [self._entities.type_class(type)]))
        if emotion is not None:
            criteria.append(("gestures_by_emotion", [self._entities.emotion(emotion)]))
        if not criteria:
            return self.gestures()
        found: set[str] | None = None
        for query, params in criteria:
            hits = {row[0] for row in self._rows.names(query, params)}
            found = hits if found is None else found & hits
            if not found:
                return []
        return self._infos(found or ())

    def agreement(self, name: str) -> list[Agreement]:
        """For gesture ``name``: each lemma its evaluators gave, with who agrees and their share."""
        g = self._entities.gesture(name)
        by_lemma: dict[str, set[str]] = {}
        everyone: set[str] = set()
        for lab in g.hasLabel:
            everyone.add(lab.evaluator)
            key = lab.hasLemma.lemmaText if lab.hasLemma is not None else lab.labelText
            by_lemma.setdefault(key, set()).add(lab.evaluator)
        total = max(len(everyone), 1)
        out = [Agreement(lemma=k, evaluators=tuple(sorted(v)), share=len(v) / total) for k, v in by_lemma.items()]
        return sorted(out, key=lambda a: (-a.share, a.lemma))

    # ------------------------------------------------------------------ changes

    def _recording_taken(self, file_name: str) -> bool:
        if self._files is None:  # the names in the ontology, read once and kept up to date
            self._files = {row[1] for row in self._rows.names("recording_files")}
        if file_name in self._pending or file_name in self._files:
            return True
        return file_name not in self._doomed and (self.recordings_dir / file_name).exists()

    def add_gesture(self, recording: Any, *, label: str | None = None, type: str | Sequence[str] | None = None,
                    evaluator: str = "user", name: str | None = None, emotions: Iterable[str] = (),
                    synset: str | None = None, created: datetime | None = None,
                    description: str | None = None) -> GestureInfo:
        """Add a recording (a path to a recording JSON file or a ``Recording``) as a new gesture.

        The recording is kept under a file name derived safely from the label (or the name);
        ``type`` is one of ``GESTURE_TYPES`` or several; ``label`` is given by ``evaluator``
        (see :meth:`add_label`). Returns the new gesture. Unsaved until :meth:`save`.
        """
        from narrob_agent.gestures.records import recording_to_json

        rec = recordings.coerce(recording)
        clean = _names.clean_label(label) if label is not None else None
        types = [type] if isinstance(type, str) else list(type or ())
        type_classes = [self._entities.type_class(t) for t in types]
        emotions = list(emotions)
        emotion_entities = [self._entities.emotion(e) for e in emotions]
        when = _to_ms(created) if created is not None else _now()
        asked_name = name
        if name is None:
            from_file = Path(recording).stem if not hasattr(recording, "frames") else ""
            stem = _names.gesture_name_from(clean or from_file)
            name = stem
            n = 2
            while self._entities.taken(name):
                name = f"{stem}{n}"
                n += 1
        else:
            _names.check_name(name)
            if self._entities.taken(name):
                raise NarrobError(f"the knowledge base already has an entity named {name!r}")
        data = recording_to_json(rec).encode("utf-8")
        checksum = hashlib.sha256(data).hexdigest()
        file_name = _names.unique(_names.slug(clean or name.lower()), self._recording_taken, ".json")
        _names.recording_path(self.recordings_dir, file_name)  # refuses anything unsafe
        onto = self._onto
        with onto:
            g = onto.Gesture(name)
            for cls in type_classes:
                if cls not in g.is_a:
                    g.is_a.append(cls)
            r = onto.Recording(f"Recording_{checksum[:16]}_{_digest(name, file_name)[:6]}")
            r.fileName = file_name
            r.sha256 = checksum
            r.durationSeconds = float(rec.duration_s)
            r.frameCount = int(rec.frame_count)
            r.source = rec.source or ""
            r.mirrored = bool(rec.mirror)
            r.label = [f"recording {file_name}"]
            g.hasRecording = r
            for emo in dict.fromkeys(emotion_entities):  # one by one: keeps the file's order stable
                g.canExpress.append(emo)
            g.label = [clean or name]
            if description:
                g.comment = [_names.clean_text(description, "description", 500)]
        self._pending[file_name] = data
        self._doomed.discard(file_name)
        if self._files is not None:
            self._files.add(file_name)
        self._changed(name)
        if clean is not None:
            self._add_label(name, clean, evaluator=evaluator, synset=synset, created=when)
        # The checked recording itself, not its path: a replay must not read the file again.
        self._step("add_gesture", rec, label=label, type=types, evaluator=evaluator,
                   # a name derived from the label is derived again (another may have taken it)
                   name=asked_name if clean is not None else name,
                   emotions=emotions, synset=synset, created=when, description=description)
        return self.gesture(name)

    def _lemma_entity(self, lemma: str, synset: str | None) -> Any:
        if synset:
            rows = self._rows.entities("lemma_individual", [lemma, synset])
        else:
            rows = self._rows.entities("lemma_individual_no_sense", [lemma])
        if rows:
            return rows[0][0]
        with self._onto:
            m = self._onto.Lemma(f"Lemma_{_digest(lemma, synset or '')}")
            m.lemmaText = lemma
            if synset:
                m.synsetId = synset
            m.label = [f"{lemma} ({synset})" if synset else lemma]
        return m

    def add_label(self, name: str, text: str, *, evaluator: str = "user", synset: str | None = None,
                  created: datetime | None = None) -> LabelInfo:
        """Give gesture ``name`` the meaning ``text`` from ``evaluator``.

        The lemma and most frequent WordNet sense are found automatically (see
        :mod:`narrob_agent.ontology.lemmas`) unless ``synset`` pins the sense. Labels of other
        evaluators are kept beside it (see :meth:`agreement`); the same evaluator giving the
        same text again changes nothing.
        """
        when = _to_ms(created) if created is not None else _now()
        info = self._add_label(name, text, evaluator=evaluator, synset=synset, created=when)
        self._step("add_label", name, text, evaluator=evaluator, synset=synset, created=when)
        return info

    def _add_label(self, name: str, text: str, *, evaluator: str, synset: str | None,
                   created: datetime) -> LabelInfo:
        g = self._entities.gesture(name)
        clean = _names.clean_label(text)
        who = _names.clean_evaluator(evaluator)
        for lab in g.hasLabel:
            if lab.labelText == clean and lab.evaluator == who:
                return self._label_info(g, lab)
        lemma, sense = lemma_and_sense(clean)
        if synset is not None:
            sense = check_synset(synset)
        with self._onto:
            lab = self._onto.Label(f"Label_{_digest(g.name, clean, who, created.isoformat())}")
            lab.labelText = clean
            lab.evaluator = who
            lab.createdAt = created
            lab.hasLemma = self._lemma_entity(lemma, sense)
            lab.label = [clean]
            g.hasLabel.append(lab)
        self._changed(g.name)
        return self._label_info(g, lab)

    def remove_label(self, name: str, text: str) -> list[LabelInfo]:
        """Take label ``text`` (every evaluator's) off gesture ``name``; returns what went.

        The last label of a gesture stays (a gesture without one is never used): remove the
        gesture instead."""
        from owlready2 import destroy_entity

        g = self._entities.gesture(name)
        clean = _names.clean_label(text)
        gone = [lab for lab in g.hasLabel if lab.labelText == clean]
        if not gone:
            raise NarrobError(f"gesture {g.name} has no label {clean!r}")
        if len({lab.labelText for lab in g.hasLabel}) == 1:
            raise NarrobError(f"{clean!r} is the only label of gesture {g.name}")
        infos = [self._label_info(g, lab) for lab in gone]
        lemmas = {lab.hasLemma for lab in gone if lab.hasLemma is not None}
        for lab in gone:
            destroy_entity(lab)
        for lem in lemmas:  # a lemma no other label uses goes too, as in remove()
            if not self._world.search(hasLemma=lem):
                destroy_entity(lem)
        self._changed(g.name)
        self._step("remove_label", name, text)
        return infos

    @staticmethod
    def _label_info(g: Any, lab: Any) -> LabelInfo:
        lem = lab.hasLemma
        return LabelInfo(gesture=g.name, text=lab.labelText, lemma=lem.lemmaText if lem else lab.labelText,
                         synset=(lem.synsetId or None) if lem else None, evaluator=lab.evaluator,
                         created=lab.createdAt)

    def add_key_pose(self, name: str, time_s: float, angles_rad: dict[str, float]) -> None:
        """Record a designed key pose of gesture ``name`` (joint name -> angle, radians)."""
        g = self._entities.gesture(name)
        with self._onto:
            pose = self._onto.Pose(f"{g.name}_pose{len(g.hasKeyPose) + 1}")
            pose.poseTimeSeconds = float(time_s)
            pose.jointAngles = json.dumps({k: round(float(v), 4) for k, v in angles_rad.items()}, sort_keys=True)
            g.hasKeyPose.append(pose)
        self._step("add_key_pose", name, time_s, dict(angles_rad))

    def rename(self, old: str, new: str) -> GestureInfo:
        """Rename gesture ``old`` to ``new`` (its labels and recording stay)."""
        g = self._entities.gesture(old)
        _names.check_name(new)
        if new == old:
            return self.gesture(old)
        if self._entities.taken(new):
            raise NarrobError(f"the knowledge base already has an entity named {new!r}")
        g.name = new
        self._changed(old, new)
        self._step("rename", old, new)
        return self.gesture(new)

    def remove(self, name: str) -> None:
        """Remove gesture ``name`` with its labels, key poses and recording (file deleted on save)."""
        from owlready2 import destroy_entity

        g = self._entities.gesture(name)
        lemmas = {lab.hasLemma for lab in g.hasLabel if lab.hasLemma is not None}
        rec = g.hasRecording
        for lab in list(g.hasLabel):
            destroy_entity(lab)
        for pose in list(g.hasKeyPose):
            destroy_entity(pose)
        if rec is not None:
            file_name = rec.fileName
            destroy_entity(rec)
            if file_name:
                if self._pending.pop(file_name, None) is None:
                    self._doomed.add(file_name)
                if self._files is not None:
                    self._files.discard(file_name)
        destroy_entity(g)
        # A lemma no other label uses goes too, so the ontology does not fill with strays.
        for lem in lemmas:
            if not self._world.search(hasLemma=lem):
                destroy_entity(lem)
        self._changed(name)
        self._step("remove", name)

    # ------------------------------------------------------------------ recordings

    def recording_file(self, name: str) -> Path:
        """The path of gesture ``name``'s recording file (checked to lie inside recordings/)."""
        g = self._entities.gesture(name)
        rec = g.hasRecording
        if rec is None or not rec.fileName:
            raise NarrobError(f"gesture {g.name} has no recording")
        return _names.recording_path(self.recordings_dir, rec.fileName)

    def load_recording(self, name: str) -> Any:
        """Gesture ``name``'s recording, its checksum verified; NarrobError when missing or altered."""
        g = self._entities.gesture(name)
        path = self.recording_file(g.name)
        rec = g.hasRecording
        return recordings.decode(self._pending.get(rec.fileName), path, g.name, rec.sha256)

    # ------------------------------------------------------------------ the story domain

    def concepts(self, kind: str | None = None) -> list[Concept]:
        """Story concepts of one kind (Story, Character, Place, Object, Event) or all of them."""
        return self._stories.concepts(kind)

    def concept(self, text: str) -> Concept | None:
        """The story concept whose name or label is ``text`` (case-insensitive), or None."""
        return self._stories.concept(text)

    def stories(self) -> list[Concept]:
        return self._stories.concepts("Story")

    def story_text(self, name: str) -> str:
        """The text of story ``name`` (from ``stories/`` in the KB folder, else ``kb/stories/``)."""
        return self._stories.story_text(name)

    def add_concept(self, name: str, kind: str, label: str, description: str, *,
                    appears_in: Iterable[str] = (), located_in: Iterable[str] = (),
                    involves: Iterable[str] = (), gestures: Iterable[str] = (),
                    story_file: str | None = None) -> Concept:
        """Add a story concept (used by the library generator; unsaved until :meth:`save`)."""
        appears_in, located_in, involves, gestures = (list(appears_in), list(located_in),
                                                      list(involves), list(gestures))
        concept = self._stories.add_concept(name, kind, label, description, appears_in=appears_in,
                                            located_in=located_in, involves=involves,
                                            gestures=gestures, story_file=story_file)
        self._step("add_concept", name, kind, label, description, appears_in=appears_in,
                   located_in=located_in, involves=involves, gestures=gestures, story_file=story_file)
        return concept

    # ------------------------------------------------------------------ export and checks

    def to_turtle(self) -> str:
        """The whole knowledge base as Turtle (through rdflib)."""
        from narrob_agent.ontology.schema import ONTOLOGY_IRI

        graph = self._world.as_rdflib_graph()
        graph.bind("narrob", ONTOLOGY_IRI + "#")
        data = graph.serialize(format="turtle")
        return data.decode("utf-8") if isinstance(data, bytes) else data

    def integrity(self) -> list[str]:
        """Problems of the gestures' recordings (missing, altered, wrong frame count) and
        labels; [] when sound."""
        problems = []
        for info in self.gestures():
            if not info.labels:
                problems.append(f"gesture {info.name} has no label")
            if info.recording is None:
                problems.append(f"gesture {info.name} has no recording")
                continue
            try:
                rec = self.load_recording(info.name)
            except NarrobError as exc:
                problems.append(str(exc))
                continue
            if rec.frame_count != info.frame_count:
                problems.append(f"gesture {info.name}: recording has {rec.frame_count} frames, "
                                f"the knowledge base says {info.frame_count}")
        return problems

    def stray_files(self) -> list[Path]:
        """Recording files no gesture names (left by a save that was interrupted, or a removal)."""
        if not self.recordings_dir.is_dir():
            return []
        named = {row[1] for row in self._rows.names("recording_files")} | set(self._pending)
        return [p for p in sorted(self.recordings_dir.glob("*.json")) if p.name not in named]

    @property
    def world(self) -> Any:
        """The owlready2 World (for the ontology package's own modules: reasoning, tests)."""
        return self._world

    @property
    def ontology(self) -> Any:
        return self._onto


def open_kb(path: str | os.PathLike[str] | None = None, *, lock_timeout_s: float = storage.LOCK_TIMEOUT_S) -> KnowledgeBase:
    """Open the knowledge base in folder ``path``.

    ``None`` opens the per-user copy (``data_dir()/"kb"``), brought up to date with the
    built-in one while the user has not changed it. A missing or empty folder is first
    filled with a copy of the built-in one (``kb/owl/``), so the shipped files never change.
    A folder with other files but no ``narrob.owl`` is refused.
    """
    folder = Path(path) if path is not None else storage.default_kb_dir()
    if folder.exists() and not folder.is_dir():
        raise NarrobError(f"{folder} is not a folder")
    if not (folder / storage.OWL_NAME).exists():
        if folder.exists() and not storage.is_empty_dir(folder):
            raise NarrobError(f"{folder} is not a knowledge base (no {storage.OWL_NAME}) and not empty")
        try:
            storage.initialise(folder)
        except OSError as exc:
            raise os_error(exc, "cannot make a new knowledge base", folder) from None
    elif path is None:
        # The per-user copy follows a newer built-in KB (an upgrade's gestures) while the
        # user has not changed it; a copy with the user's own gestures is left alone.
        try:
            storage.refresh_builtin(folder)
        except OSError as exc:
            raise os_error(exc, "cannot update the knowledge base", folder) from None
    return KnowledgeBase(folder, lock_timeout_s=lock_timeout_s)
