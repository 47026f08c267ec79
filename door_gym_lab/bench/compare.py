"""Paired comparison of two score cards on the same suite episodes (issue 24).

Two policies scored on the same suite share every episode (the same id, seed and env overrides),
so the sharper test is the paired one: count the episodes that only ``a`` opens (wins) and the
ones that only ``b`` opens (losses); under "equally good" each discordant episode is a fair coin,
and the two-sided **sign test** p-value is the exact binomial probability of a split at least as
uneven (:func:`sign_test_p`). Concordant episodes carry no evidence either way.

Usage::

    python -m door_gym_lab.bench.compare A/scorecard.json B/scorecard.json [--out DIR]

prints (and with ``--out`` writes ``comparison.json`` / ``comparison.md``) the per-id and overall
counts, both success rates and the p-value.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from door_gym_lab.bench.scorecard import load_scorecard


def sign_test_p(wins: int, losses: int) -> float:
    """Two-sided exact sign test: P(a Binomial(wins + losses, 1/2) split at least as uneven as
    ``wins``:``losses``); 1.0 without discordant pairs."""
    for name, v in (("wins", wins), ("losses", losses)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ValueError(f"{name} must be an int >= 0, got {v!r}")
    if wins + losses == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(wins, wins + losses, 0.5).pvalue)


@dataclass(frozen=True)
class PairCounts:
    """Paired outcomes of one group of episodes: ``wins`` (only a opens), ``losses`` (only b),
    ``both``, ``neither``; ``p_value`` of the sign test on wins vs losses."""

    episodes: int
    wins: int
    losses: int
    both: int
    neither: int
    p_value: float

    @property
    def a_success_rate(self) -> float:
        return (self.wins + self.both) / self.episodes

    @property
    def b_success_rate(self) -> float:
        return (self.losses + self.both) / self.episodes


@dataclass(frozen=True)
class PairedComparison:
    """Policy ``a`` against ``b`` on suite ``suite``: overall and per-id :class:`PairCounts`."""

    suite: str
    a: str
    b: str
    overall: PairCounts
    per_id: dict[str, PairCounts] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for c, src in [(d["overall"], self.overall), *((d["per_id"][k], v) for k, v in self.per_id.items())]:
            c.update(a_success_rate=src.a_success_rate, b_success_rate=src.b_success_rate)
        return d


def _counts(pairs: Sequence[tuple[bool, bool]]) -> PairCounts:
    wins = sum(x and not y for x, y in pairs)
    losses = sum(y and not x for x, y in pairs)
    both = sum(x and y for x, y in pairs)
    return PairCounts(len(pairs), wins, losses, both, len(pairs) - wins - losses - both, sign_test_p(wins, losses))


def _episodes(card: Mapping[str, Any], name: str) -> dict[tuple[str, int], bool]:
    rows = {(r["env_id"], int(r["seed"])): bool(r["success"]) for r in card["episodes"]}
    if len(rows) != len(card["episodes"]):
        raise ValueError(f"score card {name} lists an (id, seed) episode twice")
    return rows


def compare_scorecards(a: Mapping[str, Any], b: Mapping[str, Any]) -> PairedComparison:
    """The paired comparison of card ``a`` with card ``b`` (``ValueError`` unless both score the
    same suite, version and overrides on the same episodes)."""
    sa, sb = a["suite"], b["suite"]
    for key in ("name", "version", "env_kwargs", "id_kwargs"):
        if sa.get(key) != sb.get(key):
            raise ValueError(f"the score cards are of different suites: suite {key} {sa.get(key)!r} vs {sb.get(key)!r}")
    ea, eb = _episodes(a, "a"), _episodes(b, "b")
    if set(ea) != set(eb):
        only = sorted(set(ea) ^ set(eb))[:3]
        raise ValueError(f"the score cards cover different episodes ({len(ea)} vs {len(eb)}; e.g. {only}): "
                         "score both with the same --episodes")
    keys = sorted(ea)
    ids = list(dict.fromkeys(k[0] for k in keys))
    per_id = {i: _counts([(ea[k], eb[k]) for k in keys if k[0] == i]) for i in ids}
    return PairedComparison(sa["name"], a["policy"]["spec"], b["policy"]["spec"],
                            _counts([(ea[k], eb[k]) for k in keys]), per_id)


def comparison_markdown(c: PairedComparison) -> str:
    lines = [f"# `{c.a}` (a) vs `{c.b}` (b) on suite `{c.suite}`", "",
             "Paired on the same episodes: wins = episodes only a opens, losses = only b; two-sided sign test.", "",
             "| id | episodes | a success | b success | wins / losses | both / neither | sign test p |",
             "|---|---|---|---|---|---|---|"]
    for name, k in [*c.per_id.items(), ("**all**", c.overall)]:
        lines.append(f"| {name} | {k.episodes} | {100 * k.a_success_rate:.1f} % | {100 * k.b_success_rate:.1f} % | "
                     f"+{k.wins} / -{k.losses} | {k.both} / {k.neither} | {k.p_value:.3g} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m door_gym_lab.bench.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("a", help="score card (scorecard.json or its directory) of policy a")
    p.add_argument("b", help="score card of policy b, the same suite and episodes")
    p.add_argument("--out", default=None, help="write comparison.json and comparison.md here")
    args = p.parse_args(argv)
    cards = [load_scorecard(Path(x) / "scorecard.json" if Path(x).is_dir() else Path(x)) for x in (args.a, args.b)]
    c = compare_scorecards(*cards)
    text = comparison_markdown(c)
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "comparison.json").write_text(json.dumps(c.to_dict(), indent=2))
        (out / "comparison.md").write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
