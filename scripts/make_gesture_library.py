"""Build the starting gesture library into kb/owl/ (narrob.owl + recordings/), reproducibly.

    .venv/bin/python scripts/make_gesture_library.py [--out DIR]

The key poses, labels, emotions and the story domain are in
narrob_agent/ontology/library.py; this script only runs it and moves the result into place.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from narrob_agent.ontology.library import build_library  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "kb" / "owl")
    args = parser.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix=".kb-build-") as tmp:
        kb = build_library(Path(tmp) / "kb")
        built = Path(tmp) / "kb"
        (out / "recordings").mkdir(exist_ok=True)
        fresh = {p.name for p in (built / "recordings").glob("*.json")}
        for path in sorted((built / "recordings").glob("*.json")):
            os.replace(path, out / "recordings" / path.name)
        for path in (out / "recordings").glob("*.json"):
            if path.name not in fresh:
                path.unlink()
        os.replace(built / "narrob.owl", out / "narrob.owl")
        print(f"wrote {out / 'narrob.owl'} with {len(kb.gestures())} gestures, {len(kb.labels())} labels, "
              f"{len(kb.concepts())} story concepts, and {len(fresh)} recordings")


if __name__ == "__main__":
    main()
