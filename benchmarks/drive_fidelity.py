"""Drive fidelity benchmark: run time against error, integrators and stable step ranges.

    python benchmarks/drive_fidelity.py [--quick] [--out benchmarks/drive_fidelity.md]

Standard speed-change profile (seed-003 drive, V/f, Morrell load, 42 % filling): steady at 12.74 rpm,
setpoint step to 13.69 rpm at 0.5 s (the VFD ramps at 2 Hz/s), 3 s in all. Fidelities:

* switching dq — PWM bridge (1 kHz carrier) + dq motor, RK4 at 10 us: the reference;
* averaged dq — averaged converter + dq motor (LSODA, and fixed-step RK4);
* reduced — steady-state motor (LSODA, and fixed-step RK4).

Errors against the switching model: max |mill speed difference| / nominal speed, and the max difference
of the 20 ms moving average of the electromagnetic torque (taken on each result's own grid) / its mean.
(Torque, not converter power: the pulsed PWM voltage sampled on a grid synchronous with the carrier gives
a biased power mean, while the torque is a function of the fluxes and is sampled without bias.) Real-time factor = simulated / wall time.
gym-electric-motor's switching squirrel-cage environment (Finite-SC-SCIM-v0) is timed in the same run
when it is installed. Results are written as a Markdown table.
"""
from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import _machine as machine  # noqa: E402

from milltwin.drive_models.drive import equilibrium, seed003_vf_drive  # noqa: E402
from milltwin.drive_models.system import simulate, simulate_fixed_step  # noqa: E402

RPM = 2 * math.pi / 60
W0, W1 = 12.74 * RPM, 13.69 * RPM
T_END = 3.0


def u_fn(t):
    return np.array([W0 if t < 0.5 else W1, 0.42])


def _smooth(y, t, window=0.02):
    """Moving mean over ``window`` on the result's own (uniform) time grid, before any resampling, so that
    the PWM ripple of the switching model is averaged and not aliased."""
    dt = (t[-1] - t[0]) / (len(t) - 1)
    n = max(1, int(round(window / dt)))
    return np.convolve(y, np.ones(n) / n, mode="same")


def _grid(res, t):
    return {"mill_speed_rad_s": np.interp(t, res.t, res["mill_speed_rad_s"]),
            "torque_mean_N_m": np.interp(t, res.t, _smooth(res["electromagnetic_torque_N_m"], res.t))}


def errors(res, ref, t):
    a, b = _grid(res, t), ref
    e_w = np.max(np.abs(a["mill_speed_rad_s"] - b["mill_speed_rad_s"])) / W1
    keep = (t > 0.03) & (t < t[-1] - 0.03)
    e_p = np.max(np.abs(a["torque_mean_N_m"] - b["torque_mean_N_m"])[keep]) / np.mean(np.abs(b["torque_mean_N_m"]))
    return e_w, e_p


def gem_rtf(n_steps=5000):
    try:
        import gym_electric_motor as gem
    except Exception as exc:  # noqa: BLE001
        return None, f"not installed ({type(exc).__name__})"
    env = gem.make("Finite-SC-SCIM-v0")
    env.reset(seed=0)
    tau = env.unwrapped.physical_system.tau
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(8)))
        if term or trunc:
            env.reset()
    wall = time.perf_counter() - t0
    return n_steps * tau / wall, f"gym-electric-motor {gem.__version__ if hasattr(gem, '__version__') else ''} Finite-SC-SCIM-v0, tau {tau:g} s"


NOTES = """
## Notes

* The stability window (0.6 s) is short: RK4 at 10 ms on the averaged dq model passes it but drifts off over
  the 3 s profile (main table: speed error 0.1): the synchronous-frame stator modes sit at about
  -1/tau' +- j w_e (w_e = 316 rad/s), so |lambda h| = 3.2 at h = 10 ms, beyond RK4's 2.8. Use <= 3 ms with
  RK4, or the semi-implicit step (stable to 30 ms), or LSODA (fastest here, switches to BDF when stiff).
  Non-monotone entries (Euler fails at 3 ms, passes at 10 ms) are the same short-window artefact.
* Switching model: the carrier is 1 kHz; 10 us steps put 100 steps in a carrier period. Steps above 50 us
  miss switching edges badly (torque mean off by > 5 %).
* The averaged model's speed error against the switching reference (3.7e-4 of nominal) is mostly the
  switching model's own first-order error in its edge timing (mean torque 0.9 % off at steady state).
* gym-electric-motor was installed with `pip install gym-electric-motor` (3.0.3). Its real-time factor
  measured here (about 0.023) is lower than the 0.16 quoted for it; the ratio above uses the value
  measured in the same run.
"""


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter switching reference (0.6 s)")
    ap.add_argument("--out", default=str(Path(__file__).with_suffix(".md")))
    args = ap.parse_args(argv)
    t_end = 0.6 if args.quick else T_END
    t = np.linspace(0, t_end, int(round(t_end / 1e-3)) + 1)
    sw = seed003_vf_drive(converter="switching")
    avg = seed003_vf_drive()
    red = seed003_vf_drive("reduced")
    x_sw, x_avg, x_red = equilibrium(sw, u_fn(0)), equilibrium(avg, u_fn(0)), equilibrium(red, u_fn(0))

    rows = []
    ref_res = simulate_fixed_step(sw, t_end, 1e-5, x_sw, u_fn, scheme="rk4", record_every=10)
    ref = _grid(ref_res, t)
    rows.append(("switching dq", "RK4 fixed 10 us", t_end / ref_res.wall_s, 0.0, 0.0, ref_res.nfev))
    for name, sys_, x0 in (("averaged dq", avg, x_avg), ("reduced", red, x_red)):
        for method in ("LSODA", "BDF", "Radau", "RK45"):
            r = simulate(sys_, (0, t_end), x0, u_fn, method=method, rtol=1e-6, t_eval=t)
            rows.append((name, f"{method} rtol 1e-6", r.real_time_factor, *errors(r, ref, t), r.nfev))
        for dt in ((1e-3, 1e-2) if name == "averaged dq" else (1e-2, 3e-2)):
            r = simulate_fixed_step(sys_, t_end, dt, x0, u_fn, scheme="rk4")
            rows.append((name, f"RK4 fixed {dt * 1e3:g} ms", r.real_time_factor, *errors(r, ref, t), r.nfev))

    # stable step ranges of fixed-step schemes (0.6 s of the profile; stable = finite and speed error
    # below 1 % of nominal against the adaptive solution of the same fidelity)
    t_s = 0.6
    stab = []
    for name, sys_, x0, dts, schemes in (
        ("switching dq", sw, x_sw, (2e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4), ("euler", "rk4")),
        ("averaged dq", avg, x_avg, (1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1), ("euler", "rk4", "semi_implicit")),
        ("reduced", red, x_red, (1e-3, 1e-2, 3e-2, 0.1, 0.3), ("euler", "rk4", "semi_implicit")),
    ):
        base_sys = avg if name == "switching dq" else sys_
        base_x = x_avg if name == "switching dq" else x0
        tt = np.linspace(0, t_s, 601)
        base = simulate(base_sys, (0, t_s), base_x, u_fn, rtol=1e-9, t_eval=tt)
        for scheme in schemes:
            ok = []
            for dt in dts:
                every = max(1, int(round(1e-3 / dt)))
                r = simulate_fixed_step(sys_, t_s, dt, x0, u_fn, scheme=scheme, record_every=every)
                good = r.info["stable"] and len(r.t) > 1 and abs(r.t[-1] - t_s) < (every + 0.5) * dt
                if good:
                    e = np.max(np.abs(np.interp(tt, r.t, r["mill_speed_rad_s"]) - base["mill_speed_rad_s"])) / W1
                    T = r["electromagnetic_torque_N_m"]
                    T_end = np.mean(T[r.t > t_s - 0.02]) if len(r.t) > 3 else T[-1]
                    T_ref = base["electromagnetic_torque_N_m"][-1]
                    e_p = abs(T_end - T_ref) / abs(T_ref)
                    good = e < 1e-2 and e_p < 5e-2
                ok.append(good)
            stable = [d for d, g in zip(dts, ok) if g]
            rng = f"{min(stable):g} .. {max(stable):g} s" if stable else "none tried"
            stab.append((name, scheme, rng, ", ".join(f"{d:g}{'' if g else ' x'}" for d, g in zip(dts, ok))))

    g_rtf, g_info = gem_rtf()
    lines = [
        "# Drive fidelity benchmark (last results)",
        "",
        f"Produced by `python benchmarks/drive_fidelity.py{' --quick' if args.quick else ''}` on "
        f"{machine.description()}, Python {platform.python_version()}, load average {machine.load_average()} at "
        "the end, "
        f"{time.strftime('%Y-%m-%d')}. Profile: seed-003 drive (4 MW, V/f, Morrell load, J = 0.42), "
        f"steady at 12.74 rpm, setpoint step to 13.69 rpm at 0.5 s, {t_end:g} s. Reference: the switching "
        "model (1 kHz carrier, RK4 at 10 us). Real-time factor = simulated time / wall time (> 1 faster than "
        "real time).",
        "",
        "| fidelity | integrator | real-time factor | speed error / nominal | torque error (20 ms mean) | RHS evals |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| {r[0]} | {r[1]} | {r[2]:.3g} | {r[3]:.2e} | {r[4]:.2e} | {r[5]} |")
    lines += ["", "## Peer: gym-electric-motor", ""]
    if g_rtf is None:
        lines.append(f"gym-electric-motor: {g_info}; no ratio measured.")
    else:
        avg_rtf = max(r[2] for r in rows if r[0] == "averaged dq")
        sw_rtf = rows[0][2]
        lines += [f"{g_info}: real-time factor {g_rtf:.3g} (random switching actions, 5000 steps).",
                  "",
                  f"* milltwin switching dq / gym-electric-motor switching: {sw_rtf / g_rtf:.3g} x",
                  f"* milltwin averaged dq (fastest integrator) / gym-electric-motor switching: {avg_rtf / g_rtf:.3g} x "
                  "(goal >= 100 x)"]
    lines += ["", "## Fixed-step stability (0.6 s of the profile; stable = finite, speed error < 1 % of nominal and "
              "electromagnetic torque over the last 20 ms within 5 % of the adaptive averaged solution; x = failed)", "",
              "| fidelity | scheme | stable steps | steps tried |", "|---|---|---|---|"]
    for s_ in stab:
        lines.append(f"| {s_[0]} | {s_[1]} | {s_[2]} | {s_[3]} |")
    text = "\n".join(lines) + "\n" + NOTES
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
