"""The skill library: verified skills as files (the truth) plus a rebuildable Qdrant index over descriptions.

Modules, one job each: `skillfile` (read a skill's declarations with ast), `records` (sidecar data),
`atomic` (crash-safe writes), `dirlayout` (paths, quarantine), `store` (SkillLibrary: opening a directory,
the sandbox's SkillSource; assembled from `reading` (files -> verified records and code), `writing`
(versions, sidecars, removal; locked and atomic), `indexing` (the vector index, shared-library glue,
search) and `refs` (`name@N`, which version a bare name means)), `embeddings` (offline MiniLM, lazy),
`index` (Qdrant local or server), `seeds`, `deps`, `doctor`, `archive`, `verification` (the only module that touches the sandbox and the
simulator) and `commands` (`rvlab skills ...`). Nothing here imports textual or rich, and importing this
package is cheap: torch and qdrant-client load on first use.
"""
