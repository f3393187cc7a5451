"""Loading (gg_taichi.specs.loading): files, YAML text and its errors, other input types, and
what importing the package loads."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from gg_taichi.specs import SpecError, load_spec, parse_spec
from spec_cases import EXAMPLE_YAML, SBM_FROM_EDMD, SBM_YAML, VISCO, assert_clean


def test_load_spec_reads_a_file(tmp_path):
    p = tmp_path / "spec.yaml"
    p.write_text(EXAMPLE_YAML)
    spec = load_spec(p)
    assert spec == parse_spec(EXAMPLE_YAML)
    assert load_spec(str(p)) == spec


def test_missing_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    assert str(info.value) == "spec.yaml: no such file"


def test_directory_and_bad_encoding(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "d").mkdir()
    with pytest.raises(SpecError, match="is a directory"):
        load_spec("d")
    (tmp_path / "bad.yaml").write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(SpecError, match="bad.yaml: not UTF-8"):
        load_spec("bad.yaml")


def test_yaml_syntax_error_has_the_line_number(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lines = EXAMPLE_YAML.splitlines()
    assert lines[6].startswith("  mass")
    lines[6] = "  mass: [1.0"  # line 7: an unclosed flow sequence ...
    (tmp_path / "spec.yaml").write_text("\n".join(lines) + "\n")
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    text = assert_clean(info.value)
    assert text.startswith("spec.yaml line 8: YAML syntax error: "), text  # ... detected on line 8

    lines = EXAMPLE_YAML.splitlines()
    lines[6] = "  mass: 1.0: 2"  # line 7: mapping values are not allowed here
    (tmp_path / "spec.yaml").write_text("\n".join(lines) + "\n")
    with pytest.raises(SpecError) as info:
        load_spec("spec.yaml")
    assert str(info.value).startswith("spec.yaml line 7: YAML syntax error: mapping values")
    assert info.value.path is None and info.value.source == "spec.yaml"


def test_yaml_text_errors_use_the_source_name():
    with pytest.raises(SpecError) as info:
        parse_spec("name: x\n  bad: 1\n")
    assert str(info.value).startswith("<string> line 2: YAML syntax error:")
    with pytest.raises(SpecError) as info:
        parse_spec("name: {", source="my.yaml")
    assert str(info.value).startswith("my.yaml line 1: YAML syntax error:")


def test_duplicate_keys_are_refused_with_line():
    text = EXAMPLE_YAML.replace("  mass: 1.0\n", "  mass: 1.0\n  radius: 2.0\n")
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="spec.yaml")
    assert str(info.value) == "spec.yaml line 8: duplicate key 'radius'; remove one of them"


@pytest.mark.parametrize(
    "text,fragment",
    [
        ("", "the spec is empty"),
        ("# only a comment\n", "the spec is empty"),
        ("- 1\n- 2\n", "top level must be a mapping"),
        ("spec.yaml", "load_spec(path)"),
        ("42", "top level must be a mapping"),
        ("\x00", "YAML error"),
        ("a: 1\n---\nb: 2\n", "YAML syntax error"),
        ("a: *nope\n", "YAML syntax error"),
        ("a: !!python/object:os.system x\n", "YAML syntax error"),
    ],
)
def test_yaml_top_level_problems(text, fragment):
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    assert fragment in assert_clean(info.value)


def test_other_input_types():
    with pytest.raises(SpecError, match="top level must be a mapping"):
        parse_spec(42)
    with pytest.raises(SpecError, match="the spec is empty"):
        parse_spec(None)
    spec = parse_spec(EXAMPLE_YAML)
    assert parse_spec(spec) == spec
    assert parse_spec(EXAMPLE_YAML.encode()) == spec


def test_no_taichi_import():
    code = "import sys, gg_taichi.specs; assert 'taichi' not in sys.modules, 'taichi imported'"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_no_scipy_import_to_load_and_validate():
    """SciPy (theory.constant) loads only for Haff's ratio: importing the package, validating
    EDMD (f64), viscoelastic, SBM and swept specs and building their grids do not need it."""
    code = textwrap.dedent(
        f"""
        import sys
        from gg_taichi import specs
        assert 'scipy' not in sys.modules, 'import gg_taichi.specs loaded scipy'
        runs = [run for text in ({EXAMPLE_YAML!r} + "sweep: {{restitution.value: [0.5, 0.9]}}\\n", {SBM_YAML!r})
                for run in specs.expand_sweep(specs.parse_spec(text))]
        assert len(runs) == 3, runs
        for run in runs:
            specs.log_times(run), specs.uniform_times(run), specs.t_min(run)
        specs.parse_spec({VISCO!r}), specs.parse_spec({SBM_FROM_EDMD!r})
        assert 'scipy' not in sys.modules, 'validation loaded scipy'
        assert 'taichi' not in sys.modules, 'validation loaded taichi'
        """
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)



def test_an_escape_out_of_unicode_is_one_line_not_a_traceback():
    # found by the fuzz test: PyYAML's scanner raises a bare ValueError for "\U00110000"
    with pytest.raises(SpecError, match=r"YAML error: chr\(\) arg not in range.*fix the escape"):
        parse_spec('name: x\ndescription: "\\U00110000"\nseed: 1\nsampling: {t_end: 1.0}\n')
