"""The host's whole state as plain data, and back: what a checkpoint holds
(:mod:`hil.host.checkpoint`).

One generic walker instead of a ``to_dict`` per class: :func:`save` follows every attribute of
the :class:`~hil.host.tick.HostTick` (its supervisor, drivers, receiver streams, counters,
emulation state, the ship's speed, its logs) down to numbers, strings and enum members, so a
field someone adds later is saved without anyone remembering to. What the host builds from its
profiles and never changes (:data:`STATIC`: codecs, the DBC, the driver mapping, the ship plant,
the cycle, the scenario, functions) is not saved: :func:`restore` finds it in a host rebuilt
from the same manifest. An object of a kind the walker does not know (from outside this
project, python-can and the standard containers) is refused by name and path rather than
skipped.

The tree is JSON: floats as ``float.hex`` (bit for bit, −0.0, inf and nan included), tuples,
lists, dicts (any keys), Counters, sets and enum members tagged, an object as its class and
attributes. :func:`restore` writes into the rebuilt host in place, so objects two parts of the
host share (a receiver stream's counts, a command window) stay shared; an object the tree names
twice is saved once and referred to (``{"ref": path}``). A frame (``can.Message``) is saved as
what the host reads of it (ID, flags, DLC, data): its timestamp and channel are the recorder's,
which a replay reads back rounded, and the host never reads them.
"""

from __future__ import annotations

import dataclasses
import enum
import importlib
import types
from collections import Counter, deque

import can
import numpy as np

from enps_drivers.codec import Codec, FrameCodec
from enps_drivers.dbc import FrameSpec, Protocol, SignalSpec
from enps_drivers.mapping import Binding, DriverMapping
from hil import compiled
from hil.cycles import Cycle
from hil.errors import TraceError
from hil.ship.plant import ShipPlant
from hil.scenario import Scenario

# built from the profiles, never changed by a tick: taken from the rebuilt host, not saved
STATIC = (Codec, FrameCodec, Protocol, FrameSpec, SignalSpec, DriverMapping, Binding, ShipPlant,
          Cycle, Scenario,
          types.FunctionType, types.BuiltinFunctionType, types.MethodType,
          types.BuiltinMethodType, types.ModuleType, type)
# where the classes of saved objects may come from (anything else is refused by name)
_OWN = ("hil.", "enps_drivers.", "can.")


class StateError(TraceError):
    """A state tree that does not fit this host (written by other code, or not a host's)."""


def save(host) -> dict:
    """The host's state as a JSON-able tree (see the module docstring)."""
    return _Saver().node(host, "host")


def restore(host, tree: dict) -> None:
    """Put ``tree`` (from :func:`save`) into ``host``, a host rebuilt from the same manifest.

    :raises StateError: the tree names an attribute, class or static part this host lacks
    """
    _Restorer().node(tree, host, "host")


def first_difference(a, b, path: str = "host") -> str | None:
    """Where two state trees first differ (a path like ``host.supervisor.mode``), None if equal."""
    if a == b:
        return None
    if type(a) is not dict or type(b) is not dict or a.keys() != b.keys():
        return path
    tag = next(iter(a))
    if tag == "obj" and a["obj"] == b["obj"]:
        for name in a["a"].keys() | b["a"].keys():
            x, y = a["a"].get(name), b["a"].get(name)
            if x != y:
                return first_difference(x, y, f"{path}.{name}") if name in a["a"] and \
                    name in b["a"] else f"{path}.{name}"
    items = {"list": "list", "deque": "deque", "tuple": "tuple", "nt": "v"}.get(tag)
    if items and len(a[items]) == len(b[items]):
        for i, (x, y) in enumerate(zip(a[items], b[items])):
            if x != y:
                return first_difference(x, y, f"{path}[{i}]")
    if tag in ("dict", "counter") and len(a[tag]) == len(b[tag]):
        for (k, x), (j, y) in zip(a[tag], b[tag]):
            if k != j:
                return path
            if x != y:
                return first_difference(x, y, f"{path}[{_key(k)}]")
    return path


def _key(k) -> str:
    if type(k) is dict and "name" in k:
        return k["name"]
    return repr(k)


def _qual(cls) -> str:
    return f"{cls.__module__}:{cls.__qualname__}"


_FUNCTION = _qual(types.FunctionType)


def _static_kind(obj) -> str:
    """What a static part is saved as: its class, a function of a compiled module
    (hil.compiled) as any function, so a checkpoint restores with or without the copies."""
    return _FUNCTION if compiled.is_function(obj) else _qual(type(obj))


def _immutable(cls) -> bool:
    params = getattr(cls, "__dataclass_params__", None)
    return params is not None and params.frozen


def _attributes(obj) -> dict:
    """Every instance attribute: ``__dict__`` and the ``__slots__`` of the class and its bases."""
    out = dict(getattr(obj, "__dict__", {}))
    for cls in type(obj).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if name not in ("__dict__", "__weakref__") and hasattr(obj, name):
                out[name] = getattr(obj, name)
    return out


class _Saver:
    def __init__(self):
        self.seen: dict[int, str] = {}      # id of a mutable object saved → its path
        self.keep: list = []                # keeps them alive while ids are compared

    def node(self, obj, path: str):
        t = type(obj)
        if obj is None or t is bool or t is int or t is str:
            return obj
        if t is float:
            return {"f": obj.hex()}
        if isinstance(obj, enum.Enum):
            return {"enum": _qual(t), "name": obj.name}
        if isinstance(obj, STATIC) or compiled.is_function(obj):
            return {"static": _static_kind(obj)}
        if t is bytes:
            return {"bytes": obj.hex()}
        if isinstance(obj, np.generic):
            return {"np": obj.dtype.str, "hex": obj.tobytes().hex()}
        if t is can.Message:
            return {"msg": [obj.arbitration_id, obj.is_extended_id, obj.is_remote_frame,
                            obj.is_error_frame, obj.is_fd, obj.dlc, bytes(obj.data).hex()]}
        if t is tuple:
            return {"tuple": [self.node(x, f"{path}[{i}]") for i, x in enumerate(obj)]}
        if isinstance(obj, tuple) and hasattr(t, "_fields"):      # a NamedTuple
            return {"nt": _qual(t), "v": [self.node(x, f"{path}.{f}")
                                          for f, x in zip(t._fields, obj)]}
        if t is frozenset:
            return {"frozenset": sorted((self.node(x, path) for x in obj), key=repr)}
        if id(obj) in self.seen:
            return {"ref": self.seen[id(obj)]}
        self.seen[id(obj)] = path
        self.keep.append(obj)
        if t is list or t is deque:
            return {t.__name__: [self.node(x, f"{path}[{i}]") for i, x in enumerate(obj)]}
        if t is dict or t is Counter:
            return {t.__name__.lower(): [[self.node(k, path), self.node(v, f"{path}[{k!r}]")]
                                         for k, v in obj.items()]}
        if t is set:
            return {"set": sorted((self.node(x, path) for x in obj), key=repr)}
        if t is bytearray:
            return {"bytearray": obj.hex()}
        if isinstance(obj, np.ndarray):
            return {"ndarray": obj.dtype.str, "shape": list(obj.shape),
                    "hex": np.ascontiguousarray(obj).tobytes().hex()}
        if t.__module__.startswith(_OWN):
            return {"obj": _qual(t), "a": {name: self.node(v, f"{path}.{name}")
                                           for name, v in _attributes(obj).items()}}
        raise StateError(f"checkpoint: cannot save a {_qual(t)} ({path}): add its kind to "
                         "hil.host.state")


def _class(qual: str, path: str):
    module, _, name = qual.partition(":")
    if not module.startswith(_OWN) and module not in ("builtins", "collections"):
        raise StateError(f"checkpoint: class {qual} at {path} is not one of this program's")
    try:
        obj = importlib.import_module(module)
        for part in name.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        raise StateError(f"checkpoint: no class {qual} in this code ({path})") from None
    return obj


class _Restorer:
    def __init__(self):
        self.made: dict[str, object] = {}      # path → the object restored there (for refs)

    def node(self, n, cur, path: str):
        if n is None or type(n) in (bool, int, str):
            return n
        if type(n) is not dict or len(n) == 0:
            raise StateError(f"checkpoint: not a state tree at {path}")
        tag = next(iter(n))
        v = n[tag]
        if tag == "f":
            return float.fromhex(v)
        if tag == "enum":
            try:
                return _class(v, path)[n["name"]]
            except KeyError:
                raise StateError(f"checkpoint: {v} has no member {n['name']} ({path})") from None
        if tag == "static":
            if cur is None or _static_kind(cur) != v:
                raise StateError(f"checkpoint: expected the host's {v} at {path}, this host has "
                                 f"{_static_kind(cur)}")
            return cur
        if tag == "ref":
            if v not in self.made:
                raise StateError(f"checkpoint: reference to {v} before it ({path})")
            return self.made[v]
        if tag == "bytes":
            return bytes.fromhex(v)
        if tag == "np":
            return np.frombuffer(bytes.fromhex(n["hex"]), dtype=np.dtype(v))[0]
        if tag == "msg":
            i, ext, rtr, err, fd, dlc, data = v
            return can.Message(arbitration_id=i, is_extended_id=ext, is_remote_frame=rtr,
                               is_error_frame=err, is_fd=fd, dlc=dlc, data=bytes.fromhex(data),
                               check=False, timestamp=0.0)
        if tag == "tuple":
            return tuple(self.node(x, _at(cur, i, tuple), f"{path}[{i}]")
                         for i, x in enumerate(v))
        if tag == "nt":
            cls = _class(v, path)
            return cls(*(self.node(x, _at(cur, i, cls), f"{path}.{f}")
                         for i, (f, x) in enumerate(zip(cls._fields, n["v"]))))
        if tag == "frozenset":
            return frozenset(self.node(x, None, path) for x in v)
        if tag in ("list", "deque"):
            kind = list if tag == "list" else deque
            out = cur if type(cur) is kind else kind()
            self.made[path] = out
            items = [self.node(x, _at(cur, i, kind), f"{path}[{i}]") for i, x in enumerate(v)]
            out.clear()
            out.extend(items)
            return out
        if tag in ("dict", "counter"):
            kind = dict if tag == "dict" else Counter
            out = cur if type(cur) is kind else kind()
            self.made[path] = out
            pairs = []
            for k, x in v:
                key = self.node(k, None, path)
                pairs.append((key, self.node(x, cur.get(key) if type(cur) is kind else None,
                                             f"{path}[{key!r}]")))
            out.clear()
            out.update(dict(pairs))      # a Counter counts the items of a list: a mapping
            return out
        if tag == "set":
            out = cur if type(cur) is set else set()
            self.made[path] = out
            out.clear()
            out.update(self.node(x, None, path) for x in v)
            return out
        if tag == "bytearray":
            out = cur if type(cur) is bytearray else bytearray()
            self.made[path] = out
            out[:] = bytes.fromhex(v)
            return out
        if tag == "ndarray":
            out = np.frombuffer(bytes.fromhex(n["hex"]), dtype=np.dtype(v)).reshape(n["shape"]).copy()
            self.made[path] = out
            return out
        if tag == "obj":
            return self._object(_class(v, path), n["a"], cur, path)
        raise StateError(f"checkpoint: unknown tag {tag!r} at {path}")

    def _object(self, cls, attrs: dict, cur, path: str):
        # a frozen object may be shared beyond the host (the session's settings): a new one
        own = type(cur) is cls and not _immutable(cls)
        out = cur if own else cls.__new__(cls)
        self.made[path] = out
        if own:
            missing = set(_attributes(cur)) - set(attrs)
            if missing:
                raise StateError(f"checkpoint: no {path}.{sorted(missing)[0]} in it (written "
                                 "by other code)")
        for name, x in attrs.items():
            before = getattr(cur, name, None) if type(cur) is cls else None
            if type(cur) is cls and not hasattr(cur, name):
                raise StateError(f"checkpoint: this code has no {path}.{name}")
            value = self.node(x, before, f"{path}.{name}")
            try:
                object.__setattr__(out, name, value)
            except AttributeError:
                raise StateError(f"checkpoint: this code has no {path}.{name}") from None
        return out


def _at(cur, i: int, kind):
    """The rebuilt host's counterpart of item ``i`` of a sequence (None where it has none)."""
    if isinstance(cur, kind) and i < len(cur):
        return cur[i]
    return None
