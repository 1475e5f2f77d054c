"""Reading files back safely: bounded JSON and one schema per file kind.

Every file the toolkit reads back (a checkpoint, ``config.json``,
``summary.json``, a model sidecar, a curriculum, a sweep's state) goes through
here before any of it is used:

- :func:`loads` / :func:`read_json` parse JSON with its nesting depth and size
  bounded (a 100,000-deep document is one ``ValueError``, not a
  ``RecursionError``), and check the top-level kind (object or list).
- A *schema* is a plain description of the expected fields (:class:`Int`,
  :class:`Num`, :class:`Bool`, :class:`Str`, :class:`List`, :class:`Obj`,
  :class:`Array` for ``.npz`` entries); :func:`check` walks a value against
  it and raises a ``ValueError`` that names the first bad field by its path
  (``stages[0].episodes_per_generation``, ``checkpoint.npz: rng``) and what is
  allowed there. A file is validated as a whole before the caller uses any of
  it, so a damaged file is refused, never used in part.
"""

from __future__ import annotations

import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Deepest nesting of any JSON document the toolkit reads (its own files use < 8).
MAX_JSON_DEPTH = 64
#: Largest JSON document read back (text characters).
MAX_JSON_CHARS = 64 * 2**20
#: Largest entry of a ``.npz`` the toolkit reads back (bytes, uncompressed).
MAX_NPZ_ENTRY = 8 * 2**30

#: Characters scanned per block by :func:`json_depth` (bounds its memory, not its result).
_SCAN_BLOCK = 1 << 20
_BACKSLASH, _QUOTE = ord("\\"), ord('"')
_OPEN, _CLOSE = (ord("["), ord("{")), (ord("]"), ord("}"))


def json_depth(text: str | bytes, blocks: list[int] | None = None) -> int:
    """Deepest ``[``/``{`` nesting of JSON ``text`` (strings skipped), without parsing it.

    One linear pass, block by block, whatever the text holds: a character is
    escaped when an odd run of backslashes precedes it, an unescaped quote
    toggles "inside a string", and brackets count only outside strings. (A
    regular expression over strings backtracks quadratically on an unterminated
    string of escaped quotes.) ``blocks``, if given, receives the length of each
    block scanned: the work done, for tests.
    """
    data = text if isinstance(text, bytes | bytearray) else text.encode("utf-8", "surrogatepass")
    # UTF-8 multi-byte sequences never hold ASCII bytes, so the structure is byte-level.
    depth = best = 0
    in_string = False
    odd_run = False  # the previous block ended in an odd run of backslashes
    for lo in range(0, len(data), _SCAN_BLOCK):
        b = np.frombuffer(data, np.uint8, count=min(_SCAN_BLOCK, len(data) - lo), offset=lo)
        if blocks is not None:
            blocks.append(len(b))
        bs = b == _BACKSLASH
        idx = np.arange(1, len(b) + 1, dtype=np.int64)
        # Length of the run of backslashes ending at each byte (0 where it is not one).
        last_other = np.maximum.accumulate(np.where(bs, 0, idx))
        run = idx - last_other
        if odd_run:  # the run continues one from the previous block
            first = ~bs
            first_break = int(np.argmax(first)) if first.any() else len(b)
            run[:first_break] += 1
        # Escaped: the byte before it ends an odd run of backslashes.
        escaped = np.empty(len(b), bool)
        escaped[0] = odd_run
        escaped[1:] = (run[:-1] % 2 == 1) & bs[:-1]
        quote = (b == _QUOTE) & ~escaped
        # Quotes before each byte (exclusive), offset by the state carried in.
        before = np.cumsum(quote, dtype=np.int64) - quote + in_string
        outside = before % 2 == 0
        step = (np.isin(b, _OPEN).astype(np.int64) - np.isin(b, _CLOSE).astype(np.int64)) * outside
        if step.any():
            level = depth + np.cumsum(step)
            best = max(best, int(level.max()))
            depth = int(level[-1])
        in_string = bool((int(quote.sum()) + in_string) % 2)
        odd_run = bool(bs[-1] and run[-1] % 2 == 1)
    return best


def loads(text: str | bytes, what: str, kind: type | None = None,
          max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse JSON ``text`` (named ``what`` in errors) with bounded depth and size.

    ``kind`` (``dict`` or ``list``) is the required top-level type. Every
    failure is a one-line ``ValueError``.
    """
    if isinstance(text, bytes | bytearray):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ValueError(f"{what} is not UTF-8 text: {exc}") from None
    if len(text) > MAX_JSON_CHARS:
        raise ValueError(f"{what} is too large ({len(text)} characters; at most "
                         f"{MAX_JSON_CHARS})")
    depth = json_depth(text)
    if depth > max_depth:
        raise ValueError(f"{what} nests {depth} levels deep; at most {max_depth} are allowed")
    try:
        value = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise ValueError(f"{what} is not valid JSON: {exc}") from None
    if kind is not None and not isinstance(value, kind):
        want = {dict: "a JSON object", list: "a JSON list"}.get(kind, kind.__name__)
        raise ValueError(f"{what} must hold {want}, got {_kind(value)}")
    return value


def read_json(path: str | Path, what: str | None = None, kind: type | None = None) -> Any:
    """:func:`loads` of the file at ``path`` (an unreadable file is a ``ValueError`` too)."""
    path = Path(path)
    what = what or str(path)
    try:
        size = path.stat().st_size
        if size > 4 * MAX_JSON_CHARS:
            raise ValueError(f"{what} is too large ({size} bytes)")
        text = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{what} cannot be read: {exc.strerror or exc}") from None
    return loads(text, what, kind)


def check_npz_sizes(path: Path, cap: int = MAX_NPZ_ENTRY) -> None:
    """Refuse a ``.npz`` with an entry above ``cap`` bytes before reading any of it."""
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                if info.file_size > cap:
                    raise ValueError(f"{path}: entry {info.filename} is {info.file_size} bytes, "
                                     f"above the {cap}-byte limit")
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"{path} is unreadable or corrupt: {exc}") from None


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path`` (no pickles, entry sizes capped)."""
    check_npz_sizes(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - truncated, foreign, not a zip: one error
        raise ValueError(f"{path} is unreadable or corrupt: {exc or type(exc).__name__}") from None


def json_entry(data: dict[str, np.ndarray], key: str, where: str, kind: type | None = dict
               ) -> Any:
    """The JSON text that entry ``key`` of ``.npz`` arrays ``data`` holds (a text scalar),
    parsed by :func:`loads`; ``where`` names the file in errors."""
    if key not in data:
        raise ValueError(f"{where} is missing {key!r}")
    raw = data[key]
    if not isinstance(raw, np.ndarray) or raw.shape != () or raw.dtype.kind != "U":
        raise ValueError(f"{where}: {key} must be a text scalar, got {_kind(raw)}")
    return loads(str(raw), f"{where}: {key}", kind)


def _kind(v: Any) -> str:
    if isinstance(v, np.ndarray):
        return f"an array {v.dtype}{list(v.shape)}"
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(v), type(v).__name__)


def _show(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


# -- schemas ------------------------------------------------------------------
class Spec:
    """A field's expected form; :meth:`check` returns the value or raises naming ``where``."""

    def check(self, value: Any, where: str) -> Any:  # pragma: no cover - abstract
        """``value`` if it has this form, else a ``ValueError`` naming ``where``."""
        raise NotImplementedError


def _bad(where: str, want: str, value: Any) -> ValueError:
    return ValueError(f"{where} must be {want}, got {_show(value)}")


@dataclass(frozen=True)
class Any_(Spec):
    """Anything (checked elsewhere)."""

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        return value


@dataclass(frozen=True)
class Int(Spec):
    """An integer (not a bool) in ``low..high``."""

    low: int | None = None
    high: int | None = None

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or (
                self.low is not None and value < self.low) or (
                self.high is not None and value > self.high):
            rng = f" in {self.low}..{self.high}" if self.high is not None else (
                f" >= {self.low}" if self.low is not None else "")
            raise _bad(where, f"an integer{rng}", value)
        return int(value)


@dataclass(frozen=True)
class Num(Spec):
    """A finite real number (not a bool) in ``[low, high]``."""

    low: float = -math.inf
    high: float = math.inf

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if (isinstance(value, bool) or not isinstance(value, int | float | np.number)
                or not math.isfinite(float(value)) or not self.low <= value <= self.high):
            raise _bad(where, f"a finite number in [{self.low:g}, {self.high:g}]", value)
        return value


@dataclass(frozen=True)
class Bool(Spec):
    """``true`` or ``false`` (not 0/1, not a string)."""

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if not isinstance(value, bool | np.bool_):
            raise _bad(where, "true or false", value)
        return bool(value)


@dataclass(frozen=True)
class Str(Spec):
    """A string, one of ``choices`` if given."""

    choices: tuple[str, ...] | None = None

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
            raise _bad(where, f"one of {self.choices}" if self.choices else "a string", value)
        return value


@dataclass(frozen=True)
class Opt(Spec):
    """``null`` or ``spec``."""

    spec: Spec

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        return None if value is None else self.spec.check(value, where)


@dataclass(frozen=True)
class List(Spec):
    """A list (or tuple) of ``item``, ``low..high`` long."""

    item: Spec = field(default_factory=Any_)
    low: int = 0
    high: int = 1_000_000

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if not isinstance(value, list | tuple):
            raise _bad(where, "a list", value)
        if not self.low <= len(value) <= self.high:
            raise ValueError(f"{where} must hold {self.low}..{self.high} items, got {len(value)}")
        return [self.item.check(v, f"{where}[{i}]") for i, v in enumerate(value)]


@dataclass(frozen=True)
class Obj(Spec):
    """An object with ``fields`` (name -> spec); names in ``required`` must be present.

    ``extra``: a spec for keys not in ``fields`` (``None``: unknown keys are refused).
    """

    fields: dict[str, Spec]
    required: tuple[str, ...] = ()
    extra: Spec | None = None

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if not isinstance(value, dict):
            raise _bad(where, "an object", value)
        missing = [k for k in self.required if k not in value]
        if missing:
            raise ValueError(f"{where} is missing {missing[0]!r}")
        out = {}
        for k, v in value.items():
            sub = f"{where}.{k}" if where else str(k)
            if k in self.fields:
                out[k] = self.fields[k].check(v, sub)
            elif self.extra is not None:
                out[k] = self.extra.check(v, sub)
            else:
                raise ValueError(f"{where or 'the file'} has an unknown key {k!r}; allowed: "
                                 f"{sorted(self.fields)}")
        return out


_KINDS = {"u": "unsigned integer", "i": "integer", "f": "floating", "U": "text", "b": "boolean"}


@dataclass(frozen=True)
class Array(Spec):
    """A numpy array of ``dtype`` and ``shape`` (``None`` in a dimension: any length).

    ``finite``: no NaN or infinity (``nan_ok``: NaN allowed, infinity not);
    ``low`` / ``high``: bounds of every value.
    """

    dtype: str
    shape: tuple[int | None, ...]
    finite: bool = True
    nan_ok: bool = False
    low: float | None = None
    high: float | None = None

    def check(self, value: Any, where: str) -> Any:  # noqa: D102
        if not isinstance(value, np.ndarray):
            raise _bad(where, f"an array of {self.dtype}", value)
        if value.dtype != np.dtype(self.dtype):
            raise ValueError(f"{where} must be {self.dtype}, got {value.dtype}")
        if value.ndim != len(self.shape) or any(
                want is not None and have != want for have, want in zip(value.shape, self.shape)):
            shape = tuple("any" if s is None else s for s in self.shape)
            raise ValueError(f"{where} must have shape {shape}, got {value.shape}")
        if value.dtype.kind == "f" and self.finite:
            bad = ~np.isfinite(value) & (~np.isnan(value) if self.nan_ok else True)
            if bad.any():
                what = "infinite" if self.nan_ok else "NaN or infinite"
                raise ValueError(f"{where} holds {int(np.count_nonzero(bad))} {what} value(s)")
        if value.dtype.kind in "uif" and value.size and (self.low is not None
                                                         or self.high is not None):
            v = value[~np.isnan(value)] if value.dtype.kind == "f" else value
            if v.size and ((self.low is not None and v.min() < self.low)
                           or (self.high is not None and v.max() > self.high)):
                raise ValueError(f"{where} must hold values in [{self.low}, {self.high}], "
                                 f"got values in [{v.min()}, {v.max()}]")
        return value


def check(value: Any, spec: Spec, where: str = "") -> Any:
    """``spec.check(value, where)``: the validated value, or a ``ValueError`` naming the field."""
    return spec.check(value, where)
