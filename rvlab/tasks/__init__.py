"""Tasks that people give rvlab: task files and held-out suites (data, never seen by the prompts).

`taskfile` reads a TOML/JSON task file into `TaskSpec`s; `suites` finds the suites under `scenes/suites/`;
`given` turns a spec into a validated `TaskProposal` against the scene it will run in (checks given, from the
phrase rules, or from the LLM).
"""
