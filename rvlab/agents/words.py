"""A person's words -> checks through the model, piece by piece, with the guards built by rvlab.

Why pieces: the small model, asked for a whole request of two clauses, adds checks neither clause asks for (an
object of one clause into the box of the other, a tower for a row) and those contradict what was asked, so the
request is refused or, worse, verified as the wrong goal (`rvlab bench words --no-rules`, issue 29). A request
is therefore cut where a clause ends in every request (a sentence's end, a semicolon, "then": `strong_pieces`),
each piece the phrase rules read whole is taken from them with no call, and only the other pieces are asked of
the model, one call each (the same request prompt: a piece is a request). A piece that refers back ("then put
cube_blue where it was") is read by the rules with the one object of the piece before that makes it read, or
asked with that piece's object in place of "it" when it named one and the piece names none before the pronoun
(`clauses.referents`), since the model sees one piece at a time. Why the guards are rvlab's: "everything
else stays" is a convention, not something a person says, and a model that writes it lists the wrong objects; so
the model writes what a piece says and `joined` builds the one `unchanged` for the whole request from what every
piece moves, exactly as for a request the rules read (rvlab.goals.phrases.clauses).

A piece the model cannot turn into valid checks refuses the request with that piece named; pieces that contradict
each other are refused with the goal solver's reason. A request of one piece is one call, as before, and keeps
the model's own checks when the guard built for them does not fit the scene.

The entry for a task a person types in the lab is `proposal_from_user_text` (JSON as a proposal, the phrase rules
for the whole request, then the pieces as above); a given task (a task file, a suite, `rvlab solve`) comes
through rvlab.tasks.given, which records where its checks came from.

API: `derive_words(request, observation, completed, llm=, settings=, library=, on_token=, rules=)`,
`proposal_from_user_text(text, observation, completed, llm=, settings=, library=, on_token=)`.
"""

from __future__ import annotations

import re
from typing import Any, Iterable, Mapping, Sequence

from rvlab.agents import prompts
from rvlab.agents.curriculum import Curriculum, parse_proposal, validate_proposal
from rvlab.agents.llm.base import LLMBackend, TokenCallback
from rvlab.agents.proposal import ProposalResult, TaskProposal, user_proposal, user_task_name
from rvlab.config import Settings
from rvlab.goals.phrases.clauses import (PRONOUN, Clause, joined, read_request, referents, request_text,
                                         strong_pieces, with_referent, written_clause)
from rvlab.goals.phrases.relational import KIND_WORDS
from rvlab.goals.phrases.requests import checks_from_request, read_clause
from rvlab.goals.solver import conflict

__all__ = ["derive_words", "proposal_from_user_text"]

Obs = Mapping[str, Any]


def derive_words(request: str, observation: Obs, completed: Sequence[str] = (), *, llm: LLMBackend,
                 settings: Settings, library: Iterable[Any] = (), on_token: TokenCallback | None = None,
                 rules: bool = True) -> ProposalResult:
    """The task of `request` with checks from the model for the pieces the phrase rules do not read (`rules=False`:
    for every piece), joined with the guards into one goal; every call in `calls`, every selector and referring
    phrase resolved in `selected`. No proposal (and the reason in `problems`) when a piece gets no valid checks
    or the pieces cannot hold together."""
    library = list(library)
    pieces = strong_pieces(request_text(request))
    whole = len(pieces) < 2
    result = ProposalResult(None, [])
    clauses: list[Clause] = []
    own: TaskProposal | None = None  # the model's own proposal of a one-piece request, as validated when asked
    repairs: list[str] = []  # the mends made to the model's checks (rvlab.goals.repair)
    named: list[str] = []  # what the piece before named: what a later piece's "it" may be
    for piece in [request.strip()] if whole else pieces:
        said: list[str] = []
        reading = read_request(piece, observation, read_clause, said) if rules and not whole else None
        if reading is None and clauses and PRONOUN.search(piece):
            if rules:  # the rules read it with the one object that makes it read
                read = [(v, r) for v in {with_referent(piece, n) for n in named}
                        if (r := read_request(v, observation, read_clause, said)) is not None]
                if len(read) == 1:
                    (piece, reading), = read
            if reading is None and len(named) == 1 and not _named_before_pronoun(piece, observation):
                piece = with_referent(piece, named[0])  # the model is told which object: the one named before
        if reading is not None:
            clauses += reading
            result.selected += said
            named = referents([c for clause in reading for c in clause.checks])
            continue
        asked = Curriculum(llm, settings).propose(observation, library, completed, (), request=piece,
                                                  on_token=on_token, part=not whole)
        result.calls += asked.calls
        result.rejected += asked.rejected
        if asked.proposal is None:
            result.problems = list(asked.problems) if whole else [f'in "{piece}": {p}' for p in asked.problems]
            return result
        result.selected += asked.selected
        repairs += asked.proposal.repairs
        own = asked.proposal
        clauses.append(written_clause(asked.proposal.checks))
        named = referents(clauses[-1].checks)
    checks = joined(clauses, observation)
    proposal = user_proposal(request, checks, completed) if checks is not None else None
    problems = validate_proposal(proposal, observation, completed) if proposal is not None else [
        "the pieces of the request give no goal together: nothing moves, or two pieces let different objects move"]
    if problems and whole and own is not None:  # the model's reading as it wrote it (none: critic-only)
        proposal, problems = own, []
    if problems:
        result.problems = _why_not(clauses, observation) or problems
        return result
    proposal.repairs = repairs
    result.proposal = proposal
    return result


def _named_before_pronoun(piece: str, observation: Obs) -> bool:
    """Does the piece name an object before its first "it" (a name, a colour, a noun of kind)? Then that "it" may
    be the piece's own ("put cube_blue where it was", "keep cube_blue where it is"), and only the rules, which
    try each reading, decide it."""
    m = PRONOUN.search(piece)
    objects = observation.get("objects") or {}
    words = {n.lower() for n in objects} | {str(o.get("color", "")).lower() for o in objects.values()} | set(KIND_WORDS)
    return m is not None and bool(set(re.findall(r"[a-z0-9_]+", piece[:m.start()].lower())) & words)


def _why_not(clauses: Sequence[Clause], observation: Obs) -> list[str]:
    """The goal solver's reason the pieces' checks cannot hold together, else []."""
    said = [dict(c) for clause in clauses for c in clause.checks]
    found = conflict(said, observation)
    return [f"the parts of the request cannot hold together: {found.text}"] if found else []


def proposal_from_user_text(text: str, observation: Obs, completed: Sequence[str] = (), *,
                            llm: LLMBackend | None = None, settings: Settings | None = None,
                            library: Iterable[Any] = (), on_token: TokenCallback | None = None) -> ProposalResult:
    """A task a person typed: JSON is parsed as a proposal; common phrasings ("stack the red cube on the
    green one", "put cube_blue in the box", "move cube_red to 0.5, 0.1") get checks without an LLM;
    anything else goes to the model piece by piece (`derive_words`) when one is given, else becomes a task
    without checks (judged by the LLM critic alone, which the verdict records)."""
    stripped = text.strip()
    if stripped.startswith("{"):
        proposal, problems = parse_proposal(stripped, observation, completed, require_checks=False, source="user")
        return ProposalResult(proposal, problems)
    if not stripped:
        return ProposalResult(None, ["the task text is empty"])
    checks = checks_from_request(stripped, observation)
    if checks is not None:
        proposal = user_proposal(stripped, checks, completed)
        problems = validate_proposal(proposal, observation, completed)
        if not problems or llm is None or settings is None:
            return ProposalResult(None if problems else proposal, problems)
        # the rule's checks do not fit this scene: the model reads the request (as rvlab.tasks.given does)
    if llm is not None and settings is not None:
        return derive_words(stripped, observation, completed, llm=llm, settings=settings, library=library,
                            on_token=on_token)
    proposal = TaskProposal(name=user_task_name(stripped, completed), description=prompts.one_line(stripped, 400),
                            success_criteria=prompts.one_line(stripped, 400), checks=[], difficulty=3, source="user")
    return ProposalResult(proposal, [])
