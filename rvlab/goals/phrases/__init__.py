"""The phrase rules: the phrasings a person most often types, read into checks without an LLM.

Part of the goal model because what a rule says is a goal: each rule builds checks from the predicate registry,
resolves object references against the scene (rvlab.goals.selectors) and leaves a request whose clauses
contradict to the solver's own satisfiability check. `requests` is the entry (`checks_from_request`);
`clauses` cuts a request into clauses, `relational` and `order` read the clauses the table of `requests` does not.
"""
