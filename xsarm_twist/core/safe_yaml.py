"""Load YAML from files we did not write, with bounded time and memory (pure, no ROS).

PyYAML's ``SafeLoader`` never runs code from a tag, but it happily expands aliases: a few hundred
bytes of nested anchors (the "billion laughs") become 10^9 list entries, and anything that prints
the result (an error message) never finishes. Deep nesting overflows the composer's recursion.
:func:`load_yaml` therefore reads the text's *event stream* first (PyYAML's parser is a state
machine: no recursion, linear in the text) and, before any node is built, checks

- the size of the text (:data:`MAX_YAML_BYTES`),
- the nesting depth of collections (:data:`MAX_YAML_DEPTH`),
- the number of aliases (:data:`MAX_YAML_ALIASES`) and aliases to a collection that is still open
  (a recursive structure),
- the number of nodes the document would have with every alias expanded (:data:`MAX_YAML_NODES`),
  counted through the anchors' sizes, so the count costs one pass whatever the expansion.

- that no plain scalar that reads as a number is longer than :data:`MAX_NUMBER_CHARS` (Python's
  ``int`` of a million digits, or of a sexagesimal ``1:2:3:...``, costs quadratic time).

Only then is the document composed and constructed, with the caller's ``SafeLoader`` subclass
(SafeLoader semantics: plain data, no Python objects). Both passes use libyaml's parser when
PyYAML has it (``yaml.CParser``, about ten times faster than the pure-Python one), with the same
constructors and resolver as the caller's loader. Every failure is a :class:`YamlError` whose
message gives the line and column and never the document's contents beyond a short excerpt;
:func:`describe` gives callers a bounded, one-line description of any loaded value for their own
messages (type and size, a truncated text).
"""

from __future__ import annotations

import re
from typing import Any

import yaml

try:  # libyaml's parser, when PyYAML was built with it
    from yaml.cyaml import CParser as _CParser
except ImportError:  # pragma: no cover - pure-Python PyYAML
    _CParser = None

__all__ = [
    "MAX_YAML_ALIASES",
    "MAX_YAML_BYTES",
    "MAX_YAML_DEPTH",
    "MAX_YAML_NODES",
    "NumberLoader",
    "YamlError",
    "describe",
    "load_yaml",
]

MAX_YAML_BYTES = 1_000_000
"""Longest accepted YAML text [bytes of UTF-8] (a dance or an Interbotix config is a few KB)."""
MAX_YAML_DEPTH = 32
"""Deepest accepted nesting of mappings and sequences (a dance needs 4, a motor config 4)."""
MAX_YAML_ALIASES = 1000
"""Most aliases (``*name``, including merge keys ``<<: *name``) accepted in one text."""
MAX_YAML_NODES = 100_000
"""Most nodes (scalars and collections) accepted once every alias is expanded (the largest dance,
1000 segments, has about 20 000)."""
MAX_NUMBER_CHARS = 1000
"""Longest accepted plain scalar made of digits and number punctuation [characters]."""


class NumberLoader(yaml.SafeLoader):
    """``SafeLoader`` that reads ``1e-9``, ``2E3`` and ``.5e-3`` as floats (YAML 1.2, JSON, Python).

    YAML 1.1, which PyYAML implements, only takes an exponent after a dot (``1.0e-9``): a plain
    ``1e-9`` would be the string ``"1e-9"``, and a config that writes it would be refused as "not a
    number". Every other scalar resolves as in ``SafeLoader``.
    """


NumberLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)

_EXCERPT_CHARS = 60
_NUMBER_CHARS = frozenset("0123456789_:+-.eExXoObB" + "abcdefABCDEF")


class YamlError(ValueError):
    """Text that is not YAML, or YAML beyond the limits; the message never repeats the document."""


def _where(mark: Any) -> str:
    if mark is None:
        return ""
    return f"line {mark.line + 1}, column {mark.column + 1}: "


def _short(text: str, limit: int = _EXCERPT_CHARS) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def describe(value: Any, limit: int = _EXCERPT_CHARS) -> str:
    """One bounded line describing a loaded value, for error messages.

    Scalars are shown (``repr``, truncated to ``limit`` characters); a mapping or a sequence is
    shown by its type and length only, never its contents (which aliases can make huge).

    Example:
        >>> describe([1, 2, 3])
        'a list of 3 entries'
        >>> describe("x" * 100, limit=12)
        "'xxxxxxx...'"
    """
    if isinstance(value, dict):
        return f"a mapping of {len(value)} keys"
    if isinstance(value, (list, tuple)):
        return f"a {type(value).__name__} of {len(value)} entries"
    if isinstance(value, (set, frozenset)):
        return f"a set of {len(value)} entries"
    if isinstance(value, (bytes, bytearray)):
        return f"{len(value)} bytes of binary data"
    if isinstance(value, str):
        text = repr(value)
        return text if len(text) <= limit else text[: limit - 4] + "...'"
    text = repr(value) if isinstance(value, (bool, int, float, type(None))) else type(value).__name__
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_events(text: str, loader: type, max_depth: int, max_aliases: int, max_nodes: int,
                  max_number_chars: int = MAX_NUMBER_CHARS) -> None:
    """One pass over the parser's events: depth, aliases and the expanded node count."""
    sizes: dict[str, int] = {}  # anchor -> expanded node count of its (closed) node
    open_anchors: set[str] = set()
    stack: list[tuple[int, str | None]] = []  # per open collection: nodes so far, its anchor
    aliases = 0
    total = 0

    def add(count: int, mark: Any) -> None:
        """Count ``count`` new nodes (a scalar, a collection itself, an alias's expansion)."""
        nonlocal total
        total += count
        if total > max_nodes:
            raise YamlError(f"{_where(mark)}the document would have more than {max_nodes} nodes "
                            "with its aliases expanded")
        if stack:
            n, anchor = stack[-1]
            stack[-1] = (n + count, anchor)

    try:
        for event in yaml.parse(text, Loader=loader):
            if isinstance(event, yaml.AliasEvent):
                aliases += 1
                if aliases > max_aliases:
                    raise YamlError(f"{_where(event.start_mark)}more than {max_aliases} aliases")
                if event.anchor in open_anchors:
                    raise YamlError(f"{_where(event.start_mark)}alias *{_short(event.anchor, 30)} refers to a "
                                    "collection that contains it (a recursive structure)")
                if event.anchor not in sizes:
                    raise YamlError(f"{_where(event.start_mark)}undefined alias *{_short(event.anchor, 30)}")
                add(sizes[event.anchor], event.start_mark)
            elif isinstance(event, yaml.ScalarEvent):
                add(1, event.start_mark)
                value = event.value
                if (len(value) > max_number_chars and event.implicit[0]
                        and _NUMBER_CHARS.issuperset(value)):
                    raise YamlError(f"{_where(event.start_mark)}a number of {len(value)} characters "
                                    f"(limit {max_number_chars})")
                if event.anchor is not None:
                    sizes[event.anchor] = 1
            elif isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                if len(stack) >= max_depth:
                    raise YamlError(f"{_where(event.start_mark)}nested deeper than {max_depth} levels")
                add(1, event.start_mark)  # the collection itself, counted in its parent's subtree
                stack.append((1, event.anchor))
                if event.anchor is not None:
                    open_anchors.add(event.anchor)
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                n, anchor = stack.pop()  # n: nodes of the subtree, the collection included
                if stack:
                    parent_n, parent_anchor = stack[-1]
                    stack[-1] = (parent_n + n - 1, parent_anchor)  # its 1 was added at the start
                if anchor is not None:
                    open_anchors.discard(anchor)
                    sizes[anchor] = n
            elif isinstance(event, yaml.DocumentStartEvent):
                sizes.clear()  # anchors do not carry over between documents
    except yaml.YAMLError as exc:
        raise YamlError(_yaml_message(exc)) from None


def _fast(loader: type) -> type:
    """``loader`` with libyaml's parser (``yaml.CParser``) in place of the pure-Python one.

    Same constructors (the caller's, e.g. a duplicate-key check) and resolver; falls back to
    ``loader`` itself when PyYAML was built without libyaml.
    """
    cparser = _CParser
    if cparser is None:
        return loader
    fast = _FAST.get(loader)
    if fast is None:
        def __init__(self, stream):
            cparser.__init__(self, stream)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

        fast = type(f"C{loader.__name__}", (cparser, loader), {"__init__": __init__})
        _FAST[loader] = fast
    return fast


_FAST: dict[type, type] = {}


def _yaml_message(exc: yaml.YAMLError) -> str:
    if isinstance(exc, yaml.MarkedYAMLError):
        mark = exc.problem_mark or exc.context_mark
        what = ": ".join(p for p in (exc.context, exc.problem) if p)
        return f"{_where(mark)}{_short(what, 200) or 'invalid YAML'}"
    return _short(str(exc), 200)


def load_yaml(text: str | bytes, loader: type = yaml.SafeLoader, *, max_bytes: int = MAX_YAML_BYTES,
              max_depth: int = MAX_YAML_DEPTH, max_aliases: int = MAX_YAML_ALIASES,
              max_nodes: int = MAX_YAML_NODES) -> Any:
    """Parse one YAML document within bounds (see the module docs); an empty text gives None.

    Args:
        text: The YAML text (bytes are decoded as UTF-8).
        loader: A ``yaml.SafeLoader`` subclass (e.g. one that refuses duplicate keys).
        max_bytes: Longest accepted text [bytes].
        max_depth: Deepest accepted nesting.
        max_aliases: Most accepted aliases.
        max_nodes: Most accepted nodes with aliases expanded.

    Returns:
        The constructed document (plain dicts, lists and scalars).

    Raises:
        YamlError: Not YAML, not UTF-8, more than one document, a limit exceeded, or a value the
            loader cannot construct (a bad timestamp, a duplicate key); the message gives the line
            and column and the limit, never the structure.
        TypeError: ``loader`` is not a ``yaml.SafeLoader`` subclass.
    """
    if not (isinstance(loader, type) and issubclass(loader, yaml.SafeLoader)):
        raise TypeError(f"loader must be a yaml.SafeLoader subclass, got {loader!r}")
    if isinstance(text, (bytes, bytearray)):
        if len(text) > max_bytes:
            raise YamlError(f"too large ({len(text)} > {max_bytes} bytes)")
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise YamlError(f"not UTF-8 text (byte {exc.start})") from None
    elif not isinstance(text, str):
        raise TypeError(f"text must be str or bytes, got {type(text).__name__}")
    elif len(text) > max_bytes or len(text.encode("utf-8", "surrogatepass")) > max_bytes:
        raise YamlError(f"too large (more than {max_bytes} bytes)")
    fast = _fast(loader)
    _check_events(text, fast, max_depth, max_aliases, max_nodes)
    try:
        return yaml.load(text, Loader=fast)  # noqa: S506 - a SafeLoader subclass, checked above
    except yaml.YAMLError as exc:
        raise YamlError(_yaml_message(exc)) from None
    except (ValueError, OverflowError, TypeError) as exc:  # e.g. a date out of range, a huge integer
        raise YamlError(f"cannot construct a value: {type(exc).__name__}: {_short(exc, 120)}") from None
    except RecursionError:  # not reachable within max_depth, kept as a last guard
        raise YamlError(f"nested too deeply (limit {max_depth})") from None
