"""taichi_frontend: each memo and the fast path give what Taichi 1.7.4 computes itself."""

import ast
import glob
import inspect
import os
import random
import subprocess
import sys
import textwrap
import types

from gg_taichi import taichi_frontend as tf

ENGINE = os.path.join(os.path.dirname(tf.__file__), "engine")


def _source_lines():
    lines = []
    for path in sorted(glob.glob(os.path.join(ENGINE, "*.py"))):
        with open(path, encoding="utf8") as f:
            lines += f.read().splitlines(keepends=True)
    return lines


def test_a_line_that_fits_is_wrapped_as_textwrap_wraps_it():
    rng = random.Random(11)
    texts = _source_lines()
    texts += [t.rstrip("\n") for t in texts]
    texts += ["", " ", "   ", "\n", "x", "  x  ", "a\nb", " " * 80, "y" * 80, "y" * 81, "caf\u00e9", "a\tb", "a\rb"]
    texts += ["".join(rng.choice(" ^ab-.,(\t\n\u00a0") for _ in range(rng.randint(0, 100))) for _ in range(3000)]
    texts += [" " * c + "^" * w + " " * t for c, w, t in ((rng.randint(0, 70), rng.randint(0, 30), rng.randint(0, 9))
                                                          for _ in range(1000))]
    fast = 0
    for width in (80, 9999, 12):
        for kwargs in ({}, {"tabsize": 4}):
            reference = textwrap.TextWrapper(width=width, **kwargs)
            for text in texts:
                lines = tf.fits_one_line(reference, text)
                if lines is not None:
                    fast += 1
                    assert lines == reference.wrap(text), (width, text)
                assert tf.FastTextWrapper(width=width, **kwargs).wrap(text) == reference.wrap(text), (width, text)
            assert tf._TextwrapModule("textwrap").fill(texts[0], width=width, **kwargs) == textwrap.fill(
                texts[0], width=width, **kwargs)
    assert fast > len(texts)  # the fast path serves most lines (every engine line at width 9999)
    # where textwrap's other options change the answer, the fast path stands aside
    for kwargs in ({"initial_indent": "> "}, {"drop_whitespace": False}, {"fix_sentence_endings": True},
                   {"max_lines": 1}, {"replace_whitespace": False}):
        assert tf.fits_one_line(textwrap.TextWrapper(width=80, **kwargs), "a b. c  ") is None


def _context(src_text, start_lineno=1):
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    def some_func():
        pass

    src = src_text.splitlines()
    return ASTTransformerContext(func=types.SimpleNamespace(func=some_func), src=src, start_lineno=start_lineno,
                                 file="/somewhere/module.py")


def test_the_position_text_of_every_node_is_taichis_own_and_follows_the_source_it_quotes():
    from taichi.lang.ast.ast_transformer_utils import ASTTransformerContext

    taichi_own = getattr(ASTTransformerContext.get_pos_info, "__wrapped__", ASTTransformerContext.get_pos_info)
    memo = tf.memoized_position_info(taichi_own)
    from gg_taichi.engine import cells, prediction

    checked = 0
    for module in (cells, prediction):
        src_text = textwrap.dedent(inspect.getsource(module))
        for start in (1, 40):
            ctx = _context(src_text, start)
            for node in ast.walk(ast.parse(src_text)):
                if isinstance(node, (ast.stmt, ast.expr)):
                    want = taichi_own(ctx, node)
                    assert memo(ctx, node) == want and memo(ctx, node) == want  # the first answer, then the memo's
                    checked += 1
    assert checked > 1000
    # the same place in another text: another answer (the key holds the quoted lines)
    a, b = _context("x = 1 + 2\n"), _context("y = 3 * 4\n")
    node_a, node_b = ast.parse("x = 1 + 2").body[0], ast.parse("y = 3 * 4").body[0]
    assert memo(a, node_a) != memo(b, node_b) and memo(b, node_b) == taichi_own(b, node_b)


def test_the_source_of_a_function_is_read_once_and_handed_out_as_a_new_list():
    calls = []

    def lines_of(obj):
        calls.append(obj)
        return inspect.getsourcelines(obj)

    sourcefile, sourcelines = tf.memoized_source(inspect.getsourcefile, lines_of)
    first = sourcelines(_context)
    first[0].clear()  # the caller's list is its own
    again = sourcelines(_context)
    assert again == inspect.getsourcelines(_context) and len(calls) == 1
    assert sourcefile(_context) == inspect.getsourcefile(_context) == __file__


#: a kernel with a mistake, compiled in a fresh interpreter with or without the memos
_COMPILE_ERROR = """
import os, taichi as ti
from gg_taichi import taichi_frontend
if os.environ["MEMO"] == "1":
    assert taichi_frontend.install()
ti.init(arch=ti.cpu, offline_cache=False, log_level=ti.ERROR)
x = ti.field(ti.f64, shape=4)

@ti.func
def helper(i):
    return x[i] * 2.0 + undefined_name

@ti.kernel
def k() -> ti.f64:
    s = 0.0
    for i in range(4):
        s += helper(i)
    return s

try:
    k()
except Exception as exc:
    print(repr(str(exc)))
"""


def _compile_error(script, memo: str) -> str:
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120,
                       env=dict(os.environ, MEMO=memo))
    assert p.returncode == 0, p.stderr
    return p.stdout.strip().splitlines()[-1]


def test_taichis_compile_error_is_the_same_with_the_memos(tmp_path):
    script = tmp_path / "kernel_with_a_mistake.py"  # a file: Taichi reads a kernel's source from it
    script.write_text(_COMPILE_ERROR)
    taichis = _compile_error(script, "0")
    assert _compile_error(script, "1") == taichis
    assert "undefined_name" in taichis and "^" in taichis and "line 11" in taichis  # the quoted line, its caret


#: decorations of every kind, each asked both ways (Taichi's own ``_inside_class`` and the fast one) in a fresh
#: interpreter; the fast one must give Taichi's answer every time
_CLASS_BODY = '''
import json, linecache, os, sys
import taichi as ti
import taichi.lang.kernel_impl as ki

taichis = ki._inside_class  # before gg_taichi's backend installs the fast one
import gg_taichi.backend  # noqa: F401,E402  (installs it)
from gg_taichi import taichi_frontend as tf  # noqa: E402

assert ki._inside_class is not taichis and ki._inside_class.__wrapped__ is taichis
handed_back = []  # Taichi's own path asked by the fast one
fast = tf.fast_inside_class(lambda level: handed_back.append(1) or taichis(level + 1),
                            tuple(ki._KERNEL_CLASS_STACKFRAME_STMT_RES))
answers = []


def both(level_of_class_stackframe):
    # the fast one first: Taichi's would refresh linecache for it; one frame deeper each: this one
    b = fast(level_of_class_stackframe + 1)
    a = taichis(level_of_class_stackframe + 1)
    answers.append([a, b])
    return a


ki._inside_class = both
parts = {}


def part(name):
    parts[name] = dict(answers=list(answers), handed_back=len(handed_back))
    del answers[:], handed_back[:]


import gg_taichi.engine, gg_taichi.sbm.model  # noqa: E401,F401,E402  the engine's own decorations
part("engine")
folder = sys.argv[1]
sys.path.insert(0, folder)
import decorated  # noqa: E402  (the file below: module, class-body, method and local decorations)
part("file")

SOURCE = open(folder + "/decorated.py").read()
with open(folder + "/decorated.py", "w") as f:  # edited after its import: both read the file as it is now
    f.write("# edited\\n# edited\\n" + SOURCE)
decorated.make()
part("edited")


def run_as(name):
    space = {}
    try:
        exec(compile(SOURCE, name, "exec"), space)
        space["make"]()
    except ti.TaichiSyntaxError:  # a class-body kernel taken for a free one: its self unannotated (Taichi's own)
        pass


run_as("<string>")  # no lines for this name: both say False
part("<string>")
linecache.cache["<cell-1>"] = (len(SOURCE), None, SOURCE.splitlines(True), "<cell-1>")  # as IPython registers cells
run_as("<cell-1>")
part("<cell-1>")
run_as(folder + "/gone.py")  # a .py file that is not on disk
part("gone.py")
with open(folder + "/short.py", "w") as f:  # on disk, but shorter than the code compiled under its name
    f.write("class Short:\\n")
run_as(folder + "/short.py")
part("short.py")
print(json.dumps(parts))
'''

_DECORATED = '''
import taichi as ti


@ti.func
def at_module(x):
    return x


@ti.data_oriented
class Oriented:
    @ti.kernel
    def kernel(self) -> ti.i32:
        return 1

    @ti.func
    def method(self, x):
        return x

    by_call = ti.func(at_module)


class Plain:
    @ti.func
    def method(self, x):
        return x


def local():
    @ti.func
    def inner(x):
        return x

    return inner


local()


def make():
    class Made:
        @ti.func
        def method(self, x):
            return x

    return Made
'''


def test_the_class_body_question_gets_taichis_answer(tmp_path):
    (tmp_path / "decorated.py").write_text(_DECORATED)
    script = tmp_path / "ask_both.py"
    script.write_text(_CLASS_BODY)
    p = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    import json

    parts = json.loads(p.stdout.strip().splitlines()[-1])
    assert {k: [a for a in v["answers"] if a[0] != a[1]] for k, v in parts.items()} == {k: [] for k in parts}
    taichis = {k: [a[0] for a in v["answers"]] for k, v in parts.items()}
    # module level, then Oriented's kernel, method and ti.func(...) call, Plain's method, the local function
    assert taichis["file"] == [False, True, True, True, True, False]
    # make()'s class body, its line read from the edited file (two lines down: a blank line there now)
    assert taichis["edited"] == [False]
    assert taichis["<cell-1>"] == taichis["file"] + [True]  # registered lines are read as Taichi reads them
    # no source: the module's function, then the kernel taken for a free one (Taichi stops the file there)
    assert taichis["<string>"] == taichis["gone.py"] == [False, False]
    # the short file's one line stands for every line of the module (local() too); make()'s lies past its end
    assert taichis["short.py"] == [False, True, True, True, True, True, False]
    assert True in taichis["engine"] and False in taichis["engine"]  # the engine's classes and its free functions
    # the fast path answered itself wherever the source is a file on disk or a name with no lines (a module's
    # first function asks about the frame that exec'd it, this script's)
    handed = {k: v["handed_back"] for k, v in parts.items()}
    assert handed == {"engine": 0, "file": 0, "edited": 0, "<string>": 0, "<cell-1>": 6, "gone.py": 1,
                      "short.py": 0}



#: Taichi imported after gg_taichi's hook: its own decorations (taichi.math's ti.funcs and the rest) get the fast
#: answer, asked here beside Taichi's own; then Taichi's ti.funcs still compile and run
_HOOKED_IMPORT = '''
import inspect, json, sys
from gg_taichi import taichi_frontend as tf

assert "taichi" not in sys.modules
answers = []
place = tf._fast_class_question


def checked(kernel_impl):  # the hook's patch, each answer compared with Taichi's own
    taichis = kernel_impl._inside_class
    place(kernel_impl)
    fast = kernel_impl._inside_class

    def both(level_of_class_stackframe):
        a, b = taichis(level_of_class_stackframe + 1), fast(level_of_class_stackframe + 1)
        answers.append([a, b])
        return a

    both._gg_taichi_fast = True  # what install() will find in place
    kernel_impl._inside_class = both
    return True


tf._fast_class_question = checked
assert tf.install_before_import()
import taichi as ti  # noqa: E402
import taichi.lang.kernel_impl as ki  # noqa: E402

taichis_own = len(answers)
tf._fast_class_question = place
hooked = ki._inside_class
assert tf.install()
assert ki._inside_class is hooked  # the fast answer already in place: not wrapped twice
left = [f for f in sys.meta_path if isinstance(f, tf._KernelImplHook)]
restored = "exec_module" not in vars(ki.__loader__)
source = inspect.getsource(ki.Kernel.materialize)  # Taichi's module still reads as its own file
ti.init(arch=ti.cpu, offline_cache=False, log_level=ti.ERROR)


@ti.kernel
def uses_taichis_funcs() -> ti.f64:
    return ti.math.length(ti.math.vec2(3.0, 4.0)) + ti.math.clamp(7.0, 0.0, 1.0)


print(json.dumps(dict(answers=answers[:taichis_own], left=len(left), restored=restored,
                      source="def materialize" in source, value=uses_taichis_funcs())))
'''


def test_taichis_own_decorations_get_its_answer_through_the_hook(tmp_path):
    script = tmp_path / "hooked.py"
    script.write_text(_HOOKED_IMPORT)
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    import json

    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert len(out["answers"]) > 50  # taichi.math and the rest, answered during Taichi's import
    assert [a for a in out["answers"] if a[0] != a[1]] == []
    assert out["left"] == 0 and out["restored"] and out["source"] and out["value"] == 6.0


def test_the_hook_stands_aside_once_taichi_is_imported():
    import taichi  # noqa: F401  (the suite has it already)

    before = list(sys.meta_path)
    assert tf.install_before_import() is False and sys.meta_path == before


def test_a_failed_import_of_taichi_leaves_no_hook_behind():
    script = ("import sys\n"
              "sys.modules['taichi'] = None  # an import of Taichi that fails before its kernel_impl\n"
              "try:\n"
              "    import gg_taichi.backend\n"
              "except ImportError:\n"
              "    pass\n"
              "from gg_taichi import taichi_frontend as tf\n"
              "print(sum(isinstance(f, tf._KernelImplHook) for f in sys.meta_path))\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "0"
