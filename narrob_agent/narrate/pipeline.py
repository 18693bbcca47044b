"""The annotation pipeline: components registered by name, one signature, assembled from config.

A :class:`~narrob_agent.narrate.doc.StoryDoc` flows through the components listed in
``AnnotatorConfig.pipeline`` (by default ``parse``, ``gestures``, ``emotion``). Each component
is a callable ``doc -> doc`` with a batch ``pipe(docs)``; it is registered with
:func:`register` together with what it requires and assigns, and :class:`Annotator` checks
at build time that every requirement is met by an earlier component.

Typical use (the dialogue calls it to tell a story)::

    from narrob_agent.ontology import open_kb
    annotator = Annotator(open_kb(None).labels())
    for sentence in annotator.annotate_text(story):
        sentence.mood.emotion, sentence.gesture  # best gesture by dependency priority
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

from narrob_agent.errors import NarrobError
from narrob_agent.narrate.doc import SentenceAnnotation, StoryDoc
from narrob_agent.narrate.emotion import EmotionConfig, EmotionDetector
from narrob_agent.narrate.mood import MoodDetector
from narrob_agent.narrate.gestures import GestureConfig, GestureLexicon, GestureMatcher
from narrob_agent.narrate.parsing import make_parser


@dataclass(frozen=True)
class AnnotatorConfig:
    """Everything that decides an annotation; the thresholds live in the parts' configs
    (``gestures.t_sim``, ``emotion.th_e``) beside the code that uses them.

    ``mood`` picks the mood detector: ``default`` (:class:`~narrob_agent.narrate.mood.MoodDetector`,
    trained on labelled sentences) or ``paper`` (the paper's LSA and emotion beacons,
    :class:`~narrob_agent.narrate.emotion.EmotionDetector`, configured by ``emotion``);
    ``explain`` keeps, per sentence, the words and rules that decided its mood."""

    parser: str = "spacy"
    pipeline: tuple[str, ...] = ("parse", "gestures", "emotion")
    gestures: GestureConfig = field(default_factory=GestureConfig)
    emotion: EmotionConfig = field(default_factory=EmotionConfig)
    mood: str = "default"
    explain: bool = False

    def __post_init__(self) -> None:
        if self.mood not in MOODS:
            raise NarrobError(f"unknown mood detector {self.mood!r}; choose one of {', '.join(MOODS)}")


#: The mood detectors by name.
MOODS = ("default", "paper")


@dataclass(frozen=True)
class ComponentInfo:
    name: str
    factory: Callable[[Annotator], Component]
    requires: tuple[str, ...]
    assigns: tuple[str, ...]


class Component:
    """A pipeline step: ``__call__(doc) -> doc`` and a batch ``pipe`` (defaults to a loop)."""

    name = "component"

    def __call__(self, doc: StoryDoc) -> StoryDoc:
        raise NotImplementedError

    def pipe(self, docs: Iterable[StoryDoc]) -> Iterator[StoryDoc]:
        for doc in docs:
            yield self(doc)


COMPONENTS: dict[str, ComponentInfo] = {}


def register(name: str, requires: tuple[str, ...] = (), assigns: tuple[str, ...] = ()):
    """Register a component factory ``factory(annotator) -> Component`` under ``name``."""

    def deco(factory):
        COMPONENTS[name] = ComponentInfo(name, factory, requires, assigns)
        return factory

    return deco


class ParseComponent(Component):
    """Fills ``doc.sentences`` with the configured parser (batched over documents)."""

    name = "parse"

    def __init__(self, parser_name: str) -> None:
        self.parser = make_parser(parser_name)

    def __call__(self, doc: StoryDoc) -> StoryDoc:
        return next(self.pipe([doc]))

    def pipe(self, docs: Iterable[StoryDoc]) -> Iterator[StoryDoc]:
        docs = list(docs)
        for doc, sentences in zip(docs, self.parser.parse_many(d.text for d in docs)):
            doc.sentences = sentences
            yield doc


class GestureComponent(Component):
    """Matches gesture labels (:class:`GestureMatcher`), then writes the tags onto the doc."""

    name = "gestures"

    def __init__(self, matcher: GestureMatcher) -> None:
        self.matcher = matcher

    def __call__(self, doc: StoryDoc) -> StoryDoc:
        matches = [self.matcher.match(s) for s in doc.sentences]
        self.set_annotations(doc, matches)
        return doc

    @staticmethod
    def set_annotations(doc: StoryDoc, matches) -> None:
        doc.gestures = [tuple(m) for m in matches]


class EmotionComponent(Component):
    """The mood of every sentence of a document (:class:`MoodDetector` or the paper's
    :class:`EmotionDetector`)."""

    name = "emotion"

    def __init__(self, detector: MoodDetector | EmotionDetector) -> None:
        self.detector = detector

    def __call__(self, doc: StoryDoc) -> StoryDoc:
        doc.moods = self.detector.moods(doc.sentences)
        return doc


@register("parse", assigns=("sentences",))
def _make_parse(annotator: Annotator) -> Component:
    return ParseComponent(annotator.config.parser)


@register("gestures", requires=("sentences",), assigns=("gestures",))
def _make_gestures(annotator: Annotator) -> Component:
    if annotator.lexicon is None:
        # Lemmatise multi-word labels with the same parser as the sentences they must match.
        parse = next((c for n, c in annotator.components if isinstance(c, ParseComponent)), None)
        lemmatize = None
        if parse is not None:
            def lemmatize(text: str, parser=parse.parser) -> list[str]:
                return [t.lemma for s in parser.parse(text) for t in s.tokens]
        annotator.lexicon = GestureLexicon.from_labels(annotator._labels, lemmatize=lemmatize)
    return GestureComponent(GestureMatcher(annotator.lexicon, annotator.config.gestures))


@register("emotion", requires=("sentences",), assigns=("moods",))
def _make_emotion(annotator: Annotator) -> Component:
    config = annotator.config
    if config.mood == "paper":
        return EmotionComponent(EmotionDetector(config.emotion, explain=config.explain))
    return EmotionComponent(MoodDetector(explain=config.explain))


class Annotator:
    """Annotates stories: sentences, gesture tags (best first) and a mood per sentence.

    Args:
        labels: the knowledge base's gesture labels (``kb.labels()``), or a ready
            :class:`GestureLexicon`.
        config: thresholds, parser and pipeline; defaults to :class:`AnnotatorConfig`.

    The parser, WordNet and the LSA space are loaded once, when the annotator is built.
    """

    def __init__(self, labels: Iterable | GestureLexicon = (), config: AnnotatorConfig | None = None) -> None:
        self.config = config or AnnotatorConfig()
        self._labels: Iterable = () if isinstance(labels, GestureLexicon) else labels
        self.lexicon: GestureLexicon | None = labels if isinstance(labels, GestureLexicon) else None
        have: set[str] = set()
        self.components: list[tuple[str, Component]] = []
        for name in self.config.pipeline:
            info = COMPONENTS.get(name)
            if info is None:
                raise NarrobError(f"unknown pipeline component {name!r}; known: {', '.join(sorted(COMPONENTS))}")
            missing = [r for r in info.requires if r not in have]
            if missing:
                raise NarrobError(f"pipeline component {name!r} needs {', '.join(missing)} from an earlier "
                                  f"component; pipeline is {list(self.config.pipeline)}")
            component = info.factory(self)
            if component is None:
                raise NarrobError(f"pipeline component factory {name!r} returned nothing")
            self.components.append((name, component))
            have.update(info.assigns)

    def component(self, name: str) -> Component:
        for n, comp in self.components:
            if n == name:
                return comp
        raise KeyError(name)

    def pipe(self, docs: Iterable[StoryDoc]) -> Iterator[StoryDoc]:
        """Run the pipeline over documents (each component sees the whole batch in turn)."""
        stream: Iterable[StoryDoc] = docs
        for _name, component in self.components:
            stream = component.pipe(stream)
        yield from stream

    def annotate_doc(self, doc: StoryDoc) -> StoryDoc:
        return next(self.pipe([doc]))

    def annotate_text(self, text: str, name: str = "<text>") -> list[SentenceAnnotation]:
        """The annotations of every sentence of ``text``, in order."""
        return [a for chunk in self.annotate_chunks(text, name) for a in chunk]

    def annotate_chunks(self, text: str, name: str = "<text>") -> Iterator[list[SentenceAnnotation]]:
        """The annotations of ``text`` in consecutive lists (indices run on across them): the
        parser's sentences batch by batch (:meth:`Parser.iter_sentences`), each run through the
        other components, so that memory is bounded by a batch, not by the file."""
        if not self.components or self.components[0][0] != "parse" or \
                not isinstance(self.components[0][1], ParseComponent):
            yield self.annotate_doc(StoryDoc(text=text, name=name)).annotations()
            return
        parser = self.components[0][1].parser
        base = 0
        for sentences in parser.iter_sentences(text):
            doc = StoryDoc(text=text, name=name, sentences=sentences)
            for _name, component in self.components[1:]:
                doc = component(doc)
            anns = doc.annotations()
            if base:
                anns = [dataclasses.replace(a, index=base + a.index) for a in anns]
            base += len(anns)
            yield anns
