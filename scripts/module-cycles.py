#!/usr/bin/env python3
"""Module-dependency cycles of a crate's src/, at every level of the module tree.

An edge A -> B: A declares B (`mod b;`), or a non-test line of module A names an item defined in
module B (`use` trees, `crate::`/`super::`/`self::` paths and paths starting with a child
module's name; `pub use` re-exports are followed to the module that defines the item). For each module P, the edges are
projected onto P's own file ("." ) and P's child subtrees, and any strongly connected component
of more than one node is a cycle (e.g. `render <-> minigrid` at the crate root). Text-based:
macros and `#[path]` attributes are not followed; `#[cfg(test)] mod` blocks are skipped.
Usage: python3 scripts/module-cycles.py CRATE/src   (exit status 1 when there is a cycle)
"""
import os, re, sys
from collections import defaultdict

src = sys.argv[1]
mods = {}  # tuple path -> file
for dp, _, fs in os.walk(src):
    for f in fs:
        if not f.endswith('.rs'):
            continue
        rel = os.path.relpath(os.path.join(dp, f), src)[:-3].split(os.sep)
        if rel == ['lib'] or rel == ['main']:
            p = ()
        elif rel[-1] == 'mod':
            p = tuple(rel[:-1])
        else:
            p = tuple(rel)
        mods[p] = os.path.join(dp, f)

def code_of(path):
    out = []
    lines = open(path).read().split('\n')
    i = 0
    while i < len(lines):
        l = lines[i]
        if re.match(r'#\[cfg\((all\()?test\b', l.strip()) and i + 1 < len(lines) and re.match(r"\s*(pub(\((crate|super)\))? )?mod \w+ \{", lines[i + 1]):
            break  # test module: to the end of the file
        l = re.sub(r'//.*', '', l)
        l = re.sub(r'"(\\.|[^"\\])*"', '""', l)
        out.append(l)
        i += 1
    return '\n'.join(out)

def flatten(tree):
    """'a::{b, c::{d, self}}' -> ['a::b', 'a::c::d', 'a::c::self'] (`as` renames already removed)."""
    def split(s):
        parts, depth, cur = [], 0, ''
        for ch in s:
            depth += (ch == '{') - (ch == '}')
            if ch == ',' and depth == 0:
                parts.append(cur)
                cur = ''
            else:
                cur += ch
        return parts + ([cur] if cur else [])

    def rec(prefix, s):
        res = []
        for p in split(s):
            m = re.match(r'^(.*?)::\{(.*)\}$', p)
            if p.startswith('{'):
                res += rec(prefix, p[1:-1])
            elif m:
                res += rec(prefix + [m.group(1)], m.group(2))
            else:
                res.append('::'.join(prefix + [p]))
        return res
    return rec([], re.sub(r'\s+', '', tree))


def absolute(cur, segs):
    segs = [s for s in segs if s]
    if not segs: return None
    out = list(cur)
    if segs[0] == 'crate':
        out = []; segs = segs[1:]
    elif segs[0] in ('super', 'self'):
        while segs and segs[0] in ('super', 'self'):
            if segs[0] == 'super': out = out[:-1]
            segs = segs[1:]
    elif tuple(list(cur) + [segs[0]]) in mods:
        pass  # child module, relative
    else:
        return None  # external crate or local alias
    return tuple(out) + tuple(s for s in segs if s != 'self')

codes = {p: code_of(f) for p, f in mods.items()}
uses = defaultdict(list)  # module -> list of (abs path, is_pub_use)
external = defaultdict(set)  # module -> names it re-exports from other crates
for p, c in codes.items():
    for m in re.finditer(r'\b(pub(\([a-z]+\))?\s+)?use\s+([^;]+);', c):
        tree = re.sub(r'\s+as\s+\w+', '', m.group(3))
        for q in flatten(tree):
            a = absolute(p, q.split('::'))
            if a is not None:
                uses[p].append((a, bool(m.group(1))))
            elif m.group(1):
                external[p].add(q.split('::')[-1])
    body = re.sub(r'\b(pub(\([a-z]+\))?\s+)?use\s+[^;]+;', '', c)
    for m in re.finditer(r'\b((?:crate|super|self|\w+)(?:::\w+)+)', body):
        a = absolute(p, m.group(1).split('::'))
        if a is not None:
            uses[p].append((a, False))

def resolve(path, depth=0):
    """The module defining the item named by path."""
    for n in range(len(path), -1, -1):
        if path[:n] in mods:
            m, rest = path[:n], path[n:]
            break
    if rest and depth < 10:
        if rest[0] in external[m]:
            return None  # another crate's item, re-exported
        for a, pub in uses[m]:
            if pub and a[-1] == rest[0]:
                return resolve(a + rest[1:], depth + 1)
    return m

edges = set()
# A module depends on the modules it declares (it contains them): a child naming an item of its
# parent's own file is then a cycle, as rust-analyzer's architecture rules count it.
for p in mods:
    if p:
        edges.add((p[:-1], p))
for p in mods:
    for a, pub in uses[p]:
        t = resolve(a)
        if t is not None and t != p:
            edges.add((p, t))

def name(m): return 'crate' + ''.join('::' + s for s in m)
found = False
for parent in sorted(mods):
    g = defaultdict(set)
    def proj(m):
        if m[:len(parent)] != parent: return None
        return '.' if len(m) == len(parent) else m[len(parent)]
    for a, b in edges:
        pa, pb = proj(a), proj(b)
        if pa and pb and pa != pb:
            g[pa].add(pb)
    # Tarjan
    idx, low, st, on, res, cnt = {}, {}, [], set(), [], [0]
    def sc(v):
        idx[v] = low[v] = cnt[0]; cnt[0] += 1; st.append(v); on.add(v)
        for w in g[v]:
            if w not in idx: sc(w); low[v] = min(low[v], low[w])
            elif w in on: low[v] = min(low[v], idx[w])
        if low[v] == idx[v]:
            comp = []
            while True:
                w = st.pop(); on.discard(w); comp.append(w)
                if w == v: break
            if len(comp) > 1: res.append(comp)
    for v in list(g):
        if v not in idx: sc(v)
    for comp in res:
        found = True
        detail = [f'{a} -> {b}' for a in comp for b in sorted(g[a]) if b in comp]
        print(f'cycle under {name(parent)} ("." = its own file): ' + '; '.join(detail))
        for a, b in sorted(edges):
            if proj(a) in comp and proj(b) in comp and proj(a) != proj(b):
                print(f'    {name(a)} -> {name(b)}')
if not found:
    print(f'no module cycles in {src} ({len(mods)} modules, {len(edges)} edges)')
sys.exit(1 if found else 0)
