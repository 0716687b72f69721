#!/usr/bin/env python3
"""Every `physics.md §n` in the tree names a section of docs/physics.md, and every
function in that page's index exists in core/ or server/.

usage: check_physics_refs.py SOURCE_DIR

A reference is "physics.md" followed by one or more section numbers: §4.3,
§1b, §§2.1-2.3, §2.1–2.3, "§4.4, §4.5", or a bare "physics.md 3.6" as in the
preset descriptions; in JSON files the section sign may be written \\u00a7.
Inside docs/physics.md a bare "§n" is a reference to the page itself, except
after a paper tag such as "[A §5]" or "[H] §4.1", which cites the paper.
Exit status 0 when everything resolves, 1 with one line per problem."""
import os
import re
import sys

SCAN = ["core", "server", "web", "docs", "tests", "scenarios", "README.md", "CONTRIBUTING.md"]
SKIP_DIRS = {"node_modules", ".git"}
# The checker's own test input, with references that must fail.
SKIP_PATHS = {os.path.join("tests", "lint", "fixtures")}
TEXT_EXT = {".c", ".h", ".md", ".js", ".mjs", ".html", ".css", ".json", ".py", ".sh",
            ".txt", ".cmake"}
SIGN = r"(?:§|\\u00a7)"
SEC = r"(?:\d+[a-z]?(?:\.\d+)?)"
DASH = r"\s*(?:-|–|\\u2013)\s*"
ITEM = SIGN + r"*\s*(" + SEC + r")(?:" + DASH + SIGN + r"*\s*(" + SEC + r"))?"
FIRST = re.compile(r"physics\.md\s+(?=" + SIGN + r"|\d)")
ITEM_RE = re.compile(ITEM)
# After the first item, further items must carry their own section sign.
NEXT_RE = re.compile(r"\s*(?:,|and|&|/|;)\s*(?=" + SIGN + ")")
SELF_RE = re.compile(r"(\[[A-Z]\]?\s*)?" + SIGN + "+" + r"\s*(" + SEC + r")(?:" + DASH +
                     SIGN + r"*\s*(" + SEC + r"))?")
HEADING_RE = re.compile(r"^#{2,4}\s+(\d+[a-z]?(?:\.\d+)?)\.?\s")
INDEX_HEADING = "## Index: sections to functions"
FUNC_RE = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)\(\)`")


def sections(physics_text):
    found = set()
    for line in physics_text.splitlines():
        m = HEADING_RE.match(line)
        if m:
            found.add(m.group(1))
    return found


def refs_in(text):
    """(line number, section) for every physics.md reference in text."""
    out = []
    for m in FIRST.finditer(text):
        pos = m.end()
        line = text.count("\n", 0, m.start()) + 1
        while True:
            it = ITEM_RE.match(text, pos)
            if not it:
                break
            out.extend((line, s) for s in it.groups() if s)
            pos = it.end()
            sep = NEXT_RE.match(text, pos)
            if not sep:
                break
            pos = sep.end()
    return out


def self_refs(text):
    out = []
    for m in SELF_RE.finditer(text):
        if m.group(1):  # [A §5], [H] §4.1: the paper's own sections
            continue
        line = text.count("\n", 0, m.start()) + 1
        out.extend((line, s) for s in m.groups()[1:] if s)
    return out


def files(root):
    for entry in SCAN:
        path = os.path.join(root, entry)
        if os.path.isfile(path):
            yield path
        elif os.path.isdir(path):
            for d, dirs, names in os.walk(path):
                dirs[:] = sorted(x for x in dirs if x not in SKIP_DIRS and
                                 os.path.relpath(os.path.join(d, x), root) not in SKIP_PATHS)
                for n in sorted(names):
                    if os.path.splitext(n)[1] in TEXT_EXT:
                        yield os.path.join(d, n)


def defined_functions(root):
    """Names with a definition at column 0 in core/ and server/ C sources:
    `type name(args...)` then `{`, not a prototype and not a call."""
    names = set()
    head = re.compile(r"^[A-Za-z_][^;{}()\n]*?\b([A-Za-z_][A-Za-z0-9_]*)\s*\(", re.M)
    for sub in ("core", "server"):
        for d, dirs, fnames in os.walk(os.path.join(root, sub)):
            dirs[:] = [x for x in dirs if x not in SKIP_DIRS]
            for n in fnames:
                if not n.endswith((".c", ".h")):
                    continue
                with open(os.path.join(d, n), encoding="utf-8", errors="replace") as f:
                    src = f.read()
                for m in head.finditer(src):
                    depth, i = 1, m.end()
                    while i < len(src) and depth:
                        depth += {"(": 1, ")": -1}.get(src[i], 0)
                        i += 1
                    rest = src[i:i + 200].lstrip()
                    if rest.startswith("{"):
                        names.add(m.group(1))
    return names


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "."
    problems = []
    physics_path = os.path.join(root, "docs", "physics.md")
    try:
        with open(physics_path, encoding="utf-8") as f:
            physics = f.read()
    except OSError as e:
        print("docs/physics.md: cannot read: %s" % e)
        return 1
    have = sections(physics)
    if not have:
        problems.append("docs/physics.md: no numbered sections found")
    n_refs = 0
    for path in files(root):
        rel = os.path.relpath(path, root)
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
        found = refs_in(text)
        if rel == os.path.join("docs", "physics.md"):
            found += self_refs(text)
        for line, sec in found:
            n_refs += 1
            if sec not in have:
                problems.append("%s:%d: physics.md §%s: no such section in docs/physics.md"
                                % (rel, line, sec))
    # The index: every function it names must exist.
    at = physics.find(INDEX_HEADING)
    if at < 0:
        problems.append("docs/physics.md: no '%s' section" % INDEX_HEADING)
        funcs = []
    else:
        index = physics[at:]
        funcs = FUNC_RE.findall(index)
        if not funcs:
            problems.append("docs/physics.md: the index names no functions")
        indexed = set()
        for line in index.splitlines():
            m = re.match(r"^\|\s*([0-9][0-9a-z.]*|Conventions)\s*\|", line)
            if m:
                indexed.add(m.group(1))
        for sec in sorted(have - indexed):
            problems.append("docs/physics.md: section %s is missing from the index" % sec)
    defined = defined_functions(root)
    for name in sorted(set(funcs)):
        if name not in defined:
            problems.append("docs/physics.md index: %s() is not defined in core/ or server/"
                            % name)
    for p in problems:
        print(p)
    print("%d references to %d sections, %d indexed functions: %s"
          % (n_refs, len(have), len(set(funcs)), "ok" if not problems else
             "%d problem(s)" % len(problems)))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
