"""The steerer's sample gate: a sequence number runs ahead only as far as the clock allows (DIDI, 100 ms)."""

from services.steerer.sample_gate import BEHIND_RUN, JUMP_SLACK, PHASE_SAMPLES, SampleGate, Verdict


def test_a_forged_jump_is_refused_and_the_real_stream_goes_on() -> None:
    gate = SampleGate(0.1)
    assert gate.verdict(None, 40, 0.0) is Verdict.TAKE
    gate.taken(40, 0.0, joined=True)
    assert gate.verdict(40, 40 + 10**9, 0.05) is Verdict.JUMP  # seq + 10⁹, same epoch
    assert gate.refused == 1
    assert gate.verdict(40, 41, 0.1) is Verdict.TAKE  # the real next sample
    gate.taken(41, 0.1)
    assert gate.verdict(41, 40, 0.15) is Verdict.STALE
    assert gate.verdict(41, 41, 0.15) is Verdict.REPEAT


def test_the_clock_allows_the_time_bases_gone_by_and_the_slack() -> None:
    gate = SampleGate(0.1)
    gate.taken(100, 10.0, joined=True)
    assert gate.allowed(100, 10.0) == 1 + JUMP_SLACK
    assert gate.allowed(100, 12.0) == 1 + 20 + JUMP_SLACK  # two seconds without a sample: 20 more
    assert gate.verdict(100, 100 + 1 + JUMP_SLACK, 10.0) is Verdict.TAKE  # dropped samples, late ones
    assert gate.verdict(100, 100 + 2 + JUMP_SLACK, 10.0) is Verdict.JUMP
    assert gate.verdict(100, 100 + 31, 12.0) is Verdict.TAKE


def test_a_held_sample_taken_late_does_not_make_the_next_ones_early() -> None:
    """A host that stalls 340 ms at 20 ms a time base: the held sample 765 is taken at the stall's
    end, and the RCX's clock, which went on, skips the 16 time bases it missed: its next sample is
    782, 17 ahead, a moment later. The stream's clock is that of its samples on time (760–764),
    so 782 is due by then; measured from 765's late take it would be 16 time bases early, and so
    would every sample after it."""
    tb = 0.020
    gate = SampleGate(tb)
    gate.taken(760, 760 * tb, joined=True)
    for seq in range(761, 765):
        gate.taken(seq, seq * tb + 0.002)  # on time but for the bus's 2 ms
    gate.taken(765, 765 * tb + 0.340)
    now = 782 * tb + 0.003
    assert gate.allowed(765, now) == 1 + 17 + JUMP_SLACK
    assert gate.verdict(765, 782, now) is Verdict.TAKE
    assert gate.verdict(765, 782 + 2 + JUMP_SLACK, now) is Verdict.JUMP  # a forged jump still is


def test_in_lockstep_the_clock_is_the_held_sample() -> None:
    """Lockstep samples come as fast as the steerer answers: faster than their time base, so the
    newest is the least delayed and a sample may run ahead of it by the slack alone."""
    gate = SampleGate(0.1)
    gate.taken(0, 0.0, joined=True)
    for seq in range(1, PHASE_SAMPLES + 5):
        gate.taken(seq, seq * 0.001)  # a millisecond a sample
    held, now = PHASE_SAMPLES + 4, (PHASE_SAMPLES + 4) * 0.001
    assert gate.allowed(held, now) == 1 + JUMP_SLACK
    assert gate.verdict(held, held + 2 + JUMP_SLACK, now) is Verdict.JUMP


def test_a_new_stream_finds_its_clock_anew() -> None:
    gate = SampleGate(0.1)
    gate.taken(1000, 0.0, joined=True)  # an old stream's clock: seq 1000 at 0 s
    gate.taken(5, 1.0, joined=True)  # a restarted RCX (a new epoch): seq 5 at 1 s
    assert gate.allowed(5, 1.0) == 1 + JUMP_SLACK
    assert gate.verdict(5, 5 + 2 + JUMP_SLACK, 1.0) is Verdict.JUMP


def test_a_run_of_samples_behind_a_forged_first_one_rejoins_the_stream() -> None:
    gate = SampleGate(0.1)
    gate.taken(10**9, 0.0, joined=True)  # the forged one was the first: held 10⁹
    verdicts = [gate.verdict(10**9, 41 + i, 0.1 * i) for i in range(BEHIND_RUN)]
    assert verdicts == [Verdict.STALE] * (BEHIND_RUN - 1) + [Verdict.REJOIN]
    # stale samples that are no run (a repeat of old ones, out of order) never rejoin
    gate = SampleGate(0.1)
    gate.taken(500, 0.0, joined=True)
    assert {gate.verdict(500, 41 + (i % 2), 0.0) for i in range(3 * BEHIND_RUN)} == {Verdict.STALE}
