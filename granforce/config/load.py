"""Reading a YAML config: the text parsed (a key given twice refused, numbers read as people
write them) and validated into granforce.config.schema's Config, every refusal one line that
names the file and the key, in the words of docs/config.md."""
from __future__ import annotations

import re
from pathlib import Path

import yaml
from pydantic import ValidationError

from granforce.config import schema
from granforce.config.build import refuse_scene_unused
from granforce.config.schema import Config
from granforce.errors import UserError
from granforce.inputs import read_text


class _ConfigLoader(yaml.SafeLoader):
    """YAML's safe loader, refusing a key given twice in one mapping (PyYAML would silently
    keep the last, e.g. drop a whole first ``scene:`` section), and reading every float that
    YAML 1.2 reads as one."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            # YAML 1.1 reads the keys `on` and `off` (an input's two values) as booleans; as
            # keys they are words, as YAML 1.2 reads them
            if key_node.tag == "tag:yaml.org,2002:bool" and key_node.value.lower() in ("on", "off", "yes", "no"):
                key_node.tag = "tag:yaml.org,2002:str"
            key = self.construct_object(key_node, deep=deep)
            try:
                first = seen.setdefault(key, key_node.start_mark.line + 1)
            except TypeError:   # an unhashable key; the base class reports it
                continue
            if first != key_node.start_mark.line + 1:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first at line {first})", key_node.start_mark)
        return super().construct_mapping(node, deep)


# PyYAML reads YAML 1.1, where a float needs a dot and a signed exponent: `1e-2`, `1E5` and
# `-.5` would be texts, and refused as "expected a number". Resolved after YAML 1.1's own
# forms, so that only texts that were none of them become floats.
_ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+
                   |[-+]?\.[0-9][0-9_]*(?:[eE][-+]?[0-9]+)?)$""", re.X),
    list("-+0123456789."))


# pydantic labels a union's branches in an error's location ('scene.load.float'); these are not keys
def _is_branch_label(part) -> bool:
    return isinstance(part, str) and (part in ("float", "int", "str", "bool") or part[:1].isupper()
                                      or any(c in part for c in "[]-"))


def _section_words(class_name: str) -> str:
    model = vars(schema).get(class_name)
    fields = list(getattr(model, "model_fields", {}))
    if not fields:
        return "a mapping"
    return f"a mapping with keys {', '.join(fields)}"


def expected_words(err: dict) -> str:
    """What a key allows, in the words of docs/config.md rather than the validator's."""
    kind, ctx = err["type"], err.get("ctx") or {}
    words = {
        "float_parsing": "a number", "float_type": "a number", "finite_number": "a finite number",
        "int_parsing": "a whole number", "int_type": "a whole number", "int_from_float": "a whole number",
        "bool_parsing": "true or false", "bool_type": "true or false", "string_type": "a text",
        "list_type": "a list", "dict_type": "a mapping",
    }
    if kind in words:
        return words[kind]
    if kind == "model_type":
        return _section_words(ctx.get("class_name", ""))
    for k, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
        if k in ctx and kind.startswith(("greater", "less")):
            return f"a number {op} {ctx[k]}"
    if kind == "too_short":
        return f"at least {ctx.get('min_length')} item(s)"
    if kind == "too_long":
        return f"at most {ctx.get('max_length')} item(s)"
    if kind == "literal_error":
        return "one of " + str(ctx.get("expected", "")).replace("'", "")
    return err["msg"].removeprefix("Input should be ").removeprefix("Value error, ")


def _key(err: dict) -> list:
    parts = list(err["loc"])
    # the objective-kind tag pydantic puts after a list index (see AnyObjective) is no key either
    parts = [p for i, p in enumerate(parts) if not (p in ("quantity", "gate") and i and isinstance(parts[i - 1], int))]
    return [p for p in parts if not _is_branch_label(p)]


def _format_validation_error(path: str, exc: ValidationError) -> str:
    errors = exc.errors()
    first = errors[0]
    if isinstance(first.get("input"), (dict, list)):
        # a mapping or list given where one branch takes a plain value: the user meant the
        # branch that takes the mapping, so report what is wrong inside it
        inner = [e for e in errors if len(_key(e)) > len(_key(first)) and _key(e)[:len(_key(first))] == _key(first)]
        first = inner[0] if inner else first
    loc = _key(first)
    name = ".".join(str(p) for p in loc)
    if first["type"] == "extra_forbidden":
        return f"{path}: unknown key '{name}'"
    if first["type"] == "missing":
        return f"{path}: key '{name}' is missing (required)"
    where = f"key '{name}': " if name else ""
    if first["type"] == "value_error":   # the project's own checks say what they found
        return f"{path}: {where}{first['msg'].removeprefix('Value error, ')}"
    # every branch of a union that the value failed, e.g. scene.load: a number or a sweep
    same = [e for e in errors if _key(e) == loc and e["type"] != "extra_forbidden"]
    allowed = " or ".join(dict.fromkeys(expected_words(e) for e in same))
    got = first.get("input")
    # as the YAML was written: `true`, not Python's True
    shown = str(got).lower() if isinstance(got, bool) else repr(got)
    tail = "" if got is None or isinstance(got, dict) else f", got {shown}"
    return f"{path}: {where}expected {allowed}{tail}"


def read_yaml(text: str):
    """A config's YAML as Python data, read as parse_config reads it (YAML 1.2's floats, the keys
    on and off as words, no key twice)."""
    return yaml.load(text, Loader=_ConfigLoader)  # noqa: S506 - a SafeLoader


def parse_config(text: str, source: str = "<config>", empty_ok: bool = True) -> Config:
    """``empty_ok=False`` refuses a text with no settings (a config file the user gave)."""
    try:
        data = yaml.load(text, Loader=_ConfigLoader)  # noqa: S506 - a SafeLoader
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if problem.startswith("duplicate key"):
            return_line = f" at line {mark.line + 1}" if mark else ""
            raise UserError(f"{source}: {problem.replace('duplicate key', 'key', 1)} is given again{return_line}; "
                            "give each key once") from None
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise UserError(f"{source}: YAML syntax error{where}: {problem}") from None
    if data is None:
        if not empty_ok:
            # an empty file is far more likely the wrong or an unsaved file than a wish for every default
            raise UserError(f"{source}: holds no settings (it is empty or only comments); write `scene: {{}}` "
                            "to run with every default")
        data = {}
    if not isinstance(data, dict):
        raise UserError(f"{source}: the top level must be a mapping of sections, got {type(data).__name__}")
    try:
        # a scene.disks path is relative to the config file
        base = Path(source).parent if Path(source).is_file() else None
        return Config.model_validate(data, context={"base": base, "source": source})
    except ValidationError as exc:
        raise UserError(_format_validation_error(source, exc)) from None


def load_config(path: str | Path | None) -> tuple[Config, str]:
    """Read and validate a YAML file, refusing a key its scene does not use (SCENE_UNUSED);
    returns the config and its text (for provenance)."""
    if path is None:
        # the stored text must parse again: the paper's scene takes no response section
        defaults = Config().model_dump(mode="json", exclude={"response"})
        return parse_config("", "<defaults>"), yaml.safe_dump(defaults, sort_keys=False)
    p = Path(path)
    text = read_text(p, "config file")
    cfg = parse_config(text, str(p), empty_ok=False)
    # here, where every command's config passes: a key its scene does not use is refused by all
    refuse_scene_unused(cfg, str(p))
    return cfg, text


def config_yaml(cfg: Config) -> str:
    """YAML that parses back to ``cfg`` (a config changed in code, stored for provenance): only
    the keys it sets, so the paper's scene gets no response section, and particle numbers kept
    as numbers (JSON mode would make `fixed: {12: soft}` a text key, which strict mode refuses)."""
    def plain(v):
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [plain(x) for x in v]
        return v

    return yaml.safe_dump(plain(cfg.model_dump(exclude_unset=True)), sort_keys=False)
