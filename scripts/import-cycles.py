#!/usr/bin/env python3
"""Import cycles between the files of src/ (python3, no dependencies).

Reads every module reachable from src/lib.rs and src/main.rs through `mod` declarations,
resolves each path a file uses to the file that defines it, and prints every cycle of
files that use each other (pairs and longer). Exit status 1 when there is one, else 0.

What counts as "file A uses file B":
- a `use` of a path that resolves into B: `use crate::…`, `use super::…`, `use self::…`,
  `use child::…` (a submodule declared in A), brace groups expanded;
- a path in the code that resolves into B: `crate::x::f()`, `super::x::T`, `child::item`.
Not counted: `mod child;` declarations, and `pub use` / `pub(crate) use` of a path inside A's
own submodules (a parent re-exporting its children is a declaration, not a dependency).
A path through a module's `use` (a re-export or a plain import) is followed to the file that
really defines the item, so a child that uses `crate::render::Scene` depends on scene.rs, not
on render/mod.rs. Paths in
comments and strings are ignored; `mod name { … }` blocks inside a file are that file.

Usage: python3 scripts/import-cycles.py [SRC_DIR]   (default: src next to this script's parent)
"""

import os
import re
import sys

ROOTS = ("lib.rs", "main.rs")
LIB_CRATE = "asg"


def strip(text):
    """Comments, strings and char literals blanked out (newlines kept, so lines still count)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "r" and re.match(r'r#*"', text[i:]) and not _ident_before(text, i):
            m = re.match(r'r(#*)"', text[i:])
            end = text.find('"' + m.group(1), i + len(m.group(0)))
            j = n if end < 0 else end + 1 + len(m.group(1))
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == "'":
            m = re.match(r"'(\\u\{[0-9a-fA-F]+\}|\\x[0-9a-fA-F]{2}|\\.|[^\\'])'", text[i:])
            if m:
                out.append(" " * len(m.group(0)))
                i += len(m.group(0))
            else:  # a lifetime
                out.append(c)
                i += 1
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _ident_before(text, i):
    return i > 0 and (text[i - 1].isalnum() or text[i - 1] == "_")


def split_as(raw):
    """The use tree with ` as name` renames kept apart: returns [(path, exported_name)]."""
    out = []
    text = re.sub(r"\s+", " ", raw)

    def walk(prefix, s):
        depth, start, parts = 0, 0, []
        for k, ch in enumerate(s):
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            elif ch == "," and depth == 0:
                parts.append(s[start:k])
                start = k + 1
        parts.append(s[start:])
        for p in parts:
            p = p.strip()
            if not p:
                continue
            brace = p.find("{")
            if brace >= 0:
                head = [x.strip() for x in p[:brace].split("::") if x.strip()]
                walk(prefix + head, p[brace + 1 : p.rindex("}")])
                continue
            m = re.match(r"(.*?)\s+as\s+([A-Za-z_][A-Za-z0-9_]*)$", p)
            path_s, alias = (m.group(1), m.group(2)) if m else (p, None)
            segs = [x.strip() for x in path_s.split("::") if x.strip()]
            if segs == ["self"]:
                segs = []
            full = prefix + segs
            if full:
                out.append((full, alias or full[-1]))

    walk([], text)
    return out


class Module:
    def __init__(self, path, file, is_dir_owner):
        self.path = path  # tuple of segments, () for a crate root
        self.file = file
        self.is_dir_owner = is_dir_owner  # lib.rs / main.rs / mod.rs: children live beside it
        self.children = {}  # name -> Module
        self.reexports = {}  # exported name -> absolute path (list)


def line_of(text, pos):
    return text.count("\n", 0, pos) + 1


class Crate:
    def __init__(self, src, root_file, name):
        self.src = src
        self.name = name
        self.files = {}  # file -> stripped text
        self.modules = {}  # path tuple -> Module
        self.root = self.load(root_file, (), True)

    def load(self, file, path, is_dir_owner):
        mod = Module(path, file, is_dir_owner)
        self.modules[path] = mod
        if file not in self.files:
            with open(file, encoding="utf-8") as f:
                self.files[file] = strip(f.read())
        self.scan_mods(mod, self.files[file])
        return mod

    def child_file(self, parent, name):
        if parent.is_dir_owner:
            base = os.path.dirname(parent.file)
        else:
            base = parent.file[: -len(".rs")]
        for cand, owner in ((os.path.join(base, name + ".rs"), False),
                            (os.path.join(base, name, "mod.rs"), True)):
            if os.path.exists(cand):
                return cand, owner
        return None, False

    def scan_mods(self, mod, text):
        """`mod x;` (a file) and `mod x { … }` (inline, this file) declared at the file's top level
        or inside inline modules."""
        stack = [(mod, -1)]  # (module, brace depth at which it closes)
        depth = 0
        for m in re.finditer(r"\bmod\s+([A-Za-z_][A-Za-z0-9_]*)\s*([;{])|[{}]", text):
            tok = m.group(0)
            if tok == "{":
                depth += 1
            elif tok == "}":
                depth -= 1
                if depth == stack[-1][1]:
                    stack.pop()
            else:
                name, kind = m.group(1), m.group(2)
                parent = stack[-1][0]
                if kind == ";":
                    file, owner = self.child_file(parent, name)
                    if file:
                        parent.children[name] = self.load(file, parent.path + (name,), owner)
                else:
                    inline = Module(parent.path + (name,), mod.file, False)
                    self.modules[inline.path] = inline
                    parent.children[name] = inline
                    stack.append((inline, depth))
                    depth += 1

    def _inline_scope(self, mod, text, pos):
        for name, child in mod.children.items():
            if child.file != mod.file:
                continue
            for m in re.finditer(r"\bmod\s+" + name + r"\s*\{", text):
                start = m.end() - 1
                end = matching_brace(text, start)
                if start < pos < end:
                    return self._inline_scope(child, text, pos)
        return mod

    def absolute(self, mod, segs):
        """A path as written in module `mod` -> absolute path segments (None if external)."""
        if not segs:
            return None
        head = segs[0]
        if head == "crate":
            return list(segs[1:])
        if head == "self":
            return list(mod.path) + list(segs[1:])
        if head == "super":
            base = list(mod.path)
            k = 0
            while k < len(segs) and segs[k] == "super":
                if not base:
                    return None
                base.pop()
                k += 1
            return base + list(segs[k:])
        if head in mod.children:
            return list(mod.path) + list(segs)
        return None

    def resolve(self, abs_path, hops=0):
        """Absolute path -> (module that defines it, rest of the path)."""
        mod = self.root
        k = 0
        while k < len(abs_path) and abs_path[k] in mod.children:
            mod = mod.children[abs_path[k]]
            k += 1
        rest = abs_path[k:]
        if rest and rest[0] in mod.reexports and hops < 16:
            return self.resolve(mod.reexports[rest[0]] + rest[1:], hops + 1)
        return mod, rest


def matching_brace(text, start):
    depth = 0
    for k in range(start, len(text)):
        if text[k] == "{":
            depth += 1
        elif text[k] == "}":
            depth -= 1
            if depth == 0:
                return k
    return len(text)


USE_RE = re.compile(r"(?<![A-Za-z0-9_])(pub(\s*\([^)]*\))?\s+)?use\s+([^;]*);")
PATH_RE = re.compile(
    r"(?<![A-Za-z0-9_:])((?:[A-Za-z_][A-Za-z0-9_]*)(?:\s*::\s*[A-Za-z_][A-Za-z0-9_]*)+)"
)


def is_descendant(path, of):
    return len(path) > len(of) and tuple(path[: len(of)]) == tuple(of)


def collect_reexports(crate):
    for file, text in crate.files.items():
        for m in USE_RE.finditer(text):
            mod = crate._inline_scope(file_module(crate, file), text, m.start())
            for segs, name in split_as(m.group(3)):
                if segs[-1] == "*":
                    continue
                ab = crate.absolute(mod, segs)
                if ab is not None:
                    mod.reexports[name] = ab


def file_module(crate, file):
    return min((m for m in crate.modules.values() if m.file == file), key=lambda m: len(m.path))


def edges(crate, lib=None):
    """{(file_a, file_b): [(line, path text)]} for every file that uses another."""
    found = {}
    for file, text in crate.files.items():
        top = file_module(crate, file)
        use_spans = []
        for m in USE_RE.finditer(text):
            use_spans.append((m.start(), m.end()))
            mod = crate._inline_scope(top, text, m.start())
            is_pub = bool(m.group(1))
            for segs, _ in split_as(m.group(3)):
                if segs and segs[-1] == "*":
                    segs = segs[:-1]
                add_edge(crate, lib, found, file, mod, segs, line_of(text, m.start()), is_pub)
        for m in PATH_RE.finditer(text):
            if any(a <= m.start() < b for a, b in use_spans):
                continue
            segs = [s.strip() for s in m.group(1).split("::")]
            mod = crate._inline_scope(top, text, m.start())
            add_edge(crate, lib, found, file, mod, segs, line_of(text, m.start()), False)
    return found


def add_edge(crate, lib, found, file, mod, segs, line, is_pub):
    if not segs:
        return
    target_crate = crate
    if segs[0] == LIB_CRATE and lib is not None and crate is not lib:
        ab = list(segs[1:])
        target_crate = lib
    else:
        ab = crate.absolute(mod, segs)
    if ab is None:
        return
    if is_pub and target_crate is crate and is_descendant(ab, mod.path):
        return  # a parent re-exporting its own submodule's item
    target, _ = target_crate.resolve(ab)
    if target.file == file:
        return
    found.setdefault((file, target.file), []).append((line, "::".join(segs)))


def cycles(graph):
    """Every elementary cycle (Johnson-style enumeration inside strongly connected components)."""
    nodes = sorted(set(graph) | {b for bs in graph.values() for b in bs})
    index = {n: k for k, n in enumerate(nodes)}
    result = []
    for start in nodes:
        s = index[start]
        stack = [(start, iter(sorted(graph.get(start, ()))))]
        path, on_path = [start], {start}
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                stack.pop()
                on_path.discard(path.pop())
                continue
            if index[nxt] < s:
                continue
            if nxt == start:
                result.append(list(path))
            elif nxt not in on_path and len(result) < 1000:
                path.append(nxt)
                on_path.add(nxt)
                stack.append((nxt, iter(sorted(graph.get(nxt, ())))))
    return result


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    src = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(here), "src")
    crates = []
    lib = None
    for root in ROOTS:
        path = os.path.join(src, root)
        if os.path.exists(path):
            c = Crate(src, path, root)
            collect_reexports(c)
            crates.append(c)
            if root == "lib.rs":
                lib = c
    found = {}
    for c in crates:
        for k, v in edges(c, lib).items():
            found.setdefault(k, []).extend(v)
    graph = {}
    for a, b in found:
        graph.setdefault(a, set()).add(b)
    rel = lambda f: os.path.relpath(f, os.path.dirname(src))
    nfiles = len({f for c in crates for f in c.files})
    cyc = cycles(graph)
    # group the cycles by the set of files they tangle (their strongly connected component)
    tangles = []
    for cy in cyc:
        for t in tangles:
            if t["files"] & set(cy):
                t["files"] |= set(cy)
                t["cycles"].append(cy)
                break
        else:
            tangles.append({"files": set(cy), "cycles": [cy]})
    merged = True
    while merged:  # a later cycle can join two groups
        merged = False
        for i in range(len(tangles)):
            for j in range(i + 1, len(tangles)):
                if tangles[i]["files"] & tangles[j]["files"]:
                    tangles[i]["files"] |= tangles[j]["files"]
                    tangles[i]["cycles"] += tangles.pop(j)["cycles"]
                    merged = True
                    break
            if merged:
                break
    for k, t in enumerate(tangles, 1):
        files = sorted(t["files"])
        print(f"tangle {k}: {len(files)} files, {len(t['cycles'])} cycles")
        for a in files:
            for b in files:
                if (a, b) in found and any(
                    (a, b) in zip(cy, cy[1:] + cy[:1]) for cy in t["cycles"]
                ):
                    line, what = sorted(found[(a, b)])[0]
                    more = len(found[(a, b)]) - 1
                    extra = f" (+{more} more)" if more else ""
                    print(f"  {rel(a)}:{line} uses {rel(b)}: {what}{extra}")
        for cy in sorted(t["cycles"], key=lambda c: (len(c), c)):
            print("  cycle: " + " -> ".join(rel(f) for f in cy + [cy[0]]))
    print(f"{len(cyc)} import cycles among {nfiles} files ({len(found)} file-to-file uses)")
    return 1 if cyc else 0


if __name__ == "__main__":
    sys.exit(main())
