"""Taichi 1.7.4's Python frontend, made cheaper to repeat (issue 19): used by :mod:`.backend` only.

Taichi transforms a kernel's Python AST on every start, offline cache or not (the cache key hashes the frontend IR
that the transform produces), and a ``ti.func``'s body again at each place it is inlined. Half of that time went to
answers that never change within a process:

* the position text of every AST node it visits (``ASTTransformerContext.get_pos_info``: file, line, and the line
  text-wrapped above a caret line; the IR's debug info and Taichi's error messages), made anew at every visit;
* ``textwrap`` run on lines that need no wrapping (every source line at each inlining, and each position text);
* the function's source lines (``inspect.getsourcelines``, which tokenizes the module) at each inlining.

And at import, each ``ti.func`` and ``ti.kernel`` decoration asks whether it stands in a class body
(``kernel_impl._inside_class``) through ``inspect.getframeinfo``, whose ``getmodule`` scans every loaded module:
~1 ms a decoration, 0.1-0.15 s of the engine's import.

:func:`install` memoizes the first and the third, gives ``textwrap`` a fast path for a line that fits, and answers
the class-body question from the decorating frame's own line (:func:`fast_inside_class`). Each gives
exactly what Taichi computes (the same strings: the same IR, the same offline-cache keys, the same error messages;
``tests/test_taichi_frontend.py`` checks them against Taichi's own). The AST transform of a tiny run: 1.6 -> 0.8 s
(``docs/performance.md``). It replaces private names of Taichi 1.7.4; where one is missing (a fork), that part is
left as it is.
"""

from __future__ import annotations

import functools
import itertools
import linecache
import os
import string
import sys
import textwrap
import types

#: characters a line may hold for :func:`fits_one_line`: printable ASCII; a newline becomes a space
_PLAIN = frozenset(string.printable) - frozenset("\t\x0b\x0c\r")

_installed = False


def fits_one_line(wrapper: textwrap.TextWrapper, text: str) -> list[str] | None:
    """``wrapper.wrap(text)`` where the text fits one line and holds only plain characters (no tab or other
    whitespace to expand), under textwrap's defaults but the width; None where that cannot be said so simply.

    Why it is the same: textwrap turns each newline into a space, splits the text into words and runs of spaces,
    and fills lines; a text no longer than the width fills one line. The spaces that open it are kept, and the
    trailing run is dropped. A text of spaces only gives no line at all."""
    w = wrapper
    if (w.width <= 0 or len(text) > w.width or w.initial_indent or w.subsequent_indent or not w.drop_whitespace
            or not w.replace_whitespace or w.fix_sentence_endings or w.max_lines is not None
            or not _PLAIN.issuperset(text)):
        return None
    line = text.replace("\n", " ").rstrip(" ")
    return [line] if line else []


class FastTextWrapper(textwrap.TextWrapper):
    """textwrap's ``TextWrapper`` with :func:`fits_one_line`'s fast path."""

    def wrap(self, text):
        lines = fits_one_line(self, text)
        return lines if lines is not None else super().wrap(text)


class _TextwrapModule(types.ModuleType):
    """``textwrap`` as Taichi's ``kernel_impl`` uses it (``fill`` of each source line), with the fast path."""

    def __getattr__(self, name):
        return getattr(textwrap, name)

    @staticmethod
    def fill(text, width=70, **kwargs):
        return "\n".join(FastTextWrapper(width=width, **kwargs).wrap(text))


def memoized_position_info(get_pos_info):
    """``get_pos_info(ctx, node)`` computed once for each different question: the key holds everything Taichi's
    text depends on (the file, the function's name and line offset, the indent, the node's kind and place, and
    the text of the source lines it spans)."""
    answers: dict = {}

    @functools.wraps(get_pos_info)
    def position_info(self, node):
        try:
            first = node.lineno - 1
            body = getattr(node, "body", None)
            key = (self.file, self.lineno_offset, self.func.func.__name__, self.indent, type(node).__name__,
                   node.lineno, node.end_lineno, node.col_offset, node.end_col_offset,
                   body[0].lineno if isinstance(body, list) and body else None,
                   tuple(self.src[first:max(node.end_lineno, node.lineno)]))
        except (AttributeError, TypeError):  # not a node or a context of the kind Taichi 1.7.4 has
            return get_pos_info(self, node)
        text = answers.get(key)
        if text is None:
            text = answers[key] = get_pos_info(self, node)
        return text

    return position_info


def memoized_source(getsourcefile, getsourcelines):
    """``(getsourcefile, getsourcelines)`` answered once for each function; the lines are a new list each time
    (the caller may change its own)."""
    files: dict = {}
    lines: dict = {}

    def sourcefile(obj):
        try:
            return files[obj]
        except KeyError:
            files[obj] = answer = getsourcefile(obj)
            return answer
        except TypeError:  # unhashable
            return getsourcefile(obj)

    def sourcelines(obj):
        try:
            src, start = lines[obj]
        except KeyError:
            src, start = getsourcelines(obj)
            lines[obj] = (tuple(src), start)
        except TypeError:
            return getsourcelines(obj)
        return list(src), start

    return sourcefile, sourcelines


#: :func:`_current_line`'s answer where only Taichi's own path can say (no source file on disk)
_ASK_TAICHI = object()

#: the Python whose ``inspect.getframeinfo`` :func:`_current_line` reads as (checked on 3.11; 3.13 changed
#: ``findsource``): elsewhere Taichi's own question stays
_FAST_CLASS_QUESTION_PYTHON = sys.version_info[:2] == (3, 11)


def _current_line(frame):
    """The line ``inspect.getframeinfo(frame)[3][0]`` gives (None where it gives no lines), read as it reads it,
    without its ``getmodule`` (a scan of every loaded module; it only picks the globals that a lazy source loader
    would need, and the file here is on disk or has a ``<...>`` name, which no loader serves); :data:`_ASK_TAICHI`
    where the source is elsewhere."""
    code = frame.f_code
    file = code.co_filename
    if file.startswith("<") and file.endswith(">"):
        # a frozen module's frame (importlib's, above a module-level decoration) or a string's: linecache gives no
        # lines for such a name unless something registered them (or replaced linecache.getlines, as doctest does)
        if file not in linecache.cache and getattr(linecache.getlines, "__module__", None) == "linecache":
            return None
        return _ASK_TAICHI
    if not file.endswith(".py") or not os.path.exists(file):
        return _ASK_TAICHI
    linecache.checkcache(file)
    lines = linecache.getlines(file)
    if not lines:  # findsource: "could not get source code"
        return None
    if code.co_firstlineno - 1 > 0 and code.co_firstlineno - 1 >= len(lines):  # findsource: "out of bounds"
        return None
    # getframeinfo's line: the first line of the instruction running now (co_positions), else f_lineno
    lineno = None
    if frame.f_lasti >= 0:
        lineno = next(itertools.islice(code.co_positions(), frame.f_lasti // 2, None), (None,))[0]
    if lineno is None:
        lineno = frame.f_lineno
    return lines[max(0, min(lineno - 1, len(lines) - 1))]


def fast_inside_class(inside_class, patterns):
    """``kernel_impl._inside_class(level)``: whether the frame ``level`` up from it runs a class body, by the
    statement it runs (``patterns``: Taichi's regular expressions), the same answer as ``inside_class``; where the
    source is not on disk, ``inside_class`` itself answers. One difference: where Taichi's scan of the loaded
    modules fails (a module whose ``__file__`` is not a path), Taichi answers False whatever the line says; this
    answers from the line."""

    @functools.wraps(inside_class)
    def _inside_class(level_of_class_stackframe):
        try:
            frame = sys._getframe(level_of_class_stackframe)
        except ValueError:
            return False  # Taichi's: any error, not inside a class
        try:
            line = _current_line(frame)
        except Exception:  # whatever went wrong here, Taichi's own path answers
            line = _ASK_TAICHI
        del frame
        if line is _ASK_TAICHI:
            return inside_class(level_of_class_stackframe + 1)  # one frame deeper: this one
        if line is None:
            return False
        first = line.strip()
        return any(p.match(first) for p in patterns)

    _inside_class._gg_taichi_fast = True
    return _inside_class


def install() -> bool:
    """Put the memos and the fast paths in place (once a process; :mod:`.backend` does it at its import, before the
    engine's modules decorate their kernels; later only costs those that came before). Each answers as Taichi
    would. False if this Taichi has none of the names replaced."""
    global _installed
    if _installed:
        return True
    try:
        from taichi.lang import kernel_impl
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:
        return False
    done = False
    context = getattr(utils, "ASTTransformerContext", None)
    if context is not None and callable(getattr(context, "get_pos_info", None)):
        context.get_pos_info = memoized_position_info(context.get_pos_info)
        done = True
    if getattr(utils, "TextWrapper", None) is textwrap.TextWrapper:
        utils.TextWrapper = FastTextWrapper
        done = True
    if getattr(kernel_impl, "textwrap", None) is textwrap:
        kernel_impl.textwrap = _TextwrapModule("textwrap")
        done = True
    if callable(getattr(kernel_impl, "getsourcefile", None)) and callable(getattr(kernel_impl, "getsourcelines", None)):
        kernel_impl.getsourcefile, kernel_impl.getsourcelines = memoized_source(kernel_impl.getsourcefile,
                                                                                kernel_impl.getsourcelines)
        done = True
    done = _fast_class_question(kernel_impl) or done
    _installed = done
    return done


def _fast_class_question(kernel_impl) -> bool:
    """``kernel_impl._inside_class`` replaced by :func:`fast_inside_class` (once: True if it is in place)."""
    inside_class = getattr(kernel_impl, "_inside_class", None)
    if getattr(inside_class, "_gg_taichi_fast", False):
        return True
    patterns = getattr(kernel_impl, "_KERNEL_CLASS_STACKFRAME_STMT_RES", None)
    if not callable(inside_class) or not patterns or not _FAST_CLASS_QUESTION_PYTHON:
        return False
    kernel_impl._inside_class = fast_inside_class(inside_class, tuple(patterns))
    return True


class _KernelImplHook:
    """A meta-path finder for one module, ``taichi.lang.kernel_impl``: its own loader loads it, and once it has run
    :func:`_fast_class_question` patches it, before the rest of Taichi's import decorates Taichi's own functions
    (``taichi.math`` and the others: 0.1-0.2 s of the slow question). It leaves ``sys.meta_path`` at its first use."""

    NAME = "taichi.lang.kernel_impl"

    def find_spec(self, name, path=None, target=None):
        if name != self.NAME:
            return None
        self.remove()
        import importlib.util

        spec = importlib.util.find_spec(name)  # the finders after this one: Taichi's own file and loader
        loader = getattr(spec, "loader", None)
        run = getattr(loader, "exec_module", None)
        if run is None:
            return spec

        def exec_module(module):
            del loader.exec_module  # the loader's own method again
            run(module)
            _fast_class_question(module)

        try:
            loader.exec_module = exec_module
        except (AttributeError, TypeError):  # a loader with no instance attributes: install() patches it later
            pass
        return spec

    def remove(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)


def install_before_import() -> bool:
    """Before Taichi's import (:mod:`.backend` calls it first, and :func:`remove_import_hook` after): its own
    decorations get the fast class-body question too. False (nothing done) where Taichi is imported already;
    :func:`install` then covers what comes after."""
    if "taichi.lang.kernel_impl" in sys.modules or not _FAST_CLASS_QUESTION_PYTHON:
        return False
    if not any(isinstance(f, _KernelImplHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _KernelImplHook())
    return True


def remove_import_hook() -> None:
    """The hook of :func:`install_before_import` out of ``sys.meta_path`` (used or not: an import of Taichi that
    failed before its ``kernel_impl`` leaves it there)."""
    for finder in [f for f in sys.meta_path if isinstance(f, _KernelImplHook)]:
        finder.remove()
