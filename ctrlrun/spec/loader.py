"""Load an experiment file: safe YAML, ``--set`` overrides, pydantic, located errors."""

from __future__ import annotations

import copy
import difflib
import functools
import hashlib
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from ctrlrun.errors import Issue, SpecError
from ctrlrun.spec.experiment import Experiment
from ctrlrun.spec.yaml_source import YamlSyntaxError, compose, construct, locate

__all__ = ["Source", "dump_yaml", "error_message", "experiment_sha256", "issue_at", "load",
           "loads", "overrides_of", "parse_override", "source_label"]

_INPUT_SHOULD_BE = "Input should be "
_VALUE_ERROR = "Value error, "


@dataclass(frozen=True)
class Source:
    """Where an experiment came from.

    ``path`` is the file name, ``sha256`` the ``experiment_sha256`` of the experiment as
    loaded, ``overrides`` the ``--set`` (dotted path, value) pairs in the order given,
    ``data`` the YAML data validated (overrides applied) and ``text`` its YAML: the file's
    own text, or with overrides that data dumped (on first use: a sweep makes thousands).
    """

    path: str
    sha256: str
    overrides: tuple[tuple[str, Any], ...] = ()
    data: Any = field(default=None, repr=False, compare=False)
    file_text: str | None = field(default=None, repr=False)

    @functools.cached_property
    def text(self) -> str:
        """The experiment's YAML after ``--set``."""
        return self.file_text if self.file_text is not None else dump_yaml(self.data)


def experiment_sha256(experiment: Experiment) -> str:
    """SHA-256 of the canonical JSON of the validated experiment (keys sorted).

    Overrides applied and defaults filled, so two runs with different ``--set`` values
    never share a hash, and the same file with the same overrides always gives the same
    one; comments and layout do not count.
    """
    data = experiment.model_dump(mode="json", exclude_none=True)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def source_label(experiment: Experiment, sha256: str | None = None) -> str:
    """The file ``experiment`` was loaded from, or ``<derived from FILE>``.

    An experiment whose content no longer hashes to the one loaded (a variant made with
    ``model_copy(update=...)``, or changed in place) is derived; one never loaded from
    text is ``<in memory>``. ``sha256`` is its ``experiment_sha256``, when known.
    """
    source = experiment._source
    if not isinstance(source, Source):
        return "<in memory>"
    if (sha256 or experiment_sha256(experiment)) != source.sha256:
        return f"<derived from {source.path}>"
    return source.path


def issue_at(experiment: Experiment, path: Sequence[str | int], message: str) -> SpecError:
    """A SpecError at ``path`` (keys and indices) of the file ``experiment`` was loaded from.

    For input that validates but cannot serve the command (a tuner asked for a state
    feedback): the message still names file:line:column and the field. An experiment
    never loaded from text is placed at 1:1 of ``<in memory>``.
    """
    source = experiment._source
    if not isinstance(source, Source):
        return SpecError([Issue("<in memory>", 1, 1, _dotted(path), message)])
    where = locate(compose(source.text), list(path))
    return SpecError([Issue(source.path, where.line, where.column, where.field, message)])


def overrides_of(experiment: Experiment) -> dict[str, Any]:
    """The ``--set`` overrides applied when loading, dotted path -> value, in order."""
    source = experiment._source
    return dict(source.overrides) if isinstance(source, Source) else {}


def load(path: str | Path, overrides: Sequence[str] = ()) -> Experiment:
    """Read, override and validate the experiment at ``path``.

    Raises
    ------
    SpecError
        With every issue found (file, 1-based line and column, field, message).
    """
    name = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as err:
        raise SpecError([Issue(name, 1, 1, "(file)", f"cannot read: {err.strerror}")]) from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise SpecError([Issue(name, 1, 1, "(file)", "expected UTF-8 text")]) from err
    return loads(text, name=name, overrides=overrides)


def loads(text: str, *, name: str = "<string>", overrides: Sequence[str] = (),
          overrides_from: str = "--set") -> Experiment:
    """Validate experiment YAML ``text``; ``name`` is used in error messages, and an error
    in an overridden value says it came ``from`` ``overrides_from``."""
    try:
        node, data = _composed(text)
    except YamlSyntaxError as err:
        raise SpecError([Issue(name, err.line, err.column, err.field, str(err))]) from err
    data = copy.deepcopy(data)
    if data is None:
        raise SpecError(
            [Issue(name, 1, 1, "(document)", "expected a mapping (version, name, plant, "
                   "controller, simulation, ...), got an empty file")]
        )
    overridden: list[tuple[str, Any]] = []
    for text_override in overrides:
        path, value = parse_override(text_override, name)
        _set_path(data, path, value, name, text_override)
        overridden.append((_dotted(path), value))
    try:
        experiment = Experiment.model_validate(data)
    except ValidationError as err:
        raise SpecError(list(_issues(err, node, name, [p for p, _ in overridden],
                                     overrides_from))) from err
    experiment._source = Source(name, experiment_sha256(experiment), tuple(overridden), data,
                                None if overrides else text)
    return experiment


@functools.lru_cache(maxsize=8)
def _composed(text: str) -> tuple[yaml.Node | None, Any]:
    """The node tree and data of ``text``, remembered: a sweep loads one file per variant
    (the data is copied before overrides change it; the nodes are only read)."""
    node = compose(text)
    return node, construct(node) if node is not None else None


def dump_yaml(data: Any) -> str:
    """YAML text of plain data, keys in their given order."""
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, default_flow_style=None)


# A plain decimal number as the loader's resolvers read it (int first, as YAML 1.2's core).
_NUMBER = re.compile(r"^(?:(?P<int>[-+]?[0-9]+)|[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)"
                     r"(?:[eE][-+]?[0-9]+)?)$")
_OVERRIDE = re.compile(r"^(?P<path>[A-Za-z_][\w.\[\]]*)=(?P<value>.*)$", re.DOTALL)


def parse_override(text: str, file: str = "<override>") -> tuple[list[str | int], Any]:
    """Split ``a.b[0].c=value`` into a path and a YAML-parsed value."""
    match = _OVERRIDE.match(text)
    if match is None:
        raise SpecError(
            [Issue(file, 1, 1, "--set", f"expected FIELD.PATH=VALUE, got {text!r}")]
        )
    path: list[str | int] = []
    for part in re.split(r"\.|\[", match["path"].replace("]", "")):
        path.append(int(part) if part.isdigit() else part)
    number = _NUMBER.match(match["value"])
    if number is not None:  # the YAML 1.2 core schema's decimal int or float, read as it would
        return path, (int if number["int"] else float)(match["value"])
    try:
        node = compose(match["value"] or "null")
        value = construct(node) if node is not None else None
    except YamlSyntaxError as err:
        raise SpecError([Issue(file, 1, 1, f"--set {match['path']}", str(err))]) from err
    return path, value


def _set_path(data: Any, path: list[str | int], value: Any, file: str, text: str) -> None:
    target = data
    for depth, item in enumerate(path):
        last = depth == len(path) - 1
        if isinstance(target, dict) and isinstance(item, str):
            if last:
                target[item] = value
                return
            target = target.setdefault(item, [] if isinstance(path[depth + 1], int) else {})
        elif isinstance(target, list) and isinstance(item, int) and item < len(target):
            if last:
                target[item] = value
                return
            target = target[item]
        elif isinstance(target, list) and isinstance(item, int):
            where = _dotted(path[:depth]) or "the list"
            raise SpecError([Issue(file, 1, 1, f"--set {_dotted(path)}",
                                   f"expected an index below {len(target)} ({where} has "
                                   f"{len(target)} item(s) in the file), got {item}")])
        else:
            break
    raise SpecError([Issue(file, 1, 1, f"--set {_dotted(path)}",
                           f"expected a path into the experiment, got {text!r}")])


def _dotted(path: Iterable[str | int]) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def _issues(
    err: ValidationError, node: yaml.Node | None, file: str, overridden: list[str],
    overrides_from: str = "--set",
) -> Iterable[Issue]:
    seen = set()
    for error in err.errors(include_url=False):
        loc = list(error["loc"])
        ctx = error.get("ctx") or {}
        if error["type"] == "unknown_key":
            loc.append(ctx["key"])
        elif error["type"] == "field_error":
            loc.extend(int(p) if p.isdigit() else p for p in re.split(r"\.", ctx["path"]))
            if "key" in ctx:
                loc.append(ctx["key"])
        elif error["type"] in ("union_tag_invalid", "union_tag_not_found"):
            loc.append(ctx["discriminator"].strip("'"))
        where = locate(node, loc, ctx.get("offset"))
        message = error_message(error)
        if any(where.field == o or where.field.startswith(o + ".") for o in overridden):
            message += f" (value from {overrides_from})"
        issue = Issue(file, where.line, where.column, where.field, message)
        if issue not in seen:
            seen.add(issue)
            yield issue


def error_message(error: dict[str, Any]) -> str:
    """One pydantic error as ``expected ..., got ...`` (shared by files and the CLI)."""
    kind, ctx, got = error["type"], error.get("ctx") or {}, error.get("input")
    if kind in ("unknown_key", "field_error"):
        return ctx["text"]
    if kind == "missing":
        return "expected a value (required field), got nothing"
    if kind == "union_tag_invalid":
        tags = [t.strip().strip("'") for t in ctx["expected_tags"].split(",")]
        close = difflib.get_close_matches(str(ctx["tag"]), tags, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"expected one of {', '.join(tags)}, got {ctx['tag']!r}{hint}"
    if kind == "union_tag_not_found":
        return f"expected a {ctx['discriminator']} key naming the variant, got none"
    if kind == "literal_error":
        options = [o.strip().strip("'") for o in re.split(r",| or ", ctx["expected"]) if o.strip()]
        close = difflib.get_close_matches(str(got), options, n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        return f"expected one of {', '.join(options)}, got {_describe(got)}{hint}"
    if kind == "string_pattern_mismatch":
        return f"expected text matching {ctx['pattern']}, got {_describe(got)}"
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return f"expected a mapping, got {_describe(got)}"
    if kind in ("too_short", "too_long"):
        bound = ctx["min_length"] if kind == "too_short" else ctx["max_length"]
        items = "item" if bound == 1 else "items"
        return (f"expected at {'least' if kind == 'too_short' else 'most'} {bound} {items}, "
                f"got {_describe(got)}")
    text = error["msg"]
    if text.startswith(_VALUE_ERROR):
        text = text[len(_VALUE_ERROR):]
    elif text.startswith(_INPUT_SHOULD_BE):
        text = "expected " + text[len(_INPUT_SHOULD_BE):]
        text = re.sub(r"^expected (greater|less)", r"expected a value \1", text)
    if " got " not in text:
        text += f", got {_describe(got)}"
    return text


def _describe(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"string {value!r}"
    if value is None:
        return "null"
    return repr(value)
