"""`quadnmpc certificate`: the stability certificate of Theorem 1 for a setting, with the growth of
Theorem 2's bound (--method paper) or computed near hover (--method numeric)."""
from __future__ import annotations

import argparse

from ..codegen.certificate import METHODS, MIN_HORIZON, NUMERIC_MIN_HORIZON, REFUTED, Certificate, certify
from ..codegen.config import load
from ..logs.schema import dumps


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("certificate", help="growth bound, alpha_N and stabilizing horizon (Theorems 1, 2)",
                       description="Print the stability certificate; flags override the config.")
    p.add_argument("--config", help="controller setting (default configs/paper.toml)")
    p.add_argument("--lambda", dest="lam", type=int, metavar="L", help="maneuver length lambda, steps")
    p.add_argument("--rho", type=int, metavar="R", help="maneuver shape exponent rho (integer >= 1)")
    p.add_argument("--sigma", type=float, metavar="S", help="weighting ratio sigma of (16)")
    p.add_argument("--delta", type=float, metavar="D", help="sampling time delta, s")
    p.add_argument("--horizon", type=int, metavar="N", help="prediction horizon N")
    p.add_argument("--method", choices=METHODS, default="paper",
                   help="paper: Theorem 2's growth bound (17)/(25) (default; refuted, docs/results.md); numeric: the growth of the "
                        "OCP near hover from its Riccati recursion, valid for the config's weights")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    cfg = load(args.config, {"certificate.lambda": args.lam, "certificate.rho": args.rho,
                             "certificate.sigma": args.sigma, "mpc.delta": args.delta,
                             "mpc.horizon": args.horizon})
    cert = certify(cfg, args.method)
    print(dumps(cert.as_json()) if args.json else describe(cert, cfg.R))
    return 0


def verdict(c: Certificate) -> str:
    """Theorem 1's conclusion, only from a certificate that holds."""
    if not c.holds:
        return (f"  REFUTED: this growth bound is exceeded by the OCP's own value function ({REFUTED[c.method]}); "
                "it certifies nothing (use --method numeric)")
    return "  > 0: the closed loop is asymptotically stable (Theorem 1)" if c.stable else ""


def describe(c: Certificate, R: tuple[float, ...]) -> str:
    sh = c.stabilizing_horizon
    paper = c.method == "paper"
    lines = [
        f"delta = {c.delta:g} s, sigma = {c.sigma:g}, lambda = {c.lambda_}, rho = {c.rho}, N = {c.horizon}",
        ("growth bound gamma_1..gamma_N (17): " if paper else
         "growth gamma_1..gamma_N near hover (Riccati, lambda_max(Q^-1/2 P_i Q^-1/2)): ")
        + ", ".join(f"{g:.4g}" for g in c.gamma),
        f"performance index alpha_N (8): {c.alpha_N:.6g}" + verdict(c),
        f"stabilizing horizon (smallest N >= {MIN_HORIZON if paper else NUMERIC_MIN_HORIZON} with alpha_N > 0): "
        f"{sh if sh is not None else 'none found'}",
        "weight condition (16): " + ("holds" if c.weights_ok else "VIOLATED")
        + ("" if paper else " (Theorem 2's; the numeric growth does not need it)"),
    ]
    for r, (name, limit) in zip(R, c.weight_limits.items()):
        lines.append(f"  {name} = {r:g} <= {limit:.6g}  {'ok' if r <= limit else 'too large'}")
    if not c.angles_ok:
        lines.append("  attitude bounds exceed the 60 deg of Theorem 2")
    return "\n".join(lines)
