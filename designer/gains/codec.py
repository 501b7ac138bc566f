"""One declaration per result type: its JSON, its reading back and its JSON Schema.

A result type declares each of its fields once, as dataclass field metadata (:func:`entry`):
the JSON key (a dotted path places it in a nested object), the unit, whether it is written
always, only when set, or only when true, the condition under which it belongs to the file,
and how its value is written (the *form*: a number, a vector, a nested declared type, an
enum, ...). Entries computed from other fields (``success`` of a result, ``kind``) are
declared the same way with :func:`computed`; they are written, never read back. Types that
live in lower layers (``Validation``, ``Conflict``, ``DesignSettings``, ``OffsetGains``) are
declared here with :func:`declare`, without touching them.

From that declaration follow :func:`to_dict` (the JSON layout of docs/results.md, key order
included), :func:`from_dict` (its inverse: what was written is what is loaded; nothing is
recomputed) and :func:`json_schema` (the files in docs/schemas/).

Notes
-----
A type whose layout depends on its state (a UAV entry that was not designed, the two
allocation rules) declares alternative key orders with :func:`layouts`; every key still
takes its form and unit from its one entry. Plans are built once per type, so writing a
result costs a walk over its entries and nothing more.
"""

import dataclasses
import enum
import math
import types
import typing

import numpy as np

#: Write policies: always (None as null), only when not None, only when true.
ALWAYS, IF_SET, IF_TRUE = "always", "if_set", "if_true"
_MISSING = dataclasses.MISSING
_META = "designer.codec"
_ABSENT = object()  # no value declared for an absent key


# ---------------------------------------------------------------- forms
class Form:
    """How one value is written to JSON and read back, and its JSON Schema."""

    def encode(self, v, ctx):
        return v

    def decode(self, v, ctx):
        return v

    def schema(self):
        return {}


class Plain(Form):
    """A JSON scalar written as it is (number, integer, string, boolean)."""

    _TYPES = {float: "number", int: "integer", str: "string", bool: "boolean"}

    def __init__(self, kind):
        self.kind = kind

    def schema(self):
        return {"type": self._TYPES[self.kind]}


class Float(Form):
    """A number converted to a Python float on writing."""

    def encode(self, v, ctx):
        return float(v)

    def schema(self):
        return {"type": "number"}


class Vec(Form):
    """A vector: numpy array in the object, list of numbers in the JSON."""

    def encode(self, v, ctx):
        return [float(x) for x in v]

    def decode(self, v, ctx):
        return np.asarray(v, dtype=float)

    def schema(self):
        return {"type": "array", "items": {"type": ["number", "null"]}}


class Basis(Form):
    """A plane basis (e1, e2): a tuple of vectors, a list of two lists in the JSON."""

    def encode(self, v, ctx):
        return [[float(x) for x in e] for e in v]

    def decode(self, v, ctx):
        return tuple(np.asarray(e, dtype=float) for e in v)

    def schema(self):
        return {"type": "array", "minItems": 2, "maxItems": 2, "items": Vec().schema()}


class Numbers(Form):
    """A list (``depth`` 1) or list of lists (2) of numbers; null is read back as NaN."""

    def __init__(self, depth=1):
        self.depth = depth

    def encode(self, v, ctx):
        return list(v) if self.depth == 1 else [list(s) for s in v]

    def decode(self, v, ctx):
        nan = math.nan
        if self.depth == 1:
            return [nan if x is None else float(x) for x in v]
        return [[nan if x is None else float(x) for x in s] for s in v]

    def schema(self):
        item = {"type": ["number", "null"]}
        if self.depth == 2:
            item = {"type": "array", "items": item}
        return {"type": "array", "items": item}


class Listed(Form):
    """A sequence written as a list, read back as a tuple (or a list, ``as_tuple`` False)."""

    def __init__(self, items=None, *, as_tuple=True):
        self.items, self.as_tuple = items, as_tuple

    def encode(self, v, ctx):
        if self.items is None:
            return list(v)
        return [self.items.encode(x, ctx) for x in v]

    def decode(self, v, ctx):
        out = v if self.items is None else [self.items.decode(x, ctx) for x in v]
        return tuple(out) if self.as_tuple else list(out)

    def schema(self):
        return {"type": "array", **({} if self.items is None else {"items": self.items.schema()})}


class Raw(Form):
    """A value written and read as it is, with the schema given (free-form objects)."""

    def __init__(self, schema=None, *, drop_when_reproducible=()):
        self._schema = schema or {}
        self.drop = drop_when_reproducible

    def encode(self, v, ctx):
        v = dict(v) if isinstance(v, dict) else v
        if ctx.reproducible and self.drop:
            for k in self.drop:
                v.pop(k, None)
        return v

    def decode(self, v, ctx):
        return dict(v) if isinstance(v, dict) else v

    def schema(self):
        return dict(self._schema)


class Enum(Form):
    """A str-valued enum: its value in the JSON, the member in the object."""

    def __init__(self, cls):
        self.cls = cls

    def encode(self, v, ctx):
        return self.cls(v).value

    def decode(self, v, ctx):
        return self.cls(v)

    def schema(self):
        return {"type": "string", "enum": [m.value for m in self.cls]}


class Record(Form):
    """A nested declared type (a dataclass with entries, or one :func:`declare`-d)."""

    def __init__(self, cls):
        self.cls = cls

    def encode(self, v, ctx):
        return _encode(v, ctx)

    def decode(self, v, ctx):
        return _decode(self.cls, v, ctx)

    def schema(self):
        return {"$ref": f"#/$defs/{self.cls.__name__}"}


class Mapping(Record):
    """A plain dict in the object, laid out in the JSON by the declaration of ``cls``."""

    def encode(self, v, ctx):
        return {e.key[0]: v.get(e.name) for e in _plan(self.cls).entries}

    def decode(self, v, ctx):
        return dict(v)


class OneOf(Form):
    """One of several declared types, chosen on reading by ``choose(value, ctx)``."""

    def __init__(self, *classes, choose):
        self.classes, self.choose = classes, choose

    def encode(self, v, ctx):
        return _encode(v, ctx)

    def decode(self, v, ctx):
        return _decode(self.choose(v, ctx), v, ctx)

    def schema(self):
        return {"anyOf": [{"$ref": f"#/$defs/{c.__name__}"} for c in self.classes]}


# ---------------------------------------------------------------- declarations
@dataclasses.dataclass(frozen=True)
class Entry:
    """One key of a type's JSON (built from a field's metadata)."""

    name: str
    key: tuple
    form: Form
    write: str = ALWAYS
    when: str | None = None
    unit: str | None = None
    doc: str = ""
    nullable: bool = False
    fill: str | None = None
    wallclock: bool = False
    flatten: str | None = None
    source: object = None
    load: object = None
    null: object = None
    missing: object = _ABSENT
    has_default: bool = True


def entry(default=_MISSING, *, key=None, form=None, write=ALWAYS, when=None, unit=None, doc="",
          nullable=None, fill=None, wallclock=False, flatten=None, load=None, null=None,
          missing=_ABSENT, default_factory=_MISSING, **field_kw):
    """A dataclass field with its JSON declaration.

    Parameters
    ----------
    key : str, optional
        The JSON key (default the field's name); ``"a.b"`` places it in the object ``a``.
    form : Form, optional
        How the value is written; default from the field's type (float, int, str, bool, a
        str enum, a declared dataclass, np.ndarray as a vector).
    write : {ALWAYS, IF_SET, IF_TRUE}
        Written always (None as null), only when not None, or only when true.
    when : str, optional
        Name of an attribute of the object: the key is written only when it is true.
    unit, doc : str
        For the schema (and the reader): the unit and one line of meaning.
    nullable : bool, optional
        May be null in the JSON; default: the type admits None.
    fill : str, optional
        Attribute giving the value written when the field is None.
    wallclock : bool
        A wall-clock figure: written null with ``reproducible``.
    flatten : str, optional
        The nested record's keys are written into the parent object; on reading it is
        present when the parent holds the key named here.
    load : callable, optional
        ``load(data)``: the value on reading, from the whole object (a key not written).
    null : object
        The value read for a JSON null (default None; NaN for flown numbers).
    missing : object
        The value read for an absent key (default: the field's default, else None).
    """
    meta = {"key": key, "form": form, "write": write, "when": when, "unit": unit, "doc": doc,
            "nullable": nullable, "fill": fill, "wallclock": wallclock, "flatten": flatten,
            "load": load, "null": null, "missing": missing}
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={_META: meta}, **field_kw)


def computed(key, source, *, form=None, write=ALWAYS, when=None, unit=None, doc="",
             nullable=False, value_type=str):
    """A key written from ``source`` (an attribute name, or ``callable(obj, reproducible)``);
    never read back. Declared as a field (not in ``__init__``) so that it has its place."""
    meta = {"key": key, "form": form or _form_of(value_type), "write": write, "when": when,
            "unit": unit, "doc": doc, "nullable": nullable, "source": source}
    return dataclasses.field(default=None, init=False, repr=False, compare=False,
                             metadata={_META: meta})


def layouts(selector, **orders):
    """Alternative key orders: ``selector`` names an attribute; ``orders`` maps its value
    (``str()`` of it) to a tuple of field names, a name ending in ``!`` written always and
    one ending in ``?`` only when set. Without a match the declaration order holds."""
    return {"selector": selector, "orders": orders}


_EXTERNAL = {}


def declare(cls, *, order=None, build=None, **entries):
    """Declare a type of a lower layer: its fields (``order``, default all in their order)
    with the :func:`entry` keywords given per field in ``entries``; ``build(kw, data)``
    makes the object on reading (default ``cls(**kw)``)."""
    fs = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    _EXTERNAL[cls] = ([_entry_of(n, hints.get(n), entries.get(n, {}), _has_default(fs[n]))
                       for n in order or list(fs)], build)
    _PLANS.pop(cls, None)


# ---------------------------------------------------------------- plans
class _Plan:
    def __init__(self, cls, entries, build, variants):
        self.cls, self.entries, self.build, self.variants = cls, entries, build, variants
        self.by_name = {e.name: e for e in entries}
        self.default = [(e, e.write) for e in entries]
        self.orders = {}
        self._steps, self._variant_steps, self.read = None, {}, None
        if variants:
            for value, names in variants["orders"].items():
                self.orders[value] = [self._item(n) for n in names]

    def _item(self, name):
        if name[-1] in "!?":
            return self.by_name[name[:-1]], ALWAYS if name[-1] == "!" else IF_SET
        return self.by_name[name], self.by_name[name].write

    def layout(self, obj):
        if not self.orders:
            return self.default
        return self.orders.get(str(getattr(obj, self.variants["selector"])), self.default)

    def steps(self, obj):
        """The layout of ``obj`` compiled for writing (:func:`_step`), built once per layout."""
        if not self.orders:
            if self._steps is None:
                self._steps = _steps(self.default)
            return self._steps
        which = str(getattr(obj, self.variants["selector"]))
        if which not in self._variant_steps:
            self._variant_steps[which] = _steps(self.orders.get(which, self.default))
        return self._variant_steps[which]


#: Forms whose writing is the value itself (no call needed).
_IDENTITY = (Form, Plain)


def _steps(layout):
    """One tuple per key written: (field, source, source is callable, when, fill, write,
    wall-clock, encoder or None, flatten, path of the nested object, key)."""
    out = []
    for e, write in layout:
        if e.load is not None:  # not a key
            continue
        identity = type(e.form) in _IDENTITY or (type(e.form) is Raw and not e.form.drop)
        out.append((e.name, e.source, callable(e.source), e.when, e.fill, write, e.wallclock,
                    None if identity else e.form.encode, e.flatten is not None, e.key[:-1],
                    e.key[-1]))
    return out


_PLANS = {}


def _unwrap(tp):
    """(type without None, admits None)."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return (args[0] if len(args) == 1 else None), True
    return tp, False


def _form_of(tp):
    if tp is np.ndarray:
        return Vec()
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return Enum(tp)
    if tp in Plain._TYPES:
        return Plain(tp)
    if isinstance(tp, type) and (dataclasses.is_dataclass(tp) or tp in _EXTERNAL):
        return Record(tp)
    return Raw()


def _has_default(f):
    return f.default is not _MISSING or f.default_factory is not _MISSING


def _entry_of(name, tp, meta, has_default=True):
    base, admits_none = _unwrap(tp)
    key = meta.get("key") or name
    nullable = meta.get("nullable")
    return Entry(name=name, key=tuple(key.split(".")), form=meta.get("form") or _form_of(base),
                 write=meta.get("write", ALWAYS), when=meta.get("when"), unit=meta.get("unit"),
                 doc=meta.get("doc", ""),
                 nullable=admits_none if nullable is None else nullable,
                 fill=meta.get("fill"), wallclock=meta.get("wallclock", False),
                 flatten=meta.get("flatten"), source=meta.get("source"), load=meta.get("load"),
                 null=meta.get("null"), missing=meta.get("missing", _ABSENT),
                 has_default=has_default)


def _plan(cls):
    plan = _PLANS.get(cls)
    if plan is None:
        if cls in _EXTERNAL:
            entries, build = _EXTERNAL[cls]
            plan = _Plan(cls, entries, build, None)
        else:
            hints = typing.get_type_hints(cls)
            entries = [_entry_of(f.name, hints.get(f.name), f.metadata[_META], _has_default(f))
                       for f in dataclasses.fields(cls) if _META in f.metadata]
            plan = _Plan(cls, entries, getattr(cls, "_from_json", None),
                         getattr(cls, "JSON_LAYOUTS", None))
        _PLANS[cls] = plan
    return plan


# ---------------------------------------------------------------- writing and reading
class _Ctx:
    __slots__ = ("reproducible", "root")

    def __init__(self, reproducible=False, root=None):
        self.reproducible, self.root = reproducible, root


def _encode(obj, ctx):
    out = {}
    rep = ctx.reproducible
    for name, src, call, when, fill, write, wall, enc, flat, path, key in \
            _plan(type(obj)).steps(obj):
        if when is not None and not getattr(obj, when):
            continue
        if src is None:
            v = getattr(obj, name)
            if v is None and fill is not None:
                v = getattr(obj, fill)
        else:
            v = src(obj, rep) if call else getattr(obj, src)
        if v is None:
            if write != ALWAYS:
                continue
        elif write == IF_TRUE and not v:
            continue
        elif wall and rep:
            v = None
        elif enc is not None:
            v = enc(v, ctx)
        if flat:
            out.update(v or {})
            continue
        target = out
        for k in path:
            target = target.setdefault(k, {})
        target[key] = v
    return out


def _get(d, key):
    for k in key:
        if not isinstance(d, dict) or k not in d:
            return _MISSING
        d = d[k]
    return d


def _read_steps(plan):
    """One tuple per field read: (field, load, flatten, key path, decoder or None, value for
    null, value for an absent key or _ABSENT, the field has a default)."""
    out = []
    for e in plan.entries:
        if e.source is not None:  # computed: never read back
            continue
        identity = type(e.form) in _IDENTITY
        out.append((e.name, e.load, e.flatten, e.key, None if identity else e.form.decode,
                    e.null, e.missing, e.has_default))
    return out


def _decode(cls, d, ctx):
    if d is None:
        return None
    plan = _plan(cls)
    if plan.read is None:
        plan.read = _read_steps(plan)
    kw = {}
    for name, load, flatten, key, dec, null, missing, has_default in plan.read:
        if load is not None:  # not a key: derived on reading from the whole object
            kw[name] = load(d)
            continue
        if flatten is not None:
            raw = d if flatten in d else None
        elif len(key) == 1:
            raw = d.get(key[0], _MISSING)
        else:
            raw = _get(d, key)
        if raw is _MISSING:
            if missing is not _ABSENT:
                kw[name] = missing
            elif not has_default:
                kw[name] = None  # a required key absent: None, as d.get() gave before
            continue
        kw[name] = null if raw is None else (raw if dec is None else dec(raw, ctx))
    if plan.build is not None:
        return plan.build(kw, d)
    return cls(**kw)


def to_dict(obj, *, reproducible=False):
    """The JSON (plain dicts and lists) of a declared object; ``reproducible``: wall-clock
    figures null."""
    return _encode(obj, _Ctx(reproducible))


def from_dict(cls, data):
    """The object of type ``cls`` that :func:`to_dict` wrote as ``data`` (None for None)."""
    return _decode(cls, data, _Ctx(root=data))


class Codec:
    """Mixin: ``to_dict`` and ``from_dict`` of a declared dataclass, by :mod:`codec`."""

    def to_dict(self, *, reproducible=False):
        return to_dict(self, reproducible=reproducible)

    @classmethod
    def from_dict(cls, data):
        return from_dict(cls, data)


# ---------------------------------------------------------------- JSON Schema
def _nullable(s):
    if "$ref" in s or "anyOf" in s:
        return {"anyOf": [s, {"type": "null"}]}
    if "type" not in s:
        return s
    t = s["type"] if isinstance(s["type"], list) else [s["type"]]
    return {**s, "type": t if "null" in t else [*t, "null"]}


def _entry_schema(e):
    s = e.form.schema()
    # a number that is not finite is written as null (docs/results.md)
    if e.nullable or e.wallclock or s.get("type") == "number":
        s = _nullable(s)
    text = " ".join(x for x in (f"[{e.unit}]" if e.unit else "", e.doc) if x)
    return {**s, "description": text} if text else s


def _required(plan, e):
    """Written in every layout of its type, whatever the object's state."""
    if e.write != ALWAYS or e.when is not None or e.flatten is not None:
        return False
    return all(any(x is e and w == ALWAYS for x, w in order) for order in plan.orders.values())


def _add_defs(form, defs):
    for f in _forms(form):
        if f.cls not in defs:
            defs[f.cls] = None  # placeholder against cycles
            defs[f.cls] = _object_schema(f.cls, defs)


def _object_schema(cls, defs):
    plan = _plan(cls)
    out = {"type": "object", "properties": {}, "required": []}
    doc = (cls.__doc__ or "").strip().splitlines()
    if doc:
        out["description"] = doc[0]
    for e in plan.entries:
        _add_defs(e.form, defs)
        if e.load is not None:  # not a key
            continue
        if e.flatten is not None:
            sub = defs[e.form.cls]["properties"]
            out["properties"].update({k: v for k, v in sub.items()
                                      if k not in out["properties"]})
            continue
        target, required = out, _required(plan, e)
        for k in e.key[:-1]:
            if k not in target["properties"]:
                target["properties"][k] = {"type": "object", "properties": {}, "required": []}
            # keys placed into an entry's object (a 3D pair's validation.pairs)
            target["properties"][k].setdefault("properties", {})
            target["properties"][k].setdefault("required", [])
            if required and k not in target["required"]:
                target["required"].append(k)
            target = target["properties"][k]
        target["properties"][e.key[-1]] = _entry_schema(e)
        if required:
            target["required"].append(e.key[-1])
    return out


def _forms(form):
    if isinstance(form, OneOf):
        return [Record(c) for c in form.classes]
    if isinstance(form, Listed) and form.items is not None:
        return _forms(form.items)
    return [form] if isinstance(form, Record) else []


def json_schema(cls, *, schema_id=None, title=None, fix=None):
    """The JSON Schema (draft 2020-12) of the JSON :func:`to_dict` writes for ``cls``.

    ``fix`` maps top-level keys to schema keywords that narrow them for one kind of file
    (e.g. ``{"kind": {"const": "fleet"}}``).
    """
    defs = {}
    top = _object_schema(cls, defs)
    for k, v in (fix or {}).items():
        prop = top["properties"][k]
        top["properties"][k] = {**{x: y for x, y in prop.items() if x != "anyOf"}, **v}
    out = {"$schema": "https://json-schema.org/draft/2020-12/schema"}
    if schema_id:
        out["$id"] = schema_id
    if title:
        out["title"] = title
    out.update(top)
    out["$defs"] = {c.__name__: defs[c] for c in sorted(defs, key=lambda c: c.__name__)}
    return out
