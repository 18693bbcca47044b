"""Every declared action, through the real compiler, interpreter and agent: each tag compiles
to its action (attribute, <param> and content forms), every declared success and failure
outcome reaches the engine as its <event>, and the knowledge base changes as the action says.

The scenarios below are keyed by action name; a declared action without one fails the test,
so a new action cannot be added without showing its outcomes."""

from __future__ import annotations

import threading

import pytest

from narrob_agent.agent import build_agent
from narrob_agent.dialogue import actions as A
from narrob_agent.dialogue.engine import DialogueEngine
from narrob_agent.dialogue.events import OutcomeReported
from narrob_agent.dialogue.saiml import compile_text
from narrob_agent.errors import NarrobError

#: A sample value for every argument name used by a declaration.
SAMPLES = {"gesture": "wave", "label": "zap", "new_name": "Zapper", "story": "the storm",
           "name": "joy", "factor": "faster", "replace": "true"}


def _aiml() -> str:
    """A test S-AIML: ``DO <TAG> ...`` asks for each action with its arguments as <param>s
    (the first as content, captured from the user's words), and every declared outcome
    event says its name and its error predicate."""
    cats = []
    for decl in A.DECLARATIONS.values():
        args = [a for a in decl.args if decl.required(a)]
        pattern = f"DO {decl.tag.upper()}" + " *" * len(args)
        params = "".join(f'<param name="{a.name}"><star index="{i}"/></param>' for i, a in enumerate(args[1:], 2))
        body = f"<star/>{params}" if args else ""
        cats.append(f"<category><pattern>{pattern}</pattern><template><{decl.tag}>{body}</{decl.tag}>"
                    f"</template></category>")
        if args:  # a bare "DO TAG" too, for actions asked for without words
            cats.append(f"<category><pattern>DO {decl.tag.upper()} WITH ATTRIBUTES</pattern><template>"
                        f"<{decl.tag} " + " ".join(f'{a.name}="{SAMPLES[a.name]}"' for a in decl.args)
                        + "/></template></category>")
    seen = set()
    for decl in A.DECLARATIONS.values():
        for event, pred in ((decl.success, None), (decl.failure, decl.error)):
            if event is None or event in seen:
                continue
            seen.add(event)
            said = f'EVENT {event}' + (f' <get name="{pred}"/>' if pred else "")
            cats.append(f"<category><event>{event.upper()}</event><template>{said}</template></category>")
    return "<aiml>" + "".join(cats) + "</aiml>"


@pytest.fixture()
def aiml_dir(tmp_path):
    folder = tmp_path / "aiml"
    folder.mkdir()
    (folder / "actions.aiml").write_text(_aiml(), encoding="utf-8")
    return folder


def test_every_declaration_is_complete():
    for name, decl in A.DECLARATIONS.items():
        assert A.ACTIONS[name] is decl.cls and A.TAGS[decl.tag] is decl
        assert (decl.failure is None) == (decl.error is None), name
        from narrob_agent.agent import Agent
        assert callable(getattr(Agent, f"_do_{name}", None)), f"the agent has no handler for {name}"
        for arg in decl.args:
            assert arg.name in SAMPLES, f"no sample value for {name}'s {arg.name}"


@pytest.mark.parametrize("form", ["content", "attributes"])
def test_each_tag_compiles_to_its_action(form):
    engine = DialogueEngine(compile_text(_aiml()))
    for decl in A.DECLARATIONS.values():
        required = [a for a in decl.args if decl.required(a)]
        if form == "attributes" and not decl.args:
            continue
        if form == "content":
            words = " ".join(SAMPLES[a.name] for a in required)
            text = f"do {decl.tag} {words}"
        else:
            text = f"do {decl.tag} with attributes"
        result = engine.turn("t", text)
        assert [a.name for a in result.actions] == [decl.name], text
        action = result.actions[0]
        given = required if form == "content" else decl.args
        for arg in given:
            value = getattr(action, arg.field)
            want = A.parse_bool(SAMPLES[arg.name], "x") if decl.kind(arg) == "bool" else SAMPLES[arg.name]
            assert value == want, (decl.name, arg.name, value)
        # The log can rebuild it (a session replayed in a new process).
        assert A.action_from_json(action.to_json()) == action


def test_tags_refuse_missing_and_unknown_arguments():
    with pytest.raises(NarrobError, match="needs 'new_name'"):
        compile_text("<aiml><category><pattern>X</pattern><template><renamegesture gesture='a'/>"
                     "</template></category></aiml>")
    with pytest.raises(NarrobError, match="has no argument 'colour'"):
        compile_text("<aiml><category><pattern>X</pattern><template><addlabel gesture='a'>"
                     "<param name='colour'>red</param>b</addlabel></template></category></aiml>")
    with pytest.raises(NarrobError, match="unknown factor 'sideways'"):
        compile_text("<aiml><category><pattern>X</pattern><template><narrationspeed factor='sideways'/>"
                     "</template></category></aiml>")
    with pytest.raises(NarrobError, match="expected true or false"):
        compile_text("<aiml><category><pattern>X</pattern><template><labelrecording label='a' replace='maybe'/>"
                     "</template></category></aiml>")


# Each scenario: (turns before, the turn, the outcome event expected or None, a check of the KB).
# "source" picks the skeleton source when the default one does not fit.
SCENARIOS: dict[str, dict[str, tuple]] = {
    "StartRecording": {"failure": ((), "do startrecording", "recording failed", None, "demo:no-such-move")},
    "StopRecording": {"success": (("do startrecording",), "do stoprecording", "recording stopped", None),
                      "failure": ((), "do stoprecording", "recording failed", None)},
    "DiscardRecording": {"success": (("do startrecording", "do stoprecording"), "do discardrecording", None, None)},
    "PlayBack": {"success": (("do startrecording", "do stoprecording"), "do playback", "playback done", None),
                 "failure": ((), "do playback", "playback failed", None)},
    "LabelLastRecording": {
        "success": (("do startrecording", "do stoprecording"), "do labelrecording zap", "gesture saved",
                    lambda kb: len(kb.find(label="zap")) == 1),
        "replace": (("do startrecording", "do stoprecording"), "do labelrecording with attributes",
                    "gesture saved", lambda kb: len(kb.find(label="zap")) == 1),
        "failure": ((), "do labelrecording zap", "gesture not saved", None)},
    "PerformGesture": {"success": ((), "do perform wave", None, None),
                       "failure": ((), "do perform nonexistent", "gesture failed", None)},
    "RenameGesture": {"success": ((), "do renamegesture wave Zapper", "gesture renamed",
                                  lambda kb: "Zapper" in [g.name for g in kb.gestures()]),
                      "failure": ((), "do renamegesture nonexistent Zapper", "gesture not renamed", None)},
    "AddLabel": {"success": ((), "do addlabel wave zap", "label added",
                             lambda kb: "zap" in kb.gesture("WaveGesture").labels),
                 "failure": ((), "do addlabel nonexistent zap", "label not added", None)},
    "RemoveLabel": {"success": ((), "do removelabel wave goodbye", "label removed",
                                lambda kb: "goodbye" not in kb.gesture("WaveGesture").labels),
                    "failure": ((), "do removelabel wave zap", "label not removed", None)},
    "DeleteGesture": {"success": ((), "do deletegesture wave", "gesture deleted",
                                  lambda kb: "WaveGesture" not in [g.name for g in kb.gestures()]),
                      "failure": ((), "do deletegesture nonexistent", "gesture not deleted", None)},
    "ExpressEmotion": {"success": ((), "do emotion joy", None, None)},
    "StartNarration": {"success": ((), "do narrate the storm", "narration started", None),
                       "failure": ((), "do narrate no such tale", "narration failed", None)},
    "StopNarration": {"success": ((), "do stopnarration", "narration stopped", None)},
    "PauseNarration": {"success": (("do narrate the storm",), "do pausenarration", "narration paused", None),
                       "failure": ((), "do pausenarration", "narration not paused", None)},
    "ResumeNarration": {"success": (("do narrate the storm", "do pausenarration"), "do resumenarration",
                                    "narration resumed", None),
                        "failure": ((), "do resumenarration", "narration not resumed", None)},
    "SkipSentence": {"success": (("do narrate the storm",), "do skipsentence", None, None)},
    "BackSentence": {"success": (("do narrate the storm",), "do backsentence", None, None)},
    "RepeatSentence": {"success": (("do narrate the storm",), "do repeatsentence", None, None)},
    "RestartNarration": {"success": (("do narrate the storm",), "do restartnarration", None, None)},
    "NarrationSpeed": {"success": (("do narrate the storm",), "do narrationspeed slower", None, None)},
}


def test_every_action_has_scenarios_for_its_outcomes():
    for name, decl in A.DECLARATIONS.items():
        assert name in SCENARIOS, f"no scenario for {name}"
        events = {s[2] for s in SCENARIOS[name].values()}
        for outcome in (decl.success, decl.failure):
            if outcome is not None:
                assert outcome in events, f"{name}: no scenario shows {outcome!r}"


CASES = [(name, case) for name, cases in SCENARIOS.items() for case in cases]


@pytest.mark.parametrize("name,case", CASES, ids=[f"{n}-{c}" for n, c in CASES])
def test_each_outcome_reaches_the_engine(name, case, aiml_dir, tmp_path):
    before, turn, event, check, *source = SCENARIOS[name][case]
    # A story started before the action is told on the real-time clock, so it is still
    # being told when the action comes.
    agent = build_agent(tmp_path / "kb", source=source[0] if source else "demo:wave",
                        sessions_dir=tmp_path / "s", aiml_dir=aiml_dir, robot=False,
                        realtime=any("narrate" in t for t in before))
    try:
        told = threading.Event()
        agent.subscribe(lambda e: e.story is not None and e.story.kind == "sentence_started" and told.set())
        for text in before:
            agent.handle("x", text)
            if "narrate" in text:
                assert told.wait(60), "the story's first sentence is told"
        mark = len(agent.engine.events("x"))
        result = agent.handle("x", turn)
        assert [a.name for a in result.actions] == [name]
        reported = [e.name for e in agent.engine.events("x")[mark:] if isinstance(e, OutcomeReported)]
        decl = A.DECLARATIONS[name]
        if event is None:
            assert not [r for r in reported if r in (decl.success, decl.failure)], reported
        else:
            assert event in reported, (reported, result.replies)
            said = [r for r in result.replies if r.startswith(f"EVENT {event}")]
            assert said, result.replies
            if event == decl.failure:
                assert len(said[0]) > len(f"EVENT {event} "), "the failure's message is in its predicate"
        if check is not None:
            assert check(agent.kb)
            from narrob_agent.ontology import open_kb
            assert check(open_kb(tmp_path / "kb")), "the change is saved"
    finally:
        close = getattr(agent, "close", None)
        if close is not None:
            close()
