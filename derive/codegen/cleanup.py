"""CasADi's C made clean for a strict embedded build: :func:`casadi_sources` runs CasADi's
``CodeGenerator`` once over all kernels, :func:`sanitize_casadi_c` rewrites its output (literals,
math calls, NULL checks, unused parameters), :func:`wrap_long_lines` holds it to 100 columns.

Reads only CasADi Functions and the library's name; the templates put the result under the
banner (:mod:`~derive.codegen.render`).
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Iterable, NamedTuple

import casadi as ca

__all__ = ["sanitize_casadi_c", "wrap_long_lines", "direct_forms", "casadi_sources", "DirectKernel"]


_FLOAT_LIT = re.compile(r"(?<![\w.])(\d+\.\d*(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+|\.\d+(?:[eE][+-]?\d+)?)(?![\w.])")
_MATH = re.compile(r"(?<![\w.])(sin|cos|tan|sqrt|fabs|exp|log|tanh|fmin|fmax|pow|floor|ceil)\(")


def sanitize_casadi_c(text: str, prefix: str) -> str:
    """Make CasADi's C output clean for a strict embedded build (see CASADI_NOTES.md).

    * floating literals become ``SMC_LIT(x)`` (an ``f`` suffix in float mode);
    * math calls become ``SMC_SIN(...)`` etc. (``sinf`` in float mode);
    * CasADi's helper functions become ``static``, its unprefixed version/size queries get
      the library prefix (two generated libraries can be linked together);
    * unused parameters (``iw``, ``w``, ``mem``; ``arg``, ``res`` of an empty kernel) are cast to void;
    * CasADi's NULL checks on every argument and result pointer (``arg[i]? arg[i][j] : 0``,
      ``if (res[i]!=0) ...``) are dropped: the API always passes every pointer, and the
      branches stop the compiler from pairing sin/cos of one angle into sincos;
    * ``casadi_fmin``/``casadi_fmax`` compare inline instead of calling libm (the API passes
      only finite numbers and +inf, where both agree);
    * logical operations on reals (``a&&b``, ``!a``, ``a?b:0``, from ``if_else`` and
      ``logic_and``) compare with zero explicitly, which clang's ``-Wfloat-conversion`` needs.
    """
    out = []
    for line in text.splitlines():
        stripped = line.lstrip()
        if stripped.startswith(("/*", "*", "//", "#")):
            out.append(line)
            continue
        line = _FLOAT_LIT.sub(lambda m: f"SMC_LIT({m.group(1)})", line)
        line = _MATH.sub(lambda m: f"SMC_{m.group(1).upper()}(", line)
        line = re.sub(r"^(casadi_real|casadi_int|void|int) (casadi_\w+\()", r"static \1 \2", line)
        out.append(line)
        if re.match(
            r"static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
            r"casadi_real\* w, int mem\) \{$",
            line,
        ):
            out.append("  (void)arg; (void)res; (void)iw; (void)w; (void)mem;")
        elif re.match(r"void \w+_release\(int mem\) \{$", line):
            out.append("  (void)mem;")
    text = "\n".join(out) + "\n"
    text = re.sub(r"\b_casadi_(version|int_size|real_size)\b", lambda m: f"{prefix}casadi_{m.group(1)}", text)
    text = re.sub(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0", r"arg[\1][\2]", text)
    text = re.sub(r"if \(res\[(\d+)\]!=0\) (res\[\1\]\[\d+\]=)", r"\2", text)
    text = re.sub(r"\((a\d+)(&&|\|\|)(a\d+)\)", r"(\1!=0\2\3!=0)", text)
    text = re.sub(r"\(!(a\d+)\)", r"(\1==0)", text)
    text = re.sub(r"\((a\d+)\?", r"(\1!=0?", text)
    text = text.replace("return SMC_FMIN(x, y);", "return x<y ? x : y;").replace(
        "return SMC_FMAX(x, y);", "return x>y ? x : y;"
    )
    return text


def wrap_long_lines(text: str, width: int = 100) -> str:
    """Break CasADi's lines longer than ``width`` columns, deterministically: a code line after
    a comma outside string literals (its continuation indented four more columns: long
    signatures and declaration lists), a whole-line comment after a comma or a space (its
    continuation under the comment's text).  Preprocessor lines and lines with no such break
    point are left as they are (the tests hold the emitted C to ``width``)."""
    out = []
    for line in text.split("\n"):
        stripped = line.lstrip()
        if len(line) <= width or stripped.startswith("#"):
            out.append(line)
            continue
        indent = line[: len(line) - len(stripped)]
        comment = stripped.startswith("/*") and stripped.endswith("*/") and stripped.count("*/") == 1
        if not comment and ("/*" in stripped or "//" in stripped):
            out.append(line)
            continue
        cont = indent + ("   " if comment else "    ")
        rest = line
        while len(rest) > width:
            cut = 0
            for i in range(len(cont) + 1, width):
                if (rest[i] == "," or (comment and rest[i] == " ")) and rest.count('"', 0, i) % 2 == 0:
                    cut = i + 1
            if cut == 0 or not rest[cut:].strip():
                break
            out.append(rest[:cut].rstrip())
            rest = cont + rest[cut:].lstrip()
        out.append(rest)
    return "\n".join(out)


class DirectKernel(NamedTuple):
    """A kernel that gets a direct form (:func:`direct_forms`): its name and its numbers of
    inputs and outputs."""

    name: str
    n_in: int
    n_out: int


_SIGNATURE = "(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)"


def direct_forms(c_text: str, h_text: str, kernels: Iterable[DirectKernel]) -> tuple[str, str]:
    """Give each of ``kernels`` a direct form ``NAME_direct(arg0, ..., res0, ...[, w])``: its
    inputs and outputs as plain pointer parameters instead of CasADi's pointer arrays.

    The body of the kernel's ``casadi_fK`` moves into ``void NAME_direct(...)`` with every
    ``arg[i]`` written ``argi`` and every ``res[i]`` written ``resi``; ``casadi_fK`` calls it
    (CasADi's entry point ``NAME(arg, res, iw, w, mem)`` is unchanged).  A caller that has the
    pointers at hand (smcN_step, smcN_setup) then neither fills pointer arrays nor passes
    them: the arguments travel in registers.  The direct form takes the work vector ``w`` last
    where CasADi's emitted work size (``NAME_work``'s ``*sz_w``) is not 0; parameters the body
    does not read are cast to void.  Applied to sanitized text (one line per signature, no
    NULL checks).  Raises ValueError when a body is not straight-line code that ends in
    ``return 0;`` or uses ``iw`` or ``mem``."""
    for k in kernels:
        m = re.search(
            rf"^int {re.escape(k.name)}\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
            rf"casadi_real\* w, int mem\)\{{\n  return (casadi_f\d+)\(arg, res, iw, w, mem\);\n\}}\n",
            c_text,
            flags=re.M,
        )
        if m is None:
            raise ValueError(f"kernel {k.name}: CasADi's entry point is not in the expected form")
        fk = m.group(1)
        sz = re.search(
            rf"^int {re.escape(k.name)}_work\(.*\{{\n(?:  .*\n)*?  if \(sz_w\) \*sz_w = (\d+);\n", c_text, flags=re.M
        )
        if sz is None:
            raise ValueError(f"kernel {k.name}: no work sizes")
        uses_w = int(sz.group(1)) > 0
        head = f"static int {fk}{_SIGNATURE} {{\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;\n"
        start = c_text.find(head)
        end = c_text.find("\n  return 0;\n}\n", start)
        if start < 0 or end < 0:
            raise ValueError(f"kernel {k.name}: {fk} is not in the expected form")
        body = c_text[start + len(head) : end + 1]
        if re.search(r"\breturn\b|\biw\b|\bmem\b|\bcasadi_f\d+\(", body) or (
            not uses_w and re.search(r"\bw\b", body) is not None
        ):
            raise ValueError(f"kernel {k.name}: {fk}'s body is not straight-line code over arg, res (and w)")
        body = re.sub(r"\barg\[(\d+)\]", r"arg\1", body)
        body = re.sub(r"\bres\[(\d+)\]", r"res\1", body)
        names = [f"arg{i}" for i in range(k.n_in)] + [f"res{i}" for i in range(k.n_out)]
        unread = [nm for nm in names if re.search(rf"\b{nm}\b", body) is None]
        if unread:  # inputs the kernel does not read (dt, z of some laws)
            body = "  " + " ".join(f"(void){nm};" for nm in unread) + "\n" + body
        params = [f"const casadi_real* arg{i}" for i in range(k.n_in)]
        params += [f"casadi_real* res{i}" for i in range(k.n_out)] + (["casadi_real* w"] if uses_w else [])
        proto = f"void {k.name}_direct({', '.join(params)})"
        args = [f"arg[{i}]" for i in range(k.n_in)] + [f"res[{i}]" for i in range(k.n_out)]
        args += ["w"] if uses_w else []
        unused = "(void)iw; (void)mem;" + ("" if uses_w else " (void)w;")
        if uses_w and re.search(r"\bw\b", body) is None:
            body = "  (void)w;\n" + body
        c_text = (
            c_text[:start]
            + f"{proto} {{\n{body}}}\n\n"
            + f"static int {fk}{_SIGNATURE} {{\n  {unused}\n  {k.name}_direct({', '.join(args)});\n"
            + c_text[end + 1 :]
        )
        decl = f"int {k.name}{_SIGNATURE};\n"
        if h_text.count(decl) != 1:
            raise ValueError(f"kernel {k.name}: its declaration is not in the header")
        h_text = h_text.replace(decl, f"{proto};\n" + decl)
    return c_text, h_text


def casadi_sources(
    functions: Iterable[ca.Function], stem: str, prefix: str, workdir: Path, direct: Iterable[str] = ()
) -> tuple[str, str]:
    """CasADi's C source and header of ``functions`` (the library ``stem``, symbol prefix
    ``prefix``), cleaned (sanitize_casadi_c), the kernels named in ``direct`` given their
    direct forms (direct_forms), and wrapped to 100 columns, each without its last newline:
    the bodies that the templates smc_kernels.c.j2 / smc_kernels.h.j2 put under the banner
    and the index macros."""
    name = f"{stem}_kernels"
    cg = ca.CodeGenerator(
        name,
        {
            "with_header": True,
            "casadi_real": "smc_real",
            "casadi_int": "int",
            "include_math": False,
            "with_export": False,
        },
    )
    wanted = set(direct)
    forms = []
    for f in functions:
        cg.add(f)
        if f.name() in wanted:
            forms.append(DirectKernel(f.name(), f.n_in(), f.n_out()))
    unknown = sorted(wanted - {k.name for k in forms})
    if unknown:
        raise ValueError(f"direct forms asked for kernels that are not among the functions: {unknown}")
    cg.generate(str(workdir) + os.sep)
    c_text, h_text = (sanitize_casadi_c((workdir / f"{name}.{ext}").read_text(), prefix) for ext in ("c", "h"))
    c_text, h_text = direct_forms(c_text, h_text, forms)
    out = []
    for ext, text in (("c", c_text), ("h", h_text)):
        text = wrap_long_lines(text)
        if not text.endswith("\n"):
            raise ValueError(f"CasADi's {name}.{ext} does not end with a newline")
        out.append(text[:-1])
    return out[0], out[1]
