"""Jump-forward decoding: the text the reply grammar forces next.

The reply language (``reply.py``) is compact JSON over a per-slot menu of actions, so most
of a reply is forced — brackets, quotes, keys, and the rest of an action key once its first
characters single it out (after ``["s1v>`` only ``f1g",`` may follow when one failed link is
listed).  The language is a small regular-expression tree (no recursion, bounded
repetitions) walked by Brzozowski derivatives; the GBNF given to llama.cpp is printed from
the same tree.  A :class:`Cursor` follows the reply as it is written; :meth:`Cursor.forced`
is the text every continuation starts with.

The engine tokenizes that text, advances the grammar sampler with each of its tokens and
evaluates them in the same ``llama_decode`` batch as the sampled token (``engine.py``); it
still checks every injected token against the grammar sampler before accepting it
(llama.cpp aborts on a token the grammar rejects).
"""

from __future__ import annotations

import codecs
from typing import Iterable


class Desync(ValueError):
    """Text outside the matcher's language was fed (a bug, or a grammar it does not model)."""


# ------------------------------------------------------------------ regular expressions
class _Re:
    """Immutable expression node; ``nullable`` (matches "") and ``first`` are cached."""
    __slots__ = ("_null", "_first")

    def __init__(self) -> None:
        self._null: bool | None = None
        self._first: tuple[frozenset[str], bool] | None = None


class _Fail(_Re):
    __slots__ = ()


class _Eps(_Re):
    __slots__ = ()


FAIL, EPS = _Fail(), _Eps()


class Lit(_Re):
    __slots__ = ("s",)

    def __init__(self, s: str) -> None:
        super().__init__()
        assert s
        self.s = s


class Cls(_Re):
    """One character in ``chars`` (``neg``: not in ``chars``)."""
    __slots__ = ("chars", "neg")

    def __init__(self, chars: Iterable[str], neg: bool = False) -> None:
        super().__init__()
        self.chars = frozenset(chars)
        self.neg = neg


class Seq(_Re):
    __slots__ = ("a", "b")

    def __init__(self, a: _Re, b: _Re) -> None:
        super().__init__()
        self.a, self.b = a, b


class Alt(_Re):
    __slots__ = ("alts",)

    def __init__(self, alts: tuple[_Re, ...]) -> None:
        super().__init__()
        self.alts = alts


class Rep(_Re):
    """``node`` repeated lo..hi times (hi None: unbounded)."""
    __slots__ = ("node", "lo", "hi")

    def __init__(self, node: _Re, lo: int, hi: int | None) -> None:
        super().__init__()
        self.node, self.lo, self.hi = node, lo, hi


def lit(s: str) -> _Re:
    return Lit(s) if s else EPS


def seq(*parts: _Re) -> _Re:
    out: _Re = EPS
    for p in reversed(parts):
        if p is FAIL or out is FAIL:
            return FAIL
        if p is EPS:
            continue
        out = p if out is EPS else Seq(p, out)
    return out


def alt(*parts: _Re) -> _Re:
    flat: list[_Re] = []
    for p in parts:
        for q in (p.alts if isinstance(p, Alt) else (p,)):
            if q is not FAIL and not any(q is r for r in flat):
                flat.append(q)
    if not flat:
        return FAIL
    return flat[0] if len(flat) == 1 else Alt(tuple(flat))


def rep(node: _Re, lo: int, hi: int | None) -> _Re:
    if hi is not None and hi <= 0:
        return EPS
    return Rep(node, max(0, lo), hi)


def opt(node: _Re) -> _Re:
    return alt(node, EPS)


def nullable(e: _Re) -> bool:
    if e._null is None:
        if isinstance(e, _Eps):
            v = True
        elif isinstance(e, (_Fail, Lit, Cls)):
            v = False
        elif isinstance(e, Seq):
            v = nullable(e.a) and nullable(e.b)
        elif isinstance(e, Alt):
            v = any(nullable(x) for x in e.alts)
        else:
            assert isinstance(e, Rep)
            v = e.lo == 0 or nullable(e.node)
        e._null = v
    return e._null


def first(e: _Re) -> tuple[frozenset[str], bool]:
    """(characters that can come next, open): open = a negated class can come next too."""
    if e._first is None:
        if isinstance(e, (_Eps, _Fail)):
            v: tuple[frozenset[str], bool] = (frozenset(), False)
        elif isinstance(e, Lit):
            v = (frozenset(e.s[0]), False)
        elif isinstance(e, Cls):
            v = (frozenset(), True) if e.neg else (e.chars, False)
        elif isinstance(e, Seq):
            v = first(e.a)
            if nullable(e.a):
                b = first(e.b)
                v = (v[0] | b[0], v[1] or b[1])
        elif isinstance(e, Alt):
            fs = [first(x) for x in e.alts]
            v = (frozenset().union(*(f[0] for f in fs)), any(f[1] for f in fs))
        else:
            assert isinstance(e, Rep)
            v = first(e.node)
        e._first = v
    return e._first


def deriv(e: _Re, ch: str) -> _Re:
    """What is left of ``e`` after the character ``ch``."""
    if isinstance(e, Lit):
        return (Lit(e.s[1:]) if len(e.s) > 1 else EPS) if e.s[0] == ch else FAIL
    if isinstance(e, Seq):
        d = seq(deriv(e.a, ch), e.b)
        return alt(d, deriv(e.b, ch)) if nullable(e.a) else d
    if isinstance(e, Alt):
        return alt(*(deriv(x, ch) for x in e.alts))
    if isinstance(e, Cls):
        return EPS if (ch in e.chars) != e.neg else FAIL
    if isinstance(e, Rep):
        if e.hi is not None and e.hi <= 0:
            return FAIL
        return seq(deriv(e.node, ch), rep(e.node, e.lo - 1, None if e.hi is None else e.hi - 1))
    return FAIL


def forced_text(e: _Re, limit: int = 1 << 16) -> str:
    """The longest text every continuation of ``e`` starts with (empty when the end of the
    document is allowed here: then the model may also stop)."""
    out: list[str] = []
    while len(out) < limit and not nullable(e):
        chars, open_ = first(e)
        if open_ or len(chars) != 1:
            break
        (ch,) = chars
        out.append(ch)
        e = deriv(e, ch)
    return "".join(out)


class Cursor:
    """A position in a reply being written, fed with the bytes of each output token."""

    def __init__(self, expr: _Re) -> None:
        self.expr = expr
        self._utf8 = codecs.getincrementaldecoder("utf-8")("strict")

    def feed(self, data: bytes) -> None:
        """Advance over a token's bytes (a UTF-8 character may span tokens); Desync if the
        text leaves the language."""
        try:
            text = self._utf8.decode(data, final=False)
        except UnicodeDecodeError as exc:
            raise Desync(f"invalid UTF-8: {exc}") from exc
        self.feed_text(text)

    def feed_text(self, text: str) -> None:
        e = self.expr
        for ch in text:
            e = deriv(e, ch)
            if e is FAIL:
                raise Desync(f"{ch!r} not allowed here")
        self.expr = e

    @property
    def pending(self) -> bool:
        """Inside a multi-byte character."""
        return bool(self._utf8.getstate()[0])

    def forced(self) -> str:
        return "" if self.pending else forced_text(self.expr)

    def next_after(self, text: str) -> tuple[frozenset[str], bool, bool]:
        """(characters that may follow ``text``, open, end allowed) — without moving."""
        e = self.expr
        for ch in text:
            e = deriv(e, ch)
        chars, open_ = first(e)
        return chars, open_, nullable(e)

    @property
    def done(self) -> bool:
        """The document is complete and nothing may follow (only the end of generation)."""
        return not self.pending and nullable(self.expr) and first(self.expr) == (frozenset(), False)
