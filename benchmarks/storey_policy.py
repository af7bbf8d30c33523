"""A policy's lifts of a whole storey: each of storey 7's lifts alone, the modules before it set.

For every module of the storey in each crane's far-side order (`plan.storey.far_side_first`),
the policy lifts it from the cranes' starts (the other crane idle at its start) with every module
that comes before it, both cranes' sequences, standing at its place as an obstacle. It records
which lifts succeed and, for each one that breaches a rule, when (against the lift's last step),
whether loaded, and the crane's least clearance then, in BENCHMARKS.md: what `plan-storey
--method rl` would need of a policy.

Run: python benchmarks/storey_policy.py [--policy bundled] [--no-record]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from liftpath.liftplan import plan_clearance
from liftpath.plan.rl import load_policy, rollout_plan
from liftpath.plan.storey import far_side_first, storey_modules
from liftpath.scene import module_obstacle
from liftpath.site.casestudy import case_study
from record import record


def _lift(site: object, crane: int, module: str, before: list[str], policy: object) -> dict:
    """One lift with ``before`` set: whether it succeeded, and its first breach if any."""
    here = dataclasses.replace(
        site, obstacles=site.obstacles + tuple(module_obstacle(site, m, "place") for m in before)
    )
    plan, ok, reason, _ = rollout_plan(here, (module,), policy)
    track = plan.cranes[crane]
    out = {"module": module, "set_before": len(before), "ok": ok, "reason": reason}
    if ok:
        return out
    timeline = plan_clearance(here, plan)
    broken = ~timeline.external_ok[crane]
    if not broken.any():
        return out
    i = int(np.argmax(broken))
    step = min(int(np.searchsorted(track.t, timeline.t[i])), len(track.t) - 1)
    return out | {
        "breach_s": float(timeline.t[i]),
        "end_s": float(track.t[-1]),
        "loaded": bool(track.loaded[step]),
        "clearance_m": float(timeline.external[crane, i]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="bundled")
    parser.add_argument("--no-record", action="store_true", help="do not write BENCHMARKS.md")
    a = parser.parse_args()
    site = case_study()
    storey, modules = storey_modules(site, 7)
    order = far_side_first(site, modules)
    policy = load_policy(a.policy, len(site.cranes))
    rows = []
    for k, crane in enumerate(site.cranes):
        for r, module in enumerate(order[crane.id]):
            before = [m for c in site.cranes for m in order[c.id][:r]]
            rows.append(_lift(site, k, module, before, policy) | {"crane": crane.id, "order": r})
            print(rows[-1], flush=True)
    failed = [x for x in rows if not x["ok"]]
    breached = [x for x in failed if "breach_s" in x]
    at_end = [x for x in breached if x["breach_s"] == x["end_s"]]
    lines = [
        f"Case study, storey {storey}: {len(rows)} lifts, `--policy {a.policy}`, each alone from "
        "the cranes' starts (the other crane idle), the modules before it in the far-side order "
        "(both cranes' sequences) set at their places.",
        "",
        "| crane | order | module | modules set before | success | breach at s (of s) | "
        "loaded | clearance then m |",
        "|---|---:|---|---:|---|---:|---|---:|",
        *(
            f"| {x['crane']} | {x['order']} | {x['module']} | {x['set_before']} | "
            f"{'yes' if x['ok'] else 'no'} | "
            + (
                f"{x['breach_s']:.1f} ({x['end_s']:.1f}) | {'yes' if x['loaded'] else 'no'} | "
                f"{x['clearance_m']:+.2f} |"
                if "breach_s" in x
                else "- | - | - |"
            )
            for x in rows
        ),
        "",
        f"{len(rows) - len(failed)} of {len(rows)} lifts succeed. Of the {len(failed)} that "
        f"fail, {len(breached)} breach a rule ({len(at_end)} at their last step: a breach ends "
        f"the episode) and {len(failed) - len(breached)} run out of time. docs/planning.md "
        "(Limits) says what this means for `plan-storey --method rl`.",
    ]
    print("\n".join(lines))
    if not a.no_record:
        record("The whole storey by a policy", lines)


if __name__ == "__main__":
    main()
