"""Requests said the long way round, rewritten as the request the S-AIML knows.

Real users wrap a request in politeness, an addressee and fillers ("Okay, could you maybe
tell the class the story about Mira please", "the kitten one pls", "do the cry one then")
and ask about a story in words nobody wrote a pattern for ("What gestures will you use in
the storm story?"). Listing such sentences never ends; instead each sentence is reduced by
general rules:

1. **Spans that carry no content are removed**: leading discourse words and the bot's name
   ("okay", "right", "so", "NarRob"), politeness ("please", "pls", "could you maybe", "would
   you be so kind as to", "i wonder if you could"), the addressee of a telling verb ("the
   class", "my pupils", "us", "the children"; any noun phrase between the verb and a second
   noun phrase), "to/for" + an audience, and trailing fillers ("then", "now", "again").
2. **What is left is matched** against what the robot knows (:class:`~discourse.Lexicon`):
   story titles and the names of their characters, places and things, fuzzily (rapidfuzz)
   so that "the kiten one" still finds the kitten story; determiners, "one", "story",
   "tale", "about", "with" around the title are frame words, not part of it.
3. **A frame gives the canonical request**: a telling verb and a story give ``tell story
   TITLE``; a showing verb and the rest give ``show me the X gesture``; a question word, a
   story and a property word (gestures, moves; emotions, feelings; characters; places;
   things; length; moral; ending) give that property's question (``which gestures does
   TITLE use``); "and X?" / "what about X?" give ``tell me about X``, with X found by its
   kind when no name matches ("the cat" -> Milo the kitten, by WordNet).

:meth:`Rephraser.rewrite` returns the readings with whether each should be tried before the
sentence as said (a confident frame) or only after it failed.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from narrob_agent.dialogue.discourse import Entry, Lexicon
from narrob_agent.dialogue.normalise import english_frequencies, learner


log = logging.getLogger(__name__)

#: Words that lead into a request and say nothing ("okay, so, please tell ...").
LEAD = frozenset("ok okay right alright so well now um uh erm hmm and then hey oh yes yeah "
                 "please pls plz kindly just dear also maybe perhaps".split())
#: Politeness spans before the verb, as word sequences (longest first when matched).
POLITE = tuple(sorted((tuple(p.split()) for p in (
    "can you", "could you", "would you", "will you", "can u", "could u", "would u",
    "would you mind", "would you be so kind as to", "would you be kind enough to",
    "would you be able to", "could you possibly", "would it be possible to",
    "would it be possible for you to", "is it possible to", "is it possible for you to",
    "do you think you could", "i wonder if you could", "i was wondering if you could",
    "i would like you to", "i would love you to", "i want you to", "we would like you to",
    "we would love you to", "we want you to", "i would like to ask you to", "you can",
    "you could", "why not", "why do not you", "how about you", "be so kind as to",
    "do you mind", "would you like to", "do you want to", "go ahead and", "lets", "let us",
    "if you could", "if you can", "try to", "are you able to", "you may")), key=len, reverse=True))
#: Verbs that ask for a story, and those that ask for a gesture.
TELL_VERBS = frozenset("tell read narrate recite share telling reading".split())
HEAR_VERBS = frozenset("hear listen have".split())
SHOW_VERBS = frozenset("show perform demonstrate make do showing performing doing".split())
#: Who a story is told to: dropped after the verb or after "to" / "for".
AUDIENCE = frozenset("me us them him her everyone everybody all class children kids pupils students "
                     "group boys girls friends son daughter little ones young people you".split())
_DET = frozenset("the a an this that these those my our your his her their some".split())
#: Words around a title that only frame it ("the X one", "a story about X").
FRAME = frozenset("the a an one story stories tale tales about of with called named titled "
                  "where in on that this your please again more once then now too pls "
                  "little bit first same".split())
TRAILING = frozenset("then now please pls plz again thanks thank too ok okay maybe today "
                     "instead first".split())
#: Adverbs that end a question and change nothing it asks.
HEDGES = frozenset("exactly actually really precisely anyway honestly lol lmao haha hehe xd".split())
#: Two-word hedges that end a request and change nothing it asks.
_TAIL_HEDGES = [["or", "something"], ["or", "whatever"], ["or", "anything"], ["or", "so"], ["i", "guess"],
                ["i", "suppose"], ["i", "reckon"], ["i", "think"]]
#: Property words of a story question, in order of precedence, with the canonical request.
PROPERTIES: tuple[tuple[frozenset[str], str], ...] = (
    (frozenset("gesture gestures move moves movement movements motion motions action actions "
               "sign signs body arms hands".split()), "which gestures does {} use"),
    (frozenset("emotion emotions mood moods feeling feelings feel feels emotional tone "
               "atmosphere affect scary frightening spooky sad happy funny cheerful gloomy".split()),
     "what is the mood of {}"),
    (frozenset("character characters people persons person animals heroes hero cast".split()),
     "who are the characters in {}"),
    (frozenset("place places setting settings location locations set".split()),
     "what places are in {}"),
    (frozenset("things objects items".split()), "what things are in {}"),
    (frozenset("long length minutes sentences duration".split()), "how long is {}"),
    (frozenset("moral lesson lessons message teach teaches learn learnt learned".split()),
     "what is the moral of {}"),
    (frozenset("end ending ends finish finishes".split()), "how does {} end"),
)
#: A short name of each property (the ``last_ask`` predicate), in the order of PROPERTIES.
PROPERTY_NAMES = ("gestures", "mood", "characters", "places", "things", "length", "moral", "ending")


#: The verbs and fillers of "which story is set in / takes place in / features X (in it)".
_HAVING_FILLER = frozenset("is was are were does do did has have had set takes take took taken place happens happen "
                           "happened features feature featured includes include contains contain there appear appears "
                           "appeared in it at with where you your a an any some".split())


def _property(have: set[str]) -> str:
    """The template of the story property these words ask about, or ""."""
    for prop_words, template in PROPERTIES:
        if not have & prop_words:
            continue
        if template.startswith("how long") and not ({"how", "long"} <= have or have & {"length", "minutes",
                                                                                       "duration"}):
            continue
        if template.startswith("how does") and not have & {"end", "ending"}:
            continue
        return template
    return ""


#: Story controls: (words, phrases, the request the telling state knows), first match wins.
CONTROLS: tuple[tuple[frozenset[str], tuple[str, ...], str], ...] = (
    (frozenset("slower slowly slow".split()), ("less fast", "too fast"), "slower"),
    (frozenset("faster quicker quickly hurry".split()), ("speed up", "too slow"), "faster"),
    (frozenset("restart".split()), ("start again", "start over", "from the beginning", "from the start",
                                    "begin again"), "start again"),
    (frozenset("rewind".split()), ("go back", "back a bit", "back a little", "say that again",
                                   "repeat that", "repeat the"), "go back"),
    (frozenset("skip".split()), ("next part", "move on"), "skip"),
    (frozenset("continue resume".split()), ("go on", "carry on", "keep going", "keep reading",
                                            "keep telling"), "go on"),
    (frozenset("pause".split()), ("hold on", "hang on", "wait a", "one moment", "one sec", "a sec",
                                  "a moment", "a minute", "a second"), "wait"),
    (frozenset("halt".split()), ("stop the story", "stop now", "stop telling", "stop reading"), "stop"),
)
#: The story talked about last, as :meth:`Rephraser._story_in` returns it.
LAST = "\x00last"
#: Questions about the last story that the S-AIML asks of ``last_story`` itself.
ON_LAST = {"who are the characters in {}": "who are the characters", "what places are in {}": "what places are there",
           "what things are in {}": "what things are there"}
_ANY_STORY = re.compile(r"\b(?:any|which|what|every|all|none) (?:of )?(?:your |the |my )?(?:story|stories|tale|tales)\b|"
                        r"\b(?:ever|sometimes|often) (?:use|do|perform|make)\b")
_QUESTION = frozenset(

"what which who whom where how does do did is are can could will would "
                      "tell list name show".split())
_WH = frozenset("what which who where how".split())
#: What follows a question word that starts a question ("who is", "what did"), not a clause
#: ("go on from where you were").
_QUESTION_AUX = frozenset("is was are were did does do can could will would has have".split())
_ELLIPSIS = re.compile(r"^(?:and what about|and how about|but what about|what about|how about|what of|"
                       r"and also|ok and|okay and|and|but|also|now|so)\s+(.+?)\s*$")
_PRONOUNS = frozenset("it this that he she him her they them its".split())
#: States where the user answers a question of the robot's: never rewritten.
_ANSWERING = frozenset(["recording", "labelling", "confirming", "label_exists", "confirm_delete",
                        "offer_retry"])
_WORD = re.compile(r"[a-z0-9]+(?:'[a-z]+)?")


@dataclass(frozen=True)
class Reading:
    """A rewritten sentence; ``first`` when it should be tried before the sentence itself."""

    text: str
    first: bool


#: "would you be so good as to", "could you be kind enough to": any adjective in the frame.
_BE_SO = re.compile(r"^(?:(?:would|could|will|can) you |)be (?:so |as |very )?[a-z]+ (?:(?:as|enough) )?to |"
                    r"^(?:i|we) (?:was |were |am |are |would be |had been )?(?:hoping|wondering|wishing|thinking)"
                    r"(?: if| that| whether)? you (?:might|could|would|can|will|may) |"
                    r"^if (?:it is|it's) not (?:too much )?(?:trouble|a problem) |^if (?:possible|you can|you could) |"
                    r"^(?:i|we)(?: would|'d) (?:love|like) (?:for )?you to ")

#: A time or place said after the request ("before lunch", "after the break"): no content.
_TRAILING_PP = re.compile(r"\s(?:before|after|until|during|at) (?:the |our |my )?[a-z]+(?: [a-z]+)?$")
#: What may follow a story named without a verb ("the kitten one would be best").
EVALUATIVE = frozenset("would will be is sounds seems best nice great good fine lovely perfect please if you do "
                       "not mind ok okay i think guess want like prefer suppose reckon whatever lol".split())


#: Words of thanks, and of leave-taking, that may share one turn ("thank you, goodbye").
_THANKS = frozenset("thank thanks thx ty cheers ta you very much so lot a many robot".split())
_BYE = ("bye", "goodbye", "good bye", "bye bye", "see you", "see ya", "farewell", "good night", "that is all",
        "that will be all", "that is it", "have to go", "got to go", "must go", "gotta go", "later", "night night",
        "nighty night", "sweet dreams", "sleep well", "sleep tight", "night")


def _thanks_and_bye(words: list[str], bot: str) -> bool:
    """A thanks and a goodbye in one turn ("thank you, goodbye", "thanks very much, bye
    now"): the goodbye is the request (the thanks alone would hide it)."""
    if not words or words[0] not in ("thank", "thanks", "thx", "ty", "cheers", "many"):
        return False
    rest = list(words)
    while rest and (rest[0] in _THANKS or rest[0] in LEAD or rest[0] == bot):
        rest = rest[1:]
    while rest and (rest[-1] in TRAILING or rest[-1] in LEAD or rest[-1] in ("for", "today", "everything", bot)):
        rest = rest[:-1]
    text = " ".join(w for w in rest if w not in ("we", "i", "now", "for", "today"))
    return bool(text) and any(text == b or text.endswith(" " + b) or text.startswith(b + " ") for b in _BYE)


#: Words a remark about a story may hold besides its feeling ("that story was so lame").
_REMARK_FRAME = frozenset("that this it the a story stories tale one was is so very really pretty kinda kind of "
                          "super totally quite bit too such an just".split())
_SENTIMENT: list = []
_SOCIAL = frozenset("morning afternoon evening night day thank thanks thx thnx ty hello hi hey bye goodbye welcome "
                    "sorry luck job".split())


def _feeling(text: str) -> float:
    """VADER's compound score of a short text (-1..1), 0 without the lexicon."""
    if not _SENTIMENT:
        try:
            from vaderSentiment.vaderSentiment import SentimentIntensityAnalyzer
        except ImportError:
            _SENTIMENT.append(None)
        else:
            _SENTIMENT.append(SentimentIntensityAnalyzer())
    return float(_SENTIMENT[0].polarity_scores(text)["compound"]) if _SENTIMENT[0] is not None else 0.0


def _remark(words: list[str], state: str) -> str:
    """A remark that only says how a story was liked, with no request ("is good story",
    "that story was so lame", "boring", "my granddaughter likes stories"), as the robot's own
    "i liked it" / "i did not like it" / "i like stories"; "" for anything else. A story's
    mood ("it was scary") is a property, not a liking."""
    if len(words) > 7 or words[0] in _WH | {"do", "does", "did", "can", "could", "will", "would", "are", "shall",
                                            "tell", "show", "please", "i", "you", "not", "no", "yes"}:
        return ""
    if words[0] in ("is", "was") and len(words) > 1 and words[1] in _PRONOUNS | _DET:
        return ""  # "is it scary": a question
    if set(words) & PROPERTIES[1][0] or set(words) & _SOCIAL:
        return ""  # a mood is a property; a greeting or thanks ("good morning", "thnx") is no liking
    if len(words) >= 3 and words[-2] in ("likes", "loves", "liked", "loved", "enjoys") and \
            words[-1] in ("stories", "story", "tales"):
        return "i like stories"  # "my granddaughter likes stories"
    feeling = [w for w in words if w not in _REMARK_FRAME]
    if not feeling or len(feeling) > 2:
        return ""
    score = _feeling(" ".join(words))
    if score >= 0.3:
        return "i liked it"
    if score <= -0.3:
        return "i did not like it"
    return ""


#: Someone else's question or wish passed on ("Noah asks ...", "my son wants to know if ...").
_RELAYED = re.compile(r"^(?:(?:my|our|the) [a-z]+(?: [a-z]+)?|he|she|they|[a-z]+) (?:asks?|asked|says?|said|wants? to know|"
                      r"(?:is|are|was|were) asking|wonders?|(?:is|are) wondering|would like to know|wanted to know)(?: me| you)?"
                      r"(?: (?P<if>if|whether))?(?: that)? (?P<rest>.+)$")


def _relayed(words: list[str]) -> str:
    """A question passed on for someone else, as the question itself ("noah asks who helped
    milo" -> "who helped milo"; "he is asking if you are tired" -> "are you tired"); ""."""
    m = _RELAYED.match(" ".join(words))
    if m is None or words[0] in ("i", "you", "it", "what", "who", "which", "how", "why", "where", "when"):
        return ""
    rest = m.group("rest")
    if not m.group("if") and rest.split()[0] not in _WH | _QUESTION_AUX | {"why", "when", "whether"}:
        return ""  # "they say it is good" passes on a remark, not a question
    if m.group("if"):
        # "if you are tired" -> "are you tired", "if the owl can talk" -> "can the owl talk"
        q = re.match(r"^(you|i|we|he|she|they|it|the [a-z]+|[a-z]+) (are|is|am|was|were|can|could|will|would|do|does|"
                     r"did|have|has) (.+)$", rest)
        if q is not None:
            rest = f"{q.group(2)} {q.group(1)} {q.group(3)}"
    return learner(rest) if len(rest.split()) >= 2 else ""


#: A gesture asked for by the feeling it shows ("what is the sad move", "which gesture is happy").
_GESTURE_MOOD = re.compile(r"^(?:what|whats|which) (?:is|are|s)? ?(?:the|a|your)? ?(?P<mood>sad|happy|angry|scared|"
                           r"afraid|surprised|disgusted|joyful|cheerful|unhappy|frightened) (?:gesture|gestures|move|moves|"
                           r"sign|signs|motion|motions)$|"
                           r"^(?:what|which) (?:gesture|gestures|move|moves|sign|signs) (?:is|are|looks?|seems?) "
                           r"(?P<mood2>sad|happy|angry|scared|afraid|surprised|disgusted|joyful|cheerful|unhappy|frightened)$")


def _gesture_by_mood(words: list[str]) -> str:
    """ "what is the sad move", "which gesture is happy" as ``which gestures show MOOD``."""
    m = _GESTURE_MOOD.match(" ".join(words))
    return f"which gestures show {m.group('mood') or m.group('mood2')}" if m else ""


_FEEL_Q = (re.compile(r"^(?:how|what) (?:does|did|do|is|was) (?P<who>.+?) (?:feel|feeling|feels)"
                     r"(?: (?:when|after|while|as|at the end|in the end) ?(?P<when>.*))?$"),
           re.compile(r"^(?:what|which) (?:emotions?|feelings?|moods?) (?:does|did|do|is|was) (?P<who>.+?) "
                      r"(?:feel|have|show|experience|go through|feeling|having|showing)(?P<when>)$"),
           re.compile(r"^how (?:is|was) (?P<who>.+?) feeling(?P<when>)$"))


def _feeling_of(words: list[str]) -> str:
    """A question about how someone in a story feels ("what emotions does Mira feel", "how
    did Sam feel when Milo was lost") as ``how does X feel [when ...]``; never about the
    robot or the user."""
    said = " ".join(words)
    for frame in _FEEL_Q:
        m = frame.match(said)
        if m is None:
            continue
        who = m.group("who")
        if set(who.split()) & {"you", "u", "i", "we", "it", "this", "that", "story", "tale"}:
            return ""
        when = (m.group("when") or "").strip()
        return f"how does {who} feel" + (f" when {when}" if when else "")
    return ""


#: Superlatives of a story's mood ("the happiest", "the most frightening", "the least scary").
_MOOD_SUPERLATIVE = re.compile(r"\b(?:(?:most|least) (?:scary|frightening|sad|happy|funny|cheerful|gloomy|spooky|exciting|"
                               r"calm|calming|peaceful|angry)|happiest|saddest|scariest|funniest|spookiest|gloomiest|"
                               r"calmest)\b")


def _superlative(words: list[str]) -> str:
    """A question that asks which story is the happiest, the saddest, the least scary, as
    ``story extreme SUPERLATIVE`` (queries.story_extreme); "" for anything else."""
    said = " ".join(words)
    if not set(words) & {"story", "stories", "tale", "tales", "one", "ones"} or not set(words) & (_WH | {"tell"}):
        return ""
    m = _MOOD_SUPERLATIVE.search(said)
    return f"story extreme {m.group(0)}" if m else ""


#: Nouns that ask what someone does for a living.
_WORK = frozenset("job jobs occupation profession trade career work living".split())
#: The words of a question about work that are not the person asked about.
_WORK_FRAME = _WORK | frozenset("what whats which is was are does did do doing has have got for a an of kind sort "
                                "tell me about as whose at all day".split())


def _occupation(words: list[str], memory: Mapping[str, str]) -> str:
    """A question about someone's work said any way ("what is the old man's job", "what does
    Tomas do for a living", "what work does Bram do", a learner's "what is job of Nell") as
    ``what is the job of X``; X a pronoun is the last character of its gender; "" if none."""
    have = set(words)
    if not have & _WORK or not have & {"what", "whats", "which", "tell"}:
        return ""
    if "living" in have and "for a living" not in " ".join(words):
        return ""
    if "work" in have and not have & {"does", "do", "did", "is", "was"}:
        return ""
    who = [w for w in words if w not in _WORK_FRAME and w not in LEAD]
    if len(who) == 1 and who[0] in ("he", "him", "his", "she", "her"):
        who = (memory.get("last_she" if who[0] in ("she", "her") else "last_he") or "").split()
    if not who or len(who) > 5 or who[0] in _PRONOUNS or "you" in who or "your" in who or "i" in who or "my" in who:
        return ""
    return "what is the job of " + " ".join(who)


def _strip_polite(words: list[str], bot: str) -> list[str]:
    """Leading discourse words, the bot's name and politeness spans removed, repeatedly."""
    changed = True
    while changed and words:
        changed = False
        if words[0] in LEAD or words[0] == bot:
            words = words[1:]
            changed = True
            continue
        m = _BE_SO.match(" ".join(words) + " ")
        if m:
            words = (" ".join(words) + " ")[m.end():].split()
            changed = True
            continue
        if words[-2:] == ["as", "well"]:
            words = words[:-2]
            changed = True
            continue
        m = _TRAILING_PP.search(" " + " ".join(words))
        if m and len(words) > 4:
            words = (" " + " ".join(words))[:m.start()].split()
            changed = True
            continue
        for span in POLITE:
            if tuple(words[:len(span)]) == span:
                words = words[len(span):]
                changed = True
                break
    while words and (words[-1] in TRAILING or words[-1] == bot):
        words = words[:-1]
    # "please", "maybe", "just" inside the request say nothing either.
    return [w for w in words if w not in ("please", "pls", "plz", "kindly", "maybe", "perhaps", "just",
                                          "possibly", "quickly", "nicely")]


def _drop_audience(words: list[str]) -> list[str]:
    """The audience of the request: "to the class", "for my pupils", "for us" anywhere."""
    out: list[str] = []
    i = 0
    while i < len(words):
        if words[i] in ("to", "for", "with") and i + 1 < len(words):
            j = i + 1
            while j < len(words) and words[j] in _DET | {"all", "of"}:
                j += 1
            k = j
            while k < len(words) and words[k] in AUDIENCE | {"and", "little", "young", "whole"}:
                k += 1
            if k > j and (k == len(words) or words[k] not in ("story", "tale")):
                i = k
                continue
        out.append(words[i])
        i += 1
    return out


def _addressee(rest: list[str]) -> list[str]:
    """What follows a telling verb without its indirect object: "the class the story about
    Mira" -> "the story about Mira", "us a story" -> "a story", "me the storm one"."""
    if rest and rest[0] in AUDIENCE - {"her", "him"}:
        return rest[1:]
    if rest and rest[0] in ("her", "him") and len(rest) > 1 and rest[1] in _DET | {"story", "something"}:
        return rest[1:]
    # A noun phrase followed by a second one that starts with a determiner is the addressee.
    # A noun phrase followed by a second one that starts with a determiner is the addressee
    # when its head is a person or group ("my year two class", "the children").
    if rest and rest[0] in _DET:
        for j in range(1, min(len(rest), 7)):
            if rest[j] in ("the", "a", "an", "your", "that", "this", "one", "something", "another", "how"):

                if rest[j - 1] in AUDIENCE:
                    return rest[j:]
                break
    return rest


def load_wordnet() -> object:
    """The NLTK WordNet reader (raises NarrobError when it is not set up)."""
    from narrob_agent.wordnet import wordnet

    return wordnet()


class Rephraser:
    """Rewrites a sentence into the request it means (see the module docstring).

    Args:
        lexicon: the names the robot knows (stories, characters, places, things, gestures).
        bot_name: the robot's name, dropped where it addresses the robot.
        wordnet: returns the NLTK WordNet reader (or raises); used only to find a character,
            place or thing by its kind ("the cat"), once per word.
    """

    def __init__(self, lexicon: Lexicon, bot_name: str = "narrob",
                 wordnet: Callable[[], object] | None = load_wordnet):
        self.lexicon = lexicon
        self.bot = bot_name.lower()
        self._wordnet = wordnet
        self.stories = [e for e in lexicon.entries if e.kind == "Story"]
        self.things = [e for e in lexicon.entries if e.kind in ("Character", "Place", "Object")]
        # The words that name each story: its title's content words (strongest), then the
        # names of its characters, places and things.
        self._title_words = {s.label: {w for w in _WORD.findall(s.label.lower()) if w not in FRAME and
                                       w not in ("who", "got", "and", "at")} for s in self.stories}
        self._entity_words: dict[str, set[str]] = {s.label: set() for s in self.stories}
        for e in self.things:
            if e.story in self._entity_words:
                self._entity_words[e.story] |= {w for w in _WORD.findall(e.label.lower().replace("'s", ""))
                                                if w not in FRAME and len(w) > 2}
        self._kind_cache: dict[str, Entry | None] = {}

    # -- matching -------------------------------------------------------------------------
    def story(self, words: list[str]) -> str | None:
        """The story these words name: every content word is a (fuzzily matched) word of
        one story's title or of its characters', places' or things' names; a title word
        counts more. None when no story or several equally."""
        from rapidfuzz import fuzz
        from rapidfuzz.distance import DamerauLevenshtein

        content = [w for w in words if w not in FRAME
 and w not in _DET and w not in _PRONOUNS]
        if not content or len(content) > 5:
            return None
        english = english_frequencies()
        best: list[tuple[float, str]] = []
        for s in self.stories:
            total = 0.0
            spare = 1  # one very common word that names nothing may stand beside the title ("next")
            for w in content:
                score = 0.0
                for pool, weight in ((self._title_words[s.label], 2.0), (self._entity_words[s.label], 1.0)):
                    for t in pool:
                        # Fuzzily only for a word that is no common word of its own ("kiten",
                        # not "store" for "storm").
                        sim = 1.0 if w == t else (max(fuzz.ratio(w, t) / 100, 0.8 if DamerauLevenshtein.distance(
                            w, t) <= 1 else 0.0) if len(w) >= 4 and len(t) >= 4 and english.get(w, 0) < 2_000_000
                                                  else 0.0)

                        if sim >= 0.8:
                            score = max(score, weight * sim)
                if score == 0.0 and spare and english.get(w, 0) > 50_000_000 and len(content) > 1 and \
                        w not in _QUESTION | _WH:
                    spare -= 1
                    continue
                if score == 0.0:
                    break
                total += score
            else:
                if total == 0.0:
                    continue
                best.append((total, s.label))
        best.sort(reverse=True)
        if not best or (len(best) > 1 and best[0][0] == best[1][0]):
            return None
        return best[0][1]

    def _story_in(self, words: list[str], memory: Mapping[str, str]) -> str | None:
        """The story a question mentions, as the user said it when its words are the
        title's own ("the storm story": the reply then echoes them) else as its title
        ("the kiten tale"), or "it" / "the story" / "that story" meaning the last story
        talked about (:data:`LAST`)."""
        text = " ".join(words)
        for s in self.stories:
            if s.label.lower() in text:
                return s.label
        for i, w in enumerate(words):
            if w in ("story", "tale", "one") and i > 0:
                # The words before "story" back to a determiner or preposition.
                j = i
                while j > 0 and words[j - 1] not in _DET | {"in", "of", "for", "about", "does", "do", "did",
                                                             "is", "use", "using", "will", "you", "has", "have"}:
                    j -= 1
                found = self.story(words[j:i]) if j < i else None
                if found:
                    said = words[j:i]
                    if all(w in self._title_words[found] or w in FRAME for w in said):
                        return " ".join(["the", *said, words[i]])
                    return found
                if j == i and words[i - 1] in ("the", "this", "that") and memory.get("last_story"):
                    return LAST
        last = memory.get("last_story") or ""
        if last and re.search(r"\b(in|of|does|has|during|for) (it|that|this)\b|^(is|was) (it|this|that)\b", text):
            return LAST
        return None

    def kind(self, word: str, memory: Mapping[str, str]) -> Entry | None:
        """The one character, place or thing ``word`` names by its kind ("cat" -> Milo the
        kitten, "bird" -> the old owl), the last story's first; None when none or several."""
        key = f"{word}|{memory.get('last_story', '')}"
        if key in self._kind_cache:
            return self._kind_cache[key]
        found = self._kind(word, memory.get("last_story", ""))
        self._kind_cache[key] = found
        return found

    def _kind(self, word: str, story: str) -> Entry | None:
        if self._wordnet is None:
            return None
        try:
            wn = self._wordnet()
        except Exception as exc:  # noqa: BLE001 - no WordNet: no kinds, and say why in the log
            log.warning("no WordNet for kinds: %s", exc)
            self._wordnet = None
            return None
        singular = word[:-1] if word.endswith("s") and len(word) > 3 else word
        try:
            targets = set(wn.synsets(singular, pos="n"))  # type: ignore[attr-defined]
            if not targets:
                return None
            hits = []
            for e in self.things:
                heads = [w for w in _WORD.findall(e.label.lower()) if w not in FRAME and len(w) > 2][-1:]
                for head in heads:
                    for syn in wn.synsets(head, pos="n")[:1]:  # type: ignore[attr-defined]
                        gloss = set(_WORD.findall(syn.definition().lower()))
                        if syn in targets or targets & set(syn.closure(lambda x: x.hypernyms())) or singular in gloss:
                            hits.append(e)
        except (LookupError, OSError) as exc:
            log.warning("WordNet look-up failed: %s", exc)
            return None
        if len(hits) > 1 and story:
            hits = [e for e in hits if e.story == story] or hits
        return hits[0] if len(hits) == 1 else None

    def _base_after_did(self, text: str) -> str:
        """ "why did Pip cried" (an embedded question put back in order) -> "why did Pip cry":
        the last verb in its base form (WordNet)."""
        m = re.match(r"^(.*\bdid (?:the |a )?[a-z]+) ([a-z]+)(.*)$", text)
        if m is None or self._wordnet is None:
            return text
        try:
            base = self._wordnet().morphy(m.group(2), "v")  # type: ignore[attr-defined]
        except Exception:  # noqa: BLE001 - no WordNet: as it is
            return text
        return f"{m.group(1)} {base}{m.group(3)}" if base else text

    # -- frames ---------------------------------------------------------------------------
    def rewrite(self, text: str, memory: Mapping[str, str], state: str = "global") -> list[Reading]:
        """The readings this sentence may mean (see the module docstring), or none."""
        if state in _ANSWERING:
            return []
        words = _WORD.findall(text.lower().replace("\u2019", "'").replace("n't", " not"))
        words = [w[:-2] if w.endswith("'s") and w[:-2] != "let" else ("let us" if w == "let's" else w) for w in words]
        words = [self._frame_word(w) for w in " ".join(words).split()]
        if not words or len(words) > 24:
            return []
        out: list[Reading] = []
        hedged = len(words)
        while len(words) > 2 and words[-1] in HEDGES:
            words = words[:-1]  # "what are you exactly?", "who is the owl actually"
        while len(words) > 3 and words[-2:] in _TAIL_HEDGES:
            words = words[:-2]  # "can you dance or something", "the castle one i suppose"
        # A filler "like" after a subject or modal ("can you like dance", "it was like boring").
        words = [w for i, w in enumerate(words) if not (w == "like" and 1 < i < len(words) - 1 and (
            words[i - 1] in ("you", "u") and words[i - 2] in ("can", "could") or
            words[i - 1] in ("was", "is", "just", "so")))]
        if len(words) < hedged:
            out.append(Reading(" ".join(words), True))
        again = self._same_again(words, memory)
        if again:
            return [Reading(again, True)]
        if _thanks_and_bye(words, self.bot):
            return [Reading("thank you and goodbye", True)]
        job = _occupation(words, memory)
        if job:
            return [Reading(job, True)]
        relayed = self._base_after_did(_relayed(words))
        if relayed:
            # "Noah asks who helped Milo", "he is asking if you are tired": the question
            # itself, read again as said (a child's question passed on by a parent).
            inner = self.rewrite(relayed, memory, state)
            return [*(r for r in inner if r.first), Reading(relayed, True), *(r for r in inner if not r.first)]
        gesture_mood = _gesture_by_mood(words)
        if gesture_mood:
            return [Reading(gesture_mood, True)]
        feeling = _feeling_of(words)
        if feeling:
            return [Reading(feeling, True)]
        extreme = _superlative(words)
        if extreme:
            return [Reading(extreme, True)]
        remark = _remark(words, state) if memory.get("last_story") or \
            state in ("choosing_story", "after_story", "offer_story", "offer_chosen", "telling") or \
            set(words) & {"story", "stories", "tale", "it", "that", "this"} else ""
        if remark:
            return [Reading(remark, True)]
        question = self._question(words, memory, text.rstrip().endswith("?"))
        if question:
            out.append(Reading(question, True))
            return out
        core = _drop_audience(_strip_polite(words, self.bot))
        if not core:
            return out
        control = self._control(core, state)
        if control:
            return [Reading(control, True)]
        request = self._request(core, state)
        if request is not None:
            out.append(request)
        elif core[0] in _DET | {"one", "umm", "um"} or state in ("choosing_story", "offer_story", "offer_chosen",
                                                                  "after_story") and core[0] not in _QUESTION:
            # A story named without a verb: as the choice asked for, or with only an opinion
            # after it ("the kitten one would be best, if you do not mind").
            end = next((i for i, w in enumerate(core) if w in ("one", "story", "tale")), len(core) - 1)
            found = self.story(core[:end + 1])
            choosing = state in ("choosing_story", "offer_story", "offer_chosen", "after_story")
            if not found and core[end] in ("one", "story", "tale") and \
                    core[end + 1:end + 2] in (["with"], ["about"], ["where"], ["in"]):
                # "the one with the princess (in it)" (misspelt too): the story by who or what
                # is in it, chosen or asked for
                rest = core[end + 2:-2] if core[-2:] == ["in", "it"] else core[end + 2:]
                found = self.story(rest)
                by_content = bool(found)
            else:
                by_content = False
            if found and (by_content or choosing and end == len(core) - 1 or core[end] in ("one", "story", "tale") and
                          all(w in EVALUATIVE for w in core[end + 1:])):

                out.append(Reading(f"tell story {found}", True))
        having = self._story_having(words)
        if having:
            # A title asked for is a confident frame; "which story ..." is tried after as said.
            out.append(Reading(having, words[0] == "what" and words[1] in ("is", "was")))
        follow = self._follow_up(words, memory)
        if follow:
            out.append(Reading(follow, False))
        return out

    @staticmethod
    def _story_having(words: list[str]) -> str:
        """ "which story is set in a palace", "in what tale does a fisherman appear", "which one
        has a bridge in it", "what is the story about the lost kitten called": the story asked
        for by what it has, as "which story has X" (tried after the sentence as said)."""
        said = " ".join(words)
        m = re.match(r"^(?:in )?(?:which|what) (?:of (?:your|the) )?(?:story|stories|tale|tales|one)\b(.*)$", said)
        # The title asked for: "what is the story about the lost kitten called", "what is the
        # name of the tale with the owl".
        m = m or re.match(r"^what (?:is|was) (?:the (?:name|title) of )?the (?:story|tale|one) (?:about|with|where|in which)"
                          r"\b(.*?)(?: called| named)?$", said)
        if m is None:
            return ""
        content = [w for w in m.group(1).split() if w not in _HAVING_FILLER]
        return f"which story has {' '.join(content)}" if content else ""

    def _frame_word(self, word: str) -> str:
        """A misspelt "story" or "stories" ("storee", "stroy") as the frame word itself: a
        rare word two edits from it that names nothing the robot knows."""
        if word in ("narrative", "narration", "book", "fairytale"):
            return "story"
        if word in FRAME or len(word) < 4 or english_frequencies().get(word, 0) > 50_000:
            return word
        if any(word in pool for pool in self._title_words.values()) or any(
                word in pool for pool in self._entity_words.values()):
            return word
        from rapidfuzz.distance import DamerauLevenshtein

        for frame in ("story", "stories"):
            if DamerauLevenshtein.distance(word, frame) <= 2 and word[:2] == frame[:2]:
                return frame
        return word

    def _question(self, words: list[str], memory: Mapping[str, str], asked: bool = False) -> str:
        """A property of a story asked about: "What gestures will you use in the storm
        story?" -> "which gestures does The Storm at Greywater Castle use"; ``asked`` when
        the sentence ends with a question mark."""
        if not asked and words[0] not in _QUESTION and not set(words[:6]) & _WH:
            return ""
        have = set(words)
        if have & PROPERTIES[0][0] and _ANY_STORY.search(" ".join(words)):
            # "do you use the shrug gesture in any story?": the stories of a gesture.
            gesture = self.lexicon.mentions(" ".join(words), kinds=("Gesture",))
            return f"which stories use the {gesture[0][1].label} gesture" if gesture else ""
        if have & {"stories", "tales"} and not have & {"story", "tale"}:
            return ""  # "which stories use the thunder gesture" asks about gestures
        if have & {"mean", "means", "meaning"} and not have & {"story", "tale"}:
            return ""  # "what does that gesture mean?": the gesture's meaning, not a story's gestures
        template = _property(have)
        if template:
            if template.startswith("what places") and "where" in have:
                template = "where does {} take place"
            story = self._story_in(words, memory)
            if story == LAST:
                # The last story: its own questions (they read last_story) where there are.
                if template in ON_LAST:
                    return ON_LAST[template]
                story = memory["last_story"]
            return template.format(story) if story else ""
        return ""

    def asked(self, reading: str) -> str:
        """The name of the story property a question asks about ("gestures" for "what
        gestures do you know?" or "which gestures does The Storm at Greywater Castle use"),
        kept so that "and the castle one?" asks the same of another story; "" for none."""
        words = _WORD.findall(reading.lower())
        if not words or words[0] not in _QUESTION and not set(words[:6]) & _WH:
            return ""
        if words[0] == "who" and set(words[1:3]) & {"is", "are", "appears", "appear"} and "in" in words:
            return "characters"  # "who is in the storm story?"
        template = _property(set(words))
        return next((name for name, (_w, t) in zip(PROPERTY_NAMES, PROPERTIES) if t == template), "")

    def _same_again(self, words: list[str], memory: Mapping[str, str]) -> str:
        """ "and the castle one?" after a question about a story property (or every story's
        gestures): the same question of the story named ("" when none is named)."""
        asked = memory.get("last_ask") or ""
        m = _ELLIPSIS.match(" ".join(words)) if asked in PROPERTY_NAMES else None
        if m is None:
            return ""
        rest = m.group(1).split()
        while rest and rest[0] in ("in", "for", "of", "from", "with", "on"):
            rest = rest[1:]
        if not rest or len(rest) > 6 or not set(rest) & {"story", "tale", "one"} and not any(
                s.label.lower() in " ".join(rest) for s in self.stories):
            return ""
        story = self._story_in(rest, memory)
        if not story or story == LAST:
            return ""
        return PROPERTIES[PROPERTY_NAMES.index(asked)][1].format(story)

    def _control(self, core: list[str], state: str) -> str:
        """A story control however it is worded ("could you read a bit more slowly", "you
        can carry on now", "hold on a sec"): the control's own word, which the telling state
        carries out and any other state answers (no story is being told)."""
        if state in ("choosing_story", "clarifying") or len(core) > 9 or core[0] in _WH | {"why", "when", "is",
                                                                                               "are", "does", "did"}:
            return ""
        have = set(core)
        if have & {"not", "never", "no", "gesture", "gestures"} or have & {"story", "tale", "one"} and self.story(core):
            return ""
        if any(w in _WH | {"why", "when"} and nxt in _QUESTION_AUX for w, nxt in zip(core[1:], core[2:])):
            return ""  # "hang on, who is Tomas?": a question after the control word (as said)
        text = f" {' '.join(core)} "
        for words, phrases, canonical in CONTROLS:
            if have & words or any(f" {p} " in text for p in phrases):
                if state in ("telling", "narrating") or canonical in ("stop", "wait"):
                    return canonical
                if " ".join(core) == canonical:
                    return ""  # said as the S-AIML says it: its own answer ("go back" steers)

                # No story is being told: steering.aiml says so and offers one.
                return "idle story speed" if canonical in ("slower", "faster") else "idle story control"
        return ""

    def _request(self, core: list[str], state: str) -> Reading | None:
        """A telling or showing verb with what it asks for."""
        # "do you ...", "do we ..." is a question's auxiliary, not the verb "do".
        verb_at = next((i for i, w in enumerate(core[:4]) if w in TELL_VERBS | SHOW_VERBS | HEAR_VERBS and not (
            w == "do" and core[i + 1:i + 2] in (["you"], ["we"], ["i"], ["they"]))), None)

        if verb_at is None:
            return None
        before = core[:verb_at]
        # "i want to hear", "can we hear", "let us hear": only a person and a wish before it.
        if any(w not in {"i", "we", "to", "want", "would", "like", "love", "can", "could", "may", "let", "us",
                         "me", "wanna", "do", "you", "now"} for w in before):
            return None
        verb = core[verb_at]
        rest = core[verb_at + 1:]
        if verb in HEAR_VERBS:
            if verb == "have" and rest[:1] in (["something"], ["anything"]) and len(rest) > 1 and \
                    "you" in before and rest[1] not in ("to", "for", "else"):
                # "do you have something calm for him": a story like that
                like = rest[1:next((i for i, w in enumerate(rest) if w in ("for", "to", "that") and i > 0), len(rest))]
                return Reading(f"tell me a {' '.join(like)} story", True)
            if verb == "have" and not (set(rest) & {"story", "tale", "one"}):
                return None
            if verb == "have" and not set(before) & {"i", "we", "us", "me"}:
                return None  # "do you have a story about ..." asks, it does not request

            if rest[:1] == ["to"]:
                rest = rest[1:]
            verb = "tell"
        if verb in SHOW_VERBS:
            return self._show(verb, rest)
        if rest[:1] == ["about"] or rest[:2] in (["me", "about"], ["us", "about"]):
            return None  # "tell me about Mira" asks who Mira is
        rest = _addressee(rest)
        if not rest:
            return None
        if any(w in _PRONOUNS for w in rest) and not set(rest) & {"story", "tale"}:
            return None  # "tell it again", "read that" are the story being talked about
        content = [w for w in rest if w not in FRAME and w not in _DET]
        storyish = bool(set(rest) & {"story", "tale", "one", "stories"})
        if not content:
            if storyish or rest[:1] in (["something"], ["anything"]):
                return Reading("tell me a story", True)
            return None
        if content[:1] in (["something"], ["anything"], ["another"], ["bedtime"]) and not storyish:
            return Reading("tell me a story", True)
        found = self.story(rest)
        if found:
            return Reading(f"tell story {found}", True)
        if storyish:
            # Not a title: a story by what it is like ("a short tale for the kids"); first,
            # as a request for a story it is (an answer that finds none is weak).
            return Reading(f"tell story {' '.join(content)}", True)
        return None

    def _show(self, verb: str, rest: list[str]) -> Reading | None:
        rest = _addressee(rest)
        if rest[:2] in (["how", "you"], ["how", "to"]) and len(rest) > 2:
            # "show the pupils how you wave hello": the gesture of that verb.
            act = rest[2] if rest[2] not in ("can", "would", "do") or len(rest) < 4 else rest[3]
            return Reading(f"show me the {re.sub(r'(?<=[a-z]{3})(s|ing)$', '', act)} gesture", False)

        if rest[:1] in (["how"], ["what"]) or not rest:
            return None
        if any(w in _PRONOUNS for w in rest):
            return None  # "do it again", "show me that"
        have = set(rest)
        if have & {"story", "tale", "stories"}:
            found = self.story(rest)
            return Reading(f"tell story {found}", True) if found else None
        if verb == "do" and "one" in have:
            found = self.story(rest)  # "do the kitten one": after the sentence as said (a gesture)
            if found:
                return Reading(f"tell story {found}", False)
        content = [w for w in rest if w not in FRAME and w not in _DET and
                   w not in ("gesture", "gestures", "move", "movement", "sign", "thing", "for")]
        if not content or len(content) > 3 or content[0] in ("something", "anything", "another", "some"):
            return None
        if verb == "make" and not have & {"gesture", "move", "movement", "sign", "one"} and \
                not (len(content) == 1 and content[0].endswith("ing")):
            return None  # "make me laugh" is no gesture; a learner's "make waving" is
        if verb == "do" and not have & {"gesture", "move", "movement", "sign", "one", "the"}:
            return None  # "do you know ...", "do more" are no gestures
        # A misspelt label ("the nock one"): the one label one edit away.
        from rapidfuzz.distance import DamerauLevenshtein

        labels = [e.label for e in self.lexicon.entries if e.kind == "Gesture"]
        if len(content) == 1 and content[0].endswith("ing") and content[0][:-3] in labels:
            content = [content[0][:-3]]  # "the thinking gesture"
        said = " ".join(content)

        near = [label for label in labels if said not in labels and len(said) >= 4 and
                DamerauLevenshtein.distance(said, label) <= 1]
        if len(near) == 1:
            content = [near[0]]
        # Tried after the sentence itself: a gesture it names as said is answered as said.
        # "a sad gesture" keeps its article: a gesture by what it shows, not one named so.
        article = "a" if rest[:1] in (["a"], ["an"]) and "gesture" in have else "the"
        return Reading(f"show me {article} {' '.join(content)} gesture", False)

    def _follow_up(self, words: list[str], memory: Mapping[str, str]) -> str:
        """ "and her father?", "what about the cat?": the thing asked about, found by its name
        or by its kind."""
        if not any(memory.get(k) for k in ("last_story", "last_character", "last_thing", "last_place")):
            return ""
        m = _ELLIPSIS.match(" ".join(words))
        if m is None:
            return ""
        rest = m.group(1).split()
        if not rest or len(rest) > 4 or rest[0] in ("then", "now", "so", "you", "i", "me", "yes", "no", "ok",
                                                     "okay", "thanks", "bye", "please"):
            return ""
        if set(rest) & _PRONOUNS - {"her", "his", "him", "he", "she"}:
            return ""
        if self.lexicon.mentions(" ".join(rest)):
            return f"tell me about {' '.join(rest)}"
        nouns = [w for w in rest if w not in _DET and w not in FRAME]
        if nouns and len(nouns) <= 2:  # the head of "the little boy"
            found = self.kind(nouns[-1], memory)

            if found is not None:
                return f"tell me about {found.label}"
        return f"tell me about {' '.join(rest)}" if rest[0] in _DET else ""


__all__ = ["Reading", "Rephraser", "load_wordnet"]
