"""Compiled derivatives: an NLP's functions as C code, compiled once and cached on disk.

The IPOPT backend's option ``compiled`` (:class:`solvers.ipopt.Ipopt`) hands IPOPT the NLP's
objective, constraints, gradient, Jacobian and Lagrangian Hessian (the exact structured
derivatives of :attr:`ocp.NLP.derivatives`, in the signatures of
:func:`solvers.ipopt.exact_derivatives`) as one shared library: CasADi generates their C code
(``casadi.CodeGenerator``), the system C compiler builds it (:class:`Compiler`), and
``casadi.external`` loads it.  The same arithmetic runs as in CasADi's virtual machine, in the
same order, so a compiled solve takes the same iterations to the same point.

The library is kept in a cache folder (:func:`cache_folder`: ``$OCPKIT_CACHE/compiled``, else
``$XDG_CACHE_HOME/ocpkit/compiled``, else ``~/.cache/ocpkit/compiled``) under a key
(:func:`cache_key`) that hashes the functions' serialisation (the problem, the mesh, every
constant and scaling), CasADi's version, the compiler's version string and its flags: a second
solve of the same NLP, in this process or another, loads it without compiling.  The library is
compiled to a temporary file in that folder and renamed into place, so a crash or a concurrent
compile never leaves a half-written library under the key.

What it buys is measured in docs/benchmarks.md ("Compiled derivatives"): the function
evaluations are a small part of an IPOPT iteration on the library's problems (3-18 %; IPOPT's
linear algebra is the rest), so compiling them saves 0-8 % of an iteration (16 % with spline
tables) and a compile of 0.1-7 s pays only after hundreds to thousands of solves.  It is off
by default; ``"auto"`` compiles where a compiler is found (prepared plans and MPC loops that
solve the same NLP many times, on machines that may lack a compiler).
"""

from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import casadi as ca

from ocp.errors import CompiledDerivativesWarning, MethodOptionError
from ocp.files import atomic_path
from ocp.nlp import NLP

#: the environment variable of ocpkit's cache folder (compiled libraries go to its ``compiled``)
CACHE_VARIABLE = "OCPKIT_CACHE"
#: the environment variable naming the C compiler when the option ``compiler`` is not set
COMPILER_VARIABLE = "OCPKIT_CC"
#: compilers looked for on ``PATH`` (in this order) when neither names one
COMPILER_CANDIDATES = ("cc", "gcc", "clang")
#: the compiler flags when the option ``compile_flags`` is not set.  CasADi's documentation
#: recommends -O1 for large generated files; measured (docs/benchmarks.md, "Compiled
#: derivatives"): -O1 builds in about half the time of -O3 for the same speed of the functions.
DEFAULT_FLAGS = "-O1"
#: the values of the option ``compiled``
MODES = (False, True, "auto")
#: the names of the NLP's value functions in the library (``casadi.external(name, library)``; the
#: derivative functions keep their names, those of :func:`solvers.ipopt.exact_derivatives`)
FUNCTION_NAMES = {"f": "ocpkit_nlp_f", "g": "ocpkit_nlp_g"}


@dataclass(frozen=True)
class Compiler:
    """A C compiler: its command (a name on ``PATH`` or a path) and its flags (one string)."""

    command: str
    flags: str = DEFAULT_FLAGS

    @property
    def executable(self) -> str | None:
        """The compiler's full path, None when it is not found."""
        return shutil.which(self.command)

    @property
    def version(self) -> str | None:
        """The compiler's ``--version`` text (None when it is not found or does not run)."""
        exe = self.executable
        return None if exe is None else compiler_version(exe)

    def build(self, source: Path, library: Path) -> None:
        """Compile the C file ``source`` to the shared library ``library``; raises
        :class:`RuntimeError` with the compiler's message when it fails."""
        command = [self.executable or self.command, *shlex.split(self.flags), "-shared", "-fPIC",
                   "-o", str(library), str(source), "-lm"]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(command)} failed ({done.returncode}): {done.stderr.strip()[-2000:]}")


@lru_cache(maxsize=16)
def compiler_version(executable: str) -> str | None:
    """``executable --version`` (all its output), None when it does not run."""
    try:
        done = subprocess.run([executable, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


def find_compiler(command: str | None = None, flags: str | None = None) -> Compiler | None:
    """The compiler of the options ``compiler`` and ``compile_flags``: ``command`` when given, else
    ``$OCPKIT_CC``, else the first of :data:`COMPILER_CANDIDATES` on ``PATH``; None when that
    command is not found or does not report a version."""
    flags = DEFAULT_FLAGS if flags is None else str(flags)
    named = command or os.environ.get(COMPILER_VARIABLE)
    candidates = [named] if named else list(COMPILER_CANDIDATES)
    for name in candidates:
        compiler = Compiler(str(name), flags)
        if compiler.version is not None:
            return compiler
    return None


def missing_compiler_text(command: str | None) -> str:
    """What was looked for, for a message: the named command or the candidates on ``PATH``."""
    named = command or os.environ.get(COMPILER_VARIABLE)
    if named:
        return f"the C compiler {named!r} is not found or does not run"
    return f"no C compiler found on PATH (looked for {', '.join(COMPILER_CANDIDATES)}; set {COMPILER_VARIABLE})"


def cache_folder() -> Path:
    """Where compiled libraries are kept: ``$OCPKIT_CACHE/compiled``, else
    ``$XDG_CACHE_HOME/ocpkit/compiled``, else ``~/.cache/ocpkit/compiled``."""
    root = os.environ.get(CACHE_VARIABLE)
    if root:
        return Path(root) / "compiled"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ocpkit" / "compiled"


def check_mode(mode, backend: str = "ipopt") -> None:
    """Raise :class:`ocp.MethodOptionError` unless ``mode`` is one of :data:`MODES`."""
    if not any(mode is m or (isinstance(m, str) and mode == m) for m in MODES):
        raise MethodOptionError(f"solver {backend!r}: option compiled={mode!r} is not one of: False, True, 'auto' "
                                "(True compiles the NLP's functions to C and fails without a C compiler, 'auto' "
                                "compiles where one is found and solves uncompiled elsewhere)")


def nlp_functions(nlp: NLP, derivatives: dict[str, ca.Function]) -> dict[str, ca.Function]:
    """The five functions IPOPT calls, named for the library (:data:`FUNCTION_NAMES`): the NLP's
    ``f(x, p)`` and ``g(x, p)`` (its structured values) and ``derivatives`` (nlpsol's ``grad_f``,
    ``jac_g``, ``hess_lag`` in CasADi's signatures, :func:`solvers.ipopt.exact_derivatives`)."""
    d = nlp.derivatives
    x, p = ca.MX.sym("x", nlp.n), ca.MX.sym("p", nlp.n_p)
    out = {"f": ca.Function(FUNCTION_NAMES["f"], [x, p], [d["f"](x, p)], ["x", "p"], ["f"]),
           "g": ca.Function(FUNCTION_NAMES["g"], [x, p], [d["g"](x, p)], ["x", "p"], ["g"])}
    out.update({key: derivatives[key] for key in ("grad_f", "jac_g", "hess_lag")})
    return out


def cache_key(functions: dict[str, ca.Function], compiler: Compiler) -> str:
    """The hex SHA-256 of the functions' serialisation, CasADi's version, the compiler's version
    string and its flags: the name of their library in the cache."""
    h = hashlib.sha256()
    for key in sorted(functions):
        h.update(key.encode())
        h.update(functions[key].serialize().encode())
    h.update(f"casadi {ca.__version__}\n{compiler.version}\n{compiler.flags}".encode())
    return h.hexdigest()


@dataclass
class CompiledFunctions:
    """The library's functions (keys of :func:`nlp_functions`) and how they were obtained."""

    functions: dict[str, ca.Function]
    library: Path
    cache_hit: bool
    compile_time: float           # generating and compiling the C code (0 on a cache hit)
    key_time: float               # serialising and hashing the functions
    stats: dict = field(default_factory=dict)

    def __post_init__(self):
        self.stats = {"compiled_derivatives": "cache" if self.cache_hit else "compiled",
                      "compiled_cache_hit": bool(self.cache_hit),
                      "compile_time_s": float(self.compile_time), "compiled_key_time_s": float(self.key_time),
                      "compiled_library": str(self.library)}


def compile_functions(functions: dict[str, ca.Function], compiler: Compiler,
                      folder: Path | None = None) -> CompiledFunctions:
    """``functions`` from their library in ``folder`` (:func:`cache_folder` when None): loaded
    when it is there, else generated, compiled (atomically) and loaded.  Raises
    :class:`RuntimeError` or :class:`OSError` when generating, compiling or loading fails."""
    folder = cache_folder() if folder is None else Path(folder)
    t0 = time.perf_counter()
    key = cache_key(functions, compiler)
    key_time = time.perf_counter() - t0
    library = folder / f"ocpkit_{key[:32]}.so"
    if library.is_file():
        try:
            return CompiledFunctions(load(functions, library), library, True, 0.0, key_time)
        except RuntimeError:
            pass                  # unreadable or foreign: compiled again over it
    t0 = time.perf_counter()
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="ocpkit-codegen-") as work:
        source = Path(work) / "ocpkit_nlp.c"
        generator = ca.CodeGenerator(source.name, {"with_header": False})
        for fn in functions.values():
            generator.add(fn)
        source.write_text(generator.dump(), encoding="utf-8")
        with atomic_path(library) as tmp:
            compiler.build(source, tmp)
    compile_time = time.perf_counter() - t0
    return CompiledFunctions(load(functions, library), library, False, compile_time, key_time)


def load(functions: dict[str, ca.Function], library: Path) -> dict[str, ca.Function]:
    """The functions of ``library`` (``casadi.external``), checked against ``functions``'
    signatures (sparsity of every input and output)."""
    out = {}
    for key, fn in functions.items():
        ext = ca.external(fn.name(), str(library))
        same = (ext.n_in() == fn.n_in() and ext.n_out() == fn.n_out()
                and all(ext.sparsity_in(i) == fn.sparsity_in(i) for i in range(fn.n_in()))
                and all(ext.sparsity_out(i) == fn.sparsity_out(i) for i in range(fn.n_out())))
        if not same:
            raise RuntimeError(f"{library}: {fn.name()} does not have the NLP's signature")
        out[key] = ext
    return out


def compiled_problem(compiled: CompiledFunctions, n: int, n_p: int) -> tuple[dict, dict]:
    """nlpsol's problem ``{x, p, f, g}`` and options (``grad_f``, ``jac_g``, ``hess_lag``,
    ``no_nlp_grad``, ``calc_lam_p``) calling the library's functions.  ``no_nlp_grad`` and
    ``calc_lam_p=False``: nlpsol's function of the Lagrangian's gradient (for its ``lam_p``
    output, which ocpkit does not read) would need derivatives of the library's ``f`` and ``g``,
    which it does not have; IPOPT's iterates and multipliers are the same without it."""
    fns = compiled.functions
    x, p = ca.MX.sym("x", n), ca.MX.sym("p", n_p)
    problem = {"x": x, "p": p, "f": fns["f"](x, p), "g": fns["g"](x, p)}
    options = {"grad_f": fns["grad_f"], "jac_g": fns["jac_g"], "hess_lag": fns["hess_lag"], "no_nlp_grad": True,
               "calc_lam_p": False}
    return problem, options


@dataclass
class CompiledPlan:
    """What the option ``compiled`` makes of one NLP: the library (None: uncompiled) and the note
    of the result's ``stats`` (``compiled_derivatives`` and the compile figures)."""

    compiled: CompiledFunctions | None
    stats: dict


def plan(mode, nlp: NLP, structured: bool, derivatives, compiler: Compiler | None,
         command: str | None, folder: Path | None = None) -> CompiledPlan:
    """The compiled functions of ``nlp`` under IPOPT's option ``compiled = mode`` (see
    :class:`solvers.ipopt.Ipopt` and :func:`compiled_or_note`); ``derivatives`` () -> nlpsol's
    exact derivative functions; ``structured``: IPOPT takes them."""
    return compiled_or_note(mode, lambda: nlp_functions(nlp, derivatives()), structured, compiler, command,
                            "ipopt", folder)


def compiled_or_note(mode, functions, structured: bool, compiler: Compiler | None, command: str | None,
                     backend: str, folder: Path | None = None) -> CompiledPlan:
    """``functions()`` (a dict of CasADi functions) compiled under the option ``compiled = mode``
    of solver ``backend``, or why not (in the stats, never an error: a compile that fails warns
    with :class:`ocp.CompiledDerivativesWarning` and the solve runs uncompiled); ``structured``:
    the backend takes the NLP's structured derivatives (only those are compiled)."""
    if mode is False:
        return CompiledPlan(None, {})
    if not structured:
        return CompiledPlan(None, {"compiled_derivatives": "off: the NLP's derivatives are CasADi's AD "
                                   "(option derivatives), only the structured ones are compiled"})
    if compiler is None:
        return CompiledPlan(None, {"compiled_derivatives": f"off: {missing_compiler_text(command)}"})
    try:
        done = compile_functions(functions(), compiler, folder)
    except (RuntimeError, OSError) as exc:
        text = f"off: compiling failed ({type(exc).__name__}: {str(exc)[:500]})"
        warnings.warn(f"solver {backend!r}: the NLP's functions could not be compiled, solving with the "
                      f"uncompiled ones: {exc}", CompiledDerivativesWarning, stacklevel=3)
        return CompiledPlan(None, {"compiled_derivatives": text})
    return CompiledPlan(done, dict(done.stats))


def checked_compiler(mode, command: str | None, flags: str | None, backend: str = "ipopt") -> Compiler | None:
    """The compiler of the options ``compiled = mode``, ``compiler = command`` and
    ``compile_flags = flags`` when the backend is created: None with ``compiled=False`` or when
    ``"auto"`` finds none; :class:`ocp.MethodOptionError` for a bad ``mode`` and for
    ``compiled=True`` without a compiler (before any solve)."""
    check_mode(mode, backend)
    if flags is not None and not isinstance(flags, str):
        raise MethodOptionError(f"solver {backend!r}: option compile_flags={flags!r} is not a string "
                                "(e.g. compile_flags='-O2')")
    if command is not None and not isinstance(command, str):
        raise MethodOptionError(f"solver {backend!r}: option compiler={command!r} is not a string "
                                "(a command on PATH or a path, e.g. compiler='gcc')")
    if mode is False:
        return None
    compiler = find_compiler(command, flags)
    if compiler is None and mode is True:
        raise MethodOptionError(f"solver {backend!r}: option compiled=True, but {missing_compiler_text(command)}; "
                                "install a C compiler, name it with the option compiler=..., or use "
                                "compiled='auto' (compiles only where a compiler is found)")
    return compiler
