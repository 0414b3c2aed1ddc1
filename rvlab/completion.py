"""`rvlab completion bash|zsh|fish`: shell completion scripts generated from the argparse tree, so they
always match the options this version has.

Why generated here and not a library: shtab writes bash/zsh/tcsh but not fish, and argcomplete runs the
program on every Tab (a Python start each time) and needs a hook in the user's shell; the tree is small,
so a static script per shell is a few lines each. zsh uses the bash script through bashcompinit.

What is not in the tree, the names of skills, scenes and suites, the scripts ask rvlab for when Tab is
pressed on a value that takes one (`rvlab completion --names skills`): a listing of directories, no library,
index or simulator opened, so it stays a fraction of a second.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from dataclasses import dataclass, field
from typing import Any

from rvlab.choices import NAME_KINDS, SHELLS

PATH_METAVARS = ("FILE", "DIR", "RUN_DIR", "SKILL.py", "ARCHIVE.tar.gz", "PATH")
NAME_OPTIONS = {"--scene": "scenes", "--suite": "suites"}
"""Options whose value is a name rvlab knows (a path works too: file names are offered once one has a `/`)."""
NAME_POSITIONALS = {("skills", "show"): "skills", ("skills", "rm"): "skills", ("skills", "deps"): "skills",
                    ("skills", "verify"): "skills", ("scene", "show"): "scenes"}
"""Commands whose positional argument is a stored skill's or a scene's name."""


@dataclass
class Node:
    """One command level: its options, their fixed choices, which take a path, and its subcommands."""

    options: list[str] = field(default_factory=list)
    choices: dict[str, list[str]] = field(default_factory=dict)
    paths: list[str] = field(default_factory=list)  # options whose value is a file or directory
    takes_value: list[str] = field(default_factory=list)
    help: dict[str, str] = field(default_factory=dict)
    positional_choices: list[str] = field(default_factory=list)  # e.g. `completion bash|zsh|fish`
    names: dict[str, str] = field(default_factory=dict)  # option -> the kind of name it takes (NAME_KINDS)
    positional_names: str = ""  # the kind of name its positional argument is, if any
    subcommands: dict[str, "Node"] = field(default_factory=dict)


def tree(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()) -> Node:
    node = Node(positional_names=NAME_POSITIONALS.get(path, ""))
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help or "" for a in action._choices_actions}
            for name, sub in action.choices.items():
                node.subcommands[name] = tree(sub, path + (name,))
                node.help[name] = helps.get(name, "")
            continue
        if not action.option_strings and action.choices:
            node.positional_choices += [str(c) for c in action.choices]
        for opt in action.option_strings:
            if opt in NAME_OPTIONS:
                node.names[opt] = NAME_OPTIONS[opt]
            node.options.append(opt)
            node.help[opt] = action.help or ""
            if action.nargs != 0:
                node.takes_value.append(opt)
            if action.choices:
                node.choices[opt] = [str(c) for c in action.choices]
            elif any(m in str(action.metavar or "") for m in PATH_METAVARS):
                node.paths.append(opt)
    return node


def _levels(node: Node, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Node]]:
    out = [(path, node)]
    for name, sub in node.subcommands.items():
        out += _levels(sub, path + (name,))
    return out


def bash_script(root: Node, prog: str = "rvlab") -> str:
    """A bash completion function: finds the subcommand path typed so far, then offers its subcommands and
    options, an option's choices, or file names for options that take a path."""
    cases, values = [], []
    for path, node in _levels(root):
        key = " ".join(path)
        words = " ".join(list(node.subcommands) + node.positional_choices + node.options)
        leaf = "" if node.subcommands or node.positional_choices else " leaf=1"  # a leaf's positionals are often paths
        if node.positional_names:
            leaf = f" leaf={node.positional_names}"
        cases.append(f"        {shlex.quote(key)}) words={shlex.quote(words)}{leaf} ;;")
        for opt in node.takes_value:
            if opt in node.choices:
                action = f"COMPREPLY=($(compgen -W {shlex.quote(' '.join(node.choices[opt]))} -- \"$cur\"))"
            elif opt in node.names:
                action = f"_{prog}_names {node.names[opt]}"
            elif opt in node.paths:
                action = 'COMPREPLY=($(compgen -f -- "$cur"))'
            else:
                action = "COMPREPLY=()"
            values.append(f"        {shlex.quote(key + '|' + opt)}) {action}; return ;;")
    subs = {" ".join(p): " ".join(n.subcommands) for p, n in _levels(root) if n.subcommands}
    sub_cases = "\n".join(f"            {shlex.quote(k)}) subs={shlex.quote(v)} ;;" for k, v in subs.items())
    takes = " ".join(sorted({o for _, n in _levels(root) for o in n.takes_value}))
    return f"""# bash completion for {prog} (generated by `{prog} completion bash`)
_{prog}_names() {{  # names of one kind ({' '.join(NAME_KINDS)}), asked of {prog}; file names once a / is typed
    COMPREPLY=($(compgen -W "$(command {prog} completion --names "$1" 2>/dev/null)" -- "$cur"))
    if [[ "$cur" == */* ]]; then COMPREPLY+=($(compgen -f -- "$cur")); fi
}}
_{prog}_complete() {{
    local cur="${{COMP_WORDS[COMP_CWORD]}}" prev="${{COMP_WORDS[COMP_CWORD-1]}}"
    local path="" word subs i takes=" {takes} "
    for ((i = 1; i < COMP_CWORD; i++)); do
        word="${{COMP_WORDS[i]}}"
        if [[ "$takes" == *" $word "* ]]; then ((i++)); continue; fi
        [[ "$word" == -* ]] && continue
        case "$path" in
{sub_cases}
            *) subs="" ;;
        esac
        if [[ " $subs " == *" $word "* ]]; then path="${{path:+$path }}$word"; fi
    done
    case "$path|$prev" in
{chr(10).join(values)}
    esac
    local words="" leaf=""
    case "$path" in
{chr(10).join(cases)}
    esac
    if [[ "$cur" == -* || -z "$leaf" ]]; then
        COMPREPLY=($(compgen -W "$words" -- "$cur"))
    elif [[ "$leaf" != 1 ]]; then
        _{prog}_names "$leaf"
    else
        COMPREPLY=($(compgen -W "$words" -- "$cur") $(compgen -f -- "$cur"))
    fi
}}
complete -o filenames -F _{prog}_complete {prog}
"""


def zsh_script(root: Node, prog: str = "rvlab") -> str:
    """The bash script through bashcompinit. compinit is the user's to run (once, in ~/.zshrc, with their own
    options and cache); running it again here would redo it and reset their setup, so without it the script
    only says what to add."""
    return (f"# zsh completion for {prog} (generated by `{prog} completion zsh`): the bash script via "
            "bashcompinit; needs compinit run first (in ~/.zshrc)\n"
            "if (( ! $+functions[compdef] )); then\n"
            f"    print -u2 '{prog} completion: run `autoload -U compinit && compinit` in ~/.zshrc before this'\n"
            "    return 1\n"
            "fi\n"
            "autoload -U +X bashcompinit && bashcompinit\n"
            + bash_script(root, prog))


def _fish_quote(text: str) -> str:
    return "'" + text.replace("\\", "\\\\").replace("'", "\\'") + "'"


def _fish_names(prog: str, kind: str) -> str:
    """A fish command substitution that asks rvlab for the names of one kind when Tab is pressed."""
    return f"(command {prog} completion --names {kind} 2>/dev/null)"


def fish_script(root: Node, prog: str = "rvlab") -> str:
    """`complete` lines conditioned on the subcommand path (a helper function computes it)."""
    subs = {" ".join(p): list(n.subcommands) for p, n in _levels(root) if n.subcommands}
    takes = sorted({o for _, n in _levels(root) for o in n.takes_value})
    lines = [f"# fish completion for {prog} (generated by `{prog} completion fish`)",
             f"function __{prog}_path",
             "    set -l tokens (commandline -opc)",
             "    set -l path",
             f"    set -l takes {' '.join(takes)}",
             "    set -l skip 0",
             "    for token in $tokens[2..-1]",
             "        if test $skip = 1; set skip 0; continue; end",
             "        if contains -- $token $takes; set skip 1; continue; end",
             "        if string match -q -- '-*' $token; continue; end",
             "        switch (string join ' ' $path)"]
    for key, names in subs.items():
        lines.append(f"            case {_fish_quote(key)}")
        lines.append(f"                if contains -- $token {' '.join(names)}; set path $path $token; end")
    lines += ["        end", "    end", "    string join ' ' $path", "end", "",
              f"complete -c {prog} -f"]
    for path, node in _levels(root):
        typed = " ".join(path)
        cond = "-n " + _fish_quote(f'test (__{prog}_path) = "{typed}"')
        for name in node.subcommands:
            lines.append(f"complete -c {prog} {cond} -a {_fish_quote(name)} -d {_fish_quote(node.help[name][:60])}")
        if node.positional_choices:
            lines.append(f"complete -c {prog} {cond} -a {_fish_quote(' '.join(node.positional_choices))}")
        if node.positional_names:
            lines.append(f"complete -c {prog} {cond} -a {_fish_quote(_fish_names(prog, node.positional_names))}")
        for opt in node.options:
            flag = f"-l {opt[2:]}" if opt.startswith("--") else f"-s {opt[1:]}"
            extra = ""
            if opt in node.choices:
                extra = f" -x -a {_fish_quote(' '.join(node.choices[opt]))}"
            elif opt in node.names:
                extra = f" -r -a {_fish_quote(_fish_names(prog, node.names[opt]))}"
            elif opt in node.paths:
                extra = " -r -F"
            elif opt in node.takes_value:
                extra = " -x"
            lines.append(f"complete -c {prog} {cond} {flag}{extra} -d {_fish_quote(node.help[opt][:60])}")
    return "\n".join(lines) + "\n"


def names(kind: str, settings: Any) -> list[str]:
    """The names a value of `kind` may be (NAME_KINDS): stored skills (directories of the library that hold a
    version's code), scenes and suites (their files), read from the file system only."""
    if kind == "scenes":
        from rvlab.sim.scene import scene_files

        return list(scene_files())
    if kind == "suites":
        from rvlab.tasks.suites import suites_dir

        return sorted(p.stem for p in suites_dir().glob("*.toml"))
    from rvlab.library import dirlayout

    try:
        folders = [d for d in (settings.library_dir / dirlayout.SKILLS_DIR).iterdir() if d.is_dir()]
        return sorted(d.name for d in folders
                      if any(dirlayout.VERSION_FILE_RE.match(f.name) and f.suffix == ".py" for f in d.iterdir()))
    except OSError:  # no library yet, or one this user cannot read: nothing to offer
        return []


def cmd_completion(args: argparse.Namespace, settings: Any) -> int:
    from rvlab.usage import UsageError

    if args.names:
        sys.stdout.write("".join(f"{name}\n" for name in names(args.names, settings)))
        return 0
    if args.shell is None:
        raise UsageError("completion: give a shell (bash, zsh or fish)")
    root = tree(args.build_parser())  # cli.py hands over its parser builder (it dispatches here)
    script = {"bash": bash_script, "zsh": zsh_script, "fish": fish_script}[args.shell](root)
    sys.stdout.write(script)
    return 0
