"""The steerer's sample gate: a sequence number runs ahead only as far as the clock allows (DIDI, 100 ms)."""

from services.steerer.sample_gate import BEHIND_RUN, JUMP_SLACK, SampleGate, Verdict


def test_a_forged_jump_is_refused_and_the_real_stream_goes_on() -> None:
    gate = SampleGate(0.1)
    assert gate.verdict(None, 40, 0.0) is Verdict.TAKE
    gate.taken(0.0)
    assert gate.verdict(40, 40 + 10**9, 0.05) is Verdict.JUMP  # seq + 10⁹, same epoch
    assert gate.refused == 1
    assert gate.verdict(40, 41, 0.1) is Verdict.TAKE  # the real next sample
    gate.taken(0.1)
    assert gate.verdict(41, 40, 0.15) is Verdict.STALE
    assert gate.verdict(41, 41, 0.15) is Verdict.REPEAT


def test_the_clock_allows_the_time_bases_gone_by_and_the_slack() -> None:
    gate = SampleGate(0.1)
    gate.taken(10.0)
    assert gate.allowed(10.0) == 1 + JUMP_SLACK
    assert gate.allowed(12.0) == 1 + 20 + JUMP_SLACK  # two seconds without a sample: 20 more
    assert gate.verdict(100, 100 + 1 + JUMP_SLACK, 10.0) is Verdict.TAKE  # dropped samples, late ones
    assert gate.verdict(100, 100 + 2 + JUMP_SLACK, 10.0) is Verdict.JUMP
    assert gate.verdict(100, 100 + 31, 12.0) is Verdict.TAKE


def test_a_run_of_samples_behind_a_forged_first_one_rejoins_the_stream() -> None:
    gate = SampleGate(0.1)
    gate.taken(0.0)  # the forged one was the first: held 10⁹
    verdicts = [gate.verdict(10**9, 41 + i, 0.1 * i) for i in range(BEHIND_RUN)]
    assert verdicts == [Verdict.STALE] * (BEHIND_RUN - 1) + [Verdict.REJOIN]
    # stale samples that are no run (a repeat of old ones, out of order) never rejoin
    gate = SampleGate(0.1)
    gate.taken(0.0)
    assert {gate.verdict(500, 41 + (i % 2), 0.0) for i in range(3 * BEHIND_RUN)} == {Verdict.STALE}
