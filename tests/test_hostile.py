"""Every case of the hostile catalogue (tests/hostile.py) ends cleanly: a one-line error and
exit status 2 for bad input, the right result for an edge case, no traceback, nothing accepted
silently, nothing lost. ``python tests/hostile.py`` prints the counts."""

import hostile
import pytest


@pytest.mark.long
def test_every_hostile_case_is_clean():
    results = hostile.run_all()
    counts = hostile.counts(results)
    print("hostile catalogue:", counts)
    bad = [f"{outcome}: {case.name}: {detail}" for case, outcome, detail in results if outcome != "clean"]
    assert not bad, "\n".join(bad)
    assert counts["tried"] >= 250
