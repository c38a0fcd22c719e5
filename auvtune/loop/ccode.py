"""C99 source of a loop's sampled controller (``auvtune export --format c``): a header and a
source file, generated from one :class:`~auvtune.loop.controller.ControllerCoefficients`.

The step function does, in the same order and with the same constants, the operations of
the simulator's controller (:mod:`auvtune.loop.controller` lists them), so on the same
reference and measurement it returns the same commands to rounding. No dynamic memory, no
library call (only ``+ - * /`` and comparisons); every constant carries its unit.
"""

from __future__ import annotations

from auvtune.loop.controller import CAUDAL_STATE_UNITS, ControllerCoefficients

__all__ = ["c_files", "c_literal"]


def c_literal(value: float) -> str:
    """A double literal that reads back to exactly ``value`` (17 significant digits)."""
    text = f"{float(value):.17g}"
    return text if any(ch in text for ch in ".eE") else text + ".0"


def _define(prefix: str, name: str, value: float, unit: str, what: str) -> str:
    return f"#define {prefix}_{name} ({c_literal(value)}) /* [{unit}] {what} */"


def _inner_code(c: ControllerCoefficients, fn: str) -> tuple[str, str]:
    """Declaration and definition of the inner-loop function (empty without one)."""
    inner = c.inner
    if inner is None:
        return "", ""
    signature = (f"void {fn}_inner(const double x[7], double f_a_cmd, double tau_a_cmd, "
                 "double actuator[2])")
    doc = (f"/* The caudal fin's inner loop ({inner.method}), continuous full-state feedback "
           "in the\n * simulation: run it much faster than the PID, on the fin's states\n"
           " * x = [" + ", ".join(f"{s} [{u}]" for s, u in zip(inner.states, CAUDAL_STATE_UNITS,
                                                               strict=True))
           + "]\n * (phi_1..phi_3 are the Theodorsen filter's states: an observer must "
           "provide them).\n * actuator = [F_a [N], tau_a [N*m]] = N [f_a_cmd [N], tau_a_cmd "
           "[N*m]] - K x. */\n")
    rows = []
    for i, (k_row, n_row) in enumerate(zip(inner.gain, inner.reference_gain, strict=True)):
        unit = ("N", "N*m")[i]
        terms = " + ".join(f"{c_literal(k)} * x[{j}]" for j, k in enumerate(k_row))
        rows.append(f"    /* {inner.actuators[i]} [{unit}]; K row {i} in [{unit}] per state "
                    f"unit */\n    actuator[{i}] = ({c_literal(n_row[0])} * f_a_cmd + "
                    f"{c_literal(n_row[1])} * tau_a_cmd)\n        - ({terms});")
    body = signature + "\n{\n" + "\n".join(rows) + "\n}\n"
    return doc + signature + ";\n", "\n" + doc + body


def c_files(c: ControllerCoefficients, banner: str) -> dict[str, str]:
    """``{"auvtune_LOOP_pid.h": ..., "auvtune_LOOP_pid.c": ...}`` for one loop.

    ``banner`` (provenance lines) opens both files as a comment.
    """
    fn = f"auvtune_{c.loop}_pid"
    prefix = fn.upper()
    u, y = c.command_unit, c.output_unit
    # The run's latency is the vehicle's own computation and actuation delay between this
    # step and the actuator: the code adds none (a delay line here would double it).
    latency, n = c.latency_samples, 0
    # a path in the banner must not close the comment early
    comment = "/*\n" + "".join(f" * {line.replace('*/', '* /')}\n"
                                for line in banner.splitlines()) + " */\n"
    delay = (f"    double delay[{n}]; /* [{u}] commands waiting to reach the actuator */\n"
             f"    unsigned int head; /* index of the oldest command in delay */\n" if n else "")
    header = f"""{comment}
#ifndef {prefix}_H
#define {prefix}_H

{_define(prefix, "DT", c.dt, "s", "sample time: call the step function once every DT")}
#define {prefix}_LATENCY_SAMPLES ({latency}) /* [samples] the run assumed between the
    step's return and the actuator: the vehicle's own delay, which this code does not add
    and which must not be longer on the vehicle */
{_define(prefix, "U_MIN", c.u_min, u, f"lowest {c.command}" + ("" if c.saturate else
         " (not applied: the run has no saturation)"))}
{_define(prefix, "U_MAX", c.u_max, u, f"highest {c.command}" + ("" if c.saturate else
         " (not applied: the run has no saturation)"))}

/* The {c.loop} loop's PID state: zero it with {fn}_init before the first step. */
typedef struct {{
    double z; /* [{u}] integral term */
    double f; /* [{y}] derivative filter state */
{delay}}} {fn}_state;

void {fn}_init({fn}_state *state);

/* One sample: reference r [{y}], measurement y_m [{y}] of {c.output}; returns the
 * {c.command} [{u}] to apply now. */
double {fn}_step({fn}_state *state, double reference, double measurement);
"""
    inner_decl, inner_def = _inner_code(c, f"auvtune_{c.loop}")
    header += ("\n" + inner_decl if inner_decl else "") + f"\n#endif /* {prefix}_H */\n"
    e_d = "-measurement" if c.derivative == "measurement" else "e"
    lines = [
        f"    const double e = reference - measurement; /* [{y}] error */",
        f"    const double e_d = {e_d}; /* [{y}] what the derivative term differentiates "
        f"({c.derivative}) */",
        "    const double v = KP * (B * reference - measurement) + state->z"
        " + KDN * (e_d - state->f);",
    ]
    if c.saturate:
        lines += [f"    const double u = v > {prefix}_U_MAX ? {prefix}_U_MAX"
                  f" : (v < {prefix}_U_MIN ? {prefix}_U_MIN : v);"]
        if c.antiwindup == "clamp":
            lines += [f"    if (!((v > {prefix}_U_MAX && e > 0.0) || "
                      f"(v < {prefix}_U_MIN && e < 0.0))) {{",
                      "        state->z = state->z + KI * DT * e; /* clamping anti-windup */",
                      "    }"]
        else:
            lines += ["    state->z = state->z + DT * (KI * e + (u - v) / TT); "
                      "/* back-calculation */"]
    else:
        lines += ["    const double u = v; /* the run has no saturation */",
                  "    state->z = state->z + KI * DT * e;"]
    lines += ["    state->f = DECAY * state->f + (1.0 - DECAY) * e_d;"]
    if n:
        lines += ["    {", "        const double out = state->delay[state->head];",
                  "        state->delay[state->head] = u;",
                  f"        state->head = (state->head + 1u) % {n}u;",
                  "        return out;", "    }"]
    else:
        lines += ["    return u;"]
    init = ["    state->z = 0.0;", "    state->f = 0.0;"]
    if n:
        init += [f"    {{\n        unsigned int i;\n        for (i = 0u; i < {n}u; ++i) {{\n"
                 "            state->delay[i] = 0.0;\n        }\n    }",
                 "    state->head = 0u;"]
    constants = [
        ("KP", c.kp, f"{u}/({y})", "proportional gain"),
        ("KI", c.ki, f"{u}/({y}*s)", "integral gain"),
        ("KDN", c.kdn, f"{u}/({y})", f"Kd g = {c_literal(c.kd)} [{u}*s/({y})] * "
                                     f"{c_literal(c.pid.derivative_gain)} [rad/s] (N = "
                                     f"{c_literal(c.filter_bandwidth)} rad/s, "
                                     f"{c.discretisation})"),
        ("B", c.setpoint_weight, "-", "setpoint weight of the proportional term"),
        ("DECAY", c.decay, "-", f"derivative filter pole ({c.discretisation})"),
        ("DT", c.dt, "s", "sample time"),
    ]
    if c.saturate and c.antiwindup == "backcalc":
        constants.append(("TT", c.tracking_time, "s", "back-calculation tracking time"))
    defines = "\n".join(f"static const double {name} = {c_literal(value)}; /* [{unit}] {what} */"
                        for name, value, unit, what in constants)
    source = f"""{comment}
#include "{fn}.h"

{defines}

void {fn}_init({fn}_state *state)
{{
{chr(10).join(init)}
}}

double {fn}_step({fn}_state *state, double reference, double measurement)
{{
{chr(10).join(lines)}
}}
{inner_def}"""
    return {f"{fn}.h": header, f"{fn}.c": source}
