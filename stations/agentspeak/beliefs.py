"""The belief base: Jason's order, O(1) ground look-ups, a lazy first-argument index.

Beliefs are grouped by (functor, arity, negated). Inside a group a belief is keyed by its
argument tuple (annotations are merged into the stored literal). Order is kept with two dicts:
``front`` (iterated in reverse: the last one added at the front comes first) then ``back``.
"""

from __future__ import annotations

from collections.abc import Iterator

from stations.agentspeak.terms import ANNOTS_SELF, SOURCE_SELF, Struct, Term, Var, merge_annots


class _Bucket:
    """An ordered collection with O(1) add-at-front, add-at-back, remove and membership."""

    __slots__ = ("front", "back")

    def __init__(self) -> None:
        self.front: dict = {}
        self.back: dict = {}

    def get(self, key):
        v = self.front.get(key)
        if v is None:
            v = self.back.get(key)
        return v

    def set_existing(self, key, value) -> None:
        if key in self.front:
            self.front[key] = value
        else:
            self.back[key] = value

    def add(self, key, value, at_end: bool) -> None:
        if at_end:
            self.back[key] = value
        else:
            self.front[key] = value

    def remove(self, key) -> None:
        if self.front.pop(key, None) is None:
            self.back.pop(key, None)

    def values(self) -> list:
        if not self.front:
            return list(self.back.values())
        out = list(reversed(self.front.values()))
        if self.back:
            out.extend(self.back.values())
        return out

    def __len__(self) -> int:
        return len(self.front) + len(self.back)


def _index_key(t: Term):
    """The first-argument index key, or None when the argument cannot be hashed structurally."""
    tt = type(t)
    if tt is int or tt is str or tt is float:
        return t
    if tt is Struct and t.ground:
        return t.without_annots() if t.annots else t
    return None


class _Group:
    __slots__ = ("bucket", "by_first", "first_ok")

    def __init__(self) -> None:
        self.bucket = _Bucket()
        self.by_first: dict | None = None  # built on the first partly-bound query on a big group
        self.first_ok = True


FIRST_INDEX_MIN = 16


class BeliefBase:
    """Beliefs of one agent; see the module docstring for the layout."""

    __slots__ = ("groups", "count")

    def __init__(self) -> None:
        self.groups: dict[tuple, _Group] = {}
        self.count = 0

    def __len__(self) -> int:
        return self.count

    def add(self, lit: Struct, at_end: bool = False) -> Struct | None:
        """Add ``lit`` (with its annotations). Returns the literal to announce as ``+lit``
        (new belief or new annotations), or None when nothing changed."""
        key = (lit.functor, len(lit.args), lit.neg)
        g = self.groups.get(key)
        if g is None:
            g = self.groups[key] = _Group()
        b = g.bucket
        args = lit.args
        old = b.front.get(args)
        if old is None:
            old = b.back.get(args)
        if old is None:
            if at_end:
                b.back[args] = lit
            else:
                b.front[args] = lit
            self.count += 1
            if g.by_first is not None:
                self._index_add(g, lit, at_end)
            elif g.first_ok and args:
                a0 = args[0]
                t0 = type(a0)
                if not (t0 is int or t0 is str or t0 is float or (t0 is Struct and a0.ground)):
                    g.first_ok = False
            return lit
        # merge annotations
        oa = old.annots
        new = [a for a in lit.annots if a not in oa]
        if not new:
            return None
        merged = Struct(old.functor, old.args, merge_annots(oa, tuple(new)), old.neg)
        b.set_existing(args, merged)
        if g.by_first is not None:
            fk = _index_key(args[0])
            if fk is not None:
                g.by_first[fk].set_existing(args, merged)
        return Struct(lit.functor, lit.args, tuple(new), lit.neg)

    def _index_add(self, g: _Group, lit: Struct, at_end: bool) -> None:
        if not lit.args:
            return
        fk = _index_key(lit.args[0])
        if fk is None:
            g.first_ok = False
            g.by_first = None
            return
        if g.by_first is not None:
            bk = g.by_first.get(fk)
            if bk is None:
                bk = g.by_first[fk] = _Bucket()
            bk.add(lit.args, lit, at_end)  # same front/back rule as the group: same order

    def remove_exact(self, lit: Struct, annots_to_remove: tuple | None = None) -> Struct | None:
        """Remove the annotations ``annots_to_remove`` (all when None) from the belief with
        ``lit``'s arguments; the belief goes when no source is left. Returns the removed
        literal (with the removed annotations; all of them when None) or None."""
        key = (lit.functor, len(lit.args), lit.neg)
        g = self.groups.get(key)
        if g is None:
            return None
        b = g.bucket
        args = lit.args
        old = b.get(args)
        if old is None:
            return None
        oa = old.annots
        if annots_to_remove is None or oa == annots_to_remove:
            self._drop(g, args)
            return old
        keep = tuple([a for a in oa if a not in annots_to_remove])
        if len(keep) == len(oa):
            return None
        removed = tuple([a for a in oa if a in annots_to_remove])
        has_source = False
        for a in keep:
            if type(a) is Struct and a.functor == "source":
                has_source = True
                break
        if not has_source:
            # as Jason: the event names what was removed (e.g. p[source(percept)]), not the rest
            self._drop(g, args)
            return Struct(old.functor, old.args, removed, old.neg)
        merged = Struct(old.functor, old.args, keep, old.neg)
        b.set_existing(args, merged)
        if g.by_first is not None:
            fk = _index_key(args[0])
            if fk is not None:
                g.by_first[fk].set_existing(args, merged)
        return Struct(old.functor, old.args, removed, old.neg)

    def _drop(self, g: _Group, args: tuple) -> None:
        g.bucket.remove(args)
        self.count -= 1
        if g.by_first is not None:
            fk = _index_key(args[0])
            if fk is not None:
                bk = g.by_first.get(fk)
                if bk is not None:
                    bk.remove(args)
                    if not len(bk):
                        del g.by_first[fk]

    def get_ground(self, key: tuple, args: tuple) -> Struct | None:
        """The stored belief with exactly these (ground) arguments."""
        g = self.groups.get(key)
        if g is None:
            return None
        b = g.bucket
        v = b.front.get(args)
        if v is None:
            v = b.back.get(args)
        return v

    def replace_self(self, lit: Struct) -> tuple[Struct | None, Struct | None]:
        """Jason's ``-+lit``: drop source(self) from the first belief of lit's group that has it,
        then add ``lit`` at the front. Returns (removed, added), each None when nothing changed."""
        key = (lit.functor, len(lit.args), lit.neg)
        g = self.groups.get(key)
        removed = None
        if g is not None:
            b = g.bucket
            if g.by_first is None and len(b.front) + len(b.back) == 1 and lit.annots == ANNOTS_SELF:
                # the usual counter, -+n(C+1) on n(C)[source(self)]: swap it in one step
                d = b.front if b.front else b.back
                old = next(iter(d.values()))
                if old.annots == ANNOTS_SELF:
                    d.clear()
                    b.front[lit.args] = lit
                    if g.first_ok and lit.args:
                        a0 = lit.args[0]
                        t0 = type(a0)
                        if not (t0 is int or t0 is str or t0 is float or (t0 is Struct and a0.ground)):
                            g.first_ok = False
                    return old, lit
            found = None
            if b.front:
                for v in reversed(b.front.values()):
                    if SOURCE_SELF in v.annots:
                        found = v
                        break
            if found is None and b.back:
                for v in b.back.values():
                    if SOURCE_SELF in v.annots:
                        found = v
                        break
            if found is not None:
                removed = self.remove_exact(found, ANNOTS_SELF)
        return removed, self.add(lit)

    def candidates(self, key: tuple, first: Term = None) -> list:
        """Beliefs of one group in Jason order, narrowed by a bound first argument when possible."""
        g = self.groups.get(key)
        if g is None:
            return []
        if first is None or not g.first_ok:
            b = g.bucket
            if not b.front:
                return list(b.back.values())
            return b.values()
        if first is not None and type(first) is not Var and g.first_ok and len(g.bucket) >= FIRST_INDEX_MIN:
            fk = _index_key(first)
            if fk is not None:
                if g.by_first is None:
                    self._build_index(g)
                if g.by_first is not None:
                    bk = g.by_first.get(fk)
                    if bk is None:
                        return []
                    # the bucket was filled in group order, so values() is in Jason order
                    return bk.values()
        return g.bucket.values()

    def _build_index(self, g: _Group) -> None:
        idx: dict = {}
        for lit in g.bucket.values():
            fk = _index_key(lit.args[0])
            if fk is None:
                g.first_ok = False
                return
            bk = idx.get(fk)
            if bk is None:
                bk = idx[fk] = _Bucket()
            bk.add(lit.args, lit, True)
        g.by_first = idx

    def __iter__(self) -> Iterator[Struct]:
        for g in self.groups.values():
            yield from g.bucket.values()
