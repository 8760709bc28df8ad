"""CI's share of the fuzzing: a few hundred mutated inputs of every kind (`make fuzz` runs
thousands, and the C++ readers under ASan/UBSan)."""

from collections import Counter

from tests.fuzz.cli_fuzz import KINDS, run_all


def test_mutated_inputs_give_no_traceback_crash_or_hang():
    counts, problems = run_all(cases=20 * len(KINDS), seed=7, workers=2, timeout_s=120)
    assert problems == []
    total = Counter()
    for kind in KINDS:
        assert sum(counts[kind].values()) == 20, kind
        total.update(counts[kind])
    assert total["refused"] > 0 and total["ok"] + total["skipped"] > 0
