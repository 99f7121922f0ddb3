"""Bounded YAML loading: bombs, deep nesting, recursion and tags give a clear error, fast.

The attacks are the issue's: a "billion laughs" of 8 and 9 levels (0.5 KB of text that expands to
10^8 and 10^9 nodes), 500-deep nesting, a recursive alias and code-execution tags. The oracle for
"nothing was built" is the node budget: an accepted document never has more than
``MAX_YAML_NODES`` nodes, which the tests count independently with a plain walk.
"""

from __future__ import annotations

import doctest
from pathlib import Path

import pytest
import yaml

from xsarm_twist.core import safe_yaml
from xsarm_twist.core.dance import DanceError, load_dance, parse_dance_text
from xsarm_twist.core.safe_yaml import (
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    YamlError,
    describe,
    load_yaml,
)
from xsarm_twist.sim.configs import load_mode_config, load_motor_config


def laughs(levels: int, key: str = "segments") -> str:
    """A billion-laughs document: level k is ten aliases of level k-1 (10^(levels+1) leaves)."""
    lines = ["joints: [waist]", "l0: &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    for k in range(1, levels + 1):
        lines.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * 10) + "]")
    lines.append(f"{key}: *l{levels}")
    return "\n".join(lines) + "\n"


def count_nodes(value) -> int:
    """Independent count of the nodes of a constructed document (aliases counted each time)."""
    if isinstance(value, dict):
        return 1 + sum(count_nodes(k) + count_nodes(v) for k, v in value.items())
    if isinstance(value, list):
        return 1 + sum(count_nodes(v) for v in value)
    return 1


def test_docstring_examples():
    result = doctest.testmod(safe_yaml, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize("levels", [8, 9, 20])
def test_billion_laughs_is_refused_before_expansion(levels):
    text = laughs(levels)
    assert len(text) < 1500, len(text)  # the attack is small: the expansion is what must be refused
    with pytest.raises(YamlError, match=f"more than {MAX_YAML_NODES} nodes with its aliases expanded") as info:
        load_yaml(text)
    assert len(str(info.value)) < 200


@pytest.mark.parametrize("levels", [8, 9])
def test_billion_laughs_dance_gives_a_short_dance_error(levels):
    with pytest.raises(DanceError, match=r"^bomb\.yaml: invalid YAML: line \d+, column \d+: .*nodes") as info:
        parse_dance_text(laughs(levels), "bomb.yaml")
    assert len(str(info.value)) < 300


def test_aliases_within_the_budget_still_work():
    doc = load_yaml(laughs(3, key="x"))  # 10^4 leaves: fine
    assert count_nodes(doc) <= MAX_YAML_NODES
    assert len(doc["x"]) == 10 and len(doc["x"][0][0][0]) == 10
    merged = load_yaml("base: &b {a: 1}\nderived: {<<: *b, c: 2}\n")
    assert merged["derived"] == {"a": 1, "c": 2}


@pytest.mark.parametrize("depth", [MAX_YAML_DEPTH + 1, 500, 5000])
def test_deep_nesting_is_refused_without_recursion_error(depth):
    for text in ("[" * depth + "]" * depth, "{a: " * depth + "1" + "}" * depth,
                 "".join(f"{' ' * k}k:\n" for k in range(min(depth, 1000)))):
        # our limit, or libyaml's own (1000 flow levels) when its scanner reads that far ahead first
        with pytest.raises(YamlError, match=f"nested deeper than {MAX_YAML_DEPTH} levels|exceeded maximum nesting"):
            load_yaml(text)


def test_nesting_at_the_limit_is_accepted():
    doc = load_yaml("[" * MAX_YAML_DEPTH + "]" * MAX_YAML_DEPTH)
    for _ in range(MAX_YAML_DEPTH - 1):
        assert isinstance(doc, list) and len(doc) == 1
        doc = doc[0]
    assert doc == []


def test_recursive_alias_and_undefined_alias_are_refused():
    with pytest.raises(YamlError, match="recursive"):
        load_yaml("a: &a [1, *a]\n")
    with pytest.raises(YamlError, match="recursive"):
        load_yaml("a: &a {b: *a}\n")
    with pytest.raises(YamlError, match="undefined alias"):
        load_yaml("a: *nowhere\n")


def test_alias_count_is_limited():
    text = "a: &a 1\nb: [" + ", ".join(["*a"] * (safe_yaml.MAX_YAML_ALIASES + 1)) + "]\n"
    with pytest.raises(YamlError, match="aliases"):
        load_yaml(text)


def test_size_limit_on_text_and_bytes():
    big = "x: '" + "a" * MAX_YAML_BYTES + "'\n"
    with pytest.raises(YamlError, match="too large"):
        load_yaml(big)
    with pytest.raises(YamlError, match="too large"):
        load_yaml(big.encode())
    with pytest.raises(YamlError, match="not UTF-8"):
        load_yaml(b"a: \xff\xfe\n")


@pytest.mark.parametrize("text", [
    "!!python/object/apply:os.system ['echo owned > /tmp/xsarm_owned']\n",
    "a: !!python/name:os.system\n",
    "a: !!python/object/new:subprocess.Popen [['true']]\n",
])
def test_no_code_execution_from_tags(text, tmp_path):
    with pytest.raises(YamlError, match="constructor for the tag"):
        load_yaml(text)


def test_bad_scalars_give_clear_errors():
    with pytest.raises(YamlError, match="month must be in 1..12"):
        load_yaml("a: 2001-13-45\n")
    with pytest.raises(YamlError, match=r"^line 2, column 1: while parsing a flow sequence"):
        load_yaml("a: [1, 2\n")
    with pytest.raises(YamlError, match="single document"):
        load_yaml("a: 1\n---\nb: 2\n")


def test_pure_python_and_libyaml_parsers_agree(monkeypatch):
    from xsarm_twist.core.dance import parsing

    texts = [p.read_text() for p in sorted(Path(__file__).resolve().parents[2].glob("*/*.yaml"))]
    assert len(texts) >= 6  # the shipped dances and configs
    fast = [load_yaml(t, parsing._UniqueKeyLoader) for t in texts]
    monkeypatch.setattr(safe_yaml, "_CParser", None)
    assert [load_yaml(t, parsing._UniqueKeyLoader) for t in texts] == fast
    with pytest.raises(YamlError, match="line 2, column 1: while constructing a mapping: duplicate key 'a'"):
        load_yaml("a: 1\na: 2\n", parsing._UniqueKeyLoader)


def test_long_numbers_are_refused_before_int():
    for text in ("a: " + "1" * 5000, "a: " + ":".join(["1"] * 3000), "a: 0x" + "f" * 2000):
        with pytest.raises(YamlError, match=r"line 1, column 4: a number of \d+ characters \(limit 1000\)"):
            load_yaml(text)
    assert load_yaml("a: '" + "1" * 5000 + "'")["a"] == "1" * 5000  # quoted: a string, fine


def test_loader_must_be_safe():
    with pytest.raises(TypeError, match="SafeLoader"):
        load_yaml("a: 1", yaml.UnsafeLoader)
    assert load_yaml("") is None


def test_describe_is_bounded():
    assert describe({"a": 1, "b": 2}) == "a mapping of 2 keys"
    assert describe(list(range(10**5))) == "a list of 100000 entries"
    assert len(describe("y" * 10**6)) <= 60
    assert describe(1.5) == "1.5" and describe(None) == "None"


def test_dance_errors_never_print_the_structure():
    # a large but in-budget structure where a scalar is expected: the message names the type only
    text = "joints: [waist]\nsegments: [{name: [" + ", ".join(["1"] * 5000) + "], until: 1, velocity: [0]}]\n"
    with pytest.raises(DanceError, match=r"name: must be a non-empty string, got a list of 5000 entries$") as info:
        parse_dance_text(text, "x.yaml")
    assert len(str(info.value)) < 200
    text = "joints: [waist]\nsegments: [{until: 1, velocity: {" + ", ".join(f"j{k}: 0" for k in range(3000)) + "}}]\n"
    with pytest.raises(DanceError, match=r"unknown joint\(s\) 'j0', 'j1', 'j2', 'j3', 'j4' and 2995 more") as info:
        parse_dance_text(text, "x.yaml")
    assert len(str(info.value)) < 300


def test_dance_file_bombs_and_depth(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(laughs(9))
    with pytest.raises(DanceError, match="nodes"):
        load_dance(bomb)
    deep = tmp_path / "deep.yaml"
    deep.write_text("joints: [waist]\nsegments: " + "[" * 500 + "]" * 500 + "\n")
    with pytest.raises(DanceError, match=r"^.*deep\.yaml: invalid YAML: line 2, column \d+: nested deeper"):
        load_dance(deep)


@pytest.mark.parametrize("loader", [load_mode_config, load_motor_config])
def test_config_files_are_bounded_too(loader, tmp_path):
    cases = {
        "bomb.yaml": laughs(9, key="groups"),
        "deep.yaml": "groups: " + "[" * 500 + "]" * 500 + "\n",
        "tag.yaml": "groups: !!python/object/apply:os.system ['true']\n",
        "big.yaml": "port: '" + "a" * (MAX_YAML_BYTES + 10) + "'\n",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(ValueError, match=rf"^{path}: not valid YAML: ") as info:
            loader(path)
        assert len(str(info.value)) < 300, name
