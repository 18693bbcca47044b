"""WordNet for NLTK, offline: set it up from Debian's packages and open it.

NLTK reads WordNet 3.0 from ``<nltk_data>/corpora/wordnet/``. On Debian the database comes
from the ``wordnet-base`` and ``wordnet-sense-index`` packages (``/usr/share/wordnet``); we
copy the files (NLTK does not follow symlinks out of its data path) and add the
``lexnames`` file NLTK needs. Elsewhere, with the internet, ``nltk.download("wordnet")``.
"""

from __future__ import annotations

import functools
import os
import threading
import shutil
import subprocess
import warnings
from pathlib import Path

from narrob_agent.errors import NarrobError
from narrob_agent.fileio import atomic_write_text
from narrob_agent.paths import nltk_data_dir

DEBIAN_WORDNET = Path("/usr/share/wordnet")
DEBIAN_PACKAGES = ("wordnet-base", "wordnet-sense-index")
_NEEDED = ("data.noun", "data.verb", "data.adj", "data.adv",
           "index.noun", "index.verb", "index.adj", "index.adv")
_OPTIONAL = ("noun.exc", "verb.exc", "adj.exc", "adv.exc", "index.sense", "cntlist.rev")

# The 45 lexicographer files of WordNet 3.0: number, name, syntactic category (1 noun,
# 2 verb, 3 adjective, 4 adverb). Debian's packages do not ship this file; NLTK needs it.
_LEXNAMES = """adj.all 3
adj.pert 3
adv.all 4
noun.Tops 1
noun.act 1
noun.animal 1
noun.artifact 1
noun.attribute 1
noun.body 1
noun.cognition 1
noun.communication 1
noun.event 1
noun.feeling 1
noun.food 1
noun.group 1
noun.location 1
noun.motive 1
noun.object 1
noun.person 1
noun.phenomenon 1
noun.plant 1
noun.possession 1
noun.process 1
noun.quantity 1
noun.relation 1
noun.shape 1
noun.state 1
noun.substance 1
noun.time 1
verb.body 2
verb.change 2
verb.cognition 2
verb.communication 2
verb.competition 2
verb.consumption 2
verb.contact 2
verb.creation 2
verb.emotion 2
verb.motion 2
verb.perception 2
verb.possession 2
verb.social 2
verb.stative 2
verb.weather 2
adj.ppl 3"""


def wordnet_dir() -> Path:
    return nltk_data_dir() / "corpora" / "wordnet"


def is_installed() -> bool:
    folder = wordnet_dir()
    return all((folder / name).is_file() for name in (*_NEEDED, "lexnames"))


def _lexnames_text() -> str:
    lines = []
    for number, line in enumerate(_LEXNAMES.splitlines()):
        name, category = line.split()
        lines.append(f"{number:02d}\t{name}\t{category}")
    return "\n".join(lines) + "\n"


def _install_debian_packages(log) -> None:
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        return
    log("installing Debian packages " + " ".join(DEBIAN_PACKAGES))
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    install = ["apt-get", "install", "-y", "-q", "--no-install-recommends", *DEBIAN_PACKAGES]
    if subprocess.run(install, env=env, capture_output=True).returncode != 0:
        subprocess.run(["apt-get", "update", "-q"], env=env, capture_output=True)
        subprocess.run(install, env=env, capture_output=True)


def setup_wordnet(quiet: bool = False) -> Path:
    """Make NLTK's ``wordnet`` corpus available; idempotent. Returns its folder.

    Raises NarrobError with the fix when no route works.
    """
    log = (lambda _msg: None) if quiet else (lambda msg: print(f"wordnet: {msg}"))
    target = wordnet_dir()
    if is_installed():
        log(f"present in {target}")
        return target
    if not (DEBIAN_WORDNET / "data.noun").is_file():
        _install_debian_packages(log)
    if (DEBIAN_WORDNET / "data.noun").is_file():
        target.mkdir(parents=True, exist_ok=True)
        for name in (*_NEEDED, *_OPTIONAL):
            source = DEBIAN_WORDNET / name
            if source.is_file():
                tmp = target / f".{name}.tmp"
                shutil.copyfile(source, tmp)
                os.replace(tmp, target / name)
        atomic_write_text(target / "lexnames", _lexnames_text())
        log(f"copied from {DEBIAN_WORDNET} into {target}")
        return target
    try:  # a machine with the internet and no Debian
        import nltk

        if nltk.download("wordnet", download_dir=str(nltk_data_dir()), quiet=True) and is_installed():
            log(f"downloaded into {target}")
            return target
    except Exception:  # noqa: BLE001 - any failure falls through to the message below
        pass
    raise NarrobError(
        "WordNet is not available: install Debian's wordnet-base and wordnet-sense-index "
        "(apt-get install wordnet-base wordnet-sense-index) or run nltk.download('wordnet') "
        "online, then `narrob setup`"
    )


@functools.lru_cache(maxsize=1)
def wordnet():
    """The NLTK WordNet corpus reader, loaded once per process.

    Raises NarrobError (with the fix) when WordNet is not set up.
    """
    import nltk

    path = str(nltk_data_dir())
    if path not in nltk.data.path:
        nltk.data.path.insert(0, path)
    if not is_installed():
        raise NarrobError("WordNet is not set up: run `narrob setup` (or `make test`) first")
    from nltk.corpus.reader.wordnet import WordNetCorpusReader

    class WordNet30(WordNetCorpusReader):
        """NLTK's reader, without mapping WordNet 3.0's senses onto WordNet 3.0: NLTK reads
        index.sense twice for that identity (for its multilingual data, which we do not use),
        more than half of the reader's 3 s start."""

        def map_wn(self, version="wordnet"):
            if version == "wordnet" and self.get_version() == "3.0":
                return None
            return super().map_wn(version)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "multilingual functions are not available": not used
        wn = WordNet30(str(wordnet_dir()), None)
    _serialise_file_reads(wn)
    return wn


#: The reader's methods that seek and read its shared data files. NLTK's reader is not
#: thread-safe: two threads annotating at once (the service, the storyteller) interleave seeks
#: and read each other's lines ("WordNetError: line '07524242 12 n 02 worry ...'").
_FILE_READERS = ("synset_from_pos_and_offset", "synset_from_sense_key", "lemma_from_key",
                 "lemma_count")


def _serialise_file_reads(reader) -> None:
    """Put one lock around every method of ``reader`` that reads its data files."""
    lock = threading.RLock()
    for name in _FILE_READERS:
        method = getattr(reader, name, None)
        if method is None or getattr(method, "_narrob_locked", False):
            continue

        def locked(*args, _method=method, **kwargs):
            with lock:
                return _method(*args, **kwargs)

        locked._narrob_locked = True  # type: ignore[attr-defined]
        setattr(reader, name, locked)
