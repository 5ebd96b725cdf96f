#!/usr/bin/env python3
"""Write the seed corpus of fuzz_smc.c (deterministic; the files are checked in).

    python3 tools/fuzz/make_corpus.py [OUT_DIR]      (default: tools/fuzz/corpus)

Every seed is independent of N and of the precision: they use the PERTURB mode's records
[field id][element][kind][payload] with field ids from build_fields() in fuzz_smc.c, kinds 1
(special value / int8) and 3 (int16 / 64), and a few short RAW inputs.  See fuzz_smc.c for
the format.
"""

from __future__ import annotations

import sys
from pathlib import Path

PERTURB, NULL = 0x80, 0x40
STEP = 0xFF  # in the sequence ops: run a step (op 5: the first one runs setup)
OP = {"step": 0, "fd": 1, "id": 2, "sim": 3, "init": 4, "seq_step": 5, "seq_sim": 6, "strings": 7}
F = {
    "law": 0,
    "switching": 1,
    "freeze": 2,
    "dt": 3,
    "l": 4,
    "m": 5,
    "lc": 6,
    "I": 7,
    "g": 8,
    "kp": 9,
    "kv": 10,
    "w": 11,
    "c": 12,
    "phi": 13,
    "tau_max": 14,
    "z_max": 15,
    "z": 16,
    "s": 17,
    "tau_sw": 18,
    "tau": 19,
    "status": 20,
    "q": 21,
    "qd": 22,
    "qdd": 23,
    "q_ref": 24,
    "qd_ref": 25,
    "qdd_ref": 26,
    "plant_l": 27,
    "plant_m": 28,
    "plant_lc": 29,
    "plant_I": 30,
    "plant_g": 31,
    "x_q": 32,
    "x_qd": 33,
    "x_z": 34,
    "vq": 35,
    "vqd": 36,
    "vx": 37,
    "ref0_q": 38,
    "ref0_qd": 39,
    "ref0_qdd": 40,
    "d0": 41,
    "gx": 50,
    "lcy": 51,
    "offset": 52,
    "sense": 53,
    "plant_gx": 54,
    "plant_lcy": 55,
    "plant_offset": 56,
    "plant_sense": 57,
    "fv": 58,
    "fc": 59,
    "armature": 60,
    "plant_fv": 61,
    "plant_fc": 62,
    "plant_armature": 63,
}
# special_value() indices
NAN, INF, NINF, ZERO, NZERO, DENORM, NDENORM, RMIN, RMAX, NRMAX, EPS, ONE, MONE, BIG, TINY = range(15)


def op(name: str, perturb: bool = True, null: int | None = None) -> bytes:
    b = OP[name] | (PERTURB if perturb else 0) | (NULL if null is not None else 0)
    return bytes([b]) + (bytes([null]) if null is not None else b"")


def setint(field: str, v: int) -> bytes:
    return bytes([F[field], 0, 1, v & 0xFF])


def special(field: str, el: int, k: int) -> bytes:
    return bytes([F[field], el, 1, k])


def setval(field: str, el: int, x: float) -> bytes:
    v = round(x * 64) & 0xFFFF
    return bytes([F[field], el, 3, v >> 8, v & 0xFF])


def seeds() -> dict:
    s = {}
    for name in ("step", "fd", "id", "sim", "init"):
        s[f"{name}_default"] = op(name)
    s["seq_step_default"] = op("seq_step") + bytes([STEP] * 21)
    s["seq_sim_default"] = op("seq_sim") + bytes([STEP] * 20)
    s["strings_minus1"] = op("strings", perturb=False) + b"\xff\xff\xff\xff"
    s["strings_count"] = op("strings", perturb=False) + b"\x0a\x00\x00\x00"
    for k in range(1, 5):
        s[f"step_law{k}"] = op("step") + setint("law", k)
        s[f"sim_law{k}"] = op("sim") + setint("law", k)
        s[f"seq_step_law{k}"] = op("seq_step") + setint("law", k) + bytes([STEP] * 8)
    for k in (1, 2):
        s[f"step_switching{k}"] = op("step") + setint("switching", k)
        s[f"sim_switching{k}"] = op("sim") + setint("switching", k)
        s[f"seq_sim_switching{k}"] = op("seq_sim") + setint("switching", k) + bytes([STEP] * 8)
    prot = (
        setval("tau_max", 0, 2.0)
        + setval("tau_max", 1, 2.0)
        + setval("z_max", 0, 0.5)
        + setval("z_max", 1, 0.5)
        + setint("freeze", 1)
    )
    s["seq_step_protections"] = op("seq_step") + prot + bytes([STEP] * 31)
    s["seq_sim_protections"] = op("seq_sim") + prot + bytes([STEP] * 20)
    # a successful step, then an error: the safe torque is the last valid one
    s["seq_step_error_after_ok"] = op("seq_step") + bytes([STEP, STEP, STEP]) + special("q", 0, NAN)
    s["seq_step_dt_error_after_ok"] = op("seq_step") + bytes([STEP, STEP]) + special("dt", 0, ZERO)
    s["step_q_nan"] = op("step") + special("q", 0, NAN)
    s["step_qdd_ref_inf"] = op("step") + special("qdd_ref", 1, INF)
    s["step_dt_zero"] = op("step") + special("dt", 0, ZERO)
    s["step_dt_negative"] = op("step") + setval("dt", 0, -1.0)
    s["step_dt_denormal"] = op("step") + special("dt", 0, DENORM)
    s["step_z_inf"] = op("step") + special("z", 0, INF)
    s["step_tau_nan"] = op("step") + special("tau", 1, NAN)
    s["step_law_99"] = op("step") + setint("law", 99)
    s["step_switching_7"] = op("step") + setint("switching", 7)
    s["step_freeze_2"] = op("step") + setint("freeze", 2)
    s["step_sat_phi_zero"] = op("step") + setint("law", 2) + special("phi", 0, ZERO)
    s["step_mass_negative"] = op("step") + setval("m", 0, -1.0)
    s["step_qd_big"] = op("step") + special("qd", 1, BIG)
    # z far out and a torque limit: tau_sw = -H0 z overflows while tau saturates
    s["step_z_max_tau_max"] = op("step") + special("z", 0, RMAX) + setval("tau_max", 0, 2.0) + setval("tau_max", 1, 2.0)
    s["sim_z_max_tau_max"] = op("sim") + special("x_z", 0, RMAX) + setval("tau_max", 0, 2.0) + setval("tau_max", 1, 2.0)
    s["fd_not_pd"] = op("fd") + special("plant_lc", 1, ZERO) + special("plant_I", 1, ZERO)
    s["init_not_pd"] = op("init") + special("lc", 1, ZERO) + special("I", 1, ZERO)
    s["id_qd_inf"] = op("id") + special("vqd", 0, INF)
    s["fd_tau_big"] = op("fd") + special("vx", 0, RMAX)
    s["sim_d_big"] = op("sim") + special("d0", 0, BIG)
    s["sim_dt_nan"] = op("sim") + special("dt", 0, NAN)
    s["sim_plant_g"] = op("sim") + setval("plant_g", 0, 9.81) + setval("g", 0, 9.81)
    # the general link: a valid geometry, then senses that setup / the plant must refuse
    s["sim_general_link"] = (
        op("sim")
        + setval("gx", 0, 2.0)
        + setval("plant_gx", 0, 2.0)
        + setval("lcy", 1, 0.25)
        + setval("plant_lcy", 1, 0.25)
        + setval("offset", 0, 0.5)
        + setval("plant_offset", 0, 0.5)
        + setval("sense", 1, -1.0)
        + setval("plant_sense", 1, -1.0)
    )
    s["step_sense_zero"] = op("step") + special("sense", 0, ZERO)
    s["step_sense_nan"] = op("step") + special("sense", 1, NAN)
    s["fd_plant_sense_two"] = op("fd") + setval("plant_sense", 0, 2.0)
    s["step_offset_inf"] = op("step") + special("offset", 1, INF)
    # the joint terms: friction and armature in both chains, then values setup / the plant must refuse
    s["sim_joint_terms"] = (
        op("sim")
        + setval("fv", 0, 0.3)
        + setval("fc", 1, 0.4)
        + setval("armature", 0, 0.05)
        + setval("plant_fv", 1, 0.2)
        + setval("plant_fc", 0, 0.5)
        + setval("plant_armature", 1, 0.02)
    )
    s["step_fc_negative"] = op("step") + setval("fc", 0, -0.1)
    s["fd_plant_armature_nan"] = op("fd") + special("plant_armature", 1, NAN)
    for k in range(4):
        s[f"step_null{k}"] = op("step", null=k)
        s[f"sim_null{k}"] = op("sim", null=k)
    for k in range(5):
        s[f"fd_null{k}"] = op("fd", null=k)
    s["init_null0"] = op("init", null=0)
    s["init_null1"] = op("init", null=1)
    s["raw_step_zero"] = op("step", perturb=False)
    s["raw_sim_zero"] = op("sim", perturb=False)
    s["raw_fd_ramp"] = op("fd", perturb=False) + bytes(range(64))
    s["raw_seq_step_ramp"] = op("seq_step", perturb=False) + bytes(range(256))
    # the state estimator (bits 3-5 = 001): default params and 20 samples stepping by byte increments;
    # a NULL argument; raw params (mostly refused) and raw samples
    EST = 0x08
    s["estimate_default"] = bytes([EST | PERTURB]) + bytes([3, 10, 0xFD, 0xF6] * 20)
    s["estimate_null2"] = bytes([EST | PERTURB | NULL, 2]) + bytes([3, 10, 0xFD, 0xF6] * 3)
    s["estimate_raw"] = bytes([EST]) + bytes(range(1, 200))
    # the adaptive law (bits 3-5 = 010): the default params (entry 0 scaled by 16/16), theta0 kept,
    # 40 steps; entry 10 scaled by 0 (n = 2: gamma_1, refused); entry 13 by 0 (n = 2: lo of J_1,
    # refused); theta moved out of its box; a NULL chain; raw params (mostly refused) and samples
    AD = 0x10
    s["adaptive_default"] = bytes([AD | PERTURB, 0, 16]) + bytes(16) + bytes([3, 0xFD] * 40)
    s["adaptive_param_zero"] = bytes([AD | PERTURB, 5 * 2 + 0, 0]) + bytes(16) + bytes([3, 0xFD] * 4)
    s["adaptive_lo_zero"] = bytes([AD | PERTURB, 13, 0]) + bytes(16) + bytes([3, 0xFD] * 4)
    s["adaptive_theta_out"] = bytes([AD | PERTURB, 0, 16]) + bytes([0x80] * 16) + bytes([3, 0xFD] * 4)
    s["adaptive_null1"] = bytes([AD | PERTURB | NULL, 1, 0, 16]) + bytes(16) + bytes([3, 0xFD] * 2)
    s["adaptive_raw"] = bytes([AD]) + bytes(range(1, 250))
    return s


def main(argv: list) -> int:
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent / "corpus"
    out.mkdir(parents=True, exist_ok=True)
    for name, data in sorted(seeds().items()):
        (out / name).write_bytes(data)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
