#!/usr/bin/env python3
"""Finds import cycles between the modules of each crate in the workspace.

A module A *uses* a module B when a file of A (outside `#[cfg(test)]` code and comments) names a
path into B: `crate::b::…`, `super::b::…`, `self::b::…`, or a name that a module re-exports from B
(`pub use b::Thing;` makes `crate::Thing` a use of `b`). At every level of a crate's module tree,
the children of one parent must not use each other in a cycle (directly or through a chain):
`envelope → message → mode → envelope` among a crate's top-level modules is a cycle; `a::x → b`
and `b → a` is one between `a` and `b`.

Usage: tools/module_cycles.py [WORKSPACE_DIR]   (default: the current directory)
Exit status 1 and one line per cycle when there is any; 0 and "no module cycles" otherwise.
"""

import os
import re
import sys


def crate_dirs(root):
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in ("target", ".git", "node_modules", "fuzz")]
        if "Cargo.toml" in filenames and os.path.isdir(os.path.join(dirpath, "src")):
            yield dirpath


def module_path(src, path):
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("lib", "main", "mod"):
        rel = rel[:-1]
    return tuple(rel)


def strip(text):
    """Drops comments and everything from the first `#[cfg(test)]` on (test modules)."""
    cut = text.find("#[cfg(test)]")
    if cut >= 0:
        text = text[:cut]
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    return text


def expand_group(prefix, body):
    """`a::{b, c::{d, e}}` → [a::b, a::c::d, a::c::e]."""
    out, depth, item = [], 0, ""
    for ch in body + ",":
        if ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
        if ch == "," and depth == 0:
            item = item.strip()
            if item:
                m = re.match(r"^([\w:]*?)::\{(.*)\}$", item, flags=re.S)
                if m:
                    out += expand_group(prefix + m.group(1).split("::"), m.group(2))
                else:
                    out.append(prefix + item.split(" as ")[0].strip().split("::"))
            item = ""
        else:
            item += ch
    return out


PATH = re.compile(r"\b(crate|super|self)((?:::\w+)*)(::\{)?")


def paths_in(text):
    """Every `crate::…`, `super::…`, `self::…` path, groups expanded."""
    out = []
    for m in PATH.finditer(text):
        head = [m.group(1)] + [s for s in m.group(2).split("::") if s]
        if m.group(3):
            start, depth, i = m.end(), 1, m.end()
            while i < len(text) and depth:
                depth += {"{": 1, "}": -1}.get(text[i], 0)
                i += 1
            out += expand_group(head, text[start : i - 1])
        else:
            out.append(head)
    return out


def absolute(module, path):
    """Resolves a path's `crate`/`super`/`self` head against the module it is written in."""
    if not path:
        return None
    head, rest = path[0], path[1:]
    if head == "crate":
        base = ()
    elif head == "self":
        base = module
    elif head == "super":
        base = module[:-1]
        while rest and rest[0] == "super":
            base, rest = base[:-1], rest[1:]
    else:
        return None
    return base + tuple(s for s in rest if s != "self")


def analyse(crate):
    src = os.path.join(crate, "src")
    files = {}
    for dirpath, _, filenames in os.walk(src):
        for f in filenames:
            if f.endswith(".rs") and not (dirpath.endswith(os.sep + "bin") or os.path.basename(dirpath) == "bin"):
                p = os.path.join(dirpath, f)
                files[module_path(src, p)] = strip(open(p, encoding="utf-8").read())
    modules = set(files)
    # Inline `mod name {` blocks count as their own modules.
    for mod, text in list(files.items()):
        for m in re.finditer(r"\bmod\s+(\w+)\s*\{", text):
            modules.add(mod + (m.group(1),))
    # Re-exports: `pub use x::Y;` in module M makes M::Y a name of the module x resolves to.
    reexports = {}
    for mod, text in files.items():
        for m in re.finditer(r"\bpub(?:\([\w:]+\))?\s+use\s+([^;]+);", text):
            spec = m.group(1).strip()
            g = re.match(r"^([\w:]*?)::\{(.*)\}$", spec, flags=re.S)
            items = expand_group(g.group(1).split("::"), g.group(2)) if g else [spec.split(" as ")[0].split("::")]
            alias_spec = spec.split(" as ")
            for it in items:
                it = [s for s in it if s]
                if not it:
                    continue
                if it[0] not in ("crate", "super", "self"):
                    it = ["self"] + it
                target = absolute(mod, it)
                if target is None:
                    continue
                name = it[-1] if not (len(items) == 1 and len(alias_spec) == 2) else alias_spec[1].strip()
                reexports[mod + (name,)] = target

    def owner(path):
        """The deepest known module a path points into, following re-exports."""
        seen = 0
        while path is not None and seen < 8:
            seen += 1
            best = ()
            for i in range(len(path), 0, -1):
                if path[:i] in modules:
                    best = path[:i]
                    break
            nxt = path[: len(best) + 1]
            if len(path) > len(best) and nxt in reexports:
                path = reexports[nxt] + path[len(best) + 1 :]
                continue
            return best
        return ()

    edges = set()
    for mod, text in files.items():
        for p in paths_in(text):
            target = absolute(mod, p)
            if target is None:
                continue
            t = owner(target)
            if t and t != mod:
                edges.add((mod, t))
    return edges


def cycles_at_each_level(edges):
    """For every parent module, the strongly connected sets (of 2 or more) among its children."""
    found = []
    parents = {a[:i] for e in edges for a in e for i in range(len(a))}
    for parent in sorted(parents):
        n = len(parent)
        graph = {}
        for a, b in edges:
            if a[:n] == parent and b[:n] == parent and len(a) > n and len(b) > n and a[n] != b[n]:
                graph.setdefault(a[n], set()).add(b[n])
        for scc in tarjan(graph):
            if len(scc) > 1:
                found.append((parent, sorted(scc), graph))
    return found


def tarjan(graph):
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]
    nodes = set(graph) | {v for vs in graph.values() for v in vs}

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            out.append(scc)

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else "."
    bad = 0
    for crate in sorted(crate_dirs(root)):
        name = os.path.relpath(crate, root)
        for parent, scc, graph in cycles_at_each_level(analyse(crate)):
            where = "::".join(parent) or "crate root"
            arrows = "; ".join(f"{a} -> {', '.join(sorted(graph[a] & set(scc)))}" for a in scc)
            print(f"{name}: cycle among the modules of {where}: {arrows}")
            bad += 1
    if bad:
        print(f"{bad} module cycle(s)")
        return 1
    print("no module cycles")
    return 0


if __name__ == "__main__":
    sys.exit(main())
