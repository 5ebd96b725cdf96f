"""Render one library: the Jinja2 templates of ``templates/`` over the plan's data and
CasADi's cleaned kernels (:func:`render`, name -> text), and :func:`generate`, which plans,
renders and writes ``generated/n{N}/`` atomically (:mod:`derive.atomic`).

The last stage of the generator: config -> plan -> cleanup -> render.
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Callable

import casadi as ca
import jinja2

from ..atomic import write_files
from ..model.dynamics import derive_dynamics
from ..resources import RUNTIME, TEMPLATES
from . import stack_record
from .cleanup import casadi_sources
from .config import RUNTIME_FILES, GenerateConfig, banner
from .layout import align_comments, format_guard
from .plan import DIRECT_KINDS, Plan, plan

__all__ = ["render", "generate", "wrap_list"]

# (API file, template) in emission order
_TEMPLATED = (
    ("{p}.h", "smc.h.j2"),
    ("{p}_describe.h", "smc_describe.h.j2"),
    ("{p}_describe.c", "smc_describe.c.j2"),
    ("{p}.c", "smc.c.j2"),
    ("example_main.c", "example_main.c.j2"),
    ("{p}.mk", "smc.mk.j2"),
    ("Makefile", "Makefile.j2"),
    ("CMakeLists.txt", "CMakeLists.txt.j2"),
    ("README.md", "README.md.j2"),
    (".gitignore", "gitignore.j2"),
)


def wrap_list(text: str, col: int, close: str = "", width: int = 100, cont: str = "") -> str:
    """Items of a comma-separated C list (``"a, b, c"``) packed into lines of at most ``width``
    columns, the way clang-format packs an initialiser: the first line continues a line whose
    first ``col`` columns are written before, every further line starts at column ``col``.
    ``close`` follows the last item; ``cont`` ends each line but the last (``" \\"`` in a
    macro).  A template filter (``{{ values | wrap_list(col, " };") }}``)."""
    items = [it for it in text.split(", ") if it]
    lines: list[str] = []
    cur = ""
    for k, item in enumerate(items):
        piece = item + (close if k == len(items) - 1 else ",")
        cand = f"{cur} {piece}" if cur else piece
        if cur and col + len(cand) + len(cont) > width:
            lines.append(cur)
            cur = piece
        else:
            cur = cand
    lines.append(cur)
    return (cont + "\n" + " " * col).join(lines)


#: the banner's description of the kernel files (the others name only the file)
_KERNEL_WHAT = {
    "c": "{name}.c: numerical kernels emitted by CasADi {casadi}.",
    "h": "{name}.h: kernel declarations and work-array sizes (*_SZ_*).\n"
    " * Calling a kernel directly: every arg[i] and every res[i] must point to a buffer\n"
    " * (CasADi's NULL checks are removed for speed); the smcN_* API does this for you.",
}


def render(p: Plan) -> dict[str, str]:
    """All files of ``generated/n{N}/`` as a mapping name -> text."""
    cfg = p.config
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters["wrap_list"] = wrap_list
    env.filters["align_comments"] = align_comments  # trailing comments as clang-format aligns them
    env.filters["format_guard"] = format_guard
    files: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="smcgen-casadi-") as tmp:
        # the step and derive kernels in their direct form too: smcN_step and smcN_setup call them
        # with plain pointer arguments (cleanup.direct_forms)
        direct = [s.function.name() for s in p.functions if s.kind in DIRECT_KINDS]
        casadi_c, casadi_h = casadi_sources(
            (s.function for s in p.functions), cfg.stem, cfg.prefix, Path(tmp), direct=direct
        )
    kname = f"{cfg.stem}_kernels"
    kctx = dict(
        p.context.as_dict(),
        kernels_stem=kname,
        kernels_guard=f"{cfg.prefix.upper()}KERNELS_H",
        casadi_c=casadi_c,
        casadi_h=casadi_h,
    )
    for ext in ("c", "h"):
        what = _KERNEL_WHAT[ext].format(name=kname, casadi=ca.__version__)
        ctx = dict(kctx)
        ctx["banner"] = banner(p.context.version, p.context.input_hash, what, p.context.regen)
        files[f"{kname}.{ext}"] = env.get_template(f"smc_kernels.{ext}.j2").render(**ctx)
    kc, kh = files[f"{kname}.c"], files[f"{kname}.h"]
    # the work-array sizes as CasADi's emitter wrote them (*_SZ_*), for the wrappers of smcN.c
    sizes: dict[str, dict[str, int]] = {}
    for m in re.finditer(r"^#define (\w+)_SZ_(ARG|RES|IW|W) (\d+)$", kh, flags=re.M):
        sizes.setdefault(m.group(1), {})[m.group(2).lower()] = int(m.group(3))
    kernels = [dict(k, sz=sizes.get(k["name"], {})) for k in p.context.kernels]
    # whether the direct forms (DIRECT_KINDS) take a work vector w: where CasADi's emitted one
    # needs one (cleanup.direct_forms)
    variants = [
        dict(v, **{f"{kind}_w": sizes.get(v[kind], {}).get("w", 0) > 0 for kind in DIRECT_KINDS})
        for v in p.context.variants
    ]
    for f in RUNTIME_FILES:
        files[f] = (RUNTIME / f).read_text()
    # the README last: it prints the worst-case stack recorded for exactly this C (stack_record)
    for out_name, tpl in sorted(_TEMPLATED, key=lambda t: t[1] == "README.md.j2"):
        name = out_name.format(p=cfg.stem)
        ctx = p.context.as_dict()
        ctx["kernels"] = kernels
        ctx["variants"] = variants
        ctx["stack"] = stack_record.lookup(files) if tpl == "README.md.j2" else None
        ctx["banner"] = banner(p.context.version, p.context.input_hash, f"{name}", p.context.regen)
        ctx["banner_hash"] = "\n".join(
            "# " + ln.strip().lstrip("/*").strip().rstrip("*/").strip() for ln in ctx["banner"].splitlines()
        )
        ctx["kernel_lines"] = kc.count("\n")
        files[name] = env.get_template(tpl).render(**ctx)
    return dict(sorted(files.items()))


def generate(
    config: GenerateConfig, out_root: Path | str = "generated", progress: Callable[[str], object] | None = None
) -> Path:
    """Plan, render and write ``{out_root}/n{N}``; returns that folder.

    Parameters
    ----------
    progress : callable, optional
        Called with a short description before each stage (derivation, kernels, emission,
        writing); the command line prints these for long generations.
    """
    say = progress or (lambda what: None)
    target = Path(out_root) / f"n{config.n}"
    say(f"deriving H, M, G of the {config.n}-link chain (SymPy)")
    derive_dynamics(config.n)
    say("building the kernels (CasADi)")
    p = plan(config)
    say("emitting C and rendering the templates")
    files = render(p)
    say(f"writing {target}/")
    write_files(files, target)
    return target
