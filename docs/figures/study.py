"""Draw docs/figures/study.png: the highest frequency against gear ratio for each catalogue motor.

The motor-sizing study of examples/study.toml (gear ratio 8-40, three motors of
examples/catalogue/motors.toml, payload 0-0.5 kg): for each motor, the highest Adept frequency within
peak torque, speed and rated RMS torque, unscheduled (solid) and scheduled by `auto` (dashed),
with the heaviest payload of the study.

    python docs/figures/study.py [--study examples/study.toml] [--store out/study.store] [--out docs/figures/study.png]

Needs the pmc package, pandas and matplotlib. With --store, the points already computed (by
`pmc study` or an earlier call) are read from the store.
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import pmc  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", default="examples/study.toml")
    parser.add_argument("--store", default=None)
    parser.add_argument("--out", default="docs/figures/study.png")
    args = parser.parse_args()

    table = pmc.study(args.study, store=args.store)
    ok = table[table["status"] == "ok"]
    payload = ok["payload.mass"].max()
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for i, (motor, rows) in enumerate(ok[ok["payload.mass"] == payload].groupby("motor", sort=False)):
        rows = rows.sort_values("geometry.gear_ratio")
        colour = f"C{i}"
        ax.plot(rows["geometry.gear_ratio"], rows["max_frequency_unscheduled_hz"], "o-", color=colour, label=f"{motor}")
        ax.plot(rows["geometry.gear_ratio"], rows["max_frequency_scheduled_hz"], "s--", color=colour, alpha=0.7)
        best = rows.loc[rows["max_frequency_unscheduled_hz"].idxmax()]
        ax.annotate(
            f"{best['max_frequency_unscheduled_hz']:.2f} Hz",
            (best["geometry.gear_ratio"], best["max_frequency_unscheduled_hz"]),
            textcoords="offset points",
            xytext=(0, 6),
            ha="center",
            fontsize=8,
            color=colour,
        )
    ax.plot([], [], "k-", label="unscheduled")
    ax.plot([], [], "k--", alpha=0.7, label="scheduled (auto)")
    ax.set_xlabel("gear ratio G (-)")
    ax.set_ylabel("highest Adept frequency (Hz)")
    ax.set_title(f"Motor sizing of the default PMC, payload {payload:g} kg")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="center right", bbox_to_anchor=(1.0, 0.35))
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
